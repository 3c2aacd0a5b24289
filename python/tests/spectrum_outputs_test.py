"""`whvs spectrum` outputs read from Python: CF NetCDF with units, JSON numbers that numpy
reproduces from the same point series."""
import json
import subprocess

import netCDF4
import numpy as np
import pytest
import xarray as xr


@pytest.fixture(scope="module")
def spectrum_run(whvs_bin, tmp_path_factory):
    """A 160-frame (40 s at 4 Hz) ground-truth record of the default sea on a 0.5 m grid
    (`whvs synth --no-images`), analysed with 64-sample Welch segments."""
    d = tmp_path_factory.mktemp("spectrum")
    (d / "scene.json").write_text(json.dumps({"grid": {"dx": 0.5}}))
    r = subprocess.run([whvs_bin, "synth", "--scene", str(d / "scene.json"), "--no-images", "--no-velocity",
                        "--frames", "160", "--fps", "4", "--out", str(d / "sea"), "--quiet"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([whvs_bin, "spectrum", str(d / "sea" / "gt" / "eta.nc"), "--out", str(d / "spec"),
                        "--segment", "64", "--reference", str(d / "sea" / "gt" / "eta.nc")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return d, r.stdout


def numpy_welch(x, fs, nperseg):
    """Welch PSD written from the definition: periodic Hann, 50% overlap, a least-squares line
    removed per segment, one-sided density (an independent implementation of waves/psd.cc)."""
    step = nperseg // 2
    w = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(nperseg) / nperseg)
    t = np.arange(nperseg)
    acc = np.zeros(nperseg // 2 + 1)
    nseg = (len(x) - nperseg) // step + 1
    for s in range(nseg):
        seg = x[s * step:s * step + nperseg]
        seg = seg - np.polyval(np.polyfit(t, seg, 1), t)
        acc += np.abs(np.fft.rfft(w * seg)) ** 2
    S = acc / (fs * np.sum(w ** 2) * nseg)
    S[1:-1] *= 2
    return np.fft.rfftfreq(nperseg, 1 / fs), S


def test_netcdf_has_units_and_opens_in_xarray(spectrum_run):
    d, _ = spectrum_run
    ds = xr.open_dataset(d / "spec" / "spectrum.nc")
    assert ds["f"].attrs["units"] == "Hz"
    assert ds["psd"].attrs["units"] == "m2 Hz-1"
    assert ds["psd"].dims == ("f",)
    assert ds["theta"].attrs["units"] == "degree"
    assert ds["S_theta_f"].dims == ("theta", "f3d")
    assert ds["S_theta_f"].attrs["units"] == "m2 Hz-1 degree-1"
    assert ds["S_theta_f_residual"].dims == ("theta", "f3d")
    np.testing.assert_allclose(np.diff(ds["f"].values), 4 / 64, rtol=1e-12)
    # Reference = itself: zero residual, Hs error 0.
    assert float(np.abs(ds["S_theta_f_residual"]).max()) == 0.0
    assert (ds["psd_ci_lo"] <= ds["psd"]).all() and (ds["psd"] <= ds["psd_ci_hi"]).all()


def test_hs_agrees_with_numpy(spectrum_run):
    d, stdout = spectrum_run
    j = json.loads((d / "spec" / "spectrum.json").read_text())
    assert "Hm0" in stdout
    eta = netCDF4.Dataset(d / "sea" / "gt" / "eta.nc")
    x, y = eta["x"][:], eta["y"][:]
    ix = int(np.argmin(np.abs(x - j["point"]["node_x_m"])))
    iy = int(np.argmin(np.abs(y - j["point"]["node_y_m"])))
    series = np.asarray(eta["eta"][:, iy, ix], dtype=np.float64)
    fs = 1 / np.mean(np.diff(eta["time"][:]))
    assert j["input"]["fs_hz"] == pytest.approx(fs, rel=1e-9)
    f, S = numpy_welch(series, fs, 64)
    df = f[1] - f[0]
    hm0_numpy = 4 * np.sqrt(np.sum(S[1:]) * df)
    # The same estimator on the same float32 samples: equal to rounding.
    assert j["parameters"]["hm0_m"] == pytest.approx(hm0_numpy, rel=1e-6)
    assert j["comparison"]["hs_error_pct"] == 0.0
    csv = np.loadtxt(d / "spec" / "psd.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(csv[:, 1], S, rtol=1e-4, atol=1e-12)


def test_bad_input_exits_1_and_writes_nothing(whvs_bin, spectrum_run):
    d, _ = spectrum_run
    out = d / "bad"
    r = subprocess.run([whvs_bin, "spectrum", str(d / "sea" / "gt" / "eta.nc"), "--out", str(out),
                        "--segment", "512"], capture_output=True, text=True)
    assert r.returncode == 1
    assert r.stderr.startswith("whvs: error:") and "segment" in r.stderr and "eta.nc" in r.stderr
    assert not out.exists() and not (d / "bad.partial").exists()
    r = subprocess.run([whvs_bin, "spectrum", str(d / "nothing.nc"), "--out", str(out)], capture_output=True,
                       text=True)
    assert r.returncode == 1 and "nothing.nc" in r.stderr


def wavespectra_stats(ds):
    """Hs, the mean direction and its spread as wavespectra's SpecArray computes them from
    efth(freq, dir) (hs: 4 sqrt of the integral over freq and dir; dm, dspr: first circular
    moments over all frequencies, dir in degrees, nautical)."""
    efth, freq, d = ds["efth"].values, ds["freq"].values, np.radians(ds["dir"].values)
    df, dd = np.gradient(freq), 360.0 / d.size
    e = efth * df[:, None] * dd
    a, b = (e * np.cos(d)).sum(), (e * np.sin(d)).sum()
    m1 = np.hypot(a, b) / e.sum()
    return 4 * np.sqrt(e.sum()), np.degrees(np.arctan2(b, a)) % 360, np.degrees(np.sqrt(2 * (1 - m1)))


def test_spectrum_nc_follows_wavespectras_conventions(whvs_bin, spectrum_run):
    """efth(freq, dir) in m2 Hz-1 deg-1, freq in Hz, dir nautical coming-from: the default sea
    travels towards +X (0 deg going-to), so with +X pointing east (--x-bearing 90, the default)
    it comes from the west, 270 deg; with +X pointing north-east (45) from the south-west, 225."""
    d, _ = spectrum_run
    ds = xr.open_dataset(d / "spec" / "spectrum.nc")
    assert ds["efth"].dims == ("freq", "dir")
    assert ds["efth"].attrs["units"] == "m2 s degree-1" and ds["freq"].attrs["units"] == "Hz"
    assert ds["dir"].attrs["standard_name"] == "sea_surface_wave_from_direction"
    dirs = ds["dir"].values
    assert dirs.min() >= 0 and dirs.max() < 360
    np.testing.assert_allclose(np.diff(dirs), 5.0, atol=1e-9)
    np.testing.assert_allclose(ds["freq"].values, ds["f3d"].values)
    # The same energy as S_theta_f (a rearrangement) and as S_f_shell.
    np.testing.assert_allclose(ds["efth"].sum(), ds["S_theta_f"].sum(), rtol=1e-12)
    s = json.load(open(d / "spec" / "spectrum.json"))["spectrum_3d"]
    hs, dm, dspr = wavespectra_stats(ds)
    df = ds["f3d"].values[1] - ds["f3d"].values[0]
    assert hs == pytest.approx(4 * np.sqrt(ds["S_f_shell"].values.sum() * df), rel=1e-6)
    theta_m = s["all_frequencies"]["mean_direction_deg"]
    assert abs(((dm - (270 - theta_m)) + 180) % 360 - 180) < 0.5, (dm, theta_m)
    assert dspr == pytest.approx(s["all_frequencies"]["spread_deg"], abs=1.0)
    out = d / "spec_ne"
    r = subprocess.run([whvs_bin, "spectrum", str(d / "sea" / "gt" / "eta.nc"), "--out", str(out), "--segment", "64",
                        "--x-bearing", "45", "--no-figures"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    _, dm45, _ = wavespectra_stats(xr.open_dataset(out / "spectrum.nc"))
    assert abs(((dm45 - (225 - theta_m)) + 180) % 360 - 180) < 0.5, dm45
