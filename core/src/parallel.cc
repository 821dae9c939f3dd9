#include "circlemetry/core/parallel.h"

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <exception>
#include <mutex>
#include <new>
#include <stdexcept>
#include <string>
#include <system_error>
#include <thread>  // the one place in circlemetry that starts threads
#include <utility>
#include <vector>

namespace circlemetry {
namespace {

std::atomic<int> g_default_threads{0};  // 0: HardwareThreads()

// True on pool workers for their whole life, and on a caller while it runs a loop's bodies
// (on the pool or on one thread): ParallelFor there runs inline.
thread_local bool t_inline = false;

class InlineScope {
 public:
  InlineScope() : saved_(t_inline) { t_inline = true; }
  ~InlineScope() { t_inline = saved_; }
  InlineScope(const InlineScope&) = delete;
  InlineScope& operator=(const InlineScope&) = delete;

 private:
  bool saved_;
};

// One ParallelFor call. Lives on the caller's stack; the caller leaves only once no helper is
// inside Run() any more.
struct Loop {
  Loop(int begin, int end, const std::function<void(int)>& body)
      : next(begin), end(end), body(body) {}

  // Takes indices until there are none left or a body has thrown.
  void Run() {
    while (!failed.load(std::memory_order_relaxed)) {
      // 64-bit: every thread overshoots `end` once, which must not wrap near INT_MAX.
      const int64_t i = next.fetch_add(1, std::memory_order_relaxed);
      if (i >= end) return;
      try {
        body(static_cast<int>(i));
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        failed.store(true, std::memory_order_relaxed);
        return;
      }
    }
  }

  std::atomic<int64_t> next;
  const int64_t end;
  const std::function<void(int)>& body;
  std::atomic<bool> failed{false};
  std::mutex error_mutex;
  std::exception_ptr error;
  // Guarded by the pool's mutex.
  int helpers_wanted = 0;  // workers that may still join
  int helpers_inside = 0;  // workers inside Run()
  std::condition_variable helpers_left;
};

// The workers and the queue of loops that still want helpers. Workers never own work: a loop's
// caller runs it to the end itself, so a loop finishes even when every worker is busy elsewhere,
// cannot be started, or (in a forked child) does not exist.
class Pool {
 public:
  // nullptr once the pool has been destroyed at exit (loops then run inline).
  static Pool* Get() {
    static Pool pool;
    return alive_.load(std::memory_order_acquire) ? &pool : nullptr;
  }

  // Runs `loop` on the caller and up to `helpers` workers.
  void Run(Loop* loop, int helpers) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      StartWorkers(helpers);
      loop->helpers_wanted = helpers;
      queue_.push_back(loop);
    }
    if (helpers == 1) {
      work_.notify_one();
    } else {
      work_.notify_all();
    }
    {
      InlineScope inline_scope;
      loop->Run();
    }
    std::unique_lock<std::mutex> lock(mutex_);
    auto it = std::find(queue_.begin(), queue_.end(), loop);
    if (it != queue_.end()) queue_.erase(it);  // no more helpers: nothing is left to hand out
    loop->helpers_left.wait(lock, [&] { return loop->helpers_inside == 0; });
  }

 private:
  Pool() {
    // A fork copies the pool's state but not its threads; the child starts afresh.
    pthread_atfork(&Pool::BeforeFork, &Pool::AfterForkInParent, &Pool::AfterForkInChild);
    alive_.store(true, std::memory_order_release);
  }

