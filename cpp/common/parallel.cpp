#include "common/parallel.hpp"

#include <algorithm>
#include <atomic>
#include <map>
#include <memory>

namespace assocvae {

namespace {
thread_local bool t_in_worker = false;

inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#endif
}
}  // namespace

int resolve_threads(int threads) {
  if (threads > 0) return threads;
  unsigned hw = std::thread::hardware_concurrency();
  return hw == 0 ? 1 : static_cast<int>(hw);
}

ThreadPool::ThreadPool(int threads) {
  int t = resolve_threads(threads);
  for (int i = 1; i < t; ++i) workers_.emplace_back([this, i] { worker_loop(i); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  for (auto& w : workers_) w.join();
}

void ThreadPool::worker_loop(int index) {
  t_in_worker = true;
  unsigned long seen = 0;
  for (;;) {
    const std::function<void(int)>* job = nullptr;
    // Jobs often come back to back (one per network layer or decode): look
    // for the next one for a few microseconds before sleeping.
    for (int spin = 0; spin < 2000 && posted_.load(std::memory_order_acquire) == seen; ++spin)
      cpu_relax();
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
      if (index < job_chunks_) job = job_;
    }
    if (job) {
      (*job)(index);
      // The caller checks pending_ under the lock before it sleeps, so a
      // notification made under the lock after the decrement is not lost.
      if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) {
        std::lock_guard<std::mutex> lock(mutex_);
        done_.notify_all();
      }
    }
  }
}

void ThreadPool::run_job(int chunks, const std::function<void(int)>& job) {
  if (chunks <= 1 || workers_.empty() || t_in_worker) {
    for (int c = 0; c < chunks; ++c) job(c);
    return;
  }
  std::lock_guard<std::mutex> run_lock(run_mutex_);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    job_ = &job;
    job_chunks_ = chunks;
    pending_.store(chunks - 1, std::memory_order_relaxed);
    ++generation_;
    posted_.store(generation_, std::memory_order_release);
  }
  wake_.notify_all();
  bool was_worker = t_in_worker;
  t_in_worker = true;  // nested parallel_for from chunk 0 runs serially
  job(0);
  t_in_worker = was_worker;
  // The other chunks usually end within microseconds of this one: wait for
  // them spinning for a while before sleeping (a sleep and a wake-up through
  // the kernel cost tens of microseconds on a virtual machine, per job).
  for (int spin = 0; spin < 20000 && pending_.load(std::memory_order_acquire) > 0; ++spin)
    cpu_relax();
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [&] { return pending_.load(std::memory_order_acquire) == 0; });
  job_ = nullptr;
  job_chunks_ = 0;
}

void ThreadPool::parallel_for(std::ptrdiff_t n,
                              const std::function<void(std::ptrdiff_t, std::ptrdiff_t, int)>& fn) {
  if (n <= 0) return;
  int chunks = static_cast<int>(std::min<std::ptrdiff_t>(n, num_threads()));
  std::vector<std::exception_ptr> errors(chunks);
  std::function<void(int)> job = [&](int c) {
    std::ptrdiff_t b = n * c / chunks, e = n * (c + 1) / chunks;
    try {
      fn(b, e, c);
    } catch (...) {
      errors[c] = std::current_exception();
    }
  };
  run_job(chunks, job);
  for (auto& err : errors)
    if (err) std::rethrow_exception(err);
}

void ThreadPool::for_each_dynamic(std::ptrdiff_t n, const std::function<void(std::ptrdiff_t)>& fn) {
  if (n <= 0) return;
  int chunks = static_cast<int>(std::min<std::ptrdiff_t>(n, num_threads()));
  std::atomic<std::ptrdiff_t> next{0};
  std::vector<std::exception_ptr> errors(chunks);
  std::atomic<bool> failed{false};
  std::function<void(int)> job = [&](int c) {
    for (;;) {
      if (failed.load(std::memory_order_relaxed)) return;
      std::ptrdiff_t i = next.fetch_add(1);
      if (i >= n) return;
      try {
        fn(i);
      } catch (...) {
        errors[c] = std::current_exception();
        failed = true;
        return;
      }
    }
  };
  run_job(chunks, job);
  for (auto& err : errors)
    if (err) std::rethrow_exception(err);
}

int ThreadPool::team_size(int ranks) const {
  return t_in_worker ? 1 : std::max(1, std::min(ranks, num_threads()));
}

int ThreadPool::run_team(int ranks, const std::function<void(int, int)>& fn) {
  ranks = team_size(ranks);
  if (ranks == 1) {
    fn(0, 1);
    return 1;
  }
  // run_job gives chunk 0 to the calling thread and chunk c to worker c.
  parallel_for(ranks,
               [&](std::ptrdiff_t b, std::ptrdiff_t, int) { fn(static_cast<int>(b), ranks); });
  return ranks;
}

void SpinBarrier::reset(int parties) {
  parties_ = std::max(1, parties);
  count_.store(0);
}

void SpinBarrier::wait() {
  if (parties_ == 1) return;
  const unsigned g = generation_.load(std::memory_order_acquire);
  if (count_.fetch_add(1, std::memory_order_acq_rel) + 1 == parties_) {
    count_.store(0, std::memory_order_relaxed);
    generation_.store(g + 1, std::memory_order_release);
    return;
  }
  int spins = 0;
  while (generation_.load(std::memory_order_acquire) == g) {
    if (++spins < 256) {  // ~10 us of pause, then give the core away
      cpu_relax();
    } else {
      std::this_thread::yield();
    }
  }
}

ThreadPool& ThreadPool::shared(int threads) {
  // One pool per thread count, kept for the life of the process, so a pool
  // handed out is never destroyed under a caller.
  static std::mutex m;
  static std::map<int, std::unique_ptr<ThreadPool>>* pools =
      new std::map<int, std::unique_ptr<ThreadPool>>();
  int t = resolve_threads(threads);
  std::lock_guard<std::mutex> lock(m);
  auto& slot = (*pools)[t];
  if (!slot) slot = std::make_unique<ThreadPool>(t);
  return *slot;
}

}  // namespace assocvae
