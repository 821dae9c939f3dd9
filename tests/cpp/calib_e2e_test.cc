// End to end: the synthetic generator's renders through the detector into the calibration methods,
// against the generator's exact truth; and every method on the real circle-grid sets.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "circlemetry/calib/calibrate.h"
#include "circlemetry/calib/circle_edge_refiner.h"
#include "circlemetry/calib/circle_grid_detector.h"
#include "circlemetry/synth/board_scene.h"
#include "circlemetry/synth/imaging.h"
#include "circlemetry/synth/presets.h"
#include "circlemetry/synth/raster.h"
#include "real_set_calibration.h"
#include "test_support.h"

namespace circlemetry {
namespace {

// bench/table2's board at ¼ scale: 7 × 9 circles of 10 mm at 20 mm, filling ~¾ of the frame, so the
// eccentricity (up to ~0.2 px here) gives Zhang a clear fx bias.
BoardSpec Table2Board() {
  BoardSpec b;
  b.rows = 7;
  b.cols = 9;
  b.spacing_mm = 20.0;
  b.diameter_mm = 10.0;
  return b;
}

// Ten noise-free views of the ¼-scale paper camera (mild distortion) at 10-50° tilt, rendered with
// synth_board's defaults (σ = 0.7 px blur, 8 bit) and detected once for all tests of the suite.
class EndToEndQuarterScale : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    camera_ = new Camera(synth::PresetCamera(synth::CameraPreset::kPaperMildQuarter));
    synth::BoardPoseSamplingOptions po;
    po.min_tilt_deg = 10.0;
    po.max_tilt_deg = 50.0;
    po.fill = 0.75;
    const auto poses = synth::SampleBoardPoses(*camera_, Table2Board(), 10, 1, po);
    views_ = new std::vector<ViewObservations>;
    truths_ = new std::vector<synth::BoardViewTruth>;
    for (size_t v = 0; v < poses.size(); ++v) {
      const synth::BoardView view =
          synth::RenderBoardView(*camera_, Table2Board(), poses[v], {}, static_cast<int>(v));
      const DetectionResult r =
          DetectCircleGrid(view.image, Table2Board(), {}, "view" + std::to_string(v));
      ASSERT_TRUE(r.ok()) << r.message;
      views_->push_back(r.observations);
      truths_->push_back(view.truth);
    }
  }
  static void TearDownTestSuite() {
    delete camera_;
    delete views_;
    delete truths_;
  }
  static Camera* camera_;
  static std::vector<ViewObservations>* views_;
  static std::vector<synth::BoardViewTruth>* truths_;
};
Camera* EndToEndQuarterScale::camera_ = nullptr;
std::vector<ViewObservations>* EndToEndQuarterScale::views_ = nullptr;
std::vector<synth::BoardViewTruth>* EndToEndQuarterScale::truths_ = nullptr;

