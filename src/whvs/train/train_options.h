// The options of `whvs train` (TrainOptions, train/trainer.h), one declaration each
// (core/options.h): the command's flags and the settings recorded in train.json.
#pragma once

#include <string>

#include "whvs/core/options.h"
#include "whvs/train/trainer.h"

namespace whvs::train {

// The fields of TrainOptions, with those of its CropOptions, that an option can point to: all
// but the data and validation folders (lists of paths), the seed (an unsigned 64-bit integer)
// and, of the network (model::WhvsNetOptions), all but use_attention and use_temporal (its
// TORCH_ARG members are int64_t or an enum). The command declares the flags of those itself
// (--data, --val, --seed, --crop, --scales, --key-dim, --refine-iterations, --refine-radius,
// --attention-eighth); train.json records them in its other keys.
const OptionTable<TrainOptions>& TrainOptionTable();

// "linear" or "exact" (--attention-eighth).
std::string AttentionKindName(model::AttentionKind kind);

}  // namespace whvs::train
