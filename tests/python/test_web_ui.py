"""The browser tests of the web UI (tests/web/, node's test runner driving Debian's headless
Chromium through playwright-core), against a real server on 127.0.0.1 that serves the built UI
(web/dist) and the real lessons, with small limits so that every step renders in a moment.

The server also gets a reference folder with one stored reference (cornell-box at the tests' size,
so the UI's EXR path is used; every other scene's reference is streamed) and a benchmark report.
`make test` builds the UI first; run alone, this test is skipped where the UI is not built, the
npm packages of tests/web are not installed, or there is no Chromium."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

import manylights as ml

from server.server_helpers import free_port, wait_until_serving

ROOT = Path(__file__).resolve().parents[2]
WEB_DIST = ROOT / "web" / "dist"
TESTS = ROOT / "tests" / "web"
CHROMIUM = Path(os.environ.get("ML_CHROMIUM", "/usr/bin/chromium"))
SCREENSHOTS = ROOT / "out" / "web-screenshots"
SIZE = 64  # the server's largest width and height: every step renders at most 64 x 64

pytestmark = pytest.mark.timeout(600)


def missing_prerequisite() -> str | None:
    if not (WEB_DIST / "index.html").is_file():
        return "the web UI is not built (make build, or npm --prefix web run build)"
    if not (TESTS / "node_modules" / "playwright-core").is_dir():
        return "tests/web has no node_modules (make node-deps)"
    if not CHROMIUM.is_file():
        return f"no Chromium at {CHROMIUM}"
    if shutil.which("node") is None:
        return "no node"
    return None


def write_reference(folder: Path) -> None:
    """A stored cornell-box reference at the tests' size, as tests/bench/make_reference.py lays it out."""
    folder.mkdir(parents=True)
    spp, depth, seed = 16, 8, 1000
    session = ml.Session(str(ROOT / "scenes" / "cornell-box.gltf"))
    frame = session.render("pt", width=SIZE, height=SIZE, spp=spp, max_depth=depth, seed=seed)
    name = f"cornell-box-{SIZE}x{SIZE}-pt-spp{spp}-depth{depth}-seed{seed}"
    ml.write_exr(str(folder / f"{name}.exr"), frame.image)
    (folder / f"{name}.json").write_text(json.dumps(
        {"scene": "cornell-box", "width": SIZE, "height": SIZE, "spp": spp, "max_depth": depth, "seed": seed}))


def write_benchmark(folder: Path) -> None:
    """A small error-versus-time report of cornell-box, as tests/bench/error_vs_time.py writes it."""
    report = folder / "error_vs_time" / f"cornell-box-{SIZE}"
    report.mkdir(parents=True)
    rows = ["label,method,relmse,time_s"]
    for label, scale in (("pt", 1.0), ("ir clamped", 0.5)):
        rows += [f"{label},{label.split()[0]},{scale * 0.1 / t},{t}" for t in (0.1, 0.2, 0.4, 0.8, 1.6)]
    (report / "curves.csv").write_text("\n".join(rows) + "\n")
    (report / "summary.json").write_text(json.dumps({"scene": "cornell-box", "size": SIZE}))


@contextmanager
def serving(tmp: Path, limits: dict[str, str]) -> Iterator[str]:
    """A real server of the built UI and the real lessons on 127.0.0.1, with `limits` (its
    MANYLIGHTS_SERVER_* settings); its URL."""
    port = free_port()
    env = {
        **os.environ,
        "PYTHONPATH": str(ROOT / "server"),
        "MANYLIGHTS_SERVER_WEB_DIR": str(WEB_DIST),
        "MANYLIGHTS_SERVER_LESSONS_DIR": str(ROOT / "lessons"),
        "MANYLIGHTS_SERVER_SCENES_DIR": str(ROOT / "scenes"),
        "MANYLIGHTS_SERVER_UPLOADS_DIR": str(tmp / "uploads"),
        "MANYLIGHTS_SERVER_REFERENCE_DIR": str(tmp / "reference"),
        "MANYLIGHTS_SERVER_BENCH_DIR": str(tmp / "bench"),
        "MANYLIGHTS_SERVER_MAX_JOBS": "2",
        "MANYLIGHTS_SERVER_MAX_WS_CLIENTS": "64",
        "MANYLIGHTS_SERVER_LOG_LEVEL": "warning",
        **{f"MANYLIGHTS_SERVER_{k}": v for k, v in limits.items()},
    }
    process = subprocess.Popen([sys.executable, "-m", "manylights_server", "--host", "127.0.0.1", "--port", str(port)],
                               cwd=ROOT, env=env)
    url = f"http://127.0.0.1:{port}"
    try:
        wait_until_serving(process, url)
        yield url
    finally:
        process.terminate()
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()


@pytest.fixture(scope="module")
def web_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    reason = missing_prerequisite()
    if reason:
        pytest.skip(reason)
    tmp = tmp_path_factory.mktemp("web")
    write_reference(tmp / "reference")
    write_benchmark(tmp / "bench")
    with serving(tmp, {"MAX_RESOLUTION": str(SIZE), "MAX_SPP": "16", "MAX_VPLS": "128", "MAX_RENDER_S": "15"}) as url:
        yield url


def run_browser_tests(url: str, files: list[str], extra_env: dict[str, str] | None = None) -> None:
    """node's test runner over `files` of tests/web against the server at `url`; its report is
    printed, a failing test fails the caller."""
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "ML_WEB_URL": url, "ML_SCREENSHOTS": str(SCREENSHOTS), "ML_CHROMIUM": str(CHROMIUM),
           **(extra_env or {})}
    result = subprocess.run(["node", "--test", "--test-concurrency=1", "--test-reporter=spec", *files],
                            cwd=TESTS, env=env, capture_output=True, text=True, timeout=540)
    print(result.stdout[-20000:])
    print(result.stderr[-5000:], file=sys.stderr)
    assert result.returncode == 0, "browser tests failed:\n" + (result.stdout + result.stderr)[-8000:]


def test_web_ui_in_chromium(web_server: str) -> None:
    """Runs tests/web/*.test.mjs against the server with small limits."""
    tests = sorted(str(p) for p in TESTS.glob("*.test.mjs"))
    assert tests, "no browser tests in tests/web"
    run_browser_tests(web_server, tests)


def test_previews_in_chromium(tmp_path: Path) -> None:
    """Runs tests/web/previews.fullsize.mjs against a server at the lessons' own sizes: a preview
    needs a frame of more than twice its 96 x 96 pixels, which the small limits never render."""
    reason = missing_prerequisite()
    if reason:
        pytest.skip(reason)
    frame = ml.Session(str(ROOT / "scenes" / "cornell-box.gltf")).render("ir-gl", width=4, height=4, vpls=1)
    software = "1" if frame.stats["gl"]["software"] else "0"  # the server's workers render on the same device
    with serving(tmp_path, {}) as url:
        run_browser_tests(url, [str(TESTS / "previews.fullsize.mjs")], {"ML_GL_SOFTWARE": software})
