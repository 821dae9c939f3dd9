// Reproduces the paper's Table 2 (camera calibration when lens distortion exists) for the paper
// camera with its mild and severe distortion, columns truth, Zhang, iterate, exact, mrcal.
//
// Mode (a), like the paper, from geometry: the observations are the exact centres of the circles'
// distorted images (DistortedImageCenter, 256 boundary samples; no rendering, no noise). The
// bias-aware methods must recover fx, fy, cx, cy within 0.005 px and k1 within 1e-5, while Zhang
// (and mrcal, which models the same projected-centre measurement) keep the eccentricity bias.
//
// Mode (b), end to end: every view is rendered at the camera's full size (synth/board_scene.h:
// exact coverage, σ = 0.7 px blur, 8-bit), detected (calib/circle_grid_detector.h) and calibrated.
// Each view's ideal blurred image is rendered once; the noise-free image and the --seeds noisy ones
// (--noise-dn, a different noise stream per seed) are formed from it, and every method calibrates
// the same detections. Acceptance:
//   noise-free: iterate and exact |fx|, |fy| errors ≤ ¼ of Zhang's |fx| error on the same images,
//               |cx|, |cy| errors ≤ 0.3 px;
//   noisy:      for every seed, iterate and exact errors of fx, fy, cx, cy ≤ 3 × their reported σ.
//
// Board (both modes): 7 × 9 circles, 20 mm spacing, 10 mm diameter (plate 200 × 160 mm), sampled at
// 10-50° tilt so that the plate spans ~¾ of the frame: ≈0.95 m away at the paper's f = 27890 px,
// circles ≈ 290 px across, eccentricity up to 0.7 px, Zhang's fx bias ≈ −0.85 px. The
// eccentricity grows with (circle radius / distance)², so for a board filling a given part of the
// frame it is set by diameter / board extent; a 9 × 12 board with the same circles is 1.5 m away
// and gives only −0.31 px (docs/calibration.md).
//
//   bench_table2 [--mode a|b|both] [--preset mild|severe|both] [--views 30] [--max-tilt 50]
//                (preset default: both in mode (a), mild in mode (b), ~7 min at full size)
//                [--seed 1] [--seeds 10] [--noise-dn 2] [--quarter] [--rows 7 --cols 9
//                --spacing-mm 20 --diameter-mm 10] [--fill 0.75]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "circlemetry/calib/calibrate.h"
#include "circlemetry/calib/circle_grid_detector.h"
#include "circlemetry/calib/circle_image.h"
#include "circlemetry/synth/board_scene.h"
#include "circlemetry/synth/imaging.h"
#include "circlemetry/synth/presets.h"

using namespace circlemetry;

