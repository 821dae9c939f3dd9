// Conics: the exact geometry of circles and their images (docs/design.md#the-physics,
// docs/algorithms.md#conic-geometry).
//
// A conic is a symmetric 3×3 matrix Q with xᵀ Q x = 0 for homogeneous pixels x = (u, v, 1), pixels
// in OpenCV's convention. Q is defined up to scale; functions here never assume a particular sign
// or normalisation unless they say so.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>

#include "circlemetry/core/enum_names.h"

namespace circlemetry {

using Conic = Eigen::Matrix3d;

// Geometric parameters of an ellipse. angle_rad is the direction of the semi-major axis a, measured
// from +x towards +y (image y down), in (−π/2, π/2]. a ≥ b > 0.
struct EllipseParams {
  double cx = 0.0, cy = 0.0;
  double a = 0.0, b = 0.0;
  double angle_rad = 0.0;
  Eigen::Vector2d center() const { return {cx, cy}; }
};

// The conic of an ellipse, normalised to ‖Q‖_F = 1 with the sign that makes the upper-left 2×2
// block positive definite, so xᵀQx < 0 inside, > 0 outside (a sign that, unlike Q(2,2)'s, does not
// depend on where the origin is). Throws std::invalid_argument unless a ≥ b > 0 and all finite.
Conic ConicFromEllipse(const EllipseParams& e);
// The same normalisation applied to any conic: ‖Q‖_F = 1 and Q(0,0) + Q(1,1) ≥ 0. Returns Q
// unchanged when it is zero or not finite.
Conic NormalizeConic(const Conic& Q);
// Why a conic is not a real, non-degenerate ellipse.
enum class EllipseFromConicStatus {
  kOk,
  kNonFinite,     // an entry is NaN or infinite
  kZero,          // every entry is zero
  kNotAnEllipse,  // a hyperbola or a parabola (AC − B² ≤ 0)
  kImaginary,     // an ellipse with no real points
  kDegenerate,    // a single point, or axes that are not finite
};
template <>
struct EnumNameTable<EllipseFromConicStatus> {
  static constexpr std::string_view kWhat = "conic-to-ellipse status";
  static constexpr std::array<std::pair<EllipseFromConicStatus, std::string_view>, 6> kNames = {{
      {EllipseFromConicStatus::kOk, "ok"},
      {EllipseFromConicStatus::kNonFinite, "non_finite"},
      {EllipseFromConicStatus::kZero, "zero"},
      {EllipseFromConicStatus::kNotAnEllipse, "not_an_ellipse"},
      {EllipseFromConicStatus::kImaginary, "imaginary"},
      {EllipseFromConicStatus::kDegenerate, "degenerate"},
  }};
};

// Ellipse parameters of a conic; `ellipse` is empty (and `message` says why) unless ok().
struct EllipseFromConicResult {
  EllipseFromConicStatus status = EllipseFromConicStatus::kNonFinite;
  std::string message;  // why not, when !ok()
  std::optional<EllipseParams> ellipse;
  bool ok() const { return status == EllipseFromConicStatus::kOk; }
};
EllipseFromConicResult EllipseFromConic(const Conic& Q);
// True when Q is a real non-degenerate ellipse.
bool IsEllipse(const Conic& Q);

// Centre of the conic: the pole of the line at infinity, Q⁻¹ (0,0,1)ᵀ, dehomogenised.
Eigen::Vector2d ConicCenter(const Conic& Q);
// Pole of a line l (homogeneous 3-vector) with respect to Q: Q⁻¹ l (homogeneous).
Eigen::Vector3d Pole(const Conic& Q, const Eigen::Vector3d& line);
// Polar line of a point x (homogeneous) with respect to Q: Q x.
Eigen::Vector3d Polar(const Conic& Q, const Eigen::Vector3d& point);
// Algebraic value xᵀ Q x at a pixel.
double ConicValue(const Conic& Q, const Eigen::Vector2d& p);
// Transform of a conic under a point homography x' = H x: Q' = H⁻ᵀ Q H⁻¹, symmetrised and scaled to
// ‖Q'‖_F = 1 by a positive factor (so the sign of xᵀQx at corresponding points is preserved).
Conic TransformConic(const Conic& Q, const Eigen::Matrix3d& H);
// Scale-free comparison: the angle (rad) between Q1 and Q2 as unit 9-vectors, sign-insensitive.
double ConicAngle(const Conic& Q1, const Conic& Q2);

// Image of a circle of radius r centred at the origin of a plane, under the plane→image homography
// H (plane points (X, Y, 1) → pixels): Q = H⁻ᵀ diag(1, 1, −r²) H⁻¹, scaled to ‖Q‖_F = 1 by a
// positive factor (inside the image of the disc xᵀQx < 0).
Conic ImageOfCircle(const Eigen::Matrix3d& H, double radius);
// The ellipse centre of that image in closed form
// (docs/algorithms.md#ellipse-centre-versus-image-of-the-centre): with H = [h1 h2 h3] and h3j the
// third component of hj, c ≅ r²(h31 h1 + h32 h2) − h33 h3. Equals ConicCenter(ImageOfCircle(H, r)).
Eigen::Vector2d ImageOfCircleEllipseCenter(const Eigen::Matrix3d& H, double radius);
// Image of that circle's centre: H (0,0,1)ᵀ dehomogenised — not the ellipse centre.
Eigen::Vector2d ImageOfCircleCenter(const Eigen::Matrix3d& H);
// Plane→image homography K [r1 r2 t] of the plane z = 0 of a frame with pose camera_from_plane
// (rotation R, translation t in mm).
Eigen::Matrix3d PlaneHomography(const Eigen::Matrix3d& K,
                                const Eigen::Matrix3d& R_camera_from_plane,
                                const Eigen::Vector3d& t_camera_from_plane);

}  // namespace circlemetry
