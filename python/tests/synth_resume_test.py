"""Long synthetic records: `whvs synth` killed and resumed, refused with other options, and split
among MPI ranks (`mpirun -n 2`), on a tiny scene (the default rig at 15% of its resolution, 4
frames at 8 Hz, localized occlusions; about 3 s per run on 2 cores).

Known answers: every frame is rendered from the scene, its time and its index alone (the sensor
noise and occlusions are seeded by the frame index; the exposure is frame 0's, kept exactly in
OUT.partial/setup.json), so a resumed run or an MPI run must write the same files as an
uninterrupted serial run byte for byte, and the same NetCDF variables and attributes (the NetCDF
files themselves are HDF5 containers, compared by content). run.json differs only in
frames_resumed and ranks."""
import json
import pathlib
import signal
import subprocess

import netCDF4
import numpy as np
import pytest

from conftest import mpirun_two_ranks, small_scene

FRAMES, FPS = 4, 8


def scene_file(directory):
    # Waves to 8 rad/m and two depth levels: half the cost of the default sea, the same code paths.
    scene = dict(small_scene(0.15), occlusion={"pattern": "localized", "ratio": 0.1}, sea={"k_cutoff": 8.0},
                 velocity_depths=[0.0, -1.0])
    path = directory / "scene.json"
    path.write_text(json.dumps(scene))
    return path


def synth_cmd(whvs_bin, scene, out, *extra, frames=FRAMES, fps=FPS):
    return [whvs_bin, "synth", "--scene", str(scene), "--frames", str(frames), "--fps", str(fps), "--out", str(out),
            *extra]


def partial_of(out):
    return pathlib.Path(str(out) + ".partial")


def records(partial):
    return sorted((partial / "frames").glob("*.rec"))


def netcdf_content(path):
    """Every variable (raw bytes, NaN patterns included, dtype, shape, attributes) and the global
    attributes of a NetCDF file."""
    with netCDF4.Dataset(path) as nc:
        nc.set_auto_mask(False)
        variables = {k: (v.dtype, v.shape, np.asarray(v[...]).tobytes(), {a: str(v.getncattr(a)) for a in v.ncattrs()})
                     for k, v in nc.variables.items()}
        return variables, {a: str(nc.getncattr(a)) for a in nc.ncattrs()}


def assert_same_output(a, b, resumed=0, ranks=1):
    files_a = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    files_b = sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    assert files_a == files_b
    for rel in files_a:
        if rel.suffix == ".nc":
            assert netcdf_content(a / rel) == netcdf_content(b / rel), rel
        elif rel.name == "run.json":
            ra, rb = json.loads((a / rel).read_text()), json.loads((b / rel).read_text())
            assert (rb["frames_resumed"], rb["ranks"]) == (resumed, ranks)
            for r in (ra, rb):
                del r["frames_resumed"], r["ranks"]
            assert ra == rb
        else:
            assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel


