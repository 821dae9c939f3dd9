// Options shared by the synthetic-data CLIs (synth_board, synth_gear): which camera to render
// through, and how the image is formed. Header-only because every tools/*.cc becomes a program.
#pragma once

#include <cstdint>
#include <string>

#include "circlemetry/calib/camera_io.h"
#include "circlemetry/synth/imaging.h"
#include "circlemetry/synth/presets.h"
#include "cli_common.h"

namespace circlemetry::cli {

inline void AddSyntheticCameraOptions(ArgParser& parser) {
  parser.AddOption("camera", "FILE", "camera (camera.json, OpenCV .yml or mrcal .cameramodel)");
  parser.AddOption("preset", "NAME", "named camera instead of --camera")
      .Choices(synth::CameraPresetNames());
}

// Exactly one of --camera and --preset.
inline Camera SyntheticCameraFromArgs(const Args& args, const std::string& tool) {
  if (args.Given("camera") == args.Given("preset")) {
    throw UsageError(tool + ": give exactly one of --camera and --preset");
  }
  return args.Given("camera")
             ? ReadCamera(args.String("camera"))
             : synth::PresetCamera(synth::CameraPresetFromName(args.String("preset")));
}

inline void AddImagingOptions(ArgParser& parser) {
  parser.AddOption("noise-dn", "SIGMA", "Gaussian read noise (DN)").Double().Default("0");
  parser.AddOption("shot-electrons-per-dn", "G", "add shot noise with this gain (0: off)")
      .Double()
      .Default("0");
  parser.AddOption("blur-px", "SIGMA", "Gaussian PSF sigma (px)").Double().Default("0.7");
  parser.AddOption("bit-depth", "B", "8 or 16").Int().Default("8").Choices({"8", "16"});
}

inline synth::ImagingOptions ImagingFromArgs(const Args& args, const std::string& tool,
                                             uint64_t seed) {
  synth::ImagingOptions imaging;
  imaging.read_noise_dn = args.Double("noise-dn");
  imaging.electrons_per_dn = args.Double("shot-electrons-per-dn");
  imaging.blur_sigma_px = args.Double("blur-px");
  imaging.bit_depth = args.Int("bit-depth");
  imaging.seed = seed;
  if (imaging.read_noise_dn < 0 || imaging.blur_sigma_px < 0 || imaging.electrons_per_dn < 0) {
    throw UsageError(tool + ": --noise-dn, --blur-px and --shot-electrons-per-dn must be >= 0");
  }
  return imaging;
}

}  // namespace circlemetry::cli
