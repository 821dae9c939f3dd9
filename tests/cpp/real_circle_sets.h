// The real circle-grid image sets in ../shared/datasets and a side-by-side run of our detector and
// a tuned cv::findCirclesGrid on them (header-only: shared by calib_detection_test and
// bench/detect_real).
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "circlemetry/calib/circle_grid_detector.h"

namespace circlemetry::testing {

#ifdef CIRCLEMETRY_SOURCE_DIR
// For benches (tests use test_support.h's DatasetsDir()): $CIRCLEMETRY_DATA, else
// ../shared/datasets beside the checkout; empty when neither is a directory.
inline std::string BenchDatasetsDir() {
  if (const char* env = std::getenv("CIRCLEMETRY_DATA");
      env && std::filesystem::is_directory(env)) {
    return env;
  }
  const std::filesystem::path beside =
      std::filesystem::path(CIRCLEMETRY_SOURCE_DIR) / ".." / "shared" / "datasets";
  return std::filesystem::is_directory(beside) ? std::filesystem::canonical(beside).string() : "";
}
#endif

struct RealCircleSet {
  std::string name;
  std::string folder;              // relative to the datasets directory
  std::vector<std::string> files;  // image names in `folder`
  BoardSpec board;
};

inline BoardSpec MakeBoard(BoardPattern p, int rows, int cols, double spacing, double diameter) {
  BoardSpec b;
  b.pattern = p;
  b.rows = rows;
  b.cols = cols;
  b.spacing_mm = spacing;
  b.diameter_mm = diameter;
  b.polarity = Polarity::kDarkOnLight;
  return b;
}

inline std::vector<std::string> Numbered(const std::string& prefix, int first, int last,
                                         const std::string& suffix) {
  std::vector<std::string> v;
  for (int i = first; i <= last; ++i) v.push_back(prefix + std::to_string(i) + suffix);
  return v;
}

// Board specs from each folder's README.txt. The OpenCV sets give no spacing; only the pattern
// matters for detection.
inline std::vector<RealCircleSet> RealCircleSets() {
  const auto S = BoardPattern::kSymmetricCircles, A = BoardPattern::kAsymmetricCircles;
  const auto H = BoardPattern::kHexagonalCircles;
  const std::string ocv = "opencv_extra_cameracalibration_2013/";
  const std::string boofcv2016 = "boofcv_2016_circle_asym_and_regular_movie/";
  std::vector<std::string> movie_frames;
  for (int f = 0; f <= 615; f += 15) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%04d.png", f);
    movie_frames.push_back(name);
  }
  std::vector<RealCircleSet> sets = {
      {"opencv circles 7x7", ocv + "circles", Numbered("circles", 1, 14, ".png"),
       MakeBoard(S, 7, 7, 10, 5)},
      {"opencv acircles 7x13", ocv + "asymmetric_circles", Numbered("acircles", 1, 3, ".png"),
       MakeBoard(A, 13, 7, 10, 6)},
      {"opencv acircles 5x5", ocv + "asymmetric_circles", Numbered("acircles", 4, 6, ".png"),
       MakeBoard(A, 5, 5, 10, 6)},
      {"opencv acircles 3x9", ocv + "asymmetric_circles", Numbered("acircles", 7, 9, ".png"),
       MakeBoard(A, 9, 3, 10, 6)},
      {"boofcv regular 8x10", "boofcv_data_calibration/mono/Sony_DSC-HX5V_CircleRegular",
       Numbered("image0000", 0, 5, ".jpg"), MakeBoard(S, 8, 10, 25, 15)},
      // BoofCV CIRCLE_HEXAGONAL numRows 24 numCols 28 (14 circles per row), shapeDistance 1.2 cm,
      // shapeSize 1.0 cm: the dots nearly touch (gap 0.2 of the centre distance, 2-3 px here).
      {"boofcv hexagonal 24x14", "boofcv_data_calibration/mono/Sony_DSC-HX5V_CircleHexagonal",
       Numbered("image0", 1, 7, ".jpg"), MakeBoard(H, 24, 14, 12, 10)},
      {"industrial 10x10",
       "industrial_calibration_modified_circle_grid_10x10/test_set_10x10/images",
       Numbered("", 0, 14, ".png"), MakeBoard(S, 10, 10, 25.4, 12)},
      // BoofCV's 2016 Sony DSC-HX5V sets (640x480). The stills' asymmetric board is BoofCV's
      // 8 rows x 5 columns with 60 mm between the circles of a printed row: OpenCV's (4, 5) at a
      // 30 mm squareSize, 20 mm circles (docs/calibration.md "Boards").
      {"boofcv 2016 asym stills", boofcv2016 + "asymmetric_stills",
       Numbered("image0", 1, 9, ".jpg"), MakeBoard(A, 5, 4, 30, 20)},
      // Every 15th frame of the hand-held movie of the regular 8x10 board above (motion blur,
      // partial views).
      {"boofcv 2016 movie 8x10", boofcv2016 + "regular_movie_frames", movie_frames,
       MakeBoard(S, 8, 10, 25, 15)},
  };
  return sets;
}

