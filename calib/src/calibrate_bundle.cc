#include "calibrate_bundle.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>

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

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

// The rotation of a pose and the factors of the derivative of the angle-axis rotation
// ([Gallego 2015], docs/algorithms.md#exact), ∂(R X)/∂ω = −L [X]× M with
//   L = R,  M = (ω ωᵀ + (Rᵀ − I) [ω]×) / θ²,
// and L = M = I where ceres::AngleAxisRotatePoint uses its first-order branch (θ² ≤ ε). Computed
// once per view: its circles share the sine, the cosine and the matrices.
struct PoseRotation {
  explicit PoseRotation(const double* pose) {
    ceres::AngleAxisToRotationMatrix(pose, R.data());  // column-major, as Eigen stores it
    const Eigen::Vector3d omega(pose[0], pose[1], pose[2]);
    const double theta2 = omega.squaredNorm();
    if (theta2 > std::numeric_limits<double>::epsilon()) {
      L = R;
      M = (omega * omega.transpose() +
           (R.transpose() - Eigen::Matrix3d::Identity()) * Skew(omega)) /
          theta2;
    } else {
      L.setIdentity();
      M.setIdentity();
    }
  }
  Eigen::Matrix3d R, L, M;
};

// One circle of the projected-centre model: its flat board point, measurement, weight and
// BoardWarpBasis (read only with the warp block).
struct PointTerm {
  Eigen::Vector3d X;
  Eigen::Vector2d observed;
  double weight = 1.0;
  Eigen::Vector2d basis = Eigen::Vector2d::Zero();
};

// PointCost's residual with its Jacobians derived by hand: the lens model's ProjectWithJacobians
// chained with PoseRotation's derivative. Each non-null Jacobian receives the term's two rows
// (row-major, ∂/∂intrinsics 2 × kN, ∂/∂pose 2 × 6, ∂/∂warp 2 × 2), times the weight like the
// residual. Autodiff of PointCost evaluated 15–18 Jet components through every operation and was
// most of a solve; it stays as the test oracle (MakePointCost).
template <typename Model, bool kWarp>
bool ProjectedResidual(const PointTerm& term, const double* intrinsics, const double* pose,
                       const double* warp, const PoseRotation& rotation, double* residual,
                       double* J_intrinsics, double* J_pose, double* J_warp) {
  Eigen::Vector3d X = term.X;
  if constexpr (kWarp) X.z() += warp[0] * term.basis.x() + warp[1] * term.basis.y();
  const Eigen::Vector3d p = rotation.R * X + Eigen::Vector3d(pose[3], pose[4], pose[5]);
  double px[2];
  Eigen::Matrix<double, 2, 3, Eigen::RowMajor> dpx_dp;
  const bool want_point = J_pose != nullptr || J_warp != nullptr;
  if (!Model::ProjectWithJacobians(intrinsics, p.data(), px, J_intrinsics,
                                   want_point ? dpx_dp.data() : nullptr)) {
    return false;
  }
  const double w = term.weight;
  residual[0] = (px[0] - term.observed.x()) * w;
  residual[1] = (px[1] - term.observed.y()) * w;
  if (J_intrinsics != nullptr) {
    for (int k = 0; k < 2 * Model::kNumParams; ++k) J_intrinsics[k] *= w;
  }
  if (!want_point) return true;
  const Eigen::Matrix<double, 2, 3> A = w * dpx_dp;
  if (J_pose != nullptr) {
    Eigen::Map<Eigen::Matrix<double, 2, kPoseSize, Eigen::RowMajor>> J(J_pose);
    J.template leftCols<3>() = -(A * rotation.L) * Skew(X) * rotation.M;
    J.template rightCols<3>() = A;
  }
  if constexpr (kWarp) {
    if (J_warp != nullptr) {
      Eigen::Map<Eigen::Matrix<double, 2, kWarpSize, Eigen::RowMajor>> J(J_warp);
      J = (A * rotation.R.col(2)) * term.basis.transpose();
    }
  }
  return true;
}

