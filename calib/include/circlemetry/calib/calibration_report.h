// Presenting calibration results: the side-by-side comparison table, report.json, camera-file
// records and per-view overlay images. Used by calib_circles; nothing here computes a calibration.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "circlemetry/calib/calibrate.h"
#include "circlemetry/calib/observations.h"
#include "circlemetry/core/camera_io.h"

namespace circlemetry {

// What the detector did with one input image, for the report.
struct ViewDetectionRecord {
  std::string source;
  std::string status;   // the detector's status name ("ok", "partial", "not_found", ...)
  std::string message;  // empty when ok
  int circles = 0;
  int circles_recovered = 0;     // of those, found where the lattice predicted a missed circle
  double mean_fit_rms_px = 0.0;  // mean contour-to-ellipse RMS of the detected circles
  double time_ms = 0.0;
};

// Table with one row per parameter (then rms_px) and, per result, its value, its σ (when the
// result carries an uncertainty) and its difference from results[0] ("ours").
std::string FormatCalibrationComparison(const std::vector<CalibrationResult>& results);

// report.json: {"format": "circlemetry.calibration_report/1", "results": [per method: camera,
// params by name, stddev, rms_px, status, history, uncertainty incl. projection, views with
// per-circle observed/predicted/residual/eccentricity, and for a zhang result run with
// check_unseeded_opencv its "unseeded_opencv" {run, reached_minimum, rms_px, params, time_s,
// note}], "differences_from_first": {...},
// "detection": [per view]}.
std::string CalibrationReportJson(const std::vector<CalibrationResult>& results,
                                  const std::vector<ViewDetectionRecord>& detection);

// The camera.json record of a result (camera, rms, method, views used/rejected, uncertainty,
// per-view poses and rms).
CameraFile CameraFileFromCalibration(const CalibrationResult& result);

// The view as BGR with, per circle, the fitted ellipse (green), the measured centre (red cross)
// and the residual (observed − predicted) scaled by `residual_scale` as a yellow line from the
// centre; a legend names the scale and the view's rms.
cv::Mat DrawCalibrationOverlay(const cv::Mat& image, const ViewObservations& observations,
                               const ViewResult& view, double residual_scale);

}  // namespace circlemetry
