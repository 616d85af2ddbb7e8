"""The benchmark report's machinery (tests/bench/report.py) on a tiny configuration: lesson 9's
benchmark scenes at 16 x 16, every registered method, budgets of a fraction of a second, the peak
memory of two methods, Mitsuba where it is installed. Checks the JSON's shape and the web UI's
contract (GET /api/benchmarks lists the report's curves.csv, web/src/panels/benchmarkCurves.ts parses
it into one curve per method, lesson 9's benchmark steps find their scene's report); never timings."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path
from typing import Any

import pytest

import manylights as ml

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "tests" / "bench"
for folder in (BENCH, ROOT / "server"):
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))

import report  # noqa: E402
from manylights_server.lessons import parse_lesson  # noqa: E402
from manylights_server.webfiles import BENCH_URL, benchmarks  # noqa: E402

SIZE = 16
LESSON = ROOT / "lessons" / "09-error-vs-time.md"


def parse_curves(csv: str) -> dict[str, list[tuple[float, float]]]:
    """benchmarkCurves.ts's parseCurves: comma-split lines, label / time_s / relmse columns, points with
    a finite positive time and error."""
    head, *lines = csv.strip().splitlines()
    names = head.split(",")
    label, time, relmse = names.index("label"), names.index("time_s"), names.index("relmse")
    curves: dict[str, list[tuple[float, float]]] = {}
    for line in lines:
        cells = line.split(",")
        assert len(cells) == len(names), f"a cell holds a comma: {line!r}"
        t, e = float(cells[time] or "nan"), float(cells[relmse] or "nan")
        if math.isfinite(t) and math.isfinite(e) and t > 0 and e > 0:
            curves.setdefault(cells[label], []).append((t, e))
    return curves


def find_report(reports: list[dict[str, Any]], scene: str, width: int) -> dict[str, Any] | None:
    """benchmarkCurves.ts's findReport: the scene's report at this width, else its first."""
    of_scene = [r for r in reports if r["scene"] == scene]
    return next((r for r in of_scene if int(r["size"]) == width), of_scene[0] if of_scene else None)


def lesson_benchmark_scenes() -> set[str]:
    lesson = parse_lesson(LESSON.stem, LESSON.read_text(encoding="utf-8"))
    return {s["scene"].rsplit(".", 1)[0] for s in lesson["steps"] if s.get("benchmark")}


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    tmp = tmp_path_factory.mktemp("bench")
    scenes = sorted(lesson_benchmark_scenes() | {"cornell-box", "cornell-spot"})  # rsm: skipped, then run
    argv = ["--quick", "--scenes", ",".join(scenes), "--size", str(SIZE), "--reference-spp", "8",
            "--budget-scale", "0.15", "--flip-points", "1", "--throughput-size", "32",
            "--memory-size", str(SIZE), "--memory-scenes", "cornell-box", "--memory-methods", "pt,rsm",
            "--reference-dir", str(tmp / "reference"), "--out", str(tmp / "bench" / "report")]
    if importlib.util.find_spec("mitsuba") is None:
        argv.append("--no-mitsuba")
    saved = report.make_reference.REFERENCE_DIR
    try:
        rc = report.main(argv)
    finally:
        report.make_reference.REFERENCE_DIR = saved
    out = tmp / "bench" / "report"
    return {"rc": rc, "out": out, "bench": tmp / "bench", "scenes": scenes,
            "json": json.loads((out / "report.json").read_text())}


def test_report_shape(run: dict[str, Any]) -> None:
    data, out = run["json"], run["out"]
    assert run["rc"] == 0, "a curve failed or the memory target was missed"
    names = [m["name"] for m in ml.methods()]
    assert data["methods"] == names and set(data["scenes"]) == set(run["scenes"])
    for name in ("report.md", "error_vs_time.png", "stages.png", "memory.png"):
        assert (out / name).stat().st_size > 0, name
    drawn: set[str] = set()
    for scene, s in data["scenes"].items():
        assert s["scene"] == scene and s["size"] == SIZE and s["reference"]["spp"] == 8
        assert (out / f"{scene}-{SIZE}" / "error_vs_time.png").stat().st_size > 0
        methods = {c["method"] for c in s["curves"]}
        # every registered method has a curve here, or the reason it cannot render the scene
        for name in names:
            assert (name in methods) != (name in s["skipped"]), (scene, name)
        drawn |= methods
        for c in s["curves"]:
            assert c["kind"] in ("progressive", "sweep") and len(c["points"]) >= 2, (scene, c["label"])
            for p in c["points"]:
                assert p["time_s"] > 0 and p["relmse"] >= 0 and p["nonfinite"] == 0
            flips = [p["flip"] for p in c["points"] if "flip" in p]
            assert flips and all(0 <= f <= 1 for f in flips), (scene, c["label"])  # FLIP: on a few points
            if c["kind"] == "sweep":
                assert all(c["sweep_param"] in p for p in c["points"])
        labels = [c["label"] for c in s["curves"]]
        assert [r["label"] for r in s["equal_time"]["rows"]] == labels
        times = s["equal_time"]["times_s"]
        assert all(f"relmse@{t:g}s" in r and f"flip@{t:g}s" in r for r in s["equal_time"]["rows"] for t in times)
        assert set(s["equal_time"]["best"]) == {f"{t:g}s" for t in times}
        # per-stage timings of every curve of ours, from frame.stats["stages"]
        for label in (c["label"] for c in s["curves"] if c["method"] != "mitsuba"):
            stages = s["stages"][label]["stages"]
            assert stages and all({"status", "ms"} <= set(v) for v in stages.values()), label
        if "mitsuba" not in methods:
            assert "skipped" in s["mitsuba"] or "error" in s["mitsuba"]
        else:
            t = s["mitsuba"]["throughput"]
            assert t["mitsuba"]["samples_per_s"] > 0 and t["ours"]["samples_per_s"] > 0
            assert t["ratio_ours_over_mitsuba"] > 0
    assert drawn >= set(names), "every registered method is drawn on some scene"
    assert "spot or directional" in data["scenes"]["cornell-box"]["skipped"]["rsm"]
    assert "rsm" in {c["method"] for c in data["scenes"]["cornell-spot"]["curves"]}

    memory = data["memory"]
    assert memory["size"] == SIZE and memory["target_bytes"] == 2 << 30 and memory["met"]
    row = memory["rows"]["cornell-box"]
    assert "skipped" in row["rsm"]
    assert row["pt"]["peak_bytes"] >= row["pt"]["after_load_bytes"] > 0


def test_ui_contract(run: dict[str, Any]) -> None:
    data = run["json"]
    listed = benchmarks(run["bench"])
    assert {(r["scene"], int(r["size"])) for r in listed} == {(s, SIZE) for s in run["scenes"]}
    for scene in lesson_benchmark_scenes():
        found = find_report(listed, scene, 256)  # lesson 9's steps are 256 wide; any size is taken
        assert found is not None, f"lesson 9 finds no report of {scene}"
        assert found["url"] == f"{BENCH_URL}/report/{scene}-{SIZE}/curves.csv"
        csv = (run["bench"] / found["url"].removeprefix(BENCH_URL + "/")).read_text()
        curves = parse_curves(csv)
        # the plot draws every curve of the report: each a line of at least two points
        assert set(curves) == {c["label"] for c in data["scenes"][scene]["curves"]}
        assert all(len(points) >= 2 for points in curves.values()), curves
