// Options shared by the synthetic-data CLIs (synth_board, synth_gear): which camera to render
// through, and how the image is formed. Header-only because every tools/*.cc becomes a program.
#pragma once

#include <cstdint>
#include <string>

#include "circlemetry/core/camera_io.h"
#include "circlemetry/core/limits.h"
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
  parser.AddOption("noise-dn", "SIGMA", "Gaussian read noise (DN of --bit-depth)")
      .Double()
      .Default("0");
  parser.AddOption("shot-electrons-per-dn", "G", "add shot noise with this gain (0: off)")
      .Double()
      .Default("0");
  parser
      .AddOption("psf", "KIND",
                 "point spread function: gaussian (--blur-px), disc (defocus, "
                 "--disc-radius-px) or motion (--motion-length-px, --motion-angle-deg)")
      .Default("gaussian")
      .Choices(EnumNames<synth::PsfKind>());
  parser.AddOption("blur-px", "SIGMA", "Gaussian PSF sigma (px)").Double().Default("0.7");
  parser.AddOption("disc-radius-px", "R", "defocus disc radius (px), with --psf disc").Double();
  parser.AddOption("motion-length-px", "L", "motion smear length (px), with --psf motion").Double();
  parser
      .AddOption("motion-angle-deg", "A", "motion direction from +x towards +y, with --psf motion")
      .Double();
  parser.AddOption("bit-depth", "B", "significant bits: 8, 10, 12, 14 or 16")
      .Int()
      .Default("8")
      .Choices({"8", "10", "12", "14", "16"});
  parser
      .AddOption("container-bits", "C", "8- or 16-bit image (default: 8 for 8-bit depth, else 16)")
      .Int()
      .Choices({"8", "16"});
  parser
      .AddOption("align", "SIDE",
                 "where the bits sit in a wider container: right (0..2^B-1) or "
                 "left (shifted to the top bits)")
      .Default("right")
      .Choices(EnumNames<synth::BitAlign>());
}

// Refuses a PSF parameter given for another PSF family: it would silently do nothing.
inline void RequirePsfFor(const Args& args, const std::string& tool, const std::string& option,
                          const std::string& psf) {
  if (args.Given(option) && args.String("psf") != psf) {
    throw UsageError(tool + ": --" + option + " needs --psf " + psf);
  }
}

inline synth::ImagingOptions ImagingFromArgs(const Args& args, const std::string& tool,
                                             uint64_t seed) {
  synth::ImagingOptions imaging;
  // Bounds: noise up to the full 16-bit scale, a PSF up to limits::kMaxBlurPx (its kernel grows
  // with the square of it).
  imaging.read_noise_dn = DoubleInRange(args, "noise-dn", 0.0, 65535.0);
  imaging.electrons_per_dn = DoubleInRange(args, "shot-electrons-per-dn", 0.0, 1e6);
  imaging.blur_sigma_px = DoubleInRange(args, "blur-px", 0.0, limits::kMaxBlurPx);
  imaging.bit_depth = args.Int("bit-depth");
  imaging.seed = seed;
  imaging.psf = synth::PsfKindFromName(args.String("psf"));
  if (args.Given("blur-px") && imaging.psf != synth::PsfKind::kGaussian) {
    throw UsageError(tool + ": --blur-px is the Gaussian's sigma; with --psf " +
                     args.String("psf") + " leave it out");
  }
  RequirePsfFor(args, tool, "disc-radius-px", "disc");
  RequirePsfFor(args, tool, "motion-length-px", "motion");
  RequirePsfFor(args, tool, "motion-angle-deg", "motion");
  if (args.Given("disc-radius-px")) imaging.disc_radius_px = args.Double("disc-radius-px");
  if (args.Given("motion-length-px")) imaging.motion_length_px = args.Double("motion-length-px");
  if (args.Given("motion-angle-deg")) imaging.motion_angle_deg = args.Double("motion-angle-deg");
  if (imaging.psf == synth::PsfKind::kDisc &&
      !(imaging.disc_radius_px > 0.0 && imaging.disc_radius_px <= 200.0)) {
    throw UsageError(tool + ": --disc-radius-px must be in (0, 200]");
  }
  if (imaging.psf == synth::PsfKind::kMotion &&
      !(imaging.motion_length_px > 0.0 && imaging.motion_length_px <= 400.0)) {
    throw UsageError(tool + ": --motion-length-px must be in (0, 400]");
  }
  if (args.Given("container-bits")) imaging.container_bits = args.Int("container-bits");
  if (imaging.container_bits != 0 && imaging.container_bits < imaging.bit_depth) {
    throw UsageError(tool + ": --container-bits " + std::to_string(imaging.container_bits) +
                     " cannot hold --bit-depth " + std::to_string(imaging.bit_depth));
  }
  imaging.align = synth::BitAlignFromName(args.String("align"));
  return imaging;
}

}  // namespace circlemetry::cli
