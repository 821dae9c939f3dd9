#include "circlemetry/metrology/addendum_detector.h"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <cstdio>
#include <cstring>

#include "circlemetry/core/errors.h"
#include "circlemetry/core/gray_levels.h"
#include "circlemetry/core/robust_statistics.h"
#include "circlemetry/core/math_constants.h"
#include "circlemetry/core/parallel.h"
#include "circlemetry/core/timing.h"
#include "circlemetry/metrology/robust_ellipse.h"

namespace circlemetry {
namespace {

// The decimated frame: each output pixel is the mean of the 2×2 pixels at the centre of its D×D
// block (the single centre pixel for odd D), so it sits exactly where a box average would,
// u_full = (u_small + 0.5)·D − 0.5, while reading a quarter of the rows. Blob finding needs no
// more: the silhouette has a contrast of hundreds of grey levels against a few of noise. A 16-bit
// frame is reduced in raw values first, so the data's real range (gray_levels.h) sets the 8-bit
// working scale.
template <typename T>
cv::Mat DecimateRaw(const cv::Mat& image, int D, int threads, int out_type) {
  const int w = image.cols / D, h = image.rows / D;
  cv::Mat small(h, w, out_type);
  const int c0 = D % 2 ? D / 2 : D / 2 - 1, c1 = D / 2;
  ParallelFor(0, h / 64 + 1, [&](int chunk) {
    for (int y = chunk * 64; y < std::min(h, (chunk + 1) * 64); ++y) {
      T* out = small.ptr<T>(y);
      const T* r0 = image.ptr<T>(y * D + c0);
      const T* r1 = image.ptr<T>(y * D + c1);
      for (int x = 0; x < w; ++x) {
        const int xa = x * D + c0, xb = x * D + c1;
        out[x] = static_cast<T>((r0[xa] + r0[xb] + r1[xa] + r1[xb] + 2) / 4);
      }
    }
  }, threads);
  return small;
}

cv::Mat Decimate(const cv::Mat& image, int D, int threads, GrayLevels* levels) {
  if (image.depth() != CV_16U) {
    *levels = GrayLevelsFromMax(8, 255);
    return DecimateRaw<uchar>(image, D, threads, CV_8UC1);
  }
  const cv::Mat raw = DecimateRaw<uint16_t>(image, D, threads, CV_16UC1);
  double lo = 0, hi = 0;
  cv::minMaxLoc(raw, &lo, &hi);
  *levels = GrayLevelsFromMax(16, hi);
  cv::Mat small;
  raw.convertTo(small, CV_8U, levels->to8());
  return small;
}

int DecimationFactor(const cv::Mat& image, const AddendumDetectorOptions& options) {
  if (options.decimation > 0) return options.decimation;
  return std::clamp(static_cast<int>(std::lround(std::min(image.cols, image.rows) / 450.0)), 1, 16);
}

EllipseParams FromRotatedRect(const cv::RotatedRect& r) {
  EllipseParams e;
  e.cx = r.center.x;
  e.cy = r.center.y;
  double w = 0.5 * r.size.width, h = 0.5 * r.size.height;
  double angle = r.angle * kPi / 180.0;
  if (w < h) {
    std::swap(w, h);
    angle += 0.5 * kPi;
  }
  while (angle > 0.5 * kPi) angle -= kPi;
  while (angle <= -0.5 * kPi) angle += kPi;
  e.a = w;
  e.b = h;
  e.angle_rad = angle;
  return e;
}

EllipseParams Scaled(const EllipseParams& e, double s) {
  EllipseParams out = e;
  out.a *= s;
  out.b *= s;
  return out;
}

// Direction from chain sample i along the chain (dir = ±1), mean of unit vectors to samples
// 2..len away; zero if the chain ends first.
Eigen::Vector2d ChainArm(const EdgeChain& c, int i, int dir, int len) {
  const int n = static_cast<int>(c.points.size());
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  for (int s = 2; s <= len; ++s) {
    int j = i + dir * s;
    if (c.closed) j = ((j % n) + n) % n;
    else if (j < 0 || j >= n) break;
    const Eigen::Vector2d d = c.points[j] - c.points[i];
    if (d.norm() > 1e-9) sum += d.normalized();
  }
  return sum.norm() > 1e-12 ? Eigen::Vector2d(sum.normalized()) : Eigen::Vector2d::Zero();
}

// Direction of the chain leaving sample i (dir = ±1): principal axis of the samples from
// `skip` to `len` steps away (past the blur-rounded vertex), oriented away from i.
struct ArmLine {
  Eigen::Vector2d direction = Eigen::Vector2d::Zero();  // zero when too few samples
  Eigen::Vector2d point = Eigen::Vector2d::Zero();      // a point on the line (sample mean)
};
ArmLine ChainArmLine(const EdgeChain& c, int i, int dir, int skip, int len) {
  const int n = static_cast<int>(c.points.size());
  std::vector<Eigen::Vector2d> pts;
  for (int s = skip; s <= len; ++s) {
    int j = i + dir * s;
    if (c.closed) j = ((j % n) + n) % n;
    else if (j < 0 || j >= n) break;
    pts.push_back(c.points[j] - c.points[i]);
  }
  if (pts.size() < 3) return {};
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& p : pts) mean += p;
  mean /= pts.size();
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const auto& p : pts) cov += (p - mean) * (p - mean).transpose();
  const double tr = cov.trace(), det = cov.determinant();
  const double l1 = 0.5 * tr + std::sqrt(std::max(0.0, 0.25 * tr * tr - det));
  Eigen::Vector2d axis = std::abs(cov(0, 1)) > 1e-12 ? Eigen::Vector2d(cov(0, 1), l1 - cov(0, 0))
                         : (cov(0, 0) >= cov(1, 1) ? Eigen::Vector2d(1, 0) : Eigen::Vector2d(0, 1));
  axis.normalize();
  if (axis.dot(mean) < 0) axis = -axis;
  return {axis, mean + c.points[i]};
}

