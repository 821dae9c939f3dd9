// Calibration methods on exact synthetic observations (1/4-scale paper camera, 20 views up to 50°).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <array>
#include <cfloat>
#include <cmath>
#include <functional>
#include <iostream>
#include <opencv2/calib3d.hpp>
#include <random>
#include <sstream>
#include <string>

#include "circlemetry/calib/calibrate.h"
#include "circlemetry/calib/calibration_report.h"
#include "circlemetry/calib/circle_image.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/synth/board_scene.h"
#include "circlemetry/synth/presets.h"

namespace circlemetry {
namespace {

BoardSpec TestBoard() {
  BoardSpec b;
  b.rows = 9;
  b.cols = 12;
  b.spacing_mm = 12.0;
  b.diameter_mm = 6.0;
  return b;
}

enum class Measure { kImageCenter, kProjectedCenter };

struct Scene {
  Camera camera;
  BoardSpec board;
  std::vector<synth::RigidPose> poses;
};

Scene MakeScene(synth::CameraPreset preset, int views, uint64_t seed, double max_tilt = 50.0) {
  Scene s;
  s.camera = synth::PresetCamera(preset);
  s.board = TestBoard();
  synth::BoardPoseSamplingOptions o;
  o.min_tilt_deg = 10.0;
  o.max_tilt_deg = max_tilt;
  s.poses = synth::SampleBoardPoses(s.camera, s.board, views, seed, o);
  return s;
}

std::vector<ViewObservations> Observe(const Scene& s, Measure what, double noise_px = 0.0,
                                      uint64_t seed = 1) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<ViewObservations> views;
  for (size_t v = 0; v < s.poses.size(); ++v) {
    ViewObservations obs;
    obs.source = "view" + std::to_string(v);
    obs.image_width = s.camera.width();
    obs.image_height = s.camera.height();
    const auto centers = s.board.CircleCenters();
    for (int i = 0; i < s.board.NumCircles(); ++i) {
      const Circle3d c = CircleOnPlane(s.poses[v].R, s.poses[v].t, centers[i], s.board.radius_mm());
      CircleObservation co;
      co.index = i;
      co.center_px = what == Measure::kImageCenter ? DistortedImageCenter(s.camera, c, 256)
                                                   : ProjectedCircleCenter(s.camera, c);
      co.center_px += noise_px * Eigen::Vector2d(noise(rng), noise(rng));
      obs.circles.push_back(co);
    }
    views.push_back(obs);
  }
  return views;
}

CalibrationResult RunMethod(CalibrationMethod m, const Scene& s,
                            const std::vector<ViewObservations>& v, bool uncertainty = false) {
  CalibrationOptions o;
  o.method = m;
  o.compute_uncertainty = uncertainty;
  return Calibrate(o, s.board, v, {s.camera.width(), s.camera.height()});
}

double MaxCoreError(const Camera& a, const Camera& truth) {
  double e = 0.0;
  for (int k = 0; k < 4; ++k) e = std::max(e, std::abs(a.params()[k] - truth.params()[k]));
  return e;
}

// The 1/4-scale camera: 0.005 px at full scale is 0.00125 px here.
constexpr double kCoreTolerance = 0.005 / 4;

TEST(CalibrateTest, BoundarySamplesConverge) {
  const Scene s = MakeScene(synth::CameraPreset::kPaperSevereQuarter, 3, 7);
  double worst = 0.0;
  for (const auto& pose : s.poses) {
    for (const auto& X : s.board.CircleCenters()) {
      const Circle3d c = CircleOnPlane(pose.R, pose.t, X, s.board.radius_mm());
      worst = std::max(
          worst,
          (DistortedImageCenter(s.camera, c, 16) - DistortedImageCenter(s.camera, c, 1024)).norm());
    }
  }
  EXPECT_LT(worst, 1e-8);  // justifies CalibrationOptions::samples_per_circle = 16
}

TEST(CalibrateTest, IterateAndExactRemoveTheBiasZhangKeeps) {
  const Scene s = MakeScene(synth::CameraPreset::kPaperMildQuarter, 20, 11);
  const auto views = Observe(s, Measure::kImageCenter);
  const CalibrationResult zhang = RunMethod(CalibrationMethod::kZhang, s, views);
  const CalibrationResult iterate = RunMethod(CalibrationMethod::kIterate, s, views);
  const CalibrationResult exact = RunMethod(CalibrationMethod::kExact, s, views);
  ASSERT_TRUE(zhang.ok()) << zhang.message;
  ASSERT_TRUE(iterate.ok()) << iterate.message;
  ASSERT_TRUE(exact.ok()) << exact.message;

  const double e_zhang = MaxCoreError(zhang.camera, s.camera);
  const double e_iterate = MaxCoreError(iterate.camera, s.camera);
  const double e_exact = MaxCoreError(exact.camera, s.camera);
  EXPECT_LT(e_iterate, kCoreTolerance);
  EXPECT_LT(e_exact, kCoreTolerance);
  EXPECT_NEAR(iterate.camera.params()[4], s.camera.params()[4], 1e-5);  // k1
  EXPECT_NEAR(exact.camera.params()[4], s.camera.params()[4], 1e-5);
  EXPECT_GT(e_zhang, 10 * std::max({e_iterate, e_exact, 1e-4}));  // Zhang's bias is real
  EXPECT_GT(std::abs(zhang.camera.fx() - s.camera.fx()), 0.02);
  for (int k = 0; k < 4; ++k) {
    EXPECT_NEAR(iterate.camera.params()[k], exact.camera.params()[k], 5e-4) << k;
  }
  // Noise-free, correctly modelled: the residuals vanish; Zhang's do not.
  EXPECT_LT(exact.rms_px, 1e-4);
  EXPECT_LT(iterate.rms_px, 1e-4);
  EXPECT_GT(zhang.rms_px, 10 * exact.rms_px);
  // The loop converged in a few iterations, with a history that says so.
  ASSERT_GE(iterate.history.size(), 3u);
  EXPECT_LT(iterate.history.size(), 8u);
  EXPECT_LT(iterate.history.back().max_offset_change_px, 1e-4);
  EXPECT_GT(iterate.history[1].mean_offset_px, 0.01);  // the eccentricity it removed
  EXPECT_EQ(exact.views_used(), 20);
  EXPECT_EQ(exact.num_observations, 20 * 108);
}

TEST(CalibrateTest, SeverePresetToo) {
  const Scene s = MakeScene(synth::CameraPreset::kPaperSevereQuarter, 20, 5);
  const auto views = Observe(s, Measure::kImageCenter);
  const CalibrationResult exact = RunMethod(CalibrationMethod::kExact, s, views);
  ASSERT_TRUE(exact.ok()) << exact.message;
  EXPECT_LT(MaxCoreError(exact.camera, s.camera), kCoreTolerance);
  EXPECT_NEAR(exact.camera.params()[4], s.camera.params()[4], 1e-4);
}

TEST(CalibrateTest, MrcalAndZhangRecoverTruthFromProjectedCentres) {
  const Scene s = MakeScene(synth::CameraPreset::kPaperMildQuarter, 20, 3);
  const auto views = Observe(s, Measure::kProjectedCenter);
  const CalibrationResult mrcal = RunMethod(CalibrationMethod::kMrcal, s, views);
  ASSERT_TRUE(mrcal.ok()) << mrcal.message;
  EXPECT_LT(MaxCoreError(mrcal.camera, s.camera), kCoreTolerance);
  EXPECT_NEAR(mrcal.camera.params()[4], s.camera.params()[4], 1e-5);
  EXPECT_LT(mrcal.rms_px, 1e-5);
  // On the true centres even Zhang is right (up to OpenCV's float32 inputs).
  const CalibrationResult zhang = RunMethod(CalibrationMethod::kZhang, s, views);
  EXPECT_LT(MaxCoreError(zhang.camera, s.camera), 4 * kCoreTolerance);
}

TEST(CalibrateTest, CovarianceMatchesMonteCarloSpread) {
  const Scene s = MakeScene(synth::CameraPreset::kPaperMildQuarter, 20, 21);
  const double noise = 0.05;
  const int trials = 8;
  std::vector<double> z2(4, 0.0);
  std::vector<double> sigma_ratio;
  for (int t = 0; t < trials; ++t) {
    const auto views = Observe(s, Measure::kImageCenter, noise, 100 + t);
    const CalibrationResult r = RunMethod(CalibrationMethod::kExact, s, views, true);
    ASSERT_TRUE(r.ok()) << r.message;
    ASSERT_TRUE(r.uncertainty.ok()) << r.uncertainty.message;
    sigma_ratio.push_back(r.uncertainty.sigma_px / noise);
    for (int k = 0; k < 4; ++k) {
      const double z =
          (r.camera.params()[k] - s.camera.params()[k]) / r.uncertainty.intrinsics_stddev[k];
      z2[k] += z * z;
    }
    ASSERT_EQ(r.uncertainty.projection.size(), 5u);
    EXPECT_GT(r.uncertainty.projection[0].worst_direction_stddev_px, 0.0);
  }
  for (double ratio : sigma_ratio) EXPECT_NEAR(ratio, 1.0, 0.1);
  // Normalised errors (err / reported σ) pooled over fx, fy, cx, cy: their RMS should be 1.
  double pooled = 0.0;
  for (double v : z2) pooled += v;
  const double rms_z = std::sqrt(pooled / (4 * trials));
  EXPECT_GT(rms_z, 1.0 / 1.5);
  EXPECT_LT(rms_z, 1.5);
}

TEST(CalibrateTest, OffsetJacobianMovesTheNoisySolutionNegligibly) {
  const Scene s = MakeScene(synth::CameraPreset::kPaperMildQuarter, 20, 17);
  const auto views = Observe(s, Measure::kImageCenter, 0.05, 9);
  CalibrationOptions o;
  o.method = CalibrationMethod::kExact;
  const Eigen::Vector2i size(s.camera.width(), s.camera.height());
  const CalibrationResult plain = Calibrate(o, s.board, views, size);
  o.offset_jacobian = true;
  const CalibrationResult full = Calibrate(o, s.board, views, size);
  ASSERT_TRUE(plain.ok() && full.ok()) << plain.message << full.message;
  for (int k = 0; k < 4; ++k) {
    const double sigma = full.uncertainty.intrinsics_stddev[k];
    EXPECT_LT(std::abs(plain.camera.params()[k] - full.camera.params()[k]), 0.02 * sigma) << k;
    EXPECT_NEAR(plain.uncertainty.intrinsics_stddev[k], sigma, 0.02 * sigma) << k;
  }
}

// Ceres solves on one thread and the exact model's centres are computed one circle per slot, so
// the methods that only use our solvers give the same bits on any thread count (Ceres' own
// threads summed in arbitrary order: reruns differed in the 11th digit and in iteration counts).
TEST(CalibrateTest, SameBitsOnAnyThreadCount) {
  const Scene s = MakeScene(synth::CameraPreset::kPaperMildQuarter, 12, 23);
  const auto views = Observe(s, Measure::kImageCenter, 0.05, 4);
  const Eigen::Vector2i size(s.camera.width(), s.camera.height());
  for (CalibrationMethod m : {CalibrationMethod::kIterate, CalibrationMethod::kExact}) {
    std::vector<CalibrationResult> runs;
    for (int threads : {1, 2, 3, 2}) {
      CalibrationOptions o;
      o.method = m;
      o.num_threads = threads;
      runs.push_back(Calibrate(o, s.board, views, size));
      ASSERT_TRUE(runs.back().ok()) << runs.back().message;
    }
    for (size_t r = 1; r < runs.size(); ++r) {
      EXPECT_EQ(runs[r].camera.params(), runs[0].camera.params()) << ToString(m) << " run " << r;
      EXPECT_EQ(runs[r].start_params, runs[0].start_params) << ToString(m) << " run " << r;
      EXPECT_EQ(runs[r].rms_px, runs[0].rms_px) << ToString(m) << " run " << r;
      EXPECT_EQ(runs[r].solver_iterations, runs[0].solver_iterations) << ToString(m);
      EXPECT_EQ(runs[r].uncertainty.intrinsics_stddev, runs[0].uncertainty.intrinsics_stddev)
          << ToString(m);
    }
  }
}

TEST(CalibrateTest, FixedGroupsStayFixed) {
  const Scene s = MakeScene(synth::CameraPreset::kPaperMildQuarter, 12, 4);
  const auto views = Observe(s, Measure::kImageCenter);
  CalibrationOptions o;
  o.method = CalibrationMethod::kExact;
  o.fixed_groups = {ParamGroup::kPrincipalPoint};
  o.initial_params = s.camera.params();
  o.initial_params->at(2) += 0.5;  // a deliberately wrong, held principal point
  const CalibrationResult r = Calibrate(o, s.board, views, {s.camera.width(), s.camera.height()});
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_DOUBLE_EQ(r.camera.cx(), s.camera.cx() + 0.5);
  EXPECT_DOUBLE_EQ(r.camera.cy(), s.camera.cy());
  EXPECT_EQ(r.uncertainty.intrinsics_stddev[2], 0.0);
  EXPECT_GT(r.uncertainty.intrinsics_stddev[0], 0.0);
}

// cv::calibrateCamera from its own closed form, 100 iterations, float32 inputs: the start every
// method had before it got its own (calibration_start.cc). *rms: OpenCV's RMS there.
std::vector<double> OldZhangStart(const Scene& s, const std::vector<ViewObservations>& views,
                                  double* rms) {
  std::vector<std::vector<cv::Point3f>> object;
  std::vector<std::vector<cv::Point2f>> image;
  for (const ViewObservations& v : views) {
    object.emplace_back();
    image.emplace_back();
    for (const CircleObservation& c : v.circles) {
      const Eigen::Vector3d X =
          s.board.CircleCenter(c.index / s.board.cols, c.index % s.board.cols);
      object.back().emplace_back(static_cast<float>(X.x()), static_cast<float>(X.y()), 0.0f);
      image.back().emplace_back(static_cast<float>(c.center_px.x()),
                                static_cast<float>(c.center_px.y()));
    }
  }
  cv::Mat K, dist;
  std::vector<cv::Mat> rvecs, tvecs;
  *rms = cv::calibrateCamera(
      object, image, cv::Size(s.camera.width(), s.camera.height()), K, dist, rvecs, tvecs, 0,
      cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, DBL_EPSILON));
  std::vector<double> p = {K.at<double>(0, 0), K.at<double>(1, 1), K.at<double>(0, 2),
                           K.at<double>(1, 2)};
  for (int k = 0; k < 5; ++k) p.push_back(dist.at<double>(0, k));
  return p;
}

