// Parallel loops for the whole project, on one process-wide pool of worker threads.
//
// Why one pool: each subsystem used to start its own threads for every loop, so a loop inside a
// loop multiplied the thread count, nobody could bound the total (the CLIs' --threads, Python's
// threads= and set_threads() now do, through DefaultThreadCount), and an exception thrown by a
// loop body on a worker ended the process. The pool's workers are started on first use and then
// reused, so a loop costs a wake-up rather than a thread start and is cheap enough for stages of
// a millisecond.
//
// Why results do not depend on the thread count: ParallelFor promises nothing about which thread
// runs an index or in which order. A body that writes only its own index's slot (and reads shared
// inputs) therefore gives exactly the serial loop's results; anything that combines indices
// (sums, histograms, lists) is gathered afterwards, in index order, by the caller. Every
// ParallelFor in circlemetry is written that way, so output is bit-identical for 1 thread or 64.
//
// Why nested loops run inline: a body that calls ParallelFor (directly or through a library
// call) is already one of the loop's threads; handing its inner indices to the pool would either
// oversubscribe the cores or wait for workers that are busy with the outer loop. So inside a body
// — and inside any loop asked to run on one thread — ParallelFor is a plain serial loop.
//
// Concurrent callers (e.g. several Python threads each measuring a frame) share the pool: each
// caller works on its own loop and is helped by whichever workers are idle, so a caller never
// waits for another caller's work, and the machine is not oversubscribed however many call.
#pragma once

#include <functional>

namespace circlemetry {

// Upper bound for every thread count (the CLIs' --threads validates against it).
inline constexpr int kMaxThreads = 1024;

// The CPUs this process may run on (its affinity mask, which a container or `taskset` narrows),
// at least 1. Measured once.
int HardwareThreads();

// The thread count of loops that do not ask for one — every `threads` / `num_threads` option
// left at 0. 0 restores the initial setting, all of HardwareThreads(). Process-wide, so a tool
// sets it once from its --threads. std::invalid_argument outside 0..kMaxThreads.
void SetDefaultThreadCount(int n);
int DefaultThreadCount();

// The threads a loop started here with option `threads` would run on: `threads` if > 0, else
// DefaultThreadCount(); 1 inside a ParallelFor body, where loops run inline. For handing a count
// to a library with its own threads (Ceres), so that it obeys the same bound.
// std::invalid_argument for a negative `threads`; counts above kMaxThreads are capped.
int EffectiveThreadCount(int threads = 0);

// body(i) for every i in [begin, end) (nothing when end <= begin), on up to `threads` threads
// (0: DefaultThreadCount()); the calling thread is one of them and the call returns when every
// index is done. Indices are handed out one at a time from a shared counter, so uneven bodies
// balance themselves.
//
// If a body throws, the loop stops handing out indices, waits for the bodies already running,
// and rethrows the first exception in the caller (any type, message intact); the other indices
// may or may not have run. Nothing terminates the process.
void ParallelFor(int begin, int end, const std::function<void(int)>& body, int threads = 0);

}  // namespace circlemetry
