#!/usr/bin/env python3
"""`rsm` on the GL device (llvmpipe here): frames per second at 512 x 384 on cornell-spot and cathedral,
cold (a new light: the RSM, the G-buffer and the gather) and with the RSM reused (a camera move), the
time per stage, and the ratio to `ir-gl` at equal error: relMSE against a converged `pt` reference (the
full image a user sees; rsm's one unoccluded bounce is part of its error). Target: >= 10 fps on this 2-core machine (the paper: 5 fps with 400 VPLs on a 2005 GPU).
Written to out/bench/rsm/summary.json.

    .venv/bin/python tests/bench/rsm.py            # 512 x 384
    .venv/bin/python tests/bench/rsm.py --quick    # 256 x 192, no reference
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

TARGET_FPS = 10.0


def relmse(image: np.ndarray, reference: np.ndarray) -> float:
    x, r = image.astype(np.float64), reference.astype(np.float64)
    return float(np.mean((x - r) ** 2 / (r**2 + 0.01)))


def timed(session: ml.Session, method: str, params: dict[str, Any]) -> tuple[float, ml.Frame]:
    start = time.perf_counter()
    frame = session.render(method, **params)
    return time.perf_counter() - start, frame


def best(repeats: int, run) -> tuple[float, ml.Frame]:
    results = [run(k) for k in range(repeats)]
    return min(results, key=lambda r: r[0])


def stage_ms(frame: ml.Frame) -> dict[str, float]:
    return {n: round(s.get("ms", 0.0), 2) for n, s in frame.stats["stages"].items() if s["status"] == "ran"}


def measure(scene: str, params: dict[str, Any], repeats: int, reference: np.ndarray | None) -> dict[str, Any]:
    path = make_reference.scene_path(scene)
    cold_s, cold = best(repeats, lambda k: timed(ml.Session(str(path)), "rsm", params))
    session = ml.Session(str(path))
    session.render("rsm", **params)
    camera = session.scene_data()["camera"]

    def moved(k: int) -> tuple[float, ml.Frame]:
        eye = list(camera["eye"])
        eye[0] += 0.001 * (k + 1) * float(np.linalg.norm(np.subtract(camera["target"], camera["eye"])))
        view = {"eye": eye, "target": list(camera["target"]), "up": list(camera["up"]), "yfov_deg": camera["yfov_deg"]}
        return timed(session, "rsm", {**params, "camera": view})

    warm_s, warm = best(repeats, moved)
    out: dict[str, Any] = {
        "cold_fps": round(1.0 / cold_s, 2), "cold_ms": round(cold_s * 1e3, 1), "cold_stages_ms": stage_ms(cold),
        "rsm_reused_fps": round(1.0 / warm_s, 2), "rsm_reused_ms": round(warm_s * 1e3, 1),
        "rsm_reused_stages_ms": stage_ms(warm), "recomputed_pixels": cold.stats["recomputed_pixels"],
        "meets_10_fps_cold": 1.0 / cold_s >= TARGET_FPS, "meets_10_fps_rsm_reused": 1.0 / warm_s >= TARGET_FPS,
    }
    if reference is not None:
        error = relmse(np.asarray(cold.image), reference)
        out["rsm_relmse"] = error
        # ir-gl at equal error: the fewest VPLs (doubling) whose image is at least as close
        base = {"width": params["width"], "height": params["height"], "light_vpls": True}
        for vpls in (16, 32, 64, 128, 256, 512, 1024):
            seconds, frame = timed(ml.Session(str(path)), "ir-gl", {**base, "vpls": vpls})
            e = relmse(np.asarray(frame.image), reference)
            if e <= error or vpls == 1024:
                out["ir_gl_equal_error"] = {"vpls": vpls, "relmse": e, "ms": round(seconds * 1e3, 1),
                                            "ir_gl_over_rsm_time": round(seconds / cold_s, 2), "reached": e <= error}
                break
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "bench" / "rsm")
    args = parser.parse_args()
    width, height = (256, 192) if args.quick else (512, 384)
    repeats = 1 if args.quick else 3
    params = {"width": width, "height": height}  # the method's defaults: 400 samples, 512^2 map, subsample 4
    report: dict[str, Any] = {"machine": platform.node(), "size": [width, height], "params": params, "scenes": {}}
    for scene in ("cornell-spot", "cathedral"):
        reference = None
        if not args.quick and scene == "cornell-spot":
            reference = make_reference.reference(scene, width, height, 1024)
        report["scenes"][scene] = measure(scene, params, repeats, reference)
        print(json.dumps({scene: report["scenes"][scene]}, indent=1), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.json").write_text(json.dumps(report, indent=1))
    print(f"rsm: wrote {args.out / 'summary.json'}")


if __name__ == "__main__":
    main()
