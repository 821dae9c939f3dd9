// Private to circlemetry_calib: the start of kZhang, kIterate and kExact (docs/calibration.md
// "The start"). A closed-form pinhole estimate, one pose per view from it, then the plain bundle
// adjustment of calibrate_bundle.h on the measured centres (projected-centre model, flat board),
// with the model grown in stages: the poses alone, then + focal lengths and distortion, then
// + principal point.
// cv::calibrateCamera frees everything at once from a distortion-free guess and on wide,
// strongly distorted lenses stops far from the minimum; growing the model keeps each stage's
// start inside its basin.
#pragma once

#include <Eigen/Core>
#include <opencv2/core/types.hpp>
#include <string>
#include <vector>

#include "calibrate_bundle.h"
#include "circlemetry/calib/board.h"
#include "circlemetry/calib/calibrate.h"

namespace circlemetry::internal {

// The homography H (‖H‖_F = 1) with to[k] ~ H · from[k], from at least 4 pairs: the normalised
// DLT (Hartley), i.e. the null vector of the normal matrix of the linear constraints on both point
// sets moved to their centroids and scaled to mean distance √2. cv::findHomography refines that
// by iterations on the geometric error, most of its time, which the closed-form seed and the
// pose-diversity check do not need.
Eigen::Matrix3d PlaneHomography(const std::vector<Eigen::Vector2d>& from,
                                const std::vector<Eigen::Vector2d>& to);

// The measured centres of `views` as OpenCV's calibration point lists (float, board z = 0): what
// cv::initCameraMatrix2D and cv::calibrateCamera take.
struct OpenCvPoints {
  std::vector<std::vector<cv::Point3f>> object;
  std::vector<std::vector<cv::Point2f>> image;
};
OpenCvPoints ToOpenCvPoints(const BoardSpec& board, const std::vector<BundleView>& views);

struct StartSummary {
  bool ok = false;
  std::string message;  // why not, when !ok
  double rms_px = 0.0;  // measured centres against the projected centres at the start
  int iterations = 0;   // Ceres iterations over all stages
  int stages = 0;       // bundle stages run
};

// `params` in: empty for the closed-form seed (fx = fy from Zhang's closed form, principal
// point at the image centre, no distortion), or a seed in the lens model's order (the user's
// initial_params); out: the start. Poses go into `views`; their observations are not changed.
// `fixed_param_indices` stay at their seed values in every stage. Uses options.lens_model,
// num_threads and progress.
StartSummary SolveStart(const CalibrationOptions& options, const BoardSpec& board,
                        const Eigen::Vector2i& image_size,
                        const std::vector<int>& fixed_param_indices, std::vector<double>* params,
                        std::vector<BundleView>* views);

}  // namespace circlemetry::internal