// The detector's centre vs the generator's (HyperLS of the distorted image's dense boundary), per
// circle: no mean offset in any view and no share of the eccentricity δ = ellipse centre − image of
// the true centre (which would bias every calibration exactly like Zhang's), no radial pattern.
TEST_F(EndToEndQuarterScale, DetectorCentresHaveNoSystematicErrorAgainstTruth) {
  ASSERT_EQ(views_->size(), 10u);
  double sum_sq = 0, err_dot_delta = 0, delta_sq = 0, radial = 0;
  int n = 0;
  for (size_t v = 0; v < views_->size(); ++v) {
    const auto& truth = (*truths_)[v];
    Eigen::Vector2d mean(0, 0), middle(0, 0);
    for (const auto& c : (*views_)[v].circles) middle += truth.ellipse_centers_px[c.index];
    middle /= (*views_)[v].circles.size();
    for (const auto& c : (*views_)[v].circles) {
      const Eigen::Vector2d e = c.center_px - truth.ellipse_centers_px[c.index];
      const Eigen::Vector2d delta = truth.ellipse_centers_px[c.index] - truth.centers_px[c.index];
      const Eigen::Vector2d out = truth.ellipse_centers_px[c.index] - middle;
      mean += e;
      sum_sq += e.squaredNorm();
      err_dot_delta += e.dot(delta);
      delta_sq += delta.squaredNorm();
      if (out.norm() > 1.0) radial += e.dot(out.normalized());
      ++n;
    }
    mean /= (*views_)[v].circles.size();
    EXPECT_LT(mean.norm(), 0.002) << "view " << v;
  }
  const double rms = std::sqrt(sum_sq / n);
  EXPECT_LT(rms, 0.0015);  // measured 0.0007 px: 8-bit quantisation of the noise-free render
  EXPECT_GT(std::sqrt(delta_sq / n), 0.05);             // the eccentricity the test is sensitive to
  EXPECT_LT(std::abs(err_dot_delta / delta_sq), 0.01);  // measured -0.0002 (δ RMS 0.09 px)
  EXPECT_LT(std::abs(radial / n), 0.0003);              // mean outward component, measured 7e-6
}

// The bias-aware methods remove Zhang's eccentricity bias end to end: fx and fy within ¼ of
// Zhang's fx error on the same detections, and within 3 σ of their own reported uncertainty.
TEST_F(EndToEndQuarterScale, IterateAndExactFocalLengthErrorIsAQuarterOfZhangs) {
  const Eigen::Vector2i size(camera_->width(), camera_->height());
  CalibrationOptions zo;
  zo.method = CalibrationMethod::kZhang;
  zo.compute_uncertainty = false;
  const CalibrationResult zhang = Calibrate(zo, Table2Board(), *views_, size);
  ASSERT_TRUE(zhang.ok()) << zhang.message;
  const double zhang_fx = zhang.camera.fx() - camera_->fx();
  EXPECT_LT(zhang_fx, -0.1);  // measured -0.22 px (ours +0.004): eccentricity absorbed into f
  for (CalibrationMethod m : {CalibrationMethod::kIterate, CalibrationMethod::kExact}) {
    CalibrationOptions o;
    o.method = m;
    const CalibrationResult r = Calibrate(o, Table2Board(), *views_, size);
    ASSERT_TRUE(r.ok()) << ToString(m) << ": " << r.message;
    ASSERT_TRUE(r.uncertainty.ok()) << r.uncertainty.message;
    for (int k = 0; k < 4; ++k) {
      const double err = r.camera.params()[k] - camera_->params()[k];
      if (k < 2) {
        EXPECT_LT(std::abs(err), 0.25 * std::abs(zhang_fx)) << ToString(m) << " param " << k;
      }
      EXPECT_LT(std::abs(err), 3.0 * r.uncertainty.intrinsics_stddev[k] + 1e-3)
          << ToString(m) << " param " << k << " sigma " << r.uncertainty.intrinsics_stddev[k];
    }
  }
}

