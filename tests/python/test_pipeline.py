"""Detection, calibration, gear measurement and the synthetic generators through Python, on
small synthetic data with exact truth; threads really run in parallel."""

from __future__ import annotations

import json
import pathlib
import threading
import time

import numpy as np
import pytest

import circlemetry as cm
from conftest import GEAR_DISTANCE_MM, small_gear

BOARD = cm.BoardSpec(rows=6, cols=8, spacing_mm=10.0, diameter_mm=5.0)


def ideal_views(camera: cm.Camera, n: int, seed: int) -> list[cm.ViewObservations]:
    """Views whose measured centres are the exact centres of the circles' distorted images."""
    out = []
    for i, pose in enumerate(cm.sample_board_poses(camera, BOARD, n, seed=seed)):
        truth = cm.compute_board_truth(camera, BOARD, pose)
        out.append(cm.ViewObservations(np.arange(BOARD.num_circles), truth.ellipse_centers_px,
                                       camera.image_size, f"view{i}"))
    return out


def test_exact_and_iterate_remove_the_eccentricity_bias(quarter_camera: cm.Camera) -> None:
    views = ideal_views(quarter_camera, 12, seed=4)
    calib = cm.calibrate(views, BOARD, "exact", compare=["iterate", "zhang"])
    assert list(calib.comparison) == ["exact", "iterate", "zhang"]
    truth = quarter_camera.params
    for method in ("exact", "iterate"):
        r = calib.comparison[method]
        assert r.ok, r.message
        np.testing.assert_allclose(r.camera.params[:4], truth[:4], atol=2e-3)
        assert r.rms_px < 1e-4
        # The start (a closed form and a pinhole-to-full bundle adjustment on the ellipse
        # centres) carries the eccentricity bias the method then removes.
        assert r.start_params.shape == truth.shape
        assert r.start_rms_px > r.rms_px and r.start_time_s > 0
        assert np.max(np.abs(r.start_params[:4] - truth[:4])) > 10 * np.max(
            np.abs(r.camera.params[:4] - truth[:4]))
    zhang = calib.comparison["zhang"]
    # Zhang on ellipse centres is biased (docs/design.md#the-physics): far worse than the exact
    # methods.
    assert np.max(np.abs(zhang.camera.params[:4] - truth[:4])) > 10 * np.max(
        np.abs(calib.camera.params[:4] - truth[:4]))
    # calibrate() also asks whether OpenCV alone (its own start) reaches zhang's minimum: on this
    # mild lens it does; the other methods carry no such run.
    alone = zhang.unseeded_opencv
    assert alone.run and alone.reached_minimum, alone.note
    assert alone.rms_px == pytest.approx(zhang.rms_px, rel=1e-3, abs=1e-4)
    assert alone.params.shape == truth.shape and "reaches the same minimum" in alone.note
    assert not calib.result.unseeded_opencv.run and calib.result.unseeded_opencv.note == ""
    assert calib.camera == calib.result.camera and calib.result.method == "exact"
    assert len(calib.result.views) == 12 and all(v.used for v in calib.result.views)
    assert calib.result.views[0].residual_px.shape == (BOARD.num_circles, 2)
    d = calib.to_dict()
    json.dumps(d)
    assert d["comparison"]["zhang"]["method"] == "zhang"
    assert d["comparison"]["zhang"]["unseeded_opencv"]["reached_minimum"] is True


def test_calibration_uncertainty_and_saving(quarter_camera: cm.Camera, tmp_path: pathlib.Path,
                                            rng: np.random.Generator) -> None:
    views = []
    for v in ideal_views(quarter_camera, 10, seed=5):
        noisy = v.centers_px + rng.normal(0.0, 0.02, v.centers_px.shape)
        views.append(cm.ViewObservations(v.indices, noisy, v.image_size, v.source))
    calib = cm.calibrate(views, BOARD, "exact")
    u = calib.uncertainty
    assert u.ok, u.message
    assert u.sigma_px == pytest.approx(0.02, rel=0.15)
    assert u.intrinsics_covariance.shape == (9, 9) and u.intrinsics_stddev[0] > 0
    assert {p.where for p in u.projection} >= {"center"}
    calib.save(tmp_path / "camera.json")
    f = cm.CameraFile.load(str(tmp_path / "camera.json"))
    assert f.camera == calib.camera and f.method == "exact" and f.views_used == 10
    assert f.rms_px == pytest.approx(calib.result.rms_px, rel=1e-15)
    for ext in ("yml", "cameramodel", "json"):
        calib.camera.save(str(tmp_path / f"c.{ext}"))
        assert cm.Camera.load(str(tmp_path / f"c.{ext}")) == calib.camera


