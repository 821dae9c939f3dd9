// Speed of the calibration subsystem on this machine, ours vs OpenCV baselines in the same run,
// as ratios:
//   detect  one full-size board view (the paper's 9216×7000 camera, 9×12 board, circles ≈ 230 px
//           across, 30° tilt). The reference is the lean sketch a competent OpenCV user writes for
//           large circles: ¼ resize (nearest), Otsu, external contours, each blob's grey-weighted
//           centroid at full resolution in its box, then our lattice ordering (microseconds) for
//           the labels. Target: DetectCircleGrid ≤ 0.5× the sketch at its accuracy or better;
//           cv::findCirclesGrid tuned for large blobs is an extra row. The load average is
//           printed and a busy machine (above half the cores) gets no verdict.
//   solve   20 views × 108 circles of the paper camera (mild), centres of the circles' distorted
//           images + 0.02 px noise: every method, with mrcal's solve of the same observations as
//           the reference (ratios), and cv::calibrateCamera alone (unseeded, 100 iterations: the
//           start zhang / iterate / exact had before they got their own) timed beside the start
//           they have now. Wall and CPU time (all threads) per method, each as a ratio to mrcal's.
//           Acceptance: exact ≤ 2× cv::calibrateCamera alone; issue 13's target (exact ≤ 1×,
//           iterate ≤ 1.5× mrcal) is printed, not enforced.
//
//   bench_calib_speed [--part detect|solve|all] [--repeats 5] [--views 20]
#include <algorithm>
#include <cfloat>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/features2d.hpp>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "../tests/cpp/disc_board_renderer.h"
#include "circlemetry/calib/calibrate.h"
#include "circlemetry/calib/circle_grid_detector.h"
#include "circlemetry/calib/grid_ordering.h"
#include "circlemetry/core/robust_statistics.h"
#include "circlemetry/synth/board_scene.h"
#include "circlemetry/synth/presets.h"
#include "machine_load.h"

using namespace circlemetry;
using Clock = std::chrono::steady_clock;

