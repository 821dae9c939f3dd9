// calib_circles: calibrate a camera from circle-grid board images (docs/design.md#calib_circles).
// Detection, calibration, reporting and drawing are library code; this file only wires them.
#include <algorithm>
#include <exception>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "circlemetry/calib/board.h"
#include "circlemetry/calib/calibrate.h"
#include "circlemetry/calib/calibration_report.h"
#include "circlemetry/calib/calibration_report_html.h"
#include "circlemetry/calib/circle_grid_detector.h"
#include "circlemetry/calib/mrcal_optimization_inputs.h"
#include "circlemetry/core/camera_io.h"
#include "circlemetry/core/file_util.h"
#include "circlemetry/core/frame_pipeline.h"
#include "circlemetry/core/limits.h"
#include "cli_common.h"

namespace fs = std::filesystem;
using namespace circlemetry;

namespace {

constexpr const char* kTool = "calib_circles";

std::string Stem(const std::string& path) { return fs::path(path).stem().string(); }

std::string Beside(const std::string& out, const std::string& extension) {
  fs::path p(out);
  p.replace_extension(extension);
  return p.string();
}

int Main(int argc, char** argv) {
  cli::ArgParser parser(kTool, "Calibrates a camera from circle-grid board images, bias-free.");
  parser.SetDescription(
      "Detects the board in every image (HyperLS ellipse centres of sub-pixel contours), then "
      "calibrates with --method: zhang (cv::calibrateCamera on the centres; biased by the circles' "
      "eccentricity), iterate (the paper's compensation loop), exact (one bundle adjustment whose "
      "measurement is the centre of each circle's distorted image) or mrcal (libmrcal). Prints a "
      "side-by-side table with every --compare method (zhang is solved to its minimum from our "
      "start, and the table says whether cv::calibrateCamera alone would have got there), writes "
      "camera.json atomically (never a "
      "partial file), and beside it OpenCV YAML (<out>.yml) and mrcal (<out>.cameramodel) exports "
      "unless --no-export. --report-html DIR adds a self-contained DIR/report.html (figures and "
      "warnings for judging the calibration). See docs/calibration.md.");
  parser.AddOption("board", "FILE", "board.yaml describing the circle grid").Required();
  parser.AddFlag("iterate", "same as --method iterate");
  parser.AddOption("method", "NAME", "calibration method")
      .Default("iterate")
      .Choices(EnumNames<CalibrationMethod>());
  parser.AddOption("compare", "LIST", "further methods for the table, e.g. zhang,mrcal")
      .StringList()
      .Choices(EnumNames<CalibrationMethod>());
  std::vector<std::string> lens_models;  // from the one registry (camera_models.h)
  for (const LensModelInfo& m : AllLensModels()) lens_models.push_back(m.name);
  parser.AddOption("lens", "MODEL", "lens model").Default("opencv5").Choices(lens_models);
  parser.AddOption("out", "FILE", "camera.json to write").Required();
  parser.AddOption("report", "FILE", "report.json with per-view, per-circle residuals");
  parser.AddOption("report-html", "DIR",
                   "write DIR/report.html: coverage, residuals, uncertainty map, warnings");
  parser
      .AddOption("report-depth-mm", "MM",
                 "distance of the report's uncertainty map (default: mean board distance)")
      .Double();
  parser.AddOption("overlay", "DIR", "write <image>_overlay.png per view into DIR");
  parser
      .AddOption("overlay-scale", "K",
                 "residual vector magnification in overlays (0: auto, rms drawn as 20 px)")
      .Double()
      .Default("0");
  parser.AddOption("max-iterations", "N", "iterate: maximum outer iterations").Int().Default("20");
  parser.AddOption("tolerance", "PX", "iterate: stop when offsets change less")
      .Double()
      .Default("1e-4");
  parser.AddFlag("no-export", "do not write <out>.yml and <out>.cameramodel");
  cli::AddPrefetchOption(parser);
  parser.AddFlag("board-warp",
                 "iterate/exact/mrcal: also fit mrcal's two-parameter board bend (sag in mm)");
  parser.AddPositional("IMAGE|DIR", "board images or folders of them", 1, cli::kUnlimited);
  parser.AddExample(
      "calib_circles --board board.yaml --iterate --compare zhang,mrcal "
      "--out camera.json --report report.json shots/",
      "the paper's method, compared with Zhang and mrcal");
  parser.AddExample("calib_circles --board board.yaml --method exact --out cam.json img*.png");
  const cli::Args args = parser.Parse(argc, argv);

  if (args.Flag("iterate") && args.Given("method") && args.String("method") != "iterate") {
    throw cli::UsageError(std::string(kTool) + ": --iterate contradicts --method " +
                          args.String("method") + " (give one of them)");
  }
  const std::vector<std::string> images = cli::ExpandInputs(args.Positional("IMAGE|DIR"));
  if (images.size() > static_cast<size_t>(limits::kMaxViews)) {
    throw cli::UsageError(std::string(kTool) + ": " + std::to_string(images.size()) +
                          " images exceed the " + std::to_string(limits::kMaxViews) +
                          " views one calibration takes");
  }
  const std::string out = args.String("out");
  const bool exports = !args.Flag("no-export");

  // Every file of the run is checked before the work: a wrong command line costs nothing and
  // leaves every file as it was.
  RunFiles files;
  files.AddInput(args.String("board"), "--board");
  for (const std::string& image : images) files.AddInput(image, "image");
  files.AddOutput(out, "--out");
  if (exports) {
    files.AddOutput(Beside(out, ".yml"), "export");
    files.AddOutput(Beside(out, ".cameramodel"), "export");
  }
  if (args.Has("report")) files.AddOutput(args.String("report"), "--report");
  if (args.Has("overlay")) files.AddOutputDirectory(args.String("overlay"), "--overlay");
  if (args.Has("report-html")) {
    files.AddOutputDirectory(args.String("report-html"), "--report-html");
    files.AddOutputInDirectory(args.String("report-html"), "report.html", "--report-html");
  }
  files.Check();
  HtmlReportOptions html_options;
  if (args.Has("report-depth-mm")) {
    if (!args.Has("report-html")) {
      throw cli::UsageError(std::string(kTool) + ": --report-depth-mm needs --report-html");
    }
    html_options.uncertainty_depth_mm = cli::DoubleInRange(args, "report-depth-mm", 1e-3, 1e9);
  }

  const BoardSpec board = ReadBoardYaml(args.String("board"));
  CalibrationOptions options;
  options.method = args.Flag("iterate") ? CalibrationMethod::kIterate
                                        : CalibrationMethodFromString(args.String("method"));
  options.lens_model = LensModelFromName(args.String("lens"));
  options.max_iterations = cli::IntInRange(args, "max-iterations", 1, 1000);
  options.tolerance_px = cli::DoubleInRange(args, "tolerance", 1e-12, 1.0);
  options.estimate_board_warp = args.Flag("board-warp");
  options.progress = [](const std::string& line) { cli::Status(kTool, line); };

  // Detection.
  std::vector<ViewObservations> views;
  std::vector<ViewDetectionRecord> detection;
  Eigen::Vector2i image_size(0, 0);
  std::string first_image;
  FramePipelineOptions pipeline;
  pipeline.prefetch = cli::PrefetchModeOption(args);
  ForEachFrame(
      images,
      [&](PipelineFrame& frame) {
        const size_t i = static_cast<size_t>(frame.index);
        cli::Progress(kTool, static_cast<int>(i) + 1, static_cast<int>(images.size()),
                      "detecting " + images[i]);
        // An unreadable image ends the run, as it did before the prefetch: a calibration is not
        // made of whichever views happened to load.
        if (frame.error) std::rethrow_exception(frame.error);
        const cv::Mat& image = frame.image;
        if (first_image.empty()) {
          image_size = {image.cols, image.rows};
          first_image = images[i];
        } else if (image.cols != image_size.x() || image.rows != image_size.y()) {
          throw InputError(images[i] + ": image is " + std::to_string(image.cols) + "x" +
                           std::to_string(image.rows) + " but " + first_image + " is " +
                           std::to_string(image_size.x()) + "x" + std::to_string(image_size.y()) +
                           " (all images must have the same size)");
        }
        const DetectionResult d = DetectCircleGrid(image, board, {}, images[i]);
        ViewDetectionRecord rec;
        rec.source = images[i];
        rec.status = ToString(d.status);
        rec.message = d.message;
        rec.time_ms = d.stats.time_total_ms;
        ViewObservations obs = d.observations;
        obs.source = images[i];
        obs.image_width = image.cols;
        obs.image_height = image.rows;
        if (d.status != DetectionStatus::kOk && d.status != DetectionStatus::kPartial) {
          obs.circles.clear();
          cli::Status(kTool, "no board in " + images[i] + ": " + d.message);
        }
        rec.circles = static_cast<int>(obs.circles.size());
        rec.circles_recovered = obs.circles.empty() ? 0 : d.stats.circles_recovered;
        for (const auto& c : obs.circles) rec.mean_fit_rms_px += c.fit_rms_px / rec.circles;
        detection.push_back(rec);
        views.push_back(std::move(obs));
      },
      pipeline);
  auto detection_summary = [&] {
    std::ostringstream s;
    for (const auto& d : detection) {
      if (!d.message.empty()) s << "\n  " << d.source << ": " << d.message;
    }
    return s.str();
  };

  // Calibration: ours first, then the comparisons.
  std::vector<CalibrationMethod> methods = {options.method};
  if (args.Has("compare")) {
    for (const auto& name : args.List("compare")) {
      const CalibrationMethod m = CalibrationMethodFromString(name);
      if (std::find(methods.begin(), methods.end(), m) == methods.end()) methods.push_back(m);
    }
  }
  std::vector<CalibrationResult> results;
  for (CalibrationMethod m : methods) {
    CalibrationOptions o = options;
    o.method = m;
    // The zhang column is solved to its minimum from our start; say whether OpenCV alone gets
    // there.
    o.check_unseeded_opencv = m == CalibrationMethod::kZhang;
    try {
      results.push_back(Calibrate(o, board, views, image_size));
    } catch (const InputError& e) {
      // When most views see a board that is not the one the spec describes, say that first:
      // it is the one thing to fix.
      int mismatched = 0;
      std::string example;
      for (const auto& d : detection) {
        if (d.status != ToString(DetectionStatus::kBoardMismatch)) continue;
        if (mismatched++ == 0) example = d.message;
      }
      std::string diagnosis;
      if (2 * mismatched >= static_cast<int>(detection.size())) {
        diagnosis = "--board " + args.String("board") + " does not describe the board in the " +
                    "images (" + std::to_string(mismatched) + " of " +
                    std::to_string(detection.size()) + " views; e.g. " + example + "); ";
      }
      throw InputError(diagnosis + e.what() + detection_summary());
    }
    const CalibrationResult& r = results.back();
    for (size_t v = 0; v < r.views.size(); ++v) {
      if (!r.views[v].used && !detection[v].message.empty()) {
        results.back().views[v].rejection_reason = detection[v].message;
      }
    }
    if (!r.ok()) {
      if (m == options.method) {
        throw std::runtime_error(ToString(m) + " calibration failed: " + r.message);
      }
      cli::Status(kTool, ToString(m) + " (comparison) failed: " + r.message);
    }
  }
  std::cout << FormatCalibrationComparison(results);
  for (const CalibrationResult& r : results) {
    if (!r.board_warp_estimated) continue;
    std::ostringstream line;
    line.setf(std::ios::fixed);
    line.precision(4);
    line << "board warp (" << ToString(r.method) << "): sag x " << r.board_warp_mm.x() << " ± "
         << r.board_warp_stddev_mm.x() << " mm, y " << r.board_warp_mm.y() << " ± "
         << r.board_warp_stddev_mm.y() << " mm\n";
    std::cout << line.str();
  }
  for (const CalibrationWarning& w : CalibrationWarnings(results[0])) {
    cli::Status(kTool, "warning: " + w.subject + ": " + w.reason + "; " + w.advice);
  }

  // Outputs: the overlays are pictures for people and are written first, each on its own; the
  // camera, its exports and the report belong together and replace the old ones together.
  if (args.Has("overlay")) {
    const std::string dir = args.String("overlay");
    cli::EnsureDirectory(dir);
    // The views that get an overlay, decoded again (the detection kept no images) with the same
    // prefetch.
    std::vector<size_t> drawn;
    std::vector<std::string> drawn_images;
    for (size_t v = 0; v < views.size(); ++v) {
      if (!results[0].views[v].used) continue;
      const std::string path = (fs::path(dir) / (Stem(images[v]) + "_overlay.png")).string();
      const std::string input = files.InputRole(path);
      if (!input.empty()) {
        cli::Status(kTool, "warning: overlay " + path + " not written: it is " + input);
        continue;
      }
      drawn.push_back(v);
      drawn_images.push_back(images[v]);
    }
    ForEachFrame(
        drawn_images,
        [&](PipelineFrame& frame) {
          const size_t v = drawn[static_cast<size_t>(frame.index)];
          const std::string path = (fs::path(dir) / (Stem(images[v]) + "_overlay.png")).string();
          cli::Progress(kTool, static_cast<int>(v) + 1, static_cast<int>(views.size()),
                        "overlay " + images[v]);
          if (frame.error) std::rethrow_exception(frame.error);
          const double scale = args.Double("overlay-scale") > 0
                                   ? args.Double("overlay-scale")
                                   : 20.0 / std::max(results[0].views[v].rms_px, 1e-6);
          const cv::Mat overlay =
              DrawCalibrationOverlay(frame.image, views[v], results[0].views[v], scale);
          cli::WritePngAtomic(path, overlay);
        },
        pipeline);
  }
  CameraFile camera_file = CameraFileFromCalibration(results[0]);
  std::string command_line;
  for (int i = 0; i < argc; ++i) command_line += (i ? " " : "") + std::string(argv[i]);
  camera_file.provenance = MakeProvenance(kTool, command_line);
  OutputTransaction outputs;
  if (args.Has("report")) {
    outputs.Stage(args.String("report"), CalibrationReportJson(results, detection));
  }
  if (args.Has("report-html")) {
    cli::EnsureDirectory(args.String("report-html"));
    html_options.command_line = command_line;
    outputs.Stage((fs::path(args.String("report-html")) / "report.html").string(),
                  CalibrationReportHtml(results, detection, html_options));
  }
  if (exports) {
    outputs.Stage(Beside(out, ".yml"), OpenCVCameraString(camera_file));
    // Only the mrcal method's model carries optimization_inputs: they are mrcal's problem, whose
    // optimum is that method's camera and no other (mrcal_optimization_inputs.h).
    outputs.Stage(Beside(out, ".cameramodel"), results[0].method == CalibrationMethod::kMrcal
                                                   ? MrcalCameraModelWithOptimizationInputs(
                                                         camera_file, results[0], board, options)
                                                   : MrcalCameraModelString(camera_file));
  }
  outputs.Stage(out, CameraJsonString(camera_file));
  outputs.Commit();
  cli::Status(kTool, "wrote " + out);
  return cli::kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  return cli::RunCli(argc, argv, [&] { return Main(argc, argv); });
}
