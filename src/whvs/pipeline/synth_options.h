// The options of `whvs synth` (SynthOptions, pipeline/synth_sequence.h), one declaration each
// (core/options.h): the command's flags and the settings recorded in run.json.
#pragma once

#include "whvs/core/options.h"
#include "whvs/pipeline/synth_sequence.h"

namespace whvs {

// Every field of SynthOptions but the scene, which scene.json records whole: the command builds
// it from --preset, --scene and its overrides (--hs, --tp, --fp, --baseline, --seed,
// --occlusion, --occlusion-ratio), which it declares itself (each is optional, "not given"
// keeping the scene's value, which no table option can say).
const OptionTable<SynthOptions>& SynthOptionTable();

}  // namespace whvs
