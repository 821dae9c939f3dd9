// Hexagonal (BoofCV CIRCLE_HEXAGONAL) boards: the board geometry and board.yaml, lattice ordering
// of the triangular lattice under tilt, distortion, clutter, gaps and every in-image rotation,
// exact detection on a rendered board, and BoofCV's real hexagonal views.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "circlemetry/calib/board.h"
#include "circlemetry/calib/circle_grid_detector.h"
#include "circlemetry/calib/grid_ordering.h"
#include "circlemetry/core/errors.h"
#include "disc_board_renderer.h"
#include "real_circle_sets.h"
#include "real_set_calibration.h"
#include "test_support.h"

namespace circlemetry {
namespace {

using testing::BoardPose;
using testing::CenteredPose;

BoardSpec Hexagonal(int rows, int cols, double spacing, double diameter) {
  return testing::MakeBoard(BoardPattern::kHexagonalCircles, rows, cols, spacing, diameter);
}

TEST(HexagonalBoard, CirclesFormATriangularLatticeWithSixNeighboursAtTheSpacing) {
  const BoardSpec b = Hexagonal(5, 4, 12.0, 10.0);
  const double h = 12.0 * std::sqrt(3.0) / 2;
  EXPECT_EQ(b.NumCircles(), 20);
  EXPECT_TRUE(b.CircleCenter(0, 0).isApprox(Eigen::Vector3d(0, 0, 0)));
  EXPECT_TRUE(b.CircleCenter(0, 1).isApprox(Eigen::Vector3d(12, 0, 0)));
  EXPECT_TRUE(b.CircleCenter(1, 0).isApprox(Eigen::Vector3d(6, h, 0)));
  EXPECT_TRUE(b.CircleCenter(3, 2).isApprox(Eigen::Vector3d(30, 3 * h, 0)));
  EXPECT_TRUE(b.CircleCenter(4, 3).isApprox(Eigen::Vector3d(36, 4 * h, 0)));
  EXPECT_TRUE(b.Extent().isApprox(Eigen::Vector2d(42, 4 * h)));
  EXPECT_DOUBLE_EQ(b.NearestCenterDistance(), 12.0);
  // The bottom row is never offset (BoofCV prints its row 0 at the bottom), so with an even number
  // of rows the top row is.
  const BoardSpec even = Hexagonal(4, 3, 12.0, 10.0);
  EXPECT_TRUE(even.CircleCenter(0, 0).isApprox(Eigen::Vector3d(6, 0, 0)));
  EXPECT_TRUE(even.CircleCenter(1, 0).isApprox(Eigen::Vector3d(0, h, 0)));
  EXPECT_TRUE(even.CircleCenter(3, 2).isApprox(Eigen::Vector3d(24, 3 * h, 0)));
  EXPECT_TRUE(even.Extent().isApprox(Eigen::Vector2d(30, 3 * h)));
  // Row-major order, and every circle's neighbours within 1.5 spacings are at exactly the spacing:
  // six for an inner circle.
  const std::vector<Eigen::Vector3d> c = b.CircleCenters();
  ASSERT_EQ(c.size(), 20u);
  EXPECT_TRUE(c[2 * 4 + 1].isApprox(b.CircleCenter(2, 1)));
  for (int i = 0; i < b.rows; ++i) {
    for (int j = 0; j < b.cols; ++j) {
      int near = 0;
      for (const auto& q : c) {
        const double d = (q - b.CircleCenter(i, j)).norm();
        if (d > 1e-9 && d < 1.5 * 12.0) {
          EXPECT_NEAR(d, 12.0, 1e-12);
          ++near;
        }
      }
      const bool inner = i > 0 && i < b.rows - 1 && j > 0 && j < b.cols - 1;
      if (inner) {
        EXPECT_EQ(near, 6) << i << "," << j;
      }
      EXPECT_LE(near, 6);
    }
  }
}

TEST(HexagonalBoard, YamlRoundTripAndValidation) {
  BoardSpec b = Hexagonal(24, 14, 12.0, 10.0);
  b.polarity = Polarity::kLightOnDark;
  const std::string yaml = BoardToYaml(b);
  EXPECT_NE(yaml.find("pattern: hexagonal_circles"), std::string::npos);
  const BoardSpec r = ParseBoardYaml(yaml, "hex.yaml");
  EXPECT_EQ(r.pattern, BoardPattern::kHexagonalCircles);
  EXPECT_EQ(r.rows, 24);
  EXPECT_EQ(r.cols, 14);
  EXPECT_DOUBLE_EQ(r.spacing_mm, 12.0);
  EXPECT_DOUBLE_EQ(r.diameter_mm, 10.0);
  EXPECT_EQ(r.polarity, Polarity::kLightOnDark);
  EXPECT_EQ(BoardPatternFromString(ToString(BoardPattern::kHexagonalCircles)),
            BoardPattern::kHexagonalCircles);

  // Circles as large as the centre distance touch: rejected, naming the file and the field.
  const std::string touching =
      "pattern: hexagonal_circles\nrows: 4\ncols: 5\nspacing_mm: 10\n"
      "diameter_mm: 10\n";
  try {
    ParseBoardYaml(touching, "touching.yaml");
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("touching.yaml"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("diameter_mm"), std::string::npos) << e.what();
  }
  // The same numbers are fine for an asymmetric board, whose nearest circles are s·√2 apart.
  EXPECT_NO_THROW(
      ParseBoardYaml("pattern: asymmetric_circles\nrows: 4\ncols: 5\nspacing_mm: 10\n"
                     "diameter_mm: 10\n"));
  EXPECT_NO_THROW(Hexagonal(4, 5, 10.0, 9.99).Validate());
  // An unknown pattern names every choice.
  try {
    BoardPatternFromString("hexagonal");
    FAIL() << "no exception";
  } catch (const InputError& e) {
    const std::string m = e.what();
    for (const char* name :
         {"'hexagonal'", "symmetric_circles", "asymmetric_circles", "hexagonal_circles"}) {
      EXPECT_NE(m.find(name), std::string::npos) << m;
    }
  }
}

// Barrel distortion bending the grid by several pixels, small image.
Camera DistortedCamera() {
  return Camera(LensModelId::kOpenCV5, 800, 600, {700, 700, 401.2, 298.9, -0.3, 0.08, 0.0, 0.0, 0});
}

std::vector<Eigen::Vector2d> ProjectCenters(const Camera& cam, const BoardSpec& board,
                                            const BoardPose& pose) {
  std::vector<Eigen::Vector2d> px;
  for (const Eigen::Vector3d& c : board.CircleCenters()) {
    px.push_back(*cam.Project(pose.R * c + pose.t));
  }
  return px;
}

// Angle of the board's +x direction in the image at the board centre, degrees.
double ImageAngleOfBoardX(const Camera& cam, const BoardSpec& board, const BoardPose& pose) {
  const Eigen::Vector3d mid(0.5 * board.Extent().x(), 0.5 * board.Extent().y(), 0);
  const Eigen::Vector2d a = *cam.Project(pose.R * mid + pose.t);
  const Eigen::Vector2d b = *cam.Project(pose.R * (mid + Eigen::Vector3d(1, 0, 0)) + pose.t);
  return std::atan2(b.y() - a.y(), b.x() - a.x()) * 180 / M_PI;
}

// Board index of circle k after the board's 180° rotation.
int Rotated180(const BoardSpec& board, int k) { return board.NumCircles() - 1 - k; }

struct Scene {
  std::vector<Eigen::Vector2d> points;
  std::vector<int> truth;  // board index per point, −1 for clutter
};

// The board's circle centres shuffled, `drop` of them removed, with clutter points added.
Scene MakeScene(const std::vector<Eigen::Vector2d>& centers, const std::vector<int>& drop,
                const std::vector<Eigen::Vector2d>& clutter, unsigned seed) {
  Scene s;
  for (size_t k = 0; k < centers.size(); ++k) {
    if (std::find(drop.begin(), drop.end(), int(k)) != drop.end()) continue;
    s.points.push_back(centers[k]);
    s.truth.push_back(int(k));
  }
  for (const auto& c : clutter) {
    s.points.push_back(c);
    s.truth.push_back(-1);
  }
  std::vector<size_t> order(s.points.size());
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), std::mt19937(seed));
  Scene shuffled;
  for (size_t k : order) {
    shuffled.points.push_back(s.points[k]);
    shuffled.truth.push_back(s.truth[k]);
  }
  return shuffled;
}

