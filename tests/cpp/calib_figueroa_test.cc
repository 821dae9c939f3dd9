// mrcal's published figueroa solution (issue 14's acceptance): on mrcal's own cam0 corners with
// mrgingham's weights, the board warp on and mrcal's regularisation, our mrcal method poses the
// problem mrcal solved and lands on its published intrinsics; our own warp model (iterate and
// exact on the points, no regularisation) finds the same sag. docs/calibration.md "mrcal's
// figueroa corners".
//
// The problem mrcal solved is the one its cameramodel's optimization_inputs record: OPENCV8, every
// parameter and the calobject_warp optimised, do_apply_regularization on, the corners it rejected
// as outliers marked (weight < 0: 3 of 18 600, left out here). mrcal 2.2 re-solving those inputs
// stays at the published solution only with its outlier rejection off (on, it rejects ~320 more
// corners and moves fx by 1.3 px), so the outlier rejection is off here.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "circlemetry/calib/calibrate.h"
#include "figueroa_corners.h"
#include "test_support.h"

namespace circlemetry {
namespace {

namespace fs = std::filesystem;

// mrcal's published solution (its opencv8-0.cameramodel), intrinsics in OPENCV8 order and the
// calobject_warp converted from m to mm.
const std::vector<double> kPublished = {
    2073.872915480,     2077.452266760,     3004.686822792,     1997.377252964,
    4.791613797453e-01, 2.668249140048e-02, 4.398264386998e-05, -1.180073913114e-05,
    8.959722542481e-05, 7.666912469266e-01, 9.633561231284e-02, 1.407513313409e-03};
const Eigen::Vector2d kPublishedWarpMm(-1.039825868309, 0.524929334473);

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

TEST(FigueroaWeighted, MrcalMethodReproducesMrcalsPublishedSolution) {
  CIRCLEMETRY_REQUIRE_DATASETS(data);
  const std::string path = FigueroaCornersPath(data);
  if (!fs::exists(path)) GTEST_SKIP() << path << " absent";
  FigueroaCorners f;
  ASSERT_TRUE(ReadFigueroa(path, FigueroaWeights::kMrgingham, &f)) << path;
  ASSERT_EQ(f.points, 18597);
  int weighted = 0;
  for (const auto& v : f.views) {
    for (double w : v.weights) weighted += w != 1.0;
  }
  ASSERT_EQ(weighted, 2857);  // 2788 at 0.5, 64 at 0.25, 5 at 0.125

  CalibrationOptions o;
  o.method = CalibrationMethod::kMrcal;
  o.lens_model = LensModelId::kOpenCV8;
  o.estimate_board_warp = true;
  o.mrcal_regularization = true;
  o.mrcal_outlier_rejection = false;
  o.compute_uncertainty = false;
  // Unseeded: the method's own pinhole seed (initCameraMatrix2D, solvePnP poses), then its three
  // stages (core and poses, then all, then all and the warp), each with the regularisation.
  const auto t0 = std::chrono::steady_clock::now();
  const CalibrationResult r = Calibrate(o, f.board, f.observations, f.size);
  const double seconds = Seconds(t0);
  ASSERT_TRUE(r.ok()) << r.message;
  ASSERT_TRUE(r.board_warp_estimated);
  const std::vector<double>& p = r.camera.params();
  std::cout.precision(10);
  std::cout << "mrcal, weighted, warp, regularised: fx " << p[0] << " fy " << p[1] << " cx " << p[2]
            << " cy " << p[3] << " warp " << r.board_warp_mm.x() << " / " << r.board_warp_mm.y()
            << " mm, rms " << r.rms_px << " px, " << seconds << " s\n";
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(p[k], kPublished[k], 0.01) << k;
  // The distortion too, to ~1e-6 of each coefficient (measured).
  for (size_t k = 4; k < p.size(); ++k) {
    EXPECT_NEAR(p[k], kPublished[k], 1e-5 * std::abs(kPublished[k])) << k;
  }
  for (int a = 0; a < 2; ++a) EXPECT_NEAR(r.board_warp_mm(a), kPublishedWarpMm(a), 1e-4) << a;
  EXPECT_LT(seconds, 30.0);  // ~3 s; bounded generously, the machine is shared
}

TEST(FigueroaWeighted, OurWarpModelAgreesWithMrcalsSag) {
  CIRCLEMETRY_REQUIRE_DATASETS(data);
  const std::string path = FigueroaCornersPath(data);
  if (!fs::exists(path)) GTEST_SKIP() << path << " absent";
  FigueroaCorners f;
  ASSERT_TRUE(ReadFigueroa(path, FigueroaWeights::kMrgingham, &f)) << path;
  for (auto m : {CalibrationMethod::kIterate, CalibrationMethod::kExact}) {
    CalibrationOptions o;
    o.method = m;
    o.lens_model = LensModelId::kOpenCV8;
    o.estimate_board_warp = true;
    o.compute_uncertainty = false;
    const auto t0 = std::chrono::steady_clock::now();
    const CalibrationResult r = Calibrate(o, f.board, f.observations, f.size);
    const double seconds = Seconds(t0);
    ASSERT_TRUE(r.ok()) << ToString(m) << ": " << r.message;
    const std::vector<double>& p = r.camera.params();
    std::cout.precision(10);
    std::cout << ToString(m) << ", weighted, warp: fx " << p[0] << " fy " << p[1] << " cx " << p[2]
              << " cy " << p[3] << " warp " << r.board_warp_mm.x() << " / " << r.board_warp_mm.y()
              << " mm, rms " << r.rms_px << " px, " << seconds << " s\n";
    // Acceptance: within 5 % of mrcal's sag (it is within 1e-5 of it: 3e-6 mm).
    for (int a = 0; a < 2; ++a) {
      EXPECT_NEAR(r.board_warp_mm(a), kPublishedWarpMm(a), 0.05 * std::abs(kPublishedWarpMm(a)))
          << ToString(m) << " " << a;
      EXPECT_NEAR(r.board_warp_mm(a), kPublishedWarpMm(a), 1e-4) << ToString(m) << " " << a;
    }
    // Without mrcal's regularisation the weighted minimum has fx, fy 0.0135 px above mrcal's
    // (mrcal itself, regularisation off, lands there too): the one term our own solvers leave out.
    EXPECT_NEAR(p[0], kPublished[0] + 0.0135, 0.001) << ToString(m);
    EXPECT_NEAR(p[1], kPublished[1] + 0.0134, 0.001) << ToString(m);
    EXPECT_NEAR(p[2], kPublished[2], 0.01) << ToString(m);
    EXPECT_NEAR(p[3], kPublished[3], 0.01) << ToString(m);
    EXPECT_LT(seconds, 30.0) << ToString(m);
  }
}

}  // namespace
}  // namespace circlemetry
