// The HTML calibration report: the warning rules on constructed results with known numbers, the
// uncertainty grid against the library's own propagation, and the page of a real calibration.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>

#include "circlemetry/calib/calibrate.h"
#include "circlemetry/calib/calibration_report_html.h"
#include "circlemetry/calib/calibration_warnings.h"
#include "circlemetry/calib/circle_image.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/synth/board_scene.h"
#include "circlemetry/synth/presets.h"

namespace circlemetry {
namespace {

// The default job's camera (datasets/default/camera.json) with the k3 it calibrates to.
Camera DefaultCamera() {
  return Camera(LensModelId::kOpenCV5, 2304, 1750,
                {6972.5, 6972.5, 1167.125, 880.125, -0.09, 0.07, -5e-4, -5e-4, 0.032});
}

// A result with well-determined parameters, no views: each test adds what its rule reads.
CalibrationResult DeterminedResult() {
  CalibrationResult r;
  r.method = CalibrationMethod::kIterate;
  r.status = CalibrationStatus::kOk;
  r.camera = DefaultCamera();
  r.uncertainty.status = CalibrationUncertaintyStatus::kOk;
  r.uncertainty.sigma_px = 0.01;
  //                            fx    fy    cx   cy   k1     k2    p1    p2    k3
  r.uncertainty.intrinsics_stddev = {1.2, 1.2, 0.9, 0.8, 0.002, 0.02, 2e-5, 2e-5, 0.01};
  const int n = static_cast<int>(r.uncertainty.intrinsics_stddev.size());
  r.uncertainty.intrinsics_covariance = Eigen::MatrixXd::Zero(n, n);
  for (int k = 0; k < n; ++k) {
    r.uncertainty.intrinsics_covariance(k, k) = std::pow(r.uncertainty.intrinsics_stddev[k], 2);
  }
  return r;
}

ViewResult ViewWithRms(const std::string& source, double rms) {
  ViewResult v;
  v.source = source;
  v.used = true;
  v.rms_px = rms;
  return v;
}

std::vector<CalibrationWarning> OfKind(const std::vector<CalibrationWarning>& all,
                                       CalibrationWarningKind kind) {
  std::vector<CalibrationWarning> out;
  for (const auto& w : all) {
    if (w.kind == kind) out.push_back(w);
  }
  return out;
}

TEST(CalibrationReportWarnings, TheDefaultJobsK3WarnsAWellDeterminedOneDoesNot) {
  CalibrationResult r = DeterminedResult();
  EXPECT_TRUE(
      OfKind(CalibrationWarnings(r), CalibrationWarningKind::kParameterUndetermined).empty());

  r.uncertainty.intrinsics_stddev[8] = 0.205;  // k3 = 0.032 ± 0.205, as the default job printed
  const auto w = OfKind(CalibrationWarnings(r), CalibrationWarningKind::kParameterUndetermined);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w[0].subject, "k3");
  EXPECT_NE(w[0].reason.find("k3 = 0.032 ± 0.205"), std::string::npos) << w[0].reason;
  EXPECT_NE(w[0].reason.find("6.4 × |value|"), std::string::npos) << w[0].reason;
  EXPECT_NE(w[0].advice.find("corners"), std::string::npos) << w[0].advice;
}

TEST(CalibrationReportWarnings, DistortionLimitIsSigmaEqualToTheValue) {
  CalibrationResult r = DeterminedResult();
  r.uncertainty.intrinsics_stddev[4] = 0.99 * 0.09;  // k1 = −0.09
  EXPECT_TRUE(
      OfKind(CalibrationWarnings(r), CalibrationWarningKind::kParameterUndetermined).empty());
  r.uncertainty.intrinsics_stddev[4] = 1.01 * 0.09;
  auto w = OfKind(CalibrationWarnings(r), CalibrationWarningKind::kParameterUndetermined);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w[0].subject, "k1");
  // A coefficient held fixed (σ = 0, value 0) is not a finding.
  r = DeterminedResult();
  r.camera.mutable_params()[8] = 0.0;
  r.uncertainty.intrinsics_stddev[8] = 0.0;
  EXPECT_TRUE(
      OfKind(CalibrationWarnings(r), CalibrationWarningKind::kParameterUndetermined).empty());
}

