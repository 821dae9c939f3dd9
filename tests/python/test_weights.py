"""Per-observation weights and the board warp through Python: the weights reach every solver
(mrcal's convention, σ_i = σ / w_i), bad weights are refused, and on mrcal's real figueroa corners
the mrcal method with mrcal's weights, warp and regularisation gives mrcal's published solution."""

from __future__ import annotations

import os
import pathlib

import numpy as np
import pytest

import circlemetry as cm
from conftest import SOURCE_DIR

BOARD = cm.BoardSpec(rows=6, cols=8, spacing_mm=10.0, diameter_mm=5.0)


def noisy_views(camera: cm.Camera, n: int, rng: np.random.Generator,
                weights: np.ndarray | None = None) -> list[cm.ViewObservations]:
    out = []
    for i, pose in enumerate(cm.sample_board_poses(camera, BOARD, n, seed=7)):
        truth = cm.compute_board_truth(camera, BOARD, pose)
        q = truth.ellipse_centers_px + rng.normal(0.0, 0.05, truth.ellipse_centers_px.shape)
        out.append(cm.ViewObservations(np.arange(BOARD.num_circles), q, camera.image_size,
                                       f"view{i}", weights=weights))
    return out


def test_weights_are_kept_refused_when_bad_and_scale_only_the_unit_sigma(
        quarter_camera: cm.Camera) -> None:
    n = BOARD.num_circles
    w = np.linspace(0.25, 1.0, n)
    v = cm.ViewObservations(np.arange(n), np.zeros((n, 2)), (100, 100), "v", weights=w)
    np.testing.assert_array_equal(v.weights, w)
    assert v.circles[3].weight == w[3]
    assert np.all(cm.ViewObservations([0], [[1.0, 2.0]], (10, 10)).weights == 1.0)
    for bad, match in ((np.zeros(n), "weight 0 must be finite and > 0"),
                       (np.full(n, np.nan), "weights: contains NaN"), (np.ones(n - 1), "weights for")):
        with pytest.raises(ValueError, match=match):
            cm.ViewObservations(np.arange(n), np.zeros((n, 2)), (100, 100), weights=bad)

    # The same residual pattern with every weight ×4: the minimum is the same, the parameters'
    # σ too, and the unit σ is 4× (it is the σ of a weight-1 observation).
    one = cm.calibrate_views(noisy_views(quarter_camera, 8, np.random.default_rng(3)), BOARD,
                             quarter_camera.image_size, method="iterate")
    four = cm.calibrate_views(
        noisy_views(quarter_camera, 8, np.random.default_rng(3), np.full(n, 4.0)), BOARD,
        quarter_camera.image_size, method="iterate")
    assert one.ok and four.ok, (one.message, four.message)
    # In units of σ: about one run in six ends 8e-5 px (3e-5 σ) from the others, the start's
    # threaded sums (not order-fixed, 1e-11 apart) carried through iterate (not yet traced).
    moved = np.abs(four.camera.params - one.camera.params)
    assert np.all(moved <= 1e-3 * np.asarray(one.uncertainty.intrinsics_stddev)), moved
    np.testing.assert_allclose(four.uncertainty.intrinsics_stddev,
                               one.uncertainty.intrinsics_stddev, rtol=1e-4)
    assert four.uncertainty.sigma_px == pytest.approx(4.0 * one.uncertainty.sigma_px, rel=1e-4)

    # Unequal weights move the answer; zhang (OpenCV's objective) ignores them.
    tilted = cm.calibrate_views(noisy_views(quarter_camera, 8, np.random.default_rng(3), w),
                                BOARD, quarter_camera.image_size, method="iterate")
    assert np.abs(tilted.camera.params[:4] - one.camera.params[:4]).max() > 1e-4
    z1 = cm.calibrate_views(noisy_views(quarter_camera, 8, np.random.default_rng(3)), BOARD,
                            quarter_camera.image_size, method="zhang")
    zw = cm.calibrate_views(noisy_views(quarter_camera, 8, np.random.default_rng(3), w), BOARD,
                            quarter_camera.image_size, method="zhang")
    # zhang drops the weights, so both solve one problem. OpenCV stops once a step is below 1e-8
    # of its parameters' norm (calibrate.cc), where its last steps still move the parameters by
    # ~1e-5 of their σ, so two runs whose starts differ in the 11th digit (the start's threads sum
    # in any order) end that far apart: compared in units of the reported σ.
    difference = np.abs(zw.camera.params - z1.camera.params)
    assert np.all(difference <= 1e-3 * np.asarray(z1.uncertainty.intrinsics_stddev)), difference


def figueroa_corners() -> pathlib.Path | None:
    env = os.environ.get("CIRCLEMETRY_DATA")
    root = pathlib.Path(env) if env else SOURCE_DIR.parent / "shared" / "datasets"
    path = (root / "mrcal_doc_figueroa_overpass_board_observations" / "extracted" /
            "cam0_corners.txt")
    return path if path.is_file() else None


def test_figueroa_with_mrcals_weights_warp_and_regularisation_is_mrcals_published_solution() -> None:
    path = figueroa_corners()
    if path is None:
        pytest.skip("mrcal_doc_figueroa_overpass_board_observations absent: set CIRCLEMETRY_DATA "
                    "or place shared/datasets beside the checkout")
    rows = np.loadtxt(path)  # frame row col x y weight; weight <= 0: missing or outlier
    rows = rows[rows[:, 5] > 0]
    views = []
    for frame in np.unique(rows[:, 0]):
        r = rows[rows[:, 0] == frame]
        views.append(cm.ViewObservations((r[:, 1] * 10 + r[:, 2]).astype(int), r[:, 3:5],
                                         (6016, 4016), f"frame{int(frame)}", weights=r[:, 5]))
    board = cm.BoardSpec(rows=10, cols=10, spacing_mm=77.0, diameter_mm=0.001)
    result = cm.calibrate_views(views, board, (6016, 4016), method="mrcal", lens_model="opencv8",
                                board_warp=True, mrcal_regularization=True,
                                compute_uncertainty=False)
    assert result.ok, result.message
    published = [2073.872915, 2077.452267, 3004.686823, 1997.377253]
    np.testing.assert_allclose(result.camera.params[:4], published, rtol=0, atol=0.01)
    assert result.board_warp_estimated
    np.testing.assert_allclose(result.board_warp_mm, [-1.0398259, 0.5249293], rtol=0, atol=1e-4)
