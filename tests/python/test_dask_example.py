"""examples/measure_gear_dask.py on a LocalCluster of 2 workers (docs/scaling.md).

Renders a few 1/4-scale gear frames, runs the example as a user would (a subprocess with this
interpreter and the build tree's module), and checks that every frame is measured, in input order,
with exactly the numbers of circlemetry.measure_gear run serially in this process, that a corrupt
frame gets an error entry naming it while the others go on, and that the whole run stays under the
issue's 60 s. Skips when Dask distributed (Debian's python3-distributed) is not installed.
"""

from __future__ import annotations

import importlib
import json
import os
import pathlib
import re
import subprocess
import sys
import time
from typing import Any

import numpy as np
import pytest

import circlemetry as cm

from conftest import GEAR_DISTANCE_MM, SOURCE_DIR, small_gear

cv2 = pytest.importorskip("cv2")

EXAMPLE = SOURCE_DIR / "examples" / "measure_gear_dask.py"
BUDGET_S = 60.0  # tracker issue 13: "The Dask example runs in the test suite in under 60 s."

def distributed_importable() -> bool:
    try:
        importlib.import_module("distributed")
    except Exception:  # absent, or present but broken: either way the example cannot run
        return False
    return True


needs_distributed = pytest.mark.skipif(
    not distributed_importable(),
    reason="Dask distributed is not importable (Debian: apt-get install python3-distributed; "
           "scripts/setup.sh installs it)")


def run_example(args: list[str], timeout: float) -> subprocess.CompletedProcess[str]:
    # The worker processes inherit this environment: PYTHONPATH must reach the build tree's module
    # whatever the caller set (conftest's convention, PYTHONPATH=build/python).
    package_root = str(pathlib.Path(cm.__file__).resolve().parents[1])
    path = os.environ.get("PYTHONPATH", "")
    env = dict(os.environ, PYTHONPATH=package_root + (os.pathsep + path if path else ""))
    return subprocess.run([sys.executable, str(EXAMPLE), *args], capture_output=True, text=True,
                          env=env, timeout=timeout)


def comparable(record: dict[str, Any]) -> dict[str, Any]:
    """A JSON record without its wall-clock timings (the only key that differs run to run)."""
    return {k: v for k, v in record.items() if k != "timing_ms"}


