// The options of `whvs velocity` (VelocityOptions, pipeline/velocity.h), one declaration each
// (core/options.h): the command's flags, the keywords of the Python velocity(), and the
// settings recorded in summary.json.
#pragma once

#include "whvs/core/options.h"
#include "whvs/pipeline/velocity.h"

namespace whvs {

// Every field of VelocityOptions, with those of its PotentialSolverOptions and
// NetworkSolverOptions (keys net_*). The --solver help names the solvers of this build
// (VelocitySolverNames).
const OptionTable<VelocityOptions>& VelocityOptionTable();

}  // namespace whvs