TEST(CalibrationReportWarnings, FocalAndPrincipalPointAreJudgedAgainstWhatTheyScale) {
  CalibrationResult r = DeterminedResult();
  r.uncertainty.intrinsics_stddev[0] = 0.009 * 6972.5;  // 0.9 % of f: below the 1 % limit
  r.uncertainty.intrinsics_stddev[2] = 0.009 * 2304;    // 0.9 % of the width
  EXPECT_TRUE(
      OfKind(CalibrationWarnings(r), CalibrationWarningKind::kParameterUndetermined).empty());
  r.uncertainty.intrinsics_stddev[1] = 0.02 * 6972.5;  // fy: 2 %
  r.uncertainty.intrinsics_stddev[3] = 0.02 * 1750;    // cy: 2 % of the height (35 px)
  const auto w = OfKind(CalibrationWarnings(r), CalibrationWarningKind::kParameterUndetermined);
  ASSERT_EQ(w.size(), 2u);
  EXPECT_EQ(w[0].subject, "fy");
  EXPECT_NE(w[0].reason.find("2 % of the focal length"), std::string::npos) << w[0].reason;
  EXPECT_EQ(w[1].subject, "cy");
  EXPECT_NE(w[1].reason.find("2 % of the image height"), std::string::npos) << w[1].reason;
}

TEST(CalibrationReportWarnings, NoCovarianceIsAWarningNotASilence) {
  CalibrationResult r = DeterminedResult();
  r.uncertainty = {};
  r.uncertainty.message = "singular JᵀJ";
  const auto w = OfKind(CalibrationWarnings(r), CalibrationWarningKind::kNoUncertainty);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].reason.find("singular JᵀJ"), std::string::npos);
}

TEST(CalibrationReportWarnings, OutlierViewIsNamedByTheRobustRule) {
  CalibrationResult r = DeterminedResult();
  // Eleven views of 0.100 … 0.120 px: median 0.110, MAD 0.006 (the upper median of the
  // deviations) → 1.4826 · MAD = 0.0089 px, limit max(0.110 + 5 · 0.0089, 1.5 · 0.110) = 0.165 px.
  for (int i = 0; i <= 10; ++i) {
    r.views.push_back(ViewWithRms("shots/view_" + std::to_string(i) + ".png", 0.100 + 0.002 * i));
  }
  std::vector<double> rms;
  for (const auto& v : r.views) rms.push_back(v.rms_px);
  EXPECT_NEAR(OutlierViewRmsLimit(rms), 0.165, 1e-12);
  EXPECT_TRUE(OfKind(CalibrationWarnings(r), CalibrationWarningKind::kOutlierView).empty());

  r.views.push_back(ViewWithRms("shots/view_blurred.png", 0.4));
  r.views.push_back(ViewWithRms("shots/view_rejected.png", 5.0));
  r.views.back().used = false;  // a rejected view is not judged: it did not take part
  const auto w = OfKind(CalibrationWarnings(r), CalibrationWarningKind::kOutlierView);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w[0].subject, "shots/view_blurred.png");
  EXPECT_NE(w[0].reason.find("rms 0.4 px is 3.6 × the median view's 0.112 px"), std::string::npos)
      << w[0].reason;
}

TEST(CalibrationReportWarnings, NearlyIdenticalViewsNeedTheRatioToBeOutliers) {
  // Renders give views within 1 % of each other: MAD ≈ 0 would make a 20 % worse view an
  // outlier by the MAD term alone; the ratio floor (1.5 × median) keeps it in.
  CalibrationResult r = DeterminedResult();
  for (int i = 0; i < 9; ++i) r.views.push_back(ViewWithRms("v" + std::to_string(i), 0.0100));
  r.views.push_back(ViewWithRms("v_worse", 0.0120));
  EXPECT_TRUE(OfKind(CalibrationWarnings(r), CalibrationWarningKind::kOutlierView).empty());
  r.views.back().rms_px = 0.0151;
  const auto w = OfKind(CalibrationWarnings(r), CalibrationWarningKind::kOutlierView);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w[0].subject, "v_worse");
  // Fewer than three views have no median to speak of.
  EXPECT_TRUE(std::isinf(OutlierViewRmsLimit({0.01, 1.0})));
}

// One used view whose circles sit at the given pixels.
ViewResult ViewAt(const std::vector<Eigen::Vector2d>& pixels) {
  ViewResult v = ViewWithRms("grid", 0.01);
  for (const auto& p : pixels) {
    CircleResidual c;
    c.observed_px = p;
    v.circles.push_back(c);
  }
  return v;
}

