// Detection speed on one full-size synthetic view (the paper's 9216×7000 camera, 9×12 board,
// circles ≈ 230 px across, 30° tilt): our detector vs cv::findCirclesGrid tuned for large blobs,
// in the same run, as a ratio. Acceptance (issue 6): ours ≤ 100 ms and ≥ 30× faster.
//
//   build-xxx/bin/bench_detect_speed [--repeats N]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <thread>
#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>

#include "../tests/cpp/disc_board_renderer.h"
#include "circlemetry/calib/circle_grid_detector.h"
#include "circlemetry/synth/presets.h"

using namespace circlemetry;
using Clock = std::chrono::steady_clock;

namespace {
double Ms(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}
// CPU time of the whole process (all threads), ms: unlike wall time it barely changes when other
// work competes for the cores.
double CpuMs() { return 1000.0 * std::clock() / CLOCKS_PER_SEC; }
}  // namespace

int main(int argc, char** argv) {
  int repeats = 5;
  for (int i = 1; i + 1 < argc; ++i)
    if (!std::strcmp(argv[i], "--repeats")) repeats = std::max(1, std::atoi(argv[i + 1]));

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
  std::printf("rendered %dx%d view in %.0f ms\n", img.cols, img.rows, Ms(t0, Clock::now()));

  std::vector<double> ours_ms, ours_cpu;
  DetectionResult r;
  for (int i = 0; i < repeats; ++i) {
    auto a = Clock::now();
    const double c = CpuMs();
    r = DetectCircleGrid(img, board, {}, "synthetic full-size view");
    ours_cpu.push_back(CpuMs() - c);
    ours_ms.push_back(Ms(a, Clock::now()));
  }
  std::sort(ours_ms.begin(), ours_ms.end());
  std::sort(ours_cpu.begin(), ours_cpu.end());
  const double ours = ours_ms[ours_ms.size() / 2];
  const double ours_cpu_ms = ours_cpu[ours_cpu.size() / 2];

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
  const bool cv_found = cv::findCirclesGrid(
      img, cv::Size(board.cols, board.rows), cv_pts,
      cv::CALIB_CB_SYMMETRIC_GRID | cv::CALIB_CB_CLUSTERING, blobs);
  const double opencv = Ms(a, Clock::now());
  const double opencv_cpu_ms = CpuMs() - c_cv;

  const std::vector<Eigen::Vector2d> truth = testing::TrueEllipseCenters(cam, board, pose);
  double ours_err = 0, cv_err = 0;
  for (const auto& c : r.observations.circles) ours_err = std::max(ours_err, (c.center_px - truth[c.index]).norm());
  for (const auto& q : cv_pts) {
    double best = 1e9;
    for (const auto& t : truth) best = std::min(best, std::hypot(q.x - t.x(), q.y - t.y()));
    cv_err = std::max(cv_err, best);
  }

  std::printf("\n%-36s %10s %10s %8s %12s\n", "detector (9216x7000, 108 circles)", "wall ms",
              "cpu ms", "found", "max err px");
  std::printf("%-36s %10.1f %10.1f %8s %12.4f\n", "circlemetry DetectCircleGrid", ours, ours_cpu_ms,
              r.ok() ? "yes" : "NO", ours_err);
  std::printf("%-36s %10.1f %10s %8s %12s\n", "cv::findCirclesGrid (maxArea 1e6)", opencv_plain,
              "", cv_plain ? "yes" : "NO", "");
  std::printf("%-36s %10.1f %10.1f %8s %12.4f\n", "  ... + CALIB_CB_CLUSTERING (tuned)", opencv,
              opencv_cpu_ms, cv_found ? "yes" : "NO", cv_err);
  std::printf("\nspeed-up vs tuned: %.1fx wall, %.1fx cpu   (stages of ours: candidates %.1f ms, "
              "refine %.1f ms, ordering %.1f ms; coarse 1/%d, %d candidates, %d threads)\n",
              opencv / ours, opencv_cpu_ms / ours_cpu_ms, r.stats.time_candidates_ms,
              r.stats.time_refine_ms, r.stats.time_ordering_ms, r.stats.downscale,
              r.stats.candidates, cv::getNumThreads());
  // Wall-clock times on a shared machine: say how busy it was.
  double load = -1;
  if (FILE* f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf", &load) != 1) load = -1;
    std::fclose(f);
  }
  std::printf("machine load average (1 min) %.2f on %u hardware threads%s\n", load,
              std::thread::hardware_concurrency(),
              load > 1.0 ? ": other work competes, times are pessimistic" : "");
  std::printf("acceptance: ours <= 100 ms: %s; >= 30x faster: %s\n", ours <= 100 ? "PASS" : "FAIL",
              opencv / ours >= 30 ? "PASS" : "FAIL");
  return r.ok() ? 0 : 1;
}
