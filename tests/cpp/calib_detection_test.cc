// Circle-grid detection: accuracy against exact renders, labelling, failure reports, and the real
// datasets compared with cv::findCirclesGrid.
#include <gtest/gtest.h>

#include <filesystem>
#include <functional>
#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>

#include "circlemetry/calib/circle_grid_detector.h"
#include "circlemetry/core/errors.h"
#include "disc_board_renderer.h"
#include "real_circle_sets.h"
#include "test_support.h"

namespace circlemetry {
namespace {

using testing::BoardPose;
using testing::CenteredPose;
using testing::DiscRenderSettings;
using testing::RenderDiscBoard;
using testing::TrueEllipseCenters;

Camera SmallPinhole() {
  return Camera(LensModelId::kPinhole, 1024, 768, {1400, 1400, 515.3, 380.7});
}

BoardSpec Symmetric(int rows, int cols, double spacing, double diameter) {
  return testing::MakeBoard(BoardPattern::kSymmetricCircles, rows, cols, spacing, diameter);
}

struct ErrorStats {
  Eigen::Vector2d mean{0, 0};
  double rms = 0, max = 0;
  int n = 0;
};

// Measured vs true centres by board index; also proves the labelling (an error < 1 px each).
ErrorStats Compare(const DetectionResult& r, const std::vector<Eigen::Vector2d>& truth) {
  ErrorStats s;
  for (const CircleObservation& c : r.observations.circles) {
    const Eigen::Vector2d e = c.center_px - truth.at(c.index);
    s.mean += e;
    s.rms += e.squaredNorm();
    s.max = std::max(s.max, e.norm());
    ++s.n;
  }
  if (s.n) {
    s.mean /= s.n;
    s.rms = std::sqrt(s.rms / s.n);
  }
  return s;
}

TEST(CircleGridDetection, OptionsAreValidatedBeforeAnyWork) {
  const cv::Mat image(64, 64, CV_8UC1, cv::Scalar(128));
  const BoardSpec board = Symmetric(4, 5, 20.0, 10.0);
  auto message = [&](const std::function<void(DetectorOptions&)>& set) -> std::string {
    DetectorOptions o;
    set(o);
    try {
      DetectCircleGrid(image, board, o, "view0");
    } catch (const InputError& e) {
      return e.what();
    }
    return "no error";
  };
  EXPECT_EQ(message([](DetectorOptions& o) { o.blobs.num_threshold_levels = 0; }),
            "blob candidate options: num_threshold_levels must be in [1, 255], got 0");
  EXPECT_EQ(message([](DetectorOptions& o) { o.edges.max_rays = 10; }),
            "circle edge options: max_rays must be at least 48, got 10");
  EXPECT_EQ(message([](DetectorOptions& o) { o.ordering.max_seeds = 0; }),
            "grid ordering options: max_seeds must be at least 1, got 0");
  EXPECT_EQ(message([](DetectorOptions& o) { o.max_circle_size_mismatch = 0; }),
            "detector options: max_circle_size_mismatch must be a positive number, got 0");
  // Valid options reach the image: a blank view is a status.
  const DetectionResult r = DetectCircleGrid(image, board, DetectorOptions{}, "view0");
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.status, DetectionStatus::kNotFound) << r.message;
}

TEST(CircleGridDetection, SymmetricPinholeIsUnbiasedToAThousandthPixel) {
  const Camera cam = SmallPinhole();
  const BoardSpec board = Symmetric(7, 9, 10.0, 5.0);
  // Frontal, tilted about both axes and rotated in-plane; circles ≈ 20–30 px across.
  const std::vector<BoardPose> poses = {
      CenteredPose(board, 0, 0, 0, 300), CenteredPose(board, 35, 0, 5, 320),
      CenteredPose(board, -20, 30, -8, 300, {6, -4}), CenteredPose(board, 10, -40, 12, 330)};
  Eigen::Vector2d sum(0, 0);
  int n = 0;
  double worst_rms = 0;
  for (size_t v = 0; v < poses.size(); ++v) {
    DiscRenderSettings rs;
    rs.depth = CV_16U;  // keep quantisation out of the bias measurement
    const cv::Mat img = RenderDiscBoard(cam, board, poses[v], rs);
    const DetectionResult r = DetectCircleGrid(img, board, {}, "pose" + std::to_string(v));
    ASSERT_TRUE(r.ok()) << r.message;
    ASSERT_EQ(r.observations.circles.size(), 63u);
    const ErrorStats e = Compare(r, TrueEllipseCenters(cam, board, poses[v]));
    std::printf("pose %zu: mean (%.5f, %.5f) rms %.5f max %.5f px\n", v, e.mean.x(), e.mean.y(),
                e.rms, e.max);
    EXPECT_LT(e.max, 0.01);
    worst_rms = std::max(worst_rms, e.rms);
    sum += e.mean * e.n;
    n += e.n;
  }
  EXPECT_LT((sum / n).norm(), 0.001);
  EXPECT_LT(worst_rms, 0.004);
}

// A circle printed (or lit) at a fraction of the others' contrast shows at one threshold level at
// most, so the coarse stage misses it; the lattice predicts where it is and the contour fit finds
// it.
TEST(CircleGridDetection, FadedCircleIsRecoveredWhereTheLatticePredictsIt) {
  const Camera cam = SmallPinhole();
  const BoardSpec board = Symmetric(7, 9, 10.0, 5.0);
  const BoardPose pose = CenteredPose(board, 25, -10, 4, 300);
  DiscRenderSettings rs;
  rs.depth = CV_16U;
  cv::Mat img = RenderDiscBoard(cam, board, pose, rs);
  const std::vector<Eigen::Vector2d> truth = TrueEllipseCenters(cam, board, pose);
  const int faded = 3 * 9 + 4;
  // Blend towards the background within half the gap around the circle: 12 % of its contrast.
  const double bg = 257 * rs.background;
  const int half = 18;  // px; the circles are ≈ 23 px across at ≈ 47 px spacing
  const cv::Rect box(int(truth[faded].x()) - half, int(truth[faded].y()) - half, 2 * half,
                     2 * half);
  cv::Mat roi = img(box);
  roi.convertTo(roi, CV_16U, 0.12, 0.88 * bg);

  DetectorOptions without;
  without.recover_missing_circles = false;
  const DetectionResult missed = DetectCircleGrid(img, board, without, "faded");
  ASSERT_EQ(missed.status, DetectionStatus::kPartial) << missed.message;
  ASSERT_EQ(missed.observations.circles.size(), 62u);

  const DetectionResult r = DetectCircleGrid(img, board, {}, "faded");
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.stats.circles_recovered, 1);
  const CircleObservation& c = r.observations.circles[faded];
  ASSERT_EQ(c.index, faded);
  std::printf("recovered circle %d: error %.5f px (contrast 12 %%)\n", faded,
              (c.center_px - truth[faded]).norm());
  EXPECT_LT((c.center_px - truth[faded]).norm(), 0.01);
  EXPECT_LT(Compare(r, truth).max, 0.01);
}

