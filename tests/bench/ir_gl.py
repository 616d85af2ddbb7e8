#!/usr/bin/env python3
"""`ir-gl` on the GL device (llvmpipe here): per-stage milliseconds, hemicube versus paraboloid
shadow-map generation, `ir-gl` versus `ir` at equal VPL count and at equal error, and the two caching
targets of the issue, all in one run on one machine:

  1. a `clamp` change re-renders >= 10x faster than a cold render of the same frame;
  2. a camera move re-renders >= 5x faster than cold (VPLs and shadow maps reused).

Each cold render is a fresh session. Errors are relMSE against a converged `pt` reference
(make_reference.py caches it under out/reference/). Written to out/bench/ir_gl/summary.json.

    .venv/bin/python tests/bench/ir_gl.py            # 512 x 384, 256 VPLs, cornell-box and cathedral
    .venv/bin/python tests/bench/ir_gl.py --quick    # 256 x 192, fewer repeats, no reference
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))
import make_reference  # noqa: E402

import manylights as ml  # noqa: E402


def relmse(image: np.ndarray, reference: np.ndarray) -> float:
    x, r = image.astype(np.float64), reference.astype(np.float64)
    return float(np.mean((x - r) ** 2 / (r**2 + 0.01)))


def timed(session: ml.Session, method: str, params: dict[str, Any]) -> tuple[float, ml.Frame]:
    start = time.perf_counter()
    frame = session.render(method, **params)
    return time.perf_counter() - start, frame


def stage_ms(frame: ml.Frame) -> dict[str, float]:
    return {name: round(s.get("ms", 0.0), 2) for name, s in frame.stats["stages"].items() if s["status"] == "ran"}


def best_of(repeats: int, run) -> tuple[float, Any]:
    best = None
    for _ in range(repeats):
        seconds, result = run()
        if best is None or seconds < best[0]:
            best = (seconds, result)
    return best


def caching(scene: Path, params: dict[str, Any], repeats: int) -> dict[str, Any]:
    """Cold render, then a clamp change and a camera move on a warm session, each best of `repeats`."""
    cold_s, cold = best_of(repeats, lambda: timed(ml.Session(str(scene)), "ir-gl", params))
    session = ml.Session(str(scene))
    session.render("ir-gl", **params)
    clamps = iter(np.linspace(0.05, 0.2, repeats))
    clamp_s, clamp_frame = best_of(repeats, lambda: timed(session, "ir-gl", {**params, "clamp": float(next(clamps))}))
    camera = session.scene_data()["camera"]
    steps = iter(range(1, repeats + 1))

    def moved() -> tuple[float, ml.Frame]:
        eye = list(camera["eye"])
        eye[0] += 0.002 * next(steps) * float(np.linalg.norm(np.subtract(camera["target"], camera["eye"])))
        view = {"eye": eye, "target": list(camera["target"]), "up": list(camera["up"]), "yfov_deg": camera["yfov_deg"]}
        return timed(session, "ir-gl", {**params, "camera": view})

    move_s, move_frame = best_of(repeats, moved)
    return {
        "cold_ms": round(cold_s * 1e3, 1),
        "cold_stages_ms": stage_ms(cold),
        "clamp_change_ms": round(clamp_s * 1e3, 1),
        "clamp_change_stages_ms": stage_ms(clamp_frame),
        "camera_move_ms": round(move_s * 1e3, 1),
        "camera_move_stages_ms": stage_ms(move_frame),
        "clamp_speedup": round(cold_s / clamp_s, 2),
        "camera_speedup": round(cold_s / move_s, 2),
    }


def shadow_map_generation(scene: Path, params: dict[str, Any], repeats: int) -> dict[str, Any]:
    out = {}
    for projection in ("hemicube", "paraboloid"):
        def run() -> tuple[float, ml.Frame]:
            frame = ml.Session(str(scene)).render("ir-gl", **{**params, "shadow_map": projection})
            stage = frame.stats["stages"]["shadow_maps"]
            return stage["ms"] / 1e3, frame

        seconds, frame = best_of(repeats, run)
        counts = frame.stats["stages"]["shadow_maps"]
        out[projection] = {"stage_ms": round(seconds * 1e3, 1), "gl_ms": round(counts["gl_ms"], 1),
                           "maps": counts["maps"], "renders": counts["renders"]}
    out["hemicube_over_paraboloid"] = round(out["hemicube"]["gl_ms"] / max(out["paraboloid"]["gl_ms"], 1e-9), 2)
    return out


def versus_ir(scene: str, params: dict[str, Any], reference: np.ndarray | None) -> dict[str, Any]:
    """Equal VPL count: the same VPLs, ray-traced versus shadow-mapped visibility, each cold."""
    path = make_reference.scene_path(scene)
    shared = {k: v for k, v in params.items() if k != "interleave"}  # ir has no interleaving
    ray_s, ray = timed(ml.Session(str(path)), "ir", {**shared, "gather_spp": 1})
    gl_s, gl = timed(ml.Session(str(path)), "ir-gl", params)
    out: dict[str, Any] = {"ir_ms": round(ray_s * 1e3, 1), "ir_gl_ms": round(gl_s * 1e3, 1),
                           "ir_over_ir_gl_time": round(ray_s / gl_s, 2)}
    if reference is not None:
        out["ir_relmse"] = relmse(np.asarray(ray.image), reference)
        out["ir_gl_relmse"] = relmse(np.asarray(gl.image), reference)
        # Equal error: the VPL count at which ir-gl's error is at most ir's, doubling from 1/8 of it.
        target = out["ir_relmse"]
        vpls = max(8, params["vpls"] // 8)
        while True:
            seconds, frame = timed(ml.Session(str(path)), "ir-gl", {**params, "vpls": vpls})
            error = relmse(np.asarray(frame.image), reference)
            if error <= target * 1.02 or vpls >= 8 * params["vpls"]:
                out["equal_error"] = {"ir_gl_vpls": vpls, "ir_gl_ms": round(seconds * 1e3, 1), "ir_gl_relmse": error,
                                      "ir_over_ir_gl_time": round(ray_s / seconds, 2)}
                break
            vpls *= 2
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "bench" / "ir_gl")
    args = parser.parse_args()
    width, height = (256, 192) if args.quick else (512, 384)
    repeats = 1 if args.quick else 3
    base = {"width": width, "height": height, "vpls": 256, "light_vpls": True, "interleave": 1}
    report: dict[str, Any] = {"machine": platform.node(), "size": [width, height], "params": base, "scenes": {}}
    device = ml.Session(str(make_reference.scene_path("cornell-box"))).render("ir-gl", **{"width": 8, "height": 8})
    report["gl"] = device.stats["gl"]
    for scene in ("cornell-box", "cathedral"):
        path = make_reference.scene_path(scene)
        reference = None
        if not args.quick and scene == "cornell-box":
            reference = make_reference.reference(scene, width, height, 1024)
        entry = {
            "caching": caching(path, base, repeats),
            "shadow_map_generation_256_vpls": shadow_map_generation(path, base, repeats),
            "versus_ir": versus_ir(scene, base, reference),
        }
        report["scenes"][scene] = entry
        print(json.dumps({scene: entry}, indent=1), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.json").write_text(json.dumps(report, indent=1))
    print(f"ir_gl: wrote {args.out / 'summary.json'}")


if __name__ == "__main__":
    main()
