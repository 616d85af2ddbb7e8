"""Shared machinery of the error-versus-time benchmarks (error_vs_time.py, report.py): curves of
(time, error) points against a converged `pt` reference, their interpolation, the equal-time table,
and the CSV that the web UI plots (web/src/panels/benchmarkCurves.ts reads its `label`, `time_s` and
`relmse` columns, splitting lines on commas: labels never hold one).

Not a benchmark itself: `make bench` skips files whose names start with `_`.
"""

from __future__ import annotations

import csv
import json
import math
import os
import statistics
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


@dataclass
class Curve:
    """One method's error over time. `kind`: "progressive" (the refining frames of one render, as a
    render with that much budget would give) or "sweep" (one cold render per value of `sweep_param`:
    what a single-frame method gives for that much time)."""

    label: str
    method: str
    params: dict[str, Any]
    budget_s: float
    points: list[dict[str, Any]] = field(default_factory=list)  # time_s, relmse, rmse, flip, energy_ratio, ...
    kind: str = "progressive"
    sweep_param: str | None = None
    notes: list[str] = field(default_factory=list)

    def at(self, metric: str, t: float, clock: str = "time_s") -> float:
        """The metric at time t of `clock` (time_s: wall seconds; cpu_s: the process's CPU seconds),
        interpolated log-log between the points around it (nan outside)."""
        pts = sorted((p for p in self.points if metric in p and clock in p), key=lambda p: p[clock])
        ts = [p[clock] for p in pts]
        if not ts or t < ts[0] or t > ts[-1]:
            return float("nan")
        for a, b in zip(pts, pts[1:]):
            if a[clock] <= t <= b[clock]:
                return loglog(a[clock], a[metric], b[clock], b[metric], t)
        return pts[-1][metric]

    def time_to(self, metric: str, value: float, clock: str = "time_s") -> float:
        """The first time of `clock` the metric falls to `value` (log-log between points; nan if never)."""
        prev = None
        for p in sorted((p for p in self.points if metric in p and clock in p), key=lambda p: p[clock]):
            if p[metric] <= value:
                if prev is None:
                    return p[clock]
                la, lb = math.log(prev[metric]), math.log(p[metric])
                if la == lb:
                    return p[clock]
                f = (math.log(value) - la) / (lb - la)
                return math.exp(math.log(prev[clock]) + f * (math.log(p[clock]) - math.log(prev[clock])))
            prev = p
        return float("nan")

    def to_json(self) -> dict[str, Any]:
        return {"label": self.label, "method": self.method, "kind": self.kind, "sweep_param": self.sweep_param,
                "params": self.params, "budget_s": self.budget_s, "notes": self.notes, "points": self.points}


def loglog(t0: float, v0: float, t1: float, v1: float, t: float) -> float:
    if t1 == t0 or v0 <= 0 or v1 <= 0 or t0 <= 0 or t1 <= 0:
        return v1
    f = (math.log(t) - math.log(t0)) / (math.log(t1) - math.log(t0))
    return math.exp(math.log(v0) + f * (math.log(v1) - math.log(v0)))


def parse_config(text: str, budget: float) -> tuple[str, str, dict[str, Any], float]:
    """'method:key=value,key=value[@budget]' -> (label, method, params, budget)."""
    if "@" in text:
        text, b = text.rsplit("@", 1)
        budget = float(b)
    method, _, rest = text.partition(":")
    params: dict[str, Any] = {}
    for item in filter(None, rest.split(",")):
        key, _, value = item.partition("=")
        try:
            params[key] = json.loads(value)  # numbers, true / false
        except json.JSONDecodeError:
            params[key] = value  # a choice: clamp_mode=geometry
    return text, method, params, budget


STAT_KEYS = ("spp", "light_paths_used", "vpls_used", "vpl_count", "bias_samples")


