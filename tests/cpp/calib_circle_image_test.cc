// The image of a 3-D circle through the full camera: exact against the conic relations with a
// pinhole camera, spectrally converged area centroid, and the eccentricity / quasi-eccentricity
// these functions exist to predict.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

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

}  // namespace
}  // namespace circlemetry
