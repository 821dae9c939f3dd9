"""The Python module and the C++ CLIs give the same numbers on the same input: synth_board's
images equal render_board_view's bit for bit, and calib_circles' camera.json equals
circlemetry.calibrate's camera. Skipped when the CLIs are not built."""

from __future__ import annotations

import json
import pathlib
import subprocess

import cv2
import numpy as np
import pytest

import circlemetry as cm
from conftest import GEAR_DISTANCE_MM, cli, small_gear

BOARD = cm.BoardSpec(rows=5, cols=7, spacing_mm=10.0, diameter_mm=5.0)
VIEWS, SEED = 6, 11


@pytest.fixture(scope="module")
def synth_dir(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    out = tmp_path_factory.mktemp("synth_board")
    BOARD.save(str(out / "board_in.yaml"))
    subprocess.run([str(cli("synth_board")), "--preset", "paper_mild_quarter", "--board",
                    str(out / "board_in.yaml"), "--views", str(VIEWS), "--seed", str(SEED),
                    "--noise-dn", "1", "--out", str(out)], check=True, capture_output=True)
    return out


def test_synth_board_cli_equals_render_board_view(synth_dir: pathlib.Path) -> None:
    cam = cm.Camera.load(str(synth_dir / "camera.json"))
    assert cam == cm.preset_camera("paper_mild_quarter")
    truth = json.loads((synth_dir / "truth.json").read_text())
    poses = cm.sample_board_poses(cam, BOARD, VIEWS, seed=SEED)
    for i, (pose, view) in enumerate(zip(poses, truth["views"])):
        image, t = cm.render_board_view(cam, BOARD, pose, noise_dn=1.0, seed=SEED, view_index=i)
        theirs = cv2.imread(str(synth_dir / view["file"]), cv2.IMREAD_UNCHANGED)
        np.testing.assert_array_equal(image, theirs)
        np.testing.assert_allclose(t.centers_px, view["centers_px"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(pose.rvec, view["rvec"], rtol=0, atol=1e-12)


@pytest.mark.parametrize("method", ["iterate", "zhang"])
def test_calib_circles_cli_equals_calibrate(synth_dir: pathlib.Path, tmp_path: pathlib.Path,
                                            method: str) -> None:
    images = sorted(str(p) for p in synth_dir.glob("view_*.png"))
    out = tmp_path / "camera.json"
    subprocess.run([str(cli("calib_circles")), "--board", str(synth_dir / "board.yaml"),
                    "--method", method, "--out", str(out), *images], check=True,
                   capture_output=True)
    theirs = cm.CameraFile.load(str(out))
    ours = cm.calibrate(images, BOARD, method)
    assert theirs.method == method and ours.result.ok
    # The solvers are not bit-reproducible from run to run (the CLI against itself differs by
    # ~1e-6 of a σ), so "equal" means: far below the calibration's own uncertainty.
    sigma = np.asarray(theirs.uncertainty.intrinsics_stddev)
    assert sigma.shape == (9,) and np.all(sigma > 0)
    np.testing.assert_array_less(np.abs(ours.camera.params - theirs.camera.params), 1e-3 * sigma)
    assert ours.result.rms_px == pytest.approx(theirs.rms_px, rel=1e-6)
    assert ours.result.views_used == theirs.views_used


def test_measure_gear_cli_equals_measure_gear(tmp_path: pathlib.Path) -> None:
    gear = small_gear()
    gear.save(str(tmp_path / "gear_in.yaml"))
    out = tmp_path / "frames"
    subprocess.run([str(cli("synth_gear")), "--preset", "paper_mild_quarter", "--gear",
                    str(tmp_path / "gear_in.yaml"), "--frames", "2", "--seed", "5",
                    "--distance-mm", str(GEAR_DISTANCE_MM), "--tilt-deg", "6", "--targets",
                    "--noise-dn", "1", "--out", str(out)], check=True, capture_output=True)
    cam = cm.preset_camera("paper_mild_quarter")
    frames = sorted(str(p) for p in out.glob("frame_*.png"))
    assert len(frames) == 2
    # The Python generator renders the same frames.
    poses = cm.sample_gear_poses(cam, gear, 2, seed=5, distance_mm=GEAR_DISTANCE_MM, tilt_deg=6.0)
    for i, (pose, path) in enumerate(zip(poses, frames)):
        image, _ = cm.render_gear_frame(cam, gear, pose, noise_dn=1.0, seed=5, frame_index=i)
        np.testing.assert_array_equal(image, cv2.imread(path, cv2.IMREAD_UNCHANGED))
    cam.save(str(tmp_path / "camera.json"))
    # The tracker link from the sphere-target image: CLI and module agree.
    link_json = tmp_path / "link.json"
    subprocess.run([str(cli("link_tracker")), "--camera", str(tmp_path / "camera.json"),
                    "--targets", str(out / "targets.json"), "--out", str(link_json),
                    str(out / "targets_0000.png")], check=True, capture_output=True)
    theirs_link = cm.TrackerLink.load(str(link_json))
    targets_image = cv2.imread(str(out / "targets_0000.png"), cv2.IMREAD_UNCHANGED)
    linked = cm.link_tracker(targets_image, cam, cm.load_targets(str(out / "targets.json")))
    assert linked.ok, linked.message
    np.testing.assert_allclose(linked.link.R, theirs_link.R, rtol=0, atol=1e-12)
    np.testing.assert_allclose(linked.link.t, theirs_link.t, rtol=0, atol=1e-9)
    again = cm.TrackerLink.from_json(linked.link.to_json())
    np.testing.assert_array_equal(again.t, linked.link.t)
    assert again.rms_mm == linked.link.rms_mm and len(again.targets) >= 3
    results = tmp_path / "results.jsonl"
    subprocess.run([str(cli("measure_gear")), "--camera", str(tmp_path / "camera.json"), "--gear",
                    str(tmp_path / "gear_in.yaml"), "--link", str(link_json), "--out", str(results),
                    *frames], check=True, capture_output=True)
    lines = [json.loads(line) for line in results.read_text().splitlines()]
    assert len(lines) == 2 and all(line["ok"] for line in lines)
    for path, theirs in zip(frames, lines):
        image = cv2.imread(path, cv2.IMREAD_UNCHANGED)
        ours = cm.measure_gear(image, cam, gear, link=str(link_json), frame=path).to_dict()
        assert "tracker" in ours
        theirs.pop("timing_ms", None)
        ours.pop("timing_ms", None)
        assert ours == theirs
    # The tip corners found from profiles across the teeth (--corner-search profiles) instead of
    # the CSS search: the same measurement within its uncertainty.
    profiled = tmp_path / "profiles.jsonl"
    subprocess.run([str(cli("measure_gear")), "--camera", str(tmp_path / "camera.json"), "--gear",
                    str(tmp_path / "gear_in.yaml"), "--corner-search", "profiles", "--out",
                    str(profiled), *frames], check=True, capture_output=True)
    for css, prof in zip(lines, (json.loads(x) for x in profiled.read_text().splitlines())):
        assert prof["ok"], prof
        sigma = np.asarray(css["sigma"]["center_mm"])
        assert np.all(np.abs(np.subtract(prof["center_mm"], css["center_mm"])) < 3 * sigma)
