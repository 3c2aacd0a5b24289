"""`whvs synth` outputs read from Python: xarray-ready NetCDF with units, consistent physics."""
import json
import subprocess

import numpy as np
import pytest
import xarray as xr


def test_eta_netcdf_is_cf_and_xarray_ready(synth_run):
    out, _ = synth_run
    ds = xr.open_dataset(out / "gt" / "eta.nc", decode_timedelta=False)
    assert ds["eta"].dims == ("time", "y", "x")
    assert ds["eta"].attrs["units"] == "m"
    assert ds["x"].attrs["units"] == "m" and ds["y"].attrs["units"] == "m"
    assert ds["time"].attrs["units"] == "s"
    assert ds.sizes["time"] == 12
    np.testing.assert_allclose(np.diff(ds["time"].values), 1 / 8, rtol=1e-9)
    np.testing.assert_allclose(np.diff(ds["x"].values), 0.2, rtol=1e-9)
    # Hs of the default scene (A1) is 0.45 m: the elevation over the footprint has a standard
    # deviation near Hs/4 (one patch of a few wavelengths: allow sampling variability).
    eta = ds["eta"].where(ds["valid"] == 1).values
    assert 0.5 * 0.45 / 4 < np.nanstd(eta) < 1.5 * 0.45 / 4
    assert abs(np.nanmean(eta)) < 0.05


def test_velocity_netcdf_satisfies_the_kinematic_condition(synth_run_50hz):
    out, _ = synth_run_50hz
    vel = xr.open_dataset(out / "gt" / "velocity.nc", decode_timedelta=False)
    for name in ("u", "v", "w"):
        assert vel[name].attrs["units"] == "m s-1"
        assert vel[name].dims == ("time", "z", "y", "x")
    for name in ("eta", "u_s", "v_s", "w_s"):
        assert vel[name].dims == ("time", "y", "x")
    np.testing.assert_allclose(vel["z"].values, [0, -0.5, -1, -2])
    # Linear kinematic condition w(z=0) = d eta / dt for the truth's own (band-limited) eta,
    # with a central difference in time at 50 Hz. Its truncation error (w dt)^2 / 6 is < 0.01%
    # for the energetic waves and well under 1% at the band's edge (f <= 20 Hz is not the
    # limit here: k <= 0.8 pi / dx is): 1% is a bound.
    dt = 1 / 50
    deta = (vel["eta"].values[2] - vel["eta"].values[0]) / (2 * dt)
    w0 = vel["w"].sel(z=0).values[1]
    err = np.sqrt(np.mean((deta - w0) ** 2)) / np.sqrt(np.mean(w0 ** 2))
    assert err < 0.01
    # Velocities decay with depth (deep water, e^{kz}); at z = -2 m the peak waves
    # (k = 0.49 rad/m for A1) keep e^{-0.98} = 38% and the short waves are gone.
    rms = [float(np.sqrt((vel["w"].sel(z=z) ** 2).mean())) for z in (0, -0.5, -1, -2)]
    assert rms[0] > rms[1] > rms[2] > rms[3] > 0
    assert 0.2 < rms[3] / rms[0] < 0.45
    # At z = eta the velocity differs from z = 0 by eta dw/dz, a steepness (ak ~ 0.1) fraction.
    ws, w0s = vel["w_s"].values, vel["w"].sel(z=0).values
    rel = np.sqrt(np.mean((ws - w0s) ** 2)) / np.sqrt(np.mean(w0s ** 2))
    assert 0.01 < rel < 0.3


