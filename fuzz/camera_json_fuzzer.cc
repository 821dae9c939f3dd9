// camera.json (ParseCameraJson): any bytes. An accepted camera must write back (CameraJsonString)
// to text that reads again and writes the same.
#include "circlemetry/core/camera_io.h"
#include "fuzz_util.h"

using namespace circlemetry;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text = fuzz::AsString(data, size);
  CameraFile file;
  try {
    file = ParseCameraJson(text, "fuzz.json");
  } catch (const std::exception& e) {
    fuzz::NoteRejection(e);
    return 0;
  }
  if (fuzz::Verbose()) std::fprintf(stderr, "accepted: %s\n", file.camera.info().name);
  fuzz::CheckRoundTrip(
      "camera.json", [&] { return CameraJsonString(file); },
      [](const std::string& s) { return CameraJsonString(ParseCameraJson(s, "written.json")); });
  return 0;
}
