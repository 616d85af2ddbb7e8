#!/usr/bin/env python3
"""Throughput of our path tracer `pt` against Mitsuba 3, side by side on the same scene.

Both renderers get the same triangles, materials, camera and pixel filter (box): Mitsuba's scene is
made from `Session.scene_data()`. Measured, at 512x512 and max depth 8 (Mitsuba's convention, which
ours follows: 1 = emitters seen directly, 2 = direct light):

- camera samples per second of each, in steady state: the best of a few calls after one warm-up
  call (the best, since other work on the machine only ever slows a call down). Mitsuba's warm-up
  also compiles its kernels, and that JIT time is reported apart: by default its kernel cache is a
  fresh temporary folder, so the compile is measured cold;
- the same for Mitsuba on its own `mi.cornell_box()` (the figure in ANCHORS.md);
- the ratio ours / Mitsuba;
- whether the two converge to the same image: relMSE = mean((x - r)^2 / (r^2 + 0.01)) between our
  image and Mitsuba's, against the noise level that each renderer's two independent halves show.

Writes out/bench/pt_throughput.json and the converged images (EXR + PNG) beside it.

    .venv/bin/python tests/bench/pt_throughput.py [--quick]
    .venv/bin/python tests/bench/pt_throughput.py --mitsuba-only   # checks the Mitsuba half alone

`--mitsuba-only` needs no `manylights`: it feeds Mitsuba's own Cornell box through the same
translation (as triangle meshes) and checks it against Mitsuba's original.
"""

from __future__ import annotations

import argparse
import atexit
import glob
import json
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _benchlib import cpu_model  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
VARIANT = "llvm_ad_rgb"


# --------------------------------------------------------------------------------------------------
# Mitsuba set-up


def find_libllvm() -> str | None:
    """Debian's libLLVM-19 (llvm_ad_rgb needs LLVM >= 16; LLVM 15 crashes)."""
    if os.environ.get("DRJIT_LIBLLVM_PATH"):
        return os.environ["DRJIT_LIBLLVM_PATH"]
    try:
        files = subprocess.run(["dpkg", "-L", "libllvm19"], capture_output=True, text=True,
                               check=True).stdout.split()
        candidates = [f for f in files if os.path.basename(f).startswith("libLLVM") and ".so" in f]
    except (OSError, subprocess.CalledProcessError):
        candidates = sorted(glob.glob("/usr/lib/*/libLLVM-19.so*") + glob.glob("/usr/lib/*/libLLVM.so.19*"))
    candidates = [c for c in candidates if os.path.exists(c)]
    # prefer the unversioned name, as in the DESIGN notes
    candidates.sort(key=lambda c: (not c.endswith("libLLVM-19.so"), c))
    return candidates[0] if candidates else None


def import_mitsuba(cold_cache: bool) -> tuple[Any, Any]:
    llvm = find_libllvm()
    if llvm is None:
        sys.exit("pt_throughput: Debian's libllvm19 is missing (scripts/install-system-deps.sh installs it)")
    os.environ["DRJIT_LIBLLVM_PATH"] = llvm
    home = os.environ.get("HOME")
    if cold_cache:
        # Dr.Jit keeps compiled kernels in $HOME/.drjit: a fresh one makes the JIT time measurable.
        tmp_home = tempfile.mkdtemp(prefix="ml-bench-drjit-")
        atexit.register(shutil.rmtree, tmp_home, ignore_errors=True)
        os.environ["HOME"] = tmp_home
    try:
        import drjit as dr
        import mitsuba as mi
    except ImportError:
        sys.exit("pt_throughput: mitsuba is not installed: .venv/bin/pip install -r requirements-bench.txt "
                 "(`make bench` does it)")
    mi.set_variant(VARIANT)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    mi.Float(0.0) + 1.0  # start the JIT now, while HOME points at the private cache
    dr.eval()
    if home is not None:
        os.environ["HOME"] = home
    return mi, dr