// Intersection of two lines (point + direction); false when nearly parallel.
bool IntersectLines(const ArmLine& a, const ArmLine& b, Eigen::Vector2d* x) {
  Eigen::Matrix2d A;
  A.col(0) = a.direction;
  A.col(1) = -b.direction;
  if (std::abs(A.determinant()) < 0.2) return false;
  const Eigen::Vector2d st = A.inverse() * (b.point - a.point);
  *x = a.point + st(0) * a.direction;
  return true;
}

// Sample of the chain `steps` away (clamped for open chains).
const Eigen::Vector2d& ChainAt(const EdgeChain& c, int i) {
  const int n = static_cast<int>(c.points.size());
  if (c.closed) return c.points[((i % n) + n) % n];
  return c.points[std::clamp(i, 0, n - 1)];
}

bool AngleInRange(double theta, double begin, double end) {
  // [begin, end) on the circle, end − begin ≤ 2π.
  double d = std::fmod(theta - begin, 2 * kPi);
  if (d < 0) d += 2 * kPi;
  return d < end - begin;
}

struct Sector {
  double theta_begin = 0, theta_end = 0;  // own range
  cv::Rect rect;
  cv::Mat gray8, dx, dy, mask;
  GradientHistogram histogram;
  std::vector<TipCorner> corners;
  std::vector<Eigen::Vector2d> others;
  int refine_failures = 0;
  long long ring_pixels = 0;
  double sobel_ms = 0, canny_ms = 0, chains_ms = 0, css_ms = 0, subpixel_ms = 0;
};

}  // namespace

ToothScalePx ToothScaleAt(const GearSpec& gear, double tip_semi_major_px) {
  ToothScalePx s;
  s.pitch = 2 * kPi * tip_semi_major_px / gear.teeth;
  s.tip_land = 2.0 * gear.TipHalfAngle() * tip_semi_major_px;
  s.depth = (1.0 - gear.EffectiveRootDiameter() / gear.addendum_diameter_mm) * tip_semi_major_px;
  return s;
}

std::string ToString(SubpixelMethod m) {
  switch (m) {
    case SubpixelMethod::kNone: return "none";
    case SubpixelMethod::kQuadratic: return "quadratic";
    case SubpixelMethod::kEdgeIntersection: return "edge";
  }
  return "?";
}

SubpixelMethod SubpixelMethodFromString(const std::string& s) {
  if (s == "none") return SubpixelMethod::kNone;
  if (s == "quadratic") return SubpixelMethod::kQuadratic;
  if (s == "edge") return SubpixelMethod::kEdgeIntersection;
  throw InputError("sub-pixel method '" + s + "': expected none, quadratic or edge");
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
// The rest of the coarse search for one polarity of the Otsu split (`fg`: the part's pixels).
CoarseGearLocation LocateWithPolarity(const cv::Mat& image, const cv::Mat& small, int D,
                                      const cv::Mat& fg, bool dark_gear, const GearSpec& gear,
                                      const GrayLevels& levels);

// The part's pixels without structures thinner than 2·radius (small pixels) that join it to
// something else: a dark surround or frame that an occluder or fixture connects to the gear makes
// them one blob whose outline is the surround's. The opened mask keeps the gear's body and drops
// the band; the teeth the opening also removed come back from `fg` within reach of the body.
cv::Mat WithoutThinBridges(const cv::Mat& fg, int radius, double tooth_depth_small) {
  const cv::Mat open_kernel =
      cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1));
  cv::Mat body;
  cv::morphologyEx(fg, body, cv::MORPH_OPEN, open_kernel);
  const int reach = radius + static_cast<int>(std::ceil(tooth_depth_small)) + 2;
  const cv::Mat reach_kernel =
      cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * reach + 1, 2 * reach + 1));
  cv::Mat near_body;
  cv::dilate(body, near_body, reach_kernel);
  return fg & near_body;
}
}  // namespace

