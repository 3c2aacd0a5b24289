"""The paper's figure set from WHVS run folders: ``whvs report RUN... [--truth SYNTH] [--out DIR]``
(or ``python -m whvs.report ...``).

Each RUN is recognised by its files:

- a ``whvs reconstruct`` folder (``eta.nc`` + ``summary.json``) -> Fig. 3 (elevation against the
  reference: time series, scatter with R2/RMSE/NRMSE, Hs error per condition, MAE map, radial MAE),
  given its ground truth: ``--truth SYNTH`` (a ``whvs synth`` folder), else the ``truth`` recorded
  in RUN/eval.json by ``whvs eval``, else RUN's input folder when it holds ``gt/eta.nc``.
  Several such runs are several conditions (one bar each in the Hs panel); when their truths were
  rendered with occlusions at different ratios, Fig. 5 (occlusion curves and maps) is made too;
- a ``whvs spectrum`` folder (``spectrum.json`` + ``spectrum.nc``) -> Fig. 4 (PSD with f^-4 and
  f^-5 guide lines, PSD scatter, fp errors, S(theta, f) truth / prediction / residual); the
  "truth" is the ``--reference`` of that run, or, for a ground-truth record of ``whvs synth``,
  its input spectrum (gt/spectrum.json) for the 1-D panels;
- a ``whvs reconstruct`` folder with ``quality.json`` (``whvs eval RUN`` without ``--truth``) -> a
  table of the quality indicators of the record (footprint coverage, std(eta), flagged frames,
  temporal noise, photometric agreement, left-right consistency, eta_std, dispersion-shell share),
  with or without a truth;
- a ``whvs reconstruct`` folder whose ``eta.nc`` has ``eta_std`` -> fig_uncertainty.png: its median
  map over the record and, given the truth, the share of cells within k sigma of it against k
  beside a Gaussian's (each frame's error plane removed);
- a ``whvs study occlusion`` folder (``study.json``) -> its Fig. 5c/5d (copied) and its table;
- a ``whvs velocity`` folder (``velocity.nc`` + ``summary.json``) -> Fig. 6 (U_z over eta
  snapshots, surface velocity field, a depth section, and the errors against the exact
  velocities when the run had ``--truth``).

A figure whose inputs are missing is skipped with a note (in the output and in index.html).
Writes OUT (default: the first RUN's folder + "/report"): fig3_elevation.png, fig_uncertainty.png, fig4_spectra.png,
fig5_occlusion.png, fig6_velocity.png (those that apply), report.json (the numbers shown) and
index.html. Needs numpy, xarray (netCDF4) and matplotlib (Agg backend); not the C++ extension.

OUT is written whole: every input is read and checked first, the report goes into OUT.partial
(with the marker .whvs-output, as the folders of the other whvs commands), which is renamed to
OUT when complete. An existing OUT is replaced only when whvs report wrote it (its marker), and
never when OUT is or contains an input. Bad input (a missing or unreadable file, JSON or NetCDF
of the wrong content) is one line "whvs: error: FILE: what was expected", exit code 1, and
nothing written.
"""
from __future__ import annotations

import argparse
import contextlib
import html
import json
import math
import os
import pathlib
import shutil
import sys
import warnings

import numpy as np

FIGSIZE_WIDE = (15, 8.6)


class ReportError(Exception):
    """Bad input to the report (a missing folder or file, an unknown run type, a file of the wrong
    content): ``whvs: error: ...`` on stderr, exit code 1, nothing written."""


# ---------------------------------------------------------------------------------------------
# inputs

_NUMBER = (int, float)


def _brief(e):
    """An exception as one short line."""
    text = " ".join(str(e).split()) or type(e).__name__
    return text if len(text) <= 160 else text[:157] + "..."


@contextlib.contextmanager
def _reading(*paths):
    """Turns any error while the block reads or draws `paths` into a ReportError naming them."""
    try:
        yield
    except ReportError:
        raise
    except Exception as e:  # noqa: BLE001 - every failure on bad content must name the file
        names = ", ".join(str(p) for p in paths)
        raise ReportError(f"{names}: unexpected content ({type(e).__name__}: {_brief(e)})") from e


def _read_json(path, kind=dict):
    """The JSON document at `path`, which must be a `kind` (an object by default)."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise ReportError(f"{path}: no such file")
    try:
        with open(path, encoding="utf-8") as f:
            j = json.load(f)
    except (ValueError, UnicodeDecodeError) as e:
        raise ReportError(f"{path}: not valid JSON ({_brief(e)})") from e
    except OSError as e:
        raise ReportError(f"{path}: cannot be read ({e.strerror or _brief(e)})") from e
    if kind is not None and not isinstance(j, kind):
        want = "an object {...}" if kind is dict else "a list [...]" if kind is list else kind.__name__
        raise ReportError(f"{path}: expected {want} as the JSON document, got {_json_type(j)}")
    return j


def _json_type(v):
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, _NUMBER):
        return "a number"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return "a list"
    return "an object"


def _get(j, path, key, kind=_NUMBER, null=False, at=""):
    """j[key] for a dotted `key` ("parameters.fp_hz") of the JSON document read from `path` (`at`:
    where j lies in it, for the message): of type `kind` (numbers: int or float, not bool), or
    None when `null`; else a ReportError naming the file and the key."""
    cur = j
    for part in key.split("."):
        if not isinstance(cur, dict) or part not in cur:
            raise ReportError(f"{path}: no \"{at}{key}\" (expected {_kind_name(kind)} there)")
        cur = cur[part]
    if cur is None and null:
        return None
    if not isinstance(cur, kind) or (isinstance(cur, bool) and kind is not bool):
        raise ReportError(f"{path}: \"{at}{key}\" is {_json_type(cur)}, expected {_kind_name(kind)}"
                          f"{' or null' if null else ''}")
    return cur


def _has(j, key):
    """True when the dotted `key` is in the JSON object j and not null."""
    cur = j
    for part in key.split("."):
        if not isinstance(cur, dict) or cur.get(part) is None:
            return False
        cur = cur[part]
    return True


def _kind_name(kind):
    return {_NUMBER: "a number", str: "a string", dict: "an object", list: "a list", int: "an integer",
            bool: "a boolean"}.get(kind, getattr(kind, "__name__", str(kind)))


def _open(path, variables=None):
    """The NetCDF file at `path` as an xarray Dataset, with the `variables` ({name: dims}) checked."""
    import xarray as xr

    path = pathlib.Path(path)
    if not path.is_file():
        raise ReportError(f"{path}: no such file")
    if not _has_netcdf_signature(path):
        raise ReportError(f"{path}: not a NetCDF file (expected NetCDF-4/HDF5 or classic NetCDF, as whvs writes)")
    try:
        ds = xr.open_dataset(path, decode_timedelta=False)
    except Exception as e:  # noqa: BLE001 - xarray raises many kinds for a file it cannot read
        raise ReportError(f"{path}: cannot be read as NetCDF, damaged or truncated? ({type(e).__name__}: "
                          f"{_brief(e)})") from e
    for name, dims in (variables or {}).items():
        if name not in ds.variables:
            ds.close()
            raise ReportError(f"{path}: no variable '{name}' (expected {name}({', '.join(dims)}))")
        if tuple(ds[name].dims) != tuple(dims):
            ds.close()
            raise ReportError(f"{path}: variable '{name}' has dimensions ({', '.join(ds[name].dims)}), "
                              f"expected ({', '.join(dims)})")
    return ds


def _has_netcdf_signature(path):
    """True when the file starts as classic NetCDF ("CDF" 1, 2 or 5) or HDF5 (NetCDF-4; its
    signature at 0, 512, 1024, ... bytes)."""
    hdf5 = b"\x89HDF\r\n\x1a\n"
    try:
        with open(path, "rb") as f:
            head = f.read(8)
            if head[:3] == b"CDF" and head[3:4] in (b"\x01", b"\x02", b"\x05") or head == hdf5:
                return True
            size, offset = os.fstat(f.fileno()).st_size, 512
            while offset + 8 <= size:
                f.seek(offset)
                if f.read(8) == hdf5:
                    return True
                offset *= 2
    except OSError as e:
        raise ReportError(f"{path}: cannot be read ({e.strerror or _brief(e)})") from e
    return False


ETA_VARIABLES = {"eta": ("time", "y", "x"), "x": ("x",), "y": ("y",), "time": ("time",)}


def classify(path: pathlib.Path) -> str:
    """'reconstruct', 'spectrum', 'velocity', 'synth' or 'study' from the files in `path`."""
    if not path.is_dir():
        raise ReportError(f"{path}: not a folder")
    if (path / "study.json").exists() and _read_json(path / "study.json").get("study") == "occlusion":
        return "study"
    if (path / "spectrum.json").exists() and (path / "spectrum.nc").exists():
        return "spectrum"
    if (path / "velocity.nc").exists() and (path / "summary.json").exists():
        return "velocity"
    if (path / "eta.nc").exists() and (path / "summary.json").exists():
        return "reconstruct"
    if (path / "gt" / "eta.nc").exists() and (path / "scene.json").exists():
        return "synth"
    raise ReportError(f"{path}: not a whvs run folder (expected eta.nc + summary.json of whvs reconstruct, "
                      "spectrum.json + spectrum.nc of whvs spectrum, velocity.nc + summary.json of whvs velocity, "
                      "or study.json of whvs study occlusion)")


def find_truth(run: pathlib.Path, truth_arg):
    """The ground-truth synth folder of a reconstruct run, or None."""
    if truth_arg:
        t = pathlib.Path(truth_arg)
        if t.name == "eta.nc":
            t = t.parent.parent
        if not (t / "gt" / "eta.nc").exists():
            raise ReportError(f"--truth {truth_arg}: no gt/eta.nc there (expected a whvs synth folder)")
        return t
    ev = run / "eval.json"
    if ev.exists():
        j = _read_json(ev)
        t = _get(j, ev, "truth", str, null=True) if "truth" in j else None
        if t and (pathlib.Path(t) / "gt" / "eta.nc").exists():
            return pathlib.Path(t)
    summary = run / "summary.json"
    s = _read_json(summary)
    inp = _get(s, summary, "input", str, null=True) if "input" in s else None
    if inp and (pathlib.Path(inp) / "gt" / "eta.nc").exists():
        return pathlib.Path(inp)
    return None


def condition_name(truth: pathlib.Path, run: pathlib.Path) -> str:
    name = None
    try:
        name = _read_json(truth / "scene.json").get("name")
    except ReportError:
        pass
    return f"{name} ({run.name})" if isinstance(name, str) and name else run.name


def occlusion_of(truth: pathlib.Path):
    """(kind, ratio) of the synth run's occlusions, ("none", 0) without."""
    path = truth / "scene.json"
    try:
        scene = _read_json(path)
    except ReportError:
        return "none", 0.0
    occ = scene.get("occlusion") or {}
    if not isinstance(occ, dict):
        raise ReportError(f"{path}: \"occlusion\" is {_json_type(occ)}, expected an object")
    kind = occ.get("pattern") or "none"
    ratio = _get(occ, path, "ratio", null=True) if "ratio" in occ else 0
    ratio = float(ratio or 0)
    if kind in ("none", "", None) or ratio <= 0:
        return "none", 0.0
    return str(kind), ratio


