"""Regression guard for the shipped WHVS-Net weights (models/whvsnet.pt, issue 4).

The crop (python/tests/data/whvsnet_guard, made by scripts/make-whvsnet-guard-crop.py) is a
256x512 piece of a held-out validation frame (make-training-data.py --seed 2, never trained
on), cut as the training crops are: the right crop is shifted so the network sees residual
disparities of 32-92 px. The shipped model must reconstruct it within the stated EPE; SGBM on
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
GUARD_MEASURED = float(json.load(open(ROOT / "models" / "whvsnet.json"))["guard_crop_epe_px"]) if (
    ROOT / "models" / "whvsnet.json").exists() else None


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
    d = whvs.disparity(left, right, method="whvs", model=str(MODEL), min_disparity=0,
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
