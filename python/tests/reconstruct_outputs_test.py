"""Outputs of `whvs reconstruct` on the small synthetic run (conftest: 12 frames at 8 Hz, the
default rig at a quarter of its resolution: 614 x 514 px, f = 615 px, baseline 2.03 m, sea
10-32 m away), checked against the run's exact ground truth.

Known answers and tolerances:
- eta.nc is CF: coordinates time (s), x, y (m), eta in m, valid_fraction = the fraction of
  finite cells (exactly, up to float rounding).
- Disparity: SGBM on this sea reads a median |d - d_gt| of 0.61-0.68 px per frame here
  (measured; SGBM's 5-path mode is about 0.6 px low on the tilted sea, see README), so the
  test requires the median below 1 px, and at least 75% of the region's pixels with a value
  in both (measured 82-83%).
- Points (PLY, sea frame): they lie about Z = 0 (|median Z| < 0.06 m; the mean of eta over
  a 22 m footprint moves by a few cm with the long waves, measured <= 0.032 m), and their
  spread is the sea's plus the stereo noise: dZ = Z^2 dd / (f B) = 0.32 m per px of
  disparity error at 20 m here, i.e. about 0.2 m for 0.6 px, so std(Z) should be
  sqrt(0.09^2 + 0.2^2) = 0.22 m = 2.5 x the ground-truth eta std (measured 0.22-0.25 m vs
  0.087-0.093 m). Required: between 1x (noise only adds variance; 0.9 for sampling) and 4x.
"""
import numpy as np
import netCDF4
import xarray as xr

NFRAMES = 12


def read_pfm(path):
    """A PFM disparity: header 'Pf' (one channel), 'W H', scale (< 0: little endian),
    rows stored bottom to top; returned top row first."""
    with open(path, "rb") as f:
        assert f.readline().strip() == b"Pf", path
        w, h = map(int, f.readline().split())
        scale = float(f.readline())
        data = np.frombuffer(f.read(), dtype="<f4" if scale < 0 else ">f4")
    assert data.size == w * h, path
    return np.flipud(data.reshape(h, w))


def read_ply(path):
    """Vertices (x, y, z float32) of a binary little-endian PLY."""
    with open(path, "rb") as f:
        assert f.readline().strip() == b"ply", path
        n, props = None, []
        while True:
            line = f.readline().strip()
            if line.startswith(b"format"):
                assert line.split()[1] == b"binary_little_endian", line
            elif line.startswith(b"element vertex"):
                n = int(line.split()[2])
            elif line.startswith(b"property"):
                props.append(line.split()[1:])
            elif line == b"end_header":
                break
        assert props[:3] == [[b"float", b"x"], [b"float", b"y"], [b"float", b"z"]], props
        data = np.frombuffer(f.read(n * 4 * len(props)), dtype="<f4").reshape(n, len(props))
    return data[:, :3]


def test_eta_nc_is_cf_with_units_and_valid_fraction(reconstruct_run):
    _, out = reconstruct_run
    with netCDF4.Dataset(out / "eta.nc") as nc:
        assert nc["eta"].dimensions == ("time", "y", "x")
        assert nc["eta"].units == "m"
        assert nc["time"].units == "s" and nc["x"].units == "m" and nc["y"].units == "m"
        assert nc.Conventions == "CF-1.8"
    ds = xr.open_dataset(out / "eta.nc", decode_timedelta=False)
    assert ds.sizes["time"] == NFRAMES
    np.testing.assert_allclose(ds.time.values, np.arange(NFRAMES) / 8.0, atol=1e-9)
    assert {"time", "x", "y"} <= set(ds.coords)
    finite = np.isfinite(ds.eta.values).mean(axis=(1, 2))
    np.testing.assert_allclose(ds.valid_fraction.values, finite, atol=1e-6)
    assert (ds.status.values == 1).all()


def test_disparities_agree_with_ground_truth(reconstruct_run):
    run, out = reconstruct_run
    for t in range(NFRAMES):
        d = read_pfm(out / "disparity" / f"{t:06d}.pfm")
        gt = read_pfm(run / "gt" / "disparity" / f"{t:06d}.pfm")
        assert d.shape == gt.shape == (514, 614)
        both = np.isfinite(d) & np.isfinite(gt)
        assert both.sum() >= 0.75 * np.isfinite(gt).sum(), t
        err = np.abs(d - gt)[both]
        assert np.median(err) < 1.0, (t, np.median(err))