CoarseGearLocation LocateGearCoarse(const cv::Mat& image, const GearSpec& gear,
                                    const AddendumDetectorOptions& options) {
  if (image.empty()) throw InputError("gear frame: empty image");
  if (image.type() != CV_8UC1 && image.type() != CV_16UC1)
    throw InputError("gear frame: expected an 8- or 16-bit single-channel image");
  CoarseGearLocation loc;
  const int D = DecimationFactor(image, options);
  cv::Mat small = Decimate(image, D, options.threads, &loc.levels);
  if (small.cols < 16 || small.rows < 16) {
    loc.reason = "frame too small for the coarse search";
    return loc;
  }
  double minv, maxv;
  cv::minMaxLoc(small, &minv, &maxv);
  if (maxv - minv < 20) {
    loc.reason = "no gear found: the frame has no contrast (grey-level range " +
                 std::to_string(static_cast<int>(maxv - minv)) + ")";
    return loc;
  }
  cv::Mat dark;
  cv::threshold(small, dark, 0, 255, cv::THRESH_BINARY_INV | cv::THRESH_OTSU);
  // The background is the polarity that owns most of the frame border; the gear is the largest
  // blob of the other polarity (it may touch the border through an occluder or fixture).
  auto border_count = [](const cv::Mat& bin) {
    return cv::countNonZero(bin.row(0)) + cv::countNonZero(bin.row(bin.rows - 1)) +
           cv::countNonZero(bin.col(0)) + cv::countNonZero(bin.col(bin.cols - 1));
  };
  const cv::Mat bright = 255 - dark;
  // The border only suggests the polarity (a dark surround or fixture can own it): the toothed
  // outline decides. The suggested polarity is tried first, the other one when it finds no gear.
  const bool border_says_dark = border_count(dark) <= border_count(bright);
  CoarseGearLocation first;
  for (const bool dark_gear : {border_says_dark, !border_says_dark}) {
    CoarseGearLocation attempt = LocateWithPolarity(image, small, D, dark_gear ? dark : bright,
                                                    dark_gear, gear, loc.levels);
    if (attempt.ok) return attempt;
    if (dark_gear == border_says_dark) first = attempt;
  }
  // No gear in either polarity as thresholded: the part may be joined to a surround or frame of
  // its own polarity (through an occluder or fixture). Thin bridges are cut at growing widths,
  // up to a tenth of the frame; a clean frame never gets here.
  const double spec_depth_rho =
      1.0 - gear.EffectiveRootDiameter() / gear.addendum_diameter_mm;
  for (int radius = 2; radius <= std::max(small.cols, small.rows) / 20; radius *= 2) {
    for (const bool dark_gear : {border_says_dark, !border_says_dark}) {
      const cv::Mat& fg = dark_gear ? dark : bright;
      // The body's size bounds the tooth depth: the ellipse of the opened blob is not known
      // yet, so the depth is taken at the largest gear that fits the frame.
      const double depth_small = spec_depth_rho * 0.5 * std::max(small.cols, small.rows);
      CoarseGearLocation attempt =
          LocateWithPolarity(image, small, D, WithoutThinBridges(fg, radius, depth_small),
                             dark_gear, gear, loc.levels);
      if (attempt.ok) return attempt;
    }
  }
  return first;
}

