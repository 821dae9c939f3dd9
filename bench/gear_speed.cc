// Speed of the gear measurement on a full 9216×7000 (64.5 Mpx) frame, 2 threads, against what a
// competent OpenCV user would write for the same job, run in the same process on the same frame
// and interleaved with ours round by round (so a load change hits both alike):
//  * the reference, a lean sketch: decimate ×8 (nearest, reading 1/64 of the pixels), Otsu,
//    the largest contour's fitEllipse as the coarse gear; Canny only on the annulus ±5 % around
//    it, in 512 px tiles in parallel; per angular bin (2 per tooth) the outermost edge pixel as a
//    tip point; fitEllipse on the tip points. No CSS, no sub-pixel corners, no undistortion, no
//    pose, no uncertainty: a lower bound on what the job costs in OpenCV;
//  * the full-frame chain (Canny + findContours + fitEllipse on the largest contour), as an extra
//    row.
// The verdict is the ratio to the lean sketch (no prior with covariance ≤ 0.5×, fixture prior
// ≤ 0.4×). The machine's load is printed before and after; on a busy machine (load average above
// half the cores) no verdict is given rather than one that depends on the neighbours; the CPU time
// of each call (the process's, all threads) is printed beside it as a comparison that load
// stretches far less. Image decoding is timed separately per format (PGM, PNG, TIFF). The gear is
// tilted 5°, where only the root-circle cue resolves the two-fold normal without a prior: rows
// without a prior, with a fixture prior (the true axis off by 30 % of the tilt; decides alone),
// with the cue off and with the root pass on the whole ring, plus the root pass's stages.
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
#include <thread>
#include <vector>

#include "circlemetry/core/robust_statistics.h"
#include "circlemetry/metrology/gear_measurement.h"
#include "circlemetry/synth/gear_scene.h"
#include "circlemetry/synth/presets.h"
#include "machine_load.h"

using namespace circlemetry;

