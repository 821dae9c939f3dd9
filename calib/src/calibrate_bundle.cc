#include "calibrate_bundle.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <memory>
#include <stdexcept>
#include <type_traits>

#include "circlemetry/calib/circle_image.h"
#include "circlemetry/core/parallel.h"

namespace circlemetry::internal {
namespace {

constexpr int kPoseSize = 6;

constexpr int kWarpSize = 2;

// Distorted projection of a board point: the measurement model of kZhang-style fits. With a third
// parameter block the point moves along the board's z by warp · basis (BoardWarpBasis). The
// residual is multiplied by the observation's weight (CircleObservation::weight).
template <typename Model>
struct PointCost {
  PointCost(const Eigen::Vector3d& board_point, const Eigen::Vector2d& observed, double weight,
            const Eigen::Vector2d& warp_basis = Eigen::Vector2d::Zero())
      : X(board_point), obs(observed), w(weight), basis(warp_basis) {}

  template <typename T>
  bool operator()(const T* intrinsics, const T* pose, T* residual) const {
    const T point[3] = {T(X.x()), T(X.y()), T(X.z())};
    return Project(intrinsics, pose, point, residual);
  }

  template <typename T>
  bool operator()(const T* intrinsics, const T* pose, const T* warp, T* residual) const {
    const T point[3] = {T(X.x()), T(X.y()), T(X.z()) + warp[0] * basis.x() + warp[1] * basis.y()};
    return Project(intrinsics, pose, point, residual);
  }

  template <typename T>
  bool Project(const T* intrinsics, const T* pose, const T* point, T* residual) const {
    T p_cam[3];
    ceres::AngleAxisRotatePoint(pose, point, p_cam);
    p_cam[0] += pose[3];
    p_cam[1] += pose[4];
    p_cam[2] += pose[5];
    T px[2];
    if (!Model::Project(intrinsics, p_cam, px)) return false;
    residual[0] = (px[0] - T(obs.x())) * w;
    residual[1] = (px[1] - T(obs.y())) * w;
    return true;
  }