// cv::findCirclesGrid at its best, tuned as a user would: the board's pattern flag
// (CALIB_CB_SYMMETRIC_GRID or CALIB_CB_ASYMMETRIC_GRID, pattern size (cols, rows)), the blob
// detector set to the board's polarity (blobColor 0 for dark circles, 255 for light ones); first
// the default detector, then with the area cap lifted from 5000 px² to 2% of the image (near
// views of 640x480 boards have larger circles), each plain and then with CALIB_CB_CLUSTERING; the
// first that finds the grid counts. Tuning further (minArea 10, thresholds 10-240 in steps of 5,
// minDistBetweenBlobs 5) finds fewer views on these sets, not more (docs/calibration.md "Real
// sets"). Its points are in OpenCV's row-major order, which is board.h's index order.
inline bool OpenCvFindGrid(const cv::Mat& gray, const BoardSpec& board,
                           std::vector<cv::Point2f>* out) {
  // OpenCV has no hexagonal (triangular-lattice) pattern: its asymmetric grid is a square lattice
  // turned by 45°, so it finds none of these boards.
  if (board.pattern == BoardPattern::kHexagonalCircles) return false;
  cv::SimpleBlobDetector::Params tuned;
  tuned.maxArea = float(0.02 * gray.total());
  tuned.blobColor = board.polarity == Polarity::kDarkOnLight ? 0 : 255;
  cv::SimpleBlobDetector::Params plain;
  plain.blobColor = tuned.blobColor;
  const int base = board.pattern == BoardPattern::kSymmetricCircles ? cv::CALIB_CB_SYMMETRIC_GRID
                                                                    : cv::CALIB_CB_ASYMMETRIC_GRID;
  const cv::Size size(board.cols, board.rows);
  for (const auto& params : {plain, tuned}) {
    const cv::Ptr<cv::FeatureDetector> det = cv::SimpleBlobDetector::create(params);
    if (cv::findCirclesGrid(gray, size, *out, base, det)) return true;
    if (cv::findCirclesGrid(gray, size, *out, base | cv::CALIB_CB_CLUSTERING, det)) return true;
  }
  return false;
}

struct ViewComparison {
  std::string file;
  DetectionStatus ours = DetectionStatus::kNotFound;
  std::string message;
  bool opencv = false;
  double mean_distance_px = -1;  // ours vs OpenCV (nearest), when both found
  double ours_ms = 0, opencv_ms = 0;
};

struct SetComparison {
  RealCircleSet set;
  std::vector<ViewComparison> views;
  int ours_found = 0, opencv_found = 0, both = 0, opencv_only = 0;
  double mean_distance_px = 0;  // over views found by both
  double ours_ms = 0, opencv_ms = 0;
};

inline SetComparison CompareOnSet(const std::string& datasets_dir, const RealCircleSet& set) {
  using Clock = std::chrono::steady_clock;
  SetComparison sc{set, {}};
  for (const std::string& f : set.files) {
    ViewComparison v;
    v.file = f;
    const std::string path = datasets_dir + "/" + set.folder + "/" + f;
    const cv::Mat gray = cv::imread(path, cv::IMREAD_GRAYSCALE);
    if (gray.empty()) throw std::runtime_error(path + ": cannot read");
    auto t0 = Clock::now();
    const DetectionResult r = DetectCircleGrid(gray, set.board, {}, path);
    auto t1 = Clock::now();
    std::vector<cv::Point2f> cv_pts;
    v.opencv = OpenCvFindGrid(gray, set.board, &cv_pts);
    auto t2 = Clock::now();
    v.ours_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
    v.opencv_ms = std::chrono::duration<double, std::milli>(t2 - t1).count();
    v.ours = r.status;
    v.message = r.message;
    const bool ours = r.ok();
    sc.ours_found += ours;
    sc.opencv_found += v.opencv;
    sc.opencv_only += v.opencv && !ours;
    if (ours && v.opencv) {
      double sum = 0;
      for (const cv::Point2f& q : cv_pts) {
        double best = 1e9;
        for (const CircleObservation& c : r.observations.circles) {
          best = std::min(best, std::hypot(c.center_px.x() - q.x, c.center_px.y() - q.y));
        }
        sum += best;
      }
      v.mean_distance_px = sum / cv_pts.size();
      sc.mean_distance_px += v.mean_distance_px;
      ++sc.both;
    }
    sc.ours_ms += v.ours_ms;
    sc.opencv_ms += v.opencv_ms;
    sc.views.push_back(v);
  }
  if (sc.both) sc.mean_distance_px /= sc.both;
  return sc;
}

}  // namespace circlemetry::testing
