// Board warp (CalibrationOptions::estimate_board_warp): observations of a board bent by a known
// mrcal-style warp, synthesised here from the definition in calibrate.h (not from the library's
// own warp code), so the tests check that definition as well as its solution. 1/4-scale paper
// camera, 12 views up to 50°.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "circlemetry/calib/calibrate.h"
#include "circlemetry/calib/calibration_report.h"
#include "circlemetry/calib/circle_image.h"
#include "circlemetry/core/camera_io.h"
#include "circlemetry/synth/board_scene.h"
#include "circlemetry/synth/presets.h"
#include "synthetic_board_scene.h"

namespace circlemetry {
namespace {

using Scene = SyntheticBoardScene;
Scene MakeScene(int views, uint64_t seed) { return MakeSyntheticBoardScene(views, seed); }

// The disc of circle i on the board bent by z = k_x (1 − x̂²) + k_y (1 − ŷ²): its centre moved
// along the board's z, its plane the surface's tangent plane there.
Circle3d WarpedCircle(const Scene& s, const synth::RigidPose& pose, int i,
                      const Eigen::Vector2d& k) {
  const Eigen::Vector3d X = s.board.CircleCenter(i / s.board.cols, i % s.board.cols);
  const Eigen::Vector2d extent = s.board.Extent();
  const double xh = 2.0 * X.x() / extent.x() - 1.0, yh = 2.0 * X.y() / extent.y() - 1.0;
  const Eigen::Vector3d on_board(X.x(), X.y(), k.x() * (1 - xh * xh) + k.y() * (1 - yh * yh));
  // ∂z/∂x = −2 k_x x̂ · ∂x̂/∂x.
  const Eigen::Vector3d normal(2.0 * k.x() * xh * 2.0 / extent.x(),
                               2.0 * k.y() * yh * 2.0 / extent.y(), 1.0);
  Circle3d c = CircleOnPlane(pose.R, pose.t, on_board, s.board.radius_mm());
  c.normal = (pose.R * normal).normalized();
  return c;
}

// kImageCenter: the centre of the disc's distorted image (what a detector measures; iterate and
// exact model it); kProjectedCenter: the projection of the disc's centre (what mrcal models).
enum class Measure { kImageCenter, kProjectedCenter };

std::vector<ViewObservations> Observe(const Scene& s, const Eigen::Vector2d& warp, Measure what,
                                      double noise_px, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<ViewObservations> views;
  for (size_t v = 0; v < s.poses.size(); ++v) {
    ViewObservations obs;
    obs.source = "view" + std::to_string(v);
    obs.image_width = s.camera.width();
    obs.image_height = s.camera.height();
    for (int i = 0; i < s.board.NumCircles(); ++i) {
      const Circle3d c = WarpedCircle(s, s.poses[v], i, warp);
      CircleObservation co;
      co.index = i;
      co.center_px = what == Measure::kImageCenter ? DistortedImageCenter(s.camera, c, 64)
                                                   : ProjectedCircleCenter(s.camera, c);
      co.center_px += noise_px * Eigen::Vector2d(noise(rng), noise(rng));
      obs.circles.push_back(co);
    }
    views.push_back(obs);
  }
  return views;
}

CalibrationResult RunCalibration(CalibrationMethod m, const Scene& s,
                                 const std::vector<ViewObservations>& v, bool warp) {
  CalibrationOptions o;
  o.method = m;
  o.estimate_board_warp = warp;
  return Calibrate(o, s.board, v, {s.camera.width(), s.camera.height()});
}

Measure MeasureFor(CalibrationMethod m) {
  return m == CalibrationMethod::kMrcal ? Measure::kProjectedCenter : Measure::kImageCenter;
}

// A 0.6 mm sag along x and −0.4 mm along y on a 132 × 96 mm board: a sheet bent like this moves
// circles by up to 0.09 px at these distances, 9 times the noise.
const Eigen::Vector2d kTrueWarp(0.6, -0.4);
constexpr double kNoisePx = 0.01;

class BoardWarpMethods : public ::testing::TestWithParam<CalibrationMethod> {};

TEST_P(BoardWarpMethods, RecoversAKnownWarpAndTheIntrinsics) {
  const CalibrationMethod m = GetParam();
  const Scene s = MakeScene(12, 21);
  const auto views = Observe(s, kTrueWarp, MeasureFor(m), kNoisePx, 4);
  const CalibrationResult on = RunCalibration(m, s, views, true);
  ASSERT_TRUE(on.ok()) << on.message;
  ASSERT_TRUE(on.board_warp_estimated);
  ASSERT_TRUE(on.uncertainty.ok()) << on.uncertainty.message;
  // Acceptance (issue 14): the sag within 5 %; and within 4 σ of its own uncertainty.
  for (int a = 0; a < 2; ++a) {
    EXPECT_NEAR(on.board_warp_mm(a), kTrueWarp(a), 0.05 * std::abs(kTrueWarp(a))) << a;
    EXPECT_GT(on.board_warp_stddev_mm(a), 0.0) << a;
    EXPECT_LT(on.board_warp_stddev_mm(a), 0.02) << a;
    EXPECT_NEAR(on.board_warp_mm(a), kTrueWarp(a), 4 * on.board_warp_stddev_mm(a)) << a;
  }
  // The intrinsics are back to truth within their (warp-inclusive) uncertainty, and the residual
  // is the noise.
  for (int k = 0; k < 5; ++k) {
    const double sigma = on.uncertainty.intrinsics_stddev[k];
    EXPECT_NEAR(on.camera.params()[k], s.camera.params()[k], 4 * sigma) << k;
  }
  EXPECT_NEAR(on.rms_px, kNoisePx * std::sqrt(2.0), 0.2 * kNoisePx);
  // The flat model cannot explain the bend: a larger residual and a focal length off by many σ.
  const CalibrationResult off = RunCalibration(m, s, views, false);
  ASSERT_TRUE(off.ok()) << off.message;
  EXPECT_FALSE(off.board_warp_estimated);
  EXPECT_GT(off.rms_px, 1.5 * on.rms_px);
  EXPECT_GT(std::abs(off.camera.fx() - s.camera.fx()), 4 * on.uncertainty.intrinsics_stddev[0]);
}

TEST_P(BoardWarpMethods, FlatBoardFitsNoWarp) {
  const CalibrationMethod m = GetParam();
  const Scene s = MakeScene(12, 22);
  const auto views = Observe(s, Eigen::Vector2d::Zero(), MeasureFor(m), kNoisePx, 5);
  const CalibrationResult on = RunCalibration(m, s, views, true);
  const CalibrationResult off = RunCalibration(m, s, views, false);
  ASSERT_TRUE(on.ok()) << on.message;
  ASSERT_TRUE(off.ok()) << off.message;
  for (int a = 0; a < 2; ++a) {
    EXPECT_LT(std::abs(on.board_warp_mm(a)), 4 * on.board_warp_stddev_mm(a)) << a;
    EXPECT_LT(std::abs(on.board_warp_mm(a)), 0.02) << a;  // 3 % of kTrueWarp's smaller sag
  }
  // Two free parameters more: the fit can only improve, and by little.
  EXPECT_LE(on.rms_px, off.rms_px + 1e-12);
  EXPECT_GT(on.rms_px, 0.98 * off.rms_px);
  // σ grows with the two parameters it is no longer sure of.
  EXPECT_GE(on.uncertainty.intrinsics_stddev[0], off.uncertainty.intrinsics_stddev[0]);
  for (int k = 0; k < 4; ++k) {
    EXPECT_NEAR(on.camera.params()[k], off.camera.params()[k],
                2 * on.uncertainty.intrinsics_stddev[k])
        << k;
  }
}

INSTANTIATE_TEST_SUITE_P(Calibrate, BoardWarpMethods,
                         ::testing::Values(CalibrationMethod::kIterate, CalibrationMethod::kExact,
                                           CalibrationMethod::kMrcal),
                         [](const ::testing::TestParamInfo<CalibrationMethod>& info) {
                           return ToString(info.param);
                         });

TEST(BoardWarpTest, NoiseFreeWarpIsExactAndReported) {
  const Scene s = MakeScene(8, 23);
  const auto views = Observe(s, kTrueWarp, Measure::kImageCenter, 0.0, 6);
  const CalibrationResult exact = RunCalibration(CalibrationMethod::kExact, s, views, true);
  ASSERT_TRUE(exact.ok()) << exact.message;
  // Noise-free and correctly modelled (the tilt of each disc included): exact to the solver.
  EXPECT_NEAR(exact.board_warp_mm.x(), kTrueWarp.x(), 1e-5);
  EXPECT_NEAR(exact.board_warp_mm.y(), kTrueWarp.y(), 1e-5);
  EXPECT_LT(exact.rms_px, 1e-5);
  EXPECT_NEAR(exact.camera.fx(), s.camera.fx(), 1e-3);
  const std::string report = CalibrationReportJson({exact}, {});
  EXPECT_NE(report.find("\"board_warp_mm\""), std::string::npos);
  EXPECT_NE(report.find("\"board_warp_stddev_mm\""), std::string::npos);
  // camera.json keeps it as a further key, read back as written.
  const CameraFile back = ParseCameraJson(CameraJsonString(CameraFileFromCalibration(exact)));
  const nlohmann::json extra = nlohmann::json::parse(back.extra_json);
  EXPECT_EQ(extra.at("board_warp_mm")[0].get<double>(), exact.board_warp_mm.x());
  EXPECT_EQ(extra.at("board_warp_mm")[1].get<double>(), exact.board_warp_mm.y());
  EXPECT_EQ(extra.at("board_warp_stddev_mm")[1].get<double>(), exact.board_warp_stddev_mm.y());
  // Zhang has no warp model: the option is ignored and nothing is reported.
  const CalibrationResult zhang = RunCalibration(CalibrationMethod::kZhang, s, views, true);
  ASSERT_TRUE(zhang.ok()) << zhang.message;
  EXPECT_FALSE(zhang.board_warp_estimated);
  EXPECT_EQ(CalibrationReportJson({zhang}, {}).find("board_warp"), std::string::npos);
}

}  // namespace
}  // namespace circlemetry
