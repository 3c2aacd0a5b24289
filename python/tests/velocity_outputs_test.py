"""`whvs velocity` outputs read the way users read them: velocity.nc with xarray/netCDF4 (dims,
CF units), the VTK time series with an XML parser (what ParaView reads), and CLI errors."""
import base64
import json
import math
import pathlib
import subprocess
import xml.etree.ElementTree as ET

import netCDF4
import numpy as np
import pytest
import xarray as xr

FRAMES, EVERY, DEPTHS = 16, 5, [-0.5, -1.0, -2.0]


def vtk_binary(text):
    """A format="binary" VTK XML array: base64(UInt32 byte count) + base64(little-endian Float32)."""
    t = text.strip()
    n = int(np.frombuffer(base64.b64decode(t[:8]), dtype="<u4")[0])
    v = np.frombuffer(base64.b64decode(t[8:]), dtype="<f4")
    assert v.nbytes == n
    return v


@pytest.fixture(scope="module")
def velocity_run(whvs_bin, tmp_path_factory):
    d = tmp_path_factory.mktemp("velocity")
    scene = d / "scene.json"
    scene.write_text(json.dumps({"grid": {"dx": 0.5, "x_min": 12, "x_max": 30, "y_min": -6, "y_max": 6},
                                 "sea": {"k_cutoff": 4.0}, "velocity_depths": [0.0, -1.0]}))
    synth = d / "synth"
    r = subprocess.run([whvs_bin, "synth", "--preset", "A1", "--scene", str(scene), "--no-images", "--frames",
                        str(FRAMES), "--fps", "4", "--out", str(synth), "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = d / "vel"
    r = subprocess.run([whvs_bin, "velocity", str(synth / "gt" / "eta.nc"), "--out", str(out), "--depths",
                        ",".join(str(z) for z in DEPTHS), "--truth", str(synth), "--vtk", "--vtk-every", str(EVERY),
                        "--figures", "2", "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return synth, out, r.stdout


def test_velocity_nc_dims_units(velocity_run):
    synth, out, stdout = velocity_run
    eta = xr.open_dataset(synth / "gt" / "eta.nc", decode_timedelta=False)
    ds = xr.open_dataset(out / "velocity.nc", decode_timedelta=False)
    ny, nx = eta.sizes["y"], eta.sizes["x"]
    for v in ("u", "v", "w"):
        assert ds[v].dims == ("time", "z", "y", "x")
        assert ds[v].shape == (FRAMES, len(DEPTHS), ny, nx)
        assert ds[v].attrs["units"] == "m s-1"
        assert ds[v + "_s"].dims == ("time", "y", "x")
        assert ds[v + "_s"].attrs["units"] == "m s-1"
    assert ds.w.attrs["standard_name"] == "upward_sea_water_velocity"
    assert ds.u.attrs["standard_name"] == "sea_water_x_velocity"
    assert list(ds.z.values) == DEPTHS and ds.z.attrs["positive"] == "up"
    np.testing.assert_allclose(ds.x.values, eta.x.values)
    # every value is finite (the ground truth has no gaps), and the velocity decays with depth
    assert np.isfinite(ds.w.values).all() and np.isfinite(ds.w_s.values).all()
    rms = [float(np.sqrt((ds.w.sel(z=z) ** 2).mean())) for z in DEPTHS]
    assert rms[0] > rms[1] > rms[2] > 0
    with netCDF4.Dataset(out / "velocity.nc") as nc:
        assert nc.Conventions == "CF-1.8"
    assert "relative RMSE" in stdout


def test_vtk_series_parses(velocity_run):
    synth, out, _ = velocity_run
    eta = xr.open_dataset(synth / "gt" / "eta.nc", decode_timedelta=False)
    ny, nx = eta.sizes["y"], eta.sizes["x"]
    pvd = ET.parse(out / "vtk" / "velocity.pvd").getroot()
    assert pvd.get("type") == "Collection"
    sets = list(pvd.find("Collection"))
    assert len(sets) == math.ceil(FRAMES / EVERY)
    times = [float(s.get("timestep")) for s in sets]
    np.testing.assert_allclose(times, np.arange(0, FRAMES, EVERY) / 4.0)
    npts = nx * ny * (len(DEPTHS) + 1)  # the free surface on top of the depth levels
    for s in sets:
        root = ET.parse(out / "vtk" / s.get("file")).getroot()
        assert root.get("type") == "StructuredGrid"
        piece = root.find("StructuredGrid/Piece")
        assert piece.get("Extent") == f"0 {nx - 1} 0 {ny - 1} 0 {len(DEPTHS)}"
        pts = np.array(piece.find("Points/DataArray").text.split(), dtype=float).reshape(-1, 3)
        assert pts.shape == (npts, 3)
        arrays = {a.get("Name"): a for a in piece.find("PointData")}
        vel = vtk_binary(arrays["velocity"].text)
        assert arrays["velocity"].get("NumberOfComponents") == "3" and vel.size == 3 * npts
        # z grows with k: depth levels from the deepest, the surface (z = eta) last
        z = pts[:, 2].reshape(len(DEPTHS) + 1, ny, nx)
        assert (z[0] == -2.0).all() and (z[2] == -0.5).all() and np.abs(z[3]).max() < 1.5


def test_figures_written(velocity_run):
    _, out, _ = velocity_run
    assert len(list((out / "figures").glob("uz_over_eta_*.png"))) == 2


def test_bad_input_is_an_error(whvs_bin, velocity_run, tmp_path):
    synth, _, _ = velocity_run
    out = tmp_path / "bad"
    r = subprocess.run([whvs_bin, "velocity", str(synth / "gt" / "eta.nc"), "--out", str(out), "--depths", "0.5"],
                       capture_output=True, text=True)
    assert r.returncode == 1 and "whvs: error:" in r.stderr and "--depths" in r.stderr
    r = subprocess.run([whvs_bin, "velocity", str(synth / "gt" / "eta.nc"), "--out", str(out), "--solver", "magic"],
                       capture_output=True, text=True)
    assert r.returncode == 1 and "--solver" in r.stderr and "magic" in r.stderr
    assert not out.exists() and not pathlib.Path(str(out) + ".partial").exists()


def test_network_solver_or_clear_error(whvs_bin, velocity_run, tmp_path):
    """`--solver network` trains (builds with libtorch, listed by --help) and records its training
    facts in summary.json; without libtorch it is a clear error."""
    synth, _, _ = velocity_run
    help_text = subprocess.run([whvs_bin, "velocity", "--help"], capture_output=True, text=True).stdout
    out = tmp_path / "net"
    r = subprocess.run([whvs_bin, "velocity", str(synth / "gt" / "eta.nc"), "--out", str(out), "--solver", "network",
                        "--net-epochs", "20", "--net-eta-epochs", "5", "--net-seed", "3", "--figures", "0", "--quiet"],
                       capture_output=True, text=True)
    if "this build has: direct, network" not in help_text:
        assert r.returncode == 1 and "libtorch" in r.stderr and not out.exists()
        return
    assert r.returncode == 0, r.stderr
    net = json.loads((out / "summary.json").read_text())["subsurface"]["network"]
    assert net["seed"] == 3 and net["epochs"] == 20 and net["optimizer"] == "Adam"
    assert net["layer_sizes"][-1] == net["modes_kept"] + 2 and len(net["stages"]) == 4  # z = 0 + 3 z = eta
    ds = xr.open_dataset(out / "velocity.nc", decode_timedelta=False)
    assert np.isfinite(ds.w.values).all() and float(np.abs(ds.w.values).max()) > 0
