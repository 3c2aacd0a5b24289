// The options of `whvs study occlusion` (OcclusionStudyOptions, pipeline/occlusion_study.h), one
// declaration each (core/options.h): the command's flags and the settings recorded in
// study.json.
#pragma once

#include "whvs/core/options.h"
#include "whvs/pipeline/occlusion_study.h"

namespace whvs {

// Every field of OcclusionStudyOptions but patterns, a list of names (a list option holds
// numbers): the command declares --patterns itself.
const OptionTable<OcclusionStudyOptions>& OcclusionStudyOptionTable();

}  // namespace whvs
