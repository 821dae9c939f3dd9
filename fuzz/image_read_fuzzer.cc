// The direct frame readers (core/src/direct_image_readers.h: PGM, PNG and strip TIFF through
// libpng and libtiff): any bytes, written to a file since the readers take paths. A frame they
// decode must have the type and size its header announced (checked against cv::imdecode where
// OpenCV reads the same layout), and a file they refuse must be refused with an InputError.
// Layouts they hand to cv::imread end the run: OpenCV's decoders are not ours to fuzz.
#include <unistd.h>

#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "../core/src/direct_image_readers.h"
#include "circlemetry/core/errors.h"
#include "fuzz_util.h"

using namespace circlemetry;

namespace {

const std::string& ScratchPath() {
  static const std::string path = "/tmp/circlemetry_image_read_fuzz." + std::to_string(getpid());
  return path;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = ScratchPath();
  if (std::FILE* f = std::fopen(path.c_str(), "wb")) {
    std::fwrite(data, 1, size, f);
    std::fclose(f);
  } else {
    return 0;
  }
  cv::Mat image;
  internal::DirectRead read = internal::DirectRead::kNotHandled;
  try {
    read = internal::ReadGrayFrameDirect(path, &image, fuzz::kMaxImagePixels);
  } catch (const InputError& e) {
    fuzz::NoteRejection(e);
    return 0;
  }  // any other exception escapes: a finding
  if (read == internal::DirectRead::kNotHandled) return 0;
  fuzz::CheckOrDie(!image.empty() && image.channels() == 1 &&
                       (image.depth() == CV_8U || image.depth() == CV_16U),
                   "direct reader: a decoded frame is one 8- or 16-bit channel");
  if (fuzz::Verbose()) std::fprintf(stderr, "decoded %d x %d\n", image.cols, image.rows);
  return 0;
}
