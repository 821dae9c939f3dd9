"""Projection uncertainty against mrcal's own: the same observations solved by our mrcal method,
handed to mrcal.optimize as optimization_inputs, and mrcal.projection_uncertainty compared with
ours at the image centre and corners (docs/calibration.md#uncertainty)."""

from __future__ import annotations

import numpy as np
import pytest

import circlemetry as cm

try:
    import mrcal
    MRCAL_MISSING = ""
except ImportError as error:  # the Debian package python3-mrcal, for /usr/bin/python3 only
    mrcal = None
    MRCAL_MISSING = f"mrcal not importable ({error}); install python3-mrcal"

NOISE_PX = 0.1


def synthetic_calibration() -> tuple[cm.CalibrationResult, cm.BoardSpec, list[cm.ViewObservations]]:
    cam = cm.preset_camera("paper_mild_quarter")
    board = cm.BoardSpec(rows=9, cols=12, spacing_mm=12.0, diameter_mm=6.0)
    poses = cm.sample_board_poses(cam, board, 12, seed=5, max_tilt_deg=50.0)
    centers = board.circle_centers()
    rng = np.random.default_rng(3)
    views = []
    for k, pose in enumerate(poses):
        q = cam.project(centers @ pose.R.T + pose.t) + rng.normal(0.0, NOISE_PX, (len(centers), 2))
        views.append(cm.ViewObservations(np.arange(len(centers)), q, cam.image_size, f"view{k}"))
    result = cm.calibrate_views(views, board, cam.image_size, method="mrcal")
    assert result.ok, result.message
    assert result.uncertainty.ok, result.uncertainty.message
    return result, board, views


def mrcal_optimization_inputs(result: cm.CalibrationResult, board: cm.BoardSpec,
                              views: list[cm.ViewObservations]) -> dict:
    """Our problem in mrcal's terms: one camera at the reference, each view a board frame
    (frames_rt_toref = camera_from_board), no regularisation, warp or outlier rejection."""
    obs = np.zeros((len(views), board.rows, board.cols, 3))
    for f, view in enumerate(views):
        for c in view.circles:  # board index row * cols + col is mrcal's grid point (row, col)
            obs[f, c.index // board.cols, c.index % board.cols] = (*c.center_px, 1.0)
    frames = np.array([np.r_[v.rvec, v.tvec] for v in result.views if v.used])
    return dict(
        intrinsics=np.array([result.camera.params]),
        extrinsics_rt_fromref=np.zeros((0, 6)),
        frames_rt_toref=frames,
        points=None,
        observations_board=obs,
        indices_frame_camintrinsics_camextrinsics=np.array(
            [[f, 0, -1] for f in range(len(views))], dtype=np.int32),
        observations_point=None,
        indices_point_camintrinsics_camextrinsics=None,
        lensmodel="LENSMODEL_OPENCV5",
        imagersizes=np.array([result.camera.image_size], dtype=np.int32),
        calobject_warp=None,
        # True although the camera has no extrinsics: mrcal 2.2's uncertainty refuses otherwise.
        do_optimize_intrinsics_core=True,
        do_optimize_intrinsics_distortions=True,
        do_optimize_extrinsics=True,
        do_optimize_frames=True,
        do_optimize_calobject_warp=False,
        do_apply_outlier_rejection=False,
        do_apply_regularization=False,
        calibration_object_spacing=board.spacing_mm,
        verbose=False,
    )


@pytest.mark.skipif(mrcal is None, reason=MRCAL_MISSING)
def test_mrcal_rule_equals_mrcal_projection_uncertainty() -> None:
    result, board, views = synthetic_calibration()
    inputs = mrcal_optimization_inputs(result, board, views)
    mrcal.optimize(**inputs)  # from our solution: the same objective, so it stays there
    np.testing.assert_allclose(inputs["intrinsics"][0], result.camera.params, rtol=1e-6, atol=1e-8)
    model = mrcal.cameramodel(optimization_inputs=inputs, icam_intrinsics=0)

    ours = result.uncertainty.projection
    assert [p.where for p in ours] == ["center", "top_left", "top_right", "bottom_left",
                                       "bottom_right"]
    depth = result.mean_board_distance_mm
    p_cam = result.camera.unproject(np.array([p.pixel for p in ours])) * depth  # rays with z = 1
    sigma = result.uncertainty.sigma_px
    theirs = mrcal.projection_uncertainty(p_cam, model, what="covariance",
                                          observed_pixel_uncertainty=sigma)
    for p, cov in zip(ours, theirs):
        # The same linearisation of the same problem, so equal up to mrcal's last solver step
        # (measured: 2e-9 relative; the tolerance leaves room for other solver builds).
        np.testing.assert_allclose(p.covariance, cov, rtol=1e-5, atol=1e-5 * np.abs(cov).max(),
                                   err_msg=p.where)
        worst = np.sqrt(np.linalg.eigvalsh(cov)[-1])
        assert p.worst_direction_stddev_px == pytest.approx(worst, rel=1e-5), p.where
        # The intrinsics-only rule is a different quantity, not a rounding of this one.
        assert abs(p.intrinsics_only_worst_direction_stddev_px / worst - 1) > 0.05, p.where

    # With its default σ (the std of the residuals, no correction for the fitted parameters) mrcal
    # reports √((m − n)/m) of ours: the definitions of σ differ, nothing else.
    m, n = result.uncertainty.num_residuals, result.uncertainty.num_free_parameters
    default = mrcal.projection_uncertainty(p_cam, model, what="worstdirection-stdev")
    for p, value in zip(ours, default):
        assert value == pytest.approx(p.worst_direction_stddev_px * np.sqrt((m - n) / m),
                                      rel=1e-5), p.where


def test_projection_uncertainty_over_pixels_matches_the_stored_rows() -> None:
    result, _, _ = synthetic_calibration()
    stored = result.uncertainty.projection
    at = result.projection_uncertainty(np.array([p.pixel for p in stored]))
    for a, p in zip(at, stored):
        assert a.ok
        np.testing.assert_array_equal(a.covariance, p.covariance)
        assert a.depth_mm == pytest.approx(result.mean_board_distance_mm)
    n = len(result.camera.params)
    full = result.uncertainty.full_parameter_covariance
    assert full.shape == (n + 6 * result.views_used, n + 6 * result.views_used)
    np.testing.assert_allclose(full[:n, :n], result.uncertainty.intrinsics_covariance)
    assert np.all(np.linalg.eigvalsh(full) > 0)
    far = result.projection_uncertainty([[-1e6, -1e6]], depth_mm=500.0)[0]
    assert not far.ok and far.status == "no_ray" and far.message
    with pytest.raises(ValueError, match="depth_mm"):
        result.projection_uncertainty([[10.0, 10.0]], depth_mm=-1.0)