// The coarse image of a large frame is ≈ 500 px wide: 15-px circles in a 4608-px frame are under
// 2 coarse px there, so the detector must retry at finer reductions and find them.
TEST(CircleGridDetection, SmallCirclesInALargeFrameAreFoundAtAFinerScale) {
  const Camera cam(LensModelId::kPinhole, 4608, 3500, {6200, 6200, 2303.5, 1749.5});
  const BoardSpec board = Symmetric(6, 8, 6.0, 2.4);
  const BoardPose pose = CenteredPose(board, 20, 10, 3, 1000);  // circles ≈ 15 px across
  DiscRenderSettings rs;
  rs.supersample = 4;
  const cv::Mat img = RenderDiscBoard(cam, board, pose, rs);
  const DetectionResult r = DetectCircleGrid(img, board, {}, "large frame");
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_GE(r.stats.attempts, 2);
  EXPECT_LE(r.stats.downscale, 4);
  const ErrorStats e = Compare(r, TrueEllipseCenters(cam, board, pose));
  std::printf("15 px circles in 4608x3500: %d attempts, final coarse 1/%d, rms %.4f px\n",
              r.stats.attempts, r.stats.downscale, e.rms);
  EXPECT_LT(e.max, 0.02);
}

TEST(CircleGridDetection, SmallLightCirclesIn8BitWithNoise) {
  const Camera cam = SmallPinhole();
  BoardSpec board = Symmetric(6, 8, 8.0, 3.2);
  board.polarity = Polarity::kLightOnDark;
  const BoardPose pose = CenteredPose(board, 25, -15, 3, 300);  // circles ≈ 15 px across
  DiscRenderSettings rs;
  rs.background = 30;
  rs.foreground = 220;
  rs.blur_sigma_px = 1.0;
  rs.noise_sigma = 1.5;
  const cv::Mat img = RenderDiscBoard(cam, board, pose, rs);
  const DetectionResult r = DetectCircleGrid(img, board);
  ASSERT_TRUE(r.ok()) << r.message;
  const ErrorStats e = Compare(r, TrueEllipseCenters(cam, board, pose));
  std::printf("15 px light circles, noise 1.5 DN: mean (%.4f, %.4f) rms %.4f px\n", e.mean.x(),
              e.mean.y(), e.rms);
  EXPECT_LT(e.rms, 0.03);
  EXPECT_LT(e.mean.norm(), 0.01);
  // The same board with the wrong polarity in the spec is not a board.
  board.polarity = Polarity::kDarkOnLight;
  EXPECT_FALSE(DetectCircleGrid(img, board).ok());
}