@needs_distributed
def test_dask_example_equals_serial_measurement(tmp_path: pathlib.Path) -> None:
    start = time.monotonic()
    cam = cm.preset_camera("paper_mild_quarter")  # 2304×1750: the 1/4-scale camera
    camera_path = tmp_path / "camera.json"
    cam.save(str(camera_path))
    gear = small_gear()
    gear_path = tmp_path / "gear.yaml"
    gear.save(str(gear_path))
    frames_dir = tmp_path / "frames"
    frames_dir.mkdir()

    poses = cm.sample_gear_poses(cam, gear, 4, seed=7, distance_mm=GEAR_DISTANCE_MM, tilt_deg=8.0)
    frames: list[str] = []
    truths = {}
    for i, pose in enumerate(poses):
        image, truth = cm.render_gear_frame(cam, gear, pose, noise_dn=1.0, seed=7, frame_index=i)
        path = str(frames_dir / f"gear_{i}.png")
        assert cv2.imwrite(path, image)
        frames.append(path)
        truths[path] = truth
    corrupt = str(frames_dir / "gear_corrupt.png")
    pathlib.Path(corrupt).write_bytes(b"\x89PNG\r\n\x1a\n" + b"not a png" * 100)
    frames.insert(2, corrupt)  # in the middle: the frames after it still come back, in order

    out = tmp_path / "results.jsonl"
    proc = run_example(["--camera", str(camera_path), "--gear", str(gear_path), "--workers", "2",
                        "--threads", "1", "--out", str(out), *frames],
                       timeout=BUDGET_S)
    assert proc.returncode == 1, proc.stdout + proc.stderr  # 1: a frame failed, the rest ran
    m = re.search(r"5 frames \(4 ok, 1 failed\) on LocalCluster of 2 workers, 1 thread\(s\) each: "
                  r"([0-9.]+) s, ([0-9.]+) frames/s", proc.stdout)
    assert m, proc.stdout + proc.stderr
    assert float(m.group(2)) > 0
    assert not list(tmp_path.glob(".results.jsonl.*")), "the temp file was left behind"

    records = [json.loads(line) for line in out.read_text().splitlines()]
    assert [r["frame"] for r in records] == frames  # one line per frame, in input order

    bad = records[2]
    assert bad["ok"] is False and bad["center_mm"] is None and bad["corners_used"] == 0
    assert corrupt in bad["error"] and "cannot read" in bad["error"], bad["error"]
    assert corrupt in proc.stderr

    # The same frames measured serially here, at this process's default thread count (all
    # hardware threads) while each worker measured on 1 thread: measure_gear's result does not
    # depend on the thread count (docs/python.md, "Threads"), and JSON doubles round-trip exactly,
    # so every number must be equal to the last digit, not merely close.
    for record in records:
        if record["frame"] == corrupt:
            continue
        path = record["frame"]
        serial = cm.measure_gear(cv2.imread(path, cv2.IMREAD_UNCHANGED), cam, gear, frame=path)
        assert serial.ok and record["ok"], (path, record["error"])
        assert np.array_equal(np.array(record["center_mm"]), serial.center_mm), path
        assert np.array_equal(np.array(record["normal"]), serial.normal), path
        assert comparable(record) == comparable(serial.to_dict()), path
        # and the measurement is the truth's, within the 1/4-scale accuracy
        error = np.linalg.norm(serial.center_mm - truths[path].center_mm)
        assert error < 0.05, (path, error)

    elapsed = time.monotonic() - start
    assert elapsed < BUDGET_S, f"the Dask example test took {elapsed:.1f} s (budget {BUDGET_S} s)"


def test_dask_example_help_and_bad_arguments(tmp_path: pathlib.Path) -> None:
    """--help shows a runnable example; bad arguments exit 2 naming the problem, before any
    cluster starts (these run even without distributed)."""
    proc = run_example(["--help"], timeout=30)
    assert proc.returncode == 0 and "examples/measure_gear_dask.py" in proc.stdout
    assert "--workers 2" in proc.stdout and "--scheduler" in proc.stdout

    camera_path = tmp_path / "camera.json"
    cm.preset_camera("paper_mild_quarter").save(str(camera_path))
    gear_path = tmp_path / "gear.yaml"
    small_gear().save(str(gear_path))
    frame = tmp_path / "f.png"
    frame.write_bytes(b"")
    base = ["--gear", str(gear_path), "--out", str(tmp_path / "r.jsonl"), str(frame)]
    cases = [
        (["--camera", str(tmp_path / "missing.json"), *base], "--camera"),
        (["--camera", str(camera_path), "--gear", str(camera_path), "--out",
          str(tmp_path / "r.jsonl"), str(frame)], "--gear"),
        (["--camera", str(camera_path), *base, "--workers", "0"], "--workers must be >= 1"),
        (["--camera", str(camera_path), *base, "--threads", "0"], "--threads must be >= 1"),
        (["--camera", str(camera_path), "--gear", str(gear_path), "--out",
          str(tmp_path / "no_dir" / "r.jsonl"), str(frame)], "existing directory"),
        (["--camera", str(camera_path), "--gear", str(gear_path), "--out", str(frame),
          str(frame)], "is one of the frames"),
        (["--camera", str(camera_path), *base, "--scheduler", "tcp://127.0.0.1:1", "--workers",
          "2"], "cannot be used with --scheduler"),
    ]
    for args, message in cases:
        proc = run_example(args, timeout=30)
        assert proc.returncode == 2, (args, proc.stdout, proc.stderr)
        assert message in proc.stderr, (args, proc.stderr)
    assert not (tmp_path / "r.jsonl").exists()
