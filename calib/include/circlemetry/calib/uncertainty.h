// Uncertainty of a calibration, from the Jacobian of the solved least-squares problem.
//
// Definitions (docs/calibration.md):
// * σ (px per coordinate) is estimated from the residuals: σ² = Σ r² / (m − n), m residual
//   coordinates, n free parameters (intrinsics not held fixed + 6 per view).
// * Parameter covariance: σ² (JᵀJ)⁻¹ over all free parameters; the intrinsics block of it is kept.
//   Fixed parameters have zero rows and columns.
// * Projection uncertainty at a pixel q: the camera-frame point p = depth · (Unproject(q), 1) is held
//   fixed and its projection's covariance J_q Σ_intr J_qᵀ is reported, with J_q = ∂Project(p)/∂intr.
//   So it is the uncertainty of where a known 3-D point at that depth (by default the mean board
//   distance) lands in the image due to the intrinsics alone; pose uncertainty is not included.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "circlemetry/calib/camera.h"

namespace circlemetry {

struct ProjectionUncertainty {
  std::string where;                 // "center", "top_left", "top_right", "bottom_left", "bottom_right"
  Eigen::Vector2d pixel{0, 0};       // where it was evaluated
  double depth_mm = 0.0;             // z of the fixed camera-frame point
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();  // px²
  double worst_direction_stddev_px = 0.0;  // √(largest eigenvalue of covariance)
  double rms_stddev_px = 0.0;              // √(trace / 2)
};

struct CalibrationUncertainty {
  bool ok = false;
  std::string reason;            // why not, when !ok (e.g. singular JᵀJ, no redundancy)
  double sigma_px = 0.0;         // per-coordinate residual σ estimated from the residuals
  int num_residuals = 0;         // m (coordinates)
  int num_free_parameters = 0;   // n
  Eigen::MatrixXd intrinsics_covariance;  // num_params × num_params, in params order
  std::vector<double> intrinsics_stddev;  // √diag, in params order (0 for fixed parameters)
  std::vector<ProjectionUncertainty> projection;  // centre and the four corners
};

// Propagates an intrinsics covariance to the projection of the point at `depth_mm` on the ray of
// each of the image centre and four corner pixels (see the definition above). Pixels whose ray cannot
// be found (Unproject fails) are skipped.
std::vector<ProjectionUncertainty> ProjectionUncertaintyAtImageCentreAndCorners(
    const Camera& camera, const Eigen::MatrixXd& intrinsics_covariance, double depth_mm);

}  // namespace circlemetry
