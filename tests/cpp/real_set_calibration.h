// Calibration of the real circle-grid sets (real_circle_sets.h) with every method on our own
// detections (header-only: shared by calib_e2e_test and bench/calib_real).
#pragma once

#include <map>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <string>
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
};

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
      sc.opencv_found += OpenCvFindGrid(gray, set.board, &pts);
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
  for (CalibrationMethod m : methods) {
    CalibrationOptions o;
    o.method = m;
    o.compute_uncertainty = false;
    try {
      sc.results.push_back(Calibrate(o, set.board, sc.observations, sc.image_size));
    } catch (const InputError& e) {  // e.g. too few views, or views too alike
      CalibrationResult failed;
      failed.method = m;
      failed.status = CalibrationStatus::kFailed;
      failed.message = e.what();
      sc.results.push_back(failed);
    }
  }
  return sc;
}

}  // namespace circlemetry::testing
