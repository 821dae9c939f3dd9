// mrcal .cameramodel (ParseMrcalCameraModel, i.e. libmrcal's reader and our checks): any bytes. An
// accepted camera must write back (MrcalCameraModelString) to text that reads again and writes
// the same.
#include "circlemetry/core/camera_io.h"
#include "fuzz_util.h"

using namespace circlemetry;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text = fuzz::AsString(data, size);
  CameraFile file;
  try {
    file = ParseMrcalCameraModel(text, "fuzz.cameramodel");
  } catch (const std::exception& e) {
    fuzz::NoteRejection(e);
    return 0;
  }
  if (fuzz::Verbose()) std::fprintf(stderr, "accepted: %s\n", file.camera.info().name);
  fuzz::CheckRoundTrip(
      ".cameramodel", [&] { return MrcalCameraModelString(file); },
      [](const std::string& s) {
        return MrcalCameraModelString(ParseMrcalCameraModel(s, "written.cameramodel"));
      });
  return 0;
}
