#!/usr/bin/env python3
"""Writes the WHVS-Net regression-guard crop (python/tests/data/whvsnet_guard/).

A 256x512 crop of a held-out validation frame (scripts/make-training-data.py --seed 2, never
used in training), cut as the training crops are (src/whvs/train/dataset.h): the right crop
starts `shift` px further left, shift = floor(min disparity of the crop) - 32, so the network
sees residual disparities d - shift. Writes left.png, right.png (8-bit), disparity.npy
(float16 residual d - shift, NaN where the ground truth is invalid) and crop.json.

Usage: scripts/make-whvsnet-guard-crop.py VAL_RUN FRAME V0 U0 OUT_DIR
  e.g. scripts/make-whvsnet-guard-crop.py /work/data-train/val/run_001 000000 900 700 python/tests/data/whvsnet_guard
Needs the whvs Python package (PYTHONPATH=build/python) for reading and writing the images.
"""
import json
import os
import sys

import numpy as np

import whvs


def main():
    run, frame, v0, u0, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
    h, w = 256, 512
    left = whvs.read_image(f"{run}/rectified/cam0/{frame}.png")
    right = whvs.read_image(f"{run}/rectified/cam1/{frame}.png")
    gt = whvs.read_pfm(f"{run}/gt/disparity/{frame}.pfm")
    g = gt[v0:v0 + h, u0:u0 + w]
    shift = int(np.floor(np.nanmin(g))) - 32
    if u0 - shift < 0:
        sys.exit("the shifted right crop leaves the image: choose a larger U0")
    os.makedirs(out, exist_ok=True)
    whvs.write_image(f"{out}/left.png", np.ascontiguousarray(left[v0:v0 + h, u0:u0 + w]))
    whvs.write_image(f"{out}/right.png", np.ascontiguousarray(right[v0:v0 + h, u0 - shift:u0 - shift + w]))
    np.save(f"{out}/disparity.npy", (g - shift).astype(np.float16))  # 0.03 px steps at 64 px
    with open(f"{out}/crop.json", "w") as f:
        json.dump({"run": os.path.abspath(run), "frame": frame, "v0": v0, "u0": u0, "height": h, "width": w,
                   "shift": shift, "residual_min": float(np.nanmin(g - shift)),
                   "residual_max": float(np.nanmax(g - shift)),
                   "made_by": "scripts/make-whvsnet-guard-crop.py " + " ".join(sys.argv[1:])}, f, indent=1)


if __name__ == "__main__":
    main()
