// kMrcal: libmrcal's mrcal_optimize through its C API (docs/design.md#mrcal,
// docs/algorithms.md#mrcal).
//
// The board maps onto mrcal's single-spacing W×H grid directly: symmetric (i, j) → (row i, col j);
// asymmetric (i, j) at ((2j + i mod 2)·s, i·s) → dense (2·cols)×rows grid, col 2j + i mod 2, with
// the other half of the grid missing. Each observation's weight (CircleObservation::weight) is the
// .z of its triple, which mrcal uses exactly as we define it (the residual times the weight).
// Missing points get weight −1 and x = y = NaN, which both the C optimiser and mrcal 2.2's (buggy)
// seeding respect; we seed poses with our own solvePnP on the valid points anyway, so that the
// seeding cannot matter. A hexagonal board (rows s·√3/2 apart, columns s/2) is no single-spacing
// grid: mrcal cannot model it, and the run says so (kFailed with that reason, so a comparison
// table shows mrcal as not applicable).
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <stdexcept>

#include "calibrate_internal.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/mrcal_c.h"

namespace circlemetry::internal {
namespace {

bool Has(const std::vector<ParamGroup>& groups, ParamGroup g) {
  return std::find(groups.begin(), groups.end(), g) != groups.end();
}

}  // namespace

MrcalRunSummary RunMrcal(const CalibrationOptions& options, const BoardSpec& board,
                         const Eigen::Vector2i& image_size, double seed_focal_px,
                         std::vector<double>* params, PreparedViews* views, double* board_warp) {
  MrcalRunSummary summary;
  if (board.pattern == BoardPattern::kHexagonalCircles) {
    // Prefixed "mrcal: " by the caller.
    summary.message =
        "its board model is a grid with one spacing for rows and columns, so it "
        "cannot calibrate a " +
        ToString(board.pattern) + " board";
    return summary;
  }
  const LensModelInfo& info = GetLensModelInfo(options.lens_model);
  mrcal_lensmodel_t lensmodel;
  if (!mrcal_lensmodel_from_name(&lensmodel, info.mrcal_name) ||
      mrcal_lensmodel_num_params(&lensmodel) != info.num_params) {
    summary.message = std::string("mrcal does not know lens model ") + info.mrcal_name;
    return summary;
  }
  const bool fix_focal = Has(options.fixed_groups, ParamGroup::kFocal);
  const bool fix_center = Has(options.fixed_groups, ParamGroup::kPrincipalPoint);
  if (fix_focal != fix_center) {
    throw InputError(
        "calibration options: mrcal can hold only the whole core (focal length and "
        "principal point) fixed, not one of them");
  }
  const bool fix_core = fix_focal && fix_center;
  const bool fix_distortion = Has(options.fixed_groups, ParamGroup::kDistortion);
  if (fix_core && !options.initial_params) {
    throw InputError("calibration options: a fixed focal length needs initial_params");
  }

  const bool asymmetric = board.pattern == BoardPattern::kAsymmetricCircles;
  const int W = asymmetric ? 2 * board.cols : board.cols;
  const int H = board.rows;
  const int num_frames = static_cast<int>(views->bundle.size());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  // mrcal writes new outliers into the pool, so it gets its own copy built here.
  std::vector<mrcal_point3_t> pool(static_cast<size_t>(num_frames) * W * H);
  for (auto& p : pool) {
    p.x = nan;
    p.y = nan;
    p.z = -1.0;
  }
  int num_missing = static_cast<int>(pool.size());
  for (int f = 0; f < num_frames; ++f) {
    const BundleView& view = views->bundle[f];
    for (size_t k = 0; k < view.indices.size(); ++k) {
      const int i = view.indices[k] / board.cols, j = view.indices[k] % board.cols;
      const int col = asymmetric ? 2 * j + i % 2 : j;
      mrcal_point3_t& p = pool[(static_cast<size_t>(f) * H + i) * W + col];
      p.x = view.observed[k].x();
      p.y = view.observed[k].y();
      p.z = view.weight(k);
      --num_missing;
    }
  }

  std::vector<double> intrinsics(info.num_params, 0.0);
  if (options.initial_params) {
    if (static_cast<int>(options.initial_params->size()) != info.num_params) {
      throw InputError("calibration options: initial_params has the wrong length for " +
                       std::string(info.name));
    }
    intrinsics = *options.initial_params;
  } else {
    intrinsics[0] = intrinsics[1] = seed_focal_px;
    intrinsics[2] = 0.5 * (image_size.x() - 1);
    intrinsics[3] = 0.5 * (image_size.y() - 1);
  }

  // Seed: a pinhole solvePnP per view on the valid points only.
  const cv::Matx33d K(intrinsics[0], 0, intrinsics[2], 0, intrinsics[1], intrinsics[3], 0, 0, 1);
  std::vector<mrcal_pose_t> frames(num_frames);
  for (int f = 0; f < num_frames; ++f) {
    const BundleView& view = views->bundle[f];
    std::vector<cv::Point3d> obj;
    std::vector<cv::Point2d> img;
    for (size_t k = 0; k < view.indices.size(); ++k) {
      const int idx = view.indices[k];
      const Eigen::Vector3d X = board.CircleCenter(idx / board.cols, idx % board.cols);
      obj.emplace_back(X.x(), X.y(), 0.0);
      img.emplace_back(view.observed[k].x(), view.observed[k].y());
    }
    cv::Vec3d rvec, tvec;
    if (!cv::solvePnP(obj, img, K, cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_IPPE)) {
      summary.message = "solvePnP failed to seed a view";
      return summary;
    }
    cv::solvePnPRefineLM(obj, img, K, cv::noArray(), rvec, tvec);
    for (int k = 0; k < 3; ++k) {
      frames[f].r.xyz[k] = rvec[k];
      frames[f].t.xyz[k] = tvec[k];
    }
  }

  std::vector<mrcal_observation_board_t> observations(num_frames);
  for (int f = 0; f < num_frames; ++f) {
    observations[f].icam.intrinsics = 0;
    observations[f].icam.extrinsics = -1;  // the one camera sits at the reference
    observations[f].iframe = f;
  }
  const int imagersize[2] = {image_size.x(), image_size.y()};
  const mrcal_problem_constants_t constants = {0.1, 1e7};  // point ranges: unused without points
  mrcal_stats_t stats{};
  // mrcal's board warp, seeded flat; mrcal reads it whenever it is given, so it is passed only
  // when solved (otherwise the board is flat exactly as before).
  mrcal_calobject_warp_t warp{};
  const bool with_warp = options.estimate_board_warp;
  if (with_warp && board_warp == nullptr) {
    throw std::invalid_argument("RunMrcal: estimate_board_warp needs board_warp");
  }
  // Stage 1: core + frames with the distortion at its seed; stage 2: everything; stage 3 (warp on):
  // everything and the warp, started from the flat solution as mrcal-calibrate-cameras does.
  for (int stage = 0; stage < 3; ++stage) {
    mrcal_problem_selections_t selections{};
    selections.do_optimize_intrinsics_core = !fix_core;
    selections.do_optimize_intrinsics_distortions =
        stage >= 1 && !fix_distortion && info.num_distortion > 0;
    selections.do_optimize_extrinsics = false;
    selections.do_optimize_frames = true;
    selections.do_optimize_calobject_warp = stage == 2;
    // Off: apples to apples with OpenCV's objective; on: mrcal-calibrate-cameras' problem.
    selections.do_apply_regularization = options.mrcal_regularization;
    selections.do_apply_outlier_rejection = stage >= 1 && options.mrcal_outlier_rejection;
    if (stage == 1 && !selections.do_optimize_intrinsics_distortions) continue;
    if (stage == 2 && !with_warp) continue;
    stats =
        mrcal_optimize(nullptr, -1, nullptr, -1, intrinsics.data(), nullptr, frames.data(), nullptr,
                       with_warp ? &warp : nullptr, 1, 0, num_frames, 0, 0, observations.data(),
                       nullptr, num_frames, 0, pool.data(), &lensmodel, imagersize, selections,
                       &constants, board.spacing_mm, W, H, false, false);
    if (!(stats.rms_reproj_error__pixels >= 0.0) ||
        !std::all_of(intrinsics.begin(), intrinsics.end(),
                     [](double v) { return std::isfinite(v); })) {
      summary.message = "mrcal_optimize failed in stage " + std::to_string(stage + 1);
      return summary;
    }
  }
  *params = intrinsics;
  if (with_warp) {
    board_warp[0] = warp.x2;
    board_warp[1] = warp.y2;
  }
  for (int f = 0; f < num_frames; ++f) {
    for (int k = 0; k < 3; ++k) {
      views->bundle[f].pose[k] = frames[f].r.xyz[k];  // frames_toref = camera_from_board here
      views->bundle[f].pose[3 + k] = frames[f].t.xyz[k];
    }
  }
  summary.ok = true;
  summary.mrcal_rms_per_coordinate_px = stats.rms_reproj_error__pixels;
  summary.num_outliers = std::max(0, stats.Noutliers - num_missing);
  return summary;
}

}  // namespace circlemetry::internal
