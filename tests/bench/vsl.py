#!/usr/bin/env python3
"""Virtual spherical lights (issue 25; Hasan, Krivanek, Walter, Bala 2009) against the VPLs they
replace, at equal time, on the glossy scene where VPLs fail: cornell-glossy at 256 x 256 against a
converged `pt` reference (make_reference.py, cached under out/reference/).

Configurations, measured side by side in one run, taking turns (run 1 of every configuration, then
run 2, ...), each render cold (a fresh session: every stage counts):
  - `ir` with `vsl=true`, `clamp_mode=none` (the VSLs need no clamp);
  - `ir` unclamped (the same VPLs as points);
  - `ir` clamped, every clamp mode at a sweep of c, each mode's best c taken at each time.
Each configuration is a sweep of the VPL count (the direct light's samples grow with it), one
render per count: a single-frame render's (time, error) points, read at 1 s and 5 s by log-log
interpolation (_benchlib.Curve.at). A VSL's radius follows the density of the VPLs it is made
from, so a VSL render is a full render at its VPL count, never a prefix of a larger one.

Targets at 1 s and 5 s: VSL relMSE below `ir` unclamped and below each clamp mode's best; the VSL
image's mean within 2% of the reference's (the clamped modes' means beside it). With --runs 3 (the
default) every figure is the median of three runs with their min and max.

    .venv/bin/python tests/bench/vsl.py                 # 256 x 256: ~40 min on 2 cores, + the reference once
    .venv/bin/python tests/bench/vsl.py --size 128 --reference-spp 2048   # ~15 min on 2 cores
    .venv/bin/python tests/bench/vsl.py --runs 1 --quick

Written to out/bench/vsl/summary.json.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))
import make_reference  # noqa: E402
from _benchlib import Curve, error_point, finite_or_none, machine, spread  # noqa: E402

TIMES = (1.0, 5.0)
MEAN_TARGET = 0.02
# the receivers of a pixel share the VPLs (split_vpls): one receiver's cost, antialiased
BASE = {"gather_spp": 4, "split_vpls": True}
# c per clamp mode, a decade or two around where each mode starts to bite on this scene. The
# distance and geometry clamps are scene-relative (clamp_units=scene, the default): distance c is a
# fraction of the scene's bounding-box diagonal D (0.96 m here), geometry c bounds G by c / D^2;
# brdf (1/sr) and contribution (radiance) have no length. The sweeps are centred on the best c of
# earlier runs at 128 x 128 (distance 0.12 and geometry 10 were the strongest clamps of sweeps
# 0.02-0.12 and 10-160, contribution 0.003 inside 3e-4-0.01); with these, distance's best was
# again its strongest, 0.3 (at 1 s and 5 s), geometry's 2.5-10 and brdf's 0.3-3: the next run
# should reach further. A mode whose best c is at an end of its sweep is flagged (best_c_at_edge):
# its best may lie beyond. After the VSL gather got cheaper (issue 25: its renders have more VPLs at
# equal time), contribution's best was 0.01, its sweep's end: the sweeps reach one step further
# (distance 0.6, geometry 1, contribution 0.03).
CLAMPS: dict[str, list[float]] = {
    "distance": [0.05, 0.12, 0.3, 0.6],
    "geometry": [1.0, 2.5, 10.0, 40.0],
    "brdf": [0.3, 1.0, 3.0],
    "contribution": [0.001, 0.003, 0.01, 0.03],
}


def configs(vsl_extra: list[tuple[str, dict[str, Any]]] = ()) -> list[tuple[str, dict[str, Any]]]:
    out = [("vsl", {"clamp_mode": "none", "vsl": True}), *vsl_extra, ("ir unclamped", {"clamp_mode": "none"})]
    for mode, values in CLAMPS.items():
        out += [(f"ir {mode} c={c:g}", {"clamp_mode": mode, "clamp": c}) for c in values]
    return out


def extra_vsl(text: str) -> list[tuple[str, dict[str, Any]]]:
    """--vsl 'vsl_radius_scale=0.5,vsl_samples=2;vsl_k=20': further VSL rows beside the default's."""
    out = []
    for item in filter(None, (x.strip() for x in text.split(";"))):
        params: dict[str, Any] = {}
        for kv in item.split(","):
            k, v = kv.split("=")
            params[k.strip()] = float(v) if "." in v else int(v)
        out.append((f"vsl {item}", {"clamp_mode": "none", "vsl": True, **params}))
    return out


