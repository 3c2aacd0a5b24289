#!/usr/bin/env python3
"""Render the synthetic training (or validation) set of WHVS-Net with `whvs synth`.

Each run is one random scene (sea state, rig, light, sensor) drawn from the ranges below
with a seeded generator, rendered for a few frames far apart in time (different wave phases,
same statistics). The output is a folder of `whvs synth` runs (OUT/run_NNN/), each with its
scene.json, rectified pair, exact disparity and validity mask: what `whvs train --data`
reads. A run whose scene the renderer rejects (e.g. a camera under the crests) is redrawn.

The draws span what real rigs see (domain randomization):
  rigs     image 1600x1200 to 2456x2058, focal 1200-5000 px, baseline 0.3-5 m (log-uniform),
           height 6-40 m (log-uniform), pitch 10-70 deg, roll +-2 deg, lens distortion k1 -0.15..0.05,
           the two lenses' focal lengths and distortions differing by up to 1% / 10%; combinations
           whose sea-plane disparity at the image centre is below 12 px or above 30% of the width,
           or whose image top lies less than 2 deg below the horizon, are redrawn;
  looks    clear or uniform sky, sun glint from none to saturating (sun_radiance 0 or 20-5000),
           sun elevation 5-75 deg, clouds, water radiance and turbidity, whitecaps with steep seas,
           rain/spray speckle;
  sensors  defocus up to 1.5 px with a focus mismatch between the views in half the runs, motion
           blur, vignetting, exposure mismatch (cam1 gain 0.8-1.25), gamma 1.8-2.6, shot and read
           noise, 8- or 12-bit, JPEG (quality 88-98) and Bayer-demosaic artefacts;
  seas     Hs 0.2-2.5 m (log-uniform), fp 0.07-0.45 Hz, steepness Hs/Lp < 0.09, spreading, gamma.

Held out from training, by construction:
  - the paper's six sea states (Table 1 presets A1-B3): a draw within 12% in Hs AND 12% in
    fp of any of them is rejected, so the benchmark sea states are never seen;
  - the benchmark's seeds 9001, 9002 (scripts/reconstruct-table.sh): sea seeds here are
    drawn from [100000, 2^31) with the generator seeded by --seed;
  - the held-out family (--family heldout), a rig and a look no training draw has: 1920x1080
    action cameras with a wide-angle lens (focal 900-1150 px, barrel distortion k1 -0.30..-0.20),
    baseline 0.5-1.0 m, 3.5-6 m above the sea, pitched down 20-30 deg; an overcast sky over
    turbid water (turbidity 0.5-1), JPEG quality 70-85, mostly Bayer sensors.

  scripts/make-training-data.py --whvs build/apps/whvs/whvs --out runs/train-data \
      --runs 12 --frames 5 --seed 1         # training set (what models/ was trained on)
  scripts/make-training-data.py --whvs build/apps/whvs/whvs --out runs/val-data \
      --runs 2 --frames 2 --seed 2          # validation set (a different generator seed)
  scripts/make-training-data.py --whvs build/apps/whvs/whvs --out runs/heldout --family heldout \
      --runs 2 --frames 6 --fps 4 --keep-raw --seed 9    # held-out test sequences (whvs reconstruct, eval)

A manifest (OUT/manifest.json) records the command, seed and every scene. Runs already
complete in OUT are kept (the script can be restarted after an interruption).
"""
import argparse
import json
import math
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


# Image sizes of training rigs (cameras of 2-5 MP; the residual input makes the network's view of
# a rig independent of the image size, so larger sensors only cost rendering time).
TRAIN_SIZES = [(1920, 1080), (2048, 1536), (2456, 2058), (1600, 1200)]


def rig_fits(rig):
    """The sea-plane disparity at the image centre, f B sin(pitch) / H, between 12 px and 30% of
    the width (the views overlap and the sea is resolved), and the image's top edge at least 2 deg
    below the horizon (rays that graze the sea far away cost rendering time and carry
    disparities of a pixel or two)."""
    d = rig["focal_px"] * rig["baseline"] * math.sin(math.radians(rig["pitch_deg"])) / rig["height_above_sea"]
    top = rig["pitch_deg"] - math.degrees(math.atan(0.5 * rig["height"] / rig["focal_px"]))
    return 12 <= d <= 0.3 * rig["width"] and top >= 2.0


