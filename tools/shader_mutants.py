#!/usr/bin/env python3
"""Mutation checks of the GL shaders: each mutant is a copy of backend/src/gl/shaders with one
deliberate bug, and the tests named with it (plus the C++ GL tests) must fail on it. The module and
the C++ tests load their shaders at run time from MANYLIGHTS_SHADER_DIR, so nothing is rebuilt.
A mutant that survives is a gap in the tests. About a minute per mutant.

    python3 tools/shader_mutants.py [NAME-PART ...]   # all mutants, or those whose name has a part

Needs the .venv's module and build/lead/manylights_tests (ML_BUILD_TESTS=ON; override with
MANYLIGHTS_CPP_TESTS). Each mutant's old text must occur once in its shader: when a shader changes,
update its mutants here."""
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHADERS = ROOT / "backend" / "src" / "gl" / "shaders"
CPP_TESTS = Path(os.environ.get("MANYLIGHTS_CPP_TESTS", ROOT / "build" / "lead" / "manylights_tests"))
CPP_FILTER = "--gtest_filter=Gl*:PullPush*:Ism*"
T_IRGL = ["tests/python/test_ir_gl.py"]
T_RSM = ["tests/python/test_rsm.py"]
T_ISM = ["tests/python/test_ism.py"]

# (name, shader, text, replacement, the pytest files that must catch it)
MUTANTS = [
    ("gather: no shadow test", "vpl_gather.comp", "visible(int(v_intensity.w), r.position.xyz, r.ng.xyz, directional, shared_vpl)", "true", T_IRGL),
    ("gather: VPL cosine dropped", "vpl_gather.comp", "ns_d * np_d / (d2 * d2)", "ns_d / (d2 * sqrt(d2))", T_IRGL),
    ("gather: interleave weight 1", "vpl_gather.comp", "add(j, r, valid * float(n2),", "add(j, r, valid,", T_IRGL),
    ("gather: no slope bias", "vpl_gather.comp", "distance * (shadow_bias + texel * tan_theta)", "distance * shadow_bias", T_IRGL),
    ("lookup: paraboloid warp off", "shadow_lookup.glsl", "d.xy / (1.0 + max(d.z, 0.0))", "d.xy / (1.0 + 0.8 * max(d.z, 0.0))", T_IRGL),
    ("lookup: cube faces swapped", "shadow_lookup.glsl", "(positive ? 0 : 1)", "(positive ? 1 : 0)", T_IRGL),
    ("lookup: hemicube half faces swapped", "shadow_lookup.glsl", "half_face && !positive ? 1 : 0", "half_face && positive ? 1 : 0", T_IRGL),
    ("filter: geometry test off", "interleave_filter.comp", "mode != 2 || (abs", "mode != 7 || (abs", T_IRGL),
    ("filter: window off by one", "interleave_filter.comp", "hi = lo + interleave;", "hi = lo + interleave - 1;", T_IRGL),
    ("rsm: pattern weights dropped", "rsm_gather.comp", "/ (d2 * d2) * p.z;", "/ (d2 * d2);", T_RSM),
    ("rsm: 1/r^2 not 1/r^4", "rsm_gather.comp", "cos_p * cos_x / (d2 * d2)", "cos_p * cos_x / (d2 * sqrt(d2))", T_RSM),
    ("rsm: subsampling interpolates everywhere", "rsm_gather.comp", "if (!(s.position.w > 0.0)) return false;", "return true;", T_RSM),
    ("rsm: recompute list dropped", "rsm_gather.comp", "indirect_out[i] = vec4(indirect_light(receiver(i)), 1.0);\n        return;\n    }\n    const ivec2 q", "return;\n    }\n    const ivec2 q", T_RSM),
    ("rsm: direct light unshadowed", "rsm_gather.comp", "if (surface && distance >", "if (false && distance >", T_RSM),
    ("rsm: sender cosine dropped", "rsm_gather.comp", "inside && cos_p > 0.0 && cos_x", "inside && cos_x", T_RSM),
    ("ism: points from one subset", "ism_splat.comp", "(uint(vpl) * uint(points_per_vpl) + uint(k))", "(uint(k))", T_ISM),
    ("ism: back hemisphere splatted", "ism_splat.comp", "if (!(d.z > 0.0) || distance < near_plane)", "if (distance < near_plane)", T_ISM),
    ("ism: distance scaled", "ism_splat.comp", "floatBitsToUint(distance)", "floatBitsToUint(1.2 * distance)", T_ISM),
    ("ism: splats in the neighbour tile", "ism_splat.comp", "ivec2(vpl % columns, vpl / columns)", "ivec2((vpl + 1) % columns, (vpl + 1) / columns)", T_ISM),
    ("shadow map: distances scaled", "shadow_distance.frag", ": length(offset);", ": 1.1 * length(offset);", T_IRGL),
]


def failures(stdout: str, prefixes: tuple[str, ...]) -> list[str]:
    return [line for line in stdout.splitlines() if line.startswith(prefixes)]


def caught(shader: str, old: str, new: str, tests: list[str]) -> tuple[bool, list[str]]:
    """Whether the tests fail with `old` replaced by `new` in `shader` (and the first failure)."""
    with tempfile.TemporaryDirectory(prefix="shader-mutant-") as tmp:
        mutant = Path(tmp) / "shaders"
        shutil.copytree(SHADERS, mutant)
        text = (mutant / shader).read_text()
        if text.count(old) != 1:
            raise SystemExit(f"{shader}: the mutant's text occurs {text.count(old)} times, not once: {old!r}")
        (mutant / shader).write_text(text.replace(old, new))
        env = {**os.environ, "MANYLIGHTS_SHADER_DIR": str(mutant)}
        cpp = subprocess.run([str(CPP_TESTS), CPP_FILTER], cwd=ROOT, env=env, capture_output=True, text=True,
                             timeout=600)
        py = subprocess.run([str(ROOT / ".venv" / "bin" / "python"), "-m", "pytest", "-q", "-x", "-p",
                             "no:cacheprovider", *tests], cwd=ROOT, env=env, capture_output=True, text=True,
                            timeout=1200)
    first = failures(cpp.stdout, ("[  FAILED  ]",))[:1] + failures(py.stdout, ("FAILED", "ERROR"))[:1]
    return cpp.returncode != 0 or py.returncode != 0, first


def main(parts: list[str]) -> int:
    chosen = [m for m in MUTANTS if not parts or any(p in m[0] for p in parts)]
    survivors = 0
    for name, shader, old, new, tests in chosen:
        found, first = caught(shader, old, new, tests)
        survivors += not found
        print(f"{'caught  ' if found else 'SURVIVED'} {name}  {first[0] if first else ''}", flush=True)
    print(f"{len(chosen) - survivors}/{len(chosen)} caught")
    return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