def test_point_clouds_lie_on_the_sea(reconstruct_run):
    run, out = reconstruct_run
    gt = xr.open_dataset(run / "gt" / "eta.nc", decode_timedelta=False)
    for t in range(NFRAMES):
        p = read_ply(out / "points" / f"{t:06d}.ply")
        assert len(p) > 50000, t
        assert np.isfinite(p).all()
        z = p[:, 2]
        gt_std = float(np.nanstd(gt.eta.isel(time=t).where(gt.valid == 1).values))
        assert abs(np.median(z)) < 0.06, (t, np.median(z))
        ratio = z.std() / gt_std
        assert 0.9 < ratio < 4.0, (t, z.std(), gt_std)
        # Points are in the grid's footprint (sea frame: X 10-33 m ahead, |Y| < 12 m).
        assert np.percentile(p[:, 0], 1) > 8 and np.percentile(p[:, 0], 99) < 36, t
        assert np.abs(np.percentile(p[:, 1], [1, 99])).max() < 14, t


def plane_removed_error(eta, gt, x, y):
    """eta - gt with each frame's least-squares plane a + b x + c y removed (as `whvs eval`)."""
    err = np.full(eta.shape, np.nan)
    X, Y = np.meshgrid(x, y)
    for t in range(eta.shape[0]):
        e = eta[t] - gt[t]
        ok = np.isfinite(e)
        A = np.column_stack([np.ones(ok.sum()), X[ok], Y[ok]])
        q, *_ = np.linalg.lstsq(A, e[ok], rcond=None)
        err[t][ok] = e[ok] - A @ q
    return err


def test_eta_std_is_an_ancillary_variable_that_describes_the_error(reconstruct_run):
    """eta_std (1 sigma, m) is given exactly where eta is, positive, CF-linked to eta, and on
    this held-out rig (the small scene; the calibration used the full-resolution A1 record) the
    error with the plane removed lies within 1 sigma in 0.45-0.85 of the cells and within 2
    sigma in >= 0.75 (a calibrated Gaussian claim: 0.68 and 0.95; the open-sea records of
    docs/methods.md read 0.67-0.75 and 0.91-0.96, the scenes with rocks and hulls 0.56-0.61)."""
    run, out = reconstruct_run
    with netCDF4.Dataset(out / "eta.nc") as nc:
        assert nc["eta"].ancillary_variables == "eta_std"
        assert nc["eta_std"].units == "m"
        assert nc["eta_std"].dimensions == ("time", "y", "x")
        assert "standard_error" in nc["eta_std"].standard_name
    ds = xr.open_dataset(out / "eta.nc", decode_timedelta=False)
    gt = xr.open_dataset(run / "gt" / "eta.nc", decode_timedelta=False)
    eta, std = ds.eta.values, ds.eta_std.values
    assert (np.isfinite(eta) == np.isfinite(std)).all()
    assert (std[np.isfinite(std)] > 0).all()
    err = plane_removed_error(eta, gt.eta.values[:eta.shape[0]], ds.x.values, ds.y.values)
    ok = np.isfinite(err)
    z = np.abs(err[ok]) / std[ok]
    within1, within2 = (z <= 1).mean(), (z <= 2).mean()
    assert 0.45 <= within1 <= 0.85, within1
    assert within2 >= 0.75, within2


def test_disparity_sigma_and_the_photometric_summary(reconstruct_run):
    """--write-disparity also writes each map's 1-sigma uncertainty (px); summary.json has the
    photometric check per frame: fine-texture ZNCC of the warped right view (the sea's texture
    is partly view-dependent reflection, so well below 1: measured 0.5-0.6 on the renders), and
    the median sigma_d (the model's noise floor times the calibration 6: 0.5-1 px here)."""
    import json
    _, out = reconstruct_run
    d = read_pfm(out / "disparity" / "000000.pfm")
    s = read_pfm(out / "disparity_sigma" / "000000.pfm")
    assert s.shape == d.shape
    # within the judged region (the box of the finite sigmas) nearly every disparity has one
    rows, cols = np.nonzero(np.isfinite(s))
    box = (slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1))
    assert np.isfinite(s[box]).sum() >= 0.9 * np.isfinite(d[box]).sum()
    assert not (np.isfinite(s) & ~np.isfinite(d)).any()
    summary = json.loads((out / "summary.json").read_text())
    # the sea plane's own uncertainty, apart from eta_std: the standard error of the mean of the
    # calibration pass's 12 planes, whose heights move by a few cm with the long waves over a
    # 22 m footprint (so about 0.01 m; between 0 and 0.05 m required)
    pu = summary["plane_uncertainty"]
    assert pu["planes"] == NFRAMES
    assert 0 < pu["height_at_grid_centre"] < 0.05, pu
    assert 0 <= pu["tilt_deg"] < 0.2, pu
    frames = summary["frames"]
    for f in frames:
        p = f["photometric"]
        assert p["pixels"] > 10000
        assert 0.2 < p["zncc_median"] < 0.95, p
        assert 0 <= p["zncc_low_fraction"] <= 1
        assert 0.1 < p["sigma_d_median_px"] < 3.0, p