def draw_rig(rng, family):
    while True:
        if family == "heldout":
            # Action-camera shore rig: 1920x1080, wide angle with strong barrel distortion, low.
            w, h = 1920, 1080
            rig = {"width": w, "height": h, "focal_px": round(rng.uniform(900, 1150), 1),
                   "baseline": round(rng.uniform(0.5, 1.0), 4),
                   "height_above_sea": round(rng.uniform(3.5, 6.0), 3),
                   "pitch_deg": round(rng.uniform(20.0, 30.0), 3)}
            k1 = rng.uniform(-0.30, -0.20)
        else:
            w, h = TRAIN_SIZES[rng.randrange(len(TRAIN_SIZES))]
            rig = {"width": w, "height": h, "focal_px": round(rng.uniform(1200, 5000), 1),
                   "baseline": round(math.exp(rng.uniform(math.log(0.3), math.log(5.0))), 4),
                   "height_above_sea": round(math.exp(rng.uniform(math.log(6.0), math.log(40.0))), 3),
                   "pitch_deg": round(rng.uniform(10.0, 70.0), 3)}
            k1 = rng.uniform(-0.15, 0.05)
        rig["roll_deg"] = round(rng.uniform(-2.0, 2.0), 3)
        rig["focal1_ratio"] = round(rng.uniform(0.99, 1.01), 5)
        k = [round(k1, 4), round(rng.uniform(-0.05, 0.1), 4), round(rng.uniform(-5e-4, 5e-4), 6),
             round(rng.uniform(-5e-4, 5e-4), 6), 0.0]
        rig["distortion0"] = k
        rig["distortion1"] = [round(x * rng.uniform(0.9, 1.1), 6) for x in k]
        if rig_fits(rig):
            return rig


def draw_sea(rng):
    """Young wind sea to swell, steep and breaking seas; never a Table 1 sea state."""
    while True:
        hs = math.exp(rng.uniform(math.log(0.2), math.log(2.5)))
        fp = rng.uniform(0.07, 0.45)
        steep = hs * fp ** 2 / 1.56  # Hs / L_p (deep water, L = g T^2 / 2 pi)
        if steep < 0.09 and not near_preset(hs, fp):
            break
    # whitecaps with steep seas
    foam = 0.0 if steep < 0.02 or rng.random() < 0.4 else rng.uniform(0.0, min(0.15, 2 * steep))
    sea = {"hs": round(hs, 4), "tp": round(1.0 / fp, 4), "gamma": round(rng.uniform(1.0, 5.0), 3),
           "mean_direction_deg": round(rng.uniform(-180, 180), 2),
           "spreading_s": round(rng.uniform(2, 40), 2),
           "roughness_b": round(rng.uniform(0.0025, 0.008), 5),
           "seed": rng.randrange(100000, 2**31)}
    return sea, foam


def draw_look(rng, family, foam):
    if family == "heldout":
        sky = "overcast"
    else:
        sky = "clear" if rng.random() < 0.75 else "uniform"
    glint = 0.0 if rng.random() < 0.15 else math.exp(rng.uniform(math.log(20), math.log(5000)))
    light = {"sky": sky,
             "sun_elevation_deg": round(rng.uniform(5, 75), 2),
             "sun_azimuth_deg": round(rng.uniform(0, 360), 2),
             "sun_radiance": round(glint, 2),
             "cloud_cover": round(rng.uniform(0.0, 1.0), 3),
             "sky_zenith": round(rng.uniform(0.25, 0.8), 3),
             "water_radiance": round(rng.uniform(0.02, 0.12), 4),
             "turbidity": round(rng.uniform(0.5, 1.0) if family == "heldout" else rng.uniform(0.0, 0.6), 3),
             "spray_density": round(0.0 if rng.random() < 0.7 else rng.uniform(0.0, 0.01), 5),
             "foam_coverage": round(foam, 4),
             "seed": rng.randrange(1, 2**31)}
    return light


