"""The real arctic ship sequence (../shared/data/arctic, six pairs at 2 Hz, no extrinsics):
self-calibration, the ship masks of data/arctic, one sea plane per frame (the ship moves),
and eta grids whose standard deviation is consistent from frame to frame."""
import json
import pathlib
import subprocess

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
ARCTIC = ROOT.parent / "shared" / "data" / "arctic"


@pytest.mark.skipif(not ARCTIC.exists(), reason="../shared/data/arctic is not beside the checkout")
def test_arctic_ship_sequence(whvs_bin, tmp_path):
    out = tmp_path / "arctic"
    r = subprocess.run([whvs_bin, "reconstruct", str(ARCTIC), "--out", str(out), "--plane", "frame", "--fps", "2",
                        "--mask0", str(ROOT / "data/arctic/mask_cam0.png"),
                        "--mask1", str(ROOT / "data/arctic/mask_cam1.png"), "--quiet"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    s = json.load(open(out / "summary.json"))
    assert s["self_calibrated"] and s["length_unit"] == "baseline"
    assert s["plane_mode"] == "frame"
    frames = s["frames"]
    assert len(frames) == 6 and all(f["ok"] for f in frames)
    # Most of the region's ~2 M pixels become sea points (measured 1.0-1.4 M per frame).
    assert min(f["points"] for f in frames) > 600_000
    assert min(f["valid_grid_fraction"] for f in frames) > 0.25
    # The planes move with the ship by about a degree, not more (measured: within 0.65 deg of
    # their mean, 0.1-1.1 deg between consecutive frames).
    n = np.array([f["plane"][:3] for f in frames])
    mean = n.mean(axis=0) / np.linalg.norm(n.mean(axis=0))
    tilt = np.degrees(np.arccos(np.clip(n @ mean, -1, 1)))
    assert tilt.max() < 2.0, tilt
    # The criterion: the std of eta within 20% of its mean over the frames (measured
    # -7% .. +7%).
    std = np.array([f["eta_std"] for f in frames])
    assert np.all(np.abs(std / std.mean() - 1) < 0.2), std
    # The ship is kept out: the masks remove it, and what is left is on the sea (few points
    # more than 8 robust sigma off the plane).
    assert max(f["off_plane_points"] / f["points"] for f in frames) < 0.01
    assert (out / "config" / "ext_R.xml").exists() and (out / "config" / "ext_T.xml").exists()
