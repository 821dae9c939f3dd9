#include "circlemetry/core/camera.h"

#include <ceres/jet.h>

#include <Eigen/Dense>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace circlemetry {
namespace {

std::string FormatPixel(const Eigen::Vector2d& p) {
  std::ostringstream s;
  s.precision(10);
  s << '(' << p.x() << ", " << p.y() << ')';
  return s.str();
}

}  // namespace

Camera::Camera(LensModelId model, int width, int height, std::vector<double> params)
    : model_(model), width_(width), height_(height), params_(std::move(params)) {
  const LensModelInfo& info = GetLensModelInfo(model);
  if (static_cast<int>(params_.size()) != info.num_params) {
    throw std::invalid_argument("camera: lens model " + std::string(info.name) + " needs " +
                                std::to_string(info.num_params) + " parameters (" +
                                info.params_info + "), got " + std::to_string(params_.size()));
  }
  for (size_t i = 0; i < params_.size(); ++i) {
    if (!std::isfinite(params_[i])) {
      throw std::invalid_argument("camera: parameter " + ParamNames(model)[i] + " is not finite");
    }
  }
  if (!(params_[0] > 0.0) || !(params_[1] > 0.0)) {
    throw std::invalid_argument("camera: focal lengths fx, fy must be positive");
  }
  if (width <= 0 || height <= 0) {
    throw std::invalid_argument("camera: image size must be positive, got " +
                                std::to_string(width) + "x" + std::to_string(height));
  }
}

Camera Camera::FromKAndDistortion(int width, int height, const Eigen::Matrix3d& K,
                                  const std::vector<double>& distortion) {
  if (std::abs(K(0, 1)) > 1e-12 || K(1, 0) != 0.0 || K(2, 0) != 0.0 || K(2, 1) != 0.0 ||
      K(2, 2) != 1.0) {
    throw std::invalid_argument(
        "camera: K must be [[fx,0,cx],[0,fy,cy],[0,0,1]] (no skew, K[2][2] = 1)");
  }
  std::vector<double> params = {K(0, 0), K(1, 1), K(0, 2), K(1, 2)};
  LensModelId model;
  std::vector<double> d = distortion;
  if (d.empty()) {
    model = LensModelId::kPinhole;
  } else if (d.size() == 4 || d.size() == 5) {
    model = LensModelId::kOpenCV5;
    d.resize(5, 0.0);
  } else if (d.size() == 8) {
    model = LensModelId::kOpenCV8;
  } else {
    throw std::invalid_argument("camera: " + std::to_string(d.size()) +
                                " distortion coefficients; supported: 0, 4, 5 (opencv5) or 8 "
                                "(opencv8) in OpenCV's order k1,k2,p1,p2,k3[,k4,k5,k6]");
  }
  params.insert(params.end(), d.begin(), d.end());
  return Camera(model, width, height, std::move(params));
}

Eigen::Matrix3d Camera::K() const {
  Eigen::Matrix3d K;
  K << fx(), 0.0, cx(), 0.0, fy(), cy(), 0.0, 0.0, 1.0;
  return K;
}

std::vector<double> Camera::distortion() const {
  return std::vector<double>(params_.begin() + 4, params_.end());
}

std::optional<Eigen::Vector2d> Camera::Project(const Eigen::Vector3d& p_cam) const {
  Eigen::Vector2d px;
  const bool ok = DispatchLensModel(model_, [&](auto m) {
    return decltype(m)::Project(params_.data(), p_cam.data(), px.data());
  });
  if (!ok) return std::nullopt;
  return px;
}

Eigen::Vector2d Camera::ProjectNormalized(const Eigen::Vector2d& xy) const {
  Eigen::Vector2d d;
  DispatchLensModel(model_, [&](auto m) {
    decltype(m)::DistortNormalized(params_.data(), xy.x(), xy.y(), &d.x(), &d.y());
    return 0;
  });
  return {fx() * d.x() + cx(), fy() * d.y() + cy()};
}

