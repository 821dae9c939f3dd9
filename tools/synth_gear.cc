// synth_gear: renders backlit gear frames (and sphere-target images) with exact ground truth.
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "circlemetry/calib/camera_io.h"
#include "circlemetry/calib/errors.h"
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

int main(int argc, char** argv) {
  return cli::RunCli(argc, argv, [&] {
    cli::ArgParser parser("synth_gear", "Renders backlit gear frames with exact ground truth.");
    parser.SetDescription(
        "The part is a 3-D involute spur gear with an end-face boss (gear.yaml), seen in\n"
        "silhouette; its image is the exact union of the images of its front-facing faces. DIR\n"
        "receives frame_NNNN.png and truth.json (addendum-circle centre and axis in the camera\n"
        "frame, image of the true centre, every tip corner's image and visibility), camera.json and\n"
        "gear.yaml. With --targets also targets_NNNN.png (the sphere targets, bright on dark) and\n"
        "targets_NNNN.json (tracker coordinates; targets.json is frame 0's).");
    cli::AddSyntheticCameraOptions(parser);
    parser.AddOption("gear", "FILE", "gear.yaml").Required();
    parser.AddOption("frames", "N", "number of frames (ignored with --poses)").Int().Default("5");
    parser.AddOption("poses", "FILE", "poses.json (camera_from_gear: addendum centre, axis = local z)");
    parser.AddOption("seed", "S", "random seed (poses and noise)").Int().Default("1");
    parser.AddOption("distance-mm", "D", "working distance of the addendum centre").Double().Default("800");
    parser.AddOption("tilt-deg", "A", "axis tilt from the optical axis").Double().Default("0");
    parser.AddOption("tilt-jitter-deg", "J", "extra uniform tilt in [0, J]").Double().Default("0");
    parser.AddOption("occlude-frac", "F", "fraction of the turn hidden by an occluder plate").Double().Default("0");
    cli::AddImagingOptions(parser);
    parser.AddFlag("targets", "also render the sphere targets and write targets.json");
    parser.AddOption("tracker-noise-mm", "SIGMA", "noise of the tracker coordinates").Double().Default("0");
    parser.AddOption("out", "DIR", "output directory").Required();
    parser.AddExample("synth_gear --preset paper_mild_quarter --gear datasets/default/gear.yaml "
                      "--frames 3 --tilt-deg 4 --targets --out data/gear");
    const cli::Args args = parser.Parse(argc, argv);

    const Camera camera = cli::SyntheticCameraFromArgs(args, "synth_gear");
    const GearSpec spec = ReadGearYaml(args.String("gear"));
    const int seed = args.Int("seed"), frames = args.Int("frames");
    if (seed < 0) throw cli::UsageError("synth_gear: --seed must be >= 0");
    if (frames < 1) throw cli::UsageError("synth_gear: --frames must be >= 1");
    const double occlude = args.Double("occlude-frac");
    if (!(occlude >= 0.0 && occlude < 1.0)) throw cli::UsageError("synth_gear: --occlude-frac must be in [0, 1)");

    GearRenderOptions options;
    options.imaging = cli::ImagingFromArgs(args, "synth_gear", static_cast<uint64_t>(seed));
    GearPoseSamplingOptions po;
    po.distance_mm = args.Double("distance-mm");
    po.tilt_deg = args.Double("tilt-deg");
    po.tilt_jitter_deg = args.Double("tilt-jitter-deg");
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
    cli::EnsureDirectory(out);
    CameraFile camera_file;
    camera_file.camera = camera;
    camera_file.method = "synthetic";
    camera_file.provenance = MakeProvenance("synth_gear");
    const bool with_targets = args.Flag("targets");
    const std::vector<SphereTarget> targets = DefaultGearTargets(spec);
    const RigidPose tracker_from_camera = DefaultTrackerFromCamera();
    TargetRenderOptions target_options;
    target_options.imaging = options.imaging;
    target_options.tracker_noise_mm = args.Double("tracker-noise-mm");

    NormalStream rng(MixKeys(static_cast<uint64_t>(seed), 0x0CC1D3ull));
    std::vector<GearTruthFrame> truth;
    for (int i = 0; i < frames_out; ++i) {
      char name[32], tname[32], tjson[32];
      std::snprintf(name, sizeof(name), "frame_%04d.png", i);
      std::snprintf(tname, sizeof(tname), "targets_%04d.png", i);
      std::snprintf(tjson, sizeof(tjson), "targets_%04d.json", i);
      cli::Progress("synth_gear", i + 1, frames_out, name);
      GearOccluder occluder;
      occluder.fraction = occlude;
      occluder.start_deg = 360.0 * rng.Uniform();
      GearTruthFrame t;
      try {
        const GearFrame frame = RenderGearFrame(camera, spec, poses[i], occluder, options, i);
        cli::WritePngAtomic((fs::path(out) / name).string(), frame.image);
        t = {name, frame.truth, occluder, ""};
        if (with_targets) {
          const TargetFrame tf =
              RenderTargets(camera, targets, poses[i], tracker_from_camera, target_options, i);
          cli::WritePngAtomic((fs::path(out) / tname).string(), tf.image);
          const std::string json = TargetsJson(tf.truth, tracker_from_camera, tname);
          WriteFileAtomic((fs::path(out) / tjson).string(), json);
          if (i == 0) WriteFileAtomic((fs::path(out) / "targets.json").string(), json);
          t.extra_json = std::string("{\"targets_image\": \"") + tname + "\", \"targets_file\": \"" +
                         tjson + "\"}";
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
    cli::Status("synth_gear", "wrote " + std::to_string(frames_out) + " frames and truth.json to " + out);
    return 0;
  });
}
