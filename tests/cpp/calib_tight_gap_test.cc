// Boards whose circles nearly touch (gaps of 2-4 px, shorter than a blurred edge): the contour
// refiner ends each edge profile at the midpoint to the neighbouring circle and normalises it with
// the circle's background level, so the centres of border circles (neighbours on one side only)
// stay unbiased. Exact renders against their ground truth (docs/detection.md "Tight gaps").
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "circlemetry/calib/board.h"
#include "circlemetry/calib/circle_edge_refiner.h"
#include "circlemetry/calib/circle_grid_detector.h"
#include "circlemetry/core/conic.h"
#include "disc_board_renderer.h"

namespace circlemetry {
namespace {

// Small pinhole camera: at 820 mm a 10 mm centre distance is ≈ 17 px.
Camera SmallCamera() {
  return Camera(LensModelId::kPinhole, 1024, 768, {1400, 1400, 515.3, 380.7});
}

// The exact image ellipses of the board's circles (pinhole), row-major.
std::vector<EllipseParams> TrueEllipses(const Camera& cam, const BoardSpec& board,
                                        const testing::BoardPose& pose) {
  std::vector<EllipseParams> out;
  for (const Eigen::Vector3d& c : board.CircleCenters()) {
    Eigen::Matrix3d Hc;
    Hc << pose.R.col(0), pose.R.col(1), pose.R * c + pose.t;
    out.push_back(EllipseFromConic(ImageOfCircle(cam.K() * Hc, board.radius_mm())).ellipse.value());
  }
  return out;
}

// A 16-bit render (no quantisation in the bias) and the true ellipses of its circles.
struct Rendered16 {
  cv::Mat image;
  std::vector<EllipseParams> truth;
  Rendered16(const Camera& cam, const BoardSpec& board, const testing::BoardPose& pose,
             double blur_sigma_px) {
    testing::DiscRenderSettings rs;
    rs.depth = CV_16U;
    rs.blur_sigma_px = blur_sigma_px;
    image = testing::RenderDiscBoard(cam, board, pose, rs);
    truth = TrueEllipses(cam, board, pose);
  }
};

BoardSpec TightBoard(BoardPattern pattern, int rows, int cols, double diameter_per_spacing) {
  BoardSpec b;
  b.pattern = pattern;
  b.rows = rows;
  b.cols = cols;
  b.spacing_mm = 10.0;
  b.diameter_mm = diameter_per_spacing * 10.0;
  return b;
}

struct ErrorSplit {
  int inner_n = 0, border_n = 0;
  double inner_rms = 0, border_rms = 0;
  double inner_max = 0, border_max = 0;
  Eigen::Vector2d border_mean = Eigen::Vector2d::Zero();
};

// Errors of the detected centres against the exact ellipse centres, split into inner circles (the
// full ring of nearest neighbours on the board) and border circles.
ErrorSplit Measure(const Camera& cam, const BoardSpec& board, const testing::BoardPose& pose,
                   double blur, int depth, const char* label, double noise = 0.0) {
  testing::DiscRenderSettings rs;
  rs.depth = depth;
  rs.blur_sigma_px = blur;
  rs.noise_sigma = noise;
  const cv::Mat img = testing::RenderDiscBoard(cam, board, pose, rs);
  const DetectionResult r = DetectCircleGrid(img, board, {}, label);
  EXPECT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.observations.circles.size(), size_t(board.NumCircles())) << label;
  const std::vector<Eigen::Vector2d> truth = testing::TrueEllipseCenters(cam, board, pose);
  const std::vector<Eigen::Vector3d> centers = board.CircleCenters();
  const double d = board.NearestCenterDistance();
  const int full_ring = board.pattern == BoardPattern::kHexagonalCircles ? 6 : 4;
  ErrorSplit s;
  for (const CircleObservation& c : r.observations.circles) {
    int near = 0;
    for (const Eigen::Vector3d& q : centers) {
      const double dist = (q - centers[c.index]).norm();
      near += dist > 1e-9 && dist < 1.01 * d;
    }
    const Eigen::Vector2d err = c.center_px - truth[c.index];
    if (near == full_ring) {
      ++s.inner_n;
      s.inner_rms += err.squaredNorm();
      s.inner_max = std::max(s.inner_max, err.norm());
    } else {
      ++s.border_n;
      s.border_rms += err.squaredNorm();
      s.border_max = std::max(s.border_max, err.norm());
      s.border_mean += err;
    }
  }
  if (s.inner_n) s.inner_rms = std::sqrt(s.inner_rms / s.inner_n);
  if (s.border_n) {
    s.border_rms = std::sqrt(s.border_rms / s.border_n);
    s.border_mean /= s.border_n;
  }
  std::printf(
      "%-10s blur %.1f: inner %3d rms %.4f max %.4f | border %3d rms %.4f max %.4f "
      "mean (%+.4f, %+.4f) px, detection %.0f ms\n",
      label, blur, s.inner_n, s.inner_rms, s.inner_max, s.border_n, s.border_rms, s.border_max,
      s.border_mean.x(), s.border_mean.y(), r.stats.time_total_ms);
  return s;
}

// Hexagonal board at BoofCV's proportions (gap = 0.2 × centre distance ≈ 3 px at 17 px spacing,
// 30° tilt), σ = 1 px blur: with one clearance per circle the centres were off by 0.035 px RMS
// (inner circles) and 0.052 px (border circles, neighbours on one side); now 0.0023 / 0.0025.
TEST(TightGapDetection, HexagonalBoardCentresAreUnbiasedAtUnitBlur) {
  const Camera cam = SmallCamera();
  const BoardSpec board = TightBoard(BoardPattern::kHexagonalCircles, 12, 14, 0.8333);
  const ErrorSplit s =
      Measure(cam, board, testing::CenteredPose(board, 30, 0, 10, 820), 1.0, CV_16U, "hex");
  EXPECT_EQ(s.inner_n, 120);
  EXPECT_EQ(s.border_n, 48);
  EXPECT_LT(s.inner_rms, 0.008);
  EXPECT_LT(s.border_rms, 0.008);
  EXPECT_LT(s.border_max, 0.015);
  EXPECT_LT(s.border_mean.norm(), 0.002);
}

// Both tight boards (hexagonal at 0.833, symmetric at 0.85 diameter per spacing) over the blur
// range, 16 bit; and 8 bit with noise. Before (one clearance per circle), border RMS 0.023-0.10 px.
TEST(TightGapDetection, TightBoardsOverTheBlurRange) {
  const Camera cam = SmallCamera();
  const BoardSpec hex = TightBoard(BoardPattern::kHexagonalCircles, 12, 14, 0.8333);
  const BoardSpec sym = TightBoard(BoardPattern::kSymmetricCircles, 10, 12, 0.85);
  for (double blur : {0.7, 1.0, 1.5}) {
    for (const BoardSpec* board : {&hex, &sym}) {
      const ErrorSplit s = Measure(cam, *board, testing::CenteredPose(*board, 30, 0, 10, 820), blur,
                                   CV_16U, board == &hex ? "hex" : "symmetric");
      EXPECT_LT(s.inner_rms, 0.015) << blur;
      EXPECT_LT(s.border_rms, 0.015) << blur;
      EXPECT_LT(s.border_mean.norm(), 0.004) << blur;
    }
  }
  // 8 bit, 1.5 DN noise: the noise floor of the contour, not a bias.
  const ErrorSplit s =
      Measure(cam, hex, testing::CenteredPose(hex, 30, 0, 10, 820), 1.0, CV_8U, "hex 8 bit", 1.5);
  EXPECT_LT(s.inner_rms, 0.03);
  EXPECT_LT(s.border_rms, 0.03);
}

// The neighbour-aware refiner is the plain one wherever no profile reaches a neighbour: same
// image, an isolated circle, neighbours far off → the same numbers, bit for bit; and the plain
// overload is the empty neighbour list.
TEST(TightGapRefiner, NeighboursOutOfReachChangeNothing) {
  const Camera cam = SmallCamera();
  const BoardSpec board = TightBoard(BoardPattern::kSymmetricCircles, 3, 3, 0.4);
  const Rendered16 r16(cam, board, testing::CenteredPose(board, 25, 10, 5, 500), 0.8);
  const cv::Mat& img = r16.image;
  const std::vector<EllipseParams>& truth = r16.truth;
  EllipseParams start = truth[4];
  start.cx += 0.4;
  start.cy -= 0.3;
  start.a *= 1.03;
  const std::vector<EllipseParams> others(truth.begin(), truth.begin() + 4);
  const CircleEdgeResult plain = RefineCircleEdge(img, start);
  const CircleEdgeResult empty = RefineCircleEdge(img, start, {}, std::vector<EllipseParams>{});
  const CircleEdgeResult far = RefineCircleEdge(img, start, {}, others);
  ASSERT_TRUE(plain.ok()) << plain.message;
  ASSERT_TRUE(far.ok()) << far.message;
  EXPECT_LT((plain.fit.ellipse.center() - truth[4].center()).norm(), 0.01);
  for (const CircleEdgeResult* r : {&empty, &far}) {
    EXPECT_EQ(r->fit.ellipse.cx, plain.fit.ellipse.cx);
    EXPECT_EQ(r->fit.ellipse.cy, plain.fit.ellipse.cy);
    EXPECT_EQ(r->fit.ellipse.a, plain.fit.ellipse.a);
    EXPECT_EQ(r->edge_points.size(), plain.edge_points.size());
  }
}

// One circle between two neighbours 2.5 px away on one side only (a border circle), refined from
// a perturbed true ellipse with the neighbours' true ellipses: the centre is right; the same
// circle measured with one clearance for the whole circle is pulled towards the neighbours.
TEST(TightGapRefiner, BorderCircleBetweenNeighboursIsNotPulledTowardsThem) {
  const Camera cam = SmallCamera();
  const BoardSpec board = TightBoard(BoardPattern::kSymmetricCircles, 2, 3, 0.85);
  const Rendered16 r16(cam, board, testing::CenteredPose(board, 20, 0, 0, 820), 1.0);
  const cv::Mat& img = r16.image;
  const std::vector<EllipseParams>& truth = r16.truth;
  // Circle 1: the middle of the top row, neighbours left, right and below.
  EllipseParams start = truth[1];
  start.cx -= 0.3;
  start.cy += 0.2;
  CircleEdgeOptions eo;
  const double gap = (truth[2].center() - truth[1].center()).norm() - truth[1].a - truth[2].a;
  eo.outer_clearance_px = 0.5 * gap;
  eo.initial_half_window_px = 3.0;
  const CircleEdgeResult old_way = RefineCircleEdge(img, start, eo);
  const CircleEdgeResult between =
      RefineCircleEdge(img, start, eo, {truth[0], truth[2], truth[3], truth[4], truth[5]});
  ASSERT_TRUE(old_way.ok()) << old_way.message;
  ASSERT_TRUE(between.ok()) << between.message;
  const double old_error = (old_way.fit.ellipse.center() - truth[1].center()).norm();
  const double error = (between.fit.ellipse.center() - truth[1].center()).norm();
  std::printf("border circle: one clearance %.4f px, between neighbours %.4f px\n", old_error,
              error);
  EXPECT_GT(old_error, 0.02);
  EXPECT_LT(error, 0.01);
}

}  // namespace
}  // namespace circlemetry
