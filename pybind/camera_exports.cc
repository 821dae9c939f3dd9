// Camera exports (camera_exports.h): Camera.to_ros_camera_info / to_colmap / to_kalibr, the
// matching from_* readers and Camera.export(path, format). Camera.load reads all three back.
#include "circlemetry/core/camera_exports.h"

#include <optional>

#include "bindings.h"
#include "circlemetry/core/file_util.h"
#include "helpers.h"

namespace circlemetry::python {
namespace {

CameraFile FileOf(const Camera& camera) {
  CameraFile file;
  file.camera = camera;
  return file;
}

}  // namespace

void BindCameraExports(py::module_& m) {
  py::class_<Camera> cam = py::reinterpret_borrow<py::class_<Camera>>(m.attr("Camera"));

  cam.def(
      "to_ros_camera_info",
      [](const Camera& c, const std::string& camera_name) {
        return RosCameraInfoString(FileOf(c), camera_name);
      },
      py::arg("camera_name") = "camera",
      R"doc(ROS camera_info YAML (camera_calibration_parsers' layout): plumb_bob for pinhole and
opencv5, rational_polynomial for opencv8; identity rectification, P = [K | 0].

>>> text = cam.to_ros_camera_info("left")
>>> "distortion_model: plumb_bob" in text
True
>>> Camera.from_ros_camera_info(text) == cam
True
)doc");
  cam.def_static(
      "from_ros_camera_info",
      [](const std::string& text) { return ParseRosCameraInfo(text, "camera_info").camera; },
      py::arg("text"),
      R"doc(Camera from ROS camera_info YAML text (plumb_bob or rational_polynomial). ValueError
naming the key when malformed or not representable.

>>> Camera.from_ros_camera_info(cam.to_ros_camera_info()).lens_model
'opencv5'
)doc");

  cam.def(
      "to_colmap",
      [](const Camera& c, long long camera_id) {
        return ColmapCamerasString(FileOf(c), camera_id);
      },
      py::arg("camera_id") = 1,
      R"doc(COLMAP cameras.txt text: PINHOLE, OPENCV (k3 = 0) or FULL_OPENCV. COLMAP puts the centre
of the top-left pixel at (0.5, 0.5), so its cx, cy are this camera's + 0.5.

>>> line = cam.to_colmap().splitlines()[-1].split()
>>> line[:4]
['1', 'FULL_OPENCV', '2304', '1750']
>>> float(line[6]) - cam.cx
0.5
)doc");
  cam.def_static(
      "from_colmap",
      [](const std::string& text, std::optional<long long> camera_id) {
        return ParseColmapCameras(text, "cameras.txt", camera_id ? std::to_string(*camera_id) : "")
            .camera;
      },
      py::arg("text"), py::arg("camera_id") = py::none(),
      R"doc(Camera from COLMAP cameras.txt text (SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL,
OPENCV, FULL_OPENCV), principal point shifted back by 0.5 px. camera_id picks one of several.

>>> Camera.from_colmap("1 PINHOLE 640 480 500 500 320 240").cx
319.5
)doc");

  cam.def(
      "to_kalibr",
      [](const Camera& c, const std::string& rostopic) {
        return KalibrCamchainString(FileOf(c), rostopic);
      },
      py::arg("rostopic") = "",
      R"doc(Kalibr camchain YAML (cam0: pinhole, radtan or none). Refused (ValueError naming the
coefficient) when k3 or k4..k6 is not zero: radtan has k1, k2, p1, p2 only.

>>> radtan = Camera("opencv5", 640, 480, [500.0, 500.0, 319.5, 239.5, -0.1, 0.01, 0.0, 0.0, 0.0])
>>> print(radtan.to_kalibr().split("cam0:")[1])
  camera_model: pinhole
  intrinsics: [500.0, 500.0, 319.5, 239.5]
  distortion_model: radtan
  distortion_coeffs: [-0.1, 0.01, 0.0, 0.0]
  resolution: [640, 480]
  rostopic: "/camera/image_raw"
  cam_overlaps: []
>>> cam.to_kalibr()
Traceback (most recent call last):
...
circlemetry.InputError: lens model opencv5 cannot be written exactly as a Kalibr camchain: ...
)doc");
  cam.def_static(
      "from_kalibr",
      [](const std::string& text, const std::string& camera) {
        return ParseKalibrCamchain(text, "camchain.yaml", camera).camera;
      },
      py::arg("text"), py::arg("camera") = "",
      R"doc(Camera from Kalibr camchain YAML text; camera ("cam1") picks one of several.

>>> radtan = Camera("opencv5", 640, 480, [500.0, 500.0, 319.5, 239.5, -0.1, 0.01, 0.0, 0.0, 0.0])
>>> Camera.from_kalibr(radtan.to_kalibr()) == radtan
True
)doc");

  cam.def(
      "export",
      [](const Camera& c, const std::string& path, const std::string& format,
         const std::string& camera_name) {
        CameraExportOptions options;
        options.camera_name = camera_name;
        const std::string ext = path.size() >= 4 ? path.substr(path.size() - 4) : "";
        options.opencv_xml = ext == ".xml" || ext == ".XML";
        WriteFileAtomic(path,
                        CameraFileString(FileOf(c), CameraFileFormatFromName(format), options));
      },
      py::arg("path"), py::arg("format"), py::arg("camera_name") = "",
      R"doc(Write the camera (atomically) as format "ros", "colmap", "kalibr", "json", "opencv" or
"mrcal", whatever the extension; ValueError when the format cannot hold it exactly.
Camera.load reads every one back.

>>> cam.export("camera_info.yaml", "ros")
>>> Camera.load("camera_info.yaml") == cam
True
)doc");
}

}  // namespace circlemetry::python
