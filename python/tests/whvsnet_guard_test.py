"""Regression guard for the shipped WHVS-Net weights (models/whvsnet.pt).

The crop (python/tests/data/whvsnet_guard, made by scripts/make-whvsnet-guard-crop.py) is a
256x512 piece of a held-out validation frame (make-training-data.py --seed 2, never trained
on), the right crop shifted so that its disparities are 32-92 px; the network sees it warped
by the crop's sea plane (least squares on the exact disparities), as whvs reconstruct warps a
frame by its sparse fit. The shipped model must reconstruct it within the stated EPE; SGBM on
the same crop is printed beside it. Skipped only in a build without libtorch.
"""
import json
import os

import numpy as np
import pytest

from conftest import ROOT, import_whvs

DATA = ROOT / "python" / "tests" / "data" / "whvsnet_guard"
MODEL = ROOT / "models" / "whvsnet.pt"
# The shipped model measured GUARD_MEASURED px here (models/whvsnet.json); the guard allows 30% more.
RECORD = json.load(open(ROOT / "models" / "whvsnet.json")) if (ROOT / "models" / "whvsnet.json").exists() else {}
GUARD_MEASURED = RECORD.get("guard_crop_epe_px")
# ...and GUARD_OCCLUDED_MEASURED px with the committed occluders painted in.
GUARD_OCCLUDED_MEASURED = RECORD.get("guard_crop_occluded_epe_px")


def sea_plane_of(gt):
    """The crop's sea-plane disparity guess (a, b, c) of d = a u + b v + c: least squares on the
    exact disparities (what whvs reconstruct's sparse fit estimates)."""
    rows, cols = np.indices(gt.shape)
    valid = np.isfinite(gt)
    return tuple(np.linalg.lstsq(np.c_[cols[valid], rows[valid], np.ones(valid.sum())], gt[valid], rcond=None)[0])


def clean_crop(whvs):
    """The guard crop without occluders: left, right, exact disparity, its column index, where
    it is valid, its sea-plane guess and the test threads."""
    left = whvs.read_image(str(DATA / "left.png"))
    right = whvs.read_image(str(DATA / "right.png"))
    gt = np.load(DATA / "disparity.npy").astype(np.float32)
    cols = np.indices(gt.shape)[1]
    return left, right, gt, cols, np.isfinite(gt), sea_plane_of(gt), int(os.environ.get("WHVS_TEST_THREADS", "1"))


def test_shipped_model_stays_under_its_epe_on_a_held_out_crop():
    whvs = import_whvs()
    if "whvs" not in whvs.disparity_methods():
        pytest.skip("built without libtorch: no WHVS-Net")
    assert MODEL.exists(), f"the shipped model {MODEL} is missing"
    assert GUARD_MEASURED is not None, "models/whvsnet.json (the model's record) is missing"
    left = whvs.read_image(str(DATA / "left.png"))
    right = whvs.read_image(str(DATA / "right.png"))
    gt = np.load(DATA / "disparity.npy").astype(np.float32)
    crop = json.load(open(DATA / "crop.json"))
    assert left.shape == gt.shape == (crop["height"], crop["width"])
    d = whvs.disparity(left, right, method="whvs", model=str(MODEL), min_disparity=0, plane=sea_plane_of(gt),
                       threads=int(os.environ.get("WHVS_TEST_THREADS", "1")))
    inside = np.isfinite(gt) & (np.arange(gt.shape[1])[None, :] - gt >= 1)  # the match lies in the right crop
    ok = inside & np.isfinite(d)
    assert ok.sum() > 0.99 * inside.sum(), f"only {ok.sum() / inside.sum():.1%} of the matchable pixels have a disparity"
    epe = float(np.abs(d - gt)[ok].mean())
    s = whvs.disparity(left, right, method="sgbm", min_disparity=16, num_disparities=96)
    oks = np.isfinite(gt) & np.isfinite(s)
    print(f"guard crop: WHVS-Net EPE {epe:.3f} px (recorded {GUARD_MEASURED:.3f}), "
          f"SGBM EPE {np.abs(s - gt)[oks].mean():.3f} px over {oks.mean():.1%}")
    assert epe <= 1.3 * GUARD_MEASURED, f"WHVS-Net EPE {epe:.3f} px > 1.3 x the recorded {GUARD_MEASURED:.3f} px"


