"""Camera exports read by third-party code: COLMAP's cameras.txt by pycolmap (PyPI; the test skips
when it is not installed), ROS camera_info and Kalibr camchain by PyYAML with strict schema
readers that check what camera_calibration_parsers and Kalibr's ConfigReader check, and each
export's projection against pycolmap's / OpenCV's own. Then convert_camera on the default job's
camera and on bad input (docs/calibration.md#exports)."""

from __future__ import annotations

import json
import pathlib
import subprocess
from typing import Any

import cv2
import numpy as np
import pytest
import yaml

import circlemetry as cm
from conftest import SOURCE_DIR, cli, points_in_view

DEFAULT_CAMERA = SOURCE_DIR / "datasets" / "default" / "camera.json"


def cameras() -> dict[str, cm.Camera]:
    """One camera per COLMAP / ROS / Kalibr model we write, at 1/4 scale."""
    default = cm.Camera.load(str(DEFAULT_CAMERA))  # opencv5, k3 = 0.045
    k = list(default.params[:4])
    return {
        "pinhole": cm.Camera("pinhole", 2304, 1750, k),
        "opencv5_k3_zero": cm.Camera("opencv5", 2304, 1750, k + [-0.09, 0.07, -5e-4, 3e-4, 0.0]),
        "opencv5": default,
        "opencv8": cm.Camera("opencv8", 2304, 1750,
                             k + [0.3, -0.05, 2e-4, -1e-4, 0.01, 0.38, -0.02, 0.015]),
    }


def sample_points(camera: cm.Camera) -> np.ndarray:
    return points_in_view(camera, np.random.default_rng(7), 200, margin=0.0)


def opencv_projection(points: np.ndarray, K: np.ndarray, dist: list[float]) -> np.ndarray:
    """cv2.projectPoints: OpenCV's plumb_bob / rational model, which ROS and Kalibr name."""
    px, _ = cv2.projectPoints(points.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K,
                              np.asarray(dist, dtype=np.float64))
    return px.reshape(-1, 2)


# --- COLMAP: pycolmap ----------------------------------------------------------------------------

def pycolmap_camera(text: str, directory: pathlib.Path) -> Any:
    """COLMAP's own reader: a sparse text model of this cameras.txt and no images or points."""
    pycolmap = pytest.importorskip(
        "pycolmap", reason="pycolmap not installed (scripts/setup.sh installs it from PyPI)")
    directory.mkdir()
    (directory / "cameras.txt").write_text(text)
    (directory / "images.txt").write_text("")
    (directory / "points3D.txt").write_text("")
    reconstruction = pycolmap.Reconstruction()
    reconstruction.read_text(str(directory))
    assert len(reconstruction.cameras) == 1
    return reconstruction


@pytest.mark.parametrize("name,model", [("pinhole", "PINHOLE"), ("opencv5_k3_zero", "OPENCV"),
                                        ("opencv5", "FULL_OPENCV"), ("opencv8", "FULL_OPENCV")])
def test_pycolmap_reads_our_cameras_txt_and_projects_like_us(name: str, model: str,
                                                             tmp_path: pathlib.Path) -> None:
    camera = cameras()[name]
    rec = pycolmap_camera(camera.to_colmap(camera_id=3), tmp_path / "sparse")
    colmap = rec.cameras[3]
    assert colmap.model.name == model
    assert (colmap.width, colmap.height) == camera.image_size
    # COLMAP's principal point is ours + 0.5 (its top-left pixel centre is (0.5, 0.5)) ...
    assert colmap.principal_point_x == camera.cx + 0.5
    assert colmap.principal_point_y == camera.cy + 0.5
    assert colmap.focal_length_x == camera.fx and colmap.focal_length_y == camera.fy
    # ... so every point lands half a pixel further right and down in COLMAP, and nowhere else.
    points = sample_points(camera)
    shift = colmap.img_from_cam(points) - camera.project(points)
    np.testing.assert_allclose(shift, 0.5, rtol=0, atol=1e-10)
    # COLMAP's writer, read back by us: the same camera, exactly.
    out = tmp_path / "written"
    out.mkdir()
    rec.write_text(str(out))
    assert cm.Camera.from_colmap((out / "cameras.txt").read_text()) == camera


# --- ROS camera_info: the schema camera_calibration_parsers reads --------------------------------

ROS_KEYS = {"image_width", "image_height", "camera_name", "camera_matrix", "distortion_model",
            "distortion_coefficients", "rectification_matrix", "projection_matrix"}


