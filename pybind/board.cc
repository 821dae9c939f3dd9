// circlemetry.BoardSpec (board.yaml) with its BoardPattern and Polarity enums.
#include "circlemetry/calib/board.h"

#include "bindings.h"
#include "helpers.h"

namespace circlemetry::python {

void BindBoard(py::module_& m) {
  // The Python values are the names of the enum's table (enum_names.h), upper-cased.
  py::enum_<BoardPattern> pattern(m, "BoardPattern");
  BindEnumFromNames(pattern);
  py::enum_<Polarity> polarity(m, "Polarity");
  BindEnumFromNames(polarity);

  py::class_<BoardSpec> board(m, "BoardSpec", R"doc(
A circle-grid calibration board, as in board.yaml.

Symmetric circle (i, j) is at (j·s, i·s, 0); asymmetric (OpenCV's convention) at
((2j + i mod 2)·s, i·s, 0); hexagonal (BoofCV's CIRCLE_HEXAGONAL, six neighbours at s) at
((2j + (rows − 1 − i) mod 2)·s/2, i·s·√3/2, 0): the bottom row is never offset. A BoofCV target of
numRows × numCols grid positions is rows = numRows, cols = numCols / 2, spacing_mm = shapeDistance.
Circles are numbered row-major.

>>> board = BoardSpec(rows=9, cols=12, spacing_mm=10.0, diameter_mm=5.0)
>>> board.circle_centers().shape
(108, 3)
>>> BoardSpec(rows=1)
Traceback (most recent call last):
circlemetry.InputError: BoardSpec: rows must be >= 2, got 1
)doc");
  DefKeywordInit(
      board, [](const BoardSpec& b) { b.Validate("BoardSpec"); },
      "BoardSpec(**fields): the defaults of board.h, overridden by keyword; validated.");
  board.def_readwrite("rows", &BoardSpec::rows)
      .def_readwrite("cols", &BoardSpec::cols)
      .def_readwrite("spacing_mm", &BoardSpec::spacing_mm)
      .def_readwrite("diameter_mm", &BoardSpec::diameter_mm);
  board.def_property(
      "pattern", [](const BoardSpec& b) { return ToString(b.pattern); },
      [](BoardSpec& b, py::object v) {
        b.pattern = py::isinstance<py::str>(v) ? BoardPatternFromString(v.cast<std::string>())
                                               : v.cast<BoardPattern>();
      },
      "\"symmetric_circles\", \"asymmetric_circles\" or \"hexagonal_circles\" (a BoardPattern is "
      "accepted too).");
  board.def_property(
      "polarity", [](const BoardSpec& b) { return ToString(b.polarity); },
      [](BoardSpec& b, py::object v) {
        b.polarity = py::isinstance<py::str>(v) ? PolarityFromString(v.cast<std::string>())
                                                : v.cast<Polarity>();
      },
      "\"dark_on_light\" or \"light_on_dark\" (a Polarity is accepted too).");
  board.def_property_readonly("num_circles", &BoardSpec::NumCircles);
  board.def_property_readonly("radius_mm", &BoardSpec::radius_mm);
  board.def(
      "circle_centers", [](const BoardSpec& b) { return FromPoints3(b.CircleCenters()); },
      "Board-frame centres (N, 3), z = 0, row-major.\n\n"
      ">>> BoardSpec(rows=2, cols=2, spacing_mm=10, diameter_mm=5).circle_centers()[3]\n"
      "array([10., 10.,  0.])");
  board.def(
      "validate", [](const BoardSpec& b) { b.Validate("BoardSpec"); },
      "Raise ValueError naming the field when the board is unusable.\n\n"
      ">>> BoardSpec().validate()");
  board.def_static("load", &ReadBoardYaml, py::arg("path"),
                   "Read board.yaml; ValueError naming the file and field when invalid.\n\n"
                   ">>> board = BoardSpec.load('board.yaml')  # doctest: +SKIP");
  board.def_static("from_yaml", &ParseBoardYaml, py::arg("text"), py::arg("source") = "board.yaml",
                   "Parse board.yaml text.\n\n"
                   ">>> BoardSpec.from_yaml(BoardSpec(rows=4, cols=5).to_yaml()).cols\n"
                   "5");
  board.def(
      "to_yaml", [](const BoardSpec& b) { return BoardToYaml(b); },
      "board.yaml text.\n\n>>> 'rows: 9' in BoardSpec().to_yaml()\nTrue");
  board.def(
      "save", [](const BoardSpec& b, const std::string& path) { WriteBoardYaml(path, b); },
      py::arg("path"),
      "Write board.yaml atomically.\n\n>>> BoardSpec().save('board.yaml')  # doctest: +SKIP");
  SetFields(board, {"pattern", "rows", "cols", "spacing_mm", "diameter_mm", "polarity"});
}

}  // namespace circlemetry::python
