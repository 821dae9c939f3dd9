// Typed property test per lens model: round trips, agreement with OpenCV and libmrcal, Jacobians.
#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <random>

#include "circlemetry/core/camera.h"
#include "circlemetry/core/mrcal_c.h"

namespace circlemetry {
namespace {

// Realistic parameters per model at a 1/4-scale paper camera (2304×1750).
Camera MakeCamera(LensModelId id) {
  std::vector<double> p = {6972.5, 6975.0, 1167.6, 880.6};
  if (id == LensModelId::kOpenCV5) p.insert(p.end(), {-0.35, 0.32, -0.002, -0.002, 0.9});
  if (id == LensModelId::kOpenCV8)
    p.insert(p.end(), {-0.2, 0.05, 1e-3, -2e-3, 0.01, 0.02, 0.003, 0.004});
  return Camera(id, 2304, 1750, p);
}

std::vector<Eigen::Vector2d> PixelGrid(const Camera& cam, int n) {
  std::vector<Eigen::Vector2d> g;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j)
      g.emplace_back(-0.5 + (cam.width()) * double(j) / n, -0.5 + (cam.height()) * double(i) / n);
  return g;
}

template <typename Model>
class LensModelTest : public ::testing::Test {};
using Models = ::testing::Types<PinholeModel, OpenCV5Model, OpenCV8Model>;
TYPED_TEST_SUITE(LensModelTest, Models);

TYPED_TEST(LensModelTest, NameAndCountRoundTrip) {
  using M = TypeParam;
  EXPECT_EQ(LensModelFromName(M::kName), M::kId);
  EXPECT_EQ(LensModelFromName(M::kMrcalName), M::kId);
  EXPECT_EQ(static_cast<int>(ParamNames(M::kId).size()), M::kNumParams);
  EXPECT_EQ(GetLensModelInfo(M::kId).num_params, M::kNumParams);
  EXPECT_EQ(static_cast<int>(ParamGroupIndices(M::kId, ParamGroup::kDistortion).size()),
            M::kNumDistortion);
}

TYPED_TEST(LensModelTest, UnprojectRoundTripWholeImage) {
  const Camera cam = MakeCamera(TypeParam::kId);
  double worst = 0.0;
  for (const auto& px : PixelGrid(cam, 40)) {
    const UnprojectResult r = cam.Unproject(px);
    ASSERT_TRUE(r.ok()) << r.message;
    const auto back = cam.Project(Eigen::Vector3d(r.normalized.x(), r.normalized.y(), 1.0) * 800.0);
    ASSERT_TRUE(back.has_value());
    worst = std::max(worst, (*back - px).norm());
  }
  EXPECT_LE(worst, 1e-10);
}

TYPED_TEST(LensModelTest, AgreesWithOpenCVProjectPoints) {
  const Camera cam = MakeCamera(TypeParam::kId);
  std::vector<cv::Point3d> pts;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 400; ++i) pts.emplace_back(60 * u(rng), 45 * u(rng), 800 + 200 * u(rng));
  cv::Mat K(3, 3, CV_64F);
  Eigen::Matrix3d Ke = cam.K();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) K.at<double>(r, c) = Ke(r, c);
  std::vector<cv::Point2d> cvpx;
  cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, cam.distortion(), cvpx);
  double worst = 0.0;
  for (size_t i = 0; i < pts.size(); ++i) {
    const auto px = cam.Project({pts[i].x, pts[i].y, pts[i].z});
    ASSERT_TRUE(px);
    worst = std::max(worst, (*px - Eigen::Vector2d(cvpx[i].x, cvpx[i].y)).norm());
  }
  EXPECT_LE(worst, 1e-9);
}

TYPED_TEST(LensModelTest, AgreesWithMrcalProject) {
  const Camera cam = MakeCamera(TypeParam::kId);
  mrcal_lensmodel_t lm;
  ASSERT_TRUE(mrcal_lensmodel_from_name(&lm, TypeParam::kMrcalName));
  ASSERT_EQ(mrcal_lensmodel_num_params(&lm), TypeParam::kNumParams);
  std::vector<mrcal_point3_t> p;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 400; ++i) {
    mrcal_point3_t q;
    q.x = 60 * u(rng);
    q.y = 45 * u(rng);
    q.z = 800 + 200 * u(rng);
    p.push_back(q);
  }
  std::vector<mrcal_point2_t> q(p.size());
  ASSERT_TRUE(mrcal_project(q.data(), nullptr, nullptr, p.data(), static_cast<int>(p.size()), &lm,
                            cam.params().data()));
  double worst = 0.0;
  for (size_t i = 0; i < p.size(); ++i) {
    const auto px = cam.Project({p[i].x, p[i].y, p[i].z});
    ASSERT_TRUE(px);
    worst = std::max(worst, (*px - Eigen::Vector2d(q[i].x, q[i].y)).norm());
  }
  EXPECT_LE(worst, 1e-9);
}

