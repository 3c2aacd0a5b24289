#!/usr/bin/env python3
"""WHVS-Net against SGBM on a window of one synthetic frame, with the error by row and column band.

Fits a plane d = a u + b v + c to the true disparity of the window and passes it to WHVS-Net
as the sea-plane guess (the right view is warped by it, as `whvs reconstruct` warps it by its
fitted plane); with --no-plane the right view is shifted by min(true d) - 32 instead. SGBM searches the window's
true range (+-16 px). Prints coverage, EPE, median, p90, p99, bias and Bad1 of both, and WHVS-Net's
EPE and bias in 8 row and 8 column bands (the diagnosis in docs/whvsnet.md).

Usage: PYTHONPATH=build/python scripts/whvsnet-error-bands.py RUN FRAME MODEL V0 V1 U0 U1 [--no-plane]
  e.g. ... /work/data-train/val/run_000 000000 models/whvsnet.pt 500 1524 400 1424
"""
import sys

import numpy as np

import whvs


def stats(name, d, g):
    e = d - g
    ok = np.isfinite(e)
    a = np.abs(e[ok])
    print(f"{name}: cover {ok.mean():.3f} EPE {a.mean():.3f} median {np.median(a):.3f} p90 {np.percentile(a, 90):.2f} "
          f"p99 {np.percentile(a, 99):.2f} bias {e[ok].mean():+.3f} bad1 {(a > 1).mean():.3f}")
    return e


def main():
    args = [a for a in sys.argv[1:] if a != "--no-plane"]
    run, frame, model = args[0], args[1], args[2]
    v0, v1, u0, u1 = map(int, args[3:7])
    left = whvs.read_image(f"{run}/rectified/cam0/{frame}.png")
    right = whvs.read_image(f"{run}/rectified/cam1/{frame}.png")
    g = whvs.read_pfm(f"{run}/gt/disparity/{frame}.pfm")[v0:v1, u0:u1]
    lo, hi = int(np.floor(np.nanmin(g))), float(np.nanmax(g))
    vv, uu = np.mgrid[v0:v1, u0:u1]
    ok = np.isfinite(g)
    A = np.stack([uu[ok], vv[ok], np.ones(ok.sum())], 1)
    plane = np.linalg.lstsq(A, g[ok], rcond=None)[0]
    print(f"true disparity {lo}-{hi:.1f} px; plane fit {plane} (rms {np.std(A @ plane - g[ok]):.2f} px)")
    s = whvs.disparity(left, right, method="sgbm", min_disparity=lo - 16, num_disparities=int(hi - lo + 48))
    stats("sgbm", s[v0:v1, u0:u1], g)
    kw = dict(model=model, min_disparity=lo - 32, threads=1)
    if "--no-plane" not in sys.argv:
        kw["plane"] = tuple(plane)
    e = stats("whvs", whvs.disparity(left, right, method="whvs", **kw)[v0:v1, u0:u1], g)
    rows, cols = np.array_split(np.arange(v1 - v0), 8), np.array_split(np.arange(u1 - u0), 8)
    print("  whvs EPE by row band:", " ".join(f"{np.nanmean(np.abs(e[r])):.2f}" for r in rows),
          " bias:", " ".join(f"{np.nanmean(e[r]):+.2f}" for r in rows))
    print("  whvs EPE by col band:", " ".join(f"{np.nanmean(np.abs(e[:, c])):.2f}" for c in cols))


if __name__ == "__main__":
    main()
