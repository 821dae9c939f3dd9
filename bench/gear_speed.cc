// Speed of the gear measurement on a full 9216×7000 (64.5 Mpx) frame, 2 threads, against a
// straightforward full-frame OpenCV pipeline (Canny + findContours + fitEllipse on the largest
// contour) run in the same process on the same frame; image decoding is timed separately per
// format (PGM, PNG, TIFF).
//
//   bench_gear_speed [--runs N] [--threads N]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <functional>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "circlemetry/metrology/gear_measurement.h"
#include "circlemetry/synth/gear_scene.h"
#include "circlemetry/synth/presets.h"

using namespace circlemetry;

namespace {

double TimeMs(const std::function<void()>& f) {
  const auto t0 = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

// The fastest run: on a machine shared with other jobs it is the least disturbed one.
double Min(const std::vector<double>& v) {
  return v.empty() ? 0.0 : *std::min_element(v.begin(), v.end());
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 7, threads = 2;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--runs") && i + 1 < argc) runs = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--threads") && i + 1 < argc) threads = std::atoi(argv[++i]);
    else {
      std::fprintf(stderr, "usage: bench_gear_speed [--runs N] [--threads N]\n");
      return 2;
    }
  }
  cv::setNumThreads(threads);
  const Camera camera = synth::PresetCamera(synth::CameraPreset::kPaperMild);
  GearSpec gear;
  synth::GearRenderOptions render;
  render.imaging.blur_sigma_px = 0.7;
  render.imaging.read_noise_dn = 2.0;
  synth::GearPoseSamplingOptions ps;
  ps.tilt_deg = 5.0;
  const auto pose = synth::SampleGearPoses(camera, gear, 1, 3, ps)[0];
  std::fprintf(stderr, "rendering a %dx%d frame...\n", camera.width(), camera.height());
  const synth::GearFrame frame = synth::RenderGearFrame(camera, gear, pose, {}, render);
  const cv::Mat& image = frame.image;

  std::printf("gear_speed: %dx%d (%.1f Mpx) frame, %d threads, median of %d runs\n\n",
              image.cols, image.rows, image.total() / 1e6, threads, runs);

  // Decoding per format (not part of the measurement time).
  std::printf("%-6s %12s %12s\n", "format", "size MB", "decode ms");
  for (const std::string ext : {".pgm", ".png", ".tif"}) {
    std::vector<uchar> bytes;
    cv::imencode(ext, image, bytes);
    std::vector<double> t;
    for (int r = 0; r < std::min(runs, 3); ++r) {
      cv::Mat decoded;
      t.push_back(TimeMs([&] { decoded = cv::imdecode(bytes, cv::IMREAD_UNCHANGED); }));
      if (decoded.size() != image.size()) std::fprintf(stderr, "decode %s failed\n", ext.c_str());
    }
    std::printf("%-6s %12.1f %12.1f\n", ext.c_str() + 1, bytes.size() / 1e6, Median(t));
  }

  // Ours.
  GearMeasurementOptions options;
  options.detector.threads = threads;
  std::vector<double> total, total_nocov, coarse, gradient, corners, fit, pose_ms;
  GearMeasurement m;
  for (int r = 0; r < runs; ++r) {
    options.compute_covariance = true;
    total.push_back(TimeMs([&] { m = MeasureGear(image, camera, gear, options); }));
    coarse.push_back(m.detection.timings.coarse_ms);
    gradient.push_back(m.detection.timings.gradient_ms);
    corners.push_back(m.detection.timings.corners_ms);
    fit.push_back(m.timings.fit_ms);
    pose_ms.push_back(m.timings.pose_ms);
    options.compute_covariance = false;
    GearMeasurement m2;
    total_nocov.push_back(TimeMs([&] { m2 = MeasureGear(image, camera, gear, options); }));
  }
  if (!m.ok) std::fprintf(stderr, "measurement failed: %s\n", m.error.c_str());
  const double centre_err = (m.center_mm - frame.truth.center_mm).norm();

  // Baseline: full-frame OpenCV.
  std::vector<double> base;
  cv::RotatedRect base_ellipse;
  for (int r = 0; r < runs; ++r) {
    base.push_back(TimeMs([&] {
      cv::Mat edges;
      cv::Canny(image, edges, 50, 150);
      std::vector<std::vector<cv::Point>> contours;
      cv::findContours(edges, contours, cv::RETR_LIST, cv::CHAIN_APPROX_NONE);
      size_t best = 0;
      for (size_t k = 1; k < contours.size(); ++k)
        if (contours[k].size() > contours[best].size()) best = k;
      if (!contours.empty() && contours[best].size() >= 5)
        base_ellipse = cv::fitEllipse(contours[best]);
    }));
  }

  std::printf("\n%-44s %10s\n", "stage (ours)", "ms");
  std::printf("%-44s %10.1f\n", "coarse: decimate + Otsu + blob + ellipse", Median(coarse));
  std::printf("%-44s %10.1f\n", "ring: Sobel + mask + gradient histogram", Median(gradient));
  std::printf("%-44s %10.1f\n", "ring: Canny + chains + CSS + sub-pixel", Median(corners));
  std::printf("%-44s %10.1f\n", "undistort + robust HyperLS", Median(fit));
  std::printf("%-44s %10.1f\n", "pose + covariance + checks", Median(pose_ms));
  std::printf("\n%-44s %10s %10s %10s %10s\n", "pipeline", "median ms", "ratio", "min ms",
              "ratio");
  auto row = [&](const char* name, const std::vector<double>& t) {
    std::printf("%-44s %10.1f %10.2f %10.1f %10.2f\n", name, Median(t), Median(base) / Median(t),
                Min(t), Min(base) / Min(t));
  };
  row("ours, with covariance", total);
  row("ours, without covariance", total_nocov);
  row("OpenCV full frame (Canny+contours+fit)", base);
  std::printf("\nours: %d corners used, centre error %.4f mm; baseline ellipse centre (%.1f, %.1f) "
              "vs true centre image (%.1f, %.1f)\n",
              m.corners_used, centre_err, base_ellipse.center.x, base_ellipse.center.y,
              frame.truth.center_px.x(), frame.truth.center_px.y());
  return 0;
}
