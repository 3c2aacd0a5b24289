#!/usr/bin/env python3
"""The docs/results.md table "The automatic sea mask": on synthetic scenes that see rocks, land,
a pier or a ship's hull and railing and the horizon (`whvs synth --preset shore|ship|pier`), the
sea mask of `whvs reconstruct` against the exact one (gt/sea/): precision, recall and IoU of
"sea" over the judged pixels, for the default (all cues) and for each cue left out; the eta error
on the sea against a run given the true mask (the pixels that see the sea in every frame, as
--mask0/--mask1, automatic mask off); and the grid that the default run chooses.

Usage: scripts/sea-mask-table.py BUILD_DIR OUT_DIR [SCENE:SEED ...]
       (default scenes shore:9001 ship:9001 pier:9001 shore:9002; FRAMES=6 FPS=4 in the environment;
       WHVS=1 adds WHVS-Net runs, automatic and true mask, with the same masks)
Writes OUT_DIR/SCENE_SEED/ (the renders and runs, reused when present) and OUT_DIR/table.json;
prints the Markdown table.
"""
import json
import os
import pathlib
import subprocess
import sys

import numpy as np
from PIL import Image

# The runs of a scene: name -> (extra reconstruct options, python-only options).
RUNS = {
    "auto": ([], {}),
    "range only": (["--no-auto-mask"], {}),
    "no motion cue": ([], {"still_zncc": 1.0}),
    "no off-sea cue": ([], {"off_sea_block_sigmas": 1e9}),
}


def run(cmd):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{' '.join(map(str, cmd))}: {r.stderr.strip()}")
    return r.stdout


def true_masks(synth, out):
    """The pixels that see the sea in every frame (gt/sea/camK), as mask images."""
    paths = []
    for c in (0, 1):
        frames = sorted((synth / "gt" / "sea" / f"cam{c}").glob("*.png"))
        sea = np.logical_and.reduce([np.asarray(Image.open(p)) > 0 for p in frames])
        path = out / f"true_mask_cam{c}.png"
        Image.fromarray((sea * 255).astype(np.uint8)).save(path)
        paths.append(path)
    return paths


def reconstruct(whvs_mod, synth, out, cli, kw, grid_like=True):
    if (out / "summary.json").exists():
        return
    options = {"write_masks": True, "overwrite": True}
    if grid_like:
        options["grid_like"] = str(synth / "gt" / "eta.nc")
    for flag in cli:
        if flag == "--no-auto-mask":
            options["auto_mask"] = False
        elif flag.startswith("--mask"):
            key, value = flag[2:].split("=", 1)
            options[key] = value
    options.update(kw)
    whvs_mod.reconstruct(str(synth), str(out), **options)


def evaluate(whvs_bin, run_dir, synth):
    run([whvs_bin, "eval", run_dir, "--truth", synth])
    return json.load(open(run_dir / "eval.json"))