def sweep(scene: Path, size: int, label: str, params: dict[str, Any], reference: np.ndarray, seed: int,
          budget: float, counts: list[int]) -> Curve:
    """One cold render per VPL count, until a render passes `budget` seconds."""
    import manylights as ml

    curve = Curve(label, "ir", {**BASE, **params}, budget, kind="sweep", sweep_param="vpls")
    for n in counts:
        session = ml.Session(str(scene))
        frame = session.render("ir", width=size, height=size, seed=seed, vpls=n, spp=max(4, n // 16), **BASE,
                               **params)
        t = float(frame.stats["time_s"])
        image = np.array(frame.image, dtype=np.float64)
        point = error_point(t, image, reference, frame.stats, with_flip=False)
        point["vpls"] = float(n)
        point["mean_ratio"] = float(image.mean() / reference.mean())
        curve.points.append(point)
        if t > budget:
            break
    return curve


def at(curve: Curve, metric: str, t: float) -> float:
    """The metric at time t; a sweep whose first render already took longer than t has none."""
    return curve.at(metric, t)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--reference-spp", type=int, default=4096)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="64x64, 512-spp reference, one run")
    parser.add_argument("--vsl", default="", help="further VSL rows: 'param=value,...;param=value' (their "
                        "ratios to each clamp mode are reported too; the targets are the default's)")
    parser.add_argument("--modes", default=",".join(CLAMPS), help="the clamp modes to sweep")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "bench" / "vsl")
    args = parser.parse_args()
    for mode in [m for m in CLAMPS if m not in args.modes.split(",")]:
        del CLAMPS[mode]
    vsl_rows = extra_vsl(args.vsl)
    size, ref_spp, runs = args.size, args.reference_spp, args.runs
    if args.quick:
        size, ref_spp, runs = 64, 512, 1
    scene_name = "cornell-glossy"
    scene = make_reference.scene_path(scene_name)
    reference = make_reference.reference(scene_name, size, size, ref_spp).astype(np.float64)
    budget = max(TIMES) * 1.25
    # VPL counts doubling from 32: at 256 x 256 a few hundred VPLs take about a second here
    counts = [32 * 2**k for k in range(12)]

    started = time.perf_counter()
    curves: dict[str, list[Curve]] = {label: [] for label, _ in configs(vsl_rows)}
    for run in range(runs):
        for label, params in configs(vsl_rows):
            print(f"vsl bench: run {run + 1}/{runs}: {label} ...", file=sys.stderr, flush=True)
            curves[label].append(sweep(scene, size, label, params, reference, 1 + run, budget, counts))

    # per run and time: each clamp mode's best c (lowest relMSE at that time)
    table: dict[str, Any] = {}
    for t in TIMES:
        key = f"{t:g}s"
        rows: dict[str, Any] = {}
        vsl_labels = ["vsl", *(label for label, _ in vsl_rows)]
        per_run: dict[str, list[float]] = {label: [] for label in [*vsl_labels, "ir unclamped"]}
        means: dict[str, list[float]] = {label: [] for label in [*vsl_labels, "ir unclamped"]}
        best_c: dict[str, list[float]] = {}
        for mode in CLAMPS:
            per_run[f"ir {mode} (best c)"] = []
            means[f"ir {mode} (best c)"] = []
            best_c[mode] = []
        for r in range(runs):
            for label in (*vsl_labels, "ir unclamped"):
                per_run[label].append(at(curves[label][r], "relmse", t))
                means[label].append(at(curves[label][r], "mean_ratio", t))
            for mode, values in CLAMPS.items():
                options = [(at(curves[f"ir {mode} c={c:g}"][r], "relmse", t), c) for c in values]
                options = [o for o in options if math.isfinite(o[0])]
                if not options:
                    per_run[f"ir {mode} (best c)"].append(float("nan"))
                    means[f"ir {mode} (best c)"].append(float("nan"))
                    continue
                err, c = min(options)
                per_run[f"ir {mode} (best c)"].append(err)
                means[f"ir {mode} (best c)"].append(at(curves[f"ir {mode} c={c:g}"][r], "mean_ratio", t))
                best_c[mode].append(c)
        for label in per_run:
            rows[label] = {"relmse": spread(per_run[label]), "mean_over_reference": spread(means[label])}
        for mode, values in CLAMPS.items():
            rows[f"ir {mode} (best c)"]["best_c"] = best_c[mode]
            rows[f"ir {mode} (best c)"]["best_c_at_edge"] = any(c in (values[0], values[-1]) for c in best_c[mode])
        targets = {}
        for name in vsl_labels:
            vsl = per_run[name]
            prefix = name.replace(" ", "_")
            for label in per_run:
                if label in vsl_labels:
                    continue
                ratios = [a / b for a, b in zip(vsl, per_run[label]) if math.isfinite(a) and math.isfinite(b) and b > 0]
                targets[f"{prefix}_over_{label.replace(' ', '_')}"] = {
                    **spread(ratios), "met": bool(ratios) and all(x < 1.0 for x in ratios)}
            mean_err = [abs(m - 1.0) for m in means[name] if math.isfinite(m)]
            targets[f"{prefix}_mean_within_2pct"] = {**spread(mean_err),
                                                    "met": bool(mean_err) and max(mean_err) <= MEAN_TARGET}
        table[key] = {"rows": rows, "targets": targets}

    summary = {
        "scene": scene_name, "size": size, "reference_spp": ref_spp, "runs": runs, "times_s": list(TIMES),
        "base_params": BASE, "clamps": CLAMPS, "machine": machine(),
        "equal_time": table,
        "curves": {label: [c.to_json() for c in cs] for label, cs in curves.items()},
        "bench_seconds": time.perf_counter() - started,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.json").write_text(json.dumps(finite_or_none(summary), indent=1))

    print(f"\n{scene_name} {size}x{size}, pt reference {ref_spp} spp, {runs} run(s): median [min, max]")
    for key, entry in table.items():
        print(f"\nat {key}:")
        print(f"  {'':28s}{'relMSE':>34s}{'mean / reference':>30s}")
        for label, row in entry["rows"].items():
            r, m = row["relmse"], row["mean_over_reference"]
            extra = f"  c = {row['best_c']}" if "best_c" in row else ""
            extra += " (at the sweep's end)" if row.get("best_c_at_edge") else ""
            print(f"  {label:28s}{r['median']:12.3e} [{r['min']:.3e}, {r['max']:.3e}]"
                  f"{m['median']:12.4f} [{m['min']:.4f}, {m['max']:.4f}]{extra}")
        for name, tgt in entry["targets"].items():
            print(f"  {name:40s} {tgt['median']:.3f} [{tgt['min']:.3f}, {tgt['max']:.3f}]  "
                  f"{'met' if tgt['met'] else 'NOT met'}")
    print(f"\nresults in {args.out / 'summary.json'}")


if __name__ == "__main__":
    main()
