#!/usr/bin/env python3
"""How wide a disparity range one network pass sees: the span (98th minus 2nd percentile of
the finite values) of disparity maps within windows of ROWS x COLS px.

WHVS-Net is trained on 256 x 512 crops of synthetic rigs and runs on 256-row strips of the
reconstruction region; a rig whose strips span much more than the training crops did is
outside what the network has seen (README, "On the real arctic frames").

Usage: scripts/disparity-span.py ROWS COLS [--region U0 V0 W H] PFM [PFM ...]
  COLS 0 = the whole width (strips). Windows step by ROWS (and COLS); a window counts when
  at least 60% of it is finite. Prints the 10th, 50th, 90th and 99th percentiles of the
  spans and the number of windows.
e.g. scripts/disparity-span.py 256 512 runs/train-data/run_*/gt/disparity/000000.pfm
     scripts/disparity-span.py 256 0 --region 410 387 1626 1273 OUT/sgbm/disparity/*.pfm
"""
import sys

import numpy as np


def read_pfm(path):
    with open(path, "rb") as f:
        kind = f.readline().strip()
        if kind != b"Pf":
            sys.exit(f"disparity-span: {path}: not a one-channel PFM (header {kind!r})")
        w, h = map(int, f.readline().split())
        scale = float(f.readline())
        d = np.fromfile(f, dtype="<f4" if scale < 0 else ">f4", count=w * h)
    if d.size != w * h:
        sys.exit(f"disparity-span: {path}: expected {w * h} values, got {d.size}")
    return np.flipud(d.reshape(h, w))


def main():
    args = sys.argv[1:]
    if len(args) < 3:
        sys.exit(__doc__)
    rows, cols = int(args[0]), int(args[1])
    files, region = args[2:], None
    if files[0] == "--region":
        region, files = [int(v) for v in files[1:5]], files[5:]
    spans = []
    for p in files:
        d = read_pfm(p)
        if region:
            u0, v0, w, h = region
            d = d[v0:v0 + h, u0:u0 + w]
        H, W = d.shape
        c = W if cols <= 0 else cols
        for y in range(0, H - rows + 1, rows):
            for x in range(0, W - c + 1, c):
                win = d[y:y + rows, x:x + c]
                ok = np.isfinite(win)
                if ok.mean() < 0.6:
                    continue
                lo, hi = np.percentile(win[ok], [2, 98])
                spans.append(hi - lo)
    if not spans:
        sys.exit("disparity-span: no window with 60% finite values")
    q = np.percentile(spans, [10, 50, 90, 99])
    print(f"{rows} x {cols or 'full width'} windows: span p10 {q[0]:.1f}, p50 {q[1]:.1f}, p90 {q[2]:.1f}, "
          f"p99 {q[3]:.1f} px over {len(spans)} windows of {len(files)} maps")


if __name__ == "__main__":
    main()
