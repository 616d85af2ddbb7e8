"""An interactive stream's preview (pipeline/preview.h): a method whose only frame is costly shows a
reduced-resolution frame first, through the same stage cache, and its full frame is the image a
render gives without one (a preview never changes a result)."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml

from conftest import SCENES

SIZE = dict(width=192, height=160)  # above twice the preview's 96 x 96 pixels: previewed


def frames(session: ml.Session, method: str, **params: object) -> list[ml.Frame]:
    return list(session.interactive(method, **params))


@pytest.mark.parametrize("scene, method, params", [
    ("cornell-box.gltf", "ir-gl", dict(vpls=64, shadow_map_res=32)),
    ("cornell-box.gltf", "ism", dict(vpls=64, shadow_map_res=16, ism_points=2048)),
    ("cornell-spot.gltf", "iir", dict(vpls=32, new_vpls=4, frame=3, shadow_map_res=16)),
    ("cornell-spot.gltf", "rsm", dict(vpls=64, shadow_map_res=64)),
])
def test_preview_first_then_the_same_final_image(scene: str, method: str, params: dict) -> None:
    session = ml.Session(str(SCENES / scene))
    preview, final = frames(session, method, **SIZE, **params)
    info = preview.stats["preview"]
    assert (info["width"], info["height"]) == (96, 80) and info["divisor"] == 2
    assert preview.image.shape == final.image.shape == (160, 192, 3)  # at the full size, block by block
    assert list(preview.buffers) == ["color"]  # its other buffers would be at its own size
    assert "preview" not in final.stats
    assert preview.stats["nonfinite"] == 0 and final.stats["nonfinite"] == 0
    # a render that never previewed gives the same bits
    alone = ml.Session(str(SCENES / scene)).render(method, **SIZE, **params)
    np.testing.assert_array_equal(final.image, alone.image)
    # the preview is the render at its own size, each of its pixels spread over a 2 x 2 block
    small = ml.Session(str(SCENES / scene)).render(method, width=96, height=80, **params)
    np.testing.assert_array_equal(preview.image[::2, ::2], small.image)
    np.testing.assert_array_equal(preview.image[1::2, 1::2], small.image)


def test_full_frame_reports_the_stages_its_preview_made() -> None:
    session = ml.Session(str(SCENES / "cornell-box.gltf"))
    _, final = frames(session, "ir-gl", **SIZE, vpls=64, shadow_map_res=32)
    maps = final.stats["stages"]["shadow_maps"]
    assert maps["status"] == "ran" and maps["by"] == "preview" and maps["ms"] > 0
    assert final.stats["stages"]["gbuffer_raster"]["status"] == "ran"  # its own, at its own size
    assert "by" not in final.stats["stages"]["gbuffer_raster"]
    # a camera nudge: the maps are reused, before the preview and after it
    _, nudged = frames(session, "ir-gl", **SIZE, vpls=64, shadow_map_res=32,
                       camera=dict(eye=[0.29, 0.27, -0.75], target=[0.278, 0.273, 0.0], up=[0, 1, 0], yfov_deg=40))
    assert nudged.stats["stages"]["shadow_maps"]["status"] == "reused"


def test_no_preview_where_it_would_not_help() -> None:
    session = ml.Session(str(SCENES / "cornell-box.gltf"))
    assert len(frames(session, "ir-gl", width=128, height=128, vpls=16, shadow_map_res=16)) == 1  # small already
    assert not any("preview" in f.stats for f in frames(session, "direct", **SIZE))  # progressive: it refines
    assert len(list(session.progressive("ir-gl", **SIZE, vpls=16, shadow_map_res=16))) == 1  # not interactive
    assert {m["name"] for m in ml.methods() if m["previews"]} >= {"ir-gl", "ism", "iir", "rsm"}


def test_errors_name_the_field_before_any_preview() -> None:
    session = ml.Session(str(SCENES / "cornell-box.gltf"))
    with pytest.raises(ml.ParameterError, match="vpls"):
        session.interactive("ir-gl", **SIZE, vpls=-1)


def test_a_preview_gathers_the_vpls_whose_maps_it_can_afford() -> None:
    """A new shadow_map (or shadow_map_res, or more vpls) costs maps whatever the preview's pixels:
    ir-gl's preview gathers the first VPLs, those whose maps it can render at once, as a render with
    that many `vpls` does; the full frame reuses their maps and is the image it always was."""
    scene = str(SCENES / "cornell-box.gltf")
    params = dict(**SIZE, vpls=256, shadow_map="hemicube", shadow_map_res=256)
    session = ml.Session(scene)
    preview, final = frames(session, "ir-gl", **params)
    some = preview.stats["preview"]["vpls"]
    assert 1 <= some <= 256
    if preview.stats["gl"]["software"]:  # 1280 renders of 256^2 texels: some 1 s on llvmpipe, 20x a preview's share
        assert some < 256
    # the preview is a render of the first `some` VPLs at its own size, and its maps are the full frame's
    small = ml.Session(scene).render("ir-gl", **{**params, "width": 96, "height": 80, "vpls": some})
    np.testing.assert_array_equal(preview.image[::2, ::2], small.image)
    maps = final.stats["stages"]["shadow_maps"]
    assert maps["maps_reused"] == small.stats["stages"]["shadow_maps"]["maps"] and maps["maps_rendered"] > 0
    np.testing.assert_array_equal(final.image, ml.Session(scene).render("ir-gl", **params).image)
    # every map kept (a camera nudge, the same setting again): the preview gathers every VPL
    again, _ = frames(session, "ir-gl", **{**params, "width": 194})
    assert again.stats["preview"]["vpls"] == 256
    assert again.stats["stages"]["shadow_maps"]["status"] == "reused"


def test_an_ism_preview_splats_the_first_vpls_within_its_share() -> None:
    """ism's maps are one stage of every VPL: its preview splats the first VPLs' maps within a
    preview's share (always: a camera move reuses them), and the full frame is the image it was."""
    scene = str(SCENES / "cornell-box.gltf")
    params = dict(**SIZE, vpls=1024, shadow_map_res=16, ism_points=4096)
    session = ml.Session(scene)
    preview, final = frames(session, "ism", **params)
    some = preview.stats["preview"]["vpls"]
    assert 1 <= some <= 1024
    if preview.stats["gl"]["software"]:  # 4M points: several times a preview's share on llvmpipe
        assert some < 1024
    small = ml.Session(scene).render("ism", **{**params, "width": 96, "height": 80, "vpls": some})
    np.testing.assert_array_equal(preview.image[::2, ::2], small.image)
    np.testing.assert_array_equal(final.image, ml.Session(scene).render("ism", **params).image)
    nudged, _ = frames(session, "ism", **{**params, "width": 194})
    assert nudged.stats["preview"]["vpls"] == some
    assert nudged.stats["stages"]["shadow_maps"]["status"] == "reused"
