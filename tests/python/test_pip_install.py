"""`pip install .` into a fresh virtual environment, then import and run the example there and
run every CLI the wheel installs.

Opt-in (it rebuilds the libraries: minutes): CIRCLEMETRY_TEST_PIP=1. Needs network access to PyPI
for scikit-build-core, pybind11 and numpy. Uses the persistent build tree build-pip/, so a repeat
run is incremental."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys

import pytest

from conftest import SOURCE_DIR

pytestmark = pytest.mark.skipif(os.environ.get("CIRCLEMETRY_TEST_PIP") != "1",
                                reason="set CIRCLEMETRY_TEST_PIP=1 to run the pip-install check")


def test_pip_install_in_fresh_venv(tmp_path: pathlib.Path) -> None:
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    python = venv / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "-q", "."], check=True, cwd=SOURCE_DIR)
    version = subprocess.run([str(python), "-c", "import circlemetry; print(circlemetry.__version__)"],
                             check=True, capture_output=True, text=True, cwd=tmp_path).stdout
    assert version.strip() == (SOURCE_DIR / "CMakeLists.txt").read_text().split(
        "project(circlemetry VERSION ")[1].split()[0]
    example = subprocess.run([str(python), str(SOURCE_DIR / "examples" / "calibrate_and_measure.py")],
                             check=True, capture_output=True, text=True, cwd=tmp_path).stdout
    assert "iterate  ok" in example and "frame3: ok=True" in example
    # The wheel ships the CLIs, on the environment's PATH.
    for tool in ("calib_circles", "measure_gear", "link_tracker", "synth_board", "synth_gear",
                 "convert_camera"):
        out = subprocess.run([str(venv / "bin" / tool), "--version"], check=True,
                             capture_output=True, text=True).stdout
        assert version.strip() in out, (tool, out)
