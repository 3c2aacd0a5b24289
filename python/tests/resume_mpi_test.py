"""Long records: `whvs reconstruct` interrupted and resumed, bad frames in the middle of a
record, and MPI frame parallelism (`mpirun -n 2`), on the small synthetic run of conftest
(12 frames at 8 Hz, 614 x 514 px; about 8 s per full reconstruction on 2 cores).

Known answers: a resumed run and an MPI run compute every frame with the same code, the same
setup (stored exactly in OUT.partial/setup.json or broadcast from rank 0) and the same
deterministic seeds as an uninterrupted serial run, so every variable of eta.nc must be equal
byte for byte (NaNs included), not merely close."""
import json
import pathlib
import shutil
import signal
import subprocess
import time

import netCDF4
import numpy as np
import pytest
from conftest import mpirun_two_ranks


def reconstruct_cmd(whvs_bin, run, out, *extra):
    return [whvs_bin, "reconstruct", str(run), "--out", str(out), "--grid-like", str(run / "gt" / "eta.nc"),
            *extra]


def variables(path):
    """Every variable of a NetCDF file as raw bytes (NaN patterns included), with its dtype and shape."""
    with netCDF4.Dataset(path) as nc:
        nc.set_auto_mask(False)
        return {k: (v.dtype, v.shape, np.asarray(v[...]).tobytes()) for k, v in nc.variables.items()}


def assert_same_variables(a, b):
    va, vb = variables(a), variables(b)
    assert sorted(va) == sorted(vb)
    for k in va:
        assert va[k][:2] == vb[k][:2], k
        assert va[k][2] == vb[k][2], f"variable {k} differs"


