// Private to circlemetry_calib: the Ceres bundle adjustment shared by kIterate (projected-centre
// model on corrected observations), kExact (distorted-image-centre model) and the uncertainty of
// every method. One intrinsics block (the lens model's params), one 6-vector pose block per view
// (angle-axis, translation; camera_from_board).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "circlemetry/calib/board.h"
#include "circlemetry/calib/camera.h"
#include "circlemetry/calib/uncertainty.h"

namespace circlemetry::internal {

enum class MeasurementModel {
  kProjectedCenter,      // the distorted projection of the true circle centre
  kDistortedImageCenter  // the estimator's centre of the circle's distorted image
};

struct BundleView {
  std::vector<int> indices;                // board circle indices
  std::vector<Eigen::Vector2d> observed;   // measurement per circle (px)
  double pose[6] = {0, 0, 0, 0, 0, 0};     // rvec, tvec (camera_from_board)
};

struct BundleOptions {
  MeasurementModel model = MeasurementModel::kProjectedCenter;
  std::vector<int> fixed_param_indices;  // intrinsics held constant
  int samples_per_circle = 16;
  // kDistortedImageCenter: add ∂δ/∂θ (central differences) to the autodiff Jacobian of the
  // projected centre; without it the Jacobian is that of the projected centre alone.
  bool offset_jacobian = false;
  int num_threads = 0;  // Jacobian terms and Ceres (0 = DefaultThreadCount())
  int max_iterations = 100;
};

struct BundleSummary {
  bool converged = false;
  std::string message;
  int iterations = 0;
  double final_cost = 0.0;  // ½ Σ r²
};

// Solves in place: `params` (intrinsics) and each view's pose.
BundleSummary SolveBundle(const BundleOptions& options, const BoardSpec& board, LensModelId model,
                          int width, int height, std::vector<double>* params,
                          std::vector<BundleView>* views);

// Measurement predicted by `model` for circle `index` of a view with pose rt; false when the circle
// (partly) falls behind the camera.
bool PredictMeasurement(MeasurementModel model, const Camera& camera, const BoardSpec& board,
                        int index, const double* pose, int samples_per_circle,
                        Eigen::Vector2d* predicted);

// ∂δ/∂(intrinsics, pose) of one circle's eccentricity (2 × (params + 6)), by the same central
// differences as the bundle's; false when the circle cannot be evaluated.
bool EccentricityJacobianAt(const Camera& camera, const BoardSpec& board, int index,
                            const double* pose, int samples_per_circle,
                            Eigen::Matrix<double, 2, Eigen::Dynamic, Eigen::RowMajor>* jacobian);

// The parameter covariance (intrinsics and every pose, from the block structure of JᵀJ of the
// same problem at the given solution; σ estimated from the residuals) and the projection
// uncertainty at the centre and corners by both rules of uncertainty.h. In full_covariance.cc.
CalibrationUncertainty EstimateUncertainty(const BundleOptions& options, const BoardSpec& board,
                                           const Camera& camera,
                                           const std::vector<BundleView>& views);

}  // namespace circlemetry::internal
