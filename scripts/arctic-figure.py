#!/usr/bin/env python3
"""README figure of one reconstructed arctic frame: the rectified reference image with the
masks' outline, the disparity, and eta on the sea-frame grid.
Usage: /usr/bin/python3 scripts/arctic-figure.py RECONSTRUCT_OUT FRAME PNG
(RECONSTRUCT_OUT from `whvs reconstruct ... --write-disparity --write-rectified`)."""
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import netCDF4
import numpy as np
from PIL import Image


def read_pfm(path):
    with open(path, "rb") as f:
        assert f.readline().strip() == b"Pf", path
        w, h = map(int, f.readline().split())
        scale = float(f.readline())
        d = np.frombuffer(f.read(), dtype="<f4" if scale < 0 else ">f4").reshape(h, w)
    return d[::-1]


def main():
    out, frame, png = pathlib.Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    name = f"{frame:06d}"
    left = np.asarray(Image.open(out / "rectified" / "left" / f"{name}.png"))
    d = read_pfm(out / "disparity" / f"{name}.pfm")
    nc = netCDF4.Dataset(out / "eta.nc")
    x, y, eta = nc["x"][:], nc["y"][:], nc["eta"][frame]
    unit = nc["eta"].units
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.6), gridspec_kw={"width_ratios": [1.2, 1.2, 1]})
    ax[0].imshow(left, cmap="gray")
    ax[0].set_title(f"rectified reference view, frame {frame}")
    im = ax[1].imshow(np.where(np.isfinite(d), d, np.nan), cmap="turbo")
    ax[1].set_title("SGBM disparity about the sea plane (px)")
    fig.colorbar(im, ax=ax[1], fraction=0.04)
    for a in ax[:2]:
        a.set_xticks([])
        a.set_yticks([])
    lim = np.nanpercentile(np.abs(eta.filled(np.nan)), 98)
    im = ax[2].pcolormesh(y, x, eta.T, cmap="RdBu_r", vmin=-lim, vmax=lim, shading="auto")
    ax[2].set_aspect("equal")
    ax[2].invert_xaxis()  # as the camera sees it: X away (up the page), +Y to the left
    ax[2].set_xlabel(f"Y ({'baseline units' if unit == '1' else unit})")
    ax[2].set_ylabel(f"X ({'baseline units' if unit == '1' else unit})")
    ax[2].set_title("eta, sea frame")
    fig.colorbar(im, ax=ax[2], fraction=0.05, label=f"eta ({'baseline units' if unit == '1' else unit})")
    fig.tight_layout()
    fig.savefig(png, dpi=80)
    print(png)


if __name__ == "__main__":
    main()
