"""`whvs report`: the figure set and index.html of a tiny run, its numbers against whvs eval's,
and the CLI route (whvs report -> python -m whvs.report with BUILD/python on PYTHONPATH)."""
import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image

from conftest import import_whvs, run_whvs



def whvs_report_module():
    import_whvs(require_extension=False)
    import whvs.report as r

    return r


@pytest.fixture(scope="module")
def evaluated_run(whvs_bin, reconstruct_run, tmp_path_factory):
    """A copy of the reconstruct run with eval.json written by whvs eval (so the report finds the truth)."""
    run, out = reconstruct_run
    copy = tmp_path_factory.mktemp("report") / "rec"
    shutil.copytree(out, copy)
    run_whvs(whvs_bin, "eval", copy, "--truth", run)
    return run, copy


def test_report_figures_and_numbers(whvs_bin, evaluated_run, sea_spectrum, sea_velocity, tmp_path):
    run, rec = evaluated_run
    alone, ref = sea_spectrum
    out = tmp_path / "report"
    r = subprocess.run([whvs_bin, "report", str(rec), str(ref), str(alone), str(sea_velocity), "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    for name in ("fig3_elevation.png", "fig_uncertainty.png", "fig4_spectra.png", "fig6_velocity.png"):
        p = out / name
        assert p.exists(), r.stdout
        with Image.open(p) as im:
            assert im.format == "PNG" and im.size[0] >= 1200 and im.size[1] >= 500
            # not a blank canvas: many distinct colours
            assert len(np.unique(np.asarray(im.convert("L")))) > 50
    assert not (out / "fig5_occlusion.png").exists()  # no occlusion study in these inputs
    html = (out / "index.html").read_text()
    for name in ("fig3_elevation.png", "fig4_spectra.png", "fig6_velocity.png"):
        assert f"src='{name}'" in html
    assert "Fig. 5" in html and "occlusion" in html  # said why it is missing
    # the numbers shown are whvs eval's (same definitions, recomputed in Python)
    numbers = json.loads((out / "report.json").read_text())
    ev = json.loads((rec / "eval.json").read_text())["eta"]
    f3 = numbers["fig3"][0]
    assert f3["truth"] == str(run)
    for k in ("r2", "rmse_m", "nrmse", "mae_m", "hs_pred_m", "hs_gt_m", "hs_error_pct"):
        assert f3[k] == pytest.approx(ev[k], rel=1e-4, abs=1e-9), k
    assert f"{ev['r2']:.3f}" in html and f"{ev['rmse_m']:.4f}" in html
    # the reference spectrum is the record itself: PSD R^2 = 1, no errors
    f4 = numbers["fig4"][0]
    assert f4["psd_agreement"]["r2"] == pytest.approx(1.0, abs=1e-12)
    assert f4["comparison"]["hs_error_pct"] == pytest.approx(0.0, abs=1e-9)
    assert numbers["fig6"]["metrics"]["levels"]["surface"]["w"]["all"] < 0.5
    assert "Uncertainty of η (eta_std)" in html


def test_report_skips_what_the_inputs_do_not_allow(sea_velocity, tmp_path):
    rep = whvs_report_module()
    res = rep.make_report([sea_velocity], out=tmp_path / "r", quiet=True)
    assert [p.name for p in res["figures"]] == ["fig6_velocity.png"]
    assert any("Fig. 3" in n for n in res["notes"]) and any("Fig. 4" in n for n in res["notes"])


def test_report_cli_errors_and_help(whvs_bin, tmp_path):
    r = subprocess.run([whvs_bin, "report", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 1 and "not a whvs run folder" in r.stderr and str(tmp_path) in r.stderr
    r = subprocess.run([whvs_bin, "report", str(tmp_path / "missing")], capture_output=True, text=True)
    assert r.returncode == 1 and "no such folder" in r.stderr
    r = subprocess.run([whvs_bin, "report", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "--truth" in r.stdout and re.search(r"usage: whvs report", r.stdout)


def test_report_fig5_from_occluded_runs(whvs_bin, tmp_path):
    """Two conditions that differ only in their occlusions give Fig. 5 (and two bars in Fig. 3c)."""
    from conftest import small_scene

    runs = []
    for ratio in (0.0, 0.1):
        scene = dict(small_scene(), name=f"occ{ratio}")
        if ratio:
            scene["occlusion"] = {"pattern": "localized", "ratio": ratio}
        (tmp_path / f"s{ratio}.json").write_text(json.dumps(scene))
        synth, rec = tmp_path / f"synth{ratio}", tmp_path / f"rec{ratio}"
        run_whvs(whvs_bin, "synth", "--scene", tmp_path / f"s{ratio}.json", "--frames", 2, "--fps", 4, "--out", synth,
                 "--quiet")
        run_whvs(whvs_bin, "reconstruct", synth, "--out", rec, "--fps", 4, "--grid-like", synth / "gt" / "eta.nc",
                 "--quiet")
        run_whvs(whvs_bin, "eval", rec, "--truth", synth)
        runs.append(rec)
    rep = whvs_report_module()
    res = rep.make_report(runs, out=tmp_path / "r", quiet=True)
    names = [p.name for p in res["figures"]]
    assert names == ["fig_uncertainty.png", "fig3_elevation.png", "fig5_occlusion.png"]
    numbers = json.loads((tmp_path / "r" / "report.json").read_text())
    assert [round(f["r2"], 6) for f in numbers["fig3"]] == [
        round(json.loads((r / "eval.json").read_text())["eta"]["r2"], 6) for r in runs]
    html = (tmp_path / "r" / "index.html").read_text()
    assert "localized" in html and "10%" in html