@pytest.fixture(scope="module")
def reference(whvs_bin, tmp_path_factory):
    """The uninterrupted serial run."""
    d = tmp_path_factory.mktemp("synth_reference")
    scene = scene_file(d)
    out = d / "run"
    r = subprocess.run(synth_cmd(whvs_bin, scene, out, "--quiet"), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    for f in ("cam0/000003.png", "masks/cam1/000003.png", "gt/disparity/000003.pfm", "gt/velocity.nc",
              "preview/pair_000000.png", "preview/eta_000000.png"):
        assert (out / f).is_file(), f
    return scene, out


def test_synth_killed_twice_then_resumed_equals_the_uninterrupted_run(whvs_bin, reference, tmp_path):
    scene, ref = reference
    out = tmp_path / "run"
    partial = partial_of(out)
    # Killed (SIGKILL, from inside: the hidden test hook) once the first frame is recorded...
    r = subprocess.run(synth_cmd(whvs_bin, scene, out, "--quiet", "--stop-after-frames", "1"), capture_output=True,
                       text=True)
    assert r.returncode == -signal.SIGKILL, (r.returncode, r.stderr)
    assert not out.exists() and partial.is_dir()
    assert not list(partial.rglob("*.nc")), "no NetCDF may exist before every frame is recorded"
    assert len(records(partial)) == 1 and (partial / "cam1" / "000000.png").is_file()
    assert json.loads((partial / "manifest.json").read_text())["options"]["frames"] == FRAMES
    progress = json.loads((partial / "progress" / "rank_0000.json").read_text())
    assert progress["done"] == 1 and progress["total"] == FRAMES
    # ...restarted with the same command, killed again after one more...
    r = subprocess.run(synth_cmd(whvs_bin, scene, out, "--stop-after-frames", "1"), capture_output=True, text=True)
    assert r.returncode == -signal.SIGKILL
    assert f"resuming: 1 of {FRAMES} frames done" in r.stderr, r.stderr
    assert len(records(partial)) == 2
    # ...a record damaged on disk (cut short) is detected and its frame rendered again...
    victim = records(partial)[1]
    victim.write_bytes(victim.read_bytes()[:100])
    # ...and the same command again finishes the run.
    r = subprocess.run(synth_cmd(whvs_bin, scene, out), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "000001.rec" in r.stderr and "rendering it again" in r.stderr, r.stderr
    assert f"frames resumed       1 of {FRAMES}" in r.stdout, r.stdout
    assert out.is_dir() and not partial.exists()
    assert_same_output(ref, out, resumed=1)


def test_synth_with_other_options_than_its_interrupted_run_is_refused(whvs_bin, reference, tmp_path):
    """--no-ground-truth records (statistics only) resume too; other options are refused while
    OUT.partial holds the frames; --overwrite discards a mismatched OUT.partial and starts afresh."""
    scene, _ = reference
    out = tmp_path / "run"
    partial = partial_of(out)
    args = ["--no-ground-truth", "--no-rectified", "--no-preview", "--quiet"]
    r = subprocess.run(synth_cmd(whvs_bin, scene, out, *args, "--stop-after-frames", "1", frames=2),
                       capture_output=True, text=True)
    assert r.returncode == -signal.SIGKILL, r.stderr
    before = {p.name: p.read_bytes() for p in records(partial)}
    assert len(before) == 1 and all(len(b) < 200 for b in before.values())
    r = subprocess.run(synth_cmd(whvs_bin, scene, out, *args, frames=2, fps=10), capture_output=True, text=True)
    assert r.returncode == 1, r.stderr
    errors = [line for line in r.stderr.splitlines() if line.startswith("whvs: error:")]
    assert len(errors) == 1 and str(partial) in errors[0] and "options.fps: 8.0" in errors[0], r.stderr
    assert "--overwrite" in errors[0]
    assert {p.name: p.read_bytes() for p in records(partial)} == before and not out.exists()
    # The same options: resumed and finished.
    r = subprocess.run(synth_cmd(whvs_bin, scene, out, *args, frames=2), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == [".whvs-output", "cam0", "cam1", "config", "masks", "run.json",
                                                     "scene.json"]
    assert sorted(p.name for p in (out / "cam1").iterdir()) == ["000000.png", "000001.png"]
    assert json.loads((out / "run.json").read_text())["frames_resumed"] == 1
    # An interrupted run of other options beside the finished one: --overwrite discards it.
    r = subprocess.run(synth_cmd(whvs_bin, scene, out, *args, "--overwrite", "--stop-after-frames", "1",
                                 frames=2, fps=10), capture_output=True, text=True)
    assert r.returncode == -signal.SIGKILL, r.stderr
    r = subprocess.run(synth_cmd(whvs_bin, scene, out, *args[:-1], "--overwrite", frames=2), capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    assert "discarding an interrupted run" in r.stderr and "options.fps" in r.stderr, r.stderr
    run = json.loads((out / "run.json").read_text())
    assert run["fps"] == FPS and run["frames_resumed"] == 0 and not partial.exists()


def test_synth_mpirun_two_ranks_equals_serial_and_resumes_with_one(whvs_bin, reference, tmp_path):
    scene, ref = reference
    launcher, env = mpirun_two_ranks()
    out = tmp_path / "run"
    r = subprocess.run(launcher + synth_cmd(whvs_bin, scene, out), capture_output=True, text=True, env=env)
    if r.returncode != 0 and "built without MPI" in r.stderr:
        pytest.skip("whvs built without MPI")
    assert r.returncode == 0, r.stderr
    assert "(2 MPI ranks)" in r.stdout, r.stdout
    assert r.stdout.count("whvs synth:") == 1, r.stdout  # rank 0 alone reports
    assert "synth rank 1/2 [2, 4)" in r.stderr, r.stderr  # progress per rank, contiguous blocks
    assert_same_output(ref, out, ranks=2)
    # Both ranks killed (one dies, mpirun ends the other) after their first frame; resumed by one
    # plain process: still the same output.
    out2 = tmp_path / "run2"
    r = subprocess.run(launcher + synth_cmd(whvs_bin, scene, out2, "--quiet", "--stop-after-frames", "1"),
                       capture_output=True, text=True, env=env)
    assert r.returncode != 0
    partial = partial_of(out2)
    assert not out2.exists() and len(records(partial)) >= 1
    resumed = len(records(partial))
    r = subprocess.run(synth_cmd(whvs_bin, scene, out2, "--quiet"), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert_same_output(ref, out2, resumed=resumed)
