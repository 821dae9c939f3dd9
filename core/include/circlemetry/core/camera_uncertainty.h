// What a camera file says about how well its camera is known: the parameter covariance of the
// calibration that made it and the projection uncertainty at the image centre and corners. The
// definitions (σ, the blocks of Σ_b and the two projection rules) are those of
// calib/uncertainty.h, which computes them; camera_io.h reads and writes them with the camera.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace circlemetry {

struct ProjectionUncertainty {
  bool ok = true;      // false when the pixel's ray cannot be found (Unproject failed)
  std::string reason;  // why not, when !ok
  // "center", "top_left", "top_right", "bottom_left", "bottom_right"; empty for arbitrary pixels
  std::string where;
  Eigen::Vector2d pixel{0, 0};  // where it was evaluated
  double depth_mm = 0.0;        // z of the camera-frame point on the pixel's ray

  // mrcal's rule (mean over the board frames, poses and intrinsics); px².
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();
  double worst_direction_stddev_px = 0.0;  // √(largest eigenvalue of covariance)
  double rms_stddev_px = 0.0;              // √(trace / 2)

  // The point held fixed in the camera frame, intrinsics alone; px².
  Eigen::Matrix2d intrinsics_only_covariance = Eigen::Matrix2d::Zero();
  double intrinsics_only_worst_direction_stddev_px = 0.0;
  double intrinsics_only_rms_stddev_px = 0.0;
};

// One used view's share of the parameter covariance (definitions above).
struct ViewPoseCovariance {
  // K_v = ∂pose*/∂θ: how the view's optimal pose moves when the intrinsics are moved (6 × params,
  // zero columns for fixed parameters). It is −C_v⁻¹ B_vᵀ of the blocks of JᵀJ.
  Eigen::MatrixXd pose_from_intrinsics;
  // Σ_v|θ = σ² C_v⁻¹: the pose's covariance were the intrinsics known exactly (rvec rad, tvec mm).
  Eigen::Matrix<double, 6, 6> conditional_covariance = Eigen::Matrix<double, 6, 6>::Zero();
};

struct CalibrationUncertainty {
  bool ok = false;
  std::string reason;                     // why not, when !ok (e.g. singular JᵀJ, no redundancy)
  double sigma_px = 0.0;                  // per-coordinate residual σ estimated from the residuals
  int num_residuals = 0;                  // m (coordinates)
  int num_free_parameters = 0;            // n
  Eigen::MatrixXd intrinsics_covariance;  // Σ_θθ: num_params × num_params, in params order
  std::vector<double> intrinsics_stddev;  // √diag, in params order (0 for fixed parameters)
  // One per used view, in the order of the used views in CalibrationResult::views. Not written to
  // camera.json, so empty for a file read back: the projection rows then stay as written.
  std::vector<ViewPoseCovariance> views;
  std::vector<ProjectionUncertainty> projection;  // centre and the four corners
};

}  // namespace circlemetry
