"""The server is a package (server/pyproject.toml) that `make build` installs into the .venv: started
as `python -m manylights_server` or `manylights-server` from any folder, with no PYTHONPATH, it finds
the project's scenes, lessons and web UI by itself; `make run` and the Dockerfile start it so."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import httpx
import pytest

from .server_helpers import free_port, wait_until_serving

ROOT = Path(__file__).resolve().parents[3]
SCRIPT = Path(sys.executable).parent / "manylights-server"
pytestmark = pytest.mark.timeout(120)


def bare_env() -> dict[str, str]:
    """This environment without PYTHONPATH and without the MANYLIGHTS_* settings."""
    return {k: v for k, v in os.environ.items() if k != "PYTHONPATH" and not k.startswith("MANYLIGHTS")}


def test_the_package_declares_its_script_and_dependencies() -> None:
    project = tomllib.loads((ROOT / "server" / "pyproject.toml").read_text())
    assert project["project"]["name"] == "manylights-server"
    assert project["project"]["scripts"] == {"manylights-server": "manylights_server.__main__:main"}
    assert project["tool"]["setuptools"]["packages"] == ["manylights_server"]
    requirements = (ROOT / "requirements.txt").read_text()
    for dependency in project["project"]["dependencies"]:  # `make venv` installs what the package needs
        name = re.split(r"[<>=\[]", dependency)[0]
        assert name == "manylights" or re.search(rf"^{re.escape(name)}\b", requirements, re.MULTILINE), name
    build = project["build-system"]["requires"][0]
    assert re.search(rf"^{re.escape(build)}", requirements, re.MULTILINE), "make builds it without isolation"


def test_make_installs_it_and_make_run_starts_the_script() -> None:
    makefile = (ROOT / "Makefile").read_text()
    assert "install --no-build-isolation --no-deps -q -e ./server" in makefile
    run = makefile.split("\nrun:", 1)[1].split("\n\n", 1)[0]
    assert "$(VENV)/bin/manylights-server --host $(ML_HOST) --port $(ML_PORT)" in run
    assert "PYTHONPATH" not in run


@pytest.mark.parametrize("command", [[sys.executable, "-m", "manylights_server"], [str(SCRIPT)]],
                         ids=["python -m", "script"])
def test_it_starts_from_anywhere_without_pythonpath(command: list[str], tmp_path: Path) -> None:
    # from a folder that is not the project's, with nothing on the path but the .venv's install
    found = subprocess.run([sys.executable, "-c", "import manylights_server, sys; print(manylights_server.__file__)"],
                           cwd=tmp_path, env=bare_env(), capture_output=True, text=True, timeout=60)
    assert found.returncode == 0, f"manylights_server is not installed in {sys.prefix} (make build): {found.stderr}"
    assert Path(found.stdout.strip()).resolve().is_relative_to((ROOT / "server").resolve()) or \
        "site-packages" in found.stdout, found.stdout
    port = free_port()
    log = tmp_path / "server.log"
    env = {**bare_env(), "MANYLIGHTS_SERVER_PRELOAD_SCENES": "[]", "MANYLIGHTS_SERVER_LOG_LEVEL": "warning",
           "MANYLIGHTS_SERVER_REFERENCE_DIR": str(tmp_path / "references")}
    with open(log, "wb") as out:
        process = subprocess.Popen([*command, "--host", "127.0.0.1", "--port", str(port)], cwd=tmp_path, env=env,
                                   stdout=out, stderr=subprocess.STDOUT)
    try:
        url = f"http://127.0.0.1:{port}"
        assert "pt" in wait_until_serving(process, url, log)["methods"]
        # the project's folders, not the working directory's
        scenes = {s["id"] for s in httpx.get(f"{url}/api/scenes", timeout=10).json()}
        assert "cornell-box" in scenes
        lessons = httpx.get(f"{url}/api/lessons", timeout=10).json()
        assert len(lessons) == len(list((ROOT / "lessons").glob("[0-9]*.md"))) > 0
        r = httpx.post(f"{url}/api/render", json={"method": "pt", "width": 8, "height": 8, "params": {"spp": 1}},
                       timeout=60)
        assert r.status_code == 200 and r.content[:4] == b"\x89PNG", r.text[:300]
    finally:
        process.terminate()
        try:
            process.wait(15)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(5)
