"""`ism`: imperfect shadow maps (Ritschel et al. 2008). The yardstick is the classic paraboloid maps of
the same VPLs (imperfect=false), on a Cornell box tessellated finely enough for classic paraboloid
maps to be right; and `ir` (ray-traced V) for the contact shadows ISMs lose."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import manylights as ml

SCENES = Path(__file__).resolve().parents[2] / "scenes"
SIZE = {"width": 96, "height": 72}
SAME = {"vpls": 256, "seed": 3, "shadow_map_res": 32}


def l1(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a.astype(np.float64) - b).sum() / b.astype(np.float64).sum())


@pytest.fixture(scope="module")
def tessellated(tmp_path_factory: pytest.TempPathFactory, generator) -> ml.Session:
    out = tmp_path_factory.mktemp("tessellated")
    generator.cornell_box(subdivisions=24).write(out)
    return ml.Session(str(out / "cornell-box.gltf"))


def test_ism_matches_classic_paraboloid_maps_of_the_same_vpls(tessellated: ml.Session) -> None:
    ism = tessellated.render("ism", **SIZE, **SAME)
    classic = tessellated.render("ism", **SIZE, **SAME, imperfect=False)
    assert ism.stats["nonfinite"] == 0
    assert ism.stats["stages"]["ism_points"]["status"] == "ran"
    assert classic.stats["stages"]["ism_points"]["status"] == "skipped"
    assert l1(ism.buffers["indirect"], classic.buffers["indirect"]) < 0.05


def test_pull_push_fills_the_holes_between_the_points(cornell: ml.Session) -> None:
    frame = cornell.render("ism", **SIZE, vpls=64, ism_points=256)
    raw, filled = frame.buffers["ism_atlas_raw"][..., 0], frame.buffers["ism_atlas"][..., 0]
    tile = frame.buffer_info["ism_atlas"]["meta"]["tile"]
    maps = frame.stats["shadow_maps"]
    columns = frame.buffer_info["ism_atlas"]["meta"]["columns"]
    holes_before = holes_after = 0
    for m in range(maps):
        r0, c0 = (m // columns) * tile, (m % columns) * tile
        # rows of the image are top-first: tile m's GL rows [r0, r0 + tile) are image rows counted from the bottom
        rows = slice(raw.shape[0] - r0 - tile, raw.shape[0] - r0)
        cols = slice(c0, c0 + tile)
        holes_before += int((raw[rows, cols] == 0).sum())
        holes_after += int((filled[rows, cols] == 0).sum())
    assert holes_before > 0.3 * maps * tile * tile  # 256 points for 1024 texels: sparse
    assert holes_after == 0
    assert frame.buffers["pullpush_levels"].shape[0] == raw.shape[0]
    assert frame.buffer_info["pullpush_levels"]["meta"]["levels"] == 6  # 32, 16, 8, 4, 2, 1


def test_each_vpl_splats_its_own_front_points_at_their_distances(cornell: ml.Session) -> None:
    """VPL k's raw map holds, texel by texel, the distance to one of its own points (the ism_points
    buffer: its stretch of the pool) in front of it: not another VPL's points, none from behind its
    surface, and nothing but distances."""
    for k in (0, 3, 7):
        frame = cornell.render("ism", width=32, height=24, vpls=16, ism_points=256, ism_vpl=k, seed=3)
        raw = frame.buffers["ism_atlas_raw"][..., 0]
        meta = frame.buffer_info["ism_atlas"]["meta"]
        tile, columns = meta["tile"], meta["columns"]
        r0, c0 = (k // columns) * tile, (k % columns) * tile
        stored = raw[raw.shape[0] - r0 - tile:raw.shape[0] - r0, c0:c0 + tile]
        stored = stored[stored > 0].astype(np.float64)
        v = frame.buffers["vpls"]
        origin = np.array([v["x"][k], v["y"][k], v["z"][k]], np.float64)
        normal = np.array([v["nx"][k], v["ny"][k], v["nz"][k]], np.float64)
        points = np.stack([frame.buffers["ism_points"][c] for c in "xyz"], axis=1).astype(np.float64)
        offset = points - origin
        front = np.sort(np.linalg.norm(offset[offset @ normal > 0], axis=1))
        assert len(stored) > 0.5 * len(front)  # 256 points in 1024 texels: few share one
        at = np.clip(np.searchsorted(front, stored), 1, len(front) - 1)
        mismatch = np.minimum(abs(front[at] - stored), abs(front[at - 1] - stored)) / stored
        # the map's centre is the VPL's shadow-ray end, a hair off its surface, not the VPL itself
        assert np.all(mismatch < 2e-4), (k, mismatch.max())


def test_contact_shadows_are_missing(tessellated: ml.Session) -> None:
    """The conclusion slide: ISMs lose contact shadows. Against `ir` the error is largest where the
    blocks stand on the floor and the walls meet it (the band right beside them), and the test measures
    it. (At 32 x 32 texels the points also dilate every occluder by up to a texel, so the ISM is darker
    than `ir` on the open floor too: the error at contacts is where both effects meet.)"""
    ism = tessellated.render("ism", **SIZE, **SAME).buffers["indirect"]
    ray = tessellated.render("ir", **SIZE, vpls=256, seed=3, gather_spp=1).buffers["indirect"]
    normal = tessellated.render("ism", **SIZE, **SAME).buffers["normal"]
    depth = tessellated.render("ism", **SIZE, **SAME).buffers["depth"][..., 0]
    floor = normal[..., 1] > 0.9
    # contact: floor pixels next to a pixel of a vertical face (a block or a wall) at nearly the same depth
    vertical = (np.abs(normal[..., 1]) < 0.1) & (depth > 0)
    near_vertical = np.zeros_like(floor)
    for dy in (-2, -1, 0, 1, 2):
        for dx in (-2, -1, 0, 1, 2):
            shifted = np.roll(np.roll(vertical, dy, 0), dx, 1)
            shifted_depth = np.roll(np.roll(depth, dy, 0), dx, 1)
            near_vertical |= shifted & (np.abs(shifted_depth - depth) < 0.03 * depth)
    contact = floor & near_vertical
    open_floor = floor & ~near_vertical
    assert contact.sum() > 20 and open_floor.sum() > 200
    error = np.abs(ism - ray).sum(axis=2) / np.maximum(ray.sum(axis=2), 1e-6)
    contact_error, open_error = float(error[contact].mean()), float(error[open_floor].mean())
    print(f"ISM against ir: {contact_error:.1%} at contacts, {open_error:.1%} on the open floor")
    assert contact_error > 1.3 * open_error


def test_stable_with_no_points(cornell: ml.Session) -> None:
    frame = cornell.render("ism", **SIZE, vpls=32, ism_points=0)
    assert frame.stats["nonfinite"] == 0
    assert frame.stats["points_splatted"] == 0
    assert frame.buffers["indirect"].mean() > 0.0  # empty maps: nothing occludes


def test_more_vpls_than_the_atlas_holds_is_a_clear_error(cornell: ml.Session) -> None:
    with pytest.raises(ml.ParameterError) as error:
        cornell.render("ism", width=8, height=8, vpls=1 << 20, shadow_map_res=1024, ism_points=1)
    assert error.value.field == "vpls"


def test_an_atlas_larger_than_a_storage_buffer_and_one_dispatch_splats(cornell: ml.Session) -> None:
    """Over 65535 maps of 32^2 texels: more rows than one dispatch may have (the splat takes several),
    and a 256 MiB atlas, over llvmpipe's 128 MiB storage buffers but within its 16384^2 textures (the
    points go into an image, as large as a texture may be)."""
    frame = cornell.render("ism", width=4, height=4, vpls=72000, ism_points=64)
    columns, tile = frame.buffer_info["ism_atlas"]["meta"]["columns"], frame.buffer_info["ism_atlas"]["meta"]["tile"]
    assert frame.stats["shadow_maps"] > 65535 and (columns * tile) ** 2 * 4 > 128 << 20
    assert frame.stats["points_splatted"] == frame.stats["shadow_maps"] * 64
    assert frame.stats["nonfinite"] == 0
    raw = frame.buffers["ism_atlas_raw"][..., 0]
    rows = raw.shape[0] // tile
    tiles = raw.reshape(rows, tile, columns, tile).transpose(0, 2, 1, 3).reshape(rows * columns, tile * tile)
    assert (tiles > 0).any(axis=1).sum() == frame.stats["shadow_maps"]  # every map got its points, the last too


def test_vpls_from_an_rsm() -> None:
    spot = ml.Session(str(SCENES / "cornell-spot.gltf"))
    frame = spot.render("ism", **SIZE, vpl_source="rsm", vpls=256, rsm_res=128)
    assert frame.stats["nonfinite"] == 0
    assert 150 <= frame.stats["vpl_count"] <= 300
    assert frame.buffers["indirect"].mean() > 0.0
    with pytest.raises(ml.ParameterError) as error:
        ml.Session(str(SCENES / "cornell-box.gltf")).render("ism", width=8, height=8, vpl_source="rsm")
    assert error.value.field == "vpl_source"


def test_points_buffer_shows_the_chosen_vpls_points(cornell: ml.Session) -> None:
    frame = cornell.render("ism", **SIZE, vpls=16, ism_points=100, ism_vpl=3)
    points = frame.buffers["ism_points"]
    assert len(points["x"]) == 100
    assert frame.buffer_info["ism_points"]["meta"]["vpl"] == 3
