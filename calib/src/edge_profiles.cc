#include "edge_profiles.h"

namespace circlemetry::edge_profiles {

double NearestDistance(const std::vector<Neighbour>& neighbours, const Eigen::Vector2d& x) {
  double best = std::numeric_limits<double>::infinity();
  for (const Neighbour& q : neighbours) best = std::min(best, q.Distance(x));
  return best;
}

double NeighbourCoverage(const std::vector<Neighbour>& neighbours, const Eigen::Vector2d& x,
                         double sigma) {
  if (!(sigma > 0)) return 0.0;
  double f = 0;
  for (const Neighbour& q : neighbours) {
    const double z = q.Distance(x) / sigma;
    if (z < 6) f += 0.5 * std::erfc(z / M_SQRT2);  // beyond: < 1e-9
  }
  return f;
}

double OwnTail(double x_px, double sigma) {
  const double x = x_px / sigma;
  return sigma * (std::exp(-0.5 * x * x) / std::sqrt(2 * M_PI) - x * 0.5 * std::erfc(x / M_SQRT2));
}

bool FinishTruncatedProfile(const TruncatedProfile& t, double background, EdgeSample* out,
                            double* inner_spread) {
  const int m = t.v.size();
  double fi = 0;
  for (int j = 0; j < t.plateau; ++j) fi += t.f[j] / t.plateau;
  // Corrected samples v + C·f with C = background − inner level (corrected as well).
  const double inner_level = (t.inner_level + background * fi) / (1 + fi);
  const double contrast = background - inner_level;
  if (contrast == 0) return false;
  const double inv = 1.0 / contrast;
  std::vector<double> q(m);
  for (int j = 0; j < m; ++j) q[j] = (t.v[j] + contrast * t.f[j] - inner_level) * inv;
  double integral = 0;
  for (int j = 0; j < m; ++j) integral += q[j];
  integral = (integral - 0.5 * (q[0] + q[m - 1])) * t.step;
  const double s_end = t.s_end();
  double e = s_end - integral;
  if (t.sigma > 0) {
    for (int it = 0; it < 4; ++it) e = s_end - integral + OwnTail(s_end - e, t.sigma);
  }
  if (!(e > t.s_begin + t.step && e < s_end - t.step)) return false;
  // The width of the step from both sides, and from its inner half alone, which no neighbour
  // and no truncation reaches.
  double var = 0, var_in = 0, mass_in = 0;
  for (int j = 0; j + 1 < m; ++j) {
    const double u = t.s_begin + (j + 0.5) * t.step - e, dq = q[j + 1] - q[j];
    var += u * u * dq;
    if (u < 0) {
      var_in += u * u * dq;
      mass_in += dq;
    }
  }
  out->point = t.p + e * t.n;
  out->contrast = contrast;
  out->spread = std::sqrt(std::max(0.0, var));
  out->outer_level = background;
  *inner_spread = mass_in > 0 ? std::sqrt(std::max(0.0, var_in / mass_in)) : 0.0;
  return true;
}

double FreeRun(const Eigen::Vector2d& p, const Eigen::Vector2d& n,
               const std::vector<Neighbour>& neighbours) {
  double best = std::numeric_limits<double>::infinity();
  for (const Neighbour& q : neighbours) {
    // The ray in the frame where the ellipse is the unit circle: |o + t·r| = 1.
    const Eigen::Vector2d o = q.Local(p - q.center), r = q.Local(n);
    const double A = r.squaredNorm(), B = o.dot(r), C = o.squaredNorm() - 1;
    if (C <= 0) return 0.0;
    const double disc = B * B - A * C;
    if (disc < 0 || B >= 0) continue;  // misses, or the ellipse is behind
    best = std::min(best, (-B - std::sqrt(disc)) / A);
  }
  return best;
}

double EquidistantPoint(const Eigen::Vector2d& p, const Eigen::Vector2d& n,
                        const std::vector<Neighbour>& neighbours, double limit) {
  const double run = FreeRun(p, n, neighbours);
  if (run <= 0) return 0.0;
  if (run >= 2 * limit && NearestDistance(neighbours, p + limit * n) >= limit) return limit;
  double lo = 0, hi = std::min(run, 2 * limit);
  for (int it = 0; it < 16; ++it) {  // to 2·limit / 65536
    const double mid = 0.5 * (lo + hi);
    (NearestDistance(neighbours, p + mid * n) > mid ? lo : hi) = mid;
  }
  return std::min(limit, 0.5 * (lo + hi));
}

double QuantileAlong(std::vector<double> v, double q, double direction) {
  for (double& x : v) x *= direction;
  return direction * Quantile(std::move(v), q);
}

double BackgroundLevel(const std::vector<double>& free_levels, std::vector<double> all_levels,
                       double direction) {
  constexpr size_t kEnoughFree = 6;
  if (free_levels.size() >= kEnoughFree) return Median(free_levels);
  return QuantileAlong(std::move(all_levels), 0.9, direction);
}

}  // namespace circlemetry::edge_profiles
