#include <cstdio>

#include "commands.h"
#include "whvs/core/logging.h"
#include "whvs/pipeline/occlusion_study.h"

namespace whvs::cli {

CLI::App* setup_study(CLI::App& study, StudyOcclusionCommand& c) {
  study.require_subcommand(1);
  CLI::App& app = *study.add_subcommand(
      "occlusion", "SV (SGBM) and NN (WHVS-Net) under localized / distributed occlusion and in the "
                   "non-overlapping field of view (paper Fig. 5), on a held-out synthetic sequence");
  auto& o = c.options;
  app.add_option("--out", o.out, "output folder (study.json, table.csv, figures, masks, runs)")->required();
  app.add_flag("--overwrite", o.overwrite, "replace an existing output folder");
  app.add_option("--model", o.model, "WHVS-Net weights (default: $WHVS_MODEL or models/whvsnet.pt)");
  app.add_flag("--no-nn", c.no_nn, "SV only (no WHVS-Net)");
  app.add_flag("--no-temporal", c.no_temporal, "NN without temporal fusion");
  app.add_option("--nn-mask", o.nn_mask,
                 "known: NN gets the occlusion masks, as SV does (masked pixels cross-filled / filled before the "
                 "network, the sea plane as their attention cue, no candidates there, their disparities dropped); "
                 "unknown: the painted images only")
      ->capture_default_str();
  app.add_option("--nn-mask-paint-radius", o.nn_mask_paint_radius,
                 "known: masked regions holding a disk of this radius (px) painted DN 235 (as trained) for NN "
                 "instead of filled (whvs reconstruct --mask-paint-radius; 0 = none)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--nn-mask-cross-fill,!--no-nn-mask-cross-fill", o.nn_mask_cross_fill,
               "known: masked pixels whose sea-plane match the other view sees show that view's pixel "
               "(whvs reconstruct --mask-cross-fill; default on)");
  app.add_option("--nn-mask-drop-margin", o.nn_mask_drop_margin,
                 "known: NN's disparities within this many px of a wide masked region dropped too "
                 "(whvs reconstruct --mask-drop-margin; 0 = none)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_flag("!--no-nn-mask-key-prior", o.nn_mask_key_prior,
               "known: masked pixels are no attention keys, rather than keys with the sea-plane disparity as cue "
               "(whvs reconstruct --no-mask-key-prior)");
  app.add_flag("--no-non-overlap", c.no_non_overlap, "skip the non-overlapping field-of-view case");
  app.add_option("--preset", o.preset, "Table 1 preset of sea state and rig (A1..B3)")->capture_default_str();
  app.add_option("--scene", o.scene_file, "scene JSON applied on top of the preset (as whvs synth --scene)");
  app.add_option("--seed", o.sea_seed, "sea seed (9001, 9002 are held out from training)")->capture_default_str();
  app.add_option("--scale", o.scale, "camera resolution factor, (0, 1]")->capture_default_str();
  app.add_option("--region-fraction", o.region_fraction,
                 "use the central part of the reconstruction region (fraction of width and height), (0, 1]")
      ->capture_default_str();
  app.add_option("--frames", o.frames, "stereo pairs of the sequence")->capture_default_str();
  app.add_option("--fps", o.fps, "frames per second")->capture_default_str();
  app.add_option("--patterns", o.patterns, "occlusion patterns (localized, distributed)")->delimiter(',')
      ->capture_default_str();
  app.add_option("--ratios", o.ratios, "occluded fractions of the region for SV (0.15 = 15%; 0 is always run)")
      ->delimiter(',')->capture_default_str();
  app.add_option("--nn-ratios", o.nn_ratios, "ratios for NN, a subset of --ratios (default: all of them)")->delimiter(',');
  app.add_option("--plane", o.plane,
                 "sea plane of every run: clean (the clean SV run's), fit (each its own), exact (the true one)")
      ->capture_default_str();
  app.add_option("--mask-seed", o.mask_seed, "seed of the occlusion masks")->capture_default_str();
  app.add_option("--fill-dn", o.fill_dn, "grey value painted into occluded pixels")->capture_default_str();
  app.add_option("--map-ratio", o.map_ratio, "ratio of the Fig. 5d error maps (nearest NN ratio)")->capture_default_str();
  app.add_option("--centre-fraction", o.centre_fraction,
                 "non-overlap: the centre area is this fraction of the region (width and height)")
      ->capture_default_str();
  app.add_flag("--keep-work", o.keep_work, "keep the rendered and painted image sequences (OUT/work)");
  app.add_option("--threads", o.threads, "threads (0 = all cores)")->capture_default_str();
  app.add_flag("--quiet,-q", o.quiet, "no progress output");
  RecordGivenOptions(app, c.given);
  return &app;
}

int run_study_occlusion(StudyOcclusionCommand& c) {
  auto& o = c.options;
  o.nn = !c.no_nn;
  o.nn_temporal = !c.no_temporal;
  o.non_overlap = !c.no_non_overlap;
  if (o.quiet) SetLogLevel(LogLevel::kWarning);
  WHVS_CHECK(o.sea_seed >= 0, "--seed: must be >= 0, got ", o.sea_seed);
  WHVS_CHECK(o.mask_seed >= 0, "--mask-seed: must be >= 0, got ", o.mask_seed);
  o.Check();  // the values first (each names its flag), then what the options given leave unused
  // Options that the others given make do nothing: values refused, --no-X flags warned of.
  const GivenOptions& given = c.given;
  for (const char* flag : {"--model", "--nn-mask", "--nn-ratios", "--nn-mask-paint-radius", "--nn-mask-drop-margin"})
    RefuseUnused(given, flag, !o.nn, "an option of the NN (WHVS-Net) runs, which --no-nn leaves out");
  for (const char* flag : {"--no-temporal", "--nn-mask-cross-fill", "--no-nn-mask-key-prior"})
    WarnUnused(given, flag, !o.nn, "--no-nn leaves out the NN (WHVS-Net) runs");
  const bool unknown = o.nn && o.nn_mask == "unknown";
  for (const char* flag : {"--nn-mask-paint-radius", "--nn-mask-drop-margin"})
    RefuseUnused(given, flag, unknown, "an option of --nn-mask known; with --nn-mask unknown NN gets no masks");
  for (const char* flag : {"--nn-mask-cross-fill", "--no-nn-mask-key-prior"})
    WarnUnused(given, flag, unknown, "with --nn-mask unknown NN gets no masks");
  RefuseUnused(given, "--centre-fraction", !o.non_overlap,
               "the centre of the non-overlapping field-of-view case, which --no-non-overlap skips");
  const nlohmann::json r = RunOcclusionStudy(o);
  std::printf("whvs study occlusion: %s (study.json, table.csv, fig5c_error_vs_ratio.png, fig5d_error_maps.png)\n%s",
              o.out.c_str(), FormatOcclusionStudy(r).c_str());
  return 0;
}

}  // namespace whvs::cli
