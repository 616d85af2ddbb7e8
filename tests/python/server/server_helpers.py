"""Helpers of the server tests (files to upload, the real server's handle); imported by tests."""

from __future__ import annotations

import base64
import json
import socket
import struct
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

SCENES = Path(__file__).resolve().parents[3] / "scenes"


def small_settings(tmp_path: Path, **overrides: Any) -> Any:
    """Settings with small limits and folders under tmp_path (a manylights_server.Settings)."""
    from manylights_server import Settings

    values: dict[str, Any] = {
        "scenes_dir": SCENES,
        "uploads_dir": tmp_path / "uploads",
        "lessons_dir": tmp_path / "lessons",
        "web_dir": tmp_path / "web-dist",
        "reference_dir": tmp_path / "references",  # never the project's out/ (references are made now)
        "bench_dir": tmp_path / "bench",
        "max_resolution": 64,
        "max_spp": 16,
        "max_vpls": 256,
        "max_render_s": 5.0,
        "max_jobs": 2,
        "log_level": "warning",
        "preload_scenes": ["cornell-box"],
    }
    values.update(overrides)
    return Settings(**values)


# --- scenes for uploads ---------------------------------------------------------------------------------

def embedded_gltf() -> bytes:
    """scenes/cornell-box.gltf with its buffer as a data: URI (an acceptable upload)."""
    doc = json.loads((SCENES / "cornell-box.gltf").read_text())
    for buffer in doc["buffers"]:
        data = (SCENES / buffer["uri"]).read_bytes()
        buffer["uri"] = "data:application/octet-stream;base64," + base64.b64encode(data).decode()
    return json.dumps(doc).encode()


def glb(doc: dict[str, Any] | None = None, binary: bytes | None = None) -> bytes:
    """A GLB of cornell-box (or of `doc` + `binary`)."""
    if doc is None:
        doc = json.loads((SCENES / "cornell-box.gltf").read_text())
        binary = (SCENES / doc["buffers"][0]["uri"]).read_bytes()
        del doc["buffers"][0]["uri"]
    text = json.dumps(doc).encode()
    text += b" " * ((-len(text)) % 4)
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text
    if binary is not None:
        binary += b"\0" * ((-len(binary)) % 4)
        chunks += struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<III", 0x46546C67, 2, 12 + len(chunks)) + chunks


# --- a real server -------------------------------------------------------------------------------------

def wait_until_serving(process: subprocess.Popen[bytes], url: str, log: Path | None = None, timeout_s: float = 60.0,
                       ready: Callable[[dict[str, Any]], bool] = lambda health: True) -> dict[str, Any]:
    """/api/health of the server `process` started at `url`, once it answers 200 and `ready(health)`
    holds (e.g. every worker preloaded); RuntimeError with the tail of its `log` if it exits first, and
    the process killed if it does not serve within timeout_s."""
    import httpx

    deadline = time.monotonic() + timeout_s
    while True:
        if process.poll() is not None:
            tail = log.read_text(errors="replace")[-3000:] if log is not None and log.exists() else ""
            raise RuntimeError(f"the server exited ({process.returncode}): {tail}")
        try:
            response = httpx.get(f"{url}/api/health", timeout=2)
            if response.status_code == 200 and ready(response.json()):
                return response.json()
        except httpx.HTTPError:
            pass
        if time.monotonic() > deadline:
            process.kill()
            raise RuntimeError(f"the server did not serve within {timeout_s:.0f} s")
        time.sleep(0.2)


def every_worker_ready(health: dict[str, Any]) -> bool:
    """Every render worker started and preloaded its scenes."""
    return health["pool"]["ready"] == health["pool"]["workers"]


@dataclass
class LiveServer:
    url: str
    ws_url: str
    process: subprocess.Popen[bytes]

    def rss_bytes(self) -> int:
        """Resident memory of the server and every process under it (its render workers, their fork
        server): what the server costs the machine."""
        return tree_rss_bytes(self.process.pid)


def tree_rss_bytes(root: int) -> int:
    """Resident memory of `root` and every process under it (also tests/bench/server_memory.py's)."""
    return sum(_rss(pid) for pid in _tree(root))


def _rss(pid: int) -> int:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    except OSError:  # gone meanwhile
        pass
    return 0


def _tree(root: int) -> list[int]:
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(entry.name))
    out, todo = [], [root]
    while todo:
        pid = todo.pop()
        out.append(pid)
        todo.extend(children.get(pid, []))
    return out


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


LIVE_ENV = {
    "MANYLIGHTS_SERVER_MAX_RESOLUTION": "128",
    "MANYLIGHTS_SERVER_MAX_SPP": "4096",
    "MANYLIGHTS_SERVER_MAX_RENDER_S": "10",
    "MANYLIGHTS_SERVER_MAX_JOBS": "2",
    "MANYLIGHTS_SERVER_MAX_QUEUE": "6",
    "MANYLIGHTS_SERVER_MAX_QUEUE_PER_CLIENT": "6",
    "MANYLIGHTS_SERVER_MAX_WS_CLIENTS": "12",
    "MANYLIGHTS_SERVER_MAX_WAIT_S": "15",
    "MANYLIGHTS_SERVER_LOG_LEVEL": "warning",
}




# --- a WebSocket client for the tests -------------------------------------------------------------------

def receive(ws: Any, timeout: float = 30.0) -> tuple[str, dict[str, Any], bytes]:
    """("text", message, b"") or ("binary", header, payload) from a websockets sync connection."""
    from manylights_server.encoding import parse_ws_message

    message = ws.recv(timeout=timeout)
    if isinstance(message, str):
        return "text", json.loads(message), b""
    header, payload = parse_ws_message(message)
    return "binary", header, payload


def until_end(ws: Any, render: int | None = None, timeout: float = 60.0) -> list[tuple[str, dict[str, Any], bytes]]:
    """Every message up to and including the done/error/cancelled message (of `render`, if given)."""
    out = []
    while True:
        kind, message, payload = receive(ws, timeout)
        out.append((kind, message, payload))
        if kind == "text" and message["type"] in ("done", "error", "cancelled") and (
                render is None or message.get("render") == render):
            return out
