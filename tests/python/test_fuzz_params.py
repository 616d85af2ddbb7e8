"""The parameter fuzzer: random valid parameter sets drawn from every method's own schema
(ml.methods(), so a method registered later is fuzzed as soon as it exists), combining extremes
(min, just above min, the default, max) with tiny images (1x1 to 16x16), odd cameras and every
shipped scene. test_stress.py tries one extreme at a time; this walks their combinations, which
is where the zero-VPL crashes were (issue 26: `ism` at max_depth 2 with imperfect=false, `ir-gl` at
max_depth 1 with light_vpls=false).

Each case renders in a child process (render_child.py), so a signal death is a test failure that
names the parameter set instead of a dead test runner; a case that takes longer than CASE_TIMEOUT_S
is a hang and fails the same way. A render must give a frame of the asked size with no NaN, infinity
or negative radiance (image and buffers), or refuse with ml.ParameterError naming a parameter (or
ml.SceneError where the scene lacks what the method needs).

Parameters that cost work (spp, vpls, shadow_map_res, ...) are drawn up to WORK_CAPS, not to their
schema maximum: this test looks for crashes, not for slow renders (test_stress.py and the memory
budget's tests take the maxima). Every crash it ever found is a named case in REGRESSIONS.

`make test` runs a fixed set of cases (derandomised, ML_FUZZ_EXAMPLES per method, about a minute in
all); `make fuzz` runs tests/fuzz/params.py: fresh random cases, many more, and the same walk
against the module built with AddressSanitizer and UndefinedBehaviorSanitizer (ML_FUZZ_PYTHONPATH,
ML_FUZZ_PRELOAD), where any report aborts the child and fails the case."""

from __future__ import annotations

import json
import math
import os
import select
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import manylights as ml
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
SCENES = ROOT / "scenes"
SCENE_FILES = sorted(str(p) for p in SCENES.iterdir() if p.suffix in (".gltf", ".glb"))

METHODS = {m["name"]: m for m in ml.methods()}
EXAMPLES = int(os.environ.get("ML_FUZZ_EXAMPLES", "30"))  # cases per method
RANDOM = os.environ.get("ML_FUZZ_RANDOM", "") == "1"  # fresh cases each run (make fuzz)
CASE_TIMEOUT_S = float(os.environ.get("ML_FUZZ_CASE_TIMEOUT_S", "90"))
LOG = Path(os.environ.get("ML_FUZZ_LOG", ROOT / "out" / "fuzz" / "params.jsonl"))

MAX_SIDE = 16
WORK_CAPS: dict[str, float] = {
    "spp": 4, "vpls": 256, "bias_samples": 4, "gather_spp": 2, "path_count": 8, "shadow_map_res": 32,
    "rsm_res": 64, "ism_points": 1024, "frame": 6, "new_vpls": 16, "path_hold": 6, "max_depth": 32,
}
# Cameras a user can send: looking at nothing (no receiver at all), pressed against a wall, inside
# the scene's walls, and the widest and narrowest fields of view the schema takes.
CAMERAS: list[dict[str, Any] | None] = [
    None,
    {"eye": [0.0, 1.0, 50.0], "target": [0.0, 1.0, 100.0], "up": [0.0, 1.0, 0.0], "yfov_deg": 30.0},
    {"eye": [0.0, 1.0, -0.999], "target": [0.0, 1.0, -2.0], "up": [0.0, 1.0, 0.0], "yfov_deg": 178.9},
    {"eye": [0.3, 0.2, 0.1], "target": [0.3, 0.2, 0.0], "up": [1.0, 0.0, 0.0], "yfov_deg": 0.11},
    {"eye": [0.0, 5.0, 0.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 0.0, 1.0], "yfov_deg": 90.0},
]
PIXELS: list[list[int] | None] = [None, [0, 0], [15, 15], [-1, 0], [0, -5], [16, 16], [100000, 3]]
# A clear refusal: a parameter out of what the scene allows (naming it), or a scene that lacks what
# the method needs (rsm without a spot or directional light).
ACCEPTED_ERRORS = {"ParameterError", "SceneError"}

# Every crash the walk found, kept as it was found (scene, method, params).
REGRESSIONS: dict[str, dict[str, Any]] = {
    "ism-classic-maps-without-vpls": {  # max_depth 2: no bounce, so no VPL and an atlas of no tile
        "scene": "cornell-box.gltf", "method": "ism",
        "params": {"width": 16, "height": 16, "max_depth": 2, "imperfect": False}},
    "ir-gl-without-vpls": {  # max_depth 1 and light_vpls false: not even the lights' own VPLs
        "scene": "cornell-box.gltf", "method": "ir-gl",
        "params": {"width": 16, "height": 16, "max_depth": 1, "light_vpls": False}},
}