def ros_matrix(doc: dict[str, Any], key: str, rows: int, cols: int) -> np.ndarray:
    m = doc[key]
    assert set(m) == {"rows", "cols", "data"}, key
    assert m["rows"] == rows and m["cols"] == cols, key
    assert type(m["rows"]) is int and type(m["cols"]) is int, key
    assert len(m["data"]) == rows * cols, key
    assert all(type(v) is float for v in m["data"]), f"{key}: {m['data']}"
    return np.array(m["data"], dtype=np.float64).reshape(rows, cols)


def read_ros_camera_info(text: str) -> tuple[tuple[int, int], np.ndarray, str, list[float]]:
    doc = yaml.safe_load(text)
    assert set(doc) == ROS_KEYS
    assert type(doc["image_width"]) is int and type(doc["image_height"]) is int
    assert isinstance(doc["camera_name"], str)
    K = ros_matrix(doc, "camera_matrix", 3, 3)
    model = doc["distortion_model"]
    n = {"plumb_bob": 5, "rational_polynomial": 8}[model]
    D = ros_matrix(doc, "distortion_coefficients", 1, n).ravel().tolist()
    np.testing.assert_array_equal(ros_matrix(doc, "rectification_matrix", 3, 3), np.eye(3))
    np.testing.assert_array_equal(ros_matrix(doc, "projection_matrix", 3, 4), np.c_[K, [0, 0, 0]])
    return (doc["image_width"], doc["image_height"]), K, model, D


@pytest.mark.parametrize("name,model", [("pinhole", "plumb_bob"), ("opencv5", "plumb_bob"),
                                        ("opencv8", "rational_polynomial")])
def test_ros_camera_info_schema_and_projection(name: str, model: str) -> None:
    camera = cameras()[name]
    size, K, read_model, D = read_ros_camera_info(camera.to_ros_camera_info("left"))
    assert size == camera.image_size and read_model == model
    np.testing.assert_array_equal(K, camera.K)
    points = sample_points(camera)
    np.testing.assert_allclose(opencv_projection(points, K, D), camera.project(points),
                               rtol=0, atol=1e-10)
    assert yaml.safe_load(camera.to_ros_camera_info("left"))["camera_name"] == "left"


def test_ros_file_written_by_pyyaml_reads_back() -> None:
    """A camera_info as rospy's camera_info_manager dumps it (yaml.dump, block style)."""
    camera = cameras()["opencv8"]
    _, K, model, D = read_ros_camera_info(camera.to_ros_camera_info())
    doc = {"image_width": 2304, "image_height": 1750, "camera_name": "cam",
           "camera_matrix": {"rows": 3, "cols": 3, "data": K.ravel().tolist()},
           "distortion_model": model,
           "distortion_coefficients": {"rows": 1, "cols": 8, "data": D},
           "rectification_matrix": {"rows": 3, "cols": 3, "data": np.eye(3).ravel().tolist()},
           "projection_matrix": {"rows": 3, "cols": 4,
                                 "data": np.c_[K, [0, 0, 0]].ravel().tolist()}}
    assert cm.Camera.from_ros_camera_info(yaml.dump(doc)) == camera


# --- Kalibr: the checks of Kalibr's ConfigReader (CameraParameters) ------------------------------

def read_kalibr_camchain(text: str) -> tuple[list[float], str, list[float], list[int]]:
    doc = yaml.safe_load(text)
    assert list(doc) == ["cam0"]
    cam = doc["cam0"]
    assert cam["camera_model"] == "pinhole"
    intrinsics = cam["intrinsics"]
    assert len(intrinsics) == 4
    # Kalibr refuses anything but floats here, and a negative principal point.
    assert all(type(v) is float for v in intrinsics), intrinsics
    assert intrinsics[0] > 0 and intrinsics[1] > 0 and intrinsics[2] >= 0 and intrinsics[3] >= 0
    model = cam["distortion_model"]
    coeffs = cam["distortion_coeffs"]
    assert len(coeffs) == {"radtan": 4, "none": 0}[model]
    assert all(type(v) is float for v in coeffs), coeffs
    resolution = cam["resolution"]
    assert len(resolution) == 2 and all(type(v) is int for v in resolution)
    assert isinstance(cam["rostopic"], str) and cam["cam_overlaps"] == []
    return intrinsics, model, coeffs, resolution


