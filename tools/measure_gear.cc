// measure_gear: addendum-circle centre and axis of a gear in each frame (docs/measure_gear.md).
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "circlemetry/core/camera_io.h"
#include "circlemetry/core/file_util.h"
#include "circlemetry/core/frame_pipeline.h"
#include "circlemetry/metrology/gear_measurement.h"
#include "circlemetry/metrology/gear_report.h"
#include "circlemetry/metrology/gear_spec.h"
#include "circlemetry/metrology/tracker_link.h"
#include "cli_common.h"

namespace {

// The overlay is a picture for people; failing to write it does not fail the measurement.
void WriteOverlay(const circlemetry::RunFiles& files, const std::string& dir,
                  const std::string& frame, const cv::Mat& image, const circlemetry::Camera& camera,
                  const circlemetry::GearMeasurement& m) {
  namespace cli = circlemetry::cli;
  const std::string stem = std::filesystem::path(frame).stem().string();
  const std::string path = (std::filesystem::path(dir) / (stem + "_overlay.png")).string();
  const std::string input = files.InputRole(path);
  if (!input.empty()) {
    cli::Status("measure_gear", "warning: overlay " + path + " not written: it is " + input);
    return;
  }
  try {
    cli::WritePngAtomic(path, circlemetry::RenderGearOverlay(image, camera, m));
  } catch (const std::exception& e) {
    cli::Status("measure_gear", std::string("warning: overlay not written: ") + e.what());
  }
}

}  // namespace

