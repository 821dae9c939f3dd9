// The calibration's parameter covariance σ² (JᵀJ)⁻¹ over the intrinsics and every view's pose,
// from the block structure of JᵀJ (docs/algorithms.md#calibration-uncertainty).
//
// A residual of view v depends on the intrinsics θ and on that view's pose only, so
//     JᵀJ = [ A    B_1 … B_V ]      A = Σ J_θᵀJ_θ,  B_v = Σ_v J_θᵀJ_v,  C_v = Σ_v J_vᵀJ_v.
//           [ B_vᵀ diag(C_v) ]
// Eliminating the poses leaves the Schur complement S = A − Σ B_v C_v⁻¹ B_vᵀ (params²), and
//     Σ_θθ = σ² S⁻¹,  K_v = −C_v⁻¹ B_vᵀ,  Σ_θv = Σ_θθ K_vᵀ,
//     Σ_vw = K_v Σ_θθ K_wᵀ + [v = w] σ² C_v⁻¹.
// That costs O(V) 6×6 inversions and one params×params one, against (params + 6V)³ for the dense
// inverse, and memory O(V) instead of O(V²).
//
// With observation weights w_i (CircleObservation::weight, σ_i = σ / w_i) J and the residuals are
// those of the weighted problem (rows times w_i), so σ is that of a weight-1 observation.
//
// With the board warp solved, its two parameters w join θ in the global block g = (θ, w), so S is
// (params + 2)², and Σ_θθ is the intrinsics' block of σ² S⁻¹: their σ include the warp's. The
// result's structure (uncertainty.h) holds poses as responses to θ alone, so the warp is
// marginalised into it: with w = R θ + e_w (R = Σ_wθ Σ_θθ⁻¹, Σ_w|θ = Σ_ww − R Σ_θw),
//     K_v = K_vθ + K_vw R,   Σ_v|θ = σ² C_v⁻¹ + K_vw Σ_w|θ K_vwᵀ.
// Σ_θθ, Σ_θv and Σ_vv are then exact; Σ_vw of two different views lacks K_vw Σ_w|θ K_wwᵀ (the
// views' shared response to the warp's own error), which that structure cannot hold.
#include <ceres/jet.h>
#include <ceres/rotation.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "calibrate_bundle.h"
#include "circlemetry/core/parallel.h"