namespace {

double TimeMs(const std::function<void()>& f) {
  const auto t0 = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Wall time of f (returned) and the CPU time the process spent in it (added to *cpu_ms: every
// thread's, ours and OpenCV's).
double TimeMs(const std::function<void()>& f, std::vector<double>* cpu_ms) {
  const double cpu0 = bench::ProcessCpuMs();
  const double wall = TimeMs(f);
  cpu_ms->push_back(bench::ProcessCpuMs() - cpu0);
  return wall;
}

// The fastest run: on a machine shared with other jobs it is the least disturbed one.
double Min(const std::vector<double>& v) {
  return v.empty() ? 0.0 : *std::min_element(v.begin(), v.end());
}

struct SketchResult {
  cv::RotatedRect ellipse;
  int tip_points = 0;
};

// The lean OpenCV sketch described at the top. `teeth` sets the angular bins, as a user who
// knows the part would.
SketchResult LeanOpenCvSketch(const cv::Mat& image, int teeth) {
  constexpr int kDecimation = 8;
  SketchResult out;
  cv::Mat small, binary;
  cv::resize(image, small, cv::Size(image.cols / kDecimation, image.rows / kDecimation), 0, 0,
             cv::INTER_NEAREST);
  cv::threshold(small, binary, 0, 255, cv::THRESH_BINARY_INV | cv::THRESH_OTSU);  // dark part
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(binary, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  if (contours.empty()) return out;
  const auto largest =
      std::max_element(contours.begin(), contours.end(),
                       [](const auto& a, const auto& b) { return a.size() < b.size(); });
  if (largest->size() < 5) return out;
  cv::RotatedRect coarse = cv::fitEllipse(*largest);
  coarse.center = {(coarse.center.x + 0.5f) * kDecimation - 0.5f,
                   (coarse.center.y + 0.5f) * kDecimation - 0.5f};
  coarse.size = {coarse.size.width * kDecimation, coarse.size.height * kDecimation};

  // Elliptical radius of a pixel relative to the coarse ellipse (1 on it).
  const double a = 0.5 * coarse.size.width, b = 0.5 * coarse.size.height;
  const double th = coarse.angle * CV_PI / 180.0, c = std::cos(th), s = std::sin(th);
  auto rho = [&](double x, double y) {
    const double dx = x - coarse.center.x, dy = y - coarse.center.y;
    const double u = c * dx + s * dy, v = -s * dx + c * dy;
    return std::sqrt(u * u / (a * a) + v * v / (b * b));
  };
  const cv::Rect bounds = cv::Rect(coarse.boundingRect()) & cv::Rect(0, 0, image.cols, image.rows);
  constexpr int kTile = 512;
  constexpr double kBand = 0.05;
  std::vector<cv::Rect> tiles;
  for (int y = bounds.y; y < bounds.br().y; y += kTile) {
    for (int x = bounds.x; x < bounds.br().x; x += kTile) {
      const cv::Rect t = cv::Rect(x, y, kTile, kTile) & bounds;
      // Only tiles that reach the band: ρ sampled on a 9×9 grid of the tile, with a margin for
      // what falls between the samples.
      double lo = 1e9, hi = 0;
      for (int i = 0; i <= 8; ++i) {
        for (int j = 0; j <= 8; ++j) {
          const double q = rho(t.x + t.width * i / 8.0, t.y + t.height * j / 8.0);
          lo = std::min(lo, q);
          hi = std::max(hi, q);
        }
      }
      const bool straddles = hi >= 1.0 - 2 * kBand && lo <= 1.0 + 2 * kBand;
      if (straddles) tiles.push_back(t);
    }
  }
  const int bins = 2 * teeth;
  std::vector<std::vector<std::pair<double, cv::Point2f>>> per_tile(tiles.size());
  cv::parallel_for_(cv::Range(0, static_cast<int>(tiles.size())), [&](const cv::Range& r) {
    for (int k = r.start; k < r.end; ++k) {
      cv::Mat edges;
      cv::Canny(image(tiles[k]), edges, 50, 150);
      for (int y = 0; y < edges.rows; ++y) {
        const uchar* row = edges.ptr<uchar>(y);
        for (int x = 0; x < edges.cols; ++x) {
          if (!row[x]) continue;
          const double px = x + tiles[k].x, py = y + tiles[k].y, q = rho(px, py);
          if (q > 1.0 - kBand && q < 1.0 + kBand) per_tile[k].push_back({q, cv::Point2f(px, py)});
        }
      }
    }
  });
  std::vector<double> best_rho(bins, 0.0);
  std::vector<cv::Point2f> best(bins);
  for (const auto& tile : per_tile) {
    for (const auto& [q, p] : tile) {
      const double ang = std::atan2(p.y - coarse.center.y, p.x - coarse.center.x);
      const int bin = std::min(bins - 1, static_cast<int>((ang + CV_PI) / (2 * CV_PI) * bins));
      if (q > best_rho[bin]) {
        best_rho[bin] = q;
        best[bin] = p;
      }
    }
  }
  std::vector<cv::Point2f> tips;
  for (int k = 0; k < bins; ++k)
    if (best_rho[k] > 0) tips.push_back(best[k]);
  out.tip_points = static_cast<int>(tips.size());
  out.ellipse = tips.size() >= 5 ? cv::fitEllipse(tips) : coarse;
  return out;
}

// A detection's thread times over `runs` runs, added to *mean.
void AddMeanThreadTimes(const AddendumTimings& t, int runs, AddendumTimings* mean) {
  mean->sobel_cpu_ms += t.sobel_cpu_ms / runs;
  mean->canny_cpu_ms += t.canny_cpu_ms / runs;
  mean->chains_cpu_ms += t.chains_cpu_ms / runs;
  mean->css_cpu_ms += t.css_cpu_ms / runs;
  mean->subpixel_cpu_ms += t.subpixel_cpu_ms / runs;
}

void PrintThreadTimes(const char* label, const AddendumTimings& t) {
  std::printf("%-44s %10.1f / %.1f / %.1f / %.1f / %.1f\n", label, t.sobel_cpu_ms, t.canny_cpu_ms,
              t.chains_cpu_ms, t.css_cpu_ms, t.subpixel_cpu_ms);
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 7, threads = 2;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--runs") && i + 1 < argc)
      runs = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--threads") && i + 1 < argc)
      threads = std::atoi(argv[++i]);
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

  std::printf("gear_speed: %dx%d (%.1f Mpx) frame, %d threads, median of %d runs\n\n", image.cols,
              image.rows, image.total() / 1e6, threads, runs);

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
    double target = 0.0;  // the ratio to the lean sketch (0: no verdict)
    GearMeasurementOptions options;
    std::vector<double> total, cpu, coarse, gradient, corners, fit, pose_ms, root_ms, root_gradient,
        root_corners, root_cue;
    AddendumTimings tip_cpu, root_cpu;  // averaged over the runs
    GearMeasurement m;
  };
  GearMeasurementOptions base_options;
  base_options.detector.threads = threads;
  const Eigen::Vector3d& n = frame.truth.normal;
  const Eigen::Vector3d prior =
      Eigen::AngleAxisd(0.3 * ps.tilt_deg * 3.14159265358979323846 / 180.0, n.unitOrthogonal()) * n;
  std::vector<Variant> variants;
  auto add = [&](const char* name) -> GearMeasurementOptions& {
    variants.emplace_back();
    variants.back().name = name;
    variants.back().options = base_options;
    return variants.back().options;
  };
  add("no prior (root-circle cue), with covariance");
  variants.back().target = 0.5;
  add("no prior (root-circle cue), no covariance").compute_covariance = false;
  add("fixture prior, with covariance").prior_normal = prior;
  variants.back().target = 0.4;
  add("no prior, root cue off, with covariance").use_root_circle = false;
  // The tip corners found from profiles across the teeth instead of the ring's edges and CSS.
  add("no prior, corner search by profiles").detector.corner_search = CornerSearch::kProfiles;
  {
    GearMeasurementOptions& o = add("fixture prior, corner search by profiles");
    o.prior_normal = prior;
    o.detector.corner_search = CornerSearch::kProfiles;
  }
  // The root pass as it was first written, for comparison: the whole ring, 30 px arms.
  GearMeasurementOptions& whole = add("no prior, whole root ring, with covariance");
  whole.root_max_sectors = 0;
  whole.root_max_arm_px = whole.detector.max_arm_px;
  // Baseline: full-frame OpenCV, timed in the same loop as ours (one run of each per round), so a
  // load change on a shared machine hits both alike.
  std::vector<double> base, base_cpu;
  cv::RotatedRect base_ellipse;
  auto run_baseline = [&] {
    base.push_back(TimeMs(
        [&] {
          cv::Mat edges;
          cv::Canny(image, edges, 50, 150);
          std::vector<std::vector<cv::Point>> contours;
          cv::findContours(edges, contours, cv::RETR_LIST, cv::CHAIN_APPROX_NONE);
          size_t best = 0;
          for (size_t k = 1; k < contours.size(); ++k)
            if (contours[k].size() > contours[best].size()) best = k;
          if (!contours.empty() && contours[best].size() >= 5)
            base_ellipse = cv::fitEllipse(contours[best]);
        },
        &base_cpu));
  };
  std::vector<double> sketch_ms, sketch_cpu;
  SketchResult sketch;
  const double load_before = bench::LoadAverage();
  for (int r = 0; r < runs; ++r) {
    run_baseline();
    sketch_ms.push_back(TimeMs([&] { sketch = LeanOpenCvSketch(image, gear.teeth); }, &sketch_cpu));
    for (Variant& v : variants) {
      v.total.push_back(TimeMs([&] { v.m = MeasureGear(image, camera, gear, v.options); }, &v.cpu));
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
      AddMeanThreadTimes(m.detection.timings, runs, &v.tip_cpu);
      AddMeanThreadTimes(rt, runs, &v.root_cpu);
    }
  }
  for (const Variant& v : variants)
    if (!v.m.ok())
      std::fprintf(stderr, "%s: measurement failed: %s\n", v.name, v.m.message.c_str());

  const Variant& nop = variants[0];
  std::printf("\n%-44s %10s\n", "stage (ours, no prior)", "ms");
  std::printf("%-44s %10.1f\n", "coarse: decimate + Otsu + blob + ellipse", Median(nop.coarse));
  std::printf("%-44s %10.1f\n", "ring: Sobel + mask + gradient histogram", Median(nop.gradient));
  std::printf("%-44s %10.1f\n", "ring: Canny + chains + CSS + sub-pixel", Median(nop.corners));
  PrintThreadTimes("  thread ms: Sobel/Canny/chains/CSS/sub-px", nop.tip_cpu);
  std::printf(
      "    %zu tip corners found (%d refinements failed, %zu other CSS corners), %lld ring px\n",
      nop.m.detection.corners.size(), nop.m.detection.refine_failures,
      nop.m.detection.other_css_corners.size(), nop.m.detection.ring_pixels);
  std::printf("%-44s %10.1f\n", "undistort + robust HyperLS", Median(nop.fit));
  std::printf("%-44s %10.1f\n", "pose + covariance + cues + checks", Median(nop.pose_ms));
  std::printf("%-44s %10.1f\n", "  of it root pass (root-circle cue)", Median(nop.root_ms));
  std::printf("%-44s %10.1f\n", "    root ring: Sobel + mask + histogram",
              Median(nop.root_gradient));
  std::printf("%-44s %10.1f\n", "    root ring: Canny + chains + CSS + sub-px",
              Median(nop.root_corners));
  std::printf("%-44s %10.1f\n", "    cue: undistort + robust ellipse + costs",
              Median(nop.root_cue));
  PrintThreadTimes("    thread ms: Sobel/Canny/chains/CSS/sub-px", nop.root_cpu);
  std::printf("    %zu root corners found, %d used; %s\n", nop.m.root_corners_px.size(),
              nop.m.root_corners_used, nop.m.disambiguation.c_str());

  // The verdict: ours against the lean sketch, on a machine quiet enough to mean it.
  const double load_after = bench::LoadAverage();
  const int cores = bench::Cores();
  const bool busy = bench::Busy(std::max(load_before, load_after));
  std::printf("\nmachine: %d cores, load average %.2f before, %.2f after%s\n", cores, load_before,
              load_after, busy ? " -- busy: no verdict (rerun on a quiet machine)" : "");
  // CPU ms: the process's CPU time in the call (all threads), median and ratio to the sketch's;
  // it does not wait for a quiet machine as the wall clock does.
  std::printf("\n%-44s %9s %9s %9s %9s %8s %8s %8s %s\n", "pipeline", "median ms", "/ sketch",
              "min ms", "/ sketch", "cpu ms", "/ sketch", "root ms", "verdict");
  auto row = [&](const char* name, const std::vector<double>& t, const std::vector<double>& cpu,
                 const std::vector<double>* root, double target) {
    const double ratio = Median(t) / Median(sketch_ms);
    std::string verdict;
    if (target > 0) {
      char buf[48];
      std::snprintf(buf, sizeof buf, "%s (<= %.1fx)",
                    busy              ? "none"
                    : ratio <= target ? "pass"
                                      : "FAIL",
                    target);
      verdict = buf;
    }
    std::printf("%-44s %9.1f %9.2f %9.1f %9.2f %8.1f %8.2f %8.1f %s\n", name, Median(t), ratio,
                Min(t), Min(t) / Min(sketch_ms), Median(cpu), Median(cpu) / Median(sketch_cpu),
                root ? Median(*root) : 0.0, verdict.c_str());
  };
  for (const Variant& v : variants) row(v.name, v.total, v.cpu, &v.root_ms, v.target);
  row("lean OpenCV sketch (reference)", sketch_ms, sketch_cpu, nullptr, 0.0);
  row("OpenCV full frame (Canny+contours+fit)", base, base_cpu, nullptr, 0.0);
  for (const Variant& v : variants) {
    std::printf(
        "\n%s: %s, %d corners used, centre error %.4f mm, normal error %.4f deg", v.name,
        v.m.ambiguous ? "ambiguous" : "decided", v.m.corners_used,
        (v.m.center_mm - frame.truth.center_mm).norm(),
        std::acos(std::clamp(v.m.normal.dot(n), -1.0, 1.0)) * 180.0 / 3.14159265358979323846);
  }
  std::printf(
      "\nfull-frame chain: ellipse centre (%.2f, %.2f); lean sketch: ellipse centre "
      "(%.2f, %.2f) from %d tip points; true centre image (%.2f, %.2f)\n",
      base_ellipse.center.x, base_ellipse.center.y, sketch.ellipse.center.x,
      sketch.ellipse.center.y, sketch.tip_points, frame.truth.center_px.x(),
      frame.truth.center_px.y());
  std::printf(
      "(the sketches give an ellipse centre in distorted pixels, no pose: its offset from "
      "the true centre's image is what undistortion and the eccentricity correction "
      "remove)\n");
  return 0;
}
