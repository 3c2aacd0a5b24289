// The one lock around FFTW's planner. FFTW's execute functions are thread-safe, its planner
// (fftw_plan_*, fftw_destroy_plan) is not: every module that makes or destroys plans holds
// this mutex while doing so, so plans made in different modules on different threads (e.g.
// the velocity pipeline's derivatives and potential solver) never race.
#pragma once

#include <mutex>

namespace whvs {

std::mutex& FftwPlannerMutex();

}  // namespace whvs
