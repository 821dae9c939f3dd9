"""circlemetry.Camera: construction, numpy views, projection against OpenCV and mrcal, errors."""

from __future__ import annotations

import copy
import pickle

import cv2
import numpy as np
import pytest

import circlemetry as cm
from conftest import points_in_view


def test_lens_model_enum_is_the_registry() -> None:
    names = {m.model_name for m in cm.LensModel.__members__.values()}
    assert names == {"pinhole", "opencv5", "opencv8"}
    for model in cm.LensModel.__members__.values():
        assert cm.LensModel.from_name(model.model_name) == model
        assert cm.LensModel.from_name(model.mrcal_name) == model
        assert len(model.param_names) == model.num_params
    assert cm.LensModel.OPENCV8.param_names[-1] == "k6"
    with pytest.raises(ValueError, match="splined"):
        cm.LensModel.from_name("splined")


def test_construction_and_properties(quarter_camera: cm.Camera) -> None:
    cam = quarter_camera
    assert cam.model == cm.LensModel.OPENCV5 and cam.lens_model == "opencv5"
    assert cam.image_size == (2304, 1750)
    np.testing.assert_array_equal(cam.K, [[6972.5, 0, 1167.125], [0, 6972.5, 880.125], [0, 0, 1]])
    np.testing.assert_array_equal(cam.distortion, [-0.09, 0.07, -0.0005, -0.0005, 0.045])
    same = cm.Camera("opencv5", 2304, 1750, cam.params)
    assert same == cam
    assert cm.Camera(cm.LensModel.OPENCV5, 2304, 1750, list(cam.params)) == cam
    from_cv = cm.Camera.from_opencv(cam.K, cam.distortion, cam.image_size)
    assert from_cv == cam
    assert cm.Camera.from_opencv(cam.K, None, (10, 10)).lens_model == "pinhole"
    assert cam.to_dict()["K"][0][2] == 1167.125


def test_params_is_a_read_only_view(quarter_camera: cm.Camera) -> None:
    cam = quarter_camera
    p = cam.params
    assert p.dtype == np.float64 and not p.flags.writeable
    assert not p.flags.owndata  # a view into the C++ camera, not a copy
    with pytest.raises(ValueError):
        p[0] = 1.0
    new = p.copy()
    new[0] = 7000.0
    cam.params = new
    assert cam.fx == 7000.0
    assert p[0] == 7000.0  # the earlier view sees the new values (written in place)
    with pytest.raises(ValueError, match="needs 9 parameters"):
        cam.params = new[:5]


def test_copy_and_pickle(quarter_camera: cm.Camera) -> None:
    for other in (copy.copy(quarter_camera), copy.deepcopy(quarter_camera),
                  pickle.loads(pickle.dumps(quarter_camera))):
        assert other == quarter_camera and other is not quarter_camera


@pytest.mark.parametrize("preset", ["paper_mild_quarter", "paper_severe_quarter"])
def test_project_equals_cv2_project_points(preset: str, rng: np.random.Generator) -> None:
    cam = cm.preset_camera(preset)
    pts = points_in_view(cam, rng, 500)
    ours = cam.project(pts)
    theirs, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), cam.K,
                                  cam.distortion)
    assert ours.shape == (500, 2)
    assert np.max(np.abs(ours - theirs.reshape(-1, 2))) < 1e-9


def test_project_opencv8_equals_cv2(rng: np.random.Generator) -> None:
    dist = [-0.2, 0.05, 0.001, -0.0007, 0.01, 0.02, -0.01, 0.005]
    cam = cm.Camera.from_opencv([[1500.0, 0, 640], [0, 1490, 480], [0, 0, 1]], dist, (1280, 960))
    assert cam.lens_model == "opencv8"
    pts = points_in_view(cam, rng, 300)
    theirs, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), cam.K, cam.distortion)
    assert np.max(np.abs(cam.project(pts) - theirs.reshape(-1, 2))) < 1e-9


