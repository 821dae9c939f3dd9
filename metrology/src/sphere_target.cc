#include "circlemetry/metrology/sphere_target.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "circlemetry/core/errors.h"
#include "circlemetry/core/gray_levels.h"
#include "circlemetry/core/option_checks.h"
#include "circlemetry/core/robust_statistics.h"
#include "pose_internal.h"

namespace circlemetry {

SphereCenterResult SphereCenterFromConic(const Conic& Q_ideal_px, const Eigen::Matrix3d& K,
                                         double radius_mm) {
  internal::ValidateK(K, "sphere centre");
  internal::ValidateRadius(radius_mm, "sphere centre");
  SphereCenterResult r;
  if (!Q_ideal_px.allFinite() || !(Q_ideal_px.norm() > 0.0)) {
    r.status = SphereCenterStatus::kBadConic;
    r.message = "conic is zero or not finite";
    return r;
  }
  const Eigen::Matrix3d Qs = 0.5 * (Q_ideal_px + Q_ideal_px.transpose()) / Q_ideal_px.norm();
  if (!(Qs(0, 0) * Qs(1, 1) - Qs(0, 1) * Qs(0, 1) > 1e-14)) {
    r.status = SphereCenterStatus::kNotAnEllipse;
    r.message =
        "conic is not an ellipse (a sphere seen whole in front of the camera images as one)";
    return r;
  }
  Eigen::Matrix3d Qn = K.transpose() * Qs * K;
  Qn /= Qn.norm();
  // Tangent cone of a sphere: (|C|² − R²) I − C Cᵀ, eigenvalues −R² (axis C) and |C|² − R²
  // (twice). Fix the sign so that the lone eigenvalue is the negative one.
  if (Qn.determinant() > 0.0) Qn = -Qn;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(Qn);
  const Eigen::Vector3d w = eig.eigenvalues();
  if (!(w(0) < 0.0) || !(w(1) > 0.0)) {
    r.status = SphereCenterStatus::kNotAnEllipse;
    r.message =
        "conic is not the image of a sphere in front of the camera (cone signature is not "
        "(+, +, -))";
    return r;
  }
  const double lambda = 0.5 * (w(1) + w(2));
  r.cone_asymmetry = (w(2) - w(1)) / (w(2) + w(1));
  const double tan2 = -w(0) / lambda;
  const double sin_beta = std::sqrt(tan2 / (1.0 + tan2));
  Eigen::Vector3d axis = eig.eigenvectors().col(0);
  if (axis.z() < 0.0) axis = -axis;
  if (!(axis.z() > 0.0)) {
    r.status = SphereCenterStatus::kBehindCamera;
    r.message = "sphere centre direction is not in front of the camera";
    return r;
  }
  r.half_angle_rad = std::asin(sin_beta);
  r.center_mm = (radius_mm / sin_beta) * axis;
  const Eigen::Vector3d p = K * r.center_mm;
  r.center_px = p.head<2>() / p.z();
  r.status = SphereCenterStatus::kOk;
  return r;
}

Conic ImageOfSphere(const Eigen::Matrix3d& K, const Eigen::Vector3d& center_mm, double radius_mm) {
  internal::ValidateK(K, "image of sphere");
  internal::ValidateRadius(radius_mm, "image of sphere");
  if (!(center_mm.norm() > radius_mm)) {
    throw InputError("image of sphere: the camera centre is inside the sphere");
  }
  const Eigen::Matrix3d M =
      (center_mm.squaredNorm() - radius_mm * radius_mm) * Eigen::Matrix3d::Identity() -
      center_mm * center_mm.transpose();
  const Eigen::Matrix3d K_inv = K.inverse();
  Conic Q = K_inv.transpose() * M * K_inv;
  return Q / Q.norm();
}

SphereCenterEstimate EstimateSphereCenter(const std::vector<Eigen::Vector2d>& edge_ideal_px,
                                          const Eigen::Matrix3d& K, double radius_mm,
                                          double sigma_px) {
  internal::ValidateK(K, "sphere centre estimate");
  internal::ValidateRadius(radius_mm, "sphere centre estimate");
  const int n = static_cast<int>(edge_ideal_px.size());
  if (n < 6) {
    throw InputError("sphere centre estimate: need at least 6 edge points, got " +
                     std::to_string(n));
  }
  SphereCenterEstimate est;
  est.num_points = n;
  const EllipseFitResult fit = FitEllipse(edge_ideal_px);
  if (!fit.ok()) {
    est.center.status = SphereCenterStatus::kFitFailed;
    est.center.message = "ellipse fit failed: " + ToString(fit.status) + " " + fit.message;
    return est;
  }
  est.fit_rms_px = fit.rms_residual_px;
  est.center = SphereCenterFromConic(fit.conic, K, radius_mm);
  if (!est.center.ok()) return est;
  est.sigma_px =
      sigma_px > 0.0 ? sigma_px : fit.rms_residual_px * std::sqrt(static_cast<double>(n) / (n - 5));
  auto chain = [&](const std::vector<Eigen::Vector2d>& pts, Eigen::VectorXd* out) {
    const EllipseFitResult f = FitEllipse(pts);
    if (!f.ok()) return false;
    const SphereCenterResult c = SphereCenterFromConic(f.conic, K, radius_mm);
    if (!c.ok()) return false;
    *out = c.center_mm;
    return true;
  };
  double extent = 0.0;
  for (const auto& p : edge_ideal_px) extent = std::max(extent, (p - edge_ideal_px[0]).norm());
  Eigen::MatrixXd J;
  if (!internal::PointJacobian(edge_ideal_px, 3, std::max(1e-6, 1e-6 * extent), chain, &J)) {
    est.center.status = SphereCenterStatus::kCovarianceFailed;
    est.center.message = "covariance: the fit failed under a tiny perturbation of the points";
    return est;
  }
  est.center_cov_mm2 = est.sigma_px * est.sigma_px * (J * J.transpose());
  return est;
}

// --- Detection ---------------------------------------------------------------------------------

namespace {

// Bilinear sample of a CV_64F image; false outside the valid interpolation area.
bool Sample(const cv::Mat& img, double x, double y, double* value) {
  if (!(x >= 0.0) || !(y >= 0.0) || x > img.cols - 1.000001 || y > img.rows - 1.000001)
    return false;
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const double fx = x - x0, fy = y - y0;
  const double* r0 = img.ptr<double>(y0);
  const double* r1 = img.ptr<double>(y0 + 1);
  *value =
      (1 - fy) * ((1 - fx) * r0[x0] + fx * r0[x0 + 1]) + fy * ((1 - fx) * r1[x0] + fx * r1[x0 + 1]);
  return true;
}

struct Blob {
  Eigen::Vector2d center;
  double radius;
};

std::vector<Blob> CoarseBlobs(const cv::Mat& gray8, const SphereDetectorOptions& o, bool* bright) {
  cv::Mat binary;
  cv::threshold(gray8, binary, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
  bool fg_bright = true;
  if (o.polarity == SpherePolarity::kDarkOnBright) {
    fg_bright = false;
  } else if (o.polarity == SpherePolarity::kAuto) {
    fg_bright = cv::countNonZero(binary) * 2 < binary.rows * binary.cols;
  }
  if (!fg_bright) cv::bitwise_not(binary, binary);
  *bright = fg_bright;
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(binary, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  std::vector<Blob> blobs;
  for (const auto& c : contours) {
    const cv::Moments m = cv::moments(c);
    if (!(m.m00 > 0.0)) continue;
    const double area = m.m00, perimeter = cv::arcLength(c, true);
    const double radius = std::sqrt(area / M_PI);
    if (radius < o.min_radius_px || radius > o.max_radius_px) continue;
    if (4.0 * M_PI * area / (perimeter * perimeter) < o.min_circularity) continue;
    blobs.push_back({{m.m10 / m.m00, m.m01 / m.m00}, radius});
  }
  return blobs;
}

}  // namespace

std::vector<DetectedSphere> DetectSpheres(const cv::Mat& image, const Camera& camera,
                                          const SphereDetectorOptions& o) {
  o.Validate();
  if (image.empty() || image.channels() != 1) {
    throw InputError("sphere detection: need a non-empty single-channel image");
  }
  if (image.cols != camera.width() || image.rows != camera.height()) {
    throw InputError("sphere detection: image is " + std::to_string(image.cols) + "x" +
                     std::to_string(image.rows) + " but the camera is " +
                     std::to_string(camera.width()) + "x" + std::to_string(camera.height()));
  }
  if (o.num_rays < 12) throw InputError("sphere detection: num_rays must be at least 12");
  cv::Mat img;
  image.convertTo(img, CV_64F);
  cv::Mat gray8;
  cv::normalize(image, gray8, 0, 255, cv::NORM_MINMAX, CV_8U);
  bool bright = true;
  std::vector<Blob> blobs = CoarseBlobs(gray8, o, &bright);
  const double min_contrast_raw = o.min_contrast_dn / MeasureGrayLevels(image).to8();
  std::sort(blobs.begin(), blobs.end(), [](const Blob& a, const Blob& b) {
    return a.center.y() != b.center.y() ? a.center.y() < b.center.y() : a.center.x() < b.center.x();
  });

  std::vector<DetectedSphere> found;
  const double kStep = 0.25;  // px along each ray
  for (const Blob& blob : blobs) {
    if (static_cast<int>(found.size()) >= o.max_targets) break;
    const double half = std::max(4.0, o.search_fraction * blob.radius);
    // Levels: medians of a ring well inside the disc and a ring well outside it.
    std::vector<double> inner, outer;
    for (int k = 0; k < o.num_rays; ++k) {
      const double a = 2.0 * M_PI * k / o.num_rays, c = std::cos(a), s = std::sin(a);
      double v;
      for (double r : {blob.radius - 1.5 * half, blob.radius - 1.2 * half}) {
        if (r > 0 && Sample(img, blob.center.x() + r * c, blob.center.y() + r * s, &v))
          inner.push_back(v);
      }
      for (double r : {blob.radius + 1.2 * half, blob.radius + 1.5 * half}) {
        if (Sample(img, blob.center.x() + r * c, blob.center.y() + r * s, &v)) outer.push_back(v);
      }
    }
    const double level_in = Median(inner), level_out = Median(outer);
    const double contrast = level_in - level_out;
    if (std::abs(contrast) < min_contrast_raw || (contrast > 0) != bright) continue;
    const double mid = 0.5 * (level_in + level_out);

    DetectedSphere det;
    det.coarse_center_px = blob.center;
    det.coarse_radius_px = blob.radius;
    det.contrast_dn = contrast;
    std::vector<double> ray_radius;
    std::vector<Eigen::Vector2d> ray_dir;
    for (int k = 0; k < o.num_rays; ++k) {
      const double a = 2.0 * M_PI * (k + 0.5) / o.num_rays;
      const Eigen::Vector2d dir(std::cos(a), std::sin(a));
      // The crossing of the mid-level nearest the coarse radius.
      double best = -1.0, prev_r = 0.0, prev_v = 0.0;
      bool have_prev = false, valid = true;
      for (double r = std::max(0.5, blob.radius - half); r <= blob.radius + half; r += kStep) {
        const Eigen::Vector2d p = blob.center + r * dir;
        double v;
        if (!Sample(img, p.x(), p.y(), &v)) {
          valid = false;
          break;
        }
        if (have_prev && (prev_v - mid) * (v - mid) <= 0.0 && prev_v != v) {
          const double rc = prev_r + (mid - prev_v) / (v - prev_v) * (r - prev_r);
          if (best < 0.0 || std::abs(rc - blob.radius) < std::abs(best - blob.radius)) best = rc;
        }
        prev_r = r;
        prev_v = v;
        have_prev = true;
      }
      if (!valid || best < 0.0) continue;
      ray_radius.push_back(best);
      ray_dir.push_back(dir);
    }
    if (static_cast<int>(ray_radius.size()) < o.num_rays / 2) continue;

    if (o.correct_blur_curvature) {
      // Edge spread from the ray-averaged profile aligned on each ray's crossing: for a
      // Gaussian-like spread the maximum slope is contrast / (√(2π) σ).
      const int half_n = static_cast<int>(std::ceil(std::min(half, 6.0) / kStep));
      std::vector<double> profile(2 * half_n + 1, 0.0);
      std::vector<int> count(profile.size(), 0);
      for (size_t k = 0; k < ray_radius.size(); ++k) {
        for (int j = -half_n; j <= half_n; ++j) {
          const Eigen::Vector2d p = blob.center + (ray_radius[k] + j * kStep) * ray_dir[k];
          double v;
          if (Sample(img, p.x(), p.y(), &v)) {
            profile[j + half_n] += v;
            ++count[j + half_n];
          }
        }
      }
      double max_slope = 0.0;
      for (size_t j = 1; j + 1 < profile.size(); ++j) {
        if (!count[j - 1] || !count[j + 1]) continue;
        const double slope =
            (profile[j + 1] / count[j + 1] - profile[j - 1] / count[j - 1]) / (2 * kStep);
        max_slope = std::max(max_slope, std::abs(slope));
      }
      if (max_slope > 0.0) {
        det.blur_sigma_px = std::abs(contrast) / (std::sqrt(2.0 * M_PI) * max_slope);
        const double s2 = det.blur_sigma_px * det.blur_sigma_px;
        for (double& r : ray_radius) r += s2 / (2.0 * r);
      }
    }
    bool undistorted = true;
    for (size_t k = 0; k < ray_radius.size(); ++k) {
      const Eigen::Vector2d p = blob.center + ray_radius[k] * ray_dir[k];
      det.edge_px.push_back(p);
      const UnprojectResult u = camera.Unproject(p);
      if (!u.ok()) {
        undistorted = false;
        break;
      }
      const Eigen::Vector3d q = camera.K() * u.normalized.homogeneous();
      det.edge_ideal_px.emplace_back(q.head<2>() / q.z());
    }
    if (!undistorted) continue;
    det.fit = FitEllipse(det.edge_ideal_px);
    if (!det.fit.ok() || det.fit.rms_residual_px > o.max_fit_rms_px) continue;
    found.push_back(std::move(det));
  }
  return found;
}

void SphereDetectorOptions::Validate() const {
  const OptionChecks check("sphere detector options");
  check.Positive(min_radius_px, "min_radius_px");
  check.Require(max_radius_px > min_radius_px, "max_radius_px must be larger than min_radius_px");
  check.Within(min_circularity, 0.0, 1.0, "min_circularity");
  check.IntWithin(num_rays, 8, 100000, "num_rays");
  check.Within(search_fraction, 1e-3, 1.0, "search_fraction");
  check.NonNegative(min_contrast_dn, "min_contrast_dn");
  check.Positive(max_fit_rms_px, "max_fit_rms_px");
  check.AtLeast(max_targets, 1, "max_targets");
}

}  // namespace circlemetry
