#!/usr/bin/env bash
# Installs the Debian (bookworm) packages WHVS needs. Idempotent: quiet, and no apt call at
# all, when everything is installed already. Run as root (or with sudo available).
set -euo pipefail

PACKAGES=(
  build-essential cmake pkg-config
  libopencv-dev libeigen3-dev libfftw3-dev libnetcdf-dev netcdf-bin
  libcli11-dev nlohmann-json3-dev libgtest-dev libbenchmark-dev
  libopenblas0-openmp libjemalloc2 libtorch-dev
  libopenmpi-dev openmpi-bin
  python3 python3-numpy python3-netcdf4 python3-xarray python3-pytest python3-matplotlib python3-pil
  python3-dev pybind11-dev python3-pybind11 python3-setuptools python3-pip python3-venv
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
[ ${#missing[@]} -eq 0 ] && exit 0

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "install-deps: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
