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


needs_arctic = pytest.mark.skipif(not ARCTIC.exists(), reason="../shared/data/arctic is not beside the checkout")


def reconstruct(whvs_bin, out, *extra):
    r = subprocess.run([whvs_bin, "reconstruct", str(ARCTIC), "--out", str(out), "--plane", "frame", "--fps", "2",
                        "--quiet", *extra], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return json.load(open(out / "summary.json"))


@pytest.fixture(scope="module")
def masked_run(whvs_bin, tmp_path_factory):
    """The sequence with the hand-drawn ship masks of data/arctic."""
    out = tmp_path_factory.mktemp("arctic") / "masked"
    return reconstruct(whvs_bin, out, "--mask0", str(ROOT / "data/arctic/mask_cam0.png"),
                       "--mask1", str(ROOT / "data/arctic/mask_cam1.png"))


@needs_arctic
def test_arctic_ship_sequence(masked_run):
    s = masked_run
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
    # stand off the plane: measured 0.2-1.1% per frame, blocks of mismatches along the hull).
    assert max(f["off_plane_points"] / f["points"] for f in frames) < 0.02
    assert s["settings"]["mask0"].endswith("mask_cam0.png")


def read_png(path):
    import matplotlib.image

    return np.rint(matplotlib.image.imread(str(path)) * 255).astype(np.uint8)


@needs_arctic
def test_arctic_without_masks_finds_the_ship(whvs_bin, tmp_path, masked_run):
    """No masks given: the automatic sea mask removes the railing and the hull. Its sea agrees
    with the hand-drawn masks over the pixels it judges (the region within the resolved range,
    inside the view), and std(eta) agrees with the masked run's."""
    out = tmp_path / "auto"
    s = reconstruct(whvs_bin, out, "--write-masks")
    assert (out / "config" / "ext_R.xml").exists() and (out / "config" / "ext_T.xml").exists()
    (ref,) = [d.name for d in (out / "masks").iterdir()]  # the left (reference) camera: cam1 here
    hand = read_png(ROOT / "data/arctic" / f"mask_{ref}.png") > 0
    ious = []
    for k in range(6):
        m = read_png(out / "masks" / ref / f"{k:06d}.png")
        assert set(np.unique(m)) <= {0, 128, 255}
        judged, sea = m != 128, m == 255
        ious.append((sea & hand & judged).sum() / ((sea | hand) & judged).sum())
    # Measured IoU 0.95-0.98 per frame; the target is 0.8.
    assert min(ious) > 0.9, ious
    # The still railing and hull: measured 1.8% of the region removed as still.
    assert 0.005 < s["sea_mask"]["still"] < 0.1, s["sea_mask"]
    # std(eta) within 5% of the masked run's (measured +3.5%).
    auto = np.mean([f["eta_std"] for f in s["frames"]])
    masked = np.mean([f["eta_std"] for f in masked_run["frames"]])
    assert abs(auto / masked - 1) < 0.05, (auto, masked)
