"""The glTF-loader fuzzer, briefly (`make fuzz` runs it for FUZZ_SECONDS): it builds with clang in
build/fuzz, every committed crash input (tests/fuzz/regressions/) loads without a crash under the
sanitizers, and a short run from the seed corpus finds no crash. The same inputs also go through the
Python module (the gcc build with Debian's tinygltf): a clear SceneError or a sound scene."""

from __future__ import annotations

import importlib.util
import os
import shutil
import sys
from pathlib import Path
from types import ModuleType

import manylights as ml
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
FUZZ = ROOT / "tests" / "fuzz"
SMOKE_SECONDS = int(os.environ.get("FUZZ_SMOKE_SECONDS", "20"))


def load_runner() -> ModuleType:
    name = "manylights_fuzz_run"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, FUZZ / "run.py")
        assert spec and spec.loader
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


REGRESSIONS = sorted(p for p in (FUZZ / "regressions").glob("*") if p.is_file() and not p.name.startswith("."))
# What the loader says of the inputs that crashed the renderer (found by tests/python/test_stress.py):
# every method aborted in Embree (a ray from beyond +-1.8e18, or with a NaN direction).
EXPECTED = {
    "light-beyond-the-coordinate-range.gltf": "moves light 0 beyond 1e15 m of the origin",
    "camera-up-along-its-view.gltf": "its up is parallel to its view direction",
    "camera-far-from-the-origin.gltf": None,  # loads, with a camera that has a view direction
}


@pytest.fixture(scope="module")
def fuzzer() -> Path:
    return load_runner().build(ROOT / "build" / "fuzz")


@pytest.mark.timeout(900)  # the first build of the fuzzer compiles tinygltf with the sanitizers
def test_committed_crash_inputs_no_longer_crash(fuzzer: Path) -> None:
    result = load_runner().run_regressions(fuzzer)
    assert result.returncode == 0, (result.stdout + result.stderr)[-4000:]


@pytest.mark.timeout(SMOKE_SECONDS + 300)
def test_a_short_fuzzing_run_finds_no_crash(fuzzer: Path, tmp_path: Path) -> None:
    runner = load_runner()
    runner.write_seeds(tmp_path / "seeds")
    result = runner.fuzz(fuzzer, tmp_path / "corpus", tmp_path / "seeds", SMOKE_SECONDS, tmp_path / "crashes")
    tail = "\n".join(result.log.splitlines()[-60:])
    assert result.returncode == 0, f"the fuzzer crashed on {result.crashes}:\n{tail}"
    assert result.executions > 100, tail  # it did run


@pytest.mark.parametrize("crash", REGRESSIONS, ids=[p.name for p in REGRESSIONS])
def test_crash_input_is_a_clear_scene_error_in_the_module(crash: Path, tmp_path: Path) -> None:
    # As the fuzzer loaded it: beside the scenes' .bin buffers, as fuzz.gltf (the loader tells .glb
    # by its magic, not its name).
    for binary in (ROOT / "scenes").glob("*.bin"):
        shutil.copy(binary, tmp_path / binary.name)
    path = tmp_path / "fuzz.gltf"
    path.write_bytes(crash.read_bytes())
    expected = EXPECTED.get(crash.name, ...)  # ...: either a clear error or a sound scene
    try:
        session = ml.Session(str(path))
    except ml.SceneError as error:
        assert str(error).startswith("fuzz.gltf: ") and len(str(error)) > len("fuzz.gltf: "), str(error)
        assert expected is ... or (expected is not None and expected in str(error)), (expected, str(error))
        return
    assert expected is ... or expected is None, f"{crash.name} loads; expected a SceneError with {expected!r}"
    data = session.scene_data()
    for key in ("positions", "normals"):
        assert np.isfinite(data[key]).all(), key
    assert (np.asarray(data["triangles"]) < len(data["positions"])).all()
    if data["camera"] is not None:
        eye, target, up = (np.asarray(data["camera"][k], dtype=np.float32) for k in ("eye", "target", "up"))
        assert np.linalg.norm(np.cross(target - eye, up)) > 0.0, data["camera"]  # a view direction and an up
        frame = session.render("pt", width=2, height=2, spp=1)  # and rays that Embree takes
        assert frame.stats["nonfinite"] == 0