namespace {

double Ms(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}
// CPU time of the whole process (all threads), ms: unlike wall time it barely changes when other
// work competes for the cores.
double CpuMs() { return 1000.0 * std::clock() / CLOCKS_PER_SEC; }
// The lean sketch described at the top; returns centres in board order (empty when the lattice
// is not found).
std::vector<Eigen::Vector2d> LeanBoardSketch(const cv::Mat& img, const BoardSpec& board) {
  constexpr int kReduce = 4;
  cv::Mat small, binary;
  cv::resize(img, small, cv::Size(img.cols / kReduce, img.rows / kReduce), 0, 0, cv::INTER_NEAREST);
  const double otsu = cv::threshold(small, binary, 0, 255, cv::THRESH_BINARY_INV | cv::THRESH_OTSU);
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(binary, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
  std::vector<Eigen::Vector2d> centres;
  std::vector<double> radii;
  const cv::Rect frame(0, 0, img.cols, img.rows);
  for (const auto& c : contours) {
    const double area = cv::contourArea(c);
    if (area < 20) continue;
    cv::Rect box = cv::boundingRect(c);
    box = cv::Rect(box.x * kReduce - 2 * kReduce, box.y * kReduce - 2 * kReduce,
                   (box.width + 4) * kReduce, (box.height + 4) * kReduce) &
          frame;
    // Darkness below the Otsu level weighs each pixel: the centroid of the circle's ink.
    double sw = 0, sx = 0, sy = 0;
    for (int y = box.y; y < box.br().y; ++y) {
      const uchar* row = img.ptr<uchar>(y);
      for (int x = box.x; x < box.br().x; ++x) {
        const double w = std::max(0.0, otsu - row[x]);
        sw += w;
        sx += w * x;
        sy += w * y;
      }
    }
    if (sw <= 0) continue;
    centres.emplace_back(sx / sw, sy / sw);
    radii.push_back(std::sqrt(area / M_PI) * kReduce);
  }
  const GridOrderingResult ord = OrderCircleGrid(centres, radii, board, {});
  if (ord.status != GridOrderingStatus::kOk) return {};
  std::vector<Eigen::Vector2d> ordered(board.NumCircles());
  for (size_t k = 0; k < centres.size(); ++k) {
    if (ord.board_index[k] >= 0) ordered[ord.board_index[k]] = centres[k];
  }
  return ordered;
}

bool DetectionSpeed(int repeats) {
  // Geometry of the paper camera; the lens distortion is left out only to keep rendering 64 Mpx
  // fast (the detector's cost does not depend on it).
  const Camera paper = synth::PresetCamera(synth::CameraPreset::kPaperMild);
  const Camera cam(LensModelId::kPinhole, paper.width(), paper.height(),
                   {paper.fx(), paper.fy(), paper.cx(), paper.cy()});
  BoardSpec board;
  board.rows = 9;
  board.cols = 12;
  board.spacing_mm = 10;
  board.diameter_mm = 5;
  const testing::BoardPose pose = testing::CenteredPose(board, 30, -12, 4, 600);
  auto t0 = Clock::now();
  const cv::Mat img = testing::RenderDiscBoard(cam, board, pose);
  std::printf("== detection: rendered %dx%d view in %.0f ms\n", img.cols, img.rows,
              Ms(t0, Clock::now()));

  std::vector<double> ours_ms, ours_cpu;
  DetectionResult r;
  for (int i = 0; i < repeats; ++i) {
    auto a = Clock::now();
    const double c = CpuMs();
    r = DetectCircleGrid(img, board, {}, "synthetic full-size view");
    ours_cpu.push_back(CpuMs() - c);
    ours_ms.push_back(Ms(a, Clock::now()));
  }
  const double ours = Median(ours_ms), ours_cpu_ms = Median(ours_cpu);

  // OpenCV tuned so that it can find circles this large at all (default maxArea is 5000 px²); on
  // this tilted view the plain grid search fails, CALIB_CB_CLUSTERING succeeds: that is the
  // baseline.
  cv::SimpleBlobDetector::Params p;
  p.maxArea = 1e6f;
  p.minArea = 100.0f;
  const cv::Ptr<cv::FeatureDetector> blobs = cv::SimpleBlobDetector::create(p);
  std::vector<cv::Point2f> cv_pts;
  auto a = Clock::now();
  const bool cv_plain = cv::findCirclesGrid(img, cv::Size(board.cols, board.rows), cv_pts,
                                            cv::CALIB_CB_SYMMETRIC_GRID, blobs);
  const double opencv_plain = Ms(a, Clock::now());
  a = Clock::now();
  const double c_cv = CpuMs();
  const bool cv_found =
      cv::findCirclesGrid(img, cv::Size(board.cols, board.rows), cv_pts,
                          cv::CALIB_CB_SYMMETRIC_GRID | cv::CALIB_CB_CLUSTERING, blobs);
  const double opencv = Ms(a, Clock::now());
  const double opencv_cpu_ms = CpuMs() - c_cv;

  // The lean sketch, timed as often as ours.
  std::vector<double> sketch_ms;
  std::vector<Eigen::Vector2d> sketch_pts;
  for (int i = 0; i < repeats; ++i) {
    auto s0 = Clock::now();
    sketch_pts = LeanBoardSketch(img, board);
    sketch_ms.push_back(Ms(s0, Clock::now()));
  }
  const double sketch = Median(sketch_ms);

  const std::vector<Eigen::Vector2d> truth = testing::TrueEllipseCenters(cam, board, pose);
  double ours_err = 0, cv_err = 0;
  for (const auto& c : r.observations.circles) {
    ours_err = std::max(ours_err, (c.center_px - truth[c.index]).norm());
  }
  for (const auto& q : cv_pts) {
    double best = 1e9;
    for (const auto& t : truth) best = std::min(best, std::hypot(q.x - t.x(), q.y - t.y()));
    cv_err = std::max(cv_err, best);
  }
  double sketch_err = 0;
  for (const auto& q : sketch_pts) {
    double best = 1e9;
    for (const auto& t : truth) best = std::min(best, (q - t).norm());
    sketch_err = std::max(sketch_err, best);
  }
  std::printf("%-36s %10s %10s %8s %12s\n", "detector (9216x7000, 108 circles)", "wall ms",
              "cpu ms", "found", "max err px");
  std::printf("%-36s %10.1f %10.1f %8s %12.4f\n", "circlemetry DetectCircleGrid", ours, ours_cpu_ms,
              r.ok() ? "yes" : "NO", ours_err);
  std::printf("%-36s %10.1f %10s %8s %12.4f\n", "lean OpenCV sketch (reference)", sketch, "",
              sketch_pts.size() == static_cast<size_t>(board.NumCircles()) ? "yes" : "NO",
              sketch_err);
  std::printf("%-36s %10.1f %10s %8s %12s\n", "cv::findCirclesGrid (maxArea 1e6)", opencv_plain, "",
              cv_plain ? "yes" : "NO", "");
  std::printf("%-36s %10.1f %10.1f %8s %12.4f\n", "  ... + CALIB_CB_CLUSTERING (tuned)", opencv,
              opencv_cpu_ms, cv_found ? "yes" : "NO", cv_err);
  std::printf(
      "speed-up vs tuned: %.1fx wall, %.1fx cpu   (stages of ours: candidates %.1f ms, "
      "refine %.1f ms, ordering %.1f ms; coarse 1/%d, %d candidates, %d threads)\n",
      opencv / ours, opencv_cpu_ms / ours_cpu_ms, r.stats.time_candidates_ms,
      r.stats.time_refine_ms, r.stats.time_ordering_ms, r.stats.downscale, r.stats.candidates,
      cv::getNumThreads());
  const double load = bench::LoadAverage();
  const int cores = bench::Cores();
  const bool busy = bench::Busy(load);
  const bool pass = r.ok() && ours <= 0.5 * sketch && ours_err <= sketch_err;
  std::printf("machine: %d cores, load average %.2f\n", cores, load);
  std::printf(
      "verdict: ours / lean sketch = %.2f (target <= 0.5), max error %.4f vs %.4f px: %s\n\n",
      ours / sketch, ours_err, sketch_err,
      busy   ? "none (machine busy; rerun on a quiet machine)"
      : pass ? "PASS"
             : "FAIL");
  return busy || pass;
}

bool SolveSpeed(int num_views, int repeats) {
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
    std::vector<double> cpu;  // process CPU time, all threads (steadier than wall under load)
    CalibrationResult last;
  };
  std::vector<Row> rows;
  for (auto m : {CalibrationMethod::kZhang, CalibrationMethod::kIterate, CalibrationMethod::kExact,
                 CalibrationMethod::kMrcal}) {
    Row row{ToString(m), {}, {}, {}};
    for (int r = 0; r < repeats; ++r) {
      CalibrationOptions o;
      o.method = m;
      o.compute_uncertainty = false;
      const auto t0 = Clock::now();
      const double c0 = CpuMs();
      row.last = Calibrate(o, board, views, {truth.width(), truth.height()});
      row.cpu.push_back(CpuMs() - c0);
      row.times.push_back(Ms(t0, Clock::now()));
    }
    rows.push_back(row);
  }
  // The old start, timed on its own: cv::calibrateCamera from its own closed form, as the
  // methods ran it before they had a start of their own.
  std::vector<std::vector<cv::Point3f>> object_points;
  std::vector<std::vector<cv::Point2f>> image_points;
  for (const ViewObservations& v : views) {
    object_points.emplace_back();
    image_points.emplace_back();
    for (const CircleObservation& c : v.circles) {
      const Eigen::Vector3d X = board.CircleCenter(c.index / board.cols, c.index % board.cols);
      object_points.back().emplace_back(static_cast<float>(X.x()), static_cast<float>(X.y()), 0.0f);
      image_points.back().emplace_back(static_cast<float>(c.center_px.x()),
                                       static_cast<float>(c.center_px.y()));
    }
  }
  std::vector<double> old_start_times;
  double old_start_fx = 0.0;
  for (int r = 0; r < repeats; ++r) {
    cv::Mat K, dist;
    std::vector<cv::Mat> rvecs, tvecs;
    const auto t0 = Clock::now();
    cv::calibrateCamera(
        object_points, image_points, cv::Size(truth.width(), truth.height()), K, dist, rvecs, tvecs,
        0, cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, DBL_EPSILON));
    old_start_times.push_back(Ms(t0, Clock::now()));
    old_start_fx = K.at<double>(0, 0);
  }
  const double old_start = Median(old_start_times);
  const double mrcal = Median(rows[3].times);
  std::vector<double> new_start_times;
  for (const Row& row : rows) {
    if (row.last.start_time_s > 0) new_start_times.push_back(1000.0 * row.last.start_time_s);
  }
  const double new_start = Median(new_start_times);