def test_shipped_model_stays_under_its_epe_with_occluders():
    """The same crop with two bright blobs and ~3% speckles painted (DN 235, as `whvs study
    occlusion` paints) into each view, different in each: the EPE over all matchable pixels,
    under the occluders too, must stay within 30% of what the shipped model measured."""
    whvs = import_whvs()
    if "whvs" not in whvs.disparity_methods():
        pytest.skip("built without libtorch: no WHVS-Net")
    assert GUARD_OCCLUDED_MEASURED is not None, "models/whvsnet.json has no guard_crop_occluded_epe_px"
    left = whvs.read_image(str(DATA / "left.png"))
    right = whvs.read_image(str(DATA / "right.png"))
    ol = whvs.read_image(str(DATA / "occluders_left.png")) > 0
    orr = whvs.read_image(str(DATA / "occluders_right.png")) > 0
    assert 0.10 < ol.mean() < 0.25 and 0.10 < orr.mean() < 0.25 and (ol != orr).any()
    left[ol], right[orr] = 235, 235
    gt = np.load(DATA / "disparity.npy").astype(np.float32)
    d = whvs.disparity(left, right, method="whvs", model=str(MODEL), min_disparity=0, plane=sea_plane_of(gt),
                       threads=int(os.environ.get("WHVS_TEST_THREADS", "1")))
    inside = np.isfinite(gt) & (np.arange(gt.shape[1])[None, :] - gt >= 1)
    ok = inside & np.isfinite(d)
    err = np.abs(d - gt)
    epe = float(err[ok].mean())
    s = whvs.disparity(left, right, method="sgbm", min_disparity=16, num_disparities=96)
    oks = np.isfinite(gt) & np.isfinite(s)
    print(f"guard crop with occluders: WHVS-Net EPE {epe:.3f} px (recorded {GUARD_OCCLUDED_MEASURED:.3f}); "
          f"under the left occluders {err[ok & ol].mean():.3f} px, elsewhere {err[ok & ~ol].mean():.3f} px; "
          f"SGBM EPE {np.abs(s - gt)[oks].mean():.3f} px over {oks.mean():.1%}")
    assert epe <= 1.3 * GUARD_OCCLUDED_MEASURED, (
        f"WHVS-Net EPE with occluders {epe:.3f} px > 1.3 x the recorded {GUARD_OCCLUDED_MEASURED:.3f} px")