int main(int argc, char** argv) {
  using namespace circlemetry;
  return cli::RunCli(argc, argv, [&] {
    cli::ArgParser parser("measure_gear",
                          "Measures the addendum circle (centre, axis) of a gear in each frame.");
    parser.SetDescription(
        "For every frame: coarse localisation on a decimated copy, adaptive Canny and improved\n"
        "CSS corners in an annulus around the teeth only, sub-pixel tooth-tip corners,\n"
        "undistortion with the camera model, a robust HyperLS addendum ellipse and the circle\n"
        "pose from it and the addendum radius. Writes one JSON line per frame as soon as it is\n"
        "done (camera frame, and tracker frame with --link), so a batch stopped midway leaves\n"
        "valid JSON Lines. A frame that fails is reported with its reason and the batch goes on;\n"
        "the exit code is 1 if any frame failed, 2 for bad usage or unreadable camera/gear/link\n"
        "files (checked, like every output, before the first frame). See docs/measure_gear.md.");
    parser
        .AddOption("camera", "FILE", "calibrated camera (camera.json, OpenCV YAML or .cameramodel)")
        .Required();
    parser.AddOption("gear", "FILE", "gear.yaml (addendum_diameter_mm, teeth, ...)").Required();
    parser.AddOption("link", "FILE", "link.json from link_tracker: also report the tracker frame");
    parser.AddOption("out", "FILE",
                     "results.jsonl, one line per frame as it finishes (default: stdout)");
    parser.AddOption("frames-from", "FILE",
                     "read frame paths from FILE, one per line, as they arrive ('-': stdin)");
    parser.AddOption("overlay", "DIR", "write <frame>_overlay.png per frame into DIR");
    parser
        .AddOption("subpixel", "METHOD",
                   "corner refinement: edge (default) or the paper's quadratic")
        .Choices(EnumNames<SubpixelMethod>())
        .Default("edge");
    parser
        .AddOption("corner-search", "METHOD",
                   "how tip corners are found: css (edges, chains and CSS corners, the paper's) "
                   "or profiles (grey-level profiles across the teeth; faster)")
        .Choices(EnumNames<CornerSearch>())
        .Default("css");
    parser.AddOption("prior-normal", "X,Y,Z", "nominal axis (camera frame) to pick the normal")
        .DoubleList();
    parser.AddOption("range-mm", "MIN,MAX", "plausible camera-to-gear distance")
        .DoubleList()
        .Default("100,5000");
    parser.AddFlag("no-covariance", "skip the first-order uncertainty (faster)");
    cli::AddPrefetchOption(parser);
    parser.AddPositional("FRAME|DIR",
                         "gear frames or folders of frames; '-' reads paths from stdin", 0,
                         cli::kUnlimited);
    parser.AddExample(
        "measure_gear --camera camera.json --gear gear.yaml --out results.jsonl "
        "frames/");
    parser.AddExample(
        "measure_gear --camera camera.json --gear gear.yaml --link link.json "
        "--overlay check/ frame_0001.png",
        "also in the tracker frame, with overlay images");
    parser.AddExample(
        "ls /cell/frames/*.png | measure_gear --camera camera.json --gear gear.yaml "
        "--out results.jsonl -",
        "frame paths from stdin, results appended as each frame finishes");
    const cli::Args args = parser.Parse(argc, argv);

    cli::FrameFeed feed(args.Positional("FRAME|DIR"), args.OptionalString("frames-from"));
    const std::string out = args.OptionalString("out").value_or("-");
    const std::optional<std::string> overlay_dir = args.OptionalString("overlay");

    // Everything the run reads and writes is checked before any work, so a wrong command line
    // leaves every file as it was.
    RunFiles files;
    files.AddInput(args.String("camera"), "--camera");
    files.AddInput(args.String("gear"), "--gear");
    if (args.Has("link")) files.AddInput(args.String("link"), "--link");
    if (args.Has("frames-from")) files.AddInput(args.String("frames-from"), "--frames-from");
    for (const std::string& f : feed.upfront()) files.AddInput(f, "frame");
    if (out != "-") files.AddOutput(out, "--out");
    if (overlay_dir) files.AddOutputDirectory(*overlay_dir, "--overlay");
    files.Check();

    const Camera camera = ReadCamera(args.String("camera"));
    const GearSpec gear = ReadGearYaml(args.String("gear"));
    gear.Validate(args.String("gear"));
    std::optional<TrackerLink> link;
    if (args.Has("link")) link = ReadLinkJson(args.String("link"));
    GearMeasurementOptions options;
    options.detector.subpixel = SubpixelMethodFromString(args.String("subpixel"));
    options.detector.corner_search = EnumFromName<CornerSearch>(args.String("corner-search"));
    options.compute_covariance = !args.Flag("no-covariance");
    if (args.Has("prior-normal")) {
      const std::vector<double> n = args.DoubleList("prior-normal");
      if (n.size() != 3 || !Eigen::Vector3d(n[0], n[1], n[2]).allFinite() ||
          Eigen::Vector3d(n[0], n[1], n[2]).norm() == 0.0)
        throw cli::UsageError("--prior-normal needs three finite numbers, not all zero");
      options.prior_normal = Eigen::Vector3d(n[0], n[1], n[2]).normalized();
    }
    const std::vector<double> range = args.DoubleList("range-mm");
    if (range.size() != 2 || !(range[0] > 0) || !(range[1] > range[0]) || !std::isfinite(range[1]))
      throw cli::UsageError("--range-mm needs MIN,MAX with 0 < MIN < MAX");
    options.min_distance_mm = range[0];
    options.max_distance_mm = range[1];
    if (overlay_dir) cli::EnsureDirectory(*overlay_dir);

    // One JSON line per frame, on the file as soon as the frame is done: a batch killed midway
    // leaves valid JSON Lines with every finished frame.
    LineWriter results(out);
    int failed = 0, done = 0;
    // Fixed before the first frame: the feed is read on the prefetch's thread meanwhile.
    const int total = feed.known_total();
    FramePipelineOptions pipeline;
    pipeline.prefetch = cli::PrefetchModeOption(args);
    pipeline.load = [&](const std::string& path) {
      if (out != "-" && SameFile(path, out)) {
        throw InputError(path + ": is the --out file of this run, not a frame");
      }
      return cli::LoadImageGray(path);
    };
    ForEachFrame([&](std::string* path) { return feed.Next(path); },
                 [&](PipelineFrame& frame) {
                   ++done;
                   const std::string& path = frame.path;
                   std::string line;
                   try {
                     if (frame.error) std::rethrow_exception(frame.error);
                     const cv::Mat& image = frame.image;
                     const GearMeasurement m = MeasureGear(image, camera, gear, options);
                     line = GearMeasurementJsonLine(path, m, link ? &*link : nullptr);
                     if (overlay_dir) WriteOverlay(files, *overlay_dir, path, image, camera, m);
                     if (!m.ok()) {
                       ++failed;
                       cli::Progress("measure_gear", done, total, path + ": FAILED: " + m.message);
                     } else {
                       char buf[256];
                       std::snprintf(buf, sizeof buf,
                                     "%s: centre (%.3f, %.3f, %.3f) mm, %d corners, %.0f ms",
                                     path.c_str(), m.center_mm.x(), m.center_mm.y(),
                                     m.center_mm.z(), m.corners_used, m.timings.total_ms);
                       cli::Progress("measure_gear", done, total, buf);
                     }
                   } catch (const std::exception& e) {
                     // A bad frame (unreadable, wrong size for the camera, ...) is reported; the
                     // batch goes on.
                     ++failed;
                     line = GearFailureJsonLine(path, e.what());
                     cli::Progress("measure_gear", done, total, path + ": FAILED: " + e.what());
                   }
                   results.Append(line);
                 },
                 pipeline);
    if (out != "-") {
      cli::Status("measure_gear", "wrote " + out + " (" + std::to_string(done - failed) + " ok, " +
                                      std::to_string(failed) + " failed)");
    }
    return failed > 0 ? cli::kExitFailure : cli::kExitOk;
  });
}
