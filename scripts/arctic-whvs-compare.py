#!/usr/bin/env python3
"""WHVS-Net against SGBM on the real arctic ship sequence ("agreement with SGBM where
SGBM is valid, and coverage where it is not").

Runs `whvs reconstruct` on ../shared/data/arctic twice, as the README's arctic section does
(--plane frame, the ship masks, per-frame disparities written): SGBM (default, plane prior)
and WHVS-Net (--method whvs, gridded like the SGBM run). Both self-calibrate from the same
images, so they share the rectification (checked). Then, per frame, over the reconstruction
region outside the ship masks:
  - where SGBM has a disparity: WHVS-Net's coverage there, median and mean |d_whvs - d_sgbm|,
    their mean difference, and the fraction within 1 px;
  - where SGBM has none: the fraction WHVS-Net fills;
  - on the eta grid (baseline units): cells with data in both, the RMS and mean of
    eta_whvs - eta_sgbm there, and the cells only WHVS-Net has;
  - a check that needs no reference: the photometric consistency of each disparity map, the
    zero-mean normalized cross-correlation (ZNCC, 9 x 9 window) of the left rectified image
    with the right one warped by the map (bilinear along the row), per pixel, on the fine
    texture of both images (each minus its Gaussian blur of sigma 1.5 px: without that, the
    smooth brightness of the sea dominates and a map moved by 3 px scores nearly the same).
    On the pixels where both methods have a value it says which of the two explains the
    images better (SGBM minimises a photometric cost itself, so the check leans its way), on
    the pixels only WHVS-Net covers whether its values there match as well as elsewhere.

A last line gives the three numbers over all frames: the median of the frames' median |Δd|,
std(η) of WHVS-Net over SGBM's on the common cells, and the share of common pixels where
WHVS-Net's fine-texture ZNCC is higher than SGBM's.

Usage: scripts/arctic-whvs-compare.py BUILD_DIR OUT_DIR [MODEL]   (env WHVS_THREADS, default 0 = all cores;
       WHVS_FLAGS: extra whvs reconstruct options for the WHVS-Net run, e.g. "--strip-rows 128")
Prints a Markdown table (also OUT_DIR/compare.md) and writes OUT_DIR/compare.json.
"""
import json
import os
import pathlib
import subprocess
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(pathlib.Path(sys.argv[1]).resolve() / "python"))
import whvs  # noqa: E402

ARCTIC = ROOT.parent / "shared" / "data" / "arctic"


def run(binary, out, extra):
    if (out / "summary.json").exists():
        return
    cmd = [binary, "reconstruct", str(ARCTIC), "--out", str(out), "--overwrite", "--plane", "frame", "--fps", "2",
           "--mask0", str(ROOT / "data/arctic/mask_cam0.png"), "--mask1", str(ROOT / "data/arctic/mask_cam1.png"),
           "--write-disparity", "--quiet", "--threads", os.environ.get("WHVS_THREADS", "0")] + extra
    subprocess.run(cmd, check=True)


def warp_right(right, d):
    """right sampled at (x - d, y), bilinear along the row; NaN where d is NaN or off the image."""
    h, w = right.shape
    x = np.arange(w, dtype=np.float64)[None, :] - d
    ok = np.isfinite(x) & (x >= 0) & (x <= w - 1)
    xc = np.where(ok, x, 0.0)
    x0 = np.minimum(np.floor(xc).astype(np.int64), w - 2)
    f = xc - x0
    rows = np.arange(h)[:, None]
    out = (1 - f) * right[rows, x0] + f * right[rows, x0 + 1]
    return np.where(ok, out, np.nan)


def fine_texture(img, sigma=1.5):
    from scipy.ndimage import gaussian_filter
    x = img.astype(np.float64)
    return x - gaussian_filter(x, sigma)