def mitsuba_scene(mi: Any, d: dict[str, Any], width: int, height: int, max_depth: int) -> tuple[Any, list[str]]:
    """A Mitsuba scene from our scene_data(): one mesh per material. Returns (scene, notes)."""
    notes: list[str] = []
    positions = np.asarray(d["positions"], dtype=np.float32)
    normals = np.asarray(d["normals"], dtype=np.float32) if d.get("normals") is not None else None
    triangles = np.asarray(d["triangles"], dtype=np.uint32)
    material_ids = np.asarray(d["material_ids"], dtype=np.uint32)
    scene: dict[str, Any] = {"type": "scene"}
    for m, mat in enumerate(d["materials"]):
        tris = triangles[material_ids == m]
        if len(tris) == 0:
            continue
        used, local = np.unique(tris.ravel(), return_inverse=True)
        faces = local.reshape(-1, 3).astype(np.uint32)
        bsdf = mitsuba_bsdf(mat, notes)
        props = mi.Properties()
        props["bsdf"] = mi.load_dict(bsdf)
        emission = [float(c) for c in mat.get("emission", [0.0, 0.0, 0.0])]
        if max(emission) > 0.0:
            if mat.get("double_sided", False):
                notes.append(f"material {mat.get('name', m)!r} emits from both sides: Mitsuba's area "
                             "emitter only from the front")
            props["emitter"] = mi.load_dict({"type": "area", "radiance": {"type": "rgb", "value": emission}})
        mesh = mi.Mesh(f"material_{m}", vertex_count=len(used), face_count=len(faces),
                       has_vertex_normals=normals is not None, has_vertex_texcoords=False, props=props)
        params = mi.traverse(mesh)
        params["vertex_positions"] = mi.Float(positions[used].ravel())
        params["faces"] = mi.UInt32(faces.ravel())
        if normals is not None:
            params["vertex_normals"] = mi.Float(normals[used].ravel())
        params.update()
        scene[f"material_{m}"] = mesh

    for i, light in enumerate(d.get("lights", [])):
        rgb = {"type": "rgb", "value": [float(c) for c in light["intensity"]]}
        if light["type"] == "point":
            scene[f"light_{i}"] = {"type": "point", "position": [float(x) for x in light["position"]],
                                   "intensity": rgb}
        elif light["type"] == "directional":
            scene[f"light_{i}"] = {"type": "directional", "direction": [float(x) for x in light["direction"]],
                                   "irradiance": rgb}
        elif light["type"] == "spot" and light.get("falloff") == "cosine":
            # Laine et al.'s 180-degree spot, I(theta) = I max(0, cos theta): not one of Mitsuba's
            # emitters (its `spot` falls off linearly in the angle), so a small Python plugin.
            register_cosine_spot(mi)
            scene[f"light_{i}"] = {"type": COSINE_SPOT, "position": [float(x) for x in light["position"]],
                                   "axis": [float(x) for x in light["direction"]],
                                   "intensity": [float(c) for c in light["intensity"]]}
        elif light["type"] == "spot":
            # glTF's cone spot: smooth in cos between the cones; Mitsuba's `spot`: linear in the angle
            notes.append(f"light {light.get('name', i)!r}: glTF cone spot as Mitsuba's `spot` (linear falloff in "
                         "the angle between the cones, not glTF's)")
            scene[f"light_{i}"] = {
                "type": "spot", "intensity": rgb,
                "cutoff_angle": math.degrees(float(light["outer_cone"])),
                "beam_width": math.degrees(float(light.get("inner_cone", 0.0))),
                "to_world": mi.ScalarTransform4f().look_at(
                    origin=[float(x) for x in light["position"]],
                    target=[float(p + d) for p, d in zip(light["position"], light["direction"])],
                    up=[0.0, 0.0, 1.0] if abs(float(light["direction"][1])) > 0.9 else [0.0, 1.0, 0.0])}
        else:
            notes.append(f"light {light.get('name', i)!r} ({light['type']}, falloff {light.get('falloff')}) has no "
                         "Mitsuba counterpart here: left out")

    cam = d["camera"]
    scene["sensor"] = {
        "type": "perspective",
        "fov_axis": "y",
        "fov": float(cam["yfov_deg"]),
        "near_clip": 1e-3,
        "far_clip": 1e5,
        "to_world": mi.ScalarTransform4f().look_at(origin=[float(x) for x in cam["eye"]],
                                                   target=[float(x) for x in cam["target"]],
                                                   up=[float(x) for x in cam["up"]]),
        "sampler": {"type": "independent", "sample_count": 1},
        "film": {"type": "hdrfilm", "width": width, "height": height, "pixel_format": "rgb",
                 "component_format": "float32", "rfilter": {"type": "box"}},
    }
    scene["integrator"] = {"type": "path", "max_depth": max_depth}
    return mi.load_dict(scene), notes