def test_calibrate_rejects_bad_input(quarter_camera: cm.Camera) -> None:
    views = ideal_views(quarter_camera, 3, seed=6)
    with pytest.raises(ValueError, match="images_or_detections: no views"):
        cm.calibrate([], BOARD)
    with pytest.raises(ValueError, match=r"images_or_detections\[1\]"):
        cm.calibrate([views[0], 42], BOARD)
    with pytest.raises(ValueError, match="calibration method"):
        cm.calibrate(views, BOARD, method="magic")
    with pytest.raises(ValueError, match="fixed: unknown parameter group"):
        cm.calibrate(views, BOARD, fixed=["skew"])
    with pytest.raises(ValueError, match="indices"):
        cm.ViewObservations([0, 1], [[0.0, 0.0]], (10, 10))


def test_detect_and_calibrate_rendered_images(quarter_camera: cm.Camera) -> None:
    cam = quarter_camera.rescaled(0.5)  # 1152×875: fast to render and detect
    board = cm.BoardSpec(rows=5, cols=7, spacing_mm=10.0, diameter_mm=5.0)
    images, truths = [], []
    for i, pose in enumerate(cm.sample_board_poses(cam, board, 6, seed=8)):
        image, truth = cm.render_board_view(cam, board, pose, noise_dn=0.5, seed=8, view_index=i)
        images.append(image)
        truths.append(truth)
    assert images[0].dtype == np.uint8 and images[0].shape == (875, 1152)
    det = cm.detect_circle_grid(images[0], board)
    assert det.ok, det.message
    np.testing.assert_array_equal(det.observations.indices, np.arange(board.num_circles))
    # The detector measures the centre of the distorted image, to well under 0.05 px here.
    err = np.linalg.norm(det.observations.centers_px - truths[0].ellipse_centers_px, axis=1)
    assert np.max(err) < 0.05
    # Row-strided views (wrapped in place) and pixel-strided views (copied once) give the same
    # answer; a uint16 copy too, up to where its profiles sample the 8-bit steps (its coarse
    # image is normalised differently, so the rays start from slightly different ellipses).
    tall = np.zeros((875 * 2, 1152), np.uint8)
    tall[::2] = images[0]
    wide = np.zeros((875, 1152 * 2), np.uint8)
    wide[:, ::2] = images[0]
    for variant, atol in ((tall[::2], 1e-9), (wide[:, ::2], 1e-9),
                          (images[0].astype(np.uint16) * 257, 1e-3)):
        other = cm.detect_circle_grid(variant, board)
        assert other.ok, other.message
        np.testing.assert_allclose(other.observations.centers_px, det.observations.centers_px,
                                   rtol=0, atol=atol)
    assert det.circles_recovered == 0
    # A circle faded to 12 % of its contrast (numpy in place) escapes the coarse stage; the
    # detector finds it where the labelled lattice predicts it, as precisely as the others.
    faded_index = board.num_circles // 2
    cx, cy = truths[0].ellipse_centers_px[faded_index].round().astype(int)
    half = int(0.4 * np.min(np.linalg.norm(np.diff(truths[0].ellipse_centers_px, axis=0), axis=1)))
    box = images[0][cy - half:cy + half, cx - half:cx + half].astype(np.float64)
    background = float(np.median(images[0]))
    faded = images[0].copy()
    faded[cy - half:cy + half, cx - half:cx + half] = np.round(
        background + 0.12 * (box - background)).astype(np.uint8)
    recovered = cm.detect_circle_grid(faded, board)
    assert recovered.ok and recovered.circles_recovered == 1, recovered.message
    assert np.linalg.norm(recovered.observations.centers_px[faded_index]
                          - truths[0].ellipse_centers_px[faded_index]) < 0.1
    with pytest.raises(ValueError, match="image: expected dtype uint8 or uint16"):
        cm.detect_circle_grid(images[0].astype(np.float32), board)
    with pytest.raises(ValueError, match="image: expected a grayscale"):
        cm.detect_circle_grid(np.zeros((10, 10, 3), np.uint8), board)
    calib = cm.calibrate(images + [np.full_like(images[0], 128)], board, "iterate")
    assert calib.result.ok and calib.result.views_used == 6
    rejected = calib.result.views[-1]
    assert not rejected.used and rejected.rejection_reason
    assert calib.detections[-1] is not None and not calib.detections[-1].ok
    np.testing.assert_allclose(calib.camera.params[:4], cam.params[:4], atol=0.5)


