// synth_gear: renders backlit gear frames (and sphere-target images) with exact ground truth.
#include <climits>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "circlemetry/core/camera_io.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/limits.h"
#include "circlemetry/metrology/gear_spec.h"
#include "circlemetry/synth/board_scene.h"  // pose files
#include "circlemetry/synth/gear_scene.h"
#include "circlemetry/synth/presets.h"
#include "circlemetry/synth/targets.h"
#include "cli_common.h"
#include "synth_cli.h"

namespace cli = circlemetry::cli;
namespace fs = std::filesystem;
using namespace circlemetry;
using namespace circlemetry::synth;

namespace {

constexpr const char* kTool = "synth_gear";
// Smaller than this, a gear has no teeth one could resolve: nothing for a frame to show.
constexpr double kMinGearRadiusPx = 20.0;

void AddSceneOptions(cli::ArgParser& parser) {
  parser
      .AddOption("flank", "SHAPE",
                 "tooth flanks: involute (the spec's) or straight (root point "
                 "to tip corner, a shape the spec does not describe)")
      .Default("involute")
      .Choices(EnumNames<synth::FlankShape>());
  parser.AddOption("backlight-ramp", "F", "backlight changes by F of its level across the frame")
      .Double()
      .Default("0");
  parser.AddOption("backlight-ramp-angle-deg", "A", "direction of the ramp (from +x towards +y)")
      .Double()
      .Default("0");
  parser.AddOption("vignetting", "F", "fraction of the light lost in the frame corners (radial)")
      .Double()
      .Default("0");
  parser
      .AddOption("glint-frac", "F",
                 "fraction of the visible teeth with a specular glint on the tip")
      .Double()
      .Default("0");
  parser.AddOption("glint-level", "L", "glint level (fraction of full scale)")
      .Double()
      .Default("0.7");
  parser.AddOption("glint-radius-px", "R", "glint disc radius (px)").Double().Default("1.5");
  parser.AddOption("glint-inset-px", "D", "gap between a glint and the tip circle (px)")
      .Double()
      .Default("1");
  parser
      .AddOption("fixture", "X0,Y0,X1,Y1",
                 "dark image-plane rectangle in front of the part (px; "
                 "repeatable)")
      .Repeated();
  parser.AddOption("fixture-bands-px", "H", "dark bands H px high along the top and bottom edges")
      .Double()
      .Default("0");
  parser.AddOption("fixture-level", "L", "level of --fixture and --fixture-bands-px")
      .Double()
      .Default("0.03");
  parser.AddOption("surround-px", "W", "dark frame W px wide around the image border")
      .Double()
      .Default("0");
  parser.AddOption("surround-level", "L", "level of --surround-px").Double().Default("0.03");
  parser.AddOption("format", "FMT", "image files: png (lossless) or jpeg (8-bit only)")
      .Default("png")
      .Choices({"png", "jpeg"});
  parser.AddOption("jpeg-quality", "Q", "JPEG quality 1..100, with --format jpeg")
      .Int()
      .Default("95");
}

DarkFixture ParseFixture(const std::string& text, double level) {
  std::vector<double> v;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    try {
      size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      v.clear();
      break;
    }
  }
  if (v.size() != 4 || !(v[2] > v[0] && v[3] > v[1])) {
    throw cli::UsageError(std::string(kTool) + ": --fixture '" + text +
                          "' must be X0,Y0,X1,Y1 (px) with X0 < X1 and Y0 < Y1");
  }
  return {v[0], v[1], v[2], v[3], level};
}

