// board.yaml (ParseBoardYaml, BoardSpec::Validate): any bytes. An accepted board must write back
// (BoardToYaml) to text that reads again and writes the same, and give its circle centres.
#include "circlemetry/calib/board.h"
#include "fuzz_util.h"

using namespace circlemetry;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text = fuzz::AsString(data, size);
  BoardSpec board;
  try {
    board = ParseBoardYaml(text, "fuzz.yaml");
  } catch (const std::exception& e) {
    fuzz::NoteRejection(e);
    return 0;
  }
  if (fuzz::Verbose()) {
    std::fprintf(stderr, "accepted: %s %d x %d\n", ToString(board.pattern).c_str(), board.rows,
                 board.cols);
  }
  fuzz::CheckRoundTrip(
      "board.yaml", [&] { return BoardToYaml(board); },
      [](const std::string& s) { return BoardToYaml(ParseBoardYaml(s, "written.yaml")); });
  // The geometry of a valid board; huge boards (rows · cols in the millions) are valid but not
  // worth the fuzzer's time.
  if (static_cast<long>(board.rows) * board.cols <= 10000) {
    const Eigen::Vector2d extent = board.Extent();
    fuzz::CheckOrDie(extent.allFinite() && (extent.array() >= 0).all(),
                     "board.yaml: a valid board has a finite, non-negative extent");
  }
  return 0;
}
