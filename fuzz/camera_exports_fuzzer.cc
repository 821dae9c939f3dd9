// The readers of the camera exports (camera_exports.h): ROS camera_info YAML, COLMAP cameras.txt
// and Kalibr camchain YAML, and DetectCameraFileFormat. Any bytes, given to every reader: one
// format's seed mutates into another's (the two YAML formats share their syntax and differ by a
// key), and a selector byte would spend mutations on choosing instead of on the text. COLMAP and
// Kalibr are also asked for the second camera of a file ("2", "cam1"), the selection path.
//
// A camera that any of them accepted is written by all three writers. ROS and COLMAP hold every
// lens model exactly, so they may refuse nothing; Kalibr may refuse what radtan cannot hold, but
// not a camera its own reader accepted. Whatever is written must be detected as its format, read
// back as the same camera (COLMAP: up to the rounding of its half-pixel shift, camera_exports.h)
// and, written again, give the same text.
#include <cmath>
#include <limits>

#include "circlemetry/core/camera_exports.h"
#include "circlemetry/core/errors.h"
#include "fuzz_util.h"

using namespace circlemetry;

namespace {

struct Format {
  CameraFileFormat format;
  const char* label;
  const char* path;  // what DetectCameraFileFormat is given for the written text
};
constexpr Format kFormats[] = {
    {CameraFileFormat::kRosCameraInfo, "ROS camera_info", "camera_info.yaml"},
    {CameraFileFormat::kColmap, "COLMAP cameras.txt", "cameras.txt"},
    {CameraFileFormat::kKalibr, "Kalibr camchain", "camchain.yaml"},
};

// COLMAP's cx, cy pass through + 0.5 and - 0.5, each rounding by at most half an ulp.
bool SamePrincipalCoordinate(double a, double b) {
  return std::abs(a - b) <= 2 * std::numeric_limits<double>::epsilon() * (std::abs(a) + 1.0);
}

// Values, not bits: a -0.0 coefficient that COLMAP's OPENCV has no place for comes back as 0.0.
bool SameCamera(const Camera& a, const Camera& b, bool colmap) {
  if (a.model() != b.model() || a.width() != b.width() || a.height() != b.height()) return false;
  for (size_t i = 0; i < a.params().size(); ++i) {
    const bool principal = i == 2 || i == 3;
    const bool same = colmap && principal ? SamePrincipalCoordinate(a.params()[i], b.params()[i])
                                          : a.params()[i] == b.params()[i];
    if (!same) return false;
  }
  return true;
}

void CheckExports(const CameraFile& file, CameraFileFormat read_as) {
  for (const Format& f : kFormats) {
    std::string text;
    try {
      text = CameraFileString(file, f.format);
    } catch (const InputError& e) {
      if (f.format == CameraFileFormat::kKalibr && read_as != CameraFileFormat::kKalibr) continue;
      fuzz::Die(std::string(f.label) + ": the writer refuses a camera that the " +
                CameraFileFormatName(read_as) + " reader accepted: " + e.what());
    } catch (const std::exception& e) {
      fuzz::Die(std::string(f.label) + ": the writer threw " + e.what());
    }
    CameraFileFormat detected{};
    try {
      detected = DetectCameraFileFormat(f.path, text);
    } catch (const std::exception& e) {
      fuzz::Die(std::string(f.label) + ": no format detected for the written text: " + e.what(),
                text);
    }
    fuzz::CheckOrDie(detected == f.format,
                     std::string(f.label) + ": the written text is detected as " +
                         CameraFileFormatName(detected),
                     text);
    CameraFile back;
    try {
      back = ParseCameraFile(text, f.format, "written");
    } catch (const std::exception& e) {
      fuzz::Die(std::string(f.label) + ": the reader refuses what the writer wrote: " + e.what(),
                text);
    }
    fuzz::CheckOrDie(
        SameCamera(file.camera, back.camera, f.format == CameraFileFormat::kColmap),
        std::string(f.label) + ": the written camera reads back as another",
        file.camera.ToString() + "\n---- read back as ----\n" + back.camera.ToString());
    // From here on the file is stable. Only in its own format must it be so at once: Kalibr
    // keeps no camera name, so a ROS camera_name that became the rostopic is gone on reading.
    fuzz::CheckRoundTrip(
        f.label, [&] { return read_as == f.format ? text : CameraFileString(back, f.format); },
        [&f](const std::string& s) {
          return CameraFileString(ParseCameraFile(s, f.format, "written"), f.format);
        });
  }
}

void Try(const std::string& text, CameraFileFormat format, const char* source,
         const std::string& select) {
  CameraFile file;
  try {
    file = ParseCameraFile(text, format, source, select);
  } catch (const std::exception& e) {
    fuzz::NoteRejection(e);
    return;
  }
  if (fuzz::Verbose()) {
    std::fprintf(stderr, "accepted as %s%s%s: %s\n", CameraFileFormatName(format).c_str(),
                 select.empty() ? "" : " ", select.c_str(), file.camera.ToString().c_str());
  }
  CheckExports(file, format);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text = fuzz::AsString(data, size);
  fuzz::RunExpectingRejection([&] { DetectCameraFileFormat("fuzz.yaml", text); });
  Try(text, CameraFileFormat::kRosCameraInfo, "fuzz.yaml", "");
  Try(text, CameraFileFormat::kColmap, "fuzz.txt", "");
  Try(text, CameraFileFormat::kColmap, "fuzz.txt", "2");
  Try(text, CameraFileFormat::kKalibr, "fuzz.yaml", "");
  Try(text, CameraFileFormat::kKalibr, "fuzz.yaml", "cam1");
  return 0;
}
