#include "circlemetry/calib/calibration_warnings.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "circlemetry/core/errors.h"
#include "circlemetry/core/option_checks.h"
#include "circlemetry/core/robust_statistics.h"

namespace circlemetry {
namespace {

std::string Format(const char* fmt, double a) {
  char buf[64];
  std::snprintf(buf, sizeof buf, fmt, a);
  return buf;
}

// A value and its σ with as many digits as the σ needs: "0.032 ± 0.205".
std::string ValueAndStddev(double value, double stddev) {
  const int digits =
      stddev > 0 ? std::clamp(2 - static_cast<int>(std::floor(std::log10(stddev))), 0, 12) : 6;
  char buf[96];
  if (std::abs(value) >= 1e-3 || value == 0.0) {
    std::snprintf(buf, sizeof buf, "%.*f ± %.*f", digits, value, digits, stddev);
  } else {
    std::snprintf(buf, sizeof buf, "%.3g ± %.3g", value, stddev);
  }
  return buf;
}

Eigen::Vector3d BoardNormal(const Eigen::Vector3d& rvec) {
  const double angle = rvec.norm();
  if (angle < 1e-15) return Eigen::Vector3d::UnitZ();
  return Eigen::AngleAxisd(angle, rvec / angle) * Eigen::Vector3d::UnitZ();
}

void ParameterWarnings(const CalibrationResult& r, const CalibrationWarningOptions& o,
                       std::vector<CalibrationWarning>* out) {
  const auto names = ParamNames(r.camera.model());
  const auto& params = r.camera.params();
  const auto& sd = r.uncertainty.intrinsics_stddev;
  for (size_t k = 0; k < names.size() && k < sd.size() && k < params.size(); ++k) {
    const double v = params[k], s = sd[k];
    if (!(s > 0)) continue;  // held fixed
    CalibrationWarning w;
    w.kind = CalibrationWarningKind::kParameterUndetermined;
    w.subject = names[k];
    const std::string vs = names[k] + " = " + ValueAndStddev(v, s);
    if (k < 2) {
      const double rel = s / std::abs(v);
      if (rel <= o.max_focal_relative_stddev) continue;
      w.reason = vs + ": σ is " + Format("%.2g", 100 * rel) + " % of the focal length (limit " +
                 Format("%g", 100 * o.max_focal_relative_stddev) + " %)";
      w.advice =
          "add views with the board tilted 30–45° about both image axes and at several "
          "distances; parallel views leave the focal length coupled to the distance";
    } else if (k < 4) {
      const double side = k == 2 ? r.camera.width() : r.camera.height();
      const double frac = s / side;
      if (frac <= o.max_principal_point_stddev_fraction) continue;
      w.reason = vs + " px: σ is " + Format("%.2g", 100 * frac) + " % of the image " +
                 (k == 2 ? "width" : "height") + " (limit " +
                 Format("%g", 100 * o.max_principal_point_stddev_fraction) + " %)";
      w.advice = "add tilted views and views with the board near every image edge";
    } else {
      if (s <= o.max_relative_stddev * std::abs(v)) continue;
      w.reason = vs + ": σ is " +
                 (v != 0 ? Format("%.2g", s / std::abs(v)) + " × |value|"
                         : std::string("non-zero at a zero value")) +
                 " (limit " + Format("%g", o.max_relative_stddev) +
                 "), so the data do not determine it, not even its sign";
      w.advice =
          "add views with the board in the image corners and along the edges, where "
          "distortion acts most; if it stays undetermined, the lens does not need it "
          "(a model without it, or hold it at 0)";
    }
    out->push_back(w);
  }
}

void CornerWarnings(const CalibrationResult& r, const CalibrationWarningOptions& o,
                    std::vector<CalibrationWarning>* out) {
  const CoverageGrid g = ObservationCoverage(r, o.coverage_cols);
  struct Corner {
    const char* name;
    const char* words;
    int col, row;
  };
  const Corner corners[] = {{"top_left", "top-left", 0, 0},
                            {"top_right", "top-right", g.cols - 1, 0},
                            {"bottom_left", "bottom-left", 0, g.rows - 1},
                            {"bottom_right", "bottom-right", g.cols - 1, g.rows - 1}};
  for (const Corner& c : corners) {
    if (g.count(c.col, c.row) > 0) continue;
    // The pixels whose centres lie in the cell.
    auto first = [](double edge) { return static_cast<int>(std::ceil(edge - 0.5)); };
    const int x0 = first(c.col * g.cell_width_px), x1 = first((c.col + 1) * g.cell_width_px) - 1;
    const int y0 = first(c.row * g.cell_height_px), y1 = first((c.row + 1) * g.cell_height_px) - 1;
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  "no observed circle centre in the %s corner cell (pixels x %d–%d, y %d–%d; "
                  "one of %d × %d cells)",
                  c.words, x0, x1, y0, y1, g.cols, g.rows);
    CalibrationWarning w;
    w.kind = CalibrationWarningKind::kCornerNotCovered;
    w.subject = c.name;
    w.reason = buf;
    w.advice = std::string("add views with the board in the ") + c.words +
               " corner of the image: the distortion there is extrapolated, not measured";
    out->push_back(w);
  }
}

void TiltWarnings(const CalibrationResult& r, const CalibrationWarningOptions& o,
                  std::vector<CalibrationWarning>* out) {
  std::vector<double> axes;
  int used = 0;
  double max_tilt = 0;
  for (const auto& v : r.views) {
    if (!v.used) continue;
    ++used;
    const double tilt = BoardTiltDeg(v.rvec);
    max_tilt = std::max(max_tilt, tilt);
    if (tilt >= o.min_tilt_deg) axes.push_back(BoardTiltAxisDeg(v.rvec));
  }
  CalibrationWarning w;
  w.kind = CalibrationWarningKind::kTooFewTiltedViews;
  w.subject = "views";
  char buf[256];
  if (static_cast<int>(axes.size()) < o.min_tilted_views) {
    std::snprintf(buf, sizeof buf,
                  "%zu of %d used views are tilted by %g° or more (need %d; the largest tilt is "
                  "%.1f°)",
                  axes.size(), used, o.min_tilt_deg, o.min_tilted_views, max_tilt);
    w.reason = buf;
    w.advice =
        "add views with the board tilted 30–45° towards the camera, about the "
        "horizontal and the vertical axis: without them the focal length is coupled to "
        "the board distance";
    out->push_back(w);
    return;
  }
  // Axes live on [0, 180): the spread is 180° minus the widest gap between sorted axes.
  std::sort(axes.begin(), axes.end());
  double widest_gap = 180.0 - axes.back() + axes.front();
  for (size_t i = 1; i < axes.size(); ++i) widest_gap = std::max(widest_gap, axes[i] - axes[i - 1]);
  const double spread = 180.0 - widest_gap;
  if (spread >= o.min_tilt_axis_spread_deg) return;
  std::snprintf(buf, sizeof buf,
                "the %zu tilted views all tilt about axes within %.1f° of each other (need a "
                "spread of %g°), about %.0f° in the image",
                axes.size(), spread, o.min_tilt_axis_spread_deg, axes.front());
  w.reason = buf;
  w.advice =
      "add views tilted about the perpendicular axis as well: a tilt about one axis "
      "constrains only one focal length";
  out->push_back(w);
}

void OutlierWarnings(const CalibrationResult& r, const CalibrationWarningOptions& o,
                     std::vector<CalibrationWarning>* out) {
  std::vector<double> rms;
  for (const auto& v : r.views) {
    if (v.used) rms.push_back(v.rms_px);
  }
  const double limit = OutlierViewRmsLimit(rms, o);
  const double median = Median(rms);
  for (const auto& v : r.views) {
    if (!v.used || !(v.rms_px > limit)) continue;
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  "rms %.4g px is %.1f × the median view's %.4g px (outlier limit %.4g px: "
                  "median + %g·1.4826·MAD, at least %g × median)",
                  v.rms_px, v.rms_px / median, median, limit, o.outlier_mad_factor,
                  o.outlier_min_ratio);
    CalibrationWarning w;
    w.kind = CalibrationWarningKind::kOutlierView;
    w.subject = v.source;
    w.reason = buf;
    w.advice =
        "look at this view's overlay (--overlay) for motion blur, a misdetected or "
        "occluded circle, or a board that moved or bent; remove the view and recalibrate "
        "if it is at fault";
    out->push_back(w);
  }
}

}  // namespace

