#include "circlemetry/core/camera_plausibility.h"

#include <cmath>
#include <cstdio>

#include "circlemetry/core/limits.h"

namespace circlemetry {
namespace {

std::string Fmt(const char* format, double a, double b = 0.0, double c = 0.0, double d = 0.0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, format, a, b, c, d);
  return buf;
}

// Walks the ray from the principal point towards one image corner and returns why the distorted
// radius does not grow monotonically up to the corner, or "".
std::string DistortionFoldTowards(const Camera& camera, double u, double v) {
  const Eigen::Vector2d corner((u - camera.cx()) / camera.fx(), (v - camera.cy()) / camera.fy());
  const double rho_corner = corner.norm();
  if (rho_corner < 1e-12) return "";
  const Eigen::Vector2d dir = corner / rho_corner;
  // Barrel distortion needs an undistorted radius beyond the distorted one; 20× covers any
  // lens this family of models describes, 4000 steps resolve a fold that covers 0.5 % of it.
  constexpr int kSteps = 4000;
  const double r_max = 20.0 * rho_corner + 1.0;
  double previous = 0.0;
  for (int k = 1; k <= kSteps; ++k) {
    const double r = r_max * k / kSteps;
    const Eigen::Vector2d px = camera.ProjectNormalized(r * dir);
    const double rho =
        std::hypot((px.x() - camera.cx()) / camera.fx(), (px.y() - camera.cy()) / camera.fy());
    if (!std::isfinite(rho)) {
      return Fmt(
          "the distortion is not finite at normalised radius %.3g towards the image "
          "corner (%.1f, %.1f)",
          r, u, v);
    }
    if (rho <= previous) {
      return Fmt(
          "the distortion folds back at distorted radius %.3g of the %.3g that the image "
          "corner (%.1f, %.1f) needs: the model is not monotonic over the image, so "
          "pixels there have two rays",
          previous, rho_corner, u, v);
    }
    if (rho >= rho_corner) {
      // Barrel distortion may pull a wide lens' corner in a long way (mrcal's real opencv8
      // calibrations reach an eighth), but no lens pushes it out four times its pinhole radius.
      const double push = rho_corner / r;
      if (push > 4.0) {
        return Fmt(k == 1 ? "the distortion pushes the image corner (%.1f, %.1f) out to %.3g "
                            "times its undistorted radius or more; lenses stay below 4"
                          : "the distortion pushes the image corner (%.1f, %.1f) out to %.3g "
                            "times its undistorted radius; lenses stay below 4",
                   u, v, push);
      }
      return "";
    }
    previous = rho;
  }
  return Fmt(
      "the distortion never reaches the image corner (%.1f, %.1f): it compresses the "
      "field so much that the corner has no ray",
      u, v);
}

}  // namespace

std::optional<CameraImplausibility> FindImplausibility(const Camera& camera) {
  const int w = camera.width(), h = camera.height();
  if (w <= 0 || h <= 0 || w > limits::kMaxImageSide || h > limits::kMaxImageSide ||
      static_cast<double>(w) * h > limits::kMaxImagePixels) {
    return CameraImplausibility{
        CameraPart::kImageSize,
        Fmt("%.0f x %.0f px is outside 1..%.0f px a side and %.0f Mpx in all", w, h,
            limits::kMaxImageSide, limits::kMaxImagePixels / 1e6)};
  }
  const double side = std::max(w, h);
  for (const auto& [name, f] : {std::pair<const char*, double>{"fx", camera.fx()},
                                std::pair<const char*, double>{"fy", camera.fy()}}) {
    if (!(f >= side / 20.0 && f <= side * 1000.0)) {
      return CameraImplausibility{
          CameraPart::kFocalLength,
          std::string(name) + Fmt(" %.6g px is not a focal length for a %.0f px wide image "
                                  "(plausible: %.6g..%.6g px)",
                                  f, side, side / 20.0, side * 1000.0)};
    }
  }
  const double aspect = camera.fx() / camera.fy();
  if (!(aspect >= 0.25 && aspect <= 4.0)) {
    return CameraImplausibility{CameraPart::kFocalLength,
                                Fmt("fx/fy = %.6g: pixels are not that far from square", aspect)};
  }
  if (!(camera.cx() >= -w && camera.cx() <= 2.0 * w && camera.cy() >= -h &&
        camera.cy() <= 2.0 * h)) {
    return CameraImplausibility{
        CameraPart::kPrincipalPoint,
        Fmt("(cx, cy) = (%.6g, %.6g) px is more than an image size outside the %.0f x %.0f image",
            camera.cx(), camera.cy(), w, h)};
  }
  for (double d : camera.distortion()) {
    if (!std::isfinite(d)) {
      return CameraImplausibility{CameraPart::kDistortion, "a coefficient is not finite"};
    }
  }
  for (const auto& [u, v] : {std::pair<double, double>{-0.5, -0.5},
                             {w - 0.5, -0.5},
                             {-0.5, h - 0.5},
                             {w - 0.5, h - 0.5}}) {
    const std::string fold = DistortionFoldTowards(camera, u, v);
    if (!fold.empty()) return CameraImplausibility{CameraPart::kDistortion, fold};
  }
  return std::nullopt;
}

}  // namespace circlemetry
