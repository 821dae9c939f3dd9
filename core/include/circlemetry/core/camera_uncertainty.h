// What a camera file says about how well its camera is known: the parameter covariance of the
// calibration that made it and the projection uncertainty at the image centre and corners. The
// definitions (σ, the blocks of Σ_b and the two projection rules) are those of
// calib/uncertainty.h, which computes them; camera_io.h reads and writes them with the camera.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "circlemetry/core/enum_names.h"

namespace circlemetry {

enum class ProjectionUncertaintyStatus {
  kOk,
  kNoRay,         // the pixel's ray cannot be found (Unproject failed)
  kBehindCamera,  // the point on the ray at the depth is not in front of the camera
};
template <>
struct EnumNameTable<ProjectionUncertaintyStatus> {
  static constexpr std::string_view kWhat = "projection uncertainty status";
  static constexpr std::array<std::pair<ProjectionUncertaintyStatus, std::string_view>, 3> kNames =
      {{
          {ProjectionUncertaintyStatus::kOk, "ok"},
          {ProjectionUncertaintyStatus::kNoRay, "no_ray"},
          {ProjectionUncertaintyStatus::kBehindCamera, "behind_camera"},
      }};
};

struct ProjectionUncertainty {
  ProjectionUncertaintyStatus status = ProjectionUncertaintyStatus::kOk;
  std::string message;  // why not, when !ok()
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
  bool ok() const { return status == ProjectionUncertaintyStatus::kOk; }
};

// One used view's share of the parameter covariance (definitions above).
struct ViewPoseCovariance {
  // K_v = ∂pose*/∂θ: how the view's optimal pose moves when the intrinsics are moved (6 × params,
  // zero columns for fixed parameters). It is −C_v⁻¹ B_vᵀ of the blocks of JᵀJ.
  Eigen::MatrixXd pose_from_intrinsics;
  // Σ_v|θ = σ² C_v⁻¹: the pose's covariance were the intrinsics known exactly (rvec rad, tvec mm).
  Eigen::Matrix<double, 6, 6> conditional_covariance = Eigen::Matrix<double, 6, 6>::Zero();
};

enum class CalibrationUncertaintyStatus {
  kOk,
  kNotComputed,     // not asked for, or not written in the file read back
  kNoRedundancy,    // no more residuals than free parameters
  kJacobianFailed,  // the Jacobian could not be evaluated at the solution
  kNotDetermined,   // a parameter or a pose is not determined by the data (JᵀJ singular)
};
template <>
struct EnumNameTable<CalibrationUncertaintyStatus> {
  static constexpr std::string_view kWhat = "calibration uncertainty status";
  static constexpr std::array<std::pair<CalibrationUncertaintyStatus, std::string_view>, 5> kNames =
      {{
          {CalibrationUncertaintyStatus::kOk, "ok"},
          {CalibrationUncertaintyStatus::kNotComputed, "not_computed"},
          {CalibrationUncertaintyStatus::kNoRedundancy, "no_redundancy"},
          {CalibrationUncertaintyStatus::kJacobianFailed, "jacobian_failed"},
          {CalibrationUncertaintyStatus::kNotDetermined, "not_determined"},
      }};
};

struct CalibrationUncertainty {
  CalibrationUncertaintyStatus status = CalibrationUncertaintyStatus::kNotComputed;
  std::string message;                    // why not, when !ok() (e.g. singular JᵀJ)
  double sigma_px = 0.0;                  // per-coordinate residual σ estimated from the residuals
  int num_residuals = 0;                  // m (coordinates)
  int num_free_parameters = 0;            // n
  Eigen::MatrixXd intrinsics_covariance;  // Σ_θθ: num_params × num_params, in params order
  std::vector<double> intrinsics_stddev;  // √diag, in params order (0 for fixed parameters)
  // One per used view, in the order of the used views in CalibrationResult::views. Not written to
  // camera.json, so empty for a file read back: the projection rows then stay as written.
  std::vector<ViewPoseCovariance> views;
  std::vector<ProjectionUncertainty> projection;  // centre and the four corners
  bool ok() const { return status == CalibrationUncertaintyStatus::kOk; }
};

}  // namespace circlemetry