TEST(CalibrationReportWarnings, UncoveredCornersAreDetected) {
  CalibrationResult r = DeterminedResult();  // 2304 × 1750: 10 × 8 cells of 230.4 × 218.75 px
  std::vector<Eigen::Vector2d> pixels;
  for (double x = 20; x < 2304; x += 100) {
    for (double y = 20; y < 1750; y += 100) {
      // Leave out the top-left cell and the bottom-right one.
      if (x + 0.5 < 230.4 && y + 0.5 < 218.75) continue;
      if (x + 0.5 >= 2304 - 230.4 && y + 0.5 >= 1750 - 218.75) continue;
      pixels.push_back({x, y});
    }
  }
  r.views.push_back(ViewAt(pixels));
  const CoverageGrid g = ObservationCoverage(r, 10);
  EXPECT_EQ(g.cols, 10);
  EXPECT_EQ(g.rows, 8);
  EXPECT_DOUBLE_EQ(g.cell_width_px, 230.4);
  EXPECT_EQ(g.count(0, 0), 0);
  EXPECT_EQ(g.count(9, 7), 0);
  EXPECT_EQ(g.empty_cells(), 2);
  EXPECT_GT(g.count(9, 0), 0);
  const auto w = OfKind(CalibrationWarnings(r), CalibrationWarningKind::kCornerNotCovered);
  ASSERT_EQ(w.size(), 2u);
  EXPECT_EQ(w[0].subject, "top_left");
  EXPECT_NE(w[0].reason.find("pixels x 0–229, y 0–218;"), std::string::npos) << w[0].reason;
  EXPECT_NE(w[0].advice.find("top-left corner"), std::string::npos);
  EXPECT_EQ(w[1].subject, "bottom_right");

  // One centre in each corner cell, right at the image's outer edge (x = −½ is still inside
  // the image by the pixel convention), and the warnings are gone.
  r.views.push_back(ViewAt({{-0.5, -0.5}, {2303.4, 1749.4}}));
  EXPECT_TRUE(OfKind(CalibrationWarnings(r), CalibrationWarningKind::kCornerNotCovered).empty());
}

ViewResult Tilted(const Eigen::Vector3d& axis, double deg) {
  ViewResult v = ViewWithRms("tilted", 0.01);
  v.rvec = axis.normalized() * deg * M_PI / 180.0;
  v.tvec = {0, 0, 800};
  return v;
}

TEST(CalibrationReportWarnings, TiltIsTheAngleOfTheBoardNormalAndNeedsTwoAxes) {
  EXPECT_NEAR(BoardTiltDeg(Tilted(Eigen::Vector3d::UnitX(), 20).rvec), 20.0, 1e-12);
  EXPECT_NEAR(BoardTiltDeg(Tilted({1, 1, 0}, 35).rvec), 35.0, 1e-12);
  // A rotation about the optical axis does not tilt the board.
  EXPECT_NEAR(BoardTiltDeg(Tilted(Eigen::Vector3d::UnitZ(), 70).rvec), 0.0, 1e-12);
  EXPECT_NEAR(BoardTiltAxisDeg(Tilted(Eigen::Vector3d::UnitX(), 20).rvec), 0.0, 1e-9);
  EXPECT_NEAR(BoardTiltAxisDeg(Tilted(Eigen::Vector3d::UnitY(), -20).rvec), 90.0, 1e-9);
  EXPECT_NEAR(BoardTiltAxisDeg(Tilted({1, 1, 0}, 30).rvec), 45.0, 1e-9);

  CalibrationResult r = DeterminedResult();
  for (int i = 0; i < 5; ++i) r.views.push_back(Tilted(Eigen::Vector3d::UnitX(), 5));
  r.views.push_back(Tilted(Eigen::Vector3d::UnitX(), 25));
  r.views.push_back(Tilted(Eigen::Vector3d::UnitX(), -30));
  auto w = OfKind(CalibrationWarnings(r), CalibrationWarningKind::kTooFewTiltedViews);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].reason.find("2 of 7 used views are tilted by 15° or more (need 3; the largest "
                             "tilt is 30.0°)"),
            std::string::npos)
      << w[0].reason;

  r.views.push_back(Tilted({1, 0.2, 0}, 40));  // axis at 11.3°: still one direction
  w = OfKind(CalibrationWarnings(r), CalibrationWarningKind::kTooFewTiltedViews);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].reason.find("within 11.3°"), std::string::npos) << w[0].reason;

  r.views.push_back(Tilted(Eigen::Vector3d::UnitY(), 20));
  EXPECT_TRUE(OfKind(CalibrationWarnings(r), CalibrationWarningKind::kTooFewTiltedViews).empty());
  // Axes near 0° and near 180° are the same axis: 175° and 5° are 10° apart, not 170°.
  CalibrationResult wrap = DeterminedResult();
  for (double axis_deg : {175.0, 5.0, 178.0}) {
    const double a = axis_deg * M_PI / 180.0;
    wrap.views.push_back(Tilted({std::cos(a), std::sin(a), 0}, 30));
  }
  w = OfKind(CalibrationWarnings(wrap), CalibrationWarningKind::kTooFewTiltedViews);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].reason.find("within 10.0°"), std::string::npos) << w[0].reason;
}

