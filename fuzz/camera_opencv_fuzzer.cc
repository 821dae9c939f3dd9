// OpenCV FileStorage camera files (ParseOpenCVCamera: YAML, XML or JSON, as cv::FileStorage reads
// them from memory, and our checks): any bytes. An accepted camera must write back
// (OpenCVCameraString, YAML and XML) to text that reads again and writes the same.
#include "circlemetry/core/camera_io.h"
#include "fuzz_util.h"

using namespace circlemetry;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text = fuzz::AsString(data, size);
  CameraFile file;
  try {
    file = ParseOpenCVCamera(text, "fuzz.yml");
  } catch (const std::exception& e) {
    fuzz::NoteRejection(e);
    return 0;
  }
  if (fuzz::Verbose()) std::fprintf(stderr, "accepted: %s\n", file.camera.info().name);
  for (const bool xml : {false, true}) {
    fuzz::CheckRoundTrip(
        xml ? "OpenCV XML" : "OpenCV YAML", [&] { return OpenCVCameraString(file, xml); },
        [xml](const std::string& s) {
          return OpenCVCameraString(ParseOpenCVCamera(s, "written"), xml);
        });
  }
  return 0;
}