std::string ToString(CalibrationWarningKind kind) { return EnumName(kind); }

int CoverageGrid::empty_cells() const {
  return static_cast<int>(std::count(counts.begin(), counts.end(), 0));
}

CoverageGrid ObservationCoverage(const CalibrationResult& result, int cols) {
  const int w = result.camera.width(), h = result.camera.height();
  if (cols < 1)
    throw InputError("coverage grid: cols must be at least 1, got " + std::to_string(cols));
  if (w < 1 || h < 1) throw InputError("coverage grid: the calibration has no image size");
  CoverageGrid g;
  g.cols = cols;
  g.rows = std::max(1, static_cast<int>(std::lround(cols * static_cast<double>(h) / w)));
  g.cell_width_px = static_cast<double>(w) / g.cols;
  g.cell_height_px = static_cast<double>(h) / g.rows;
  g.counts.assign(static_cast<size_t>(g.cols) * g.rows, 0);
  for (const auto& v : result.views) {
    if (!v.used) continue;
    for (const auto& c : v.circles) {
      const double cx = (c.observed_px.x() + 0.5) / g.cell_width_px;
      const double cy = (c.observed_px.y() + 0.5) / g.cell_height_px;
      if (!(cx >= 0 && cx < g.cols && cy >= 0 && cy < g.rows)) continue;
      ++g.counts[static_cast<size_t>(cy) * g.cols + static_cast<size_t>(cx)];
    }
  }
  return g;
}

