// The options of `whvs train` (TrainOptions, train/trainer.h), one declaration each
// (core/options.h): the command's flags and the settings recorded in train.json.
#pragma once

#include <string>

#include "whvs/core/options.h"
#include "whvs/train/trainer.h"

namespace whvs::train {

// The fields of TrainOptions, with those of its CropOptions and of the network
// (model::WhvsNetOptions: the ablation switches and the sizes), but the data and validation
// folders (lists of paths) and the network's attention kind (an enum): the command declares
// --data, --val, --crop (two values into crop_height, crop_width) and --attention-eighth itself;
// train.json records them in its other keys.
const OptionTable<TrainOptions>& TrainOptionTable();

// "linear" or "exact" (--attention-eighth).
std::string AttentionKindName(model::AttentionKind kind);

}  // namespace whvs::train
