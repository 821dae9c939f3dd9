// Private to circlemetry_calib: the Ceres bundle adjustment shared by kIterate (projected-centre
// model on corrected observations), kExact (distorted-image-centre model) and the uncertainty of
// every method. One intrinsics block (the lens model's params), one 6-vector pose block per view
// (angle-axis, translation; camera_from_board), and optionally one 2-vector board warp block.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "circlemetry/calib/board.h"
#include "circlemetry/calib/uncertainty.h"
#include "circlemetry/core/camera.h"

namespace ceres {
class CostFunction;
}

namespace circlemetry::internal {

enum class MeasurementModel {
  kProjectedCenter,      // the distorted projection of the true circle centre
  kDistortedImageCenter  // the estimator's centre of the circle's distorted image
};

struct BundleView {
  std::vector<int> indices;               // board circle indices
  std::vector<Eigen::Vector2d> observed;  // measurement per circle (px)
  // Per circle, CircleObservation::weight (the residual is multiplied by it); empty = all 1.
  std::vector<double> weights;
  double pose[6] = {0, 0, 0, 0, 0, 0};  // rvec, tvec (camera_from_board)

  double weight(size_t k) const { return weights.empty() ? 1.0 : weights[k]; }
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
  // Ceres' relative tolerances on the cost change and on the step. Tight by default: the methods'
  // answers are read to 1e-6 px. A stage that only seeds a later one can stop far sooner.
  double function_tolerance = 1e-12;
  double parameter_tolerance = 1e-10;
  // The seed is near the minimum: Gauss-Newton steps from the first (Ceres' trust region starts
  // unbounded and shrinks only when a step fails). Ceres' default start, LM damping 1e-4 of the
  // Jacobi-scaled diagonal, suits a seed far from the minimum, but from near it holds back the
  // weakly determined directions (the principal point against the poses) for step after step:
  // 13 steps where Gauss-Newton's take 4.
  bool near_minimum = false;
  // Solve the board warp (BoardWarpBasis) as two more global parameters; SolveBundle then needs
  // `board_warp`, and EstimateUncertainty puts them in the global block with the intrinsics.
  bool estimate_board_warp = false;
};

// mrcal's two-parameter board deformation (its calobject_warp; docs/calibration.md#board-warp):
// circle `index` moves along the board's z by warp · BoardWarpBasis, where the basis is
// (4 x_r (1 − x_r), 4 y_r (1 − y_r)), x_r = x / max x and y_r = y / max y over the circle centres
// (= 1 − x̂², 1 − ŷ² with x̂, ŷ ∈ [−1, 1]). Each warp value is the sag at the board's centre line,
// in the unit of the board points (mm). For the grid boards this is mrcal's definition exactly
// (its grid for an asymmetric board is 2·cols wide, so its x_r is ours).
Eigen::Vector2d BoardWarpBasis(const BoardSpec& board, int index);
// The centre of circle `index` on the warped board (board frame); warp nullptr = flat.
Eigen::Vector3d WarpedBoardPoint(const BoardSpec& board, int index, const double* warp);

struct BundleSummary {
  bool converged = false;
  std::string message;
  int iterations = 0;
  double final_cost = 0.0;  // ½ Σ (weight · r)²
  // kDistortedImageCenter: every observation's predicted measurement at the solution (views in
  // order, each view's circles in order), when the last evaluation was there; else empty.
  std::vector<Eigen::Vector2d> predicted;
};

// Solves in place: `params` (intrinsics), each view's pose and, when options.estimate_board_warp,
// the 2 values of `board_warp` (seed in, solution out; ignored otherwise: the board is flat).
BundleSummary SolveBundle(const BundleOptions& options, const BoardSpec& board, LensModelId model,
                          int width, int height, std::vector<double>* params,
                          std::vector<BundleView>* views, double* board_warp = nullptr);

// Measurement predicted by `model` for circle `index` of a view with pose rt on a board with warp
// `board_warp` (nullptr = flat); false when the circle (partly) falls behind the camera.
bool PredictMeasurement(MeasurementModel model, const Camera& camera, const BoardSpec& board,
                        int index, const double* pose, const double* board_warp,
                        int samples_per_circle, Eigen::Vector2d* predicted);

// The projected-centre residual of one circle as the bundle computes it (in a view's residual
// block; parameter blocks: the intrinsics, the pose and, with a warp basis, the board warp), with
// the Jacobians derived by hand or, with `autodiff`, by Ceres' AutoDiff of the same residual (the
// test oracle).
std::unique_ptr<ceres::CostFunction> MakePointCost(LensModelId model,
                                                   const Eigen::Vector3d& board_point,
                                                   const Eigen::Vector2d& observed, double weight,
                                                   const Eigen::Vector2d* warp_basis,
                                                   bool autodiff);

// ∂δ/∂(intrinsics, pose) of one circle's eccentricity (2 × (params + 6)), by the same central
// differences as the bundle's; false when the circle cannot be evaluated. δ's dependence on the
// warp (through the disc's position and tilt) is left out, as the bundle leaves it out.
bool EccentricityJacobianAt(const Camera& camera, const BoardSpec& board, int index,
                            const double* pose, const double* board_warp, int samples_per_circle,
                            Eigen::Matrix<double, 2, Eigen::Dynamic, Eigen::RowMajor>* jacobian);

// The parameter covariance (intrinsics and every pose, from the block structure of JᵀJ of the
// same weighted problem at the given solution: residuals and Jacobian rows multiplied by the
// views' weights; σ, that of a weight-1 observation, estimated from the weighted residuals) and the
// projection uncertainty at the centre and corners by both rules of uncertainty.h. With
// options.estimate_board_warp the warp `board_warp` joins the intrinsics in the global block and
// its 2×2 covariance goes to *warp_covariance (when given). In full_covariance.cc.
CalibrationUncertainty EstimateUncertainty(const BundleOptions& options, const BoardSpec& board,
                                           const Camera& camera,
                                           const std::vector<BundleView>& views,
                                           const double* board_warp = nullptr,
                                           Eigen::Matrix2d* warp_covariance = nullptr);

}  // namespace circlemetry::internal
