#!/usr/bin/env python3
"""The server's memory with the stage caches' one budget (issue 23 §3): a real server renders every
scene with every method (REST, each method's defaults, at --size), two clients at once walking the
list in opposite orders so that both render workers load every scene, and the resident memory of the
server and every process under it (its render workers, their fork server) is sampled all along.

The claim checked: the peak stays within

    the server at rest (RSS once it serves, its workers started and cornell-box preloaded)
    + the stage caches' budget (MANYLIGHTS_SERVER_STAGE_CACHE_BYTES, all workers together)
    + OVERHEAD_PER_WORKER for each worker: what the budget does not hold (the scenes a worker keeps
      loaded, max_sessions_per_worker of them; the GL driver's state and buffers; one render's own
      buffers and its frames' shared memory; the allocator's free pages)

Side by side in one run: the same walk with the budget given (default the server's, 1.5 GiB), with a
budget of 0 (nothing cached: what the walk costs outside the caches) and with no budget to speak of
(64 GiB: what the caches would hold, as before the budget, when each scene's session had 512 MiB of
its own). JSON in out/bench/server_memory.json.

    .venv/bin/python tests/bench/server_memory.py [--quick] [--size 256x192] [--budget-mib 1536]
        [--jobs 2] [--configs budget,zero,unbounded]

tests/python/server/test_server_memory.py runs walk() at a small size with a small budget.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python" / "server"))
from server_helpers import every_worker_ready, free_port, tree_rss_bytes, wait_until_serving  # noqa: E402  (the server tests')

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "out" / "bench"
MIB = 1 << 20
# What a worker holds outside the budget, at most, at the lessons' size (256x192) and the methods'
# defaults: llvmpipe's GL state and compiled shaders, Embree's and the render threads' own memory
# (some 130 MiB once it rendered cornell-box), its scenes (cathedral.glb: 20 MiB loaded, 100 MiB
# more once rendered, its GL geometry), a render's own buffers (its maps while the GL driver holds
# them too, its sums and frames), the frames' memfds (4 kept) and what glibc keeps of freed pages.
# Measured on 2 busy cores: the zero-budget walk peaks 560 MiB a worker over the server at rest, the
# 1.5 GiB one 585 MiB over rest + budget.
OVERHEAD_PER_WORKER = 640 * MIB


class Sampler(threading.Thread):
    """The peak of the tree's total RSS, sampled every `period` seconds."""

    def __init__(self, pid: int, period: float = 0.05) -> None:
        super().__init__(daemon=True)
        self.pid, self.period = pid, period
        self.peak = 0
        self.samples = 0
        self._halt = threading.Event()

    def run(self) -> None:
        while not self._halt.is_set():
            self.peak = max(self.peak, tree_rss_bytes(self.pid))
            self.samples += 1
            self._halt.wait(self.period)

    def stop(self) -> int:
        self._halt.set()
        self.join(5)
        return self.peak


@dataclass
class Server:
    process: subprocess.Popen[bytes]
    url: str
    log: Path
    folder: Path

    def rss(self) -> int:
        return tree_rss_bytes(self.process.pid)

    def health(self) -> dict[str, Any]:
        return httpx.get(f"{self.url}/api/health", timeout=30).json()

    def stop(self) -> None:
        self.process.terminate()
        try:
            self.process.wait(15)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(5)


def start(budget_bytes: int, *, jobs: int, max_resolution: int, folder: Path, extra: dict[str, str] | None = None,
          port: int) -> Server:
    """`python -m manylights_server` of this checkout with the budget, serving once its workers are ready."""
    folder.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "server"), os.environ.get("PYTHONPATH", "")]),
           "MANYLIGHTS_SERVER_STAGE_CACHE_BYTES": str(budget_bytes), "MANYLIGHTS_SERVER_MAX_JOBS": str(jobs),
           "MANYLIGHTS_SERVER_MAX_RESOLUTION": str(max_resolution), "MANYLIGHTS_SERVER_MAX_RENDER_S": "120",
           "MANYLIGHTS_SERVER_MAX_WAIT_S": "600", "MANYLIGHTS_SERVER_RESULT_ENTRIES": "1",
           "MANYLIGHTS_SERVER_RESULT_BYTES": str(1 * MIB), "MANYLIGHTS_SERVER_LOG_LEVEL": "warning",
           "MANYLIGHTS_SERVER_REFERENCE_DIR": str(folder / "references"), **(extra or {})}
    log = folder / "server.log"
    with open(log, "wb") as out:
        process = subprocess.Popen([sys.executable, "-m", "manylights_server", "--host", "127.0.0.1", "--port", str(port),
                                    "--scenes", str(ROOT / "scenes"), "--uploads", str(folder / "uploads"),
                                    "--web", str(folder / "web")],
                                   cwd=str(folder), env=env, stdout=out, stderr=subprocess.STDOUT)
    server = Server(process, f"http://127.0.0.1:{port}", log, folder)
    wait_until_serving(process, server.url, log, timeout_s=120, ready=every_worker_ready)
    return server


