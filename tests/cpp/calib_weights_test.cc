// Per-observation weights (CircleObservation::weight, mrcal's convention: the residual times the
// weight, σ_i = σ / w_i): checked at the input, applied alike by iterate, exact and mrcal, seen by
// the uncertainty, ignored by zhang. Points (1 µm "circles", no eccentricity) of the shared
// synthetic scene with noise σ / w_i, so every method fits the same objective.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "circlemetry/calib/calibrate.h"
#include "circlemetry/calib/circle_image.h"
#include "circlemetry/core/errors.h"
#include "synthetic_board_scene.h"

namespace circlemetry {
namespace {

constexpr double kNoisePx = 0.05;  // of a weight-1 observation

SyntheticBoardScene PointScene() {
  SyntheticBoardScene s = MakeSyntheticBoardScene(10, 31);
  s.board.diameter_mm = 0.001;
  return s;
}

// Weights 1, 0.5 and 0.25 scattered over the circles; each centre's noise is kNoisePx / weight.
std::vector<ViewObservations> Observe(const SyntheticBoardScene& s, double weight_scale,
                                      uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<ViewObservations> views;
  for (size_t v = 0; v < s.poses.size(); ++v) {
    ViewObservations obs;
    obs.source = "view" + std::to_string(v);
    obs.image_width = s.camera.width();
    obs.image_height = s.camera.height();
    for (int i = 0; i < s.board.NumCircles(); ++i) {
      const Eigen::Vector3d X = s.board.CircleCenter(i / s.board.cols, i % s.board.cols);
      const Circle3d c = CircleOnPlane(s.poses[v].R, s.poses[v].t, X, s.board.radius_mm());
      CircleObservation co;
      co.index = i;
      const double w = std::ldexp(1.0, -static_cast<int>((i + v) % 3));
      co.weight = weight_scale * w;
      co.center_px = ProjectedCircleCenter(s.camera, c) +
                     kNoisePx / w * Eigen::Vector2d(noise(rng), noise(rng));
      obs.circles.push_back(co);
    }
    views.push_back(obs);
  }
  return views;
}

std::vector<ViewObservations> Unweighted(std::vector<ViewObservations> views) {
  for (auto& v : views) {
    for (auto& c : v.circles) c.weight = 1.0;
  }
  return views;
}

CalibrationResult Solve(CalibrationMethod m, const SyntheticBoardScene& s,
                        const std::vector<ViewObservations>& views, bool uncertainty = false,
                        std::vector<std::string>* progress = nullptr) {
  CalibrationOptions o;
  o.method = m;
  o.compute_uncertainty = uncertainty;
  if (progress != nullptr)
    o.progress = [progress](const std::string& l) { progress->push_back(l); };
  o.num_threads = 1;  // Ceres' sums in one order, so reruns agree to the last digit
  return Calibrate(o, s.board, views, {s.camera.width(), s.camera.height()});
}

TEST(CalibrationWeights, MustBeFiniteAndPositive) {
  const SyntheticBoardScene s = PointScene();
  for (double bad : {0.0, -0.5, std::numeric_limits<double>::quiet_NaN(),
                     std::numeric_limits<double>::infinity()}) {
    std::vector<ViewObservations> views = Observe(s, 1.0, 1);
    views[3].circles[5].weight = bad;
    try {
      Solve(CalibrationMethod::kIterate, s, views);
      ADD_FAILURE() << "weight " << bad << " accepted";
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("view 'view3'"), std::string::npos) << what;
      EXPECT_NE(what.find("circle 5 has weight"), std::string::npos) << what;
    }
  }
}

// The weighted solution is one and the same for the Ceres bundle (iterate, exact) and mrcal, which
// multiplies the residual by the weight itself: the weights are applied by one convention. And
// they matter: the unweighted solution is elsewhere by far more than the methods' disagreement.
// (The solvers' own stopping rules leave ~1e-5 σ between them; k3 is barely determined here.)
TEST(CalibrationWeights, IterateExactAndMrcalSolveOneWeightedProblem) {
  const SyntheticBoardScene s = PointScene();
  const std::vector<ViewObservations> views = Observe(s, 1.0, 2);
  const CalibrationResult mrcal = Solve(CalibrationMethod::kMrcal, s, views, true);
  ASSERT_TRUE(mrcal.ok()) << mrcal.message;
  ASSERT_TRUE(mrcal.uncertainty.ok()) << mrcal.uncertainty.message;
  const std::vector<double>& sigma = mrcal.uncertainty.intrinsics_stddev;
  const CalibrationResult flat = Solve(CalibrationMethod::kIterate, s, Unweighted(views));
  ASSERT_TRUE(flat.ok()) << flat.message;
  double moved = 0.0;
  for (size_t k = 0; k < sigma.size(); ++k) {
    moved =
        std::max(moved, std::abs(flat.camera.params()[k] - mrcal.camera.params()[k]) / sigma[k]);
  }
  std::cout << "unweighted - weighted: up to " << moved << " sigma\n";
  EXPECT_GT(moved, 1.0);
  for (auto m : {CalibrationMethod::kIterate, CalibrationMethod::kExact}) {
    const CalibrationResult r = Solve(m, s, views);
    ASSERT_TRUE(r.ok()) << ToString(m) << ": " << r.message;
    double worst = 0.0;
    for (size_t k = 0; k < sigma.size(); ++k) {
      worst = std::max(worst, std::abs(r.camera.params()[k] - mrcal.camera.params()[k]) / sigma[k]);
    }
    std::cout << ToString(m) << " - mrcal: up to " << worst << " sigma, fx "
              << r.camera.fx() - mrcal.camera.fx() << " px\n";
    EXPECT_LT(worst, 1e-3) << ToString(m);
    EXPECT_NEAR(r.camera.fx(), mrcal.camera.fx(), 1e-4) << ToString(m);
    EXPECT_EQ(r.views[0].circles[1].weight, views[0].circles[1].weight);
  }
}

// Only relative weights matter: all weights × 4 leave the solution and its covariance as they
// are, the σ of a weight-1 observation becomes 4 × (the residuals are weighted where the
// uncertainty reads them). With the true relative weights that σ is the noise of a weight-1 one.
TEST(CalibrationWeights, ScaleOnlyTheUnitSigma) {
  const SyntheticBoardScene s = PointScene();
  const CalibrationResult one = Solve(CalibrationMethod::kExact, s, Observe(s, 1.0, 3), true);
  const CalibrationResult four = Solve(CalibrationMethod::kExact, s, Observe(s, 4.0, 3), true);
  ASSERT_TRUE(one.ok()) << one.message;
  ASSERT_TRUE(four.ok()) << four.message;
  ASSERT_TRUE(one.uncertainty.ok()) << one.uncertainty.message;
  ASSERT_TRUE(four.uncertainty.ok()) << four.uncertainty.message;
  EXPECT_NEAR(one.uncertainty.sigma_px, kNoisePx, 0.05 * kNoisePx);
  EXPECT_NEAR(four.uncertainty.sigma_px, 4 * one.uncertainty.sigma_px,
              1e-6 * one.uncertainty.sigma_px);
  for (size_t k = 0; k < one.camera.params().size(); ++k) {
    const double sigma = one.uncertainty.intrinsics_stddev[k];
    EXPECT_NEAR(four.camera.params()[k], one.camera.params()[k], 1e-6 * sigma) << k;
    EXPECT_NEAR(four.uncertainty.intrinsics_stddev[k], sigma, 1e-6 * sigma) << k;
  }
}

// cv::calibrateCamera cannot weight: zhang's answer does not depend on the weights, and its
// progress says that it ignored them.
TEST(CalibrationWeights, ZhangIgnoresThem) {
  const SyntheticBoardScene s = PointScene();
  const std::vector<ViewObservations> views = Observe(s, 1.0, 4);
  std::vector<std::string> progress;
  const CalibrationResult weighted = Solve(CalibrationMethod::kZhang, s, views, true, &progress);
  EXPECT_TRUE(std::any_of(progress.begin(), progress.end(), [](const std::string& l) {
    return l.find("weights are ignored") != std::string::npos;
  }));
  const CalibrationResult unit = Solve(CalibrationMethod::kZhang, s, Unweighted(views), true);
  ASSERT_TRUE(weighted.ok()) << weighted.message;
  ASSERT_TRUE(unit.ok()) << unit.message;
  // To 1e-6 σ, not bit for bit: two cv::calibrateCamera calls on bit-identical input (the start
  // is) can differ in the last digits (with ATLAS as LAPACK; no uninitialised reads, so presumably
  // where its buffers land), which its 1e-8 stopping step turns into up to ~1e-7 σ.
  ASSERT_TRUE(unit.uncertainty.ok()) << unit.uncertainty.message;
  for (size_t k = 0; k < unit.camera.params().size(); ++k) {
    EXPECT_NEAR(weighted.camera.params()[k], unit.camera.params()[k],
                1e-6 * unit.uncertainty.intrinsics_stddev[k])
        << "param " << k;
  }
  EXPECT_NEAR(weighted.uncertainty.sigma_px, unit.uncertainty.sigma_px,
              1e-6 * unit.uncertainty.sigma_px);
  EXPECT_EQ(weighted.views[0].circles[1].weight, 1.0);  // what it used
}

}  // namespace
}  // namespace circlemetry
