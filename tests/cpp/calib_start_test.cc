// The start of zhang / iterate / exact (calib/src/calibration_start.h) on mrcal's real, wide and
// strongly distorted figueroa observations, where cv::calibrateCamera alone does not converge.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <chrono>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <opencv2/calib3d.hpp>
#include <string>
#include <vector>

#include "../../calib/src/calibration_start.h"
#include "circlemetry/calib/calibrate.h"
#include "figueroa_corners.h"
#include "test_support.h"

namespace circlemetry {
namespace {

namespace fs = std::filesystem;

// The start's own homography (a normalised DLT, without cv::findHomography's refinement) is
// OpenCV's: on exact points to OpenCV's own convergence, and on noisy ones to a small fraction of
// the noise, where OpenCV's iterations refine the geometric error the DLT's algebraic one
// approximates.
TEST(PlaneHomography, IsOpenCvsHomography) {
  const Eigen::Matrix3d truth =
      (Eigen::Matrix3d() << 2100.0, 35.0, 900.0, -20.0, 2050.0, 700.0, 0.04, -0.03, 1.0).finished();
  std::vector<Eigen::Vector2d> from, exact, noisy;
  std::vector<cv::Point2d> cv_from, cv_exact, cv_noisy;
  uint64_t state = 12345;
  auto noise = [&] {  // uniform in ±0.05 px
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return 0.1 * ((state >> 11) * (1.0 / 9007199254740992.0) - 0.5);
  };
  for (int i = 0; i < 9; ++i) {
    for (int j = 0; j < 12; ++j) {
      const Eigen::Vector2d p(0.1 * j, 0.1 * i);
      const Eigen::Vector2d q = (truth * p.homogeneous()).hnormalized();
      const Eigen::Vector2d n(noise(), noise());
      from.push_back(p);
      exact.push_back(q);
      noisy.push_back(q + n);
      cv_from.emplace_back(p.x(), p.y());
      cv_exact.emplace_back(q.x(), q.y());
      cv_noisy.emplace_back(q.x() + n.x(), q.y() + n.y());
    }
  }
  auto max_transfer_px = [&](const Eigen::Matrix3d& a, const cv::Mat& b_cv) {
    Eigen::Matrix3d b;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) b(r, c) = b_cv.at<double>(r, c);
    double worst = 0;
    for (const Eigen::Vector2d& p : from) {
      worst = std::max(
          worst,
          ((a * p.homogeneous()).hnormalized() - (b * p.homogeneous()).hnormalized()).norm());
    }
    return worst;
  };
  cv::Mat truth_cv(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) truth_cv.at<double>(r, c) = truth(r, c);
  // Exact points: ours is exact; OpenCV's iterations stop 3e-5 px short of it.
  EXPECT_LT(max_transfer_px(internal::PlaneHomography(from, exact), truth_cv), 1e-9);
  EXPECT_LT(max_transfer_px(internal::PlaneHomography(from, exact),
                            cv::findHomography(cv_from, cv_exact)),
            1e-4);
  EXPECT_LT(max_transfer_px(internal::PlaneHomography(from, noisy),
                            cv::findHomography(cv_from, cv_noisy)),
            0.005);
}

// The corners with unit weights: the flat minimum below is that of the unweighted problem
// (calib_figueroa_test.cc solves the weighted one). Skips when the dataset is absent.
class CalibrationStart : public ::testing::Test {
 protected:
  void SetUp() override {
    CIRCLEMETRY_REQUIRE_DATASETS(data);
    const std::string path = FigueroaCornersPath(data);
    if (!fs::exists(path)) GTEST_SKIP() << path << " absent";
    ASSERT_TRUE(ReadFigueroa(path, FigueroaWeights::kUnit, &f)) << path;
  }
  // The views [first, first + count) as the input of Calibrate.
  std::vector<ViewObservations> Views(int first, int count) const {
    return {f.observations.begin() + first, f.observations.begin() + first + count};
  }
  FigueroaCorners f;
};

// The minimum of this problem (unit weights, flat board, opencv8), from the dataset's README and
// reproduced by our mrcal method (docs/calibration.md "mrcal's figueroa corners"):
// cv::calibrateCamera alone stops at RMS 11.96 px, fx 2298.8 after ~600 s.
constexpr double kMinimumRms = 1.3638;
constexpr double kMinimumFx = 2070.7227;
constexpr double kMinimumFy = 2075.2434;
constexpr double kMinimumCx = 3002.9229;
constexpr double kMinimumCy = 1995.9425;

TEST_F(CalibrationStart, ConvergesOnMrcalsFigueroaCorners) {
  ASSERT_EQ(f.views.size(), 186u);
  ASSERT_EQ(f.points, 18597);

  CalibrationOptions options;
  options.lens_model = LensModelId::kOpenCV8;
  options.progress = [](const std::string& line) { std::cout << line << "\n"; };
  std::vector<double> params;
  const auto t0 = std::chrono::steady_clock::now();
  const internal::StartSummary s =
      internal::SolveStart(options, f.board, f.size, {}, &params, &f.views);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(s.ok) << s.message;
  std::cout << "figueroa start: " << s.stages << " stages, " << s.iterations
            << " Ceres iterations, " << seconds << " s, rms " << s.rms_px << " px, fx " << params[0]
            << " fy " << params[1] << " cx " << params[2] << " cy " << params[3] << "\n";
  EXPECT_NEAR(s.rms_px, kMinimumRms, 0.01 * kMinimumRms);
  EXPECT_NEAR(params[0], kMinimumFx, 0.1);
  EXPECT_NEAR(params[1], kMinimumFy, 0.1);
  EXPECT_NEAR(params[2], kMinimumCx, 0.1);
  EXPECT_NEAR(params[3], kMinimumCy, 0.1);
  // Seconds where cv::calibrateCamera took ten minutes (bounded generously: the machine is shared).
  EXPECT_LT(seconds, 30.0);
}

// zhang, iterate and exact end to end on the same corners (the 1 µm "circles" have no
// eccentricity, so all three fit OpenCV's objective): each reaches the minimum within seconds —
// zhang is cv::calibrateCamera itself, seeded from the start.
TEST_F(CalibrationStart, EveryMethodReachesTheMinimumOnFigueroa) {
  for (auto m :
       {CalibrationMethod::kZhang, CalibrationMethod::kIterate, CalibrationMethod::kExact}) {
    CalibrationOptions o;
    o.method = m;
    o.lens_model = LensModelId::kOpenCV8;
    o.compute_uncertainty = false;
    const CalibrationResult r = Calibrate(o, f.board, f.observations, f.size);
    ASSERT_TRUE(r.ok()) << ToString(m) << ": " << r.message;
    std::cout << std::setprecision(10) << ToString(m) << ": rms " << r.rms_px << " px, fx "
              << r.camera.fx() << ", start " << r.start_time_s << " s of " << r.solve_time_s
              << " s\n";
    EXPECT_EQ(r.num_observations, 18597);
    EXPECT_NEAR(r.rms_px, kMinimumRms, 1e-3 * kMinimumRms) << ToString(m);
    EXPECT_NEAR(r.camera.fx(), kMinimumFx, 0.01) << ToString(m);
    EXPECT_NEAR(r.camera.fy(), kMinimumFy, 0.01) << ToString(m);
    EXPECT_NEAR(r.start_rms_px, kMinimumRms, 1e-3 * kMinimumRms) << ToString(m);
    // Issue 13 asks for under 10 s each on a quiet machine; the bound is generous because this
    // one is shared (the printed times are the measurement).
    EXPECT_LT(r.solve_time_s, 30.0) << ToString(m);
  }
}

// OpenCV alone on subsets of the same corners: from its own start (no guess, its default 30
// iterations) the first ten views stop far from the minimum that zhang, seeded from ours, reaches,
// and the result says so; fifteen later views get there. Past the view limit it is not tried,
// and the note says why.
TEST_F(CalibrationStart, UnseededOpenCvSaysWhetherItReachesZhangsMinimum) {
  CalibrationOptions o;
  o.method = CalibrationMethod::kZhang;
  o.lens_model = LensModelId::kOpenCV8;
  o.check_unseeded_opencv = true;
  for (const auto& [first, count] : std::vector<std::pair<int, int>>{{0, 10}, {100, 15}}) {
    const std::vector<ViewObservations> views = Views(first, count);
    const CalibrationResult r = Calibrate(o, f.board, views, f.size);
    ASSERT_TRUE(r.ok()) << count << " views from " << first << ": " << r.message;
    const UnseededOpenCvRun& u = r.unseeded_opencv;
    std::cout << count << " views from " << first << ": zhang rms " << r.rms_px << " px, fx "
              << r.camera.fx() << "; " << u.note << "\n";
    ASSERT_TRUE(u.run) << u.note;
    ASSERT_EQ(u.params.size(), r.camera.params().size());
    if (first == 0) {
      EXPECT_FALSE(u.reached_minimum);
      EXPECT_GT(u.rms_px, 5 * r.rms_px);  // 8.24 px against 0.94
      EXPECT_GT(std::abs(u.params[0] - r.camera.fx()), 100.0);
      EXPECT_NE(u.note.find("would not have converged"), std::string::npos) << u.note;
    } else {
      EXPECT_TRUE(u.reached_minimum) << u.note;
      EXPECT_NEAR(u.rms_px, r.rms_px, 1e-3 * r.rms_px);
    }
  }
  o.unseeded_opencv_max_views = 15;
  o.compute_uncertainty = false;
  const CalibrationResult more = Calibrate(o, f.board, Views(0, 20), f.size);
  EXPECT_FALSE(more.unseeded_opencv.run);
  EXPECT_NE(more.unseeded_opencv.note.find("not tried: 20 views"), std::string::npos)
      << more.unseeded_opencv.note;
  // Off by default: nothing runs, nothing is reported.
  o.check_unseeded_opencv = false;
  EXPECT_TRUE(Calibrate(o, f.board, Views(100, 15), f.size).unseeded_opencv.note.empty());
}

// The start's stages on few views of a strongly distorted wide lens (the first 10 and 20 of the
// same corners): the pinhole alone fits them to 60-90 px, so a stage that frees the focal lengths
// or the principal point before the distortion walks them off (fx 5 px, cx 4019 px before the
// stages began with the poses alone). Each subset reaches a minimum no OpenCV run does better on.
TEST_F(CalibrationStart, ConvergesOnFewViewsOfAWideLens) {
  for (int count : {10, 12, 20}) {
    const std::vector<ViewObservations> views = Views(0, count);
    CalibrationOptions o;
    o.method = CalibrationMethod::kZhang;
    o.lens_model = LensModelId::kOpenCV8;
    o.check_unseeded_opencv = true;
    o.compute_uncertainty = false;
    const CalibrationResult r = Calibrate(o, f.board, views, f.size);
    ASSERT_TRUE(r.ok()) << count << " views: " << r.message;
    std::cout << count << " views: start rms " << r.start_rms_px << ", zhang rms " << r.rms_px
              << " px, fx " << r.camera.fx() << "; " << r.unseeded_opencv.note << "\n";
    EXPECT_LT(r.rms_px, 1.2) << count;  // the corners fit to ~1 px, as on all 186 views
    EXPECT_NEAR(r.camera.fx(), kMinimumFx, 30.0) << count;
    EXPECT_NEAR(r.start_rms_px, r.rms_px, 1e-3 * r.rms_px) << count;
    EXPECT_LE(r.rms_px, r.unseeded_opencv.rms_px * (1 + 1e-6)) << count;
  }
}

}  // namespace
}  // namespace circlemetry