@pytest.mark.parametrize("name,model", [("pinhole", "none"), ("opencv5_k3_zero", "radtan")])
def test_kalibr_camchain_schema_and_projection(name: str, model: str) -> None:
    camera = cameras()[name]
    text = camera.to_kalibr()
    (fu, fv, pu, pv), read_model, coeffs, resolution = read_kalibr_camchain(text)
    assert read_model == model and tuple(resolution) == camera.image_size
    assert (fu, fv, pu, pv) == (camera.fx, camera.fy, camera.cx, camera.cy)  # no pixel shift
    points = sample_points(camera)
    K = np.array([[fu, 0, pu], [0, fv, pv], [0, 0, 1]])
    np.testing.assert_allclose(opencv_projection(points, K, coeffs), camera.project(points),
                               rtol=0, atol=1e-10)
    assert cm.Camera.from_kalibr(text) == camera


@pytest.mark.parametrize("name,coefficient", [("opencv5", "k3 = 0.045"), ("opencv8", "k3 = 0.01")])
def test_kalibr_refuses_what_radtan_cannot_hold(name: str, coefficient: str) -> None:
    with pytest.raises(cm.InputError, match=f"cannot be written exactly as a Kalibr camchain.*"
                                            f"{coefficient} is not 0"):
        cameras()[name].to_kalibr()


def test_camera_load_reads_every_export(tmp_path: pathlib.Path) -> None:
    camera = cameras()["opencv5_k3_zero"]
    for fmt, name in [("ros", "camera_info.yaml"), ("colmap", "cameras.txt"),
                      ("kalibr", "camchain.yml"), ("opencv", "camera.yml"),
                      ("mrcal", "c.cameramodel"), ("json", "camera.json"),
                      ("opencv", "camera.xml")]:
        camera.export(str(tmp_path / name), fmt)
        assert cm.Camera.load(str(tmp_path / name)) == camera, name
    with pytest.raises(ValueError, match="'rviz': expected ros, colmap, kalibr, json, opencv or mrcal"):
        camera.export(str(tmp_path / "x.yaml"), "rviz")


# --- convert_camera ------------------------------------------------------------------------------

def convert(*args: str | pathlib.Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(cli("convert_camera")), *map(str, args)], capture_output=True,
                          text=True, timeout=60)


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    """The default job's camera.json: calib_circles on views of the default board rendered with
    the default camera (six views at 1/4 scale, as scripts/run_default.sh does with twenty)."""
    root = tmp_path_factory.mktemp("exports_default_job")
    subprocess.run([str(cli("synth_board")), "--camera", str(DEFAULT_CAMERA), "--board",
                    str(SOURCE_DIR / "datasets/default/board.yaml"), "--views", "6", "--seed", "1",
                    "--noise-dn", "1", "-q", "--out", str(root / "boards")], check=True)
    subprocess.run([str(cli("calib_circles")), "--board",
                    str(SOURCE_DIR / "datasets/default/board.yaml"), "--iterate", "-q", "--out",
                    str(root / "camera.json"), str(root / "boards")], check=True,
                   capture_output=True)
    return root / "camera.json"


def test_convert_camera_exports_the_default_job_camera(calibrated: pathlib.Path,
                                                       tmp_path: pathlib.Path) -> None:
    original = cm.CameraFile.load(str(calibrated))
    assert original.method == "iterate" and original.views_used == 6
    camera = original.camera
    assert camera.lens_model == "opencv5" and abs(camera.fx - 6972.5) < 5
    for fmt, name in [("ros", "camera_info.yaml"), ("colmap", "cameras.txt"),
                      ("opencv", "camera.yml"), ("mrcal", "camera.cameramodel"),
                      ("json", "copy.json")]:
        result = convert("--to", fmt, "-q", calibrated, tmp_path / name)
        assert result.returncode == 0, result.stderr
        assert cm.Camera.load(str(tmp_path / name)) == camera, fmt
    text = (tmp_path / "camera_info.yaml").read_text()
    assert f"# calibration: method iterate rms_px {original.rms_px!r}" in text
    _, K, model, D = read_ros_camera_info(text)
    assert model == "plumb_bob" and D == list(camera.distortion)
    colmap = (tmp_path / "cameras.txt").read_text().splitlines()[-1].split()
    assert colmap[:4] == ["1", "FULL_OPENCV", "2304", "1750"]
    assert float(colmap[6]) == camera.cx + 0.5 and float(colmap[7]) == camera.cy + 0.5
    # The calibration's k3 has no place in Kalibr's radtan: refused, naming input and coefficient.
    result = convert("--to", "kalibr", calibrated, tmp_path / "camchain.yaml")
    assert result.returncode == 2
    assert str(calibrated) in result.stderr and "k3 = " in result.stderr
    assert "cannot be written exactly as a Kalibr camchain" in result.stderr
    assert not (tmp_path / "camchain.yaml").exists()