COSINE_SPOT = "ml_cosine_spot"
_registered: set[int] = set()


def register_cosine_spot(mi: Any) -> None:
    """Registers the emitter `ml_cosine_spot` (position, axis, intensity): a point light of radiant
    intensity I max(0, cos theta) about its axis, sampled like Mitsuba's own point light."""
    if id(mi) in _registered:
        return
    import drjit as dr

    class CosineSpot(mi.Emitter):
        def __init__(self, props: Any) -> None:
            mi.Emitter.__init__(self, props)
            self.position = mi.ScalarPoint3f(props["position"])
            self.axis = dr.normalize(mi.ScalarVector3f(props["axis"]))
            self.intensity = mi.ScalarColor3f(props["intensity"])
            self.m_flags = mi.EmitterFlags.DeltaPosition

        def _radiance(self, d: Any, dist2: Any) -> Any:
            cos_theta = dr.maximum(0.0, -dr.dot(d, mi.Vector3f(self.axis)))
            return mi.Spectrum(mi.Color3f(self.intensity)) * cos_theta / dist2

        def sample_direction(self, it: Any, sample: Any, active: Any = True) -> Any:
            ds = dr.zeros(mi.DirectionSample3f)
            ds.p = mi.Point3f(self.position)
            ds.time = it.time
            ds.pdf = mi.Float(1.0)
            ds.delta = mi.Bool(True)
            ds.emitter = mi.EmitterPtr(self)
            d = ds.p - it.p
            dist2 = dr.squared_norm(d)
            ds.dist = dr.sqrt(dist2)
            ds.d = d / ds.dist
            return ds, dr.select(active, self._radiance(ds.d, dist2), 0.0)

        def pdf_direction(self, it: Any, ds: Any, active: Any = True) -> Any:
            return mi.Float(0.0)

        def eval_direction(self, it: Any, ds: Any, active: Any = True) -> Any:
            return dr.select(active, self._radiance(ds.d, dr.square(ds.dist)), 0.0)

        def eval(self, si: Any, active: Any = True) -> Any:
            return mi.Spectrum(0.0)

        def sample_wavelengths(self, si: Any, sample: Any, active: Any = True) -> Any:
            return mi.Wavelength(0.0), mi.Spectrum(1.0)

        def bbox(self) -> Any:
            return mi.ScalarBoundingBox3f(self.position)

        def traverse(self, callback: Any) -> None:
            pass

        def parameters_changed(self, keys: Any) -> None:
            pass

        def to_string(self) -> str:
            return f"CosineSpot[position={self.position}, axis={self.axis}, intensity={self.intensity}]"

    mi.register_emitter(COSINE_SPOT, lambda props: CosineSpot(props))
    _registered.add(id(mi))


