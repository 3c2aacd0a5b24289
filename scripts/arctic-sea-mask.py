#!/usr/bin/env python3
"""The docs/results.md tables of the arctic ship sequence: the run with the hand-drawn ship masks
of data/arctic (defaults: the automatic sea mask on as well), the same without the automatic mask
(--no-auto-mask), and the run without any hand-drawn mask (the automatic mask alone). Prints the
masked run's per-frame table, and for the automatic run the IoU of its sea mask with the
hand-drawn one over the pixels it judges (the region inside the view and the resolved range) and
std(eta) against both masked runs.

Usage: scripts/arctic-sea-mask.py BUILD_DIR OUT_DIR   (../shared/data/arctic beside the checkout)
"""
import json
import math
import pathlib
import subprocess
import sys

import numpy as np
from PIL import Image

ROOT = pathlib.Path(__file__).resolve().parents[1]
ARCTIC = ROOT.parent / "shared" / "data" / "arctic"
HAND = ["--mask0", ROOT / "data/arctic/mask_cam0.png", "--mask1", ROOT / "data/arctic/mask_cam1.png"]


def reconstruct(whvs_bin, out, *extra):
    if not (out / "summary.json").exists():
        cmd = [whvs_bin, "reconstruct", ARCTIC, "--out", out, "--plane", "frame", "--fps", "2", "--quiet", "--overwrite",
               "--write-masks", *extra]
        r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
        if r.returncode != 0:
            sys.exit(f"{out}: {r.stderr.strip()}")
    return json.load(open(out / "summary.json"))


def angle_deg(n, m):
    return math.degrees(math.acos(max(-1.0, min(1.0, float(np.dot(n, m))))))


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    whvs_bin = pathlib.Path(sys.argv[1]).resolve() / "apps" / "whvs" / "whvs"
    out = pathlib.Path(sys.argv[2]).resolve()
    out.mkdir(parents=True, exist_ok=True)
    masked = reconstruct(whvs_bin, out / "masked", *HAND)
    hand_only = reconstruct(whvs_bin, out / "masked_no_auto", *HAND, "--no-auto-mask")
    auto = reconstruct(whvs_bin, out / "auto")

    n = np.array([f["plane"][:3] for f in masked["frames"]])
    mean = n.mean(axis=0) / np.linalg.norm(n.mean(axis=0))
    print("| frame | plane normal (cam0 frame) | from the mean | sea points | off-plane dropped | valid cells | std(η) |")
    print("|---|---|---|---|---|---|---|")
    for f, nf in zip(masked["frames"], n):
        print(f"| {f['index']} | ({nf[0]:+.5f}, {nf[1]:+.5f}, {nf[2]:+.5f}) | {angle_deg(nf, mean):.2f}° | "
              f"{f['points']:,} | {f['off_plane_points']:,} | {100 * f['valid_grid_fraction']:.1f}% | {f['eta_std']:.4f} |")
    print()
    (ref,) = [d.name for d in (out / "auto" / "masks").iterdir()]
    hand = np.asarray(Image.open(ROOT / "data/arctic" / f"mask_{ref}.png").convert("L")) > 0
    std = {k: np.array([f["eta_std"] for f in s["frames"]]) for k, s in
           (("masked", masked), ("hand only", hand_only), ("auto", auto))}
    print(f"| frame | IoU of the automatic sea mask with data/arctic/mask_{ref}.png | precision | recall | "
          "std(η) automatic | hand masks (defaults) | hand masks, --no-auto-mask |")
    print("|---|---|---|---|---|---|---|")
    for k in range(len(auto["frames"])):
        m = np.asarray(Image.open(out / "auto" / "masks" / ref / f"{k:06d}.png"))
        judged, sea = m != 128, m == 255
        tp = (sea & hand & judged).sum()
        print(f"| {k} | {tp / ((sea | hand) & judged).sum():.3f} | {tp / (sea & judged).sum():.3f} | "
              f"{tp / (hand & judged).sum():.3f} | {std['auto'][k]:.4f} | {std['masked'][k]:.4f} | "
              f"{std['hand only'][k]:.4f} |")
    a, m, h = std["auto"].mean(), std["masked"].mean(), std["hand only"].mean()
    print(f"| mean | | | | {a:.4f} | {m:.4f} ({100 * (a / m - 1):+.1f}%) | {h:.4f} ({100 * (a / h - 1):+.1f}%) |")
    for name, s in (("masked", masked), ("hand only", hand_only), ("auto", auto)):
        print(f"{name}: sea_mask {json.dumps({k: round(v, 4) for k, v in s['sea_mask'].items()})}, "
              f"grid {s['grid']['nx']} x {s['grid']['ny']} at {s['grid']['dx']}")


if __name__ == "__main__":
    main()