@pytest.fixture(scope="module")
def reference(whvs_bin, synth_run, tmp_path_factory):
    """The uninterrupted serial run."""
    run, _ = synth_run
    out = tmp_path_factory.mktemp("reference") / "rec"
    r = subprocess.run(reconstruct_cmd(whvs_bin, run, out, "--quiet"), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return run, out


def records(partial):
    return sorted((partial / "frames").glob("*.rec"))


def test_killed_twice_then_resumed_equals_the_uninterrupted_run(whvs_bin, reference, tmp_path):
    run, ref = reference
    out = tmp_path / "rec"
    partial = pathlib.Path(str(out) + ".partial")
    # Killed (SIGKILL, from inside: the hidden test hook) after 4 frames...
    r = subprocess.run(reconstruct_cmd(whvs_bin, run, out, "--quiet", "--stop-after-frames", "4"),
                       capture_output=True, text=True)
    assert r.returncode == -signal.SIGKILL, (r.returncode, r.stderr)
    assert not out.exists() and partial.is_dir()
    assert not list(partial.glob("*.nc")), "no NetCDF may exist before the run is complete"
    assert len(records(partial)) == 4
    progress = json.loads((partial / "progress" / "rank_0000.json").read_text())
    assert progress["done"] == 4 and progress["total"] == 12 and progress["frames_per_hour"] > 0
    # ...restarted with the same command, killed again after 3 more...
    r = subprocess.run(reconstruct_cmd(whvs_bin, run, out, "--stop-after-frames", "3"), capture_output=True, text=True)
    assert r.returncode == -signal.SIGKILL
    assert "resuming" in r.stderr and "4 of 12 frames" in r.stderr, r.stderr
    assert len(records(partial)) == 7
    # ...a record damaged on disk (cut short) is detected and recomputed...
    victim = records(partial)[5]
    victim.write_bytes(victim.read_bytes()[:100])
    # ...and the same command again finishes the run.
    r = subprocess.run(reconstruct_cmd(whvs_bin, run, out), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "computing it again" in r.stderr, r.stderr
    assert out.is_dir() and not partial.exists()
    assert sorted(p.name for p in out.iterdir()) == [".whvs-output", "config", "eta.nc", "planes.txt", "summary.json"]
    assert_same_variables(ref / "eta.nc", out / "eta.nc")
    assert (out / "planes.txt").read_text() == (ref / "planes.txt").read_text()
    for f in ("ext_R.xml", "ext_T.xml", "intrinsics_00.xml"):
        assert (out / "config" / f).read_bytes() == (ref / "config" / f).read_bytes()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames_resumed"] == 6  # 7 recorded, one of them damaged


def test_killed_from_outside_during_the_setup_then_resumed(whvs_bin, reference, tmp_path):
    """SIGKILL from outside while the calibration pass runs (manifest written, no frame yet)."""
    run, ref = reference
    out = tmp_path / "rec"
    partial = pathlib.Path(str(out) + ".partial")
    p = subprocess.Popen(reconstruct_cmd(whvs_bin, run, out, "--quiet"), stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while not (partial / "manifest.json").exists() and time.time() < deadline and p.poll() is None:
        time.sleep(0.01)
    time.sleep(0.5)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert p.returncode == -signal.SIGKILL
    assert not out.exists() and partial.is_dir()
    r = subprocess.run(reconstruct_cmd(whvs_bin, run, out, "--quiet"), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert_same_variables(ref / "eta.nc", out / "eta.nc")


def test_a_restart_with_other_options_is_refused_and_keeps_the_frames(whvs_bin, reference, tmp_path):
    run, _ = reference
    out = tmp_path / "rec"
    partial = pathlib.Path(str(out) + ".partial")
    r = subprocess.run(reconstruct_cmd(whvs_bin, run, out, "--quiet", "--stop-after-frames", "2"),
                       capture_output=True, text=True)
    assert r.returncode == -signal.SIGKILL
    before = {p.name: p.read_bytes() for p in records(partial)}
    r = subprocess.run(reconstruct_cmd(whvs_bin, run, out, "--quiet", "--block-size", "11"),
                       capture_output=True, text=True)
    assert r.returncode == 1
    assert r.stderr.startswith("whvs: error:"), r.stderr
    assert "interrupted run" in r.stderr and "options.block_size: 13" in r.stderr, r.stderr
    assert "--restart" in r.stderr
    assert {p.name: p.read_bytes() for p in records(partial)} == before
    assert not out.exists()


def test_a_corrupt_image_in_the_middle_is_a_reported_nan_frame(whvs_bin, reference, tmp_path):
    run, ref = reference
    bad = tmp_path / "bad"
    for d in ("cam0", "cam1", "config"):
        shutil.copytree(run / d, bad / d)
    shutil.copy(run / "run.json", bad / "run.json")
    png = bad / "cam1" / "000005.png"
    png.write_bytes(png.read_bytes()[:2000])  # cut short, as a full disk leaves it
    out = tmp_path / "rec"
    r = subprocess.run([whvs_bin, "reconstruct", str(bad), "--out", str(out), "--grid-like", str(run / "gt" / "eta.nc"),
                        "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "000005.png" in r.stderr  # the warning names the file
    with netCDF4.Dataset(out / "eta.nc") as nc:
        status = nc["status"][:]
        failure = nc["failure"][:]
        eta = nc["eta"][:].filled(np.nan)
        text = nc.failed_frames
    assert list(status) == [1] * 5 + [0] + [1] * 6
    assert list(failure) == [0] * 5 + [1] + [0] * 6  # 1 = unreadable_image
    assert np.isnan(eta[5]).all()
    assert all(np.isfinite(eta[k]).mean() > 0.5 for k in range(12) if k != 5)
    assert "frame 5 (unreadable_image)" in text and "000005.png" in text
    summary = json.loads((out / "summary.json").read_text())
    assert [(f["index"], f["failure"]) for f in summary["failed_frames"]] == [(5, "unreadable_image")]
    assert "000005.png" in summary["failed_frames"][0]["error"]


def test_mpirun_two_ranks_equals_serial_and_resumes_with_one(whvs_bin, reference, tmp_path):
    run, ref = reference
    launcher, env = mpirun_two_ranks()
    out = tmp_path / "rec"
    r = subprocess.run(launcher + reconstruct_cmd(whvs_bin, run, out), capture_output=True, text=True, env=env)
    if r.returncode != 0 and "built without MPI" in r.stderr:
        pytest.skip("whvs built without MPI")
    assert r.returncode == 0, r.stderr
    assert "(2 MPI ranks)" in r.stdout, r.stdout
    assert "rank 1/2 [6, 12)" in r.stderr, r.stderr  # progress per rank, contiguous blocks
    assert_same_variables(ref / "eta.nc", out / "eta.nc")
    assert json.loads((out / "summary.json").read_text())["ranks"] == 2
    # Both ranks killed (one dies, mpirun ends the other) after rank 1 recorded 2 frames;
    # resumed by one plain process: still the same eta.nc.
    out2 = tmp_path / "rec2"
    r = subprocess.run(launcher + reconstruct_cmd(whvs_bin, run, out2, "--quiet", "--stop-after-frames", "2"),
                       capture_output=True, text=True, env=env)
    assert r.returncode != 0
    partial = pathlib.Path(str(out2) + ".partial")
    assert not out2.exists() and len(records(partial)) >= 2
    r = subprocess.run(reconstruct_cmd(whvs_bin, run, out2, "--quiet"), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert_same_variables(ref / "eta.nc", out2 / "eta.nc")
