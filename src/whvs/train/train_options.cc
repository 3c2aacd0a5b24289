#include "whvs/train/train_options.h"

namespace whvs::train {

namespace {

OptionTable<TrainOptions> MakeTrainOptionTable() {
  OptionTable<TrainOptions> t;
  t.Add({"out", "--out,-o", "output folder (checkpoint/, best.pt, log.csv, train.json)", "", /*recorded=*/false},
        WHVS_FIELD(out))
      .Add({"resume", "--resume",
            "continue the checkpoint in --out (same options; --steps may grow); Ctrl-C or SIGTERM stops a run with a "
            "checkpoint (exit 130 or 143)",
            "", /*recorded=*/false},
           WHVS_FIELD(resume))
      .Add({"overwrite", "--overwrite", "start again in an existing --out", "", /*recorded=*/false},
           WHVS_FIELD(overwrite))
      .Add({"steps", "--steps", "total optimizer steps (the schedule's length)", ""}, WHVS_FIELD(steps))
      .Add({"stop_after", "--stop-after", "stop with a checkpoint at this step (schedule unchanged; 0 = --steps)", ""},
           WHVS_FIELD(stop_after))
      .Add({"max_minutes", "--max-minutes", "stop with a checkpoint after this many minutes (0 = no limit)", ""},
           WHVS_FIELD(max_minutes))
      .Add({"batch", "--batch", "crops per step", ""}, WHVS_FIELD(batch))
      .Add({"residual_margin", "--residual-margin",
            "px: the right view is warped by the sea-plane disparity less this, so the network learns residuals in "
            "[0, 2 x this] (recorded in the model)",
            ""},
           WHVS_FIELD(crop.residual_margin))
      .Add({"plane_jitter", "--plane-jitter", "px: the sea plane's offset is jittered by up to this per crop", ""},
           WHVS_FIELD(crop.plane_jitter))
      .Add({"occlusion", "--occlusion",
            "occlusion augmentation: probability that a crop gets painted occluders in each view (0 = off; "
            "train/dataset.h)",
            ""},
           WHVS_FIELD(crop.occlusion_probability))
      .Add({"occlusion_fill", "--occlusion-fill",
            "of the occluded crops, the fraction whose occluders are filled smoothly from the pixels around them (as "
            "--mask-fill does at inference) instead of painted",
            ""},
           WHVS_FIELD(crop.occlusion_fill_probability))
      .Add({"occlusion_max_ratio", "--occlusion-max-ratio", "largest occluded fraction drawn (uniform from 0.02)", ""},
           WHVS_FIELD(crop.occlusion_max_ratio))
      .Add({"lr", "--lr", "peak learning rate (AdamW)", ""}, WHVS_FIELD(lr))
      .Add({"weight_decay", "--weight-decay", "AdamW weight decay", ""}, WHVS_FIELD(weight_decay))
      .Add({"warmup", "--warmup", "linear warm-up steps", ""}, WHVS_FIELD(warmup))
      .Add({"w_decoded", "--w-decoded", "deep supervision weight of the per-scale decoder estimates", ""},
           WHVS_FIELD(w_decoded))
      .Add({"w_match", "--w-match", "deep supervision weight of the per-scale correlation estimates", ""},
           WHVS_FIELD(w_match))
      .Add({"w_unlabeled", "--w-unlabeled",
            "weight of the self-supervised loss of the --unlabeled pairs beside the supervised loss", ""},
           WHVS_FIELD(w_unlabeled))
      .Add({"w_smooth", "--w-smooth", "weight of the edge-aware smoothness within the self-supervised loss", ""},
           WHVS_FIELD(w_smooth))
      .Add({"w_left_right", "--w-left-right",
            "weight of the left-right consistency within the self-supervised loss (the crops mirrored give the "
            "right view's map; 0 = off)", ""},
           WHVS_FIELD(w_left_right))
      .Add({"w_temporal", "--w-temporal",
            "weight of the temporal consistency within the self-supervised loss: three frames in a row, for a rig "
            "that stands still over the sea, not a ship (0 = off)", ""},
           WHVS_FIELD(w_temporal))
      .Add({"checkpoint_minutes", "--checkpoint-minutes", "checkpoint interval", ""}, WHVS_FIELD(checkpoint_minutes))
      .Add({"val_every", "--val-every", "validate every N steps", ""}, WHVS_FIELD(val_every))
      .Add({"val_crops", "--val-crops", "validation crops per held-out frame", ""}, WHVS_FIELD(val_crops_per_frame))
      .Add({"threads", "--threads", "intra-op threads (0 = all cores)", "", /*recorded=*/false}, WHVS_FIELD(threads))
      .Add({"use_attention", "!--no-attention", "ablation: no attention and no reference encoder (Table 3)", ""},
           WHVS_FIELD(net.use_attention()))
      .Add({"use_temporal", "!--no-temporal", "ablation: the model is used without temporal fusion (Table 3)", ""},
           WHVS_FIELD(net.use_temporal()))
      .Add({"seed", "--seed", "random seed (weights, crops, augmentation)", ""}, WHVS_FIELD(seed))
      .Add({"scales", "--scales", "multi-scale depth: 3 (1/8, 1/16, 1/32), 2 or 1 (Table 3)", ""},
           WHVS_FIELD(net.num_scales()))
      .Add({"key_dim", "--key-dim", "attention query/key width D_a", ""}, WHVS_FIELD(net.attention_key_dim()))
      .Add({"refine_iterations", "--refine-iterations",
            "iterations of the 1/4 local-correlation refinement (0 = none, the paper's network; runs started "
            "before it existed resume with 0)",
            ""},
           WHVS_FIELD(net.refine_iterations()))
      .Add({"refine_radius", "--refine-radius", "refinement search radius, px at 1/4", ""},
           WHVS_FIELD(net.refine_radius()))
      .Add({"w_refined", "--w-refined", "deep supervision weight of each refinement iteration", ""},
           WHVS_FIELD(w_refined))
      .Add({"init", "--init",
            "start from the weights of this model file (those whose name and shape match; e.g. a network trained "
            "without refinement)",
            ""},
           WHVS_FIELD(init))
      // No flag: the records.
      .Add({"crop_height", "", "crop height, px (--crop)", ""}, WHVS_FIELD(crop.height))
      .Add({"crop_width", "", "crop width, px (--crop)", ""}, WHVS_FIELD(crop.width))
      .Add({"crop_min_valid", "", "crops with a smaller valid fraction are redrawn", ""}, WHVS_FIELD(crop.min_valid))
      .Add({"gain_jitter", "", "photometric augmentation: gain jitter", ""}, WHVS_FIELD(crop.gain_jitter))
      .Add({"gamma_jitter", "", "photometric augmentation: gamma jitter", ""}, WHVS_FIELD(crop.gamma_jitter))
      .Add({"noise_dn", "", "photometric augmentation: additive noise, DN", ""}, WHVS_FIELD(crop.noise_dn))
      .Add({"occlusion_dn_low", "", "painted occluders: lowest grey value", ""}, WHVS_FIELD(crop.occlusion_dn_low))
      .Add({"occlusion_dn_high", "", "painted occluders: highest grey value", ""}, WHVS_FIELD(crop.occlusion_dn_high))
      .Add({"occlusion_frame_width", "", "occluder masks are drawn on a frame this wide, px", ""},
           WHVS_FIELD(crop.occlusion_frame_width))
      .Add({"occlusion_frame_height", "", "occluder masks are drawn on a frame this high, px", ""},
           WHVS_FIELD(crop.occlusion_frame_height))
      .Add({"lr_final_fraction", "", "the cosine decay ends at this fraction of --lr", ""},
           WHVS_FIELD(lr_final_fraction))
      .Add({"grad_clip", "", "gradient norm clip", ""}, WHVS_FIELD(grad_clip))
      .Add({"loss_alpha", "", "position-aware loss weight alpha (Eqs. 17-18)", ""}, WHVS_FIELD(loss_alpha))
      .Add({"loss_beta", "", "position-aware loss weight beta (Eqs. 17-18)", ""}, WHVS_FIELD(loss_beta))
      .Add({"log_every", "", "a log line every N steps", ""}, WHVS_FIELD(log_every));
  return t;
}

}  // namespace

const OptionTable<TrainOptions>& TrainOptionTable() {
  static const OptionTable<TrainOptions> table = MakeTrainOptionTable();
  return table;
}

std::string AttentionKindName(model::AttentionKind kind) {
  return kind == model::AttentionKind::kExact ? "exact" : "linear";
}

}  // namespace whvs::train
