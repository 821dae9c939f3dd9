// circlemetry.preset_camera: the paper's cameras for synthetic experiments (synth/presets.h).
#include "circlemetry/synth/presets.h"

#include "bindings.h"
#include "helpers.h"

namespace circlemetry::python {

void BindPresets(py::module_& m) {
  m.def(
      "preset_camera",
      [](const std::string& name) {
        return synth::PresetCamera(synth::CameraPresetFromName(name));
      },
      py::arg("name"),
      R"doc(A named synthetic camera: the paper's Table 2 camera (9216×7000, fx = 27890) with "mild"
or "severe" distortion, or its 1/4-scale version for fast experiments.

>>> preset_camera("paper_mild_quarter").image_size
(2304, 1750)
)doc");
  m.def("camera_preset_names", &synth::CameraPresetNames,
        "Names accepted by preset_camera.\n\n>>> 'paper_mild' in camera_preset_names()\nTrue");
}

}  // namespace circlemetry::python
