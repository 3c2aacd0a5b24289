"""WHVS: ocean waves from stereo cameras, from Python.

The C++ core (the extension ``whvs._whvs``, built by CMake with pybind11) is re-exported here:

- calibration and sequences: :func:`read_calibration`, :class:`Sequence`, :func:`read_image`,
  :func:`write_image`, :func:`read_pfm` (disparities);
- disparity on numpy arrays: :func:`disparity` (``method="sgbm" | "bm"``), :func:`disparity_range`;
- the frame pipeline: :func:`reconstruct` (``whvs reconstruct``; keyword arguments = its options);
- spectra: :func:`welch_psd`, :func:`wave_parameters`, :func:`fit_power_law`,
  :func:`directional_spectrum`, :func:`spectrum` (``whvs spectrum``);
- velocities: :func:`surface_velocity`, :func:`subsurface_velocity`, :func:`velocity` (``whvs velocity``);
- :class:`Error`: every error of the C++ code (a subclass of RuntimeError and ValueError);
- ``__version__``: the version of the build (that of ``whvs --version``), also without the extension.

Pure-Python helpers: :func:`open_dataset` (any NetCDF WHVS writes, as an xarray Dataset) and the
figure report ``python -m whvs.report OUTDIR`` (:mod:`whvs.report`), which need only numpy, xarray
and matplotlib, so they also work where the extension is not built.
"""
from __future__ import annotations

import os as _os


def _project_version():
    """The version the build wrote (whvs/_version.py), else, in the source tree, the CMake
    project version of ../../CMakeLists.txt."""
    try:
        from ._version import __version__ as v

        return v
    except ImportError:
        pass
    cmake = _os.path.join(_os.path.dirname(_os.path.abspath(__file__)), "..", "..", "CMakeLists.txt")
    try:
        with open(cmake, encoding="utf-8") as f:
            for line in f:
                if line.startswith("project(whvs VERSION"):
                    return line.split("VERSION")[1].split()[0]
    except OSError:
        pass
    return "unknown"


__version__ = _project_version()

try:
    from ._whvs import (  # noqa: F401
        Error,
        Sequence,
        directional_spectrum,
        disparity,
        disparity_methods,
        disparity_range,
        fit_power_law,
        read_calibration,
        read_image,
        read_pfm,
        reconstruct,
        spectrum,
        subsurface_velocity,
        surface_velocity,
        velocity,
        wave_parameters,
        welch_psd,
        write_image,
    )

    HAVE_EXTENSION = True
except ImportError as _e:  # the pure-Python parts still work (report, open_dataset)
    HAVE_EXTENSION = False
    _IMPORT_ERROR = _e

    class Error(RuntimeError, ValueError):
        """An error of the WHVS code (the extension is not built here)."""

    def __getattr__(name):
        raise AttributeError(
            f"whvs.{name} needs the C++ extension whvs._whvs, which could not be imported "
            f"({_IMPORT_ERROR}); build it (cmake with pybind11: BUILD/python) or pip install ./python")


def open_dataset(path, **kwargs):
    """Opens a NetCDF file written by WHVS (eta.nc, gt/eta.nc, gt/velocity.nc, velocity.nc,
    spectrum.nc) with xarray: named dimensions (time, y, x; z; f, theta, ...), coordinates in
    m / s / Hz / degrees, ``units`` and ``long_name`` on every variable.

    Times are plain seconds (``decode_timedelta=False``); other keyword arguments go to
    :func:`xarray.open_dataset`.
    """
    import xarray as xr

    if not _os.path.exists(path):
        raise Error(f"{path}: no such file")
    kwargs.setdefault("decode_timedelta", False)
    return xr.open_dataset(path, **kwargs)
