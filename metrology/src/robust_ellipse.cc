#include "circlemetry/metrology/robust_ellipse.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "circlemetry/calib/ellipse_fit.h"
#include "circlemetry/calib/robust_statistics.h"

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

}  // namespace

RobustEllipseResult FitEllipseRobust(const std::vector<Eigen::Vector2d>& points,
                                     const RobustEllipseOptions& options) {
  RobustEllipseResult res;
  const int n = static_cast<int>(points.size());
  if (n < 6) {
    res.reason = "robust ellipse fit needs at least 6 points, got " + std::to_string(n);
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
    for (int i = 0; i < n; ++i) residual[i] = SampsonDistance(fit.conic, points[i]);
    const double med = Quantile(residual, options.rank_quantile);
    if (med < best_median) {
      best_median = med;
      best_conic = fit.conic;
    }
  }
  if (!std::isfinite(best_median)) {
    res.reason = "no 5-point subset gave an ellipse (points degenerate or not elliptical)";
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
      res.reason = "robust ellipse fit kept only " + std::to_string(in.size()) + " points";
      return res;
    }
    fit = FitEllipse(in, fit_options);
    if (!fit.ok()) {
      res.reason = "HyperLS fit failed: " + fit.message;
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
    bool changed = false;
    for (int i = 0; i < n; ++i) {
      const bool keep = residual[i] <= threshold;
      if (keep != res.inlier[i]) changed = true;
      res.inlier[i] = keep;
    }
    if (!changed) break;
  }
  res.num_inliers = static_cast<int>(std::count(res.inlier.begin(), res.inlier.end(), true));
  if (res.num_inliers < 6) {
    res.reason = "robust ellipse fit kept only " + std::to_string(res.num_inliers) + " points";
    return res;
  }
  // The final conic is the HyperLS fit of the final inlier set.
  std::vector<Eigen::Vector2d> in;
  for (int i = 0; i < n; ++i)
    if (res.inlier[i]) in.push_back(points[i]);
  fit = FitEllipse(in, fit_options);
  if (!fit.ok()) {
    res.reason = "HyperLS fit failed: " + fit.message;
    return res;
  }
  res.ok = true;
  res.conic = fit.conic;
  res.ellipse = fit.ellipse;
  res.rms_px = fit.rms_residual_px;
  return res;
}

}  // namespace circlemetry
