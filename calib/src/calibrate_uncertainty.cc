// Projection uncertainty by mrcal's rule and the intrinsics-only rule (uncertainty.h; the
// derivation in docs/algorithms.md#projection-uncertainty).
#include <ceres/jet.h>
#include <ceres/rotation.h>

#include <Eigen/Eigenvalues>
#include <cmath>

#include "circlemetry/calib/calibrate.h"
#include "circlemetry/calib/uncertainty.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/parallel.h"

namespace circlemetry {
namespace {

using Vector6 = Eigen::Matrix<double, 6, 1>;

// ∂Project(p_cam)/∂intrinsics (2 × params) and ∂Project/∂p_cam (2 × 3), by forward-mode autodiff
// of the model's template.
template <typename Model>
bool ProjectionJacobians(const std::vector<double>& params, const Eigen::Vector3d& p,
                         Eigen::MatrixXd* J_intr, Eigen::Matrix<double, 2, 3>* J_point) {
  constexpr int kN = Model::kNumParams;
  using Jet = ceres::Jet<double, kN + 3>;
  Jet intr[kN];
  for (int k = 0; k < kN; ++k) intr[k] = Jet(params[k], k);
  const Jet p_cam[3] = {Jet(p.x(), kN), Jet(p.y(), kN + 1), Jet(p.z(), kN + 2)};
  Jet px[2];
  if (!Model::Project(intr, p_cam, px)) return false;
  J_intr->resize(2, kN);
  for (int r = 0; r < 2; ++r) {
    J_intr->row(r) = px[r].v.template head<kN>().transpose();
    J_point->row(r) = px[r].v.template tail<3>().transpose();
  }
  return true;
}

// ∂(R(r) x + t)/∂(r, t) at the pose, for the fixed board-frame point x.
Eigen::Matrix<double, 3, 6> TransformJacobian(const Vector6& pose, const Eigen::Vector3d& x) {
  using Jet = ceres::Jet<double, 3>;
  const Jet r[3] = {Jet(pose(0), 0), Jet(pose(1), 1), Jet(pose(2), 2)};
  const Jet point[3] = {Jet(x.x()), Jet(x.y()), Jet(x.z())};
  Jet rotated[3];
  ceres::AngleAxisRotatePoint(r, point, rotated);
  Eigen::Matrix<double, 3, 6> J;
  for (int k = 0; k < 3; ++k) J.block<1, 3>(k, 0) = rotated[k].v.transpose();
  J.rightCols<3>().setIdentity();
  return J;
}

// p_board = R(r)ᵀ (p_cam − t): the board-frame coordinates of a camera-frame point.
Eigen::Vector3d ToBoard(const Vector6& pose, const Eigen::Vector3d& p_cam) {
  const double minus_r[3] = {-pose(0), -pose(1), -pose(2)};
  const Eigen::Vector3d d = p_cam - pose.tail<3>();
  Eigen::Vector3d x;
  ceres::AngleAxisRotatePoint(minus_r, d.data(), x.data());
  return x;
}

void Summarise(const Eigen::Matrix2d& cov, double* worst, double* rms) {
  const Eigen::Vector2d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(cov).eigenvalues();
  *worst = std::sqrt(std::max(0.0, ev(1)));
  *rms = std::sqrt(std::max(0.0, 0.5 * cov.trace()));
}

ProjectionUncertainty AtPixel(const Camera& camera, const CalibrationUncertainty& u,
                              const std::vector<Vector6>& poses, const Eigen::Vector2d& pixel,
                              double depth_mm) {
  ProjectionUncertainty out;
  out.pixel = pixel;
  out.depth_mm = depth_mm;
  const UnprojectResult ray = camera.Unproject(pixel);
  if (!ray.ok()) {
    out.status = ProjectionUncertaintyStatus::kNoRay;
    out.message = "no ray through the pixel: " + ray.message;
    return out;
  }
  const Eigen::Vector3d p(ray.normalized.x() * depth_mm, ray.normalized.y() * depth_mm, depth_mm);
  Eigen::MatrixXd g_intr;
  Eigen::Matrix<double, 2, 3> g_point;
  const bool ok = DispatchLensModel(camera.model(), [&](auto m) {
    return ProjectionJacobians<decltype(m)>(camera.params(), p, &g_intr, &g_point);
  });
  if (!ok) {
    out.status = ProjectionUncertaintyStatus::kBehindCamera;
    out.message = "the point on the ray is not in front of the camera";
    return out;
  }
  const Eigen::MatrixXd& cov_intr = u.intrinsics_covariance;
  out.intrinsics_only_covariance = g_intr * cov_intr * g_intr.transpose();
  Summarise(out.intrinsics_only_covariance, &out.intrinsics_only_worst_direction_stddev_px,
            &out.intrinsics_only_rms_stddev_px);

  // mrcal's rule: q' = Project(θ', mean_v T'_v T_v⁻¹ p). With g_v = ∂q/∂pose_v (the 1/V of the
  // mean included) and the blocks of Σ_b (uncertainty.h), g Σ_b gᵀ = w Σ_θθ wᵀ + Σ_v g_v Σ_v|θ g_vᵀ
  // with w = g_θ + Σ_v g_v K_v: the intrinsics' effect including the poses they drag along.
  const double inv_views = 1.0 / static_cast<double>(poses.size());
  Eigen::MatrixXd w = g_intr;
  Eigen::Matrix2d conditional = Eigen::Matrix2d::Zero();
  for (size_t v = 0; v < poses.size(); ++v) {
    const Eigen::Matrix<double, 2, 6> g_v =
        inv_views * g_point * TransformJacobian(poses[v], ToBoard(poses[v], p));
    w.noalias() += g_v * u.views[v].pose_from_intrinsics;
    conditional.noalias() += g_v * u.views[v].conditional_covariance * g_v.transpose();
  }
  out.covariance = w * cov_intr * w.transpose() + conditional;
  out.covariance = 0.5 * (out.covariance + out.covariance.transpose()).eval();
  Summarise(out.covariance, &out.worst_direction_stddev_px, &out.rms_stddev_px);
  return out;
}

}  // namespace

Eigen::MatrixXd FullParameterCovariance(const CalibrationUncertainty& u) {
  const int n = static_cast<int>(u.intrinsics_covariance.rows());
  const int num_views = static_cast<int>(u.views.size());
  Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(n + 6 * num_views, n + 6 * num_views);
  cov.topLeftCorner(n, n) = u.intrinsics_covariance;
  for (int v = 0; v < num_views; ++v) {
    const Eigen::MatrixXd& K_v = u.views[v].pose_from_intrinsics;
    cov.block(n + 6 * v, 0, 6, n) = K_v * u.intrinsics_covariance;
    cov.block(0, n + 6 * v, n, 6) = cov.block(n + 6 * v, 0, 6, n).transpose();
    for (int w = 0; w < num_views; ++w) {
      cov.block(n + 6 * v, n + 6 * w, 6, 6) =
          K_v * u.intrinsics_covariance * u.views[w].pose_from_intrinsics.transpose();
    }
    cov.block(n + 6 * v, n + 6 * v, 6, 6) += u.views[v].conditional_covariance;
  }
  return cov;
}

std::vector<std::pair<std::string, Eigen::Vector2d>> ImageCentreAndCorners(const Camera& camera) {
  const double w = camera.width() - 1.0, h = camera.height() - 1.0;
  return {{"center", {0.5 * w, 0.5 * h}},
          {"top_left", {0, 0}},
          {"top_right", {w, 0}},
          {"bottom_left", {0, h}},
          {"bottom_right", {w, h}}};
}

std::vector<ProjectionUncertainty> ProjectionUncertaintyAtPixels(
    const Camera& camera, const CalibrationUncertainty& u, const std::vector<Vector6>& poses,
    const std::vector<Eigen::Vector2d>& pixels, double depth_mm) {
  const std::string what = "projection uncertainty: ";
  if (!u.ok()) {
    throw InputError(what + "the calibration has no uncertainty (" +
                     (u.message.empty() ? EnumName(u.status) : u.message) + ")");
  }
  const int n = camera.info().num_params;
  if (u.intrinsics_covariance.rows() != n || u.intrinsics_covariance.cols() != n) {
    throw InputError(what + "the intrinsics covariance is not " + std::to_string(n) + "x" +
                     std::to_string(n) + " (the " + camera.info().name + " model's parameters)");
  }
  if (u.views.empty()) {
    throw InputError(what +
                     "the pose covariance is missing (an uncertainty read back from "
                     "camera.json has none): recalibrate to evaluate new pixels");
  }
  if (poses.size() != u.views.size()) {
    throw InputError(what + std::to_string(poses.size()) + " poses for the " +
                     std::to_string(u.views.size()) + " views of the uncertainty");
  }
  for (const ViewPoseCovariance& v : u.views) {
    if (v.pose_from_intrinsics.rows() != 6 || v.pose_from_intrinsics.cols() != n) {
      throw InputError(what + "a view's pose_from_intrinsics is not 6x" + std::to_string(n));
    }
  }
  if (!(depth_mm > 0.0) || !std::isfinite(depth_mm)) {
    throw InputError(what + "depth_mm must be positive and finite");
  }
  std::vector<ProjectionUncertainty> out(pixels.size());
  ParallelFor(0, static_cast<int>(pixels.size()),
              [&](int i) { out[i] = AtPixel(camera, u, poses, pixels[i], depth_mm); });
  return out;
}

std::vector<ProjectionUncertainty> ProjectionUncertaintyAtPixels(
    const CalibrationResult& result, const std::vector<Eigen::Vector2d>& pixels, double depth_mm) {
  std::vector<Vector6> poses;
  for (const ViewResult& v : result.views) {
    if (!v.used) continue;
    Vector6 pose;
    pose << v.rvec, v.tvec;
    poses.push_back(pose);
  }
  return ProjectionUncertaintyAtPixels(result.camera, result.uncertainty, poses, pixels, depth_mm);
}

}  // namespace circlemetry