def test_velocity_truth_band_is_what_the_grid_and_frame_rate_resolve(synth_run_50hz, whvs_bin, tmp_path):
    """The truth is band-limited to k <= min(0.8 pi / dx, k(0.8 pi fps)) and says how much of
    the sea lies outside; --truth-band full keeps every wave (eta then equals gt/eta.nc)."""
    out, _ = synth_run_50hz
    vel = xr.open_dataset(out / "gt" / "velocity.nc", decode_timedelta=False)
    dx = float(np.diff(vel["x"].values)[0])
    k_max = min(0.8 * np.pi / dx, (0.8 * np.pi * 50) ** 2 / 9.81)
    assert vel.attrs["truth_band"] == "resolved"
    assert abs(vel.attrs["band_k_max_rad_m"] - k_max) < 1e-9 * k_max
    assert abs(vel.attrs["band_f_max_hz"] - 0.8 * 25) < 1e-9
    assert vel.attrs["theory"] == "linear"
    # The full spectrum's tail (to 350 rad/m) holds a few percent of the eta variance and more of
    # the surface velocity's (each wave's velocity variance is w^2 times its eta variance).
    ue, uv = vel.attrs["unresolved_eta_variance_fraction"], vel.attrs["unresolved_velocity_variance_fraction"]
    assert 0 < ue < uv < 0.5
    eta = xr.open_dataset(out / "gt" / "eta.nc", decode_timedelta=False)["eta"].values
    resolved = vel["eta"].values
    assert 0 < np.mean((eta - resolved) ** 2) / np.mean(eta ** 2) < 2 * ue + 0.01
    full = tmp_path / "full"
    scene = out / "scene.json"
    r = subprocess.run([whvs_bin, "synth", "--scene", str(scene), "--frames", "3", "--fps", "50", "--no-images",
                        "--truth-band", "full", "--out", str(full), "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    vf = xr.open_dataset(full / "gt" / "velocity.nc", decode_timedelta=False)
    assert vf.attrs["truth_band"] == "full" and vf.attrs["unresolved_eta_variance_fraction"] == 0
    ef = xr.open_dataset(full / "gt" / "eta.nc", decode_timedelta=False)["eta"].values
    np.testing.assert_allclose(vf["eta"].values, ef, atol=1e-6)
    bad = subprocess.run([whvs_bin, "synth", "--scene", str(scene), "--frames", "3", "--no-images", "--truth-band",
                          "half", "--out", str(tmp_path / "bad"), "--quiet"], capture_output=True, text=True)
    assert bad.returncode == 1 and "--truth-band" in bad.stderr
    assert not (tmp_path / "bad").exists()


def test_spectrum_json_and_summary(synth_run):
    out, stdout = synth_run
    spec = json.loads((out / "gt" / "spectrum.json").read_text())
    f, s = np.array(spec["frequency_hz"]), np.array(spec["S_m2_per_hz"])
    assert abs(4 * np.sqrt(np.trapz(s, f)) - spec["hs_m"]) < 0.01 * spec["hs_m"]
    assert abs(f[np.argmax(s)] - spec["fp_hz"]) <= 0.005
    assert "realized Hm0" in stdout
    for sub in ("cam0", "cam1", "rectified/cam0", "gt/disparity", "config", "preview"):
        assert (out / sub).exists(), sub
    assert len(list((out / "cam0").glob("*.png"))) == 12


def test_bad_scene_gives_a_clear_error_and_no_output(whvs_bin, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"sea": {"hs": -1.0}}))
    out = tmp_path / "never"
    r = subprocess.run([whvs_bin, "synth", "--scene", str(bad), "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 1
    assert "whvs: error:" in r.stderr and "bad.json" in r.stderr and "hs" in r.stderr
    assert not out.exists()
    bad.write_text(json.dumps({"sea": {"Hs": 1.0}}))
    r = subprocess.run([whvs_bin, "synth", "--scene", str(bad), "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 1 and "unknown key 'Hs'" in r.stderr
    assert not out.exists()


@pytest.mark.parametrize("args", [["--version"], ["synth", "--help"], ["calib", "--help"]])
def test_cli_help_and_version(whvs_bin, args):
    r = subprocess.run([whvs_bin] + args, capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip()


def test_scene_json_reproduces_the_run(whvs_bin, synth_run, tmp_path):
    out, _ = synth_run
    run = json.loads((out / "run.json").read_text())
    assert run["frames"] == 12 and run["fps"] == 8
    again = tmp_path / "again"
    r = subprocess.run([whvs_bin, "synth", "--scene", str(out / "scene.json"), "--frames", "2", "--fps", "8",
                        "--out", str(again), "--quiet", "--no-ground-truth"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    for f in ("cam0/000000.png", "cam1/000001.png"):
        assert (again / f).read_bytes() == (out / f).read_bytes(), f
