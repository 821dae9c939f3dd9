// Reproduces the paper's Table 2 (camera calibration when lens distortion exists) for the paper
// camera with its mild and severe distortion, columns truth, Zhang, iterate, exact, mrcal.
//
// Mode (a), like the paper, from geometry: the observations are the exact centres of the circles'
// distorted images (DistortedImageCenter, 256 boundary samples; no rendering, no noise). The
// bias-aware methods must recover fx, fy, cx, cy within 0.005 px and k1 within 1e-5, while Zhang
// (and mrcal, which models the same projected-centre measurement) keep the eccentricity bias.
//
//   bench_table2 [--views 30] [--max-tilt 50] [--seed 1] [--preset mild|severe|both]
//
// Mode (b), end to end on rendered images through the detector, is not implemented here yet.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "circlemetry/calib/calibrate.h"
#include "circlemetry/calib/circle_image.h"
#include "circlemetry/synth/board_scene.h"
#include "circlemetry/synth/presets.h"

using namespace circlemetry;

namespace {

struct Args {
  int views = 30;
  double max_tilt = 50.0;
  uint64_t seed = 1;
  std::string preset = "both";
};

Args Parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "error: %s needs a value\n", k.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (k == "--views") a.views = std::atoi(next().c_str());
    else if (k == "--max-tilt") a.max_tilt = std::atof(next().c_str());
    else if (k == "--seed") a.seed = std::strtoull(next().c_str(), nullptr, 10);
    else if (k == "--preset") a.preset = next();
    else {
      std::fprintf(stderr,
                   "usage: bench_table2 [--views N] [--max-tilt DEG] [--seed S] "
                   "[--preset mild|severe|both]\n");
      std::exit(k == "--help" ? 0 : 2);
    }
  }
  return a;
}

BoardSpec PaperBoard() {
  BoardSpec b;
  b.rows = 9;
  b.cols = 12;
  b.spacing_mm = 12.0;
  b.diameter_mm = 6.0;
  return b;
}

bool RunPreset(const std::string& name, synth::CameraPreset preset, const Args& args) {
  const Camera truth = synth::PresetCamera(preset);
  const BoardSpec board = PaperBoard();
  synth::BoardPoseSamplingOptions pose_options;
  pose_options.min_tilt_deg = 10.0;
  pose_options.max_tilt_deg = args.max_tilt;
  const auto poses = synth::SampleBoardPoses(truth, board, args.views, args.seed, pose_options);
  std::vector<ViewObservations> views;
  double max_ecc = 0.0, sum_ecc = 0.0;
  int n = 0;
  for (size_t v = 0; v < poses.size(); ++v) {
    ViewObservations obs;
    obs.source = "view" + std::to_string(v);
    obs.image_width = truth.width();
    obs.image_height = truth.height();
    const auto centers = board.CircleCenters();
    for (int i = 0; i < board.NumCircles(); ++i) {
      const Circle3d c = CircleOnPlane(poses[v].R, poses[v].t, centers[i], board.radius_mm());
      CircleObservation co;
      co.index = i;
      co.center_px = DistortedImageCenter(truth, c, 256);
      const double e = (co.center_px - ProjectedCircleCenter(truth, c)).norm();
      max_ecc = std::max(max_ecc, e);
      sum_ecc += e;
      ++n;
      obs.circles.push_back(co);
    }
    views.push_back(obs);
  }

  const std::vector<CalibrationMethod> methods = {CalibrationMethod::kZhang,
                                                  CalibrationMethod::kIterate,
                                                  CalibrationMethod::kExact,
                                                  CalibrationMethod::kMrcal};
  std::vector<CalibrationResult> results;
  for (auto m : methods) {
    CalibrationOptions o;
    o.method = m;
    o.compute_uncertainty = false;
    results.push_back(Calibrate(o, board, views, {truth.width(), truth.height()}));
    if (!results.back().ok()) {
      std::fprintf(stderr, "%s: %s failed: %s\n", name.c_str(), ToString(m).c_str(),
                   results.back().message.c_str());
    }
  }

  std::printf("\n## Table 2, %s distortion (paper camera %dx%d, %d views, tilt 10-%.0f deg, "
              "board %dx%d, %.0f mm circles; eccentricity mean %.3f px, max %.3f px)\n",
              name.c_str(), truth.width(), truth.height(), args.views, args.max_tilt, board.rows,
              board.cols, board.diameter_mm, sum_ecc / n, max_ecc);
  std::printf("%-6s %14s", "param", "truth");
  for (auto m : methods) std::printf(" %14s", ToString(m).c_str());
  std::printf("   |");
  for (auto m : methods) std::printf(" %10s", ("d_" + ToString(m)).c_str());
  std::printf("\n");
  const auto param_names = ParamNames(truth.model());
  for (size_t k = 0; k < param_names.size(); ++k) {
    const bool core = k < 4;
    const char* fmt = core ? " %14.4f" : " %14.7f";
    std::printf("%-6s", param_names[k].c_str());
    std::printf(fmt, truth.params()[k]);
    for (const auto& r : results) std::printf(fmt, r.ok() ? r.camera.params()[k] : NAN);
    std::printf("   |");
    for (const auto& r : results) {
      std::printf(core ? " %10.4f" : " %10.2e",
                  r.ok() ? r.camera.params()[k] - truth.params()[k] : NAN);
    }
    std::printf("\n");
  }
  std::printf("%-6s %14s", "rms", "");
  for (const auto& r : results) std::printf(" %14.6f", r.rms_px);
  std::printf("\n%-6s %14s", "time_s", "");
  for (const auto& r : results) std::printf(" %14.3f", r.solve_time_s);
  std::printf("\n");

  // Acceptance of mode (a): iterate and exact within 0.005 px (fx, fy, cx, cy) and 1e-5 (k1).
  bool pass = true;
  for (int idx : {1, 2}) {
    const auto& r = results[idx];
    double worst = 0.0;
    for (int k = 0; k < 4; ++k) worst = std::max(worst, std::abs(r.camera.params()[k] - truth.params()[k]));
    const double k1 = std::abs(r.camera.params()[4] - truth.params()[4]);
    const bool ok = r.ok() && worst <= 0.005 && k1 <= 1e-5;
    std::printf("%s %-7s max |core error| %.5f px, |k1 error| %.1e  -> %s\n", name.c_str(),
                ToString(methods[idx]).c_str(), worst, k1, ok ? "PASS" : "FAIL");
    pass = pass && ok;
  }
  const double zhang_fx = results[0].camera.fx() - truth.fx();
  const double exact_fx = results[2].camera.fx() - truth.fx();
  std::printf("%s Zhang fx error %.4f px = %.0fx the exact method's\n", name.c_str(), zhang_fx,
              std::abs(zhang_fx) / std::max(std::abs(exact_fx), 1e-9));
  return pass;
}

}  // namespace

int main(int argc, char** argv) {
  const Args args = Parse(argc, argv);
  bool pass = true;
  if (args.preset == "mild" || args.preset == "both") {
    pass = RunPreset("mild", synth::CameraPreset::kPaperMild, args) && pass;
  }
  if (args.preset == "severe" || args.preset == "both") {
    pass = RunPreset("severe", synth::CameraPreset::kPaperSevere, args) && pass;
  }
  std::printf("\nmode (a) %s\n", pass ? "PASS" : "FAIL");
  return pass ? 0 : 1;
}