def draw_sensor(rng, family):
    d0 = 0.0 if rng.random() < 0.4 else rng.uniform(0.0, 1.5)
    d1 = d0 if rng.random() < 0.5 else rng.uniform(0.0, 1.5)
    jpeg = 0
    if family == "heldout":
        jpeg = rng.randrange(70, 86)
    elif rng.random() < 0.3:
        jpeg = rng.randrange(88, 99)
    bits = 8 if jpeg or rng.random() < 0.7 else 12
    wb = [[round(rng.uniform(1.3, 2.2), 3), round(rng.uniform(1.2, 2.0), 3)] for _ in range(2)]
    return {"target_dn": round(rng.uniform(50, 150), 1),
            "read_noise_dn": round(rng.uniform(0.3, 4.0), 2),
            "full_well": round(rng.uniform(4000, 25000)),
            "vignetting": round(rng.uniform(0.0, 0.6), 3),
            "gamma": round(rng.uniform(1.8, 2.6), 3),
            "gain1": round(math.exp(rng.uniform(math.log(0.8), math.log(1.25))), 4),
            "defocus_px": [round(d0, 3), round(d1, 3)],
            "motion_blur_px": round(0.0 if rng.random() < 0.6 else rng.uniform(0.0, 3.0), 3),
            "motion_blur_deg": round(rng.uniform(0, 180), 2),
            "bits": bits, "jpeg_quality": jpeg,
            "bayer": rng.random() < (0.8 if family == "heldout" else 0.4), "white_balance": wb,
            "seed": rng.randrange(1, 2**31)}


def region_of(rig):
    """The region (auto exposure; the truth grid of test sequences): the central part of the
    image, below the horizon (v = h / 2 - f tan(pitch)) by at least 8% of the height."""
    w, h = rig["width"], rig["height"]
    horizon = h / 2 - rig["focal_px"] * math.tan(math.radians(rig["pitch_deg"]))
    v0 = int(max(h // 4, horizon + 0.08 * h))
    return {"u0": w // 6, "u1": w - w // 6, "v0": min(v0, h // 2), "v1": h - h // 10}


def draw_scene(rng, family="train"):
    rig = draw_rig(rng, family)
    sea, foam = draw_sea(rng)
    scene = {"sea": sea, "rig": rig, "light": draw_look(rng, family, foam), "sensor": draw_sensor(rng, family),
             "region": region_of(rig)}
    if family == "train":  # training reads disparities only: a small truth grid keeps the render cheap
        scene["grid"] = {"dx": 1.0, "x_min": 0.0, "x_max": 4.0, "y_min": -2.0, "y_max": 2.0}
    return scene


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--whvs", required=True, help="the whvs binary")
    ap.add_argument("--out", required=True)
    ap.add_argument("--runs", type=int, default=12)
    ap.add_argument("--frames", type=int, default=5, help="frames per run")
    ap.add_argument("--dt", type=float, default=5.0, help="seconds between the frames of a run")
    ap.add_argument("--fps", type=float, default=0, help="frame rate (default: 1 / --dt)")
    ap.add_argument("--family", choices=["train", "heldout"], default="train",
                    help="the training draws, or the held-out rig and look family (see above)")
    ap.add_argument("--keep-raw", action="store_true",
                    help="keep the raw camera images (for whvs reconstruct and eval of test sequences)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=0)
    a = ap.parse_args()
    if not os.access(a.whvs, os.X_OK):
        sys.exit(f"make-training-data: error: --whvs {a.whvs}: not an executable")
    os.makedirs(a.out, exist_ok=True)
    manifest = {"command": sys.argv, "seed": a.seed, "family": a.family, "runs": []}
    for i in range(a.runs):
        run = os.path.join(a.out, f"run_{i:03d}")
        rng = random.Random(a.seed * 1000003 + i)  # one generator per run: a restart redraws the same
        for attempt in range(20):
            scene = draw_scene(rng, a.family)
            if os.path.exists(os.path.join(run, "scene.json")):
                break
            scene_file = run + ".scene.json"
            with open(scene_file, "w") as f:
                json.dump(scene, f, indent=1)
            cmd = [a.whvs, "synth", "--scene", scene_file, "--frames", str(a.frames), "--fps", str(a.fps if a.fps > 0 else 1.0 / a.dt),
                   "--out", run, "--overwrite", "--no-velocity", "--no-preview", "--quiet",
                   "--threads", str(a.threads)]
            r = subprocess.run(cmd, capture_output=True, text=True)
            os.remove(scene_file)
            if r.returncode == 0:
                # Only what training reads is kept (raw images are not needed).
                for d in ("cam0", "cam1") if not a.keep_raw else ():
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