  std::printf("== solve: %d views x %d circles, paper camera (mild), median of %d runs\n",
              num_views, board.NumCircles(), repeats);
  std::printf("%-34s %10s %10s %12s %10s %10s %10s %10s\n", "method", "time_ms", "vs_mrcal",
              "fx_err_px", "rms_px", "solver_it", "cpu_ms", "cpu_vs");
  const double mrcal_cpu = Median(rows[3].cpu);
  for (const auto& row : rows) {
    const double t = Median(row.times), c = Median(row.cpu);
    std::printf("%-34s %10.1f %10.2f %12.4f %10.5f %10d %10.1f %10.2f\n", row.name.c_str(), t,
                t / mrcal, row.last.camera.fx() - truth.fx(), row.last.rms_px,
                row.last.solver_iterations, c, c / mrcal_cpu);
  }
  std::printf("%-34s %10.1f %10.2f %12.4f\n", "start, old: cv::calibrateCamera", old_start,
              old_start / mrcal, old_start_fx - truth.fx());
  std::printf("%-34s %10.1f %10.2f %12.4f %10.5f\n", "start, new: closed form + staged BA",
              new_start, new_start / mrcal, rows[2].last.start_params[0] - truth.fx(),
              rows[2].last.start_rms_px);
  std::printf(
      "(fx errors here are mostly the 0.02 px noise: at this focal length one noisy set moves fx\n"
      " by ~0.5 px; accuracy is bench_table2's subject, this bench times the solvers)\n");
  const double exact = Median(rows[2].times), iterate = Median(rows[1].times);
  const double exact_alone = exact - new_start;
  std::printf("%-34s %10.1f %10.2f\n", "exact without its start", exact_alone, exact_alone / mrcal);
  std::printf(
      "issue 13 target (not enforced): exact <= 1x mrcal: %.2fx, iterate <= 1.5x mrcal: %.2fx\n",
      exact / mrcal, iterate / mrcal);
  std::printf("new start / old start: %.3f\n", new_start / old_start);
  const bool pass = exact <= 2 * old_start;
  std::printf("acceptance: exact <= 2x cv::calibrateCamera alone: %.2fx: %s\n\n", exact / old_start,
              pass ? "PASS" : "FAIL");
  return pass;
}

}  // namespace