TEST(HexagonalGridOrdering, TiltedDistortedShuffledWithClutterAndGaps) {
  const Camera cam = DistortedCamera();
  const BoardSpec board = Hexagonal(9, 10, 10.0, 8.0);  // odd rows: no symmetry, labels unique
  const BoardPose pose = CenteredPose(board, 45, 12, 7, 230);
  const std::vector<Eigen::Vector2d> c = ProjectCenters(cam, board, pose);
  // Step between neighbours in the image, to place clutter between and beyond the circles.
  const double step = (c[1] - c[0]).norm();
  const Eigen::Vector2d tri = (c[22] + c[23] + c[32]) / 3;  // centre of a lattice triangle
  const std::vector<Eigen::Vector2d> clutter = {tri, c[0] - Eigen::Vector2d(2.5 * step, 0),
                                                c[89] + Eigen::Vector2d(0, 3 * step),
                                                Eigen::Vector2d(5, 5), Eigen::Vector2d(790, 20)};
  {  // complete board among clutter
    const Scene s = MakeScene(c, {}, clutter, 1);
    const GridOrderingResult r = OrderCircleGrid(s.points, {}, board);
    ASSERT_EQ(r.status, GridOrderingStatus::kOk) << r.message;
    EXPECT_FALSE(r.orientation_by_rule);
    EXPECT_EQ(r.board_index, s.truth);
  }
  {  // three inner circles and a corner missing: the rest keeps certain labels
    const Scene s = MakeScene(c, {34, 35, 56, 0}, clutter, 2);
    const GridOrderingResult r = OrderCircleGrid(s.points, {}, board);
    ASSERT_EQ(r.status, GridOrderingStatus::kPartial) << r.message;
    EXPECT_EQ(r.lattice_size, 86);
    EXPECT_EQ(r.board_index, s.truth);
  }
  {  // A symmetric spec of the same size does not fit the triangular lattice. (An asymmetric one
     // would: its cells are the same integer lattice, and only the board metric, which ordering
     // does not see, tells the two apart.)
    BoardSpec square = board;
    square.pattern = BoardPattern::kSymmetricCircles;
    const Scene s = MakeScene(c, {}, {}, 3);
    EXPECT_NE(OrderCircleGrid(s.points, {}, square).status, GridOrderingStatus::kOk);
  }
}

