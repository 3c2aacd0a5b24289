#include "whvs/train/train_options.h"

#include "whvs/core/option_table_test_support.h"

namespace whvs::train {
namespace {

TEST(TrainOptionTable, EachOptionReachesTheRecordsUnderItsKey) {
  ExpectEachOptionChangesItsKeyAlone(TrainOptionTable());
}

TEST(TrainOptionTable, HasAnOptionForEveryField) {
  // The fields of TrainOptions in their order (crop: CropOptions; net: of WhvsNetOptions the two
  // bools and the sizes), but data, val, unlabeled (lists of folders) and the network's attention kind (an
  // enum), whose flags the command declares itself.
  ExpectKeys(TrainOptionTable(),
             {"out", "resume", "overwrite", "steps", "batch",
              // crop
              "crop_height", "crop_width", "residual_margin", "plane_jitter", "crop_min_valid", "gain_jitter", "gamma_jitter",
              "noise_dn", "occlusion", "occlusion_max_ratio", "occlusion_dn_low", "occlusion_dn_high",
              "occlusion_frame_width", "occlusion_frame_height", "occlusion_fill",
              // the rest
              "w_unlabeled", "w_smooth", "w_left_right", "w_temporal",
              "lr", "lr_final_fraction", "weight_decay", "grad_clip", "warmup", "w_decoded", "w_match", "w_refined",
              "init", "loss_alpha", "loss_beta", "checkpoint_minutes", "val_every", "val_crops", "log_every",
              "threads", "max_minutes", "stop_after",
              // net
              "use_attention", "use_temporal", "seed", "scales", "key_dim", "refine_iterations", "refine_radius"});
  ExpectHelpAndDistinctFlags(TrainOptionTable());
}

TEST(TrainOptionTable, BindsTheNetworkAndCropMembers) {
  TrainOptions o;
  *std::get<bool*>(TrainOptionTable().Find("use_attention")->ref(o)) = false;
  *std::get<double*>(TrainOptionTable().Find("occlusion")->ref(o)) = 0.25;
  EXPECT_FALSE(o.net.use_attention());
  EXPECT_EQ(o.crop.occlusion_probability, 0.25);
  EXPECT_EQ(AttentionKindName(o.net.attention_kind_eighth()), "linear");
}

}  // namespace
}  // namespace whvs::train
