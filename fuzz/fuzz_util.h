// Shared helpers of the libFuzzer targets (docs/fuzzing.md).
//
// A target feeds its input to one of our readers or detectors. A std::exception is that code's
// documented way of refusing bad input (InputError names the input) and ends the run quietly;
// everything else is a finding: a crash, a sanitizer report, a hang, an abort, an exception of
// another type, or a broken invariant that a target checks itself (CheckOrDie below, e.g. "what
// we write reads back").
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "circlemetry/core/camera.h"
#include "circlemetry/metrology/tracker_link.h"

namespace circlemetry::fuzz {

// FUZZ_VERBOSE=1 in the environment: targets print what each input did (for checking seeds).
bool Verbose();

// A std::exception ended the run: the code's rejection of the input, printed when Verbose().
// With FUZZ_STRICT=1 in the environment only an InputError counts as one (docs/conventions.md:
// bad input throws InputError) and any other exception type is a finding.
void NoteRejection(const std::exception& e);

// Runs `f`, taking a std::exception for a rejection (NoteRejection).
template <class F>
void RunExpectingRejection(F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    NoteRejection(e);
  }
}

// A broken invariant of our own code: prints `what` (and `detail`) and aborts, which libFuzzer
// reports as a crash with the input saved.
[[noreturn]] void Die(const std::string& what, const std::string& detail = "");
inline void CheckOrDie(bool ok, const std::string& what, const std::string& detail = "") {
  if (!ok) Die(what, detail);
}

// Round trip of an accepted input: the text `write()` produces must be accepted by the reader
// again, and writing what was read must give the same text (`reread(text)` reads and writes).
template <class Write, class Reread>
void CheckRoundTrip(const char* format, Write&& write, Reread&& reread) {
  std::string first, second;
  try {
    first = write();
  } catch (const std::exception& e) {
    Die(std::string(format) + ": the writer refuses what the reader accepted: " + e.what());
  }
  try {
    second = reread(first);
  } catch (const std::exception& e) {
    Die(std::string(format) + ": the reader refuses what the writer wrote: " + e.what(), first);
  }
  CheckOrDie(first == second, std::string(format) + ": writing what was read back changes it",
             first + "\n---- became ----\n" + second);
}

inline std::string AsString(const uint8_t* data, size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

// Image inputs -----------------------------------------------------------------------------------

// Largest decoded image the image targets accept (either side and pixels). OpenCV's decoders are
// not ours to fuzz and a header may announce any size; our detectors are, on small images.
constexpr int kMaxImageSide = 512;
constexpr long kMaxImagePixels = 512L * 512L;

// Width and height announced by the header of a PNG, JPEG, binary or ASCII PNM (P1-P6) or BMP
// file, without decoding it; false for any other format or a truncated header.
bool ImageHeaderSize(const uint8_t* data, size_t size, int* width, int* height);

// cv::imdecode(IMREAD_UNCHANGED) of a PNG, JPEG, PNM or BMP whose header announces at most
// kMaxImageSide per side and kMaxImagePixels in all; an empty Mat otherwise (too large, another
// format, or a file OpenCV cannot decode). The first call makes OpenCV and circlemetry's own
// loops single-threaded: libFuzzer runs one input at a time, and one thread is reproducible.
cv::Mat DecodeSmallImage(const uint8_t* data, size_t size);

// The camera of the image targets for a width x height image: opencv5 with fx = fy = 1.25 width,
// the principal point at the centre and the "mild" distortion of the default camera. The seed
// images are rendered with it at 320 x 240 (fuzz/make_corpus.sh).
Camera SmallCamera(int width, int height);

// The tracker coordinates of the sphere targets in the seed corpus/spheres_detect/gen_targets0.*
// (fuzz/make_corpus.sh prints them).
std::vector<TrackerTarget> SmallGearTargets();

}  // namespace circlemetry::fuzz