def mitsuba_bsdf(mat: dict[str, Any], notes: list[str]) -> dict[str, Any]:
    """Our material as a Mitsuba BSDF. Ours (bsdf/bsdf.h) maps glTF to Lambert + a Phong lobe:
    F0 = min(0.04 specular_color, 1) specular, ks = mix(F0, base, metallic), kd = (1 - metallic) base
    (1 - F0); roughness >= 0.99 folds the lobe into the diffuse term (albedo kd + ks); metallic >= 0.999
    with roughness <= 0.01 is a perfect mirror of reflectance ks. Mitsuba has no Phong lobe: a glossy
    material becomes diffuse with the same albedo, and a note says so."""
    name = mat.get("name", "?")
    base = np.asarray(mat["base_color"], dtype=np.float64)
    metallic = float(mat.get("metallic", 0.0))
    roughness = float(mat.get("roughness", 1.0))
    f0 = np.minimum(0.04 * np.asarray(mat.get("specular_color", [1.0, 1.0, 1.0]), dtype=np.float64), 1.0)
    f0 = f0 * float(mat.get("specular", 0.0))
    ks = f0 * (1.0 - metallic) + base * metallic
    kd = (1.0 - metallic) * base * (1.0 - f0)
    if mat.get("base_color_texture", -1) not in (-1, None):
        notes.append(f"material {name!r}: its base colour texture is left out (factor only)")
    if metallic >= 0.999 and roughness <= 0.01:
        bsdf: dict[str, Any] = {"type": "conductor", "material": "none",
                                "specular_reflectance": {"type": "rgb", "value": ks.tolist()}}
    else:
        if roughness < 0.99 and float(ks.max()) > 0.0:
            notes.append(f"material {name!r} (metallic {metallic}, roughness {roughness}) has a glossy lobe: "
                         "Mitsuba gets a diffuse BSDF of the same albedo")
        bsdf = {"type": "diffuse", "reflectance": {"type": "rgb", "value": (kd + ks).tolist()}}
    if mat.get("double_sided", False):
        bsdf = {"type": "twosided", "material": bsdf}
    return bsdf


def mitsuba_cornell_as_scene_data(mi: Any) -> dict[str, Any]:
    """Mitsuba's own Cornell box, as scene_data() would give it (for --mitsuba-only)."""
    src = mi.cornell_box()
    materials: list[dict[str, Any]] = []
    index: dict[str, int] = {}
    for key in ("white", "red", "green"):
        index[key] = len(materials)
        materials.append({"name": key, "base_color": list(src[key]["reflectance"]["value"]), "metallic": 0.0,
                          "roughness": 1.0, "specular": 0.0, "emission": [0.0, 0.0, 0.0], "double_sided": False})
    light = dict(materials[index["white"]], name="light",
                 emission=list(src["light"]["emitter"]["radiance"]["value"]))
    index["light"] = len(materials)
    materials.append(light)
    pos: list[np.ndarray] = []
    nor: list[np.ndarray] = []
    tri: list[np.ndarray] = []
    mid: list[np.ndarray] = []
    count = 0
    for name, shape in src.items():
        if not isinstance(shape, dict) or shape.get("type") not in ("rectangle", "cube"):
            continue
        m = index["light"] if name == "light" else index[shape["bsdf"]["id"]]
        if shape["type"] == "rectangle":
            # rectangle: [-1,1]^2 in z=0, normal +z, mapped by to_world
            t = np.array(shape["to_world"].matrix, dtype=np.float64)
            corners = np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [1, 1, 0, 1], [-1, 1, 0, 1]], dtype=np.float64)
            p = (corners @ t.T)[:, :3]
            n = np.cross(p[1] - p[0], p[2] - p[0])
            n = np.repeat((n / np.linalg.norm(n))[None], 4, axis=0)
            f = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)
        else:
            params = mi.traverse(mi.load_dict({"type": "cube", "to_world": shape["to_world"]}))
            p = np.array(params["vertex_positions"], dtype=np.float64).reshape(-1, 3)
            n = np.array(params["vertex_normals"], dtype=np.float64).reshape(-1, 3)
            f = np.array(params["faces"], dtype=np.uint32).reshape(-1, 3)
        pos.append(p)
        nor.append(n)
        tri.append(f + count)
        mid.append(np.full(len(f), m, dtype=np.uint32))
        count += len(p)
    t = np.array(src["sensor"]["to_world"].matrix, dtype=np.float64)
    eye = t[:3, 3]
    return {
        "positions": np.concatenate(pos).astype(np.float32),
        "normals": np.concatenate(nor).astype(np.float32),
        "triangles": np.concatenate(tri),
        "material_ids": np.concatenate(mid),
        "materials": materials,
        "camera": {"eye": eye.tolist(), "target": (eye + t[:3, 2]).tolist(), "up": t[:3, 1].tolist(),
                   "yfov_deg": float(src["sensor"]["fov"])},
    }