// Every term's ProjectedResidual at one pose into consecutive pairs of residuals and Jacobian
// rows; parameters as Ceres passes them (intrinsics, pose and, with kWarp, the warp).
template <typename Model, bool kWarp>
bool ProjectedResiduals(const std::vector<PointTerm>& terms, double const* const* parameters,
                        double* residuals, double** jacobians) {
  const double* warp = kWarp ? parameters[2] : nullptr;
  const PoseRotation rotation(parameters[1]);
  auto rows = [&](int block, size_t k, int block_size) -> double* {
    if (jacobians == nullptr || jacobians[block] == nullptr) return nullptr;
    return jacobians[block] + 2 * k * block_size;
  };
  for (size_t k = 0; k < terms.size(); ++k) {
    if (!ProjectedResidual<Model, kWarp>(terms[k], parameters[0], parameters[1], warp, rotation,
                                         residuals + 2 * k, rows(0, k, Model::kNumParams),
                                         rows(1, k, kPoseSize),
                                         kWarp ? rows(2, k, kWarpSize) : nullptr)) {
      return false;
    }
  }
  return true;
}

// One residual block per view (2 residuals per circle, in the view's order) rather than per
// circle: Ceres' work per residual block (its evaluation bookkeeping, the Schur elimination of
// 2-row blocks) was more than the residuals' own; per view it is paid 100 times less often.
// Parameter blocks: the intrinsics, the pose and, with kWarp, the board warp.
template <typename Model, bool kWarp>
class ViewCostFunction : public ceres::CostFunction {
 public:
  explicit ViewCostFunction(std::vector<PointTerm> terms) : terms_(std::move(terms)) {
    set_num_residuals(2 * static_cast<int>(terms_.size()));
    mutable_parameter_block_sizes()->push_back(Model::kNumParams);
    mutable_parameter_block_sizes()->push_back(kPoseSize);
    if (kWarp) mutable_parameter_block_sizes()->push_back(kWarpSize);
  }

 protected:
  const std::vector<PointTerm>& terms() const { return terms_; }

 private:
  std::vector<PointTerm> terms_;
};

template <typename Model, bool kWarp>
class ProjectedViewCost : public ViewCostFunction<Model, kWarp> {
 public:
  using ViewCostFunction<Model, kWarp>::ViewCostFunction;

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    return ProjectedResiduals<Model, kWarp>(this->terms(), parameters, residuals, jacobians);
  }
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

// Every value the bundle solves for: the intrinsics, every pose and the warp (nullptr: none).
std::vector<double> SolverState(const std::vector<double>& params,
                                const std::vector<BundleView>& views, const double* warp) {
  std::vector<double> state = params;
  for (const BundleView& v : views) state.insert(state.end(), v.pose, v.pose + kPoseSize);
  if (warp != nullptr) state.insert(state.end(), warp, warp + kWarpSize);
  return state;
}

// The exact model's predicted measurements (DistortedImageCenter) of every term at the point
// Ceres is about to evaluate, computed once per point for all residual blocks. Ceres evaluates
// the Jacobian at the point whose cost it has just accepted, so half of the evaluations reuse
// the last point's centres; and the centres, most of an exact solve, are spread over the cores by
// ParallelFor, each written to its own slot, while Ceres itself runs on one thread (SolveBundle).
// The point before the last is kept too: a solve that stops on the parameter tolerance has just
// evaluated a step it does not take, and its solution's centres are the previous point's.
class ExactCenters : public ceres::EvaluationCallback {
 public:
  ExactCenters(const BoardSpec& board, LensModelId model, int width, int height, int samples,
               int num_threads, const std::vector<TermRef>& terms,
               const std::vector<BundleView>& views, const std::vector<double>& params,
               const double* warp)
      : board_(board),
        model_(model),
        width_(width),
        height_(height),
        samples_(samples),
        num_threads_(num_threads),
        terms_(terms),
        views_(views),
        params_(params),
        warp_(warp) {}

  void PrepareForEvaluation(bool /*evaluate_jacobians*/, bool /*new_evaluation_point*/) override {
    // Ceres has copied the point into the user's parameter blocks; compare it with the points of
    // the cached centres rather than trust new_evaluation_point, so a cache hit is exact.
    std::vector<double> state = State();
    if (state == current_.state) return;
    std::swap(current_, previous_);
    if (state == current_.state) return;
    current_.state = std::move(state);
    current_.centers.resize(terms_.size());
    current_.ok.assign(terms_.size(), 0);
    std::optional<Camera> camera;
    try {
      camera.emplace(model_, width_, height_, params_);
    } catch (const std::exception&) {
      return;  // not a camera (e.g. fx ≤ 0 at a trial step): no term can be evaluated
    }
    Point& point = current_;
    ParallelFor(
        0, static_cast<int>(terms_.size()),
        [&](int i) {
          const BundleView& view = views_[terms_[i].view];
          point.ok[i] = PredictMeasurement(MeasurementModel::kDistortedImageCenter, *camera, board_,
                                           view.indices[terms_[i].k], view.pose, warp_, samples_,
                                           &point.centers[i]);
        },
        num_threads_);
  }

