"""The Python bindings (import whvs, from BUILD/python): numpy round trips with known answers,
errors as whvs.Error, and a tiny end-to-end run through the package."""
import json
import math
import pathlib

import numpy as np
import pytest
import xarray as xr

from conftest import import_whvs

whvs = import_whvs()


# ---- helpers ---------------------------------------------------------------------------------


def shifted_pair(d, h=160, w=320, seed=0):
    """A random texture and the same texture shifted by d px (left = reference, d = u_left - u_right):
    right(u) = left(u + d). Both are 4x4 box averages of one random image at 4x resolution, so a
    sub-pixel d (a multiple of 0.25) is an exact shift of the box-filtered texture."""
    s = 4
    off = int(round(d * s))
    assert abs(off - d * s) < 1e-9
    rng = np.random.default_rng(seed)
    hi = rng.uniform(0, 255, size=(h * s, (w + 16) * s))

    def box(a):
        a = a[:, : w * s]
        return a.reshape(h, s, w, s).mean(axis=(1, 3))

    left = box(hi)
    right = np.zeros_like(left)
    right[:, : w - 16] = box(hi[:, off:])[:, : w - 16]
    right[:, w - 16:] = left[:, w - 16:]
    return left.round().astype(np.uint8), right.round().astype(np.uint8)


def read_pfm(path):
    with open(path, "rb") as f:
        kind = f.readline().strip()
        w, h = map(int, f.readline().split())
        scale = float(f.readline())
        data = np.fromfile(f, dtype="<f4" if scale < 0 else ">f4")
    assert kind == b"Pf"
    return np.flipud(data.reshape(h, w))


# ---- disparity ---------------------------------------------------------------------------------


@pytest.mark.parametrize("d", [7.0, 5.25, 10.5])
def test_sgbm_recovers_a_known_shift(d):
    left, right = shifted_pair(d)
    disp = whvs.disparity(left, right, method="sgbm", num_disparities=32)
    assert disp.dtype == np.float32 and disp.shape == left.shape
    core = disp[20:-20, 60:-40]  # away from the borders SGBM cannot match
    ok = np.isfinite(core)
    assert ok.mean() > 0.95
    err = core[ok] - d
    # SGBM's sub-pixel interpolation: the median within 0.15 px, 95% of pixels within 0.5 px
    assert abs(np.median(err)) < 0.15, np.median(err)
    assert np.mean(np.abs(err) < 0.5) > 0.95


def test_bm_and_options():
    left, right = shifted_pair(6.0, seed=1)
    disp = whvs.disparity(left, right, method="bm", num_disparities=16, block_size=15)
    core = disp[20:-20, 60:-40]
    ok = np.isfinite(core)
    assert ok.mean() > 0.8
    assert abs(np.median(core[ok]) - 6.0) < 0.25
    # the search range is honoured: a range that does not hold d cannot find it
    far = whvs.disparity(left, right, method="sgbm", min_disparity=16, num_disparities=16)
    good = np.isfinite(far[20:-20, 60:-40])
    assert not np.any(np.abs(far[20:-20, 60:-40][good] - 6.0) < 0.5)
    assert "sgbm" in whvs.disparity_methods() and "bm" in whvs.disparity_methods()


def test_disparity_range_from_sparse_matches():
    left, right = shifted_pair(9.0, h=240, w=480, seed=2)
    r = whvs.disparity_range(left, right)
    assert r["matches"] >= 50
    assert r["min_disparity"] <= 9 < r["min_disparity"] + r["num_disparities"]
    assert r["num_disparities"] % 16 == 0
    assert abs(np.median(r["sparse"][:, 2]) - 9.0) < 0.5


# ---- errors ------------------------------------------------------------------------------------


def test_errors_are_whvs_error_with_the_path(tmp_path):
    assert issubclass(whvs.Error, RuntimeError) and issubclass(whvs.Error, ValueError)
    missing = tmp_path / "no_such_config"
    with pytest.raises(whvs.Error) as e:
        whvs.read_calibration(missing, width=100, height=80)
    assert str(missing) in str(e.value)
    with pytest.raises(whvs.Error) as e:
        whvs.Sequence(tmp_path / "nowhere")
    assert "nowhere" in str(e.value)
    with pytest.raises(whvs.Error) as e:
        whvs.read_image(tmp_path / "x.png")
    assert "x.png" in str(e.value)
    with pytest.raises(whvs.Error) as e:
        whvs.reconstruct(tmp_path / "nowhere", tmp_path / "out")
    assert "nowhere" in str(e.value)
    assert not (tmp_path / "out").exists()


