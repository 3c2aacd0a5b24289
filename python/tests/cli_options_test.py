"""Command-line values and options the whvs commands refuse: numbers out of range or not finite
(the flag named with its range), options that the others given would make do nothing (refused,
or a warning when harmless), bad inputs of `whvs report` (one line naming the file, nothing
written), and the version the Python package reports."""
import json
import shutil
import subprocess

import pytest

from conftest import import_whvs


def whvs(whvs_bin, *args):
    return subprocess.run([whvs_bin, *map(str, args)], capture_output=True, text=True)


def assert_refused(r, *names):
    """Exit code 1, one `whvs: error:` line that names every one of `names`, no traceback."""
    assert r.returncode == 1, (r.returncode, r.stdout, r.stderr)
    errors = [line for line in r.stderr.splitlines() if line.startswith("whvs: error:")]
    assert len(errors) == 1, r.stderr
    for name in names:
        assert str(name) in errors[0], (name, r.stderr)
    assert "Traceback" not in r.stderr


def assert_nothing_written(out):
    assert not out.exists(), sorted(p.name for p in out.iterdir()) if out.is_dir() else out
    assert not out.with_name(out.name + ".partial").exists()


# ---------------------------------------------------------------------------------------------
# numbers: NaN, inf and out-of-range values are refused with the flag and its range


SYNTH_VALUES = [
    ("--hs", "-1", "finite height"), ("--hs", "nan", "finite height"), ("--hs", "inf", "finite height"),
    ("--tp", "-1", "finite period"), ("--fp", "nan", "finite frequency"), ("--baseline", "-1", "[0.05, 100] m"),
    ("--occlusion-ratio", "nan", "[0, 0.9]"), ("--seed", "-1", ">= 0"), ("--fps", "nan", "(0, 1000]"),
    ("--image-scale", "0", "(0, 4]"), ("--image-scale", "nan", "(0, 4]"), ("--image-scale", "0.01", "64 x 64 px"),
]


@pytest.mark.parametrize("flag,value,expected", SYNTH_VALUES)
def test_bad_numbers_are_refused_with_the_flag_named(whvs_bin, tmp_path, flag, value, expected):
    out = tmp_path / "synth"
    r = whvs(whvs_bin, "synth", "--no-images", "--frames", 1, "--out", out, "--quiet", flag, value)
    assert_refused(r, flag, expected)
    assert_nothing_written(out)


OTHER_VALUES = [
    (["reconstruct", "IN", "--baseline", "nan"], "--baseline"),
    (["reconstruct", "IN", "--fps", "-1"], "--fps"),
    (["reconstruct", "IN", "--grid", "0", "inf", "0", "5"], "--grid"),
    (["reconstruct", "IN", "--grid", "0", "0", "0", "5"], "--grid"),
    (["reconstruct", "IN", "--num-disparities", "0"], "--num-disparities"),
    (["reconstruct", "IN", "--block-size", "4"], "--block-size"),
    (["spectrum", "ETA", "--depth", "nan"], "--depth"),
    (["velocity", "ETA", "--cutoff-hz", "inf"], "--cutoff-hz"),
    (["velocity", "ETA", "--edge-mode", "blend", "--edge-band", "inf"], "--edge-band"),
    (["velocity", "ETA", "--net-seed", "-1"], "--net-seed"),
    (["study", "occlusion", "--no-nn", "--seed", "-1"], "--seed"),
    (["study", "occlusion", "--no-nn", "--scale", "nan"], "--scale"),
]


@pytest.mark.parametrize("args,flag", OTHER_VALUES, ids=lambda v: " ".join(v) if isinstance(v, list) else v)
def test_bad_numbers_of_the_other_commands_are_refused(whvs_bin, sea_record, tmp_path, args, flag):
    eta = sea_record / "gt" / "eta.nc"
    args = [str(eta) if a == "ETA" else str(sea_record) if a == "IN" else a for a in args]
    out = tmp_path / "out"
    r = whvs(whvs_bin, *args, "--out", out)
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert flag in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert_nothing_written(out)


# ---------------------------------------------------------------------------------------------
# options that the others given would make do nothing


def has_whvs_net(whvs_bin, tmp_path):
    r = whvs(whvs_bin, "reconstruct", tmp_path / "none", "--out", tmp_path / "none_out", "--method", "whvs")
    return "--method: expected" not in r.stderr


