// Wall-clock timing for the stage timings that results report (AddendumTimings,
// DetectionStats, ...): a monotonic clock, in milliseconds.
#pragma once

#include <chrono>

namespace circlemetry {

using SteadyClock = std::chrono::steady_clock;

// Milliseconds since `t0` on the monotonic clock.
inline double MsSince(SteadyClock::time_point t0) {
  return std::chrono::duration<double, std::milli>(SteadyClock::now() - t0).count();
}

}  // namespace circlemetry
