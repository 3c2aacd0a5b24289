#!/usr/bin/env python3
"""The README table "Hs and fp from stereo-derived eta": for each preset run by
scripts/spectrum-sgbm-fullres.sh, Hm0 and fp of the SGBM-derived point spectrum (and of the
WHVS-Net-derived one where METHODS="sgbm whvs" made it) against those of the ground truth at
the same point and over the same record, and against the preset's input.

Usage: scripts/spectrum-sgbm-table.py OUT_DIR PRESET...   (reads OUT_DIR/PRESET/{gt/gt,spec,spec-whvs}/spectrum.json,
       OUT_DIR/PRESET/{rec,rec-whvs}/summary.json)
"""
import json
import pathlib
import sys


def main():
    out = pathlib.Path(sys.argv[1])
    rows = []
    for p in sys.argv[2:]:
        d = out / p if (out / p).is_dir() else out
        gt = json.load(open(d / "gt" / "gt" / "spectrum.json"))
        for method, rec_dir, spec_dir in (("SGBM", "rec", "spec"), ("WHVS-Net", "rec-whvs", "spec-whvs")):
            if not (d / spec_dir / "spectrum.json").is_file():
                continue
            sp = json.load(open(d / spec_dir / "spectrum.json"))
            rec = json.load(open(d / rec_dir / "summary.json"))
            c = sp["comparison"]
            (hm0, hm0_ref), (fp, fp_ref) = c["hm0_m"], c["fp_hz"]
            w = sp["welch"]
            cover = sum(f["valid_grid_fraction"] for f in rec["frames"]) / len(rec["frames"])
            rows.append((p, method, gt, hm0, hm0_ref, fp, fp_ref, w, c, cover, sp["reference"]["input"]))
    print("| preset | method | record | input Hs (m) | realized Hm0 (m) | Hm0 truth at the point (m) | Hm0 stereo (m) | "
          "Hs error vs truth | input fp (Hz) | fp truth (Hz) | fp stereo (Hz) | fp error vs truth (Hz) | "
          "PSD R² | η(t) R² / RMSE (m) | grid coverage |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for p, method, gt, hm0, hm0_ref, fp, fp_ref, w, c, cover, inp in rows:
        print(f"| {p} | {method} | {inp['duration_s']:.0f} s at {inp['fs_hz']:g} Hz, Welch {w['segment_length']} "
              f"(df {w['df_hz']:.4f} Hz, ν {w['dof']:.1f}) | {gt['hs_m']:.3f} | {gt['realized_hm0_m']:.3f} | "
              f"{hm0_ref:.4f} | {hm0:.4f} | {100 * (hm0 - hm0_ref) / hm0_ref:+.1f}% | {gt['fp_hz']:.3f} | "
              f"{fp_ref:.4f} | {fp:.4f} | {fp - fp_ref:+.4f} ({100 * (fp - fp_ref) / fp_ref:+.1f}%) | "
              f"{c['psd']['r2']:.3f} | {c['series']['r2']:.3f} / {c['series']['rmse_m']:.3f} | {100 * cover:.0f}% |")


if __name__ == "__main__":
    main()
