"""Shared fixtures: the whvs binary and a small synthetic run made once per session."""
import json
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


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