// --- the page of a real calibration ---------------------------------------------------------

std::vector<unsigned char> DecodeBase64(const std::string& s) {
  std::vector<unsigned char> out;
  int value = 0, bits = -8;
  for (char c : s) {
    int d;
    if (c >= 'A' && c <= 'Z')
      d = c - 'A';
    else if (c >= 'a' && c <= 'z')
      d = c - 'a' + 26;
    else if (c >= '0' && c <= '9')
      d = c - '0' + 52;
    else if (c == '+')
      d = 62;
    else if (c == '/')
      d = 63;
    else
      break;  // '='
    value = (value << 6) | d;
    bits += 6;
    if (bits >= 0) {
      out.push_back(static_cast<unsigned char>((value >> bits) & 0xff));
      bits -= 8;
    }
  }
  return out;
}

// Ten views of the projected centres with 0.05 px noise, one of them (view 6) with 0.5 px: a
// Zhang calibration (its model is exactly these data) with a real covariance. Computed once.
const CalibrationResult& NoisyZhangCalibration() {
  static const CalibrationResult result = [] {
    const Camera truth = synth::PresetCamera(synth::CameraPreset::kPaperMildQuarter);
    BoardSpec board;
    board.rows = 7;
    board.cols = 9;
    board.spacing_mm = 20;
    board.diameter_mm = 10;
    synth::BoardPoseSamplingOptions po;
    po.min_tilt_deg = 10;
    po.max_tilt_deg = 45;
    const auto poses = synth::SampleBoardPoses(truth, board, 10, 5, po);
    std::mt19937_64 rng(9);
    std::normal_distribution<double> noise(0.0, 1.0);
    std::vector<ViewObservations> views;
    for (size_t v = 0; v < poses.size(); ++v) {
      ViewObservations obs;
      obs.source = "boards/view_" + std::to_string(v) + ".png";
      obs.image_width = truth.width();
      obs.image_height = truth.height();
      const double sigma = v == 6 ? 0.5 : 0.05;
      const auto centres = board.CircleCenters();
      for (int i = 0; i < board.NumCircles(); ++i) {
        CircleObservation c;
        c.index = i;
        c.center_px = ProjectedCircleCenter(
            truth, CircleOnPlane(poses[v].R, poses[v].t, centres[i], board.radius_mm()));
        c.center_px += sigma * Eigen::Vector2d(noise(rng), noise(rng));
        obs.circles.push_back(c);
      }
      views.push_back(obs);
    }
    CalibrationOptions o;
    o.method = CalibrationMethod::kZhang;
    return Calibrate(o, board, views, {truth.width(), truth.height()});
  }();
  return result;
}

TEST(CalibrationReportUncertainty, TheGridHoldsTheLibrarysCentreAndCorners) {
  const CalibrationResult& r = NoisyZhangCalibration();
  ASSERT_TRUE(r.ok()) << r.message;
  ASSERT_TRUE(r.uncertainty.ok()) << r.uncertainty.message;
  // The grid runs from corner to corner; an odd size puts a node on the image centre too.
  const double depth = r.mean_board_distance_mm();
  const ProjectionUncertaintyMap map = ProjectionUncertaintyOnGrid(r, depth, 25, 19);
  ASSERT_EQ(map.values.size(), 25u * 19u);
  auto at = [&](int i, int j) -> const ProjectionUncertainty& { return map.values[j * 25 + i]; };
  const std::map<std::string, const ProjectionUncertainty*> nodes = {{"center", &at(12, 9)},
                                                                     {"top_left", &at(0, 0)},
                                                                     {"top_right", &at(24, 0)},
                                                                     {"bottom_left", &at(0, 18)},
                                                                     {"bottom_right", &at(24, 18)}};
  EXPECT_EQ(at(12, 9).pixel, Eigen::Vector2d(1151.5, 874.5));
  EXPECT_EQ(at(24, 18).pixel, Eigen::Vector2d(2303, 1749));
  // The same numbers as the library's own rows of camera.json (same pixels, same depth).
  ASSERT_EQ(r.uncertainty.projection.size(), 5u);
  for (const ProjectionUncertainty& lib : r.uncertainty.projection) {
    const ProjectionUncertainty& ours = *nodes.at(lib.where);
    EXPECT_EQ(ours.pixel, lib.pixel) << lib.where;
    EXPECT_NEAR(ours.worst_direction_stddev_px, lib.worst_direction_stddev_px,
                1e-9 * lib.worst_direction_stddev_px)
        << lib.where;
  }
  // Every pixel has a value, and the least certain are the corners, farthest from the data.
  double worst = 0;
  for (const auto& v : map.values) {
    ASSERT_TRUE(v.ok());
    EXPECT_GT(v.worst_direction_stddev_px, 0.0);
    worst = std::max(worst, v.worst_direction_stddev_px);
  }
  double corner = 0;
  for (const auto& [where, v] : nodes) {
    if (where != "center") corner = std::max(corner, v->worst_direction_stddev_px);
  }
  EXPECT_EQ(corner, worst);
  EXPECT_GT(corner, 2 * at(12, 9).worst_direction_stddev_px);

  EXPECT_THROW(ProjectionUncertaintyOnGrid(r, 800.0, 1, 18), InputError);
  EXPECT_THROW(ProjectionUncertaintyOnGrid(r, 800.0, 24, 1001), InputError);
  EXPECT_THROW(ProjectionUncertaintyOnGrid(r, 0.0, 24, 18), InputError);
}

