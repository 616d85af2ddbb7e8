#!/usr/bin/env python3
"""How long a class waits: every lesson step driven over WS /api/stream as the browser drives its
main render, on a server started fresh.

Per step, at the step's own scene, method and presets (GET /api/lessons/{id}), one client:
- cold: arriving at the step (the first render of its parameters on this server);
- nudge: the camera moved a little (the eye turned 1 degree about the target), twice;
- control: the step's first control changed to a neighbouring value (`frame` + 1, a number by 10%, the next
  choice, a switch flipped), as a student moving a slider.
For each: the time to the first frame (a preview, where the method previews) and to the final frame.

Side by side, in one run: a server with previews (the default) and one without
(MANYLIGHTS_SERVER_PREVIEWS=false: every first frame is the final), alternating which goes first;
with --runs N, each figure's min/median/max over the runs. The targets (issue 23): the first frame
within 150 ms after a nudge or a control change at every step, the final no slower than without previews.

    .venv/bin/python tests/bench/lesson_latency.py [--runs 1] [--lessons 05,08] [--out out/bench/lesson_latency.json]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import re
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import httpx
import websockets

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _benchlib import machine  # noqa: E402
from server_stream import start_server  # noqa: E402

sys.path.insert(0, str(ROOT / "server"))
from manylights_server.encoding import parse_ws_message  # noqa: E402

import manylights as ml  # noqa: E402

TARGET_FIRST_S = 0.150
INTERACTIONS = ("nudge", "nudge_again", "control")


REGISTRY = ROOT / "web" / "src" / "panels" / "registry.ts"


def panel_buffers() -> tuple[dict[str, list[str]], dict[str, list[str]]]:
    """What the browser's step asks its main render to stream beside the colour: each panel's buffers,
    read from web/src/panels/registry.ts (its PANELS table and the layer lists it names), so that this
    bench moves the bytes the browser moves (a `shadow_maps` panel makes every frame carry the atlas)."""
    text = REGISTRY.read_text()
    lists = {m[1]: re.findall(r'"([^"]+)"', m[2]) for m in re.finditer(r"const (\w+) = \[([^\]]*)\];", text)}
    panels = {}
    for m in re.finditer(r'^\s*"?([\w-]+)"?: \{ title: "[^"]*", buffers: (\[[^\]]*\]|\w+)', text, re.M):
        value = m[2]
        panels[m[1]] = lists[value] if value in lists else re.findall(r'"([^"]+)"', value)
    if "shadow_maps" not in panels or "image" not in panels:
        raise SystemExit(f"could not read the panels' buffers from {REGISTRY}")
    return panels, lists


def step_buffers(step: dict[str, Any], method_buffers: set[str]) -> list[str]:
    """The buffers of the step's main render, as web/src/ui/liveView.ts and panels/registry.ts ask:
    "color" first (renderSlot.ts), then each panel's; a panel named after a buffer of the method
    streams that buffer (the RSM pixel panel its flux layer too)."""
    panels, _ = panel_buffers()
    out = ["color"]
    for name in step.get("panels", []):
        if name in panels:
            out += panels[name]
        elif name in method_buffers:
            out += [name, "rsm_flux"] if name == "rsm_pixel_samples" else [name]
    return list(dict.fromkeys(out))


def turned(camera: dict[str, Any], degrees: float) -> dict[str, Any]:
    """The camera with its eye turned about the target's vertical axis (y)."""
    eye, target = camera["eye"], camera["target"]
    dx, dz = eye[0] - target[0], eye[2] - target[2]
    a = math.radians(degrees)
    moved = [target[0] + dx * math.cos(a) - dz * math.sin(a), eye[1], target[2] + dx * math.sin(a) + dz * math.cos(a)]
    return {**camera, "eye": moved}


