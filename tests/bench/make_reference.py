#!/usr/bin/env python3
"""A converged `pt` reference of a scene, as EXR, cached under out/reference/ (gitignored).

    .venv/bin/python tests/bench/make_reference.py [--scene cornell-box] [--size 256] [--spp 4096]
                                                   [--workers N] [--ray-address HOST:PORT]

With --workers or --ray-address the samples are rendered on Ray workers (manylights.distributed:
local ones, or a cluster's) and merged; the image equals the single render to float rounding.

The file name holds everything the image depends on (scene, size, samples, max depth, seed), so
a cached file is reused only for the same reference; --force renders it again. The renderer is
deterministic for a seed: the same command always gives the same file.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
REFERENCE_DIR = ROOT / "out" / "reference"


def scene_path(scene: str) -> Path:
    for suffix in (".gltf", ".glb"):
        p = ROOT / "scenes" / f"{scene}{suffix}"
        if p.exists():
            return p
    raise SystemExit(f"make_reference: no scene {scene!r} in scenes/")


def reference_path(scene: str, width: int, height: int, spp: int, max_depth: int, seed: int) -> Path:
    return REFERENCE_DIR / f"{scene}-{width}x{height}-pt-spp{spp}-depth{max_depth}-seed{seed}.exr"


def reference(scene: str, width: int, height: int, spp: int, max_depth: int = 8, seed: int = 1000,
              force: bool = False, verbose: bool = True, workers: int | None = None,
              ray_address: str | None = None) -> np.ndarray:
    """The reference image (H, W, 3) float32, rendered and written unless already cached; on Ray
    workers when `workers` or `ray_address` is given."""
    import manylights as ml

    path = reference_path(scene, width, height, spp, max_depth, seed)
    if path.exists() and not force:
        return np.asarray(ml.read_exr(str(path)), dtype=np.float32)[..., :3]
    path.parent.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    if verbose:
        print(f"make_reference: rendering {path.name} ...", file=sys.stderr, flush=True)
    params = {"width": width, "height": height, "max_depth": max_depth, "seed": seed}
    if workers or ray_address:
        from manylights.distributed import render_reference

        ref = render_reference(scene_path(scene), spp=spp, workers=workers, address=ray_address, **params)
        image, workers = ref.image, ref.stats()["workers"]
    else:
        session = ml.Session(str(scene_path(scene)))
        image = np.asarray(session.render("pt", spp=spp, **params).image, dtype=np.float32)
    seconds = time.perf_counter() - start
    tmp = path.with_suffix(".tmp.exr")
    ml.write_exr(str(tmp), image)
    tmp.replace(path)
    meta = {"scene": scene, "width": width, "height": height, "spp": spp, "max_depth": max_depth, "seed": seed,
            "seconds": seconds}
    if workers:
        meta["workers"] = workers
    path.with_suffix(".json").write_text(json.dumps(meta, indent=1))
    if verbose:
        print(f"make_reference: {path} ({seconds:.1f} s)", file=sys.stderr)
    return image


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", default="cornell-box")
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--spp", type=int, default=4096)
    parser.add_argument("--max-depth", type=int, default=8)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--force", action="store_true")
    parser.add_argument("--workers", type=int, help="render on this many Ray workers (default: in this process)")
    parser.add_argument("--ray-address", help="a Ray cluster to render on (HOST:PORT or auto); default: a local one")
    args = parser.parse_args()
    reference(args.scene, args.size, args.size, args.spp, args.max_depth, args.seed, args.force,
              workers=args.workers, ray_address=args.ray_address)


if __name__ == "__main__":
    main()
