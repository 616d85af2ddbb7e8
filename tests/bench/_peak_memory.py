#!/usr/bin/env python3
"""Peak resident memory of one render, in a process of its own (report.py starts one per method, so
that no cache, GL context or allocator pool of another render counts): the resident high-water mark
after importing manylights, after loading the scene, and after the render. Prints one JSON line.

Two figures, which agree when the process was started right: getrusage's ru_maxrss, and VmHWM of
/proc/self/status (the peak RSS of this process image). Linux carries a parent's high-water mark
over fork and exec into the child's ru_maxrss (exec folds the old address space's peak into it): a
child of a 2.7 GB process reported 2.7 GB for every render. So report.py starts, before it grows, a
small spawner (`--serve`: one spec per line on stdin, one JSON line back per render) from which
every measured process starts; their ru_maxrss then equals their VmHWM.

    .venv/bin/python tests/bench/_peak_memory.py '{"scene": "scenes/cornell-box.gltf", "method": "pt",
                                                   "params": {"width": 512, "height": 512}}'
"""

from __future__ import annotations

import json
import resource
import sys
import time


def ru_maxrss_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: kilobytes


def peak_bytes() -> int:
    """VmHWM: this process image's peak resident set."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    return ru_maxrss_bytes()


def current_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize()


def serve() -> None:
    """The spawner: for each spec on stdin, a fresh child process; its JSON line (or why none) back."""
    import subprocess

    out = {"spawner_ru_maxrss_bytes": ru_maxrss_bytes()}
    print(json.dumps(out), flush=True)
    for line in sys.stdin:
        spec = json.loads(line)
        try:
            run = subprocess.run([sys.executable, __file__, json.dumps(spec)], capture_output=True, text=True,
                                 timeout=spec.get("timeout_s", 900))
            lines = [ln for ln in run.stdout.splitlines() if ln.startswith("{")]
            if run.returncode != 0 or not lines:
                reply = {"error": f"exit {run.returncode}: {run.stderr.strip()[-400:]}"}
            else:
                reply = json.loads(lines[-1])
        except subprocess.TimeoutExpired:
            reply = {"error": f"timed out after {spec.get('timeout_s', 900)} s"}
        print(json.dumps(reply), flush=True)


def main() -> None:
    if sys.argv[1] == "--serve":
        serve()
        return
    spec = json.loads(sys.argv[1])
    out: dict[str, object] = {"method": spec["method"], "params": spec["params"], "start_bytes": peak_bytes()}
    import manylights as ml

    out["after_import_bytes"] = peak_bytes()
    session = ml.Session(spec["scene"])
    out["after_load_bytes"] = peak_bytes()
    start = time.perf_counter()
    try:
        frame = session.render(spec["method"], **spec["params"])
    except Exception as error:  # reported, not raised: the parent says why a method has no figure
        out["error"] = f"{type(error).__name__}: {error}"
        print(json.dumps(out))
        return
    out["render_s"] = time.perf_counter() - start
    out["peak_bytes"] = peak_bytes()
    out["ru_maxrss_bytes"] = ru_maxrss_bytes()
    out["resident_after_bytes"] = current_bytes()
    out["session_cache_bytes"] = session.cache_bytes
    out["nonfinite"] = frame.stats.get("nonfinite")
    for key in ("vpl_count", "spp", "light_paths"):
        if key in frame.stats:
            out[key] = frame.stats[key]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