def mitsuba_render(mi: Any, dr: Any, scene: Any, spp: int, seed: int) -> tuple[np.ndarray, float, dict[str, Any]]:
    """One render; returns (image, wall seconds, JIT figures of this call)."""
    dr.kernel_history()  # clears it
    t0 = time.perf_counter()
    img = mi.render(scene, spp=spp, seed=seed)
    dr.eval(img)
    dr.sync_thread()
    wall = time.perf_counter() - t0
    jit = {"codegen_s": 0.0, "compile_s": 0.0, "kernels": 0, "compiled": 0, "from_disk_cache": 0}
    for k in dr.kernel_history():
        if "hash" not in k:
            continue  # memsets, reductions
        jit["kernels"] += 1
        jit["codegen_s"] += k.get("codegen_time", 0.0) / 1e3
        jit["compile_s"] += k.get("backend_time", 0.0) / 1e3
        if not k.get("cache_hit", 0):
            jit["compiled"] += 1
        if k.get("cache_disk", 0):
            jit["from_disk_cache"] += 1
    return np.array(img, dtype=np.float32), wall, jit


def summary(spp: int, pixels: int, first: float, steady: list[float]) -> dict[str, Any]:
    best = min(steady)
    return {"spp": spp, "first_call_s": first, "steady_s": steady, "median_s": statistics.median(steady),
            "best_s": best, "samples_per_s": pixels * spp / best}


def mitsuba_throughput(mi: Any, dr: Any, scene: Any, spp: int, repeats: int, pixels: int) -> dict[str, Any]:
    _, first, jit = mitsuba_render(mi, dr, scene, spp, seed=0)
    steady = []
    recompiled = 0
    for r in range(repeats):
        _, wall, jit_r = mitsuba_render(mi, dr, scene, spp, seed=1 + r)
        steady.append(wall)
        recompiled += jit_r["compiled"]
    return dict(summary(spp, pixels, first, steady), jit=jit, kernels_recompiled_in_steady_state=recompiled)


# --------------------------------------------------------------------------------------------------
# Ours


def ours_render(session: Any, width: int, height: int, spp: int, max_depth: int,
                seed: int) -> tuple[np.ndarray, float, float]:
    t0 = time.perf_counter()
    frame = session.render("pt", width=width, height=height, spp=spp, max_depth=max_depth, seed=seed)
    wall = time.perf_counter() - t0
    return np.asarray(frame.image, dtype=np.float32), wall, float(frame.stats.get("time_s", wall))


