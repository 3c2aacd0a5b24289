#include <cstdio>

#include "commands.h"
#include "option_cli.h"
#include "whvs/core/logging.h"
#include "whvs/core/parallel.h"
#include "whvs/pipeline/synth_options.h"

namespace whvs::cli {

void setup_synth(CLI::App& app, SynthCommand& c) {
  std::string presets;
  for (const auto& n : ScenePresetNames()) presets += (presets.empty() ? "" : ", ") + n;
  app.add_option("--preset", c.preset, "scene preset (" + presets + "); A1-B3 are the paper's Table 1")
      ->capture_default_str();
  app.add_option("--scene", c.scene_file, "scene file (JSON) applied on top of the preset");
  AddOptions(app, SynthOptionTable(), c.options);
  app.get_option("--out")->required();
  // The scene overrides: optional values (not given: the scene's own), which the table cannot hold.
  app.add_option("--hs", c.hs, "override: significant wave height, m, [0.0001, 30]");
  app.add_option("--tp", c.tp, "override: peak period, s, > 0 (or --fp)");
  app.add_option("--fp", c.fp, "override: peak frequency, Hz, > 0 (or --tp)");
  app.add_option("--baseline", c.baseline, "override: stereo baseline, m, [0.05, 100]");
  app.add_option("--seed", c.seed, "override: random phases seed, >= 0");
  app.add_option("--image-scale", c.image_scale,
                 "override: image resolution x this factor, (0, 4] (focal length, principal point and region alike: "
                 "the same view at fewer or more pixels)");
  app.add_option("--occlusion", c.occlusion, "override: occlusion pattern (none, localized, distributed)");
  app.add_option("--occlusion-ratio", c.occlusion_ratio,
                 "override: occluded fraction of the region, [0, 0.9] (needs a localized or distributed pattern)");
  app.add_flag("--quiet,-q", c.quiet, "no progress output");
}

int run_synth(SynthCommand& c) {
  if (c.quiet) SetLogLevel(LogLevel::kWarning);
  // The overrides first, each against its own range, so that the message names the flag.
  if (c.hs) CheckValue("--hs", *c.hs, *c.hs >= 1e-4 && *c.hs <= 30, "a finite height in [0.0001, 30] m");
  if (c.tp) CheckValue("--tp", *c.tp, *c.tp > 0, "a finite period > 0 s");
  if (c.fp) CheckValue("--fp", *c.fp, *c.fp > 0, "a finite frequency > 0 Hz");
  WHVS_CHECK(!(c.tp && c.fp), "--fp: give --tp or --fp, not both (Tp = 1 / fp)");
  if (c.baseline)
    CheckValue("--baseline", *c.baseline, *c.baseline >= 0.05 && *c.baseline <= 100, "a finite length in [0.05, 100] m");
  if (c.seed) WHVS_CHECK(*c.seed >= 0, "--seed: must be >= 0, got ", *c.seed);
  if (c.occlusion)
    WHVS_CHECK(*c.occlusion == "none" || *c.occlusion == "localized" || *c.occlusion == "distributed",
               "--occlusion: expected none, localized or distributed, got '", *c.occlusion, "'");
  if (c.occlusion_ratio)
    CheckValue("--occlusion-ratio", *c.occlusion_ratio, *c.occlusion_ratio >= 0 && *c.occlusion_ratio <= 0.9,
               "a finite fraction in [0, 0.9] (0.15 = 15%)");

  Scene scene = ScenePreset(c.preset);
  if (!c.scene_file.empty()) scene = ReadScene(c.scene_file, scene);
  if (c.hs) scene.sea.spectrum.hs = *c.hs;
  if (c.tp) scene.sea.spectrum.tp = *c.tp;
  if (c.fp) scene.sea.spectrum.tp = 1.0 / *c.fp;
  if (c.baseline) scene.rig.baseline = *c.baseline;
  if (c.seed) scene.sea.seed = uint64_t(*c.seed);
  if (c.occlusion) scene.occlusion.pattern = *c.occlusion;
  if (c.occlusion_ratio) {
    WHVS_CHECK(scene.occlusion.pattern != "none" || *c.occlusion_ratio == 0,
               "--occlusion-ratio: the scene has no occlusions (pattern none), so a ratio would do nothing; give "
               "--occlusion localized or distributed too");
    scene.occlusion.ratio = *c.occlusion_ratio;
  }
  if (c.image_scale) {  // ScaleImageResolution checks the factor and the resulting sizes
    try {
      scene = ScaleImageResolution(scene, *c.image_scale);
    } catch (const Error& e) {
      WHVS_THROW("--image-scale: ", e.what());
    }
  }
  scene.Check();
  c.options.scene = scene;
  ProcessGroup& group = ProcessGroup::World();
  return RunOnEveryRank(group, [&] {
    const SynthSummary s = RunSynth(c.options);
    if (group.rank() == 0)
      std::printf("whvs synth: scene '%s' (Hs %.2f m, Tp %.2f s, baseline %.3f m) -> %s%s\n%s", scene.name.c_str(),
                  scene.sea.spectrum.hs, scene.sea.spectrum.tp, scene.rig.baseline, c.options.out.c_str(),
                  MpiRanksNote(group).c_str(), s.Format().c_str());
  });
}

}  // namespace whvs::cli