def test_write_image_round_trip(tmp_path):
    whvs = import_whvs()
    img = (np.arange(37 * 53) % 256).astype(np.uint8).reshape(37, 53)
    whvs.write_image(str(tmp_path / "a.png"), img)
    assert np.array_equal(whvs.read_image(str(tmp_path / "a.png")), img)
    with pytest.raises(whvs.Error, match="nope.pfm"):
        whvs.read_pfm(str(tmp_path / "nope.pfm"))


def test_bad_arrays_and_options():
    a = np.zeros((40, 60), np.uint8)
    with pytest.raises(whvs.Error, match="uint8"):
        whvs.disparity(a.astype(np.float32), a)
    with pytest.raises(whvs.Error, match="differ|size"):
        whvs.disparity(a, np.zeros((40, 61), np.uint8))
    with pytest.raises(whvs.Error, match="blok_size"):
        whvs.disparity(a, a, blok_size=5)
    with pytest.raises(whvs.Error, match="sgbm"):  # the known methods are listed
        whvs.disparity(a, a, method="census")
    if "whvs" in whvs.disparity_methods():  # built with libtorch: a missing weights file is named
        with pytest.raises(whvs.Error, match="/nonexistent/w.pt.*no such file"):
            whvs.disparity(a, a, method="whvs", model="/nonexistent/w.pt")
    with pytest.raises(whvs.Error, match="segment"):
        whvs.welch_psd(np.zeros(10), 4.0, segment=256)
    with pytest.raises(whvs.Error, match="3-D"):
        whvs.surface_velocity(np.zeros((4, 5)), 0.25, 0.5, 0.5)


# ---- spectra -----------------------------------------------------------------------------------


def test_welch_psd_and_wave_parameters_of_a_sine():
    fs, n, seg = 4.0, 4096, 256
    t = np.arange(n) / fs
    f0 = 24 * fs / seg  # on a bin: 0.375 Hz
    a = 0.2
    x = a * np.sin(2 * np.pi * f0 * t + 0.3)
    p = whvs.welch_psd(x, fs, segment=seg)
    assert len(p["f"]) == seg // 2 + 1 and abs(p["df"] - fs / seg) < 1e-12
    var = np.sum(p["S"][1:]) * p["df"]
    assert abs(var / (a * a / 2) - 1) < 0.01
    w = whvs.wave_parameters(p["f"], p["S"])
    assert abs(w["hm0"] - 4 * a / math.sqrt(2)) / (4 * a / math.sqrt(2)) < 0.01
    assert abs(w["fp"] - f0) < 0.01 * p["df"] + 1e-3
    assert p["ci_lo"] < 1 < p["ci_hi"]


def test_power_law_fit_is_exact_on_a_power_law():
    f = np.linspace(0, 2, 201)
    S = np.where(f > 0, 3e-3 * np.power(np.maximum(f, 1e-9), -5.0), 0)
    r = whvs.fit_power_law(f, S, 0.5, 1.5)
    assert abs(r["exponent"] + 5) < 1e-9 and abs(r["amplitude"] / 3e-3 - 1) < 1e-9


def test_directional_spectrum_of_a_plane_wave():
    g = 9.81
    nt, dt, n, dx = 128, 0.25, 64, 0.5
    f0 = 8 / (nt * dt)  # 0.25 Hz, on a frequency bin
    k = (2 * np.pi * f0) ** 2 / g
    th = np.deg2rad(60.0)
    t = np.arange(nt)[:, None, None] * dt
    y = np.arange(n)[None, :, None] * dx
    x = np.arange(n)[None, None, :] * dx
    eta = 0.1 * np.cos(k * (np.cos(th) * x + np.sin(th) * y) - 2 * np.pi * f0 * t)
    r = whvs.directional_spectrum(eta, dt, dx, dx)
    assert abs(r["fp_shell"] - f0) < 1e-9
    assert abs(r["peak_band"]["mean_direction_deg"] - 60.0) < 5.0
    assert r["S_theta_f"].shape == (len(r["theta"]), len(r["f"]))


