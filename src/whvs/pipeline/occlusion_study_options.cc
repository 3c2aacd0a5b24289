#include "whvs/pipeline/occlusion_study_options.h"

namespace whvs {

namespace {

// A list of numbers kept as a std::vector<double> member.
std::function<std::vector<double>(const OcclusionStudyOptions&)> GetRatios(
    std::vector<double> OcclusionStudyOptions::*member) {
  return [member](const OcclusionStudyOptions& o) { return o.*member; };
}
std::function<void(OcclusionStudyOptions&, const std::vector<double>&)> SetRatios(
    std::vector<double> OcclusionStudyOptions::*member) {
  return [member](OcclusionStudyOptions& o, const std::vector<double>& v) { o.*member = v; };
}

OptionTable<OcclusionStudyOptions> MakeOcclusionStudyOptionTable() {
  OptionTable<OcclusionStudyOptions> t;
  t.Add({"out", "--out", "output folder (study.json, table.csv, figures, masks, runs)", "", /*recorded=*/false},
        WHVS_FIELD(out))
      .Add({"overwrite", "--overwrite", "replace an existing output folder", "", /*recorded=*/false},
           WHVS_FIELD(overwrite))
      .Add({"model", "--model", "WHVS-Net weights (default: $WHVS_MODEL or models/whvsnet.pt)", ""}, WHVS_FIELD(model))
      .Add({"nn", "!--no-nn", "SV only (no WHVS-Net)", ""}, WHVS_FIELD(nn))
      .Add({"nn_temporal", "!--no-temporal", "NN without temporal fusion", ""}, WHVS_FIELD(nn_temporal))
      .Add({"nn_mask", "--nn-mask",
            "known: NN gets the occlusion masks, as SV does (masked pixels cross-filled / filled before the network, "
            "the sea plane as their attention cue, no candidates there, their disparities dropped); unknown: the "
            "painted images only",
            ""},
           WHVS_FIELD(nn_mask))
      .Add({"nn_mask_paint_radius", "--nn-mask-paint-radius",
            "known: masked regions holding a disk of this radius (px) painted DN 235 (as trained) for NN instead of "
            "filled (whvs reconstruct --mask-paint-radius; 0 = none)",
            ""},
           WHVS_FIELD(nn_mask_paint_radius))
      .Add({"nn_mask_cross_fill", "--nn-mask-cross-fill,!--no-nn-mask-cross-fill",
            "known: masked pixels whose sea-plane match the other view sees show that view's pixel (whvs reconstruct "
            "--mask-cross-fill; default on)",
            ""},
           WHVS_FIELD(nn_mask_cross_fill))
      .Add({"nn_mask_drop_margin", "--nn-mask-drop-margin",
            "known: NN's disparities within this many px of a wide masked region dropped too (whvs reconstruct "
            "--mask-drop-margin; 0 = none)",
            ""},
           WHVS_FIELD(nn_mask_drop_margin))
      .Add({"nn_mask_key_prior", "!--no-nn-mask-key-prior",
            "known: masked pixels are no attention keys, rather than keys with the sea-plane disparity as cue (whvs "
            "reconstruct --no-mask-key-prior)",
            ""},
           WHVS_FIELD(nn_mask_key_prior))
      .Add({"non_overlap", "!--no-non-overlap", "skip the non-overlapping field-of-view case", ""},
           WHVS_FIELD(non_overlap))
      .Add({"preset", "--preset", "Table 1 preset of sea state and rig (A1..B3)", ""}, WHVS_FIELD(preset))
      .Add({"scene_file", "--scene", "scene JSON applied on top of the preset (as whvs synth --scene)", ""},
           WHVS_FIELD(scene_file))
      .Add({"sea_seed", "--seed", "sea seed (9001, 9002 are held out from training)", ""}, WHVS_FIELD(sea_seed))
      .Add({"scale", "--scale", "camera resolution factor, (0, 1]", ""}, WHVS_FIELD(scale))
      .Add({"region_fraction", "--region-fraction",
            "use the central part of the reconstruction region (fraction of width and height), (0, 1]", ""},
           WHVS_FIELD(region_fraction))
      .Add({"frames", "--frames", "stereo pairs of the sequence", ""}, WHVS_FIELD(frames))
      .Add({"fps", "--fps", "frames per second", ""}, WHVS_FIELD(fps))
      .AddList({"ratios", "--ratios", "occluded fractions of the region for SV (0.15 = 15%; 0 is always run)", ""}, 0,
               GetRatios(&OcclusionStudyOptions::ratios), SetRatios(&OcclusionStudyOptions::ratios))
      .AddList({"nn_ratios", "--nn-ratios", "ratios for NN, a subset of --ratios (default: all of them)", ""}, 0,
               GetRatios(&OcclusionStudyOptions::nn_ratios), SetRatios(&OcclusionStudyOptions::nn_ratios))
      .Add({"plane", "--plane",
            "sea plane of every run: clean (the clean SV run's), fit (each its own), exact (the true one)", ""},
           WHVS_FIELD(plane))
      .Add({"mask_seed", "--mask-seed", "seed of the occlusion masks", ""}, WHVS_FIELD(mask_seed))
      .Add({"fill_dn", "--fill-dn", "grey value painted into occluded pixels", ""}, WHVS_FIELD(fill_dn))
      .Add({"map_ratio", "--map-ratio", "ratio of the Fig. 5d error maps (nearest NN ratio)", ""},
           WHVS_FIELD(map_ratio))
      .Add({"centre_fraction", "--centre-fraction",
            "non-overlap: the centre area is this fraction of the region (width and height)", ""},
           WHVS_FIELD(centre_fraction))
      .Add({"keep_work", "--keep-work", "keep the rendered and painted image sequences (OUT/work)", ""},
           WHVS_FIELD(keep_work))
      .Add({"threads", "--threads", "threads (0 = all cores)", "", /*recorded=*/false}, WHVS_FIELD(threads))
      .Add({"quiet", "--quiet,-q", "no progress output", "", /*recorded=*/false}, WHVS_FIELD(quiet))
      // No flag: the records.
      .Add({"goal_max_ratio", "", "the goal: NN below SV up to this ratio", ""}, WHVS_FIELD(goal_max_ratio));
  return t;
}

}  // namespace

const OptionTable<OcclusionStudyOptions>& OcclusionStudyOptionTable() {
  static const OptionTable<OcclusionStudyOptions> table = MakeOcclusionStudyOptionTable();
  return table;
}

}  // namespace whvs
