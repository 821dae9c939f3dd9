// The image of a physical circle through a full camera model (perspective + lens distortion), and
// the centre that an estimator would measure on it. This is the predicted measurement of the
// calibration methods and the truth of the synthetic generator, so both use this one code path.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "circlemetry/core/camera.h"
#include "circlemetry/core/conic.h"

namespace circlemetry {

// A circle in 3-D: centre and unit normal in the camera frame (mm), radius (mm).
struct Circle3d {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double radius = 1.0;
};

// Circle of radius r centred at `center_in_plane` (z = 0) of a plane with pose camera_from_plane.
Circle3d CircleOnPlane(const Eigen::Matrix3d& R_camera_from_plane,
                       const Eigen::Vector3d& t_camera_from_plane,
                       const Eigen::Vector3d& center_in_plane, double radius);

// n points of the circle's distorted image boundary, uniformly spaced in the circle's own angle
// (first at angle 0 of an arbitrary in-plane axis). Throws std::invalid_argument if part of the
// circle is behind the camera.
std::vector<Eigen::Vector2d> SampleCircleImage(const Camera& camera, const Circle3d& circle, int n);

// Centre of the circle's distorted image as the contour-fit estimator measures it: the HyperLS
// conic fitted to `n` dense boundary samples, its centre. With no distortion this equals the exact
// ellipse centre (pole of the line at infinity) to machine precision. The fit is HyperLsCenter's
// centre-only path (FitEllipse's answer to its rounding, about half the cost), the samples on the
// stack for n ≤ 64; FitEllipse itself where that path declines, for its messages.
Eigen::Vector2d DistortedImageCenter(const Camera& camera, const Circle3d& circle, int n = 256);

// Area centroid of the region bounded by the distorted image — the blob-moment estimator's answer.
// Green's theorem, ∬x dA = ∮ x²/2 dy and ∬y dA = −∮ y²/2 dx, integrated over the circle's own angle
// with the trapezoidal rule on `n` samples and the exact tangent (autodiff through the lens model).
// For a smooth closed curve that rule converges exponentially (unlike the polygon's O(1/n²) error),
// so n = 256 is exact to ≪ 1e-6 px even for the gear's 3300 px ellipses.
Eigen::Vector2d DistortedImageAreaCentroid(const Camera& camera, const Circle3d& circle,
                                           int n = 256);

// Distorted projection of the true circle centre (what calibration should actually use).
Eigen::Vector2d ProjectedCircleCenter(const Camera& camera, const Circle3d& circle);

}  // namespace circlemetry
