"""`whvs eval RUN` without --truth: quality.json of a small SGBM reconstruction, its numbers against
an independent computation from eta.nc and against the ground truth, the ground truth itself as a
run (the sea's own floor under the temporal noise; a 64 s record whose energy lies on the
dispersion shell), `whvs report`'s table of it, and bad input (exit 1, the file named, nothing
written)."""
import json
import shutil
import subprocess

import numpy as np
import pytest

from conftest import run_whvs


def whvs(whvs_bin, *args):
    return subprocess.run([whvs_bin, *map(str, args)], capture_output=True, text=True)


@pytest.fixture(scope="module")
def sgbm_run(whvs_bin, synth_run, tmp_path_factory):
    """SGBM (the default method) of the 12-frame, 8 Hz small record, on the truth's grid; evaluated
    with the truth (eval.json) and without (quality.json)."""
    truth, _ = synth_run
    out = tmp_path_factory.mktemp("quality") / "sgbm"
    run_whvs(whvs_bin, "reconstruct", truth, "--out", out, "--grid-like", truth / "gt" / "eta.nc", "--quiet")
    run_whvs(whvs_bin, "eval", out, "--truth", truth)
    assert not (out / "quality.json").exists()  # with --truth: eval.json only
    r = run_whvs(whvs_bin, "eval", out)
    return truth, out, r.stdout


def truth_as_run(truth, folder):
    """A run folder holding the ground truth's eta.nc and a summary without frames."""
    folder.mkdir(parents=True)
    shutil.copyfile(truth / "gt" / "eta.nc", folder / "eta.nc")
    (folder / "summary.json").write_text(json.dumps({"frames": []}))
    return folder


def read_eta(path):
    import netCDF4

    with netCDF4.Dataset(path) as d:
        eta = np.ma.filled(d["eta"][:].astype(np.float64), np.nan)
        return eta, d["time"][:].astype(np.float64), ("eta_std" in d.variables)


def test_quality_json_matches_an_independent_computation(sgbm_run):
    _, run, stdout = sgbm_run
    q = json.loads((run / "quality.json").read_text())
    assert "quality.json" in stdout and "temporal noise" in stdout and "dispersion share" in stdout
    eta, t, has_std = read_eta(run / "eta.nc")
    nt = eta.shape[0]
    valid = np.isfinite(eta)
    footprint = valid.sum(axis=0) >= 0.5 * nt
    rec, frames = q["record"], q["frames"]
    assert rec["frames"] == nt == len(frames) and rec["footprint_cells"] == int(footprint.sum())
    std = np.array([np.nanstd(eta[i]) for i in range(nt)])
    noise = []
    for i in range(nt):
        f = frames[i]
        assert f["footprint_coverage"] == pytest.approx((valid[i] & footprint).sum() / footprint.sum(), rel=1e-9)
        assert f["std_m"] == pytest.approx(std[i], rel=1e-5)
        assert f["std_ratio"] == pytest.approx(std[i] / np.median(std), rel=1e-5)
        if 0 < i < nt - 1:
            r = eta[i] - 0.5 * (eta[i - 1] + eta[i + 1])
            rms = np.sqrt(np.nanmean(r ** 2))
            assert f["temporal_residual_rms_m"] == pytest.approx(rms, rel=1e-5)
            noise.append(rms * np.sqrt(2 / 3))
        else:
            assert f["temporal_noise_m"] is None
    assert rec["temporal_noise_median_m"] == pytest.approx(np.median(noise), rel=1e-5)
    assert rec["std_median_m"] == pytest.approx(np.median(std), rel=1e-5)
    assert rec["frame_spacing_s"] == pytest.approx(0.125, rel=1e-6)
    # Short record: no dispersion share, and quality.json says why.
    d = rec["dispersion"]
    assert d["computed"] is False and "record 1.5 s (12 frames) < 60 s" in d["reason"]
    assert rec["omega_p_dt"] is None
    # Photometric agreement and eta_std: copied / summarised when the run has them, else null.
    summary = json.loads((run / "summary.json").read_text())
    photometric = [f.get("photometric") for f in summary["frames"]]
    for f, p in zip(frames, photometric):
        assert f["photometric"] == p
    if any(p is not None for p in photometric):
        zncc = [p["zncc_median"] for p in photometric if p is not None]
        assert rec["photometric"]["zncc_median"] == pytest.approx(np.median(zncc), rel=1e-9)
    else:
        assert rec["photometric"] is None
    assert (rec["uncertainty_median_m"] is not None) == has_std
    # The left-right check on every 10th frame (the default): frames 0 and 10 of the 12, copied;
    # SGBM run with either view as reference agrees within 1 px on most pixels (a quarter-scale
    # A1 record: SGBM's sub-pixel steps of 1/16 px, its mismatches a few percent).
    checked = [i for i, f in enumerate(summary["frames"]) if f.get("left_right") is not None]
    assert checked == [0, 10]
    for f, s in zip(frames, summary["frames"]):
        assert f["left_right"] == s.get("left_right")
    lr = rec["left_right"]
    assert lr["frames"] == 2 and lr["consistent_fraction"] > 0.8 and lr["median_abs_px"] < 0.3, lr
    assert "left-right check" in stdout


