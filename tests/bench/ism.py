#!/usr/bin/env python3
"""`ism` on the GL device (llvmpipe here): depth-map generation for 1024 VPLs on cathedral, imperfect
(points + pull-push) against classic paraboloid maps of the same VPLs, in one run; and the frame time
at 512 x 384 (cold: VPLs, points, maps, G-buffer, gather; and with the maps reused, a camera move).
Targets: ISM depth maps >= 10x faster than classic ones at 1024 VPLs; >= 5 fps at 512 x 384.
Written to out/bench/ism/summary.json.

    .venv/bin/python tests/bench/ism.py            # cathedral, 1024 VPLs, 512 x 384
    .venv/bin/python tests/bench/ism.py --quick    # 256 VPLs, 256 x 192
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


def timed(session: ml.Session, params: dict[str, Any]) -> tuple[float, ml.Frame]:
    start = time.perf_counter()
    frame = session.render("ism", **params)
    return time.perf_counter() - start, frame


def stage_ms(frame: ml.Frame) -> dict[str, float]:
    return {n: round(s.get("ms", 0.0), 2) for n, s in frame.stats["stages"].items() if s["status"] == "ran"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "bench" / "ism")
    args = parser.parse_args()
    vpls, (width, height) = (256, (256, 192)) if args.quick else (1024, (512, 384))
    path = make_reference.scene_path("cathedral")
    params = {"width": width, "height": height, "vpls": vpls, "interleave": 4}
    report: dict[str, Any] = {"machine": platform.node(), "scene": "cathedral", "params": params}

    maps = {}
    for imperfect in (True, False):
        seconds, frame = timed(ml.Session(str(path)), {**params, "imperfect": imperfect})
        stage = frame.stats["stages"]["shadow_maps"]
        maps["imperfect" if imperfect else "classic"] = {
            "stage_ms": round(stage["ms"], 1), "gl_ms": round(stage["gl_ms"], 1),
            "pull_push_ms": round(stage.get("pull_push_ms", 0.0), 1), "maps": stage["maps"],
            "points_splatted": stage["points"], "frame_ms": round(seconds * 1e3, 1), "stages_ms": stage_ms(frame)}
    maps["classic_over_imperfect_gl"] = round(maps["classic"]["gl_ms"] / max(maps["imperfect"]["gl_ms"], 1e-9), 1)
    maps["classic_over_imperfect_stage"] = round(maps["classic"]["stage_ms"] / max(maps["imperfect"]["stage_ms"], 1e-9), 1)
    maps["meets_10x"] = maps["classic_over_imperfect_stage"] >= 10.0
    report["depth_maps"] = maps

    session = ml.Session(str(path))
    cold_s, cold = timed(session, params)
    camera = session.scene_data()["camera"]
    warm = []
    for k in range(1 if args.quick else 3):
        eye = list(camera["eye"])
        eye[0] += 0.001 * (k + 1) * float(np.linalg.norm(np.subtract(camera["target"], camera["eye"])))
        view = {"eye": eye, "target": list(camera["target"]), "up": list(camera["up"]), "yfov_deg": camera["yfov_deg"]}
        warm.append(timed(session, {**params, "camera": view}))
    warm_s, warm_frame = min(warm, key=lambda r: r[0])
    report["frame"] = {"cold_ms": round(cold_s * 1e3, 1), "cold_fps": round(1 / cold_s, 2),
                       "cold_stages_ms": stage_ms(cold), "maps_reused_ms": round(warm_s * 1e3, 1),
                       "maps_reused_fps": round(1 / warm_s, 2), "maps_reused_stages_ms": stage_ms(warm_frame),
                       "meets_5_fps_cold": 1 / cold_s >= 5.0, "meets_5_fps_maps_reused": 1 / warm_s >= 5.0}
    print(json.dumps(report, indent=1))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.json").write_text(json.dumps(report, indent=1))
    print(f"ism: wrote {args.out / 'summary.json'}")


if __name__ == "__main__":
    main()
