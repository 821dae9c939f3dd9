// synth_board: renders circle-grid board views with exact ground truth (truth.json).
#include <climits>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "circlemetry/calib/board.h"
#include "circlemetry/core/camera_io.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/limits.h"
#include "circlemetry/synth/board_scene.h"
#include "circlemetry/synth/presets.h"
#include "cli_common.h"
#include "synth_cli.h"

namespace cli = circlemetry::cli;
using namespace circlemetry;
using namespace circlemetry::synth;

int main(int argc, char** argv) {
  return cli::RunCli(argc, argv, [&] {
    cli::ArgParser parser("synth_board",
                          "Renders circle-grid board views with exact ground truth.");
    std::string presets;
    for (const auto& n : CameraPresetNames()) presets += (presets.empty() ? "" : ", ") + n;
    parser.SetDescription(
        "Each view is rendered by exact projection of the circles and the plate outline through\n"
        "pose and camera model (distortion included), area coverage, Gaussian blur, noise and\n"
        "quantisation. DIR receives view_NNNN.png, truth.json (pose, images of the true centres,\n"
        "centres and area centroids of the distorted circle images), camera.json, board.yaml and\n"
        "poses.json. Poses are sampled to cover the frame with tilts up to --max-tilt-deg, or "
        "read\n"
        "from --poses (a JSON list of {\"rvec\", \"tvec\"}, camera_from_board, mm).\n"
        "Presets: " +
        presets + ".");
    cli::AddSyntheticCameraOptions(parser);
    parser.AddOption("board", "FILE", "board.yaml").Required();
    parser.AddOption("views", "N", "number of views (ignored with --poses)").Int().Default("20");
    parser.AddOption("seed", "S", "random seed (poses and noise)").Int().Default("1");
    parser.AddOption("poses", "FILE", "poses.json to render instead of sampled poses");
    parser.AddOption("max-tilt-deg", "DEG", "largest board tilt of sampled poses")
        .Double()
        .Default("45");
    cli::AddImagingOptions(parser);
    parser.AddOption("out", "DIR", "output directory").Required();
    parser.AddExample(
        "synth_board --preset paper_mild_quarter --board datasets/default/board.yaml "
        "--views 20 --seed 1 --noise-dn 2 --out data/board");
    const cli::Args args = parser.Parse(argc, argv);

    const Camera camera = cli::SyntheticCameraFromArgs(args, "synth_board");
    const BoardSpec board = ReadBoardYaml(args.String("board"));
    const int seed = cli::IntInRange(args, "seed", 0, INT_MAX);
    BoardRenderOptions options;
    options.imaging = cli::ImagingFromArgs(args, "synth_board", static_cast<uint64_t>(seed));

    std::vector<RigidPose> poses;
    if (args.Given("poses")) {
      poses = ReadPosesJson(args.String("poses"));
    } else {
      const int views = cli::IntInRange(args, "views", 1, limits::kMaxViews);
      BoardPoseSamplingOptions po;
      po.max_tilt_deg = cli::DoubleInRange(args, "max-tilt-deg", 0.0, 85.0);
      try {
        poses = SampleBoardPoses(camera, board, views, static_cast<uint64_t>(seed), po);
      } catch (const std::invalid_argument& e) {
        throw InputError(std::string("synth_board: ") + e.what());
      }
    }

    const std::string out = args.String("out");
    RunFiles files;
    if (args.Given("camera")) files.AddInput(args.String("camera"), "--camera");
    files.AddInput(args.String("board"), "--board");
    if (args.Given("poses")) files.AddInput(args.String("poses"), "--poses");
    files.AddOutputDirectory(out, "--out");
    for (size_t i = 0; i < poses.size(); ++i) {
      char name[32];
      std::snprintf(name, sizeof(name), "view_%04zu.png", i);
      files.AddOutputInDirectory(out, name, "--out");
    }
    for (const char* name : {"camera.json", "board.yaml", "poses.json", "truth.json"}) {
      files.AddOutputInDirectory(out, name, "--out");
    }
    files.Check();
    cli::EnsureDirectory(out);
    CameraFile camera_file;
    camera_file.camera = camera;
    camera_file.method = "synthetic";
    camera_file.provenance = MakeProvenance("synth_board");
    std::vector<BoardTruthView> truth;
    for (size_t i = 0; i < poses.size(); ++i) {
      char name[32];
      std::snprintf(name, sizeof(name), "view_%04zu.png", i);
      cli::Progress("synth_board", static_cast<int>(i + 1), static_cast<int>(poses.size()), name);
      BoardView view;
      try {
        view = RenderBoardView(camera, board, poses[i], options, static_cast<int>(i));
      } catch (const std::invalid_argument& e) {
        throw InputError(std::string("synth_board: view ") + std::to_string(i) + ": " + e.what());
      }
      cli::WritePngAtomic((std::filesystem::path(out) / name).string(), view.image);
      truth.push_back({name, view.truth});
    }
    WriteCameraJson((std::filesystem::path(out) / "camera.json").string(), camera_file);
    WriteBoardYaml((std::filesystem::path(out) / "board.yaml").string(), board);
    WriteFileAtomic((std::filesystem::path(out) / "poses.json").string(), PosesToJson(poses));
    WriteFileAtomic((std::filesystem::path(out) / "truth.json").string(),
                    BoardTruthJson(CameraJsonString(camera_file), board, options, truth));
    cli::Status("synth_board",
                "wrote " + std::to_string(poses.size()) + " views and truth.json to " + out);
    return 0;
  });
}