def zncc(left, warped, win=9):
    """Per-pixel ZNCC of left and warped over win x win windows (pixels of warped that are NaN
    are left out of every window; NaN where fewer than half a window remains, or where either
    window is textureless: variance below 1 DN^2)."""
    from scipy.ndimage import uniform_filter
    w = np.isfinite(warped).astype(np.float64)
    r = np.where(w > 0, warped, 0.0)
    l = left.astype(np.float64)
    n = uniform_filter(w, win)
    safe = np.maximum(n, 1e-9)
    ml, mr = uniform_filter(l * w, win) / safe, uniform_filter(r, win) / safe
    vl = uniform_filter(l * l * w, win) / safe - ml ** 2
    vr = uniform_filter(r * r, win) / safe - mr ** 2
    c = (uniform_filter(l * r, win) / safe - ml * mr) / np.sqrt(np.maximum(vl * vr, 1e-12))
    return np.where((n >= 0.5) & (w > 0) & (vl > 1.0) & (vr > 1.0), c, np.nan)


def zncc_stats(zs, zw, both, whvs_only):
    zb = np.isfinite(zs) & np.isfinite(zw) & both
    zo = np.isfinite(zw) & whvs_only
    return {"zncc_median_sgbm": float(np.median(zs[zb])), "zncc_median_whvs": float(np.median(zw[zb])),
            "zncc_whvs_higher": float((zw[zb] > zs[zb]).mean()),
            "zncc_median_whvs_only": float(np.median(zw[zo])) if zo.any() else float("nan")}


