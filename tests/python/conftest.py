"""Shared fixtures: the repository's scenes, sessions on them, and the scene generator."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

import manylights as ml

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "scenes"


def load_generator() -> ModuleType:
    """scenes/generate.py as a module, so tests can make scene variants (furnace albedos, ...)."""
    name = "manylights_scenes_generate"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, SCENES / "generate.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def with_material(scene: Any, mesh: str, material: Any, out: Path) -> ml.Session:
    """A generated scene (scenes/generate.py) with every primitive of the mesh named `mesh` given
    `material` (a generate.Material), written to `out` and opened: a variant with one surface changed."""
    index = scene.gltf.material(material)
    for primitive in next(m for m in scene.gltf.meshes if m["name"] == mesh)["primitives"]:
        primitive["material"] = index
    return ml.Session(str(scene.write(out)[0]))


def relmse(image: np.ndarray, reference: np.ndarray) -> float:
    """Mean of (x - r)^2 / (r^2 + 0.01) (DESIGN.md's relMSE)."""
    x = image.astype(np.float64)
    r = reference.astype(np.float64)
    return float(np.mean((x - r) ** 2 / (r**2 + 0.01)))


@pytest.fixture(scope="session")
def generator() -> ModuleType:
    return load_generator()


@pytest.fixture(scope="session")
def cornell() -> ml.Session:
    return ml.Session(str(SCENES / "cornell-box.gltf"))


@pytest.fixture(scope="session")
def cornell_path() -> Path:
    return SCENES / "cornell-box.gltf"
