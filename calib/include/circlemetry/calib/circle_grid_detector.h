// Circle-grid detection: every circle of a symmetric or asymmetric board in a full-resolution view,
// measured as the centre of a HyperLS ellipse fitted to sub-pixel edge points, and labelled with
// its board index.
//
// Pipeline (docs/detection.md):
//   1. coarse candidates: elliptic blobs on a reduced image at several thresholds
//   (blob_candidates.h);
//   2. per candidate, in parallel: edge points along the ellipse normals by the area rule, HyperLS
//      fit, outlier rejection (circle_edge_refiner.h);
//   3. board indices by lattice growing and placement on the board (grid_ordering.h);
//   4. board circles still missing are looked for where the labelled lattice predicts them.
// If the view is not found at the first coarse scale, it is retried at finer ones.
//
//   BoardSpec board = ReadBoardYaml("board.yaml");
//   DetectionResult r = DetectCircleGrid(image, board, {}, "view03.png");
//   if (!r.ok()) std::cerr << r.message << "\n";   // names the view and says why
//   else use(r.observations);                       // sorted by board index
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "circlemetry/calib/blob_candidates.h"
#include "circlemetry/calib/board.h"
#include "circlemetry/calib/circle_edge_refiner.h"
#include "circlemetry/calib/grid_ordering.h"
#include "circlemetry/calib/observations.h"
#include "circlemetry/core/enum_names.h"

namespace circlemetry {

enum class DetectionStatus {
  kOk,                 // all board circles found and labelled
  kNotFound,           // no grid: too few circles or no lattice among them
  kPartial,            // some circles, labels certain (observations lists only those)
  kAmbiguousOrdering,  // a partial lattice that could sit in several places on the board
  kBoardMismatch,      // a grid, but not the one board.yaml describes
};
template <>
struct EnumNameTable<DetectionStatus> {
  static constexpr std::string_view kWhat = "detection status";
  static constexpr std::array<std::pair<DetectionStatus, std::string_view>, 5> kNames = {{
      {DetectionStatus::kOk, "ok"},
      {DetectionStatus::kNotFound, "not_found"},
      {DetectionStatus::kPartial, "partial"},
      {DetectionStatus::kAmbiguousOrdering, "ambiguous_ordering"},
      {DetectionStatus::kBoardMismatch, "board_mismatch"},
  }};
};
std::string ToString(DetectionStatus s);

struct DetectorOptions {
  BlobCandidateOptions blobs;
  CircleEdgeOptions edges;
  GridOrderingOptions ordering;
  // When a coarse scale finds no complete grid (circles too small to show there, for instance),
  // try again at half the reduction, as long as the coarse image's long side stays within
  // max_retry_coarse_size px; the most complete attempt is returned.
  bool retry_at_finer_scale = true;
  int max_retry_coarse_size = 2500;
  // When the lattice is found but some board circles are missing, look for each at the place and
  // size the labelled neighbours predict (a faded circle can miss every coarse threshold level
  // while its contour is still clear at full resolution).
  bool recover_missing_circles = true;
  // A view whose circles are larger or smaller relative to their spacing than the board spec's
  // diameter_mm / spacing_mm by more than this fraction is a board mismatch: the spec describes
  // another board. Edge fits measure the ratio to well under 1 %, but printed boards and
  // diameters taken from a drawing are off by up to ~15 % (real sets in the tests), so only a
  // larger difference refuses the view; DetectionStats::circle_size_ratio reports it always.
  double max_circle_size_mismatch = 0.25;
  bool parallel = true;  // refine circles on the thread pool (core/parallel.h); false: serially

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

struct DetectionStats {
  int downscale = 1;          // coarse reduction factor of the final attempt
  int candidates = 0;         // coarse blobs
  int circles_fitted = 0;     // candidates whose contour fit was accepted
  int circles_rejected = 0;   // … and rejected (not elliptic, low contrast, …)
  int circles_recovered = 0;  // missed by the coarse stage, found where the lattice predicted them
  int lattice_size = 0;
  int attempts = 1;
  // Measured / specified circle size relative to the spacing (1 for a board that matches its
  // spec; 0 when not measured).
  double circle_size_ratio = 0.0;
  double time_candidates_ms = 0, time_refine_ms = 0, time_ordering_ms = 0, time_recovery_ms = 0,
         time_total_ms = 0;
};

struct DetectionResult {
  DetectionStatus status = DetectionStatus::kNotFound;
  std::string message;               // empty when kOk; otherwise names the view and the reason
  ViewObservations observations;     // labelled circles (kOk, kPartial)
  bool orientation_by_rule = false;  // grid_ordering.h's orientation rule chose among symmetries
  DetectionStats stats;
  bool ok() const { return status == DetectionStatus::kOk; }
};

// `image`: CV_8UC1 or CV_16UC1 (CV_8UC3/CV_16UC3 are converted to gray). Throws InputError naming
// `source` for an empty image, an unsupported type or an invalid board.
DetectionResult DetectCircleGrid(const cv::Mat& image, const BoardSpec& board,
                                 const DetectorOptions& options = {},
                                 const std::string& source = "image");

// Reads `path` (8 or 16 bit, kept at its depth) and detects; throws InputError naming the file when
// it cannot be read.
DetectionResult DetectCircleGridInFile(const std::string& path, const BoardSpec& board,
                                       const DetectorOptions& options = {});

}  // namespace circlemetry