def test_temporal_noise_agrees_with_the_truth_and_the_sea_floor_is_far_below(whvs_bin, sgbm_run, tmp_path):
    """SGBM's error at a quarter of the rig's resolution is mostly sub-pixel matching noise that
    changes from frame to frame (dZ = Z^2 dd / (f B) is ~0.3 m per pixel there), so the temporal
    noise must come close to the eta RMSE with the planes removed: within [0.6, 1.1] of it (below
    1 by the part of the error that persists between frames, above by the sea's own floor). That
    floor, the truth taken as a run, is at 8 Hz (w_p dt = 0.27) under a tenth of SGBM's noise."""
    truth, run, _ = sgbm_run
    q = json.loads((run / "quality.json").read_text())["record"]
    ev = json.loads((run / "eval.json").read_text())["eta"]
    ratio = q["temporal_noise_median_m"] / ev["rmse_plane_removed_m"]
    assert 0.6 <= ratio <= 1.1, (q["temporal_noise_median_m"], ev["rmse_plane_removed_m"])
    assert q["temporal_noise_wave_corrected_median_m"] <= q["temporal_noise_median_m"] * 1.05
    assert 0.8 <= q["footprint_coverage_median"] <= 1.0 and ev["coverage"] >= 0.8
    gt = truth_as_run(truth, tmp_path / "truth_run")
    run_whvs(whvs_bin, "eval", gt)
    g = json.loads((gt / "quality.json").read_text())["record"]
    assert g["footprint_coverage_median"] == 1.0 and g["std_flagged_frames"] == []
    assert g["temporal_noise_median_m"] < 0.1 * q["temporal_noise_median_m"]
    assert g["temporal_noise_wave_corrected_median_m"] < g["temporal_noise_median_m"]
    # std(eta) of the truth is Hs / 4 of the sea; SGBM's is inflated by its noise (in quadrature).
    assert q["std_median_m"] == pytest.approx(np.hypot(g["std_median_m"], q["temporal_noise_median_m"]), rel=0.25)


def test_a_64_s_linear_sea_has_its_energy_on_the_dispersion_shell(whvs_bin, tmp_path):
    """The truth of a 64 s record at 4 Hz (no images) taken as a run: the linear sea of whvs synth
    puts >= 90% of its (k, f) energy on the shell; --require-dispersion then succeeds."""
    scene = tmp_path / "scene.json"
    scene.write_text(json.dumps({"grid": {"dx": 1.0, "x_min": 10, "x_max": 34, "y_min": -12, "y_max": 12},
                                 "sea": {"k_cutoff": 4.0}}))
    synth = tmp_path / "synth"
    run_whvs(whvs_bin, "synth", "--preset", "A1", "--scene", scene, "--no-images", "--no-velocity", "--frames", 256,
             "--fps", 4, "--out", synth, "--quiet")
    run = truth_as_run(synth, tmp_path / "run")
    r = run_whvs(whvs_bin, "eval", run, "--require-dispersion")
    d = json.loads((run / "quality.json").read_text())["record"]["dispersion"]
    assert d["computed"] is True and d["shell_energy_fraction"] >= 0.9, d
    fp = json.loads((synth / "gt" / "spectrum.json").read_text()).get("fp_hz")
    if fp:
        assert d["fp_shell_hz"] == pytest.approx(fp, abs=2 / 64)  # two frequency bins of a 64 s record
    assert "dispersion share" in r.stdout and "of the (k, f) energy" in r.stdout


def test_report_shows_the_quality_table(sgbm_run, tmp_path):
    from conftest import import_whvs

    whvs_pkg = import_whvs(require_extension=False)
    from whvs import report

    _, run, _ = sgbm_run
    res = report.make_report([run], out=tmp_path / "report", quiet=True)
    html = (res["out"] / "index.html").read_text()
    assert "Quality without ground truth" in html and "temporal noise" in html
    numbers = json.loads((res["out"] / "report.json").read_text())
    q = json.loads((run / "quality.json").read_text())["record"]
    assert numbers["quality"][0]["record"]["temporal_noise_median_m"] == pytest.approx(q["temporal_noise_median_m"])
    assert f"{q['temporal_noise_median_m']:.4f}" in html
    assert "left-right within 1 px" in html and f"{100 * q['left_right']['consistent_fraction']:.1f}%" in html
    assert whvs_pkg is not None


def copy_run(run, folder, without=()):
    shutil.copytree(run, folder, ignore=shutil.ignore_patterns("quality.json", "eval.json", "eval", *without))
    return folder


def assert_error(r, *names):
    assert r.returncode == 1, (r.returncode, r.stdout, r.stderr)
    assert r.stderr.startswith("whvs: error:") and "Traceback" not in r.stderr, r.stderr
    for name in names:
        assert str(name) in r.stderr, (name, r.stderr)


def test_bad_input_is_named_and_nothing_is_written(whvs_bin, sgbm_run, tmp_path):
    _, run, _ = sgbm_run
    no_eta = copy_run(run, tmp_path / "no_eta", without=("eta.nc",))
    assert_error(whvs(whvs_bin, "eval", no_eta), no_eta / "eta.nc")
    assert not (no_eta / "quality.json").exists()

    damaged = copy_run(run, tmp_path / "damaged")
    data = (damaged / "eta.nc").read_bytes()
    (damaged / "eta.nc").write_bytes(data[: len(data) // 3])
    assert_error(whvs(whvs_bin, "eval", damaged), damaged / "eta.nc")
    assert not (damaged / "quality.json").exists()

    no_summary = copy_run(run, tmp_path / "no_summary", without=("summary.json",))
    assert_error(whvs(whvs_bin, "eval", no_summary), no_summary / "summary.json")
    assert not (no_summary / "quality.json").exists()

    short = copy_run(run, tmp_path / "short")
    assert_error(whvs(whvs_bin, "eval", short, "--require-dispersion"), "--require-dispersion", "record 1.5 s",
                 "60 s")
    assert not (short / "quality.json").exists()

    assert_error(whvs(whvs_bin, "eval", short, "--ring-width", 3), "--ring-width", "--truth")
    assert not (short / "quality.json").exists()
