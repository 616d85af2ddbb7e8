"""The command line (DESIGN.md contract):

    python -m manylights render SCENE --method M [--width W --height H] [--set key=value ...]
                              --out OUT.exr|OUT.png [--stats STATS.json] [--buffers DIR]
    python -m manylights scenes
    python -m manylights methods
    python -m manylights reference SCENE --spp N [--workers K] [--ray-address ADDR] [--width W --height H]
                              [--set key=value ...] --out OUT.exr|OUT.png [--stats STATS.json]

`reference` renders a `pt` image on Ray workers (manylights.distributed): local ones by default, a
cluster's with --ray-address; the merged image equals one render of the same samples.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

import manylights as ml


def parse_assignment(text: str) -> tuple[str, Any]:
    """key=value, the value read as JSON when it parses (numbers, true, [..], {..}), else a string."""
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"--set expects key=value, got {text!r}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def write_image(path: Path, image: np.ndarray, exposure: float) -> None:
    suffix = path.suffix.lower()
    if suffix == ".exr":
        ml.write_exr(str(path), image)
    elif suffix == ".png":
        ml.write_png(str(path), image, exposure)
    else:
        raise ValueError(f"{path}: the output must end in .exr or .png")


def write_buffers(frame: ml.Frame, folder: Path) -> None:
    """Images as EXR, tables as JSON columns, each with its kind and metadata."""
    folder.mkdir(parents=True, exist_ok=True)
    info = frame.buffer_info
    for name, buffer in frame.buffers.items():
        if isinstance(buffer, np.ndarray):
            ml.write_exr(str(folder / f"{name}.exr"), buffer)
        else:
            table = {"kind": info[name]["kind"], "meta": info[name]["meta"],
                     "columns": {k: v.tolist() for k, v in buffer.items()}}
            (folder / f"{name}.json").write_text(json.dumps(table))
    (folder / "index.json").write_text(json.dumps(info, indent=1))


def render(args: argparse.Namespace) -> int:
    params: dict[str, Any] = dict(args.set or [])
    if args.width is not None:
        params["width"] = args.width
    if args.height is not None:
        params["height"] = args.height
    session = ml.Session(str(args.scene))
    frame = session.render(args.method, **params)
    write_image(args.out, frame.image, args.exposure)
    if args.stats:
        args.stats.parent.mkdir(parents=True, exist_ok=True)
        args.stats.write_text(json.dumps(frame.stats, indent=1))
    if args.buffers:
        write_buffers(frame, args.buffers)
    stats = frame.stats
    print(f"{args.method} {stats['width']}x{stats['height']} in {stats['time_s']:.3f} s -> {args.out}"
          f" (nonfinite: {stats['nonfinite']})")
    return 0


def reference(args: argparse.Namespace) -> int:
    from manylights.distributed import RayWorkers, SceneFiles  # Ray is imported only for this command

    params: dict[str, Any] = dict(args.set or [])
    for key in ("width", "height"):
        if getattr(args, key) is not None:
            params[key] = getattr(args, key)
    scene = SceneFiles.read(args.scene)  # a missing file fails before any worker starts
    with RayWorkers(args.workers, threads_per_worker=args.threads_per_worker, address=args.ray_address) as pool:
        ref = pool.reference(scene, spp=args.spp, chunk_spp=args.chunk_spp, **params)
    write_image(args.out, ref.image, args.exposure)
    stats = ref.stats()
    if args.stats:
        args.stats.parent.mkdir(parents=True, exist_ok=True)
        args.stats.write_text(json.dumps(stats, indent=1))
    print(f"pt reference {stats['width']}x{stats['height']}, {ref.spp} spp in {len(ref.passes)} passes on "
          f"{stats['workers']} workers in {ref.seconds:.3f} s -> {args.out} (nonfinite: {stats['nonfinite']})")
    return 0


def add_image_args(parser: argparse.ArgumentParser, set_help: str) -> None:
    """The size, parameter and output options `render` and `reference` share."""
    parser.add_argument("--width", type=int)
    parser.add_argument("--height", type=int)
    parser.add_argument("--set", type=parse_assignment, action="append", metavar="KEY=VALUE", help=set_help)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--stats", type=Path)
    parser.add_argument("--exposure", type=float, default=0.0, help="PNG exposure in stops")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="manylights", description="many-light global illumination renderer")
    commands = parser.add_subparsers(dest="command", required=True)
    r = commands.add_parser("render", help="render a scene to an image")
    r.add_argument("scene", type=Path)
    r.add_argument("--method", required=True)
    add_image_args(r, "a method parameter (see `manylights methods`)")
    r.add_argument("--buffers", type=Path)
    ref = commands.add_parser("reference", help="a `pt` reference rendered on Ray workers and merged exactly")
    ref.add_argument("scene", type=Path)
    ref.add_argument("--spp", type=int, required=True, help="samples per pixel in all")
    ref.add_argument("--workers", type=int, help="Ray workers (default: one per free CPU / threads per worker)")
    ref.add_argument("--threads-per-worker", type=int, default=1, help="render threads (CPUs) of each worker")
    ref.add_argument("--chunk-spp", type=int, help="samples per job (default: spp / 16, at least 1)")
    ref.add_argument("--ray-address", help="a running Ray cluster (HOST:PORT or auto); default: a local one")
    add_image_args(ref, "a `pt` parameter (see `manylights methods`)")
    commands.add_parser("scenes", help="list the scenes")
    commands.add_parser("methods", help="print every method's schema as JSON")
    args = parser.parse_args(argv)
    try:
        if args.command == "scenes":
            for path in ml.scenes():
                print(path.name)
            return 0
        if args.command == "methods":
            print(json.dumps(ml.methods(), indent=1))
            return 0
        if args.out is not None:
            args.out.parent.mkdir(parents=True, exist_ok=True)
        return reference(args) if args.command == "reference" else render(args)
    except (ml.ParameterError, ml.SceneError, ml.UnknownMethodError, ValueError, OSError) as error:
        message = error.args[0] if isinstance(error, KeyError) and error.args else error
        print(f"error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