class Crash(AssertionError):
    pass


class Child:
    """One render process, restarted after a death; its sessions persist between cases."""

    def __init__(self) -> None:
        self.proc: subprocess.Popen[str] | None = None
        self.cases = 0
        # the child's stderr (a sanitizer's report, warnings): a file, as a pipe nobody reads fills up
        self.stderr = tempfile.TemporaryFile(mode="w+")

    def start(self) -> subprocess.Popen[str]:
        env = dict(os.environ)
        if os.environ.get("ML_FUZZ_PYTHONPATH"):
            env["PYTHONPATH"] = os.environ["ML_FUZZ_PYTHONPATH"]
        if os.environ.get("ML_FUZZ_PRELOAD"):
            env["LD_PRELOAD"] = os.environ["ML_FUZZ_PRELOAD"]
        self.stderr.seek(0)
        self.stderr.truncate()
        return subprocess.Popen([sys.executable, str(HERE / "render_child.py")], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, stderr=self.stderr, text=True, env=env, cwd=str(ROOT))

    def stop(self) -> str:
        """Ends the process; what it wrote to stderr (a sanitizer's report, a Python traceback)."""
        if self.proc is None:
            return ""
        proc, self.proc = self.proc, None
        if proc.poll() is None:
            proc.kill()
        try:
            proc.communicate(timeout=10)
        except (subprocess.TimeoutExpired, ValueError):
            pass
        self.stderr.seek(0)
        err = self.stderr.read()
        # a report's first lines say what went wrong; keep them, and the end
        for marker in ("ERROR: AddressSanitizer", "runtime error:", "Traceback"):
            if marker in err:
                err = err[max(0, err.index(marker) - 200):]
                break
        return err

    def run(self, case: dict[str, Any]) -> dict[str, Any]:
        if self.proc is None or self.proc.poll() is not None:
            self.proc = self.start()
        self.cases += 1
        assert self.proc.stdin and self.proc.stdout
        try:
            self.proc.stdin.write(json.dumps(case, allow_nan=True) + "\n")
            self.proc.stdin.flush()
        except BrokenPipeError:
            pass
        ready, _, _ = select.select([self.proc.stdout], [], [], CASE_TIMEOUT_S)
        line = self.proc.stdout.readline() if ready else ""
        if line:
            return json.loads(line)
        hung = not ready
        try:
            code = None if hung else self.proc.wait(timeout=10)  # EOF: the process is ending
        except subprocess.TimeoutExpired:
            code = None
        err = self.stop()
        what = (f"hung (no answer in {CASE_TIMEOUT_S:g} s)" if hung
                else f"killed by signal {-code}" if code is not None and code < 0 else f"exited with {code}")
        raise Crash(f"the render process {what} on {describe(case)}\n{err[:6000]}")


def describe(case: dict[str, Any]) -> str:
    return f"{case['method']} on {Path(case['scene']).name} with {json.dumps(case['params'], allow_nan=True)}"


def log_case(case: dict[str, Any], answer: dict[str, Any] | str) -> None:
    LOG.parent.mkdir(parents=True, exist_ok=True)
    with LOG.open("a") as f:
        f.write(json.dumps({"case": case, "answer": answer, "t": time.time()}, allow_nan=True) + "\n")


def check(case: dict[str, Any], answer: dict[str, Any]) -> None:
    method = case["method"]
    if answer["outcome"] == "error":
        kind, field = answer["type"], answer.get("field") or ""
        assert kind in ACCEPTED_ERRORS, f"{describe(case)} raised {kind}: {answer['message']}"
        if kind == "SceneError":
            return
        names = {p["name"] for p in METHODS[method]["params"]}
        assert field.split(".")[0] in names, f"{describe(case)}: the error names no parameter ({field!r}): " \
                                             f"{answer['message']}"
        return
    w, h = case["params"].get("width", 0), case["params"].get("height", 0)
    assert answer["shape"] == [h, w, 3], f"{describe(case)} gave an image of shape {answer['shape']}"
    assert answer["nonfinite"] == 0 and answer["stats_nonfinite"] == 0, \
        f"{describe(case)}: {answer['nonfinite']} non-finite values (stats say {answer['stats_nonfinite']})"
    assert answer["negative"] == 0, f"{describe(case)}: {answer['negative']} negative values"
    bad = {name: n for name, n in answer["buffers"].items() if n}
    assert not bad, f"{describe(case)}: non-finite values in buffers {bad}"


