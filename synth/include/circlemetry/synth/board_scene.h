// Synthetic circle-grid board views with exact ground truth (synth_board).
//
// The board is a plate (outline = circle extent plus `outline_margin_mm` on every side) carrying
// the grid of BoardSpec. Every boundary — the circles and the plate outline — is a 3-D curve pushed
// through pose and full camera model and sampled to < 1e-4 px, rasterised by area coverage, then
// blurred, noised and quantised (imaging.h). Truth per view is the pose and, per circle, the image
// of its true centre and the centre of its distorted image (the quasi-eccentricity every detector
// and calibration must remove), computed with calib/circle_image.h — the same code path the
// calibration methods use as their predicted measurement.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "circlemetry/calib/board.h"
#include "circlemetry/calib/observations.h"
#include "circlemetry/core/camera.h"
#include "circlemetry/synth/imaging.h"
#include "circlemetry/synth/projection.h"
#include "circlemetry/synth/raster.h"

namespace circlemetry::synth {

// Grey levels as fractions of full scale; which is used for board and circles follows polarity.
struct BoardLevels {
  double background = 0.30;  // outside the plate
  double light = 0.85;
  double dark = 0.12;
};

struct BoardRenderOptions {
  BoardLevels levels;
  double outline_margin_mm =
      -1.0;  // plate border beyond the outer circle centres; < 0: one spacing
  CurveSamplingOptions sampling;
  RasterOptions raster;
  ImagingOptions imaging;  // blur, noise, bit depth, seed

  // std::invalid_argument naming the first field out of range (levels, sampling, raster, imaging).
  void Validate() const;
};

// Per-circle and per-view truth.
struct BoardViewTruth {
  RigidPose camera_from_board;
  std::vector<Eigen::Vector2d> centers_px;          // distorted images of the true centres
  std::vector<Eigen::Vector2d> ellipse_centers_px;  // centres of the distorted images (conic fit)
  std::vector<Eigen::Vector2d> area_centroids_px;   // area centroids of the distorted images
};

struct BoardView {
  cv::Mat image;  // CV_8U or CV_16U
  BoardViewTruth truth;
};

// Truth alone (no image), e.g. to build expected measurements.
BoardViewTruth ComputeBoardTruth(const Camera& camera, const BoardSpec& board,
                                 const RigidPose& camera_from_board);

// What an unbiased detector reports for the view: each circle's ellipse_centers_px under its board
// index, without noise. For calibrating "from geometry" (bench_table2 mode (a), solver benchmarks).
ViewObservations ObservationsFromTruth(const Camera& camera, const BoardViewTruth& truth,
                                       const std::string& source);

// The ideal (pre-blur, pre-noise) irradiance image in DN, CV_32F.
cv::Mat RenderBoardIdeal(const Camera& camera, const BoardSpec& board,
                         const RigidPose& camera_from_board, const BoardRenderOptions& options);

// Renders one view. `view_index` keys the noise stream (so views of one seed differ). Throws
// std::invalid_argument if part of the board is behind the camera.
BoardView RenderBoardView(const Camera& camera, const BoardSpec& board,
                          const RigidPose& camera_from_board, const BoardRenderOptions& options,
                          int view_index = 0);

// Board-frame corners of the plate outline (z = 0), counter-clockwise as seen by the camera.
std::vector<Eigen::Vector3d> BoardOutline(const BoardSpec& board, double margin_mm);

// Pose sampling -------------------------------------------------------------------------------
struct BoardPoseSamplingOptions {
  double max_tilt_deg = 45.0;  // board normal vs optical axis
  double min_tilt_deg = 0.0;
  double max_inplane_deg = 15.0;  // rotation of the grid about its own normal
  // Working distance as a multiple of the distance at which the board spans `fill` of the frame.
  double fill = 0.6;
  double min_distance_factor = 0.9;
  double max_distance_factor = 1.3;
  double margin_px = 8.0;  // every circle at least this far inside the image
  int max_attempts_per_view = 2000;

  // std::invalid_argument naming the first field out of range.
  void Validate() const;
};

// N well-spread poses: tilts spread over [min, max] with azimuths on a golden-angle sequence and
// board centres spread over the frame, each with every circle (its whole image) inside the image.
// Deterministic in `seed`. Throws std::invalid_argument when the board cannot fit the frame.
std::vector<RigidPose> SampleBoardPoses(const Camera& camera, const BoardSpec& board, int n,
                                        uint64_t seed,
                                        const BoardPoseSamplingOptions& options = {});

// True when every circle's distorted image lies `margin_px` inside the image.
bool BoardCirclesInside(const Camera& camera, const BoardSpec& board, const RigidPose& pose,
                        double margin_px);

// Pose files: a JSON list of {"rvec": [3], "tvec": [3]} (camera_from_board, Rodrigues, mm), or an
// object {"poses": [...]}. Throws InputError naming the source and the entry.
std::vector<RigidPose> ParsePosesJson(const std::string& text, const std::string& source);
std::vector<RigidPose> ReadPosesJson(const std::string& path);
std::string PosesToJson(const std::vector<RigidPose>& poses);

// Board truth file -------------------------------------------------------------------------------
struct BoardTruthView {
  std::string file;
  BoardViewTruth truth;
};
// truth.json of synth_board (docs/design.md#synthetic-truth): {"format", "camera" (camera.json
// object), "board" (board.yaml fields), "render" (options), "views": [{file, rvec, tvec,
// centers_px, ellipse_centers_px, area_centroids_px}]}. camera_json is the camera.json text to
// embed.
std::string BoardTruthJson(const std::string& camera_json, const BoardSpec& board,
                           const BoardRenderOptions& options,
                           const std::vector<BoardTruthView>& views);

}  // namespace circlemetry::synth
