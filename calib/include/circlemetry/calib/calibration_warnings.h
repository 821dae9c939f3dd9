// Warnings about a calibration that a person should act on before trusting it, each with the
// numbers that triggered it and what to do (docs/calibration.md, "The HTML report"):
//
//   kParameterUndetermined  a parameter's σ is large against its value (distortion: σ > |value|,
//                           so not even its sign is known) or against what it scales (focal
//                           lengths: σ/f; principal point: σ / image side).
//   kNoUncertainty          the result has no covariance, so no parameter can be judged.
//   kCornerNotCovered       a corner cell of the coverage grid holds no observed circle centre:
//                           the distortion there is extrapolated, not measured.
//   kTooFewTiltedViews      fewer than `min_tilted_views` views tilted by `min_tilt_deg` or more,
//                           or all tilted views tilt about nearly the same axis: the focal length
//                           is then coupled to the board distance.
//   kOutlierView            a view whose rms is far above the median of the views by a robust
//                           rule (median + k·1.4826·MAD, and at least `outlier_min_ratio` × the
//                           median).
//
// Usage:
//   for (const CalibrationWarning& w : CalibrationWarnings(result))
//     std::cerr << w.subject << ": " << w.reason << " — " << w.advice << "\n";
//
// Every rule reads only the CalibrationResult (poses, residuals, uncertainty), so it judges a
// result from any method, including one read back from a report.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "circlemetry/calib/calibrate.h"
#include "circlemetry/core/enum_names.h"

namespace circlemetry {

enum class CalibrationWarningKind {
  kParameterUndetermined,
  kNoUncertainty,
  kCornerNotCovered,
  kTooFewTiltedViews,
  kOutlierView,
};
template <>
struct EnumNameTable<CalibrationWarningKind> {
  static constexpr std::string_view kWhat = "calibration warning";
  static constexpr std::array<std::pair<CalibrationWarningKind, std::string_view>, 5> kNames = {{
      {CalibrationWarningKind::kParameterUndetermined, "parameter_undetermined"},
      {CalibrationWarningKind::kNoUncertainty, "no_uncertainty"},
      {CalibrationWarningKind::kCornerNotCovered, "corner_not_covered"},
      {CalibrationWarningKind::kTooFewTiltedViews, "too_few_tilted_views"},
      {CalibrationWarningKind::kOutlierView, "outlier_view"},
  }};
};
// "parameter_undetermined", "no_uncertainty", "corner_not_covered", "too_few_tilted_views",
// "outlier_view".
std::string ToString(CalibrationWarningKind kind);

struct CalibrationWarning {
  CalibrationWarningKind kind = CalibrationWarningKind::kParameterUndetermined;
  // What it is about: a parameter name ("k3"), a corner ("top_left"), a view's source, or
  // "views" for the tilt rule.
  std::string subject;
  std::string reason;  // the rule and the numbers that broke it
  std::string advice;  // what to do about it
};

struct CalibrationWarningOptions {
  // Distortion coefficients: undetermined when σ > max_relative_stddev · |value|. At 1 the data
  // cannot tell the coefficient from zero even at one σ.
  double max_relative_stddev = 1.0;
  // Focal lengths: undetermined when σ(f) / f exceeds this. A 1 % focal error is a 1 % scale
  // error in every measurement made with the camera.
  double max_focal_relative_stddev = 0.01;
  // Principal point: undetermined when σ(cx) / width or σ(cy) / height exceeds this.
  double max_principal_point_stddev_fraction = 0.01;

  // The coverage grid: `coverage_cols` cells across and as many rows as keep the cells nearly
  // square (at least 1); its four corner cells are the corners that must hold observations.
  int coverage_cols = 10;

  // A view is tilted when the angle between the board normal and the optical axis is at least
  // this; at least `min_tilted_views` of them are needed, and their tilt axes must differ by at
  // least `min_tilt_axis_spread_deg` (a tilt about one axis only constrains one focal length).
  double min_tilt_deg = 15.0;
  int min_tilted_views = 3;
  double min_tilt_axis_spread_deg = 30.0;

  // Outlier views: rms > median + outlier_mad_factor · 1.4826 · MAD and rms >
  // outlier_min_ratio · median. The ratio keeps nearly identical views (MAD ≈ 0 on renders)
  // from calling a view 10 % worse an outlier.
  double outlier_mad_factor = 5.0;
  double outlier_min_ratio = 1.5;

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

// Observed circle centres of the used views counted on a grid of image cells. The grid spans the
// image as the pixel convention defines it, x ∈ [−½, W − ½], y ∈ [−½, H − ½].
struct CoverageGrid {
  int cols = 0;
  int rows = 0;
  double cell_width_px = 0.0;
  double cell_height_px = 0.0;
  std::vector<int> counts;  // rows × cols, row-major (row 0 at the top)

  int count(int col, int row) const { return counts[static_cast<size_t>(row) * cols + col]; }
  int empty_cells() const;
};

// `cols` cells across, rows = max(1, round(cols · H / W)). Throws InputError for cols < 1 or a
// result without an image size.
CoverageGrid ObservationCoverage(const CalibrationResult& result, int cols);

// Angle between the board normal and the camera's optical axis, in degrees (0 = board facing the
// camera), from camera_from_board's Rodrigues vector.
double BoardTiltDeg(const Eigen::Vector3d& rvec);
// The direction (degrees in [0, 180), from +x towards +y in the image) of the axis the board is
// tilted about; meaningless for an untilted board.
double BoardTiltAxisDeg(const Eigen::Vector3d& rvec);

// The outlier limit on a view's rms for these per-view rms values (see the options); +∞ for
// fewer than 3 values, where a median says nothing.
double OutlierViewRmsLimit(const std::vector<double>& view_rms_px,
                           const CalibrationWarningOptions& options = {});

// Every warning for `result`, in the order of the kinds above. An empty list means no rule fired,
// not that the calibration is right. A failed result gets no warnings (its message says why).
std::vector<CalibrationWarning> CalibrationWarnings(const CalibrationResult& result,
                                                    const CalibrationWarningOptions& options = {});

}  // namespace circlemetry
