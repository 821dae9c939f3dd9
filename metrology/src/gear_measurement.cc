#include "circlemetry/metrology/gear_measurement.h"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "circlemetry/core/conic.h"
#include "circlemetry/core/ellipse_fit.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/math_constants.h"
#include "circlemetry/core/option_checks.h"
#include "circlemetry/core/robust_statistics.h"
#include "circlemetry/core/timing.h"
#include "circlemetry/metrology/gear_integrity.h"
#include "circlemetry/metrology/tooth_tip_fit.h"

namespace circlemetry {
namespace {

// Ideal (undistorted) pixels of the corners the distortion model can invert, with their frame
// positions and their index in `corners`; the others lie outside its invertible region and are
// not usable, and so are corners whose edge fits reach the frame border.
void IdealCorners(const Camera& camera, const std::vector<TipCorner>& corners,
                  std::vector<Eigen::Vector2d>* ideal, std::vector<Eigen::Vector2d>* distorted,
                  std::vector<int>* index = nullptr) {
  const Eigen::Matrix3d K = camera.K();
  const double border = 4.0;
  for (size_t i = 0; i < corners.size(); ++i) {
    const TipCorner& c = corners[i];
    if (c.position.x() < border || c.position.y() < border ||
        c.position.x() > camera.width() - 1 - border ||
        c.position.y() > camera.height() - 1 - border)
      continue;
    const UnprojectResult u = camera.Unproject(c.position);
    if (!u.ok()) continue;
    const Eigen::Vector3d p = K * Eigen::Vector3d(u.normalized.x(), u.normalized.y(), 1.0);
    ideal->push_back(p.head<2>() / p.z());
    distorted->push_back(c.position);
    if (index) index->push_back(static_cast<int>(i));
  }
}

// Fraction of the ellipse (ideal pixels) whose image in the frame lies outside it.
double OutsideFrameFraction(const Camera& camera, const EllipseParams& e) {
  return FractionOutsideFrame(
      [&](double t) { return camera.DistortPixel(EllipsePoint(e, 1.0, t)); },
      cv::Size(camera.width(), camera.height()));
}

// Grey-level noise σ (raw values) from the differences of horizontal neighbours on rows across
// the gear's bounding box: flat background and part dominate, the few edge pixels are outliers
// of the median absolute deviation. The edge fits' residuals would not do: they hold every misfit
// of the edge model too.
double EstimateNoiseRaw(const cv::Mat& image, const EllipseParams& e) {
  const int x0 = std::clamp(static_cast<int>(e.cx - e.a), 0, image.cols - 2);
  const int x1 = std::clamp(static_cast<int>(e.cx + e.a), x0 + 1, image.cols - 1);
  const int y0 = std::clamp(static_cast<int>(e.cy - e.a), 0, image.rows - 1);
  const int y1 = std::clamp(static_cast<int>(e.cy + e.a), y0, image.rows - 1);
  const int rows = 48;
  const int step = std::max(1, (x1 - x0) / 2000);
  // The differences are integers: their median is read from their counts, without selecting
  // among ~100k values on the frame's serial path.
  std::vector<long long> counts(image.depth() == CV_16U ? 65536 : 256, 0);
  auto collect = [&](auto pixel_type) {
    using T = decltype(pixel_type);
    for (int k = 0; k < rows; ++k) {
      const T* row = image.ptr<T>(y0 + (y1 - y0) * k / (rows - 1));
      for (int x = x0; x < x1; x += step)
        ++counts[std::abs(static_cast<int>(row[x]) - static_cast<int>(row[x + 1]))];
    }
  };
  if (image.depth() == CV_16U)
    collect(uint16_t{});
  else
    collect(uchar{});
  const int median = QuantileOfCounts(counts, 0.5);
  // A quantised noise-free frame has MAD 0: one quantisation step /√12 is the floor.
  return std::max(1.4826 * median / std::sqrt(2.0), 1.0 / std::sqrt(12.0));
}

// Signed distance (px, outside > 0) of p from the ellipse, along its elliptical radius.
double SignedEllipseResidual(const EllipseParams& e, const Eigen::Vector2d& p) {
  double rho, theta;
  EllipticalCoordinates(e, p, &rho, &theta);
  const Eigen::Vector2d on = EllipsePoint(e, 1.0, theta);
  return (rho >= 1 ? 1.0 : -1.0) * (p - on).norm();
}

std::string Fmt(double v, int digits = 1) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

// Point of the plane through `pose` hit by the ray of ideal pixel p.
Eigen::Vector3d OnPlane(const CirclePose& pose, const Eigen::Matrix3d& K_inv,
                        const Eigen::Vector2d& p) {
  const Eigen::Vector3d d = K_inv * Eigen::Vector3d(p.x(), p.y(), 1.0);
  return d * (pose.normal.dot(pose.center_mm) / pose.normal.dot(d));
}

// Adds the root corners and the bookkeeping of a detection on other sectors of the same ring (the
// complement of a max_sectors subset), as one pass over both would have found them.
void AppendRootDetection(const AddendumDetection& more, AddendumDetection* det) {
  std::vector<TipCorner> all = det->corners;
  all.insert(all.end(), more.corners.begin(), more.corners.end());
  std::sort(all.begin(), all.end(),
            [](const TipCorner& a, const TipCorner& b) { return a.theta < b.theta; });
  // As within one pass: two CSS maxima of one vertex (here on both sides of a boundary between
  // the two calls' sectors) refine to one corner; keep one.
  det->corners.clear();
  for (const TipCorner& c : all) {
    bool dup = false;
    const int n = static_cast<int>(det->corners.size());
    for (int k = n - 1; k >= 0 && k >= n - 3; --k)
      if ((det->corners[k].position - c.position).norm() < 1.0) dup = true;
    if (!dup) det->corners.push_back(c);
  }
  det->other_css_corners.insert(det->other_css_corners.end(), more.other_css_corners.begin(),
                                more.other_css_corners.end());
  det->refine_failures += more.refine_failures;
  det->sectors_processed += more.sectors_processed;
  det->ring_pixels += more.ring_pixels;
  AddendumTimings& t = det->timings;
  const AddendumTimings& u = more.timings;
  t.coarse_ms += u.coarse_ms;
  t.gradient_ms += u.gradient_ms;
  t.corners_ms += u.corners_ms;
  t.total_ms += u.total_ms;
  t.sobel_cpu_ms += u.sobel_cpu_ms;
  t.canny_cpu_ms += u.canny_cpu_ms;
  t.chains_cpu_ms += u.chains_cpu_ms;
  t.css_cpu_ms += u.css_cpu_ms;
  t.subpixel_cpu_ms += u.subpixel_cpu_ms;
  if (det->corners.size() >= 6) {
    det->status = AddendumDetectionStatus::kOk;
    det->message.clear();
  } else {
    det->status = AddendumDetectionStatus::kTooFewCorners;
    det->message =
        "only " + std::to_string(det->corners.size()) + " root corners found (need at least 6)";
  }
}

// The blur the edge fits measured: the median fitted width (σ, px) of the refined corners.
double MedianEdgeWidth(const std::vector<TipCorner>& corners) {
  std::vector<double> widths;
  for (const TipCorner& c : corners)
    if (c.edge_width_px > 0) widths.push_back(c.edge_width_px);
  return widths.empty() ? 0.0 : Median(widths);
}

// The 90th percentile of the refined corners' fitted widths (0 with fewer than ten).
double WideEdgeWidth(const std::vector<TipCorner>& corners) {
  std::vector<double> widths;
  for (const TipCorner& c : corners)
    if (c.edge_width_px > 0) widths.push_back(c.edge_width_px);
  return widths.size() < 10 ? 0.0 : Quantile(widths, 0.9);
}

GearMeasurementStatus FromDetection(AddendumDetectionStatus s) {
  switch (s) {
    case AddendumDetectionStatus::kOk:
      return GearMeasurementStatus::kOk;
    case AddendumDetectionStatus::kNoGear:
      return GearMeasurementStatus::kNoGear;
    case AddendumDetectionStatus::kSpecMismatch:
      return GearMeasurementStatus::kSpecMismatch;
    case AddendumDetectionStatus::kRingOutsideFrame:
      return GearMeasurementStatus::kGearOutsideFrame;
    case AddendumDetectionStatus::kTooFewCorners:
      return GearMeasurementStatus::kTooFewCorners;
  }
  return GearMeasurementStatus::kNoGear;
}

}  // namespace

namespace {

// What a measurement has already tried again, so that each retry below is made once: every one
// of them measures the whole frame anew, and a retry of a retry would widen, re-centre or
// re-measure what it was given instead of what the caller asked for.
struct Retries {
  bool ring_widened = false;  // the tip ring four times as wide
  int tip_land_rounds = 0;    // measured again with the corner pairs' tip land
};

// The whole measurement at the frame's own sampling (MeasureGear decides whether to resample).
GearMeasurement MeasureGearAtSampling(const cv::Mat& image, const Camera& camera,
                                      const GearSpec& gear, const GearMeasurementOptions& options,
                                      const Retries& retries = {}) {
  const auto t_start = std::chrono::steady_clock::now();
  gear.Validate("gear spec");
  if (image.empty()) throw InputError("gear frame: empty image");
  if (image.cols != camera.width() || image.rows != camera.height()) {
    throw InputError("gear frame is " + std::to_string(image.cols) + "x" +
                     std::to_string(image.rows) + " but the camera is calibrated for " +
                     std::to_string(camera.width()) + "x" + std::to_string(camera.height()));
  }
  GearMeasurement m;
  AddendumDetectorOptions det_options = options.detector;
  m.detection = DetectAddendumCorners(image, gear, det_options);
  // The edge fits keep each arm's band clear of the other arm's blur by blur_support_px; the
  // default is generous (3σ of a 0.7 px PSF plus half a pixel). Where that leaves a short land
  // (chamfered, rounded, small teeth) without pixels, it is sized from the blur this frame shows
  // instead (3σ + half a pixel, σ the corners' median fitted edge width) and the frame detected
  // again. (A wider support than the default, for a wider blur, was tried and measured worse on
  // bench_gear_trust's σ 1–1.3 px rows: the band model already absorbs the other edge's tail.)
  if (m.detection.ok() && det_options.subpixel == SubpixelMethod::kEdgeIntersection) {
    const double support =
        std::max(options.min_blur_support_px, 3.0 * MedianEdgeWidth(m.detection.corners) + 0.5);
    const double used = det_options.edge.blur_support_px;
    const int tried = static_cast<int>(m.detection.corners.size()) + m.detection.refine_failures;
    if (support < used - 0.4 && m.detection.refine_failures > 0.25 * tried) {
      det_options.edge.blur_support_px = support;
      m.detection = DetectAddendumCorners(image, gear, det_options);
    }
  }
  // Edges wider than the default band (a smear across them, a wide defocus): the erf edge model
  // needs the band to hold both plateaus of a profile it does not describe exactly, and the start
  // to clear the other arm's reach, so each arm's band and start are sized from the widths the
  // fits measure (EdgeIntersectionOptions::blur_sigmas) and the frame detected again — where the
  // tip land is long enough for starts sized from the typical edge. A 7 px smear at full scale:
  // corners 0.25 px RMS against the true conic and 0.012–0.018 mm on two frames with the 2.5 px
  // band, 0.015 px and ≤ 0.002 mm with it. A 1/4-scale land (11 px) is too short for the
  // starts of any blur that needs it; its wide blurs go to the whole-tooth-tip model below.
  if (m.detection.ok() && det_options.subpixel == SubpixelMethod::kEdgeIntersection &&
      options.edge_band_blur_sigmas > 0 && det_options.edge.blur_sigmas == 0) {
    // The widest edges decide whether the bands are too narrow; the median, whether the land has
    // room for the starts (the first pass's widest fits, inside a ramp, run wide themselves).
    const double k = options.edge_band_blur_sigmas;
    const double typical = k * MedianEdgeWidth(m.detection.corners) + 0.5;
    if (WideEdgeWidth(m.detection.corners) > options.min_wide_edge_width_px &&
        m.detection.scale.tip_land >= options.min_land_per_band_start * typical) {
      det_options.edge.blur_sigmas = k;
      m.detection = DetectAddendumCorners(image, gear, det_options);
    }
  }
  // Blur too wide for the per-corner edge fits (they need the tip land clear of both corners'
  // blur): refine each tooth's corner pair with the model of the whole blurred tooth tip.
  if (m.detection.ok() && det_options.subpixel == SubpixelMethod::kEdgeIntersection) {
    const double blur = MedianEdgeWidth(m.detection.corners);
    // A smear's edge widths run from the lens blur to the smear's, with a median that can sit at
    // the limit, so that one round of the tip-land loop took the edge fits and the next the
    // whole-tip model (a 10 px smear at 4° with 40 % hidden: refused by `blur`). The widest
    // edges decide as well: 1.25× the limit keeps the bench's σ ≤ 1.3 px Gaussian rows on the
    // edge fits and hands 5 px smears to the anisotropic whole-tip model, whose worst frame
    // there is 0.05 mm against the edge fits' 0.37 mm.
    const double limit = m.detection.scale.tip_land / options.integrity.min_land_per_blur;
    if (blur > limit || WideEdgeWidth(m.detection.corners) > 1.25 * limit) {
      // Under blur this wide the frame is measured from the CSS search's corners, whatever found
      // them first: the integrity checks are calibrated on those, and the profiles' corners led
      // two σ 3 px frames of bench_gear_trust (10° tilt, one with 40 % hidden) to 0.16 and
      // 6.5 mm at 3 and 50σ, frames that the CSS corners' coverage refuses.
      if (options.detector.corner_search != CornerSearch::kCss) {
        GearMeasurementOptions css = options;
        css.detector.corner_search = CornerSearch::kCss;
        return MeasureGearAtSampling(image, camera, gear, css, retries);
      }
      ToothTipFitOptions tip_options = options.tooth_tip;
      tip_options.min_contrast = det_options.edge.min_contrast / m.detection.coarse.levels.to8();
      tip_options.flank_length_px =
          std::min(tip_options.flank_length_px, 0.45 * m.detection.scale.depth);
      if (tip_options.threads == 0)
        tip_options.threads = det_options.threads;  // one bound for both
      tip_options.teeth = gear.teeth;
      ToothTipBlur psf;
      m.detection.corners =
          RefineTipCornersByToothModel(image, m.detection.corners, m.detection.coarse.tip,
                                       m.detection.scale.tip_land, blur, tip_options, &psf);
      m.whole_tooth_tip_model = true;
      m.blur_anisotropic = psf.anisotropic;
      if (psf.anisotropic) {
        m.blur_major_px = psf.major_px;
        m.blur_minor_px = psf.minor_px;
        m.blur_direction_deg = psf.direction_deg;
        if (psf.smear) m.blur_motion_length_px = psf.motion_length_px;
      }
    }
  }
  m.timings.detect_ms = MsSince(t_start);
  if (!m.detection.ok()) {
    m.status = FromDetection(m.detection.status);
    m.message = m.detection.message;
    return m;
  }
  const AddendumDetection& det = m.detection;
  m.corners_detected = static_cast<int>(det.corners.size());
  if (m.corners_detected > 2.3 * gear.teeth) {
    m.status = GearMeasurementStatus::kSpecMismatch;
    m.message = "gear spec does not match the image: " + std::to_string(m.corners_detected) +
                " tooth-tip corners found, but " + std::to_string(gear.teeth) +
                " teeth have at most " + std::to_string(2 * gear.teeth);
    return m;
  }

  // Undistort the corners (exact pointwise), then the robust conic.
  const auto t_fit = std::chrono::steady_clock::now();
  std::vector<Eigen::Vector2d> ideal, distorted;
  std::vector<int> corner_index;
  IdealCorners(camera, det.corners, &ideal, &distorted, &corner_index);
  if (static_cast<int>(ideal.size()) < options.min_corners) {
    m.status = GearMeasurementStatus::kTooFewCorners;
    m.message = "only " + std::to_string(ideal.size()) + " usable tooth-tip corners (need " +
                std::to_string(options.min_corners) + ")";
    return m;
  }
  RobustEllipseResult fit = FitEllipseRobust(ideal, options.robust);
  if (fit.ok()) {
    // Near or far face? When the near face is largely hidden (tilt plus occluder), the tip
    // corners of the far end face can outnumber it. Both sets lie on ellipses; the near face is
    // nearer, so its ellipse is the larger one (by the factor (Z + face width)/Z).
    std::vector<Eigen::Vector2d> rest;
    std::vector<size_t> rest_index;
    for (size_t i = 0; i < ideal.size(); ++i)
      if (!fit.inlier[i]) {
        rest.push_back(ideal[i]);
        rest_index.push_back(i);
      }
    if (rest.size() >= 12 && rest.size() >= 0.25 * fit.num_inliers) {
      const RobustEllipseResult other = FitEllipseRobust(rest, options.robust);
      const double area_ratio =
          other.ok() ? other.ellipse.a * other.ellipse.b / (fit.ellipse.a * fit.ellipse.b) : 0.0;
      if (other.ok() && other.num_inliers >= std::max(12.0, 0.3 * fit.num_inliers) &&
          area_ratio > 1.002 && area_ratio < 1.3 &&
          (other.ellipse.center() - fit.ellipse.center()).norm() < 0.1 * fit.ellipse.a) {
        RobustEllipseResult swapped = other;
        swapped.inlier.assign(ideal.size(), false);
        for (size_t k = 0; k < rest.size(); ++k) swapped.inlier[rest_index[k]] = other.inlier[k];
        fit = swapped;
      }
    }
  }
  m.timings.fit_ms = MsSince(t_fit);
  if (!fit.ok()) {
    m.status = GearMeasurementStatus::kEllipseFitFailed;
    m.message = "addendum ellipse fit failed: " + fit.message;
    return m;
  }
  // A ring placed far from the teeth (the coarse ellipse misled by an occluder merged with the
  // blob) misses corners: measure again with the ring on the fitted ellipse.
  if (!options.detector.tip_ellipse_hint) {
    EllipseParams fitted = fit.ellipse;
    const Eigen::Vector2d c = camera.DistortPixel(fitted.center());
    fitted.cx = c.x();
    fitted.cy = c.y();
    const EllipseParams& coarse = m.detection.coarse.tip;
    const double depth_px =
        (1.0 - gear.EffectiveRootDiameter() / gear.addendum_diameter_mm) * fitted.a;
    // A chamfered or rounded tip's land is placed along the tip ellipse's tangent (the coarse
    // one, in the first pass): once more along the fitted one.
    const bool tip_cut = gear.tip_chamfer_mm > 0.0 || gear.tip_round_mm > 0.0;
    if (tip_cut || (coarse.center() - fitted.center()).norm() > 0.25 * depth_px ||
        std::abs(coarse.a - fitted.a) > 0.25 * depth_px ||
        std::abs(coarse.b - fitted.b) > 0.25 * depth_px) {
      GearMeasurementOptions again = options;
      again.detector = det_options;
      again.detector.tip_ellipse_hint = fitted;
      GearMeasurement m2 = MeasureGearAtSampling(image, camera, gear, again, retries);
      m2.timings.total_ms = MsSince(t_start);
      if (m2.ok() || !m2.message.empty()) return m2;
    }
  }
  std::vector<Eigen::Vector2d> inliers;
  std::vector<const TipCorner*> used;
  for (size_t i = 0; i < ideal.size(); ++i) {
    if (fit.inlier[i]) {
      inliers.push_back(ideal[i]);
      used.push_back(&det.corners[corner_index[i]]);
      m.used_corners_px.push_back(distorted[i]);
    } else {
      m.rejected_corners_px.push_back(distorted[i]);
    }
  }
  m.corners_used = static_cast<int>(inliers.size());
  if (m.corners_used < options.min_inlier_fraction * m.corners_detected) {
    // The coarse ring can sit tens of pixels off when the silhouette mixes the near face, the
    // far face and an occluder: look once more in a ring four times as wide.
    // (Once: the wider ring's own measurement could ask for it again, and 16× the margin is no
    // ring of the tips; a bench frame with glints and 40 % hidden asked twice.)
    if (!options.detector.tip_ellipse_hint && !retries.ring_widened) {
      GearMeasurementOptions wider = options;
      wider.detector = det_options;
      wider.detector.ring_margin_pitch *= 4;
      wider.detector.tip_window_above *= 1.5;
      wider.detector.tip_window_below *= 1.5;
      Retries widened = retries;
      widened.ring_widened = true;
      GearMeasurement m2 = MeasureGearAtSampling(image, camera, gear, wider, widened);
      m2.timings.total_ms = MsSince(t_start);
      if (m2.ok()) return m2;
    }
    m.status = GearMeasurementStatus::kTooFewCorners;
    m.message = "only " + std::to_string(m.corners_used) + " of " +
                std::to_string(m.corners_detected) +
                " tooth-tip corners agree on one ellipse (not a single gear face?)";
    return m;
  }
  m.conic_ideal = fit.conic;
  m.ellipse_ideal = fit.ellipse;
  m.fit_rms_px = fit.rms_px;
  m.ellipse_center_px = camera.DistortPixel(fit.ellipse.center());

  // Pose, both candidates, covariance.
  const auto t_pose = std::chrono::steady_clock::now();
  const Eigen::Matrix3d K = camera.K();
  const double radius = gear.addendum_radius_mm();
  std::array<CirclePoseCovariance, 2> cov;
  if (options.compute_covariance) {
    const CirclePoseEstimate est = EstimateCirclePose(inliers, K, radius);
    m.pose = est.pose;
    cov = est.covariance;
    m.sigma_px = est.sigma_px;
  } else {
    m.pose = CirclePoseFromConic(fit.conic, K, radius);
    m.sigma_px = fit.rms_px;
  }
  if (!m.pose.ok()) {
    m.status = GearMeasurementStatus::kPoseFailed;
    m.message = "circle pose failed: " + m.pose.message;
    return m;
  }
  const double distance = m.pose.candidates[0].center_mm.norm();
  if (distance < options.min_distance_mm || distance > options.max_distance_mm) {
    m.status = GearMeasurementStatus::kSpecMismatch;
    m.message = "gear spec does not match the image: an addendum of " +
                Fmt(gear.addendum_diameter_mm) + " mm puts the gear " + Fmt(distance) +
                " mm from the camera, outside the plausible range [" +
                Fmt(options.min_distance_mm, 0) + ", " + Fmt(options.max_distance_mm, 0) +
                "] mm (wrong addendum_diameter_mm?)";
    return m;
  }

  // Which normal: a prior axis; else what the image shows — the boss hiding teeth, the far end
  // face, the root circle; else both are reported. The root circle comes last: it needs a second
  // corner pass (~10 ms on a full frame for a quarter of the ring, 40–60 ms when the whole ring
  // is needed), and from ~7° of tilt, where the occlusion cues decide for nothing, the near
  // face's root corners start to hide on the side the axis leans to.
  m.chosen = 0;
  m.ambiguous = !m.pose.fronto_parallel;
  m.disambiguation = m.pose.fronto_parallel ? "merged: fronto-parallel view" : "none";
  if (!m.pose.fronto_parallel && options.prior_normal) {
    const CandidateChoice c = ChooseByPriorNormal(m.pose, *options.prior_normal);
    if (!c.ambiguous) {
      m.chosen = c.index;
      m.ambiguous = false;
    }
    m.disambiguation = c.cue + ": " + c.reason;
  }
  const double px_per_tooth = 2 * kPi / gear.teeth;
  if (m.ambiguous && gear.boss_diameter_mm > 0 && gear.boss_height_mm > 0) {
    // Where the teeth are and whether a corner was found there, sampled around the ellipse.
    BossOcclusionCue cue;
    cue.rim_radius_mm = radius;
    cue.boss_radius_mm = 0.5 * gear.boss_diameter_mm;
    cue.boss_height_mm = gear.boss_height_mm;
    const CirclePose& p0 = m.pose.candidates[0];
    const Eigen::Vector3d e1 = p0.normal.unitOrthogonal(), e2 = p0.normal.cross(e1);
    const std::vector<double> phis = AnglesOnPlane(p0, K, inliers);
    for (int k = 0; k < gear.teeth; ++k) {
      const double phi = -kPi + (k + 0.5) * px_per_tooth;
      const Eigen::Vector3d X = p0.center_mm + radius * (std::cos(phi) * e1 + std::sin(phi) * e2);
      const Eigen::Vector3d x = K * X;
      cue.rim_points_ideal_px.push_back(x.head<2>() / x.z());
      bool seen = false;
      for (double f : phis) {
        double d = std::remainder(f - phi, 2 * kPi);
        if (std::abs(d) < 0.75 * px_per_tooth) {
          seen = true;
          break;
        }
      }
      cue.visible.push_back(seen);
    }
    const CandidateChoice c = ChooseByBossOcclusion(m.pose, K, cue);
    if (!c.ambiguous) {
      m.chosen = c.index;
      m.ambiguous = false;
      m.disambiguation = c.cue + ": " + c.reason;
    } else {
      // Keep why the earlier cues did not decide either.
      const std::string earlier = m.disambiguation == "none" ? "" : m.disambiguation + "; ";
      m.disambiguation = earlier + c.cue + ": " + c.reason;
    }
  }
  if (m.ambiguous && gear.face_width_mm > 0) {
    // Far-face cue: beyond ~atan(r/Z) of tilt the far end face sticks out of the silhouette on
    // the side the axis leans to, and its tip corners are among the rejected ones. They lie on
    // the image of the addendum circle moved by the face width along the true normal only.
    std::vector<Eigen::Vector2d> rejected_ideal;
    for (size_t i = 0; i < ideal.size(); ++i)
      if (!fit.inlier[i]) rejected_ideal.push_back(ideal[i]);
    if (rejected_ideal.size() >= 6) {
      std::array<double, 2> cost;
      std::array<int, 2> explained;
      for (int k = 0; k < 2; ++k) {
        const CirclePose& c = m.pose.candidates[k];
        const Conic far =
            ImageOfCircle3d(K, c.center_mm + gear.face_width_mm * c.normal, c.normal, radius);
        std::vector<double> d;
        explained[k] = 0;
        for (const auto& q : rejected_ideal) {
          d.push_back(SampsonDistance(far, q));
          explained[k] += d.back() < 0.5;
        }
        cost[k] = Median(d);
      }
      const int best = explained[0] >= explained[1] ? 0 : 1;
      if (explained[best] >= 6 && explained[best] >= 3 * explained[1 - best] + 3) {
        m.chosen = best;
        m.ambiguous = false;
        m.disambiguation = "far_face: " + std::to_string(explained[best]) +
                           " rejected corners lie on the far end face of candidate " +
                           std::to_string(best) + " vs " + std::to_string(explained[1 - best]) +
                           " of the other";
      }
    }
  }
  if (m.ambiguous && !m.pose.fronto_parallel && options.use_root_circle) {
    // The root circle: the flank–root corners of the same face, found in a ring at the root
    // placed by the measured addendum ellipse.
    const auto t_root = std::chrono::steady_clock::now();
    AddendumDetectorOptions root_options = det_options;
    root_options.corner_kind = GearCornerKind::kRoot;
    EllipseParams hint = fit.ellipse;
    const Eigen::Vector2d c = camera.DistortPixel(hint.center());
    hint.cx = c.x();
    hint.cy = c.y();
    root_options.tip_ellipse_hint = hint;
    root_options.gray_levels = det.coarse.levels;
    root_options.edge.arm_start_px = options.detector.edge.arm_start_px;
    // First a subset of the ring's sectors spread around the turn (the whole ring at 1/4 scale):
    // the cue needs a few dozen corners, not all of a large frame's ~230; the rest only when the
    // subset does not decide, with the subset's Canny thresholds so the union is one ring pass.
    root_options.max_sectors = options.root_max_sectors;
    root_options.max_arm_px = std::min(root_options.max_arm_px, options.root_max_arm_px);
    AddendumDetection root_det = DetectAddendumCorners(image, gear, root_options);
    const double root_radius = 0.5 * gear.EffectiveRootDiameter();
    std::vector<Eigen::Vector2d> root_distorted;
    auto choose = [&](const AddendumDetection& d) {
      std::vector<Eigen::Vector2d> root_ideal;
      root_distorted.clear();
      IdealCorners(camera, d.corners, &root_ideal, &root_distorted);
      return d.ok() ? ChooseByRootCircle(m.pose, K, root_ideal, root_radius, radius - root_radius,
                                         options.root_circle)
                    : RootCircleChoice{};
    };
    RootCircleChoice rc = choose(root_det);
    // A subset decides only with a wide margin (a quarter of the corners halve the separation);
    // a borderline one is left to the whole ring.
    const bool subset_decisive =
        !rc.choice.ambiguous &&
        rc.separation_sigma >= 4.0 * options.root_circle.min_separation_sigma;
    if (!subset_decisive && root_det.sectors_processed < root_det.sectors) {
      root_options.skipped_sectors_only = true;
      if (root_det.ring_pixels > 0) root_options.canny_thresholds = root_det.canny;
      const AddendumDetection rest = DetectAddendumCorners(image, gear, root_options);
      AppendRootDetection(rest, &root_det);
      rc = choose(root_det);
    }
    m.root_corners_px = root_distorted;
    m.root_corners_used = rc.num_points;
    if (!rc.choice.ambiguous) {
      m.chosen = rc.choice.index;
      m.ambiguous = false;
      m.root_diameter_mm = 2 * rc.radius_mm[m.chosen];
      m.disambiguation = "root_circle: " + rc.choice.reason;
    } else {
      const std::string earlier = m.disambiguation == "none" ? "" : m.disambiguation + "; ";
      m.disambiguation =
          earlier + "root_circle: " + (root_det.ok() ? rc.choice.reason : root_det.message);
    }
    m.timings.root_ms = MsSince(t_root);
    m.timings.root_detection = root_det.timings;
  }
  const CirclePose& chosen = m.pose.candidates[m.chosen];
  m.center_mm = chosen.center_mm;
  m.normal = chosen.normal;
  m.covariance = cov[m.chosen];
  m.center_px = camera.DistortPixel(chosen.center_px);

  // Integrity (gear_integrity.h): refuse what the frame does not support, widen σ where the
  // corners are not independent.
  {
    GearIntegrityInput in;
    in.gear = &gear;
    in.K = K;
    in.candidates.push_back(m.pose.candidates[m.chosen]);
    if (m.ambiguous) in.candidates.push_back(m.pose.candidates[1 - m.chosen]);
    in.used_ideal = inliers;
    std::vector<double> widths, contrasts, predicted;
    for (size_t i = 0; i < used.size(); ++i) {
      in.used_side.push_back(used[i]->side);
      in.used_residual_px.push_back(SignedEllipseResidual(fit.ellipse, inliers[i]));
      m.corner_residuals_px.push_back(in.used_residual_px.back());
      if (used[i]->edge_width_px > 0) widths.push_back(used[i]->edge_width_px);
      if (used[i]->edge_contrast > 0) contrasts.push_back(used[i]->edge_contrast);
      if (used[i]->predicted_sigma_px > 0) predicted.push_back(used[i]->predicted_sigma_px);
    }
    for (size_t i = 0; i < ideal.size(); ++i)
      if (!fit.inlier[i])
        in.rejected_residual_px.push_back(SignedEllipseResidual(fit.ellipse, ideal[i]));
    in.conic_ideal = fit.conic;
    in.ellipse_ideal = fit.ellipse;
    in.ellipse_outside_frame = OutsideFrameFraction(camera, fit.ellipse);
    in.blur_px = widths.empty() ? 0.0 : Median(widths);
    // The whole-tooth-tip model needs no part of the land clear of blur: no land limit then.
    in.tip_land_px = m.whole_tooth_tip_model ? 0.0 : det.scale.tip_land;
    in.blur_anisotropy_px =
        widths.size() >= 10 ? Quantile(widths, 0.9) - Quantile(widths, 0.1) : 0.0;
    m.blur_anisotropy_px = in.blur_anisotropy_px;
    in.edge_bands_from_blur = !m.whole_tooth_tip_model && det_options.edge.blur_sigmas > 0;
    in.whole_tooth_tip_model = m.whole_tooth_tip_model;
    in.anisotropic_blur_model = m.blur_anisotropic;
    in.smear_blur_model = m.blur_motion_length_px > 0;
    if (!m.blur_anisotropic) m.blur_major_px = m.blur_minor_px = in.blur_px;
    in.blur_major_px = m.blur_major_px;
    in.blur_minor_px = m.blur_minor_px;
    m.noise_dn = EstimateNoiseRaw(image, det.coarse.tip);
    in.contrast_to_noise = contrasts.empty() ? 1e3 : Median(contrasts) / m.noise_dn;
    in.residual_sigma_px = m.sigma_px;
    in.predicted_sigma_px = predicted.empty() ? 0.0 : Median(predicted);
    m.blur_px = in.blur_px;
    m.integrity = AssessGearIntegrity(in, options.integrity);
    m.teeth_coherence = m.integrity.teeth_coherence;
    m.strongest_teeth = m.integrity.strongest_teeth;
    // The spec's tip land sizes the edge fits' arms; where the corner pairs show another one (a
    // pressure angle or profile shift the spec does not give), measure again with the measured
    // land — once.
    const double psi = m.integrity.tip_half_angle_rad, spec_psi = gear.TipHalfAngle();
    // The arms follow the land they are given, so the measured land converges in a few rounds.
    const double used_psi =
        options.detector.tip_half_angle_rad ? *options.detector.tip_half_angle_rad : spec_psi;
    const int round = options.detector.tip_half_angle_rad ? retries.tip_land_rounds : 0;
    const double tolerance = round == 0 ? options.remeasure_tip_land_mismatch : 0.03;
    // Only a land measured at the right tooth count means anything.
    bool count_ok = false;
    for (const IntegrityCheck& c : m.integrity.checks)
      count_ok |= c.name == "teeth_count" && c.passed;
    if (round < 3 && psi > 0 && count_ok && std::abs(psi / used_psi - 1.0) > tolerance) {
      GearMeasurementOptions again = options;
      again.detector.tip_half_angle_rad = psi;
      Retries next = retries;
      next.tip_land_rounds = round + 1;
      GearMeasurement m2 = MeasureGearAtSampling(image, camera, gear, again, next);
      m2.timings.total_ms = MsSince(t_start);
      return m2;
    }
    if (!m.integrity.ok()) {
      m.refused_by = m.integrity.refused_by;
      m.status = GearMeasurementStatus::kRefused;
      m.message = m.integrity.message();
      return m;
    }
    if (options.compute_covariance) {
      const double s =
          std::hypot(m.sigma_px * m.integrity.sigma_inflation, m.integrity.model_sigma_px);
      const CirclePoseEstimate est = EstimateCirclePose(inliers, K, radius, s);
      if (est.ok()) {
        m.covariance = est.covariance[m.chosen];
        m.sigma_px = s;
      }
    }
  }
  m.timings.pose_ms = MsSince(t_pose);
  m.timings.total_ms = MsSince(t_start);
  m.status = GearMeasurementStatus::kOk;
  return m;
}

// The pixel map of a crop at (x0, y0) resampled `s` times (cv::resize's convention: pixel
// centres at integers in both): x' = s·(x − x0) + (s − 1)/2.
struct Resampling {
  double x0 = 0, y0 = 0, s = 1;
  Eigen::Vector2d ToFrame(const Eigen::Vector2d& q) const {
    return {(q.x() - 0.5 * (s - 1)) / s + x0, (q.y() - 0.5 * (s - 1)) / s + y0};
  }
  Eigen::Matrix3d FrameToCrop() const {
    Eigen::Matrix3d H;
    H << s, 0, -s * x0 + 0.5 * (s - 1), 0, s, -s * y0 + 0.5 * (s - 1), 0, 0, 1;
    return H;
  }
  // The same lens seen through the map: K scales and shifts, the distortion (in normalised
  // coordinates) is unchanged, so the resampled crop is exactly this camera's image.
  Camera CameraOfCrop(const Camera& camera, int width, int height) const {
    std::vector<double> p = camera.params();
    p[0] *= s;
    p[1] *= s;
    p[2] = s * (p[2] - x0) + 0.5 * (s - 1);
    p[3] = s * (p[3] - y0) + 0.5 * (s - 1);
    return Camera(camera.model(), width, height, p);
  }
};

EllipseParams EllipseToFrame(const Resampling& r, EllipseParams e) {
  const Eigen::Vector2d c = r.ToFrame(e.center());
  e.cx = c.x();
  e.cy = c.y();
  e.a /= r.s;
  e.b /= r.s;
  return e;
}

// Every pixel quantity of a measurement made on a resampled crop, in the frame's pixels; the
// 3-D results are the camera's and need nothing.
void MapMeasurementToFrame(const Resampling& r, GearMeasurement* m) {
  auto point = [&](Eigen::Vector2d* q) { *q = r.ToFrame(*q); };
  auto points = [&](std::vector<Eigen::Vector2d>* v) {
    for (Eigen::Vector2d& q : *v) point(&q);
  };
  point(&m->center_px);
  point(&m->ellipse_center_px);
  for (CirclePose& c : m->pose.candidates) point(&c.center_px);
  m->covariance.center_px_cov /= r.s * r.s;
  m->sigma_px /= r.s;
  if (!m->conic_ideal.isZero()) {
    const Eigen::Matrix3d H = r.FrameToCrop();
    m->conic_ideal = NormalizeConic(H.transpose() * m->conic_ideal * H);
  }
  m->ellipse_ideal = EllipseToFrame(r, m->ellipse_ideal);
  m->fit_rms_px /= r.s;
  points(&m->used_corners_px);
  points(&m->rejected_corners_px);
  points(&m->root_corners_px);
  for (double& d : m->corner_residuals_px) d /= r.s;
  m->blur_px /= r.s;
  m->blur_anisotropy_px /= r.s;
  m->blur_major_px /= r.s;
  m->blur_minor_px /= r.s;
  m->blur_motion_length_px /= r.s;
  m->integrity.model_sigma_px /= r.s;
  for (IntegrityCheck& c : m->integrity.checks) {
    if (c.name == "blur") {
      c.value /= r.s;
      c.limit /= r.s;
    }
  }
  AddendumDetection& d = m->detection;
  d.coarse.outline = EllipseToFrame(r, d.coarse.outline);
  d.coarse.tip = EllipseToFrame(r, d.coarse.tip);
  for (TipCorner& c : d.corners) {
    point(&c.position);
    point(&c.pixel);
    c.edge_width_px /= r.s;
    c.predicted_sigma_px /= r.s;
  }
  points(&d.other_css_corners);
  d.scale.pitch /= r.s;
  d.scale.tip_land /= r.s;
  d.scale.depth /= r.s;
}

}  // namespace

void GearMeasurementOptions::Validate() const {
  detector.Validate();
  robust.Validate();
  root_circle.Validate();
  integrity.Validate();
  tooth_tip.Validate();
  const OptionChecks check("gear measurement options");
  check.Require(min_corners >= 6, "min_corners must be at least 6 (a conic needs 5)");
  check.Within(min_inlier_fraction, 0.0, 1.0, "min_inlier_fraction");
  check.Require(
      min_distance_mm > 0.0 && max_distance_mm > min_distance_mm && std::isfinite(max_distance_mm),
      "min_distance_mm .. max_distance_mm must be a range of positive distances");
  check.Within(min_teeth_coherence_ratio, 0.0, 1.0, "min_teeth_coherence_ratio");
  check.Within(min_teeth_coherence, 0.0, 1.0, "min_teeth_coherence");
  check.Require(!prior_normal || (prior_normal->allFinite() && prior_normal->norm() > 0.0),
                "prior_normal must be a finite, non-zero vector");
  check.Require(root_max_sectors >= 0, "root_max_sectors must be >= 0 (0 = all)");
  check.Positive(root_max_arm_px, "root_max_arm_px");
  check.Within(min_tooth_pitch_px, 0.0, 1e4, "min_tooth_pitch_px");
  check.Within(max_resampling, 1.0, 16.0, "max_resampling");
  check.Within(min_blur_support_px, 0.0, 100.0, "min_blur_support_px");
  check.Within(edge_band_blur_sigmas, 0.0, 10.0, "edge_band_blur_sigmas");
  check.Within(min_land_per_band_start, 0.0, 100.0, "min_land_per_band_start");
  check.Within(min_wide_edge_width_px, 0.0, 100.0, "min_wide_edge_width_px");
  check.Within(remeasure_tip_land_mismatch, 0.0, 10.0, "remeasure_tip_land_mismatch");
}

GearMeasurement MeasureGear(const cv::Mat& image, const Camera& camera, const GearSpec& gear,
                            const GearMeasurementOptions& options) {
  const auto t_start = std::chrono::steady_clock::now();
  options.Validate();
  GearMeasurement m = MeasureGearAtSampling(image, camera, gear, options);
  // Teeth finer than min_tooth_pitch_px leave tip lands too short for the edge fits' arms: the
  // gear is measured again on its crop resampled (bicubic) until the pitch reaches it, with the
  // camera's pixel map resampled alike, and every pixel quantity mapped back.
  const CoarseGearLocation& coarse = m.detection.coarse;
  if (options.min_tooth_pitch_px <= 0 || options.detector.tip_ellipse_hint || !coarse.ok())
    return m;
  const double pitch = 2 * kPi * coarse.tip.b / gear.teeth;
  if (!(pitch > 0) || pitch >= options.min_tooth_pitch_px) return m;
  Resampling r;
  r.s = std::min(options.max_resampling, std::ceil(options.min_tooth_pitch_px / pitch));
  if (r.s < 2) return m;
  const double reach = coarse.tip.a * 1.05 + 16.0;
  const cv::Rect crop =
      cv::Rect(static_cast<int>(std::floor(coarse.tip.cx - reach)),
               static_cast<int>(std::floor(coarse.tip.cy - reach)),
               static_cast<int>(std::ceil(2 * reach)), static_cast<int>(std::ceil(2 * reach))) &
      cv::Rect(0, 0, image.cols, image.rows);
  // A quarter of a gigapixel of resampled crop (a 16-bit copy of 0.5 GB) is the most this
  // spends; beyond it the frame keeps its own sampling's result.
  constexpr double kMaxResampledPixels = 2.5e8;
  if (crop.empty() || static_cast<double>(crop.area()) * r.s * r.s > kMaxResampledPixels) return m;
  r.x0 = crop.x;
  r.y0 = crop.y;
  cv::Mat fine;
  cv::resize(image(crop), fine, cv::Size(), r.s, r.s, cv::INTER_CUBIC);
  // The corners' model error floor is in frame pixels (the blur and spread terms scale with the
  // resampled pixels by themselves), and grows with the resampling: the interpolated pixels are
  // not the edge model's camera pixels. s frame pixels × the floor, calibrated on
  // bench_gear_trust's 15 px pitch row (error/σ ≤ 2 there needs it; s alone left 3.4σ).
  GearMeasurementOptions fine_options = options;
  fine_options.integrity.model_sigma_px *= r.s * r.s;
  GearMeasurement resampled =
      MeasureGearAtSampling(fine, r.CameraOfCrop(camera, fine.cols, fine.rows), gear, fine_options);
  MapMeasurementToFrame(r, &resampled);
  resampled.resampling = static_cast<int>(r.s);
  resampled.timings.total_ms = MsSince(t_start);
  return resampled;
}

Eigen::Vector3d NaiveEllipseCenterMm(const GearMeasurement& m, const Camera& camera) {
  const CirclePose& p = m.pose.candidates[m.chosen];
  return OnPlane(p, camera.K().inverse(), m.ellipse_ideal.center());
}

}  // namespace circlemetry