  // Every term's centre when a cached point is the user's current one (after Solve: the
  // solution) and all of them could be evaluated there.
  bool AllAtCurrentPoint(std::vector<Eigen::Vector2d>* centers) const {
    const std::vector<double> state = State();
    for (const Point* p : {&current_, &previous_}) {
      if (p->state.empty() || p->state != state) continue;
      if (std::any_of(p->ok.begin(), p->ok.end(), [](char c) { return c == 0; })) return false;
      *centers = p->centers;
      return true;
    }
    return false;
  }

  // The centre of term i at the current point; false when it cannot be evaluated there.
  bool Center(int i, Eigen::Vector2d* center) const {
    if (!current_.ok[i]) return false;
    *center = current_.centers[i];
    return true;
  }

 private:
  struct Point {
    std::vector<double> state;  // intrinsics, every pose, the warp
    std::vector<Eigen::Vector2d> centers;
    std::vector<char> ok;
  };

  std::vector<double> State() const { return SolverState(params_, views_, warp_); }

  const BoardSpec& board_;
  LensModelId model_;
  int width_, height_, samples_, num_threads_;
  const std::vector<TermRef>& terms_;
  const std::vector<BundleView>& views_;
  const std::vector<double>& params_;
  const double* warp_;
  Point current_, previous_;
};

// The exact measurement: the estimator's centre of the circle's distorted image, one residual
// block per view like ProjectedViewCost. The residual is evaluated exactly at every step, so the
// solution explains the measurements with the estimator's own model. The Jacobian is that of the
// projected centre (ProjectedResidual), optionally plus ∂δ/∂θ (central differences, cached at the
// start of each refresh round). δ's Jacobian is ~1e-3 of the projection's; leaving it out changes
// only the Newton direction, so the solution still makes the exact residuals vanish on noise-free
// data, and on noisy data moves by ~1e-3 σ (tested). kWarp: a third parameter block, the board
// warp; its Jacobian is that of the projected centre. Residual and Jacobian are multiplied by the
// observation's weight.
template <typename Model, bool kWarp>
class ExactViewCost : public ViewCostFunction<Model, kWarp> {
 public:
  // The view's circles are the terms first_term, first_term + 1, ... of `centers`;
  // `offset_jacobians` (per term; nullptr = left out) likewise.
  ExactViewCost(std::vector<PointTerm> terms, const ExactCenters* centers, int first_term,
                const std::vector<OffsetJacobian>* offset_jacobians)
      : ViewCostFunction<Model, kWarp>(std::move(terms)),
        centers_(centers),
        first_term_(first_term),
        offset_jacobians_(offset_jacobians) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const std::vector<PointTerm>& terms = this->terms();
    for (size_t k = 0; k < terms.size(); ++k) {
      Eigen::Vector2d center;
      if (!centers_->Center(first_term_ + static_cast<int>(k), &center)) return false;
      residuals[2 * k] = (center.x() - terms[k].observed.x()) * terms[k].weight;
      residuals[2 * k + 1] = (center.y() - terms[k].observed.y()) * terms[k].weight;
    }
    if (jacobians == nullptr) return true;
    std::vector<double> projected(2 * terms.size());
    if (!ProjectedResiduals<Model, kWarp>(terms, parameters, projected.data(), jacobians)) {
      return false;
    }
    if (offset_jacobians_ != nullptr) AddOffsetJacobians(jacobians);
    return true;
  }

 private:
  void AddOffsetJacobians(double** jacobians) const {
    constexpr int kN = Model::kNumParams;
    const std::vector<PointTerm>& terms = this->terms();
    for (size_t k = 0; k < terms.size(); ++k) {
      const OffsetJacobian& J = (*offset_jacobians_)[first_term_ + k];
      const double w = terms[k].weight;
      for (int r = 0; r < 2; ++r) {
        const size_t row = 2 * k + r;
        if (jacobians[0] != nullptr) {
          for (int c = 0; c < kN; ++c) jacobians[0][row * kN + c] += w * J(r, c);
        }
        if (jacobians[1] != nullptr) {
          for (int c = 0; c < kPoseSize; ++c) jacobians[1][row * kPoseSize + c] += w * J(r, kN + c);
        }
      }
    }
  }

  const ExactCenters* centers_;
  int first_term_;
  const std::vector<OffsetJacobian>* offset_jacobians_;
};

