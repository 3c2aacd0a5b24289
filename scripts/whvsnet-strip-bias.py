#!/usr/bin/env python3
"""WHVS-Net's disparity bias per band of rows, against the exact disparities.

What docs/whvsnet.md's "key prior" paragraph quotes. Held-out A1 cases rendered by `whvs study
occlusion --keep-work` (3 frames at 1 Hz, only the clean and the non-overlap conditions) and
reconstructed again with `whvs reconstruct --method whvs --write-disparity`:

  clean:  seeds 9001 and 9002, the clean images, frames 0 and 1 (seed 9002's frame 1 has a smooth
          near field at the bottom of the region, where a soft-argmax over flat matching drifts);
  prior:  seed 9001, the non-overlap images (both views cropped to the region) with the study's
          known-mask options (--mask --mask1 --mask-fill --mask-cross-fill --mask-drop-margin 8),
          frame 0: the default against `--no-mask-key-prior`.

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
        ("clean", "seed 9002 clean", clean9002, [], 1),
        ("clean", "seed 9001 clean", clean9001, [], 0),
        ("prior", "seed 9001 non-overlap, key prior (default)", nov9001, masks, 0),
        ("prior", "seed 9001 non-overlap, --no-mask-key-prior", nov9001, masks + ["--no-mask-key-prior"], 0),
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