  Eigen::Vector3d X;
  Eigen::Vector2d obs;
  double w;
  Eigen::Vector2d basis;
};

// The disc on a warped board lies on the warped surface's tangent plane at its centre: shifted
// along z and tilted by the slope (up to 4·sag/extent, ~0.02 rad for a 1 mm sag on 200 mm), which
// moves its eccentricity by a few per cent; the disc's own bending is of second order and ignored.
Circle3d BoardCircleInCamera(const BoardSpec& board, int index, const double* pose,
                             const double* warp) {
  Eigen::Matrix3d R;
  ceres::AngleAxisToRotationMatrix(pose, R.data());  // column-major, as Eigen stores it
  const Eigen::Vector3d t(pose[3], pose[4], pose[5]);
  Circle3d circle = CircleOnPlane(R, t, WarpedBoardPoint(board, index, warp), board.radius_mm());
  if (warp != nullptr) {
    const Eigen::Vector3d flat = board.CircleCenter(index / board.cols, index % board.cols);
    const Eigen::Vector2d extent = board.Extent();
    // ∂z/∂x of warp_x · 4 x_r (1 − x_r), x_r = x / extent_x; likewise y.
    const double dzdx = warp[0] * 4.0 * (1.0 - 2.0 * flat.x() / extent.x()) / extent.x();
    const double dzdy = warp[1] * 4.0 * (1.0 - 2.0 * flat.y() / extent.y()) / extent.y();
    circle.normal = (R * Eigen::Vector3d(-dzdx, -dzdy, 1.0)).normalized();
  }
  return circle;
}

// δ = centre of the distorted image − projection of the true centre, at (params, pose).
bool Eccentricity(LensModelId model, int width, int height, const double* params, int num_params,
                  const BoardSpec& board, int index, const double* pose, const double* warp,
                  int samples, Eigen::Vector2d* delta) {
  try {
    const Camera camera(model, width, height, std::vector<double>(params, params + num_params));
    const Circle3d circle = BoardCircleInCamera(board, index, pose, warp);
    *delta = DistortedImageCenter(camera, circle, samples) - ProjectedCircleCenter(camera, circle);
    return delta->allFinite();
  } catch (const std::exception&) {
    return false;  // e.g. the circle is partly behind the camera at a trial step
  }
}

// ∂δ/∂(intrinsics, pose) by central differences. δ is a smooth function of the parameters with
// magnitude ≤ ~1 px, so these steps keep truncation and round-off far below what matters.
using OffsetJacobian = Eigen::Matrix<double, 2, Eigen::Dynamic, Eigen::RowMajor>;

bool EccentricityJacobian(LensModelId model, int width, int height, const double* params,
                          int num_params, const BoardSpec& board, int index, const double* pose,
                          const double* warp, int samples, OffsetJacobian* jacobian) {
  jacobian->setZero(2, num_params + kPoseSize);
  std::vector<double> p(params, params + num_params);
  double rt[kPoseSize];
  std::copy(pose, pose + kPoseSize, rt);
  for (int k = 0; k < num_params + kPoseSize; ++k) {
    double* value = k < num_params ? &p[k] : &rt[k - num_params];
    double h;
    if (k < 2) {
      h = 1e-4 * std::abs(*value);  // focal lengths
    } else if (k < 4) {
      h = 1.0;  // principal point, px
    } else if (k < num_params) {
      h = 1e-4;  // distortion coefficients
    } else if (k < num_params + 3) {
      h = 1e-4;  // rotation, rad
    } else {
      h = 1e-2;  // translation, mm
    }
    const double saved = *value;
    Eigen::Vector2d plus, minus;
    *value = saved + h;
    const bool ok_plus = Eccentricity(model, width, height, p.data(), num_params, board, index, rt,
                                      warp, samples, &plus);
    *value = saved - h;
    const bool ok_minus = Eccentricity(model, width, height, p.data(), num_params, board, index, rt,
                                       warp, samples, &minus);
    *value = saved;
    if (!ok_plus || !ok_minus) return false;
    jacobian->col(k) = (plus - minus) / (2.0 * h);
  }
  return true;
}

// The exact measurement: the estimator's centre of the circle's distorted image. The residual is
// evaluated exactly at every step, so the solution explains the measurements with the estimator's
// own model. The Jacobian is the autodiff Jacobian of the projected centre, optionally plus ∂δ/∂θ
// (central differences, cached at the start of each refresh round). δ's Jacobian is ~1e-3 of the
// projection's; leaving it out changes only the Newton direction, so the solution still makes
// the exact residuals vanish on noise-free data, and on noisy data moves by ~1e-3 σ (tested).
// kWarp: a third parameter block, the board warp; its Jacobian is that of the projected centre.
// Residual and Jacobian are multiplied by the observation's weight.
template <typename Model, bool kWarp>
class ExactCost : public std::conditional_t<
                      kWarp, ceres::SizedCostFunction<2, Model::kNumParams, kPoseSize, kWarpSize>,
                      ceres::SizedCostFunction<2, Model::kNumParams, kPoseSize>> {
 public:
  ExactCost(const BoardSpec* board, int index, const Eigen::Vector2d& observed, double weight,
            int width, int height, int samples, const OffsetJacobian* offset_jacobian)
      : board_(board),
        index_(index),
        obs_(observed),
        weight_(weight),
        width_(width),
        height_(height),
        samples_(samples),
        offset_jacobian_(offset_jacobian),
        point_cost_(
            new PointCost<Model>(board->CircleCenter(index / board->cols, index % board->cols),
                                 observed, weight, BoardWarpBasis(*board, index))) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    Eigen::Vector2d center;
    try {
      const Camera camera(Model::kId, width_, height_,
                          std::vector<double>(parameters[0], parameters[0] + Model::kNumParams));
      const double* warp = kWarp ? parameters[2] : nullptr;
      const Circle3d circle = BoardCircleInCamera(*board_, index_, parameters[1], warp);
      center = DistortedImageCenter(camera, circle, samples_);
    } catch (const std::exception&) {
      return false;
    }
    if (!center.allFinite()) return false;
    residuals[0] = (center.x() - obs_.x()) * weight_;
    residuals[1] = (center.y() - obs_.y()) * weight_;
    if (jacobians == nullptr) return true;
    double projected[2];
    if (!point_cost_.Evaluate(parameters, projected, jacobians)) return false;
    if (offset_jacobian_ == nullptr) return true;
    const OffsetJacobian& J = *offset_jacobian_;
    for (int r = 0; r < 2; ++r) {
      if (jacobians[0] != nullptr) {
        for (int c = 0; c < Model::kNumParams; ++c) {
          jacobians[0][r * Model::kNumParams + c] += weight_ * J(r, c);
        }
      }
      if (jacobians[1] != nullptr) {
        for (int c = 0; c < kPoseSize; ++c) {
          jacobians[1][r * kPoseSize + c] += weight_ * J(r, Model::kNumParams + c);
        }
      }
    }
    return true;
  }

