// Rigid transforms between the camera and a laser tracker: 3-D/3-D absolute orientation (unique
// from three non-collinear points), matching of detected points to named targets, and PnP for
// ≥ 4 generic points seen as pixels (docs/algorithms.md#absolute-orientation-and-pnp).
#pragma once

#include <Eigen/Core>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace circlemetry {

// to_from_from: p_to = R p_from + t (mm).
struct RigidTransform {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();

  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return R * p + t; }
  Eigen::Vector3d Rotate(const Eigen::Vector3d& v) const { return R * v; }
  RigidTransform Inverse() const;
  RigidTransform operator*(const RigidTransform& other) const;  // this ∘ other
  Eigen::Vector3d rvec() const;                                 // Rodrigues vector (rad)
  static RigidTransform FromRvecT(const Eigen::Vector3d& rvec, const Eigen::Vector3d& t);
};

// Closed-form least-squares rigid transform (Kabsch/Umeyama, no scale) with to ≈ R from + t.
// Throws InputError for fewer than 3 pairs, mismatched sizes, non-finite points or (near-)collinear
// `from` points (rotation about their line undetermined).
RigidTransform SolveAbsoluteOrientation(const std::vector<Eigen::Vector3d>& from,
                                        const std::vector<Eigen::Vector3d>& to);

struct AbsoluteOrientationOptions {
  // Optional covariance (mm²) of each `from` point (e.g. sphere centres measured in the camera,
  // which are far less certain in depth) and of each `to` point; empty = isotropic unit weights.
  // Residuals are whitened with (R Σ_from Rᵀ + Σ_to)^(-1/2) at the closed-form R.
  std::vector<Eigen::Matrix3d> from_covariance;
  std::vector<Eigen::Matrix3d> to_covariance;
  int max_iterations = 50;

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

struct AbsoluteOrientationSummary {
  RigidTransform to_from_from;
  std::vector<Eigen::Vector3d> residuals_mm;  // R from_i + t − to_i
  double rms_mm = 0.0;                        // √(Σ|r_i|² / N)
  // Covariance of (rvec, t) (rad, mm), 6×6: the inverse Fisher information of the whitened
  // problem when point covariances are given; otherwise scaled by the residual variance
  // Σ|r|²/(3N − 6) (3 degrees of freedom are left even for N = 3).
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  bool covariance_ok = false;
  std::string message;  // Ceres' report or why the covariance is missing
};

// Closed form, then a Ceres (angle-axis) refinement of the whitened residuals. Same input errors
// as SolveAbsoluteOrientation, plus covariance vectors of the wrong length.
AbsoluteOrientationSummary FitAbsoluteOrientation(const std::vector<Eigen::Vector3d>& from,
                                                  const std::vector<Eigen::Vector3d>& to,
                                                  const AbsoluteOrientationOptions& options = {});

// --- Matching detections to targets ------------------------------------------------------------

struct PointMatch {
  // target index of every detection (size = number of detections); all distinct.
  std::vector<int> target_of_detection;
  double rms_mm = 0.0;               // absolute-orientation RMS of the best assignment
  double second_best_rms_mm = -1.0;  // of the runner-up (−1 when there is none)
  bool ambiguous = false;            // the runner-up is not clearly worse
  std::string message;
};

struct PointMatchOptions {
  double max_rms_mm = 1.0;        // the best assignment must fit this well
  double min_rms_ratio = 5.0;     // the runner-up must be at least this much worse...
  double min_rms_gap_mm = 0.05;   // ...and worse by at least this
  long max_assignments = 500000;  // refuse larger searches

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

// Assigns each detected point (camera frame, ≥ 3) to a distinct target (tracker frame) by trying
// every injective assignment and fitting the absolute orientation: the inter-point distances of a
// rigid set are the invariant. `detections_for_target(d, t)` gives detection d's 3-D point when it
// is target t (sphere centres depend on the assumed radius); pass the same point for every t when
// all radii are equal. Throws InputError when there are fewer than 3 detections or more detections
// than targets, or the search is too large; returns ambiguous = true (with a message naming the
// symmetric configuration) when two assignments fit comparably, e.g. an equilateral triangle.
PointMatch MatchPointsToTargets(
    int num_detections, const std::vector<Eigen::Vector3d>& targets,
    const std::function<Eigen::Vector3d(int detection, int target)>& detections_for_target,
    const PointMatchOptions& options = {});

// --- PnP ----------------------------------------------------------------------------------------

struct PnpSummary {
  RigidTransform camera_from_object;
  std::vector<Eigen::Vector2d> residuals_px;  // reprojection residuals (ideal pixels)
  double rms_px = 0.0;
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();  // (rvec, t)
  bool covariance_ok = false;
  std::string message;
};

// Pose from ≥ 4 generic 3-D points and their undistorted pixels (undistort with
// Camera::UndistortPixel first): cv::solvePnP with SOLVEPNP_SQPNP, then Ceres refinement of the
// reprojection error, covariance scaled by the residual variance (2N − 6 degrees of freedom).
// Refuses 3 points with an InputError explaining why (P3P has up to four exact solutions: use the
// 3-D/3-D absolute orientation of sphere centres instead), and throws for coplanar-collinear or
// non-finite input.
PnpSummary SolvePnPRefined(const std::vector<Eigen::Vector3d>& object_points,
                           const std::vector<Eigen::Vector2d>& ideal_pixels,
                           const Eigen::Matrix3d& K);

}  // namespace circlemetry
