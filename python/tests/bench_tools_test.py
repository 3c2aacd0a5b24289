"""The speed tools in bench/: the oneDNN log summary counts multiply-accumulates as the
convolution's definition gives them and sums per kind and shape; the frame-level speed script
refuses an unknown ISA before it runs anything."""
import importlib.util
import subprocess

from conftest import ROOT

SPEC = importlib.util.spec_from_file_location("onednn_conv_cost", ROOT / "bench" / "onednn-conv-cost.py")
COST = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(COST)

SHAPE = "mb2_ic24oc48_ih128oh64kh3sh2dh0ph1_iw864ow432kw3sw2dw0pw1"


def test_conv_macs_is_batch_out_channels_pixels_in_channels_kernel():
    assert COST.conv_macs(SHAPE) == 2 * 48 * 64 * 432 * 24 * 3 * 3
    # grouped: in channels per group
    assert COST.conv_macs("mb1_g4ic64oc64_ih8oh8kh3sh1dh0ph1_iw8ow8kw3sw1dw0pw1") == 64 * 8 * 8 * 16 * 9
    assert COST.conv_macs("not a shape") == 0


def test_summary_sums_calls_time_and_macs(tmp_path):
    log = tmp_path / "verbose.txt"
    conv = f"onednn_verbose,exec,cpu,convolution,jit:avx2,forward_training,src_f32::blocked:acdb:f0,,alg:convolution_direct,{SHAPE},"
    log.write_text("unrelated line\n"
                   f"{conv}10.0\n{conv}30.0\n"
                   "onednn_verbose,exec,cpu,reorder,jit:uni,undef,src_f32 dst_f32,,,96x96x3x3,2.5\n")
    out = subprocess.run(["/usr/bin/python3", str(ROOT / "bench" / "onednn-conv-cost.py"), str(log), "--frames", "2"],
                         capture_output=True, text=True, check=True).stdout
    macs = 2 * 2 * 48 * 64 * 432 * 24 * 9  # two calls
    # per frame: 1 call, 0.020 s, macs / 2 / 1e9 GMAC; rate = macs / 40 ms
    assert f"| convolution (jit:avx2) | 1 | 0.020 | {macs / 2 / 1e9:.1f} | {macs / 40.0 / 1e6:.1f} |" in out, out
    assert "| reorder (jit:uni) | 0 | 0.001 | | |" in out, out
    assert f"| {SHAPE} | 1 | 20.0 |" in out, out


def test_summary_of_a_log_without_onednn_lines_fails_naming_the_file(tmp_path):
    log = tmp_path / "empty.txt"
    log.write_text("nothing here\n")
    r = subprocess.run(["/usr/bin/python3", str(ROOT / "bench" / "onednn-conv-cost.py"), str(log)],
                       capture_output=True, text=True)
    assert r.returncode == 1
    assert "empty.txt" in r.stderr and "DNNL_VERBOSE=1" in r.stderr


def test_speed_script_rejects_an_unknown_isa():
    r = subprocess.run(["bash", str(ROOT / "bench" / "whvsnet-speed.sh"), "/nonexistent-build"],
                       capture_output=True, text=True, env={"PATH": "/usr/bin:/bin", "ISA": "avx9", "RUN": "/nonexistent-run"})
    assert r.returncode == 1
    assert "ISA: expected native or avx2, got 'avx9'" in r.stderr
