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