// Ends an exact-model solve after the last step that matters. Its Jacobian leaves out δ's, so near
// the solution each step is the previous one times about the ratio of δ's Jacobian to the
// projection's (3e-3 to 5e-3 on bench_calib_speed's lens): after a step below 100× Ceres'
// parameter tolerance, the next is below the tolerance itself while that ratio is under 1e-2 (and
// a larger ratio would leave the solution short by about ratio / (1 − ratio) of that step). Ceres
// would only find out after evaluating the next candidate: a full set of centres that the
// solution then does not use.
class StopAfterLastExactStep : public ceres::IterationCallback {
 public:
  StopAfterLastExactStep(double parameter_tolerance, const std::vector<double>& params,
                         const std::vector<BundleView>& views, const double* warp)
      : tolerance_(parameter_tolerance), params_(params), views_(views), warp_(warp) {}

  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    if (s.iteration == 0 || !s.step_is_successful) return ceres::SOLVER_CONTINUE;
    // The evaluation callback has Ceres copy each point it evaluates into the user's blocks; after
    // a successful step that is the new solution.
    const std::vector<double> x = SolverState(params_, views_, warp_);
    const double x_norm =
        Eigen::Map<const Eigen::VectorXd>(x.data(), static_cast<Eigen::Index>(x.size())).norm();
    const bool last = s.step_norm <= 100.0 * tolerance_ * (x_norm + tolerance_);
    return last ? ceres::SOLVER_TERMINATE_SUCCESSFULLY : ceres::SOLVER_CONTINUE;
  }

 private:
  double tolerance_;
  const std::vector<double>& params_;
  const std::vector<BundleView>& views_;
  const double* warp_;
};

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

// BoardWarpBasis at board point X, given the board's Extent() (which visits every circle: once
// per view, not per circle).
Eigen::Vector2d WarpBasisAt(const Eigen::Vector3d& X, const Eigen::Vector2d& extent) {
  const double xr = X.x() / extent.x(), yr = X.y() / extent.y();
  return {4.0 * xr * (1.0 - xr), 4.0 * yr * (1.0 - yr)};
}

// The view's circles as PointTerms; their warp basis only `with_warp`.
std::vector<PointTerm> ViewTerms(const BoardSpec& board, const BundleView& view, bool with_warp) {
  std::vector<PointTerm> terms(view.indices.size());
  const Eigen::Vector2d extent = with_warp ? board.Extent() : Eigen::Vector2d::Ones();
  for (size_t k = 0; k < terms.size(); ++k) {
    const int index = view.indices[k];
    terms[k].X = board.CircleCenter(index / board.cols, index % board.cols);
    terms[k].observed = view.observed[k];
    terms[k].weight = view.weight(k);
    if (with_warp) terms[k].basis = WarpBasisAt(terms[k].X, extent);
  }
  return terms;
}

template <typename Model, bool kWarp>
ceres::CostFunction* NewViewCost(const BundleOptions& options, std::vector<PointTerm> terms,
                                 const ExactCenters* centers, int first_term,
                                 const std::vector<OffsetJacobian>& offset_jacobians) {
  if (options.model == MeasurementModel::kProjectedCenter) {
    return new ProjectedViewCost<Model, kWarp>(std::move(terms));
  }
  return new ExactViewCost<Model, kWarp>(std::move(terms), centers, first_term,
                                         options.offset_jacobian ? &offset_jacobians : nullptr);
}

