// The project's one thread pool (core/parallel.h): every index exactly once for any thread count
// and range, exceptions from workers reaching the caller, nested and concurrent loops, the
// default thread count, and a scan of the sources that keeps it the only
// place starting threads.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <opencv2/core/utility.hpp>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "circlemetry/core/parallel.h"

namespace circlemetry {
namespace {

// Restores the process-wide default when a test that changes it ends, however it ends.
class DefaultThreadsGuard {
 public:
  DefaultThreadsGuard() = default;
  ~DefaultThreadsGuard() { SetDefaultThreadCount(0); }
};

TEST(Parallel, EveryIndexRunsExactlyOnceForAnyThreadCountAndRange) {
  const std::vector<std::pair<int, int>> ranges = {{0, 0}, {5, 5}, {7, 3},    {0, 1},   {4, 5},
                                                   {0, 2}, {0, 3}, {-50, 50}, {0, 1000}};
  for (int threads : {0, 1, 2, 3, 4, 8, 17}) {
    for (const auto& [begin, end] : ranges) {
      const int lo = std::min(begin, end) - 2, hi = std::max(begin, end) + 2;
      std::vector<std::atomic<int>> count(hi - lo);
      for (auto& c : count) c = 0;
      ParallelFor(
          begin, end,
          [&](int i) {
            ASSERT_GE(i, lo);
            ASSERT_LT(i, hi);
            ++count[i - lo];
          },
          threads);
      for (int i = lo; i < hi; ++i) {
        EXPECT_EQ(count[i - lo].load(), begin <= i && i < end ? 1 : 0)
            << "index " << i << " of [" << begin << ", " << end << ") on " << threads << " threads";
      }
    }
  }
}

TEST(Parallel, RangesAtTheEndsOfIntRunOnce) {
  const int top = std::numeric_limits<int>::max(), bottom = std::numeric_limits<int>::min();
  std::vector<std::atomic<int>> count(6);
  for (auto& c : count) c = 0;
  ParallelFor(
      top - 3, top, [&](int i) { ++count[i - (top - 3)]; }, 8);
  ParallelFor(
      bottom, bottom + 3, [&](int i) { ++count[3 + i - bottom]; }, 8);
  for (auto& c : count) EXPECT_EQ(c.load(), 1);
}

TEST(Parallel, PerIndexResultsDoNotDependOnTheThreadCount) {
  auto run = [](int threads) {
    std::vector<double> out(2000);
    ParallelFor(
        0, static_cast<int>(out.size()),
        [&](int i) {
          double x = 0;
          for (int k = 1; k <= 50 + i % 17; ++k) x += std::sin(i * 0.001 * k) / k;
          out[i] = x;
        },
        threads);
    return out;
  };
  const std::vector<double> serial = run(1);
  for (int threads : {2, 3, 7}) EXPECT_EQ(run(threads), serial) << threads;
}

TEST(Parallel, AnExceptionInAWorkerReachesTheCallerWithItsMessage) {
  for (int threads : {1, 2, 4, 9}) {
    for (int failing : {0, 1, 37, 999}) {
      std::atomic<int> ran{0};
      try {
        ParallelFor(
            0, 1000,
            [&](int i) {
              ++ran;
              if (i == failing) throw std::runtime_error("index " + std::to_string(i) + " failed");
            },
            threads);
        ADD_FAILURE() << "no exception on " << threads << " threads";
      } catch (const std::runtime_error& e) {
        EXPECT_EQ(std::string(e.what()), "index " + std::to_string(failing) + " failed");
      }
      EXPECT_GE(ran.load(), 1);
      EXPECT_LE(ran.load(), 1000);
    }
  }
  // Exceptions of any type, and the pool stays usable afterwards.
  EXPECT_THROW(ParallelFor(
                   0, 100,
                   [](int i) {
                     if (i == 50) throw 42;
                   },
                   4),
               int);
  std::atomic<int> sum{0};
  ParallelFor(
      0, 100, [&](int i) { sum += i; }, 4);
  EXPECT_EQ(sum.load(), 4950);
}

TEST(Parallel, AfterAnExceptionTheRemainingIndicesAreSkipped) {
  // Index 0 throws at once; the others take a millisecond each, so finishing all of them would
  // take ~0.5 s per thread.
  std::atomic<int> ran{0};
  EXPECT_THROW(ParallelFor(
                   0, 1000,
                   [&](int i) {
                     if (i == 0) throw std::runtime_error("stop");
                     std::this_thread::sleep_for(std::chrono::milliseconds(1));
                     ++ran;
                   },
                   2),
               std::runtime_error);
  EXPECT_LT(ran.load(), 500);
}

TEST(Parallel, SeveralFailingIndicesRethrowOneOfThem) {
  for (int repeat = 0; repeat < 50; ++repeat) {
    try {
      ParallelFor(
          0, 64, [](int i) { throw std::runtime_error("failed " + std::to_string(i)); }, 4);
      ADD_FAILURE() << "no exception";
    } catch (const std::runtime_error& e) {
      EXPECT_EQ(std::string(e.what()).rfind("failed ", 0), 0u) << e.what();
    }
  }
}

TEST(Parallel, NestedLoopsRunInlineOnTheOuterBodysThread) {
  std::vector<long> sums(16, 0);
  std::atomic<int> foreign{0};
  ParallelFor(
      0, 16,
      [&](int o) {
        const auto outer_thread = std::this_thread::get_id();
        EXPECT_EQ(EffectiveThreadCount(8), 1);
        ParallelFor(
            0, 100,
            [&](int i) {
              if (std::this_thread::get_id() != outer_thread) ++foreign;
              sums[o] += i * (o + 1);  // unsynchronised on purpose: the inner loop is serial
            },
            8);
      },
      4);
  EXPECT_EQ(foreign.load(), 0);
  for (int o = 0; o < 16; ++o) EXPECT_EQ(sums[o], 4950L * (o + 1));
  // An inner exception still reaches the outermost caller.
  EXPECT_THROW(ParallelFor(
                   0, 8,
                   [](int) {
                     ParallelFor(0, 8, [](int i) {
                       if (i == 5) throw std::logic_error("inner");
                     });
                   },
                   4),
               std::logic_error);
}

TEST(Parallel, ALoopOnOneThreadKeepsItsNestedLoopsOnIt) {
  const auto caller = std::this_thread::get_id();
  std::atomic<int> foreign{0};
  ParallelFor(
      0, 4,
      [&](int) {
        ParallelFor(
            0, 50,
            [&](int) {
              if (std::this_thread::get_id() != caller) ++foreign;
            },
            4);
      },
      1);
  EXPECT_EQ(foreign.load(), 0);
}

TEST(Parallel, DefaultThreadCountIsHonoured) {
  DefaultThreadsGuard guard;
  EXPECT_GE(HardwareThreads(), 1);
  EXPECT_EQ(DefaultThreadCount(), HardwareThreads());
  SetDefaultThreadCount(3);
  EXPECT_EQ(DefaultThreadCount(), 3);
  EXPECT_EQ(EffectiveThreadCount(0), 3);
  EXPECT_EQ(EffectiveThreadCount(5), 5);
  // Indices 0..2 wait until three threads are inside the loop at once, which needs three
  // distinct threads (each holds one of them); no more than three ever take part.
  std::mutex mutex;
  std::set<std::thread::id> ids;
  std::atomic<int> arrived{0};
  bool all_arrived = true;
  ParallelFor(0, 60, [&](int i) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      ids.insert(std::this_thread::get_id());
    }
    if (i < 3) {
      ++arrived;
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
      while (arrived.load() < 3 && std::chrono::steady_clock::now() < deadline) {
        std::this_thread::yield();
      }
      if (arrived.load() < 3) {
        std::lock_guard<std::mutex> lock(mutex);
        all_arrived = false;
      }
    }
  });
  EXPECT_TRUE(all_arrived) << "the default of 3 threads did not run three bodies at once";
  EXPECT_EQ(ids.size(), 3u);
  // One thread: everything on the caller.
  SetDefaultThreadCount(1);
  ids.clear();
  ParallelFor(0, 100, [&](int) {
    std::lock_guard<std::mutex> lock(mutex);
    ids.insert(std::this_thread::get_id());
  });
  EXPECT_EQ(ids, std::set<std::thread::id>{std::this_thread::get_id()});
  SetDefaultThreadCount(0);
  EXPECT_EQ(DefaultThreadCount(), HardwareThreads());
  EXPECT_THROW(SetDefaultThreadCount(-1), std::invalid_argument);
  EXPECT_THROW(SetDefaultThreadCount(kMaxThreads + 1), std::invalid_argument);
  EXPECT_THROW(ParallelFor(
                   0, 3, [](int) {}, -2),
               std::invalid_argument);
}