def side_by_side(mi: Any, dr: Any, mscene: Any, session: Any, size: int, spp: int, depth: int,
                 repeats: int) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """Mitsuba's and our throughput, their calls interleaved so that other load on the machine
    falls on both alike. Returns (mitsuba, ours or None)."""
    pixels = size * size
    _, m_first, jit = mitsuba_render(mi, dr, mscene, spp, seed=0)
    o_first = ours_render(session, size, size, spp, depth, seed=0)[1] if session is not None else 0.0
    m_steady: list[float] = []
    o_steady: list[float] = []
    o_stats: list[float] = []
    recompiled = 0
    for r in range(repeats):
        _, wall, jit_r = mitsuba_render(mi, dr, mscene, spp, seed=1 + r)
        m_steady.append(wall)
        recompiled += jit_r["compiled"]
        if session is not None:
            _, wall, t = ours_render(session, size, size, spp, depth, seed=1 + r)
            o_steady.append(wall)
            o_stats.append(t)
    mitsuba = dict(summary(spp, pixels, m_first, m_steady), jit=jit, kernels_recompiled_in_steady_state=recompiled)
    ours = dict(summary(spp, pixels, o_first, o_steady), stats_time_s=o_stats) if session is not None else None
    return mitsuba, ours


# --------------------------------------------------------------------------------------------------
# Comparison


def relmse(x: np.ndarray, r: np.ndarray) -> float:
    x = x.astype(np.float64)
    r = r.astype(np.float64)
    return float(np.mean((x - r) ** 2 / (r * r + 0.01)))


def compare(a_halves: tuple[np.ndarray, np.ndarray], b_halves: tuple[np.ndarray, np.ndarray]) -> dict[str, Any]:
    """relMSE of a against b (each the mean of two independent halves), and the noise level expected
    of it when both converge to the same image: the variance of a half is twice that of the mean,
    and the difference of two halves has twice a half's, so relMSE(a, b) ~ (rel(a1, a2) + rel(b1, b2)) / 4."""
    a = 0.5 * (a_halves[0] + a_halves[1])
    b = 0.5 * (b_halves[0] + b_halves[1])
    cross = relmse(a, b)
    noise = 0.25 * (relmse(a_halves[0], a_halves[1]) + relmse(b_halves[0], b_halves[1]))
    mean_a = a.reshape(-1, 3).mean(axis=0)
    mean_b = b.reshape(-1, 3).mean(axis=0)
    return {
        "relmse": cross,
        "noise_relmse": noise,
        "relmse_over_noise": cross / noise if noise > 0 else float("inf"),
        "mean_rgb_a": mean_a.tolist(),
        "mean_rgb_b": mean_b.tolist(),
        "mean_rel_diff": ((mean_a - mean_b) / np.maximum(mean_b, 1e-12)).tolist(),
        "nonfinite_a": int((~np.isfinite(a)).sum()),
        "nonfinite_b": int((~np.isfinite(b)).sum()),
    }


def save_image(mi: Any, path: Path, image: np.ndarray) -> list[str]:
    bitmap = mi.Bitmap(np.ascontiguousarray(image, dtype=np.float32))
    bitmap.write(str(path.with_suffix(".exr")))
    mi.util.write_bitmap(str(path.with_suffix(".png")), bitmap)  # sRGB, 8 bits
    files = [path.with_suffix(".exr"), path.with_suffix(".png")]
    return [str(f.relative_to(ROOT)) if f.is_relative_to(ROOT) else str(f) for f in files]


def machine() -> dict[str, Any]:
    return {"cpu": cpu_model(platform.processor()), "cores": os.cpu_count(), "python": platform.python_version(),
            "loadavg_1min_at_start": os.getloadavg()[0]}


def fmt_rate(x: float) -> str:
    return f"{x / 1e6:7.3f} M/s"