TYPED_TEST(LensModelTest, AutodiffJacobianMatchesFiniteDifferences) {
  using M = TypeParam;
  const Camera cam = MakeCamera(M::kId);
  using Jet = ceres::Jet<double, M::kNumParams + 3>;
  std::vector<Jet> params(M::kNumParams);
  for (int i = 0; i < M::kNumParams; ++i) params[i] = Jet(cam.params()[i], i);
  const double p0[3] = {31.0, -22.0, 812.0};
  Jet p[3];
  for (int i = 0; i < 3; ++i) p[i] = Jet(p0[i], M::kNumParams + i);
  Jet px[2];
  ASSERT_TRUE(M::Project(params.data(), p, px));
  for (int k = 0; k < M::kNumParams + 3; ++k) {
    std::vector<double> pp = cam.params(), pm = cam.params();
    double qp[3] = {p0[0], p0[1], p0[2]}, qm[3] = {p0[0], p0[1], p0[2]};
    const double h = k < M::kNumParams ? 1e-6 * std::max(1.0, std::abs(pp[k])) : 1e-4;
    if (k < M::kNumParams) {
      pp[k] += h;
      pm[k] -= h;
    } else {
      qp[k - M::kNumParams] += h;
      qm[k - M::kNumParams] -= h;
    }
    double a[2], b[2];
    ASSERT_TRUE(M::Project(pp.data(), qp, a));
    ASSERT_TRUE(M::Project(pm.data(), qm, b));
    for (int c = 0; c < 2; ++c) {
      const double fd = (a[c] - b[c]) / (2 * h);
      EXPECT_NEAR(px[c].v[k], fd, 1e-6 * std::max(1.0, std::abs(fd))) << "param " << k;
    }
  }
}

// The hand-derived derivatives against forward-mode autodiff of Project, at points across and
// beyond the image (where the distortion terms are largest).
TYPED_TEST(LensModelTest, AnalyticJacobianMatchesAutodiff) {
  using M = TypeParam;
  constexpr int kN = M::kNumParams;
  const Camera cam = MakeCamera(M::kId);
  using Jet = ceres::Jet<double, kN + 3>;
  std::vector<Jet> params(kN);
  for (int i = 0; i < kN; ++i) params[i] = Jet(cam.params()[i], i);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  double worst = 0.0;
  for (int n = 0; n < 200; ++n) {
    const double p0[3] = {90 * u(rng), 70 * u(rng), 800 + 200 * u(rng)};
    Jet p[3];
    for (int i = 0; i < 3; ++i) p[i] = Jet(p0[i], kN + i);
    Jet px_ad[2];
    ASSERT_TRUE(M::Project(params.data(), p, px_ad));
    double px[2], dparams[2 * kN], dp[6];
    ASSERT_TRUE(M::ProjectWithJacobians(cam.params().data(), p0, px, dparams, dp));
    for (int r = 0; r < 2; ++r) {
      EXPECT_NEAR(px[r], px_ad[r].a, 1e-9);  // Jet division rounds differently
      const double scale = px_ad[r].v.norm();
      for (int k = 0; k < kN + 3; ++k) {
        const double analytic = k < kN ? dparams[r * kN + k] : dp[r * 3 + k - kN];
        worst = std::max(worst, std::abs(analytic - px_ad[r].v[k]) / scale);
      }
    }
  }
  EXPECT_LE(worst, 1e-12);
  const double behind[3] = {1.0, 2.0, -5.0};
  double px[2];
  EXPECT_FALSE(M::ProjectWithJacobians(cam.params().data(), behind, px, nullptr, nullptr));
}

TEST(Camera, RejectsBadParameters) {
  EXPECT_THROW(Camera(LensModelId::kOpenCV5, 100, 100, {1, 1, 0, 0}), std::invalid_argument);
  EXPECT_THROW(Camera(LensModelId::kPinhole, 100, 100, {NAN, 1, 0, 0}), std::invalid_argument);
  EXPECT_THROW(Camera(LensModelId::kPinhole, 100, 100, {-1, 1, 0, 0}), std::invalid_argument);
  EXPECT_THROW(Camera(LensModelId::kPinhole, 0, 100, {1, 1, 0, 0}), std::invalid_argument);
  EXPECT_THROW(LensModelFromName("fisheye"), std::invalid_argument);
}

TEST(Camera, UnprojectReportsFailureInsteadOfWrongRay) {
  // Strong barrel distortion folds over far outside the image: no ray maps there.
  const Camera cam(LensModelId::kOpenCV5, 1000, 1000, {500, 500, 500, 500, -0.6, 0.0, 0, 0, 0});
  const UnprojectResult r = cam.Unproject({5000.0, 5000.0});
  EXPECT_FALSE(r.ok());
  EXPECT_FALSE(r.message.empty());
  EXPECT_FALSE(cam.Unproject({NAN, 0.0}).ok());
}

TEST(Camera, RescaleKeepsPixelCentreConvention) {
  const Camera cam = MakeCamera(LensModelId::kOpenCV5);
  const Camera half = cam.Rescaled(0.5);
  const Eigen::Vector3d p(12.0, -7.0, 900.0);
  const Eigen::Vector2d a = *cam.Project(p), b = *half.Project(p);
  EXPECT_NEAR((a.x() + 0.5) * 0.5 - 0.5, b.x(), 1e-9);
  EXPECT_NEAR((a.y() + 0.5) * 0.5 - 0.5, b.y(), 1e-9);
}

}  // namespace
}  // namespace circlemetry
