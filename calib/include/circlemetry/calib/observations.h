// What a circle-grid detector hands to the calibration methods: per view, the measured centre of
// each detected circle, keyed by its board index (row-major, see board.h).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "circlemetry/core/conic.h"

namespace circlemetry {

struct CircleObservation {
  int index = -1;                   // board circle index, row·cols + col
  Eigen::Vector2d center_px{0, 0};  // measured centre of the circle's (distorted) image
  EllipseParams ellipse;            // fitted ellipse, for diagnostics and overlays
  double fit_rms_px = 0.0;          // RMS distance of the contour points to the fitted ellipse
  int num_edge_points = 0;
  // Relative precision of center_px, mrcal's convention (the .z of its observation triple): the
  // centre's noise σ is the nominal σ / weight, so every solver multiplies this observation's
  // residual by weight (its inverse variance scales by weight²). 1 = nominal; mrgingham's corners
  // at decimation level d have 2^−d. Must be finite and > 0: drop an outlier or missing
  // observation instead of giving it weight ≤ 0 (Calibrate() throws InputError naming the view).
  // kZhang (cv::calibrateCamera) cannot weight and ignores it.
  double weight = 1.0;
};

struct ViewObservations {
  std::string source;  // image path or a name, for messages
  int image_width = 0;
  int image_height = 0;
  std::vector<CircleObservation>
      circles;  // sorted by index; a partial view lists only what it found
};

}  // namespace circlemetry
