#include "circlemetry/metrology/addendum_detector.h"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <opencv2/imgproc.hpp>

#include "addendum_stages.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/gray_levels.h"
#include "circlemetry/core/math_constants.h"
#include "circlemetry/core/option_checks.h"
#include "circlemetry/core/parallel.h"
#include "circlemetry/core/robust_statistics.h"
#include "circlemetry/core/timing.h"
#include "circlemetry/metrology/robust_ellipse.h"

namespace circlemetry {

namespace addendum {

bool AngleInRange(double theta, double begin, double end) {
  // [begin, end) on the circle, end − begin ≤ 2π.
  double d = std::fmod(theta - begin, 2 * kPi);
  if (d < 0) d += 2 * kPi;
  return d < end - begin;
}

}  // namespace addendum

ToothScalePx ToothScaleAt(const GearSpec& gear, double tip_semi_major_px) {
  ToothScalePx s;
  s.pitch = 2 * kPi * tip_semi_major_px / gear.teeth;
  s.tip_land = 2.0 * gear.TipHalfAngle() * tip_semi_major_px;
  s.depth = (1.0 - gear.EffectiveRootDiameter() / gear.addendum_diameter_mm) * tip_semi_major_px;
  return s;
}

std::string ToString(SubpixelMethod m) { return EnumName(m); }

SubpixelMethod SubpixelMethodFromString(const std::string& s) {
  return EnumFromName<SubpixelMethod>(s);
}

void EllipticalCoordinates(const EllipseParams& e, const Eigen::Vector2d& p, double* rho,
                           double* theta) {
  const double ca = std::cos(e.angle_rad), sa = std::sin(e.angle_rad);
  const Eigen::Vector2d d = p - e.center();
  const double x = (ca * d.x() + sa * d.y()) / e.a, y = (-sa * d.x() + ca * d.y()) / e.b;
  *rho = std::hypot(x, y);
  *theta = std::atan2(y, x);
}

Eigen::Vector2d EllipsePoint(const EllipseParams& e, double rho, double theta) {
  const double ca = std::cos(e.angle_rad), sa = std::sin(e.angle_rad);
  const double x = e.a * rho * std::cos(theta), y = e.b * rho * std::sin(theta);
  return {e.cx + ca * x - sa * y, e.cy + sa * x + ca * y};
}

Eigen::Vector2d RadialDirection(const EllipseParams& e, const Eigen::Vector2d& p) {
  const double ca = std::cos(e.angle_rad), sa = std::sin(e.angle_rad);
  const Eigen::Vector2d d = p - e.center();
  const double x = ca * d.x() + sa * d.y(), y = -sa * d.x() + ca * d.y();
  const Eigen::Vector2d g_local(x / (e.a * e.a), y / (e.b * e.b));
  const Eigen::Vector2d g(ca * g_local.x() - sa * g_local.y(), sa * g_local.x() + ca * g_local.y());
  return g.normalized();
}

double EllipseCurvatureAt(const EllipseParams& e, const Eigen::Vector2d& p) {
  double rho, theta;
  EllipticalCoordinates(e, p, &rho, &theta);
  const double a = e.a * rho, b = e.b * rho;
  const double s = std::sin(theta), c = std::cos(theta);
  return a * b / std::pow(a * a * s * s + b * b * c * c, 1.5);
}

namespace {

// Two CSS maxima on one blurred vertex refine to the same corner: keep one. `sorted` by θ, so a
// duplicate is among the last few kept.
std::vector<TipCorner> WithoutDuplicateCorners(const std::vector<TipCorner>& sorted) {
  std::vector<TipCorner> unique;
  for (const TipCorner& c : sorted) {
    bool dup = false;
    const int last = static_cast<int>(unique.size()) - 1;
    for (int k = last; k >= 0 && k >= last - 2; --k)
      if ((unique[k].position - c.position).norm() < 1.0) dup = true;
    if (!dup) unique.push_back(c);
  }
  return unique;
}

// Which sectors the corners cover: every gap between consecutive corners (by θ, round the
// turn) that overlaps a sector's own range is shorter than 0.9 of a pitch, the gap between two
// teeth being a pitch less the tip land. No corners cover nothing.
std::vector<char> SectorsCoveredByCorners(const std::vector<TipCorner>& sorted,
                                          const std::vector<addendum::Sector>& sectors,
                                          double pitch_rad) {
  std::vector<char> covered(sectors.size(), sorted.size() >= 2);
  for (size_t i = 0; i < sorted.size(); ++i) {
    const double a = sorted[i].theta;
    double gap = sorted[(i + 1) % sorted.size()].theta - a;
    if (gap <= 0) gap += 2 * kPi;
    if (gap <= 0.9 * pitch_rad) continue;
    for (size_t k = 0; k < sectors.size(); ++k) {
      const double b = sectors[k].theta_begin, e = sectors[k].theta_end;
      if (addendum::AngleInRange(b, a, a + gap) || addendum::AngleInRange(a, b, e)) covered[k] = 0;
    }
  }
  return covered;
}

// The detection's status from the corners found: too few of them, and then whether the blob had
// teeth at all.
AddendumDetection FinishDetection(const cv::Mat& image, const AddendumDetectorOptions& options,
                                  const EllipseParams& tip, double depth_px,
                                  double depth_px_measured,
                                  std::chrono::steady_clock::time_point t_start,
                                  AddendumDetection* detection) {
  AddendumDetection& det = *detection;
  det.timings.total_ms = MsSince(t_start);
  if (det.corners.size() < 6) {
    det.status = AddendumDetectionStatus::kTooFewCorners;
    det.message =
        "only " + std::to_string(det.corners.size()) +
        (options.corner_kind == GearCornerKind::kRoot ? " root corners" : " tooth-tip corners") +
        " found (need at least 6)";
    // A blob without teeth (a disc, a sphere target, a round fixture): its outline's radial
    // spread is at the decimation's resolution, far below the spec's tooth depth.
    const int D = addendum::DecimationFactor(image, options);
    if (!options.tip_ellipse_hint && depth_px_measured < std::max(0.5 * depth_px, 1.5 * D)) {
      char buf[256];
      std::snprintf(buf, sizeof buf,
                    "no gear found: the largest blob (%.0f×%.0f px) has a smooth outline, no "
                    "teeth (radial spread %.1f px; the spec's teeth would be %.1f px deep)",
                    2 * tip.a, 2 * tip.b, depth_px_measured, depth_px);
      det.status = AddendumDetectionStatus::kNoGear;
      det.message = buf;
    }
    return det;
  }
  det.status = AddendumDetectionStatus::kOk;
  return det;
}

}  // namespace

using addendum::ComputeSectorGradients;
using addendum::CornerPassSettings;
using addendum::DecimationFactor;
using addendum::FindSectorCorners;
using addendum::PlanCornerPass;
using addendum::PlanSectors;
using addendum::Ring;
using addendum::Sector;

void AddendumDetectorOptions::Validate() const {
  css.Validate();
  trace.Validate();
  quadratic.Validate();
  edge.Validate();
  const OptionChecks check("addendum detector options");
  check.Require(decimation >= 0 && decimation <= 16, "decimation must be in [0, 16]");
  check.Within(ring_inner_depth, 0.0, 1.0, "ring_inner_depth");
  check.Within(ring_margin_pitch, 0.0, 1.0, "ring_margin_pitch");
  check.Require(sector_length_px > 0.0 && std::isfinite(sector_length_px),
                "sector_length_px must be a positive number");
  check.Within(sector_overlap_px, 0.0, 1e4, "sector_overlap_px");
  check.Within(canny_low_ratio, 0.0, 1.0, "canny_low_ratio");
  check.Within(tip_window_below, 0.0, 1.0, "tip_window_below");
  check.Within(tip_window_above, 0.0, 1.0, "tip_window_above");
  check.Within(max_tip_land_dot, 0.0, 1.0, "max_tip_land_dot");
  check.Within(min_flank_dot, 0.0, 1.0, "min_flank_dot");
  check.Positive(max_arm_px, "max_arm_px");
  check.Require(threads >= 0 && threads <= 1024, "threads must be in [0, 1024]");
  check.Require(max_sectors >= 0, "max_sectors must be >= 0 (0 = all)");
}

AddendumDetection DetectAddendumCorners(const cv::Mat& image, const GearSpec& gear,
                                        const AddendumDetectorOptions& options) {
  options.Validate();
  const auto t_start = std::chrono::steady_clock::now();
  AddendumDetection det;
  if (options.tip_ellipse_hint) {
    if (image.empty() || (image.type() != CV_8UC1 && image.type() != CV_16UC1))
      throw InputError("gear frame: expected a non-empty 8- or 16-bit single-channel image");
    det.coarse.status = CoarseGearStatus::kOk;
    det.coarse.tip = det.coarse.outline = *options.tip_ellipse_hint;
    det.coarse.root_ratio = gear.EffectiveRootDiameter() / gear.addendum_diameter_mm;
    det.coarse.levels = options.gray_levels ? *options.gray_levels : MeasureGrayLevels(image);
  } else {
    det.coarse = LocateGearCoarse(image, gear, options);
  }
  det.timings.coarse_ms = MsSince(t_start);
  if (!det.coarse.ok()) {
    det.status = AddendumDetectionStatus::kNoGear;
    det.message = det.coarse.message;
    return det;
  }
  const CoarseGearLocation& coarse = det.coarse;
  const EllipseParams& tip = coarse.tip;
  const double spec_root_ratio = gear.EffectiveRootDiameter() / gear.addendum_diameter_mm;
  // The tooth depth from the spec (scale-free) rather than the coarse measurement, which is
  // limited by the decimation; a gross mismatch between the two means the spec is wrong.
  const double depth_rho = 1.0 - spec_root_ratio;
  const double measured_depth = 1.0 - coarse.root_ratio;
  const double depth_px_measured = measured_depth * tip.a;
  // The coarse outline is kept within a band of the spec's depth plus a slack of ~1.5 % of the
  // radius either way, so for fine teeth a measured depth up to that slack says nothing (340
  // teeth: 1.3 % spec, 3.7 % measured on a frame with an occluder, where the band was full).
  const bool too_deep = measured_depth > 2.5 * depth_rho && measured_depth > depth_rho + 0.03;
  if (depth_px_measured > 3.0 * DecimationFactor(image, options) &&
      (too_deep || measured_depth < 0.4 * depth_rho)) {
    det.status = AddendumDetectionStatus::kSpecMismatch;
    det.message = "gear spec does not match the image: tooth depth is " +
                  std::to_string(100 * measured_depth) + " % of the tip radius, the spec implies " +
                  std::to_string(100 * depth_rho) + " % (check teeth, root and addendum diameters)";
    return det;
  }
  det.scale = ToothScaleAt(gear, tip.a);
  if (options.tip_half_angle_rad) det.scale.tip_land = 2.0 * *options.tip_half_angle_rad * tip.a;
  const ToothScalePx& scale = det.scale;
  const double depth_px = scale.depth;
  const double margin_px =
      std::max(options.ring_margin_pitch * scale.pitch, 0.5 * DecimationFactor(image, options) + 1);
  const double margin_rho = margin_px / tip.b;
  const bool root = options.corner_kind == GearCornerKind::kRoot;
  // The root corners' ring mirrors the tip corners' one about the tooth: from just inside the
  // root circle up the lower flanks.
  Ring ring;
  ring.rho_in =
      root ? spec_root_ratio - margin_rho : 1.0 - options.ring_inner_depth * depth_rho - margin_rho;
  ring.rho_out = root ? spec_root_ratio + options.ring_inner_depth * depth_rho + margin_rho
                      : 1.0 + margin_rho + 0.5 * DecimationFactor(image, options) / tip.b;

  std::vector<Sector> sectors = PlanSectors(tip, ring, image.size(), options);
  const int n_sectors = static_cast<int>(sectors.size());
  det.sectors = n_sectors;
  for (const Sector& s : sectors) det.sectors_processed += !s.rect.empty();

  // Pass 1: gradients and the ring's gradient histogram. Each sector's histogram (32 KB) is
  // added to the ring's as soon as it is done rather than kept until all are: bin counts are
  // integers, so the sum is the same in any order.
  const auto t_grad = std::chrono::steady_clock::now();
  GradientHistogram histogram;
  std::mutex histogram_mutex;
  ParallelFor(
      0, n_sectors,
      [&](int k) {
        if (options.canny_thresholds) {
          ComputeSectorGradients(image, tip, ring, coarse.levels, nullptr, &sectors[k]);
          return;
        }
        GradientHistogram sector_histogram;
        ComputeSectorGradients(image, tip, ring, coarse.levels, &sector_histogram, &sectors[k]);
        const std::lock_guard<std::mutex> lock(histogram_mutex);
        histogram.Merge(sector_histogram);
      },
      options.threads);
  for (const Sector& s : sectors) det.ring_pixels += s.ring_pixels;
  det.canny = options.canny_thresholds ? *options.canny_thresholds
                                       : histogram.OtsuThresholds(options.canny_low_ratio);
  det.timings.gradient_ms = MsSince(t_grad);
  if (det.ring_pixels == 0) {
    det.status = AddendumDetectionStatus::kRingOutsideFrame;
    det.message = "the ring around the gear lies outside the frame";
    return det;
  }

  // Pass 2: edges, chains, CSS corners, tip-corner selection and sub-pixel refinement; with
  // CornerSearch::kProfiles only on the sectors whose teeth the profiles did not all find (an
  // occluder, a fixture, the far face mixing in), with the thresholds of the whole ring.
  const auto t_corners = std::chrono::steady_clock::now();
  const CornerPassSettings settings =
      PlanCornerPass(image, gear, tip, scale, coarse.levels, options);
  std::vector<char> by_profiles(n_sectors, 0);
  // Only where the whole ring lies in the frame: on a gear cut by the frame border the profiles'
  // corners took one frame of bench_gear_trust's `2/3 outside frame` row to 0.66 mm at 4.5σ,
  // which the CSS corners' checks refuse.
  if (options.corner_search == CornerSearch::kProfiles && !root &&
      FractionOutsideFrame([&](double t) { return EllipsePoint(tip, ring.rho_out, t); },
                           image.size(), /*margin_px=*/1) == 0) {
    AddendumDetection found;
    addendum::FindCornersFromProfiles(image, gear, tip, settings, options, &found);
    std::sort(found.corners.begin(), found.corners.end(),
              [](const TipCorner& a, const TipCorner& b) { return a.theta < b.theta; });
    found.corners = WithoutDuplicateCorners(found.corners);
    by_profiles = SectorsCoveredByCorners(found.corners, sectors, 2 * kPi / gear.teeth);
    for (const TipCorner& c : found.corners) {
      for (int k = 0; k < n_sectors; ++k) {
        if (by_profiles[k] &&
            addendum::AngleInRange(c.theta, sectors[k].theta_begin, sectors[k].theta_end)) {
          det.corners.push_back(c);
          break;
        }
      }
    }
    for (int k = 0; k < n_sectors; ++k)
      det.sectors_processed -= by_profiles[k] && !sectors[k].rect.empty();
    det.other_css_corners = found.other_css_corners;
    det.refine_failures = found.refine_failures;
    det.timings.subpixel_cpu_ms = found.timings.subpixel_cpu_ms;
  }
  ParallelFor(
      0, n_sectors,
      [&](int k) {
        if (by_profiles[k]) return;
        FindSectorCorners(image, tip, ring, coarse.levels, settings, det.canny, options,
                          &sectors[k]);
      },
      options.threads);
  for (auto& s : sectors) {
    det.corners.insert(det.corners.end(), s.corners.begin(), s.corners.end());
    det.other_css_corners.insert(det.other_css_corners.end(), s.others.begin(), s.others.end());
    det.refine_failures += s.refine_failures;
    det.timings.sobel_cpu_ms += s.sobel_ms;
    det.timings.canny_cpu_ms += s.canny_ms;
    det.timings.chains_cpu_ms += s.chains_ms;
    det.timings.css_cpu_ms += s.css_ms;
    det.timings.subpixel_cpu_ms += s.subpixel_ms;
  }
  std::sort(det.corners.begin(), det.corners.end(),
            [](const TipCorner& a, const TipCorner& b) { return a.theta < b.theta; });
  det.corners = WithoutDuplicateCorners(det.corners);
  det.timings.corners_ms = MsSince(t_corners);

  return FinishDetection(image, options, tip, depth_px, depth_px_measured, t_start, &det);
}

}  // namespace circlemetry
