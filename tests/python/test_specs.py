"""BoardSpec, GearSpec and the plain-data protocol (keyword construction, YAML, to_dict)."""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest

import circlemetry as cm


def test_board_from_keywords_and_centres() -> None:
    board = cm.BoardSpec(pattern="asymmetric_circles", rows=4, cols=3, spacing_mm=20.0,
                         diameter_mm=8.0)
    assert board.pattern == "asymmetric_circles" and board.num_circles == 12
    centres = board.circle_centers()
    assert centres.shape == (12, 3) and centres.dtype == np.float64
    # OpenCV's asymmetric grid: ((2j + i mod 2)·s, i·s, 0) for row i, column j.
    np.testing.assert_array_equal(centres[1 * 3 + 2], [(2 * 2 + 1) * 20.0, 20.0, 0.0])
    board.pattern = cm.BoardPattern.SYMMETRIC_CIRCLES
    assert board.pattern == "symmetric_circles"


def test_board_yaml_round_trip(tmp_path: pathlib.Path) -> None:
    board = cm.BoardSpec(rows=5, cols=7, spacing_mm=12.5, diameter_mm=6.0,
                         polarity="light_on_dark")
    path = tmp_path / "board.yaml"
    board.save(str(path))
    again = cm.BoardSpec.load(str(path))
    assert again == board
    assert cm.BoardSpec.from_yaml(board.to_yaml()) == board
    assert json.loads(json.dumps(board.to_dict())) == {
        "pattern": "symmetric_circles", "rows": 5, "cols": 7, "spacing_mm": 12.5,
        "diameter_mm": 6.0, "polarity": "light_on_dark"}


def test_board_errors_name_the_field(tmp_path: pathlib.Path) -> None:
    with pytest.raises(ValueError, match="rows"):
        cm.BoardSpec(rows=1)
    with pytest.raises(ValueError, match="overlap|diameter"):
        cm.BoardSpec(spacing_mm=4.0, diameter_mm=5.0)
    with pytest.raises(TypeError, match="unexpected keyword argument 'colz'"):
        cm.BoardSpec(colz=3)
    with pytest.raises(ValueError, match="pattern"):
        cm.BoardSpec(pattern="checkerboard")
    bad = tmp_path / "bad.yaml"
    bad.write_text("rows: 9\ncols: x\n")
    with pytest.raises(cm.InputError, match="bad.yaml"):
        cm.BoardSpec.load(str(bad))
    with pytest.raises(ValueError, match="missing.yaml"):
        cm.BoardSpec.load(str(tmp_path / "missing.yaml"))


def test_gear_spec(tmp_path: pathlib.Path) -> None:
    gear = cm.GearSpec(addendum_diameter_mm=100.0, teeth=48,
                       targets=[cm.SphereTargetSpec(name="A"), cm.SphereTargetSpec(name="B")])
    assert gear.effective_module() == pytest.approx(100.0 / 50)
    assert gear.addendum_radius_mm == 50.0
    assert [t.name for t in gear.targets] == ["A", "B"]
    gear.save(str(tmp_path / "gear.yaml"))
    loaded = cm.GearSpec.load(str(tmp_path / "gear.yaml"))
    # The writer records the derived module and root diameter explicitly.
    assert loaded.module_mm == pytest.approx(gear.effective_module())
    assert loaded.effective_root_diameter() == pytest.approx(gear.effective_root_diameter())
    assert (loaded.addendum_diameter_mm, loaded.teeth, loaded.targets) == (100.0, 48, gear.targets)
    d = gear.to_dict()
    assert d["teeth"] == 48 and d["targets"][1] == {"name": "B", "radius_mm": 19.05}
    with pytest.raises(ValueError, match="teeth"):
        cm.GearSpec(teeth=0)


def test_preset_cameras() -> None:
    names = cm.camera_preset_names()
    assert "paper_mild" in names and len(names) == 4
    full = cm.preset_camera("paper_mild")
    assert full.image_size == (9216, 7000) and full.fx == 27890.0
    with pytest.raises(ValueError, match="preset 'nope'"):
        cm.preset_camera("nope")


def test_gear_tip_round_is_a_validated_field() -> None:
    gear = cm.GearSpec(tip_round_mm=0.4)
    assert gear.tip_round_mm == 0.4
    assert "tip_round_mm: 0.4" in gear.to_yaml()
    with pytest.raises(ValueError, match="tip_round_mm"):
        cm.GearSpec(tip_round_mm=0.3, tip_chamfer_mm=0.2)