// Circles ≈ 8 px across (semi-minor < CircleEdgeOptions::moment_center_below_px) take the moment
// centre (docs/detection.md "Small circles"): under noise it errs less than the contour's centre,
// whose profiles share the same few pixels, and it carries no bias of its own.
TEST(CircleGridDetection, SmallCirclesTakeTheLessNoisyMomentCentre) {
  const Camera cam = SmallPinhole();
  const BoardSpec board = Symmetric(6, 8, 8.0, 3.2);
  DetectorOptions contour_only;
  contour_only.edges.moment_center_below_px = 0;
  double sum_moment = 0, sum_contour = 0;
  int n = 0;
  for (unsigned seed = 1; seed <= 3; ++seed) {
    const BoardPose pose = CenteredPose(board, 20.0 * seed - 30, 10, 3, 560);
    DiscRenderSettings rs;
    rs.noise_sigma = 2.0;
    rs.seed = seed;
    const cv::Mat img = RenderDiscBoard(cam, board, pose, rs);
    const DetectionResult moment = DetectCircleGrid(img, board);
    const DetectionResult contour = DetectCircleGrid(img, board, contour_only);
    ASSERT_TRUE(moment.ok()) << moment.message;
    ASSERT_TRUE(contour.ok()) << contour.message;
    const std::vector<Eigen::Vector2d> truth = TrueEllipseCenters(cam, board, pose);
    const ErrorStats em = Compare(moment, truth), ec = Compare(contour, truth);
    EXPECT_LT(em.mean.norm(), 0.004);
    sum_moment += em.rms * em.rms;
    sum_contour += ec.rms * ec.rms;
    ++n;
  }
  const double rms_moment = std::sqrt(sum_moment / n), rms_contour = std::sqrt(sum_contour / n);
  std::printf("8 px circles, noise 2 DN: centre rms moment %.4f contour %.4f px\n", rms_moment,
              rms_contour);
  EXPECT_LT(rms_moment, 0.95 * rms_contour);
}

TEST(CircleGridDetection, AsymmetricGridIsLabelledLikeOpenCv) {
  const Camera cam = SmallPinhole();
  BoardSpec board;
  board.pattern = BoardPattern::kAsymmetricCircles;
  board.rows = 11;  // OpenCV's 4x11 pattern: odd rows, no 180° symmetry
  board.cols = 4;
  board.spacing_mm = 8.0;
  board.diameter_mm = 6.0;
  for (double rz : {0.0, 100.0, -170.0}) {  // any in-plane rotation: the labelling is unique
    const BoardPose pose = CenteredPose(board, 30, 20, rz, 330);
    const cv::Mat img = RenderDiscBoard(cam, board, pose);
    const DetectionResult r = DetectCircleGrid(img, board);
    ASSERT_TRUE(r.ok()) << r.message;
    EXPECT_FALSE(r.orientation_by_rule);
    const ErrorStats e = Compare(r, TrueEllipseCenters(cam, board, pose));
    EXPECT_LT(e.max, 0.02) << "rz " << rz;
    // Same labels as OpenCV's own grid finder fed with our centres.
    std::vector<cv::Point2f> ours, theirs;
    for (const auto& c : r.observations.circles)
      ours.emplace_back(c.center_px.x(), c.center_px.y());
    ASSERT_TRUE(cv::findCirclesGrid(ours, cv::Size(board.cols, board.rows), theirs,
                                    cv::CALIB_CB_ASYMMETRIC_GRID, cv::Ptr<cv::FeatureDetector>()));
    for (size_t i = 0; i < ours.size(); ++i) EXPECT_LT(cv::norm(ours[i] - theirs[i]), 1e-3) << i;
  }
}

