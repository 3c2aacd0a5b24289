"""The training-data draws of scripts/make-training-data.py: the held-out family is disjoint from
every training draw, each family's scenes stay in their documented ranges, and every drawn
scene is accepted by `whvs synth`'s scene check (rendered for one tiny frame)."""
import importlib.util
import json
import math
import random
import subprocess

import pytest

from conftest import ROOT

SPEC = importlib.util.spec_from_file_location("make_training_data", ROOT / "scripts" / "make-training-data.py")
MTD = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(MTD)


def draws(family, n, seed):
    rng = random.Random(seed)
    return [MTD.draw_scene(rng, family) for _ in range(n)]


def in_heldout_family(s):
    """What defines the held-out family (the script's docstring): its focal length, height, sky
    and JPEG quality; a training draw must miss at least one of them (in fact all)."""
    r, light, sensor = s["rig"], s["light"], s["sensor"]
    return (r["focal_px"] < 1200, r["height_above_sea"] < 6.0, light["sky"] == "overcast",
            70 <= sensor["jpeg_quality"] <= 85)


def test_training_draws_never_enter_the_held_out_family():
    for s in draws("train", 2000, 1):
        assert not any(in_heldout_family(s)), s
        r = s["rig"]
        assert 0.3 <= r["baseline"] <= 5.0 and 6.0 <= r["height_above_sea"] <= 40.0
        assert 10.0 <= r["pitch_deg"] <= 70.0 and 1200 <= r["focal_px"] <= 5000
        assert MTD.rig_fits(r)
        hs, fp = s["sea"]["hs"], 1.0 / s["sea"]["tp"]
        assert not MTD.near_preset(hs, fp)


def test_held_out_draws_are_the_family():
    for s in draws("heldout", 500, 9):
        assert all(in_heldout_family(s)), s
        assert (s["rig"]["width"], s["rig"]["height"]) == (1920, 1080)
        assert -0.30 <= s["rig"]["distortion0"][0] <= -0.20


def test_the_region_lies_below_the_horizon():
    """The region (auto exposure, the truth grid of test sequences) starts below the horizon line
    v = h / 2 - f tan(pitch) of an unrolled camera."""
    for family in ("train", "heldout"):
        for s in draws(family, 500, 3):
            r = s["rig"]
            horizon = r["height"] / 2 - r["focal_px"] * math.tan(math.radians(r["pitch_deg"]))
            assert s["region"]["v0"] > horizon + 0.05 * r["height"], s


@pytest.mark.parametrize("family", ["train", "heldout"])
def test_whvs_synth_accepts_the_drawn_scenes(whvs_bin, tmp_path, family):
    """Five draws of each family pass the scene check: rendered for one frame at a reduced size
    (the same fields, a 320 x 240 image with the focal length scaled alike)."""
    for k, s in enumerate(draws(family, 5, 11)):
        r = s["rig"]
        scale = 320.0 / r["width"]
        r["focal_px"] = round(r["focal_px"] * scale, 2)
        r["width"], r["height"] = 320, int(round(r["height"] * scale))
        s["region"] = MTD.region_of(r)
        s["grid"] = {"dx": 1.0, "x_min": 0.0, "x_max": 4.0, "y_min": -2.0, "y_max": 2.0}
        scene = tmp_path / f"scene_{k}.json"
        scene.write_text(json.dumps(s))
        out = tmp_path / f"run_{k}"
        r = subprocess.run([whvs_bin, "synth", "--scene", str(scene), "--frames", "1", "--out", str(out),
                            "--no-velocity", "--no-preview", "--quiet", "--threads", "1"],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        assert (out / "rectified" / "cam0" / "000000.png").exists()