TEST(HexagonalGridOrdering, EveryInPlaneRotationGivesTheSameLabels) {
  const Camera cam = DistortedCamera();
  // Odd rows: no symmetry, so every rotation must reproduce the truth. Even rows: the 180°
  // symmetry is resolved by the orientation rule (board +x closest to image +x).
  for (const BoardSpec& board : {Hexagonal(7, 8, 10.0, 8.0), Hexagonal(8, 8, 10.0, 8.0)}) {
    const bool symmetric = board.rows % 2 == 0;
    for (int rz = 0; rz < 360; rz += 30) {
      SCOPED_TRACE("rows " + std::to_string(board.rows) + " rz " + std::to_string(rz));
      const BoardPose pose = CenteredPose(board, 40, -10, rz, 200);
      const Scene s = MakeScene(ProjectCenters(cam, board, pose), {}, {{3, 590}}, rz);
      const GridOrderingResult r = OrderCircleGrid(s.points, {}, board);
      ASSERT_EQ(r.status, GridOrderingStatus::kOk) << r.message;
      EXPECT_EQ(r.orientation_by_rule, symmetric);
      std::vector<int> expected = s.truth;
      const double angle = ImageAngleOfBoardX(cam, board, pose);
      if (symmetric && std::abs(angle) > 90) {
        for (int& k : expected)
          if (k >= 0) k = Rotated180(board, k);
      }
      if (symmetric && std::abs(std::abs(angle) - 90) < 10) {
        // Near a tie the rule may pick either of the two equivalent labellings.
        std::vector<int> other = expected;
        for (int& k : other)
          if (k >= 0) k = Rotated180(board, k);
        EXPECT_TRUE(r.board_index == expected || r.board_index == other);
      } else {
        EXPECT_EQ(r.board_index, expected) << "board +x at " << angle << " deg in the image";
      }
    }
  }
}

struct ErrorStats {
  double rms = 0, max = 0;
  int n = 0;
};

ErrorStats Compare(const DetectionResult& r, const std::vector<Eigen::Vector2d>& truth) {
  ErrorStats s;
  for (const CircleObservation& c : r.observations.circles) {
    const double e = (c.center_px - truth.at(c.index)).norm();
    s.rms += e * e;
    s.max = std::max(s.max, e);
    ++s.n;
  }
  if (s.n) s.rms = std::sqrt(s.rms / s.n);
  return s;
}

