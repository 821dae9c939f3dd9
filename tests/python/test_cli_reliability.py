"""The CLIs under bad command lines and bad files: a clear error naming the input, the right exit
code (0 ok, 1 some input failed processing, 2 usage / unreadable input), every input and every
pre-existing output byte-identical, and results streamed so that a killed batch keeps what it
finished (docs/conventions.md, "Exit codes" and "Outputs")."""

from __future__ import annotations

import json
import os
import pathlib
import signal
import subprocess
import time

import pytest

from conftest import GEAR_DISTANCE_MM, cli

# Anything bounded must fail well within this; a hang or runaway allocation fails the test.
QUICK_S = 30


def run(*args: str | pathlib.Path, stdin: str | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, input=stdin,
                          timeout=QUICK_S)


def snapshot(*dirs: pathlib.Path) -> dict[str, bytes]:
    """Every regular file's bytes under the directories (links and FIFOs by what they are)."""
    files: dict[str, bytes] = {}
    for d in dirs:
        for p in sorted(d.rglob("*")):
            if p.is_symlink():
                files[str(p)] = b"link->" + os.readlink(p).encode()
            elif p.is_file():
                files[str(p)] = p.read_bytes()
            elif p.is_fifo():
                files[str(p)] = b"fifo"
    return files


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    """Six board views, three gear frames with tracker targets, a camera and a link."""
    root = tmp_path_factory.mktemp("reliability")
    subprocess.run([str(cli("synth_board")), "--preset", "paper_mild_quarter", "--board",
                    str(pathlib.Path(__file__).resolve().parents[2] / "datasets/default/board.yaml"),
                    "--views", "6", "--seed", "3", "--noise-dn", "1", "-q", "--out",
                    str(root / "boards")], check=True)
    (root / "gear.yaml").write_text("addendum_diameter_mm: 120\nteeth: 40\n")
    subprocess.run([str(cli("synth_gear")), "--preset", "paper_mild_quarter", "--gear",
                    str(root / "gear.yaml"), "--frames", "3", "--seed", "2", "--tilt-deg", "4",
                    "--distance-mm", str(GEAR_DISTANCE_MM), "--noise-dn", "1", "--targets", "-q",
                    "--out", str(root / "gears")], check=True)
    subprocess.run([str(cli("link_tracker")), "--camera", str(root / "gears/camera.json"),
                    "--targets", str(root / "gears/targets.json"), "--out", str(root / "link.json"),
                    str(root / "gears/targets_0000.png")], check=True, capture_output=True)
    return root


def measure(data: pathlib.Path, *extra: str | pathlib.Path,
            stdin: str | None = None) -> subprocess.CompletedProcess:
    return run(cli("measure_gear"), "--camera", data / "gears/camera.json", "--gear",
               data / "gears/gear.yaml", *extra, stdin=stdin)


def calibrate(data: pathlib.Path, *extra: str | pathlib.Path) -> subprocess.CompletedProcess:
    return run(cli("calib_circles"), "--board", data / "boards/board.yaml", "-q", *extra)


def assert_refused(result: subprocess.CompletedProcess, *words: str, code: int = 2) -> None:
    assert result.returncode == code, result.stderr
    for w in words:
        assert w in result.stderr, f"{w!r} not in: {result.stderr}"


# --- inputs are never overwritten -----------------------------------------------------------

def test_an_output_that_is_an_input_is_refused_and_nothing_changes(data: pathlib.Path,
                                                                   tmp_path: pathlib.Path) -> None:
    frame = data / "gears/frame_0000.png"
    before = snapshot(data)
    assert_refused(measure(data, "--out", frame, frame), "--out", "same file as frame")
    assert_refused(measure(data, "--out", data / "gears/camera.json", frame), "--camera")
    assert_refused(calibrate(data, "--out", data / "boards/board.yaml", data / "boards"),
                   "same file as --board")
    assert_refused(calibrate(data, "--out", data / "boards/view_0002.png", data / "boards"),
                   "same file as image")
    assert_refused(run(cli("link_tracker"), "--camera", data / "gears/camera.json", "--targets",
                       data / "gears/targets.json", "--out", data / "gears/targets.json",
                       data / "gears/targets_0000.png"), "same file as --targets")
    # Another spelling of the same file is the same file.
    alias = tmp_path / "alias.png"
    alias.symlink_to(frame)
    assert_refused(measure(data, "--out", alias, frame), "same file as frame")
    assert_refused(measure(data, "--out", data / "gears/../gears/frame_0000.png", frame),
                   "same file as frame")
    assert snapshot(data) == before


def test_a_directory_as_out_changes_nothing(data: pathlib.Path, tmp_path: pathlib.Path) -> None:
    out = tmp_path / "camera"
    out.mkdir()
    # Exports from an earlier run sit where this run would write its own.
    (tmp_path / "camera.yml").write_text("earlier export\n")
    (tmp_path / "camera.cameramodel").write_text("earlier export\n")
    before = snapshot(tmp_path)
    assert_refused(calibrate(data, "--out", out, data / "boards"), "is a directory")
    assert snapshot(tmp_path) == before