 private:
  const BoardSpec* board_;
  int index_;
  Eigen::Vector2d obs_;
  double weight_;
  int width_, height_, samples_;
  const OffsetJacobian* offset_jacobian_;
  std::conditional_t<
      kWarp,
      ceres::AutoDiffCostFunction<PointCost<Model>, 2, Model::kNumParams, kPoseSize, kWarpSize>,
      ceres::AutoDiffCostFunction<PointCost<Model>, 2, Model::kNumParams, kPoseSize>>
      point_cost_;
};

struct TermRef {
  int view;
  int k;  // position within the view
};

std::vector<TermRef> AllTerms(const std::vector<BundleView>& views) {
  std::vector<TermRef> terms;
  for (int v = 0; v < static_cast<int>(views.size()); ++v) {
    for (int k = 0; k < static_cast<int>(views[v].indices.size()); ++k) terms.push_back({v, k});
  }
  return terms;
}

// ∂δ/∂θ for every term at the current parameters; false if any circle cannot be evaluated.
bool ComputeOffsetJacobians(const BundleOptions& options, const BoardSpec& board, LensModelId model,
                            int width, int height, const std::vector<double>& params,
                            const std::vector<BundleView>& views, const double* warp,
                            const std::vector<TermRef>& terms,
                            std::vector<OffsetJacobian>* jacobians) {
  jacobians->assign(terms.size(), OffsetJacobian());
  std::vector<char> ok(terms.size(), 0);
  ParallelFor(
      0, static_cast<int>(terms.size()),
      [&](int i) {
        const BundleView& view = views[terms[i].view];
        ok[i] =
            EccentricityJacobian(model, width, height, params.data(),
                                 static_cast<int>(params.size()), board, view.indices[terms[i].k],
                                 view.pose, warp, options.samples_per_circle, &(*jacobians)[i]);
      },
      options.num_threads);
  return std::all_of(ok.begin(), ok.end(), [](char c) { return c != 0; });
}

// Builds the residual blocks; for the exact model the cost functions point into `offset_jacobians`.
// `warp` non-null: every residual also depends on the warp block.
template <typename Model>
void AddResiduals(const BundleOptions& options, const BoardSpec& board, int width, int height,
                  std::vector<BundleView>* views, const std::vector<TermRef>& terms,
                  const std::vector<OffsetJacobian>& offset_jacobians, double* intrinsics,
                  double* warp, ceres::Problem* problem) {
  constexpr int kN = Model::kNumParams;
  for (size_t i = 0; i < terms.size(); ++i) {
    BundleView& view = (*views)[terms[i].view];
    const int index = view.indices[terms[i].k];
    const Eigen::Vector2d& obs = view.observed[terms[i].k];
    const double weight = view.weight(terms[i].k);
    const Eigen::Vector3d X = board.CircleCenter(index / board.cols, index % board.cols);
    const OffsetJacobian* offset = options.offset_jacobian ? &offset_jacobians[i] : nullptr;
    const bool projected = options.model == MeasurementModel::kProjectedCenter;
    if (warp == nullptr) {
      ceres::CostFunction* cost;
      if (projected) {
        cost = new ceres::AutoDiffCostFunction<PointCost<Model>, 2, kN, kPoseSize>(
            new PointCost<Model>(X, obs, weight));
      } else {
        cost = new ExactCost<Model, false>(&board, index, obs, weight, width, height,
                                           options.samples_per_circle, offset);
      }
      problem->AddResidualBlock(cost, nullptr, intrinsics, view.pose);
    } else {
      ceres::CostFunction* cost;
      if (projected) {
        cost = new ceres::AutoDiffCostFunction<PointCost<Model>, 2, kN, kPoseSize, kWarpSize>(
            new PointCost<Model>(X, obs, weight, BoardWarpBasis(board, index)));
      } else {
        cost = new ExactCost<Model, true>(&board, index, obs, weight, width, height,
                                          options.samples_per_circle, offset);
      }
      problem->AddResidualBlock(cost, nullptr, intrinsics, view.pose, warp);
    }
  }
}

double MaxRelativeChange(const std::vector<double>& a, const std::vector<double>& b) {
  double worst = 0.0;
  for (size_t k = 0; k < a.size(); ++k) {
    const double scale = k < 4 ? std::max(1.0, std::abs(a[k])) : 1.0;
    worst = std::max(worst, std::abs(a[k] - b[k]) / scale);
  }
  return worst;
}

}  // namespace

Eigen::Vector2d BoardWarpBasis(const BoardSpec& board, int index) {
  const Eigen::Vector3d X = board.CircleCenter(index / board.cols, index % board.cols);
  const Eigen::Vector2d extent = board.Extent();
  const double xr = X.x() / extent.x(), yr = X.y() / extent.y();
  return {4.0 * xr * (1.0 - xr), 4.0 * yr * (1.0 - yr)};
}

