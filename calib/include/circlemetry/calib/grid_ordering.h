// Board indices for detected circle centres: which circle of a symmetric, asymmetric or hexagonal
// grid each point is, robust to perspective and strong lens distortion.
//
// The points are grown into a lattice from a seed whose nearest neighbours form the lattice's star
// (square lattices: a cross of four; the hexagonal board's triangular lattice: three opposite pairs
// 60° apart); every further node is predicted from the already labelled ones (linear extrapolation
// along its row or column, else a parallelogram), so the prediction follows a curved, foreshortened
// grid. The asymmetric pattern is the same square lattice turned by 45° (its nearest neighbours are
// the diagonal ones); the hexagonal pattern has the same integer cells (2j + i mod 2, i) with a
// triangular metric. The lattice is then placed on the board: every proper rotation of the lattice
// (4 by 90° for square lattices, 6 by 60° for the triangular one; never a mirror image: a board
// seen from the front is not mirrored) and shift that maps the found points onto board circles is
// a candidate.
//
// Orientation rule. Where the board's own symmetry leaves several placements (symmetric grids:
// 180°, and 90° when rows == cols; asymmetric and hexagonal grids with an even number of rows:
// 180°), the one whose column direction (+x on the board) points closest to the image +x axis wins,
// so index 0 is the top-left-most circle of a roughly upright board. This is consistent within a
// view, which is all single-camera calibration needs; across cameras it is only consistent if the
// views agree on "up".
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "circlemetry/calib/board.h"
#include "circlemetry/core/enum_names.h"

namespace circlemetry {

enum class GridOrderingStatus {
  kOk,                // every board circle found and labelled
  kPartial,           // a certain labelling of a subset
  kPartialAmbiguous,  // a lattice that fits the board in several places: no labels
  kNoLattice,         // no seed grew into a lattice of ≥ 4 points
  kBoardMismatch,     // a lattice that fits the board nowhere (too large, other shape)
};
template <>
struct EnumNameTable<GridOrderingStatus> {
  static constexpr std::string_view kWhat = "grid ordering status";
  static constexpr std::array<std::pair<GridOrderingStatus, std::string_view>, 5> kNames = {{
      {GridOrderingStatus::kOk, "ok"},
      {GridOrderingStatus::kPartial, "partial"},
      {GridOrderingStatus::kPartialAmbiguous, "partial_ambiguous"},
      {GridOrderingStatus::kNoLattice, "no_lattice"},
      {GridOrderingStatus::kBoardMismatch, "board_mismatch"},
  }};
};
std::string ToString(GridOrderingStatus s);

struct GridOrderingOptions {
  double prediction_tolerance = 0.3;  // of the predicted step length
  double max_radius_ratio = 2.5;  // neighbours' sizes may differ by this factor (big origin dots)
  int max_seeds = 6;              // seeds tried before giving up

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

struct GridOrderingResult {
  GridOrderingStatus status = GridOrderingStatus::kNoLattice;
  std::string message;
  std::vector<int> board_index;      // per input point: row·cols + col, or −1
  int lattice_size = 0;              // points in the grown lattice
  int placements = 0;                // board positions the lattice fits (before the symmetry rule)
  bool orientation_by_rule = false;  // the orientation rule above had to choose
  bool ok() const { return status == GridOrderingStatus::kOk; }
};

// `centers` are circle centres in pixels; `radii` their rough sizes (same length, or empty).
GridOrderingResult OrderCircleGrid(const std::vector<Eigen::Vector2d>& centers,
                                   const std::vector<double>& radii, const BoardSpec& board,
                                   const GridOrderingOptions& options = {});

}  // namespace circlemetry
