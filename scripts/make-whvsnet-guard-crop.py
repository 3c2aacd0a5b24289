#!/usr/bin/env python3
"""Writes the WHVS-Net regression-guard crop (python/tests/data/whvsnet_guard/).

A 256x512 crop of a held-out validation frame (scripts/make-training-data.py --seed 2, never
used in training), cut as the training crops are (src/whvs/train/dataset.h): the right crop
starts `shift` px further left, shift = floor(min disparity of the crop) - 32, so the network
sees residual disparities d - shift. Writes left.png, right.png (8-bit), disparity.npy
(float16 residual d - shift, NaN where the ground truth is invalid) and crop.json, and the
occluders of the occlusion guard: occluders_left.png, occluders_right.png (255 =
occluded; two bright blobs and ~3% of small speckles per view, different in each view, from
fixed shapes and numpy seeds 1 and 2: they do not depend on the frame). Rerun, it reproduces
the committed files pixel for pixel (the PNG encoder's compression may differ).

Usage: scripts/make-whvsnet-guard-crop.py VAL_RUN FRAME V0 U0 OUT_DIR
  e.g. scripts/make-whvsnet-guard-crop.py /work/data-train/val/run_001 000000 900 700 python/tests/data/whvsnet_guard
Needs the whvs Python package (PYTHONPATH=build/python) for reading and writing the images.
"""
import json
import os
import sys

import numpy as np

import whvs


def occluders(h, w, blobs, seed):
    """255 inside the ellipses (cx, cy, a, b, angle deg) and ~3% of speckles of radius 1.5-4 px."""
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    m = np.zeros((h, w), bool)
    for cx, cy, a, b, ang in blobs:
        t = np.radians(ang)
        x, y = (u - cx) * np.cos(t) + (v - cy) * np.sin(t), -(u - cx) * np.sin(t) + (v - cy) * np.cos(t)
        m |= (x / a) ** 2 + (y / b) ** 2 <= 1
    rng = np.random.default_rng(seed)
    for cx, cy, r in zip(rng.uniform(0, w, 200), rng.uniform(0, h, 200), rng.uniform(1.5, 4.0, 200)):
        m |= (u - cx) ** 2 + (v - cy) ** 2 <= r * r
    return (255 * m).astype(np.uint8)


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
    whvs.write_image(f"{out}/occluders_left.png", occluders(h, w, [(130, 90, 70, 42, 20), (390, 185, 58, 38, -35)], 1))
    whvs.write_image(f"{out}/occluders_right.png", occluders(h, w, [(250, 60, 62, 48, 70), (90, 200, 50, 34, 0)], 2))
    np.save(f"{out}/disparity.npy", (g - shift).astype(np.float16))  # 0.03 px steps at 64 px
    with open(f"{out}/crop.json", "w") as f:
        json.dump({"run": os.path.abspath(run), "frame": frame, "v0": v0, "u0": u0, "height": h, "width": w,
                   "shift": shift, "residual_min": float(np.nanmin(g - shift)),
                   "residual_max": float(np.nanmax(g - shift)),
                   "made_by": "scripts/make-whvsnet-guard-crop.py " + " ".join(sys.argv[1:])}, f, indent=1)


if __name__ == "__main__":
    main()