UNUSED = [
    (["reconstruct", "IN", "--region", "10", "10", "10", "80"], "--region", "non-zero width and height"),
    (["reconstruct", "IN", "--region", "10", "10", "80", "10"], "--region", "U0 V0 U1 V1"),
    (["reconstruct", "IN", "--region", "10", "10.5", "80", "90"], "--region", "whole pixels"),
    (["reconstruct", "IN", "--min-disparity", "16"], "--min-disparity", "needs --num-disparities"),
    (["reconstruct", "IN", "--method", "sgbm", "--model", "m.pt"], "--model", "--method whvs"),
    (["reconstruct", "IN", "--method", "bm", "--device", "cuda"], "--device", "--method whvs"),
    (["reconstruct", "IN", "--strip-rows", "128"], "--strip-rows", "--method whvs"),
    (["reconstruct", "IN", "--mask-fill"], "--mask-fill", "--method whvs"),
    (["reconstruct", "IN", "--mask-drop-margin", "4"], "--mask-drop-margin", "needs a mask"),
    (["reconstruct", "IN", "--grid-like", "ETA", "--grid-dx", "0.5"], "--grid-dx", "--grid-like"),
    (["reconstruct", "IN", "--method", "whvs", "--block-size", "5"], "--block-size", "SGBM/BM option"),
    (["reconstruct", "IN", "--method", "whvs", "--clahe"], "--clahe", "SGBM/BM option"),
    (["synth", "--no-images", "--frames", "1", "--occlusion-ratio", "0.2"], "--occlusion-ratio", "no occlusions"),
    (["synth", "--no-images", "--frames", "1", "--tp", "5", "--fp", "0.2"], "--fp", "not both"),
    (["spectrum", "ETA", "--no-3d", "--depth", "20"], "--depth", "--no-3d"),
    (["velocity", "ETA", "--net-epochs", "3"], "--net-epochs", "--solver network"),
    (["velocity", "ETA", "--edge-band", "2"], "--edge-band", "--edge-mode blend"),
    (["velocity", "ETA", "--vtk-every", "2"], "--vtk-every", "--vtk"),
    (["velocity", "ETA", "--metrics-margin", "2"], "--metrics-margin", "--truth"),
    (["study", "occlusion", "--no-nn", "--model", "m.pt"], "--model", "--no-nn"),
    (["study", "occlusion", "--no-nn", "--no-non-overlap", "--centre-fraction", "0.3"], "--centre-fraction",
     "--no-non-overlap"),
]


@pytest.mark.parametrize("args,flag,why", UNUSED, ids=lambda v: " ".join(v) if isinstance(v, list) else v)
def test_options_that_would_do_nothing_are_refused(whvs_bin, sea_record, tmp_path, args, flag, why):
    if "whvs" in args and not has_whvs_net(whvs_bin, tmp_path):
        pytest.skip("this build has no WHVS-Net (libtorch)")
    eta = sea_record / "gt" / "eta.nc"
    args = [str(eta) if a == "ETA" else str(sea_record) if a == "IN" else a for a in args]
    out = tmp_path / "out"
    r = whvs(whvs_bin, *args, "--out", out)
    assert_refused(r, flag, why)
    assert_nothing_written(out)


def test_harmless_unused_flags_are_a_warning(whvs_bin, tmp_path):
    """A --no-X of a method that never does X: a warning naming it; the run goes on (and here
    fails on its missing input, after the warning)."""
    out = tmp_path / "out"
    r = whvs(whvs_bin, "reconstruct", tmp_path / "missing", "--out", out, "--method", "sgbm", "--no-temporal",
             "--no-left-context")
    assert r.returncode == 1
    for flag in ("--no-temporal", "--no-left-context"):
        assert any(line.startswith(f"whvs: warning: {flag}:") and "ignored" in line for line in r.stderr.splitlines()), \
            r.stderr
    assert "sequence folder does not exist" in r.stderr
    assert_nothing_written(out)


# ---------------------------------------------------------------------------------------------
# whvs report: bad inputs, the report folder


@pytest.fixture(scope="module")
def report_inputs(whvs_bin, sea_record, sea_spectrum, tmp_path_factory):
    """A `whvs reconstruct`-shaped folder (eta.nc = the ground truth, summary.json) with its truth,
    and a spectrum folder: copied per test, then broken."""
    d = tmp_path_factory.mktemp("report_inputs")
    rec = d / "rec"
    rec.mkdir()
    shutil.copyfile(sea_record / "gt" / "eta.nc", rec / "eta.nc")
    (rec / "summary.json").write_text(json.dumps({"method": "sgbm", "input": str(sea_record)}))
    spec = d / "spectrum"
    shutil.copytree(sea_spectrum[0], spec)
    return rec, spec, sea_record


def write_eta_without_eta(path, like):
    import xarray as xr

    with xr.open_dataset(like, decode_timedelta=False) as g:
        ds = xr.Dataset({"height": (("time", "y", "x"), g.eta.values)},
                        coords={"time": g.time.values, "y": g.y.values, "x": g.x.values})
    ds.to_netcdf(path)


