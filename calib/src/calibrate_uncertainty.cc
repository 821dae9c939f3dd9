#include <ceres/jet.h>

#include <Eigen/Eigenvalues>
#include <cmath>

#include "circlemetry/calib/uncertainty.h"

namespace circlemetry {
namespace {

// ∂Project(p_cam)/∂intrinsics (2 × num_params), by forward-mode autodiff of the model's template.
template <typename Model>
Eigen::MatrixXd ProjectionJacobian(const std::vector<double>& params, const Eigen::Vector3d& p) {
  using Jet = ceres::Jet<double, Model::kNumParams>;
  Jet intr[Model::kNumParams];
  for (int k = 0; k < Model::kNumParams; ++k) intr[k] = Jet(params[k], k);
  const Jet p_cam[3] = {Jet(p.x()), Jet(p.y()), Jet(p.z())};
  Jet px[2];
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(2, Model::kNumParams);
  if (!Model::Project(intr, p_cam, px)) return J;
  J.row(0) = px[0].v.transpose();
  J.row(1) = px[1].v.transpose();
  return J;
}

}  // namespace

std::vector<ProjectionUncertainty> ProjectionUncertaintyAtImageCentreAndCorners(
    const Camera& camera, const Eigen::MatrixXd& intrinsics_covariance, double depth_mm) {
  const double w = camera.width() - 1.0, h = camera.height() - 1.0;
  const std::vector<std::pair<std::string, Eigen::Vector2d>> where = {
      {"center", {0.5 * w, 0.5 * h}}, {"top_left", {0, 0}},      {"top_right", {w, 0}},
      {"bottom_left", {0, h}},        {"bottom_right", {w, h}}};
  std::vector<ProjectionUncertainty> out;
  for (const auto& [name, pixel] : where) {
    const UnprojectResult ray = camera.Unproject(pixel);
    if (!ray.ok) continue;
    const Eigen::Vector3d p(ray.normalized.x() * depth_mm, ray.normalized.y() * depth_mm, depth_mm);
    const Eigen::MatrixXd J = DispatchLensModel(camera.model(), [&](auto m) {
      return ProjectionJacobian<decltype(m)>(camera.params(), p);
    });
    ProjectionUncertainty u;
    u.where = name;
    u.pixel = pixel;
    u.depth_mm = depth_mm;
    u.covariance = J * intrinsics_covariance * J.transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(u.covariance);
    u.worst_direction_stddev_px = std::sqrt(std::max(0.0, eig.eigenvalues()(1)));
    u.rms_stddev_px = std::sqrt(std::max(0.0, 0.5 * u.covariance.trace()));
    out.push_back(u);
  }
  return out;
}

}  // namespace circlemetry
