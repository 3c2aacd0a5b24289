#!/usr/bin/env python3
"""Do the quality indicators of `whvs eval RUN` (no ground truth) rank reconstructions as the
ground truth does? Renders small synthetic records, reconstructs them in pairs of conditions
whose error the truth orders, and compares each indicator's order with the truth's (the eta RMSE
with each frame's error plane removed, from `whvs eval --truth`).

Pairs (short records: --frames at --fps, scene at --scale of the default rig's resolution):
  clean vs noisy images          the default sensor vs strong shot and read noise
  calibration good vs pitch      ext_R rotated by --angle degrees about cam1's x axis (rows misaligned)
  calibration good vs yaw        ext_R rotated by --angle degrees about cam1's y axis (disparity offset)
  SGBM vs WHVS-Net               --method whvs (temporal fusion of t-1, t, t+1 on), and without it
Every frame is reconstructed with the left-right check (--left-right-every 1).
Long records (--long-frames at --long-fps, --long-scale; >= 60 s, so that the dispersion-shell
share is computed): clean vs noisy, SGBM vs WHVS-Net.
The ground truth itself, as a run, gives the floor that the sea's own motion puts under the
temporal noise at that frame rate.

Usage: /usr/bin/python3 scripts/quality-ranking.py [--whvs BUILD/apps/whvs/whvs] [--work DIR]
Prints two markdown tables (the conditions with their numbers; the pairs with "yes" where an
indicator orders the pair as the truth does, "no" where it does not, "tie" within 1%) and writes
WORK/quality-ranking.json. Outputs already in WORK are reused (only the evaluations run again).
"""
import argparse
import json
import math
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]

# (label, key in quality.json's record, +1 when larger is better, format)
INDICATORS = [
    ("footprint coverage", "footprint_coverage_median", +1, ".3f"),
    ("std(η) m", "std_median_m", -1, ".4f"),
    ("temporal noise m", "temporal_noise_median_m", -1, ".4f"),
    ("wave-corrected m", "temporal_noise_wave_corrected_median_m", -1, ".4f"),
    ("ZNCC median", "photometric.zncc_median", +1, ".3f"),
    ("ZNCC low share", "photometric.zncc_low_fraction", -1, ".3f"),
    ("σ_d median px", "photometric.sigma_d_median_px", -1, ".3f"),
    ("left-right median px", "left_right.median_abs_px", -1, ".3f"),
    ("left-right within 1 px", "left_right.consistent_fraction", +1, ".3f"),
    ("median η_std m", "uncertainty_median_m", -1, ".4f"),
    ("dispersion share", "dispersion.shell_energy_fraction", +1, ".3f"),
]

NOISY_SENSOR = {"full_well": 800, "read_noise_dn": 6.0}


def scene(scale, noisy):
    s = {"name": f"small{scale:g}{'_noisy' if noisy else ''}",
         "rig": {"width": int(2456 * scale), "height": int(2058 * scale), "focal_px": 2460 * scale,
                 "principal_offset_px": 6 * scale},
         "region": {"u0": int(412 * scale), "u1": int(2044 * scale), "v0": int(389 * scale), "v1": int(1669 * scale)},
         "grid": {"dx": 0.2}}
    if noisy:
        s["sensor"] = dict(NOISY_SENSOR)
    return s


class Runner:
    def __init__(self, whvs, work):
        self.whvs, self.work, self.seconds = whvs, work, {}

    def run(self, label, *args):
        t0 = time.time()
        r = subprocess.run([self.whvs, *map(str, args)], capture_output=True, text=True)
        self.seconds[label] = time.time() - t0
        print(f"  {label}: {self.seconds[label]:.1f} s", file=sys.stderr, flush=True)
        if r.returncode != 0:
            sys.exit(f"quality-ranking: {label} failed:\n{r.stderr}")
        return r

    def synth(self, name, scale, noisy, frames, fps):
        out = self.work / name
        if not (out / "gt" / "eta.nc").exists():
            (self.work / f"{name}.json").write_text(json.dumps(scene(scale, noisy)))
            self.run(f"synth {name}", "synth", "--scene", self.work / f"{name}.json", "--frames", frames, "--fps", fps,
                     "--no-velocity", "--no-preview", "--no-rectified", "--out", out, "--overwrite", "--quiet")
        return out

    def reconstruct(self, name, source, truth, *options):
        out = self.work / name
        if not (out / "eta.nc").exists():
            self.run(f"reconstruct {name}", "reconstruct", source, "--out", out, "--grid-like", truth / "gt" / "eta.nc",
                     "--overwrite", "--quiet", "--left-right-every", 1, *options)
        return out

    def evaluate(self, run, truth):
        """(eta RMSE with the planes removed, quality.json's record)."""
        if truth is not None:
            self.run(f"eval {run.name} --truth", "eval", run, "--truth", truth)
        self.run(f"eval {run.name}", "eval", run)
        rmse = 0.0
        if truth is not None:
            rmse = json.loads((run / "eval.json").read_text())["eta"]["rmse_plane_removed_m"]
        return rmse, json.loads((run / "quality.json").read_text())["record"]