// The start (closed form + staged bundle) replaced the old cv::calibrateCamera start. On these
// renders both must be the same minimum of OpenCV's objective, and every method must end where it
// ended from the old start: the final parameters below were printed by the code before the change
// (same scenes; %.15g). Final tolerances: 1e-5 px on fx..cy, 1e-7 on k1..p2; k3 is weakly
// determined at these fields of view (it moved by 2e-7 between iterate and exact before), so 1e-5.
// zhang is held to the objective's value instead (see kZhangFinal).
TEST(CalibrateTest, StartMatchesTheOldZhangStart) {
  struct Case {
    synth::CameraPreset preset;
    uint64_t seed;
    std::vector<double> zhang, iterate, exact;  // final params from the old start
  };
  const std::vector<Case> cases = {
      {synth::CameraPreset::kPaperMildQuarter,
       11,
       {6972.4210605541, 6972.4209778103, 1167.12419832242, 880.122675723607, -0.0899861540270696,
        0.0693553794402616, -0.000500023101171256, -0.000499968650343242, 0.0632005419218792},
       {6972.50000021959, 6972.50000020718, 1167.12500145613, 880.125000534331, -0.0899999993364786,
        0.0699999741371273, -0.000499999978968006, -0.000499999943212041, 0.0450007188113767},
       {6972.50000027216, 6972.50000025778, 1167.12500145613, 880.125000534224, -0.0899999997138437,
        0.0699999766199719, -0.000499999980233899, -0.000499999943456385, 0.045000544185403}},
      {synth::CameraPreset::kPaperSevereQuarter,
       5,
       {6972.49402752098, 6972.4943915474, 1167.11610990904, 880.128867900659, -0.349984287954432,
        0.319914488097513, -0.00199998970972716, -0.00200021870900047, 0.900519636893943},
       {6972.50000068497, 6972.50000065891, 1167.12499775364, 880.12500042833, -0.349999999839246,
        0.319999992837791, -0.0019999999993977, -0.0019999999992338, 0.900000100158148},
       {6972.50000068533, 6972.50000065915, 1167.12499775364, 880.125000428337, -0.349999999849166,
        0.319999992778282, -0.00199999999940034, -0.00199999999923183, 0.900000102356068}},
  };
  // Tolerances on fx..cy (px), k1..p2, k3.
  using Tolerances = std::array<double, 3>;
  const Tolerances kFinal = {1e-5, 1e-7, 1e-5};
  // zhang is cv::calibrateCamera from the start, stopped when a step changes OpenCV's parameters
  // by less than 1e-8 of their norm (calibrate.cc; the old start ran all 100 iterations). These
  // noise-free renders leave residuals of 3e-5 px, an objective so flat that OpenCV's last
  // iterations still crawl along it: it stops up to 1.4e-3 px (cx, severe lens) from where 100
  // iterations ended, at an RMS no higher (checked below). Against Zhang's bias here (−0.25
  // to −0.85 px in fx) that is nothing; on real, noisy data the objective is not flat (mrcal's
  // figueroa views: 6e-6 px from the 100-iteration end, calib_start_test.cc).
  const Tolerances kZhangFinal = {2e-3, 1e-5, 1e-4};
  auto expect_params = [](const std::vector<double>& got, const std::vector<double>& want,
                          const Tolerances& tol, const std::string& what) {
    ASSERT_EQ(got.size(), want.size()) << what;
    for (size_t k = 0; k < got.size(); ++k) {
      const double tolerance = k < 4 ? tol[0] : k < 8 ? tol[1] : tol[2];
      EXPECT_NEAR(got[k], want[k], tolerance) << what << " param " << k;
    }
  };
  for (const Case& c : cases) {
    const Scene s = MakeScene(c.preset, 20, c.seed);
    const auto views = Observe(s, Measure::kImageCenter);
    const std::string name = "seed " + std::to_string(c.seed);
    // OpenCV rounds its inputs to float32, which at residuals of 3e-5 px moves its minimum by
    // ~1e-3 px in the principal point: the start and the old start are compared on inputs that
    // are float32 already, so both solve the same problem.
    std::vector<ViewObservations> views32 = views;
    for (auto& v : views32) {
      for (auto& c : v.circles) c.center_px = c.center_px.cast<float>().cast<double>();
    }
    const CalibrationResult zhang32 = RunMethod(CalibrationMethod::kZhang, s, views32);
    ASSERT_TRUE(zhang32.ok()) << zhang32.message;
    double old_rms = 0.0;
    const std::vector<double> old_start = OldZhangStart(s, views32, &old_rms);
    // The objective is so flat here (residuals ~5e-5 px) that OpenCV's solver stops ~3e-4 px from
    // the start in fx with a slightly higher RMS: the start is the better minimum of the two, and
    // zhang, seeded there, ends where OpenCV alone ended (to kZhangFinal).
    EXPECT_LE(zhang32.start_rms_px, zhang32.rms_px * (1 + 1e-9)) << name;
    expect_params(zhang32.start_params, old_start, {1e-3, 2e-4, 5e-3},
                  name + " start vs old start");
    expect_params(zhang32.camera.params(), old_start, kZhangFinal, name + " zhang vs old start");
    // In double precision (ours) it is no higher than where OpenCV's 100 iterations ended.
    EXPECT_LE(zhang32.rms_px, old_rms) << name;
    const CalibrationResult exact = RunMethod(CalibrationMethod::kExact, s, views);
    ASSERT_TRUE(exact.ok()) << exact.message;
    EXPECT_GT(exact.start_time_s, 0.0);
    EXPECT_LT(exact.start_time_s, exact.solve_time_s);
    expect_params(exact.camera.params(), c.exact, kFinal, name + " exact");
    const CalibrationResult iterate = RunMethod(CalibrationMethod::kIterate, s, views);
    ASSERT_TRUE(iterate.ok()) << iterate.message;
    expect_params(iterate.camera.params(), c.iterate, kFinal, name + " iterate");
    ASSERT_FALSE(iterate.history.empty());
    EXPECT_EQ(iterate.history[0].params, iterate.start_params);
    const CalibrationResult zhang = RunMethod(CalibrationMethod::kZhang, s, views);
    ASSERT_TRUE(zhang.ok()) << zhang.message;
    expect_params(zhang.camera.params(), c.zhang, kZhangFinal, name + " zhang");
  }
}

