"""`whvs reconstruct --wass-compat`: the eta.nc read the way WASS's own tools read a
wassgridsurface gridded.nc, and with xarray for our CF layout.

The accesses below are those of wassncplot (src/wassncplot/wassncplot2.py,
github.com/fbergama/wassncplot) and wasspost (get_grid, action_filter/spectrum/setfps,
action_polarimetric_setup, action_visibilitymap), in the same form (Dataset[...] indexing,
group "meta" by name and by "/meta" path, ncattrs of the group). wassncplot decodes
cam0images with cv2.imdecode; OpenCV is not installed for this Python, so PIL decodes the
same bytes.

Known answers: the small run of conftest (614 x 514 px, f = 615 px, baseline 2.03 m, cam0
12 m above the mean sea level, 8 Hz); Z = 1000 eta exactly in the same cell order; valid
cells were seen by cam0, so P0plane must project them into cam0's image, onto a footprint
about as large as the reconstruction region (408 x 320 px of the rectified image; the
rectifying rotation and the lens distortion move it by ~10 px in the undistorted image).
"""
import io

import numpy as np
import netCDF4
import xarray as xr
from PIL import Image

W, H = 614, 514


def test_wassncplot_reads_it(reconstruct_run):
    _, out = reconstruct_run
    rootgrp = netCDF4.Dataset(out / "eta.nc", mode="r")
    stereo_baseline = rootgrp["scale"][0]
    assert abs(stereo_baseline - 2.03) < 1e-9
    XX = np.array(rootgrp["X_grid"]) / 1000.0
    YY = np.array(rootgrp["Y_grid"]) / 1000.0
    ZZ = rootgrp["Z"]
    P0plane = np.array(rootgrp["meta"]["P0plane"])
    nframes = ZZ.shape[0]
    assert nframes == 12 and P0plane.shape == (4, 4)
    Iw, Ih = rootgrp["meta"].image_width, rootgrp["meta"].image_height
    assert (Iw, Ih) == (W, H)
    zmin, zmax, zmean = rootgrp["meta"].zmin, rootgrp["meta"].zmax, rootgrp["meta"].zmean
    eta = np.array(rootgrp["eta"])  # ours, metres
    assert abs(zmin - np.nanmin(eta)) < 1e-6 and abs(zmax - np.nanmax(eta)) < 1e-6
    assert abs(zmean - np.mean([np.nanmean(e) for e in eta])) < 1e-6
    x, y = np.array(rootgrp["x"]), np.array(rootgrp["y"])
    np.testing.assert_allclose(XX, np.broadcast_to(x[None, :], XX.shape), atol=1e-9)  # mm -> m rounding
    np.testing.assert_allclose(YY, np.broadcast_to(y[:, None], YY.shape), atol=1e-9)
    for data_idx in (0, 5, 11):
        I0 = np.array(Image.open(io.BytesIO(bytes(rootgrp["cam0images"][data_idx]))).convert("L"))
        assert I0.shape == (H, W)
        assert 20 < I0.mean() < 235  # a sea image, not a blank
        ZZ_data = np.squeeze(np.array(ZZ[data_idx, :, :])) / 1000.0 - zmean
        np.testing.assert_allclose(ZZ_data + zmean, eta[data_idx], rtol=1e-6, atol=1e-6, equal_nan=True)
    rootgrp.close()


def test_wasspost_reads_it_and_the_geometry_is_right(reconstruct_run):
    _, out = reconstruct_run
    with netCDF4.Dataset(out / "eta.nc", "r") as ds:
        XX = np.array(ds["X_grid"]) / 1000.0  # wasspost get_grid()
        YY = np.array(ds["Y_grid"]) / 1000.0
        dx = XX[0, 1] - XX[0, 0]
        dy = YY[1, 0] - YY[0, 0]
        assert np.allclose(dx, dy), "grid cells must be square"
        assert ds["Z"].units == "millimeter" and ds["X_grid"].units == "millimeter"
        dt = ds["time"][1].item(0) - ds["time"][0].item(0)
        assert abs(dt - 1 / 8) < 1e-9
        assert ds["/meta"].getncattr("fps") == 8
        Pplane = np.array(ds["/meta"].variables["P0plane"])
        Cam2Grid = np.array(ds["/meta"].variables["Cam0toGrid"])
        K = np.array(ds["/meta"].variables["intr0"])
        assert abs(K[0, 0] - 615.0) < 1e-6
        cam_origin = Cam2Grid[:, -1]
        # cam0 12 m above the mean sea level, origin of the sea frame below it.
        assert abs(cam_origin[2] - 12.0) < 0.3 and np.hypot(*cam_origin[:2]) < 1e-6 and cam_origin[3] == 1
        toNorm = np.array([[2.0 / W, 0, -1, 0], [0, 2.0 / H, -1, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
        Pcam = np.linalg.inv(toNorm) @ Pplane
        ZZ = ds["Z"]
        for idx in (0, 11):
            ZZ_data = np.array(ZZ[idx, :, :]) / 1000.0
            valid = np.isfinite(ZZ_data)
            assert valid.mean() > 0.4
            p3d = np.stack([XX[valid], YY[valid], ZZ_data[valid], np.ones(valid.sum())])
            p2d = Pcam @ p3d
            u, v = p2d[0] / p2d[2], p2d[1] / p2d[2]
            assert (p2d[2] > 0).all()
            assert u.min() >= 0 and u.max() < W and v.min() >= 0 and v.max() < H, (u.min(), u.max(), v.min(), v.max())
            assert u.max() - u.min() > 0.8 * 408 and v.max() - v.min() > 0.6 * 320, (u.min(), u.max(), v.min(), v.max())
        # wasspost's time-wise filter reads Z one row at a time: ZZ[:, ii, :].
        assert np.array(ZZ[:, 3, :]).shape == (12, ZZ.shape[2])
        P1 = np.array(ds["/meta"].variables["P1plane"])
        assert P1.shape == (4, 4) and not np.allclose(P1, Pplane)


def test_cf_layout_unchanged_for_xarray(reconstruct_run):
    _, out = reconstruct_run
    ds = xr.open_dataset(out / "eta.nc", decode_timedelta=False)
    assert ds.eta.dims == ("time", "y", "x") and ds.eta.attrs["units"] == "m"
    assert ds.x.attrs["units"] == "m" and ds.time.attrs["units"] == "s"
    assert ds.Z.dims == ("count", "X", "Y")
    # The WASS X dimension runs along y (rows), Y along x.
    assert ds.sizes["X"] == ds.sizes["y"] and ds.sizes["Y"] == ds.sizes["x"]
    np.testing.assert_allclose(ds.Z.values / 1000.0, ds.eta.values, rtol=1e-6, atol=1e-6, equal_nan=True)
    assert ds.attrs["length_unit"] == "m"
    assert float(ds.eta.isel(time=0).sel(x=20.0, method="nearest").count()) > 0
