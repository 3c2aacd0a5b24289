#!/usr/bin/env python3
"""WHVS-Net's disparity bias per band of rows, against the exact disparities.

What README's "candidate window" and "key prior" paragraphs quote. Two held-out A1 cases, each
rendered by `whvs study occlusion --keep-work` (3 frames at 1 Hz, only the clean and the
non-overlap conditions) and reconstructed again with `whvs reconstruct --method whvs
--write-disparity`, with and without the fix in question:

  window: seed 9002, the clean images, frame 1 (a smooth near field at the bottom of the
          region): the default against `--candidate-window 0`;
  prior:  seed 9001, the non-overlap images (both views cropped to the region) with the study's
          known-mask options (--mask --mask1 --mask-fill --mask-cross-fill --mask-drop-margin 8),
          frame 0, all with `--candidate-window 0` (the state the key prior was found in): the
          default against `--no-mask-key-prior`, and the clean images without masks.

Prints, per run, the mean signed error d - d_true and the mean |d - d_true| (px) over the
reconstruction region, and the signed error per 128-row band of the region (the network works
in 256-row strips), over the pixels where both have a value.

  /usr/bin/python3 scripts/whvsnet-strip-bias.py BUILD_DIR OUT [MODEL]
"""
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def read_pfm(path):
    with open(path, "rb") as f:
        assert f.readline().strip() == b"Pf", f"{path}: not a grey PFM"
        w, h = map(int, f.readline().split())
        scale = float(f.readline())
        a = np.frombuffer(f.read(), dtype="<f4" if scale < 0 else ">f4").reshape(h, w)
    return np.flipud(a)


def run(cmd):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"failed: {' '.join(map(str, cmd))}\n{r.stderr}")


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    whvs = Path(sys.argv[1]) / "apps" / "whvs" / "whvs"
    out = Path(sys.argv[2])
    model = sys.argv[3] if len(sys.argv) > 3 else str(ROOT / "models" / "whvsnet.pt")
    u0, v0, u1, v1 = 412, 389, 2044, 1669  # the paper's region of 2456 x 2058 (the study's default)
    cases = []
    for seed in (9001, 9002):
        study = out / f"study_{seed}"
        if not (study / "work" / "clean" / "gt" / "eta.nc").exists():
            run([whvs, "study", "occlusion", "--out", study, "--overwrite", "--model", model, "--preset", "A1",
                 "--seed", seed, "--frames", 3, "--fps", 1, "--ratios", 0, "--patterns", "localized",
                 "--keep-work", "--quiet"])
    clean9002 = out / "study_9002" / "work" / "clean"
    clean9001 = out / "study_9001" / "work" / "clean"
    nov9001 = out / "study_9001" / "work" / "non-overlap"
    masks = ["--mask", nov9001 / "sea_mask_cam0.png", "--mask1", nov9001 / "sea_mask_cam1.png", "--mask-fill",
             "--mask-cross-fill", "--mask-drop-margin", 8]
    cases = [
        ("window", "seed 9002 clean, candidate window (default)", clean9002, [], 1),
        ("window", "seed 9002 clean, --candidate-window 0", clean9002, ["--candidate-window", 0], 1),
        ("prior", "seed 9001 non-overlap, key prior (default)", nov9001, masks + ["--candidate-window", 0], 0),
        ("prior", "seed 9001 non-overlap, --no-mask-key-prior", nov9001,
         masks + ["--candidate-window", 0, "--no-mask-key-prior"], 0),
        ("prior", "seed 9001 clean images, no masks", clean9001, ["--candidate-window", 0], 0),
    ]
    for k, (group, label, data, flags, frame) in enumerate(cases):
        rec = out / f"run_{k}"
        run([whvs, "reconstruct", data, "--out", rec, "--overwrite", "--method", "whvs", "--model", model,
             "--write-disparity", "--grid-like", data.parent / "clean" / "gt" / "eta.nc", "--fps", 1, "--quiet"]
            + flags)
        gt = read_pfm(data.parent / "clean" / "gt" / "disparity" / f"{frame:06d}.pfm")
        d = read_pfm(rec / "disparity" / f"{frame:06d}.pfm")
        a, b = d[v0:v1, u0:u1], gt[v0:v1, u0:u1]
        ok = np.isfinite(a) & np.isfinite(b) & (b > 0)
        e = np.where(ok, a - b, np.nan)
        bands = []
        for r in range(0, v1 - v0, 128):
            x = e[r:r + 128]
            bands.append(f"{np.nanmean(x):+.2f}" if np.isfinite(x).any() else "-")
        print(f"{label} (frame {frame}): bias {np.nanmean(e):+.3f} px, EPE {np.nanmean(np.abs(e)):.3f} px over "
              f"{ok.mean():.0%} of the region; bias per 128-row band from v = {v0}: {' '.join(bands)}")


if __name__ == "__main__":
    main()
