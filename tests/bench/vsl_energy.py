#!/usr/bin/env python3
"""Where the energy of virtual spherical lights goes (issue 25, target "mean within 2%"), measured on
cornell-glossy against the converged `pt` reference, by region (the gold block, the glossy floor,
the white block, the walls and ceiling):

  - `ir` unclamped against the reference: the estimator's own bias apart from VSLs (max_depth, the
    VPL count, the direct light's samples), with the bench's settings (tests/bench/vsl.py);
  - `ir` with `vsl` against the unclamped VPL image of the same VPLs (the vpls stage is reused):
    what the spheres lose (1 - mean(missing_energy) / mean(unclamped)), as a function of
    `vsl_radius_scale` (k = 10) and of `vsl_k` (scale 1);
  - the same VSL images against the reference.

Every figure is the median over --seeds seeds (their min and max beside it). The ratios are of
mean luminance over a region's pixels.

    .venv/bin/python tests/bench/vsl_energy.py                  # 64 x 64, 3 seeds: a few minutes on 2 cores
    .venv/bin/python tests/bench/vsl_energy.py --counts 256 --scales 0.5,1

Written to out/bench/vsl/energy.json.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))
import make_reference  # noqa: E402
from _benchlib import finite_or_none, machine, spread  # noqa: E402

BASE = {"gather_spp": 4, "split_vpls": True, "clamp_mode": "none"}  # as tests/bench/vsl.py


def lum(image: np.ndarray) -> np.ndarray:
    return np.asarray(image, dtype=np.float64)[..., :3] @ np.array([0.2126, 0.7152, 0.0722])


def regions(frame: Any) -> dict[str, np.ndarray]:
    """Pixel masks from the G-buffer's albedo (kd + ks) and normal: gold (a metal, blue channel
    0.34), the floor (facing up, kd 0.725 + the dielectric's 0.04), the white block (kd 0.8),
    the rest (the walls and the ceiling, the light)."""
    albedo = np.asarray(frame.buffers["albedo"], dtype=np.float64)
    normal = np.asarray(frame.buffers["normal"], dtype=np.float64)
    gold = (albedo[..., 0] > 0.9) & (albedo[..., 2] < 0.5)
    up = normal[..., 1] > 0.99
    floor = up & ~gold & (albedo[..., 0] > 0.7) & (albedo[..., 0] < 0.79)
    block = ~gold & ~floor & (albedo[..., 0] > 0.79) & (albedo[..., 0] < 0.9) & (np.abs(albedo[..., 0] - albedo[..., 2]) < 0.01)
    rest = ~(gold | floor | block)
    return {"all": np.ones_like(gold), "gold": gold, "floor": floor, "white block": block, "walls": rest}


def ratios(a: np.ndarray, b: np.ndarray, masks: dict[str, np.ndarray]) -> dict[str, float]:
    return {name: float(a[m].mean() / b[m].mean()) if m.any() and b[m].mean() > 0 else float("nan")
            for name, m in masks.items()}


def main() -> None:
    import manylights as ml

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--size", type=int, default=64)
    parser.add_argument("--reference-spp", type=int, default=512)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--counts", default="64,256,1024", help="VPL counts")
    parser.add_argument("--scales", default="0.25,0.5,1,2", help="vsl_radius_scale values (vsl_k 10)")
    parser.add_argument("--ks", default="5,20", help="vsl_k values (vsl_radius_scale 1)")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "bench" / "vsl")
    args = parser.parse_args()
    counts = [int(x) for x in args.counts.split(",")]
    scales = [float(x) for x in args.scales.split(",")]
    ks = [int(x) for x in args.ks.split(",") if x]
    scene_name = "cornell-glossy"
    scene = make_reference.scene_path(scene_name)
    ref = lum(make_reference.reference(scene_name, args.size, args.size, args.reference_spp))

    configs = [(f"vsl scale {s:g}", {"vsl": True, "vsl_radius_scale": s}) for s in scales]
    configs += [(f"vsl k {k}", {"vsl": True, "vsl_k": k}) for k in ks]
    raw: dict[str, dict[str, dict[str, list[float]]]] = {}

    def add(n: int, label: str, kind: str, values: dict[str, float]) -> None:
        entry = raw.setdefault(f"{n} vpls", {}).setdefault(label, {})
        for region, v in values.items():
            entry.setdefault(f"{kind} {region}", []).append(v)

    for n in counts:
        for seed in range(1, args.seeds + 1):
            print(f"vsl energy: {n} VPLs, seed {seed}", file=sys.stderr, flush=True)
            session = ml.Session(str(scene))
            common = dict(width=args.size, height=args.size, seed=seed, vpls=n, spp=max(4, n // 16), **BASE)
            vpl = session.render("ir", **common)
            masks = regions(vpl)
            vpl_image, vpl_indirect = lum(vpl.image), lum(vpl.buffers["indirect"])
            add(n, "ir unclamped", "over reference", ratios(vpl_image, ref, masks))
            add(n, "ir unclamped", "indirect share", ratios(vpl_indirect, vpl_image, masks))
            for label, params in configs:
                f = session.render("ir", **common, **params)
                add(n, label, "over reference", ratios(lum(f.image), ref, masks))
                add(n, label, "over unclamped (same VPLs)", ratios(lum(f.image), vpl_image, masks))
                add(n, label, "indirect over unclamped indirect", ratios(lum(f.buffers["indirect"]), vpl_indirect, masks))
                v = f.buffers["vpls"]
                add(n, label, "mean radius", {"all": float(np.asarray(v["radius"])[np.asarray(v["bounce"]) > 0].mean())})

    table = {n: {label: {key: spread(vals) for key, vals in entry.items()} for label, entry in by.items()}
             for n, by in raw.items()}
    summary = {"scene": scene_name, "size": args.size, "reference_spp": args.reference_spp, "seeds": args.seeds,
               "base_params": BASE, "machine": machine(), "table": table}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "energy.json").write_text(json.dumps(finite_or_none(summary), indent=1))

    names = list(regions_names := ["all", "gold", "floor", "white block", "walls"])
    print(f"\n{scene_name} {args.size}x{args.size}, pt {args.reference_spp} spp, median of {args.seeds} seeds")
    for n, by in table.items():
        print(f"\n{n}: mean luminance ratio ({' / '.join(regions_names)})")
        for label, entry in by.items():
            for kind in ("over reference", "over unclamped (same VPLs)"):
                cells = [entry.get(f"{kind} {r}", {}).get("median", float("nan")) for r in names]
                if all(np.isnan(cells)):
                    continue
                radius = entry.get("mean radius all", {}).get("median")
                extra = f"  r = {radius:.3f}" if radius is not None and kind == "over reference" else ""
                print(f"  {label:18s} {kind:27s} " + " ".join(f"{c:7.4f}" for c in cells) + extra)
    print(f"\nresults in {args.out / 'energy.json'}")


if __name__ == "__main__":
    main()