namespace {

struct Args {
  std::string mode = "a";
  std::string preset;  // empty: both presets in mode (a), mild only in mode (b)
  int views = 30;
  double min_tilt = 10.0;
  double max_tilt = 50.0;
  uint64_t seed = 1;
  int seeds = 10;
  double noise_dn = 2.0;
  bool quarter = false;
  BoardSpec board;
  double fill = 0.75;
};

[[noreturn]] void Usage(int code) {
  std::fprintf(code ? stderr : stdout,
               "usage: bench_table2 [--mode a|b|both] [--preset mild|severe|both] [--views N]\n"
               "                    [--min-tilt DEG] [--max-tilt DEG] [--seed S] [--seeds N]\n"
               "                    [--noise-dn SIGMA] [--quarter] [--rows R] [--cols C]\n"
               "                    [--spacing-mm S] [--diameter-mm D] [--fill F]\n"
               "mode a: exact centres (geometry); mode b: rendered, detected, calibrated.\n"
               "--preset defaults to both in mode a and to mild in mode b (~7 min at full size).\n"
               "full acceptance run: bench_table2 --mode both\n");
  std::exit(code);
}

Args Parse(int argc, char** argv) {
  Args a;
  a.board.rows = 7;
  a.board.cols = 9;
  a.board.spacing_mm = 20.0;
  a.board.diameter_mm = 10.0;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "error: %s needs a value\n", k.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (k == "--mode")
      a.mode = next();
    else if (k == "--preset")
      a.preset = next();
    else if (k == "--views")
      a.views = std::atoi(next().c_str());
    else if (k == "--min-tilt")
      a.min_tilt = std::atof(next().c_str());
    else if (k == "--max-tilt")
      a.max_tilt = std::atof(next().c_str());
    else if (k == "--seed")
      a.seed = std::strtoull(next().c_str(), nullptr, 10);
    else if (k == "--seeds")
      a.seeds = std::atoi(next().c_str());
    else if (k == "--noise-dn")
      a.noise_dn = std::atof(next().c_str());
    else if (k == "--quarter")
      a.quarter = true;
    else if (k == "--rows")
      a.board.rows = std::atoi(next().c_str());
    else if (k == "--cols")
      a.board.cols = std::atoi(next().c_str());
    else if (k == "--spacing-mm")
      a.board.spacing_mm = std::atof(next().c_str());
    else if (k == "--diameter-mm")
      a.board.diameter_mm = std::atof(next().c_str());
    else if (k == "--fill")
      a.fill = std::atof(next().c_str());
    else if (k == "--help" || k == "-h")
      Usage(0);
    else {
      std::fprintf(stderr, "error: unknown argument '%s'\n", k.c_str());
      Usage(2);
    }
  }
  if (a.mode != "a" && a.mode != "b" && a.mode != "both") {
    std::fprintf(stderr, "error: --mode must be a, b or both\n");
    std::exit(2);
  }
  if (!a.preset.empty() && a.preset != "mild" && a.preset != "severe" && a.preset != "both") {
    std::fprintf(stderr, "error: --preset must be mild, severe or both\n");
    std::exit(2);
  }
  if (a.views < 3 || a.seeds < 0 || a.noise_dn < 0 || !(a.fill > 0 && a.fill <= 1)) {
    std::fprintf(stderr,
                 "error: need --views >= 3, --seeds >= 0, --noise-dn >= 0, 0 < --fill <= 1\n");
    std::exit(2);
  }
  try {
    a.board.Validate("board flags");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    std::exit(2);
  }
  return a;
}

double Seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

const std::vector<CalibrationMethod> kAllMethods = {
    CalibrationMethod::kZhang, CalibrationMethod::kIterate, CalibrationMethod::kExact,
    CalibrationMethod::kMrcal};

std::vector<synth::RigidPose> Poses(const Camera& truth, const Args& args) {
  synth::BoardPoseSamplingOptions po;
  po.min_tilt_deg = args.min_tilt;
  po.max_tilt_deg = args.max_tilt;
  po.fill = args.fill;
  return synth::SampleBoardPoses(truth, args.board, args.views, args.seed, po);
}

std::vector<CalibrationResult> CalibrateAll(const std::vector<CalibrationMethod>& methods,
                                            const BoardSpec& board,
                                            const std::vector<ViewObservations>& views,
                                            const Camera& truth, bool uncertainty,
                                            const std::string& label) {
  std::vector<CalibrationResult> results;
  for (auto m : methods) {
    CalibrationOptions o;
    o.method = m;
    o.compute_uncertainty = uncertainty && m != CalibrationMethod::kMrcal;
    results.push_back(Calibrate(o, board, views, {truth.width(), truth.height()}));
    if (!results.back().ok()) {
      std::fprintf(stderr, "%s: %s failed: %s\n", label.c_str(), ToString(m).c_str(),
                   results.back().message.c_str());
    }
  }
  return results;
}

double Err(const CalibrationResult& r, const Camera& truth, int k) {
  return r.ok() ? r.camera.params()[k] - truth.params()[k] : NAN;
}

double Sigma(const CalibrationResult& r, int k) {
  return r.uncertainty.ok() ? r.uncertainty.intrinsics_stddev[k] : NAN;
}