// One residual block per view (a view without circles has none); for the exact model the cost
// functions point into `centers` and `offset_jacobians`, whose terms are AllTerms(*views).
// `warp` non-null: every residual also depends on the warp block.
template <typename Model>
void AddResiduals(const BundleOptions& options, const BoardSpec& board,
                  std::vector<BundleView>* views,
                  const std::vector<OffsetJacobian>& offset_jacobians, const ExactCenters* centers,
                  double* intrinsics, double* warp, ceres::Problem* problem) {
  int first_term = 0;
  for (BundleView& view : *views) {
    std::vector<PointTerm> terms = ViewTerms(board, view, warp != nullptr);
    const int n = static_cast<int>(terms.size());
    if (n > 0 && warp == nullptr) {
      problem->AddResidualBlock(NewViewCost<Model, false>(options, std::move(terms), centers,
                                                          first_term, offset_jacobians),
                                nullptr, intrinsics, view.pose);
    } else if (n > 0) {
      problem->AddResidualBlock(NewViewCost<Model, true>(options, std::move(terms), centers,
                                                         first_term, offset_jacobians),
                                nullptr, intrinsics, view.pose, warp);
    }
    first_term += n;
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
  return WarpBasisAt(board.CircleCenter(index / board.cols, index % board.cols), board.Extent());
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
    std::unique_ptr<ExactCenters> centers;
    ceres::Problem::Options problem_options;
    if (options.model == MeasurementModel::kDistortedImageCenter) {
      centers =
          std::make_unique<ExactCenters>(board, model, width, height, options.samples_per_circle,
                                         options.num_threads, terms, *views, *params, warp);
      problem_options.evaluation_callback = centers.get();
    }
    ceres::Problem problem(problem_options);
    DispatchLensModel(model, [&](auto m) {
      using Model = decltype(m);
      AddResiduals<Model>(options, board, views, offset_jacobians, centers.get(), params->data(),
                          warp, &problem);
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
    // One thread: with the Jacobians derived by hand a residual block costs less than handing it
    // to a thread (on 2 busy cores threaded Ceres took 3-4× the wall time of one thread), and
    // Ceres' threads combine the cost, gradient and Schur complement in whatever order they
    // finish, so repeated solves differed in the 11th digit and, through the stopping tests, in
    // their iteration counts. The exact model's centres, the costly part, are still spread over
    // the cores by ExactCenters.
    solver_options.num_threads = 1;
    solver_options.max_num_iterations = options.max_iterations;
    solver_options.function_tolerance = options.function_tolerance;
    solver_options.gradient_tolerance = 1e-12;
    solver_options.parameter_tolerance = options.parameter_tolerance;
    solver_options.logging_type = ceres::SILENT;
    if (options.near_minimum) solver_options.initial_trust_region_radius = 1e16;
    std::unique_ptr<StopAfterLastExactStep> stop;
    if (centers != nullptr) {
      stop = std::make_unique<StopAfterLastExactStep>(options.parameter_tolerance, *params, *views,
                                                      warp);
      solver_options.callbacks.push_back(stop.get());
    }
    ceres::Solver::Summary ceres_summary;
    ceres::Solve(solver_options, &problem, &ceres_summary);
    summary.iterations += static_cast<int>(ceres_summary.iterations.size());
    summary.final_cost = ceres_summary.final_cost;
    summary.converged = ceres_summary.termination_type == ceres::CONVERGENCE ||
                        ceres_summary.termination_type == ceres::USER_SUCCESS;
    summary.predicted.clear();
    if (centers != nullptr) centers->AllAtCurrentPoint(&summary.predicted);
    if (!summary.converged) {
      summary.message = "Ceres did not converge: " + ceres_summary.message;
      return summary;
    }
    if (MaxRelativeChange(start, *params) < 1e-6) break;
  }
  return summary;
}

std::unique_ptr<ceres::CostFunction> MakePointCost(LensModelId model,
                                                   const Eigen::Vector3d& board_point,
                                                   const Eigen::Vector2d& observed, double weight,
                                                   const Eigen::Vector2d* warp_basis,
                                                   bool autodiff) {
  return DispatchLensModel(model, [&](auto m) -> std::unique_ptr<ceres::CostFunction> {
    using Model = decltype(m);
    constexpr int kN = Model::kNumParams;
    PointTerm term;
    term.X = board_point;
    term.observed = observed;
    term.weight = weight;
    if (warp_basis == nullptr) {
      if (autodiff) {
        return std::make_unique<ceres::AutoDiffCostFunction<PointCost<Model>, 2, kN, kPoseSize>>(
            new PointCost<Model>(board_point, observed, weight));
      }
      return std::make_unique<ProjectedViewCost<Model, false>>(std::vector<PointTerm>{term});
    }
    if (autodiff) {
      return std::make_unique<
          ceres::AutoDiffCostFunction<PointCost<Model>, 2, kN, kPoseSize, kWarpSize>>(
          new PointCost<Model>(board_point, observed, weight, *warp_basis));
    }
    term.basis = *warp_basis;
    return std::make_unique<ProjectedViewCost<Model, true>>(std::vector<PointTerm>{term});
  });
}

bool EccentricityJacobianAt(const Camera& camera, const BoardSpec& board, int index,
                            const double* pose, const double* board_warp, int samples_per_circle,
                            Eigen::Matrix<double, 2, Eigen::Dynamic, Eigen::RowMajor>* jacobian) {
  return EccentricityJacobian(camera.model(), camera.width(), camera.height(),
                              camera.params().data(), camera.info().num_params, board, index, pose,
                              board_warp, samples_per_circle, jacobian);
}

}  // namespace circlemetry::internal
