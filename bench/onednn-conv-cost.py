#!/usr/bin/env python3
"""Where a WHVS-Net run's convolution time goes, from oneDNN's own log.

libtorch runs the network's convolutions through oneDNN; with DNNL_VERBOSE=1 oneDNN prints
one line per primitive executed, with its shape and time. This script sums them: per
primitive kind the calls, seconds and (convolutions) multiply-accumulates and the rate
reached; then the convolution shapes that took the most time. The MAC count is
batch x out channels x output pixels x in channels per group x kernel size.

Usage (one frame of a sequence, what an AVX2-only CPU runs, libtorch threads inside a strip):
  ATEN_CPU_CAPABILITY=avx2 DNNL_MAX_CPU_ISA=AVX2 DNNL_VERBOSE=1 \\
    build/apps/whvs/whvs reconstruct RUN --out OUT --overwrite --method whvs --count 1 \\
    --parallel ops --quiet > verbose.txt
  bench/onednn-conv-cost.py verbose.txt [--frames N] [--top K]
"""
import argparse
import collections
import re
import sys


def parse(path):
    """(kind, implementation, shape, milliseconds) per executed primitive."""
    rows = []
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            if not line.startswith("onednn_verbose,exec,"):
                continue
            fields = line.strip().split(",")
            try:
                rows.append((fields[3], fields[4], fields[-2], float(fields[-1])))
            except (IndexError, ValueError):
                continue
    return rows


def conv_macs(shape):
    """MACs of a convolution shape such as mb2_ic24oc48_ih128oh64kh3sh2dh0ph1_iw864ow432kw3sw2dw0pw1."""
    g = {k: int(v) for k, v in re.findall(r"(mb|g|ic|oc|oh|ow|kh|kw)(\d+)", shape)}
    if not all(k in g for k in ("mb", "ic", "oc", "oh", "ow", "kh", "kw")):
        return 0
    return g["mb"] * g["oc"] * g["oh"] * g["ow"] * (g["ic"] // g.get("g", 1)) * g["kh"] * g["kw"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("log", help="stdout of a run with DNNL_VERBOSE=1")
    ap.add_argument("--frames", type=int, default=1, help="frames the run computed (figures per frame)")
    ap.add_argument("--top", type=int, default=12, help="convolution shapes to list")
    a = ap.parse_args()
    rows = parse(a.log)
    if not rows:
        sys.exit(f"{a.log}: no 'onednn_verbose,exec' lines (run with DNNL_VERBOSE=1, stdout kept)")
    n = max(1, a.frames)
    ms, calls, macs = collections.defaultdict(float), collections.Counter(), collections.defaultdict(float)
    shapes = collections.defaultdict(lambda: [0.0, 0.0, 0])
    for kind, impl, shape, t in rows:
        key = f"{kind} ({impl})"
        ms[key] += t
        calls[key] += 1
        if kind == "convolution":
            m = conv_macs(shape)
            macs[key] += m
            s = shapes[shape]
            s[0] += t
            s[1] += m
            s[2] += 1
    print("| primitive (implementation) | calls/frame | s/frame | GMAC/frame | GMAC/s |")
    print("|---|---|---|---|---|")
    for key in sorted(ms, key=lambda k: -ms[k]):
        g = macs[key] / 1e9 / n
        rate = f"{macs[key] / ms[key] / 1e6:.1f}" if macs[key] and ms[key] > 0 else ""
        print(f"| {key} | {calls[key] / n:.0f} | {ms[key] / 1000 / n:.3f} | {g:.1f} | {rate} |" if g else
              f"| {key} | {calls[key] / n:.0f} | {ms[key] / 1000 / n:.3f} | | |")
    total_ms = sum(v[0] for v in shapes.values())
    total_macs = sum(v[1] for v in shapes.values())
    print(f"\nconvolutions: {total_macs / 1e9 / n:.1f} GMAC and {total_ms / 1000 / n:.3f} s per frame "
          f"({total_macs / max(total_ms, 1e-9) / 1e6:.1f} GMAC/s)\n")
    print("| convolution shape | calls/frame | ms/frame | GMAC/frame | GMAC/s |")
    print("|---|---|---|---|---|")
    for shape, (t, m, c) in sorted(shapes.items(), key=lambda x: -x[1][0])[: a.top]:
        print(f"| {shape} | {c / n:.0f} | {t / n:.1f} | {m / 1e9 / n:.2f} | {m / max(t, 1e-9) / 1e6:.1f} |")


if __name__ == "__main__":
    main()
