"""Shared fixtures: the whvs binary and a small synthetic run made once per test run."""
import json
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def build_python_dir():
    """BUILD/python (the package with its extension): $WHVS_PYTHON_DIR, else next to $WHVS_BIN
    (BUILD/apps/whvs/whvs), else ROOT/build/python."""
    if os.environ.get("WHVS_PYTHON_DIR"):
        return pathlib.Path(os.environ["WHVS_PYTHON_DIR"])
    if os.environ.get("WHVS_BIN"):
        return pathlib.Path(os.environ["WHVS_BIN"]).resolve().parents[2] / "python"
    return ROOT / "build" / "python"


def import_whvs(require_extension=True):
    """Imports the package whvs from the build tree (no pip install needed)."""
    d = build_python_dir()
    if str(d) not in sys.path:
        sys.path.insert(0, str(d))
    import whvs

    if require_extension and not whvs.HAVE_EXTENSION:
        pytest.fail(f"whvs imported from {whvs.__file__} without its extension _whvs: build it "
                    f"(cmake with pybind11-dev, WHVS_BUILD_PYTHON=ON) into {d}")
    return whvs


@pytest.fixture(scope="session")
def whvs_bin():
    path = pathlib.Path(os.environ.get("WHVS_BIN", ROOT / "build" / "apps" / "whvs" / "whvs"))
    if not path.exists():
        pytest.fail(f"whvs binary not found at {path}: build first (make build) or set WHVS_BIN")
    return str(path)


def small_scene(scale=0.25):
    """The default rig at a quarter of its resolution (same angles), as a scene file."""
    return {
        "name": "small",
        "rig": {"width": int(2456 * scale), "height": int(2058 * scale), "focal_px": 2460 * scale,
                "principal_offset_px": 6 * scale},
        "region": {"u0": int(412 * scale), "u1": int(2044 * scale), "v0": int(389 * scale),
                   "v1": int(1669 * scale)},
        "grid": {"dx": 0.2},
    }


def run_synth(whvs_bin, directory, frames, fps):
    scene = directory / "scene.json"
    scene.write_text(json.dumps(small_scene()))
    out = directory / "run"
    r = subprocess.run([whvs_bin, "synth", "--scene", str(scene), "--frames", str(frames), "--fps", str(fps),
                        "--out", str(out), "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return out, r.stdout


@pytest.fixture(scope="session")
def synth_run(whvs_bin, tmp_path_factory):
    """A 12-frame, 8 Hz synthetic run of the small scene."""
    return run_synth(whvs_bin, tmp_path_factory.mktemp("synth"), 12, 8)


@pytest.fixture(scope="session")
def synth_run_50hz(whvs_bin, tmp_path_factory):
    """A 3-frame, 50 Hz run: fine enough in time for finite differences of eta."""
    return run_synth(whvs_bin, tmp_path_factory.mktemp("synth50"), 3, 50)


@pytest.fixture(scope="session")
def reconstruct_run(whvs_bin, synth_run, tmp_path_factory):
    """`whvs reconstruct` of the 12-frame small run on its ground-truth grid, with every
    optional output (PFM disparities, PLY clouds, the WASS layout). About 3 s on 2 cores."""
    run, _ = synth_run
    out = tmp_path_factory.mktemp("reconstruct") / "rec"
    r = subprocess.run([whvs_bin, "reconstruct", str(run), "--out", str(out), "--grid-like",
                        str(run / "gt" / "eta.nc"), "--write-disparity", "--write-ply", "--wass-compat",
                        "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return run, out


def mpirun_two_ranks():
    """The launcher and environment for a two-rank run (skips when mpirun is missing)."""
    import shutil
    path = shutil.which("mpirun")
    if path is None:
        pytest.skip("mpirun not installed (Debian: openmpi-bin)")
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    return [path, "--oversubscribe", "-n", "2"], env


def run_whvs(whvs_bin, *args):
    r = subprocess.run([whvs_bin, *map(str, args)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r


@pytest.fixture(scope="session")
def sea_record(whvs_bin, tmp_path_factory):
    """A ground-truth-only record (no images): 48 frames at 4 Hz of A1 on a 1 m grid, waves up to
    k = 4 rad/m (what the grid resolves), exact velocities at z = 0 and -1 m. A few seconds."""
    d = tmp_path_factory.mktemp("sea")
    scene = d / "scene.json"
    scene.write_text(json.dumps({"grid": {"dx": 1.0, "x_min": 10, "x_max": 34, "y_min": -12, "y_max": 12},
                                 "sea": {"k_cutoff": 4.0}, "velocity_depths": [0.0, -1.0]}))
    out = d / "synth"
    run_whvs(whvs_bin, "synth", "--preset", "A1", "--scene", scene, "--no-images", "--frames", 48, "--fps", 4,
             "--out", out, "--quiet")
    return out


@pytest.fixture(scope="session")
def sea_spectrum(whvs_bin, sea_record):
    """`whvs spectrum` of the sea record, once alone and once against itself as the reference."""
    eta = sea_record / "gt" / "eta.nc"
    alone, ref = sea_record.parent / "spectrum", sea_record.parent / "spectrum_ref"
    run_whvs(whvs_bin, "spectrum", eta, "--out", alone, "--segment", 16, "--no-figures", "--quiet")
    run_whvs(whvs_bin, "spectrum", eta, "--out", ref, "--segment", 16, "--reference", eta, "--no-figures", "--quiet")
    return alone, ref


@pytest.fixture(scope="session")
def sea_velocity(whvs_bin, sea_record):
    """`whvs velocity --truth` of the sea record."""
    out = sea_record.parent / "velocity"
    run_whvs(whvs_bin, "velocity", sea_record / "gt" / "eta.nc", "--out", out, "--truth", sea_record, "--depths",
             "-0.5,-1,-2", "--figures", 0, "--quiet")
    return out
