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
};

struct ViewObservations {
  std::string source;  // image path or a name, for messages
  int image_width = 0;
  int image_height = 0;
  std::vector<CircleObservation>
      circles;  // sorted by index; a partial view lists only what it found
};

}  // namespace circlemetry