# ---------------------------------------------------------------------------------------------
# numbers


def eta_metrics(pred, gt):
    """The metrics of whvs eval (eval/metrics.h) on the samples where both are finite."""
    ok = np.isfinite(pred) & np.isfinite(gt)
    p, g = pred[ok].astype(np.float64), gt[ok].astype(np.float64)
    if p.size < 2:
        raise ReportError("no sample where both the reconstruction and the truth have data")
    err = p - g
    ss_tot = float(((g - g.mean()) ** 2).sum())
    rng = float(g.max() - g.min())
    rmse = float(np.sqrt((err ** 2).mean()))
    hs_p, hs_g = 4 * float(p.std()), 4 * float(g.std())
    return {
        "samples": int(p.size),
        "r2": 1 - float((err ** 2).sum()) / ss_tot if ss_tot > 0 else float("nan"),
        "rmse_m": rmse,
        "nrmse": rmse / rng if rng > 0 else float("nan"),
        "mae_m": float(np.abs(err).mean()),
        "bias_m": float(err.mean()),
        "hs_pred_m": hs_p,
        "hs_gt_m": hs_g,
        "hs_error_pct": 100 * (hs_p - hs_g) / hs_g if hs_g > 0 else float("nan"),
    }


def load_reconstruction(run, truth):
    """(pred, gt, x, y, t) with gt NaN outside the truth's footprint, both cut to common frames."""
    pred_path, gt_path = run / "eta.nc", truth / "gt" / "eta.nc"
    p = _open(pred_path, ETA_VARIABLES)
    g = _open(gt_path, ETA_VARIABLES)
    with _reading(pred_path, gt_path):
        if p.sizes["x"] != g.sizes["x"] or p.sizes["y"] != g.sizes["y"] or \
                not np.allclose(p.x.values, g.x.values, atol=1e-6) or not np.allclose(p.y.values, g.y.values, atol=1e-6):
            raise ReportError(f"{pred_path}: its grid differs from the truth's ({gt_path}); reconstruct with "
                              f"--grid-like {gt_path}")
        nt = min(p.sizes["time"], g.sizes["time"])
        pred = p.eta.values[:nt].astype(np.float64)
        gt = g.eta.values[:nt].astype(np.float64)
        if "valid" in g:
            gt = np.where(g.valid.values[None] > 0.5, gt, np.nan)
        return pred, gt, p.x.values, p.y.values, p.time.values[:nt]


def mae_map(pred, gt):
    """Mean over time of |pred - gt| per cell (NaN where no frame has both)."""
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # cells without any sample: NaN
        return np.nanmean(np.abs(pred - gt), axis=0)


def radial_mae(err_abs, x, y, ring=1.0):
    """MAE in rings of width `ring` m about the grid centre: (r centres, mae, count)."""
    cx, cy = 0.5 * (x[0] + x[-1]), 0.5 * (y[0] + y[-1])
    xx, yy = np.meshgrid(x, y)
    r = np.hypot(xx - cx, yy - cy)
    ok = np.isfinite(err_abs)
    rr = np.broadcast_to(r, err_abs.shape)[ok]
    e = err_abs[ok]
    k = np.floor(rr / ring).astype(int)
    out_r, out_e, out_n = [], [], []
    for i in range(k.max() + 1 if k.size else 0):
        sel = k == i
        if sel.sum() >= 10:
            out_r.append(float(rr[sel].mean()))
            out_e.append(float(e[sel].mean()))
            out_n.append(int(sel.sum()))
    return np.array(out_r), np.array(out_e), np.array(out_n)


# ---------------------------------------------------------------------------------------------
# figures


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 10, "axes.titlesize": 11, "axes.titleweight": "bold",
                         "figure.dpi": 100, "savefig.dpi": 110})
    return plt


def _label(ax, letter, title):
    ax.set_title(f"({letter}) {title}", loc="left")


def _field(ax, fig, x, y, z, cmap, label, vmin=None, vmax=None, contour=None):
    """A map over the sea-frame grid, X up the page as the camera sees it would be unfamiliar in a
    report: x to the right, y up, equal aspect, with a colour bar labelled with its unit."""
    m = ax.pcolormesh(x, y, z, cmap=cmap, vmin=vmin, vmax=vmax, shading="nearest")
    if contour is not None and np.isfinite(contour).any():
        sd = float(np.nanstd(contour))
        if sd > 0:
            mean = float(np.nanmean(contour))
            ax.contour(x, y, contour, levels=[mean - sd, mean, mean + sd], colors="k",
                       linestyles=["dashed", "solid", "solid"], linewidths=[0.8, 0.5, 1.2])
    ax.set_aspect("equal")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    cb = fig.colorbar(m, ax=ax, shrink=0.9)
    cb.set_label(label)
    return m