// The scene options beyond the imaging ones, checked flag by flag.
void SceneFromArgs(const cli::Args& args, const Camera& camera, GearRenderOptions* o) {
  o->flank_shape = FlankShapeFromName(args.String("flank"));
  o->backlight_ramp = cli::DoubleInRange(args, "backlight-ramp", -1.0, 1.0);
  o->backlight_ramp_angle_deg = args.Double("backlight-ramp-angle-deg");
  o->vignetting = cli::DoubleInRange(args, "vignetting", 0.0, 0.9);
  o->glints.fraction = cli::DoubleInRange(args, "glint-frac", 0.0, 1.0);
  o->glints.level = cli::DoubleInRange(args, "glint-level", 0.0, 1.0);
  o->glints.radius_px = cli::DoubleInRange(args, "glint-radius-px", 0.1, 50.0);
  o->glints.inset_px = cli::DoubleInRange(args, "glint-inset-px", 0.0, 100.0);
  const double fixture_level = cli::DoubleInRange(args, "fixture-level", 0.0, 1.0);
  const double surround_level = cli::DoubleInRange(args, "surround-level", 0.0, 1.0);
  const double half = 0.5 * std::min(camera.width(), camera.height());
  const double bands = cli::DoubleInRange(args, "fixture-bands-px", 0.0, half);
  const double surround = cli::DoubleInRange(args, "surround-px", 0.0, half);
  if (args.Given("fixture")) {
    for (const std::string& f : args.Repeated("fixture")) {
      o->fixtures.push_back(ParseFixture(f, fixture_level));
    }
  }
  if (bands > 0.0) {
    for (const DarkFixture& f :
         FixtureBands(camera.width(), camera.height(), bands, fixture_level)) {
      o->fixtures.push_back(f);
    }
  }
  if (surround > 0.0) {
    for (const DarkFixture& f :
         FrameSurround(camera.width(), camera.height(), surround, surround_level)) {
      o->fixtures.push_back(f);
    }
  }
  o->file_format = args.String("format");
  if (args.Given("jpeg-quality") && o->file_format != "jpeg") {
    throw cli::UsageError(std::string(kTool) + ": --jpeg-quality needs --format jpeg");
  }
  o->jpeg_quality = static_cast<int>(cli::DoubleInRange(args, "jpeg-quality", 1, 100));
  if (o->file_format == "jpeg" && ContainerBits(o->imaging) != 8) {
    throw cli::UsageError(std::string(kTool) +
                          ": --format jpeg writes 8-bit images only; use "
                          "--bit-depth 8 without --container-bits 16, or --format png");
  }
}

// frame_0003.png / frame_0003.jpg
std::string ImageName(const char* stem, int index, const std::string& format) {
  char name[48];
  std::snprintf(name, sizeof(name), "%s_%04d.%s", stem, index, format == "jpeg" ? "jpg" : "png");
  return name;
}

void WriteFrameImage(const std::string& path, const cv::Mat& image, const GearRenderOptions& o) {
  if (o.file_format == "png") {
    cli::WritePngAtomic(path, image);
    return;
  }
  std::vector<uchar> bytes;
  if (!cv::imencode(".jpg", image, bytes, {cv::IMWRITE_JPEG_QUALITY, o.jpeg_quality})) {
    throw InputError(path + ": cannot encode the image as JPEG");
  }
  WriteFileAtomic(path, std::string(bytes.begin(), bytes.end()));
}

}  // namespace

