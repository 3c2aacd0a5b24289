"""The automatic sea mask on a rendered shore (rocks in the foreground, a beach, the horizon in
view; the `shore` preset at a third of its resolution): against the exact sea masks of
`whvs synth` (gt/sea/) through `whvs eval`, with and without the mask, and the grid it bounds."""
import json
import subprocess

import pytest

# The shore preset's rig at 640x360 (focal 350 px): disparities a third of the full size's,
# so the resolved range is set to 10% of the camera height per pixel (d_p >= 10 px, ~35 m).
SCENE = {"rig": {"width": 640, "height": 360, "focal_px": 350, "principal_offset_px": 1.3},
         "region": {"u0": 6, "u1": 634, "v0": 6, "v1": 354}, "grid": {"dx": 0.4}}
RANGE = ["--max-height-error", "0.1"]


def whvs(whvs_bin, *args):
    r = subprocess.run([whvs_bin, *map(str, args)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r.stdout


@pytest.fixture(scope="module")
def shore(whvs_bin, tmp_path_factory):
    d = tmp_path_factory.mktemp("shore")
    (d / "scene.json").write_text(json.dumps(SCENE))
    whvs(whvs_bin, "synth", "--preset", "shore", "--scene", d / "scene.json", "--frames", 5, "--fps", 4,
         "--out", d / "synth", "--no-velocity", "--no-preview")
    return d


def mask_run(whvs_bin, shore, name, *extra):
    out = shore / name
    whvs(whvs_bin, "reconstruct", shore / "synth", "--out", out, "--write-masks", "--quiet", *RANGE, *extra,
         "--grid-like", shore / "synth" / "gt" / "eta.nc")
    whvs(whvs_bin, "eval", out, "--truth", shore / "synth")
    return json.load(open(out / "eval.json")), json.load(open(out / "summary.json"))


def test_the_mask_finds_the_sea_and_leaves_rocks_and_land_out(whvs_bin, shore):
    auto, s = mask_run(whvs_bin, shore, "auto")
    none, s_none = mask_run(whvs_bin, shore, "none", "--no-auto-mask")
    m, m_none = auto["sea_mask"], none["sea_mask"]
    # Measured at this size: precision 0.964, recall 0.927 with the mask; without it the rocks
    # and the beach count as sea (precision 0.806) and nothing is removed but the range.
    assert m["precision"] > 0.93 and m["recall"] > 0.9, m
    assert m["precision"] > m_none["precision"] + 0.08, (m, m_none)
    assert s["sea_mask"]["still"] > 0.05 and s_none["sea_mask"]["still"] == 0
    shares = s["sea_mask"]
    assert abs(sum(shares[k] for k in ("user", "range", "still", "off_sea", "kept")) - 1) < 1e-6, shares


def test_the_default_grid_stops_where_the_stereo_stops_resolving(whvs_bin, shore):
    out = shore / "grid"
    whvs(whvs_bin, "reconstruct", shore / "synth", "--out", out, "--quiet", *RANGE)
    g = json.load(open(out / "summary.json"))["grid"]
    assert "resolved range" in g["chosen"], g
    # d_p >= 10 px: depth at most f B / 10 = 35 m along the optical axis, about as far in X.
    assert g["x0"] + (g["nx"] - 1) * g["dx"] < 40, g
    # A maximum range of 20 m (from cam0, 5.2 m up) bounds it further, and is recorded.
    out = shore / "grid20"
    whvs(whvs_bin, "reconstruct", shore / "synth", "--out", out, "--quiet", *RANGE, "--max-range", 20)
    g20 = json.load(open(out / "summary.json"))["grid"]
    assert g20["x0"] + (g20["nx"] - 1) * g20["dx"] <= 20 + g20["dx"], g20
    assert "--max-range" in g20["chosen"]