void ExpectInputError(const std::function<void()>& f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "expected InputError containing '" << needle << "'";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(CalibrateTest, BadInputIsRejectedWithAReason) {
  const Scene s = MakeScene(synth::CameraPreset::kPaperMildQuarter, 6, 9);
  const auto views = Observe(s, Measure::kProjectedCenter);
  const Eigen::Vector2i size(s.camera.width(), s.camera.height());
  CalibrationOptions o;
  o.method = CalibrationMethod::kZhang;

  ExpectInputError(
      [&] {
        Calibrate(o, s.board, {views[0], views[1]}, size);
      },
      "too few usable views");

  auto sparse = views;
  for (size_t v = 2; v < sparse.size(); ++v) sparse[v].circles.resize(5);
  ExpectInputError([&] { Calibrate(o, s.board, sparse, size); }, "'view2': only 5 circles");

  auto resized = views;
  resized[3].image_width += 2;
  ExpectInputError([&] { Calibrate(o, s.board, resized, size); }, "view 'view3': image is");

  BoardSpec smaller = s.board;
  smaller.rows = 6;
  ExpectInputError([&] { Calibrate(o, smaller, views, size); }, "does the board spec match");

  // All boards parallel (same rotation, shifted): K is not determined.
  Scene parallel = s;
  for (auto& p : parallel.poses) p.R = s.poses[0].R;
  for (size_t v = 0; v < parallel.poses.size(); ++v) {
    parallel.poses[v].t += Eigen::Vector3d(3.0 * v - 8.0, 2.0 * v - 5.0, 20.0 * v);
  }
  ExpectInputError(
      [&] { Calibrate(o, s.board, Observe(parallel, Measure::kProjectedCenter), size); },
      "degenerate views");

  EXPECT_THROW(CalibrationMethodFromString("bogus"), InputError);
}

// Every option no calibration can use is refused up front, naming the field, before any work.
TEST(CalibrateTest, OptionsValidateNamesTheField) {
  auto expect = [](const std::function<void(CalibrationOptions&)>& set, const std::string& what) {
    CalibrationOptions o;
    set(o);
    ExpectInputError([&] { o.Validate(); }, "calibration options: " + what);
  };
  EXPECT_NO_THROW(CalibrationOptions().Validate());
  expect([](CalibrationOptions& o) { o.samples_per_circle = 4; }, "samples_per_circle");
  expect([](CalibrationOptions& o) { o.num_threads = -1; }, "num_threads");
  expect([](CalibrationOptions& o) { o.max_iterations = 0; }, "max_iterations");
  expect([](CalibrationOptions& o) { o.tolerance_px = std::nan(""); }, "tolerance_px");
  expect([](CalibrationOptions& o) { o.tolerance_px = 0; }, "tolerance_px");
  expect([](CalibrationOptions& o) { o.min_circles_per_view = 3; }, "min_circles_per_view");
  expect([](CalibrationOptions& o) { o.min_views = 0; }, "min_views");
  expect([](CalibrationOptions& o) { o.min_pose_diversity = -1; }, "min_pose_diversity");
  expect(
      [](CalibrationOptions& o) {
        o.initial_params = std::vector<double>{1, 2, 3};
      },
      "initial_params has 3 values, lens model opencv5 needs 9");
  expect(
      [](CalibrationOptions& o) {
        o.initial_params = std::vector<double>(9, 1.0);
        (*o.initial_params)[5] = INFINITY;
      },
      "initial_params holds a value that is not finite");
  expect([](CalibrationOptions& o) { o.fixed_groups = {ParamGroup::kFocal}; },
         "a fixed focal length needs initial_params");
}

TEST(CalibrateTest, NonParallelViewsPassTheDegeneracyGuardWithNoise) {
  const Scene s = MakeScene(synth::CameraPreset::kPaperMildQuarter, 4, 13, 30.0);
  const auto views = Observe(s, Measure::kProjectedCenter, 0.2, 3);
  CalibrationOptions o;
  o.method = CalibrationMethod::kZhang;
  o.compute_uncertainty = false;
  EXPECT_NO_THROW(Calibrate(o, s.board, views, {s.camera.width(), s.camera.height()}));
}

// A method that could not run (mrcal on a hexagonal board, too few views for it, …) is "n/a" in
// every row of the side-by-side table, its RMS and RMS difference included: never a 0 that reads
// like a perfect fit.
TEST(CalibrationReport, FailedMethodIsNotApplicableInEveryRow) {
  const Scene s = MakeScene(synth::CameraPreset::kPaperMildQuarter, 6, 3);
  const CalibrationResult ours =
      RunMethod(CalibrationMethod::kIterate, s, Observe(s, Measure::kImageCenter, 0.01));
  ASSERT_TRUE(ours.ok()) << ours.message;
  CalibrationResult failed;
  failed.method = CalibrationMethod::kMrcal;
  failed.status = CalibrationStatus::kFailed;
  failed.message = "mrcal: cannot";
  const std::string table = FormatCalibrationComparison({ours, failed});
  std::istringstream lines(table);
  std::string line;
  int rows = 0;
  while (std::getline(lines, line)) {
    if (line.rfind("fx", 0) != 0 && line.rfind("rms_px", 0) != 0) continue;
    ++rows;
    // ours: value; mrcal: value "n/a", its difference "n/a".
    size_t count = 0;
    for (size_t at = line.find("n/a"); at != std::string::npos; at = line.find("n/a", at + 1))
      ++count;
    EXPECT_EQ(count, 2u) << line;
  }
  EXPECT_EQ(rows, 2) << table;
}

}  // namespace
}  // namespace circlemetry
