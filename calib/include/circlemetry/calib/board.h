// Circle-grid calibration boards (board.yaml, DESIGN.md "File formats").
//
// Symmetric circle (i, j) sits at (j·s, i·s, 0); asymmetric (OpenCV's convention, patternSize =
// (cols, rows)) at ((2j + i mod 2)·s, i·s, 0), for row i < rows and column j < cols. Circles are
// numbered row-major: index = i·cols + j.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace circlemetry {

enum class BoardPattern { kSymmetricCircles, kAsymmetricCircles };
enum class Polarity { kDarkOnLight, kLightOnDark };

struct BoardSpec {
  BoardPattern pattern = BoardPattern::kSymmetricCircles;
  int rows = 9;
  int cols = 12;
  double spacing_mm = 10.0;   // symmetric: centre distance; asymmetric: OpenCV's squareSize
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

  // Throws InputError naming `source` and the field when the spec is unusable (non-positive sizes,
  // circles that overlap, fewer than 2 rows or columns).
  void Validate(const std::string& source = "board") const;
};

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
