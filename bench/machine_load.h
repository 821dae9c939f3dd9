// Whether this machine is quiet enough for a speed verdict, shared by the speed benches.
#pragma once

#include <fstream>
#include <thread>

namespace circlemetry::bench {

// The 1-minute load average, or -1 where /proc is not there.
inline double LoadAverage() {
  std::ifstream in("/proc/loadavg");
  double load = -1.0;
  in >> load;
  return load;
}

inline int Cores() { return static_cast<int>(std::thread::hardware_concurrency()); }

// Above half the cores, other work competes with the timed code and a verdict would depend on it.
inline bool Busy(double load) { return load > 0.5 * Cores(); }

}  // namespace circlemetry::bench
