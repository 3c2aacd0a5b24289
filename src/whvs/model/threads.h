// libtorch's intra-op thread count for WHVS-Net inference and training.
//
// libtorch 1.13 picks its own default on first use and writes it into OpenMP's count for the
// whole process: on the 2-vCPU development VM that default is 1 (measured: omp_get_max_threads()
// 2 before the first at:: call, 1 after), so "0 = all cores" meant one core for the network,
// and for every OpenMP loop that ran after it. `SetIntraOpThreads(0)` sets the cores the
// process may use instead (OMP_NUM_THREADS when set), `SetIntraOpThreads(n)` sets n.
#pragma once

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstdlib>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include <ATen/Parallel.h>

namespace whvs::model {

inline int DefaultIntraOpThreads() {
  return std::getenv("OMP_NUM_THREADS") ? std::max(1, omp_get_max_threads()) : std::max(1, omp_get_num_procs());
}

inline void SetIntraOpThreads(int requested) {
  at::set_num_threads(requested > 0 ? requested : DefaultIntraOpThreads());
}

// Runs fn(0) ... fn(n - 1) on `workers` threads (the calling one among them), each task on one
// thread with `intra_op` libtorch/OpenMP threads inside it; tasks are taken in order as threads
// free up. The first exception of a task is rethrown here after all threads have stopped (the
// remaining tasks are skipped). With one worker the tasks run in the calling thread with its
// current thread count.
//
// Why: libtorch's OpenMP team spin-waits at every barrier, so with another process busy on one
// of the cores a two-thread convolution waits for the descheduled thread, many times per layer
// (docs/whvsnet.md: a strip's time tripled beside a CPU hog). Single-threaded tasks have no
// barriers: a busy core only slows the task on it. OpenMP's thread count is per thread: a new
// thread starts from libtorch's process-wide count, hence the explicit set in each worker.
inline void ForEachOnWorkers(size_t n, int workers, int intra_op, const std::function<void(size_t)>& fn) {
  workers = static_cast<int>(std::clamp<size_t>(static_cast<size_t>(std::max(1, workers)), 1, std::max<size_t>(1, n)));
  if (workers == 1) {
    for (size_t k = 0; k < n; ++k) fn(k);
    return;
  }
  std::atomic<size_t> next{0};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  std::mutex error_mutex, ready_mutex;
  std::condition_variable ready_cv;
  int ready = 0;
  auto run = [&] {
    // libtorch's lazy per-thread initialisation (it resets libtorch's thread settings and
    // oneDNN's primitive cache) in every thread before any task starts, then this thread's
    // own OpenMP count.
    (void)at::get_num_threads();
    omp_set_num_threads(std::max(1, intra_op));
    {
      std::unique_lock<std::mutex> lock(ready_mutex);
      if (++ready == workers)
        ready_cv.notify_all();
      else
        ready_cv.wait(lock, [&] { return ready == workers; });
    }
    for (size_t k; !failed && (k = next++) < n;) {
      try {
        fn(k);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        failed = true;
      }
    }
  };
  const int saved = omp_get_max_threads();
  std::vector<std::thread> pool;
  for (int w = 1; w < workers; ++w) pool.emplace_back(run);
  run();
  for (auto& t : pool) t.join();
  omp_set_num_threads(saved);
  if (error) std::rethrow_exception(error);
}

}  // namespace whvs::model
