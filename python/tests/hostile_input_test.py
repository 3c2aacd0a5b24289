"""Hostile but fair input to the `whvs` command line: every test asserts the exit code, that the
message names the file or option at fault, and that nothing the user had was removed and nothing
half-written was left behind.

Classes: output folders (inputs never removed, trailing separators, foreign folders), images
(empty, damaged, resized frames), masks, calibrations, NetCDF inputs, PFM truth, scene JSON,
run records (setup.json, frame records), interrupted runs (SIGINT, SIGTERM, SIGKILL during
assembly), a run whose frames all fail, and a seeded fuzz pass over the parsers reached from
the command line (scene JSON, calibration XML, NetCDF header) that asserts no crash.

The sequence is the small synthetic scene of conftest (614 x 514 px) at 3 frames; a
reconstruction of it takes about 2 s on 2 cores."""
import hashlib
import json
import pathlib
import random
import shutil
import signal
import subprocess
import time

import netCDF4
import numpy as np
import pytest

from conftest import run_synth

ERROR = "whvs: error:"


def run(whvs_bin, *args, timeout=300):
    return subprocess.run([whvs_bin, *map(str, args)], capture_output=True, text=True, errors="replace",
                          timeout=timeout)


def tree_digest(folder):
    """Every file under `folder` (relative path -> md5): what must stay untouched."""
    folder = pathlib.Path(folder)
    return {str(p.relative_to(folder)): hashlib.md5(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def assert_refused(r, *needles):
    assert r.returncode == 1, (r.returncode, r.stderr)
    assert ERROR in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and "terminate called" not in r.stderr, r.stderr
    for n in needles:
        assert str(n) in r.stderr, (n, r.stderr)


@pytest.fixture(scope="module")
def seq(whvs_bin, tmp_path_factory):
    """A 3-frame synthetic sequence (cam0, cam1, config, gt)."""
    out, _ = run_synth(whvs_bin, tmp_path_factory.mktemp("hostile"), 3, 4)
    return out


@pytest.fixture(scope="module")
def sea(whvs_bin, tmp_path_factory):
    """A ground-truth-only record long enough for a spectrum: 32 frames at 4 Hz on a 1 m grid."""
    d = tmp_path_factory.mktemp("hostile_sea")
    (d / "scene.json").write_text(json.dumps({"grid": {"dx": 1.0, "x_min": 10, "x_max": 34, "y_min": -12,
                                                       "y_max": 12}}))
    r = run(whvs_bin, "synth", "--preset", "A1", "--scene", d / "scene.json", "--no-images", "--frames", 32,
            "--fps", 4, "--out", d / "sea", "--quiet")
    assert r.returncode == 0, r.stderr
    return d / "sea"


@pytest.fixture(scope="module")
def reference(whvs_bin, seq, tmp_path_factory):
    """Its uninterrupted reconstruction."""
    out = tmp_path_factory.mktemp("hostile_ref") / "rec"
    r = run(whvs_bin, "reconstruct", seq, "--out", out, "--grid-like", seq / "gt" / "eta.nc", "--quiet")
    assert r.returncode == 0, r.stderr
    return out


def copy_sequence(seq, dest):
    for d in ("cam0", "cam1", "config"):
        shutil.copytree(seq / d, dest / d)
    shutil.copy(seq / "run.json", dest / "run.json")
    return dest


def grid_like(seq):
    return ["--grid-like", seq / "gt" / "eta.nc"]


def rmse_to_truth(path, truth, k):
    with netCDF4.Dataset(path) as a, netCDF4.Dataset(truth) as t:
        e, g = np.asarray(a["eta"][k].filled(np.nan)), np.asarray(t["eta"][k].filled(np.nan))
    both = np.isfinite(e) & np.isfinite(g)
    assert both.mean() > 0.3, k
    return float(np.sqrt(np.mean((e[both] - g[both]) ** 2)))


def assert_frames_as_good(a_path, b_path, seq, frames):
    """The frames of `a_path` are as close to the ground truth as those of the intact run
    `b_path` (with a frame fewer in the calibration pass the mean plane moves by a few cm, so
    not equal): within 1.5 times its RMSE plus 1 cm."""
    for k in frames:
        ra, rb = rmse_to_truth(a_path, seq / "gt" / "eta.nc", k), rmse_to_truth(b_path, seq / "gt" / "eta.nc", k)
        assert ra < 1.5 * rb + 0.01, (k, ra, rb)


def eta_variables(path):
    with netCDF4.Dataset(path) as nc:
        nc.set_auto_mask(False)
        return {k: np.asarray(v[...]).tobytes() for k, v in nc.variables.items()}


# ---- output folders ------------------------------------------------------------------------

@pytest.mark.parametrize("where", ["itself", "parent", "inside"])
def test_reconstruct_never_writes_over_its_input(whvs_bin, seq, tmp_path, where):
    bc = copy_sequence(seq, tmp_path / "bc")
    before = tree_digest(tmp_path)
    out = {"itself": bc, "parent": tmp_path, "inside": bc / "rec"}[where]
    r = run(whvs_bin, "reconstruct", bc, "--out", out, "--overwrite", "--quiet")
    assert_refused(r, "--out", {"itself": "is the input", "parent": "contains the input",
                                "inside": "lies inside the input"}[where])
    assert tree_digest(tmp_path) == before


def test_spectrum_and_velocity_never_write_over_their_input(whvs_bin, sea, tmp_path):
    d = tmp_path / "d"
    shutil.copytree(sea / "gt", d)
    before = tree_digest(tmp_path)
    for cmd in (["spectrum", d / "eta.nc", "--segment", "16"], ["velocity", d / "eta.nc", "--figures", "0"]):
        for out in (d, tmp_path, d / "eta.nc"):
            r = run(whvs_bin, *cmd, "--out", out, "--overwrite", "--quiet")
            assert_refused(r, "--out", "the input")
    assert tree_digest(tmp_path) == before


def test_overwrite_replaces_only_a_folder_whvs_wrote(whvs_bin, seq, tmp_path):
    mine = tmp_path / "campaign"
    mine.mkdir()
    (mine / "notes.txt").write_text("field notes")
    before = tree_digest(tmp_path)
    r = run(whvs_bin, "reconstruct", seq, "--out", mine, "--overwrite", "--quiet")
    assert_refused(r, str(mine), "not written by WHVS")
    r = run(whvs_bin, "synth", "--preset", "A1", "--no-images", "--frames", "1", "--out", mine, "--overwrite",
            "--quiet")
    assert_refused(r, "not written by WHVS")
    assert tree_digest(tmp_path) == before
    # A folder that only has the partial folder's name is not removed either.
    (tmp_path / "x.partial").mkdir()
    (tmp_path / "x.partial" / "keep.txt").write_text("mine")
    r = run(whvs_bin, "synth", "--preset", "A1", "--no-images", "--frames", "1", "--out", tmp_path / "x", "--quiet")
    assert_refused(r, "x.partial", "not written by WHVS")
    assert (tmp_path / "x.partial" / "keep.txt").read_text() == "mine"


def test_a_trailing_separator_names_the_same_folder(whvs_bin, seq, sea, reference, tmp_path):
    out = tmp_path / "o" / "x"
    r = run(whvs_bin, "reconstruct", seq, "--out", str(out) + "/", *grid_like(seq), "--quiet")
    assert r.returncode == 0, r.stderr
    assert (out / "eta.nc").is_file() and not (tmp_path / "o" / "x.partial").exists()
    assert eta_variables(out / "eta.nc") == eta_variables(reference / "eta.nc")
    # Again with --overwrite: replaced, and nothing set aside left beside it.
    r = run(whvs_bin, "reconstruct", seq, "--out", str(out) + "//", *grid_like(seq), "--overwrite", "--quiet")
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["x"]
    for cmd, name in ((["spectrum", sea / "gt" / "eta.nc", "--segment", "16", "--no-figures"], "s"),
                      (["velocity", sea / "gt" / "eta.nc", "--figures", "0"], "v"),
                      (["synth", "--preset", "A1", "--no-images", "--frames", "2"], "y")):
        target = tmp_path / "o" / name
        for extra in ([], ["--overwrite"]):
            r = run(whvs_bin, *cmd, "--out", str(target) + "/", *extra, "--quiet")
            assert r.returncode == 0, (cmd, r.stderr)
            assert (target / ".whvs-output").is_file()
        assert not pathlib.Path(str(target) + ".partial").exists()


# ---- images --------------------------------------------------------------------------------

def status_and_failure(path):
    with netCDF4.Dataset(path) as nc:
        return list(nc["status"][:]), list(nc["failure"][:]), nc["failure"].flag_meanings.split()


@pytest.mark.parametrize("frame", [0, 1])
def test_an_empty_image_is_a_nan_frame(whvs_bin, seq, reference, tmp_path, frame):
    bad = copy_sequence(seq, tmp_path / "bad")
    (bad / "cam0" / f"{frame:06d}.png").write_bytes(b"")
    out = tmp_path / "rec"
    r = run(whvs_bin, "reconstruct", bad, "--out", out, *grid_like(seq), "--quiet")
    assert r.returncode == 0, r.stderr
    status, failure, meanings = status_and_failure(out / "eta.nc")
    assert status == [0 if k == frame else 1 for k in range(3)]
    assert meanings[failure[frame]] == "unreadable_image"
    assert f"{frame:06d}.png" in r.stderr
    assert_frames_as_good(out / "eta.nc", reference / "eta.nc", seq, [k for k in range(3) if k != frame])


def test_a_resized_first_frame_fails_alone(whvs_bin, seq, reference, tmp_path):
    from PIL import Image

    bad = copy_sequence(seq, tmp_path / "bad")
    for cam in ("cam0", "cam1"):
        p = bad / cam / "000000.png"
        im = Image.open(p)
        im.resize((im.width // 2, im.height // 2)).save(p)
    out = tmp_path / "rec"
    r = run(whvs_bin, "reconstruct", bad, "--out", out, *grid_like(seq), "--quiet")
    assert r.returncode == 0, r.stderr
    status, failure, meanings = status_and_failure(out / "eta.nc")
    assert status == [0, 1, 1]
    assert meanings[failure[0]] == "image_size_mismatch"
    assert "307x257" in r.stderr and "614x514" in r.stderr, r.stderr
    # Frames 1 and 2, of the calibration's size, with the right calibration.
    assert_frames_as_good(out / "eta.nc", reference / "eta.nc", seq, [1, 2])


def test_a_run_whose_frames_all_fail_exits_non_zero(whvs_bin, seq, tmp_path):
    out = tmp_path / "rec"
    # Every frame fails in the frame loop (a grid far from the sea: no cell gets a point).
    r = run(whvs_bin, "reconstruct", seq, "--out", out, "--grid", 1000, 1010, 1000, 1010, "--quiet")
    assert_refused(r, "no frame was reconstructed", "3 of 3 failed", "no_grid_points")
    assert not out.exists() and not pathlib.Path(str(out) + ".partial").exists()
    # No usable image pair at all: refused in the setup.
    bad = copy_sequence(seq, tmp_path / "bad")
    for p in (bad / "cam0").glob("*.png"):
        p.write_bytes(b"")
    r = run(whvs_bin, "reconstruct", bad, "--out", out, "--quiet")
    assert_refused(r, "no frame has readable images of both cameras")
    assert not out.exists() and not pathlib.Path(str(out) + ".partial").exists()


def test_a_mask_of_another_size_is_refused_before_any_work(whvs_bin, seq, tmp_path):
    from PIL import Image

    mask = tmp_path / "mask.png"
    Image.new("L", (100, 80), 255).save(mask)
    out = tmp_path / "rec"
    r = run(whvs_bin, "reconstruct", seq, "--out", out, "--mask", mask, "--quiet")
    assert_refused(r, "mask.png", "100x80", "614x514")
    assert not out.exists() and not pathlib.Path(str(out) + ".partial").exists()


def test_a_calibration_cut_short_is_an_error_not_a_crash(whvs_bin, seq, tmp_path):
    text = (seq / "config" / "intrinsics_00.xml").read_bytes()
    bad = copy_sequence(seq, tmp_path / "bad")
    out = tmp_path / "rec"
    for cut in (len(b"<?xml version="), text.find(b"=") + 2, len(text) // 2, len(text) - 3):
        (bad / "config" / "intrinsics_00.xml").write_bytes(text[:cut])
        for cmd in (["calib", bad / "config", "--width", 614, "--height", 514],
                    ["reconstruct", bad, "--out", out, "--quiet"]):
            r = run(whvs_bin, *cmd)
            assert_refused(r, "intrinsics_00.xml")
        assert not out.exists()


# ---- run records and interrupted runs ------------------------------------------------------

def interrupted(whvs_bin, seq, out, frames=1):
    """A reconstruction killed (SIGKILL, the hidden test hook) after `frames` frames."""
    r = run(whvs_bin, "reconstruct", seq, "--out", out, *grid_like(seq), "--quiet", "--stop-after-frames", frames)
    assert r.returncode == -signal.SIGKILL, r.stderr
    return pathlib.Path(str(out) + ".partial")


def test_a_damaged_or_edited_setup_record_is_refused(whvs_bin, seq, reference, tmp_path):
    out = tmp_path / "rec"
    partial = interrupted(whvs_bin, seq, out)
    setup = partial / "setup.json"
    good = setup.read_text()
    setup.write_text(good[: len(good) // 2])
    r = run(whvs_bin, "reconstruct", seq, "--out", out, *grid_like(seq), "--quiet")
    assert_refused(r, "setup.json", "damaged", "--restart")
    assert "stoull" not in r.stderr and "rerun the same command" not in r.stderr
    edited = json.loads(good)
    edited["spread_deg"] = edited["spread_deg"] if isinstance(edited["spread_deg"], (int, float)) else "0x1p+0"
    edited["pass_frames"] = [0]
    setup.write_text(json.dumps(edited))
    r = run(whvs_bin, "reconstruct", seq, "--out", out, *grid_like(seq), "--quiet")
    assert_refused(r, "setup.json", "checksum mismatch", "--restart")
    r = run(whvs_bin, "reconstruct", seq, "--out", out, *grid_like(seq), "--quiet", "--restart")
    assert r.returncode == 0, r.stderr
    assert eta_variables(out / "eta.nc") == eta_variables(reference / "eta.nc")


def test_a_truncated_frame_record_is_recomputed_with_a_plain_reason(whvs_bin, seq, reference, tmp_path):
    out = tmp_path / "rec"
    partial = interrupted(whvs_bin, seq, out, frames=2)
    rec = sorted((partial / "frames").glob("*.rec"))[0]
    rec.write_bytes(rec.read_bytes()[:-5])
    r = run(whvs_bin, "reconstruct", seq, "--out", out, *grid_like(seq))
    assert r.returncode == 0, r.stderr
    assert "truncated or damaged" in r.stderr and "computing it again" in r.stderr, r.stderr
    assert "recorded 1" not in r.stderr
    assert eta_variables(out / "eta.nc") == eta_variables(reference / "eta.nc")


def test_leftovers_of_a_run_killed_during_assembly_do_not_reach_the_output(whvs_bin, seq, reference, tmp_path):
    out = tmp_path / "rec"
    partial = interrupted(whvs_bin, seq, out, frames=3)
    (partial / "eta.nc.tmp.4242").write_bytes(b"CDF\x01half")  # what kill -9 during assembly leaves
    (partial / "summary.json.tmp.4242").write_text("{")
    r = run(whvs_bin, "reconstruct", seq, "--out", out, *grid_like(seq), "--quiet")
    assert r.returncode == 0, r.stderr
    assert not [p for p in out.rglob("*") if ".tmp." in p.name]
    assert eta_variables(out / "eta.nc") == eta_variables(reference / "eta.nc")


def default_signals():
    """In the child: SIGINT and SIGTERM as a terminal gives them. A shell's background job (and so
    a test run started with `&`) ignores SIGINT, and WHVS, like any program, keeps an inherited
    ignore."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_interrupted_reconstruction_says_how_to_continue(whvs_bin, seq, reference, tmp_path, sig, code):
    out = tmp_path / "rec"
    partial = pathlib.Path(str(out) + ".partial")
    p = subprocess.Popen([whvs_bin, "reconstruct", str(seq), "--out", str(out), *map(str, grid_like(seq)), "--quiet"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, preexec_fn=default_signals)
    deadline = time.time() + 120
    while not (partial / "manifest.json").exists() and time.time() < deadline and p.poll() is None:
        time.sleep(0.01)
    time.sleep(0.3)
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == code, (p.returncode, err)
    assert f"whvs: interrupted ({sig.name})" in err and "run the same command again" in err, err
    assert str(partial) in err
    assert partial.is_dir() and not out.exists()
    r = run(whvs_bin, "reconstruct", seq, "--out", out, *grid_like(seq), "--quiet")
    assert r.returncode == 0, r.stderr
    assert eta_variables(out / "eta.nc") == eta_variables(reference / "eta.nc")


def test_an_interrupted_synth_leaves_the_earlier_output_whole(whvs_bin, tmp_path):
    out = tmp_path / "sea"
    args = [whvs_bin, "synth", "--preset", "A1", "--no-images", "--out", str(out), "--quiet"]
    assert subprocess.run(args + ["--frames", "2"]).returncode == 0
    before = tree_digest(out)
    p = subprocess.Popen(args + ["--frames", "4000", "--overwrite"], stderr=subprocess.PIPE, text=True,
                         preexec_fn=default_signals)
    partial = pathlib.Path(str(out) + ".partial")
    deadline = time.time() + 120
    while not partial.exists() and time.time() < deadline and p.poll() is None:
        time.sleep(0.01)  # the handler is in place once the command writes
    time.sleep(0.3)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    # The frames finished so far stay in OUT.partial for a rerun; OUT is untouched.
    assert "keeps the frames finished so far" in err, err
    assert tree_digest(out) == before


def test_the_last_progress_line_times_the_whole_run(whvs_bin, seq, tmp_path):
    out = tmp_path / "rec"
    t0 = time.time()
    r = run(whvs_bin, "reconstruct", seq, "--out", out, *grid_like(seq))
    wall = time.time() - t0
    assert r.returncode == 0, r.stderr
    lines = [l for l in r.stderr.replace("\r", "\n").splitlines() if l.startswith("reconstruct:") and " in " in l]
    assert lines, r.stderr
    seconds = float(lines[-1].split(" in ")[1].split(" s")[0])
    # The frames (three of them, computed in the setup's calibration pass) take most of the run.
    assert seconds > 0.5 * wall, (lines[-1], wall)


# ---- NetCDF, PFM and JSON inputs -----------------------------------------------------------

def test_a_truncated_classic_netcdf_is_refused(whvs_bin, reference, tmp_path):
    classic = tmp_path / "eta3.nc"
    with netCDF4.Dataset(reference / "eta.nc") as src, netCDF4.Dataset(classic, "w", format="NETCDF3_64BIT_OFFSET") as dst:
        dst.createDimension("time", None)  # a record dimension: numrecs in the header
        for name in ("y", "x"):
            dst.createDimension(name, len(src.dimensions[name]))
        for name in ("time", "x", "y"):
            v = dst.createVariable(name, "f8", (name,))
            v.units = src[name].units
            v[:] = src[name][:]
        e = dst.createVariable("eta", "f4", ("time", "y", "x"))
        e.units = "m"
        eta = np.asarray(src["eta"][:])
        for k in range(32):  # a record long enough for a spectrum: the three frames repeated
            e[k] = eta[k % 3]
            dst["time"][k] = 0.25 * k
    data = classic.read_bytes()
    cut = tmp_path / "cut.nc"
    cut.write_bytes(data[: len(data) // 2])
    for cmd in (["spectrum", cut, "--segment", "16", "--no-figures"], ["velocity", cut, "--figures", "0"]):
        r = run(whvs_bin, *cmd, "--out", tmp_path / "o", "--quiet")
        assert_refused(r, "cut.nc", "truncated")
        assert not (tmp_path / "o").exists() and not (tmp_path / "o.partial").exists()
    r = run(whvs_bin, "spectrum", classic, "--segment", "16", "--no-figures", "--out", tmp_path / "o", "--quiet")
    assert r.returncode == 0, r.stderr


def test_a_damaged_truth_disparity_leaves_no_eval_output(whvs_bin, seq, tmp_path):
    truth = tmp_path / "truth"
    shutil.copytree(seq, truth)
    rec = tmp_path / "rec"
    r = run(whvs_bin, "reconstruct", truth, "--out", rec, "--write-disparity", "--grid-like",
            truth / "gt" / "eta.nc", "--quiet")
    assert r.returncode == 0, r.stderr
    before = tree_digest(rec)
    pfm = sorted((truth / "gt" / "disparity").glob("*.pfm"))[1]
    pfm.write_bytes(pfm.read_bytes()[:1000])
    r = run(whvs_bin, "eval", rec, "--truth", truth)
    assert_refused(r, pfm.name)
    assert tree_digest(rec) == before


def test_scene_json_errors_name_the_field(whvs_bin, tmp_path):
    scene = tmp_path / "scene.json"
    for text, needle in (('{"sea": {"spectrum": {"hs": -1}}}', "hs"), ('{"rig": {"baseline": "x"}}', "baseline"),
                         ('{"sea": ', "scene.json"), ('{"no_such_key": 1}', "no_such_key")):
        scene.write_text(text)
        r = run(whvs_bin, "synth", "--scene", scene, "--no-images", "--frames", "1", "--out", tmp_path / "o",
                "--quiet")
        assert_refused(r, needle)
        assert not (tmp_path / "o").exists()


def mutations(data, rng, n):
    """n seeded mutations of `data`: byte flips, cuts, insertions and deletions."""
    for _ in range(n):
        b = bytearray(data)
        kind = rng.randrange(4)
        if kind == 0:
            for _ in range(rng.randint(1, 8)):
                b[rng.randrange(len(b))] = rng.randrange(256)
        elif kind == 1:
            b = b[: rng.randrange(len(b))]
        elif kind == 2:
            at = rng.randrange(len(b))
            b[at:at] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 16)))
        else:
            at = rng.randrange(len(b))
            del b[at: at + rng.randint(1, 32)]
        yield bytes(b)


def assert_no_crash(r, what):
    assert r.returncode in (0, 1), (what, r.returncode, r.stderr[-2000:])
    if r.returncode == 1:
        assert ERROR in r.stderr, (what, r.stderr[-2000:])


def test_fuzzed_parsers_never_crash(whvs_bin, seq, sea, tmp_path):
    rng = random.Random(20261220)
    rejected = 0
    # Calibration XML through `whvs calib`.
    cfg = tmp_path / "config"
    shutil.copytree(seq / "config", cfg)
    for name in ("intrinsics_00.xml", "ext_R.xml"):
        good = (seq / "config" / name).read_bytes()
        for data in mutations(good, rng, 40):
            (cfg / name).write_bytes(data)
            r = run(whvs_bin, "calib", cfg, "--width", 614, "--height", 514)
            assert_no_crash(r, name)
            rejected += r.returncode == 1
        (cfg / name).write_bytes(good)
    # Scene JSON through `whvs synth` (ground truth only, one frame on a coarse grid).
    good = json.dumps({"grid": {"dx": 4.0}, "sea": {"spectrum": {"hs": 0.5}}}).encode()
    scene = tmp_path / "scene.json"
    for k, data in enumerate(mutations(good, rng, 40)):
        scene.write_bytes(data)
        r = run(whvs_bin, "synth", "--scene", scene, "--no-images", "--frames", "1", "--out", tmp_path / f"s{k}",
                "--quiet")
        assert_no_crash(r, "scene.json")
        rejected += r.returncode == 1
    # The NetCDF header of eta.nc (the first 2 kB) through `whvs spectrum`.
    good = (sea / "gt" / "eta.nc").read_bytes()
    nc = tmp_path / "eta.nc"
    for k, head in enumerate(mutations(good[:2048], rng, 30)):
        nc.write_bytes(head + good[2048:])
        r = run(whvs_bin, "spectrum", nc, "--segment", "16", "--no-figures", "--out", tmp_path / f"n{k}", "--quiet")
        assert_no_crash(r, "eta.nc")
        rejected += r.returncode == 1
    assert rejected >= 40  # most mutations are refused: the test can tell a parser that accepts anything


def test_damaged_weights_are_refused_before_any_frame(whvs_bin, seq, tmp_path):
    shipped = pathlib.Path(__file__).resolve().parents[2] / "models" / "whvsnet.pt"
    if not shipped.exists():
        pytest.skip("no shipped weights")
    data = bytearray(shipped.read_bytes())
    for k in range(400):  # inside a tensor's data: the zip itself stays valid
        data[6_000_000 + k] ^= 0x5A
    bad = tmp_path / "bad.pt"
    bad.write_bytes(bytes(data))
    out = tmp_path / "rec"
    r = run(whvs_bin, "reconstruct", seq, "--out", out, "--method", "whvs", "--model", bad, "--quiet")
    if "libtorch" in r.stderr and "checksum" not in r.stderr:
        pytest.skip("this build has no WHVS-Net")
    assert_refused(r, "bad.pt", "checksum mismatch")
    assert not out.exists() and not pathlib.Path(str(out) + ".partial").exists()
    # With the record of the shipped weights beside them: their md5 does not match it.
    shutil.copy(shipped.with_suffix(".json"), tmp_path / "bad.json")
    r = run(whvs_bin, "reconstruct", seq, "--out", out, "--method", "whvs", "--model", bad, "--quiet")
    assert_refused(r, "bad.pt", "md5", "bad.json")
    assert not out.exists() and not pathlib.Path(str(out) + ".partial").exists()
