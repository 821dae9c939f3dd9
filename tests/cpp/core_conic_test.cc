// Conic relations against direct computation: points on the curve, pole vs closed form, round
// trips.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <utility>
#include <vector>

#include "circlemetry/core/conic.h"

namespace circlemetry {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Matrix3d PaperQuarterK() {
  Eigen::Matrix3d K;
  K << 6972.5, 0, 1167.6, 0, 6975.0, 880.6, 0, 0, 1;
  return K;
}

Eigen::Matrix3d Rot(double ax_deg, double ay_deg, double az_deg) {
  const double d = kPi / 180.0;
  return (Eigen::AngleAxisd(az_deg * d, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(ay_deg * d, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(ax_deg * d, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Vector2d PointOnEllipse(const EllipseParams& e, double t) {
  const double c = std::cos(e.angle_rad), s = std::sin(e.angle_rad);
  const double x = e.a * std::cos(t), y = e.b * std::sin(t);
  return {e.cx + c * x - s * y, e.cy + s * x + c * y};
}

TEST(Conic, EllipseParamsRoundTrip) {
  for (double angle : {0.0, 0.3, -1.2, kPi / 2, -kPi / 2 + 1e-3, 1.5707}) {
    EllipseParams e{1234.5, -67.25, 310.0, 120.5, angle};
    const Conic Q = ConicFromEllipse(e);
    EXPECT_NEAR(Q.norm(), 1.0, 1e-14);
    EXPECT_GT(Q(0, 0) + Q(1, 1), 0.0);
    // Points of the parametric ellipse lie on the conic, the centre is inside (negative).
    for (double t = 0; t < 2 * kPi; t += 0.37) {
      EXPECT_NEAR(ConicValue(Q, PointOnEllipse(e, t)) / Q(2, 2), 0.0, 1e-13);
    }
    EXPECT_LT(ConicValue(Q, e.center()), 0.0);
    const auto r = EllipseFromConic(-5.0 * Q);  // scale and sign must not matter
    ASSERT_TRUE(r.ok()) << r.message;
    ASSERT_TRUE(r.ellipse);
    EXPECT_NEAR(r.ellipse->cx, e.cx, 1e-9);
    EXPECT_NEAR(r.ellipse->cy, e.cy, 1e-9);
    EXPECT_NEAR(r.ellipse->a, e.a, 1e-9);
    EXPECT_NEAR(r.ellipse->b, e.b, 1e-9);
    const double expected = angle == -kPi / 2 ? kPi / 2 : angle;  // range (−π/2, π/2]
    EXPECT_NEAR(r.ellipse->angle_rad, expected, 1e-11);
    EXPECT_NEAR((ConicCenter(Q) - e.center()).norm(), 0.0, 1e-9);
  }
}

TEST(Conic, CircleHasAngleZero) {
  const auto r = EllipseFromConic(ConicFromEllipse({10, 20, 5, 5, 0.7}));
  ASSERT_TRUE(r.ellipse);
  EXPECT_NEAR(r.ellipse->a, 5.0, 1e-12);
  EXPECT_NEAR(r.ellipse->b, 5.0, 1e-12);
  EXPECT_EQ(r.ellipse->angle_rad, 0.0);
}

TEST(Conic, RejectsNonEllipses) {
  Conic hyperbola = Eigen::Vector3d(1, -1, -1).asDiagonal();
  Conic imaginary = Eigen::Vector3d(1, 2, 3).asDiagonal();
  Conic parabola;
  parabola << 1, 0, 0, 0, 0, -0.5, 0, -0.5, 0;  // x² − y = 0
  Conic point = Eigen::Vector3d(1, 1, 0).asDiagonal();
  Conic nan = Conic::Identity();
  nan(1, 2) = nan(2, 1) = std::nan("");
  using S = EllipseFromConicStatus;
  const std::vector<std::pair<Conic, S>> cases = {
      {hyperbola, S::kNotAnEllipse}, {imaginary, S::kImaginary}, {parabola, S::kNotAnEllipse},
      {point, S::kDegenerate},       {nan, S::kNonFinite},       {Conic::Zero(), S::kZero}};
  for (const auto& [Q, status] : cases) {
    const auto r = EllipseFromConic(Q);
    EXPECT_FALSE(r.ok());
    EXPECT_EQ(r.status, status) << EnumName(r.status) << ": " << r.message;
    EXPECT_FALSE(r.ellipse);
    EXPECT_FALSE(r.message.empty());
    EXPECT_FALSE(IsEllipse(Q));
  }
  EXPECT_NE(EllipseFromConic(hyperbola).message.find("hyperbola"), std::string::npos);
  EXPECT_NE(EllipseFromConic(imaginary).message.find("imaginary"), std::string::npos);
  EXPECT_THROW(ConicCenter(parabola), std::invalid_argument);
  EXPECT_THROW(ConicFromEllipse({0, 0, 1, 2, 0}), std::invalid_argument);  // a < b
  EXPECT_THROW(ConicFromEllipse({0, 0, 1, 0, 0}), std::invalid_argument);  // b = 0
}

TEST(Conic, PolePolarDuality) {
  const Conic Q = ConicFromEllipse({100, 50, 40, 25, 0.4});
  const Eigen::Vector3d x(130.0, 70.0, 1.0);
  const Eigen::Vector3d back = Pole(Q, Polar(Q, x));
  EXPECT_NEAR((back.hnormalized() - x.hnormalized()).norm(), 0.0, 1e-10);
  // The polar of a point on the conic is its tangent: contains the point, normal ∥ gradient.
  const Eigen::Vector2d p = PointOnEllipse({100, 50, 40, 25, 0.4}, 1.1);
  const Eigen::Vector3d t = Polar(Q, p.homogeneous());
  EXPECT_NEAR(t.dot(p.homogeneous()) / t.head<2>().norm(), 0.0, 1e-12);
  // The centre is the pole of the line at infinity.
  EXPECT_NEAR((Pole(Q, Eigen::Vector3d::UnitZ()).hnormalized() - Eigen::Vector2d(100, 50)).norm(),
              0.0, 1e-10);
}

class ImageOfCircleTest : public ::testing::TestWithParam<std::tuple<double, double, double>> {};

TEST_P(ImageOfCircleTest, PoleAndClosedFormAgreeWithDirectProjection) {
  const auto [tilt_x, tilt_y, radius] = GetParam();
  const Eigen::Matrix3d K = PaperQuarterK();
  const Eigen::Matrix3d R = Rot(tilt_x, tilt_y, 17.0);
  const Eigen::Vector3d t(35.0, -22.0, 520.0);
  const Eigen::Matrix3d H = PlaneHomography(K, R, t);
  const Conic Q = ImageOfCircle(H, radius);
  EXPECT_NEAR(Q.norm(), 1.0, 1e-14);
  ASSERT_TRUE(IsEllipse(Q));

  // Direct: project points of the 3-D circle with K, they lie on Q (Sampson-like normalisation).
  for (double a = 0; a < 2 * kPi; a += 0.2) {
    const Eigen::Vector3d P =
        R * Eigen::Vector3d(radius * std::cos(a), radius * std::sin(a), 0) + t;
    const Eigen::Vector2d px = (K * P).hnormalized();
    const Eigen::Vector3d g = Q * px.homogeneous();
    EXPECT_NEAR(ConicValue(Q, px) / (2 * g.head<2>().norm()), 0.0, 1e-9);  // px
  }
  // Ellipse centre: pole of the line at infinity = the closed form of
  // docs/algorithms.md#ellipse-centre-versus-image-of-the-centre = EllipseFromConic's centre.
  const Eigen::Vector2d c_pole = Pole(Q, Eigen::Vector3d::UnitZ()).hnormalized();
  const Eigen::Vector2d c_closed = ImageOfCircleEllipseCenter(H, radius);
  EXPECT_NEAR((c_pole - c_closed).norm(), 0.0, 1e-9);
  EXPECT_NEAR((ConicCenter(Q) - c_closed).norm(), 0.0, 1e-9);
  EXPECT_NEAR((EllipseFromConic(Q).ellipse->center() - c_closed).norm(), 0.0, 1e-9);
  // Image of the circle centre: h3, and the pole of the vanishing line.
  const Eigen::Vector2d c_img = ImageOfCircleCenter(H);
  EXPECT_NEAR((c_img - (K * t).hnormalized()).norm(), 0.0, 1e-9);
  const Eigen::Vector3d l_vanish = H.inverse().transpose() * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR((Pole(Q, l_vanish).hnormalized() - c_img).norm(), 0.0, 1e-8);
  // They differ by the perspective eccentricity, the small-circle approximation of
  // docs/algorithms.md#small-circle-eccentricity,
  // Δ ≈ f ρ² [sin²ω t_xy/Z + n_z n_xy] (ω the tilt) holds here to 3%; fronto-parallel gives 0.
  const double rho = radius / t.z();
  const Eigen::Vector3d n = R.col(2);
  const double sin2w = 1.0 - n.z() * n.z();
  const Eigen::Vector2d approx_norm =
      rho * rho * (sin2w * t.head<2>() / t.z() + n.z() * n.head<2>());
  const Eigen::Vector2d exact_norm((c_closed.x() - c_img.x()) / K(0, 0),
                                   (c_closed.y() - c_img.y()) / K(1, 1));
  if (tilt_x == 0.0 && tilt_y == 0.0) {
    EXPECT_LT((c_closed - c_img).norm(), 1e-9);
  } else {
    EXPECT_GT((c_closed - c_img).norm(), 0.01);
  }
  EXPECT_NEAR((exact_norm - approx_norm).norm(), 0.0, 0.03 * approx_norm.norm() + 1e-12);
}

INSTANTIATE_TEST_SUITE_P(Tilts, ImageOfCircleTest,
                         ::testing::Values(std::make_tuple(0.0, 0.0, 5.0),
                                           std::make_tuple(40.0, 0.0, 5.0),
                                           std::make_tuple(-25.0, 35.0, 2.5),
                                           std::make_tuple(55.0, 10.0, 10.0)));

TEST(Conic, TransformInvariance) {
  const EllipseParams e{300, 200, 80, 30, 0.9};
  const Conic Q = ConicFromEllipse(e);
  Eigen::Matrix3d H;
  H << 1.1, 0.05, 20, -0.03, 0.95, -15, 1e-4, -2e-4, 1.0;
  const Conic Qh = TransformConic(Q, H);
  EXPECT_NEAR(Qh.norm(), 1.0, 1e-14);
  for (double t = 0; t < 2 * kPi; t += 0.3) {
    const Eigen::Vector2d p = PointOnEllipse(e, t);
    const Eigen::Vector2d ph = (H * p.homogeneous()).hnormalized();
    const Eigen::Vector3d g = Qh * ph.homogeneous();
    EXPECT_NEAR(ConicValue(Qh, ph) / (2 * g.head<2>().norm()), 0.0, 1e-10);
  }
  // Inside stays inside (positive scale only).
  EXPECT_LT(ConicValue(Qh, (H * e.center().homogeneous()).hnormalized()), 0.0);
  // Round trip H then H⁻¹.
  EXPECT_LT(ConicAngle(TransformConic(Qh, H.inverse()), Q), 1e-13);
  // The pole/polar relation commutes with H: pole of H⁻ᵀl w.r.t. Q' is H·(pole of l w.r.t. Q).
  const Eigen::Vector3d l(0.3, -0.2, 10.0);
  const Eigen::Vector3d lhs = Pole(Qh, H.inverse().transpose() * l);
  const Eigen::Vector3d rhs = H * Pole(Q, l);
  EXPECT_NEAR((lhs.hnormalized() - rhs.hnormalized()).norm(), 0.0, 1e-9);
  EXPECT_THROW(TransformConic(Q, Eigen::Matrix3d::Zero()), std::invalid_argument);
}

TEST(Conic, ConicAngleIsScaleAndSignFree) {
  const Conic Q = ConicFromEllipse({1, 2, 3, 2, 0.1});
  EXPECT_LT(ConicAngle(Q, -7.0 * Q), 1e-15);
  Conic P = Q;
  P(0, 0) += 1e-9;
  const double expected = 1e-9 * std::sqrt(1 - Q(0, 0) * Q(0, 0));  // component ⟂ Q of the change
  EXPECT_NEAR(ConicAngle(Q, P), expected, 1e-15);
}

}  // namespace
}  // namespace circlemetry
