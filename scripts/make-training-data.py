#!/usr/bin/env python3
"""Render the synthetic training (or validation) set of WHVS-Net with `whvs synth`.

Each run is one random scene (sea state, rig, light, sensor) drawn from the ranges below
with a seeded generator, rendered for a few frames far apart in time (different wave phases,
same statistics). The output is a folder of `whvs synth` runs (OUT/run_NNN/), each with its
scene.json, rectified pair, exact disparity and validity mask: what `whvs train --data`
reads. A run whose scene the renderer rejects (e.g. a camera under the crests) is redrawn.

Held out from training, by construction:
  - the paper's six sea states (Table 1 presets A1-B3): a draw within 12% in Hs AND 12% in
    fp of any of them is rejected, so the benchmark sea states are never seen;
  - the benchmark's seeds 9001, 9002 (scripts/reconstruct-table.sh): sea seeds here are
    drawn from [100000, 2^31) with the generator seeded by --seed.

  scripts/make-training-data.py --whvs build/apps/whvs/whvs --out runs/train-data \
      --runs 12 --frames 5 --seed 1         # training set (what models/ was trained on)
  scripts/make-training-data.py --whvs build/apps/whvs/whvs --out runs/val-data \
      --runs 2 --frames 2 --seed 2          # validation set (a different generator seed)

A manifest (OUT/manifest.json) records the command, seed and every scene. Runs already
complete in OUT are kept (the script can be restarted after an interruption).
"""
import argparse
import json
import os
import random
import shutil
import subprocess
import sys

# Table 1 of the paper: (Hs m, fp Hz); must match src/whvs/synth/scene.cc ScenePreset.
PRESETS = {"A1": (0.45, 0.35), "A2": (0.36, 0.38), "A3": (0.55, 0.27),
           "B1": (0.65, 0.19), "B2": (0.41, 0.24), "B3": (0.66, 0.23)}


def near_preset(hs, fp, tol=0.12):
    return any(abs(hs - h) / h < tol and abs(fp - f) / f < tol for h, f in PRESETS.values())


def draw_scene(rng):
    while True:
        hs = rng.uniform(0.2, 1.0)
        fp = rng.uniform(0.17, 0.42)
        if not near_preset(hs, fp):
            break
    foam = 0.0 if rng.random() < 0.6 else rng.uniform(0.0, 0.04)
    return {
        "sea": {"hs": round(hs, 4), "tp": round(1.0 / fp, 4), "gamma": round(rng.uniform(1.0, 5.0), 3),
                "mean_direction_deg": round(rng.uniform(-180, 180), 2),
                "spreading_s": round(rng.uniform(4, 30), 2),
                "roughness_b": round(rng.uniform(0.0025, 0.007), 5),
                "seed": rng.randrange(100000, 2**31)},
        "rig": {"baseline": round(rng.uniform(1.6, 2.4), 4),
                "height_above_sea": round(rng.uniform(9.5, 15.0), 3),
                "pitch_deg": round(rng.uniform(29.0, 40.0), 3),
                "roll_deg": round(rng.uniform(-1.0, 1.0), 3)},
        "light": {"sun_elevation_deg": round(rng.uniform(15, 70), 2),
                  "sun_azimuth_deg": round(rng.uniform(0, 360), 2),
                  "cloud_cover": round(rng.uniform(0.0, 1.0), 3),
                  "sky_zenith": round(rng.uniform(0.3, 0.6), 3),
                  "water_radiance": round(rng.uniform(0.03, 0.09), 4),
                  "foam_coverage": round(foam, 4),
                  "seed": rng.randrange(1, 2**31)},
        "sensor": {"target_dn": round(rng.uniform(60, 140), 1),
                   "read_noise_dn": round(rng.uniform(0.5, 3.0), 2),
                   "full_well": round(rng.uniform(6000, 20000)),
                   "vignetting": round(rng.uniform(0.1, 0.5), 3),
                   "seed": rng.randrange(1, 2**31)},
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--whvs", required=True, help="the whvs binary")
    ap.add_argument("--out", required=True)
    ap.add_argument("--runs", type=int, default=12)
    ap.add_argument("--frames", type=int, default=5, help="frames per run")
    ap.add_argument("--dt", type=float, default=5.0, help="seconds between the frames of a run")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=0)
    a = ap.parse_args()
    if not os.access(a.whvs, os.X_OK):
        sys.exit(f"make-training-data: error: --whvs {a.whvs}: not an executable")
    os.makedirs(a.out, exist_ok=True)
    manifest = {"command": sys.argv, "seed": a.seed, "runs": []}
    for i in range(a.runs):
        run = os.path.join(a.out, f"run_{i:03d}")
        rng = random.Random(a.seed * 1000003 + i)  # one generator per run: a restart redraws the same
        for attempt in range(20):
            scene = draw_scene(rng)
            if os.path.exists(os.path.join(run, "scene.json")):
                break
            scene_file = run + ".scene.json"
            with open(scene_file, "w") as f:
                json.dump(scene, f, indent=1)
            cmd = [a.whvs, "synth", "--scene", scene_file, "--frames", str(a.frames), "--fps", str(1.0 / a.dt),
                   "--out", run, "--overwrite", "--no-velocity", "--no-preview", "--quiet",
                   "--threads", str(a.threads)]
            r = subprocess.run(cmd, capture_output=True, text=True)
            os.remove(scene_file)
            if r.returncode == 0:
                # Only what training reads is kept (raw images are not needed).
                for d in ("cam0", "cam1"):
                    shutil.rmtree(os.path.join(run, d), ignore_errors=True)
                print(f"{run}: Hs {scene['sea']['hs']} m, Tp {scene['sea']['tp']} s, baseline "
                      f"{scene['rig']['baseline']} m, pitch {scene['rig']['pitch_deg']} deg", flush=True)
                break
            print(f"{run}: scene rejected ({r.stderr.strip().splitlines()[-1] if r.stderr else r.returncode}); redrawing",
                  flush=True)
        else:
            sys.exit(f"make-training-data: error: {run}: 20 scenes rejected in a row")
        manifest["runs"].append({"run": os.path.basename(run), "scene": scene})
    with open(os.path.join(a.out, "manifest.json.tmp"), "w") as f:
        json.dump(manifest, f, indent=1)
    os.replace(os.path.join(a.out, "manifest.json.tmp"), os.path.join(a.out, "manifest.json"))


if __name__ == "__main__":
    main()