UnprojectResult Camera::Unproject(const Eigen::Vector2d& pixel, double tolerance_px,
                                  int max_iterations) const {
  UnprojectResult result;
  if (!pixel.allFinite()) {
    result.status = UnprojectStatus::kNonFinite;
    result.message = "pixel " + FormatPixel(pixel) + " is not finite";
    return result;
  }
  const Eigen::Vector2d target((pixel.x() - cx()) / fx(), (pixel.y() - cy()) / fy());
  // Newton on distort(x) = target, with the Jacobian from the same templated code (ceres::Jet), so
  // every model inverts itself without hand-written derivatives.
  using Jet2 = ceres::Jet<double, 2>;
  std::vector<Jet2> params_jet(params_.begin(), params_.end());
  Eigen::Vector2d x = target;  // the undistorted point is close to the distorted one
  for (int it = 0; it <= max_iterations; ++it) {
    Jet2 xj(x.x(), 0), yj(x.y(), 1), xd, yd;
    DispatchLensModel(model_, [&](auto m) {
      decltype(m)::DistortNormalized(params_jet.data(), xj, yj, &xd, &yd);
      return 0;
    });
    const Eigen::Vector2d f(xd.a - target.x(), yd.a - target.y());
    result.residual_px = std::hypot(f.x() * fx(), f.y() * fy());
    result.iterations = it;
    if (!std::isfinite(result.residual_px)) break;
    if (result.residual_px <= tolerance_px) {
      result.status = UnprojectStatus::kOk;
      result.normalized = x;
      return result;
    }
    Eigen::Matrix2d J;
    J << xd.v[0], xd.v[1], yd.v[0], yd.v[1];
    const double det = J.determinant();
    if (!(std::abs(det) > 1e-12)) {
      result.status = UnprojectStatus::kNotInvertible;
      result.message = "distortion is not invertible near pixel " + FormatPixel(pixel) +
                       " (Jacobian determinant " + std::to_string(det) + ")";
      return result;
    }
    Eigen::Vector2d step = J.inverse() * f;
    // Damp huge steps: far outside the calibrated field the polynomial can send Newton away.
    const double n = step.norm();
    if (n > 0.5) step *= 0.5 / n;
    x -= step;
  }
  std::ostringstream msg;
  msg << "undistortion of pixel " << FormatPixel(pixel) << " did not converge in " << max_iterations
      << " iterations (residual " << result.residual_px << " px)";
  result.status = UnprojectStatus::kNotConverged;
  result.message = msg.str();
  return result;
}

Eigen::Vector2d Camera::UndistortPixel(const Eigen::Vector2d& pixel) const {
  const UnprojectResult r = Unproject(pixel);
  if (!r.ok()) throw std::runtime_error(r.message);
  return {fx() * r.normalized.x() + cx(), fy() * r.normalized.y() + cy()};
}

Eigen::Vector2d Camera::DistortPixel(const Eigen::Vector2d& ideal_pixel) const {
  return ProjectNormalized({(ideal_pixel.x() - cx()) / fx(), (ideal_pixel.y() - cy()) / fy()});
}

Camera Camera::Rescaled(double scale) const {
  if (!(scale > 0.0) || !std::isfinite(scale)) {
    throw std::invalid_argument("camera: rescale factor must be positive and finite");
  }
  std::vector<double> p = params_;
  p[0] *= scale;
  p[1] *= scale;
  p[2] = (p[2] + 0.5) * scale - 0.5;
  p[3] = (p[3] + 0.5) * scale - 0.5;
  return Camera(model_, static_cast<int>(std::lround(width_ * scale)),
                static_cast<int>(std::lround(height_ * scale)), std::move(p));
}

std::string Camera::ToString() const {
  std::ostringstream s;
  s.precision(12);
  s << info().name << ' ' << width_ << 'x' << height_ << " [";
  const auto names = ParamNames(model_);
  for (size_t i = 0; i < params_.size(); ++i) {
    s << (i ? ", " : "") << names[i] << '=' << params_[i];
  }
  s << ']';
  return s.str();
}

}  // namespace circlemetry