TEST(CalibrationReportHtmlPage, EveryFigureIsThereAndTheWarningsNameTheirSubject) {
  const CalibrationResult& r = NoisyZhangCalibration();
  ASSERT_TRUE(r.ok()) << r.message;
  ASSERT_TRUE(r.uncertainty.ok()) << r.uncertainty.message;

  const auto warnings = CalibrationWarnings(r);
  const auto outliers = OfKind(warnings, CalibrationWarningKind::kOutlierView);
  ASSERT_EQ(outliers.size(), 1u);
  EXPECT_EQ(outliers[0].subject, "boards/view_6.png");

  HtmlReportOptions ho;
  ho.command_line = "calib_circles --board <b>.yaml";
  const std::string html = CalibrationReportHtml({r}, {}, ho);
  EXPECT_EQ(html.rfind("<!DOCTYPE html>", 0), 0u);
  EXPECT_NE(html.find("calib_circles --board &lt;b&gt;.yaml"), std::string::npos);  // escaped
  // Self-contained: nothing is fetched.
  EXPECT_EQ(html.find("http:"), std::string::npos);
  EXPECT_EQ(html.find("https:"), std::string::npos);
  EXPECT_EQ(html.find("<script"), std::string::npos);
  EXPECT_NE(html.find("data-subject=\"boards/view_6.png\""), std::string::npos);
  EXPECT_NE(html.find("<table id=\"comparison\""), std::string::npos);

  for (const std::string id :
       {"fig-coverage", "fig-residuals", "fig-histogram", "fig-view-rms", "fig-uncertainty"}) {
    // (std::regex recurses per character: a megabyte of base64 would overflow the stack.)
    const size_t tag = html.find("<img id=\"" + id + "\"");
    ASSERT_NE(tag, std::string::npos) << id;
    const std::string prefix = "src=\"data:image/png;base64,";
    const size_t begin = html.find(prefix, tag);
    ASSERT_EQ(html.find('>', tag) > begin, true) << id << ": the src is not in its tag";
    const size_t end = html.find('"', begin + prefix.size());
    const cv::Mat image =
        cv::imdecode(DecodeBase64(html.substr(begin + prefix.size(), end - begin - prefix.size())),
                     cv::IMREAD_COLOR);
    ASSERT_FALSE(image.empty()) << id;
    EXPECT_GE(image.cols, 600) << id;
    EXPECT_GE(image.rows, 300) << id;
    // Not blank: a good part of the figure is drawn on.
    cv::Mat gray, ink;
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
    cv::threshold(gray, ink, 250, 1, cv::THRESH_BINARY_INV);
    EXPECT_GT(cv::countNonZero(ink), image.total() / 50) << id;
  }

  EXPECT_THROW(CalibrationReportHtml({}, {}), InputError);
  CalibrationResult failed = r;
  failed.status = CalibrationStatus::kFailed;
  EXPECT_THROW(CalibrationReportHtml({failed}, {}), InputError);
  CalibrationResult empty = r;
  for (auto& v : empty.views) v.used = false;
  EXPECT_THROW(CalibrationReportHtml({empty}, {}), InputError);
}

}  // namespace
}  // namespace circlemetry
