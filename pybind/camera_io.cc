// Camera files (camera_io.h): Camera.load / Camera.save for camera.json, OpenCV YAML/XML and mrcal
// .cameramodel (chosen by extension; load also reads the exports of camera_exports.h), and
// CameraFile for the calibration metadata of camera.json.
#include "circlemetry/core/camera_io.h"

#include "bindings.h"
#include "helpers.h"

namespace circlemetry::python {

void BindCameraIo(py::module_& m) {
  py::class_<Camera> cam = py::reinterpret_borrow<py::class_<Camera>>(m.attr("Camera"));
  cam.def_static("load", &ReadCamera, py::arg("path"),
                 R"doc(Read a camera from any camera file: camera.json (.json), OpenCV
YAML/XML (.yml, .yaml, .xml), mrcal .cameramodel, COLMAP cameras.txt (.txt) or, as .yml/.yaml,
ROS camera_info and Kalibr camchain YAML (see Camera.export). The extension picks the reader, and
a .yml/.yaml file's content picks among OpenCV's (starts with "%YAML:"), Kalibr's (a cam<N> key)
and ROS's (a distortion_model, rectification_matrix, projection_matrix or camera_name key); any
other YAML goes to the OpenCV reader. A COLMAP or Kalibr file must hold one camera (from_colmap
and from_kalibr select one of several). ValueError naming the file and key when invalid.

>>> preset_camera("paper_mild_quarter").save("cam.cameramodel")
>>> Camera.load("cam.cameramodel") == preset_camera("paper_mild_quarter")
True
>>> preset_camera("paper_mild_quarter").export("camera_info.yaml", "ros")
>>> Camera.load("camera_info.yaml") == preset_camera("paper_mild_quarter")
True
)doc");
  cam.def(
      "save",
      [](const Camera& c, const std::string& path) {
        CameraFile file;
        file.camera = c;
        file.provenance = MakeProvenance("circlemetry-python");
        WriteCameraAny(path, file);
      },
      py::arg("path"),
      R"doc(Write the camera (lossless, atomic) as camera.json, OpenCV YAML/XML or mrcal
.cameramodel, by extension.

>>> preset_camera("paper_mild").save("camera.json")
)doc");
  cam.def_static(
      "from_json", [](const std::string& text) { return ParseCameraJson(text).camera; },
      py::arg("text"),
      "Camera from camera.json text.\n\n"
      ">>> Camera.from_json(preset_camera('paper_mild').to_json()).fx\n27890.0");
  cam.def(
      "to_json",
      [](const Camera& c) {
        CameraFile file;
        file.camera = c;
        return CameraJsonString(file);
      },
      "camera.json text.\n\n>>> '\"lens_model\": \"opencv5\"' in "
      "preset_camera('paper_mild').to_json()\nTrue");

  py::class_<CameraFile> file(m, "CameraFile", R"doc(
A camera file with its calibration metadata (camera.json's rms_px, method, views_used,
views_rejected, uncertainty, per-view records, provenance).

>>> f = CameraFile.load("camera.json")  # doctest: +SKIP
>>> f.camera, f.rms_px, f.method  # doctest: +SKIP
)doc");
  file.def_readonly("camera", &CameraFile::camera)
      .def_readonly("rms_px", &CameraFile::rms_px)
      .def_readonly("method", &CameraFile::method)
      .def_readonly("views_used", &CameraFile::views_used)
      .def_property_readonly(
          "views_rejected",
          [](const CameraFile& f) {
            py::list out;
            for (const auto& r : f.views_rejected) out.append(py::make_tuple(r.source, r.reason));
            return out;
          },
          "[(source, reason), ...]")
      .def_readonly("uncertainty", &CameraFile::uncertainty)
      .def_readonly("extra_json", &CameraFile::extra_json);
  file.def_static("load", &ReadCameraAny, py::arg("path"),
                  "Read any camera file (as Camera.load does) with its metadata.\n\n"
                  ">>> CameraFile.load('camera.json').camera  # doctest: +SKIP");
  SetFields(file, {"camera", "rms_px", "method", "views_used", "views_rejected", "uncertainty"});
}

}  // namespace circlemetry::python
