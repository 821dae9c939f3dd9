// Private to circlemetry_calib: pieces of Calibrate() shared between calibrate.cc and
// mrcal_calibration.cc.
#pragma once

#include <string>
#include <vector>

#include "calibrate_bundle.h"
#include "circlemetry/calib/calibrate.h"

namespace circlemetry::internal {

// The used views as bundle views (observations = measured centres, poses not yet set).
struct PreparedViews {
  std::vector<int> input_index;  // which input view each bundle view came from
  std::vector<BundleView> bundle;
  std::vector<std::string> rejection;  // per input view; empty = used
};

// mrcal_optimize on the prepared views, seeded with a pinhole `seed_focal_px` and the image centre,
// poses from solvePnP on each view's valid points, then staged: core + frames, then + distortion.
// On success fills `params` and the poses in `views->bundle`; otherwise returns a reason. With
// options.estimate_board_warp mrcal also solves its calobject_warp into `board_warp` (2 values,
// the same definition as BoardWarpBasis), in a third stage after the distortion.
struct MrcalRunSummary {
  bool ok = false;
  std::string message;
  double mrcal_rms_per_coordinate_px = 0.0;  // mrcal's own rms definition (per coordinate)
  int num_outliers = 0;                      // new outliers mrcal rejected (excl. missing points)
};
MrcalRunSummary RunMrcal(const CalibrationOptions& options, const BoardSpec& board,
                         const Eigen::Vector2i& image_size, double seed_focal_px,
                         std::vector<double>* params, PreparedViews* views, double* board_warp);

}  // namespace circlemetry::internal