# ---- velocity ----------------------------------------------------------------------------------


def plane_wave_record(a=0.05):
    g = 9.81
    n, dx = 64, 0.5
    k = 2 * np.pi * 2 / (n * dx)  # 2 wavelengths across the grid
    om = math.sqrt(g * k)
    nt = 256
    dt = 16 * (2 * np.pi / om) / nt  # 16 periods in the record
    t = np.arange(nt)[:, None, None] * dt
    x = np.arange(n)[None, None, :] * dx
    y = np.zeros((1, n, 1))
    eta = a * np.cos(k * x - om * t) + 0 * y
    return eta, dt, dx, k, om, t, x


def test_surface_velocity_of_a_plane_wave():
    a = 0.05
    eta, dt, dx, k, om, t, x = plane_wave_record(a)
    r = whvs.surface_velocity(eta, dt, dx, dx, linear=True)
    uz_true = a * om * np.sin(k * x - om * t) * np.ones_like(eta)
    ux_true = a * om * np.cos(k * x - om * t) * np.ones_like(eta)
    inner = (slice(8, -8), slice(None), slice(None))  # away from the record's ends
    rel = lambda u, v: float(np.sqrt(np.mean((u[inner] - v[inner]) ** 2) / np.mean(v[inner] ** 2)))
    assert r["uz"].shape == eta.shape and r["uz"].dtype == np.float32
    assert rel(r["uz"], uz_true) < 0.02
    # U_x comes from the high-passed time integral: its documented leakage error (README, hydro/
    # surface_velocity.h) is about sqrt(2 f_c T) / (pi f T) for a record of length T (here 4.0%)
    T, f = eta.shape[0] * dt, om / (2 * np.pi)
    est = math.sqrt(2 * r["cutoff_hz"] * T) / (math.pi * f * T)
    assert rel(r["ux"], ux_true) < est, (rel(r["ux"], ux_true), est)
    assert float(np.sqrt(np.mean(r["uy"][inner] ** 2))) < 0.02 * a * om


def test_subsurface_velocity_decays_as_exp_kz():
    a = 0.05
    eta, dt, dx, k, om, t, x = plane_wave_record(a)
    r = whvs.subsurface_velocity(eta, dt, dx, dx, [-1.0, -2.0], linear=True, fit_level="mean")
    assert r["w"].shape == (eta.shape[0], 2, eta.shape[1], eta.shape[2])
    inner = slice(8, -8)
    rms0 = float(np.sqrt(np.mean(r["surface"]["uz"][inner] ** 2)))
    for iz, z in enumerate([-1.0, -2.0]):
        rms = float(np.sqrt(np.mean(r["w"][inner, iz] ** 2)))
        assert abs(rms / rms0 - math.exp(k * z)) < 0.03 * math.exp(k * z), (z, rms / rms0, math.exp(k * z))


# ---- calibration, sequences, the pipeline ------------------------------------------------------


