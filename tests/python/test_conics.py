"""Ellipse fitting, conics and the images of circles, on exact synthetic data."""

from __future__ import annotations

import numpy as np
import pytest

import circlemetry as cm

METHODS = ["ls", "taubin", "hyper", "fitzgibbon", "hyper_renorm"]


def ellipse_points(e: cm.EllipseParams, n: int, t0: float = 0.0, span: float = 2 * np.pi) -> np.ndarray:
    t = t0 + np.linspace(0.0, span, n, endpoint=False)
    c, s = np.cos(e.angle_rad), np.sin(e.angle_rad)
    x, y = e.a * np.cos(t), e.b * np.sin(t)
    return np.c_[e.cx + c * x - s * y, e.cy + s * x + c * y]


@pytest.mark.parametrize("method", METHODS)
def test_fit_ellipse_is_exact_on_exact_points(method: str) -> None:
    truth = cm.EllipseParams(cx=812.5, cy=-40.25, a=120.0, b=45.0, angle_rad=0.6)
    fit = cm.fit_ellipse(ellipse_points(truth, 40, span=4.0), method=method)
    assert fit.ok, fit.message
    assert fit.status == "ok" and fit.num_points == 40
    for field in ("cx", "cy", "a", "b", "angle_rad"):
        assert getattr(fit.ellipse, field) == pytest.approx(getattr(truth, field), abs=1e-7)
    assert fit.rms_residual_px < 1e-8
    np.testing.assert_allclose(cm.conic_center(fit.conic), truth.center, atol=1e-7)
    assert cm.conic_angle(fit.conic, cm.conic_from_ellipse(truth)) < 1e-9


def test_hyper_beats_least_squares_bias_on_an_arc(rng: np.random.Generator) -> None:
    truth = cm.EllipseParams(cx=0.0, cy=0.0, a=100.0, b=60.0, angle_rad=0.2)
    clean = ellipse_points(truth, 60, t0=0.3, span=2.5)
    errors: dict[str, list[float]] = {"ls": [], "hyper": []}
    for _ in range(200):
        noisy = clean + rng.normal(0.0, 0.5, clean.shape)
        for m in errors:
            fit = cm.fit_ellipse(noisy, method=m)
            errors[m].append(fit.ellipse.a - truth.a)
    # Algebraic LS shrinks the ellipse on a partial arc; HyperLS removes that bias.
    assert abs(np.mean(errors["hyper"])) < 0.5 * abs(np.mean(errors["ls"]))


def test_fit_failures_are_statuses_and_bad_input_is_value_error() -> None:
    few = cm.fit_ellipse([[0, 0], [1, 0], [0, 1], [1, 1]])
    assert not few.ok and few.status == "too_few_points" and few.message
    line = cm.fit_ellipse(np.c_[np.arange(10.0), 2 * np.arange(10.0)])
    assert not line.ok and line.status in ("degenerate", "not_an_ellipse")
    with pytest.raises(ValueError, match="ellipse fit method"):
        cm.fit_ellipse(np.zeros((6, 2)), method="magic")
    with pytest.raises(ValueError, match=r"points: expected shape \(N, 2\)"):
        cm.fit_ellipse(np.zeros((6, 3)))
    with pytest.raises(ValueError, match="points: contains NaN"):
        cm.fit_ellipse([[np.nan, 0.0]] * 6)


def test_conic_round_trip_and_image_of_circle() -> None:
    e = cm.EllipseParams(cx=10.0, cy=20.0, a=5.0, b=3.0, angle_rad=-0.4)
    again = cm.ellipse_from_conic(cm.conic_from_ellipse(e))
    assert (again.cx, again.cy, again.a, again.b) == pytest.approx((10, 20, 5, 3), abs=1e-12)
    assert again.angle_rad == pytest.approx(-0.4, abs=1e-12)
    assert e.angle_deg == pytest.approx(np.degrees(-0.4))
    K = np.array([[2000.0, 0, 640], [0, 2000, 480], [0, 0, 1]])
    H = cm.plane_homography(K, [0.3, -0.2, 0.1], [-20.0, 10.0, 400.0])
    Q = cm.image_of_circle(H, 5.0)
    assert cm.is_ellipse(Q)
    # The ellipse centre (pole of the line at infinity) is not the image of the circle's centre.
    ec = cm.image_of_circle_ellipse_center(H, 5.0)
    np.testing.assert_allclose(ec, cm.conic_center(Q), atol=1e-9)
    assert np.linalg.norm(ec - cm.image_of_circle_center(H)) > 0.01
    with pytest.raises(ValueError, match="not a real non-degenerate ellipse"):
        cm.ellipse_from_conic(np.diag([1.0, -1.0, -1.0]))
    with pytest.raises(ValueError, match="R: is not a rotation"):
        cm.plane_homography(K, np.ones((3, 3)), [0, 0, 1])


def test_circle_image_through_the_camera(quarter_camera: cm.Camera) -> None:
    circle = cm.circle_on_plane([0.4, 0.1, 0.0], [30.0, -20.0, 500.0], [40.0, 30.0, 0.0], 2.5)
    pts = cm.sample_circle_image(quarter_camera, circle, 128)
    assert pts.shape == (128, 2)
    centre = cm.distorted_image_center(quarter_camera, circle)
    np.testing.assert_allclose(centre, cm.fit_ellipse(pts).ellipse.center, atol=1e-6)
    true_centre = cm.projected_circle_center(quarter_camera, circle)
    np.testing.assert_allclose(true_centre, quarter_camera.project(circle.center), atol=1e-9)
    assert 1e-4 < np.linalg.norm(centre - true_centre) < 1.0  # the eccentricity
    with pytest.raises(ValueError, match="behind the camera"):
        cm.sample_circle_image(quarter_camera, cm.Circle3d(center=[0, 0, 1], normal=[1, 0, 0], radius=5.0), 16)
    with pytest.raises(ValueError, match="radius"):
        cm.Circle3d(radius=-1.0)


def test_circle_pose_recovers_the_circle() -> None:
    K = np.array([[6972.5, 0, 1167.125], [0, 6972.5, 880.125], [0, 0, 1]])
    normal = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    Q = cm.image_of_circle3d(K, [15.0, -8.0, 600.0], normal, 94.4)
    r = cm.circle_pose(Q, K, 94.4)
    assert r.ok and not r.fronto_parallel
    errs = [np.linalg.norm(c.center_mm - [15.0, -8.0, 600.0]) for c in r.candidates]
    assert min(errs) < 1e-6
    best = r.candidates[int(np.argmin(errs))]
    np.testing.assert_allclose(best.normal, normal, atol=1e-9)
    pts = cm.sample_circle3d_image(K, [15.0, -8.0, 600.0], normal, 94.4, 200)
    est = cm.estimate_circle_pose(pts, K, 94.4, sigma_px=0.1)
    assert est.ok and est.num_points == 200
    assert np.all(np.linalg.eigvalsh(est.covariance[0].center_cov_mm2) >= -1e-18)
    with pytest.raises(ValueError, match="radius"):
        cm.circle_pose(Q, K, -1.0)
    with pytest.raises(ValueError, match=r"conic: expected shape \(3, 3\)"):
        cm.circle_pose(np.eye(2), K, 1.0)