TEST(CircleGridDetection, StrongDistortionAndTiltKeepLabels) {
  // Barrel distortion that bends rows by several pixels across the board.
  const Camera cam(LensModelId::kOpenCV5, 800, 600,
                   {700, 700, 401.2, 298.9, -0.35, 0.12, 0.001, -0.0005, 0});
  const BoardSpec board = Symmetric(8, 11, 10.0, 5.0);
  const BoardPose pose = CenteredPose(board, -35, 25, 8, 190);
  const cv::Mat img = RenderDiscBoard(cam, board, pose);
  const DetectionResult r = DetectCircleGrid(img, board);
  ASSERT_TRUE(r.ok()) << r.message;
  const ErrorStats e = Compare(r, TrueEllipseCenters(cam, board, pose));
  std::printf("distorted: mean (%.5f, %.5f) rms %.5f max %.5f px\n", e.mean.x(), e.mean.y(), e.rms,
              e.max);
  EXPECT_LT(e.max, 0.02);
}

TEST(CircleGridDetection, PartialViewsAreLabelledOnlyWhenCertain) {
  const Camera cam = SmallPinhole();
  const BoardSpec board = Symmetric(7, 9, 10.0, 5.0);
  const BoardPose pose = CenteredPose(board, 15, 10, 2, 300);
  const cv::Mat img = RenderDiscBoard(cam, board, pose);
  const std::vector<Eigen::Vector2d> truth = TrueEllipseCenters(cam, board, pose);
  {  // one inner circle hidden: the rest keeps certain labels
    cv::Mat occluded = img.clone();
    cv::circle(occluded, cv::Point(truth[30].x(), truth[30].y()), 16, cv::Scalar(200), -1);
    const DetectionResult r = DetectCircleGrid(occluded, board, {}, "occluded");
    EXPECT_EQ(r.status, DetectionStatus::kPartial) << r.message;
    EXPECT_EQ(r.observations.circles.size(), 62u);
    EXPECT_LT(Compare(r, truth).max, 0.05);
    for (const auto& c : r.observations.circles) EXPECT_NE(c.index, 30);
  }
  {  // the left column cut off: the rest could be columns 0–7 or 1–8
    const int cut = int((truth[0].x() + truth[1].x()) / 2);
    const cv::Mat cropped = img(cv::Rect(cut, 0, img.cols - cut, img.rows)).clone();
    const DetectionResult r = DetectCircleGrid(cropped, board, {}, "cropped.png");
    EXPECT_EQ(r.status, DetectionStatus::kAmbiguousOrdering) << r.message;
    EXPECT_TRUE(r.observations.circles.empty());
    EXPECT_NE(r.message.find("cropped.png"), std::string::npos);
  }
}

TEST(CircleGridDetection, BadInputNamesTheInput) {
  const BoardSpec board = Symmetric(7, 9, 10.0, 5.0);
  try {
    DetectCircleGridInFile("/nonexistent/view7.png", board);
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("view7.png"), std::string::npos);
  }
  EXPECT_THROW(DetectCircleGrid(cv::Mat(), board, {}, "empty"), InputError);
  EXPECT_THROW(DetectCircleGrid(cv::Mat(100, 100, CV_32F), board, {}, "float"), InputError);
  BoardSpec bad = board;
  bad.diameter_mm = 20;  // circles overlap
  EXPECT_THROW(DetectCircleGrid(cv::Mat(100, 100, CV_8U), bad, {}, "x"), InputError);

  const Camera cam = SmallPinhole();
  const BoardPose pose = CenteredPose(board, 10, 10, 0, 300);
  const cv::Mat img = RenderDiscBoard(cam, board, pose);
  // A board spec that does not match the image.
  const DetectionResult wrong = DetectCircleGrid(img, Symmetric(6, 8, 10.0, 5.0), {}, "v1.png");
  EXPECT_EQ(wrong.status, DetectionStatus::kBoardMismatch);
  EXPECT_NE(wrong.message.find("v1.png"), std::string::npos);
  // No board at all.
  const DetectionResult blank =
      DetectCircleGrid(cv::Mat(480, 640, CV_8U, cv::Scalar(128)), board, {}, "blank.png");
  EXPECT_EQ(blank.status, DetectionStatus::kNotFound);
  EXPECT_NE(blank.message.find("blank.png"), std::string::npos);
  std::printf("%s\n%s\n", wrong.message.c_str(), blank.message.c_str());
}

}  // namespace
}  // namespace circlemetry