@dataclass
class Walk:
    renders: list[dict[str, Any]] = field(default_factory=list)
    rss_start: int = 0
    rss_peak: int = 0
    rss_end: int = 0
    seconds: float = 0.0
    stage_cache: dict[str, Any] = field(default_factory=dict)

    @property
    def failed(self) -> list[dict[str, Any]]:
        """Renders not answered with an image, but for the methods a scene cannot have (rsm needs a
        spot or directional light: a 422 on the scene)."""
        return [r for r in self.renders
                if r["status"] != 200 and not (r["status"] == 422 and '"field":"scene"' in r.get("detail", ""))]


def walk(server: Server, width: int, height: int, clients: int = 2) -> Walk:
    """Every scene with every method (its defaults) at width x height, by `clients` clients at once,
    the k-th walking the list rotated by k/clients of its length; the RSS sampled all along."""
    scenes = [s["id"] for s in httpx.get(f"{server.url}/api/scenes", timeout=30).json()]
    methods = [m["name"] for m in httpx.get(f"{server.url}/api/methods", timeout=30).json()]
    todo = [(scene, method) for scene in scenes for method in methods]
    result = Walk(rss_start=server.rss())
    sampler = Sampler(server.process.pid)
    sampler.start()
    start = time.monotonic()

    def client(k: int) -> list[dict[str, Any]]:
        shift = k * len(todo) // clients
        out = []
        with httpx.Client(base_url=server.url, timeout=600) as http:
            for scene, method in todo[shift:] + todo[:shift]:
                t0 = time.monotonic()
                r = http.post("/api/render", json={"scene": scene, "method": method, "width": width,
                                                   "height": height, "format": "png"})
                out.append({"scene": scene, "method": method, "status": r.status_code,
                            "seconds": round(time.monotonic() - t0, 3),
                            **({"detail": r.text[:300]} if r.status_code != 200 else {})})
        return out

    with ThreadPoolExecutor(clients) as pool:
        for rows in pool.map(client, range(clients)):
            result.renders.extend(rows)
    result.seconds = time.monotonic() - start
    result.rss_peak = sampler.stop()
    result.rss_end = server.rss()
    result.stage_cache = server.health()["stage_cache"]
    return result


def limit(rss_start: int, budget: int, jobs: int) -> int:
    """The most the server may hold: at rest, plus the budget, plus what the budget does not hold."""
    return rss_start + budget + jobs * OVERHEAD_PER_WORKER


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="128x96, the budget and zero configurations")
    parser.add_argument("--size", default="256x192")
    parser.add_argument("--budget-mib", type=int, default=1536)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--configs", default="budget,zero,unbounded")
    args = parser.parse_args()
    if args.quick:
        args.size, args.configs = "128x96", "budget,zero"
    width, height = (int(v) for v in args.size.split("x"))
    budgets = {"budget": args.budget_mib * MIB, "zero": 0, "unbounded": 64 << 30}
    report: dict[str, Any] = {"size": [width, height], "jobs": args.jobs, "overhead_per_worker_bytes": OVERHEAD_PER_WORKER,
                              "configs": {}}
    with tempfile.TemporaryDirectory(prefix="ml-server-memory-") as tmp:
        for name in args.configs.split(","):
            budget = budgets[name]
            server = start(budget, jobs=args.jobs, max_resolution=max(width, height), folder=Path(tmp) / name,
                           port=free_port())
            try:
                w = walk(server, width, height, clients=args.jobs)
            finally:
                server.stop()
            bound = limit(w.rss_start, budget, args.jobs)
            entry = {"budget_bytes": budget, "renders": len(w.renders), "failed": w.failed, "seconds": round(w.seconds, 1),
                     "rss_start_mib": round(w.rss_start / MIB, 1), "rss_peak_mib": round(w.rss_peak / MIB, 1),
                     "rss_end_mib": round(w.rss_end / MIB, 1), "limit_mib": round(bound / MIB, 1),
                     "within": w.rss_peak <= bound, "stage_cache": w.stage_cache,
                     "slowest": sorted(w.renders, key=lambda r: -r["seconds"])[:5]}
            report["configs"][name] = entry
            print(f"{name:>10}: budget {budget / MIB:8.0f} MiB  RSS start {entry['rss_start_mib']:7.1f}  peak "
                  f"{entry['rss_peak_mib']:7.1f}  end {entry['rss_end_mib']:7.1f} MiB  (limit {entry['limit_mib']:.0f}"
                  f"{'' if entry['within'] or name == 'unbounded' else ' EXCEEDED'})  caches hold "
                  f"{w.stage_cache['bytes'] / MIB:.1f} MiB, {w.stage_cache['evictions']} evictions; "
                  f"{len(w.renders)} renders ({len(w.failed)} failed) in {w.seconds:.0f} s", flush=True)
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / "server_memory.json"
    path.write_text(json.dumps(report, indent=1))
    print(f"wrote {path}")
    failed = [name for name, e in report["configs"].items() if name != "unbounded" and (not e["within"] or e["failed"])]
    if failed:
        raise SystemExit(f"server_memory: {', '.join(failed)} exceeded the limit or had failed renders")


if __name__ == "__main__":
    main()
