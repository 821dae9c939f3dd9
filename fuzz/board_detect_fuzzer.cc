// Circle-grid detection (DetectCircleGrid) on a small image. Input: one byte choosing the board,
// then an encoded image (PNG, JPEG, PNM or BMP; at most 512 x 512, fuzz_util.h). The byte's low
// three bits pick one of the boards below (6 and 7: the first), so the orderings of all three
// patterns and both polarities are reached from the same images.
#include "circlemetry/calib/circle_grid_detector.h"
#include "fuzz_util.h"

using namespace circlemetry;

namespace {

BoardSpec Board(BoardPattern pattern, int rows, int cols, Polarity polarity) {
  BoardSpec b;
  b.pattern = pattern;
  b.rows = rows;
  b.cols = cols;
  b.spacing_mm = 20.0;
  b.diameter_mm = 10.0;
  b.polarity = polarity;
  return b;
}

// The boards of the seed images (fuzz/make_corpus.sh renders them).
const BoardSpec kBoards[6] = {
    Board(BoardPattern::kSymmetricCircles, 4, 5, Polarity::kDarkOnLight),
    Board(BoardPattern::kAsymmetricCircles, 5, 3, Polarity::kDarkOnLight),
    Board(BoardPattern::kHexagonalCircles, 5, 3, Polarity::kDarkOnLight),
    Board(BoardPattern::kSymmetricCircles, 4, 5, Polarity::kLightOnDark),
    Board(BoardPattern::kAsymmetricCircles, 5, 3, Polarity::kLightOnDark),
    Board(BoardPattern::kHexagonalCircles, 5, 3, Polarity::kLightOnDark),
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const int selector = data[0] & 7;
  const BoardSpec& board = kBoards[selector < 6 ? selector : 0];
  const cv::Mat image = fuzz::DecodeSmallImage(data + 1, size - 1);
  if (image.empty()) return 0;
  DetectorOptions options;
  options.parallel = false;  // one thread: reproducible, and libFuzzer runs one input at a time
  fuzz::RunExpectingRejection([&] {
    const DetectionResult r = DetectCircleGrid(image, board, options, "fuzz");
    if (fuzz::Verbose()) {
      std::fprintf(stderr, "%s %dx%d type %d: %s, %zu circles (%d candidates) %s\n",
                   ToString(board.pattern).c_str(), image.cols, image.rows, image.type(),
                   ToString(r.status).c_str(), r.observations.circles.size(), r.stats.candidates,
                   r.message.c_str());
    }
    // observations.h: labelled circles sorted by board index, each index once.
    int previous = -1;
    for (const auto& c : r.observations.circles) {
      fuzz::CheckOrDie(c.index > previous && c.index < board.NumCircles(),
                       "DetectCircleGrid: circle indices not increasing within the board");
      fuzz::CheckOrDie(c.center_px.allFinite(), "DetectCircleGrid: a non-finite circle centre");
      previous = c.index;
    }
  });
  return 0;
}