  // At exit: wake every worker and wait for it. Workers finish the body they are in and then
  // leave even if loops are queued: their callers complete them on their own. (A body that calls
  // exit() runs this on its worker, which cannot wait for itself.)
  ~Pool() {
    alive_.store(false, std::memory_order_release);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stopping_ = true;
    }
    work_.notify_all();
    for (std::thread& t : workers_) {
      if (t.get_id() == std::this_thread::get_id()) {
        t.detach();
      } else {
        t.join();
      }
    }
  }

  // With mutex_ held. Creating a thread may fail (limits); the loop then has fewer helpers.
  void StartWorkers(int count) {
    count = std::min(count, kMaxThreads - 1);
    while (static_cast<int>(workers_.size()) < count) {
      try {
        workers_.emplace_back([this] { WorkerMain(); });
      } catch (const std::system_error&) {
        return;
      }
    }
  }

  void WorkerMain() {
    t_inline = true;
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      work_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
      if (stopping_) return;
      Loop* loop = queue_.front();
      if (--loop->helpers_wanted == 0) queue_.pop_front();
      ++loop->helpers_inside;
      lock.unlock();
      loop->Run();
      lock.lock();
      // Notified with the mutex held: the caller cannot see 0, return and free the loop before
      // this worker has stopped touching it.
      if (--loop->helpers_inside == 0) loop->helpers_left.notify_all();
    }
  }

  // Holding the mutex across fork() leaves the child a consistent queue and worker list.
  static void BeforeFork() {
    if (Pool* p = Get()) p->mutex_.lock();
  }
  static void AfterForkInParent() {
    if (Pool* p = Get()) p->mutex_.unlock();
  }
  // The child has none of the workers, so their handles are set aside for good (joining or
  // destroying them would hang or terminate; a static keeps them from counting as a leak); the
  // queued loops belong to callers that do not exist here. The mutex and condition variable are
  // made anew: their copies may record absent waiters.
  static void AfterForkInChild() {
    Pool* p = Get();
    if (p == nullptr) return;
    static auto* abandoned = new std::vector<std::thread>();
    for (std::thread& t : p->workers_) abandoned->push_back(std::move(t));
    p->workers_.clear();
    p->queue_.clear();
    new (&p->work_) std::condition_variable();
    new (&p->mutex_) std::mutex();
  }

  static std::atomic<bool> alive_;
  std::mutex mutex_;
  std::condition_variable work_;
  std::deque<Loop*> queue_;
  std::vector<std::thread> workers_;
  bool stopping_ = false;
};

std::atomic<bool> Pool::alive_{false};

}  // namespace

int HardwareThreads() {
  static const int n = [] {
    cpu_set_t set;
    CPU_ZERO(&set);
    int count = 0;
    if (sched_getaffinity(0, sizeof(set), &set) == 0) count = CPU_COUNT(&set);
    if (count <= 0) count = static_cast<int>(std::thread::hardware_concurrency());
    return std::clamp(count, 1, kMaxThreads);
  }();
  return n;
}

void SetDefaultThreadCount(int n) {
  if (n < 0 || n > kMaxThreads) {
    throw std::invalid_argument("thread count must be in 0.." + std::to_string(kMaxThreads) +
                                " (0 = all hardware threads), got " + std::to_string(n));
  }
  g_default_threads.store(n, std::memory_order_relaxed);
}

int DefaultThreadCount() {
  const int n = g_default_threads.load(std::memory_order_relaxed);
  return n > 0 ? n : HardwareThreads();
}

int EffectiveThreadCount(int threads) {
  if (threads < 0) {
    throw std::invalid_argument("thread count must be >= 0 (0 = the default), got " +
                                std::to_string(threads));
  }
  if (t_inline) return 1;
  return std::min(threads > 0 ? threads : DefaultThreadCount(), kMaxThreads);
}

void ParallelFor(int begin, int end, const std::function<void(int)>& body, int threads) {
  const int threads_wanted = EffectiveThreadCount(threads);
  if (end <= begin) return;
  const int64_t n = static_cast<int64_t>(end) - begin;
  const int helpers = static_cast<int>(std::min<int64_t>(threads_wanted, n)) - 1;
  Pool* pool = helpers > 0 ? Pool::Get() : nullptr;
  if (pool == nullptr) {
    // One thread asked for (or nested, or at exit): a plain loop, and loops in its bodies stay
    // on this thread too. A single index with several threads allowed just runs here.
    if (threads_wanted == 1) {
      InlineScope inline_scope;
      for (int i = begin; i < end; ++i) body(i);
    } else {
      for (int i = begin; i < end; ++i) body(i);
    }
    return;
  }
  Loop loop(begin, end, body);
  pool->Run(&loop, helpers);
  if (loop.error) std::rethrow_exception(loop.error);
}

}  // namespace circlemetry
