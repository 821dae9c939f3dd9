// Throughput of a batch of gear frames read from disk, as measure_gear runs it: decode alone,
// measurement alone, the serial batch (decode, then measure) and the batch with the next frame
// decoded while the current one is measured (core/frame_pipeline.h), and the peak resident memory
// of one frame's measurement.
//
// The target is overlapped frames/s >= 0.9 / max(decode, compute): the overlap should hide the
// shorter of the two almost completely. The compute column is the measurement with the pool to
// itself; under the overlap it runs on one thread (a loop body's loops run inline), which the
// "compute in overlap" column shows. Peak RSS comes from a fresh process of this binary that
// loads and measures one frame (this one holds the renderer's buffers), so it is what
// measure_gear needs for a frame, against the bound of twice the frame.
//
//   bench_batch_throughput [--frames N] [--runs R] [--threads N] [--full] [--format png|pgm|tif]
//   (default: 6 frames at 1/4 scale, PNG, 2 threads; --full renders 9216x7000)
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "circlemetry/core/frame_pipeline.h"
#include "circlemetry/core/image_io.h"
#include "circlemetry/core/parallel.h"
#include "circlemetry/core/robust_statistics.h"
#include "circlemetry/core/timing.h"
#include "circlemetry/metrology/gear_measurement.h"
#include "circlemetry/synth/gear_scene.h"
#include "circlemetry/synth/presets.h"
#include "machine_load.h"

using namespace circlemetry;
namespace fs = std::filesystem;

namespace {

// VmRSS now (VmHWM is core's PeakResidentBytes), MB.
double CurrentRssMb() {
  std::ifstream in("/proc/self/status");
  std::string key;
  while (in >> key) {
    if (key == "VmRSS:") {
      double kb = 0;
      in >> kb;
      return kb / 1024.0;
    }
    in.ignore(1 << 20, '\n');
  }
  return 0.0;
}

double PeakRssMb() {
  const size_t bytes = PeakResidentBytes();
  if (bytes > 0) return bytes / (1024.0 * 1024.0);
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;
}

Camera BenchCamera(bool full) {
  return synth::PresetCamera(full ? synth::CameraPreset::kPaperMild
                                  : synth::CameraPreset::kPaperMildQuarter);
}

GearMeasurementOptions BenchOptions() { return GearMeasurementOptions(); }  // no prior, covariance

// The child: what measure_gear holds for one frame. Prints "baseline decoded measured" MB.
int RssProbe(const std::string& path, bool full) {
  const Camera camera = BenchCamera(full);
  const GearSpec gear;
  // The libraries' and the pool's own memory, before any frame.
  ParallelFor(0, 2, [](int) {});
  const double baseline = CurrentRssMb();
  cv::Mat image = LoadImageGray(path);
  const double decoded = PeakRssMb();
  const GearMeasurement m = MeasureGear(image, camera, gear, BenchOptions());
  const double measured = PeakRssMb();
  std::printf("%.1f %.1f %.1f %d\n", baseline, decoded, measured, m.ok() ? 1 : 0);
  return 0;
}

// The child for a whole batch: peak RSS with the given prefetch mode.
int RssBatchProbe(const std::string& dir, bool full, PrefetchMode mode) {
  const Camera camera = BenchCamera(full);
  const GearSpec gear;
  std::vector<std::string> paths;
  for (const auto& e : fs::directory_iterator(dir)) paths.push_back(e.path().string());
  std::sort(paths.begin(), paths.end());
  FramePipelineOptions o;
  o.prefetch = mode;
  ForEachFrame(
      paths,
      [&](PipelineFrame& f) {
        if (!f.error) MeasureGear(f.image, camera, gear, BenchOptions());
      },
      o);
  std::printf("%.1f\n", PeakRssMb());
  return 0;
}

std::string RunChild(const std::string& command) {
  std::string out;
  if (FILE* p = popen(command.c_str(), "r")) {
    char buf[256];
    while (std::fgets(buf, sizeof buf, p)) out += buf;
    pclose(p);
  }
  return out;
}

// CPU time of this process (all threads), ms.
double CpuMs() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return (u.ru_utime.tv_sec + u.ru_stime.tv_sec) * 1e3 +
         (u.ru_utime.tv_usec + u.ru_stime.tv_usec) / 1e3;
}