int main(int argc, char** argv) {
  std::string part = "all";
  int repeats = 5, views = 20;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    if (i + 1 < argc && k == "--part")
      part = argv[++i];
    else if (i + 1 < argc && k == "--repeats")
      repeats = std::max(1, std::atoi(argv[++i]));
    else if (i + 1 < argc && k == "--views")
      views = std::max(3, std::atoi(argv[++i]));
    else {
      std::fprintf(stderr,
                   "usage: bench_calib_speed [--part detect|solve|all] [--repeats N] [--views N]\n"
                   "  e.g. bench_calib_speed --part detect --repeats 9\n");
      return 2;
    }
  }
  if (part != "detect" && part != "solve" && part != "all") {
    std::fprintf(stderr, "error: --part must be detect, solve or all, got '%s'\n", part.c_str());
    return 2;
  }
  bool pass = true;
  if (part != "solve") pass &= DetectionSpeed(repeats);
  if (part != "detect") pass &= SolveSpeed(views, repeats);
  // Wall-clock times on a shared machine: say how busy it was.
  double load = -1;
  if (FILE* f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf", &load) != 1) load = -1;
    std::fclose(f);
  }
  std::printf("machine load average (1 min) %.2f on %u hardware threads%s\n", load,
              std::thread::hardware_concurrency(),
              load > 1.0 ? ": other work competes, times are pessimistic" : "");
  std::printf("overall: %s\n", pass ? "PASS" : "FAIL");
  return pass ? 0 : 1;
}