def main():
    build, out = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    model = sys.argv[3] if len(sys.argv) > 3 else str(ROOT / "models" / "whvsnet.pt")
    binary = str(build / "apps" / "whvs" / "whvs")
    out.mkdir(parents=True, exist_ok=True)
    if not (out / "sgbm" / "rectified").is_dir():  # the photometric check needs the rectified pairs
        (out / "sgbm" / "summary.json").unlink(missing_ok=True)
    run(binary, out / "sgbm", ["--write-rectified"])
    run(binary, out / "whvs", ["--method", "whvs", "--model", model, "--grid-like", str(out / "sgbm" / "eta.nc")]
        + os.environ.get("WHVS_FLAGS", "").split())
    s_sum = json.load(open(out / "sgbm" / "summary.json"))
    w_sum = json.load(open(out / "whvs" / "summary.json"))
    assert s_sum["region"] == w_sum["region"], "the two runs have different regions"
    u0, v0, wr, hr = s_sum["region"]
    es = whvs.open_dataset(str(out / "sgbm" / "eta.nc"))
    ew = whvs.open_dataset(str(out / "whvs" / "eta.nc"))
    eta_s, eta_w = np.asarray(es["eta"]), np.asarray(ew["eta"])
    assert eta_s.shape == eta_w.shape, "the two eta grids differ"
    rows = []
    for k, f in enumerate(sorted((out / "sgbm" / "disparity").glob("*.pfm"))):
        ds_full = whvs.read_pfm(str(f))
        dw_full = whvs.read_pfm(str(out / "whvs" / "disparity" / f.name))
        ds, dw = ds_full[v0:v0 + hr, u0:u0 + wr], dw_full[v0:v0 + hr, u0:u0 + wr]
        rect = out / "sgbm" / "rectified"
        left_img = fine_texture(whvs.read_image(str(rect / "left" / f"{f.stem}.png")))
        right_img = fine_texture(whvs.read_image(str(rect / "right" / f"{f.stem}.png")))
        zs = zncc(left_img, warp_right(right_img, ds_full))[v0:v0 + hr, u0:u0 + wr]
        zw = zncc(left_img, warp_right(right_img, dw_full))[v0:v0 + hr, u0:u0 + wr]
        # The sea area: where either method could give a point (the ship masks and the region's
        # parts outside the rectified views are NaN in both).
        sea = np.isfinite(ds) | np.isfinite(dw)
        vs = np.isfinite(ds)
        both = vs & np.isfinite(dw)
        diff = (dw - ds)[both]
        a = np.abs(diff)
        gs, gw = np.isfinite(eta_s[k]), np.isfinite(eta_w[k])
        gb = gs & gw
        de = (eta_w[k] - eta_s[k])[gb]
        rows.append({"frame": f.stem, "sea_px": int(sea.sum()), "sgbm_valid": float(vs.sum() / sea.sum()),
                     "whvs_cover_where_sgbm": float(both.sum() / max(1, vs.sum())),
                     "median_abs_px": float(np.median(a)), "mean_abs_px": float(a.mean()),
                     "mean_diff_px": float(diff.mean()), "within_1px": float((a <= 1).mean()),
                     "whvs_fill_where_sgbm_not": float((np.isfinite(dw) & ~vs).sum() / max(1, (sea & ~vs).sum())),
                     "grid_cells_both": int(gb.sum()), "eta_rms_diff": float(np.sqrt(np.mean(de ** 2))),
                     "eta_mean_diff": float(de.mean()), "eta_std_sgbm": float(np.std(eta_s[k][gb])),
                     "eta_std_whvs": float(np.std(eta_w[k][gb])),
                     "grid_cells_whvs_only": int((gw & ~gs).sum()), "grid_cells_sgbm_only": int((gs & ~gw).sum()),
                     **zncc_stats(zs, zw, both, np.isfinite(dw) & ~vs)})
    res = {"model": model, "region_px": s_sum["region"], "frames": rows,
           "seconds_per_frame_disparity": {"sgbm": s_sum["seconds_per_frame"]["disparity"],
                                           "whvs": w_sum["seconds_per_frame"]["disparity"]}}
    json.dump(res, open(out / "compare.json", "w"), indent=1)
    lines = ["| frame | SGBM valid | WHVS-Net there | median abs Δd px | mean abs Δd px | mean Δd px | within 1 px "
             "| WHVS-Net fills where SGBM has none | grid cells both | RMS Δη (baseline units) | std η SGBM / WHVS-Net "
             "| cells WHVS-Net only / SGBM only | fine-texture ZNCC SGBM / WHVS-Net (both valid) | WHVS-Net ZNCC higher "
             "| ZNCC WHVS-Net where SGBM has none |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['frame']} | {100 * r['sgbm_valid']:.1f}% | {100 * r['whvs_cover_where_sgbm']:.1f}% | "
                     f"{r['median_abs_px']:.2f} | {r['mean_abs_px']:.2f} | {r['mean_diff_px']:+.2f} | "
                     f"{100 * r['within_1px']:.1f}% | {100 * r['whvs_fill_where_sgbm_not']:.1f}% | "
                     f"{r['grid_cells_both']} | {r['eta_rms_diff']:.4f} | {r['eta_std_sgbm']:.4f} / {r['eta_std_whvs']:.4f} | "
                     f"{r['grid_cells_whvs_only']} / {r['grid_cells_sgbm_only']} | "
                     f"{r['zncc_median_sgbm']:.3f} / {r['zncc_median_whvs']:.3f} | {100 * r['zncc_whvs_higher']:.1f}% | "
                     f"{r['zncc_median_whvs_only']:.3f} |")
    # The three checks of the real-frame comparison, over the frames: the median |Δd| where both
    # have values, std(η) of WHVS-Net relative to SGBM's on the common cells, and the share of
    # common pixels where WHVS-Net's fine-texture ZNCC is at least SGBM's.
    med = float(np.median([r["median_abs_px"] for r in rows]))
    ratio = float(np.mean([r["eta_std_whvs"] for r in rows]) / np.mean([r["eta_std_sgbm"] for r in rows]))
    higher = float(np.mean([r["zncc_whvs_higher"] for r in rows]))
    res["summary"] = {"median_abs_px": med, "eta_std_ratio": ratio, "zncc_whvs_higher": higher}
    json.dump(res, open(out / "compare.json", "w"), indent=1)
    lines.append(f"\nOver the frames: median |Δd| {med:.2f} px where both have values; std(η) WHVS-Net / SGBM "
                 f"{ratio:.3f}; WHVS-Net's fine-texture ZNCC higher on {100 * higher:.1f}% of the common pixels.")
    t = res["seconds_per_frame_disparity"]
    lines.append(f"\nDisparity time per frame: SGBM {t['sgbm']:.1f} s, WHVS-Net {t['whvs']:.1f} s (same machine, "
                 f"{os.cpu_count()} cores). Model: {model}.")
    text = "\n".join(lines)
    print(text)
    (out / "compare.md").write_text(text + "\n")


if __name__ == "__main__":
    main()
