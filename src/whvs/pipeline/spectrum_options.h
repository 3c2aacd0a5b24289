// The options of `whvs spectrum` (SpectrumOptions, pipeline/spectrum.h), one declaration each
// (core/options.h): the command's flags, the keywords of the Python spectrum(), and the
// settings recorded in spectrum.json.
#pragma once

#include "whvs/core/options.h"
#include "whvs/pipeline/spectrum.h"

namespace whvs {

// Every field of SpectrumOptions but keep_kf_max_values (a size_t memory cap, which OptionRef
// cannot point to; no flag or keyword sets it). The point (has_point, point_x, point_y) is the
// list option "point" ([] = the grid centre, or [X, Y] m).
const OptionTable<SpectrumOptions>& SpectrumOptionTable();

}  // namespace whvs
