#!/usr/bin/env python3
"""A `pt` reference split over two local Ray workers against one worker doing the same samples
(manylights.distributed; DESIGN.md / issue 10 target: two workers take <= 0.6x the time on 2 cores).

Both pools live in one local Ray instance and take turns (A B B A ...), so that the machine's other
load falls on both alike; each worker renders with one thread, and each pool renders the reference
once before the timed calls (its workers load the scene and build the BVH). For scale, the same
samples in this process with 1 and with 2 threads. Reported: every timed call, the median and the
best of each, their ratios, and whether the merged images equal the single render (to float
rounding) and each other (bit for bit: the same sample ranges).

`cores_used` (the CPU time the workers got over the wall time) tells a busy machine from a slow
pool: two workers need two free cores to finish in half the time, and on a machine shared with
others (whose processes the kernel's autogroup scheduling gives their share) they may get one.

Writes out/bench/ray_reference/summary.json.

    .venv/bin/python tests/bench/ray_reference.py [--quick] [--scene cornell-box] [--size 128] [--spp 256]
                                                  [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "out" / "bench" / "ray_reference"
sys.path.insert(0, str(Path(__file__).resolve().parent))
import make_reference  # noqa: E402

TARGET_RATIO = 0.6
RTOL = 4 * 2.0**-24  # float rounding of the merged means (tests/python/test_distributed.py)


def timed(fn: Any) -> tuple[float, Any]:
    start = time.perf_counter()
    result = fn()
    return time.perf_counter() - start, result


def summary(times: list[float]) -> dict[str, Any]:
    return {"times_s": [round(t, 4) for t in times], "median_s": round(statistics.median(times), 4),
            "best_s": round(min(times), 4)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a short run (smaller image, fewer samples and repeats)")
    ap.add_argument("--scene", default="cornell-box")
    ap.add_argument("--size", type=int)
    ap.add_argument("--spp", type=int)
    ap.add_argument("--chunk-spp", type=int, help="samples per job (default: spp / 16)")
    ap.add_argument("--repeats", type=int)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    size = args.size or (96 if args.quick else 128)
    spp = args.spp or (64 if args.quick else 256)
    repeats = args.repeats or (2 if args.quick else 5)

    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import manylights as ml
    import ray
    from manylights.distributed import RayWorkers

    scene = make_reference.scene_path(args.scene)
    load_before = os.getloadavg()  # others' work on a shared machine shows here, and in cores_used
    params = {"width": size, "height": size, "seed": 1000, "max_depth": 8}
    # 3 CPUs in Ray's books, so that both pools exist at once; they never render at the same time,
    # so no more than 2 threads run: the machine's 2 cores.
    start = time.perf_counter()
    ray.init(address="local", num_cpus=3, include_dashboard=False, object_store_memory=128 << 20,
             logging_level=logging.WARNING, log_to_driver=False)
    one, two = RayWorkers(1), RayWorkers(2)
    startup_s = time.perf_counter() - start
    try:
        pools = {"one_worker": one, "two_workers": two}
        images: dict[str, np.ndarray] = {}
        warm: dict[str, float] = {}
        identical = True
        for name, pool in pools.items():  # scene load and BVH build on each worker, not timed
            warm[name], ref = timed(lambda pool=pool: pool.reference(scene, spp=spp, chunk_spp=args.chunk_spp,
                                                                     **params))
            images[name] = ref.image
        times: dict[str, list[float]] = {name: [] for name in pools}
        cpu: dict[str, list[float]] = {name: [] for name in pools}  # CPU time the workers got for the renders
        cores: dict[str, list[float]] = {name: [] for name in pools}  # ... over the wall time
        order = ["one_worker", "two_workers"]
        for r in range(repeats):
            # a seed of its own per repeat: a worker's session would answer a repeated render from its cache
            seeded = {**params, "seed": params["seed"] + 1 + r}
            seen = []
            for name in order if r % 2 == 0 else order[::-1]:
                seconds, ref = timed(lambda name=name, seeded=seeded: pools[name].reference(
                    scene, spp=spp, chunk_spp=args.chunk_spp, **seeded))
                seen.append(ref.image)
                times[name].append(seconds)
                cpu[name].append(ref.stats()["worker_cpu_seconds"])
                cores[name].append(cpu[name][-1] / seconds)
                print(f"ray_reference: {name:12s} {seconds:7.3f} s, {cores[name][-1]:.2f} cores", file=sys.stderr,
                      flush=True)
            identical = identical and np.array_equal(seen[0], seen[1])
        passes = len(ref.passes)
    finally:
        one.close()
        two.close()
        ray.shutdown()

    session = ml.Session(str(scene))
    session.render("pt", width=8, height=8, spp=1)  # the BVH, not timed
    single = np.asarray(session.render("pt", spp=spp, **params).image)  # the warm-up's samples, in one render
    local: dict[str, list[float]] = {"threads_1": [], "threads_2": []}
    for r in range(max(1, repeats // 2)):
        for threads in (1, 2):
            seeded = {**params, "seed": params["seed"] + 100 + 2 * r + threads, "threads": threads}  # uncached
            local[f"threads_{threads}"].append(timed(lambda seeded=seeded: session.render("pt", spp=spp, **seeded))[0])

    one_s, two_s = times["one_worker"], times["two_workers"]
    ratios = [b / a for a, b in zip(one_s, two_s, strict=True)]
    ratio_median = statistics.median(two_s) / statistics.median(one_s)
    ratio_best = min(two_s) / min(one_s)
    exact = bool(np.allclose(images["two_workers"], single, rtol=RTOL, atol=0.0))
    report = {
        "scene": args.scene, "size": size, "spp": spp, "passes": passes, "repeats": repeats,
        "quick": args.quick, "cpus": os.cpu_count(), "machine": platform.machine(),
        "load_average_before": load_before, "load_average_after": os.getloadavg(),
        "ray_start_s": round(startup_s, 3),
        "warm_up_s": {k: round(v, 3) for k, v in warm.items()},
        **{name: {**summary(times[name]), "cpu_s": [round(c, 3) for c in cpu[name]],
                  "cores_used": [round(c, 3) for c in cores[name]]} for name in pools},
        # the CPU time of the same samples on two workers over that on one: the cost of splitting them
        "cpu_two_over_one": round(statistics.median(cpu["two_workers"]) / statistics.median(cpu["one_worker"]), 4),
        "in_process": {k: summary(v) for k, v in local.items()},
        "ratio_two_over_one": {"median": round(ratio_median, 4), "best": round(ratio_best, 4),
                               "per_repeat": [round(x, 4) for x in ratios]},
        "target_ratio": TARGET_RATIO, "meets_target": ratio_median <= TARGET_RATIO,
        "merged_equals_single_render": exact,
        "one_and_two_workers_bit_identical": bool(identical and np.array_equal(images["one_worker"],
                                                                               images["two_workers"])),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.json").write_text(json.dumps(report, indent=1))
    print(f"ray_reference: {args.scene} {size}x{size}, {spp} spp in {passes} passes: one worker "
          f"{statistics.median(one_s):.3f} s, two workers {statistics.median(two_s):.3f} s (median), ratio "
          f"{ratio_median:.3f} (best {ratio_best:.3f}; target <= {TARGET_RATIO}); in process 1 thread "
          f"{statistics.median(local['threads_1']):.3f} s, 2 threads {statistics.median(local['threads_2']):.3f} s; "
          f"merged == single render: {exact} -> {args.out / 'summary.json'}")
    return 0 if exact else 1


if __name__ == "__main__":
    sys.exit(main())
