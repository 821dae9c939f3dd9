// convert_camera: a calibrated camera from any camera file to another format (camera_exports.h,
// docs/calibration.md#exports). Reading, converting and the refusals are library code.
#include <cctype>
#include <filesystem>
#include <string>

#include "circlemetry/core/camera_exports.h"
#include "circlemetry/core/camera_io.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"
#include "cli_common.h"

using namespace circlemetry;

namespace {

constexpr const char* kTool = "convert_camera";

std::string LowerExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

int Main(int argc, char** argv) {
  cli::ArgParser parser(kTool,
                        "Converts a camera file to ROS, COLMAP, Kalibr, camera.json, "
                        "OpenCV or mrcal.");
  parser.SetDescription(
      "Reads IN (camera.json, OpenCV YAML/XML, mrcal .cameramodel, ROS camera_info YAML, COLMAP\n"
      "cameras.txt or Kalibr camchain YAML: by extension, and a .yml/.yaml file by its keys) and\n"
      "writes OUT in the --to format, atomically. A format gets the camera only when one of its\n"
      "models reproduces it exactly: ROS plumb_bob/rational_polynomial, COLMAP PINHOLE/OPENCV/\n"
      "FULL_OPENCV (principal point + 0.5 px: COLMAP's pixel convention), Kalibr pinhole-radtan\n"
      "only when k3..k6 are 0. Anything else is refused with exit 2 and OUT left untouched.\n"
      "See docs/calibration.md#exports.");
  parser.AddOption("to", "FORMAT", "format of OUT")
      .Required()
      .Choices(EnumNames<CameraFileFormat>());
  parser.AddOption("name", "NAME",
                   "ROS camera_name, Kalibr rostopic /NAME/image_raw (default: IN's, else camera)");
  parser.AddOption("select", "ID",
                   "the camera of a COLMAP (CAMERA_ID) or Kalibr (cam1) file holding several");
  parser.AddOption("colmap-id", "N", "CAMERA_ID written to COLMAP").Int().Default("1");
  parser.AddPositional("IN", "camera file to read");
  parser.AddPositional("OUT", "file to write (opencv: .xml for XML, else YAML)");
  parser.AddExample("convert_camera --to ros camera.json camera_info.yaml",
                    "ROS camera_info for camera_calibration_parsers");
  parser.AddExample("convert_camera --to colmap camera.json sparse/cameras.txt");
  parser.AddExample("convert_camera --to kalibr --name cam0 camera_info.yaml camchain.yaml");
  const cli::Args args = parser.Parse(argc, argv);

  const std::string in = args.Positional("IN").at(0);
  const std::string out = args.Positional("OUT").at(0);
  RunFiles files;
  files.AddInput(in, "IN");
  files.AddOutput(out, "OUT");
  files.Check();

  const CameraFileFormat format = CameraFileFormatFromName(args.String("to"));
  CameraExportOptions options;
  if (args.Has("name")) options.camera_name = args.String("name");
  options.colmap_camera_id = cli::IntInRange(args, "colmap-id", 0, 2147483647);
  options.opencv_xml = LowerExtension(out) == ".xml";

  const CameraFile file = ReadCameraFile(in, args.Has("select") ? args.String("select") : "");
  std::string text;
  try {
    text = CameraFileString(file, format, options);
  } catch (const InputError& e) {
    throw InputError(in + ": " + e.what());  // a refusal: say whose camera it is
  }
  WriteFileAtomic(out, text);
  cli::Status(kTool, "wrote " + out + " (" + args.String("to") + ", from " +
                         file.camera.info().name + " camera " + in + ")");
  return cli::kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  return cli::RunCli(argc, argv, [&] { return Main(argc, argv); });
}
