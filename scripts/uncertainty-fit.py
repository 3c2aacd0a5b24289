#!/usr/bin/python3
"""The weight of the disparity map's own noise in sigma_d (stereo/disparity_check.h
map_noise_weight), fitted per pixel against exact truth.

Reconstructs a `whvs synth` record with SGBM, the texture test alone (uncertainty_scale 1,
uncertainty_map_noise_weight 0) and --write-disparity, computes the map's noise m^2 as the C++
does (squared second differences at a 4-px lag along rows and columns, their mean over 13 x 13
px, over 1.5), and fits e^2 = a^2 s^2 + b^2 m^2 by least squares over the pixels, with e the
error against gt/disparity and s the texture test's sigma. Prints a, b and the weight b / a.

Usage: /usr/bin/python3 scripts/uncertainty-fit.py BUILD SYNTH OUT [FRAMES]
"""
import pathlib
import sys

import numpy as np
from scipy.ndimage import uniform_filter


def read_pfm(path):
    with open(path, "rb") as f:
        f.readline()
        w, h = map(int, f.readline().split())
        scale = float(f.readline())
        a = np.fromfile(f, "<f4" if scale < 0 else ">f4").reshape(h, w)
    return np.flipud(a).astype(np.float64)


def map_noise_squared(d, lag=4, window=13):
    r2, n = np.zeros_like(d), np.zeros_like(d)
    for axis in (0, 1):
        r = np.full_like(d, np.nan)
        core = [slice(None)] * 2
        core[axis] = slice(lag, d.shape[axis] - lag)
        lo, hi = list(core), list(core)
        lo[axis] = slice(0, d.shape[axis] - 2 * lag)
        hi[axis] = slice(2 * lag, d.shape[axis])
        r[tuple(core)] = d[tuple(core)] - 0.5 * (d[tuple(lo)] + d[tuple(hi)])
        ok = np.isfinite(r)
        r2 += np.where(ok, r * r, 0)
        n += ok
    sr = uniform_filter(r2, window, mode="constant")
    sn = uniform_filter(n, window, mode="constant")
    return np.where(sn > 0, sr / np.maximum(sn, 1e-12) / 1.5, 0.0)


def main():
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    build, synth, out = (pathlib.Path(a).resolve() for a in sys.argv[1:4])
    frames = int(sys.argv[4]) if len(sys.argv) > 4 else 2
    sys.path.insert(0, str(build / "python"))
    import whvs

    if not (out / "summary.json").exists():
        whvs.reconstruct(str(synth), str(out), grid_like=str(synth / "gt" / "eta.nc"), write_disparity=True,
                         count=frames, uncertainty_scale=1.0, uncertainty_map_noise_weight=0.0, overwrite=True)
    e2, s2, m2 = [], [], []
    for t in range(frames):
        d = read_pfm(out / "disparity" / f"{t:06d}.pfm")
        s = read_pfm(out / "disparity_sigma" / f"{t:06d}.pfm")
        gt = read_pfm(synth / "gt" / "disparity" / f"{t:06d}.pfm")
        m = map_noise_squared(d)
        ok = np.isfinite(d) & np.isfinite(s) & np.isfinite(gt)
        e2.append((d - gt)[ok] ** 2)
        s2.append(s[ok] ** 2)
        m2.append(m[ok])
    e2, s2, m2 = map(np.concatenate, (e2, s2, m2))
    (a2, b2), *_ = np.linalg.lstsq(np.column_stack([s2, m2]), e2, rcond=None)
    print(f"{e2.size} pixels of {frames} frames: a = {np.sqrt(max(a2, 0)):.2f}, b = {np.sqrt(max(b2, 0)):.2f}, "
          f"map-noise weight b / a = {np.sqrt(max(b2, 0) / max(a2, 1e-12)):.3f}")


if __name__ == "__main__":
    main()
