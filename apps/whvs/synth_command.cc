#include <cstdio>

#include "commands.h"
#include "whvs/core/logging.h"

namespace whvs::cli {

void setup_synth(CLI::App& app, SynthCommand& c) {
  std::string presets;
  for (const auto& n : ScenePresetNames()) presets += (presets.empty() ? "" : ", ") + n;
  app.add_option("--preset", c.preset, "scene preset (" + presets + "); A1-B3 are the paper's Table 1")
      ->capture_default_str();
  app.add_option("--scene", c.scene_file, "scene file (JSON) applied on top of the preset");
  app.add_option("--frames,-n", c.options.frames, "number of stereo pairs")->capture_default_str();
  app.add_option("--fps", c.options.fps, "frames per second")->capture_default_str();
  app.add_option("--t0", c.options.t0, "time of the first frame, s")->capture_default_str();
  app.add_option("--out,-o", c.options.out, "output folder (must not exist)")->required();
  app.add_flag("--overwrite", c.options.overwrite, "replace an existing output folder");
  app.add_option("--hs", c.hs, "override: significant wave height, m");
  app.add_option("--tp", c.tp, "override: peak period, s");
  app.add_option("--fp", c.fp, "override: peak frequency, Hz");
  app.add_option("--baseline", c.baseline, "override: stereo baseline, m");
  app.add_option("--seed", c.seed, "override: random phases seed");
  app.add_option("--occlusion", c.occlusion, "override: occlusion pattern (none, localized, distributed)");
  app.add_option("--occlusion-ratio", c.occlusion_ratio, "override: occluded fraction of the region, 0..0.9");
  app.add_flag("!--no-images", c.options.images,
               "ground-truth surface only (gt/eta.nc, velocity.nc, spectrum.json): no rendering, fast");
  app.add_flag("!--no-rectified", c.options.rectified, "do not write the rectified pair");
  app.add_flag("!--no-ground-truth", c.options.ground_truth, "do not write ground truth");
  app.add_flag("!--no-velocity", c.options.velocity, "do not write velocity.nc");
  app.add_flag("!--no-preview", c.options.preview, "do not write preview images");
  app.add_option("--threads", c.options.threads, "worker threads (0 = all cores)")->capture_default_str();
  app.add_flag("--quiet,-q", c.quiet, "no progress output");
}

int run_synth(SynthCommand& c) {
  if (c.quiet) SetLogLevel(LogLevel::kWarning);
  Scene scene = ScenePreset(c.preset);
  if (!c.scene_file.empty()) scene = ReadScene(c.scene_file, scene);
  if (c.hs >= 0) scene.sea.spectrum.hs = c.hs;
  if (c.tp >= 0) scene.sea.spectrum.tp = c.tp;
  if (c.fp >= 0) {
    WHVS_CHECK(c.fp > 0, "--fp: must be > 0 Hz");
    scene.sea.spectrum.tp = 1.0 / c.fp;
  }
  if (c.baseline >= 0) scene.rig.baseline = c.baseline;
  if (c.seed >= 0) scene.sea.seed = uint64_t(c.seed);
  if (!c.occlusion.empty()) scene.occlusion.pattern = c.occlusion;
  if (c.occlusion_ratio >= 0) scene.occlusion.ratio = c.occlusion_ratio;
  scene.Check();
  c.options.scene = scene;
  const SynthSummary s = RunSynth(c.options);
  std::printf("whvs synth: scene '%s' (Hs %.2f m, Tp %.2f s, baseline %.3f m) -> %s\n%s", scene.name.c_str(),
              scene.sea.spectrum.hs, scene.sea.spectrum.tp, scene.rig.baseline, c.options.out.c_str(),
              s.Format().c_str());
  return 0;
}

}  // namespace whvs::cli
