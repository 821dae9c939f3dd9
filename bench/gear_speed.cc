// Speed of the gear measurement on a full 9216×7000 (64.5 Mpx) frame, 2 threads, against a
// straightforward full-frame OpenCV pipeline (Canny + findContours + fitEllipse on the largest
// contour) run in the same process on the same frame; image decoding is timed separately per
// format (PGM, PNG, TIFF). The gear is tilted 5°, where only the root-circle cue resolves the
// two-fold normal without a prior: rows without a prior (the cue's root-corner pass runs), with a
// fixture prior (the true axis off by 30 % of the tilt; decides alone), with the cue off and with
// the root pass on the whole ring (as first written; GearMeasurementOptions::root_max_sectors), each
// with the accepted target's verdict (median ≤ 60 ms with covariance, ≥ 5× the baseline) and the
// root pass's own time, plus the root pass's stages.
//
//   bench_gear_speed [--runs N] [--threads N]
#include <Eigen/Geometry>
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

#include "circlemetry/calib/robust_statistics.h"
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

  // Ours, three ways on the same frame: without a prior (the occlusion cues do not decide at 5°,
  // so the root-circle cue runs its corner pass at the root), with a fixture prior (the true axis
  // off by 30 % of the tilt, as bench_gear_accuracy: it decides, no root pass), and without a prior
  // with the root-circle cue off (ambiguous; what the root pass adds).
  struct Variant {
    const char* name = "";
    GearMeasurementOptions options;
    std::vector<double> total, coarse, gradient, corners, fit, pose_ms, root_ms, root_gradient,
        root_corners, root_cue;
    AddendumTimings root_cpu;  // summed over the runs
    GearMeasurement m;
  };
  GearMeasurementOptions base_options;
  base_options.detector.threads = threads;
  const Eigen::Vector3d& n = frame.truth.normal;
  const Eigen::Vector3d prior =
      Eigen::AngleAxisd(0.3 * ps.tilt_deg * 3.14159265358979323846 / 180.0,
                        n.unitOrthogonal()) * n;
  std::vector<Variant> variants;
  auto add = [&](const char* name) -> GearMeasurementOptions& {
    variants.emplace_back();
    variants.back().name = name;
    variants.back().options = base_options;
    return variants.back().options;
  };
  add("no prior (root-circle cue), with covariance");
  add("no prior (root-circle cue), no covariance").compute_covariance = false;
  add("fixture prior, with covariance").prior_normal = prior;
  add("no prior, root cue off, with covariance").use_root_circle = false;
  // The root pass as it was first written, for comparison: the whole ring, 30 px arms.
  GearMeasurementOptions& whole = add("no prior, whole root ring, with covariance");
  whole.root_max_sectors = 0;
  whole.root_max_arm_px = whole.detector.max_arm_px;
  // Baseline: full-frame OpenCV, timed in the same loop as ours (one run of each per round), so a
  // load change on a shared machine hits both alike.
  std::vector<double> base;
  cv::RotatedRect base_ellipse;
  auto run_baseline = [&] {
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
  };
  for (int r = 0; r < runs; ++r) {
    run_baseline();
    for (Variant& v : variants) {
      v.total.push_back(TimeMs([&] { v.m = MeasureGear(image, camera, gear, v.options); }));
      const GearMeasurement& m = v.m;
      v.coarse.push_back(m.detection.timings.coarse_ms);
      v.gradient.push_back(m.detection.timings.gradient_ms);
      v.corners.push_back(m.detection.timings.corners_ms);
      v.fit.push_back(m.timings.fit_ms);
      v.pose_ms.push_back(m.timings.pose_ms);
      v.root_ms.push_back(m.timings.root_ms);
      const AddendumTimings& rt = m.timings.root_detection;
      v.root_gradient.push_back(rt.gradient_ms);
      v.root_corners.push_back(rt.corners_ms);
      v.root_cue.push_back(m.timings.root_ms - rt.total_ms);
      v.root_cpu.sobel_cpu_ms += rt.sobel_cpu_ms / runs;
      v.root_cpu.canny_cpu_ms += rt.canny_cpu_ms / runs;
      v.root_cpu.chains_cpu_ms += rt.chains_cpu_ms / runs;
      v.root_cpu.css_cpu_ms += rt.css_cpu_ms / runs;
      v.root_cpu.subpixel_cpu_ms += rt.subpixel_cpu_ms / runs;
    }
  }
  for (const Variant& v : variants)
    if (!v.m.ok) std::fprintf(stderr, "%s: measurement failed: %s\n", v.name, v.m.error.c_str());

  const Variant& nop = variants[0];
  std::printf("\n%-44s %10s\n", "stage (ours, no prior)", "ms");
  std::printf("%-44s %10.1f\n", "coarse: decimate + Otsu + blob + ellipse", Median(nop.coarse));
  std::printf("%-44s %10.1f\n", "ring: Sobel + mask + gradient histogram", Median(nop.gradient));
  std::printf("%-44s %10.1f\n", "ring: Canny + chains + CSS + sub-pixel", Median(nop.corners));
  std::printf("%-44s %10.1f\n", "undistort + robust HyperLS", Median(nop.fit));
  std::printf("%-44s %10.1f\n", "pose + covariance + cues + checks", Median(nop.pose_ms));
  std::printf("%-44s %10.1f\n", "  of it root pass (root-circle cue)", Median(nop.root_ms));
  std::printf("%-44s %10.1f\n", "    root ring: Sobel + mask + histogram",
              Median(nop.root_gradient));
  std::printf("%-44s %10.1f\n", "    root ring: Canny + chains + CSS + sub-px",
              Median(nop.root_corners));
  std::printf("%-44s %10.1f\n", "    cue: undistort + robust ellipse + costs", Median(nop.root_cue));
  std::printf("%-44s %10.1f / %.1f / %.1f / %.1f / %.1f\n",
              "    thread ms: Sobel/Canny/chains/CSS/sub-px", nop.root_cpu.sobel_cpu_ms,
              nop.root_cpu.canny_cpu_ms, nop.root_cpu.chains_cpu_ms, nop.root_cpu.css_cpu_ms,
              nop.root_cpu.subpixel_cpu_ms);
  std::printf("    %zu root corners found, %d used; %s\n", nop.m.root_corners_px.size(),
              nop.m.root_corners_used, nop.m.disambiguation.c_str());

  // The accepted target: at most 60 ms (median, with covariance) and at least 5× faster than the
  // full-frame OpenCV pipeline.
  std::printf("\n%-44s %9s %7s %9s %7s %8s %s\n", "pipeline", "median ms", "ratio", "min ms",
              "ratio", "root ms", "verdict (<= 60 ms, >= 5x)");
  auto row = [&](const char* name, const std::vector<double>& t, const std::vector<double>* root,
                 bool judged) {
    const double ratio = Median(base) / Median(t);
    const char* verdict = !judged ? "" : (Median(t) <= 60.0 && ratio >= 5.0) ? "pass" : "FAIL";
    std::printf("%-44s %9.1f %7.2f %9.1f %7.2f %8.1f %s\n", name, Median(t), ratio, Min(t),
                Min(base) / Min(t), root ? Median(*root) : 0.0, verdict);
  };
  for (const Variant& v : variants) row(v.name, v.total, &v.root_ms, true);
  row("OpenCV full frame (Canny+contours+fit)", base, nullptr, false);
  for (const Variant& v : variants) {
    std::printf("\n%s: %s, %d corners used, centre error %.4f mm, normal error %.4f deg", v.name,
                v.m.ambiguous ? "ambiguous" : "decided", v.m.corners_used,
                (v.m.center_mm - frame.truth.center_mm).norm(),
                std::acos(std::clamp(v.m.normal.dot(n), -1.0, 1.0)) * 180.0 /
                    3.14159265358979323846);
  }
  std::printf("\nbaseline ellipse centre (%.1f, %.1f) vs true centre image (%.1f, %.1f)\n",
              base_ellipse.center.x, base_ellipse.center.y, frame.truth.center_px.x(),
              frame.truth.center_px.y());
  return 0;
}
