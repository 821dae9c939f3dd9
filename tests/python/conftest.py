"""Shared fixtures for the Python tests.

The module is imported from the build tree: scripts/test.sh sets PYTHONPATH=build/python and
CIRCLEMETRY_BUILD_DIR=build. The CLIs the cross-checks run are in $CIRCLEMETRY_BUILD_DIR/bin.
"""

from __future__ import annotations

import os
import pathlib

import numpy as np
import pytest

import circlemetry as cm

SOURCE_DIR = pathlib.Path(__file__).resolve().parents[2]


def build_dir() -> pathlib.Path:
    env = os.environ.get("CIRCLEMETRY_BUILD_DIR")
    if env:
        return pathlib.Path(env)
    # Fall back to the directory the imported module came from: <build>/python/circlemetry.
    return pathlib.Path(cm.__file__).resolve().parents[2]


def cli(name: str) -> pathlib.Path:
    """Path of a CLI in the build tree; skips the test when it has not been built."""
    path = build_dir() / "bin" / name
    if not path.exists():
        pytest.skip(f"{path} not built (cmake --build <build> --target {name})")
    return path


# A gear whose teeth are large enough for the 1/4-scale camera (the paper's 116-tooth gear is meant
# for the full 9216×7000 camera), at a working distance where it fills the frame.
def small_gear() -> cm.GearSpec:
    return cm.GearSpec(addendum_diameter_mm=120.0, teeth=40)


GEAR_DISTANCE_MM = 500.0


@pytest.fixture
def quarter_camera() -> cm.Camera:
    return cm.preset_camera("paper_mild_quarter")


@pytest.fixture
def severe_camera() -> cm.Camera:
    return cm.preset_camera("paper_severe_quarter")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def points_in_view(camera: cm.Camera, rng: np.random.Generator, n: int, depth: float = 600.0,
                   margin: float = 0.05) -> np.ndarray:
    """n camera-frame points whose ideal projections fall inside the image."""
    w, h = camera.image_size
    u = rng.uniform(margin * w, (1 - margin) * w, n)
    v = rng.uniform(margin * h, (1 - margin) * h, n)
    z = rng.uniform(0.7 * depth, 1.3 * depth, n)
    return np.c_[(u - camera.cx) / camera.fx * z, (v - camera.cy) / camera.fy * z, z]