def figure3(runs, out):
    """runs: list of dicts {run, truth, name, pred, gt, x, y, t, metrics}. Returns notes."""
    plt = _plt()
    first = runs[0]
    pred, gt, x, y, t = first["pred"], first["gt"], first["x"], first["y"], first["t"]
    fig, axs = plt.subplots(2, 3, figsize=FIGSIZE_WIDE, constrained_layout=True)
    fig.suptitle(f"Fig. 3  Surface elevation against the ground truth: {first['name']}", fontsize=13)

    # (a) time series at the node nearest the grid centre that has data in most frames
    cover = np.isfinite(pred).sum(0) * np.isfinite(gt[0])
    xx, yy = np.meshgrid(x, y)
    cx, cy = 0.5 * (x[0] + x[-1]), 0.5 * (y[0] + y[-1])
    d = np.hypot(xx - cx, yy - cy)
    d = np.where(cover == cover.max(), d, np.inf)
    iy, ix = np.unravel_index(np.argmin(d), d.shape)
    ax = axs[0, 0]
    ax.plot(t, gt[:, iy, ix], "k-o", ms=4, label="ground truth")
    ax.plot(t, pred[:, iy, ix], "C3--s", ms=4, label=f"reconstruction ({first['method']})")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("η (m)")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    _label(ax, "a", f"η(t) at X = {x[ix]:.1f} m, Y = {y[iy]:.1f} m")
    if t.size < 8:
        ax.text(0.02, 0.03, f"{t.size} frames only", transform=ax.transAxes, fontsize=8, color="0.3")

    # (b) scatter of all samples
    ax = axs[0, 1]
    ok = np.isfinite(pred) & np.isfinite(gt)
    g, p = gt[ok], pred[ok]
    rng = np.random.default_rng(0)
    if g.size > 40000:
        sel = rng.choice(g.size, 40000, replace=False)
        g, p = g[sel], p[sel]
    lim = float(np.nanpercentile(np.abs(np.concatenate([g, p])), 99.9)) * 1.05
    hb = ax.hexbin(g, p, gridsize=70, bins="log", cmap="viridis", extent=(-lim, lim, -lim, lim), mincnt=1)
    ax.plot([-lim, lim], [-lim, lim], "r-", lw=1, label="1:1")
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("η ground truth (m)")
    ax.set_ylabel("η reconstructed (m)")
    cb = fig.colorbar(hb, ax=ax, shrink=0.9)
    cb.set_label("samples per cell")
    m = first["metrics"]
    ax.text(0.03, 0.97, f"R² = {m['r2']:.3f}\nRMSE = {m['rmse_m']:.4f} m\nNRMSE = {m['nrmse']:.3f}\n"
            f"n = {m['samples']:,}", transform=ax.transAxes, va="top", fontsize=9,
            bbox=dict(facecolor="white", alpha=0.85, edgecolor="0.7"))
    ax.legend(loc="lower right", fontsize=8)
    _label(ax, "b", "all grid samples")

    # (c) Hs error per condition
    ax = axs[0, 2]
    names = [r["name"] for r in runs]
    errs = [r["metrics"]["hs_error_pct"] for r in runs]
    colors = ["C3" if e > 0 else "C0" for e in errs]
    bars = ax.bar(range(len(runs)), errs, color=colors, width=0.5)
    ax.set_xlim(-0.75, len(runs) - 0.25)
    for b, r in zip(bars, runs):
        mm = r["metrics"]
        ax.annotate(f"{mm['hs_error_pct']:+.1f}%\n{mm['hs_pred_m']:.3f} vs {mm['hs_gt_m']:.3f} m",
                    (b.get_x() + b.get_width() / 2, b.get_height()), ha="center",
                    va="bottom" if b.get_height() >= 0 else "top", fontsize=8)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xticks(range(len(runs)))
    ax.set_xticklabels(names, rotation=15 if len(runs) > 2 else 0, fontsize=8)
    top = max(5.0, max(abs(e) for e in errs) * 1.5)
    ax.set_ylim(-top if min(errs) < 0 else -0.15 * top, top)
    ax.set_ylabel("Hs error (%)   [Hs = 4 std(η)]")
    ax.set_xlabel("condition (run)")
    ax.grid(axis="y", alpha=0.3)
    _label(ax, "c", "significant wave height error")

    # (d) MAE map
    ax = axs[1, 0]
    mae = mae_map(pred, gt)
    _field(ax, fig, x, y, mae, "magma", "MAE |η − η_gt| (m)", vmin=0, vmax=float(np.nanpercentile(mae, 99)))
    _label(ax, "d", f"mean absolute error over {pred.shape[0]} frames")

    # (e) radial MAE
    ax = axs[1, 1]
    for r in runs:
        rr, ee, _ = radial_mae(np.abs(r["pred"] - r["gt"]), r["x"], r["y"])
        ax.plot(rr, ee, "-o", ms=3, label=r["name"])
    ax.set_xlabel("distance from the grid centre r (m)")
    ax.set_ylabel("MAE (m)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _label(ax, "e", "MAE in 1 m rings about the grid centre")

    # (f) error distribution
    ax = axs[1, 2]
    e = (pred - gt)[ok]
    lim_e = float(np.nanpercentile(np.abs(e), 99.5))
    ax.hist(e, bins=80, range=(-lim_e, lim_e), color="0.4", density=True)
    ax.axvline(m["bias_m"], color="C3", label=f"bias {m['bias_m']:+.4f} m")
    ax.set_xlabel("η − η_gt (m)")
    ax.set_ylabel("probability density (m⁻¹)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    _label(ax, "f", f"error distribution (MAE {m['mae_m']:.4f} m)")

    path = out / "fig3_elevation.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def _guide_lines(ax, f, S, fp):
    """f^-4 and f^-5 lines through the spectrum at 1.5 fp."""
    if not (fp > 0) or not np.isfinite(fp):
        return
    f0 = 1.5 * fp
    k = np.argmin(np.abs(f - f0))
    if S[k] <= 0 or not np.isfinite(S[k]):
        return
    ff = np.linspace(f0, f[-1], 50)
    ax.plot(ff, 2.5 * S[k] * (ff / f0) ** -4, "--", color="C2", lw=1.2, label="f⁻⁴ (equilibrium)")
    ax.plot(ff, 2.5 * S[k] * (ff / f0) ** -5, ":", color="C4", lw=1.5, label="f⁻⁵ (saturation)")


def _input_spectrum(spec_json):
    """The JONSWAP input S(f) of a synth ground-truth record analysed by whvs spectrum, or None."""
    src = spec_json.get("input", {}).get("file", "")
    src = pathlib.Path(src if isinstance(src, str) else "")
    cand = src.parent / "spectrum.json"
    if src.name == "eta.nc" and cand.exists():
        j = _read_json(cand)
        if "frequency_hz" in j:
            for key in ("frequency_hz", "S_m2_per_hz"):
                v = _get(j, cand, key, list)
                if not all(isinstance(x, _NUMBER) for x in v):
                    raise ReportError(f"{cand}: \"{key}\" must be a list of numbers")
            _get(j, cand, "fp_hz")
            _get(j, cand, "realized_hm0_m")
            return j
    return None


def _theta_f(ax, fig, theta_deg, f, Z, fmax, title, cmap, vmin, vmax, label):
    """S(theta, f) as a map: direction (going to, -180..180 deg from +X) across, frequency up."""
    th = (np.asarray(theta_deg) + 180.0) % 360.0 - 180.0
    order = np.argsort(th)
    keep = (f > 0) & (f <= fmax)
    from matplotlib.colors import LogNorm

    if vmin == 0 and vmax > 0:  # energy: log scale over 3 decades, so that the spread is visible
        norm = LogNorm(vmin=vmax * 1e-3, vmax=vmax)
        Zp = np.where(Z > vmax * 1e-3, Z, np.nan)
    else:
        norm, Zp = None, Z
    m = ax.pcolormesh(th[order], f[keep], Zp[order][:, keep].T, cmap=cmap, shading="nearest", norm=norm,
                      **({} if norm else {"vmin": vmin, "vmax": vmax}))
    ax.set_facecolor("0.92")
    ax.set_xlim(-180, 180)
    ax.set_xticks(np.arange(-180, 181, 60))
    ax.set_xlabel("direction θ (deg, going to, from +X counter-clockwise)")
    ax.set_ylabel("frequency f (Hz)")
    ax.set_title(title, loc="left")
    cb = fig.colorbar(m, ax=ax, shrink=0.9)
    cb.set_label(label)


def figure4(specs, out):
    """specs: list of dicts {path, json, ds, name, input_spectrum} (_load_spectrum). Returns the path."""
    plt = _plt()
    first = specs[0]
    sj, ds = first["json"], first["ds"]
    has_ref = "psd_reference" in ds
    inp = None if has_ref else first.get("input_spectrum")
    fp = sj["parameters"]["fp_hz"]
    fig = plt.figure(figsize=(15, 9.4), constrained_layout=True)
    gs = fig.add_gridspec(2, 3)
    fig.suptitle(f"Fig. 4  Wave spectra: {first['name']}", fontsize=13)

    f = ds.f.values
    S = ds.psd.values
    ax = fig.add_subplot(gs[0, 0])
    sel = f > 0
    ax.fill_between(f[sel], ds.psd_ci_lo.values[sel], ds.psd_ci_hi.values[sel], color="C0", alpha=0.25,
                    label=f"{100 * sj['welch']['confidence_level']:.0f}% confidence")
    ax.loglog(f[sel], S[sel], "C0-", lw=1.5, label="measured PSD" if has_ref else "PSD of the record")
    ref_label = None
    if has_ref:
        ax.loglog(f[sel], ds.psd_reference.values[sel], "k-", lw=1.2, label="reference (ground truth)")
    elif inp is not None:
        fi, si = np.array(inp["frequency_hz"]), np.array(inp["S_m2_per_hz"])
        ax.loglog(fi, si, "k-", lw=1.2, label="input JONSWAP S(f)")
        ref_label = "input JONSWAP"
    _guide_lines(ax, f[sel], S[sel], fp)
    ax.axvline(fp, color="0.5", lw=0.8, ls="-.")
    ax.set_xlim(f[sel][0], f[-1])
    ymax = np.nanmax(ds.psd_ci_hi.values[sel]) * 3
    ax.set_ylim(max(np.nanmin(S[sel][S[sel] > 0]) / 3, ymax * 1e-6), ymax)
    ax.text(fp, 0.97, f" fp = {fp:.3f} Hz", fontsize=8, color="0.3", transform=ax.get_xaxis_transform(), va="top")
    ax.set_xlabel("frequency f (Hz)")
    ax.set_ylabel("S(f) (m² Hz⁻¹)")
    ax.legend(fontsize=8, loc="lower left")
    ax.grid(alpha=0.3, which="both")
    _label(ax, "a", "point spectrum")

    # (b) PSD scatter
    ax = fig.add_subplot(gs[0, 1])
    if has_ref or inp is not None:
        if has_ref:
            ref = ds.psd_reference.values
        else:
            ref = np.interp(f, np.array(inp["frequency_hz"]), np.array(inp["S_m2_per_hz"]), left=np.nan, right=np.nan)
        ok = sel & np.isfinite(ref) & (S > 0)
        ok &= ref >= 1e-3 * np.nanmax(np.where(ok, ref, np.nan))  # the energetic bins (3 decades)
        sc = ax.scatter(ref[ok], S[ok], c=f[ok], cmap="plasma", s=18)
        lo = min(ref[ok].min(), S[ok].min())
        hi = max(ref[ok].max(), S[ok].max())
        ax.loglog([lo, hi], [lo, hi], "k-", lw=1, label="1:1")
        cb = fig.colorbar(sc, ax=ax, shrink=0.9)
        cb.set_label("f (Hz)")
        ax.set_xlabel(f"S {'reference' if has_ref else ref_label} (m² Hz⁻¹)")
        ax.set_ylabel("S measured (m² Hz⁻¹)")
        r, s_ = ref[ok], S[ok]
        r2 = 1 - ((s_ - r) ** 2).sum() / ((r - r.mean()) ** 2).sum()
        rmse = math.sqrt(((s_ - r) ** 2).mean())
        ax.text(0.03, 0.97, f"R² = {r2:.3f}\nRMSE = {rmse:.2e} m² Hz⁻¹\n({ok.sum()} bins within 3 decades\nof the peak)",
                transform=ax.transAxes, va="top", fontsize=9, bbox=dict(facecolor="white", alpha=0.85, edgecolor="0.7"))
        ax.legend(fontsize=8, loc="lower right")
        ax.grid(alpha=0.3, which="both")
        first["psd_agreement"] = {"r2": float(r2), "rmse_m2_per_hz": float(rmse), "against": "reference" if has_ref
                                  else "input JONSWAP"}
    else:
        ax.text(0.5, 0.5, "no reference spectrum\n(run whvs spectrum --reference)", ha="center", va="center",
                transform=ax.transAxes)
        ax.set_axis_off()
    _label(ax, "b", "PSD agreement")

    # (c) fp (and Hs) errors per record
    ax = fig.add_subplot(gs[0, 2])
    rows = []
    for s in specs:
        j = s["json"]
        c = j.get("comparison")
        if c:
            rows.append((s["name"], c["fp_error_pct"], c["hs_error_pct"], "reference"))
        else:
            i2 = s.get("input_spectrum")
            if i2 is not None:
                rows.append((s["name"], 100 * (j["parameters"]["fp_hz"] - i2["fp_hz"]) / i2["fp_hz"],
                             100 * (j["parameters"]["hm0_m"] - i2["realized_hm0_m"]) / i2["realized_hm0_m"], "input"))
    if rows:
        xs = np.arange(len(rows))
        ax.bar(xs - 0.2, [r[1] for r in rows], 0.4, color="C1", label="fp error (%)")
        ax.bar(xs + 0.2, [r[2] for r in rows], 0.4, color="C0", label="Hm0 error (%)")
        for xi, r in zip(xs, rows):
            ax.annotate(f"{r[1]:+.1f}%", (xi - 0.2, r[1]), ha="center", va="bottom" if r[1] >= 0 else "top", fontsize=8)
            ax.annotate(f"{r[2]:+.1f}%", (xi + 0.2, r[2]), ha="center", va="bottom" if r[2] >= 0 else "top", fontsize=8)
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xticks(xs)
        ax.set_xticklabels([r[0] for r in rows], fontsize=8)
        top = max(5.0, 1.5 * max(max(abs(r[1]), abs(r[2])) for r in rows))
        ax.set_ylim(-top, top)
        ax.set_ylabel("error (%)")
        ax.set_xlabel("record" + ("" if rows[0][3] == "reference" else "  (vs input fp, realized Hm0)"))
        ax.legend(fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    else:
        ax.text(0.5, 0.5, "no reference: no errors", ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()
    _label(ax, "c", "peak frequency and Hm0 errors")

    # (d-f) S(theta, f)
    if "S_theta_f" in ds:
        th = ds.theta.values
        f3 = ds.f3d.values
        fmax = min(2.5 * fp, f3[-1])
        pred = ds.S_theta_f.values
        panels = []
        if "S_theta_f_reference" in ds:
            refd = ds.S_theta_f_reference.values
            vmax = float(np.nanmax(refd))
            panels = [("d", "truth (reference)", refd, "viridis", 0, vmax),
                      ("e", "prediction", pred, "viridis", 0, vmax)]
            res = ds.S_theta_f_residual.values
            rmax = float(np.nanmax(np.abs(res[:, f3 <= fmax]))) or 1.0
            panels.append(("f", "residual (prediction − truth)", res, "RdBu_r", -rmax, rmax))
        else:
            panels = [("d", "S(θ, f) of the record", pred, "viridis", 0, float(np.nanmax(pred)))]
        for k, (letter, title, Z, cmap, vmin, vmax) in enumerate(panels):
            ax = fig.add_subplot(gs[1, k])
            _theta_f(ax, fig, th, f3, Z, fmax, f"({letter}) S(θ, f): {title}", cmap, vmin, vmax, "S(θ, f) (m² Hz⁻¹ deg⁻¹)")
        if len(panels) == 1:
            d = sj.get("spectrum_3d", {}).get("peak_band", {})
            txt = "No reference S(θ, f): truth and residual panels need whvs spectrum --reference.\n\n"
            if d:
                txt += (f"peak band {d['band_hz'][0]:.3f}-{d['band_hz'][1]:.3f} Hz: mean direction "
                        f"{d['mean_direction_deg']:.1f}°, spread {d['spread_deg']:.1f}°")
            if inp is not None:
                txt += (f"\ninput: mean direction {inp.get('mean_direction_deg', float('nan')):.1f}°, "
                        f"cos-2s s = {inp.get('spreading_s', float('nan'))}")
            box = sj.get("spectrum_3d", {}).get("box", {})
            if box:
                txt += (f"\n\n3D box {box['nx']} x {box['ny']} nodes ({box['x_m'][1] - box['x_m'][0]:.0f} m x "
                        f"{box['y_m'][1] - box['y_m'][0]:.0f} m): its wavenumber resolution\nsets the angular "
                        "resolution (grey: below 10⁻³ of the peak)")
            fig.text(0.38, 0.25, txt, fontsize=10, va="center")
    path = out / "fig4_spectra.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def plane_removed_error(pred, gt, x, y):
    """pred - gt with each frame's least-squares plane a + b x + c y removed (as whvs eval's
    rmse_plane_removed_m: the stereo error alone)."""
    err = np.full(pred.shape, np.nan)
    xx, yy = np.meshgrid(x - x[0], y - y[0])
    for t in range(pred.shape[0]):
        e = pred[t] - gt[t]
        ok = np.isfinite(e)
        if ok.sum() < 3:
            continue
        a = np.column_stack([np.ones(ok.sum()), xx[ok], yy[ok]])
        q, *_ = np.linalg.lstsq(a, e[ok], rcond=None)
        err[t][ok] = e[ok] - a @ q
    return err


def figure_uncertainty(unc, recs, out):
    """eta_std: its median map over the record (first run) and, for the runs with a ground truth,
    the share of cells within k sigma of the truth against k, beside a Gaussian's."""
    plt = _plt()
    fig, axs = plt.subplots(1, 2, figsize=(13, 5.4), constrained_layout=True)
    fig.suptitle("Uncertainty of η (eta_std of eta.nc, 1 σ)", fontsize=13)
    first = unc[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # cells without data in any frame stay NaN
        med = np.nanmedian(first["std"], axis=0)
    vmax = float(np.nanpercentile(med, 99)) if np.isfinite(med).any() else 1.0
    _field(axs[0], fig, first["x"], first["y"], med, "viridis", "median eta_std (m)", vmin=0, vmax=vmax)
    _label(axs[0], "a", f"median over {first['std'].shape[0]} frames: {first['run'].name}")
    ax = axs[1]
    k = np.linspace(0, 3, 61)
    ax.plot(k, [math.erf(v / math.sqrt(2)) for v in k], "k--", label="Gaussian")
    by_run = {u["run"]: u for u in unc}
    shown = 0
    for rc in recs:
        u = by_run.get(rc["run"])
        if u is None:
            continue
        nt = rc["pred"].shape[0]
        err = plane_removed_error(rc["pred"], rc["gt"], rc["x"], rc["y"])
        std = u["std"][:nt]
        ok = np.isfinite(err) & np.isfinite(std) & (std > 0)
        if not ok.any():
            continue
        z = np.abs(err[ok]) / std[ok]
        ax.plot(k, [(z <= v).mean() for v in k], "-", label=f"{rc['name']} ({(z <= 1).mean():.2f} within 1 σ)")
        shown += 1
    ax.axvline(1, color="0.7", lw=0.8)
    ax.axvline(2, color="0.7", lw=0.8)
    ax.set_xlabel("k")
    ax.set_ylabel("share of cells with |η − η_gt| ≤ k eta_std (plane removed)")
    ax.set_ylim(0, 1.01)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    _label(ax, "b", "calibration against the ground truth" if shown else "calibration: no ground truth given")
    path = out / "fig_uncertainty.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def _load_uncertainty(run_dirs, kinds):
    """eta_std(time, y, x) of the reconstruct runs whose eta.nc has it."""
    out = []
    for r in run_dirs:
        if kinds[r] != "reconstruct":
            continue
        path = r / "eta.nc"
        ds = _open(path, ETA_VARIABLES)
        with _reading(path):
            if "eta_std" not in ds.variables:
                ds.close()
                continue
            if tuple(ds["eta_std"].dims) != ("time", "y", "x"):
                dims = ", ".join(ds["eta_std"].dims)
                ds.close()
                raise ReportError(f"{path}: variable 'eta_std' has dimensions ({dims}), expected (time, y, x)")
            out.append({"run": r, "std": ds.eta_std.values.astype(np.float64), "x": ds.x.values, "y": ds.y.values})
        ds.close()
    return out


def figure5(runs, out):
    """Occlusion curves (metrics against the occluded fraction, one line per kind) and maps."""
    plt = _plt()
    fig, axs = plt.subplots(1, 4, figsize=(17, 4.6), constrained_layout=True)
    fig.suptitle("Fig. 5  Occlusions", fontsize=13)
    kinds = sorted({r["occlusion"][0] for r in runs if r["occlusion"][0] != "none"})
    for ax, key, label in ((axs[0], "r2", "η R²"), (axs[1], "rmse_m", "η RMSE (m)")):
        for kind in kinds:
            pts = sorted((r["occlusion"][1], r["metrics"][key]) for r in runs
                         if r["occlusion"][0] in (kind, "none"))
            ax.plot([100 * p[0] for p in pts], [p[1] for p in pts], "-o", label=kind)
        ax.set_xlabel("occluded fraction of the region (%)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, title="occlusion")
    _label(axs[0], "a", "R² against occlusion")
    _label(axs[1], "b", "RMSE against occlusion")
    worst = max(runs, key=lambda r: r["occlusion"][1])
    masks = sorted((worst["truth"] / "masks" / "cam0").glob("*.png"))
    if masks:
        import matplotlib.image as mpimg

        axs[2].imshow(mpimg.imread(masks[0]), cmap="gray")
        axs[2].set_xlabel("u (px)")
        axs[2].set_ylabel("v (px)")
    _label(axs[2], "c", f"cam0 occlusions (white), {worst['occlusion'][0]} {100 * worst['occlusion'][1]:.0f}%")
    mae = mae_map(worst["pred"], worst["gt"])
    _field(axs[3], fig, worst["x"], worst["y"], mae, "magma", "MAE (m)", vmin=0, vmax=float(np.nanpercentile(mae, 99)))
    _label(axs[3], "d", "MAE map of that run")
    path = out / "fig5_occlusion.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def figure6(vel, out):
    """vel: {path, summary, ds, eta (xarray dataset of the input)}."""
    plt = _plt()
    ds, s = vel["ds"], vel["summary"]
    eta = vel["eta"]
    nt = ds.sizes["time"]
    f0 = s["frames"]["first"]
    e = eta.eta.values[f0:f0 + nt]
    x, y, t = ds.x.values, ds.y.values, ds.time.values
    fig = plt.figure(figsize=(16, 9.6), constrained_layout=True)
    gs = fig.add_gridspec(2, 3)
    fig.suptitle(f"Fig. 6  Velocities from η: {vel['name']}  ({s['surface']['theory']} surface velocities, "
                 f"{s['surface']['time_derivative']}/{s['surface']['space_derivative']}, solver {s['subsurface']['solver']})",
                 fontsize=12)
    wmax = float(np.nanpercentile(np.abs(ds.w_s.values), 99.5))
    snaps = [int(round(q * (nt - 1))) for q in (0.25, 0.5, 0.75)] if nt >= 3 else list(range(nt))
    for k, it in enumerate(snaps[:2]):
        ax = fig.add_subplot(gs[0, k])
        _field(ax, fig, x, y, ds.w_s.values[it], "RdBu_r", "U_z at z = η (m s⁻¹)", -wmax, wmax, contour=e[it])
        _label(ax, "a" if k == 0 else "b", f"U_z at z = η, t = {t[it]:.2f} s")
        ax.text(0.0, -0.2, "η contours: thick +1σ, thin mean, dashed −1σ (crests thick)", transform=ax.transAxes,
                fontsize=8, color="0.25")
    # (c) surface velocity field
    it = snaps[-1]
    ax = fig.add_subplot(gs[0, 2])
    emax = float(np.nanpercentile(np.abs(e), 99.5))
    _field(ax, fig, x, y, e[it], "coolwarm", "η (m)", -emax, emax)
    step = max(1, int(round(max(len(x), len(y)) / 22)))
    U, V = ds.u_s.values[it][::step, ::step], ds.v_s.values[it][::step, ::step]
    q = ax.quiver(x[::step], y[::step], U, V, color="k", scale_units="xy",
                  scale=float(np.nanpercentile(np.hypot(U, V), 95)) / (step * (x[1] - x[0])) or 1.0, width=0.003)
    uref = float(np.nanpercentile(np.hypot(U, V), 95))
    ax.quiverkey(q, 0.75, -0.15, uref, f"arrow: {uref:.2f} m s⁻¹", labelpos="E", coordinates="axes",
                 fontproperties={"size": 8})
    _label(ax, "c", f"U_x, U_y at z = η on η, t = {t[it]:.2f} s")
    # (d) depth section at the middle row
    ax = fig.add_subplot(gs[1, 0:2])
    iy = len(y) // 2
    z = ds.z.values
    order = np.argsort(-z)
    zs = z[order]
    W = np.vstack([ds.w_s.values[it, iy], ds.w.values[it, order, iy, :]])
    Z2 = np.vstack([e[it, iy], np.repeat(zs[:, None], len(x), axis=1)])
    X2 = np.broadcast_to(x, Z2.shape)
    ok = np.isfinite(W).all(0) & np.isfinite(Z2).all(0)
    m = ax.pcolormesh(X2[:, ok], Z2[:, ok], W[:, ok], cmap="RdBu_r", vmin=-wmax, vmax=wmax, shading="gouraud")
    ax.plot(x, e[it, iy], "k-", lw=1.5, label="η (free surface, velocities at z = η)")
    for zz in zs:
        ax.axhline(zz, color="0.4", lw=0.6, ls=":")
    ax.plot([], [], color="0.4", lw=0.6, ls=":", label="depth levels (interpolated between)")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("z (m, up; 0 = mean sea level)")
    ax.legend(loc="lower right", fontsize=8)
    cb = fig.colorbar(m, ax=ax, shrink=0.9)
    cb.set_label("U_z (m s⁻¹)")
    ax.set_ylim(min(zs[-1], 0) - 0.1, float(np.nanmax(e[it, iy])) + 0.15)
    _label(ax, "d", f"U_z in a vertical section at Y = {y[iy]:.1f} m, t = {t[it]:.2f} s")
    # (e) metrics against the truth, or the decay with depth
    ax = fig.add_subplot(gs[1, 2])
    met = s.get("metrics")
    if met and met.get("levels"):
        names = list(met["levels"].keys())
        xs = np.arange(len(names))
        for c, (comp, col) in enumerate((("u", "C0"), ("v", "C1"), ("w", "C2"))):
            vals = [100 * met["levels"][n][comp]["interior"] for n in names]
            ax.bar(xs + (c - 1) * 0.27, vals, 0.27, color=col, label=f"{comp} (interior cells)")
        ax.set_xticks(xs)
        at_eta = "z=0" in names  # a truth with velocities at z = eta (whvs synth's u_s, v_s, w_s)
        surface = "z = η" if at_eta else "z = η (truth at 0)"
        ax.set_xticklabels([surface if n == "surface" else n.replace("z=", "z = ") + " m" for n in names], fontsize=8)
        ax.set_ylabel("relative RMSE (%)")
        ax.set_xlabel("level")
        ax.legend(fontsize=8)
        ax.grid(axis="y", alpha=0.3)
        theory = met.get("theory", "linear")
        _label(ax, "e", f"errors against the exact ({theory}) velocities")
    else:
        rms = [float(np.sqrt(np.nanmean(ds.w_s.values ** 2)))] + \
              [float(np.sqrt(np.nanmean(ds.w.values[:, k] ** 2))) for k in range(len(z))]
        ax.plot(rms, np.concatenate([[0.0], z]), "-o")
        ax.set_xlabel("rms U_z (m s⁻¹)")
        ax.set_ylabel("z (m)")
        ax.grid(alpha=0.3)
        _label(ax, "e", "decay of U_z with depth")
    path = out / "fig6_velocity.png"
    fig.savefig(path)
    plt.close(fig)
    return path


# ---------------------------------------------------------------------------------------------
# html


def _fmt(v, spec):
    try:
        return format(v, spec) if v is not None and np.isfinite(v) else "n/a"
    except (TypeError, ValueError):
        return str(v)


def write_html(out, sections, notes, numbers):
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>WHVS report</title>",
             "<style>body{font-family:sans-serif;max-width:1400px;margin:auto;padding:1em}"
             "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #bbb;padding:2px 8px;"
             "text-align:right}th{background:#eee}td:first-child{text-align:left}img{max-width:100%;"
             "border:1px solid #ccc}.note{color:#555}</style></head><body>",
             "<h1>WHVS report</h1>"]
    parts.append("<p>Inputs: " + ", ".join(f"<code>{html.escape(str(p))}</code>" for p in numbers["inputs"]) + "</p>")
    for title, table, img in sections:
        parts.append(f"<h2>{html.escape(title)}</h2>")
        if table:
            parts.append("<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in table[0]) + "</tr>")
            for row in table[1:]:
                parts.append("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>")
            parts.append("</table>")
        if img:
            parts.append(f"<p><a href='{img.name}'><img src='{img.name}' alt='{html.escape(title)}'></a></p>")
    if notes:
        parts.append("<h2>Not shown</h2><ul>" + "".join(f"<li class='note'>{html.escape(n)}</li>" for n in notes) + "</ul>")
    parts.append("<p class='note'>Made by <code>whvs report</code> (python/whvs/report.py); the numbers are also in "
                 "<a href='report.json'>report.json</a>.</p></body></html>")
    (out / "index.html").write_text("\n".join(parts))


# ---------------------------------------------------------------------------------------------
# main


# ---------------------------------------------------------------------------------------------
# the inputs, read and checked before anything is written


def _load_reconstructions(run_dirs, kinds, truth, notes):
    """The reconstruct runs with a ground truth: their eta, the truth's and the metrics."""
    recs = []
    for r in run_dirs:
        if kinds[r] != "reconstruct":
            continue
        t = find_truth(r, truth)
        if t is None:
            notes.append(f"Fig. 3 for {r}: no ground truth found (give --truth SYNTH, or run whvs eval RUN --truth "
                         "SYNTH first)")
            continue
        pred, gt, x, y, tt = load_reconstruction(r, t)
        try:
            metrics = eta_metrics(pred, gt)
        except ReportError as e:
            raise ReportError(f"{r / 'eta.nc'}: {e} ({t / 'gt' / 'eta.nc'})") from e
        summary = _read_json(r / "summary.json")
        ev_path = r / "eval.json"
        ev = _read_json(ev_path) if ev_path.exists() else None
        if ev is not None and "disparity" in ev:
            _get(ev, ev_path, "disparity", dict)
            if "epe_px" in ev["disparity"]:
                _get(ev, ev_path, "disparity.epe_px", null=True)
        recs.append({"run": r, "truth": t, "name": condition_name(t, r), "pred": pred, "gt": gt, "x": x, "y": y,
                     "t": tt, "metrics": metrics, "method": str(summary.get("method", "?")),
                     "occlusion": occlusion_of(t), "eval": ev, "summary": summary,
                     "files": [r / "eta.nc", t / "gt" / "eta.nc"]})
    return recs


# record.KEY of quality.json shown in the quality table: a number or null
QUALITY_NUMBERS = ("record_s", "frame_spacing_s", "footprint_coverage_median", "std_median_m",
                   "temporal_noise_median_m", "temporal_noise_wave_corrected_median_m", "omega_p_dt",
                   "uncertainty_median_m")


def _load_quality(run_dirs, kinds):
    """quality.json of the reconstruct runs that have one (whvs eval without --truth), with the fields
    of the quality table checked."""
    out = []
    for r in run_dirs:
        path = r / "quality.json"
        if kinds[r] != "reconstruct" or not path.exists():
            continue
        q = _read_json(path)
        _get(q, path, "record", dict)
        _get(q, path, "record.frames", int)
        _get(q, path, "record.frames_reconstructed", int)
        _get(q, path, "record.std_flagged_frames", list)
        for key in QUALITY_NUMBERS:
            _get(q, path, "record." + key, null=True)
        if _get(q, path, "record.photometric", dict, null=True) is not None:
            _get(q, path, "record.photometric.zncc_median", null=True)
        if _get(q, path, "record.left_right", dict, null=True) is not None:
            _get(q, path, "record.left_right.median_abs_px", null=True)
            _get(q, path, "record.left_right.consistent_fraction", null=True)
        if _get(q, path, "record.dispersion.computed", bool):
            _get(q, path, "record.dispersion.shell_energy_fraction", null=True)
        else:
            _get(q, path, "record.dispersion.reason", str)
        out.append({"run": r, "path": path, "record": q["record"]})
    return out


def quality_table(quality):
    """The rows of the quality table (header first) of the loaded quality.json files."""
    table = [["run", "frames", "record (s)", "footprint coverage", "std(η) (m)", "frames off [0.75, 1.33]×",
              "temporal noise (m)", "wave-corrected (m)", "ω_p Δt", "ZNCC median", "left-right median (px)",
              "left-right within 1 px", "median η_std (m)", "dispersion-shell share"]]
    for q in quality:
        rec = q["record"]
        d, ph, lr = rec["dispersion"], rec.get("photometric") or {}, rec.get("left_right") or {}
        share = lr.get("consistent_fraction")
        cov = rec["footprint_coverage_median"]
        table.append([q["run"].name, f"{rec['frames_reconstructed']} / {rec['frames']}", _fmt(rec["record_s"], ".1f"),
                      _fmt(None if cov is None else 100 * cov, ".1f") + "%", _fmt(rec["std_median_m"], ".4f"),
                      len(rec["std_flagged_frames"]), _fmt(rec["temporal_noise_median_m"], ".4f"),
                      _fmt(rec["temporal_noise_wave_corrected_median_m"], ".4f"), _fmt(rec["omega_p_dt"], ".3f"),
                      _fmt(ph.get("zncc_median"), ".3f"), _fmt(lr.get("median_abs_px"), ".3f"),
                      _fmt(None if share is None else 100 * share, ".1f") + ("%" if share is not None else ""),
                      _fmt(rec["uncertainty_median_m"], ".4f"),
                      _fmt(d["shell_energy_fraction"], ".3f") if d["computed"] else f"n/a: {d['reason']}"])
    return table


def _load_study(r):
    """study.json of a whvs study occlusion folder, with the fields of its table checked."""
    path = r / "study.json"
    st = _read_json(path)
    rows = _get(st, path, "rows", list)
    for i, row in enumerate(rows):
        at = f"rows[{i}]."
        if not isinstance(row, dict):
            raise ReportError(f"{path}: \"rows[{i}]\" is {_json_type(row)}, expected an object")
        _get(row, path, "pattern", str, at=at)
        _get(row, path, "method", str, at=at)
        _get(row, path, "ratio", at=at)
        for part in ("vs_sv0", "vs_truth"):
            for where in ("all", "occluded", "visible"):
                _get(row, path, f"{part}.{where}.mean_abs_m", null=True, at=at)
        _get(row, path, "coverage.occluded", null=True, at=at)
    return st


def _load_spectrum(r):
    """spectrum.json and spectrum.nc of a whvs spectrum folder, checked for what Fig. 4 draws."""
    jp, ncp = r / "spectrum.json", r / "spectrum.nc"
    j = _read_json(jp)
    for key in ("parameters.fp_hz", "parameters.hm0_m", "welch.confidence_level", "input.duration_s"):
        _get(j, jp, key)
    _get(j, jp, "input.frames", int)
    for key in ("parameters.tp_s", "parameters.tail.equilibrium.exponent", "parameters.tail.saturation.exponent"):
        _get(j, jp, key, null=True)
    if _has(j, "input.file"):
        _get(j, jp, "input.file", str)
    if "comparison" in j:
        _get(j, jp, "comparison", dict)
        for key in ("comparison.hs_error_pct", "comparison.fp_error_pct"):
            _get(j, jp, key)
        if "psd" in j["comparison"]:
            _get(j, jp, "comparison.psd", dict)
    if "spectrum_3d" in j:
        _get(j, jp, "spectrum_3d", dict)
        if "peak_band" in j["spectrum_3d"]:
            _get(j, jp, "spectrum_3d.peak_band", dict)
    one_d = {"f": ("f",), "psd": ("f",), "psd_ci_lo": ("f",), "psd_ci_hi": ("f",)}
    ds = _open(ncp, one_d)
    optional = {"psd_reference": ("f",), "S_theta_f": ("theta", "f3d"), "S_theta_f_reference": ("theta", "f3d")}
    need = dict(one_d)
    for name, dims in optional.items():
        if name in ds.variables:
            need[name] = dims
    if "S_theta_f" in ds.variables:
        need.update({"theta": ("theta",), "f3d": ("f3d",)})
    if "S_theta_f_reference" in ds.variables:
        need["S_theta_f_residual"] = ("theta", "f3d")
    ds = _open(ncp, need)
    inp = _input_spectrum(j)
    files = [jp, ncp] + ([pathlib.Path(j["input"]["file"]).parent / "spectrum.json"] if inp is not None else [])
    return {"path": r, "json": j, "ds": ds, "name": r.name, "input_spectrum": inp, "files": files}


def _load_velocity(r, notes):
    """summary.json, velocity.nc and the eta.nc it read of a whvs velocity folder; None (and a
    note) when that eta.nc is gone."""
    sp = r / "summary.json"
    s = _read_json(sp)
    eta_path = pathlib.Path(_get(s, sp, "input", str))
    _get(s, sp, "frames.first", int)
    _get(s, sp, "frames.count", int)
    _get(s, sp, "frames.dt_s")
    for key in ("surface.theory", "surface.time_derivative", "surface.space_derivative", "subsurface.solver"):
        _get(s, sp, key, str)
    _get(s, sp, "surface.time_integral_cutoff_hz", null=True)
    _get(s, sp, "subsurface.lambda", null=True)
    if _has(s, "metrics"):
        _get(s, sp, "metrics", dict)
        if _has(s, "metrics.levels"):
            for level, v in _get(s, sp, "metrics.levels", dict).items():
                at = f"metrics.levels.{level}."
                if not isinstance(v, dict):
                    raise ReportError(f"{sp}: \"{at[:-1]}\" is {_json_type(v)}, expected an object")
                for c in "uvw":
                    _get(v, sp, f"{c}.all", at=at)
                    _get(v, sp, f"{c}.interior", at=at)
                _get(v, sp, "w.rms_truth", null=True, at=at)
    if not eta_path.exists():
        notes.append(f"Fig. 6: the input of {r} ({eta_path}) is gone")
        return None
    surface = ("time", "y", "x")
    ds = _open(r / "velocity.nc", {"x": ("x",), "y": ("y",), "z": ("z",), "time": ("time",), "u_s": surface,
                                   "v_s": surface, "w_s": surface, "w": ("time", "z", "y", "x")})
    eta = _open(eta_path, ETA_VARIABLES)
    return {"path": r, "summary": s, "ds": ds, "eta": eta, "name": r.name,
            "files": [sp, r / "velocity.nc", eta_path]}


# ---------------------------------------------------------------------------------------------
# the report folder: written whole into OUT.partial, then renamed to OUT

OUTPUT_MARKER = ".whvs-output"  # as the C++ commands' (core/fs.h kOutputMarker)


def _version():
    try:
        from . import __version__

        return __version__
    except ImportError:
        return "unknown"


def _norm(path):
    """`path` absolute, lexically normal, the existing part resolved through symbolic links."""
    return pathlib.Path(os.path.realpath(os.path.abspath(path)))


def _within(inner, outer):
    return inner == outer or outer in inner.parents


def is_report_folder(path):
    """True when `path` is a folder that whvs report wrote (its marker names the command report)."""
    marker = pathlib.Path(path) / OUTPUT_MARKER
    try:
        j = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return False
    return isinstance(j, dict) and j.get("tool") == "whvs" and j.get("command") == "report"


def _check_out(out, inputs):
    """Refuses a report folder that is or contains an input, or that exists and is not a report
    folder that whvs report wrote (only such a folder is replaced)."""
    o = _norm(out)
    for i in inputs:
        n = _norm(i)
        if o == n:
            raise ReportError(f"{out}: the report folder is the input {i}; give another --out")
        if _within(n, o):
            raise ReportError(f"{out}: the report folder contains the input {i}; give another --out")
    if os.path.lexists(o) and not (o.is_dir() and is_report_folder(o)):
        raise ReportError(f"{out}: exists and is not a report folder that whvs report wrote (no {OUTPUT_MARKER} "
                          "marker of whvs report in it); give another --out or remove it yourself")
    return o


def _write_folder(out, fill):
    """fill(partial) writes the report into OUT.partial (fresh, with the marker first), which then
    replaces OUT; on any error the partial folder (and any parent folder made for it) is removed,
    so that OUT is never half-written and an earlier report stays whole."""
    partial = out.with_name(out.name + ".partial")
    if os.path.lexists(partial):
        if not (partial.is_dir() and is_report_folder(partial)):
            raise ReportError(f"{partial}: exists and was not left by whvs report; remove it yourself or give "
                              "another --out")
        shutil.rmtree(partial)
    made = partial.parent
    while not made.parent.exists() and made.parent != made:
        made = made.parent
    made = made if not made.exists() else None  # the first parent folder made here
    try:
        partial.mkdir(parents=True)
        (partial / OUTPUT_MARKER).write_text(json.dumps({"tool": "whvs", "command": "report",
                                                         "version": _version()}) + "\n")
        result = fill(partial)
        if os.path.lexists(out):
            aside = out.with_name(f"{out.name}.replaced.{os.getpid()}")
            shutil.rmtree(aside, ignore_errors=True)
            os.rename(out, aside)
            try:
                os.rename(partial, out)
            except BaseException:
                os.rename(aside, out)
                raise
            shutil.rmtree(aside, ignore_errors=True)
        else:
            os.rename(partial, out)
        return result
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        if made is not None:
            shutil.rmtree(made, ignore_errors=True)
        raise


# ---------------------------------------------------------------------------------------------
# main


def make_report(run_dirs, out=None, truth=None, quiet=False):
    """Makes the report; returns {"figures": [paths], "notes": [...], "out": path}.

    Every input is read and checked before anything is written; a bad one is a ReportError that
    names the file and what was expected, and leaves no report folder behind."""
    run_dirs = [pathlib.Path(r) for r in run_dirs]
    if not run_dirs:
        raise ReportError("give at least one run folder")
    for r in run_dirs:
        if not r.exists():
            raise ReportError(f"{r}: no such folder")
    kinds = {r: classify(r) for r in run_dirs}
    out = pathlib.Path(out) if out else run_dirs[0] / "report"
    load_notes = []
    recs = _load_reconstructions(run_dirs, kinds, truth, load_notes)
    quality = _load_quality(run_dirs, kinds)
    unc = _load_uncertainty(run_dirs, kinds)
    studies = [(r, _load_study(r)) for r in run_dirs if kinds[r] == "study"]
    specs = [_load_spectrum(r) for r in run_dirs if kinds[r] == "spectrum"]
    vel_runs = [r for r in run_dirs if kinds[r] == "velocity"]
    vel_notes = []
    vel = _load_velocity(vel_runs[0], vel_notes) if vel_runs else None
    inputs = list(run_dirs) + [rc["truth"] for rc in recs] + [f for s in specs for f in s["files"]] + \
        (vel["files"] if vel else [])
    target = _check_out(out, inputs)

    figures, notes = _write_folder(
        target, lambda partial: _draw(run_dirs, kinds, recs, studies, specs, vel, load_notes, vel_notes, partial,
                                      quality, unc))
    figures = [out / p.name for p in figures]
    if not quiet:
        for p in figures:
            print(f"whvs report: {p}")
        for n in notes:
            print(f"whvs report: skipped: {n}")
        print(f"whvs report: {out / 'index.html'}")
    return {"figures": figures, "notes": notes, "out": out}


def _draw(run_dirs, kinds, recs, studies, specs, vel, load_notes, vel_notes, out, quality=(), unc=()):
    """The figures, report.json and index.html into `out`; returns (figure paths, notes)."""
    notes, sections, figures = list(load_notes), [], []
    numbers = {"inputs": [str(r) for r in run_dirs]}

    # the quality indicators without ground truth (quality.json of whvs eval)
    if quality:
        sections.append(("Quality without ground truth (whvs eval, quality.json)", quality_table(quality), None))
        numbers["quality"] = [{"run": str(q["run"]), "record": q["record"]} for q in quality]
    elif any(k == "reconstruct" for k in kinds.values()):
        notes.append("Quality without ground truth: no quality.json in the reconstruct runs (whvs eval RUN writes it)")

    # the uncertainty of eta (eta_std of eta.nc): its map, and its calibration where a truth is given
    if unc:
        pu = figure_uncertainty(unc, recs, out)
        figures.append(pu)
        tu = [["run", "frames", "median eta_std (m)"]] + \
             [[u["run"].name, u["std"].shape[0], _fmt(float(np.nanmedian(u["std"])) if np.isfinite(u["std"]).any()
                                                       else None, ".4f")] for u in unc]
        sections.append(("Uncertainty of η (eta_std)", tu, pu))

    # Fig. 3 (and 5)
    if recs:
        with _reading(*[f for rc in recs for f in rc["files"]]):
            p = figure3(recs, out)
        figures.append(p)
        table = [["condition", "frames", "R²", "RMSE (m)", "NRMSE", "MAE (m)", "bias (m)", "Hs (m)", "Hs truth (m)",
                  "Hs error", "disparity EPE (px)", "s per frame"]]
        for rc in recs:
            m = rc["metrics"]
            ev = (rc["eval"] or {}).get("disparity", {})
            sec = rc["summary"].get("seconds_per_frame")
            per_frame = sum(v for v in sec.values() if isinstance(v, (int, float))) if isinstance(sec, dict) else None
            table.append([rc["name"], rc["pred"].shape[0], _fmt(m["r2"], ".3f"), _fmt(m["rmse_m"], ".4f"),
                          _fmt(m["nrmse"], ".3f"), _fmt(m["mae_m"], ".4f"), _fmt(m["bias_m"], "+.4f"),
                          _fmt(m["hs_pred_m"], ".3f"), _fmt(m["hs_gt_m"], ".3f"), _fmt(m["hs_error_pct"], "+.1f") + "%",
                          _fmt(ev.get("epe_px"), ".3f"), _fmt(per_frame, ".2f")])
        numbers["fig3"] = [{"run": str(rc["run"]), "truth": str(rc["truth"]), **rc["metrics"]} for rc in recs]
        sections.append(("Fig. 3: surface elevation against the ground truth", table, p))
        occ = {rc["occlusion"][1] for rc in recs}
        if len(occ) >= 2 and any(o > 0 for o in occ):
            with _reading(*[f for rc in recs for f in rc["files"]]):
                p5 = figure5(recs, out)
            figures.append(p5)
            t5 = [["condition", "occlusion", "fraction", "R²", "RMSE (m)"]] + \
                 [[rc["name"], rc["occlusion"][0], f"{100 * rc['occlusion'][1]:.0f}%", _fmt(rc["metrics"]["r2"], ".3f"),
                   _fmt(rc["metrics"]["rmse_m"], ".4f")] for rc in recs]
            sections.append(("Fig. 5: occlusions", t5, p5))
        else:
            notes.append("Fig. 5 (occlusions): needs reconstructions of synthetic runs with different occlusion ratios "
                         "(whvs synth --occlusion ... --occlusion-ratio R); not in these inputs")
    else:
        notes.append("Fig. 3 (elevation against the truth): no whvs reconstruct run with a ground truth in the inputs")
        notes.append("Fig. 5 (occlusions): no reconstruct runs in the inputs")

    # Fig. 5 of a `whvs study occlusion` folder: its own figures and table (made by the study)
    for r, st in studies:
        prefix = "" if len(studies) == 1 else f"{r.name}_"
        table = [["pattern", "ratio", "method", "mean |Δη| vs SV₀ (mm)", "occluded", "visible",
                  "mean |η − η_true| (mm)", "occluded", "visible", "coverage occluded"]]
        mm = lambda v: _fmt(None if v is None else 1000 * v, ".1f")
        for row in st["rows"]:
            a, t = row["vs_sv0"], row["vs_truth"]
            table.append([row["pattern"], f"{100 * row['ratio']:.0f}%", row["method"], mm(a["all"]["mean_abs_m"]),
                          mm(a["occluded"]["mean_abs_m"]), mm(a["visible"]["mean_abs_m"]), mm(t["all"]["mean_abs_m"]),
                          mm(t["occluded"]["mean_abs_m"]), mm(t["visible"]["mean_abs_m"]),
                          _fmt(row["coverage"]["occluded"], ".2f")])
        for name, title in (("fig5c_error_vs_ratio.png", "Fig. 5c: occlusion study, error against the ratio"),
                            ("fig5d_error_maps.png", "Fig. 5d: occlusion study, error maps")):
            if not (r / name).exists():
                notes.append(f"{title}: {r / name} missing")
                continue
            dst = out / f"{prefix}{name}"
            shutil.copyfile(r / name, dst)
            figures.append(dst)
            sections.append((f"{title} ({r})", table if name.startswith("fig5c") else None, dst))
        numbers.setdefault("fig5_study", []).append({"study": str(r), "rows": st["rows"], "non_overlap": st.get("non_overlap"),
                                                     "goals": st.get("goals")})
    if studies:
        notes[:] = [n for n in notes if not n.startswith("Fig. 5 (occlusions)")]

    # Fig. 4
    if specs:
        files = [f for s in specs for f in s["files"]]
        with _reading(*files):
            p = figure4(specs, out)
        figures.append(p)
        table = [["record", "frames", "duration (s)", "Hm0 (m)", "fp (Hz)", "Tp (s)", "tail eq. exp.", "tail sat. exp.",
                  "mean dir. (deg)", "Hs error", "fp error", "PSD R²"]]
        with _reading(*files):
            for s in specs:
                j = s["json"]
                pa = j["parameters"]
                c = j.get("comparison", {})
                d = j.get("spectrum_3d", {}).get("peak_band", {})
                table.append([s["name"], j["input"]["frames"], _fmt(j["input"]["duration_s"], ".0f"),
                              _fmt(pa["hm0_m"], ".3f"), _fmt(pa["fp_hz"], ".4f"), _fmt(pa["tp_s"], ".2f"),
                              _fmt(pa["tail"]["equilibrium"]["exponent"], ".2f"),
                              _fmt(pa["tail"]["saturation"]["exponent"], ".2f"),
                              _fmt(d.get("mean_direction_deg"), ".1f"),
                              (_fmt(c["hs_error_pct"], "+.1f") + "%") if c else "n/a",
                              (_fmt(c["fp_error_pct"], "+.1f") + "%") if c else "n/a",
                              _fmt(s.get("psd_agreement", {}).get("r2") if s is specs[0] else
                                   c.get("psd", {}).get("r2"), ".3f")])
        numbers["fig4"] = [{"run": str(s["path"]), "parameters": {k: v for k, v in s["json"]["parameters"].items()
                                                                   if k != "tail"},
                            "comparison": s["json"].get("comparison"), "psd_agreement": s.get("psd_agreement")}
                           for s in specs]
        sections.append(("Fig. 4: wave spectra", table, p))
    else:
        notes.append("Fig. 4 (spectra): no whvs spectrum run in the inputs (whvs spectrum ETA.nc --out DIR "
                     "[--reference GT.nc]; needs at least --segment frames)")

    # Fig. 6
    notes.extend(vel_notes)
    if vel is not None:
        s = vel["summary"]
        with _reading(*vel["files"]):
            p = figure6(vel, out)
        figures.append(p)
        table = [["level", "u rel. RMSE (all / interior)", "v", "w", "rms w truth (m s⁻¹)"]]
        for lvl, v in (s.get("metrics", {}) or {}).get("levels", {}).items():
            table.append([lvl] + [f"{100 * v[c]['all']:.1f}% / {100 * v[c]['interior']:.1f}%" for c in "uvw"] +
                         [_fmt(v["w"]["rms_truth"], ".4f")])
        if len(table) == 1:
            table = [["frames", "dt (s)", "f_c (Hz)", "lambda"],
                     [s["frames"]["count"], s["frames"]["dt_s"], _fmt(s["surface"]["time_integral_cutoff_hz"], ".3f"),
                      _fmt(s["subsurface"]["lambda"], ".3g")]]
        numbers["fig6"] = {"run": str(vel["path"]), "metrics": s.get("metrics"), "surface": s["surface"],
                           "subsurface": s["subsurface"]}
        sections.append(("Fig. 6: velocities", table, p))
    elif not vel_notes:
        notes.append("Fig. 6 (velocities): no whvs velocity run in the inputs (whvs velocity ETA.nc --out DIR [--truth SYNTH])")

    for r, k in kinds.items():
        if k == "synth":
            notes.append(f"{r}: a whvs synth folder is a ground truth; give it as --truth of a reconstruction")
    numbers["notes"] = notes
    numbers["figures"] = [p.name for p in figures]

    def clean(o):
        if isinstance(o, float) and not math.isfinite(o):
            return None
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        if isinstance(o, (np.floating, np.integer)):
            return clean(o.item())
        return o

    (out / "report.json").write_text(json.dumps(clean(numbers), indent=1))
    write_html(out, sections, notes, numbers)
    return figures, notes


class _ArgumentParser(argparse.ArgumentParser):
    """argparse with its usage errors as ReportError (whvs: error: ..., exit code 1)."""

    def error(self, message):
        raise ReportError(f"{message} (see whvs report --help)")


def main(argv=None):
    ap = _ArgumentParser(prog="whvs report", description=__doc__.split("\n\n")[0],
                         formatter_class=argparse.RawDescriptionHelpFormatter,
                         epilog="\n\n".join(__doc__.split("\n\n")[1:]))
    ap.add_argument("runs", nargs="+", help="run folders (whvs reconstruct, spectrum, velocity outputs)")
    ap.add_argument("--truth", help="whvs synth folder: the ground truth of the reconstruct runs "
                                    "(default: from RUN/eval.json)")
    ap.add_argument("--out", "-o", help="report folder (default: FIRST_RUN/report); an existing one is replaced "
                                        "only when whvs report wrote it")
    ap.add_argument("--quiet", "-q", action="store_true", help="print nothing on success")
    try:
        a = ap.parse_args(argv)
        make_report(a.runs, a.out, a.truth, a.quiet)
    except ReportError as e:
        print("whvs: error: " + str(e).replace("\n", " "), file=sys.stderr)
        return 1
    except Exception as e:  # noqa: BLE001 - one line, never a traceback
        print(f"whvs: error: report: {type(e).__name__}: {_brief(e)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
