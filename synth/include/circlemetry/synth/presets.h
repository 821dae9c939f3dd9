// Named cameras for synthetic experiments: the paper's Table 2 camera (9216×7000, fx = fy = 27890,
// cx = 4670, cy = 3522) with its "mild" and "severe" distortion, and 1/4-scale versions for fast
// tests.
#pragma once

#include <string>
#include <vector>

#include "circlemetry/core/camera.h"

namespace circlemetry::synth {

enum class CameraPreset { kPaperMild, kPaperSevere, kPaperMildQuarter, kPaperSevereQuarter };

Camera PresetCamera(CameraPreset preset);
// "paper_mild", "paper_severe", "paper_mild_quarter", "paper_severe_quarter"; throws InputError.
CameraPreset CameraPresetFromName(const std::string& name);
std::vector<std::string> CameraPresetNames();

}  // namespace circlemetry::synth
