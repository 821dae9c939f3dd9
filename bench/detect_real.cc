// Our detector vs a tuned cv::findCirclesGrid on the real circle-grid sets in ../shared/datasets
// (or $CIRCLEMETRY_DATA): views found by each, mean distance between the two where both found, and
// time per view, as a table with ratios.
//
//   build-xxx/bin/bench_detect_real [DATASETS_DIR] [--verbose]
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "../tests/cpp/real_circle_sets.h"

using namespace circlemetry;

int main(int argc, char** argv) {
  std::string dir;
  bool verbose = false;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--verbose"))
      verbose = true;
    else
      dir = argv[i];
  }
  if (dir.empty()) dir = testing::BenchDatasetsDir();  // $CIRCLEMETRY_DATA or ../shared/datasets
  if (dir.empty() || !std::filesystem::is_directory(dir)) {
    std::fprintf(stderr,
                 "error: datasets directory not found (give DATASETS_DIR, set "
                 "CIRCLEMETRY_DATA or place shared/datasets beside the checkout)\n");
    return 2;
  }
  std::printf("%-22s %5s %6s %7s %6s %14s %10s %10s %7s\n", "set", "views", "ours", "opencv",
              "both", "|ours-cv| px", "ours ms", "cv ms", "cv/ours");
  for (const auto& set : testing::RealCircleSets()) {
    const testing::SetComparison sc = testing::CompareOnSet(dir, set);
    const double n = set.files.size();
    std::printf("%-22s %5zu %6d %7d %6d %14.3f %10.1f %10.1f %7.1f\n", set.name.c_str(),
                set.files.size(), sc.ours_found, sc.opencv_found, sc.both, sc.mean_distance_px,
                sc.ours_ms / n, sc.opencv_ms / n, sc.opencv_ms / sc.ours_ms);
    for (const auto& v : sc.views) {
      if (verbose || v.ours != DetectionStatus::kOk)
        std::printf("    %-16s ours %-18s opencv %-3s %s\n", v.file.c_str(),
                    ToString(v.ours).c_str(), v.opencv ? "yes" : "no", v.message.c_str());
    }
  }
  std::printf(
      "(BoofCV's hexagonal 24x28 grid is not in the table: its lattice is hexagonal, not "
      "OpenCV's asymmetric layout; see docs/detection.md)\n");
  return 0;
}
