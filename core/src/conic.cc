#include "circlemetry/core/conic.h"

#include <Eigen/Dense>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "circlemetry/core/math_constants.h"

namespace circlemetry {
namespace {

Eigen::Matrix3d Symmetrized(const Eigen::Matrix3d& Q) { return 0.5 * (Q + Q.transpose()); }

// Scales by a positive factor only (keeps the inside/outside sign of xᵀQx).
Conic ScaledToUnitNorm(const Conic& Q) {
  const double n = Q.norm();
  if (!(n > 0.0) || !std::isfinite(n)) return Q;
  return Q / n;
}

}  // namespace

Conic NormalizeConic(const Conic& Q) {
  Conic S = ScaledToUnitNorm(Symmetrized(Q));
  if (S(0, 0) + S(1, 1) < 0.0) S = -S;
  return S;
}

Conic ConicFromEllipse(const EllipseParams& e) {
  if (!std::isfinite(e.cx) || !std::isfinite(e.cy) || !std::isfinite(e.a) || !std::isfinite(e.b) ||
      !std::isfinite(e.angle_rad)) {
    throw std::invalid_argument("ConicFromEllipse: ellipse parameters must be finite");
  }
  if (!(e.b > 0.0) || e.a < e.b) {
    throw std::invalid_argument("ConicFromEllipse: semi-axes must satisfy a >= b > 0, got a = " +
                                std::to_string(e.a) + ", b = " + std::to_string(e.b));
  }
  // (x−c)ᵀ R diag(1/a², 1/b²) Rᵀ (x−c) − 1 = 0, written as a 3×3 matrix. Scaling by a·b keeps the
  // entries of order 1 before the final normalisation.
  const double ca = std::cos(e.angle_rad), sa = std::sin(e.angle_rad);
  Eigen::Matrix2d R;
  R << ca, -sa, sa, ca;
  const Eigen::Matrix2d A = R * Eigen::Vector2d(e.b / e.a, e.a / e.b).asDiagonal() * R.transpose();
  const Eigen::Vector2d c = e.center();
  Conic Q;
  Q.topLeftCorner<2, 2>() = A;
  const Eigen::Vector2d Ac = -A * c;
  Q.topRightCorner<2, 1>() = Ac;
  Q.bottomLeftCorner<1, 2>() = Ac.transpose();
  Q(2, 2) = c.dot(A * c) - e.a * e.b;
  return NormalizeConic(Q);
}

EllipseFromConicResult EllipseFromConic(const Conic& Q_in) {
  EllipseFromConicResult result;
  if (!Q_in.allFinite()) {
    result.status = EllipseFromConicStatus::kNonFinite;
    result.message = "conic has non-finite entries";
    return result;
  }
  if (!(Q_in.norm() > 0.0)) {
    result.status = EllipseFromConicStatus::kZero;
    result.message = "conic is zero";
    return result;
  }
  const Conic Q = NormalizeConic(Q_in);  // now trace of the 2×2 block ≥ 0
  const Eigen::Matrix2d A = Q.topLeftCorner<2, 2>();
  const Eigen::Vector2d b = Q.topRightCorner<2, 1>();
  const double det2 = A.determinant();
  // AC − B² relative to the size of the block: ≤ 0 is a hyperbola or parabola.
  const double block_scale = A.squaredNorm();
  if (!(det2 > 1e-14 * block_scale) || !(block_scale > 0.0)) {
    result.status = EllipseFromConicStatus::kNotAnEllipse;
    result.message = det2 < 0.0 ? "conic is a hyperbola (AC - B^2 < 0)"
                                : "conic is a parabola or degenerate (AC - B^2 = 0)";
    return result;
  }
  const Eigen::Vector2d c = -A.ldlt().solve(b);
  // Value of the conic at its centre: the ellipse is (x−c)ᵀ A (x−c) = −f_c.
  const double f_c = b.dot(c) + Q(2, 2);
  if (!(f_c < 0.0)) {
    result.status =
        f_c == 0.0 ? EllipseFromConicStatus::kDegenerate : EllipseFromConicStatus::kImaginary;
    result.message = f_c == 0.0 ? "conic is degenerate (a single point)"
                                : "conic is an imaginary ellipse (no real points)";
    return result;
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(A);
  const double l_min = eig.eigenvalues()(0), l_max = eig.eigenvalues()(1);
  EllipseParams e;
  e.cx = c.x();
  e.cy = c.y();
  e.a = std::sqrt(-f_c / l_min);
  e.b = std::sqrt(-f_c / l_max);
  // Major axis = eigenvector of the smaller eigenvalue. Computed from the closed form of the 2×2
  // eigenvector angle, which is exact for circles too (angle 0).
  double angle = 0.5 * std::atan2(2.0 * A(0, 1), A(0, 0) - A(1, 1));  // direction of l_max
  angle += 0.5 * kPi;                                                 // direction of l_min
  if (l_max - l_min <= 1e-15 * l_max) angle = 0.0;
  while (angle > 0.5 * kPi) angle -= kPi;
  while (angle <= -0.5 * kPi) angle += kPi;
  e.angle_rad = angle;
  if (!std::isfinite(e.a) || !std::isfinite(e.b)) {
    result.status = EllipseFromConicStatus::kDegenerate;
    result.message = "ellipse axes are not finite";
    return result;
  }
  result.status = EllipseFromConicStatus::kOk;
  result.ellipse = e;
  return result;
}

bool IsEllipse(const Conic& Q) { return EllipseFromConic(Q).ellipse.has_value(); }

Eigen::Vector3d Pole(const Conic& Q, const Eigen::Vector3d& line) {
  // Q⁻¹ l up to scale = adj(Q) l: no division, defined even for singular Q.
  const Eigen::Matrix3d S = Symmetrized(Q);
  Eigen::Matrix3d adj;
  adj(0, 0) = S(1, 1) * S(2, 2) - S(1, 2) * S(2, 1);
  adj(0, 1) = S(0, 2) * S(2, 1) - S(0, 1) * S(2, 2);
  adj(0, 2) = S(0, 1) * S(1, 2) - S(0, 2) * S(1, 1);
  adj(1, 0) = adj(0, 1);
  adj(1, 1) = S(0, 0) * S(2, 2) - S(0, 2) * S(2, 0);
  adj(1, 2) = S(0, 2) * S(1, 0) - S(0, 0) * S(1, 2);
  adj(2, 0) = adj(0, 2);
  adj(2, 1) = adj(1, 2);
  adj(2, 2) = S(0, 0) * S(1, 1) - S(0, 1) * S(1, 0);
  const double det = S.row(0).dot(adj.col(0));
  // Return Q⁻¹ l itself (not just a multiple) when Q is invertible, as documented.
  if (det != 0.0 && std::isfinite(det)) return adj * line / det;
  return adj * line;
}

Eigen::Vector3d Polar(const Conic& Q, const Eigen::Vector3d& point) {
  return Symmetrized(Q) * point;
}

Eigen::Vector2d ConicCenter(const Conic& Q) {
  // Solving the 2×2 system A c = −b is the same as dehomogenising Q⁻¹ (0,0,1)ᵀ, with better
  // conditioning for conics in large pixel coordinates.
  const Eigen::Matrix3d S = Symmetrized(Q);
  const Eigen::Matrix2d A = S.topLeftCorner<2, 2>();
  const double det2 = A.determinant();
  if (!(std::abs(det2) > 1e-300) || !std::isfinite(det2) ||
      std::abs(det2) <= 1e-15 * A.squaredNorm()) {
    throw std::invalid_argument(
        "ConicCenter: conic has no finite centre (parabola or degenerate, AC - B^2 = 0)");
  }
  Eigen::Matrix2d Ainv;
  Ainv << A(1, 1), -A(0, 1), -A(1, 0), A(0, 0);
  Ainv /= det2;
  return -Ainv * S.topRightCorner<2, 1>();
}

double ConicValue(const Conic& Q, const Eigen::Vector2d& p) {
  const Eigen::Vector3d x(p.x(), p.y(), 1.0);
  return x.dot(Symmetrized(Q) * x);
}

Conic TransformConic(const Conic& Q, const Eigen::Matrix3d& H) {
  const Eigen::PartialPivLU<Eigen::Matrix3d> lu(H);
  if (!(std::abs(lu.determinant()) > 0.0)) {
    throw std::invalid_argument("TransformConic: homography H is singular");
  }
  const Eigen::Matrix3d Hinv = lu.inverse();
  return ScaledToUnitNorm(Symmetrized(Hinv.transpose() * Symmetrized(Q) * Hinv));
}

double ConicAngle(const Conic& Q1, const Conic& Q2) {
  const Eigen::Matrix3d a = Q1 / Q1.norm();
  Eigen::Matrix3d b = Q2 / Q2.norm();
  if ((a.array() * b.array()).sum() < 0.0) b = -b;
  // 2·asin(‖a − b‖/2) is accurate for tiny angles where acos(a·b) is not.
  return 2.0 * std::asin(std::min(1.0, 0.5 * (a - b).norm()));
}

Conic ImageOfCircle(const Eigen::Matrix3d& H, double radius) {
  if (!(radius > 0.0) || !std::isfinite(radius)) {
    throw std::invalid_argument("ImageOfCircle: radius must be positive and finite, got " +
                                std::to_string(radius));
  }
  const Conic C = Eigen::Vector3d(1.0, 1.0, -radius * radius).asDiagonal();
  return TransformConic(C, H);
}

Eigen::Vector2d ImageOfCircleCenter(const Eigen::Matrix3d& H) {
  if (!(std::abs(H(2, 2)) > 0.0)) {
    throw std::invalid_argument("ImageOfCircleCenter: the circle centre maps to infinity");
  }
  return H.col(2).hnormalized();
}

Eigen::Vector2d ImageOfCircleEllipseCenter(const Eigen::Matrix3d& H, double radius) {
  const double r2 = radius * radius;
  const Eigen::Vector3d c = r2 * (H(2, 0) * H.col(0) + H(2, 1) * H.col(1)) - H(2, 2) * H.col(2);
  if (!(std::abs(c.z()) > 0.0)) {
    throw std::invalid_argument("ImageOfCircleEllipseCenter: the ellipse centre is at infinity");
  }
  return c.hnormalized();
}

Eigen::Matrix3d PlaneHomography(const Eigen::Matrix3d& K,
                                const Eigen::Matrix3d& R_camera_from_plane,
                                const Eigen::Vector3d& t_camera_from_plane) {
  Eigen::Matrix3d M;
  M.col(0) = R_camera_from_plane.col(0);
  M.col(1) = R_camera_from_plane.col(1);
  M.col(2) = t_camera_from_plane;
  return K * M;
}

}  // namespace circlemetry
