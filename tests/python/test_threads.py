"""The thread pool from Python: set_threads / get_threads and the per-call threads= keyword give
the same numbers as one thread, bad counts are refused, and every CLI has --threads."""

from __future__ import annotations

import subprocess
from collections.abc import Iterator

import numpy as np
import pytest

import circlemetry as cm
from conftest import GEAR_DISTANCE_MM, cli, small_gear

BOARD = cm.BoardSpec(rows=6, cols=8, spacing_mm=10.0, diameter_mm=5.0)


@pytest.fixture(autouse=True)
def restore_default_threads() -> Iterator[None]:
    yield
    cm.set_threads(0)


def test_set_and_get_threads() -> None:
    hardware = cm.get_threads()
    assert hardware >= 1
    cm.set_threads(3)
    assert cm.get_threads() == 3
    cm.set_threads(1)
    assert cm.get_threads() == 1
    cm.set_threads(0)
    assert cm.get_threads() == hardware
    for bad in (-1, 1025):
        with pytest.raises(ValueError, match=r"n: must be in 0\.\.1024"):
            cm.set_threads(bad)
    assert cm.get_threads() == hardware


def test_measure_gear_gives_the_same_numbers_on_any_thread_count(quarter_camera: cm.Camera) -> None:
    gear = small_gear()
    pose = cm.sample_gear_poses(quarter_camera, gear, 1, seed=1, distance_mm=GEAR_DISTANCE_MM,
                                tilt_deg=8.0)[0]
    image, truth = cm.render_gear_frame(quarter_camera, gear, pose, noise_dn=1.0, seed=1)
    serial = cm.measure_gear(image, quarter_camera, gear, threads=1)
    assert serial.ok, serial.error
    assert np.linalg.norm(serial.center_mm - truth.center_mm) < 0.05
    cm.set_threads(3)
    runs = [cm.measure_gear(image, quarter_camera, gear, threads=2),
            cm.measure_gear(image, quarter_camera, gear, threads=5),
            cm.measure_gear(image, quarter_camera, gear)]  # the set_threads default, 3
    for r in runs:
        np.testing.assert_array_equal(r.center_mm, serial.center_mm)
        np.testing.assert_array_equal(r.normal, serial.normal)
        np.testing.assert_array_equal(r.measurement.used_corners_px,
                                      serial.measurement.used_corners_px)
        assert r.measurement.sigma_px == serial.measurement.sigma_px
        assert r.corners_used == serial.corners_used
    with pytest.raises(ValueError, match="threads: must be in 0..1024"):
        cm.measure_gear(image, quarter_camera, gear, threads=-1)


def test_calibrate_gives_the_same_numbers_on_any_thread_count(quarter_camera: cm.Camera) -> None:
    views = []
    for i, pose in enumerate(cm.sample_board_poses(quarter_camera, BOARD, 8, seed=4)):
        truth = cm.compute_board_truth(quarter_camera, BOARD, pose)
        views.append(cm.ViewObservations(np.arange(BOARD.num_circles), truth.ellipse_centers_px,
                                         quarter_camera.image_size, f"view{i}"))
    size = quarter_camera.image_size

    def params(**kw: int) -> np.ndarray:
        r = cm.calibrate_views(views, BOARD, size, method="iterate", samples_per_circle=16, **kw)
        assert r.ok, r.message
        return np.asarray(r.camera.params)

    serial = params(threads=1)
    np.testing.assert_allclose(serial[:4], quarter_camera.params[:4], atol=2e-3)
    # Our eccentricities and Jacobians are bit-identical on any count; Ceres' parallel sums move
    # the solution in its last digits only (2e-10 on a distortion coefficient of 5e-2 here).
    for p in (params(threads=2), params(threads=4)):
        np.testing.assert_allclose(p, serial, rtol=1e-7, atol=1e-9)
    cm.set_threads(2)
    np.testing.assert_allclose(params(), serial, rtol=1e-7, atol=1e-9)
    with pytest.warns(DeprecationWarning, match="num_threads"):
        np.testing.assert_array_equal(params(num_threads=1), serial)
    with pytest.raises(ValueError, match="threads: must be in 0..1024"):
        params(threads=2000)
    # threads= passes through calibrate() to calibrate_views.
    calib = cm.calibrate(views, BOARD, "iterate", samples_per_circle=16, threads=1)
    np.testing.assert_array_equal(calib.camera.params, serial)


def test_rendering_is_byte_identical_on_any_thread_count(quarter_camera: cm.Camera) -> None:
    pose = cm.sample_board_poses(quarter_camera, BOARD, 1, seed=2)[0]
    cm.set_threads(1)
    serial, _ = cm.render_board_view(quarter_camera, BOARD, pose, noise_dn=2.0, seed=5)
    for n in (2, 7, 0):
        cm.set_threads(n)
        image, _ = cm.render_board_view(quarter_camera, BOARD, pose, noise_dn=2.0, seed=5)
        np.testing.assert_array_equal(image, serial)


@pytest.mark.parametrize("tool", ["calib_circles", "measure_gear", "link_tracker", "synth_board",
                                  "synth_gear", "convert_camera"])
def test_every_cli_has_threads(tool: str) -> None:
    path = cli(tool)
    help_text = subprocess.run([str(path), "--help"], capture_output=True, text=True, check=True)
    assert "--threads N" in help_text.stdout
    bad = subprocess.run([str(path), "--threads", "5000"], capture_output=True, text=True)
    assert bad.returncode == 2
    assert f"{tool}: --threads must be in [0, 1024], got 5000" in bad.stderr