// The Table-2 layout: truth, every method, and every method's error.
void PrintTable(const Camera& truth, const std::vector<CalibrationMethod>& methods,
                const std::vector<CalibrationResult>& results, bool with_sigma) {
  std::printf("%-6s %14s", "param", "truth");
  for (auto m : methods) std::printf(" %14s", ToString(m).c_str());
  std::printf("   |");
  for (auto m : methods) std::printf(" %10s", ("d_" + ToString(m)).c_str());
  if (with_sigma) {
    std::printf("   |");
    for (auto m : methods) {
      if (m != CalibrationMethod::kMrcal) std::printf(" %10s", ("s_" + ToString(m)).c_str());
    }
  }
  std::printf("\n");
  const auto param_names = ParamNames(truth.model());
  for (size_t k = 0; k < param_names.size(); ++k) {
    const bool core = k < 4;
    const char* fmt = core ? " %14.4f" : " %14.7f";
    std::printf("%-6s", param_names[k].c_str());
    std::printf(fmt, truth.params()[k]);
    for (const auto& r : results) std::printf(fmt, r.ok() ? r.camera.params()[k] : NAN);
    std::printf("   |");
    for (const auto& r : results) std::printf(core ? " %10.4f" : " %10.2e", Err(r, truth, k));
    if (with_sigma) {
      std::printf("   |");
      for (size_t i = 0; i < results.size(); ++i) {
        if (methods[i] != CalibrationMethod::kMrcal) {
          std::printf(core ? " %10.4f" : " %10.2e", Sigma(results[i], k));
        }
      }
    }
    std::printf("\n");
  }
  std::printf("%-6s %14s", "rms", "");
  for (const auto& r : results) std::printf(" %14.6f", r.rms_px);
  std::printf("\n%-6s %14s", "time_s", "");
  for (const auto& r : results) std::printf(" %14.3f", r.solve_time_s);
  std::printf("\n");
}

// Mode (a) ---------------------------------------------------------------------------------------
bool RunModeA(const std::string& name, const Camera& truth, const Args& args) {
  const BoardSpec& board = args.board;
  const auto poses = Poses(truth, args);
  std::vector<ViewObservations> views;
  double max_ecc = 0.0, sum_ecc = 0.0, sum_z = 0.0;
  int n = 0;
  for (size_t v = 0; v < poses.size(); ++v) {
    const synth::BoardViewTruth t = synth::ComputeBoardTruth(truth, board, poses[v]);
    for (size_t i = 0; i < t.centers_px.size(); ++i) {
      const double e = (t.ellipse_centers_px[i] - t.centers_px[i]).norm();
      max_ecc = std::max(max_ecc, e);
      sum_ecc += e;
      ++n;
    }
    sum_z += poses[v].t.z();
    views.push_back(synth::ObservationsFromTruth(truth, t, "view" + std::to_string(v)));
  }
  const auto results = CalibrateAll(kAllMethods, board, views, truth, false, name);

  std::printf(
      "\n## Table 2 mode (a), %s distortion (camera %dx%d, %d views, tilt %.0f-%.0f deg, "
      "board %dx%d, %.0f/%.0f mm spacing/diameter, mean distance %.0f mm; eccentricity "
      "mean %.3f px, max %.3f px)\n",
      name.c_str(), truth.width(), truth.height(), args.views, args.min_tilt, args.max_tilt,
      board.rows, board.cols, board.spacing_mm, board.diameter_mm, sum_z / poses.size(),
      sum_ecc / n, max_ecc);
  PrintTable(truth, kAllMethods, results, false);

  // Acceptance of mode (a): iterate and exact within 0.005 px (fx, fy, cx, cy) and 1e-5 (k1).
  // The tolerances are for full size; a rescaled camera scales pixel errors with it.
  const double scale = truth.width() / 9216.0;
  bool pass = true;
  for (int idx : {1, 2}) {
    const auto& r = results[idx];
    double worst = 0.0;
    for (int k = 0; k < 4; ++k) worst = std::max(worst, std::abs(Err(r, truth, k)));
    const double k1 = std::abs(Err(r, truth, 4));
    const bool ok = r.ok() && worst <= 0.005 * scale && k1 <= 1e-5;
    std::printf("%s %-7s max |core error| %.5f px, |k1 error| %.1e  -> %s\n", name.c_str(),
                ToString(kAllMethods[idx]).c_str(), worst, k1, ok ? "PASS" : "FAIL");
    pass = pass && ok;
  }
  const double zhang_fx = Err(results[0], truth, 0);
  const double exact_fx = Err(results[2], truth, 0);
  std::printf("%s Zhang fx error %.4f px = %.0fx the exact method's\n", name.c_str(), zhang_fx,
              std::abs(zhang_fx) / std::max(std::abs(exact_fx), 1e-9));
  return pass;
}