// The cheap first pass (⅛ of the rays, 0.5 px samples in its wide window) and the half-ray middle
// pass only place the windows of the last pass: the centre equals that of the exhaustive schedule.
TEST(CircleEdgeRefinerSchedule, CheapEarlyPassesLeaveTheCentreUnchanged) {
  // A dark ellipse ≈ 230 × 170 px (a full-size board circle) on a light plate, exact coverage,
  // σ = 0.7 px blur, 8 bit, 2 DN noise.
  const EllipseParams truth{400.37, 300.81, 115.2, 84.6, 0.43};
  synth::Polygon poly;
  const double c = std::cos(truth.angle_rad), s = std::sin(truth.angle_rad);
  for (int k = 0; k < 4096; ++k) {
    const double t = 2 * M_PI * k / 4096;
    const double x = truth.a * std::cos(t), y = truth.b * std::sin(t);
    poly.emplace_back(truth.cx + c * x - s * y, truth.cy + s * x + c * y);
  }
  const cv::Mat ideal = synth::RasterizeLayers(800, 600, 0.85 * 255, {{{poly}, -0.73 * 255}});
  synth::ImagingOptions imaging;
  imaging.read_noise_dn = 2.0;
  imaging.seed = 5;
  const cv::Mat image = synth::FormImage(ideal, imaging);
  // A coarse seed as from a 1/9 reduction: off by a few pixels, window ±15.5 px.
  EllipseParams seed = truth;
  seed.cx += 3.1;
  seed.cy -= 2.4;
  seed.a *= 0.97;
  seed.b *= 1.03;
  seed.angle_rad += 0.05;
  CircleEdgeOptions cheap;
  cheap.initial_half_window_px = 15.5;
  CircleEdgeOptions exhaustive = cheap;
  exhaustive.initial_ray_fraction = 1.0;
  exhaustive.initial_step_px = exhaustive.step_px;
  exhaustive.recentre_ray_fraction = 1.0;
  const CircleEdgeResult a = RefineCircleEdge(image, seed, cheap);
  const CircleEdgeResult b = RefineCircleEdge(image, seed, exhaustive);
  ASSERT_TRUE(a.ok()) << a.message;
  ASSERT_TRUE(b.ok()) << b.message;
  EXPECT_LT((a.fit.ellipse.center() - b.fit.ellipse.center()).norm(), 2e-4);
  EXPECT_LT((a.fit.ellipse.center() - truth.center()).norm(), 0.01);  // noise: σ ≈ 0.003 px
}

// Real sets (issue 6): every method on our detections; ours must fit at least as well as Zhang on
// the same observations, with sane intrinsics.
TEST(RealSetsCalibration, OurRmsIsNotAboveZhangsOnTheSameDetections) {
  CIRCLEMETRY_REQUIRE_DATASETS(dir);
  const std::vector<CalibrationMethod> methods = {
      CalibrationMethod::kZhang, CalibrationMethod::kIterate, CalibrationMethod::kExact,
      CalibrationMethod::kMrcal};
  for (const auto& set : testing::RealCircleSets()) {
    SCOPED_TRACE(set.name);
    const testing::SetCalibration sc = testing::CalibrateRealSet(dir, set, methods, false);
    ASSERT_GE(sc.observations.size(), 3u);
    const CalibrationResult& zhang = sc.results[0];
    ASSERT_TRUE(zhang.ok()) << zhang.message;
    const Eigen::Vector2d size = sc.image_size.cast<double>();
    for (size_t i = 0; i < methods.size(); ++i) {
      const CalibrationResult& r = sc.results[i];
      SCOPED_TRACE(ToString(methods[i]));
      if (methods[i] == CalibrationMethod::kMrcal &&
          set.board.pattern == BoardPattern::kHexagonalCircles) {
        // mrcal's board is a grid with one spacing in x and y; a hexagonal board is not one.
        EXPECT_EQ(r.status, CalibrationStatus::kFailed);
        EXPECT_NE(r.message.find("hexagonal"), std::string::npos) << r.message;
        continue;
      }
      ASSERT_TRUE(r.ok()) << r.message;
      // Where the eccentricity is negligible the two models fit alike and either may be lower by
      // ~1e-4 of the RMS (OpenCV's acircles: 0.27309 vs 0.27305 px). BoofCV's hexagonal set is
      // the exception we know of: the eccentricity model fits 1.3e-3 worse (0.20697 vs 0.20670 px)
      // and monotonically worse as the modelled diameter grows, i.e. these detections do not carry
      // the predicted eccentricity; the suspect is in-camera sharpening in the 2–3 px gaps between
      // its dots (docs/calibration.md "Real sets"). BoofCV's 2016 asymmetric stills, from the
      // same camera, do the same (0.18171 vs 0.18136 px, 1.9e-3; the exact method's RMS rises
      // from 0.18136 at a 0.1 mm diameter to 0.18188 at 24 mm). Their bound is 2e-3 until that
      // is understood.
      const bool known_misfit = set.board.pattern == BoardPattern::kHexagonalCircles ||
                                set.name == "boofcv 2016 asym stills";
      const double slack = known_misfit ? 2e-3 : 1e-3;
      EXPECT_LE(r.rms_px, zhang.rms_px * (1 + slack) + 1e-5);
      // OpenCV's 7x7 circles set fits to 1.8 px with every method (views 0.4-4 px), and so do
      // OpenCV's own reference centres (circles_cornersN.dat): its views do not share one rigid
      // camera and flat board.
      EXPECT_LT(r.rms_px, 2.5);
      EXPECT_GT(r.camera.fx(), 0.3 * size.x());
      EXPECT_NEAR(r.camera.fy() / r.camera.fx(), 1.0, 0.05);
      EXPECT_NEAR(r.camera.fx() / zhang.camera.fx(), 1.0, 0.05);
      EXPECT_GT(r.camera.cx(), 0.2 * size.x());
      EXPECT_LT(r.camera.cx(), 0.8 * size.x());
      EXPECT_GT(r.camera.cy(), 0.2 * size.y());
      EXPECT_LT(r.camera.cy(), 0.8 * size.y());
    }
  }
}