namespace circlemetry {
namespace {

TEST(CircleGridDetectionReal, FindsEveryViewOpenCvFindsAndAgreesWithIt) {
  CIRCLEMETRY_REQUIRE_DATASETS(dir);
  for (const testing::RealCircleSet& set : testing::RealCircleSets()) {
    const testing::SetComparison sc = testing::CompareOnSet(dir, set);
    std::printf("%-22s views %2zu  ours %2d  opencv %2d  both %2d  mean |ours-opencv| %.3f px\n",
                set.name.c_str(), set.files.size(), sc.ours_found, sc.opencv_found, sc.both,
                sc.mean_distance_px);
    for (const auto& v : sc.views) {
      if (v.ours != DetectionStatus::kOk) std::printf("    %s\n", v.message.c_str());
    }
    // Every view OpenCV labels completely we label completely too (circles14.png's faded circle
    // is missed by every coarse threshold level and recovered where the lattice predicts it).
    for (const auto& v : sc.views) {
      if (v.opencv) {
        EXPECT_EQ(v.ours, DetectionStatus::kOk) << v.message;
      }
    }
    EXPECT_GE(sc.ours_found, sc.opencv_found) << set.name;
    if (sc.both) {
      EXPECT_LT(sc.mean_distance_px, 0.5) << set.name;
    }
  }
}

TEST(CircleGridDetection, ABoardSpecWithAnotherDiameterIsAMismatchNotAMeasurement) {
  // Rows, columns and spacing match, the diameter does not: every centre would be labelled, and
  // the methods that need the true radius would be biased without a word.
  const Camera cam = SmallPinhole();
  const BoardSpec board = Symmetric(7, 9, 10.0, 5.0);
  for (const BoardPose& pose :
       {CenteredPose(board, 0, 0, 0, 300), CenteredPose(board, 40, 15, 7, 320)}) {
    const cv::Mat img = RenderDiscBoard(cam, board, pose);
    EXPECT_EQ(DetectCircleGrid(img, board, {}, "right.png").status, DetectionStatus::kOk);
    // 4.7 mm (6 % off, within what printing does) is still this board.
    EXPECT_EQ(DetectCircleGrid(img, Symmetric(7, 9, 10.0, 4.7), {}, "close.png").status,
              DetectionStatus::kOk);
    const DetectionResult wrong = DetectCircleGrid(img, Symmetric(7, 9, 10.0, 7.0), {}, "d7.png");
    EXPECT_EQ(wrong.status, DetectionStatus::kBoardMismatch) << wrong.message;
    EXPECT_TRUE(wrong.observations.circles.empty());
    // The ratio is measured, not guessed: 5 / 7 of the spec.
    EXPECT_NE(wrong.message.find("0.71"), std::string::npos) << wrong.message;
    EXPECT_NE(wrong.message.find("diameter_mm 7"), std::string::npos) << wrong.message;
  }
}

TEST(CircleGridDetection, TenAndTwelveBitDataInSixteenBitContainersDetectLikeEightBit) {
  // Right-aligned 10-bit data span 0..1023: divided by 257 as if they used the whole 16 bits,
  // the board's contrast would be 3 grey levels and every circle would fail the contrast test.
  const Camera cam = SmallPinhole();
  const BoardSpec board = Symmetric(7, 9, 10.0, 5.0);
  DiscRenderSettings s;
  s.depth = CV_16U;  // 16-bit full range: 40..200 × 257, exact to 1/257 of a grey level
  const cv::Mat full = RenderDiscBoard(cam, board, CenteredPose(board, 25, 10, 3, 300), s);
  const DetectionResult reference = DetectCircleGrid(full, board, {}, "16bit.png");
  ASSERT_EQ(reference.status, DetectionStatus::kOk) << reference.message;
  for (const auto& [bits, left] : {std::pair<int, bool>{10, false}, {12, false}, {12, true}}) {
    cv::Mat data;
    full.convertTo(data, CV_16U, ((1 << bits) - 1) / 65535.0);  // b-bit values, right-aligned
    if (left) data *= 1 << (16 - bits);
    const DetectionResult r = DetectCircleGrid(data, board, {}, "frame.png");
    ASSERT_EQ(r.status, DetectionStatus::kOk) << bits << " bit: " << r.message;
    ASSERT_EQ(r.observations.circles.size(), reference.observations.circles.size());
    double worst = 0.0;
    for (size_t i = 0; i < r.observations.circles.size(); ++i) {
      worst = std::max(
          worst, (r.observations.circles[i].center_px - reference.observations.circles[i].center_px)
                     .norm());
    }
    // Quantisation to 10 bits moves a centre by far less than the noise floor of a real view.
    EXPECT_LT(worst, 0.01) << bits << " bit";
  }
}

TEST(BoardSpec, CountsBeyondTheLimitsAreRefusedBeforeAnyWork) {
  for (const auto& [rows, cols] : {std::pair<int, int>{100000, 9}, {7, 2147483647}, {400, 400}}) {
    const BoardSpec b = Symmetric(rows, cols, 10.0, 5.0);
    try {
      b.Validate("board.yaml");
      FAIL() << rows << " x " << cols << " accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("board.yaml"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("exceeds"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace circlemetry
