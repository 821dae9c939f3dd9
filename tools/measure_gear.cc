// measure_gear: addendum-circle centre and axis of a gear in each frame (docs/measure_gear.md).
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "circlemetry/calib/camera_io.h"
#include "circlemetry/metrology/gear_measurement.h"
#include "circlemetry/metrology/gear_report.h"
#include "circlemetry/metrology/gear_spec.h"
#include "circlemetry/metrology/tracker_link.h"
#include "cli_common.h"

int main(int argc, char** argv) {
  using namespace circlemetry;
  return cli::RunCli(argc, argv, [&] {
    cli::ArgParser parser("measure_gear",
                          "Measures the addendum circle (centre, axis) of a gear in each frame.");
    parser.SetDescription(
        "For every frame: coarse localisation on a decimated copy, adaptive Canny and improved\n"
        "CSS corners in an annulus around the teeth only, sub-pixel tooth-tip corners,\n"
        "undistortion with the camera model, a robust HyperLS addendum ellipse and the circle\n"
        "pose from it and the addendum radius. Writes one JSON line per frame (camera frame, and\n"
        "tracker frame with --link). A frame that fails is reported with its reason and the batch\n"
        "goes on; the exit code is 1 if any frame failed, 2 for bad usage or unreadable\n"
        "camera/gear/link files. See docs/measure_gear.md.");
    parser.AddOption("camera", "FILE",
                     "calibrated camera (camera.json, OpenCV YAML or .cameramodel)")
        .Required();
    parser.AddOption("gear", "FILE", "gear.yaml (addendum_diameter_mm, teeth, ...)").Required();
    parser.AddOption("link", "FILE", "link.json from link_tracker: also report the tracker frame");
    parser.AddOption("out", "FILE", "results.jsonl to write (default: stdout)");
    parser.AddOption("overlay", "DIR", "write <frame>_overlay.png per frame into DIR");
    parser.AddOption("subpixel", "METHOD",
                     "corner refinement: edge (default) or the paper's quadratic")
        .Choices({"edge", "quadratic", "none"})
        .Default("edge");
    parser.AddOption("prior-normal", "X,Y,Z", "nominal axis (camera frame) to pick the normal")
        .DoubleList();
    parser.AddOption("range-mm", "MIN,MAX", "plausible camera-to-gear distance").DoubleList()
        .Default("100,5000");
    parser.AddFlag("no-covariance", "skip the first-order uncertainty (faster)");
    parser.AddPositional("FRAME|DIR", "gear frames or folders of frames", 1, cli::kUnlimited);
    parser.AddExample("measure_gear --camera camera.json --gear gear.yaml --out results.jsonl "
                      "frames/");
    parser.AddExample("measure_gear --camera camera.json --gear gear.yaml --link link.json "
                      "--overlay check/ frame_0001.png",
                      "also in the tracker frame, with overlay images");
    const cli::Args args = parser.Parse(argc, argv);

    const Camera camera = ReadCamera(args.String("camera"));
    const GearSpec gear = ReadGearYaml(args.String("gear"));
    gear.Validate(args.String("gear"));
    std::optional<TrackerLink> link;
    if (args.Has("link")) link = ReadLinkJson(args.String("link"));
    GearMeasurementOptions options;
    options.detector.subpixel = SubpixelMethodFromString(args.String("subpixel"));
    options.compute_covariance = !args.Flag("no-covariance");
    if (args.Has("prior-normal")) {
      const std::vector<double> n = args.DoubleList("prior-normal");
      if (n.size() != 3 || Eigen::Vector3d(n[0], n[1], n[2]).norm() == 0.0)
        throw cli::UsageError("--prior-normal needs three numbers, not all zero");
      options.prior_normal = Eigen::Vector3d(n[0], n[1], n[2]).normalized();
    }
    const std::vector<double> range = args.DoubleList("range-mm");
    if (range.size() != 2 || !(range[0] > 0) || !(range[1] > range[0]))
      throw cli::UsageError("--range-mm needs MIN,MAX with 0 < MIN < MAX");
    options.min_distance_mm = range[0];
    options.max_distance_mm = range[1];
    std::optional<std::string> overlay_dir = args.OptionalString("overlay");
    if (overlay_dir) cli::EnsureDirectory(*overlay_dir);
    const std::vector<std::string> frames = cli::ExpandInputs(args.Positional("FRAME|DIR"));

    std::string lines;
    int failed = 0;
    for (size_t i = 0; i < frames.size(); ++i) {
      const std::string& path = frames[i];
      std::string line;
      try {
        const cv::Mat image = cli::LoadImageGray(path);
        const GearMeasurement m = MeasureGear(image, camera, gear, options);
        line = GearMeasurementJsonLine(path, m, link ? &*link : nullptr);
        if (overlay_dir) {
          const std::string stem = std::filesystem::path(path).stem().string();
          cli::WritePngAtomic(*overlay_dir + "/" + stem + "_overlay.png",
                              RenderGearOverlay(image, camera, m));
        }
        if (!m.ok) {
          ++failed;
          cli::Progress("measure_gear", static_cast<int>(i) + 1, static_cast<int>(frames.size()),
                        path + ": FAILED: " + m.error);
        } else {
          char buf[256];
          std::snprintf(buf, sizeof buf, "%s: centre (%.3f, %.3f, %.3f) mm, %d corners, %.0f ms",
                        path.c_str(), m.center_mm.x(), m.center_mm.y(), m.center_mm.z(),
                        m.corners_used, m.timings.total_ms);
          cli::Progress("measure_gear", static_cast<int>(i) + 1,
                        static_cast<int>(frames.size()), buf);
        }
      } catch (const std::exception& e) {
        // A bad frame (unreadable, wrong size for the camera, ...) is reported; the batch goes on.
        ++failed;
        line = GearFailureJsonLine(path, e.what());
        cli::Progress("measure_gear", static_cast<int>(i) + 1, static_cast<int>(frames.size()),
                      path + ": FAILED: " + e.what());
      }
      lines += line + "\n";
    }
    if (args.Has("out")) {
      WriteFileAtomic(args.String("out"), lines);
      cli::Status("measure_gear", "wrote " + args.String("out") + " (" +
                                      std::to_string(frames.size() - failed) + " ok, " +
                                      std::to_string(failed) + " failed)");
    } else {
      std::fputs(lines.c_str(), stdout);
    }
    return failed > 0 ? cli::kExitFailure : cli::kExitOk;
  });
}