def test_convert_camera_chains_formats_and_names(tmp_path: pathlib.Path) -> None:
    """ROS → Kalibr → COLMAP → camera.json: the same camera at every step."""
    camera = cameras()["opencv5_k3_zero"]
    camera.export(str(tmp_path / "in.yaml"), "ros", camera_name="left")
    steps = [("kalibr", "camchain.yaml"), ("colmap", "cameras.txt"), ("json", "camera.json")]
    previous = tmp_path / "in.yaml"
    for fmt, name in steps:
        result = convert("--to", fmt, previous, tmp_path / name)
        assert result.returncode == 0, result.stderr
        assert cm.Camera.load(str(tmp_path / name)) == camera
        previous = tmp_path / name
    # The ROS name carries over into Kalibr's rostopic; --name overrides it.
    assert yaml.safe_load((tmp_path / "camchain.yaml").read_text())["cam0"]["rostopic"] == \
        "/left/image_raw"
    assert convert("--to", "ros", "--name", "right", tmp_path / "camera.json",
                   tmp_path / "right.yaml").returncode == 0
    assert yaml.safe_load((tmp_path / "right.yaml").read_text())["camera_name"] == "right"


def test_convert_camera_selects_one_of_several(tmp_path: pathlib.Path) -> None:
    two = tmp_path / "cameras.txt"
    two.write_text("1 PINHOLE 640 480 500 500 320 240\n2 PINHOLE 640 480 600 600 320 240\n")
    result = convert("--to", "json", two, tmp_path / "c.json")
    assert result.returncode == 2 and "holds 2 cameras (CAMERA_ID 1, 2)" in result.stderr
    assert not (tmp_path / "c.json").exists()
    assert convert("--to", "json", "--select", "2", two, tmp_path / "c.json").returncode == 0
    assert json.loads((tmp_path / "c.json").read_text())["K"][0][0] == 600


def test_convert_camera_help_has_an_example() -> None:
    result = convert("--help")
    assert result.returncode == 0
    assert "convert_camera --to ros camera.json camera_info.yaml" in result.stdout


@pytest.mark.parametrize("case", ["missing", "malformed_json", "bad_yaml", "unknown_extension",
                                  "output_is_input", "unknown_format"])
def test_convert_camera_refuses_bad_input(case: str, tmp_path: pathlib.Path) -> None:
    out = tmp_path / "out.yaml"
    src = tmp_path / "in.json"
    fmt = "ros"
    if case == "missing":
        expected, code = [str(src)], 2
    elif case == "malformed_json":
        src.write_text('{"format": "circlemetry.camera/1", "image_size": [2304, 1750],')
        expected, code = [str(src), "malformed JSON"], 2
    elif case == "bad_yaml":
        src = tmp_path / "in.yaml"
        src.write_text("image_width: 640\nimage_height: 480\ncamera_name: x\n"
                       "camera_matrix: {rows: 3, cols: 3, data: [1, 0, 0]}\n")
        expected, code = [str(src), "camera_matrix.data", "expected 9 numbers"], 2
    elif case == "unknown_extension":
        src = tmp_path / "in.ini"
        src.write_text("[camera]\n")
        expected, code = [str(src), "unknown camera file type '.ini'"], 2
    elif case == "output_is_input":
        src.write_text(DEFAULT_CAMERA.read_text())
        out = src
        expected, code = [str(src)], 2
    else:
        src.write_text(DEFAULT_CAMERA.read_text())
        fmt = "rviz"
        expected, code = ["--to", "rviz"], 2
    before = out.read_bytes() if out.exists() else None
    result = convert("--to", fmt, src, out)
    assert result.returncode == code, result.stderr
    assert result.stderr.startswith("error: convert_camera: "), result.stderr
    for word in expected:
        assert word in result.stderr, f"{word!r} not in {result.stderr}"
    assert (out.read_bytes() if out.exists() else None) == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".circlemetry-")]
