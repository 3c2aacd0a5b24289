"""pip install --no-build-isolation ./python

Builds the extension whvs._whvs with the project's CMake build (the C++ libraries and
python/src/bindings.cc, against the installed pybind11-dev) and installs the package whvs.
Nothing is downloaded: --no-build-isolation makes pip use the installed setuptools instead of
fetching one from PyPI.

Environment:
  WHVS_BUILD_DIR  an existing CMake build folder of this source tree to build the target _whvs in
                  (e.g. build, after `make build`: then the install only links/copies); default:
                  python/build-pip (configured on first use, Release, tests and benchmarks off)
  WHVS_JOBS       parallel build jobs (default: all cores)
  WHVS_CMAKE_ARGS extra arguments of the first configure, e.g. "-DCMAKE_CXX_COMPILER_LAUNCHER=ccache"
"""
import os
import pathlib
import shlex
import shutil
import subprocess
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext
from setuptools.command.build_py import build_py

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent


def version():
    for line in (ROOT / "CMakeLists.txt").read_text().splitlines():
        if line.startswith("project(whvs VERSION"):
            return line.split("VERSION")[1].split()[0]
    return "0"


class BuildPy(build_py):
    """The pure-Python modules plus whvs/_version.py (whvs.__version__, the CMake project version;
    the CMake build writes the same file into BUILD/python/whvs)."""

    def run(self):
        super().run()
        dest = pathlib.Path(self.build_lib) / "whvs" / "_version.py"
        dest.parent.mkdir(parents=True, exist_ok=True)
        dest.write_text("# The project version (CMakeLists.txt project(whvs VERSION ...)), written by the build.\n"
                        f"__version__ = \"{version()}\"\n")


class CMakeBuild(build_ext):
    def build_extension(self, ext):
        build = pathlib.Path(os.environ.get("WHVS_BUILD_DIR") or HERE / "build-pip").resolve()
        if not (build / "CMakeCache.txt").exists():
            subprocess.check_call(["cmake", "-S", str(ROOT), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release",
                                   "-DWHVS_BUILD_TESTS=OFF", "-DWHVS_BUILD_BENCH=OFF", "-DWHVS_BUILD_PYTHON=ON",
                                   f"-DPython_EXECUTABLE={sys.executable}",
                                   *shlex.split(os.environ.get("WHVS_CMAKE_ARGS", ""))])
        jobs = os.environ.get("WHVS_JOBS") or str(os.cpu_count() or 2)
        subprocess.check_call(["cmake", "--build", str(build), "--target", "_whvs", "-j", jobs])
        built = sorted((build / "python" / "whvs").glob("_whvs*.so"))
        if not built:
            raise RuntimeError(f"{build}/python/whvs: no _whvs*.so after the build (is pybind11-dev installed?)")
        dest = pathlib.Path(self.get_ext_fullpath(ext.name))
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(built[-1], dest)


setup(
    name="whvs",
    version=version(),
    description="WHVS: ocean waves from stereo cameras (surface, spectra, velocities), Python bindings and report",
    packages=["whvs"],
    package_dir={"whvs": "whvs"},
    ext_modules=[Extension("whvs._whvs", sources=[])],
    cmdclass={"build_ext": CMakeBuild, "build_py": BuildPy},
    python_requires=">=3.9",
    install_requires=[],  # numpy, xarray, matplotlib: Debian's python3-* packages (not fetched)
)