struct BatchRun {
  double wall_ms = 0;
  double cpu_ms = 0;
  FramePipelineStats stats;
  int failed = 0;
};

BatchRun RunBatch(const std::vector<std::string>& paths, const Camera& camera, const GearSpec& gear,
                  PrefetchMode mode) {
  BatchRun run;
  FramePipelineOptions o;
  o.prefetch = mode;
  const double cpu0 = CpuMs();
  const auto t0 = SteadyClock::now();
  run.stats = ForEachFrame(
      paths,
      [&](PipelineFrame& f) {
        if (f.error || !MeasureGear(f.image, camera, gear, BenchOptions()).ok()) ++run.failed;
      },
      o);
  run.wall_ms = MsSince(t0);
  run.cpu_ms = CpuMs() - cpu0;
  return run;
}

}  // namespace

int main(int argc, char** argv) {
  int frames = 6, runs = 3, threads = 2;
  bool full = false;
  std::string format = "png";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--frames" && i + 1 < argc)
      frames = std::max(2, std::atoi(argv[++i]));
    else if (a == "--runs" && i + 1 < argc)
      runs = std::max(1, std::atoi(argv[++i]));
    else if (a == "--threads" && i + 1 < argc)
      threads = std::max(1, std::atoi(argv[++i]));
    else if (a == "--format" && i + 1 < argc)
      format = argv[++i];
    else if (a == "--full")
      full = true;
    else if (a == "--rss-probe" && i + 1 < argc)
      return RssProbe(argv[i + 1], full);
    else if (a == "--rss-batch" && i + 2 < argc)
      return RssBatchProbe(argv[i + 1], full, PrefetchModeFromString(argv[i + 2]));
    else {
      std::fprintf(stderr,
                   "usage: bench_batch_throughput [--frames N] [--runs R] [--threads N] [--full] "
                   "[--format png|pgm|tif]\n");
      return 2;
    }
  }
  if (format != "png" && format != "pgm" && format != "tif") {
    std::fprintf(stderr, "--format must be png, pgm or tif\n");
    return 2;
  }
  SetDefaultThreadCount(threads);
  cv::setNumThreads(threads);
  const Camera camera = BenchCamera(full);
  const GearSpec gear;
  synth::GearRenderOptions render;
  render.imaging.blur_sigma_px = 0.7;
  render.imaging.read_noise_dn = 2.0;
  synth::GearPoseSamplingOptions ps;
  ps.tilt_deg = 5.0;
  const auto poses = synth::SampleGearPoses(camera, gear, frames, 3, ps);

  const fs::path dir = fs::temp_directory_path() /
                       ("circlemetry_batch_" + std::to_string(static_cast<long>(getpid())));
  fs::create_directories(dir);
  std::vector<std::string> paths;
  std::fprintf(stderr, "rendering %d %dx%d frames into %s...\n", frames, camera.width(),
               camera.height(), dir.c_str());
  // Uncompressed TIFF: the compressed default is a different decoder's speed.
  const std::vector<int> params =
      format == "tif" ? std::vector<int>{cv::IMWRITE_TIFF_COMPRESSION, 1} : std::vector<int>{};
  double frame_mb = 0;
  for (int k = 0; k < frames; ++k) {
    const synth::GearFrame frame = synth::RenderGearFrame(camera, gear, poses[k], {}, render);
    char name[64];
    std::snprintf(name, sizeof name, "frame_%03d.%s", k, format.c_str());
    paths.push_back((dir / name).string());
    cv::imwrite(paths.back(), frame.image, params);
    frame_mb = frame.image.total() * frame.image.elemSize() / (1024.0 * 1024.0);
  }
  double file_mb = 0;
  for (const auto& p : paths) file_mb += fs::file_size(p) / (1024.0 * 1024.0) / frames;

  const double load_before = bench::LoadAverage();
  // Decode alone and compute alone, frame by frame; the bytes are read once beforehand so the
  // decode column is the decoder, not the disk (the batch runs below read through the page cache
  // as well). The raw read is the floor any decoder pays.
  std::vector<double> decode_ms, compute_ms, read_ms, compute_1t_ms;
  int failed = 0;
  for (int r = 0; r < runs; ++r) {
    for (const std::string& p : paths) {
      const auto t_read = SteadyClock::now();
      {
        std::ifstream in(p, std::ios::binary);
        std::vector<char> bytes(fs::file_size(p));
        in.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
      }
      read_ms.push_back(MsSince(t_read));
      const auto t0 = SteadyClock::now();
      const cv::Mat image = LoadImageGray(p);
      decode_ms.push_back(MsSince(t0));
      const auto t1 = SteadyClock::now();
      const bool ok = MeasureGear(image, camera, gear, BenchOptions()).ok();
      compute_ms.push_back(MsSince(t1));
      if (!ok) ++failed;
      // The measurement as it runs under the overlap: inside a loop body, on one thread.
      ParallelFor(
          0, 1,
          [&](int) {
            const auto t2 = SteadyClock::now();
            MeasureGear(image, camera, gear, BenchOptions());
            compute_1t_ms.push_back(MsSince(t2));
          },
          1);
    }
  }
  if (failed > 0) std::fprintf(stderr, "warning: %d measurements failed\n", failed);

  BatchRun best_serial, best_overlapped, best_auto;
  best_serial.wall_ms = best_overlapped.wall_ms = best_auto.wall_ms = 1e300;
  // Interleaved round by round, so a change of load hits every mode alike; the fastest round is
  // the least disturbed one.
  for (int r = 0; r < runs; ++r) {
    for (auto [mode, best] : {std::pair{PrefetchMode::kOff, &best_serial},
                              std::pair{PrefetchMode::kOn, &best_overlapped},
                              std::pair{PrefetchMode::kAuto, &best_auto}}) {
      BatchRun run = RunBatch(paths, camera, gear, mode);
      if (run.wall_ms < best->wall_ms) *best = run;
    }
  }
  const double load_after = bench::LoadAverage();

  // Memory, in fresh processes.
  const std::string self = fs::canonical("/proc/self/exe").string();
  const std::string scale = full ? " --full" : "";
  double baseline = 0, decoded = 0, measured = 0;
  int probe_ok = 0;
  std::sscanf(RunChild("'" + self + "'" + scale + " --rss-probe '" + paths[0] + "'").c_str(),
              "%lf %lf %lf %d", &baseline, &decoded, &measured, &probe_ok);
  const double batch_off = std::atof(
      RunChild("'" + self + "'" + scale + " --rss-batch '" + dir.string() + "' off").c_str());
  const double batch_on = std::atof(
      RunChild("'" + self + "'" + scale + " --rss-batch '" + dir.string() + "' on").c_str());

  const double d = Median(decode_ms), c = Median(compute_ms), c1 = Median(compute_1t_ms);
  const double bound_fps = 1000.0 / std::max(d, c);
  auto fps = [&](const BatchRun& b) { return 1000.0 * frames / b.wall_ms; };
  auto per_frame = [](double sum, int n) { return n > 0 ? sum / n : 0.0; };
  std::printf(
      "batch_throughput: %d %s frames %dx%d (%.1f Mpx, %.1f MB in memory, %.1f MB on disk), "
      "%d threads, best of %d rounds\n\n",
      frames, format.c_str(), camera.width(), camera.height(),
      camera.width() * static_cast<double>(camera.height()) / 1e6, frame_mb, file_mb, threads,
      runs);
  std::printf("%-34s %10.1f\n", "read file bytes ms (the floor)", Median(read_ms));
  std::printf("%-34s %10.1f\n", "decode ms (LoadImageGray)", d);
  std::printf("%-34s %10.1f\n", "compute ms (MeasureGear, pool)", c);
  std::printf("%-34s %10.1f\n", "compute ms (one thread, as in overlap)", c1);
  // Cores used = CPU time / wall time: an overlap that does not raise it found no idle core.
  auto cores_used = [](const BatchRun& b) { return b.cpu_ms / b.wall_ms; };
  std::printf("%-34s %10.2f  (1000 / (decode + compute) = %.2f; %.2f cores used)\n",
              "serial frames/s", fps(best_serial), 1000.0 / (d + c), cores_used(best_serial));
  std::printf("%-34s %10.2f  (%d of %d frames overlapped; %.2f cores used)\n",
              "overlapped frames/s", fps(best_overlapped), best_overlapped.stats.overlapped, frames,
              cores_used(best_overlapped));
  std::printf("%-34s %10.2f  (%d of %d frames overlapped; %.2f cores used)\n", "auto frames/s",
              fps(best_auto), best_auto.stats.overlapped, frames, cores_used(best_auto));
  std::printf("%-34s %10.2f\n", "bound 1000 / max(decode, compute)", bound_fps);
  // A batch of N frames cannot hide the first decode nor the last measurement.
  const double fill_fps = 1000.0 * frames / (d + (frames - 1) * std::max(d, c) + c);
  std::printf("%-34s %10.2f  (ratio %.2f of the bound)\n", "  with the pipeline's fill, N frames",
              fill_fps, fill_fps / bound_fps);
  const double ratio = fps(best_overlapped) / bound_fps;
  const double ratio_auto = fps(best_auto) / bound_fps;
  std::printf("%-34s %10.2f  auto %.2f  (target >= 0.90)\n", "ratio overlapped / bound", ratio,
              ratio_auto);
  // The cores bound the batch too: a frame costs the decode plus the measurement's thread time
  // (about its one-thread time), whatever the schedule. When decode and compute are alike this,
  // not max(decode, compute), is what the overlap can reach.
  const double cpu_fps = 1000.0 * std::min(threads, bench::Cores()) / (d + c1);
  std::printf("%-34s %10.2f  (overlapped / it %.2f)\n", "cores bound (threads/(decode+1t))",
              cpu_fps, fps(best_overlapped) / std::min(cpu_fps, bound_fps));
  std::printf(
      "%-34s %10.1f / %.1f\n", "in batch: decode / compute ms",
      per_frame(best_overlapped.stats.load_ms_overlapped, best_overlapped.stats.loads_overlapped),
      per_frame(best_overlapped.stats.process_ms_overlapped, best_overlapped.stats.overlapped));
  std::printf("\n%-34s %10.1f\n", "frame MB (8-bit: 1 byte/px)", frame_mb);
  std::printf("%-34s %10.1f\n", "RSS before the frame MB", baseline);
  std::printf("%-34s %10.1f\n", "peak RSS after decode MB", decoded);
  std::printf("%-34s %10.1f  (%.2f x the frame; bound 2.00)%s\n", "peak RSS one frame MB", measured,
              measured / frame_mb, probe_ok ? "" : "  [measurement failed]");
  std::printf("%-34s %10.1f  (%.2f x the frame)\n", "  of it above the libraries MB",
              measured - baseline, (measured - baseline) / frame_mb);
  // Where the peak goes: the process before any frame (its libraries), the frame, what the first
  // decode adds beyond the frame's pixels (OpenCV's codec registry; Debian's registers GDAL's
  // drivers then) and what the measurement adds on top.
  std::printf("%-34s %10.1f libraries + %.1f frame + %.1f decode + %.1f measurement\n",
              "  split MB", baseline, frame_mb, decoded - baseline - frame_mb, measured - decoded);
  std::printf("%-34s %10.1f / %.1f\n", "peak RSS batch off / on MB", batch_off, batch_on);
  const bool busy = bench::Busy(std::max(load_before, load_after));
  std::printf("\nmachine: %d cores, load average %.2f before, %.2f after%s\n", bench::Cores(),
              load_before, load_after, busy ? " -- busy: no verdict" : "");
  std::printf("verdict: throughput %s, memory %s\n",
              busy           ? "none"
              : ratio >= 0.9 ? "pass"
                             : "FAIL",
              measured <= 2.0 * frame_mb ? "pass" : "FAIL");
  std::error_code ec;
  fs::remove_all(dir, ec);
  return 0;
}
