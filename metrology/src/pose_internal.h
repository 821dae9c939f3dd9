// Helpers shared by the pose, sphere and link modules (private to circlemetry_metrology).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "circlemetry/core/errors.h"

namespace circlemetry::internal {

// Throws InputError naming `what` unless K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0.
inline void ValidateK(const Eigen::Matrix3d& K, const std::string& what) {
  if (!K.allFinite() || !(K(0, 0) > 0.0) || !(K(1, 1) > 0.0) || K(1, 0) != 0.0 || K(2, 0) != 0.0 ||
      K(2, 1) != 0.0 || K(2, 2) != 1.0) {
    throw InputError(what + ": K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0");
  }
}

inline void ValidateRadius(double radius_mm, const std::string& what) {
  if (!std::isfinite(radius_mm) || !(radius_mm > 0.0)) {
    throw InputError(what + ": radius must be positive and finite, got " +
                     std::to_string(radius_mm));
  }
}

// First-order geometric (Sampson) distance of a pixel to a conic.
inline double SampsonDistancePx(const Eigen::Matrix3d& Q, const Eigen::Vector2d& p) {
  const Eigen::Vector3d x(p.x(), p.y(), 1.0);
  const Eigen::Vector3d g = Q * x;
  const double grad = 2.0 * std::hypot(g.x(), g.y());
  return grad > 0.0 ? x.dot(g) / grad : std::abs(x.dot(g));
}

// Central-difference Jacobian of f (points → vector of size m) with respect to every coordinate of
// every point: m × 2N, columns ordered (x0, y0, x1, y1, ...). f must succeed at all perturbed
// inputs; it returns false otherwise and the caller reports the failure.
inline bool PointJacobian(
    const std::vector<Eigen::Vector2d>& points, int m, double step,
    const std::function<bool(const std::vector<Eigen::Vector2d>&, Eigen::VectorXd*)>& f,
    Eigen::MatrixXd* J) {
  J->resize(m, 2 * static_cast<int>(points.size()));
  std::vector<Eigen::Vector2d> perturbed = points;
  Eigen::VectorXd plus(m), minus(m);
  for (size_t i = 0; i < points.size(); ++i) {
    for (int c = 0; c < 2; ++c) {
      perturbed[i][c] = points[i][c] + step;
      if (!f(perturbed, &plus)) return false;
      perturbed[i][c] = points[i][c] - step;
      if (!f(perturbed, &minus)) return false;
      perturbed[i][c] = points[i][c];
      J->col(2 * static_cast<int>(i) + c) = (plus - minus) / (2.0 * step);
    }
  }
  return true;
}

}  // namespace circlemetry::internal