def test_project_equals_mrcal(rng: np.random.Generator) -> None:
    mrcal = pytest.importorskip("mrcal", reason="python3-mrcal (Debian) not available")
    for preset in ("paper_mild_quarter", "paper_severe_quarter"):
        cam = cm.preset_camera(preset)
        pts = points_in_view(cam, rng, 300)
        theirs = mrcal.project(pts, cam.model.mrcal_name, cam.params)
        assert np.max(np.abs(cam.project(pts) - theirs)) < 1e-9
        # mrcal.unproject returns z = 1 vectors for these models too.
        px = cam.project(pts)
        rays = cam.unproject(px)
        mrcal_rays = mrcal.unproject(px, cam.model.mrcal_name, cam.params)
        mrcal_rays = mrcal_rays / mrcal_rays[:, 2:3]
        assert np.max(np.abs(rays - mrcal_rays)) < 1e-9


def test_unproject_inverts_project(severe_camera: cm.Camera, rng: np.random.Generator) -> None:
    pts = points_in_view(severe_camera, rng, 400)
    rays = severe_camera.unproject(severe_camera.project(pts))
    np.testing.assert_allclose(rays[:, 2], 1.0)
    np.testing.assert_allclose(rays[:, :2], pts[:, :2] / pts[:, 2:3], atol=1e-12)
    unit = severe_camera.unproject(severe_camera.project(pts), normalize=True)
    np.testing.assert_allclose(np.linalg.norm(unit, axis=1), 1.0, atol=1e-15)
    single = severe_camera.unproject(severe_camera.project(pts[0]))
    assert single.shape == (3,)


def test_undistort_points_matches_cv2(quarter_camera: cm.Camera, rng: np.random.Generator) -> None:
    cam = quarter_camera
    px = points_in_view(cam, rng, 200)
    distorted = cam.project(px)
    ideal = cam.undistort_points(distorted)
    truth = px[:, :2] / px[:, 2:3] * [cam.fx, cam.fy] + [cam.cx, cam.cy]
    assert np.max(np.abs(ideal - truth)) < 1e-9
    # OpenCV's fixed-point undistortion with enough iterations agrees to its own tolerance.
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15)
    theirs = cv2.undistortPointsIter(distorted.reshape(-1, 1, 2), cam.K, cam.distortion, None,
                                     cam.K, criteria).reshape(-1, 2)
    assert np.max(np.abs(ideal - theirs)) < 1e-6
    np.testing.assert_allclose(cam.distort_points(ideal), distorted, atol=1e-9)


def test_rescaled_follows_the_pixel_convention(quarter_camera: cm.Camera) -> None:
    full = quarter_camera.rescaled(4.0)
    assert full.image_size == (9216, 7000)
    assert full.cx == pytest.approx((1167.125 + 0.5) * 4 - 0.5)
    np.testing.assert_allclose(full.project([10.0, 5.0, 600.0]),
                               (quarter_camera.project([10.0, 5.0, 600.0]) + 0.5) * 4 - 0.5,
                               rtol=0, atol=1e-9)


def test_bad_input_raises_value_error_naming_the_argument(quarter_camera: cm.Camera) -> None:
    cam = quarter_camera
    with pytest.raises(ValueError, match=r"points: expected shape \(N, 3\)"):
        cam.project(np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"points\[1\].*behind the camera"):
        cam.project([[0, 0, 1.0], [0, 0, -1.0]])
    with pytest.raises(ValueError, match="points: contains NaN"):
        cam.project([[0, 0, np.nan]])
    with pytest.raises(ValueError, match="pixels"):
        cam.unproject("abc")
    with pytest.raises(ValueError, match="needs 9 parameters"):
        cm.Camera("opencv5", 100, 100, [1.0, 1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="image size"):
        cm.Camera("pinhole", 0, 100, [1.0, 1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="lens model"):
        cm.Camera("fisheye", 100, 100, [1.0, 1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"K: expected shape \(3, 3\)"):
        cm.Camera.from_opencv(np.eye(2), None, (10, 10))
    with pytest.raises(ValueError, match="scale|rescale"):
        cam.rescaled(-1.0)


def test_project_accepts_any_array_layout(quarter_camera: cm.Camera) -> None:
    # float64 C-contiguous input is read in place; lists, float32 or strided arrays are converted
    # once; the results are the same either way.
    pts = np.array([[1.0, 2.0, 500.0], [3.0, -4.0, 700.0]])
    np.testing.assert_array_equal(quarter_camera.project(pts.astype(np.float32).astype(np.float64)),
                                  quarter_camera.project(pts))
    wide = np.zeros((2, 6))
    wide[:, ::2] = pts
    np.testing.assert_array_equal(quarter_camera.project(wide[:, ::2]), quarter_camera.project(pts))