// Mode (b) ---------------------------------------------------------------------------------------
struct DetectionErrorStats {
  int circles = 0;
  Eigen::Vector2d sum{0, 0};
  double sum_sq = 0.0;
  double max = 0.0;
  void Add(const Eigen::Vector2d& e) {
    ++circles;
    sum += e;
    sum_sq += e.squaredNorm();
    max = std::max(max, e.norm());
  }
};

// Detected observations of one rendered image, and their error against the generator's truth.
bool DetectView(const cv::Mat& image, const BoardSpec& board, const synth::BoardViewTruth& truth,
                const std::string& source, std::vector<ViewObservations>* out,
                DetectionErrorStats* stats) {
  const DetectionResult r = DetectCircleGrid(image, board, {}, source);
  if (!r.ok()) {
    std::fprintf(stderr, "  %s: not detected: %s\n", source.c_str(), r.message.c_str());
    return false;
  }
  for (const auto& c : r.observations.circles) {
    stats->Add(c.center_px - truth.ellipse_centers_px[c.index]);
  }
  out->push_back(r.observations);
  return true;
}

bool RunModeB(const std::string& name, const Camera& truth, const Args& args) {
  const BoardSpec& board = args.board;
  const auto poses = Poses(truth, args);
  synth::BoardRenderOptions render;  // σ = 0.7 px blur, 8 bit, plate outline one spacing out
  synth::ImagingOptions clean = render.imaging;
  clean.blur_sigma_px = 0.0;  // applied once per view below
  synth::ImagingOptions noisy = clean;
  noisy.read_noise_dn = args.noise_dn;

  std::vector<ViewObservations> clean_views;
  std::vector<std::vector<ViewObservations>> noisy_views(args.seeds);
  DetectionErrorStats clean_err, noisy_err;
  double t_render = 0, t_noise = 0, t_detect = 0;
  std::fprintf(stderr, "%s: rendering %d views at %dx%d, %d noisy copies each\n", name.c_str(),
               args.views, truth.width(), truth.height(), args.seeds);
  for (size_t v = 0; v < poses.size(); ++v) {
    const std::string source = name + "/view" + std::to_string(v);
    double t0 = Seconds();
    const cv::Mat ideal = synth::RenderBoardIdeal(truth, board, poses[v], render);
    const cv::Mat blurred =
        synth::BlurNearEdges(ideal, render.imaging.blur_sigma_px, render.imaging.blur_radius_sigmas,
                             render.imaging.tile_size);
    const synth::BoardViewTruth view_truth = synth::ComputeBoardTruth(truth, board, poses[v]);
    t_render += Seconds() - t0;
    t0 = Seconds();
    DetectView(synth::FormImage(blurred, clean, v), board, view_truth, source, &clean_views,
               &clean_err);
    t_detect += Seconds() - t0;
    for (int s = 0; s < args.seeds; ++s) {
      noisy.seed = synth::MixKeys(args.seed, static_cast<uint64_t>(s) + 1);
      t0 = Seconds();
      const cv::Mat image = synth::FormImage(blurred, noisy, v);
      t_noise += Seconds() - t0;
      t0 = Seconds();
      DetectView(image, board, view_truth, source + "/seed" + std::to_string(s), &noisy_views[s],
                 &noisy_err);
      t_detect += Seconds() - t0;
    }
    std::fprintf(stderr, "  [%zu/%zu] rendered and detected\n", v + 1, poses.size());
  }

  std::printf(
      "\n## Table 2 mode (b), %s distortion, end to end (camera %dx%d, %d views, tilt "
      "%.0f-%.0f deg, board %dx%d, %.0f/%.0f mm; render σ 0.7 px blur, 8 bit)\n",
      name.c_str(), truth.width(), truth.height(), args.views, args.min_tilt, args.max_tilt,
      board.rows, board.cols, board.spacing_mm, board.diameter_mm);
  std::printf("time: render %.1f s, noise %.1f s, detection %.1f s (%.3f s per image)\n", t_render,
              t_noise, t_detect, t_detect / std::max<size_t>(1, poses.size() * (1 + args.seeds)));
  auto print_err = [](const char* what, const DetectionErrorStats& s) {
    if (s.circles == 0) return;
    std::printf(
        "detector vs truth (%s): %d circles, mean (%+.5f, %+.5f) px, RMS %.5f px, max "
        "%.5f px\n",
        what, s.circles, s.sum.x() / s.circles, s.sum.y() / s.circles,
        std::sqrt(s.sum_sq / s.circles), s.max);
  };
  print_err("noise-free", clean_err);
  print_err("noisy", noisy_err);

  bool pass = true;
  // Noise-free -----------------------------------------------------------------------------------
  if (clean_views.size() < 3) {
    std::printf("%s noise-free: only %zu views detected -> FAIL\n", name.c_str(),
                clean_views.size());
    return false;
  }
  std::printf("\n### noise-free, %zu/%zu views detected\n", clean_views.size(), poses.size());
  const auto results = CalibrateAll(kAllMethods, board, clean_views, truth, true, name);
  PrintTable(truth, kAllMethods, results, true);
  const double zhang_fx = std::abs(Err(results[0], truth, 0));
  const double scale = truth.width() / 9216.0;
  std::printf("\n%-8s %10s %10s %10s %10s %10s %10s  %s\n", "method", "|d_fx|", "|d_fy|",
              "/zhang_fx", "|d_cx|", "|d_cy|", "limit_c", "result");
  for (int idx : {1, 2}) {
    const auto& r = results[idx];
    const double fx = std::abs(Err(r, truth, 0)), fy = std::abs(Err(r, truth, 1));
    const double cx = std::abs(Err(r, truth, 2)), cy = std::abs(Err(r, truth, 3));
    const double ratio = std::max(fx, fy) / zhang_fx;
    const bool ok = r.ok() && ratio <= 0.25 && cx <= 0.3 * scale && cy <= 0.3 * scale;
    std::printf("%-8s %10.4f %10.4f %10.3f %10.4f %10.4f %10.3f  %s\n",
                ToString(kAllMethods[idx]).c_str(), fx, fy, ratio, cx, cy, 0.3 * scale,
                ok ? "PASS" : "FAIL");
    pass = pass && ok;
  }
  std::printf(
      "(zhang |d_fx| %.4f px; limits: |d_fx|, |d_fy| <= 0.25 x zhang, |d_cx|, |d_cy| <= "
      "%.3f px)\n",
      zhang_fx, 0.3 * scale);

  // Noisy ----------------------------------------------------------------------------------------
  if (args.seeds == 0) return pass;
  std::printf("\n### %.1f DN noise, %d seeds: error / reported sigma (z) per seed\n", args.noise_dn,
              args.seeds);
  const std::vector<CalibrationMethod> methods = {
      CalibrationMethod::kZhang, CalibrationMethod::kIterate, CalibrationMethod::kExact};
  const char* names[4] = {"fx", "fy", "cx", "cy"};
  std::printf("%-5s %-5s", "seed", "views");
  for (auto m : methods) {
    for (const char* p : names) std::printf(" %9s", (ToString(m).substr(0, 3) + "_" + p).c_str());
  }
  std::printf("\n");
  // max |z| and Σ z² per method and parameter; mean error per method and parameter.
  std::vector<std::vector<double>> max_z(methods.size(), std::vector<double>(4, 0.0));
  std::vector<std::vector<double>> sum_z2(methods.size(), std::vector<double>(4, 0.0));
  std::vector<std::vector<double>> sum_err(methods.size(), std::vector<double>(4, 0.0));
  std::vector<std::vector<double>> sum_sigma(methods.size(), std::vector<double>(4, 0.0));
  int runs = 0;
  bool all_ok = true;
  for (int s = 0; s < args.seeds; ++s) {
    if (noisy_views[s].size() < 3) {
      std::printf("%-5d %-5zu too few views detected\n", s, noisy_views[s].size());
      all_ok = false;
      continue;
    }
    const auto rs = CalibrateAll(methods, board, noisy_views[s], truth, true,
                                 name + "/seed" + std::to_string(s));
    std::printf("%-5d %-5zu", s, noisy_views[s].size());
    for (size_t i = 0; i < methods.size(); ++i) {
      all_ok = all_ok && rs[i].ok() && rs[i].uncertainty.ok();
      for (int k = 0; k < 4; ++k) {
        const double z = Err(rs[i], truth, k) / Sigma(rs[i], k);
        std::printf(" %+9.2f", z);
        max_z[i][k] = std::max(max_z[i][k], std::isfinite(z) ? std::abs(z) : INFINITY);
        sum_z2[i][k] += z * z;
        sum_err[i][k] += Err(rs[i], truth, k);
        sum_sigma[i][k] += Sigma(rs[i], k);
      }
    }
    std::printf("\n");
    ++runs;
  }
  if (runs == 0) return false;
  std::printf("\n%-8s %-6s %10s %10s %10s %10s  %s\n", "method", "param", "mean_err", "mean_sigma",
              "rms_z", "max|z|", "result (max|z| <= 3)");
  for (size_t i = 0; i < methods.size(); ++i) {
    for (int k = 0; k < 4; ++k) {
      const bool ours = methods[i] != CalibrationMethod::kZhang;
      const bool ok = all_ok && max_z[i][k] <= 3.0;
      if (ours) pass = pass && ok;
      std::printf("%-8s %-6s %10.4f %10.4f %10.2f %10.2f  %s\n", ToString(methods[i]).c_str(),
                  names[k], sum_err[i][k] / runs, sum_sigma[i][k] / runs,
                  std::sqrt(sum_z2[i][k] / runs), max_z[i][k],
                  ours ? (ok ? "PASS" : "FAIL") : "(baseline)");
    }
  }
  return pass;
}

}  // namespace

