"""The files the web UI reads besides the API (webfiles.py): the scene files, the cached references and
the benchmark reports, with the listings that say which exist."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def test_listings_and_files(make_client: Any, tmp_path: Path) -> None:
    references = tmp_path / "ref"
    references.mkdir()
    (references / "cornell-box-8x8-pt-spp4-depth8-seed1.exr").write_bytes(b"exr")
    meta = {"scene": "cornell-box", "width": 8, "height": 8, "spp": 4, "max_depth": 8, "seed": 1}
    (references / "cornell-box-8x8-pt-spp4-depth8-seed1.json").write_text(json.dumps(meta))
    (references / "orphan.json").write_text(json.dumps(meta))  # no EXR beside it: not listed
    (references / "broken.json").write_text("{")
    (references / "broken.exr").write_bytes(b"")
    report = tmp_path / "bench" / "error_vs_time" / "cornell-box-8"
    report.mkdir(parents=True)
    (report / "curves.csv").write_text("label,relmse,time_s\npt,0.1,0.5\n")
    (report / "summary.json").write_text(json.dumps({"scene": "cornell-box", "size": 8}))
    client = make_client(reference_dir=references, bench_dir=tmp_path / "bench")

    listed = client.get("/api/references").json()
    assert listed == [{**meta, "url": "/files/references/cornell-box-8x8-pt-spp4-depth8-seed1.exr"}]
    assert client.get(listed[0]["url"]).content == b"exr"

    reports = client.get("/api/benchmarks").json()
    assert reports == [{"scene": "cornell-box", "size": 8,
                        "url": "/files/bench/error_vs_time/cornell-box-8/curves.csv"}]
    assert client.get(reports[0]["url"]).text.startswith("label,")

    scene = client.get("/files/scenes/cornell-box.gltf")
    assert scene.status_code == 200 and "asset" in scene.json()
    assert client.get("/files/scenes/../lessons").status_code == 404


def test_missing_folders_list_nothing(make_client: Any, tmp_path: Path) -> None:
    client = make_client(reference_dir=tmp_path / "none", bench_dir=tmp_path / "none")
    assert client.get("/api/references").json() == []
    assert client.get("/api/benchmarks").json() == []
