// Stage 1 of the addendum detector (addendum_stages.h): where the gear is, on a decimated copy of
// the frame, and which polarity is the part.
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>

#include "addendum_stages.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/gray_levels.h"
#include "circlemetry/core/math_constants.h"
#include "circlemetry/core/parallel.h"
#include "circlemetry/core/robust_statistics.h"
#include "circlemetry/metrology/addendum_detector.h"
#include "circlemetry/metrology/robust_ellipse.h"

namespace circlemetry {
namespace addendum {

int DecimationFactor(const cv::Mat& image, const AddendumDetectorOptions& options) {
  if (options.decimation > 0) return options.decimation;
  return std::clamp(static_cast<int>(std::lround(std::min(image.cols, image.rows) / 450.0)), 1, 16);
}

}  // namespace addendum

namespace {

using addendum::DecimationFactor;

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
  ParallelFor(
      0, h / 64 + 1,
      [&](int chunk) {
        for (int y = chunk * 64; y < std::min(h, (chunk + 1) * 64); ++y) {
          T* out = small.ptr<T>(y);
          const T* r0 = image.ptr<T>(y * D + c0);
          const T* r1 = image.ptr<T>(y * D + c1);
          for (int x = 0; x < w; ++x) {
            const int xa = x * D + c0, xb = x * D + c1;
            out[x] = static_cast<T>((r0[xa] + r0[xb] + r1[xa] + r1[xb] + 2) / 4);
          }
        }
      },
      threads);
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

// The fraction of `fg` (small pixels) on an ellipse half a tooth depth inside the root circle
// less that on one half a tooth depth outside the tips, over the samples inside the frame: about
// 1 for the part (a bore, an occluder or a fixture of the part's polarity outside the tips lower
// it), negative for the region around it. `tip` is in full-frame pixels.
double BodyInsideMinusOutside(const cv::Mat& fg, const EllipseParams& tip, double root_ratio,
                              int D) {
  const double half_depth = 0.5 * (1.0 - root_ratio);
  double fraction[2] = {0, 0};
  const double rho[2] = {root_ratio - half_depth, 1.0 + half_depth};
  for (int k = 0; k < 2; ++k) {
    int inside = 0, part = 0;
    for (int i = 0; i < 360; ++i) {
      const Eigen::Vector2d p = EllipsePoint(tip, rho[k], i * kPi / 180.0);
      const int x = static_cast<int>(std::lround((p.x() + 0.5) / D - 0.5));
      const int y = static_cast<int>(std::lround((p.y() + 0.5) / D - 0.5));
      if (x < 0 || y < 0 || x >= fg.cols || y >= fg.rows) continue;
      ++inside;
      part += fg.at<uchar>(y, x) != 0;
    }
    fraction[k] = inside ? static_cast<double>(part) / inside : 0.0;
  }
  return fraction[0] - fraction[1];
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
    loc.status = CoarseGearStatus::kFrameTooSmall;
    loc.message = "frame too small for the coarse search";
    return loc;
  }
  double minv, maxv;
  cv::minMaxLoc(small, &minv, &maxv);
  if (maxv - minv < 20) {
    loc.status = CoarseGearStatus::kNoContrast;
    loc.message = "no gear found: the frame has no contrast (grey-level range " +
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
    CoarseGearLocation attempt =
        LocateWithPolarity(image, small, D, dark_gear ? dark : bright, dark_gear, gear, loc.levels);
    if (attempt.ok()) return attempt;
    if (dark_gear == border_says_dark) first = attempt;
  }
  // No gear in either polarity as thresholded: the part may be joined to a surround or frame of
  // its own polarity (through an occluder or fixture). Thin bridges are cut at growing widths,
  // up to a tenth of the frame; a clean frame never gets here.
  const double spec_depth_rho = 1.0 - gear.EffectiveRootDiameter() / gear.addendum_diameter_mm;
  for (int radius = 2; radius <= std::max(small.cols, small.rows) / 20; radius *= 2) {
    for (const bool dark_gear : {border_says_dark, !border_says_dark}) {
      const cv::Mat& fg = dark_gear ? dark : bright;
      // The body's size bounds the tooth depth: the ellipse of the opened blob is not known
      // yet, so the depth is taken at the largest gear that fits the frame.
      const double depth_small = spec_depth_rho * 0.5 * std::max(small.cols, small.rows);
      CoarseGearLocation attempt =
          LocateWithPolarity(image, small, D, WithoutThinBridges(fg, radius, depth_small),
                             dark_gear, gear, loc.levels);
      if (attempt.ok()) return attempt;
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
    loc.status = CoarseGearStatus::kNoBlob;
    loc.message = "no gear found: no blob in the frame (largest " + std::to_string(best_area) +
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
    loc.status = CoarseGearStatus::kNotGearShaped;
    loc.message = "no gear found: blob outline too short";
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
    loc.status = CoarseGearStatus::kNotGearShaped;
    loc.message = "no gear found: blob outline too short";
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
    const int half_window =
        std::max(2, static_cast<int>(std::ceil(2 * kPi * loc.outline.a / gear.teeth / D)));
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
    if (r.ok()) {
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
      if (kept2.size() > kept.size())
        kept.swap(kept2);
      else
        loc.outline = FromRotatedRect(cv::fitEllipse(kept));
    }
  }
  // Boundary pixel centres sit half a (small) pixel inside the blob edge.
  loc.outline.a += 0.5 * D;
  loc.outline.b += 0.5 * D;
  if (!(loc.outline.b > 0) || loc.outline.b / loc.outline.a < 0.2 || kept.size() < 20) {
    loc.status = CoarseGearStatus::kNotGearShaped;
    loc.message = "no gear found: the blob is not elliptical";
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
    loc.status = CoarseGearStatus::kNotGearShaped;
    loc.message = "no gear found: the largest blob is not gear-shaped";
    return loc;
  }
  // The part lies inside its toothed outline. The region around a part joined to a surround of
  // the part's polarity (through an occluder) has the part's toothed outline too, seen from
  // outside: its pixels are beyond the tips and the body inside the roots is not among them.
  if (BodyInsideMinusOutside(fg, loc.tip, loc.root_ratio, D) < 0.3) {
    loc.status = CoarseGearStatus::kNotGearShaped;
    loc.message = "no gear found: the toothed outline bounds the other polarity";
    return loc;
  }
  for (double t = 0; t < 2 * kPi; t += kPi / 90) {
    const Eigen::Vector2d p = EllipsePoint(loc.tip, 1.0, t);
    if (p.x() < 2 || p.y() < 2 || p.x() > image.cols - 3 || p.y() > image.rows - 3)
      loc.touches_border = true;
  }
  loc.status = CoarseGearStatus::kOk;
  return loc;
}

}  // namespace

}  // namespace circlemetry