int main(int argc, char** argv) {
  const Args args = Parse(argc, argv);
  const double t0 = Seconds();
  struct Preset {
    const char* name;
    synth::CameraPreset full, quarter;
  };
  const Preset presets[] = {
      {"mild", synth::CameraPreset::kPaperMild, synth::CameraPreset::kPaperMildQuarter},
      {"severe", synth::CameraPreset::kPaperSevere, synth::CameraPreset::kPaperSevereQuarter}};
  bool pass_a = true, pass_b = true;
  auto wanted = [&](const std::string& name, bool mode_b) {
    if (args.preset.empty()) return !mode_b || name == "mild";
    return args.preset == "both" || args.preset == name;
  };
  for (const Preset& p : presets) {
    const Camera truth = synth::PresetCamera(args.quarter ? p.quarter : p.full);
    if ((args.mode == "a" || args.mode == "both") && wanted(p.name, false)) {
      pass_a = RunModeA(p.name, truth, args) && pass_a;
    }
    if ((args.mode == "b" || args.mode == "both") && wanted(p.name, true)) {
      pass_b = RunModeB(p.name, truth, args) && pass_b;
    }
  }
  std::printf("\n");
  if (args.mode != "b") std::printf("mode (a) %s\n", pass_a ? "PASS" : "FAIL");
  if (args.mode != "a") std::printf("mode (b) %s\n", pass_b ? "PASS" : "FAIL");
  std::printf("total time %.0f s\n", Seconds() - t0);
  return pass_a && pass_b ? 0 : 1;
}