def test_known_right_occluders_are_no_candidates():
    """The occluded crop with cam1's occluders known (`mask_right`, as `whvs reconstruct --mask1`
    passes them; stereo/whvs_estimator.h SetMasks) and the crop's sea-plane guess: the masked
    right pixels are no correlation candidates and the keys whose match lands on them no
    attention keys, so over the pixels that are visible in both views (left unoccluded, true
    match unoccluded) the EPE is back at the clean crop's level (the shipped model: 0.694 px,
    printed with -s; the bound is 1.3 x the recorded clean EPE). With the occluders unknown the
    residual window of 2 x 32 px about the plane keeps the blobs' wrong matches out of reach
    (0.711 px, same bound). Both views' masks known, with mask_fill (the smooth fill of
    reconstruct --mask-fill; the masks then also leave the encoders' GroupNorm statistics, and
    the keys in the blobs keep their place with the sea plane as cue, key_prior): 0.810 px, same
    bound; painting the blobs instead (mask_paint_radius=8, as the training occluders): 0.867 px,
    bound 1.4 x (not reconstruct's default); the cross fill 1.060 px, worse than the smooth fill
    with this model, bound 1.7 x.
    Bad mask shapes are an error naming the keyword."""
    whvs = import_whvs()
    if "whvs" not in whvs.disparity_methods():
        pytest.skip("built without libtorch: no WHVS-Net")
    left = whvs.read_image(str(DATA / "left.png"))
    right = whvs.read_image(str(DATA / "right.png"))
    ol = whvs.read_image(str(DATA / "occluders_left.png")) > 0
    orr = whvs.read_image(str(DATA / "occluders_right.png")) > 0
    left[ol], right[orr] = 235, 235
    gt = np.load(DATA / "disparity.npy").astype(np.float32)
    rows, cols = np.indices(gt.shape)
    valid = np.isfinite(gt)
    plane = sea_plane_of(gt)
    inside = valid & (cols - gt >= 1)
    match = np.clip(np.round(cols - np.nan_to_num(gt)).astype(int), 0, gt.shape[1] - 1)
    visible = inside & ~ol & ~orr[rows, match]
    mask_right = np.where(orr, 0, 255).astype(np.uint8)
    threads = int(os.environ.get("WHVS_TEST_THREADS", "1"))
    d = whvs.disparity(left, right, method="whvs", model=str(MODEL), min_disparity=0, threads=threads,
                       plane=plane, mask_right=mask_right)
    ok = visible & np.isfinite(d)
    assert ok.sum() > 0.99 * visible.sum()
    epe = float(np.abs(d - gt)[ok].mean())
    unknown = whvs.disparity(left, right, method="whvs", model=str(MODEL), min_disparity=0, threads=threads,
                             plane=plane)
    epe_unknown = float(np.abs(unknown - gt)[ok & np.isfinite(unknown)].mean())
    print(f"guard crop, cam1 occluders known: WHVS-Net EPE {epe:.3f} px on the pixels visible in both views "
          f"({epe_unknown:.3f} px with the occluders unknown)")
    # The residual window about the plane alone keeps the occluders' wrong matches out (they are far from it).
    assert epe_unknown <= 1.3 * GUARD_MEASURED, (
        f"EPE {epe_unknown:.3f} px > 1.3 x the recorded clean {GUARD_MEASURED:.3f} px")
    assert epe <= 1.3 * GUARD_MEASURED, f"EPE {epe:.3f} px > 1.3 x the recorded clean {GUARD_MEASURED:.3f} px"
    mask_left = np.where(ol, 0, 255).astype(np.uint8)
    both = whvs.disparity(left, right, method="whvs", model=str(MODEL), min_disparity=0, threads=threads,
                          plane=plane, mask_left=mask_left, mask_right=mask_right, mask_fill=True)
    ok = visible & np.isfinite(both)
    assert ok.sum() > 0.99 * visible.sum()
    epe_both = float(np.abs(both - gt)[ok].mean())
    painted = whvs.disparity(left, right, method="whvs", model=str(MODEL), min_disparity=0, threads=threads,
                             plane=plane, mask_left=mask_left, mask_right=mask_right, mask_fill=True,
                             mask_paint_radius=8)
    ok_p = visible & np.isfinite(painted)
    epe_painted = float(np.abs(painted - gt)[ok_p].mean())
    print(f"guard crop, both views' occluders known and filled: WHVS-Net EPE {epe_both:.3f} px "
          f"(blobs painted instead, mask_paint_radius=8: {epe_painted:.3f} px)")
    assert epe_both <= 1.3 * GUARD_MEASURED, (
        f"EPE {epe_both:.3f} px > 1.3 x the recorded clean {GUARD_MEASURED:.3f} px")
    assert epe_painted <= 1.4 * GUARD_MEASURED, (
        f"EPE {epe_painted:.3f} px > 1.4 x the recorded clean {GUARD_MEASURED:.3f} px")
    cross = whvs.disparity(left, right, method="whvs", model=str(MODEL), min_disparity=0, threads=threads,
                           plane=plane, mask_left=mask_left, mask_right=mask_right, mask_fill=True,
                           mask_cross_fill=True)
    ok_c = visible & np.isfinite(cross)
    assert ok_c.sum() > 0.99 * visible.sum()
    epe_cross = float(np.abs(cross - gt)[ok_c].mean())
    print(f"guard crop, both views' occluders known, cross-filled through the plane then filled: "
          f"WHVS-Net EPE {epe_cross:.3f} px")
    assert epe_cross <= 1.7 * GUARD_MEASURED, (
        f"EPE {epe_cross:.3f} px > 1.7 x the recorded clean {GUARD_MEASURED:.3f} px")
    with pytest.raises(whvs.Error, match="mask_cross_fill"):
        whvs.disparity(left, right, method="whvs", model=str(MODEL), min_disparity=0, threads=threads,
                       mask_left=mask_left, mask_right=mask_right, mask_fill=True, mask_cross_fill=True)
    with pytest.raises(whvs.Error, match="mask_right"):
        whvs.disparity(left, right, method="whvs", model=str(MODEL), min_disparity=0, threads=threads,
                       mask_right=mask_right[:10])



