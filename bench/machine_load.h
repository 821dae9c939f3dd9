// Whether this machine is quiet enough for a speed verdict, shared by the speed benches.
#pragma once

#include <sys/resource.h>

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

// CPU time of this process so far (ms, user + system, all its threads): on a shared machine the
// time the timed code itself ran, which the neighbours' load does not stretch as it does the wall
// clock (they still share caches and memory bandwidth).
inline double ProcessCpuMs() {
  rusage r{};
  getrusage(RUSAGE_SELF, &r);
  return 1e3 * (r.ru_utime.tv_sec + r.ru_stime.tv_sec) +
         1e-3 * (r.ru_utime.tv_usec + r.ru_stime.tv_usec);
}

}  // namespace circlemetry::bench