namespace circlemetry::internal {
namespace {

constexpr int kPoseSize = 6;
constexpr int kWarpSize = 2;
using Matrix6 = Eigen::Matrix<double, 6, 6>;
using Matrix26 = Eigen::Matrix<double, 2, 6>;

// The projected centre of board point X (flat) moved by warp · basis along z, under
// (params, pose), and its Jacobian with respect to all three, by forward-mode autodiff of the
// model's own Project (the residual of every method has this Jacobian; kDistortedImageCenter
// optionally adds ∂δ/∂θ).
template <typename Model>
bool ProjectedPointJacobian(const std::vector<double>& params, const double* pose,
                            const Eigen::Vector3d& X, const Eigen::Vector2d& basis,
                            const Eigen::Vector2d& warp, Eigen::Vector2d* projected,
                            Eigen::MatrixXd* J_intr, Matrix26* J_pose, Eigen::Matrix2d* J_warp) {
  constexpr int kN = Model::kNumParams;
  using Jet = ceres::Jet<double, kN + kPoseSize + kWarpSize>;
  Jet intr[kN];
  for (int k = 0; k < kN; ++k) intr[k] = Jet(params[k], k);
  Jet rt[kPoseSize];
  for (int k = 0; k < kPoseSize; ++k) rt[k] = Jet(pose[k], kN + k);
  const Jet w[kWarpSize] = {Jet(warp.x(), kN + kPoseSize), Jet(warp.y(), kN + kPoseSize + 1)};
  const Jet point[3] = {Jet(X.x()), Jet(X.y()), Jet(X.z()) + w[0] * basis.x() + w[1] * basis.y()};
  Jet p_cam[3];
  ceres::AngleAxisRotatePoint(rt, point, p_cam);
  for (int k = 0; k < 3; ++k) p_cam[k] += rt[3 + k];
  Jet px[2];
  if (!Model::Project(intr, p_cam, px)) return false;
  J_intr->resize(2, kN);
  for (int r = 0; r < 2; ++r) {
    (*projected)(r) = px[r].a;
    J_intr->row(r) = px[r].v.template head<kN>().transpose();
    J_pose->row(r) = px[r].v.template segment<kPoseSize>(kN).transpose();
    J_warp->row(r) = px[r].v.template tail<kWarpSize>().transpose();
  }
  return true;
}

// JᵀJ blocks and the residuals' square sum of one view (definitions at the top), each residual
// and its Jacobian rows multiplied by the observation's weight; the global block is the
// intrinsics, then the warp when it is solved.
struct ViewBlocks {
  bool ok = false;
  Eigen::MatrixXd A;                           // global × global
  Eigen::Matrix<double, Eigen::Dynamic, 6> B;  // global × 6
  Matrix6 C = Matrix6::Zero();
  double sum_sq = 0.0;
};

ViewBlocks AccumulateView(const BundleOptions& options, const BoardSpec& board,
                          const Camera& camera, const BundleView& view, const double* warp) {
  const int n = camera.info().num_params;
  const int ng = n + (warp != nullptr ? kWarpSize : 0);
  ViewBlocks out;
  out.A = Eigen::MatrixXd::Zero(ng, ng);
  out.B = Eigen::Matrix<double, Eigen::Dynamic, 6>::Zero(ng, 6);
  const bool exact = options.model == MeasurementModel::kDistortedImageCenter;
  const Eigen::Vector2d w =
      warp != nullptr ? Eigen::Vector2d(warp[0], warp[1]) : Eigen::Vector2d::Zero();
  Eigen::MatrixXd J_global(2, ng);
  for (size_t k = 0; k < view.indices.size(); ++k) {
    const int index = view.indices[k];
    const Eigen::Vector3d X = board.CircleCenter(index / board.cols, index % board.cols);
    const Eigen::Vector2d basis = BoardWarpBasis(board, index);
    Eigen::Vector2d predicted;
    Eigen::MatrixXd J_intr;
    Matrix26 J_pose;
    Eigen::Matrix2d J_warp;
    const bool ok = DispatchLensModel(camera.model(), [&](auto m) {
      return ProjectedPointJacobian<decltype(m)>(camera.params(), view.pose, X, basis, w,
                                                 &predicted, &J_intr, &J_pose, &J_warp);
    });
    if (!ok) return out;
    if (exact) {
      if (!PredictMeasurement(options.model, camera, board, index, view.pose, warp,
                              options.samples_per_circle, &predicted)) {
        return out;
      }
      if (options.offset_jacobian) {
        Eigen::Matrix<double, 2, Eigen::Dynamic, Eigen::RowMajor> J_offset;
        if (!EccentricityJacobianAt(camera, board, index, view.pose, warp,
                                    options.samples_per_circle, &J_offset)) {
          return out;
        }
        J_intr += J_offset.leftCols(n);
        J_pose += J_offset.rightCols(kPoseSize);
      }
    }
    // The weighted problem the solvers minimise: residual and Jacobian rows times the weight.
    const double weight = view.weight(k);
    J_global.leftCols(n) = weight * J_intr;
    if (warp != nullptr) J_global.rightCols(kWarpSize) = weight * J_warp;
    J_pose *= weight;
    out.sum_sq += (weight * (view.observed[k] - predicted)).squaredNorm();
    out.A.noalias() += J_global.transpose() * J_global;
    out.B.noalias() += J_global.transpose() * J_pose;
    out.C.noalias() += J_pose.transpose() * J_pose;
  }
  out.ok = true;
  return out;
}

// The inverse of a symmetric positive definite matrix by its eigen-decomposition; false when the
// smallest eigenvalue is below `rel` of the largest (the data do not determine some direction).
bool InverseSpd(const Eigen::MatrixXd& M, double rel, Eigen::MatrixXd* inverse, double* condition) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(M);
  const Eigen::VectorXd& ev = eig.eigenvalues();
  const int n = static_cast<int>(ev.size());
  *condition = ev(n - 1) / std::max(ev(0), 1e-300);
  if (eig.info() != Eigen::Success || !(ev(0) > rel * ev(n - 1))) return false;
  *inverse = eig.eigenvectors() * ev.cwiseInverse().asDiagonal() * eig.eigenvectors().transpose();
  return true;
}

}  // namespace

