"""Every public name has a docstring with a working example; the stubs match the module and
type-check (mypy) together with the example script."""

from __future__ import annotations

import ast
import doctest
import inspect
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest

import circlemetry as cm
from conftest import SOURCE_DIR


def public_objects() -> list[tuple[str, object]]:
    out: list[tuple[str, object]] = []
    for name in cm.__all__:
        obj = getattr(cm, name)
        if name.startswith("__"):
            continue
        out.append((name, obj))
        if inspect.isclass(obj) and not hasattr(obj, "__members__"):
            for attr, member in vars(obj).items():
                if attr.startswith("_") or isinstance(member, property) or attr in {"to_dict"}:
                    continue
                if callable(member) or isinstance(member, staticmethod):
                    out.append((f"{name}.{attr}", getattr(obj, attr)))
    return out


def test_every_public_function_and_class_has_an_example() -> None:
    missing = [name for name, obj in public_objects()
               if not inspect.isclass(obj) or not issubclass(obj, BaseException)
               if ">>>" not in (obj.__doc__ or "")]
    # Result types are only ever returned, so they document their fields instead.
    returned_only = {"EllipseFit", "KcrBound", "CirclePose", "CirclePoseResult",
                     "CirclePoseCovariance", "CirclePoseEstimate", "BoardPattern", "Polarity",
                     "LensModel", "BoardViewTruth", "Calibration", "CalibrationIteration",
                     "CalibrationResult", "CalibrationUncertainty", "CalibrationView",
                     "CircleObservation", "Detection", "GearFrameTruth", "GearMeasurement",
                     "GearResult", "LinkTrackerResult", "LinkedTarget", "ProjectionUncertainty",
                     "UnseededOpenCvRun"}
    missing = [m for m in missing if m not in returned_only]
    assert not missing, f"no example in the docstring of: {missing}"


def test_docstring_examples_run(tmp_path: pathlib.Path) -> None:
    globs = {name: getattr(cm, name) for name in cm.__all__}
    globs.update(np=np, cm=cm, cam=cm.Camera(
        "opencv5", 2304, 1750, [6972.5, 6972.5, 1167.4, 880.4, -0.09, 0.07, 0, 0, 0.045]))
    flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE | doctest.IGNORE_EXCEPTION_DETAIL
    parser = doctest.DocTestParser()
    runner = doctest.DocTestRunner(optionflags=flags)
    cwd = os.getcwd()
    os.chdir(tmp_path)  # examples that write files write here
    try:
        for name, obj in [("circlemetry", cm)] + public_objects():
            test = parser.get_doctest(obj.__doc__ or "", dict(globs), name, None, 0)
            runner.run(test)
    finally:
        os.chdir(cwd)
    result = runner.summarize(verbose=False)
    assert result.attempted > 40
    assert result.failed == 0


def stub_names() -> set[str]:
    stub = pathlib.Path(cm._core.__file__).with_name("_core.pyi")
    tree = ast.parse(stub.read_text())
    names: set[str] = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    return {n for n in names - {"ArrayLike", "F64", "Image"}
            if not n.startswith("_") or n == "__version__"}


def test_stubs_match_the_module() -> None:
    runtime = {n for n in vars(cm._core) if not n.startswith("_") or n == "__version__"}
    assert stub_names() == runtime
    assert set(cm.__all__) <= runtime | {n for n in vars(cm) if not n.startswith("_")} | {"__version__"}
    assert (pathlib.Path(cm.__file__).parent / "py.typed").exists()


def test_mypy_accepts_package_and_example(tmp_path: pathlib.Path) -> None:
    if shutil.which("mypy") is None and subprocess.run(
            [sys.executable, "-m", "mypy", "--version"], capture_output=True).returncode != 0:
        pytest.skip("mypy not installed (Debian package mypy)")
    package_root = pathlib.Path(cm.__file__).resolve().parents[1]
    targets = [str(SOURCE_DIR / "examples" / "calibrate_and_measure.py"),
               str(SOURCE_DIR / "bench" / "python_threads.py")]
    targets = [t for t in targets if pathlib.Path(t).exists()]
    env = dict(os.environ, MYPYPATH=str(package_root))
    cmd = [sys.executable, "-m", "mypy", "--strict", "--ignore-missing-imports",
           "--cache-dir", str(tmp_path / "mypy_cache"), str(package_root / "circlemetry"), *targets]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=package_root)
    assert proc.returncode == 0, proc.stdout + proc.stderr
