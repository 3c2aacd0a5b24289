"""`whvs study occlusion` from the command line: the outputs read with the csv module, json and
xarray (consistent with each other), and bad input (exit 1, a message naming the option,
nothing written). The study's numbers are tested in src/whvs/pipeline/occlusion_study_test.cc."""
import csv
import json
import math
import subprocess

import numpy as np
import pytest


def run(whvs_bin, *args):
    return subprocess.run([whvs_bin, "study", "occlusion", *args], capture_output=True, text=True)


def test_outputs_agree_and_open(whvs_bin, tmp_path):
    out = tmp_path / "study"
    r = run(whvs_bin, "--out", str(out), "--no-nn", "--scale", "0.25", "--frames", "2", "--ratios", "0.1",
            "--patterns", "localized", "--quiet")
    assert r.returncode == 0, r.stderr
    assert "non-overlapping field of view" in r.stdout
    study = json.loads((out / "study.json").read_text())
    rows = list(csv.DictReader((out / "table.csv").open()))
    # localized 0% and 10% (SV) + the non-overlap SV row
    assert [(x["pattern"], x["method"]) for x in rows] == [("localized", "SV"), ("localized", "SV"), ("non-overlap", "SV")]
    for jrow, crow in zip(study["rows"], rows):
        assert float(crow["ratio_pct"]) == pytest.approx(100 * jrow["ratio"])
        assert float(crow["dsv0_mean_abs_all_m"]) == pytest.approx(jrow["vs_sv0"]["all"]["mean_abs_m"], rel=1e-5)
        assert float(crow["truth_mean_abs_all_m"]) == pytest.approx(jrow["vs_truth"]["all"]["mean_abs_m"], rel=1e-5)
    assert abs(float(rows[1]["mask_ratio_cam0_pct"]) - 10) < 0.5
    assert float(rows[0]["dsv0_mean_abs_all_m"]) == 0.0  # the reference against itself
    assert study["non_overlap"]["SV"]["coverage"]["occluded"] < 0.1  # SV sees nothing in the band
    import xarray as xr

    with xr.open_dataset(out / "error_maps.nc") as ds:
        names = [v for v in ds.data_vars if v.startswith("abs_deta_")]
        assert len(names) == 2  # SV: localized 10%, non-overlap
        for v in names:
            assert ds[v].attrs["units"] == "m" and ds[v].dims == ("y", "x")
            vals = ds[v].values
            assert math.isfinite(float(vals[~(vals != vals)].max()))
        # Each scenario's occluded nodes of frame 0 (the band for the non-overlap case): 0 / 1, not empty.
        masks = sorted(v for v in ds.data_vars if v.startswith("occluded_"))
        assert masks == ["occluded_localized_10_0_", "occluded_non_overlapping_field_of_view"]
        for v in masks:
            vals = ds[v].values
            assert set(np.unique(vals)) <= {0, 1} and vals.sum() > 0
    assert (out / "fig5c_error_vs_ratio.png").stat().st_size > 1000
    assert (out / "fig5d_error_maps.png").stat().st_size > 1000
    # whvs report shows the study's Fig. 5 (its own figures and table), and no "Fig. 5 missing" note.
    rep = tmp_path / "report"
    r = subprocess.run([whvs_bin, "report", str(out), "--out", str(rep)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    html = (rep / "index.html").read_text()
    assert "fig5c_error_vs_ratio.png" in html and "fig5d_error_maps.png" in html
    assert "Fig. 5 (occlusions)" not in html
    assert (rep / "fig5c_error_vs_ratio.png").read_bytes() == (out / "fig5c_error_vs_ratio.png").read_bytes()
    numbers = json.loads((rep / "report.json").read_text())
    assert numbers["fig5_study"][0]["rows"] == study["rows"]


@pytest.mark.parametrize("args,words", [
    (["--ratios", "0.1,2"], ["--ratios", "[0, 0.9]"]),
    (["--patterns", "fog"], ["--patterns", "fog"]),
    (["--ratios", "0.1", "--nn-ratios", "0.2", "--model", "x.pt"], ["--nn-ratios", "0.2"]),
    (["--frames", "0"], ["--frames"]),
    (["--plane", "tilted"], ["--plane", "tilted"]),
    (["--scene", "/nonexistent/scene.json"], ["--scene", "/nonexistent/scene.json"]),
])
def test_bad_input_is_a_clear_error(whvs_bin, tmp_path, args, words):
    out = tmp_path / "bad"
    r = run(whvs_bin, "--out", str(out), "--no-nn", *args)
    assert r.returncode == 1
    assert r.stderr.startswith("whvs: error:")
    for w in words:
        assert w in r.stderr, r.stderr
    assert not out.exists() and not (tmp_path / "bad.partial").exists()


def test_existing_output_needs_overwrite(whvs_bin, tmp_path):
    out = tmp_path / "taken"
    out.mkdir()
    r = run(whvs_bin, "--out", str(out), "--no-nn")
    assert r.returncode == 1 and "--overwrite" in r.stderr