int main(int argc, char** argv) {
  return cli::RunCli(argc, argv, [&] {
    cli::ArgParser parser("synth_gear", "Renders backlit gear frames with exact ground truth.");
    parser.SetDescription(
        "The part is a 3-D involute spur gear with an end-face boss (gear.yaml), seen in\n"
        "silhouette; its image is the exact union of the images of its front-facing faces. DIR\n"
        "receives frame_NNNN.png and truth.json (addendum-circle centre and axis in the camera\n"
        "frame, image of the true centre, every tip corner's image and visibility), camera.json "
        "and\n"
        "gear.yaml. With --targets also targets_NNNN.png (the sphere targets, bright on dark) and\n"
        "targets_NNNN.json (tracker coordinates; targets.json is frame 0's).\n\n"
        "Beyond the defaults the frames can carry what a detector does not model (docs/synth.md):\n"
        "disc or motion PSFs, 10-16 bit depths left- or right-aligned in 16-bit images, JPEG,\n"
        "a backlight ramp, vignetting, glints on tooth tips, dark fixtures and surrounds, and\n"
        "straight-flank teeth. truth.json's \"render\" block records every option; a tip corner\n"
        "under a fixture is not visible in the truth.");
    cli::AddSyntheticCameraOptions(parser);
    parser.AddOption("gear", "FILE", "gear.yaml").Required();
    parser.AddOption("frames", "N", "number of frames (ignored with --poses)").Int().Default("5");
    parser.AddOption("poses", "FILE",
                     "poses.json (camera_from_gear: addendum centre, axis = local z)");
    parser.AddOption("seed", "S", "random seed (poses and noise)").Int().Default("1");
    parser.AddOption("distance-mm", "D", "working distance of the addendum centre")
        .Double()
        .Default("800");
    parser.AddOption("tilt-deg", "A", "axis tilt from the optical axis").Double().Default("0");
    parser.AddOption("tilt-jitter-deg", "J", "extra uniform tilt in [0, J]").Double().Default("0");
    parser.AddOption("occlude-frac", "F", "fraction of the turn hidden by an occluder plate")
        .Double()
        .Default("0");
    cli::AddImagingOptions(parser);
    AddSceneOptions(parser);
    parser.AddFlag("targets", "also render the sphere targets and write targets.json");
    parser.AddOption("tracker-noise-mm", "SIGMA", "noise of the tracker coordinates")
        .Double()
        .Default("0");
    parser.AddOption("out", "DIR", "output directory").Required();
    parser.AddExample(
        "synth_gear --preset paper_mild_quarter --gear datasets/default/gear.yaml "
        "--frames 3 --tilt-deg 4 --targets --out data/gear");
    parser.AddExample(
        "synth_gear --preset paper_mild_quarter --gear datasets/default/gear.yaml "
        "--psf disc --disc-radius-px 2 --bit-depth 12 --align left "
        "--fixture-bands-px 120 --surround-px 40 --backlight-ramp 0.2 --vignetting "
        "0.3 --glint-frac 0.1 --flank straight --out data/gear_hard");
    const cli::Args args = parser.Parse(argc, argv);

    const Camera camera = cli::SyntheticCameraFromArgs(args, "synth_gear");
    const GearSpec spec = ReadGearYaml(args.String("gear"));
    const int seed = cli::IntInRange(args, "seed", 0, INT_MAX);
    const int frames = cli::IntInRange(args, "frames", 1, limits::kMaxSynthFrames);
    const double occlude = cli::DoubleInRange(args, "occlude-frac", 0.0, 0.95);
    const double tracker_noise_mm = cli::DoubleInRange(args, "tracker-noise-mm", 0.0, 100.0);

    GearRenderOptions options;
    options.imaging = cli::ImagingFromArgs(args, "synth_gear", static_cast<uint64_t>(seed));
    SceneFromArgs(args, camera, &options);
    options.Validate();
    GearPoseSamplingOptions po;
    po.distance_mm = cli::DoubleInRange(args, "distance-mm", 1.0, 1e6);
    po.tilt_deg = cli::DoubleInRange(args, "tilt-deg", 0.0, 85.0);
    po.tilt_jitter_deg = cli::DoubleInRange(args, "tilt-jitter-deg", 0.0, 85.0 - po.tilt_deg);
    // A gear a few pixels across renders as a blank frame whose truth still claims a gear.
    const double radius_px =
        std::min(camera.fx(), camera.fy()) * 0.5 * spec.addendum_diameter_mm / po.distance_mm;
    if (!args.Given("poses") && radius_px < kMinGearRadiusPx) {
      std::ostringstream s;
      s << kTool << ": at --distance-mm " << po.distance_mm << " the gear is " << radius_px
        << " px in radius; the frames would show nothing to measure (need >= " << kMinGearRadiusPx
        << " px)";
      throw cli::UsageError(s.str());
    }
    std::vector<RigidPose> poses;
    if (args.Given("poses")) {
      poses = ReadPosesJson(args.String("poses"));
    } else {
      try {
        poses = SampleGearPoses(camera, spec, frames, static_cast<uint64_t>(seed), po);
      } catch (const std::invalid_argument& e) {
        throw InputError(std::string("synth_gear: ") + e.what());
      }
    }
    const int frames_out = static_cast<int>(poses.size());

    const std::string out = args.String("out");
    const bool with_targets = args.Flag("targets");
    RunFiles files;
    if (args.Given("camera")) files.AddInput(args.String("camera"), "--camera");
    files.AddInput(args.String("gear"), "--gear");
    if (args.Given("poses")) files.AddInput(args.String("poses"), "--poses");
    files.AddOutputDirectory(out, "--out");
    for (int i = 0; i < frames_out; ++i) {
      files.AddOutputInDirectory(out, ImageName("frame", i, options.file_format), "--out");
      if (!with_targets) continue;
      char tjson[32];
      std::snprintf(tjson, sizeof(tjson), "targets_%04d.json", i);
      files.AddOutputInDirectory(out, ImageName("targets", i, options.file_format), "--out");
      files.AddOutputInDirectory(out, tjson, "--out");
    }
    for (const char* name : {"camera.json", "gear.yaml", "poses.json", "truth.json"}) {
      files.AddOutputInDirectory(out, name, "--out");
    }
    if (with_targets) files.AddOutputInDirectory(out, "targets.json", "--out");
    files.Check();
    cli::EnsureDirectory(out);
    CameraFile camera_file;
    camera_file.camera = camera;
    camera_file.method = "synthetic";
    camera_file.provenance = MakeProvenance("synth_gear");
    const std::vector<SphereTarget> targets = DefaultGearTargets(spec);
    const RigidPose tracker_from_camera = DefaultTrackerFromCamera();
    TargetRenderOptions target_options;
    target_options.imaging = options.imaging;
    target_options.tracker_noise_mm = tracker_noise_mm;

    NormalStream rng(MixKeys(static_cast<uint64_t>(seed), 0x0CC1D3ull));
    std::vector<GearTruthFrame> truth;
    for (int i = 0; i < frames_out; ++i) {
      const std::string name = ImageName("frame", i, options.file_format);
      const std::string tname = ImageName("targets", i, options.file_format);
      char tjson[32];
      std::snprintf(tjson, sizeof(tjson), "targets_%04d.json", i);
      cli::Progress("synth_gear", i + 1, frames_out, name);
      GearOccluder occluder;
      occluder.fraction = occlude;
      occluder.start_deg = 360.0 * rng.Uniform();
      GearTruthFrame t;
      try {
        const GearFrame frame = RenderGearFrame(camera, spec, poses[i], occluder, options, i);
        WriteFrameImage((fs::path(out) / name).string(), frame.image, options);
        t = {name, frame.truth, occluder, ""};
        if (with_targets) {
          const TargetFrame tf =
              RenderTargets(camera, targets, poses[i], tracker_from_camera, target_options, i);
          WriteFrameImage((fs::path(out) / tname).string(), tf.image, options);
          const std::string json = TargetsJson(tf.truth, tracker_from_camera, tname);
          WriteFileAtomic((fs::path(out) / tjson).string(), json);
          if (i == 0) WriteFileAtomic((fs::path(out) / "targets.json").string(), json);
          t.extra_json = std::string("{\"targets_image\": \"") + tname +
                         "\", \"targets_file\": \"" + tjson + "\"}";
        }
      } catch (const std::invalid_argument& e) {
        throw InputError(std::string("synth_gear: frame ") + std::to_string(i) + ": " + e.what());
      }
      truth.push_back(t);
    }
    WriteCameraJson((fs::path(out) / "camera.json").string(), camera_file);
    WriteGearYaml((fs::path(out) / "gear.yaml").string(), spec);
    WriteFileAtomic((fs::path(out) / "truth.json").string(),
                    GearTruthJson(CameraJsonString(camera_file), spec, options, truth));
    WriteFileAtomic((fs::path(out) / "poses.json").string(), PosesToJson(poses));
    cli::Status("synth_gear",
                "wrote " + std::to_string(frames_out) + " frames and truth.json to " + out);
    return 0;
  });
}