TEST(Parallel, ConcurrentCallersShareThePool) {
  // Several threads of the caller's own (as Python threads are) each run many small loops.
  constexpr int kCallers = 4, kLoops = 200;
  std::vector<long> totals(kCallers, 0);
  std::vector<std::thread> callers;
  for (int c = 0; c < kCallers; ++c) {
    callers.emplace_back([&, c] {
      for (int l = 0; l < kLoops; ++l) {
        std::vector<int> out(97, 0);
        ParallelFor(
            0, 97, [&](int i) { out[i] = i + c; }, 3);
        for (int v : out) totals[c] += v;
      }
    });
  }
  for (auto& t : callers) t.join();
  for (int c = 0; c < kCallers; ++c) EXPECT_EQ(totals[c], kLoops * (4656L + 97L * c)) << c;
}

TEST(Parallel, ManyMoreThreadsThanCores) {
  std::vector<std::atomic<int>> count(300);
  for (auto& c : count) c = 0;
  ParallelFor(
      0, 300, [&](int i) { ++count[i]; }, 64);
  for (auto& c : count) EXPECT_EQ(c.load(), 1);
}

// The pool is the only code that starts threads: std::thread (or its relatives) anywhere else in
// the libraries, tools or bindings is a private copy of it again, and a loop on OpenCV's pool
// (cv::parallel_for_) is a second pool that --threads and set_threads() bound only indirectly.
// bench/ may measure threads.
TEST(Parallel, OnlyThePoolStartsThreads) {
  namespace fs = std::filesystem;
  const fs::path root = CIRCLEMETRY_SOURCE_DIR;
  const fs::path allowed = root / "core" / "src" / "parallel.cc";
  const std::vector<std::string> forbidden = {"std::thread", "std::jthread", "std::async",
                                              "pthread_create", "parallel_for_("};
  int scanned = 0;
  bool saw_allowed = false;
  for (const char* dir : {"calib", "metrology", "synth", "tools", "pybind", "core"}) {
    ASSERT_TRUE(fs::is_directory(root / dir)) << root / dir;
    for (const auto& entry : fs::recursive_directory_iterator(root / dir)) {
      const fs::path& p = entry.path();
      if (!entry.is_regular_file() || (p.extension() != ".cc" && p.extension() != ".h")) continue;
      if (fs::equivalent(p, allowed)) {
        saw_allowed = true;
        continue;
      }
      ++scanned;
      std::ifstream in(p);
      std::string line;
      for (int n = 1; std::getline(in, line); ++n) {
        for (const std::string& word : forbidden) {
          EXPECT_EQ(line.find(word), std::string::npos)
              << p.string() << ":" << n << ": " << word
              << " outside core/src/parallel.cc; use circlemetry::ParallelFor (core/parallel.h)";
        }
      }
    }
  }
  EXPECT_TRUE(saw_allowed);
  EXPECT_GT(scanned, 50);
}

}  // namespace
}  // namespace circlemetry
