#include "whvs/pipeline/synth_options.h"

namespace whvs {

namespace {

OptionTable<SynthOptions> MakeSynthOptionTable() {
  OptionTable<SynthOptions> t;
  t.Add({"frames", "--frames,-n", "number of stereo pairs", ""}, WHVS_FIELD(frames))
      .Add({"fps", "--fps", "frames per second, (0, 1000]", ""}, WHVS_FIELD(fps))
      .Add({"t0", "--t0", "time of the first frame, s", ""}, WHVS_FIELD(t0))
      .Add({"out", "--out,-o", "output folder (must not exist)", "", /*recorded=*/false}, WHVS_FIELD(out))
      .Add({"overwrite", "--overwrite",
            "replace an existing output folder (and discard an interrupted run of other options)", "",
            /*recorded=*/false},
           WHVS_FIELD(overwrite))
      .Add({"images", "!--no-images",
            "ground-truth surface only (gt/eta.nc, velocity.nc, spectrum.json): no rendering, fast", ""},
           WHVS_FIELD(images))
      .Add({"rectified", "!--no-rectified", "do not write the rectified pair", ""}, WHVS_FIELD(rectified))
      .Add({"ground_truth", "!--no-ground-truth", "do not write ground truth", ""}, WHVS_FIELD(ground_truth))
      .Add({"velocity", "!--no-velocity", "do not write velocity.nc", ""}, WHVS_FIELD(velocity))
      .Add({"truth_band", "--truth-band",
            "waves of the velocity truth: resolved (what the grid and frame rate resolve) or full", ""},
           WHVS_FIELD(truth_band))
      .Add({"preview", "!--no-preview", "do not write preview images", ""}, WHVS_FIELD(preview))
      .Add({"threads", "--threads", "worker threads (0 = all cores)", "", /*recorded=*/false}, WHVS_FIELD(threads))
      .Add({"stop_after_frames", "--stop-after-frames", "test hook: kill this process after N frames", "",
            /*recorded=*/false, /*hidden=*/true},
           WHVS_FIELD(stop_after_frames));
  return t;
}

}  // namespace

const OptionTable<SynthOptions>& SynthOptionTable() {
  static const OptionTable<SynthOptions> table = MakeSynthOptionTable();
  return table;
}

}  // namespace whvs