def test_calibration_and_sequence_of_a_synthetic_run(synth_run):
    run, _ = synth_run
    scene = json.loads((run / "scene.json").read_text())
    first = sorted((run / "cam0").glob("*.png"))[0]
    cal = whvs.read_calibration(run / "config", image=first)
    assert cal["has_extrinsics"]
    assert cal["cam0"]["K"].shape == (3, 3) and cal["cam0"]["dist"].shape == (5,)
    assert abs(cal["cam0"]["K"][0, 0] - scene["rig"]["focal_px"]) < 1e-6
    assert abs(cal["baseline"] - scene["rig"]["baseline"]) < 1e-9
    assert np.allclose(cal["R"] @ cal["R"].T, np.eye(3), atol=1e-9)
    assert cal["cam0"]["width"] == scene["rig"]["width"]
    no_size = whvs.read_calibration(run / "config")
    assert no_size["cam0"]["width"] is None and np.allclose(no_size["cam0"]["K"], cal["cam0"]["K"])

    seq = whvs.Sequence(run, fps=8)
    assert len(seq) == 12 and seq.layout == "plain"
    assert abs(seq.frames[3]["time"] - 3 / 8) < 1e-9
    raw0, raw1 = seq.read_pair(0)
    assert raw0.dtype == np.uint8 and raw0.shape == (scene["rig"]["height"], scene["rig"]["width"])
    assert np.array_equal(raw0, whvs.read_image(seq.frames[0]["cam0"]))
    left, right = seq.read_pair(0, rectified=True)
    # the rectification is synth's: the rectified pair it wrote is the same image
    ref = whvs.read_image(run / "rectified" / "cam0" / "000000.png")
    assert np.mean(np.abs(left.astype(int) - ref.astype(int))) < 1.0

    # disparity on the numpy pair against the exact ground truth
    rng = whvs.disparity_range(left, right)
    disp = whvs.disparity(left, right, min_disparity=rng["min_disparity"], num_disparities=rng["num_disparities"])
    gt = read_pfm(run / "gt" / "disparity" / "000000.pfm")
    valid = whvs.read_image(run / "gt" / "valid" / "000000.png") > 0
    # whvs.read_pfm (the C++ reader) agrees with the independent reader above, NaNs included
    gt_cpp = whvs.read_pfm(str(run / "gt" / "disparity" / "000000.pfm"))
    assert gt_cpp.dtype == np.float32 and np.array_equal(gt_cpp, gt.astype(np.float32), equal_nan=True)
    r = scene["region"]
    sel = (valid & np.isfinite(gt) & np.isfinite(disp))[r["v0"]:r["v1"], r["u0"]:r["u1"]]
    err = (disp - gt)[r["v0"]:r["v1"], r["u0"]:r["u1"]][sel]
    assert sel.mean() > 0.8
    assert np.median(np.abs(err)) < 1.0, np.median(np.abs(err))


def test_reconstruct_end_to_end(synth_run, tmp_path):
    run, _ = synth_run
    out = tmp_path / "rec"
    s = whvs.reconstruct(run, out, fps=8, count=3, grid_like=run / "gt" / "eta.nc", method="sgbm")
    assert s["method"] == "sgbm" and len(s["frames"]) == 3
    assert all(f["ok"] for f in s["frames"])
    ds = whvs.open_dataset(out / "eta.nc")
    gt = whvs.open_dataset(run / "gt" / "eta.nc")
    assert ds.eta.dims == ("time", "y", "x") and ds.sizes["time"] == 3
    assert ds.eta.attrs["units"] == "m"
    np.testing.assert_allclose(ds.time.values, np.arange(3) / 8, atol=1e-9)
    np.testing.assert_allclose(ds.x.values, gt.x.values, atol=1e-6)
    err = np.where(gt.valid.values == 1, ds.eta.values - gt.eta.values[:3], np.nan)
    assert np.isfinite(err).mean() > 0.3
    # the quarter-resolution rig: ~0.5 m of height per pixel of disparity at 25 m, so a loose bound
    rmse = float(np.sqrt(np.nanmean(err ** 2)))
    assert rmse < 0.25, rmse
    with pytest.raises(whvs.Error, match="exists|overwrite"):
        whvs.reconstruct(run, out, fps=8, count=1)


def test_the_gil_is_released_during_computation():
    """While disparity() runs in a thread, the main thread keeps running Python: it counts loop
    iterations, against the rate of the same loop measured alone. With the GIL held the main thread
    would be stopped for the whole call (a ratio near 0); released, it runs (near 1 on a free core)."""
    import threading
    import time

    left, right = shifted_pair(7.0, h=480, w=960, seed=3)
    times = {}

    def work():
        t0 = time.perf_counter()
        whvs.disparity(left, right, num_disparities=64, full_dp=True, threads=1)
        times["call"] = time.perf_counter() - t0

    def spin(stop):
        n = 0
        while not stop():
            n += 1
        return n

    t0 = time.perf_counter()
    rate = spin(lambda: time.perf_counter() - t0 > 0.1) / (time.perf_counter() - t0)
    th = threading.Thread(target=work)
    th.start()
    ticks = spin(lambda: not th.is_alive())
    th.join()
    assert times["call"] > 0.05
    assert ticks / (rate * times["call"]) > 0.1, (ticks, rate, times["call"])
