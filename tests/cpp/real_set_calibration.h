// Calibration of the real circle-grid sets (real_circle_sets.h) with every method on our own
// detections (header-only: shared by calib_e2e_test and bench/calib_real).
#pragma once

#include <map>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "circlemetry/calib/calibrate.h"
#include "circlemetry/calib/circle_grid_detector.h"
#include "circlemetry/core/errors.h"
#include "real_circle_sets.h"

namespace circlemetry::testing {

struct SetCalibration {
  RealCircleSet set;
  int views_found = 0;       // complete grids (DetectionStatus::kOk) by our detector
  int views_partial = 0;     // kPartial views, which are calibrated too (certain labels only)
  int views_other_size = 0;  // detected but left out: not of the set's most common image size
  int opencv_found = -1;     // tuned cv::findCirclesGrid; -1 when not run
  Eigen::Vector2i image_size{0, 0};            // of the calibrated views
  std::vector<ViewObservations> observations;  // what every method calibrated
  std::vector<CalibrationResult> results;      // in the order of `methods`
  // With count_opencv: per view of the main image size that both detectors find complete (ours
  // kOk, OpenCV's findCirclesGrid true), our centres and OpenCV's, each labelled with the board
  // index in OpenCV's row-major order (that of board.h), for CompareOnCommonViews.
  std::vector<ViewObservations> common_ours, common_opencv;
  // With count_opencv: our message for every view OpenCV finds complete and we do not.
  std::vector<std::string> missed;
};

// Zhang (cv::calibrateCamera, CalibrationMethod::kZhang) on the views both detectors find, once
// from our centres and once from OpenCV's: the acceptance of issue 14 (ours must fit no worse).
struct CommonViewsComparison {
  int views = 0;             // views both find complete
  CalibrationResult ours;    // kZhang on our centres
  CalibrationResult opencv;  // kZhang on OpenCV's
};

// Calibrate() with `method` (opencv5 lens model, no uncertainty); a method that refuses the views
// (InputError: too few, too alike) gives a kFailed result carrying the message.
inline CalibrationResult CalibrateOrFail(CalibrationMethod method, const BoardSpec& board,
                                         const std::vector<ViewObservations>& views,
                                         const Eigen::Vector2i& image_size) {
  CalibrationOptions o;
  o.method = method;
  o.compute_uncertainty = false;
  try {
    return Calibrate(o, board, views, image_size);
  } catch (const InputError& e) {  // e.g. too few views, or views too alike
    CalibrationResult failed;
    failed.method = method;
    failed.status = CalibrationStatus::kFailed;
    failed.message = e.what();
    return failed;
  }
}

// Detects every view of `set` (complete and partial views are kept), optionally runs OpenCV's
// detector for the count, and calibrates the same observations with each method (opencv5 lens
// model, no uncertainty); only the views of the most common image size are calibrated. A method
// that refuses the views (InputError: too few, too alike) gets a kFailed result carrying the
// message. Throws std::runtime_error for an unreadable image.
inline SetCalibration CalibrateRealSet(const std::string& datasets_dir, const RealCircleSet& set,
                                       const std::vector<CalibrationMethod>& methods,
                                       bool count_opencv) {
  SetCalibration sc;
  sc.set = set;
  if (count_opencv) sc.opencv_found = 0;
  // Views of another size come from another camera (OpenCV's circles12.png): only the most
  // common size is calibrated.
  std::map<std::pair<int, int>, std::vector<ViewObservations>> by_size;
  std::map<std::pair<int, int>, std::vector<std::pair<ViewObservations, ViewObservations>>> common;
  for (const std::string& f : set.files) {
    const std::string path = datasets_dir + "/" + set.folder + "/" + f;
    const cv::Mat gray = cv::imread(path, cv::IMREAD_GRAYSCALE);
    if (gray.empty()) throw std::runtime_error(path + ": cannot read");
    const DetectionResult r = DetectCircleGrid(gray, set.board, {}, path);
    if (r.status == DetectionStatus::kOk) ++sc.views_found;
    if (r.status == DetectionStatus::kPartial) ++sc.views_partial;
    if (r.status == DetectionStatus::kOk || r.status == DetectionStatus::kPartial) {
      by_size[{gray.cols, gray.rows}].push_back(r.observations);
    }
    if (count_opencv) {
      std::vector<cv::Point2f> pts;
      const bool found = OpenCvFindGrid(gray, set.board, &pts);
      sc.opencv_found += found;
      if (found && r.status != DetectionStatus::kOk) sc.missed.push_back(r.message);
      if (found && r.status == DetectionStatus::kOk) {
        ViewObservations cv_view;
        cv_view.source = path + " (opencv)";
        cv_view.image_width = gray.cols;
        cv_view.image_height = gray.rows;
        for (size_t k = 0; k < pts.size(); ++k) {
          CircleObservation c;
          c.index = int(k);
          c.center_px = Eigen::Vector2d(pts[k].x, pts[k].y);
          cv_view.circles.push_back(c);
        }
        common[{gray.cols, gray.rows}].emplace_back(r.observations, cv_view);
      }
    }
  }
  for (const auto& [size, views] : by_size) {
    if (views.size() > sc.observations.size()) {
      sc.image_size = Eigen::Vector2i(size.first, size.second);
      sc.observations = views;
    }
  }
  for (const auto& [size, views] : by_size) {
    if (Eigen::Vector2i(size.first, size.second) != sc.image_size) {
      sc.views_other_size += views.size();
    }
  }
  for (const auto& [ours, opencv] : common[{sc.image_size.x(), sc.image_size.y()}]) {
    sc.common_ours.push_back(ours);
    sc.common_opencv.push_back(opencv);
  }
  for (CalibrationMethod m : methods) {
    sc.results.push_back(CalibrateOrFail(m, set.board, sc.observations, sc.image_size));
  }
  return sc;
}

// kZhang on the views of `sc` that both detectors find complete (CalibrateRealSet with
// count_opencv), from our centres and from OpenCV's.
inline CommonViewsComparison CompareOnCommonViews(const SetCalibration& sc) {
  CommonViewsComparison c;
  c.views = sc.common_ours.size();
  c.ours = CalibrateOrFail(CalibrationMethod::kZhang, sc.set.board, sc.common_ours, sc.image_size);
  c.opencv =
      CalibrateOrFail(CalibrationMethod::kZhang, sc.set.board, sc.common_opencv, sc.image_size);
  return c;
}

}  // namespace circlemetry::testing
