// Calibration of the real circle-grid sets in ../shared/datasets (or $CIRCLEMETRY_DATA), issue 6:
// per set, the views our detector finds vs a tuned cv::findCirclesGrid, and the RMS of every method
// on the same detections (ours: iterate, exact, mrcal; baseline: Zhang = cv::calibrateCamera), as
// ratios to Zhang's RMS, with fx of each method; and on the views both detectors find complete,
// Zhang's RMS from our centres and from OpenCV's (issue 14's acceptance: ours no higher).
//
//   build-xxx/bin/bench_calib_real [DATASETS_DIR]
#include <cstdio>
#include <filesystem>
#include <string>

#include "../tests/cpp/real_set_calibration.h"

using namespace circlemetry;

int main(int argc, char** argv) {
  std::string dir = argc > 1 ? argv[1] : testing::BenchDatasetsDir();
  if (argc > 2 || (argc > 1 && std::string(argv[1]).rfind("-", 0) == 0)) {
    std::fprintf(stderr, "usage: bench_calib_real [DATASETS_DIR]\n");
    return 2;
  }
  if (dir.empty() || !std::filesystem::is_directory(dir)) {
    std::fprintf(stderr,
                 "error: datasets directory not found (give DATASETS_DIR, set "
                 "CIRCLEMETRY_DATA or place shared/datasets beside the checkout)\n");
    return 2;
  }
  const std::vector<CalibrationMethod> methods = {
      CalibrationMethod::kZhang, CalibrationMethod::kIterate, CalibrationMethod::kExact,
      CalibrationMethod::kMrcal};
  std::printf(
      "%-24s %5s %5s %4s %5s %6s | %9s %9s %9s %9s | %7s %7s %7s | %10s %10s %10s %10s | %4s %8s "
      "%8s\n",
      "set", "views", "ours", "part", "other", "opencv", "rms_zhang", "rms_iter", "rms_exact",
      "rms_mrcal", "it/zh", "ex/zh", "mr/zh", "fx_zhang", "fx_iter", "fx_exact", "fx_mrcal", "both",
      "zh_ours", "zh_ocv");
  bool all_ok = true;
  for (const auto& set : testing::RealCircleSets()) {
    const testing::SetCalibration sc = testing::CalibrateRealSet(dir, set, methods, true);
    std::printf("%-24s %5zu %5d %4d %5d %6d |", set.name.c_str(), set.files.size(), sc.views_found,
                sc.views_partial, sc.views_other_size, sc.opencv_found);
    for (const auto& r : sc.results) std::printf(" %9.5f", r.ok() ? r.rms_px : NAN);
    std::printf(" |");
    const double zhang = sc.results[0].ok() ? sc.results[0].rms_px : NAN;
    for (size_t i = 1; i < sc.results.size(); ++i) {
      std::printf(" %7.4f", sc.results[i].ok() ? sc.results[i].rms_px / zhang : NAN);
    }
    std::printf(" |");
    for (const auto& r : sc.results) std::printf(" %10.2f", r.ok() ? r.camera.fx() : NAN);
    const testing::CommonViewsComparison common = testing::CompareOnCommonViews(sc);
    std::printf(" | %4d %8.5f %8.5f\n", common.views, common.ours.ok() ? common.ours.rms_px : NAN,
                common.opencv.ok() ? common.opencv.rms_px : NAN);
    for (const std::string& m : sc.missed) std::printf("    found by OpenCV only: %s\n", m.c_str());
    for (const CalibrationResult* r : {&common.ours, &common.opencv}) {
      if (common.views && !r->ok()) std::printf("    common views: %s\n", r->message.c_str());
    }
    for (size_t i = 0; i < sc.results.size(); ++i) {
      if (!sc.results[i].ok()) {
        all_ok = false;
        std::printf("    %s: %s\n", ToString(methods[i]).c_str(), sc.results[i].message.c_str());
      }
    }
  }
  std::printf(
      "(ours: complete grids found; part: partial views with certain labels, also "
      "calibrated; other: found but of another image size (camera), not calibrated;\n"
      " ratios < 1 mean a lower RMS than Zhang's on the same detections;\n"
      " both: views both detectors find complete; zh_ours / zh_ocv: Zhang's RMS on those views\n"
      " from our centres / from OpenCV's)\n");
  return all_ok ? 0 : 1;
}
