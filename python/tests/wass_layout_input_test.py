"""End to end on the WASS input layout as WASS users have it: input/cam0, input/cam1 with
<seq>_<timestamp>_<cam>.tif names (timestamps in microseconds give the time axis), config/
with the calibration; reconstructed and checked against the ground truth of the same run."""
import pathlib
import shutil
import subprocess

import netCDF4
import numpy as np
from PIL import Image


def make_wass_layout(run, dst, t0_us=1_700_000_000_000_000, step_us=125_000):
    """The synthetic run's raw images as a WASS input folder (TIFF, irregular first gap)."""
    frames = sorted((run / "cam0").glob("*.png"))
    times = [t0_us + k * step_us for k in range(len(frames))]
    for cam in (0, 1):
        (dst / "input" / f"cam{cam}").mkdir(parents=True)
        for k, (f, t) in enumerate(zip(frames, times)):
            img = Image.open(run / f"cam{cam}" / f.name)
            img.save(dst / "input" / f"cam{cam}" / f"{k:06d}_{t}_{cam}.tif")
    shutil.copytree(run / "config", dst / "config")
    return (np.array(times) - times[0]) * 1e-6


def test_reconstructs_a_wass_input_folder(whvs_bin, reconstruct_run, tmp_path):
    run, plain = reconstruct_run  # the same images reconstructed from the plain cam0/cam1 layout
    expected_t = make_wass_layout(run, tmp_path / "seq")
    out = tmp_path / "rec"
    r = subprocess.run([whvs_bin, "reconstruct", str(tmp_path / "seq"), "--out", str(out), "--grid-like",
                        str(run / "gt" / "eta.nc"), "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    with netCDF4.Dataset(out / "eta.nc") as nc, netCDF4.Dataset(plain / "eta.nc") as ref:
        # The time axis comes from the file names' timestamps (microseconds), not from an fps.
        np.testing.assert_allclose(nc["time"][:], expected_t, atol=1e-9)
        assert nc["time"].units == "s"
        # TIFF instead of PNG, WASS names instead of frame numbers: the same surface.
        eta, eta_plain = nc["eta"][:].filled(np.nan), ref["eta"][:].filled(np.nan)
        assert eta.shape == eta_plain.shape
        both = np.isfinite(eta) & np.isfinite(eta_plain)
        assert both.mean() > 0.6
        assert np.array_equal(np.isfinite(eta), np.isfinite(eta_plain))
        np.testing.assert_allclose(eta[both], eta_plain[both], atol=1e-6)


def test_a_missing_partner_frame_is_a_nan_frame_or_with_fail_on_bad_frame_an_error(whvs_bin, synth_run, tmp_path):
    """A camera that dropped a frame: by default the frame is a NaN frame with failure code 2
    (missing_partner) and its reason, the run goes on; with --fail-on-bad-frame it is an error
    naming the frame, and nothing is written."""
    run, _ = synth_run
    make_wass_layout(run, tmp_path / "seq")
    victim = sorted((tmp_path / "seq" / "input" / "cam1").glob("*.tif"))[3]
    victim.unlink()
    out = tmp_path / "rec"
    r = subprocess.run([whvs_bin, "reconstruct", str(tmp_path / "seq"), "--out", str(out), "--quiet",
                        "--fail-on-bad-frame"], capture_output=True, text=True)
    assert r.returncode == 1
    assert r.stderr.startswith("whvs: error:"), r.stderr
    assert "cam1" in r.stderr or victim.name.split("_")[1] in r.stderr, r.stderr
    assert not out.exists() and not pathlib.Path(str(out) + ".partial").exists()
    r = subprocess.run([whvs_bin, "reconstruct", str(tmp_path / "seq"), "--out", str(out), "--quiet"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    with netCDF4.Dataset(out / "eta.nc") as nc:
        status, failure = nc["status"][:], nc["failure"][:]
        assert nc["failure"].flag_meanings.split()[2] == "missing_partner"
        assert np.isnan(nc["eta"][3].filled(np.nan)).all()
        assert "frame 3 (missing_partner)" in nc.failed_frames
    assert list(status) == [1, 1, 1, 0] + [1] * (len(status) - 4)
    assert list(failure) == [0, 0, 0, 2] + [0] * (len(status) - 4)
    import json
    failed = json.loads((out / "summary.json").read_text())["failed_frames"]
    assert [(f["index"], f["failure"]) for f in failed] == [(3, "missing_partner")]
    assert "missing partner" in failed[0]["error"] and "cam1" in failed[0]["error"]
