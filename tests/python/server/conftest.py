"""Fixtures of the server tests: settings with small limits, a TestClient app, a lesson fixture, and
a real server (`python -m manylights_server` on 127.0.0.1) for streaming and load tests."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[3]
SERVER_DIR = ROOT / "server"
SCENES = ROOT / "scenes"
if str(SERVER_DIR) not in sys.path:
    sys.path.insert(0, str(SERVER_DIR))

import warnings  # noqa: E402

# starlette's TestClient warns that it would rather have httpx2; httpx is what requirements.txt has
warnings.filterwarnings("ignore", message=".*httpx.*starlette.testclient.*")
from fastapi.testclient import TestClient  # noqa: E402

from manylights_server import create_app  # noqa: E402

from .server_helpers import LIVE_ENV, LiveServer, free_port, small_settings, wait_until_serving  # noqa: E402

LESSON = """---
title: A test lesson
steps:
  - scene: cornell-box
    method: pt
    presets: {spp: 4}
    panels: [image, stages]
    controls: [spp]
  - scene: cornell-box
    method: direct
    panels: [image]
date: 2024-01-01
---
# A test lesson

Some text with $L_o = L_e + \\int f L_i \\cos\\theta$.
"""


@pytest.fixture
def make_client(tmp_path: Path) -> Iterator[Any]:
    """make_client(**settings) -> a TestClient (entered) of a fresh app; all closed at the end."""
    clients: list[TestClient] = []

    def make(**overrides: Any) -> TestClient:
        client = TestClient(create_app(small_settings(tmp_path, **overrides)))
        client.__enter__()
        clients.append(client)
        return client

    yield make
    for client in clients:
        client.__exit__(None, None, None)


@pytest.fixture(scope="module")
def client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    """One app for the read-mostly tests of a module, with a lesson in its lesson folder."""
    tmp = tmp_path_factory.mktemp("app")
    (tmp / "lessons").mkdir()
    (tmp / "lessons" / "01-test-lesson.md").write_text(LESSON)
    with TestClient(create_app(small_settings(tmp))) as c:
        yield c


@pytest.fixture(scope="session")
def live_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    tmp = tmp_path_factory.mktemp("live")
    port = free_port()
    # PYTHONPATH: this checkout's server/ first (the .venv's editable install may be another checkout's)
    env = {**os.environ, **LIVE_ENV, "PYTHONPATH": os.pathsep.join([str(SERVER_DIR), os.environ.get("PYTHONPATH", "")]),
           "MANYLIGHTS_SERVER_REFERENCE_DIR": str(tmp / "references"), "MANYLIGHTS_SERVER_BENCH_DIR": str(tmp / "bench")}
    log = open(tmp / "server.log", "wb")  # noqa: SIM115
    process = subprocess.Popen(
        [sys.executable, "-m", "manylights_server", "--host", "127.0.0.1", "--port", str(port),
         "--scenes", str(SCENES), "--lessons", str(tmp / "lessons"), "--uploads", str(tmp / "uploads"),
         "--web", str(tmp / "web")],
        cwd=str(tmp), env=env, stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        wait_until_serving(process, url, tmp / "server.log")
    except RuntimeError:
        log.close()
        raise
    yield LiveServer(url, f"ws://127.0.0.1:{port}/api/stream", process)
    process.terminate()
    try:
        process.wait(10)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait(5)
    log.close()