double BoardTiltDeg(const Eigen::Vector3d& rvec) {
  const double c = std::min(1.0, std::abs(BoardNormal(rvec).z()));
  return std::acos(c) * 180.0 / M_PI;
}

double BoardTiltAxisDeg(const Eigen::Vector3d& rvec) {
  // The axis is perpendicular to the optical axis and to the normal: z × n = (−n_y, n_x, 0).
  const Eigen::Vector3d n = BoardNormal(rvec);
  double deg = std::atan2(n.x(), -n.y()) * 180.0 / M_PI;
  deg = std::fmod(deg + 360.0, 180.0);
  return deg >= 180.0 ? 0.0 : deg;
}

double OutlierViewRmsLimit(const std::vector<double>& view_rms_px,
                           const CalibrationWarningOptions& options) {
  if (view_rms_px.size() < 3) return std::numeric_limits<double>::infinity();
  const double median = Median(view_rms_px);
  std::vector<double> deviation;
  deviation.reserve(view_rms_px.size());
  for (double r : view_rms_px) deviation.push_back(std::abs(r - median));
  const double robust_sigma = 1.4826 * Median(deviation);
  return std::max(median + options.outlier_mad_factor * robust_sigma,
                  options.outlier_min_ratio * median);
}

std::vector<CalibrationWarning> CalibrationWarnings(const CalibrationResult& result,
                                                    const CalibrationWarningOptions& options) {
  options.Validate();
  std::vector<CalibrationWarning> out;
  if (result.status == CalibrationStatus::kFailed) return out;
  if (result.uncertainty.ok()) {
    ParameterWarnings(result, options, &out);
  } else {
    CalibrationWarning w;
    w.kind = CalibrationWarningKind::kNoUncertainty;
    w.subject = "uncertainty";
    w.reason = "the calibration has no parameter covariance (" +
               (result.uncertainty.message.empty() ? EnumName(result.uncertainty.status)
                                                   : result.uncertainty.message) +
               "), so no parameter can be judged";
    w.advice =
        "calibrate with a method that computes it (iterate, exact, zhang) and with more "
        "views than parameters";
    out.push_back(w);
  }
  CornerWarnings(result, options, &out);
  TiltWarnings(result, options, &out);
  OutlierWarnings(result, options, &out);
  return out;
}

void CalibrationWarningOptions::Validate() const {
  const OptionChecks check("calibration warning options");
  check.Positive(max_relative_stddev, "max_relative_stddev");
  check.Positive(max_focal_relative_stddev, "max_focal_relative_stddev");
  check.Positive(max_principal_point_stddev_fraction, "max_principal_point_stddev_fraction");
  check.IntWithin(coverage_cols, 1, 1000, "coverage_cols");
  check.Within(min_tilt_deg, 0.0, 90.0, "min_tilt_deg");
  check.AtLeast(min_tilted_views, 0, "min_tilted_views");
  check.Within(min_tilt_axis_spread_deg, 0.0, 180.0, "min_tilt_axis_spread_deg");
  check.Positive(outlier_mad_factor, "outlier_mad_factor");
  check.Within(outlier_min_ratio, 1.0, 1e6, "outlier_min_ratio");
}

}  // namespace circlemetry