TEST(HexagonalGridDetection, RenderedBoardIsFoundAndMeasuredExactly) {
  // Small pinhole camera; circles 25-35 px across with gaps of a quarter of the centre distance.
  const Camera cam(LensModelId::kPinhole, 800, 600, {1100, 1100, 401.3, 299.6});
  const BoardSpec board = Hexagonal(9, 8, 10.0, 7.5);
  for (const BoardPose& pose :
       {CenteredPose(board, 0, 0, 0, 300), CenteredPose(board, 35, 20, 70, 300)}) {
    testing::DiscRenderSettings rs;
    rs.depth = CV_16U;
    const cv::Mat img = testing::RenderDiscBoard(cam, board, pose, rs);
    const DetectionResult r = DetectCircleGrid(img, board, {}, "hex render");
    ASSERT_TRUE(r.ok()) << r.message;
    ASSERT_EQ(r.observations.circles.size(), size_t(board.NumCircles()));
    const ErrorStats e = Compare(r, testing::TrueEllipseCenters(cam, board, pose));
    std::printf("hexagonal render: %d circles, rms %.5f max %.5f px\n", e.n, e.rms, e.max);
    EXPECT_LT(e.max, 0.02);
  }
}

TEST(HexagonalGridDetectionReal, BoofCvHexagonalViewsAreFoundAndCalibrate) {
  CIRCLEMETRY_REQUIRE_DATASETS(dir);
  int sets = 0;
  for (const testing::RealCircleSet& set : testing::RealCircleSets()) {
    if (set.board.pattern != BoardPattern::kHexagonalCircles) continue;
    ++sets;
    // Every view complete: 336 dots with gaps of 2-3 px, which cv::findCirclesGrid cannot do at
    // all (it has no hexagonal pattern).
    const std::vector<CalibrationMethod> methods = {
        CalibrationMethod::kZhang, CalibrationMethod::kExact, CalibrationMethod::kMrcal};
    const testing::SetCalibration sc = testing::CalibrateRealSet(dir, set, methods, false);
    std::printf("%s: %d of %zu views complete, %d partial\n", set.name.c_str(), sc.views_found,
                set.files.size(), sc.views_partial);
    EXPECT_EQ(sc.views_found, int(set.files.size()));
    ASSERT_EQ(sc.observations.size(), set.files.size());
    for (const ViewObservations& v : sc.observations) {
      double fit_rms = 0;
      for (const CircleObservation& c : v.circles) fit_rms += c.fit_rms_px / v.circles.size();
      std::printf("  %s: %zu circles, mean contour fit rms %.3f px\n", v.source.c_str(),
                  v.circles.size(), fit_rms);
      EXPECT_EQ(v.circles.size(), size_t(set.board.NumCircles()));
    }
    const CalibrationResult& zhang = sc.results[0];
    const CalibrationResult& exact = sc.results[1];
    ASSERT_TRUE(zhang.ok()) << zhang.message;
    ASSERT_TRUE(exact.ok()) << exact.message;
    std::printf("  rms zhang %.4f exact %.4f px, fx %.1f %.1f\n", zhang.rms_px, exact.rms_px,
                zhang.camera.fx(), exact.camera.fx());
    // Measured 0.2065 / 0.2068 px on 7 × 336 centres of these 640×480 JPEGs.
    EXPECT_LT(zhang.rms_px, 0.25);
    EXPECT_LT(exact.rms_px, 0.25);
    EXPECT_NEAR(exact.rms_px / zhang.rms_px, 1.0, 0.005);
    EXPECT_NEAR(exact.camera.fx() / zhang.camera.fx(), 1.0, 0.01);
    EXPECT_NEAR(exact.camera.fy() / exact.camera.fx(), 1.0, 0.02);
    // mrcal's board is a single-spacing grid: not applicable, said so, not a crash or a number.
    const CalibrationResult& mrcal = sc.results[2];
    EXPECT_EQ(mrcal.status, CalibrationStatus::kFailed);
    EXPECT_NE(mrcal.message.find("one spacing"), std::string::npos) << mrcal.message;
  }
  EXPECT_EQ(sets, 1);
}

}  // namespace
}  // namespace circlemetry
