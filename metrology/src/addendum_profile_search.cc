// Stage 3 of the addendum detector without edge images (CornerSearch::kProfiles,
// addendum_stages.h): the tip corners predicted from grey-level profiles across the teeth, then
// refined by the same edge fits as the CSS corners.
//
// Two profiles along the tip ellipse scaled to ρ1 = 1 − 0.15·depth and ρ2 = 1 − 0.35·depth find
// the teeth: where a profile is on the part's side of the level halfway between the gear body and
// the background. A radial profile through the middle of each tooth crosses its tip land; the
// contours 2 and 5 px below the land, walked from the middle outwards, leave the tooth on each
// flank just below its corner. A corner starts where the line through those two points meets the
// land's line (the tip ellipse's tangent through the land point): the virtual sharp corner, which
// is also where the edge fit's arms meet under a chamfer or a round. What the CSS search reads —
// the gradients, edges and chains of the whole ring — is a few thousand samples here.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <vector>

#include "addendum_stages.h"
#include "circlemetry/core/math_constants.h"
#include "circlemetry/core/parallel.h"
#include "circlemetry/core/timing.h"

namespace circlemetry::addendum {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Depths below the tip land (px) of the two points that give a flank's direction near its corner:
// past the blur's rounding of the corner, and a few pixels further down.
constexpr double kNearDepthPx = 2.0, kFarDepthPx = 5.0;

// Bilinear sample of the raw frame at p; NaN where the four neighbours are not all inside.
double SampleRaw(const cv::Mat& image, const Eigen::Vector2d& p) {
  const double fx = std::floor(p.x()), fy = std::floor(p.y());
  const int x = static_cast<int>(fx), y = static_cast<int>(fy);
  if (!(x >= 0 && y >= 0 && x + 1 < image.cols && y + 1 < image.rows)) return kNaN;
  const double tx = p.x() - fx, ty = p.y() - fy;
  double v[4];
  if (image.depth() == CV_16U) {
    const uint16_t* r0 = image.ptr<uint16_t>(y) + x;
    const uint16_t* r1 = image.ptr<uint16_t>(y + 1) + x;
    v[0] = r0[0], v[1] = r0[1], v[2] = r1[0], v[3] = r1[1];
  } else {
    const uchar* r0 = image.ptr<uchar>(y) + x;
    const uchar* r1 = image.ptr<uchar>(y + 1) + x;
    v[0] = r0[0], v[1] = r0[1], v[2] = r1[0], v[3] = r1[1];
  }
  const double top = v[0] + tx * (v[1] - v[0]), bottom = v[2] + tx * (v[3] - v[2]);
  return top + ty * (bottom - top);
}

// The grey levels of a profile in "part" units: +1 well inside the part, −1 well in the
// background, with the halfway level at 0.
struct Levels {
  double mid = 0.0, half_contrast = 0.0;
  bool part_is_low = true;
  double Part(double v) const { return (part_is_low ? mid - v : v - mid) / half_contrast; }
};

// Where a circular profile enters and leaves the part: the state changes only where the profile
// goes beyond ±hysteresis (in Levels::Part units), and the crossing is interpolated where it last
// passed 0 before that. A sample outside the frame (NaN) forgets the state, so no crossing
// spans the frame border. Walked once round from a sample well in the background.
struct Interval {
  double begin = 0.0, end = 0.0;  // in samples
};
std::vector<Interval> PartIntervals(const std::vector<double>& part, double hysteresis) {
  const int n = static_cast<int>(part.size());
  std::vector<Interval> out;
  int k0 = 0;
  while (k0 < n && !(part[k0] < -hysteresis)) ++k0;
  if (k0 == n) return out;
  int state = 0;  // −1 background, +1 part, 0 unknown
  double last_zero = kNaN, begin = kNaN;
  for (int s = 0; s < n; ++s) {
    const double v = part[(k0 + s) % n];
    const double t = k0 + s;  // unwrapped sample index
    if (!std::isfinite(v)) {
      state = 0;
      last_zero = kNaN;
      continue;
    }
    if (s > 0) {
      const double prev = part[(k0 + s - 1) % n];
      if (std::isfinite(prev) && (prev < 0) != (v < 0)) last_zero = t - 1 + prev / (prev - v);
    }
    if (v > hysteresis && state != +1) {
      begin = state == -1 ? last_zero : kNaN;
      state = +1;
    } else if (v < -hysteresis && state != -1) {
      if (state == +1 && std::isfinite(begin) && std::isfinite(last_zero))
        out.push_back({begin, last_zero});
      state = -1;
    }
  }
  return out;
}

// Where a profile that starts well inside the part first falls through the halfway level: the
// fractional index of the crossing among value(0), value(1), ..., value(steps); NaN when it does
// not start inside, does not fall, or leaves the frame (a NaN sample) first.
template <typename Value>
double FirstFall(int steps, double hysteresis, const Value& value) {
  double prev = value(0);
  if (!(prev > hysteresis)) return kNaN;
  for (int k = 1; k <= steps; ++k) {
    const double v = value(k);
    if (!std::isfinite(v)) return kNaN;
    if (v < 0) return k - 1 + prev / (prev - v);
    prev = v;
  }
  return kNaN;
}

// The line through p along unit d meets the line through q along unit e; false when parallel.
bool Meet(const Eigen::Vector2d& p, const Eigen::Vector2d& d, const Eigen::Vector2d& q,
          const Eigen::Vector2d& e, Eigen::Vector2d* x) {
  const double det = d.x() * -e.y() - d.y() * -e.x();
  if (std::abs(det) < 0.2) return false;
  const Eigen::Vector2d r = q - p;
  const double s = (r.x() * -e.y() - r.y() * -e.x()) / det;
  *x = p + s * d;
  return true;
}

}  // namespace

