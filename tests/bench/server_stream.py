#!/usr/bin/env python3
"""The server's streaming, measured over a real WebSocket on 127.0.0.1:

- latency to the first frame of a render (issue 8 asks for `rsm` at 256x256: the default method is
  the first of rsm, ir-gl, ism, ir, direct, pt that the server has), each trial with a new seed so
  that no result comes from the stage cache;
- frames per second delivered with 1, 4 and 16 clients, each asking for a new render (new seed) as
  soon as the last one is done, for a fixed time;
- cancellation latency: a long progressive `pt` render is superseded by a new parameter set; the time
  until the new render's first frame, against the first-frame latency of an idle server, and the
  server's own measure (cancel() to the render worker being free: /api/health pool.cancel_stop_ms).

What the process boundary costs (issue 26): each run starts a server with the renders in its own
process (render_isolation=thread, "before") and one with worker processes (process, the default,
"after"), alternating which goes first, and the runs (3 by default) give the ratio after/before of
every figure as min/median/max over the runs, each run's two servers paired.

Starts `python -m manylights_server` on a free loopback port (or uses --url: then one run of that
server as it is), writes out/bench/server_stream.json.

    .venv/bin/python tests/bench/server_stream.py [--quick] [--method M] [--scene S] [--size 256]
        [--set k=v ...] [--buffers a,b] [--isolation thread,process] [--runs 3] [--name server_stream]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import httpx
import websockets

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "server"))
from manylights_server.encoding import parse_ws_message  # noqa: E402

sys.path.insert(0, str(ROOT / "tests" / "python" / "server"))
from server_helpers import every_worker_ready, free_port, wait_until_serving  # noqa: E402  (the server tests')

PREFERRED = ["rsm", "ir-gl", "ism", "ir", "direct", "pt"]


def assignment(text: str) -> tuple[str, Any]:
    key, _, value = text.partition("=")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def start_server(jobs: int, size: int, log: Path, isolation: str | None = None) -> tuple[subprocess.Popen[bytes], str]:
    port = free_port()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "server"), os.environ.get("PYTHONPATH", "")]),
           "MANYLIGHTS_SERVER_MAX_WS_CLIENTS": "64", "MANYLIGHTS_SERVER_MAX_RESOLUTION": str(max(size, 256)),
           "MANYLIGHTS_SERVER_LOG_LEVEL": "warning", "MANYLIGHTS_SERVER_MAX_SPP": "65536"}
    if isolation is not None:
        env["MANYLIGHTS_SERVER_RENDER_ISOLATION"] = isolation
    out = open(log, "wb")  # noqa: SIM115
    process = subprocess.Popen([sys.executable, "-m", "manylights_server", "--host", "127.0.0.1", "--port", str(port),
                                "--scenes", str(ROOT / "scenes"), "--lessons", str(ROOT / "lessons"),
                                "--jobs", str(jobs)], cwd=str(ROOT), env=env, stdout=out, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        wait_until_serving(process, url, log, ready=every_worker_ready)  # preloads done
    except RuntimeError as e:
        raise SystemExit(str(e)) from None
    return process, url


class Refused(Exception):
    def __init__(self, message: dict[str, Any]) -> None:
        super().__init__(message.get("detail"))
        self.message = message


class Client:
    def __init__(self, ws: Any) -> None:
        self.ws = ws

    async def render(self, request: dict[str, Any], timeout: float = 120.0, *,
                     cancel_after_first: bool = False) -> dict[str, Any]:
        """Sends a parameter set; times to "started", the first frame and "done"; counts frames.
        cancel_after_first: stops the render once its first frame came (the server is idle again)."""
        sent = time.perf_counter()
        await self.ws.send(json.dumps(request))
        out: dict[str, Any] = {"frames": 0, "first_frame_s": None, "render": None}
        while True:
            message = await asyncio.wait_for(self.ws.recv(), timeout)
            now = time.perf_counter() - sent
            if isinstance(message, bytes):
                header, _ = parse_ws_message(message)
                if header["render"] != out["render"] or header["type"] != "frame":
                    continue  # a stale render's frame still in flight, or a buffer
                out["frames"] += 1
                if out["first_frame_s"] is None:
                    out["first_frame_s"] = now
                    if cancel_after_first:
                        await self.ws.send(json.dumps({"type": "cancel"}))
                out["stats"] = header["stats"]
                continue
            data = json.loads(message)
            if data["type"] == "started" and out["render"] is None:
                out["render"] = data["render"]
                out["started_s"] = now
            elif data["type"] in ("done", "error", "cancelled") and data.get("render") == out["render"]:
                if data["type"] == "error":
                    raise Refused(data)
                out["done_s"] = now
                out["end"] = data["type"]
                return out


def summary(values: list[float]) -> dict[str, float]:
    ordered = sorted(values)
    return {"median_ms": round(statistics.median(ordered) * 1e3, 2),
            "p90_ms": round(ordered[min(len(ordered) - 1, int(0.9 * len(ordered)))] * 1e3, 2),
            "min_ms": round(ordered[0] * 1e3, 2), "max_ms": round(ordered[-1] * 1e3, 2), "n": len(ordered)}


def request(args: argparse.Namespace, seed: int) -> dict[str, Any]:
    return {"method": args.method, "scene": args.scene, "width": args.size, "height": args.size,
            "params": {**args.params, "seed": seed}, "display": args.display, "buffers": args.buffers,
            "buffer_dtype": "float32"}


async def first_frame(ws_url: str, args: argparse.Namespace) -> dict[str, Any]:
    async with websockets.connect(ws_url, max_size=None) as ws:
        client = Client(ws)
        cold = await client.render(request(args, 10_000), cancel_after_first=True)  # the first of this method
        runs = [await client.render(request(args, 10_001 + i), cancel_after_first=True) for i in range(args.trials)]
        whole = [await client.render(request(args, 20_001 + i)) for i in range(max(1, args.trials // 3))]
    return {"cold_first_frame_ms": round(cold["first_frame_s"] * 1e3, 2),
            "first_frame": summary([r["first_frame_s"] for r in runs]),
            "complete": summary([r["done_s"] for r in whole]),
            "frames_per_render": statistics.median(r["frames"] for r in whole),
            "last_stats": whole[-1].get("stats")}


async def fps(ws_url: str, args: argparse.Namespace, clients: int) -> dict[str, Any]:
    stop = time.perf_counter() + args.duration
    counts: list[tuple[int, int, int]] = []

    async def one(index: int) -> None:
        frames = renders = refused = 0
        async with websockets.connect(ws_url, max_size=None) as ws:
            client = Client(ws)
            seed = 100_000 * (index + 1)
            while time.perf_counter() < stop:
                seed += 1
                try:
                    result = await client.render(request(args, seed))
                except Refused as error:  # the queue was full: wait as told, within the time
                    refused += 1
                    await asyncio.sleep(min(error.message.get("retry_after", 1), max(0.0, stop - time.perf_counter())))
                    continue
                frames += result["frames"]
                renders += 1
        counts.append((frames, renders, refused))

    start = time.perf_counter()
    await asyncio.gather(*(one(i) for i in range(clients)))
    elapsed = time.perf_counter() - start
    frames = sum(c[0] for c in counts)
    per_client = [c[0] / elapsed for c in counts]
    return {"clients": clients, "seconds": round(elapsed, 2), "frames": frames,
            "renders": sum(c[1] for c in counts), "refused": sum(c[2] for c in counts),
            "fps_total": round(frames / elapsed, 2),
            "fps_per_client_median": round(statistics.median(per_client), 2),
            "fps_per_client_min": round(min(per_client), 2)}


async def cancellation(url: str, ws_url: str, args: argparse.Namespace) -> dict[str, Any]:
    before = httpx.get(f"{url}/api/health", timeout=10).json()["pool"]["cancel_stop_ms"]["count"]
    until_started, until_first, until_done = [], [], []
    async with websockets.connect(ws_url, max_size=None) as ws:
        client = Client(ws)
        for i in range(args.trials):
            long = {"method": "pt", "scene": args.scene, "width": args.size, "height": args.size,
                    "params": {"spp": 65536, "seed": 7 + i}, "display": "none"}
            await ws.send(json.dumps(long))
            while True:  # wait for its first frame: it is rendering now
                message = await asyncio.wait_for(ws.recv(), 60)
                if isinstance(message, bytes):
                    break
            result = await client.render(request(args, 50_000 + i))
            until_started.append(result["started_s"])
            until_first.append(result["first_frame_s"])
            until_done.append(result["done_s"])
    stops = httpx.get(f"{url}/api/health", timeout=10).json()["pool"]["cancel_stop_ms"]
    return {"long_render": f"pt {args.size}x{args.size} spp 65536 (progressive)",
            "new_params_to_started": summary(until_started),
            "new_params_to_first_frame": summary(until_first),
            "new_params_to_done": summary(until_done),
            "server_cancel_to_thread_free_ms": {**stops, "count": stops["count"] - before}}


async def main_async(args: argparse.Namespace, url: str) -> dict[str, Any]:
    ws_url = url.replace("http://", "ws://") + "/api/stream"
    methods = [m["name"] for m in httpx.get(f"{url}/api/methods", timeout=10).json()]
    if args.method is None:
        args.method = next(m for m in PREFERRED if m in methods)
    results: dict[str, Any] = {"method": args.method, "size": args.size, "scene": args.scene,
                               "params": args.params, "display": args.display, "buffers": args.buffers,
                               "methods_available": methods,
                               "requested_method": "rsm", "machine": platform.node(), "cpus": os.cpu_count()}
    note = "" if args.method == "rsm" else " (rsm is not registered yet)"
    health = httpx.get(f"{url}/api/health", timeout=10).json()
    print(f"method {args.method} {args.params} at {args.size}x{args.size} on {args.scene}{note}, "
          f"render isolation {health['pool'].get('isolation', 'thread')}")
    results["first_frame"] = await first_frame(ws_url, args)
    print(f"  first frame: median {results['first_frame']['first_frame']['median_ms']} ms "
          f"(cold {results['first_frame']['cold_first_frame_ms']} ms), "
          f"complete {results['first_frame']['complete']['median_ms']} ms")
    results["fps"] = []
    for clients in args.clients:
        r = await fps(ws_url, args, clients)
        results["fps"].append(r)
        print(f"  {clients:2d} clients: {r['fps_total']} frames/s in all, {r['fps_per_client_median']} per client "
              f"(min {r['fps_per_client_min']}), {r['renders']} renders, {r['refused']} refused, {r['seconds']} s")
    results["cancellation"] = await cancellation(url, ws_url, args)
    c = results["cancellation"]
    stop = c["server_cancel_to_thread_free_ms"]
    print(f"  cancellation: new params -> first frame {c['new_params_to_first_frame']['median_ms']} ms "
          f"(idle server: {results['first_frame']['first_frame']['median_ms']} ms); server stop "
          f"{stop['median']} ms median, {stop['max']} ms max")
    results["health"] = httpx.get(f"{url}/api/health", timeout=10).json()
    return results


# the figures compared across isolations: name -> (where in a run's results, higher is better)
FIGURES: dict[str, tuple[tuple[Any, ...], bool]] = {
    "first_frame_median_ms": (("first_frame", "first_frame", "median_ms"), False),
    "complete_median_ms": (("first_frame", "complete", "median_ms"), False),
    "cancel_to_first_frame_median_ms": (("cancellation", "new_params_to_first_frame", "median_ms"), False),
    "server_cancel_stop_median_ms": (("cancellation", "server_cancel_to_thread_free_ms", "median"), False),
}


def figures(run: dict[str, Any]) -> dict[str, float | None]:
    out: dict[str, float | None] = {}
    for name, (path, _) in FIGURES.items():
        value: Any = run
        for key in path:
            value = value.get(key) if isinstance(value, dict) else None
        out[name] = value
    for r in run.get("fps", []):
        out[f"fps_total_{r['clients']}_clients"] = r["fps_total"]
    return out


def spread(values: list[float]) -> dict[str, float]:
    return {"min": round(min(values), 4), "median": round(statistics.median(values), 4),
            "max": round(max(values), 4), "n": len(values)}


def compare(runs: dict[str, list[dict[str, Any]]], before: str, after: str) -> dict[str, Any]:
    """Per figure: each isolation's min/median/max over the runs, and after/before of each run's pair."""
    table: dict[str, Any] = {}
    names = list(dict.fromkeys(k for iso in runs.values() for run in iso for k in figures(run)))
    for name in names:
        entry: dict[str, Any] = {"higher_is_better": name.startswith("fps")}
        for iso, results in runs.items():
            values = [v for v in (figures(r).get(name) for r in results) if v is not None]
            if values:
                entry[iso] = spread(values)
        pairs = [(figures(a).get(name), figures(b).get(name))
                 for a, b in zip(runs.get(after, []), runs.get(before, []))]
        ratios = [a / b for a, b in pairs if a is not None and b]
        if ratios:
            entry["ratio_after_before"] = spread(ratios)
            entry["ratio_per_run"] = [round(r, 4) for r in ratios]
        table[name] = entry
    return table


def print_comparison(table: dict[str, Any], before: str, after: str) -> None:
    print(f"\nafter ({after}) / before ({before}), min / median / max over the runs "
          "(latency: below 1 is faster; throughput: above 1 is more):")
    for name, entry in table.items():
        ratio = entry.get("ratio_after_before")
        if ratio is None:
            continue
        b, a = entry.get(before, {}), entry.get(after, {})
        print(f"  {name:34s} {ratio['min']:6.3f} / {ratio['median']:6.3f} / {ratio['max']:6.3f}   "
              f"({before} median {b.get('median')}, {after} median {a.get('median')})")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a short run (and one run of each isolation)")
    ap.add_argument("--method", help="default: the first of " + ", ".join(PREFERRED) + " the server has")
    ap.add_argument("--scene", default=None, help="default: cornell-spot for rsm (it needs a spot light), else "
                                                  "cornell-box")
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--set", dest="sets", type=assignment, action="append", default=[], metavar="KEY=VALUE",
                    help="a method parameter")
    ap.add_argument("--display", default="png", choices=["png", "jpeg", "none"])
    ap.add_argument("--buffers", default="", help="buffers streamed with every frame (float32), comma-separated: "
                    "what crosses the process boundary besides the image")
    ap.add_argument("--clients", default="1,4,16")
    ap.add_argument("--duration", type=float, default=None, help="seconds per fps measurement")
    ap.add_argument("--trials", type=int, default=None)
    ap.add_argument("--jobs", type=int, default=None, help="render workers of the server (default: its default)")
    ap.add_argument("--isolation", default="thread,process",
                    help="the servers' render_isolation, compared in this order: before,after (one: only that)")
    ap.add_argument("--runs", type=int, default=None, help="runs of each isolation (default 3; 1 with --quick)")
    ap.add_argument("--url", help="a running server instead of starting one")
    ap.add_argument("--out", default=str(ROOT / "out" / "bench"))
    ap.add_argument("--name", default="server_stream", help="the report's file name in --out (NAME.json)")
    args = ap.parse_args()
    args.params = dict(args.sets)
    args.buffers = [b for b in args.buffers.split(",") if b]
    args.clients = [int(c) for c in args.clients.split(",")]
    args.duration = args.duration or (2.0 if args.quick else 6.0)
    args.trials = args.trials or (3 if args.quick else 10)
    isolations = [i.strip() for i in args.isolation.split(",") if i.strip()]
    runs_wanted = args.runs or (1 if args.quick else 3)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    requested_method = args.method

    def one(isolation: str | None) -> dict[str, Any]:
        args.method = requested_method
        process, url = (None, args.url) if args.url else start_server(args.jobs or 2, args.size,
                                                                        out / f"{args.name}.log", isolation)
        try:
            if args.scene is None:
                methods = [m["name"] for m in httpx.get(f"{url}/api/methods", timeout=10).json()]
                method = args.method or next(m for m in PREFERRED if m in methods)
                args.scene = "cornell-spot" if method == "rsm" else "cornell-box"
            return asyncio.run(main_async(args, url))
        finally:
            if process is not None:
                process.terminate()
                try:
                    process.wait(10)
                except subprocess.TimeoutExpired:
                    process.kill()

    runs: dict[str, list[dict[str, Any]]] = {iso: [] for iso in isolations}
    if args.url:
        runs = {"as running": [one(None)]}
    else:
        for r in range(runs_wanted):
            order = isolations if r % 2 == 0 else isolations[::-1]  # alternate who goes first
            for isolation in order:
                print(f"run {r + 1}/{runs_wanted}, render_isolation={isolation}")
                runs[isolation].append(one(isolation))
    before, after = (isolations + isolations)[:2] if len(isolations) > 1 else (isolations[0], isolations[0])
    results: dict[str, Any] = {
        "method": args.method, "scene": args.scene, "size": args.size, "params": args.params,
        "display": args.display, "buffers": args.buffers, "server_jobs": args.jobs or 2, "machine": platform.node(),
        "cpus": os.cpu_count(),
        "before": before, "after": after, "runs_per_isolation": runs_wanted,
        "comparison": compare(runs, before, after) if len(runs) > 1 else None,
        "runs": runs,
    }
    last = next(iter(runs.values()))[-1]
    results.update({k: last[k] for k in ("first_frame", "fps", "cancellation")})  # the older layout: one run
    if results["comparison"]:
        print_comparison(results["comparison"], before, after)
    (out / f"{args.name}.json").write_text(json.dumps(results, indent=1))
    print(f"wrote {out / f'{args.name}.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