// Issue 14's acceptance, per real set: at least as many complete views as a tuned
// cv::findCirclesGrid (real_circle_sets.h, OpenCvFindGrid), every view it finds found by us too,
// and on the views both find Zhang's RMS (cv::calibrateCamera, the same start and solver for
// both) from our centres no higher than from OpenCV's. A set whose folder is absent is skipped
// with a message.
TEST(RealSetsCalibration, OurCentresFitNoWorseThanOpenCvsOnTheViewsBothFind) {
  CIRCLEMETRY_REQUIRE_DATASETS(dir);
  // Every set meets the bound since the small circles' moment centres (docs/calibration.md "Real
  // sets"; before, OpenCV's 7x13 set was at 1.0053 and the 2016 movie at 1.0087).
  int sets = 0;
  for (const auto& set : testing::RealCircleSets()) {
    SCOPED_TRACE(set.name);
    if (!std::filesystem::is_directory(dir + "/" + set.folder)) {
      std::printf("%s: skipped, %s/%s absent\n", set.name.c_str(), dir.c_str(), set.folder.c_str());
      continue;
    }
    ++sets;
    const testing::SetCalibration sc =
        testing::CalibrateRealSet(dir, set, {CalibrationMethod::kZhang}, true);
    const testing::CommonViewsComparison c = testing::CompareOnCommonViews(sc);
    std::printf(
        "%-24s views ours %2d (+%d partial) opencv %2d | on %2d common views: Zhang rms "
        "ours %.5f opencv %.5f px\n",
        set.name.c_str(), sc.views_found, sc.views_partial, sc.opencv_found, c.views,
        c.ours.ok() ? c.ours.rms_px : NAN, c.opencv.ok() ? c.opencv.rms_px : NAN);
    for (const std::string& m : sc.missed) std::printf("    found by OpenCV only: %s\n", m.c_str());
    EXPECT_GE(sc.views_found, sc.opencv_found);
    EXPECT_TRUE(sc.missed.empty());
    if (c.views == 0) continue;  // OpenCV finds none (the hexagonal board)
    ASSERT_TRUE(c.ours.ok()) << c.ours.message;
    ASSERT_TRUE(c.opencv.ok()) << c.opencv.message;
    EXPECT_EQ(c.ours.views_used(), c.opencv.views_used());
    EXPECT_LE(c.ours.rms_px, c.opencv.rms_px) << set.name;
  }
  if (sets == 0) GTEST_SKIP() << "none of the real circle-grid sets is in " << dir;
}

}  // namespace
}  // namespace circlemetry
