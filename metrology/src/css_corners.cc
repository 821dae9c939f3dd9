#include "circlemetry/metrology/css_corners.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "circlemetry/core/math_constants.h"
#include "circlemetry/core/option_checks.h"

namespace circlemetry {
namespace {

// Derivative-of-Gaussian kernels normalised so that they are exact on polynomials of degree ≤ 2
// (the truncated, sampled Gaussian is not): d1 gives x' of a line, d2 gives x'' of a parabola.
struct DerivativeKernels {
  int half_width = 0;
  std::vector<double> d1, d2;  // index k + half_width for offset k
};

DerivativeKernels MakeKernels(double sigma) {
  DerivativeKernels k;
  k.half_width = std::max(2, static_cast<int>(std::ceil(3.5 * sigma)));
  const int w = k.half_width;
  std::vector<double> g(2 * w + 1);
  double sum_g = 0, sum_k2g = 0;
  for (int i = -w; i <= w; ++i) {
    g[i + w] = std::exp(-0.5 * i * i / (sigma * sigma));
    sum_g += g[i + w];
    sum_k2g += i * i * g[i + w];
  }
  const double mu = sum_k2g / sum_g;
  double norm1 = 0, norm2 = 0;
  k.d1.resize(2 * w + 1);
  k.d2.resize(2 * w + 1);
  for (int i = -w; i <= w; ++i) {
    k.d1[i + w] = i * g[i + w];
    k.d2[i + w] = (i * i - mu) * g[i + w];
    norm1 += i * k.d1[i + w];
    norm2 += i * i * k.d2[i + w];
  }
  for (int i = 0; i <= 2 * w; ++i) {
    k.d1[i] /= norm1;
    k.d2[i] *= 2.0 / norm2;
  }
  return k;
}

// Sample i of the curve extended beyond its ends: wrap-around for loops, point reflection about
// the end sample for open curves (keeps the end tangent, adds no spurious curvature).
Eigen::Vector2d Extended(const std::vector<Eigen::Vector2d>& c, bool closed, int i) {
  const int n = static_cast<int>(c.size());
  if (closed) return c[((i % n) + n) % n];
  if (i < 0) {
    const int j = std::min(-i, n - 1);
    return 2.0 * c[0] - c[j];
  }
  if (i >= n) {
    const int j = std::max(n - 1 - (i - (n - 1)), 0);
    return 2.0 * c[n - 1] - c[j];
  }
  return c[i];
}

// Arm direction from corner i towards decreasing (dir = −1) or increasing (+1) index, up to
// `len` samples: the mean of unit vectors to the arm samples, which follows the arm near the
// corner better than a single chord.
Eigen::Vector2d ArmDirection(const std::vector<Eigen::Vector2d>& c, bool closed, int i, int dir,
                             int len) {
  const int n = static_cast<int>(c.size());
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  for (int s = 2; s <= len; ++s) {
    int j = i + dir * s;
    if (!closed && (j < 0 || j >= n)) break;
    j = ((j % n) + n) % n;
    const Eigen::Vector2d d = c[j] - c[i];
    const double norm = d.norm();
    if (norm > 1e-9) sum += d / norm;
  }
  const double norm = sum.norm();
  return norm > 1e-12 ? Eigen::Vector2d(sum / norm) : Eigen::Vector2d::Zero();
}

double AngleDeg(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  if (a.isZero() || b.isZero()) return 180.0;
  return std::acos(std::clamp(a.dot(b), -1.0, 1.0)) * 180.0 / kPi;
}

}  // namespace

namespace {

// Curvature of the curve smoothed by the kernels' Gaussian, at sample i.
double CurvatureAt(const std::vector<Eigen::Vector2d>& curve, bool closed,
                   const DerivativeKernels& k, int i) {
  const int n = static_cast<int>(curve.size());
  const int w = k.half_width;
  Eigen::Vector2d d1 = Eigen::Vector2d::Zero(), d2 = Eigen::Vector2d::Zero();
  // Relative to the sample itself, so large pixel coordinates lose no precision.
  const Eigen::Vector2d origin = curve[i];
  if (i - w >= 0 && i + w < n) {
    // Inside the curve (most samples): the same sums without the extension's tests.
    const Eigen::Vector2d* c = curve.data() + i;
    for (int j = -w; j <= w; ++j) {
      const Eigen::Vector2d p = c[j] - origin;
      d1 += k.d1[j + w] * p;
      d2 += k.d2[j + w] * p;
    }
  } else {
    for (int j = -w; j <= w; ++j) {
      const Eigen::Vector2d p = Extended(curve, closed, i + j) - origin;
      d1 += k.d1[j + w] * p;
      d2 += k.d2[j + w] * p;
    }
  }
  const double speed2 = d1.squaredNorm();
  return speed2 > 1e-20 ? (d1.x() * d2.y() - d2.x() * d1.y()) / std::pow(speed2, 1.5) : 0.0;
}

}  // namespace

std::vector<double> CurveCurvature(const std::vector<Eigen::Vector2d>& curve, bool closed,
                                   double sigma) {
  if (!(sigma > 0.0)) throw std::invalid_argument("CurveCurvature: sigma must be positive");
  const int n = static_cast<int>(curve.size());
  if (n < 3) return {};
  const DerivativeKernels k = MakeKernels(sigma);
  std::vector<double> kappa(n);
  for (int i = 0; i < n; ++i) kappa[i] = CurvatureAt(curve, closed, k, i);
  return kappa;
}

std::vector<CssCorner> DetectCssCorners(const std::vector<Eigen::Vector2d>& curve, bool closed,
                                        const CssOptions& options,
                                        const std::vector<Eigen::Vector2d>& connection_points) {
  options.Validate();
  const int n = static_cast<int>(curve.size());
  const int min_len = static_cast<int>(std::ceil(4 * options.sigma_high)) + 3;
  if (n < min_len) return {};
  const std::vector<double> kh = CurveCurvature(curve, closed, options.sigma_high);
  auto abs_k = [&](int i) {
    if (closed) i = ((i % n) + n) % n;
    return std::abs(kh[i]);
  };

  // Candidates: local maxima of |κ(σ_high)| that pass the ROS tests. Open curves' end samples
  // are no corners (their neighbourhood is half invented by the padding).
  const int end_margin = closed ? 0 : std::max(2, static_cast<int>(std::ceil(options.sigma_high)));
  std::vector<int> candidates;
  for (int i = end_margin; i < n - end_margin; ++i) {
    const double v = abs_k(i);
    const bool has_prev = closed || i > 0, has_next = closed || i + 1 < n;
    if ((has_prev && abs_k(i - 1) >= v) || (has_next && abs_k(i + 1) > v)) continue;
    if (v < options.min_curvature || v <= 0.0) continue;
    // Region of support: walk down to the neighbouring minima.
    int left = i, right = i;
    for (int step = 0; step < n; ++step) {
      if (!closed && left == 0) break;
      if (abs_k(left - 1) > abs_k(left)) break;
      --left;
    }
    for (int step = 0; step < n; ++step) {
      if (!closed && right == n - 1) break;
      if (abs_k(right + 1) > abs_k(right)) break;
      ++right;
    }
    double sum = 0;
    for (int j = left; j <= right; ++j) sum += abs_k(j);
    const double mean_ros = sum / (right - left + 1);
    const double larger_min = std::max(abs_k(left), abs_k(right));
    if (v < options.ros_ratio_c * mean_ros) continue;
    if (v < options.minima_ratio_k * larger_min) continue;
    candidates.push_back(i);
  }

  // Angle test with arms bounded by the neighbouring corners, until nothing changes.
  bool changed = true;
  std::vector<double> angles(candidates.size(), 0.0);
  while (changed && !candidates.empty()) {
    changed = false;
    angles.assign(candidates.size(), 0.0);
    std::vector<int> kept;
    const int m = static_cast<int>(candidates.size());
    std::vector<double> kept_angles;
    for (int c = 0; c < m; ++c) {
      const int i = candidates[c];
      int prev_gap = options.max_arm_samples, next_gap = options.max_arm_samples;
      if (m > 1 || closed) {
        if (c > 0)
          prev_gap = std::min(prev_gap, i - candidates[c - 1]);
        else if (closed && m > 1)
          prev_gap = std::min(prev_gap, i + n - candidates[m - 1]);
        if (c + 1 < m)
          next_gap = std::min(next_gap, candidates[c + 1] - i);
        else if (closed && m > 1)
          next_gap = std::min(next_gap, candidates[0] + n - i);
      }
      const Eigen::Vector2d a = ArmDirection(curve, closed, i, -1, std::max(prev_gap, 3));
      const Eigen::Vector2d b = ArmDirection(curve, closed, i, +1, std::max(next_gap, 3));
      const double angle = AngleDeg(a, b);
      if (angle > options.max_angle_deg) {
        changed = true;
        continue;
      }
      kept.push_back(i);
      kept_angles.push_back(angle);
    }
    candidates.swap(kept);
    angles.swap(kept_angles);
  }

  // Localisation at σ_low, then the t1 and t2 rules. The fine curvature is needed only near the
  // candidates, a few samples of a chain of hundreds: it is computed there alone.
  const DerivativeKernels low = MakeKernels(options.sigma_low);
  const int window = std::max(1, static_cast<int>(std::lround(options.sigma_high)));
  std::vector<CssCorner> corners;
  for (size_t c = 0; c < candidates.size(); ++c) {
    const int i = candidates[c];
    int best = i;
    double best_v = -1.0, best_k = 0.0;
    for (int j = i - window; j <= i + window; ++j) {
      if (!closed && (j < 0 || j >= n)) continue;
      const int jj = ((j % n) + n) % n;
      const double kl = CurvatureAt(curve, closed, low, jj);
      // Same turning direction as at the coarse scale only.
      if (kl * kh[i] <= 0.0) continue;
      if (std::abs(kl) > best_v) {
        best_v = std::abs(kl);
        best_k = kl;
        best = jj;
      }
    }
    if (best_v < 0.0) continue;
    if ((curve[best] - curve[i]).norm() > options.t1_px) continue;
    bool near_joint = false;
    for (const auto& q : connection_points) {
      if ((q - curve[best]).norm() < options.t2_px) {
        near_joint = true;
        break;
      }
    }
    if (near_joint) continue;
    CssCorner corner;
    corner.index = best;
    corner.position = curve[best];
    corner.curvature = best_k;
    corner.curvature_high = kh[i];
    corner.angle_deg = angles[c];
    corners.push_back(corner);
  }
  return corners;
}

void CssOptions::Validate() const {
  const OptionChecks check("CSS options");
  check.Positive(sigma_high, "sigma_high");
  check.Positive(sigma_low, "sigma_low");
  check.Require(sigma_low <= sigma_high, "sigma_low must not exceed sigma_high");
  check.Positive(ros_ratio_c, "ros_ratio_c");
  check.Positive(minima_ratio_k, "minima_ratio_k");
  check.NonNegative(min_curvature, "min_curvature");
  check.Within(max_angle_deg, 0.0, 180.0, "max_angle_deg");
  check.AtLeast(max_arm_samples, 2, "max_arm_samples");
  check.NonNegative(t1_px, "t1_px");
  check.NonNegative(t2_px, "t2_px");
}

}  // namespace circlemetry
