// core/frame_pipeline.h: every frame comes through once, in order, with LoadImageGray's pixels
// whatever the prefetch mode; a bad frame is that frame's error only; the overlap really runs the
// decode beside the processing, and kAuto keeps whichever way is faster.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <string>
#include <thread>  // this_thread::sleep_for only; no thread is started here
#include <vector>

#include "circlemetry/core/errors.h"
#include "circlemetry/core/frame_pipeline.h"
#include "circlemetry/core/image_io.h"
#include "circlemetry/core/parallel.h"
#include "circlemetry/core/timing.h"
#include "test_support.h"

namespace circlemetry {
namespace {

namespace fs = std::filesystem;

const PrefetchMode kModes[] = {PrefetchMode::kAuto, PrefetchMode::kOn, PrefetchMode::kOff};

// Sets the pool's default for one test: the overlap needs two threads even where the machine
// gives the process one (the timed tests only sleep, so they do not need two cores).
class ThreadCount {
 public:
  explicit ThreadCount(int n) { SetDefaultThreadCount(n); }
  ~ThreadCount() { SetDefaultThreadCount(0); }
};

void Sleep(double ms) {
  std::this_thread::sleep_for(std::chrono::microseconds(static_cast<int64_t>(ms * 1000)));
}

// 8- and 16-bit PNGs, each with different pixels.
std::vector<std::string> WriteFrames(const std::string& name, int n) {
  const fs::path dir = testing::ScratchDir(name);
  std::vector<std::string> paths;
  for (int k = 0; k < n; ++k) {
    cv::Mat img(17 + k, 23, k % 2 ? CV_16UC1 : CV_8UC1);
    cv::randu(img, 0, k % 2 ? 65535 : 255);
    paths.push_back((dir / ("f" + std::to_string(k) + ".png")).string());
    WritePngAtomic(paths.back(), img);
  }
  return paths;
}

TEST(FramePipeline, EveryFrameInOrderWithLoadImageGrayPixels) {
  const ThreadCount threads(2);
  const std::vector<std::string> paths = WriteFrames("pipeline_order", 7);
  for (PrefetchMode mode : kModes) {
    FramePipelineOptions o;
    o.prefetch = mode;
    std::vector<int> seen;
    const FramePipelineStats stats = ForEachFrame(
        paths,
        [&](PipelineFrame& f) {
          seen.push_back(f.index);
          ASSERT_LT(f.index, static_cast<int>(paths.size()));
          EXPECT_EQ(f.path, paths[f.index]);
          ASSERT_FALSE(f.error);
          const cv::Mat direct = LoadImageGray(paths[f.index]);
          ASSERT_EQ(f.image.type(), direct.type()) << f.path;
          EXPECT_EQ(f.image.type(), f.index % 2 ? CV_16UC1 : CV_8UC1);
          ASSERT_EQ(f.image.size(), direct.size());
          EXPECT_EQ(cv::norm(f.image, direct, cv::NORM_INF), 0.0) << f.path;
        },
        o);
    EXPECT_EQ(seen, (std::vector<int>{0, 1, 2, 3, 4, 5, 6})) << ToString(mode);
    EXPECT_EQ(stats.frames, 7);
    if (mode == PrefetchMode::kOff) {
      EXPECT_EQ(stats.overlapped, 0);
    }
    if (mode == PrefetchMode::kOn) {
      EXPECT_EQ(stats.overlapped, 7);
    }
  }
  // An empty batch asks the feed once and processes nothing.
  int asked = 0;
  const FramePipelineStats none = ForEachFrame(
      [&](std::string*) {
        ++asked;
        return false;
      },
      [](PipelineFrame&) { FAIL(); });
  EXPECT_EQ(asked, 1);
  EXPECT_EQ(none.frames, 0);
}

TEST(FramePipeline, UnreadableFrameIsThatFramesErrorNamingTheFile) {
  const ThreadCount threads(2);
  std::vector<std::string> paths = WriteFrames("pipeline_bad", 4);
  const std::string bad = (fs::path(paths[0]).parent_path() / "broken.png").string();
  std::ofstream(bad) << "not a png";
  const std::string missing = (fs::path(paths[0]).parent_path() / "missing.png").string();
  paths.insert(paths.begin() + 1, bad);
  paths.insert(paths.begin() + 3, missing);
  for (PrefetchMode mode : kModes) {
    FramePipelineOptions o;
    o.prefetch = mode;
    std::vector<std::string> ok, failed;
    ForEachFrame(
        paths,
        [&](PipelineFrame& f) {
          if (!f.error) {
            EXPECT_FALSE(f.image.empty());
            ok.push_back(f.path);
            return;
          }
          EXPECT_TRUE(f.image.empty());
          try {
            std::rethrow_exception(f.error);
          } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find(f.path), std::string::npos) << e.what();
            failed.push_back(f.path);
          }
        },
        o);
    EXPECT_EQ(failed, (std::vector<std::string>{bad, missing})) << ToString(mode);
    EXPECT_EQ(ok, (std::vector<std::string>{paths[0], paths[2], paths[4], paths[5]}))
        << ToString(mode);
  }
}