def neighbours(spec: dict[str, Any], value: Any) -> list[Any]:
    """Values next to `value` within the schema's range and of its values (shadow_map_res: even, a power
    of two for ism), nearest first: a slider's next stop. The render tries them in turn until the server
    accepts one."""
    kind = spec["type"]
    if kind == "boolean":
        return [not value]
    if kind == "choice":
        choices = spec["choices"]
        return [choices[(choices.index(value) + 1) % len(choices)]]
    lo = float(spec["min"]) if spec.get("min") not in (None, "-inf") else -math.inf
    hi = float(spec["max"]) if spec.get("max") not in (None, "inf") else math.inf
    if kind == "integer":
        v = int(value)
        candidates = [v + 1, v - 1, v + 2, v - 2, v * 2, v // 2]
    else:
        step = abs(value) * 0.1 or 0.1
        candidates = [value + step, value - step]
    takes = {"even": lambda c: c % 2 == 0, "powers_of_two": lambda c: c >= 1 and c & (c - 1) == 0}
    ok = takes.get(spec.get("values"), lambda c: True)
    return [c for c in dict.fromkeys(candidates) if lo <= c <= hi and c != value and ok(c)]


def control_candidates(step: dict[str, Any], schema: dict[str, dict[str, Any]],
                       params: dict[str, Any]) -> list[dict[str, Any]]:
    """The step's first control that takes a value, moved to each of its neighbours in turn."""
    for control in step.get("controls", []):
        name = control if isinstance(control, str) else control.get("param", control.get("name"))
        spec = schema.get(name)
        if spec is None or spec["type"] in ("camera", "pixel"):
            continue
        value = params.get(name, spec["default"])
        if value is None:
            continue
        return [{name: v} for v in neighbours(spec, value)]
    return []


async def render(ws: Any, request: dict[str, Any], timeout: float = 300.0) -> dict[str, Any]:
    """Sends one parameter set; the times to its first frame and its final frame, and whether the first
    was a preview."""
    sent = time.perf_counter()
    await ws.send(json.dumps(request))
    out: dict[str, Any] = {"first_s": None, "final_s": None, "first_is_preview": False, "render": None}
    while True:
        message = await asyncio.wait_for(ws.recv(), timeout)
        now = time.perf_counter() - sent
        if isinstance(message, bytes):
            header, _ = parse_ws_message(message)
            if header.get("render") != out["render"] or header["type"] != "frame":
                continue
            preview = bool(header["stats"].get("preview"))
            if out["first_s"] is None:
                out["first_s"], out["first_is_preview"] = now, preview
            if not preview:
                out["final_s"] = now
            continue
        data = json.loads(message)
        if data["type"] == "started" and out["render"] is None:
            out["render"] = data["render"]
        elif data["type"] == "error":
            out["error"], out["error_field"] = data.get("detail"), data.get("field")
            return out
        elif data["type"] in ("done", "cancelled") and data.get("render") == out["render"]:
            out["end"] = "truncated" if data.get("truncated") else data["type"]
            if out["end"] != "done" or out["first_s"] is None:  # the time limit, on a loaded machine
                out["error"] = f"{out['end']} after {now:.1f} s with {'a' if out['first_s'] else 'no'} frame: " \
                               f"{data.get('reason') or ''}"
            return out


async def walk(url: str, lessons: list[str] | None) -> list[dict[str, Any]]:
    async with httpx.AsyncClient(base_url=url, timeout=30) as http:
        listed_methods = (await http.get("/api/methods")).json()
        methods = {m["name"]: {p["name"]: p for p in m["params"]} for m in listed_methods}
        method_buffers = {m["name"]: {b["name"] for b in m.get("buffers") or []} for m in listed_methods}
        listed = (await http.get("/api/lessons")).json()
        ids = [entry["id"] for entry in (listed["lessons"] if isinstance(listed, dict) else listed)]
        steps = []
        for lesson_id in ids:
            if lessons and not any(lesson_id.startswith(prefix) for prefix in lessons):
                continue
            lesson = (await http.get(f"/api/lessons/{lesson_id}")).json()
            steps += [(lesson_id, step) for step in lesson["steps"] if step.get("method") in methods]
    cameras: dict[str, dict[str, Any]] = {}
    rows = []
    ws_url = url.replace("http", "ws", 1) + "/api/stream"
    for lesson_id, step in steps:
        scene = step.get("scene", "cornell-box.gltf")
        params = dict(step.get("params") or {})
        if scene not in cameras:
            cameras[scene] = ml.Session(str(ROOT / "scenes" / scene)).scene_data()["camera"]
        camera = params.get("camera") or cameras[scene]
        buffers = step_buffers(step, method_buffers[step["method"]])
        base = {"scene": scene, "method": step["method"], "buffers": buffers}
        row: dict[str, Any] = {"lesson": lesson_id, "step": step.get("id", step.get("title")), "method": step["method"],
                               "scene": scene, "buffers": buffers}
        async with websockets.connect(ws_url, max_size=None) as ws:  # a step's own socket, as renderSlot.ts
            row["cold"] = await render(ws, {**base, "params": params})
            row["nudge"] = await render(ws, {**base, "params": {**params, "camera": turned(camera, 1.0)}})
            row["nudge_again"] = await render(ws, {**base, "params": {**params, "camera": turned(camera, 2.0)}})
            for change in control_candidates(step, methods[step["method"]], params):
                result = await render(ws, {**base, "params": {**params, **change}})
                row["control"] = {**result, "changed": change}
                if not (result.get("error") and result.get("error_field") == f"params.{next(iter(change))}"):
                    break  # accepted (or failed for another reason: reported)
        rows.append(row)
        print(f"  {lesson_id} {row['step']}: " + "  ".join(
            f"{k} {row[k]['first_s'] * 1e3:.0f}/{(row[k]['final_s'] or math.nan) * 1e3:.0f} ms"
            for k in ("cold", "nudge", "nudge_again", "control") if k in row and row[k].get("first_s") is not None),
            file=sys.stderr, flush=True)
    return rows


def run_server(previews: bool, lessons: list[str] | None, log: Path) -> list[dict[str, Any]]:
    os.environ["MANYLIGHTS_SERVER_PREVIEWS"] = "true" if previews else "false"
    process, url = start_server(jobs=2, size=1024, log=log)
    try:
        return asyncio.run(walk(url, lessons))
    finally:
        process.terminate()
        process.wait(timeout=30)


def spread(values: list[float]) -> dict[str, float] | None:
    values = [v for v in values if v is not None and math.isfinite(v)]
    if not values:
        return None
    return {"min": min(values), "median": statistics.median(values), "max": max(values)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=1)
    parser.add_argument("--lessons", help="comma-separated lesson id prefixes (default: every lesson)")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "bench" / "lesson_latency.json")
    args = parser.parse_args()
    lessons = args.lessons.split(",") if args.lessons else None
    args.out.parent.mkdir(parents=True, exist_ok=True)
    runs: dict[str, list[list[dict[str, Any]]]] = {"previews": [], "no_previews": []}
    load_start = os.getloadavg()
    for r in range(args.runs):
        order = [True, False] if r % 2 == 0 else [False, True]
        for previews in order:
            name = "previews" if previews else "no_previews"
            print(f"lesson_latency: run {r + 1}, {name}", file=sys.stderr, flush=True)
            runs[name].append(run_server(previews, lessons, args.out.with_suffix(f".{name}.log")))
    # per step and interaction: first (with previews), final with and without, over the runs
    table = []
    for i, row in enumerate(runs["previews"][0]):
        entry: dict[str, Any] = {k: row[k] for k in ("lesson", "step", "method", "scene")}
        for kind in ("cold", "nudge", "nudge_again", "control"):
            if kind not in row:
                continue
            with_p = [run[i][kind] for run in runs["previews"] if kind in run[i]]
            without = [run[i][kind] for run in runs["no_previews"] if kind in run[i]]
            entry[kind] = {"first_s": spread([x["first_s"] for x in with_p]),
                           "first_is_preview": any(x["first_is_preview"] for x in with_p),
                           "final_s": spread([x["final_s"] for x in with_p]),
                           "final_without_previews_s": spread([x["final_s"] for x in without])}
        table.append(entry)
    # the target counts every interaction: the first nudge after arriving at a step is one too
    interactions = [(e, k) for e in table for k in INTERACTIONS if k in e and e[k]["first_s"]]
    within = [(e, k) for e, k in interactions if e[k]["first_s"]["median"] <= TARGET_FIRST_S]
    failed = [f"{row['lesson']} {row['step']} {k}: {row[k]['error']}" for run in runs.values() for rows in run
              for row in rows for k in ("cold", *INTERACTIONS) if k in row and row[k].get("error")]
    # the final frame, with previews over without, for every render (arriving at a step too)
    ratios = [e[k]["final_s"]["median"] / e[k]["final_without_previews_s"]["median"] for e in table
              for k in ("cold", *INTERACTIONS) if k in e and e[k]["final_s"] and e[k]["final_without_previews_s"]]
    report = {
        "machine": machine(),
        "runs": args.runs,
        "target_first_s": TARGET_FIRST_S,
        "summary": {
            "interactions": len(interactions),
            "first_within_target": len(within),
            "over_target": [f"{e['lesson']} {e['step']} {k}: {e[k]['first_s']['median'] * 1e3:.0f} ms"
                            for e, k in interactions if (e, k) not in within],
            "final_with_over_without_previews": spread(ratios),
            "final_ratio_geometric_mean": math.exp(statistics.fmean(map(math.log, ratios))) if ratios else None,
            "errors": failed,
            "load_average": {"start": load_start, "end": os.getloadavg()},
        },
        "steps": table,
        "raw": runs,
    }
    args.out.write_text(json.dumps(report, indent=1))
    s = report["summary"]
    print(f"first frame within {TARGET_FIRST_S * 1e3:.0f} ms after a nudge or control change: "
          f"{s['first_within_target']} of {s['interactions']}")
    for line in s["over_target"]:
        print(f"  over: {line}")
    if s["final_with_over_without_previews"]:
        f = s["final_with_over_without_previews"]
        print(f"final frame, with previews / without: min {f['min']:.2f} median {f['median']:.2f} max {f['max']:.2f}"
              f" (geometric mean {s['final_ratio_geometric_mean']:.2f}, over {len(ratios)} renders)")
    for line in s["errors"]:
        print(f"  error: {line}")
    print(f"load average: start {s['load_average']['start'][0]:.1f}, end {s['load_average']['end'][0]:.1f}"
          f" ({os.cpu_count()} cores)")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
