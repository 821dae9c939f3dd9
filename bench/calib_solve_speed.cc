// Speed of the calibration solvers on the same observations: 20 views × 108 circles of the paper
// camera (mild), centres of the circles' distorted images with 0.02 px noise.
//
//   bench_calib_solve_speed [--views 20] [--repeats 5]
//
// Prints the median wall time of each method and its ratio to cv::calibrateCamera (zhang). The
// exact method's time is reported alone (Ceres from the Zhang start) and in total (including the
// Zhang initialisation it starts from). Acceptance: exact ≤ 2× cv::calibrateCamera.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "circlemetry/calib/calibrate.h"
#include "circlemetry/calib/circle_image.h"
#include "circlemetry/synth/board_scene.h"
#include "circlemetry/synth/presets.h"

using namespace circlemetry;

namespace {

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  int num_views = 20, repeats = 5;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    if (k == "--views") num_views = std::atoi(argv[i + 1]);
    else if (k == "--repeats") repeats = std::max(1, std::atoi(argv[i + 1]));
    else {
      std::fprintf(stderr, "usage: bench_calib_solve_speed [--views N] [--repeats R]\n");
      return 2;
    }
  }
  const Camera truth = synth::PresetCamera(synth::CameraPreset::kPaperMild);
  BoardSpec board;
  board.rows = 9;
  board.cols = 12;
  board.spacing_mm = 12.0;
  board.diameter_mm = 6.0;
  synth::BoardPoseSamplingOptions po;
  po.min_tilt_deg = 10.0;
  po.max_tilt_deg = 50.0;
  const auto poses = synth::SampleBoardPoses(truth, board, num_views, 3, po);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, 0.02);
  std::vector<ViewObservations> views;
  for (size_t v = 0; v < poses.size(); ++v) {
    ViewObservations obs = synth::ObservationsFromTruth(
        truth, synth::ComputeBoardTruth(truth, board, poses[v]), "view" + std::to_string(v));
    for (CircleObservation& c : obs.circles) c.center_px += Eigen::Vector2d(noise(rng), noise(rng));
    views.push_back(obs);
  }

  struct Row {
    std::string name;
    std::vector<double> times;
    CalibrationResult last;
  };
  std::vector<Row> rows;
  for (auto m : {CalibrationMethod::kZhang, CalibrationMethod::kIterate, CalibrationMethod::kExact,
                 CalibrationMethod::kMrcal}) {
    Row row{ToString(m), {}, {}};
    for (int r = 0; r < repeats; ++r) {
      CalibrationOptions o;
      o.method = m;
      o.compute_uncertainty = false;
      const auto t0 = std::chrono::steady_clock::now();
      row.last = Calibrate(o, board, views, {truth.width(), truth.height()});
      row.times.push_back(
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    rows.push_back(row);
  }
  const double zhang = Median(rows[0].times);
  std::printf("%d views x %d circles, paper camera (mild), 2 threads, median of %d runs\n",
              num_views, board.NumCircles(), repeats);
  std::printf("%-22s %10s %10s %12s %10s %10s\n", "method", "time_ms", "vs_zhang", "fx_err_px",
              "rms_px", "solver_it");
  for (const auto& row : rows) {
    const double t = Median(row.times);
    std::printf("%-22s %10.1f %10.2f %12.4f %10.5f %10d\n", row.name.c_str(), 1e3 * t, t / zhang,
                row.last.camera.fx() - truth.fx(), row.last.rms_px, row.last.solver_iterations);
  }
  const double exact_alone = Median(rows[2].times) - zhang;
  std::printf("%-22s %10.1f %10.2f\n", "exact (Ceres only)", 1e3 * exact_alone, exact_alone / zhang);
  std::printf("acceptance exact <= 2x cv::calibrateCamera: total %.2fx, Ceres only %.2fx\n",
              Median(rows[2].times) / zhang, exact_alone / zhang);
  return 0;
}
