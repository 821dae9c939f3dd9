#include "circlemetry/synth/presets.h"

#include "circlemetry/core/errors.h"

namespace circlemetry::synth {

Camera PresetCamera(CameraPreset preset) {
  const std::vector<double> mild = {-0.09, 0.07, -0.0005, -0.0005, 0.045};
  const std::vector<double> severe = {-0.35, 0.32, -0.002, -0.002, 0.9};
  const bool is_severe =
      preset == CameraPreset::kPaperSevere || preset == CameraPreset::kPaperSevereQuarter;
  std::vector<double> params = {27890.0, 27890.0, 4670.0, 3522.0};
  const auto& d = is_severe ? severe : mild;
  params.insert(params.end(), d.begin(), d.end());
  const Camera full(LensModelId::kOpenCV5, 9216, 7000, params);
  const bool quarter =
      preset == CameraPreset::kPaperMildQuarter || preset == CameraPreset::kPaperSevereQuarter;
  // Distortion acts on normalised coordinates, so it is unchanged by the rescale.
  return quarter ? full.Rescaled(0.25) : full;
}

std::vector<std::string> CameraPresetNames() {
  return {"paper_mild", "paper_severe", "paper_mild_quarter", "paper_severe_quarter"};
}

CameraPreset CameraPresetFromName(const std::string& name) {
  if (name == "paper_mild") return CameraPreset::kPaperMild;
  if (name == "paper_severe") return CameraPreset::kPaperSevere;
  if (name == "paper_mild_quarter") return CameraPreset::kPaperMildQuarter;
  if (name == "paper_severe_quarter") return CameraPreset::kPaperSevereQuarter;
  std::string known;
  for (const auto& n : CameraPresetNames()) known += " " + n;
  throw InputError("camera preset '" + name + "': known presets:" + known);
}

}  // namespace circlemetry::synth