def scene_rows(whvs_bin, whvs_mod, out_dir, scene, seed, frames, fps):
    d = out_dir / f"{scene}_{seed}"
    d.mkdir(parents=True, exist_ok=True)
    synth = d / "synth"
    if not (synth / "scene.json").exists():
        run([whvs_bin, "synth", "--preset", scene, "--seed", seed, "--frames", frames, "--fps", fps, "--out", synth,
             "--overwrite", "--no-velocity"])
    m0, m1 = true_masks(synth, d)
    row = {"scene": scene, "seed": seed, "frames": frames, "fps": fps}
    for name, (cli, kw) in RUNS.items():
        rd = d / name.replace(" ", "_")
        reconstruct(whvs_mod, synth, rd, cli, kw)
        e = evaluate(whvs_bin, rd, synth)
        row[name] = {"precision": e["sea_mask"]["precision"], "recall": e["sea_mask"]["recall"],
                     "iou": e["sea_mask"]["iou"], "eta_rmse_m": e["eta"]["rmse_plane_removed_m"],
                     "sea_mask": json.load(open(rd / "summary.json"))["sea_mask"]}
    true_dir = d / "true_mask"
    reconstruct(whvs_mod, synth, true_dir, ["--no-auto-mask", f"--mask0={m0}", f"--mask1={m1}"], {})
    row["true mask"] = {"eta_rmse_m": evaluate(whvs_bin, true_dir, synth)["eta"]["rmse_plane_removed_m"]}
    if os.environ.get("WHVS") == "1":
        for name, cli in (("whvs auto", []), ("whvs true mask", ["--no-auto-mask", f"--mask0={m0}", f"--mask1={m1}"])):
            rd = d / name.replace(" ", "_")
            reconstruct(whvs_mod, synth, rd, cli, {"method": "whvs"})
            e = evaluate(whvs_bin, rd, synth)
            row[name] = {"eta_rmse_m": e["eta"]["rmse_plane_removed_m"],
                         "iou": e["sea_mask"]["iou"] if name == "whvs auto" else None}
    grid_dir = d / "default_grid"
    reconstruct(whvs_mod, synth, grid_dir, [], {}, grid_like=False)
    s = json.load(open(grid_dir / "summary.json"))
    g = s["grid"]
    row["grid"] = {"x": [g["x0"], g["x0"] + (g["nx"] - 1) * g["dx"]], "y": [g["y0"], g["y0"] + (g["ny"] - 1) * g["dx"]],
                   "valid": float(np.mean([f["valid_grid_fraction"] for f in s["frames"]])), "chosen": g["chosen"],
                   "eta_std": float(np.mean([f["eta_std"] for f in s["frames"]])),
                   "truth_hm0_over_4": json.load(open(synth / "gt" / "spectrum.json"))["realized_hm0_m"] / 4}
    return row


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    build, out_dir = pathlib.Path(sys.argv[1]).resolve(), pathlib.Path(sys.argv[2]).resolve()
    scenes = [a.split(":") for a in sys.argv[3:]] or [["shore", "9001"], ["ship", "9001"], ["pier", "9001"],
                                                      ["shore", "9002"]]
    frames, fps = os.environ.get("FRAMES", "6"), os.environ.get("FPS", "4")
    whvs_bin = build / "apps" / "whvs" / "whvs"
    sys.path.insert(0, str(build / "python"))
    import whvs

    rows = [scene_rows(whvs_bin, whvs, out_dir, sc, seed, frames, fps) for sc, seed in scenes]
    json.dump(rows, open(out_dir / "table.json", "w"), indent=1)
    print("| scene | run | precision | recall | IoU | removed: range / still / off-sea | η RMSE (m) | vs true mask |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        ref = r["true mask"]["eta_rmse_m"]
        for name in RUNS:
            x, m = r[name], r[name]["sea_mask"]
            print(f"| {r['scene']} {r['seed']} | {name} | {x['precision']:.3f} | {x['recall']:.3f} | {x['iou']:.3f} | "
                  f"{100 * m['range']:.1f}% / {100 * m['still']:.1f}% / {100 * m['off_sea']:.1f}% | "
                  f"{x['eta_rmse_m']:.4f} | {x['eta_rmse_m'] / ref:.3f} |")
        print(f"| {r['scene']} {r['seed']} | true mask | | | | | {ref:.4f} | 1 |")
        if "whvs auto" in r:
            w, wt = r["whvs auto"]["eta_rmse_m"], r["whvs true mask"]["eta_rmse_m"]
            print(f"| {r['scene']} {r['seed']} | WHVS-Net auto | | | {r['whvs auto']['iou']:.3f} | | {w:.4f} | "
                  f"{w / wt:.3f} (of WHVS-Net's true-mask {wt:.4f}) |")
    print()
    print("| scene | default grid X (m) | Y (m) | valid cells | std(η) | truth Hm0 / 4 |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        g = r["grid"]
        print(f"| {r['scene']} {r['seed']} | {g['x'][0]:.1f} .. {g['x'][1]:.1f} | {g['y'][0]:.1f} .. {g['y'][1]:.1f} | "
              f"{100 * g['valid']:.0f}% | {g['eta_std']:.3f} | {g['truth_hm0_over_4']:.3f} |")


if __name__ == "__main__":
    main()
