#include "whvs/core/fftw_planner.h"

namespace whvs {

std::mutex& FftwPlannerMutex() {
  static std::mutex m;
  return m;
}

}  // namespace whvs
