// Where the board circles that the coarse stage missed should be, from the labelled ones around
// them. A faded circle (glare, uneven print) or one at the edge of the threshold range can escape
// every threshold level while its contour is still plain at full resolution; the lattice already
// labelled says where to look, and the edge refiner decides whether a circle is there.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "circlemetry/calib/board.h"
#include "circlemetry/core/conic.h"

namespace circlemetry {

struct PredictedCircle {
  int index = -1;         // board index
  EllipseParams ellipse;  // predicted image of the circle's outline, px
  double spacing_px = 0;  // local distance to the nearest board neighbour in the image
};

// `labelled_index[k]` is the board index of the circle centred at `labelled_center[k]`. For every
// board index not among them, a homography board → image is fitted to the `neighbours` labelled
// circles nearest to it on the board (perspective and, locally, lens distortion follow), and the
// circle's outline is carried through it. Circles whose prediction leaves the image (by more than
// its radius) or has fewer than 4 labelled circles around it (within 3 spacings) are not predicted.
std::vector<PredictedCircle> PredictMissingCircles(
    const BoardSpec& board, const std::vector<int>& labelled_index,
    const std::vector<Eigen::Vector2d>& labelled_center, int image_width, int image_height,
    int neighbours = 8);

}  // namespace circlemetry