namespace {

CoarseGearLocation LocateWithPolarity(const cv::Mat& image, const cv::Mat& small, int D,
                                      const cv::Mat& fg, bool dark_gear, const GearSpec& gear,
                                      const GrayLevels& levels) {
  CoarseGearLocation loc;
  loc.levels = levels;
  loc.dark_gear = dark_gear;
  cv::Mat best_mask;
  int best_area = 0;
  {
    cv::Mat labels, stats, centroids;
    const int n = cv::connectedComponentsWithStats(fg, labels, stats, centroids, 8, CV_32S);
    int best_label = -1;
    for (int k = 1; k < n; ++k) {
      const int area = stats.at<int>(k, cv::CC_STAT_AREA);
      // A blob spanning the whole frame is a surround or the background, not a part in it.
      const bool spans_frame = stats.at<int>(k, cv::CC_STAT_WIDTH) >= fg.cols - 1 &&
                               stats.at<int>(k, cv::CC_STAT_HEIGHT) >= fg.rows - 1;
      if (area > best_area && !spans_frame) {
        best_area = area;
        best_label = k;
      }
    }
    if (best_label > 0) best_mask = labels == best_label;
  }
  if (best_area < 200) {
    loc.reason = "no gear found: no blob in the frame (largest " + std::to_string(best_area) +
                 " px at 1/" + std::to_string(D) + " scale)";
    return loc;
  }
  loc.blob_area_px = best_area;
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(best_mask, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  size_t longest = 0;
  for (size_t k = 1; k < contours.size(); ++k)
    if (contours[k].size() > contours[longest].size()) longest = k;
  if (contours.empty() || contours[longest].size() < 20) {
    loc.reason = "no gear found: blob outline too short";
    return loc;
  }
  std::vector<cv::Point2f> full;
  full.reserve(contours[longest].size());
  for (const auto& p : contours[longest]) {
    // Outline pixels on the frame border are the frame's, not the gear's.
    if (p.x == 0 || p.y == 0 || p.x == small.cols - 1 || p.y == small.rows - 1) continue;
    full.emplace_back((p.x + 0.5f) * D - 0.5f, (p.y + 0.5f) * D - 0.5f);
  }
  if (full.size() < 20) {
    loc.reason = "no gear found: blob outline too short";
    return loc;
  }
  // Robust outline ellipse: refit on the outline points whose elliptical radius is within the
  // tooth band around the median, so an occluder or fixture merged with the blob drops out.
  const double spec_root_ratio = gear.EffectiveRootDiameter() / gear.addendum_diameter_mm;
  // Outline points farther than `band` (in ρ) from the median are not the gear's: the whole
  // tooth depth plus some slack around the median normally; half of it (the teeth are centred on
  // the median) once an occluder is suspected.
  double band = (1.0 - spec_root_ratio) + 0.015;
  std::vector<double> rhos;
  auto band_refit = [&](std::vector<cv::Point2f> kept) {
    for (int round = 0; round < 5; ++round) {
      if (kept.size() < 20) break;
      loc.outline = FromRotatedRect(cv::fitEllipse(kept));
      if (!(loc.outline.b > 0) || loc.outline.b / loc.outline.a < 0.2) break;
      rhos.clear();
      for (const auto& p : full) {
        double rho, theta;
        EllipticalCoordinates(loc.outline, Eigen::Vector2d(p.x, p.y), &rho, &theta);
        rhos.push_back(rho);
      }
      const double med = Quantile(rhos, 0.5);
      std::vector<cv::Point2f> next;
      for (size_t i = 0; i < full.size(); ++i)
        if (std::abs(rhos[i] - med) <= band) next.push_back(full[i]);
      if (next.size() == kept.size()) break;
      kept.swap(next);
    }
    return kept;
  };
  std::vector<cv::Point2f> kept = band_refit(full);
  const size_t outline_size = full.size();
  {
    // Teeth, not smooth edges: along the toothed part of the outline the elliptical radius swings
    // by about the tooth depth within every tooth pitch; along an occluder's or fixture's edge
    // merged with the blob it does not. Such a smooth arc just outside the tips can sit inside
    // the band around a compromise ellipse and pull it tens of pixels off, so it is dropped
    // before fitting. The swing is local, so the rough ellipse is good enough to measure it.
    const int n = static_cast<int>(full.size());
    const double depth_rho = 1.0 - spec_root_ratio;
    const int half_window = std::max(
        2, static_cast<int>(std::ceil(2 * kPi * loc.outline.a / gear.teeth / D)));
    std::vector<double> rho(n);
    for (int i = 0; i < n; ++i) {
      double theta;
      EllipticalCoordinates(loc.outline, Eigen::Vector2d(full[i].x, full[i].y), &rho[i], &theta);
    }
    std::vector<cv::Point2f> toothed;
    for (int i = 0; i < n; ++i) {
      double lo = rho[i], hi = rho[i];
      for (int k = -half_window; k <= half_window; ++k) {
        const double r = rho[((i + k) % n + n) % n];
        lo = std::min(lo, r);
        hi = std::max(hi, r);
      }
      if (hi - lo >= 0.5 * depth_rho) toothed.push_back(full[i]);
    }
    // Only when a real part of the outline is smooth (a clean gear's outline is toothed all
    // around) and enough teeth remain.
    if (toothed.size() < 0.9 * full.size() && toothed.size() >= 0.3 * full.size() &&
        toothed.size() >= 20) {
      full.swap(toothed);
      kept = band_refit(full);
    }
  }
  if (kept.size() < 0.85 * full.size()) {
    band = 0.5 * (1.0 - spec_root_ratio) + 0.01;
    // Much of the outline is not the gear's (an occluder or fixture merged with the blob): start
    // again from a least-median ellipse of a subsample of the outline.
    std::vector<Eigen::Vector2d> sub;
    const size_t step = std::max<size_t>(1, full.size() / 400);
    for (size_t i = 0; i < full.size(); i += step) sub.emplace_back(full[i].x, full[i].y);
    RobustEllipseOptions ro;
    ro.outlier_k = 3.0;
    const RobustEllipseResult r = FitEllipseRobust(sub, ro);
    if (r.ok) {
      std::vector<cv::Point2f> seed;
      for (size_t i = 0; i < sub.size(); ++i)
        if (r.inlier[i])
          seed.emplace_back(static_cast<float>(sub[i].x()), static_cast<float>(sub[i].y()));
      // Seed the band refit with the full-resolution outline points near the robust ellipse.
      EllipseParams e = r.ellipse;
      std::vector<cv::Point2f> near;
      for (const auto& p : full) {
        double rho, theta;
        EllipticalCoordinates(e, Eigen::Vector2d(p.x, p.y), &rho, &theta);
        if (std::abs(rho - 1.0) <= band) near.push_back(p);
      }
      std::vector<cv::Point2f> kept2 = band_refit(near.size() >= 20 ? near : seed);
      if (kept2.size() > kept.size()) kept.swap(kept2);
      else loc.outline = FromRotatedRect(cv::fitEllipse(kept));
    }
  }
  // Boundary pixel centres sit half a (small) pixel inside the blob edge.
  loc.outline.a += 0.5 * D;
  loc.outline.b += 0.5 * D;
  if (!(loc.outline.b > 0) || loc.outline.b / loc.outline.a < 0.2 || kept.size() < 20) {
    loc.reason = "no gear found: the blob is not elliptical";
    return loc;
  }
  rhos.clear();
  for (const auto& p : kept) {
    double rho, theta;
    EllipticalCoordinates(loc.outline, Eigen::Vector2d(p.x, p.y), &rho, &theta);
    rhos.push_back(rho);
  }
  const double rho_tip = Quantile(rhos, 0.95) + 0.5 * D / loc.outline.a;
  const double rho_root = Quantile(rhos, 0.05) + 0.5 * D / loc.outline.a;
  loc.tip = Scaled(loc.outline, rho_tip);
  loc.root_ratio = rho_root / rho_tip;
  // Kept outline coverage: a gear's outline runs all around (minus occlusions); a blob of
  // another shape leaves few points in the band.
  if (kept.size() < 0.4 * outline_size) {
    loc.reason = "no gear found: the largest blob is not gear-shaped";
    return loc;
  }
  for (double t = 0; t < 2 * kPi; t += kPi / 90) {
    const Eigen::Vector2d p = EllipsePoint(loc.tip, 1.0, t);
    if (p.x() < 2 || p.y() < 2 || p.x() > image.cols - 3 || p.y() > image.rows - 3)
      loc.touches_border = true;
  }
  loc.ok = true;
  return loc;
}

}  // namespace

AddendumDetection DetectAddendumCorners(const cv::Mat& image, const GearSpec& gear,
                                        const AddendumDetectorOptions& options) {
  const auto t_start = std::chrono::steady_clock::now();
  AddendumDetection det;
  if (options.tip_ellipse_hint) {
    if (image.empty() || (image.type() != CV_8UC1 && image.type() != CV_16UC1))
      throw InputError("gear frame: expected a non-empty 8- or 16-bit single-channel image");
    det.coarse.ok = true;
    det.coarse.tip = det.coarse.outline = *options.tip_ellipse_hint;
    det.coarse.root_ratio = gear.EffectiveRootDiameter() / gear.addendum_diameter_mm;
    det.coarse.levels = options.gray_levels ? *options.gray_levels : MeasureGrayLevels(image);
  } else {
    det.coarse = LocateGearCoarse(image, gear, options);
  }
  det.timings.coarse_ms = MsSince(t_start);
  if (!det.coarse.ok) {
    det.reason = det.coarse.reason;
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
  if (depth_px_measured > 3.0 * DecimationFactor(image, options) &&
      (measured_depth > 2.5 * depth_rho || measured_depth < 0.4 * depth_rho)) {
    det.reason = "gear spec does not match the image: tooth depth is " +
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
  const double rho_in = root ? spec_root_ratio - margin_rho
                             : 1.0 - options.ring_inner_depth * depth_rho - margin_rho;
  const double rho_out = root ? spec_root_ratio + options.ring_inner_depth * depth_rho + margin_rho
                              : 1.0 + margin_rho + 0.5 * DecimationFactor(image, options) / tip.b;

  // Sectors of the ring with overlap, each with the bounding box of its extended arc.
  const double circumference = 2 * kPi * std::sqrt(0.5 * (tip.a * tip.a + tip.b * tip.b));
  const int n_sectors = std::clamp(
      static_cast<int>(std::ceil(circumference / options.sector_length_px)), 4, 1024);
  const double overlap = options.sector_overlap_px / tip.b;
  std::vector<Sector> sectors(n_sectors);
  const cv::Rect frame(0, 0, image.cols, image.rows);
  for (int k = 0; k < n_sectors; ++k) {
    Sector& s = sectors[k];
    s.theta_begin = -kPi + 2 * kPi * k / n_sectors;
    s.theta_end = -kPi + 2 * kPi * (k + 1) / n_sectors;
    double x0 = 1e30, y0 = 1e30, x1 = -1e30, y1 = -1e30;
    const int steps = 24;
    for (int i = 0; i <= steps; ++i) {
      const double t =
          s.theta_begin - overlap + (s.theta_end - s.theta_begin + 2 * overlap) * i / steps;
      for (double rho : {rho_in, rho_out}) {
        const Eigen::Vector2d p = EllipsePoint(tip, rho, t);
        x0 = std::min(x0, p.x());
        y0 = std::min(y0, p.y());
        x1 = std::max(x1, p.x());
        y1 = std::max(y1, p.y());
      }
    }
    const cv::Rect r(static_cast<int>(std::floor(x0)) - 3, static_cast<int>(std::floor(y0)) - 3,
                     static_cast<int>(std::ceil(x1 - x0)) + 7,
                     static_cast<int>(std::ceil(y1 - y0)) + 7);
    s.rect = r & frame;
  }
  det.sectors = n_sectors;
  // The subset: every stride-th sector; an empty rect marks a sector that is not processed.
  const int stride = options.max_sectors > 0
                         ? std::max(1, (n_sectors + options.max_sectors - 1) / options.max_sectors)
                         : 1;
  if (stride > 1 || options.skipped_sectors_only) {
    for (int k = 0; k < n_sectors; ++k)
      if ((k % stride == 0) == options.skipped_sectors_only) sectors[k].rect = cv::Rect();
  }
  for (const Sector& s : sectors) det.sectors_processed += !s.rect.empty();

  // Pass 1: gradients and the ring's gradient histogram.
  const auto t_grad = std::chrono::steady_clock::now();
  const double ca = std::cos(tip.angle_rad), sa = std::sin(tip.angle_rad);
  // Quadratic form of ρ²: (x', y') = rotation(p − c); ρ² = x'²/a² + y'²/b².
  const double qa = ca * ca / (tip.a * tip.a) + sa * sa / (tip.b * tip.b);
  const double qb = ca * sa * (1 / (tip.a * tip.a) - 1 / (tip.b * tip.b));
  const double qc = sa * sa / (tip.a * tip.a) + ca * ca / (tip.b * tip.b);
  const double rin2 = rho_in * rho_in, rout2 = rho_out * rho_out;
  ParallelFor(0, n_sectors, [&](int k) {
    Sector& s = sectors[k];
    if (s.rect.width < 8 || s.rect.height < 8) return;
    const auto t_sector = std::chrono::steady_clock::now();
    const cv::Mat roi = image(s.rect);
    s.gray8 = ToWorking8(roi, coarse.levels);
    // Both 3×3 Sobel derivatives in one pass (what cv::Canny would compute itself).
    cv::spatialGradient(s.gray8, s.dx, s.dy, 3, cv::BORDER_REPLICATE);
    // Ring mask row by row: ρ²(x) is a quadratic in x, so each row is at most two spans.
    s.mask = cv::Mat::zeros(s.rect.size(), CV_8UC1);
    for (int y = 0; y < s.rect.height; ++y) {
      uchar* m = s.mask.ptr<uchar>(y);
      const double dy = s.rect.y + y - tip.cy;
      // qa·dx² + 2·qb·dy·dx + qc·dy² = r²  →  dx = (−qb·dy ± √((qb·dy)² − qa(qc·dy² − r²)))/qa
      auto span = [&](double r2, double* lo, double* hi) {
        const double disc = (qb * dy) * (qb * dy) - qa * (qc * dy * dy - r2);
        if (disc < 0) return false;
        const double sq = std::sqrt(disc);
        *lo = (-qb * dy - sq) / qa + tip.cx - s.rect.x;
        *hi = (-qb * dy + sq) / qa + tip.cx - s.rect.x;
        return true;
      };
      double olo, ohi, ilo, ihi;
      if (!span(rout2, &olo, &ohi)) continue;
      auto fill = [&](double a, double b) {
        const int x0 = std::max(0, static_cast<int>(std::ceil(a)));
        const int x1 = std::min(s.rect.width - 1, static_cast<int>(std::floor(b)));
        if (x1 >= x0) std::memset(m + x0, 255, x1 - x0 + 1);
      };
      if (span(rin2, &ilo, &ihi)) {
        fill(olo, ilo);
        fill(ihi, ohi);
      } else {
        fill(olo, ohi);
      }
    }
    s.ring_pixels = cv::countNonZero(s.mask);
    if (!options.canny_thresholds) s.histogram.Add(s.dx, s.dy, s.mask);
    s.sobel_ms = MsSince(t_sector);
  }, options.threads);
  GradientHistogram histogram;
  for (auto& s : sectors) {
    histogram.Merge(s.histogram);
    det.ring_pixels += s.ring_pixels;
  }
  det.canny = options.canny_thresholds ? *options.canny_thresholds
                                        : histogram.OtsuThresholds(options.canny_low_ratio);
  det.timings.gradient_ms = MsSince(t_grad);
  if (det.ring_pixels == 0) {
    det.reason = "the ring around the gear lies outside the frame";
    return det;
  }

  // Pass 2: edges, chains, CSS corners, tip-corner selection and sub-pixel refinement.
  const auto t_corners = std::chrono::steady_clock::now();
  // Arm lengths for the edge fits: the tip land up to where the band would reach the other
  // corner's flank (both corners of a tooth fit it, each from its own end; the far start is
  // computed per corner from the arm angle), and the upper part of the flank, above the root
  // fillet.
  // For root corners the "land" is the root land between two teeth, arc length at the root.
  const double tip_land_px =
      root ? (2 * kPi / gear.teeth - 2.0 * gear.ToothHalfAngleAt(0.5 * gear.EffectiveRootDiameter())) *
                 spec_root_ratio * tip.a
           : scale.tip_land;
  // The chain line that gives the tip land's direction stays on this corner's half of the land
  // (the chain is blur-rounded near the other corner), but spans at least 3 samples past the 4
  // skipped at the vertex.
  const double chain_tip_arm_px =
      std::min(options.max_arm_px, std::max(0.5 * tip_land_px - 1.0, 7.0));
  const double flank_arm_px = std::min(options.max_arm_px, 0.45 * depth_px);
  // Chain-based sizes: the smoothing and the chord / arm probes must stay within one tip land
  // so that its two corners are not merged; ceilings from the options (reached at large scales).
  CssOptions css_options = options.css;
  css_options.sigma_high = std::min(css_options.sigma_high, std::max(1.0, tip_land_px / 3.5));
  css_options.sigma_low = std::min(css_options.sigma_low, std::max(0.5, tip_land_px / 10.0));
  EdgeTraceOptions trace = options.trace;
  trace.min_length = std::min(trace.min_length, std::max(8, static_cast<int>(0.5 * scale.pitch)));
  const int chord_samples = std::clamp(static_cast<int>(tip_land_px / 2.5), 2, 4);
  const int probe_samples = std::clamp(static_cast<int>(0.7 * tip_land_px), 4, 8);
  // Grey-level thresholds of the edge fit are in 8-bit working levels; the fit reads raw values.
  EdgeIntersectionOptions edge_options = options.edge;
  edge_options.min_contrast /= coarse.levels.to8();
  // A tip chamfer or round (from the spec) replaces the sharp corner: both arms are fitted beyond
  // it, so their intersection is still the virtual sharp corner on the addendum circle. A
  // chamfer ends at its leg; a round's tangent points lie 1.5 r from that corner (the tooth's ~67°
  // tip angle), but the arc stays within (1.5 r − s)²/2r of the land, a third of a pixel one
  // pixel before, so r plus the blur's support (and half a pixel) is the start. Where that
  // leaves less than two minimum arm lengths of land, a free fit of the land's direction was
  // measured to tilt (bench_gear_trust's chamfered row): the land is then placed by its offset
  // alone, along the tip ellipse's tangent, from the start without the half pixel. Where even
  // that leaves no land (a large round at a small scale), the arms start at their default
  // distance and the round's small pull on the corner is accepted.
  const double tip_cut_px =
      root ? 0.0
           : std::max(gear.tip_chamfer_mm, gear.tip_round_mm) * tip.a /
                 gear.addendum_radius_mm();
  const double cut_start = tip_cut_px + edge_options.blur_support_px;
  const bool free_land_beyond_cut =
      tip_cut_px > 0.0 &&
      tip_land_px - 2.0 * (cut_start + 0.5) >= 2.0 * edge_options.min_arm_length_px;
  const bool known_land_beyond_cut =
      tip_cut_px > 0.0 && !free_land_beyond_cut &&
      tip_land_px - 2.0 * cut_start >= edge_options.min_known_direction_arm_px;
  if (free_land_beyond_cut)
    edge_options.arm_start_px = std::max(edge_options.arm_start_px, cut_start + 0.5);
  if (known_land_beyond_cut)
    edge_options.arm_start_px = std::max(edge_options.arm_start_px, cut_start);
  const double rho_lo = root ? spec_root_ratio - options.tip_window_above * depth_rho
                             : 1.0 - options.tip_window_below * depth_rho;
  const double rho_hi = root ? spec_root_ratio + options.tip_window_below * depth_rho
                             : 1.0 + options.tip_window_above * depth_rho +
                                   0.5 * DecimationFactor(image, options) / tip.b;
  ParallelFor(0, n_sectors, [&](int k) {
    Sector& s = sectors[k];
    if (s.mask.empty()) return;
    auto t_stage = std::chrono::steady_clock::now();
    cv::Mat edges;
    cv::Canny(s.dx, s.dy, edges, det.canny.low, det.canny.high, false);
    edges &= s.mask;
    s.canny_ms = MsSince(t_stage);
    t_stage = std::chrono::steady_clock::now();
    const EdgeChains chains =
        TraceEdgeChains(edges, trace, Eigen::Vector2d(s.rect.x, s.rect.y));
    s.chains_ms = MsSince(t_stage);
    t_stage = std::chrono::steady_clock::now();
    for (const EdgeChain& chain : chains.chains) {
      const std::vector<CssCorner> css =
          DetectCssCorners(chain.points, chain.closed, css_options, chains.connection_points);
      for (size_t ci = 0; ci < css.size(); ++ci) {
        const CssCorner& c = css[ci];
        double rho, theta;
        EllipticalCoordinates(tip, c.position, &rho, &theta);
        if (!AngleInRange(theta, s.theta_begin, s.theta_end)) continue;
        auto reject = [&] { s.others.push_back(c.position); };
        if (rho < rho_lo || rho > rho_hi) { reject(); continue; }
        // Convex (outward) corner: the vertex lies outside the chord of its neighbours; a root
        // corner is concave, inside it.
        const int kk = chord_samples;
        const Eigen::Vector2d mid =
            0.5 * (ChainAt(chain, c.index - kk) + ChainAt(chain, c.index + kk));
        double rho_mid, theta_mid;
        EllipticalCoordinates(tip, mid, &rho_mid, &theta_mid);
        if (root ? !(rho < rho_mid) : !(rho > rho_mid)) { reject(); continue; }
        const Eigen::Vector2d er = RadialDirection(tip, c.position);
        const Eigen::Vector2d arm_m = ChainArm(chain, c.index, -1, probe_samples);
        const Eigen::Vector2d arm_p = ChainArm(chain, c.index, +1, probe_samples);
        if (arm_m.isZero() || arm_p.isZero()) { reject(); continue; }
        const double dm = arm_m.dot(er), dp = arm_p.dot(er);
        const bool tip_is_m = std::abs(dm) < std::abs(dp);
        // Better arm directions from lines through the chain past the rounded vertex.
        const int tip_dir = tip_is_m ? -1 : +1;
        const ArmLine tip_line = ChainArmLine(chain, c.index, tip_dir, 4,
                                              static_cast<int>(chain_tip_arm_px));
        const ArmLine flank_line = ChainArmLine(chain, c.index, -tip_dir, 4,
                                                static_cast<int>(flank_arm_px));
        Eigen::Vector2d tip_arm = tip_line.direction, flank_arm = flank_line.direction;
        if (tip_arm.isZero()) tip_arm = tip_is_m ? arm_m : arm_p;
        if (flank_arm.isZero()) flank_arm = tip_is_m ? arm_p : arm_m;
        // The CSS sample sits on the blur-rounded vertex, a pixel or more inside the corner;
        // the two chain lines meet much closer to it.
        Eigen::Vector2d start = c.position;
        Eigen::Vector2d meet;
        if (!tip_line.direction.isZero() && !flank_line.direction.isZero() &&
            IntersectLines(tip_line, flank_line, &meet) && (meet - c.position).norm() < 6.0)
          start = meet;
        // The flank leaves a tip corner inwards and a root corner outwards.
        const double flank_dot = root ? flank_arm.dot(er) : -flank_arm.dot(er);
        if (std::abs(tip_arm.dot(er)) > options.max_tip_land_dot ||
            flank_dot < options.min_flank_dot) {
          reject();
          continue;
        }
        TipCorner corner;
        {
          // Tangent of increasing theta at the corner.
          const Eigen::Vector2d t_ccw =
              EllipsePoint(tip, rho, theta + 1e-3) - EllipsePoint(tip, rho, theta - 1e-3);
          corner.side = tip_arm.dot(t_ccw) > 0 ? +1 : -1;
        }
        corner.pixel = c.position;
        corner.position = c.position;
        corner.theta = theta;
        corner.angle_deg = c.angle_deg;
        const auto t_refine = std::chrono::steady_clock::now();
        struct AddTime {
          double* sum;
          std::chrono::steady_clock::time_point t0;
          ~AddTime() { *sum += MsSince(t0); }
        } add_time{&s.subpixel_ms, t_refine};
        if (options.subpixel == SubpixelMethod::kQuadratic) {
          const QuadraticRefineResult q =
              RefineCornerQuadratic(image, c.position, options.quadratic);
          corner.refined = q.ok;
          if (q.ok) corner.position = q.position;
        } else if (options.subpixel == SubpixelMethod::kEdgeIntersection) {
          CornerArm a, b;
          a.direction = tip_arm;
          a.length_px = std::min(options.max_arm_px,
                                 tip_land_px - EdgeFitArmStart(edge_options, tip_arm, flank_arm));
          const Eigen::Vector2d n(-tip_arm.y(), tip_arm.x());
          const double kappa = EllipseCurvatureAt(tip, c.position);
          a.curvature = (tip.center() - c.position).dot(n) > 0 ? kappa : -kappa;
          if (known_land_beyond_cut) {
            const Eigen::Vector2d tangent = (EllipsePoint(tip, rho, theta + 1e-3) -
                                             EllipsePoint(tip, rho, theta - 1e-3)).normalized();
            a.direction = tangent.dot(tip_arm) > 0 ? tangent : Eigen::Vector2d(-tangent);
            a.known_direction = true;
            const Eigen::Vector2d na(-a.direction.y(), a.direction.x());
            a.curvature = (tip.center() - c.position).dot(na) > 0 ? kappa : -kappa;
          }
          b.direction = flank_arm;
          b.length_px = flank_arm_px;
          const EdgeIntersectionResult r =
              RefineCornerByEdgeIntersection(image, start, a, b, edge_options);
          corner.refined = r.ok;
          if (r.ok) {
            corner.position = r.position;
            corner.edge_width_px = r.arm_b.width;
            corner.edge_contrast = 0.5 * (std::abs(r.arm_a.hi - r.arm_a.lo) +
                                          std::abs(r.arm_b.hi - r.arm_b.lo));
          }

        }
        if (options.subpixel != SubpixelMethod::kNone && !corner.refined) {
          // The edge fit fails where the two arms are not a tip land and a flank (a CSS corner
          // on a flank, the boss or an occluder edge): such a corner is not used.
          ++s.refine_failures;
          if (options.subpixel == SubpixelMethod::kEdgeIntersection) {
            s.others.push_back(c.position);
            continue;
          }
        }
        s.corners.push_back(corner);
      }
    }
    s.css_ms = MsSince(t_stage) - s.subpixel_ms;
    s.gray8.release();
    s.dx.release();
    s.dy.release();
    s.mask.release();
  }, options.threads);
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
  // Two CSS maxima on one blurred vertex refine to the same corner: keep one.
  std::vector<TipCorner> unique;
  for (const TipCorner& c : det.corners) {
    bool dup = false;
    const int last = static_cast<int>(unique.size()) - 1;
    for (int k = last; k >= 0 && k >= last - 2; --k)
      if ((unique[k].position - c.position).norm() < 1.0) dup = true;
    if (!dup) unique.push_back(c);
  }
  det.corners.swap(unique);
  det.timings.corners_ms = MsSince(t_corners);

  det.timings.total_ms = MsSince(t_start);
  if (det.corners.size() < 6) {
    det.reason = "only " + std::to_string(det.corners.size()) +
                 (options.corner_kind == GearCornerKind::kRoot ? " root corners"
                                                               : " tooth-tip corners") +
                 " found (need at least 6)";
    // A blob without teeth (a disc, a sphere target, a round fixture): its outline's radial
    // spread is at the decimation's resolution, far below the spec's tooth depth.
    const int D = DecimationFactor(image, options);
    if (!options.tip_ellipse_hint &&
        depth_px_measured < std::max(0.5 * depth_px, 1.5 * D)) {
      char buf[256];
      std::snprintf(buf, sizeof buf,
                    "no gear found: the largest blob (%.0f×%.0f px) has a smooth outline, no "
                    "teeth (radial spread %.1f px; the spec's teeth would be %.1f px deep)",
                    2 * tip.a, 2 * tip.b, depth_px_measured, depth_px);
      det.reason = buf;
    }
    return det;
  }
  det.ok = true;
  return det;
}

}  // namespace circlemetry
