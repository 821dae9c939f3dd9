// link_tracker: camera ↔ laser-tracker link from one image of sphere targets
// (docs/tracker_link.md).
#include <cstdio>
#include <sstream>

#include "circlemetry/core/camera_io.h"
#include "circlemetry/core/file_util.h"
#include "circlemetry/metrology/tracker_link.h"
#include "cli_common.h"

int main(int argc, char** argv) {
  using namespace circlemetry;
  return cli::RunCli(argc, argv, [&] {
    cli::ArgParser parser("link_tracker",
                          "Solves tracker_from_camera from an image of >= 3 sphere targets.");
    parser.SetDescription(
        "Detects the sphere targets (SMRs) in IMAGE, computes each sphere's exact 3-D centre in "
        "the\n"
        "camera frame from its silhouette conic and radius, matches them to the tracker "
        "coordinates\n"
        "in targets.json by their inter-sphere distances, and solves the 3-D/3-D absolute\n"
        "orientation (unique from 3 spheres, unlike P3P). Writes link.json with the transform,\n"
        "per-target residuals and the 6x6 covariance of (rvec, t).");
    parser
        .AddOption("camera", "FILE", "calibrated camera (camera.json, OpenCV YAML or .cameramodel)")
        .Required();
    parser.AddOption("targets", "FILE", "targets.json: names, radii and tracker coordinates (mm)")
        .Required();
    parser.AddOption("out", "FILE", "link.json to write").Required();
    parser.AddOption("polarity", "P", "sphere appearance")
        .Choices(EnumNames<SpherePolarity>())
        .Default("auto");
    parser.AddOption("min-radius-px", "PX", "ignore blobs smaller than this").Double().Default("4");
    parser.AddOption("tracker-sigma-mm", "MM", "uncertainty of the tracker coordinates")
        .Double()
        .Default("0");
    parser.AddPositional("IMAGE", "image of the sphere targets");
    parser.AddExample(
        "link_tracker --camera camera.json --targets targets.json --out link.json "
        "targets.png");
    const cli::Args args = parser.Parse(argc, argv);

    RunFiles files;
    files.AddInput(args.String("camera"), "--camera");
    files.AddInput(args.String("targets"), "--targets");
    files.AddInput(args.Positional("IMAGE").at(0), "image");
    files.AddOutput(args.String("out"), "--out");
    files.Check();

    const Camera camera = ReadCamera(args.String("camera"));
    const std::vector<TrackerTarget> targets = ReadTargetsJson(args.String("targets"));
    const cv::Mat image = cli::LoadImageGray(args.Positional("IMAGE").at(0));
    LinkTrackerOptions options;
    options.detector.polarity = EnumFromName<SpherePolarity>(args.String("polarity"));
    options.detector.min_radius_px = args.Double("min-radius-px");
    options.tracker_sigma_mm = args.Double("tracker-sigma-mm");
    if (options.tracker_sigma_mm < 0.0) throw InputError("--tracker-sigma-mm must be >= 0");

    const LinkTrackerResult result = LinkTrackerFromImage(image, camera, targets, options);
    if (!result.ok()) {
      throw InputError(args.Positional("IMAGE").at(0) + ": " + result.message +
                       " (spheres detected: " + std::to_string(result.detections.size()) + ")");
    }
    WriteLinkJson(args.String("out"), result.link);
    std::ostringstream s;
    s.precision(4);
    s << "link_tracker: " << result.message << "\n";
    for (const auto& t : result.link.targets) {
      s << "  " << t.name << ": residual " << t.residual_mm.norm() << " mm\n";
    }
    s << "wrote " << args.String("out") << "\n";
    std::fputs(s.str().c_str(), stdout);
    return 0;
  });
}
