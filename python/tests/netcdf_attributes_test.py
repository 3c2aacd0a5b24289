"""Every NetCDF file the tool writes opens with xarray.open_dataset with named dimensions,
coordinates, and units + long_name on every variable (what the README's Python section shows)."""
import numpy as np
import pytest
import xarray as xr

# the unit each variable must carry (CF / UDUNITS strings)
UNITS = {
    "time": "s", "x": "m", "y": "m", "z": "m", "eta": "m", "valid": "1", "valid_fraction": "1", "status": "1",
    "u": "m s-1", "v": "m s-1", "w": "m s-1", "u_s": "m s-1", "v_s": "m s-1", "w_s": "m s-1",
    "f": "Hz", "f3d": "Hz", "theta": "degree", "psd": "m2 Hz-1", "psd_ci_lo": "m2 Hz-1", "psd_ci_hi": "m2 Hz-1",
    "psd_reference": "m2 Hz-1", "S_theta_f": "m2 Hz-1 degree-1", "S_theta_f_reference": "m2 Hz-1 degree-1",
    "S_theta_f_residual": "m2 Hz-1 degree-1", "S_f_3d": "m2 Hz-1", "S_f_shell": "m2 Hz-1",
    "kx": "rad m-1", "ky": "rad m-1", "S_kf": "m2 (rad m-1)-2 Hz-1",
}


def check_cf(path, dims, coords):
    ds = xr.open_dataset(path, decode_timedelta=False)
    for d in dims:
        assert d in ds.sizes, f"{path}: no dimension {d}"
    for c in coords:
        assert c in ds.coords, f"{path}: {c} is not a coordinate"
    # --wass-compat adds WASS's own gridded.nc layout (dimensions count, X, Y; scale), whose
    # attributes are WASS's (pipeline/wass_compat.h); the CF variables are all the others
    wass = {"count", "X", "Y"}
    cf_vars = [n for n, v in ds.variables.items() if not (set(v.dims) & wass) and n != "scale"]
    for n in cf_vars:
        v = ds.variables[n]
        assert "long_name" in v.attrs and v.attrs["long_name"], f"{path}: {n} has no long_name"
        assert "units" in v.attrs, f"{path}: {n} has no units"
        if n in UNITS:
            assert v.attrs["units"] == UNITS[n], f"{path}: {n} in {v.attrs['units']!r}, expected {UNITS[n]!r}"
    return ds


def test_reconstruct_eta_nc(reconstruct_run):
    _, out = reconstruct_run
    ds = check_cf(out / "eta.nc", ["time", "y", "x"], ["time", "y", "x"])
    assert ds.eta.dims == ("time", "y", "x")
    assert ds.plane.dims == ("time", "plane_coefficient") and "comment" in ds.plane.attrs


def test_synth_ground_truth(synth_run):
    run, _ = synth_run
    ds = check_cf(run / "gt" / "eta.nc", ["time", "y", "x"], ["time", "y", "x"])
    assert set(np.unique(ds.valid.values)) <= {0, 1}
    v = check_cf(run / "gt" / "velocity.nc", ["time", "z", "y", "x"], ["time", "z", "y", "x"])
    assert v.w.dims == ("time", "z", "y", "x")
    assert v.z.attrs["positive"] == "up"


def test_spectrum_nc(sea_spectrum):
    alone, ref = sea_spectrum
    ds = check_cf(alone / "spectrum.nc", ["f", "f3d", "theta"], ["f", "f3d", "theta"])
    assert ds.psd.dims == ("f",) and ds.S_theta_f.dims == ("theta", "f3d")
    r = check_cf(ref / "spectrum.nc", ["f"], ["f"])
    # the record against itself: the reference PSD is the PSD, the residual is zero
    np.testing.assert_allclose(r.psd_reference.values, r.psd.values, rtol=1e-12)
    assert float(np.abs(r.S_theta_f_residual).max()) == 0.0


def test_velocity_nc(sea_velocity):
    ds = check_cf(sea_velocity / "velocity.nc", ["time", "z", "y", "x"], ["time", "z", "y", "x"])
    assert list(ds.z.values) == [-0.5, -1.0, -2.0]