def test_region_limits_the_values():
    """disparity(region=...): values inside the region only (the image left of it is the
    network's context, stereo/whvs_estimator.h); a bad region is an error naming it."""
    whvs = import_whvs()
    if "whvs" not in whvs.disparity_methods():
        pytest.skip("built without libtorch: no WHVS-Net")
    left = whvs.read_image(str(DATA / "left.png"))
    right = whvs.read_image(str(DATA / "right.png"))
    h, w = left.shape
    gt = np.load(DATA / "disparity.npy").astype(np.float32)
    d = whvs.disparity(left, right, method="whvs", model=str(MODEL), min_disparity=0, threads=1,
                       plane=sea_plane_of(gt), region=(160, 32, w, h))
    assert np.isnan(d[:, :160]).all() and np.isnan(d[:32]).all()
    assert np.isfinite(d[32:, 160:]).mean() > 0.9
    with pytest.raises(whvs.Error, match="region"):
        whvs.disparity(left, right, method="whvs", model=str(MODEL), region=(10, 0, 5, h))


def test_left_context_helps_the_first_columns_of_a_region():
    """A region starting at column 192 of the guard crop: with the left context (the network's
    window starting left of the region, stereo/whvs_estimator.h) its first 64 columns are far
    better than with the window at the region's edge (left_context=False), where their matches
    lie left of the right window. Printed with -s."""
    whvs = import_whvs()
    if "whvs" not in whvs.disparity_methods():
        pytest.skip("built without libtorch: no WHVS-Net")
    left, right, gt, cols, valid, plane, threads = clean_crop(whvs)
    h, w = gt.shape
    epe = {}
    for context in (True, False):
        d = whvs.disparity(left, right, method="whvs", model=str(MODEL), min_disparity=0, threads=threads,
                           plane=plane, region=(192, 0, w, h), left_context=context)
        first = valid & (cols >= 192) & (cols < 256) & np.isfinite(d)
        assert first.sum() > 0.9 * (valid & (cols >= 192) & (cols < 256)).sum()
        epe[context] = float(np.abs(d - gt)[first].mean())
    print(f"guard crop, region from column 192: EPE of its first 64 columns {epe[True]:.3f} px with the left "
          f"context, {epe[False]:.3f} px without")
    assert epe[True] < 0.5 * epe[False]


def test_a_cropped_right_view_stays_accurate():
    """The non-overlap case of `whvs study occlusion` on the guard crop: the right view's first
    160 columns are cropped away (black, masked), so a band of left pixels has its match outside
    the right view. Over the pixels whose match is visible, at least 16 px inside the crop, the
    EPE stays within 1.3 x the clean crop's on the same pixels, with the masked keys keeping their
    place with the sea-plane guess as cue (key_prior, the default, stereo/whvs_estimator.h) and
    without them (the shipped model: 0.490 and 0.455 px, uncropped 0.680 px; printed with -s;
    with the plane-warped input the prior no longer matters on this crop)."""
    whvs = import_whvs()
    if "whvs" not in whvs.disparity_methods():
        pytest.skip("built without libtorch: no WHVS-Net")
    left, right, gt, cols, valid, plane, threads = clean_crop(whvs)
    crop = 160
    right_cropped = right.copy()
    right_cropped[:, :crop] = 0
    mask_left = np.full(gt.shape, 255, np.uint8)  # the left view is whole (both masks given, as the study)
    mask_right = mask_left.copy()
    mask_right[:, :crop] = 0
    visible = valid & (cols - gt >= crop + 16)
    band = valid & (cols - gt < crop)
    assert visible.mean() > 0.3 and band.mean() > 0.2
    clean = whvs.disparity(left, right, method="whvs", model=str(MODEL), min_disparity=0, threads=threads,
                           plane=plane)
    epe = {"clean": float(np.abs(clean - gt)[visible].mean())}
    for prior in (True, False):
        d = whvs.disparity(left, right_cropped, method="whvs", model=str(MODEL), min_disparity=0,
                           threads=threads, plane=plane, mask_left=mask_left, mask_right=mask_right, mask_fill=True,
                           key_prior=prior)
        ok = visible & np.isfinite(d)
        assert ok.sum() > 0.99 * visible.sum()
        epe[prior] = float(np.abs(d - gt)[ok].mean())
    print(f"guard crop, right view cropped at column {crop}: EPE where the match is visible {epe[True]:.3f} px "
          f"with the key prior, {epe[False]:.3f} px without, {epe['clean']:.3f} px uncropped")
    assert epe[True] <= 1.3 * epe["clean"]
    assert epe[False] <= 1.3 * epe["clean"]