TEST(FramePipeline, ErrorsFromTheFeedOrTheProcessStepEndTheBatch) {
  const ThreadCount threads(2);
  const std::vector<std::string> paths = WriteFrames("pipeline_throw", 3);
  for (PrefetchMode mode : kModes) {
    FramePipelineOptions o;
    o.prefetch = mode;
    int processed = 0;
    EXPECT_THROW(ForEachFrame(
                     paths,
                     [&](PipelineFrame& f) {
                       ++processed;
                       if (f.index == 1) throw std::runtime_error("stop");
                     },
                     o),
                 std::runtime_error);
    EXPECT_EQ(processed, 2) << ToString(mode);

    size_t next = 0;
    processed = 0;
    EXPECT_THROW(ForEachFrame(
                     [&](std::string* p) {
                       if (next == 2) throw std::runtime_error("feed broke");
                       *p = paths[next++];
                       return true;
                     },
                     [&](PipelineFrame&) { ++processed; }, o),
                 std::runtime_error);
    EXPECT_GE(processed, 1) << ToString(mode);
    EXPECT_LE(processed, 2) << ToString(mode);
  }
  FramePipelineOptions bad;
  bad.retry_every = 1;
  EXPECT_THROW(ForEachFrame(
                   paths, [](PipelineFrame&) {}, bad),
               std::invalid_argument);
  EXPECT_EQ(PrefetchModeFromString("on"), PrefetchMode::kOn);
  EXPECT_THROW(PrefetchModeFromString("maybe"), std::invalid_argument);
}

// A fake frame source: each "decode" sleeps, so the timings hold on a busy machine too.
struct Timed {
  std::vector<std::string> paths = std::vector<std::string>(8, "frame");
  FramePipelineOptions options;
  explicit Timed(double load_ms, PrefetchMode mode) {
    options.prefetch = mode;
    options.load = [load_ms](const std::string&) {
      Sleep(load_ms);
      return cv::Mat(2, 2, CV_8UC1, cv::Scalar(1));
    };
  }
};

TEST(FramePipeline, OverlapDecodesTheNextFrameWhileThisOneIsProcessed) {
  const ThreadCount threads(2);
  // 40 ms decode, 40 ms process, 8 frames: 640 ms one after the other, ~360 ms overlapped.
  Timed on(40, PrefetchMode::kOn), off(40, PrefetchMode::kOff);
  const FramePipelineStats s_on = ForEachFrame(
      on.paths, [](PipelineFrame&) { Sleep(40); }, on.options);
  const FramePipelineStats s_off = ForEachFrame(
      off.paths, [](PipelineFrame&) { Sleep(40); }, off.options);
  EXPECT_EQ(s_on.overlapped, 8);
  EXPECT_EQ(s_off.overlapped, 0);
  EXPECT_GE(s_off.wall_ms, 8 * 80 * 0.99);
  EXPECT_LT(s_on.wall_ms, 0.75 * 8 * 80) << "the decode did not run beside the processing";
  EXPECT_EQ(s_on.loads_overlapped, 7);  // the first frame is decoded before anything overlaps
  EXPECT_NEAR(s_on.load_ms_overlapped / 7, 40, 20);
}

TEST(FramePipeline, AutoKeepsTheFasterWay) {
  const ThreadCount threads(2);
  // The process step is a two-index loop of 30 ms per index: 30 ms with the pool to itself, 60 ms
  // inline under the overlap. With a 5 ms decode, serial (35 ms) beats overlapped (60 ms).
  auto two_index_process = [](double ms) {
    return [ms](PipelineFrame&) { ParallelFor(0, 2, [ms](int) { Sleep(ms); }); };
  };
  Timed fast_decode(5, PrefetchMode::kAuto);
  fast_decode.paths.resize(20, "frame");
  const FramePipelineStats s1 =
      ForEachFrame(fast_decode.paths, two_index_process(30), fast_decode.options);
  EXPECT_EQ(s1.frames, 20);
  // The first step is the overlap's trial, step 15 the retry.
  EXPECT_LE(s1.overlapped, 3);
  EXPECT_GE(s1.overlapped, 1);
  // With a 40 ms decode and 2 x 10 ms process: overlapped max(40, 20) beats serial 50.
  Timed slow_decode(40, PrefetchMode::kAuto);
  slow_decode.paths.resize(20, "frame");
  const FramePipelineStats s2 =
      ForEachFrame(slow_decode.paths, two_index_process(10), slow_decode.options);
  EXPECT_GE(s2.overlapped, 17);    // all but the serial trial and its retry
  EXPECT_LT(s2.wall_ms, 20 * 50);  // the serial cost
}

TEST(FramePipeline, OneThreadProcessesBeforeAskingTheFeedForMore) {
  // A lock-step feed sends the next path only after it saw the result: on one thread the
  // pipeline must not wait on the feed before the frame it holds is done.
  const ThreadCount threads(1);
  for (PrefetchMode mode : kModes) {
    Timed t(0, mode);
    std::vector<std::string> log;
    size_t next = 0;
    const FramePipelineStats s = ForEachFrame(
        [&](std::string* p) {
          if (next == 3) return false;
          log.push_back("next " + std::to_string(next));
          *p = t.paths[next++];
          return true;
        },
        [&](PipelineFrame& f) { log.push_back("process " + std::to_string(f.index)); }, t.options);
    EXPECT_EQ(s.overlapped, 0);
    EXPECT_EQ(log, (std::vector<std::string>{"next 0", "process 0", "next 1", "process 1", "next 2",
                                             "process 2"}))
        << ToString(mode);
  }
}

TEST(FramePipeline, PeakResidentBytesIsPlausible) {
  EXPECT_GT(PeakResidentBytes(), size_t{1} << 20);
  // The high-water mark is at least what is resident now, 64 MB written included.
  std::vector<char> block(size_t{64} << 20, 1);
  EXPECT_GE(PeakResidentBytes(), block.size());
  EXPECT_EQ(block[block.size() / 2], 1);
}

}  // namespace
}  // namespace circlemetry