void FindCornersFromProfiles(const cv::Mat& image, const GearSpec& gear, const EllipseParams& tip,
                             const CornerPassSettings& settings,
                             const AddendumDetectorOptions& options, AddendumDetection* det) {
  const double spec_root_ratio = gear.EffectiveRootDiameter() / gear.addendum_diameter_mm;
  const double depth_rho = 1.0 - spec_root_ratio;
  // Polarity and levels from the gear body just inside the root and the background just
  // outside the tip, around the turn.
  std::vector<double> body, background;
  for (int k = 0; k < 720; ++k) {
    const double theta = -kPi + 2 * kPi * k / 720;
    const double b = SampleRaw(image, EllipsePoint(tip, spec_root_ratio - 0.15 * depth_rho, theta));
    const double g = SampleRaw(image, EllipsePoint(tip, 1.0 + 0.15 * depth_rho, theta));
    if (std::isfinite(b)) body.push_back(b);
    if (std::isfinite(g)) background.push_back(g);
  }
  if (body.size() < 36 || background.size() < 36) return;
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  const double part_level = median(body), background_level = median(background);
  Levels levels;
  levels.part_is_low = part_level < background_level;
  levels.mid = 0.5 * (part_level + background_level);
  levels.half_contrast = 0.5 * std::abs(background_level - part_level);
  if (2 * levels.half_contrast < settings.edge.min_contrast) return;
  const double hysteresis = 0.4;

  // The angular profiles, ~half a pixel apart along the ring.
  const double rho1 = 1.0 - 0.15 * depth_rho, rho2 = 1.0 - 0.35 * depth_rho;
  const int n = static_cast<int>(std::ceil(2 * kPi * tip.a / 0.5));
  const double dtheta = 2 * kPi / n;
  std::vector<double> outer(n), inner(n);
  // EllipsePoint's sines and cosines once per angle for both radii, in chunks for the threads.
  const double ca = std::cos(tip.angle_rad), sa = std::sin(tip.angle_rad);
  constexpr int kChunk = 1024;
  ParallelFor(
      0, (n + kChunk - 1) / kChunk,
      [&](int chunk) {
        for (int k = chunk * kChunk; k < std::min(n, (chunk + 1) * kChunk); ++k) {
          const double theta = -kPi + k * dtheta;
          const double x = tip.a * std::cos(theta), y = tip.b * std::sin(theta);
          const Eigen::Vector2d unit(ca * x - sa * y, sa * x + ca * y);  // ρ = 1, about the centre
          outer[k] = levels.Part(SampleRaw(image, tip.center() + rho1 * unit));
          inner[k] = levels.Part(SampleRaw(image, tip.center() + rho2 * unit));
        }
      },
      options.threads);
  const std::vector<Interval> outer_teeth = PartIntervals(outer, hysteresis);
  const std::vector<Interval> inner_teeth = PartIntervals(inner, hysteresis);
  auto angle = [&](double samples) { return -kPi + samples * dtheta; };
  const double pitch_rad = 2 * kPi / gear.teeth;
  // Each tooth's middle (elliptical angle) on the outer profile.
  std::vector<double> teeth;
  for (const Interval& o : outer_teeth) {
    const double ob = angle(o.begin), oe = angle(o.end), oc = 0.5 * (ob + oe);
    if (!(oe - ob > 0.1 * pitch_rad && oe - ob < 0.9 * pitch_rad)) continue;
    for (const Interval& i : inner_teeth) {
      double ib = angle(i.begin), ie = angle(i.end);
      // The same tooth on the other lap of the circle.
      const double shift = 2 * kPi * std::round((oc - 0.5 * (ib + ie)) / (2 * kPi));
      ib += shift, ie += shift;
      if (!(ib < oc && oc < ie)) continue;
      // Flanks lean outwards: the tooth is wider further in, but by less than a pitch.
      if (ib < ob && ie > oe && ie - ib < pitch_rad) teeth.push_back(oc);
      break;
    }
  }

  // Per tooth: the land point, then both corners' starts and arms.
  struct Candidate {
    TipCorner corner;
    Eigen::Vector2d start, tip_arm, flank_arm;
  };
  std::vector<Candidate> candidates;
  const double step_rho = 0.25 / tip.a;
  for (const double mid : teeth) {
    // The land is where the radial profile, started inside the tooth, first falls through the
    // halfway level.
    const double rho_start = rho1, rho_end = 1.0 + 0.25 * depth_rho;
    const double land_samples =
        FirstFall(static_cast<int>((rho_end - rho_start) / step_rho), hysteresis, [&](int k) {
          return levels.Part(SampleRaw(image, EllipsePoint(tip, rho_start + k * step_rho, mid)));
        });
    if (!std::isfinite(land_samples)) continue;
    const double rho_land = rho_start + land_samples * step_rho;
    const Eigen::Vector2d land = EllipsePoint(tip, rho_land, mid);
    const Eigen::Vector2d tangent =
        (EllipsePoint(tip, rho_land, mid + 1e-3) - EllipsePoint(tip, rho_land, mid - 1e-3))
            .normalized();
    // Each flank just below its corner: where the contours kNearDepthPx and kFarDepthPx below
    // the land leave the tooth. Lower down, the silhouette's flank need not be the near face's
    // (on a tilted gear the swept side wall shows beside it).
    const double px_per_rho = 0.5 * (tip.a + tip.b);
    auto flank_point = [&](double depth_px, int dir, Eigen::Vector2d* p) {
      const double rho = rho_land - depth_px / px_per_rho;
      const double step = 0.25 / (rho * tip.a);
      const double k = FirstFall(static_cast<int>(0.6 * pitch_rad / step), hysteresis, [&](int i) {
        return levels.Part(SampleRaw(image, EllipsePoint(tip, rho, mid + dir * i * step)));
      });
      if (!std::isfinite(k)) return false;
      *p = EllipsePoint(tip, rho, mid + dir * k * step);
      return true;
    };
    for (int end = 0; end < 2; ++end) {
      const int dir = end == 0 ? -1 : +1;
      Eigen::Vector2d near, far;
      if (!flank_point(kNearDepthPx, dir, &near) || !flank_point(kFarDepthPx, dir, &far)) continue;
      const Eigen::Vector2d up = (near - far).normalized();
      Eigen::Vector2d start;
      if (!Meet(far, up, land, tangent, &start)) continue;
      Candidate c;
      c.start = start;
      c.flank_arm = -up;
      c.tip_arm = (land - start).dot(tangent) > 0 ? tangent : Eigen::Vector2d(-tangent);
      double rho, theta;
      EllipticalCoordinates(tip, start, &rho, &theta);
      const Eigen::Vector2d er = RadialDirection(tip, start);
      if (rho < settings.rho_lo || rho > settings.rho_hi ||
          std::abs(c.tip_arm.dot(er)) > options.max_tip_land_dot ||
          -c.flank_arm.dot(er) < options.min_flank_dot) {
        det->other_css_corners.push_back(start);
        continue;
      }
      c.corner.pixel = start;
      c.corner.position = start;
      c.corner.theta = theta;
      c.corner.side = CornerSide(tip, start, c.tip_arm);
      c.corner.angle_deg =
          std::acos(std::clamp(c.tip_arm.dot(c.flank_arm), -1.0, 1.0)) * 180.0 / kPi;
      candidates.push_back(c);
    }
  }

  const auto t_refine = std::chrono::steady_clock::now();
  ParallelFor(
      0, static_cast<int>(candidates.size()),
      [&](int k) {
        Candidate& c = candidates[k];
        RefineTipCorner(image, tip, settings, options, c.start, c.tip_arm, c.flank_arm, &c.corner);
      },
      options.threads);
  det->timings.subpixel_cpu_ms += MsSince(t_refine);
  for (const Candidate& c : candidates) {
    if (options.subpixel != SubpixelMethod::kNone && !c.corner.refined) {
      ++det->refine_failures;
      det->other_css_corners.push_back(c.corner.pixel);
      continue;
    }
    det->corners.push_back(c.corner);
  }
}

}  // namespace circlemetry::addendum