def stage_table(stats: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """frame.stats["stages"], each stage's status, milliseconds and numeric counts."""
    out = {}
    for name, s in stats.get("stages", {}).items():
        row = {"status": s.get("status"), "ms": round(float(s.get("ms", 0.0)), 3)}
        for k, v in s.items():
            if k not in row and isinstance(v, (int, float)) and not isinstance(v, bool):
                row[k] = v
        if "reason" in s:
            row["reason"] = s["reason"]
        out[name] = row
    return out


def error_point(t: float, image: np.ndarray, reference: np.ndarray, stats: dict[str, Any] | None = None,
                with_flip: bool = True) -> dict[str, Any]:
    """One point of a curve: the time and every metric of the image against the reference."""
    from manylights import metrics

    point: dict[str, Any] = {"time_s": float(t), **metrics.all_metrics(image, reference, with_flip=with_flip)}
    if stats is not None:
        point["nonfinite"] = float(stats.get("nonfinite", 0))
        for key in STAT_KEYS:
            if key in stats:
                point[key] = float(stats[key])
    else:
        point["nonfinite"] = float((~np.isfinite(image)).sum())
    return point


def flip_indices(times: list[float], count: int | None) -> set[int]:
    """Which points get FLIP (HDR-FLIP costs seconds per 256 x 256 image, relMSE nothing): all when
    count is None, else `count` spread evenly in log time, the last always among them."""
    n = len(times)
    if count is None or n <= count:
        return set(range(n))
    if count <= 0 or n == 0:
        return set()
    chosen = {n - 1}
    lo, hi = math.log(max(times[0], 1e-9)), math.log(max(times[-1], 1e-9))
    for k in range(count - 1):
        target = lo + (hi - lo) * k / max(1, count - 1)
        chosen.add(min(range(n - 1), key=lambda i: abs(math.log(max(times[i], 1e-9)) - target)))
    return chosen


def run_curve(scene: Path, size: int, label: str, method: str, params: dict[str, Any], budget: float,
              reference: np.ndarray, with_flip: bool = True, keep_stages: bool = False,
              flip_points: int | None = None) -> Curve:
    """A progressive render in a fresh session (cold caches: the curve includes every stage) until
    its time budget; every refining frame is one point (FLIP on `flip_points` of them, None: all)."""
    import manylights as ml

    curve = Curve(label, method, dict(params), budget)
    session = ml.Session(str(scene))
    frames = []
    # Beside the wall clock, the process's CPU seconds (every render thread's): what other work on a
    # shared machine does not inflate, so two curves measured one after the other still compare.
    cpu_start = time.process_time()
    for frame in session.progressive(method, width=size, height=size, time_budget_s=budget, **params):
        frames.append((float(frame.stats["time_s"]), np.array(frame.image, copy=True), frame.stats,
                       time.process_time() - cpu_start))
    # Metrics after the run, so that their cost never counts as render time.
    flips = flip_indices([f[0] for f in frames], flip_points) if with_flip else set()
    for i, (t, image, stats, cpu) in enumerate(frames):
        point = error_point(t, image, reference, stats, i in flips)
        point["cpu_s"] = cpu
        if keep_stages:
            point["stages"] = stage_table(stats)
        curve.points.append(point)
    return curve


def run_sweep(scene: Path, size: int, label: str, method: str, params: dict[str, Any], key: str,
              values: Iterable[Any], budget: float, reference: np.ndarray, with_flip: bool = True,
              min_points: int = 2, log: Callable[[str], None] | None = None,
              flip_points: int | None = None) -> Curve:
    """A single-frame method's curve: one cold render (a fresh session) per value of `key`, in the
    given (rising) order, until the next render would take the total past `budget` (its time
    predicted from the last one, in proportion to the value) once `min_points` are done."""
    import manylights as ml

    curve = Curve(label, method, dict(params), budget, kind="sweep", sweep_param=key)
    spent, last_t, last_v = 0.0, 0.0, None
    images = []
    for value in values:
        if len(curve.points) >= min_points and last_v is not None:
            predicted = last_t * max(1.0, float(value) / float(last_v))
            if spent + predicted > budget:
                break
        session = ml.Session(str(scene))
        start = time.perf_counter()
        frame = session.render(method, width=size, height=size, **{**params, key: value})
        wall = time.perf_counter() - start
        t = float(frame.stats.get("time_s", wall))
        image = np.array(frame.image, copy=True)
        images.append(image)
        point = error_point(t, image, reference, frame.stats, with_flip=False)
        point[key] = float(value)
        point["wall_s"] = wall
        point["stages"] = stage_table(frame.stats)
        curve.points.append(point)
        spent += wall
        last_t, last_v = wall, value
        if log:
            log(f"  {key}={value}: {t:.3f} s, relMSE {point['relmse']:.3e}")
    if with_flip:
        from manylights import metrics

        for i in flip_indices([p["time_s"] for p in curve.points], flip_points):
            curve.points[i]["flip"] = metrics.flip(images[i], reference)
    return curve


def equal_time_table(curves: list[Curve], times: list[float]) -> list[dict[str, Any]]:
    rows = []
    for c in curves:
        row: dict[str, Any] = {"label": c.label}
        for t in times:
            row[f"relmse@{t:g}s"] = c.at("relmse", t)
            row[f"flip@{t:g}s"] = c.at("flip", t)
        rows.append(row)
    return rows


def csv_label(label: str) -> str:
    """The UI splits CSV lines on commas without quoting: a label must hold none."""
    return label.replace(",", ";").replace("\n", " ")


def write_curves_csv(curves: list[Curve], path: Path) -> None:
    """One row per point: label, method and every scalar field of the points, sorted."""
    keys = sorted({k for c in curves for p in c.points for k, v in p.items() if isinstance(v, (int, float))})
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["label", "method", *keys], extrasaction="ignore")
        writer.writeheader()
        for c in curves:
            for p in c.points:
                writer.writerow({"label": csv_label(c.label), "method": c.method,
                                 **{k: v for k, v in p.items() if k in keys}})


def cpu_model(fallback: str = "") -> str:
    """The CPU's model name from /proc/cpuinfo, or `fallback`."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return fallback


def machine() -> dict[str, Any]:
    return {"cpu": cpu_model(), "cpus": os.cpu_count(), "load_average": list(os.getloadavg())}


def spread(values: Iterable[float]) -> dict[str, float]:
    """Median, min and max of the finite values, with how many there were (runs): a figure's spread
    over repeated runs, NaN where none was finite (a curve that never reached the time asked)."""
    v = [x for x in values if math.isfinite(x)]
    if not v:
        return {"median": float("nan"), "min": float("nan"), "max": float("nan"), "runs": 0}
    return {"median": statistics.median(v), "min": min(v), "max": max(v), "runs": len(v)}


def finite_or_none(x: Any) -> Any:
    """JSON has no NaN: nested floats that are not finite become null."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: finite_or_none(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite_or_none(v) for v in x]
    if isinstance(x, np.generic):
        return finite_or_none(x.item())
    return x
