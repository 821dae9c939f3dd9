#include "circlemetry/metrology/robust_ellipse.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "circlemetry/core/ellipse_fit.h"
#include "circlemetry/core/option_checks.h"
#include "circlemetry/core/robust_statistics.h"

namespace circlemetry {
namespace {

// Φ⁻¹((1 + q)/2) for the half-normal: |N(0, σ)| has its q-quantile at this many σ.
double HalfNormalQuantile(double q) {
  double lo = 0, hi = 10;
  for (int i = 0; i < 100; ++i) {
    const double mid = 0.5 * (lo + hi);
    (std::erf(mid / std::sqrt(2.0)) < q ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// Signed Sampson distance of p to the ellipse x = (cx, cy, a, b, angle): written out rather than
// through ConicFromEllipse so that a ≈ b (a gear seen nearly face-on) can be perturbed freely.
double EllipseDistance(const Eigen::Matrix<double, 5, 1>& x, const Eigen::Vector2d& p) {
  const double c = std::cos(x[4]), s = std::sin(x[4]);
  const double dx = p.x() - x[0], dy = p.y() - x[1];
  const double u = c * dx + s * dy, v = -s * dx + c * dy;
  const double ia2 = 1.0 / (x[2] * x[2]), ib2 = 1.0 / (x[3] * x[3]);
  const double f = u * u * ia2 + v * v * ib2 - 1.0;
  return f / std::hypot(2 * u * ia2, 2 * v * ib2);
}

}  // namespace

std::vector<double> EllipseFitLeverages(const EllipseParams& e,
                                        const std::vector<Eigen::Vector2d>& points) {
  const int n = static_cast<int>(points.size());
  Eigen::Matrix<double, 5, 1> x;
  x << e.cx, e.cy, e.a, e.b, e.angle_rad;
  const double step[5] = {1e-4 * e.a, 1e-4 * e.a, 1e-4 * e.a, 1e-4 * e.a, 1e-6};
  Eigen::MatrixXd J(n, 5);
  for (int k = 0; k < 5; ++k) {
    Eigen::Matrix<double, 5, 1> lo = x, hi = x;
    lo[k] -= step[k];
    hi[k] += step[k];
    for (int i = 0; i < n; ++i)
      J(i, k) = (EllipseDistance(hi, points[i]) - EllipseDistance(lo, points[i])) / (2 * step[k]);
  }
  // Pseudo-inverse: on a circle the orientation has no effect and its direction is dropped.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 5, 5>> eig(J.transpose() * J);
  const double cutoff = 1e-12 * eig.eigenvalues().maxCoeff();
  std::vector<double> h(n, 0.0);
  for (int k = 0; k < 5; ++k) {
    const double lambda = eig.eigenvalues()[k];
    if (!(lambda > cutoff)) continue;
    const Eigen::VectorXd proj = J * eig.eigenvectors().col(k);
    for (int i = 0; i < n; ++i) h[i] += proj[i] * proj[i] / lambda;
  }
  for (double& v : h) v = std::clamp(v, 0.0, 1.0);
  return h;
}

RobustEllipseResult FitEllipseRobust(const std::vector<Eigen::Vector2d>& points,
                                     const RobustEllipseOptions& options) {
  options.Validate();
  RobustEllipseResult res;
  const int n = static_cast<int>(points.size());
  if (n < 6) {
    res.status = RobustEllipseStatus::kTooFewPoints;
    res.message = "robust ellipse fit needs at least 6 points, got " + std::to_string(n);
    return res;
  }
  // Subsets take one point from each of five angular groups around the centroid, so they span
  // the visible arc and are rarely degenerate.
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  for (const auto& p : points) centroid += p;
  centroid /= n;
  std::vector<int> order(n);
  for (int i = 0; i < n; ++i) order[i] = i;
  std::vector<double> angle(n);
  for (int i = 0; i < n; ++i)
    angle[i] = std::atan2(points[i].y() - centroid.y(), points[i].x() - centroid.x());
  std::sort(order.begin(), order.end(), [&](int a, int b) { return angle[a] < angle[b]; });
  std::mt19937_64 rng(options.seed);
  EllipseFitOptions fit_options;
  fit_options.method = EllipseFitMethod::kHyperLS;
  std::vector<double> residual(n);
  double best_median = std::numeric_limits<double>::infinity();
  Conic best_conic = Conic::Zero();
  // Every other subset instead spans only a contiguous window of the angular order (half of
  // the points): when two ellipses own different arcs (a tilted gear shows its far end face's
  // corners on the side the axis leans to and its near face's elsewhere), subsets spread all
  // around always mix them, and the best mixed conic can outrank both.
  const int window = std::max(5, n / 2);
  const int rank_index =
      std::min(n - 1, static_cast<int>(options.rank_quantile * static_cast<double>(n)));
  for (int trial = 0; trial < options.lmeds_trials; ++trial) {
    std::vector<Eigen::Vector2d> subset;
    const bool windowed = trial % 2 == 1;
    const int start = windowed ? static_cast<int>(rng() % static_cast<uint64_t>(n)) : 0;
    const int span = windowed ? window : n;
    for (int g = 0; g < 5; ++g) {
      const int lo = g * span / 5, hi = std::max(lo + 1, (g + 1) * span / 5);
      const int pick = lo + static_cast<int>(rng() % static_cast<uint64_t>(hi - lo));
      subset.push_back(points[order[(start + pick) % n]]);
    }
    const EllipseFitResult fit = FitEllipse(subset, fit_options);
    if (!fit.ok()) continue;
    // Its rank statistic (Quantile's k-th smallest residual) beats the best so far only if more
    // than k residuals do: most subsets are decided by that count, without selecting.
    int below = 0;
    for (int i = 0; i < n; ++i) {
      residual[i] = SampsonDistance(fit.conic, points[i]);
      below += residual[i] < best_median;
    }
    if (below <= rank_index) continue;
    best_median = Quantile(residual, options.rank_quantile);
    best_conic = fit.conic;
  }
  if (!std::isfinite(best_median)) {
    res.status = RobustEllipseStatus::kNoEllipse;
    res.message = "no 5-point subset gave an ellipse (points degenerate or not elliptical)";
    return res;
  }
  // Inliers of the LMedS conic, then HyperLS refits with MAD-based rejection until stable.
  const double lmeds_sigma =
      (1.0 + 5.0 / (n - 5)) * best_median / HalfNormalQuantile(options.rank_quantile);
  res.inlier.assign(n, false);
  for (int i = 0; i < n; ++i)
    res.inlier[i] = SampsonDistance(best_conic, points[i]) <=
                    std::max(options.outlier_k * lmeds_sigma, options.outlier_floor_px);
  EllipseFitResult fit;
  for (int round = 0; round < options.max_rounds; ++round) {
    std::vector<Eigen::Vector2d> in;
    for (int i = 0; i < n; ++i)
      if (res.inlier[i]) in.push_back(points[i]);
    if (in.size() < 6) {
      res.status = RobustEllipseStatus::kTooFewInliers;
      res.message = "robust ellipse fit kept only " + std::to_string(in.size()) + " points";
      return res;
    }
    fit = FitEllipse(in, fit_options);
    if (!fit.ok()) {
      res.status = RobustEllipseStatus::kFitFailed;
      res.message = "HyperLS fit failed: " + fit.message;
      return res;
    }
    std::vector<double> in_res;
    for (int i = 0; i < n; ++i) {
      residual[i] = SampsonDistance(fit.conic, points[i]);
      if (res.inlier[i]) in_res.push_back(residual[i]);
    }
    res.robust_sigma_px = 1.4826 * Median(in_res);
    const double threshold =
        std::max(options.outlier_k * res.robust_sigma_px, options.outlier_floor_px);
    // A point far from the others along the arc (alone across an occluder, at a cut's edge)
    // pulls the conic onto itself: its own residual stays small whatever its error. Judged by
    // its studentised residual r/√(1 − h) instead, it must agree with what the rest predict.
    const std::vector<double> leverage = EllipseFitLeverages(fit.ellipse, in);
    const double max_leverage =
        std::max(options.max_leverage, 2.5 * 5.0 / static_cast<double>(in.size()));
    std::vector<double> in_leverage(n, 0.0);
    for (int i = 0, k = 0; i < n; ++i)
      if (res.inlier[i]) in_leverage[i] = leverage[k++];
    bool changed = false;
    for (int i = 0; i < n; ++i) {
      const double studentised = res.inlier[i]
                                     ? residual[i] / std::sqrt(std::max(1e-6, 1.0 - in_leverage[i]))
                                     : residual[i];
      // A point that alone decides part of the conic is not checked by any other: its error,
      // whatever it is, goes into the result unseen, so it is not relied on.
      const bool unchecked = res.inlier[i] && in_leverage[i] > max_leverage;
      const bool keep = studentised <= threshold && !unchecked;
      if (keep != res.inlier[i]) changed = true;
      res.inlier[i] = keep;
    }
    if (!changed) break;
  }
  res.num_inliers = static_cast<int>(std::count(res.inlier.begin(), res.inlier.end(), true));
  if (res.num_inliers < 6) {
    res.status = RobustEllipseStatus::kTooFewInliers;
    res.message = "robust ellipse fit kept only " + std::to_string(res.num_inliers) + " points";
    return res;
  }
  // The final conic is the HyperLS fit of the final inlier set.
  std::vector<Eigen::Vector2d> in;
  for (int i = 0; i < n; ++i)
    if (res.inlier[i]) in.push_back(points[i]);
  fit = FitEllipse(in, fit_options);
  if (!fit.ok()) {
    res.status = RobustEllipseStatus::kFitFailed;
    res.message = "HyperLS fit failed: " + fit.message;
    return res;
  }
  res.status = RobustEllipseStatus::kOk;
  res.conic = fit.conic;
  res.ellipse = fit.ellipse;
  res.rms_px = fit.rms_residual_px;
  return res;
}

void RobustEllipseOptions::Validate() const {
  const OptionChecks check("robust ellipse options");
  check.AtLeast(lmeds_trials, 1, "lmeds_trials");
  check.Within(rank_quantile, 0.05, 1.0, "rank_quantile");
  check.Positive(outlier_k, "outlier_k");
  check.NonNegative(outlier_floor_px, "outlier_floor_px");
  check.Within(max_leverage, 0.0, 1.0, "max_leverage");
  check.AtLeast(max_rounds, 0, "max_rounds");
}

}  // namespace circlemetry