Eigen::Vector3d WarpedBoardPoint(const BoardSpec& board, int index, const double* warp) {
  Eigen::Vector3d X = board.CircleCenter(index / board.cols, index % board.cols);
  if (warp != nullptr) X.z() += BoardWarpBasis(board, index).dot(Eigen::Vector2d(warp[0], warp[1]));
  return X;
}

bool PredictMeasurement(MeasurementModel model, const Camera& camera, const BoardSpec& board,
                        int index, const double* pose, const double* board_warp,
                        int samples_per_circle, Eigen::Vector2d* predicted) {
  try {
    const Circle3d circle = BoardCircleInCamera(board, index, pose, board_warp);
    *predicted = model == MeasurementModel::kProjectedCenter
                     ? ProjectedCircleCenter(camera, circle)
                     : DistortedImageCenter(camera, circle, samples_per_circle);
    return predicted->allFinite();
  } catch (const std::exception&) {
    return false;
  }
}

BundleSummary SolveBundle(const BundleOptions& options, const BoardSpec& board, LensModelId model,
                          int width, int height, std::vector<double>* params,
                          std::vector<BundleView>* views, double* board_warp) {
  BundleSummary summary;
  if (options.estimate_board_warp && board_warp == nullptr) {
    throw std::invalid_argument("SolveBundle: estimate_board_warp needs board_warp");
  }
  double* warp = options.estimate_board_warp ? board_warp : nullptr;
  const std::vector<TermRef> terms = AllTerms(*views);
  const int num_params = GetLensModelInfo(model).num_params;
  if (static_cast<int>(params->size()) != num_params) {
    throw std::invalid_argument("SolveBundle: params size does not match the lens model");
  }
  // The exact model refreshes ∂δ/∂θ at each new solution until the solution stops moving; one
  // refresh is typical because δ's Jacobian barely changes between the start and the optimum.
  const bool with_offset_jacobian =
      options.model == MeasurementModel::kDistortedImageCenter && options.offset_jacobian;
  const int max_rounds = with_offset_jacobian ? 3 : 1;
  for (int round = 0; round < max_rounds; ++round) {
    std::vector<OffsetJacobian> offset_jacobians;
    if (with_offset_jacobian &&
        !ComputeOffsetJacobians(options, board, model, width, height, *params, *views, warp, terms,
                                &offset_jacobians)) {
      summary.message =
          "a circle's distorted image cannot be evaluated at the start point "
          "(part of it behind the camera?)";
      return summary;
    }
    const std::vector<double> start = *params;
    ceres::Problem problem;
    DispatchLensModel(model, [&](auto m) {
      using Model = decltype(m);
      AddResiduals<Model>(options, board, width, height, views, terms, offset_jacobians,
                          params->data(), warp, &problem);
    });
    if (!options.fixed_param_indices.empty()) {
      if (static_cast<int>(options.fixed_param_indices.size()) >= num_params) {
        problem.SetParameterBlockConstant(params->data());
      } else {
        problem.SetManifold(params->data(),
                            new ceres::SubsetManifold(num_params, options.fixed_param_indices));
      }
    }
    ceres::Solver::Options solver_options;
    solver_options.linear_solver_type = ceres::DENSE_SCHUR;
    // Ceres' own threads, at most the cores (it caps them there itself, warning at every solve).
    solver_options.num_threads =
        std::min(EffectiveThreadCount(options.num_threads), HardwareThreads());
    solver_options.max_num_iterations = options.max_iterations;
    solver_options.function_tolerance = options.function_tolerance;
    solver_options.gradient_tolerance = 1e-12;
    solver_options.parameter_tolerance = options.parameter_tolerance;
    solver_options.logging_type = ceres::SILENT;
    ceres::Solver::Summary ceres_summary;
    ceres::Solve(solver_options, &problem, &ceres_summary);
    summary.iterations += static_cast<int>(ceres_summary.iterations.size());
    summary.final_cost = ceres_summary.final_cost;
    summary.converged = ceres_summary.termination_type == ceres::CONVERGENCE;
    if (!summary.converged) {
      summary.message = "Ceres did not converge: " + ceres_summary.message;
      return summary;
    }
    if (MaxRelativeChange(start, *params) < 1e-6) break;
  }
  return summary;
}

bool EccentricityJacobianAt(const Camera& camera, const BoardSpec& board, int index,
                            const double* pose, const double* board_warp, int samples_per_circle,
                            Eigen::Matrix<double, 2, Eigen::Dynamic, Eigen::RowMajor>* jacobian) {
  return EccentricityJacobian(camera.model(), camera.width(), camera.height(),
                              camera.params().data(), camera.info().num_params, board, index, pose,
                              board_warp, samples_per_circle, jacobian);
}

}  // namespace circlemetry::internal