def test_symlinks_fifos_and_devices_are_written_as_what_they_are(data: pathlib.Path,
                                                                 tmp_path: pathlib.Path) -> None:
    frame = data / "gears/frame_0001.png"
    target = tmp_path / "kept/results.jsonl"
    target.parent.mkdir()
    target.write_text("old\n")
    link = tmp_path / "results.jsonl"
    link.symlink_to(target)
    assert measure(data, "--out", link, "-q", frame).returncode == 0
    assert link.is_symlink() and json.loads(target.read_text())["ok"] is True

    assert measure(data, "--out", "/dev/null", "-q", frame).returncode == 0

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    reader = subprocess.Popen(["cat", str(fifo)], stdout=subprocess.PIPE)
    assert measure(data, "--out", fifo, "-q", frame).returncode == 0
    received = reader.communicate(timeout=QUICK_S)[0].decode()
    assert json.loads(received)["ok"] is True and fifo.is_fifo()

    # calib_circles writes its camera through a link too, exports beside the link's name.
    cam_target = tmp_path / "kept/cam.json"
    (tmp_path / "cam.json").symlink_to(cam_target)
    r = calibrate(data, "--out", tmp_path / "cam.json", data / "boards")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "cam.json").is_symlink()
    assert json.loads(cam_target.read_text())["format"] == "circlemetry.camera/1"


def test_the_longest_legal_file_name_is_an_output(data: pathlib.Path, tmp_path: pathlib.Path) -> None:
    out = tmp_path / ("r" * 244 + ".jsonl")  # 250 characters
    assert measure(data, "--out", out, "-q", data / "gears/frame_0000.png").returncode == 0
    assert json.loads(out.read_text())["ok"] is True
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]  # no temporary left


def test_unwritable_outputs_fail_before_the_work(data: pathlib.Path, tmp_path: pathlib.Path) -> None:
    r = measure(data, "--out", tmp_path / "missing/results.jsonl", data / "gears")
    assert_refused(r, "missing", "does not exist")
    assert "centre" not in r.stderr  # no frame was measured
    r = calibrate(data, "--out", tmp_path / "missing/camera.json", data / "boards")
    assert_refused(r, "does not exist")
    assert "detecting" not in r.stderr


# --- streaming -------------------------------------------------------------------------------

def test_frames_from_stdin_and_lists_stream_one_line_each(data: pathlib.Path,
                                                         tmp_path: pathlib.Path) -> None:
    frames = sorted(str(p) for p in (data / "gears").glob("frame_*.png"))
    out = tmp_path / "stdin.jsonl"
    r = measure(data, "--out", out, "-", stdin="\n".join(frames) + "\n# a comment\n\n")
    assert r.returncode == 0, r.stderr
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    assert [x["frame"] for x in lines] == frames and all(x["ok"] for x in lines)

    folder = tmp_path / "folder"
    folder.mkdir()
    for f in frames:
        (folder / pathlib.Path(f).name).symlink_to(f)
    listing = tmp_path / "list.txt"
    listing.write_text(f"{frames[0]}\n{tmp_path / 'missing.png'}\n{folder}\n")
    out2 = tmp_path / "list.jsonl"
    r = measure(data, "--out", out2, "--frames-from", listing)
    assert r.returncode == 1  # one listed frame is missing; the batch goes on
    lines = [json.loads(x) for x in out2.read_text().splitlines()]
    assert len(lines) == 5  # the frame, the missing one, the directory's three
    assert [x["ok"] for x in lines] == [True, False, True, True, True]
    assert "missing.png" in lines[1]["error"]
    assert_refused(measure(data, "-", "--frames-from", listing), "cannot be combined")


def test_a_killed_batch_leaves_valid_json_lines_of_the_finished_frames(
        data: pathlib.Path, tmp_path: pathlib.Path) -> None:
    out = tmp_path / "results.jsonl"
    frames = sorted((data / "gears").glob("frame_*.png"))
    proc = subprocess.Popen([str(cli("measure_gear")), "--camera", str(data / "gears/camera.json"),
                             "--gear", str(data / "gears/gear.yaml"), "--out", str(out), "-q",
                             "-"], stdin=subprocess.PIPE, text=True)
    assert proc.stdin is not None
    # Two frames in, then the cell stops feeding and kills the process mid-batch.
    proc.stdin.write(f"{frames[0]}\n{frames[1]}\n")
    proc.stdin.flush()
    deadline = time.monotonic() + QUICK_S
    while time.monotonic() < deadline:
        if out.exists() and out.read_text().count("\n") >= 2:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=QUICK_S)
    text = out.read_text()
    assert text.endswith("\n")
    lines = [json.loads(x) for x in text.splitlines()]
    assert [x["frame"] for x in lines] == [str(frames[0]), str(frames[1])]
    assert all(x["ok"] for x in lines)


def test_a_failed_overlay_is_a_warning_not_a_failed_measurement(data: pathlib.Path,
                                                                tmp_path: pathlib.Path) -> None:
    overlay = tmp_path / "overlay"
    overlay.mkdir()
    (overlay / "frame_0000_overlay.png").mkdir()  # the overlay's name is taken by a directory
    out = tmp_path / "r.jsonl"
    r = measure(data, "--out", out, "--overlay", overlay, data / "gears/frame_0000.png")
    assert r.returncode == 0, r.stderr
    assert "warning: overlay not written" in r.stderr
    assert json.loads(out.read_text())["ok"] is True


