"""The Python API contract (DESIGN.md): sessions, frames, stats, schemas, validation, caching."""

from __future__ import annotations

import math

import numpy as np
import pytest

import manylights as ml

from conftest import SCENES


def test_frame_contract(cornell: ml.Session) -> None:
    frame = cornell.render("pt", width=40, height=30, spp=2)
    assert frame.image.shape == (30, 40, 3) and frame.image.dtype == np.float32
    stats = frame.stats
    for key in ("method", "width", "height", "time_s", "stages", "nonfinite", "spp", "params"):
        assert key in stats, key
    assert (stats["method"], stats["width"], stats["height"], stats["nonfinite"]) == ("pt", 40, 30, 0)
    for stage in stats["stages"].values():
        assert stage["status"] in ("ran", "reused", "skipped") and "ms" in stage
    assert {"color", "albedo", "normal", "depth"} <= set(frame.buffers)
    assert frame.buffer_info["color"]["kind"] == "image"


def test_arrays_are_read_only_views(cornell: ml.Session) -> None:
    frame = cornell.render("pt", width=8, height=8, spp=1)
    with pytest.raises(ValueError):
        frame.image[0, 0, 0] = 1.0  # it may be a cache entry shared with later renders
    # the image outlives its frame object
    image = frame.image
    del frame
    assert np.isfinite(image).all()


def test_methods_schema_is_complete() -> None:
    methods = {m["name"]: m for m in ml.methods()}
    assert {"pt", "direct"} <= set(methods)
    for m in methods.values():
        names = [p["name"] for p in m["params"]]
        for common in ("width", "height", "seed", "camera", "max_depth"):
            assert common in names, (m["name"], common)
        for p in m["params"]:
            assert p["help"] and p["type"] in ("integer", "number", "boolean", "choice", "camera", "pixel")


@pytest.mark.parametrize(
    ("params", "field"),
    [
        ({"spp": 0}, "spp"),
        ({"spp": 1.5}, "spp"),
        ({"spp": "many"}, "spp"),
        ({"width": 100000}, "width"),
        ({"time_budget_s": math.nan}, "time_budget_s"),
        ({"time_budget_s": math.inf}, "time_budget_s"),
        ({"bogus": 1}, "bogus"),
        ({"camera": {"eye": [0, 0, 0], "target": [0, 0, 0]}}, "camera"),
        ({"camera": {"eye": [0, 0, math.nan], "target": [0, 0, 1]}}, "camera.eye"),
        ({"camera": {"eye": [0, 0, 0], "target": [0, 0, 1], "fov": 3}}, "camera.fov"),
        ({"path_pixel": [1]}, "path_pixel"),
        ({"seed": True}, "seed"),
    ],
)
def test_bad_parameters_name_the_field(cornell: ml.Session, params: dict, field: str) -> None:
    with pytest.raises(ml.ParameterError) as error:
        cornell.render("pt", **params)
    assert error.value.field == field
    assert field in str(error.value)


@pytest.mark.parametrize("method, value, values, message", [
    ("ir-gl", 129, "even", "must be even, got 129"),
    ("iir", 66, "even", None),
    ("ism", 48, "powers_of_two", "must be a power of two, got 48"),
    ("ism", 64, "powers_of_two", None),
])
def test_a_parameter_takes_only_the_integers_its_schema_says(cornell: ml.Session, method: str, value: int,
                                                            values: str, message: str | None) -> None:
    """A shadow map's texels across: even for ir-gl's and iir's (half faces), a power of two for
    ism's (pull-push); the schema says so (the web slider steps through those only) and validation
    refuses the rest by name, before any work."""
    spec = next(p for m in ml.methods() if m["name"] == method for p in m["params"] if p["name"] == "shadow_map_res")
    assert spec["values"] == values
    if message is None:
        ml.Session(str(SCENES / "cornell-box.gltf")).interactive(method, width=4, height=4, shadow_map_res=value)
        return
    with pytest.raises(ml.ParameterError, match=message) as error:
        cornell.render(method, width=4, height=4, shadow_map_res=value)
    assert error.value.field == "shadow_map_res"


def test_unknown_method_lists_the_known_ones(cornell: ml.Session) -> None:
    with pytest.raises(ml.UnknownMethodError, match="known: pt"):
        cornell.render("magic")


def test_missing_scene_is_a_scene_error(tmp_path) -> None:
    with pytest.raises(ml.SceneError):
        ml.Session(str(tmp_path / "nothing.gltf"))


def test_camera_parameter_moves_the_view(cornell: ml.Session) -> None:
    camera = cornell.scene_data()["camera"]
    closer = dict(camera, eye=[camera["eye"][0], camera["eye"][1], camera["eye"][2] + 0.5])
    a = cornell.render("pt", width=16, height=16, spp=2).buffers["depth"]
    b = cornell.render("pt", width=16, height=16, spp=2, camera=closer).buffers["depth"]
    # the back wall comes 0.5 m closer (a pixel right of the centre: the nearer view's tall box
    # reaches the centre column, which its two stratified samples then straddle)
    assert abs(float(a[8, 11, 0] - b[8, 11, 0]) - 0.5) < 1e-3


def test_stages_rerun_only_what_a_parameter_touches(cornell_path) -> None:
    session = ml.Session(str(cornell_path))
    first = session.render("pt", width=16, height=16, spp=2).stats["stages"]
    assert first["bvh"]["status"] == "ran" and first["trace"]["status"] == "ran"
    again = session.render("pt", width=16, height=16, spp=2).stats["stages"]
    assert again["bvh"]["status"] == "reused" and again["trace"]["status"] == "reused"
    # threads never change the image, so they are not part of any key
    threads = session.render("pt", width=16, height=16, spp=2, threads=1).stats["stages"]
    assert threads["trace"]["status"] == "reused"
    seed = session.render("pt", width=16, height=16, spp=2, seed=9).stats["stages"]
    assert seed["bvh"]["status"] == "reused" and seed["trace"]["status"] == "ran"


def test_scene_data_and_features(cornell: ml.Session) -> None:
    data = cornell.scene_data()
    assert data["positions"].shape[1] == 3 and data["triangles"].shape[1] == 3
    assert data["triangles"].max() < len(data["positions"])
    assert len(data["material_ids"]) == len(data["triangles"])
    assert any(max(m["emission"]) > 0 for m in data["materials"])
    features = cornell.features
    assert features["area_lights"] and not features["glossy"] and not features["punctual_lights"]
    spot = ml.Session(str(SCENES / "cornell-spot.gltf")).features
    assert spot["spot_lights"] and not spot["area_lights"]
    assert ml.Session(str(SCENES / "cornell-glossy.gltf")).features["glossy"]
