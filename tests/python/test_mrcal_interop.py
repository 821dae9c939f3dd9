"""mrcal interop (issue 14 item 3): calib_circles --method mrcal writes a .cameramodel whose
optimization_inputs python3-mrcal opens, re-solves to our camera, and computes projection
uncertainty from; mrcal's plotting tools open it non-interactively; our reader reads it back.
Other methods keep the plain model. Skipped when mrcal (Debian's python3-mrcal) is not
importable or the CLIs are not built. The writer's bytes are checked in
tests/cpp/calib_mrcal_interop_test.cc."""

from __future__ import annotations

import copy
import json
import os
import pathlib
import shutil
import subprocess

import cv2
import numpy as np
import pytest

import circlemetry as cm
from conftest import cli

mrcal = pytest.importorskip("mrcal", reason="python3-mrcal is not importable (Debian package)")

BOARD = cm.BoardSpec(rows=5, cols=7, spacing_mm=10.0, diameter_mm=5.0)
VIEWS, SEED = 6, 11


@pytest.fixture(scope="module")
def boards(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    out = tmp_path_factory.mktemp("mrcal_interop")
    BOARD.save(str(out / "board_in.yaml"))
    subprocess.run([str(cli("synth_board")), "--preset", "paper_mild_quarter", "--board",
                    str(out / "board_in.yaml"), "--views", str(VIEWS), "--seed", str(SEED),
                    "--noise-dn", "1", "-q", "--out", str(out)], check=True, capture_output=True)
    return out


def calibrate(boards: pathlib.Path, out: pathlib.Path, *options: str) -> pathlib.Path:
    images = sorted(str(p) for p in boards.glob("view_*.png"))
    subprocess.run([str(cli("calib_circles")), "--board", str(boards / "board.yaml"), "-q",
                    *options, "--out", str(out / "camera.json"), *images], check=True,
                   capture_output=True, timeout=60)
    return out / "camera.cameramodel"


@pytest.fixture(scope="module")
def mrcal_model(boards: pathlib.Path, tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    return calibrate(boards, tmp_path_factory.mktemp("mrcal_method"), "--method", "mrcal")


def board_warp_supported() -> bool:
    result = subprocess.run([str(cli("calib_circles")), "--help"], capture_output=True, text=True)
    return "--board-warp" in result.stdout + result.stderr


@pytest.mark.parametrize("warp", [False, True], ids=["flat", "board_warp"])
def test_mrcal_resolves_our_inputs_to_our_camera(boards: pathlib.Path, mrcal_model: pathlib.Path,
                                                 tmp_path: pathlib.Path, warp: bool) -> None:
    if warp and not board_warp_supported():
        pytest.skip("calib_circles has no --board-warp")
    path = calibrate(boards, tmp_path, "--method", "mrcal", "--board-warp") if warp else mrcal_model
    ours = json.loads(path.with_suffix(".json").read_text())
    model = mrcal.cameramodel(str(path))
    inputs = model.optimization_inputs()
    assert inputs is not None
    assert inputs["lensmodel"] == "LENSMODEL_OPENCV5" == model.intrinsics()[0]
    assert inputs["observations_board"].shape == (VIEWS, BOARD.rows, BOARD.cols, 3)
    assert inputs["frames_rt_toref"].shape == (VIEWS, 6)
    assert inputs["do_apply_regularization"] is False
    if warp:
        assert inputs["calobject_warp"].shape == (2,) and inputs["do_optimize_calobject_warp"]
    else:
        assert inputs["calobject_warp"] is None
    params = np.asarray(model.intrinsics()[1])
    np.testing.assert_array_equal(inputs["intrinsics"][0], params)

    # mrcal re-solves the problem from our inputs and stays at our optimum.
    solved = copy.deepcopy(inputs)
    stats = mrcal.optimize(**solved)
    np.testing.assert_allclose(solved["intrinsics"][0], params, rtol=1e-6, atol=0)
    # mrcal's rms is per coordinate, ours per point (docs/conventions.md#rms).
    assert stats["rms_reproj_error__pixels"] == pytest.approx(ours["rms_px"] / np.sqrt(2),
                                                              rel=1e-6)

    # Projection uncertainty from the stored inputs: finite, smallest at the centre.
    w, h = model.imagersize()
    q = np.array([[(w - 1) / 2, (h - 1) / 2], [0, 0], [w - 1, h - 1]], float)
    p = mrcal.unproject(q, *model.intrinsics()) * 400.0
    sigma = mrcal.projection_uncertainty(p, model, what="worstdirection-stdev")
    assert np.all(np.isfinite(sigma)) and np.all(sigma > 0)
    assert sigma[0] < sigma[1] and sigma[0] < sigma[2]


def test_our_reader_reads_the_model_with_inputs(mrcal_model: pathlib.Path) -> None:
    assert b"'optimization_inputs': b'" in mrcal_model.read_bytes()
    ours = cm.Camera.load(str(mrcal_model.with_suffix(".json")))
    assert cm.Camera.load(str(mrcal_model)) == ours


def test_our_reader_reads_mrcals_own_model() -> None:
    """A model mrcal wrote, optimization_inputs included (the figueroa set's OPENCV8 camera)."""
    env = os.environ.get("CIRCLEMETRY_DATA")
    data = pathlib.Path(env) if env else pathlib.Path(__file__).resolve().parents[3] / "shared" / \
        "datasets"
    path = (data / "mrcal_doc_figueroa_overpass_board_observations" / "cameramodels" /
            "opencv8-0.cameramodel")
    if not path.is_file():
        pytest.skip(f"mrcal's figueroa models absent (looked for {path}; set CIRCLEMETRY_DATA)")
    theirs = mrcal.cameramodel(str(path))
    assert theirs.optimization_inputs() is not None
    ours = cm.Camera.load(str(path))
    assert ours.lens_model == "opencv8"
    np.testing.assert_array_equal(ours.params, theirs.intrinsics()[1])
    assert (ours.width, ours.height) == tuple(theirs.imagersize())


def plotted_pixels(path: pathlib.Path) -> int:
    """Coloured pixels (channels more than 40 DN apart: not the black/grey axes and text) left of
    the colour bar, which gnuplot draws at ~80 % of the width whether or not there are data."""
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert image is not None, path
    plot = image[:, : int(0.78 * image.shape[1])].astype(int)
    return int(np.count_nonzero(plot.max(axis=2) - plot.min(axis=2) > 40))


@pytest.mark.parametrize("tool,args", [
    ("mrcal-show-residuals", ["--magnitudes"]),
    ("mrcal-show-projection-uncertainty", ["--gridn", "16", "12", "--distance", "400",
                                           "--cbmax", "0.03"]),
], ids=["residuals", "projection_uncertainty"])
def test_mrcal_tools_open_our_model(mrcal_model: pathlib.Path, tmp_path: pathlib.Path, tool: str,
                                    args: list[str]) -> None:
    if shutil.which(tool) is None or shutil.which("gnuplot") is None:
        pytest.skip(f"{tool} or gnuplot is not installed (python3-mrcal, gnuplot-nox)")
    png = tmp_path / "plot.png"
    result = subprocess.run([tool, *args, "--hardcopy", str(png), "--terminal",
                             "pngcairo size 640,480", str(mrcal_model)], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    # One coloured dot per circle (210 dots: ~9000 px) or the heat map over the whole imager
    # (~100000 px); an empty plot has ~100 (the vector-field plot of invisible 0.003 px vectors).
    assert plotted_pixels(png) > 2000, f"{tool} drew an empty plot"


def test_other_methods_write_the_plain_model(boards: pathlib.Path, tmp_path: pathlib.Path) -> None:
    # zhang (and the default iterate) fit other measurements than mrcal's problem, so their model
    # has no optimization_inputs (docs/calibration.md#mrcal-interop).
    path = calibrate(boards, tmp_path, "--method", "zhang")
    assert b"optimization_inputs" not in path.read_bytes()
    assert mrcal.cameramodel(str(path)).optimization_inputs() is None
