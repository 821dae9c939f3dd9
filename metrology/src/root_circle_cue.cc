#include "circlemetry/metrology/root_circle_cue.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "circlemetry/core/errors.h"
#include "circlemetry/core/option_checks.h"
#include "pose_internal.h"

namespace circlemetry {
namespace {

// Signed Sampson distances of the points to the candidate's concentric circle of radius r.
void Residuals(const CirclePose& c, const Eigen::Matrix3d& K,
               const std::vector<Eigen::Vector2d>& points, double r, std::vector<double>* d) {
  const Conic Q = ImageOfCircle3d(K, c.center_mm, c.normal, r);
  d->resize(points.size());
  for (size_t i = 0; i < points.size(); ++i) (*d)[i] = internal::SampsonDistancePx(Q, points[i]);
}

double Rms(const std::vector<double>& d) {
  double ss = 0.0;
  for (double v : d) ss += v * v;
  return d.empty() ? 0.0 : std::sqrt(ss / d.size());
}

}  // namespace

double ConcentricCircleCost(const CirclePose& candidate, const Eigen::Matrix3d& K,
                            const std::vector<Eigen::Vector2d>& points, double radius_guess_mm,
                            double* radius_mm) {
  internal::ValidateRadius(radius_guess_mm, "concentric circle cost");
  // Gauss–Newton in the one parameter; the residuals are nearly linear in r (a radial shift of
  // the predicted curve), so two or three steps converge.
  double r = radius_guess_mm;
  std::vector<double> d, dp;
  const double h = 1e-4 * radius_guess_mm;
  for (int it = 0; it < 6; ++it) {
    Residuals(candidate, K, points, r, &d);
    Residuals(candidate, K, points, r + h, &dp);
    double jtj = 0.0, jtr = 0.0;
    for (size_t i = 0; i < d.size(); ++i) {
      const double j = (dp[i] - d[i]) / h;
      jtj += j * j;
      jtr += j * d[i];
    }
    if (!(jtj > 0.0)) break;
    const double step = std::clamp(-jtr / jtj, -0.2 * r, 0.2 * r);
    r += step;
    if (std::abs(step) < 1e-7 * radius_guess_mm) break;
  }
  Residuals(candidate, K, points, r, &d);
  if (radius_mm) *radius_mm = r;
  return Rms(d);
}

RootCircleChoice ChooseByRootCircle(const CirclePoseResult& pose, const Eigen::Matrix3d& K,
                                    const std::vector<Eigen::Vector2d>& points,
                                    double root_radius_mm, double tooth_depth_mm,
                                    const RootCircleCueOptions& options) {
  options.Validate();
  internal::ValidateK(K, "root circle cue");
  internal::ValidateRadius(root_radius_mm, "root circle cue");
  if (!(tooth_depth_mm > 0.0) || !std::isfinite(tooth_depth_mm)) {
    throw InputError("root circle cue: tooth depth must be positive, got " +
                     std::to_string(tooth_depth_mm));
  }
  RootCircleChoice out;
  CandidateChoice& c = out.choice;
  c.cue = "root_circle";
  out.inlier.assign(points.size(), false);
  if (!pose.ok()) {
    c.reason = "no pose: " + pose.message;
    return out;
  }
  if (pose.fronto_parallel) {
    c.index = 0;
    c.ambiguous = false;
    c.cue = "merged";
    c.reason = "fronto-parallel: the two candidates coincide";
    return out;
  }
  if (static_cast<int>(points.size()) < std::max(6, options.min_points)) {
    c.reason = "only " + std::to_string(points.size()) + " root corners (need " +
               std::to_string(std::max(6, options.min_points)) + ")";
    return out;
  }
  // The corners' own noise, and which of them lie on one ellipse (the root circle of one face).
  const RobustEllipseResult fit = FitEllipseRobust(points, options.robust);
  if (!fit.ok()) {
    c.reason = "root corners fit no ellipse: " + fit.message;
    return out;
  }
  std::vector<Eigen::Vector2d> used;
  for (size_t i = 0; i < points.size(); ++i)
    if (fit.inlier[i]) used.push_back(points[i]);
  out.inlier = fit.inlier;
  out.num_points = static_cast<int>(used.size());
  if (out.num_points < options.min_points) {
    c.reason = "only " + std::to_string(out.num_points) + " root corners agree on one ellipse";
    return out;
  }
  const double n = out.num_points;
  out.sigma_px = std::max(fit.rms_px * std::sqrt(n / (n - 5.0)), 1e-4);
  for (int k = 0; k < 2; ++k)
    c.cost[k] =
        ConcentricCircleCost(pose.candidates[k], K, used, root_radius_mm, &out.radius_mm[k]);
  const int best = c.cost[0] <= c.cost[1] ? 0 : 1;
  const double lo = c.cost[best], hi = c.cost[1 - best];
  const double gap = std::sqrt(std::max(0.0, hi * hi - lo * lo));
  out.separation_sigma = std::sqrt(n) * gap / (2.0 * out.sigma_px);
  const bool separated =
      out.separation_sigma >= options.min_separation_sigma && hi >= options.min_cost_ratio * lo;
  const bool consistent =
      lo <= options.max_cost_over_sigma * out.sigma_px + options.max_cost_floor_px;
  const double radius_error = std::abs(out.radius_mm[best] - root_radius_mm);
  const bool on_root = radius_error <= options.max_radius_error_depth * tooth_depth_mm;

  std::ostringstream s;
  s.precision(3);
  s << "costs " << c.cost[0] << " / " << c.cost[1] << " px RMS of " << out.num_points
    << " root corners (sigma " << out.sigma_px << " px, separation " << out.separation_sigma
    << " sigma, ratio " << (lo > 0 ? hi / lo : 0.0) << ", root diameter " << 2 * out.radius_mm[best]
    << " mm)";
  if (!separated) {
    s << ": both candidates explain the root circle";
  } else if (!consistent) {
    s << ": neither candidate explains the root corners";
  } else if (!on_root) {
    s << ": the corners are not on the spec's root circle (" << 2 * root_radius_mm << " mm)";
  }
  c.reason = s.str();
  c.ambiguous = !(separated && consistent && on_root);
  c.index = c.ambiguous ? -1 : best;
  return out;
}

void RootCircleCueOptions::Validate() const {
  robust.Validate();
  const OptionChecks check("root circle cue options");
  check.AtLeast(min_points, 6, "min_points");
  check.NonNegative(min_separation_sigma, "min_separation_sigma");
  check.Within(min_cost_ratio, 1.0, 1e9, "min_cost_ratio");
  check.Positive(max_cost_over_sigma, "max_cost_over_sigma");
  check.NonNegative(max_cost_floor_px, "max_cost_floor_px");
  check.Positive(max_radius_error_depth, "max_radius_error_depth");
}

}  // namespace circlemetry
