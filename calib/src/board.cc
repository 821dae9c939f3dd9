#include "circlemetry/calib/board.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"
#include "circlemetry/core/limits.h"

namespace circlemetry {

Eigen::Vector3d BoardSpec::CircleCenter(int row, int col) const {
  switch (pattern) {
    case BoardPattern::kSymmetricCircles:
      return {col * spacing_mm, row * spacing_mm, 0.0};
    case BoardPattern::kAsymmetricCircles:
      return {(2 * col + row % 2) * spacing_mm, row * spacing_mm, 0.0};
    case BoardPattern::kHexagonalCircles: {
      const int offset = (rows - 1 - row) % 2;  // BoofCV prints its row 0 at the bottom
      return {(2 * col + offset) * 0.5 * spacing_mm, row * spacing_mm * (0.5 * std::sqrt(3.0)),
              0.0};
    }
  }
  throw std::invalid_argument("BoardSpec: unknown pattern");
}

double BoardSpec::NearestCenterDistance() const {
  return pattern == BoardPattern::kAsymmetricCircles ? spacing_mm * std::sqrt(2.0) : spacing_mm;
}

std::vector<Eigen::Vector3d> BoardSpec::CircleCenters() const {
  std::vector<Eigen::Vector3d> c;
  c.reserve(NumCircles());
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) c.push_back(CircleCenter(i, j));
  return c;
}

Eigen::Vector2d BoardSpec::Extent() const {
  Eigen::Vector2d m(0, 0);
  for (const auto& c : CircleCenters()) m = m.cwiseMax(c.head<2>());
  return m;
}

void BoardSpec::Validate(const std::string& source) const {
  auto fail = [&](const std::string& what) { throw InputError(source + ": " + what); };
  if (rows < 2) fail("rows must be >= 2, got " + std::to_string(rows));
  if (cols < 2) fail("cols must be >= 2, got " + std::to_string(cols));
  // Bounds on the work a spec can ask for: a grid beyond these has circles too small to measure
  // on any sensor we support (kMaxImageSide px across), and its ordering would run for minutes.
  if (rows > limits::kMaxBoardSide) {
    fail("rows " + std::to_string(rows) + " exceeds " + std::to_string(limits::kMaxBoardSide));
  }
  if (cols > limits::kMaxBoardSide) {
    fail("cols " + std::to_string(cols) + " exceeds " + std::to_string(limits::kMaxBoardSide));
  }
  if (rows * cols > limits::kMaxBoardCircles) {
    fail("rows x cols = " + std::to_string(rows * cols) + " circles exceeds " +
         std::to_string(limits::kMaxBoardCircles));
  }
  if (!(spacing_mm > 0.0) || !std::isfinite(spacing_mm)) fail("spacing_mm must be positive");
  if (!(diameter_mm > 0.0) || !std::isfinite(diameter_mm)) fail("diameter_mm must be positive");
  // Circles must not touch their nearest neighbours (asymmetric: the diagonal ones).
  const double nearest = NearestCenterDistance();
  if (diameter_mm >= nearest) {
    fail("diameter_mm " + std::to_string(diameter_mm) + " >= nearest centre distance " +
         std::to_string(nearest) + ": circles would overlap");
  }
}

std::string ToString(BoardPattern p) { return EnumName(p); }
std::string ToString(Polarity p) { return EnumName(p); }
BoardPattern BoardPatternFromString(const std::string& s) { return EnumFromName<BoardPattern>(s); }
Polarity PolarityFromString(const std::string& s) { return EnumFromName<Polarity>(s); }

BoardSpec ParseBoardYaml(const std::string& text, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw InputError(source + ": malformed YAML: " + e.what());
  }
  if (!root.IsMap()) throw InputError(source + ": expected a YAML mapping of board fields");
  BoardSpec b;
  auto field = [&](const char* key, bool required) -> YAML::Node {
    YAML::Node n = root[key];
    if (!n && required) throw InputError(source + ": missing field '" + key + "'");
    return n;
  };
  try {
    if (auto n = field("pattern", true)) b.pattern = BoardPatternFromString(n.as<std::string>());
    b.rows = field("rows", true).as<int>();
    b.cols = field("cols", true).as<int>();
    b.spacing_mm = field("spacing_mm", true).as<double>();
    b.diameter_mm = field("diameter_mm", true).as<double>();
    if (auto n = field("polarity", false)) b.polarity = PolarityFromString(n.as<std::string>());
  } catch (const YAML::Exception& e) {
    throw InputError(source + ": bad field value: " + e.what());
  } catch (const InputError& e) {
    throw InputError(source + ": " + e.what());
  }
  b.Validate(source);
  return b;
}

BoardSpec ReadBoardYaml(const std::string& path) {
  return ParseBoardYaml(ReadTextFile(path), path);
}

std::string BoardToYaml(const BoardSpec& b) {
  std::ostringstream s;
  s.precision(17);
  s << "pattern: " << ToString(b.pattern) << "\nrows: " << b.rows << "\ncols: " << b.cols
    << "\nspacing_mm: " << b.spacing_mm << "\ndiameter_mm: " << b.diameter_mm
    << "\npolarity: " << ToString(b.polarity) << "\n";
  return s.str();
}

void WriteBoardYaml(const std::string& path, const BoardSpec& b) {
  WriteFileAtomic(path, BoardToYaml(b));
}

}  // namespace circlemetry