# --------------------------------------------------------------------------------------------------
# Strategies from the schema


def just_above(x: float) -> float:
    return math.nextafter(x, math.inf) if x != 0.0 else 1e-30


def value_strategy(spec: dict[str, Any]) -> st.SearchStrategy[Any]:
    kind, name = spec["type"], spec["name"]
    if kind == "boolean":
        return st.booleans()
    if kind == "choice":
        return st.sampled_from(spec["choices"])
    if kind == "camera":
        return st.sampled_from(CAMERAS)
    if kind == "pixel":
        return st.sampled_from(PIXELS)
    lo, hi = float(spec["min"]), float(spec["max"])  # the JSON schema spells infinity "inf"
    hi = min(hi, WORK_CAPS.get(name, hi))
    default = min(max(float(spec["default"]), lo), hi)
    if kind == "integer":
        lo_i, hi_i = int(lo), int(hi)
        if spec.get("values") == "powers_of_two":  # the only integers of the range it takes
            return st.sampled_from([1 << k for k in range(63) if lo_i <= 1 << k <= hi_i])
        if spec.get("values") == "even":
            return value_strategy({**spec, "values": None, "min": -(-lo_i // 2), "max": hi_i // 2,
                                   "default": int(default) // 2}).map(lambda half: 2 * half)
        edges = sorted({lo_i, min(lo_i + 1, hi_i), int(default), hi_i})
        return st.sampled_from(edges) | st.integers(lo_i, hi_i)
    edges = sorted({lo, just_above(lo), default, hi})
    finite_hi = hi if math.isfinite(hi) else 1e30
    return st.sampled_from(edges) | st.floats(lo, finite_hi, allow_nan=False)


def case_strategy(method: str) -> st.SearchStrategy[dict[str, Any]]:
    specs = [p for p in METHODS[method]["params"] if p["name"] not in ("width", "height")]
    optional = {p["name"]: value_strategy(p) for p in specs}
    side = st.sampled_from([1, 2, 3, MAX_SIDE]) | st.integers(1, MAX_SIDE)
    params = st.fixed_dictionaries({"width": side, "height": side}, optional=optional)
    return st.fixed_dictionaries({"scene": st.sampled_from(SCENE_FILES), "method": st.just(method),
                                  "params": params})


def gl_available() -> bool:
    try:
        ml.Session(str(SCENES / "cornell-box.gltf")).render("ir-gl", width=1, height=1, vpls=1)
    except ml.DeviceUnavailableError:
        return False
    return True


GL = gl_available()


@pytest.fixture(scope="module")
def child():
    c = Child()
    yield c
    c.stop()


def run_case(child: Child, case: dict[str, Any]) -> None:
    try:
        answer = child.run(case)
    except Crash as crash:
        log_case(case, str(crash).splitlines()[0])
        raise
    log_case(case, answer)
    check(case, answer)


def needs_device(method: str) -> None:
    if METHODS[method]["visibility"] != "rays" and not GL:
        pytest.skip(f"{method} needs a GL device")


@pytest.mark.timeout(0)
@pytest.mark.parametrize("method", sorted(METHODS))
def test_random_parameter_sets(method: str, child: Child) -> None:
    needs_device(method)

    @settings(max_examples=EXAMPLES, deadline=None, database=None, derandomize=not RANDOM,
              suppress_health_check=list(HealthCheck), print_blob=True)
    @given(case=case_strategy(method))
    def walk(case: dict[str, Any]) -> None:
        run_case(child, case)

    walk()


@pytest.mark.parametrize("name", sorted(REGRESSIONS))
def test_regression(name: str, child: Child) -> None:
    case = dict(REGRESSIONS[name])
    needs_device(case["method"])
    case["scene"] = str(SCENES / case["scene"])
    run_case(child, case)


def test_a_crash_is_a_failure_that_names_the_case(child: Child) -> None:
    """The harness itself: a child that dies by a signal is reported with the case, and the next
    case gets a fresh child."""
    case = {"scene": str(SCENES / "cornell-box.gltf"), "method": "pt", "params": {"width": 1, "height": 1}}
    assert child.run(case)["outcome"] == "frame"
    # (under AddressSanitizer the segfault is its report and an abort: signal 6)
    with pytest.raises(Crash, match=r"killed by signal (11|6) on pt on cornell-box.gltf"):
        child.run({**case, "signal": 11})
    assert child.run(case)["outcome"] == "frame"