def test_measure_gear_against_truth(quarter_camera: cm.Camera) -> None:
    gear = small_gear()
    pose = cm.sample_gear_poses(quarter_camera, gear, 1, seed=1, distance_mm=GEAR_DISTANCE_MM,
                                tilt_deg=8.0)[0]
    image, truth = cm.render_gear_frame(quarter_camera, gear, pose, noise_dn=1.0, seed=1)
    r = cm.measure_gear(image, quarter_camera, gear, frame="f1")
    assert r.ok, r.error
    assert np.linalg.norm(r.center_mm - truth.center_mm) < 0.05
    assert np.degrees(np.arccos(min(1.0, abs(float(r.normal @ truth.normal))))) < 0.1
    assert r.normal[2] > 0
    d = r.to_dict()
    assert {"frame", "ok", "error", "center_mm", "normal", "center_px", "ellipse",
            "corners_used"} <= set(d)
    assert {"cx", "cy", "a", "b", "angle_deg"} <= set(d["ellipse"]) and d["error"] is None
    assert d["frame"] == "f1" and d["center_mm"] == r.center_mm.tolist()
    assert d["corners_used"] == r.corners_used
    json.dumps(d)
    # The naive ellipse-centre estimate is what the exact method improves on.
    naive = cm.naive_ellipse_center_mm(r.measurement, quarter_camera)
    assert naive.shape == (3,)
    blank = cm.measure_gear(np.full_like(image, 200), quarter_camera, gear)
    assert not blank.ok and blank.error
    with pytest.raises(ValueError, match="camera: expected a Camera"):
        cm.measure_gear(image, "camera.json", gear)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="2304x100"):
        cm.measure_gear(image[:100], quarter_camera, gear)
    # The tip corners from profiles across the teeth: the same gear within the accuracy above.
    p = cm.measure_gear(image, quarter_camera, gear, corner_search="profiles")
    assert p.ok, p.error
    assert np.linalg.norm(p.center_mm - truth.center_mm) < 0.05
    assert np.degrees(np.arccos(min(1.0, abs(float(p.normal @ truth.normal))))) < 0.1
    with pytest.raises(ValueError, match="corner_search"):
        cm.measure_gear(image, quarter_camera, gear, corner_search="edges")


def test_heavy_calls_release_the_gil(quarter_camera: cm.Camera) -> None:
    """While a thread is inside measure_gear, the main thread keeps running Python code. With the
    GIL held during the C++ call it could not run at all inside the call; this does not depend on
    how busy the machine is (bench/python_threads.py measures the speed-up)."""
    gear = small_gear()
    pose = cm.sample_gear_poses(quarter_camera, gear, 1, seed=3, distance_mm=GEAR_DISTANCE_MM)[0]
    image, _ = cm.render_gear_frame(quarter_camera, gear, pose)
    calls: list[tuple[float, float]] = []

    def work() -> None:
        for _ in range(3):
            start = time.perf_counter()
            cm.measure_gear(image, quarter_camera, gear, threads=1)
            calls.append((start, time.perf_counter()))

    worker = threading.Thread(target=work)
    ticks: list[float] = []
    worker.start()
    while worker.is_alive():
        ticks.append(time.perf_counter())
    worker.join()
    assert all(b - a > 5e-3 for a, b in calls)  # real work, not an early failure
    inside = sum(1 for t in ticks for a, b in calls if a + 1e-3 < t < b - 1e-3)
    assert inside > 100, f"main thread ran {inside} times during the C++ calls: GIL not released?"


def test_zhang_and_mrcal_agree_on_exact_projections(quarter_camera: cm.Camera) -> None:
    """With measurements that are exact projections of the centres, there is no eccentricity:
    OpenCV (zhang) and libmrcal (mrcal) must both return the true camera."""
    views = []
    for i, pose in enumerate(cm.sample_board_poses(quarter_camera, BOARD, 10, seed=9)):
        truth = cm.compute_board_truth(quarter_camera, BOARD, pose)
        views.append(cm.ViewObservations(np.arange(BOARD.num_circles), truth.centers_px,
                                         quarter_camera.image_size, f"v{i}"))
    calib = cm.calibrate(views, BOARD, "mrcal", compare=["zhang"])
    # OpenCV stops after its default 30 iterations, a little short of the exact optimum.
    for name, tol in (("mrcal", 1e-4), ("zhang", 5e-3)):
        r = calib.comparison[name]
        assert r.ok, f"{name}: {r.message}"
        np.testing.assert_allclose(r.camera.params[:4], quarter_camera.params[:4], atol=tol,
                                   err_msg=name)
        assert r.rms_px < 1e-3


def test_link_tracker_rejects_bad_input(quarter_camera: cm.Camera) -> None:
    image = np.zeros((1750, 2304), np.uint8)
    with pytest.raises(ValueError, match="targets: at least 3"):
        cm.link_tracker(image, quarter_camera, [])
    targets = [cm.TrackerTarget(name=n, radius_mm=19.05, tracker_mm=[i, 0, 0])
               for i, n in enumerate("ABC")]
    res = cm.link_tracker(image, quarter_camera, targets)  # a blank image: a status, no exception
    assert not res.ok and res.message
    with pytest.raises(ValueError, match="tracker_mm: expected 3 values"):
        cm.TrackerTarget(name="D", tracker_mm=[1.0, 2.0])