def rotate_extrinsics(src, dst, axis, degrees):
    """A copy of the synth folder's inputs (cam0, cam1, config) with ext_R replaced by dR ext_R,
    dR a rotation by `degrees` about cam1's `axis` (0 = x, 1 = y)."""
    if dst.exists():
        return dst
    dst.mkdir(parents=True)
    for sub in ("cam0", "cam1", "config"):
        shutil.copytree(src / sub, dst / sub)
    path = dst / "config" / "ext_R.xml"
    text = path.read_text()
    m = re.search(r"<data>(.*?)</data>", text, flags=re.S)
    R = [float(v) for v in m.group(1).split()]
    a = math.radians(degrees)
    c, s = math.cos(a), math.sin(a)
    d = [[1, 0, 0], [0, c, -s], [0, s, c]] if axis == 0 else [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    out = [sum(d[i][k] * R[3 * k + j] for k in range(3)) for i in range(3) for j in range(3)]
    data = "\n    " + "\n    ".join(" ".join(f"{v:.17e}" for v in out[3 * i:3 * i + 3]) for i in range(3))
    path.write_text(text[:m.start(1)] + data + text[m.end(1):])
    return dst


def truth_as_run(truth, dst):
    """The ground truth as a run folder (eta.nc + a summary without frames): the sea's own floor."""
    dst.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(truth / "gt" / "eta.nc", dst / "eta.nc")
    (dst / "summary.json").write_text(json.dumps({"frames": []}))
    return dst


def value(record, key):
    cur = record
    for part in key.split("."):
        if not isinstance(cur, dict) or cur.get(part) is None:
            return None
        cur = cur[part]
    return cur


def verdict(a, b, sign, truth_a_better):
    """Whether an indicator orders (a, b) as the truth does: yes / no / tie (within 1%) / n/a."""
    if a is None or b is None:
        return "n/a"
    if abs(a - b) <= 0.01 * max(abs(a), abs(b)):
        return "tie"
    return "yes" if ((sign * (a - b) > 0) == truth_a_better) else "no"


def fmt(v, spec):
    return "n/a" if v is None else format(v, spec)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--whvs", default=str(ROOT / "build" / "apps" / "whvs" / "whvs"))
    ap.add_argument("--work", help="working folder (default: a new temporary one, kept)")
    ap.add_argument("--scale", type=float, default=0.5)
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--fps", type=float, default=8)
    ap.add_argument("--angle", type=float, default=0.1, help="calibration error, degrees")
    ap.add_argument("--long-scale", type=float, default=0.25)
    ap.add_argument("--long-frames", type=int, default=128)
    ap.add_argument("--long-fps", type=float, default=2)
    ap.add_argument("--no-long", action="store_true")
    ap.add_argument("--no-whvs", action="store_true", help="leave WHVS-Net out")
    a = ap.parse_args()
    work = pathlib.Path(a.work or tempfile.mkdtemp(prefix="quality-ranking-"))
    work.mkdir(parents=True, exist_ok=True)
    print(f"quality-ranking: working in {work}", file=sys.stderr)
    w = Runner(a.whvs, work)
    t_start = time.time()

    rows = {}  # condition -> (rmse, record)

    def add(name, run, truth):
        rows[name] = w.evaluate(run, truth)

    clean = w.synth("clean", a.scale, False, a.frames, a.fps)
    noisy = w.synth("noisy", a.scale, True, a.frames, a.fps)
    add("truth as a run", truth_as_run(clean, work / "truth_run"), None)
    add("SGBM, clean", w.reconstruct("sgbm_clean", clean, clean), clean)
    add("SGBM, noisy images", w.reconstruct("sgbm_noisy", noisy, noisy), noisy)
    pitch = rotate_extrinsics(clean, work / "input_pitch", 0, a.angle)
    yaw = rotate_extrinsics(clean, work / "input_yaw", 1, a.angle)
    add(f"SGBM, ext_R pitched {a.angle:g}°", w.reconstruct("sgbm_pitch", pitch, clean), clean)
    add(f"SGBM, ext_R yawed {a.angle:g}°", w.reconstruct("sgbm_yaw", yaw, clean), clean)
    pairs = [("clean vs noisy images", "SGBM, clean", "SGBM, noisy images"),
             (f"calibration: good vs pitched {a.angle:g}°", "SGBM, clean", f"SGBM, ext_R pitched {a.angle:g}°"),
             (f"calibration: good vs yawed {a.angle:g}°", "SGBM, clean", f"SGBM, ext_R yawed {a.angle:g}°")]
    if not a.no_whvs:
        add("WHVS-Net, clean", w.reconstruct("whvs_clean", clean, clean, "--method", "whvs"), clean)
        add("WHVS-Net, no temporal fusion", w.reconstruct("whvs_clean_nt", clean, clean, "--method", "whvs",
                                                          "--no-temporal"), clean)
        pairs += [("SGBM vs WHVS-Net", "SGBM, clean", "WHVS-Net, clean"),
                  ("SGBM vs WHVS-Net (no fusion)", "SGBM, clean", "WHVS-Net, no temporal fusion")]
    if not a.no_long:
        lclean = w.synth("long_clean", a.long_scale, False, a.long_frames, a.long_fps)
        lnoisy = w.synth("long_noisy", a.long_scale, True, a.long_frames, a.long_fps)
        add("long: truth as a run", truth_as_run(lclean, work / "long_truth_run"), None)
        add("long: SGBM, clean", w.reconstruct("long_sgbm_clean", lclean, lclean), lclean)
        add("long: SGBM, noisy images", w.reconstruct("long_sgbm_noisy", lnoisy, lnoisy), lnoisy)
        pairs.append(("long: clean vs noisy images", "long: SGBM, clean", "long: SGBM, noisy images"))
        if not a.no_whvs:
            add("long: WHVS-Net, clean", w.reconstruct("long_whvs_clean", lclean, lclean, "--method", "whvs"), lclean)
            pairs.append(("long: SGBM vs WHVS-Net", "long: SGBM, clean", "long: WHVS-Net, clean"))

    print(f"Short records: {a.frames} frames at {a.fps:g} Hz, {a.scale:g} x the default rig's resolution; long: "
          f"{a.long_frames} frames at {a.long_fps:g} Hz, {a.long_scale:g} x. Noisy sensor: {NOISY_SENSOR}.\n")
    head = ["condition", "η RMSE m (planes removed)"] + [label for label, *_ in INDICATORS]
    print("| " + " | ".join(head) + " |\n|" + "---|" * len(head))
    for name, (rmse, rec) in rows.items():
        cells = [name, "0 (truth)" if name.endswith("truth as a run") else f"{rmse:.4f}"]
        cells += [fmt(value(rec, key), spec) for _, key, _, spec in INDICATORS]
        print("| " + " | ".join(cells) + " |")
    print()
    head = ["pair", "better by the truth", "RMSE ratio"] + [label for label, *_ in INDICATORS]
    print("| " + " | ".join(head) + " |\n|" + "---|" * len(head))
    agreement = {label: [0, 0] for label, *_ in INDICATORS}
    results = []
    for title, first, second in pairs:
        (ra, qa), (rb, qb) = rows[first], rows[second]
        a_better = ra < rb
        cells = [title, first if a_better else second, f"{max(ra, rb) / min(ra, rb):.2f}"]
        verdicts = {}
        for label, key, sign, _ in INDICATORS:
            v = verdict(value(qa, key), value(qb, key), sign, a_better)
            verdicts[label] = v
            if v in ("yes", "no"):
                agreement[label][0] += v == "yes"
                agreement[label][1] += 1
            cells.append(v)
        results.append({"pair": title, "first": first, "second": second, "verdicts": verdicts})
        print("| " + " | ".join(cells) + " |")
    print("| agrees / decided | | | " + " | ".join(f"{y}/{n}" for y, n in agreement.values()) + " |")
    total = time.time() - t_start
    print(f"\n{len(rows)} conditions, {len(pairs)} pairs, {total / 60:.1f} min.")
    (work / "quality-ranking.json").write_text(json.dumps(
        {"settings": vars(a), "noisy_sensor": NOISY_SENSOR, "rows": {k: {"rmse_plane_removed_m": r, "quality": q}
                                                                     for k, (r, q) in rows.items()},
         "pairs": results, "seconds": w.seconds}, indent=1))


if __name__ == "__main__":
    main()