# --- bounded work and validated values -------------------------------------------------------

@pytest.mark.parametrize("gear, words", [
    ("addendum_diameter_mm: 120\nteeth: 1000000\n", ["teeth", "exceeds"]),
    ("addendum_diameter_mm: 120\nteeth: 40\nmodule_mm: 30\n", ["module_mm", "addendum diameter"]),
])
def test_gear_specs_out_of_bounds_are_refused(data: pathlib.Path, tmp_path: pathlib.Path,
                                              gear: str, words: list[str]) -> None:
    spec = tmp_path / "gear.yaml"
    spec.write_text(gear)
    r = run(cli("measure_gear"), "--camera", data / "gears/camera.json", "--gear", spec,
            data / "gears/frame_0000.png")
    assert_refused(r, str(spec), *words)


@pytest.mark.parametrize("change", ["rows: 100000", "cols: 2147483647", "rows: 400\ncols: 400"])
def test_board_specs_out_of_bounds_are_refused(data: pathlib.Path, tmp_path: pathlib.Path,
                                               change: str) -> None:
    spec = tmp_path / "board.yaml"
    keep = [line for line in (data / "boards/board.yaml").read_text().splitlines()
            if not line.startswith(tuple(k.split(":")[0] for k in change.splitlines()))]
    spec.write_text("\n".join(keep + change.splitlines()) + "\n")
    r = run(cli("calib_circles"), "--board", spec, "--out", tmp_path / "c.json", data / "boards")
    assert_refused(r, str(spec), "exceeds")


@pytest.mark.parametrize("edit, key", [
    (lambda c: c["K"][0].__setitem__(0, 1e300), "'K'"),
    (lambda c: c["K"][0].__setitem__(0, 1e-300), "'K'"),
    (lambda c: c["K"][0].__setitem__(2, 1e7), "'K'"),
    (lambda c: c["distortion"].__setitem__(0, 1e200), "'distortion'"),
    (lambda c: c.__setitem__("image_size", [2147483647, 2147483647]), "'image_size'"),
])
def test_absurd_cameras_are_refused_at_load_naming_file_and_key(data: pathlib.Path,
                                                                tmp_path: pathlib.Path,
                                                                edit, key: str) -> None:
    camera = json.loads((data / "gears/camera.json").read_text())
    edit(camera)
    path = tmp_path / "camera.json"
    path.write_text(json.dumps(camera))
    r = run(cli("measure_gear"), "--camera", path, "--gear", data / "gears/gear.yaml",
            data / "gears/frame_0000.png")
    assert_refused(r, str(path), f"key {key}")


def test_a_board_spec_that_is_not_the_visible_board_says_so(data: pathlib.Path,
                                                          tmp_path: pathlib.Path) -> None:
    text = (data / "boards/board.yaml").read_text()
    for name, edited in {"rows": text.replace("rows: 7", "rows: 6"),
                         "diameter": text.replace("diameter_mm: 10", "diameter_mm: 14")}.items():
        assert edited != text, name
        spec = tmp_path / f"{name}.yaml"
        spec.write_text(edited)
        r = run(cli("calib_circles"), "--board", spec, "--out", tmp_path / "c.json",
                data / "boards")
        assert_refused(r, f"--board {spec} does not describe the board in the images")
        assert not (tmp_path / "c.json").exists()


@pytest.mark.parametrize("tool, args, words", [
    ("synth_gear", ["--distance-mm", "1e9"], ["--distance-mm"]),
    ("synth_gear", ["--distance-mm", "50000"], ["px in radius"]),
    ("synth_gear", ["--tilt-jitter-deg", "-5"], ["--tilt-jitter-deg"]),
    ("synth_gear", ["--targets", "--tracker-noise-mm", "-1"], ["--tracker-noise-mm"]),
    ("synth_gear", ["--frames", "100000000"], ["--frames"]),
    ("synth_board", ["--blur-px", "1e6"], ["--blur-px"]),
    ("synth_board", ["--views", "1000000"], ["--views"]),
])
def test_synth_values_out_of_range_are_usage_errors(data: pathlib.Path, tmp_path: pathlib.Path,
                                                    tool: str, args: list[str],
                                                    words: list[str]) -> None:
    spec = ["--gear", data / "gear.yaml"] if tool == "synth_gear" else \
        ["--board", data / "boards/board.yaml"]
    r = run(cli(tool), "--preset", "paper_mild_quarter", *spec, *args, "--out", tmp_path / "o")
    assert_refused(r, *words)
    assert not (tmp_path / "o").exists()


def test_conflicting_flags_are_usage_errors(data: pathlib.Path, tmp_path: pathlib.Path) -> None:
    assert_refused(calibrate(data, "--iterate", "--method", "zhang", "--out", tmp_path / "c.json",
                             data / "boards"), "--iterate contradicts --method zhang")
