#include "calibrate_bundle.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <memory>
#include <stdexcept>

#include "circlemetry/calib/circle_image.h"
#include "circlemetry/core/parallel.h"

namespace circlemetry::internal {
namespace {

constexpr int kPoseSize = 6;

// Distorted projection of a board point: the measurement model of kZhang-style fits.
template <typename Model>
struct PointCost {
  PointCost(const Eigen::Vector3d& board_point, const Eigen::Vector2d& observed)
      : X(board_point), obs(observed) {}

  template <typename T>
  bool operator()(const T* intrinsics, const T* pose, T* residual) const {
    const T point[3] = {T(X.x()), T(X.y()), T(X.z())};
    T p_cam[3];
    ceres::AngleAxisRotatePoint(pose, point, p_cam);
    p_cam[0] += pose[3];
    p_cam[1] += pose[4];
    p_cam[2] += pose[5];
    T px[2];
    if (!Model::Project(intrinsics, p_cam, px)) return false;
    residual[0] = px[0] - T(obs.x());
    residual[1] = px[1] - T(obs.y());
    return true;
  }

  Eigen::Vector3d X;
  Eigen::Vector2d obs;
};

Circle3d BoardCircleInCamera(const BoardSpec& board, int index, const double* pose) {
  Eigen::Matrix3d R;
  ceres::AngleAxisToRotationMatrix(pose, R.data());  // column-major, as Eigen stores it
  const Eigen::Vector3d t(pose[3], pose[4], pose[5]);
  const Eigen::Vector3d center = board.CircleCenter(index / board.cols, index % board.cols);
  return CircleOnPlane(R, t, center, board.radius_mm());
}

// δ = centre of the distorted image − projection of the true centre, at (params, pose).
bool Eccentricity(LensModelId model, int width, int height, const double* params, int num_params,
                  const BoardSpec& board, int index, const double* pose, int samples,
                  Eigen::Vector2d* delta) {
  try {
    const Camera camera(model, width, height, std::vector<double>(params, params + num_params));
    const Circle3d circle = BoardCircleInCamera(board, index, pose);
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
                          int samples, OffsetJacobian* jacobian) {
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
    const bool ok_plus =
        Eccentricity(model, width, height, p.data(), num_params, board, index, rt, samples, &plus);
    *value = saved - h;
    const bool ok_minus =
        Eccentricity(model, width, height, p.data(), num_params, board, index, rt, samples, &minus);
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
template <typename Model>
class ExactCost : public ceres::SizedCostFunction<2, Model::kNumParams, kPoseSize> {
 public:
  ExactCost(const BoardSpec* board, int index, const Eigen::Vector2d& observed, int width,
            int height, int samples, const OffsetJacobian* offset_jacobian)
      : board_(board),
        index_(index),
        obs_(observed),
        width_(width),
        height_(height),
        samples_(samples),
        offset_jacobian_(offset_jacobian),
        point_cost_(new PointCost<Model>(
            board->CircleCenter(index / board->cols, index % board->cols), observed)) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    Eigen::Vector2d center;
    try {
      const Camera camera(Model::kId, width_, height_,
                          std::vector<double>(parameters[0], parameters[0] + Model::kNumParams));
      center = DistortedImageCenter(camera, BoardCircleInCamera(*board_, index_, parameters[1]),
                                    samples_);
    } catch (const std::exception&) {
      return false;
    }
    if (!center.allFinite()) return false;
    residuals[0] = center.x() - obs_.x();
    residuals[1] = center.y() - obs_.y();
    if (jacobians == nullptr) return true;
    double projected[2];
    if (!point_cost_.Evaluate(parameters, projected, jacobians)) return false;
    if (offset_jacobian_ == nullptr) return true;
    const OffsetJacobian& J = *offset_jacobian_;
    for (int r = 0; r < 2; ++r) {
      if (jacobians[0] != nullptr) {
        for (int c = 0; c < Model::kNumParams; ++c) {
          jacobians[0][r * Model::kNumParams + c] += J(r, c);
        }
      }
      if (jacobians[1] != nullptr) {
        for (int c = 0; c < kPoseSize; ++c) {
          jacobians[1][r * kPoseSize + c] += J(r, Model::kNumParams + c);
        }
      }
    }
    return true;
  }

 private:
  const BoardSpec* board_;
  int index_;
  Eigen::Vector2d obs_;
  int width_, height_, samples_;
  const OffsetJacobian* offset_jacobian_;
  ceres::AutoDiffCostFunction<PointCost<Model>, 2, Model::kNumParams, kPoseSize> point_cost_;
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
bool ComputeOffsetJacobians(const BundleOptions& options, const BoardSpec& board,
                            LensModelId model, int width, int height,
                            const std::vector<double>& params,
                            const std::vector<BundleView>& views,
                            const std::vector<TermRef>& terms,
                            std::vector<OffsetJacobian>* jacobians) {
  jacobians->assign(terms.size(), OffsetJacobian());
  std::vector<char> ok(terms.size(), 0);
  ParallelFor(0, static_cast<int>(terms.size()), [&](int i) {
    const BundleView& view = views[terms[i].view];
    ok[i] = EccentricityJacobian(model, width, height, params.data(),
                                 static_cast<int>(params.size()), board,
                                 view.indices[terms[i].k], view.pose, options.samples_per_circle,
                                 &(*jacobians)[i]);
  }, options.num_threads);
  return std::all_of(ok.begin(), ok.end(), [](char c) { return c != 0; });
}

// Builds the residual blocks; for the exact model the cost functions point into `offset_jacobians`.
template <typename Model>
void AddResiduals(const BundleOptions& options, const BoardSpec& board, int width, int height,
                  std::vector<BundleView>* views, const std::vector<TermRef>& terms,
                  const std::vector<OffsetJacobian>& offset_jacobians, double* intrinsics,
                  ceres::Problem* problem) {
  for (size_t i = 0; i < terms.size(); ++i) {
    BundleView& view = (*views)[terms[i].view];
    const int index = view.indices[terms[i].k];
    const Eigen::Vector2d& obs = view.observed[terms[i].k];
    ceres::CostFunction* cost;
    if (options.model == MeasurementModel::kProjectedCenter) {
      cost = new ceres::AutoDiffCostFunction<PointCost<Model>, 2, Model::kNumParams, kPoseSize>(
          new PointCost<Model>(board.CircleCenter(index / board.cols, index % board.cols), obs));
    } else {
      cost = new ExactCost<Model>(&board, index, obs, width, height, options.samples_per_circle,
                                  options.offset_jacobian ? &offset_jacobians[i] : nullptr);
    }
    problem->AddResidualBlock(cost, nullptr, intrinsics, view.pose);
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

bool PredictMeasurement(MeasurementModel model, const Camera& camera, const BoardSpec& board,
                        int index, const double* pose, int samples_per_circle,
                        Eigen::Vector2d* predicted) {
  try {
    const Circle3d circle = BoardCircleInCamera(board, index, pose);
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
                          std::vector<BundleView>* views) {
  BundleSummary summary;
  const std::vector<TermRef> terms = AllTerms(*views);
  const int num_params = GetLensModelInfo(model).num_params;
  if (static_cast<int>(params->size()) != num_params) {
    throw std::invalid_argument("SolveBundle: params size does not match the lens model");
  }
  // The exact model refreshes ∂δ/∂θ at each new solution until the solution stops moving; one
  // refresh is typical because δ's Jacobian barely changes between the Zhang start and the optimum.
  const bool with_offset_jacobian =
      options.model == MeasurementModel::kDistortedImageCenter && options.offset_jacobian;
  const int max_rounds = with_offset_jacobian ? 3 : 1;
  for (int round = 0; round < max_rounds; ++round) {
    std::vector<OffsetJacobian> offset_jacobians;
    if (with_offset_jacobian &&
        !ComputeOffsetJacobians(options, board, model, width, height, *params, *views, terms,
                                &offset_jacobians)) {
      summary.message = "a circle's distorted image cannot be evaluated at the start point "
                        "(part of it behind the camera?)";
      return summary;
    }
    const std::vector<double> start = *params;
    ceres::Problem problem;
    DispatchLensModel(model, [&](auto m) {
      using Model = decltype(m);
      AddResiduals<Model>(options, board, width, height, views, terms, offset_jacobians,
                          params->data(), &problem);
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
    solver_options.function_tolerance = 1e-12;
    solver_options.gradient_tolerance = 1e-12;
    solver_options.parameter_tolerance = 1e-10;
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
                            const double* pose, int samples_per_circle,
                            Eigen::Matrix<double, 2, Eigen::Dynamic, Eigen::RowMajor>* jacobian) {
  return EccentricityJacobian(camera.model(), camera.width(), camera.height(),
                              camera.params().data(), camera.info().num_params, board, index,
                              pose, samples_per_circle, jacobian);
}

}  // namespace circlemetry::internal
