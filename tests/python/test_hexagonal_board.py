"""Hexagonal (BoofCV CIRCLE_HEXAGONAL) boards from Python: the spec from keywords and board.yaml,
and a rendered hexagonal board detected, labelled and measured against the exact truth."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

import circlemetry as cm


def expected_centers(rows: int, cols: int, s: float) -> np.ndarray:
    # Triangular lattice: rows s·√3/2 apart, the bottom row never offset.
    return np.array([[(2 * j + (rows - 1 - i) % 2) * s / 2, i * s * np.sqrt(3) / 2, 0.0]
                     for i in range(rows) for j in range(cols)])


def test_hexagonal_board_from_keywords_and_yaml(tmp_path: pathlib.Path) -> None:
    board = cm.BoardSpec(pattern="hexagonal_circles", rows=4, cols=5, spacing_mm=12.0,
                         diameter_mm=10.0)
    assert board.pattern == "hexagonal_circles" and board.num_circles == 20
    np.testing.assert_allclose(board.circle_centers(), expected_centers(4, 5, 12.0), atol=1e-12)
    # Six neighbours at the spacing around an inner circle.
    c = board.circle_centers()
    d = np.linalg.norm(c - c[1 * 5 + 2], axis=1)
    assert np.sum(np.abs(d - 12.0) < 1e-9) == 6 and np.min(d[d > 0]) == pytest.approx(12.0)

    board.pattern = cm.BoardPattern.HEXAGONAL_CIRCLES
    assert board.pattern == "hexagonal_circles"
    path = tmp_path / "board.yaml"
    path.write_text("pattern: hexagonal_circles\nrows: 24\ncols: 14\nspacing_mm: 12\n"
                    "diameter_mm: 10\n")
    loaded = cm.BoardSpec.load(str(path))
    assert (loaded.pattern, loaded.rows, loaded.cols) == ("hexagonal_circles", 24, 14)
    assert cm.BoardSpec.from_yaml(loaded.to_yaml()).circle_centers() == pytest.approx(
        loaded.circle_centers())
    # Circles as large as their centre distance would touch.
    with pytest.raises(ValueError, match="diameter_mm"):
        cm.BoardSpec(pattern="hexagonal_circles", rows=4, cols=5, spacing_mm=10.0,
                     diameter_mm=10.0)
    with pytest.raises(ValueError, match="hexagonal_circles"):
        cm.BoardSpec(pattern="hexagon")


@pytest.mark.parametrize("rows", [7, 8])  # odd: no symmetry; even: 180° resolved by the rule
def test_rendered_hexagonal_board_is_detected_and_labelled(quarter_camera: cm.Camera,
                                                           rows: int) -> None:
    cam = quarter_camera.rescaled(0.5)  # 1152×875: fast to render and detect
    board = cm.BoardSpec(pattern="hexagonal_circles", rows=rows, cols=8, spacing_mm=10.0,
                         diameter_mm=7.5)
    for i, pose in enumerate(cm.sample_board_poses(cam, board, 2, seed=3, max_tilt_deg=40)):
        image, truth = cm.render_board_view(cam, board, pose, noise_dn=0.5, seed=3, view_index=i)
        det = cm.detect_circle_grid(image, board)
        assert det.ok, det.message
        # Upright sampled poses: board +x near image +x, so the labels are the board's own.
        np.testing.assert_array_equal(det.observations.indices, np.arange(board.num_circles))
        err = np.linalg.norm(det.observations.centers_px - truth.ellipse_centers_px, axis=1)
        assert np.max(err) < 0.05, np.max(err)
