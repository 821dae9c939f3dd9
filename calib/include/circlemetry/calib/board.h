// Circle-grid calibration boards (board.yaml, docs/design.md#board).
//
// Board frame: x to the right and y down on the printed side as seen from the front, z into the
// board, origin at circle (0, 0) (the top-left circle). For row i < rows and column j < cols:
//   symmetric   circle (i, j) at (j·s, i·s, 0);
//   asymmetric  (OpenCV's convention, patternSize = (cols, rows)) at ((2j + i mod 2)·s, i·s, 0);
//   hexagonal   (BoofCV's CIRCLE_HEXAGONAL, a triangular lattice: every inner circle has six
//               neighbours at distance s) at ((2j + o_i)·s/2, i·s·√3/2, 0) with the row offset
//               o_i = (rows − 1 − i) mod 2: the bottom row is never offset, rows alternate upwards.
// Circles are numbered row-major: index = i·cols + j.
//
// A BoofCV hexagonal target of numRows × numCols grid positions (a circle where row + col is even,
// BoofCV's row 0 printed at the bottom) is rows = numRows, cols = numCols / 2 (numCols must be
// even), spacing_mm = shapeDistance (the centre distance of neighbours), diameter_mm = shapeSize.
// Our row i is BoofCV's row numRows − 1 − i, our column j its grid column 2j + o_i. (The bottom-up
// printing is why the offset counts from the bottom: with an even number of rows, offsetting the
// top row instead would describe the target's mirror image, which no view of it matches.)
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "circlemetry/core/enum_names.h"

namespace circlemetry {

enum class BoardPattern { kSymmetricCircles, kAsymmetricCircles, kHexagonalCircles };
template <>
struct EnumNameTable<BoardPattern> {
  static constexpr std::string_view kWhat = "pattern";
  static constexpr std::array<std::pair<BoardPattern, std::string_view>, 3> kNames = {{
      {BoardPattern::kSymmetricCircles, "symmetric_circles"},
      {BoardPattern::kAsymmetricCircles, "asymmetric_circles"},
      {BoardPattern::kHexagonalCircles, "hexagonal_circles"},
  }};
};
enum class Polarity { kDarkOnLight, kLightOnDark };
template <>
struct EnumNameTable<Polarity> {
  static constexpr std::string_view kWhat = "polarity";
  static constexpr std::array<std::pair<Polarity, std::string_view>, 2> kNames = {{
      {Polarity::kDarkOnLight, "dark_on_light"},
      {Polarity::kLightOnDark, "light_on_dark"},
  }};
};

struct BoardSpec {
  BoardPattern pattern = BoardPattern::kSymmetricCircles;
  int rows = 9;
  int cols = 12;
  // symmetric and hexagonal: centre distance of neighbours; asymmetric: OpenCV's squareSize (half
  // the distance of two circles in one row).
  double spacing_mm = 10.0;
  double diameter_mm = 5.0;
  Polarity polarity = Polarity::kDarkOnLight;

  int NumCircles() const { return rows * cols; }
  // Board-frame centre (z = 0) of circle (row, col).
  Eigen::Vector3d CircleCenter(int row, int col) const;
  // All centres, row-major.
  std::vector<Eigen::Vector3d> CircleCenters() const;
  double radius_mm() const { return 0.5 * diameter_mm; }
  // Extent of the circle centres in the board plane (max x, max y).
  Eigen::Vector2d Extent() const;

  // Distance of a circle's nearest neighbours: s (symmetric, hexagonal) or s·√2 (asymmetric).
  double NearestCenterDistance() const;

  // Throws InputError naming `source` and the field when the spec is unusable (non-positive sizes,
  // circles that overlap or touch, fewer than 2 rows or columns).
  void Validate(const std::string& source = "board") const;
};

// "symmetric_circles", "asymmetric_circles", "hexagonal_circles" (board.yaml `pattern:`).
std::string ToString(BoardPattern p);
std::string ToString(Polarity p);
BoardPattern BoardPatternFromString(const std::string& s);  // throws InputError
Polarity PolarityFromString(const std::string& s);          // throws InputError

// board.yaml I/O. Read validates and throws InputError naming the file and the field.
BoardSpec ReadBoardYaml(const std::string& path);
BoardSpec ParseBoardYaml(const std::string& text, const std::string& source = "board.yaml");
std::string BoardToYaml(const BoardSpec& board);
void WriteBoardYaml(const std::string& path, const BoardSpec& board);  // atomic

}  // namespace circlemetry
