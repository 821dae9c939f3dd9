// A calibrated camera: a lens model from the registry, its parameter vector and the image size.
//
// Pixels follow OpenCV (centre of the top-left pixel is (0,0), x right, y down); the camera frame
// is x right, y down, z forward, in mm. "Normalised" coordinates are (x/z, y/z) before distortion;
// "ideal" pixels are normalised coordinates mapped through K alone (the undistorted image).
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "circlemetry/core/camera_models.h"
#include "circlemetry/core/enum_names.h"

namespace circlemetry {

enum class UnprojectStatus {
  kOk,
  kNonFinite,      // the pixel is not finite
  kNotInvertible,  // the distortion's Jacobian is singular on the way
  kNotConverged,   // Newton did not reach the tolerance
};
template <>
struct EnumNameTable<UnprojectStatus> {
  static constexpr std::string_view kWhat = "unprojection status";
  static constexpr std::array<std::pair<UnprojectStatus, std::string_view>, 4> kNames = {{
      {UnprojectStatus::kOk, "ok"},
      {UnprojectStatus::kNonFinite, "non_finite"},
      {UnprojectStatus::kNotInvertible, "not_invertible"},
      {UnprojectStatus::kNotConverged, "not_converged"},
  }};
};

// Why an unprojection failed, so callers can report it instead of using a wrong point.
struct UnprojectResult {
  UnprojectStatus status = UnprojectStatus::kNotConverged;
  std::string message;                                   // why not, when !ok()
  Eigen::Vector2d normalized = Eigen::Vector2d::Zero();  // (x/z, y/z) of the ray, valid when ok()
  double residual_px = 0.0;  // |Project(ray) - pixel| after the last iteration
  int iterations = 0;
  bool ok() const { return status == UnprojectStatus::kOk; }
};

class Camera {
 public:
  Camera() = default;
  // Throws std::invalid_argument if params has the wrong length for the model, any value is not
  // finite, a focal length is not positive or the image size is not positive.
  Camera(LensModelId model, int width, int height, std::vector<double> params);
  // From K (3x3) and OpenCV's distCoeffs; the model is chosen from the number of coefficients
  // (0 → pinhole, 4/5 → opencv5 with k3 = 0 when 4, 8 → opencv8).
  static Camera FromKAndDistortion(int width, int height, const Eigen::Matrix3d& K,
                                   const std::vector<double>& distortion);

  LensModelId model() const { return model_; }
  const LensModelInfo& info() const { return GetLensModelInfo(model_); }
  int width() const { return width_; }
  int height() const { return height_; }
  const std::vector<double>& params() const { return params_; }
  std::vector<double>& mutable_params() { return params_; }

  double fx() const { return params_[0]; }
  double fy() const { return params_[1]; }
  double cx() const { return params_[2]; }
  double cy() const { return params_[3]; }
  Eigen::Matrix3d K() const;
  // The distortion coefficients in OpenCV's order (params[4:]).
  std::vector<double> distortion() const;

  // Pixel of a camera-frame point; nullopt behind the camera.
  std::optional<Eigen::Vector2d> Project(const Eigen::Vector3d& p_cam) const;
  // Distorted pixel of a normalised point (x/z, y/z).
  Eigen::Vector2d ProjectNormalized(const Eigen::Vector2d& xy) const;
  // The normalised ray (x/z, y/z) that projects onto `pixel`, by Newton iteration on the
  // distortion, converged to `tolerance_px` in the image. Reports failure (e.g. outside the region
  // where the distortion polynomial is invertible) rather than returning a wrong ray.
  UnprojectResult Unproject(const Eigen::Vector2d& pixel, double tolerance_px = 1e-11,
                            int max_iterations = 50) const;
  // Undistorted ("ideal") pixel: K · Unproject(pixel). Throws std::runtime_error if it cannot
  // converge, naming the pixel.
  Eigen::Vector2d UndistortPixel(const Eigen::Vector2d& pixel) const;
  // Distorted pixel of an ideal pixel (inverse of UndistortPixel).
  Eigen::Vector2d DistortPixel(const Eigen::Vector2d& ideal_pixel) const;

  // Same camera at another resolution: u_s = (u + 0.5)·s − 0.5 (see docs/conventions.md).
  Camera Rescaled(double scale) const;

  std::string ToString() const;

 private:
  LensModelId model_ = LensModelId::kPinhole;
  int width_ = 0;
  int height_ = 0;
  std::vector<double> params_ = {1.0, 1.0, 0.0, 0.0};
};

}  // namespace circlemetry
