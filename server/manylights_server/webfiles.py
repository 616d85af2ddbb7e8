"""What the web UI reads besides the render API: the scene files (its 3D view loads the glTF), the
cached `pt` references (tests/bench/make_reference.py) and the benchmark reports (tests/bench/report.py,
tests/bench/error_vs_time.py). The files are served read-only under /files/; the two listings say
which exist, so that the UI never has to probe for a file that may be missing."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles

from .settings import Settings

SCENES_URL = "/files/scenes"
REFERENCES_URL = "/files/references"
BENCH_URL = "/files/bench"


def references(folder: Path) -> list[dict[str, Any]]:
    """Every cached reference: its sidecar JSON (scene, width, height, spp, max_depth, seed) and URL."""
    out = []
    if folder.is_dir():
        for sidecar in sorted(folder.glob("*.json")):
            image = sidecar.with_suffix(".exr")
            try:
                meta = json.loads(sidecar.read_text())
            except (OSError, ValueError):
                continue
            if image.is_file() and isinstance(meta, dict):
                out.append({**meta, "url": f"{REFERENCES_URL}/{image.name}"})
    return out


def benchmarks(folder: Path) -> list[dict[str, Any]]:
    """Every error-versus-time report: scene, size and the URL of its curves.csv. The full benchmark
    report's (tests/bench/report.py, under report/: every method) come before error_vs_time.py's, so
    that the UI, which takes the first of a scene at its size, draws the report's curves."""
    out = []
    for kind in ("report", "error_vs_time"):
        reports = folder / kind
        if not reports.is_dir():
            continue
        for curves in sorted(reports.rglob("curves.csv")):
            try:
                summary = json.loads((curves.parent / "summary.json").read_text())
            except (OSError, ValueError):
                summary = {}
            scene, _, size = curves.parent.name.rpartition("-")
            out.append({"scene": summary.get("scene", scene), "size": summary.get("size", size),
                        "url": f"{BENCH_URL}/{curves.relative_to(folder).as_posix()}"})
    return out


def add_web_files(app: FastAPI, settings: Settings) -> None:
    reference_dir, bench_dir = settings.reference_dir.resolve(), settings.bench_dir.resolve()

    @app.get("/api/references", tags=["web"])
    async def list_references() -> list[dict[str, Any]]:
        """The cached converged `pt` references (EXR), which the UI compares against."""
        return references(reference_dir)

    @app.get("/api/benchmarks", tags=["web"])
    async def list_benchmarks() -> list[dict[str, Any]]:
        """The benchmark's error-versus-time reports (CSV), which the UI plots."""
        return benchmarks(bench_dir)

    for url, folder in ((SCENES_URL, settings.scenes_dir), (REFERENCES_URL, reference_dir), (BENCH_URL, bench_dir)):
        app.mount(url, StaticFiles(directory=folder, check_dir=False), name=url.rsplit("/", 1)[-1])