# --------------------------------------------------------------------------------------------------


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a short run (smaller images, fewer samples)")
    ap.add_argument("--mitsuba-only", action="store_true",
                    help="no manylights: check the scene translation on Mitsuba's own Cornell box")
    ap.add_argument("--scene", default=str(ROOT / "scenes" / "cornell-box.gltf"))
    ap.add_argument("--size", type=int, default=512, help="throughput image size (square)")
    ap.add_argument("--max-depth", type=int, default=8)
    ap.add_argument("--spp", type=int, default=None, help="samples per pixel of each throughput call")
    ap.add_argument("--repeats", type=int, default=None, help="steady-state calls per renderer")
    ap.add_argument("--ref-size", type=int, default=None, help="converged image size (square)")
    ap.add_argument("--ref-spp", type=int, default=None, help="samples per pixel of each converged image")
    ap.add_argument("--warm-jit-cache", action="store_true", help="use Dr.Jit's kernel cache in $HOME")
    ap.add_argument("--out", default=str(ROOT / "out" / "bench"))
    args = ap.parse_args()

    size = args.size if not args.quick else min(args.size, 256)
    spp = args.spp or (16 if not args.quick else 4)
    repeats = args.repeats or (3 if not args.quick else 2)
    ref_size = args.ref_size or (256 if not args.quick else 128)
    ref_spp = args.ref_spp or (1024 if not args.quick else 256)
    depth = args.max_depth
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    mi, dr = import_mitsuba(cold_cache=not args.warm_jit_cache)
    result: dict[str, Any] = {
        "bench": "pt_throughput",
        "machine": machine(),
        "versions": {"mitsuba": mi.__version__, "drjit": dr.__version__, "variant": VARIANT,
                     "libllvm": os.environ["DRJIT_LIBLLVM_PATH"], "drjit_threads": dr.thread_count()},
        "settings": {"size": size, "spp": spp, "repeats": repeats, "max_depth": depth,
                     "ref_size": ref_size, "ref_spp": ref_spp, "quick": args.quick,
                     "jit_cache": "warm ($HOME/.drjit)" if args.warm_jit_cache else "cold (fresh folder)"},
    }
    pixels = size * size
    t_start = time.perf_counter()
    if os.getloadavg()[0] > (os.cpu_count() or 1):
        print(f"pt_throughput: warning: load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores: "
              "other work shares the CPUs, the rates below are low", file=sys.stderr)

    # 1. Mitsuba on its own Cornell box: the ANCHORS.md figure.
    own = mi.cornell_box()
    own["integrator"] = {"type": "path", "max_depth": depth}
    own["sensor"]["film"].update({"width": size, "height": size})
    t0 = time.perf_counter()
    own_scene = mi.load_dict(own)
    own_load = time.perf_counter() - t0
    result["mitsuba_own_cornell"] = dict(mitsuba_throughput(mi, dr, own_scene, spp, repeats, pixels), load_s=own_load)

    # 2. The scene of the comparison, as scene_data, and our session.
    session = None
    if args.mitsuba_only:
        data = mitsuba_cornell_as_scene_data(mi)
        result["scene"] = "mitsuba cornell_box() as triangle meshes"
    else:
        try:
            import manylights as ml
        except ImportError as e:
            sys.exit(f"pt_throughput: the manylights module is not importable ({e}); run `make build` "
                     "(or use --mitsuba-only)")
        t0 = time.perf_counter()
        session = ml.Session(args.scene)
        result["ours_load_s"] = time.perf_counter() - t0
        data = session.scene_data()
        scene_path = Path(args.scene).resolve()
        result["scene"] = str(scene_path.relative_to(ROOT)) if scene_path.is_relative_to(ROOT) else args.scene
        result["versions"]["manylights"] = getattr(ml, "__version__", "?")
    result["triangles"] = len(data["triangles"])

    t0 = time.perf_counter()
    mscene, notes = mitsuba_scene(mi, data, size, size, depth)
    result["mitsuba_load_s"] = time.perf_counter() - t0
    result["translation_notes"] = notes
    # 3. Mitsuba and ours at the same size, depth and samples, call for call.
    result["mitsuba"], ours = side_by_side(mi, dr, mscene, session, size, spp, depth, repeats)
    if ours is not None:
        result["ours"] = ours
        result["ratio_ours_over_mitsuba"] = ours["samples_per_s"] / result["mitsuba"]["samples_per_s"]

    # 4. Converged images: two independent halves each, at ref_size and ref_spp in all.
    half = max(1, ref_spp // 2)
    mref, _ = mitsuba_scene(mi, data, ref_size, ref_size, depth)
    m_halves = tuple(mitsuba_render(mi, dr, mref, half, seed=1000 + i)[0] for i in range(2))
    if session is not None:
        a_halves = tuple(ours_render(session, ref_size, ref_size, half, depth, seed=1000 + i)[0] for i in range(2))
        a_name = "ours"
    else:
        own_ref = mi.cornell_box()
        own_ref["integrator"] = {"type": "path", "max_depth": depth}
        own_ref["sensor"]["film"].update({"width": ref_size, "height": ref_size, "rfilter": {"type": "box"}})
        own_ref_scene = mi.load_dict(own_ref)
        a_halves = tuple(mitsuba_render(mi, dr, own_ref_scene, half, seed=2000 + i)[0] for i in range(2))
        a_name = "mitsuba_original"
    cmp_ = compare(a_halves, m_halves)  # type: ignore[arg-type]
    files = save_image(mi, out / f"pt_throughput_{a_name}", 0.5 * (a_halves[0] + a_halves[1]))
    files += save_image(mi, out / "pt_throughput_mitsuba", 0.5 * (m_halves[0] + m_halves[1]))
    # Agreement to noise level: a bias would show as relMSE well above what the noise explains.
    agree = cmp_["relmse_over_noise"] < 1.5 and cmp_["nonfinite_a"] == 0
    result["convergence"] = {"size": ref_size, "spp": 2 * half, "a": a_name, "b": "mitsuba", **cmp_,
                             "agree": bool(agree), "files": files}
    result["total_s"] = time.perf_counter() - t_start
    result["machine"]["loadavg_1min_at_end"] = os.getloadavg()[0]

    # 5. The table.
    rows = [("mitsuba, its own cornell_box()", result["mitsuba_own_cornell"]),
            (f"mitsuba, {result['scene']}", result["mitsuba"])]
    if "ours" in result:
        rows.append((f"ours pt, {result['scene']}", result["ours"]))
    print(f"\npt throughput: {size}x{size}, max_depth {depth}, {spp} spp per call, best of {repeats} "
          f"({result['machine']['cpu']}, {result['machine']['cores']} cores)")
    print(f"{'renderer / scene':<48} {'samples/s':>12} {'best s':>9} {'1st call s':>10} {'JIT s':>7}")
    for name, r in rows:
        jit = r.get("jit", {})
        jit_s = f"{jit['codegen_s'] + jit['compile_s']:7.2f}" if jit else f"{'-':>7}"
        print(f"{name:<48} {fmt_rate(r['samples_per_s']):>12} {r['best_s']:9.3f} {r['first_call_s']:10.3f} {jit_s}")
    if "ratio_ours_over_mitsuba" in result:
        print(f"ratio ours / mitsuba: {result['ratio_ours_over_mitsuba']:.3f}")
    c = result["convergence"]
    print(f"\nconverged {ref_size}x{ref_size}, {c['spp']} spp: relMSE({a_name}, mitsuba) = {c['relmse']:.3e}, "
          f"noise level {c['noise_relmse']:.3e} (ratio {c['relmse_over_noise']:.2f}) -> "
          f"{'agree' if agree else 'DISAGREE'}")
    print(f"  mean rgb {a_name:<17} {np.round(c['mean_rgb_a'], 5).tolist()}")
    print(f"  mean rgb {'mitsuba':<17} {np.round(c['mean_rgb_b'], 5).tolist()}")
    for n in notes:
        print(f"  note: {n}")
    path = out / "pt_throughput.json"
    path.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path} ({result['total_s']:.0f} s)")
    return 0 if agree else 1


if __name__ == "__main__":
    sys.exit(main())
