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
#include <cstdlib>

#include <ATen/Parallel.h>

namespace whvs::model {

inline int DefaultIntraOpThreads() {
  return std::getenv("OMP_NUM_THREADS") ? std::max(1, omp_get_max_threads()) : std::max(1, omp_get_num_procs());
}

inline void SetIntraOpThreads(int requested) {
  at::set_num_threads(requested > 0 ? requested : DefaultIntraOpThreads());
}

}  // namespace whvs::model
