// Sphere targets (laser-tracker SMRs): the exact 3-D centre from the image conic
// (docs/algorithms.md#sphere-targets) and a detector that measures that conic in an image.
//
// A sphere's image is the section of its tangent cone, a right circular cone around the ray to the
// centre; the ellipse centre is pushed outwards from the image of the sphere centre by
// ≈ f (R/D)² tan α / cos² α (0.3 px for a 1.5" SMR at 1 m, 20° off-axis, f = 2000), so the centre
// is recovered from the cone, not from the ellipse centre.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "circlemetry/core/camera.h"
#include "circlemetry/core/conic.h"
#include "circlemetry/core/ellipse_fit.h"
#include "circlemetry/core/enum_names.h"

namespace circlemetry {

enum class SphereCenterStatus {
  kOk,
  kBadConic,          // the conic is zero or not finite
  kNotAnEllipse,      // not the image of a sphere in front of the camera
  kBehindCamera,      // the centre direction is not in front of the camera
  kFitFailed,         // the ellipse fit on the silhouette failed
  kCovarianceFailed,  // the fit failed under a tiny perturbation of the points
};
template <>
struct EnumNameTable<SphereCenterStatus> {
  static constexpr std::string_view kWhat = "sphere centre status";
  static constexpr std::array<std::pair<SphereCenterStatus, std::string_view>, 6> kNames = {{
      {SphereCenterStatus::kOk, "ok"},
      {SphereCenterStatus::kBadConic, "bad_conic"},
      {SphereCenterStatus::kNotAnEllipse, "not_an_ellipse"},
      {SphereCenterStatus::kBehindCamera, "behind_camera"},
      {SphereCenterStatus::kFitFailed, "fit_failed"},
      {SphereCenterStatus::kCovarianceFailed, "covariance_failed"},
  }};
};

struct SphereCenterResult {
  SphereCenterStatus status = SphereCenterStatus::kBadConic;
  std::string message;                                  // why not, when !ok()
  Eigen::Vector3d center_mm = Eigen::Vector3d::Zero();  // camera frame
  Eigen::Vector2d center_px = Eigen::Vector2d::Zero();  // image of the centre, ideal pixels
  double half_angle_rad = 0.0;                          // of the tangent cone: sin = R / D
  // |λ₁ − λ₂| / |λ₁ + λ₂| of the two eigenvalues that are equal for an exact sphere image: how far
  // the conic is from a right circular cone (noise, a wrong K, or not a sphere).
  double cone_asymmetry = 0.0;
  bool ok() const { return status == SphereCenterStatus::kOk; }
};

// Exact centre from the sphere's image conic in ideal (undistorted) pixels and its radius. The
// distance uses the mean of the two near-equal eigenvalues, so a noisy conic still gives an answer
// (with cone_asymmetry telling how noisy). Throws InputError for a bad K or radius.
SphereCenterResult SphereCenterFromConic(const Conic& Q_ideal_px, const Eigen::Matrix3d& K,
                                         double radius_mm);

// The exact image conic (ideal pixels, ‖Q‖_F = 1) of a sphere in front of the camera. Throws
// InputError if the camera centre is inside the sphere.
Conic ImageOfSphere(const Eigen::Matrix3d& K, const Eigen::Vector3d& center_mm, double radius_mm);

// Centre with its covariance, from the undistorted silhouette edge points: HyperLS conic → cone,
// the covariance by first-order propagation of σ through the whole chain (σ ≤ 0: estimated from
// the fit residuals).
struct SphereCenterEstimate {
  SphereCenterResult center;
  Eigen::Matrix3d center_cov_mm2 = Eigen::Matrix3d::Zero();
  double sigma_px = 0.0;
  double fit_rms_px = 0.0;
  int num_points = 0;
  bool ok() const { return center.ok(); }
};
SphereCenterEstimate EstimateSphereCenter(const std::vector<Eigen::Vector2d>& edge_ideal_px,
                                          const Eigen::Matrix3d& K, double radius_mm,
                                          double sigma_px = -1.0);

// --- Detection in an image --------------------------------------------------------------------

enum class SpherePolarity { kBrightOnDark, kDarkOnBright, kAuto };
template <>
struct EnumNameTable<SpherePolarity> {
  static constexpr std::string_view kWhat = "sphere polarity";
  static constexpr std::array<std::pair<SpherePolarity, std::string_view>, 3> kNames = {{
      {SpherePolarity::kAuto, "auto"},
      {SpherePolarity::kBrightOnDark, "bright"},
      {SpherePolarity::kDarkOnBright, "dark"},
  }};
};

struct SphereDetectorOptions {
  SpherePolarity polarity = SpherePolarity::kAuto;  // auto: the minority class of Otsu's split
  double min_radius_px = 4.0;                       // blobs smaller than this are ignored
  double max_radius_px = 1e9;
  double min_circularity = 0.6;  // 4π·area/perimeter² of the coarse blob
  int num_rays = 180;            // radial edge profiles per blob
  // Edge search along each ray: ± this fraction of the coarse radius (and at least 4 px).
  double search_fraction = 0.25;
  // Inner/outer level difference required on a ray, in grey levels of the 8-bit working scale
  // (raw values scaled by the frame's real range, gray_levels.h).
  double min_contrast_dn = 10.0;
  double max_fit_rms_px = 1.0;  // reject blobs whose edge points are not an ellipse
  // The mid-level contour of a blurred disc lies σ²/(2ρ) inside the true edge (σ² the variance of
  // the blur including the pixel's own integration, ρ the radius of curvature). With this on, σ is
  // measured from the averaged edge profile and every point is moved out by σ²/(2ρ): at ρ = 50 px
  // and σ = 1 px that is 0.01 px, i.e. a 2·10⁻⁴ relative error of the sphere's distance.
  bool correct_blur_curvature = true;
  int max_targets = 32;

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

struct DetectedSphere {
  Eigen::Vector2d coarse_center_px = Eigen::Vector2d::Zero();  // blob centroid (distorted image)
  double coarse_radius_px = 0.0;
  std::vector<Eigen::Vector2d> edge_px;        // sub-pixel silhouette points, distorted image
  std::vector<Eigen::Vector2d> edge_ideal_px;  // the same, undistorted with the camera
  EllipseFitResult fit;                        // HyperLS of edge_ideal_px
  double blur_sigma_px = 0.0;                  // measured edge spread (0 when not measured)
  double contrast_dn = 0.0;                    // disc level − background level
};

// Finds sphere silhouettes (uniform discs against a contrasting background) in an 8- or 16-bit
// single-channel image, sorted by coarse position (row-major by centroid y, then x). Each edge
// point is where the intensity profile along a ray from the coarse centre crosses the mid-level
// between the disc and the background, located by linear interpolation of the bilinearly sampled
// profile — unbiased for a symmetric blur at the scale of the sphere's radius. Throws InputError
// for an empty or multi-channel image or one whose size differs from the camera's.
std::vector<DetectedSphere> DetectSpheres(const cv::Mat& image, const Camera& camera,
                                          const SphereDetectorOptions& options = {});

}  // namespace circlemetry
