"""The high-level Python API: calibrate (images or detections in, several methods compared) and
measure_gear (a result whose to_dict() is measure_gear's JSON line). The work is done in C++."""

from __future__ import annotations

import copy
import json
import os
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence, Union

import numpy as np
import numpy.typing as npt

from . import _core
from ._plain_data import plain

ImageOrDetection = Union[npt.NDArray[np.uint8], npt.NDArray[np.uint16], "_core.ViewObservations",
                         "_core.Detection", str, "os.PathLike[str]"]


@dataclass
class Calibration:
    """What :func:`calibrate` returns.

    ``camera`` and ``uncertainty`` come from the chosen ``method``; ``result`` is its full
    CalibrationResult; ``comparison`` maps every method that ran (the chosen one first) to its
    CalibrationResult; ``detections`` holds the detector's result per input image (None for inputs
    that were detections already).
    """

    camera: _core.Camera
    uncertainty: _core.CalibrationUncertainty
    result: _core.CalibrationResult
    comparison: dict[str, _core.CalibrationResult]
    detections: list[_core.Detection | None] = field(default_factory=list)

    def summary(self) -> str:
        """A table, one line per method: status, rms_px, fx, fy, cx, cy.

        >>> print(calibration.summary())  # doctest: +SKIP
        """
        lines = [f"{'method':8} {'status':13} {'rms_px':>9} {'fx':>12} {'fy':>12} {'cx':>10} {'cy':>10}"]
        for name, r in self.comparison.items():
            p = r.camera.params
            lines.append(f"{name:8} {r.status:13} {r.rms_px:9.5f} {p[0]:12.3f} {p[1]:12.3f} "
                         f"{p[2]:10.3f} {p[3]:10.3f}")
        return "\n".join(lines)

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the chosen method's camera with its metadata (camera.json / .yml / .cameramodel).

        >>> calibration.save("camera.json")  # doctest: +SKIP
        """
        self.result.save(os.fspath(path))

    def to_dict(self) -> dict[str, Any]:
        return {"camera": plain(self.camera), "uncertainty": plain(self.uncertainty),
                "comparison": {k: plain(v) for k, v in self.comparison.items()}}


def _as_observations(item: Any, board: _core.BoardSpec, index: int,
                     detections: list[_core.Detection | None]) -> _core.ViewObservations | None:
    if isinstance(item, _core.ViewObservations):
        detections.append(None)
        return item
    if isinstance(item, _core.Detection):
        detections.append(item)
        return item.observations if item.status in ("ok", "partial") else None
    raise ValueError(f"images_or_detections[{index}]: expected an image array, a path, a "
                     f"ViewObservations or a Detection, got {type(item).__name__}")


def calibrate(images_or_detections: Iterable[ImageOrDetection], board: _core.BoardSpec,
              method: str = "iterate", *, compare: Sequence[str] = (),
              lens_model: str = "opencv5", image_size: tuple[int, int] | None = None,
              **options: Any) -> Calibration:
    """Calibrate a camera from circle-grid images (uint8/uint16 H×W arrays or image paths) or
    detections (ViewObservations / Detection), with ``method`` "iterate" (the paper's
    compensation), "exact" (conic-aware bundle adjustment), "zhang" (OpenCV, biased) or "mrcal",
    and optionally the ``compare`` methods on the same detections.

    Images are detected in C++ without the GIL (detect_circle_grids). Views where the grid is not
    found are passed on, so the result reports them as rejected with the detector's reason.
    Further keyword ``options`` go to calibrate_views (fixed, initial_params, max_iterations,
    threads, ...). A "zhang" result also says whether cv::calibrateCamera alone would have reached
    its minimum (``result.unseeded_opencv``; ``check_unseeded_opencv=False`` skips that run).

    >>> cam = preset_camera("paper_mild_quarter")
    >>> board = BoardSpec(rows=6, cols=8, spacing_mm=10.0, diameter_mm=5.0)
    >>> views = []
    >>> for i, pose in enumerate(sample_board_poses(cam, board, 12, seed=4)):
    ...     truth = compute_board_truth(cam, board, pose)
    ...     views.append(ViewObservations(range(board.num_circles), truth.ellipse_centers_px,
    ...                                   cam.image_size, f"view{i}"))
    >>> calib = calibrate(views, board, "exact", compare=["zhang"])
    >>> abs(calib.camera.fx - cam.fx) < 1e-3 < abs(calib.comparison["zhang"].camera.fx - cam.fx)
    True
    """
    items = list(images_or_detections)
    if not items:
        raise ValueError("images_or_detections: no views given")
    if not isinstance(board, _core.BoardSpec):
        raise ValueError(f"board: expected a BoardSpec, got {type(board).__name__}")
    detections: list[_core.Detection | None] = [None] * len(items)
    views: list[_core.ViewObservations | None] = [None] * len(items)
    to_detect: list[int] = []
    images: list[Any] = []
    sources: list[str] = []
    for i, item in enumerate(items):
        if isinstance(item, (str, os.PathLike)):
            images.append(_read_image(os.fspath(item)))
            sources.append(os.fspath(item))
            to_detect.append(i)
        elif isinstance(item, np.ndarray):
            images.append(item)
            sources.append(f"image {i}")
            to_detect.append(i)
        else:
            single: list[_core.Detection | None] = []
            views[i] = _as_observations(item, board, i, single)
            detections[i] = single[0]
    if images:
        for i, det in zip(to_detect, _core.detect_circle_grids(images, board, sources)):
            detections[i] = det
            views[i] = det.observations if det.status in ("ok", "partial") else None
    if image_size is None:
        sizes = {v.image_size for v in views if v is not None and v.image_size != (0, 0)}
        sizes |= {(img.shape[1], img.shape[0]) for img in images}
        if len(sizes) != 1:
            raise ValueError(f"image_size: views have {len(sizes)} different sizes "
                             f"{sorted(sizes)}; pass image_size=(width, height)")
        image_size = sizes.pop()
    usable = []
    for i, v in enumerate(views):
        if v is None:  # keep the view so the result names it as rejected
            found = detections[i]
            name = (found.observations.source if found is not None and found.observations.source
                    else f"image {i}")
            v = _core.ViewObservations([], np.zeros((0, 2)), image_size, name)
        usable.append(v)
    methods = [method] + [m for m in compare if m != method]
    check_unseeded = bool(options.pop("check_unseeded_opencv", True))
    comparison = {m: _core.calibrate_views(usable, board, image_size, method=m,
                                           lens_model=lens_model,
                                           check_unseeded_opencv=check_unseeded and m == "zhang",
                                           **options) for m in methods}
    chosen = comparison[method]
    return Calibration(camera=chosen.camera, uncertainty=chosen.uncertainty, result=chosen,
                       comparison=comparison, detections=detections)


def _read_image(path: str) -> Any:
    # The CLIs' loader (core/image_io.h): same pixels, same InputError naming the file.
    return _core.load_image(path)


@dataclass
class GearResult:
    """One frame's measurement. ``to_dict()`` is exactly measure_gear's JSON line (written by the
    same C++ code, gear_report.h): frame, ok, error, center_mm, normal (n_z > 0), center_px (image
    of the true centre), ellipse {cx, cy, a, b, angle_deg} (the addendum ellipse, ideal pixels),
    corners_used, σ and covariance, both candidates, timings and, with a link, tracker {center_mm,
    normal, ...}. ``measurement`` is the full C++ GearMeasurement."""

    frame: str
    ok: bool
    error: str | None
    center_mm: npt.NDArray[np.float64]
    normal: npt.NDArray[np.float64]
    center_px: npt.NDArray[np.float64]
    ellipse: dict[str, Any] | None
    corners_used: int
    tracker: dict[str, Any] | None
    measurement: _core.GearMeasurement
    record: dict[str, Any] = field(repr=False, default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return copy.deepcopy(self.record)


def measure_gear(image: npt.NDArray[np.uint8] | npt.NDArray[np.uint16], camera: _core.Camera,
                 gear: _core.GearSpec, link: _core.TrackerLink | str | None = None, *,
                 frame: str = "", prior_normal: npt.ArrayLike | None = None,
                 compute_covariance: bool = True, threads: int = 0,
                 corner_search: str = "css") -> GearResult:
    """Measure the addendum circle of a gear in one frame (uint8/uint16 H×W, no copy, GIL
    released): centre (mm) and axis in the camera frame and, with a tracker ``link`` (TrackerLink
    or link.json path), in the tracker frame. ``threads`` bounds the measurement's worker
    threads (0 = get_threads(), see set_threads; 1 when you run frames in parallel Python
    threads); the result does not depend on it. ``corner_search`` is how the tip corners are
    found: "css" (edges, chains and CSS corners, the paper's) or "profiles" (grey-level profiles
    across the teeth, falling back to CSS where they miss teeth; faster), as measure_gear's
    --corner-search. A frame where the gear cannot be measured gives ok = False with ``error``;
    bad input raises ValueError.

    >>> cam = preset_camera("paper_mild_quarter")
    >>> gear = GearSpec(addendum_diameter_mm=120.0, teeth=40)
    >>> pose = sample_gear_poses(cam, gear, 1, seed=1, distance_mm=500.0, tilt_deg=8.0)[0]
    >>> image, truth = render_gear_frame(cam, gear, pose)
    >>> r = measure_gear(image, cam, gear, frame="f0")
    >>> r.ok, r.to_dict()["frame"], bool(np.linalg.norm(r.center_mm - truth.center_mm) < 0.05)
    (True, 'f0', True)
    """
    if not isinstance(camera, _core.Camera):
        raise ValueError(f"camera: expected a Camera, got {type(camera).__name__}")
    if not isinstance(gear, _core.GearSpec):
        raise ValueError(f"gear: expected a GearSpec, got {type(gear).__name__}")
    if isinstance(link, (str, os.PathLike)):
        link = _core.TrackerLink.load(os.fspath(link))
    elif link is not None and not isinstance(link, _core.TrackerLink):
        raise ValueError(f"link: expected a TrackerLink or a link.json path, got {type(link).__name__}")
    if corner_search not in ("css", "profiles"):
        raise ValueError(f"corner_search: expected 'css' or 'profiles', got {corner_search!r}")
    m = _core._measure_gear(image, camera, gear, prior_normal, compute_covariance, threads,
                            corner_search)
    record: dict[str, Any] = json.loads(_core.gear_measurement_json(frame, m, link))
    return GearResult(frame=frame, ok=m.ok, error=record["error"], center_mm=m.center_mm,
                      normal=m.normal, center_px=m.center_px, ellipse=record["ellipse"],
                      corners_used=m.corners_used, tracker=record.get("tracker"), measurement=m,
                      record=record)