def break_truncated_json(rec, spec):
    text = (spec / "spectrum.json").read_text()
    (spec / "spectrum.json").write_text(text[: len(text) // 2])
    return spec / "spectrum.json", "not valid JSON"


def break_json_shape(rec, spec):
    (spec / "spectrum.json").write_text(json.dumps([1, 2, 3]))
    return spec / "spectrum.json", "expected an object"


def break_json_field(rec, spec):
    j = json.loads((spec / "spectrum.json").read_text())
    j["parameters"]["fp_hz"] = "high"
    (spec / "spectrum.json").write_text(json.dumps(j))
    return spec / "spectrum.json", "parameters.fp_hz"


def break_spectrum_nc(rec, spec):
    (spec / "spectrum.nc").write_text("not a NetCDF file\n")
    return spec / "spectrum.nc", "not a NetCDF file"


def break_eta_not_netcdf(rec, spec):
    (rec / "eta.nc").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(64))
    return rec / "eta.nc", "not a NetCDF file"


def break_eta_variable(rec, spec):
    (rec / "eta.nc").unlink()
    write_eta_without_eta(rec / "eta.nc", rec.parent / "truth_eta.nc")
    return rec / "eta.nc", "no variable 'eta'"


def break_missing_file(rec, spec):
    (spec / "spectrum.nc").unlink()
    return spec, "spectrum.json + spectrum.nc"


def break_summary(rec, spec):
    (rec / "summary.json").write_text("{\"method\": \"sgbm\", ")
    return rec / "summary.json", "not valid JSON"


BREAKS = [break_truncated_json, break_json_shape, break_json_field, break_spectrum_nc, break_eta_not_netcdf,
          break_eta_variable, break_missing_file, break_summary]


@pytest.mark.parametrize("corrupt", BREAKS, ids=lambda f: f.__name__[len("break_"):])
def test_report_bad_input_is_one_line_naming_the_file_and_writes_nothing(whvs_bin, report_inputs, tmp_path,
                                                                          corrupt):
    rec0, spec0, synth = report_inputs
    rec, spec = tmp_path / "rec", tmp_path / "spectrum"
    shutil.copytree(rec0, rec)
    shutil.copytree(spec0, spec)
    shutil.copyfile(synth / "gt" / "eta.nc", tmp_path / "truth_eta.nc")
    bad, expected = corrupt(rec, spec)
    out = tmp_path / "report"
    r = whvs(whvs_bin, "report", rec, spec, "--truth", synth, "--out", out)
    assert_refused(r, bad, expected)
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert_nothing_written(out)


def test_report_default_folder_not_left_behind(whvs_bin, report_inputs, tmp_path):
    """The default report folder RUN/report (inside the first run) is not made on a bad input."""
    rec0, spec0, synth = report_inputs
    rec = tmp_path / "rec"
    shutil.copytree(rec0, rec)
    (rec / "eta.nc").write_text("eta\n")
    r = whvs(whvs_bin, "report", rec, "--truth", synth)
    assert_refused(r, rec / "eta.nc", "not a NetCDF file")
    assert_nothing_written(rec / "report")


def test_report_folder_replaced_only_when_whvs_report_wrote_it(whvs_bin, report_inputs, tmp_path):
    rec0, spec0, synth = report_inputs
    spec = tmp_path / "spectrum"
    shutil.copytree(spec0, spec)
    out = tmp_path / "report"
    r = whvs(whvs_bin, "report", spec, "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    assert json.loads((out / ".whvs-output").read_text())["command"] == "report"
    assert (out / "fig4_spectra.png").exists() and (out / "index.html").exists()
    assert not out.with_name("report.partial").exists()
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    # a bad input: the earlier report stays as it was
    (spec / "spectrum.json").write_text("{")
    r = whvs(whvs_bin, "report", spec, "--out", out)
    assert_refused(r, spec / "spectrum.json")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert not out.with_name("report.partial").exists()
    shutil.copyfile(spec0 / "spectrum.json", spec / "spectrum.json")
    # a folder whvs report did not write is never replaced
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep")
    r = whvs(whvs_bin, "report", spec, "--out", other)
    assert_refused(r, other, "not a report folder")
    assert [p.name for p in other.iterdir()] == ["notes.txt"]
    # nor a folder that is or contains an input
    for target, what in ((spec, "is the input"), (tmp_path, "contains the input")):
        listing = sorted(p.name for p in target.iterdir())
        r = whvs(whvs_bin, "report", spec, "--out", target)
        assert_refused(r, target, what)
        assert sorted(p.name for p in target.iterdir()) == listing


# ---------------------------------------------------------------------------------------------
# the version


def test_python_version_is_the_builds(whvs_bin):
    r = whvs(whvs_bin, "--version")
    assert r.returncode == 0
    cli = r.stdout.split()[-1]
    assert cli and cli[0].isdigit(), r.stdout
    whvs_py = import_whvs(require_extension=False)
    assert whvs_py.__version__ == cli
    if whvs_py.HAVE_EXTENSION:
        assert whvs_py._whvs.__version__ == cli
