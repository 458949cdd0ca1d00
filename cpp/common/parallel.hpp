// A small persistent thread pool with a deterministic parallel_for.
//
// parallel_for(n, fn) splits [0, n) into at most num_threads() contiguous
// chunks, chunk c covering [c*n/T, (c+1)*n/T), and calls fn(begin, end, c) for
// each, so the partition depends only on n and the thread count: results that
// are combined per chunk in chunk order are reproducible. Exceptions thrown in
// a worker are captured and the first one (lowest chunk) is rethrown on the
// calling thread. Calls from inside a worker run serially (no nesting).
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace assocvae {

class ThreadPool {
 public:
  /// threads <= 0 means std::thread::hardware_concurrency().
  explicit ThreadPool(int threads = 0);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int num_threads() const { return static_cast<int>(workers_.size()) + 1; }

  /// Run fn(begin, end, chunk) over a deterministic partition of [0, n) into
  /// min(n, num_threads()) chunks; the calling thread takes chunk 0.
  void parallel_for(std::ptrdiff_t n,
                    const std::function<void(std::ptrdiff_t, std::ptrdiff_t, int)>& fn);

  /// Run fn(task) for task in [0, n) with dynamic scheduling (tasks of uneven
  /// cost, e.g. one solver run per sample); fn(task) must not depend on which
  /// thread runs it.
  void for_each_dynamic(std::ptrdiff_t n, const std::function<void(std::ptrdiff_t)>& fn);

  /// Run fn(rank, ranks) for rank in [0, ranks) on that many threads at once,
  /// so that the ranks may meet at a SpinBarrier; when the pool cannot give
  /// them separate threads (one thread, or called from one of its own
  /// workers) runs fn(0, 1) instead. ranks is capped at num_threads().
  /// Returns the number of ranks that ran.
  int run_team(int ranks, const std::function<void(int, int)>& fn);
  /// The number of ranks run_team(ranks, ...) would use from this thread.
  int team_size(int ranks) const;

  /// Process-wide pool with resolve_threads(threads) threads (one per count).
  static ThreadPool& shared(int threads);

 private:
  void worker_loop(int index);
  void run_job(int chunks, const std::function<void(int)>& job);

  std::vector<std::thread> workers_;
  std::atomic<unsigned long> posted_{0};  // generation_, readable without the lock
  std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable done_;
  const std::function<void(int)>* job_ = nullptr;
  int job_chunks_ = 0;
  std::atomic<int> pending_{0};  // chunks still running; the caller may spin on it
  unsigned long generation_ = 0;
  bool stop_ = false;
  std::mutex run_mutex_;  // one job at a time per pool
};

/// A reusable barrier for a fixed team (ThreadPool::run_team): waiters spin
/// briefly, then yield the core.
class SpinBarrier {
 public:
  void reset(int parties);
  void wait();

 private:
  int parties_ = 1;
  std::atomic<int> count_{0};
  std::atomic<unsigned> generation_{0};
};

/// Number of threads to use for a request: threads <= 0 -> hardware threads.
int resolve_threads(int threads);

}  // namespace assocvae
