// Stage 3 of the addendum detector (addendum_stages.h): on each sector, the tip (or root) corners
// from the edges' CSS corners, refined to sub-pixel.
#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "addendum_stages.h"
#include "circlemetry/core/math_constants.h"
#include "circlemetry/core/timing.h"

namespace circlemetry::addendum {
namespace {

// Direction from chain sample i along the chain (dir = ±1), mean of unit vectors to samples
// 2..len away; zero if the chain ends first.
Eigen::Vector2d ChainArm(const EdgeChain& c, int i, int dir, int len) {
  const int n = static_cast<int>(c.points.size());
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  for (int s = 2; s <= len; ++s) {
    int j = i + dir * s;
    if (c.closed)
      j = ((j % n) + n) % n;
    else if (j < 0 || j >= n)
      break;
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
    if (c.closed)
      j = ((j % n) + n) % n;
    else if (j < 0 || j >= n)
      break;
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
  Eigen::Vector2d axis =
      std::abs(cov(0, 1)) > 1e-12
          ? Eigen::Vector2d(cov(0, 1), l1 - cov(0, 0))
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

}  // namespace

CornerPassSettings PlanCornerPass(const cv::Mat& image, const GearSpec& gear,
                                  const EllipseParams& tip, const ToothScalePx& scale,
                                  const GrayLevels& levels,
                                  const AddendumDetectorOptions& options) {
  const bool root = options.corner_kind == GearCornerKind::kRoot;
  const double spec_root_ratio = gear.EffectiveRootDiameter() / gear.addendum_diameter_mm;
  const double depth_rho = 1.0 - spec_root_ratio;
  const double depth_px = scale.depth;
  // Arm lengths for the edge fits: the tip land up to where the band would reach the other
  // corner's flank (both corners of a tooth fit it, each from its own end; the far start is
  // computed per corner from the arm angle), and the upper part of the flank, above the root
  // fillet.
  // For root corners the "land" is the root land between two teeth, arc length at the root.
  const double tip_land_px =
      root ? (2 * kPi / gear.teeth -
              2.0 * gear.ToothHalfAngleAt(0.5 * gear.EffectiveRootDiameter())) *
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
  edge_options.min_contrast /= levels.to8();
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
           : std::max(gear.tip_chamfer_mm, gear.tip_round_mm) * tip.a / gear.addendum_radius_mm();
  const double cut_start = tip_cut_px + edge_options.blur_support_px;
  const bool free_land_beyond_cut = tip_cut_px > 0.0 && tip_land_px - 2.0 * (cut_start + 0.5) >=
                                                            2.0 * edge_options.min_arm_length_px;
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
  CornerPassSettings s;
  s.root = root;
  s.tip_land_px = tip_land_px;
  s.chain_tip_arm_px = chain_tip_arm_px;
  s.flank_arm_px = flank_arm_px;
  s.css = css_options;
  s.trace = trace;
  s.chord_samples = chord_samples;
  s.probe_samples = probe_samples;
  s.edge = edge_options;
  s.known_land_beyond_cut = known_land_beyond_cut;
  s.rho_lo = rho_lo;
  s.rho_hi = rho_hi;
  return s;
}

int CornerSide(const EllipseParams& tip, const Eigen::Vector2d& pixel,
               const Eigen::Vector2d& tip_arm) {
  double rho, theta;
  EllipticalCoordinates(tip, pixel, &rho, &theta);
  // Tangent of increasing theta at the corner.
  const Eigen::Vector2d t_ccw =
      EllipsePoint(tip, rho, theta + 1e-3) - EllipsePoint(tip, rho, theta - 1e-3);
  return tip_arm.dot(t_ccw) > 0 ? +1 : -1;
}

void RefineTipCorner(const cv::Mat& image, const EllipseParams& tip,
                     const CornerPassSettings& settings, const AddendumDetectorOptions& options,
                     const Eigen::Vector2d& start, const Eigen::Vector2d& tip_arm,
                     const Eigen::Vector2d& flank_arm, TipCorner* corner) {
  const EdgeIntersectionOptions& edge_options = settings.edge;
  double rho, theta;
  EllipticalCoordinates(tip, corner->pixel, &rho, &theta);
  if (options.subpixel == SubpixelMethod::kQuadratic) {
    const QuadraticRefineResult q = RefineCornerQuadratic(image, corner->pixel, options.quadratic);
    corner->refined = q.ok();
    if (q.ok()) corner->position = q.position;
  } else if (options.subpixel == SubpixelMethod::kEdgeIntersection) {
    CornerArm a, b;
    a.direction = tip_arm;
    a.length_px =
        std::min(options.max_arm_px,
                 settings.tip_land_px - EdgeFitArmStart(edge_options, tip_arm, flank_arm));
    const Eigen::Vector2d n(-tip_arm.y(), tip_arm.x());
    const double kappa = EllipseCurvatureAt(tip, corner->pixel);
    a.curvature = (tip.center() - corner->pixel).dot(n) > 0 ? kappa : -kappa;
    if (settings.known_land_beyond_cut) {
      const Eigen::Vector2d tangent =
          (EllipsePoint(tip, rho, theta + 1e-3) - EllipsePoint(tip, rho, theta - 1e-3))
              .normalized();
      a.direction = tangent.dot(tip_arm) > 0 ? tangent : Eigen::Vector2d(-tangent);
      a.known_direction = true;
      const Eigen::Vector2d na(-a.direction.y(), a.direction.x());
      a.curvature = (tip.center() - corner->pixel).dot(na) > 0 ? kappa : -kappa;
    }
    b.direction = flank_arm;
    b.length_px = settings.flank_arm_px;
    const EdgeIntersectionResult r =
        RefineCornerByEdgeIntersection(image, start, a, b, edge_options);
    corner->refined = r.ok();
    if (r.ok()) {
      corner->position = r.position;
      corner->edge_width_px = r.arm_b.width;
      corner->edge_contrast =
          0.5 * (std::abs(r.arm_a.hi - r.arm_a.lo) + std::abs(r.arm_b.hi - r.arm_b.lo));
    }
  }
}

void FindSectorCorners(const cv::Mat& image, const EllipseParams& tip, const Ring& ring,
                       const GrayLevels& levels, const CornerPassSettings& settings,
                       const CannyThresholds& canny, const AddendumDetectorOptions& options,
                       Sector* sector) {
  Sector& s = *sector;
  const bool root = settings.root;
  const double chain_tip_arm_px = settings.chain_tip_arm_px;
  const double flank_arm_px = settings.flank_arm_px;
  const CssOptions& css_options = settings.css;
  const EdgeTraceOptions& trace = settings.trace;
  const int chord_samples = settings.chord_samples;
  const int probe_samples = settings.probe_samples;
  const double rho_lo = settings.rho_lo, rho_hi = settings.rho_hi;
  auto t_stage = std::chrono::steady_clock::now();
  cv::Mat edges;
  {
    // The gradients pass 1 counted, and the ring mask, alive only for the Canny.
    SectorImages images;
    if (!ComputeSectorImages(image, tip, ring, levels, s.rect, &images)) return;
    s.sobel_ms += MsSince(t_stage);
    t_stage = std::chrono::steady_clock::now();
    cv::Canny(images.dx, images.dy, edges, canny.low, canny.high, false);
    edges &= images.mask;
  }
  s.canny_ms = MsSince(t_stage);
  t_stage = std::chrono::steady_clock::now();
  const EdgeChains chains = TraceEdgeChains(edges, trace, Eigen::Vector2d(s.rect.x, s.rect.y));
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
      if (rho < rho_lo || rho > rho_hi) {
        reject();
        continue;
      }
      // Convex (outward) corner: the vertex lies outside the chord of its neighbours; a root
      // corner is concave, inside it.
      const int kk = chord_samples;
      const Eigen::Vector2d mid =
          0.5 * (ChainAt(chain, c.index - kk) + ChainAt(chain, c.index + kk));
      double rho_mid, theta_mid;
      EllipticalCoordinates(tip, mid, &rho_mid, &theta_mid);
      if (root ? !(rho < rho_mid) : !(rho > rho_mid)) {
        reject();
        continue;
      }
      const Eigen::Vector2d er = RadialDirection(tip, c.position);
      const Eigen::Vector2d arm_m = ChainArm(chain, c.index, -1, probe_samples);
      const Eigen::Vector2d arm_p = ChainArm(chain, c.index, +1, probe_samples);
      if (arm_m.isZero() || arm_p.isZero()) {
        reject();
        continue;
      }
      const double dm = arm_m.dot(er), dp = arm_p.dot(er);
      const bool tip_is_m = std::abs(dm) < std::abs(dp);
      // Better arm directions from lines through the chain past the rounded vertex.
      const int tip_dir = tip_is_m ? -1 : +1;
      const ArmLine tip_line =
          ChainArmLine(chain, c.index, tip_dir, 4, static_cast<int>(chain_tip_arm_px));
      const ArmLine flank_line =
          ChainArmLine(chain, c.index, -tip_dir, 4, static_cast<int>(flank_arm_px));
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
      corner.side = CornerSide(tip, c.position, tip_arm);
      corner.pixel = c.position;
      corner.position = c.position;
      corner.theta = theta;
      corner.angle_deg = c.angle_deg;
      {
        const auto t_refine = std::chrono::steady_clock::now();
        RefineTipCorner(image, tip, settings, options, start, tip_arm, flank_arm, &corner);
        s.subpixel_ms += MsSince(t_refine);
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
}

}  // namespace circlemetry::addendum