CalibrationUncertainty EstimateUncertainty(const BundleOptions& options, const BoardSpec& board,
                                           const Camera& camera,
                                           const std::vector<BundleView>& views,
                                           const double* board_warp,
                                           Eigen::Matrix2d* warp_covariance) {
  CalibrationUncertainty out;
  const int num_params = camera.info().num_params;
  const int num_views = static_cast<int>(views.size());
  if (options.estimate_board_warp && board_warp == nullptr) {
    throw std::invalid_argument("EstimateUncertainty: estimate_board_warp needs board_warp");
  }
  const double* warp = options.estimate_board_warp ? board_warp : nullptr;
  std::vector<char> fixed(num_params, 0);
  for (int k : options.fixed_param_indices) fixed.at(k) = 1;
  std::vector<int> free;  // free global parameters: intrinsics in params order, then the warp
  for (int k = 0; k < num_params; ++k) {
    if (!fixed[k]) free.push_back(k);
  }
  const int nfi = static_cast<int>(free.size());  // free intrinsics
  if (warp != nullptr) {
    for (int k = 0; k < kWarpSize; ++k) free.push_back(num_params + k);
  }
  const int nf = static_cast<int>(free.size());
  int m = 0;
  for (const BundleView& v : views) m += 2 * static_cast<int>(v.indices.size());
  const int n = nf + kPoseSize * num_views;
  out.num_residuals = m;
  out.num_free_parameters = n;
  if (m <= n) {
    out.status = CalibrationUncertaintyStatus::kNoRedundancy;
    out.message = "no redundancy: " + std::to_string(m) + " residuals for " + std::to_string(n) +
                  " parameters";
    return out;
  }

  // Each body fills its own view's slot; the sums over views are taken afterwards in view order,
  // so the numbers do not depend on the thread count.
  std::vector<ViewBlocks> blocks(num_views);
  ParallelFor(
      0, num_views,
      [&](int v) { blocks[v] = AccumulateView(options, board, camera, views[v], warp); },
      options.num_threads);
  double sum_sq = 0.0;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(nf, nf);
  for (int v = 0; v < num_views; ++v) {
    if (!blocks[v].ok) {
      out.status = CalibrationUncertaintyStatus::kJacobianFailed;
      out.message = "the Jacobian could not be evaluated at the solution";
      return out;
    }
    sum_sq += blocks[v].sum_sq;
    for (int a = 0; a < nf; ++a) {
      for (int b = 0; b < nf; ++b) A(a, b) += blocks[v].A(free[a], free[b]);
    }
  }

  // Jacobi scaling (unit columns of J): fx (~1e3) and k3 (~1e-1) differ by orders of magnitude.
  // Scaled quantities carry an s: J_s = J D, so Σ = D Σ_s D.
  Eigen::VectorXd d_intr(nf);
  for (int a = 0; a < nf; ++a) {
    if (!(A(a, a) > 0.0)) {
      out.status = CalibrationUncertaintyStatus::kNotDetermined;
      out.message = "parameter " + std::to_string(free[a]) + " does not affect any residual";
      return out;
    }
    d_intr(a) = 1.0 / std::sqrt(A(a, a));
  }
  Eigen::MatrixXd S = d_intr.asDiagonal() * A * d_intr.asDiagonal();
  std::vector<Eigen::Matrix<double, 6, 1>> d_pose(num_views);
  std::vector<Eigen::MatrixXd> C_inv_s(num_views), B_s(num_views);
  constexpr double kRelativeEigenvalue = 1e-14;
  for (int v = 0; v < num_views; ++v) {
    const Matrix6& C = blocks[v].C;
    for (int j = 0; j < kPoseSize; ++j) {
      if (!(C(j, j) > 0.0)) {
        out.status = CalibrationUncertaintyStatus::kNotDetermined;
        out.message = "view " + std::to_string(v) + ": pose parameter " + std::to_string(j) +
                      " does not affect any residual";
        return out;
      }
      d_pose[v](j) = 1.0 / std::sqrt(C(j, j));
    }
    double condition = 0.0;
    if (!InverseSpd(d_pose[v].asDiagonal() * C * d_pose[v].asDiagonal(), kRelativeEigenvalue,
                    &C_inv_s[v], &condition)) {
      out.status = CalibrationUncertaintyStatus::kNotDetermined;
      out.message = "view " + std::to_string(v) + ": its pose is not determined (condition " +
                    std::to_string(condition) + ")";
      return out;
    }
    B_s[v].resize(nf, kPoseSize);
    for (int a = 0; a < nf; ++a) {
      B_s[v].row(a) = d_intr(a) * blocks[v].B.row(free[a]).cwiseProduct(d_pose[v].transpose());
    }
    S.noalias() -= B_s[v] * C_inv_s[v] * B_s[v].transpose();
  }
  Eigen::MatrixXd S_inv;
  double condition = 0.0;
  if (!InverseSpd(S, kRelativeEigenvalue, &S_inv, &condition)) {
    out.status = CalibrationUncertaintyStatus::kNotDetermined;
    out.message = "JᵀJ is singular (condition of the intrinsics' Schur complement " +
                  std::to_string(condition) + "): the views do not determine all parameters";
    return out;
  }

  out.sigma_px = std::sqrt(sum_sq / (m - n));
  const double var = out.sigma_px * out.sigma_px;
  const Eigen::MatrixXd cov_free = var * d_intr.asDiagonal() * S_inv * d_intr.asDiagonal();
  out.intrinsics_covariance = Eigen::MatrixXd::Zero(num_params, num_params);
  for (int a = 0; a < nfi; ++a) {
    for (int b = 0; b < nfi; ++b) out.intrinsics_covariance(free[a], free[b]) = cov_free(a, b);
  }
  // The warp marginalised into the poses' blocks (top of the file), in scaled coordinates:
  // R_s = P_wθ P_θθ⁻¹ and P_w|θ = P_ww − R_s P_θw of P = S⁻¹ (σ² cancels in R).
  const int nw = nf - nfi;
  Eigen::MatrixXd R_s = Eigen::MatrixXd::Zero(nw, nfi);
  Eigen::MatrixXd P_w_given_theta = Eigen::MatrixXd::Zero(nw, nw);
  if (nw > 0) {
    const Eigen::MatrixXd P_ww = S_inv.bottomRightCorner(nw, nw);
    if (nfi > 0) {
      const Eigen::MatrixXd P_tt = S_inv.topLeftCorner(nfi, nfi);
      const Eigen::MatrixXd P_wt = S_inv.bottomLeftCorner(nw, nfi);
      R_s = P_tt.ldlt().solve(P_wt.transpose()).transpose();
      P_w_given_theta = P_ww - R_s * P_wt.transpose();
    } else {
      P_w_given_theta = P_ww;
    }
    if (warp_covariance != nullptr) *warp_covariance = cov_free.bottomRightCorner(nw, nw);
  }
  out.intrinsics_stddev.resize(num_params);
  for (int k = 0; k < num_params; ++k) {
    out.intrinsics_stddev[k] = std::sqrt(std::max(0.0, out.intrinsics_covariance(k, k)));
  }
  out.views.resize(num_views);
  for (int v = 0; v < num_views; ++v) {
    // Unscaled: K_v = D_v K_s,v D_θ⁻¹ and Σ_v|θ = σ² D_v C_s,v⁻¹ D_v.
    const Eigen::MatrixXd K_g = -C_inv_s[v] * B_s[v].transpose();  // 6 × free global
    const Eigen::MatrixXd K_w = K_g.rightCols(nw);
    const Eigen::MatrixXd K_s = K_g.leftCols(nfi) + K_w * R_s;
    const Eigen::MatrixXd C_cond_s = C_inv_s[v] + K_w * P_w_given_theta * K_w.transpose();
    ViewPoseCovariance& pc = out.views[v];
    pc.pose_from_intrinsics = Eigen::MatrixXd::Zero(kPoseSize, num_params);
    for (int a = 0; a < nfi; ++a) {
      pc.pose_from_intrinsics.col(free[a]) = d_pose[v].cwiseProduct(K_s.col(a)) / d_intr(a);
    }
    pc.conditional_covariance = var * d_pose[v].asDiagonal() * C_cond_s * d_pose[v].asDiagonal();
  }
  out.status = CalibrationUncertaintyStatus::kOk;

  double depth = 0.0;
  std::vector<Eigen::Matrix<double, 6, 1>> poses(num_views);
  for (int v = 0; v < num_views; ++v) {
    poses[v] = Eigen::Map<const Eigen::Matrix<double, 6, 1>>(views[v].pose);
    depth += views[v].pose[5];
  }
  depth /= std::max(1, num_views);
  std::vector<Eigen::Vector2d> pixels;
  const auto where = ImageCentreAndCorners(camera);
  for (const auto& w : where) pixels.push_back(w.second);
  const std::vector<ProjectionUncertainty> at =
      ProjectionUncertaintyAtPixels(camera, out, poses, pixels, depth);
  for (size_t i = 0; i < at.size(); ++i) {
    if (!at[i].ok()) continue;  // a corner whose ray cannot be found
    out.projection.push_back(at[i]);
    out.projection.back().where = where[i].first;
  }
  return out;
}

}  // namespace circlemetry::internal
