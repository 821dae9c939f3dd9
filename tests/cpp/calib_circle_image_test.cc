// The image of a 3-D circle through the full camera: exact against the conic relations with a
// pinhole camera, spectrally converged area centroid, and the eccentricity / quasi-eccentricity
// these functions exist to predict.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <string>

#include "circlemetry/calib/circle_image.h"
#include "circlemetry/core/ellipse_fit.h"

namespace circlemetry {
namespace {

constexpr double kPi = 3.14159265358979323846;

// 1/4-scale paper camera (2304×1750), pinhole and with the paper's severe distortion.
Camera QuarterCamera(bool distorted) {
  std::vector<double> p = {6972.5, 6972.5, 1167.5, 880.5};
  if (distorted) p.insert(p.end(), {-0.35, 0.32, -0.002, -0.002, 0.9});
  return Camera(distorted ? LensModelId::kOpenCV5 : LensModelId::kPinhole, 2304, 1750, p);
}

Eigen::Matrix3d Rot(double ax_deg, double ay_deg, double az_deg) {
  const double d = kPi / 180.0;
  return (Eigen::AngleAxisd(az_deg * d, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(ay_deg * d, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(ax_deg * d, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

struct Pose {
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  Eigen::Vector3d center_in_plane;
  double radius;
};

std::vector<Pose> Poses() {
  return {{Rot(0, 0, 0), {0, 0, 500}, {0, 0, 0}, 5.0},         // on-axis, fronto-parallel
          {Rot(40, 0, 10), {-30, 20, 480}, {12, -8, 0}, 5.0},  // tilted, off-axis
          {Rot(-30, 45, 70), {40, 25, 600}, {-20, 30, 0}, 2.5},
          {Rot(50, -20, 0), {-60, -45, 450}, {50, 40, 0}, 10.0}};  // near the corner
}

// Homography of the plane with origin moved to the circle centre.
Eigen::Matrix3d CircleHomography(const Camera& cam, const Pose& p) {
  return PlaneHomography(cam.K(), p.R, p.R * p.center_in_plane + p.t);
}

TEST(CircleImage, CircleOnPlane) {
  const Pose p = Poses()[2];
  const Circle3d c = CircleOnPlane(p.R, p.t, p.center_in_plane, p.radius);
  EXPECT_LT((c.center - (p.R * p.center_in_plane + p.t)).norm(), 1e-12);
  EXPECT_LT((c.normal - p.R.col(2)).norm(), 1e-15);
  EXPECT_EQ(c.radius, 2.5);
}

TEST(CircleImage, PinholeAgreesWithExactConicRelations) {
  const Camera cam = QuarterCamera(false);
  for (const Pose& p : Poses()) {
    const Circle3d c = CircleOnPlane(p.R, p.t, p.center_in_plane, p.radius);
    const Eigen::Matrix3d H = CircleHomography(cam, p);
    const Conic Q = ImageOfCircle(H, p.radius);
    // Samples are on the exact image conic.
    for (const auto& s : SampleCircleImage(cam, c, 64)) EXPECT_LT(SampsonDistance(Q, s), 1e-9);
    const Eigen::Vector2d ellipse_center = ConicCenter(Q);
    EXPECT_LT((DistortedImageCenter(cam, c) - ellipse_center).norm(), 1e-9);
    // The area centroid of an ellipse is its centre.
    EXPECT_LT((DistortedImageAreaCentroid(cam, c) - ellipse_center).norm(), 1e-9);
    const Eigen::Vector2d projected = ProjectedCircleCenter(cam, c);
    EXPECT_LT((projected - ImageOfCircleCenter(H)).norm(), 1e-9);
    // ...and they differ by exactly the perspective eccentricity
    // (docs/algorithms.md#ellipse-centre-versus-image-of-the-centre).
    const Eigen::Vector2d ecc = ImageOfCircleEllipseCenter(H, p.radius) - ImageOfCircleCenter(H);
    EXPECT_LT(((DistortedImageCenter(cam, c) - projected) - ecc).norm(), 1e-9);
    if (p.R.col(2).z() < 0.999999) {
      EXPECT_GT(ecc.norm(), 0.01);
    }
  }
}

// Polygon (shoelace) centroid of n samples: the O(1/n²) reference.
Eigen::Vector2d PolygonCentroid(const std::vector<Eigen::Vector2d>& p) {
  const Eigen::Vector2d o = p[0];
  double a = 0, cx = 0, cy = 0;
  for (size_t k = 0; k < p.size(); ++k) {
    const Eigen::Vector2d u = p[k] - o, v = p[(k + 1) % p.size()] - o;
    const double cr = u.x() * v.y() - v.x() * u.y();
    a += cr;
    cx += (u.x() + v.x()) * cr;
    cy += (u.y() + v.y()) * cr;
  }
  return o + Eigen::Vector2d(cx, cy) / (3 * a);
}

TEST(CircleImage, AreaCentroidIsSpectrallyExact) {
  const Camera cam = QuarterCamera(true);
  for (const Pose& p : Poses()) {
    const Circle3d c = CircleOnPlane(p.R, p.t, p.center_in_plane, p.radius);
    const Eigen::Vector2d c256 = DistortedImageAreaCentroid(cam, c, 256);
    EXPECT_LT((DistortedImageAreaCentroid(cam, c, 128) - c256).norm(), 1e-9);
    EXPECT_LT((DistortedImageAreaCentroid(cam, c, 2048) - c256).norm(), 1e-9);
    // The polygon converges to the same point, slowly: its error is ≈ 4× smaller per doubling.
    const double e1 = (PolygonCentroid(SampleCircleImage(cam, c, 1000)) - c256).norm();
    const double e2 = (PolygonCentroid(SampleCircleImage(cam, c, 2000)) - c256).norm();
    EXPECT_LT(e2, 1e-5);
    EXPECT_NEAR(e1 / e2, 4.0, 0.2);
  }
}

TEST(CircleImage, DistortionAddsQuasiEccentricity) {
  const Camera cam = QuarterCamera(true);
  const Camera pinhole = QuarterCamera(false);
  for (const Pose& p : Poses()) {
    const Circle3d c = CircleOnPlane(p.R, p.t, p.center_in_plane, p.radius);
    const Eigen::Vector2d contour = DistortedImageCenter(cam, c);
    const Eigen::Vector2d area = DistortedImageAreaCentroid(cam, c);
    const Eigen::Vector2d projected = ProjectedCircleCenter(cam, c);
    // Distorting the pinhole ellipse centre misses the distorted image's centre: the
    // quasi-eccentricity, beyond the perspective part.
    const Eigen::Vector2d distorted_ellipse_center =
        cam.DistortPixel(DistortedImageCenter(pinhole, c));
    const double quasi = (contour - distorted_ellipse_center).norm();
    SCOPED_TRACE("pose t = " + std::to_string(p.t.x()) + ", quasi = " + std::to_string(quasi));
    // Contour-fit and area centroid agree to second order
    // (docs/algorithms.md#predicted-measurement-of-a-circle): their difference is a small fraction
    // of the quasi-eccentricity.
    EXPECT_LT((contour - area).norm(), 1e-3 * quasi + 1e-9);
    // The projected centre is far from both (perspective + distortion).
    EXPECT_GT((contour - projected).norm(), 0.001);
    // Denser contour sampling does not move the HyperLS centre.
    EXPECT_LT((DistortedImageCenter(cam, c, 2048) - contour).norm(), 1e-6);
  }
}

TEST(CircleImage, BadInputThrows) {
  const Camera cam = QuarterCamera(true);
  Circle3d behind;
  behind.center = {0, 0, 3};
  behind.normal = Eigen::Vector3d(1, 0, 1).normalized();
  behind.radius = 10;  // reaches z < 0
  EXPECT_THROW(SampleCircleImage(cam, behind, 64), std::invalid_argument);
  EXPECT_THROW(DistortedImageCenter(cam, behind), std::invalid_argument);
  EXPECT_THROW(DistortedImageAreaCentroid(cam, behind), std::invalid_argument);
  Circle3d ok;
  ok.center = {0, 0, 500};
  EXPECT_THROW(DistortedImageCenter(cam, ok, 4), std::invalid_argument);
  ok.radius = -1;
  EXPECT_THROW(SampleCircleImage(cam, ok, 64), std::invalid_argument);
  ok.radius = 1;
  ok.normal.setZero();
  EXPECT_THROW(ProjectedCircleCenter(cam, Circle3d{{0, 0, -5}, {0, 0, 1}, 1}),
               std::invalid_argument);
  EXPECT_THROW(SampleCircleImage(cam, ok, 64), std::invalid_argument);
}

// Random circles in front of `cam`: centred on a random pixel's ray at 150–3000 mm, 4–600 px
// in radius (before distortion), normal tilted up to 60° from the optical axis.
Circle3d RandomCircle(const Camera& cam, std::mt19937* rng) {
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const Eigen::Vector3d ray =
      cam.K().inverse() * Eigen::Vector3d(u01(*rng) * cam.width(), u01(*rng) * cam.height(), 1.0);
  Circle3d c;
  c.center = ray * (150.0 + 2850.0 * u01(*rng));
  const double tilt = u01(*rng) * 60.0 * kPi / 180.0, azimuth = u01(*rng) * 2.0 * kPi;
  c.normal = Eigen::Vector3d(std::sin(tilt) * std::cos(azimuth), std::sin(tilt) * std::sin(azimuth),
                             -std::cos(tilt));
  c.radius = 4.0 * std::pow(150.0, u01(*rng)) * c.center.z() / cam.K()(0, 0);
  return c;
}

// DistortedImageCenter's centre-only path (HyperLsCenter on samples on the stack) against what it
// computed before: FitEllipse's HyperLS centre of SampleCircleImage's samples, with every lens
// model, mild to severe distortion, 4–600 px circles tilted up to 60°, 5–256 samples. Where the
// full fit rejects the image, the same exception with the same message.
TEST(CircleImage, CentreOnlyPathAgreesWithTheFullFit) {
  const std::vector<std::pair<std::string, Camera>> cameras = {
      {"pinhole", QuarterCamera(false)},
      {"opencv5 severe", QuarterCamera(true)},
      {"opencv5 mild", Camera(LensModelId::kOpenCV5, 2304, 1750,
                              {1800, 1805, 1150, 870, -0.05, 0.01, 1e-4, -2e-4, 0.0})},
      {"opencv5 wide", Camera(LensModelId::kOpenCV5, 2304, 1750,
                              {900, 900, 1152, 875, -0.28, 0.08, 5e-4, 5e-4, -0.01})},
      {"opencv8 mild",
       Camera(LensModelId::kOpenCV8, 2304, 1750,
              {1800, 1800, 1152, 875, 0.1, -0.05, 1e-4, 1e-4, 0.0, 0.12, -0.04, 0.0})},
      {"opencv8 fisheye-like",
       Camera(LensModelId::kOpenCV8, 2304, 1750,
              {700, 700, 1152, 875, 0.6, 0.1, -1e-3, 1e-3, 0.001, 0.95, 0.25, 0.01})},
  };
  std::mt19937 rng(13);
  double max_diff = 0.0, max_rel = 0.0;
  int compared = 0, thin = 0, rejected = 0;
  for (const auto& [name, cam] : cameras) {
    for (int trial = 0; trial < 400; ++trial) {
      const Circle3d c = RandomCircle(cam, &rng);
      for (int n : {5, 16, 64, 256}) {
        SCOPED_TRACE(name + ", n = " + std::to_string(n) + ", trial " + std::to_string(trial));
        std::vector<Eigen::Vector2d> samples;
        EllipseFitResult fit;
        std::string expected;
        try {
          samples = SampleCircleImage(cam, c, n);
          fit = FitEllipse(samples);
          if (!fit.ok()) {
            expected = "DistortedImageCenter: the circle's image is not an ellipse-like curve (" +
                       fit.message + ")";
          }
        } catch (const std::invalid_argument& e) {
          expected = e.what();  // behind the camera
        }
        if (!expected.empty()) {
          ++rejected;
          std::string got = "(no exception)";
          try {
            DistortedImageCenter(cam, c, n);
          } catch (const std::exception& e) {
            got = e.what();
          }
          EXPECT_EQ(got, expected);
          continue;
        }
        const double diff = (DistortedImageCenter(cam, c, n) - fit.ellipse.center()).norm();
        // Nearly edge-on images (the widest lenses squeeze some to b/a ~ 1e-3) have a centre that
        // is ill-conditioned in the samples themselves: 1e-13 px of noise on them moves it by
        // ~1e-8 px in either code path. The strict bound is for the others.
        if (fit.ellipse.b < 0.2 * fit.ellipse.a || fit.ellipse.b < 1.0) {
          ++thin;
          EXPECT_LT(diff, 1e-6 * fit.ellipse.a);
          continue;
        }
        max_diff = std::max(max_diff, diff);
        max_rel = std::max(max_rel, diff / fit.ellipse.a);
        ++compared;
        EXPECT_LT(diff, 1e-10) << "a = " << fit.ellipse.a << " px, b = " << fit.ellipse.b
                               << " px at " << fit.ellipse.center().transpose();
      }
    }
  }
  std::printf(
      "centre-only path: %d centres, max difference %.3g px (%.3g of the semi-major axis); %d "
      "thin images; %d rejected alike\n",
      compared, max_diff, max_rel, thin, rejected);
  EXPECT_GT(compared, 8000);
}

}  // namespace
}  // namespace circlemetry
