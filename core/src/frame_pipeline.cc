#include "circlemetry/core/frame_pipeline.h"

#include <algorithm>
#include <fstream>
#include <stdexcept>
#include <utility>

#include "circlemetry/core/image_io.h"
#include "circlemetry/core/option_checks.h"
#include "circlemetry/core/parallel.h"
#include "circlemetry/core/timing.h"

namespace circlemetry {
namespace {

// Smoothed so that one disturbed step (a neighbour's job, a page-cache miss) does not flip the
// mode back and forth; < 0 until measured.
void Update(double* estimate, double ms) {
  *estimate = *estimate < 0 ? ms : 0.5 * (*estimate + ms);
}

class Fetcher {
 public:
  Fetcher(const std::function<bool(std::string*)>& next_path,
          const std::function<cv::Mat(const std::string&)>& load)
      : next_path_(next_path), load_(load) {}

  // False at the end of the batch (and from then on, without asking the feed again).
  bool Fetch(int index, PipelineFrame* frame) {
    if (done_) return false;
    std::string path;
    if (!next_path_(&path)) {
      done_ = true;
      return false;
    }
    *frame = PipelineFrame();
    frame->index = index;
    frame->path = std::move(path);
    const auto t0 = SteadyClock::now();
    try {
      frame->image = load_(frame->path);
    } catch (...) {
      frame->error = std::current_exception();
      frame->image.release();
    }
    frame->load_ms = MsSince(t0);
    return true;
  }

 private:
  const std::function<bool(std::string*)>& next_path_;
  const std::function<cv::Mat(const std::string&)>& load_;
  bool done_ = false;
};

}  // namespace

PrefetchMode PrefetchModeFromString(const std::string& name) {
  if (name == "auto") return PrefetchMode::kAuto;
  if (name == "on") return PrefetchMode::kOn;
  if (name == "off") return PrefetchMode::kOff;
  throw std::invalid_argument("prefetch mode must be auto, on or off, got '" + name + "'");
}

std::string ToString(PrefetchMode mode) {
  switch (mode) {
    case PrefetchMode::kAuto:
      return "auto";
    case PrefetchMode::kOn:
      return "on";
    case PrefetchMode::kOff:
      return "off";
  }
  return "?";
}

FramePipelineStats ForEachFrame(const std::function<bool(std::string*)>& next_path,
                                const std::function<void(PipelineFrame&)>& process,
                                const FramePipelineOptions& options) {
  options.Validate();
  const std::function<cv::Mat(const std::string&)> load =
      options.load ? options.load
                   : std::function<cv::Mat(const std::string&)>(
                         [](const std::string& p) { return LoadImageGray(p); });
  FramePipelineStats stats;
  const auto t_batch = SteadyClock::now();
  Fetcher fetcher(next_path, load);
  PipelineFrame current, upcoming;
  bool have = fetcher.Fetch(0, &current);
  if (have && !current.error) {
    stats.load_ms_alone += current.load_ms;
    ++stats.loads_alone;
  }
  // On one thread (--threads 1, or inside another loop's body) the two indices would run one
  // after the other anyway, and fetching first would make a lock-step feed wait for a result it
  // has not been given.
  const bool can_overlap = options.prefetch != PrefetchMode::kOff && EffectiveThreadCount() > 1;
  double load_alone = have && !current.error ? current.load_ms : -1.0;
  double process_alone = -1.0, load_overlapped = -1.0, process_overlapped = -1.0;
  for (int step = 0; have; ++step) {
    bool overlap = can_overlap;
    if (can_overlap && options.prefetch == PrefetchMode::kAuto) {
      if (process_overlapped < 0 || load_overlapped < 0) {
        overlap = true;
      } else if (process_alone < 0 || load_alone < 0) {
        overlap = false;
      } else {
        const double cost_overlapped = std::max(load_overlapped, process_overlapped);
        const double cost_alone = load_alone + process_alone;
        overlap = cost_overlapped <= cost_alone;
        if (step % options.retry_every == options.retry_every - 1) overlap = !overlap;
      }
    }
    const bool current_ok = !current.error;
    const int next_index = current.index + 1;  // process may change its frame meanwhile
    double process_ms = 0.0;
    bool have_next = false;
    auto run_process = [&] {
      const auto t0 = SteadyClock::now();
      process(current);
      process_ms = MsSince(t0);
    };
    if (overlap) {
      // Index 0 first: when the pool has no idle worker, the caller processes the frame it has
      // before it starts waiting on the feed for the next.
      ParallelFor(0, 2, [&](int i) {
        if (i == 0) {
          run_process();
        } else {
          have_next = fetcher.Fetch(next_index, &upcoming);
        }
      });
    } else {
      run_process();
      current.image.release();  // one frame in memory at a time
      have_next = fetcher.Fetch(next_index, &upcoming);
    }
    ++stats.frames;
    if (overlap) ++stats.overlapped;
    const bool next_ok = have_next && !upcoming.error;
    if (overlap) {
      if (current_ok) {
        stats.process_ms_overlapped += process_ms;
        Update(&process_overlapped, process_ms);
      }
      if (next_ok) {
        stats.load_ms_overlapped += upcoming.load_ms;
        ++stats.loads_overlapped;
        Update(&load_overlapped, upcoming.load_ms);
      }
    } else {
      if (current_ok) {
        stats.process_ms_alone += process_ms;
        Update(&process_alone, process_ms);
      }
      if (next_ok) {
        stats.load_ms_alone += upcoming.load_ms;
        ++stats.loads_alone;
        Update(&load_alone, upcoming.load_ms);
      }
    }
    current = std::move(upcoming);
    upcoming = PipelineFrame();
    have = have_next;
  }
  stats.wall_ms = MsSince(t_batch);
  return stats;
}

FramePipelineStats ForEachFrame(const std::vector<std::string>& paths,
                                const std::function<void(PipelineFrame&)>& process,
                                const FramePipelineOptions& options) {
  size_t next = 0;
  return ForEachFrame(
      [&](std::string* path) {
        if (next >= paths.size()) return false;
        *path = paths[next++];
        return true;
      },
      process, options);
}

size_t PeakResidentBytes() {
  std::ifstream in("/proc/self/status");
  std::string key;
  while (in >> key) {
    if (key == "VmHWM:") {
      size_t kb = 0;
      in >> kb;
      return kb * 1024;
    }
    in.ignore(1 << 20, '\n');
  }
  return 0;
}

void FramePipelineOptions::Validate() const {
  OptionChecks("frame pipeline options").AtLeast(retry_every, 2, "retry_every");
}

}  // namespace circlemetry
