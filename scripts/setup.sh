#!/usr/bin/env bash
# Installs exactly the Debian 12 packages silo needs. Idempotent and quiet when all are present.
# Usage: scripts/setup.sh [--with-liggghts] [--with-browser] [--with-lint]
set -euo pipefail

packages=(
  # toolchain
  g++ cmake make pkg-config
  # the libraries, each with its job (docs/architecture.md)
  libeigen3-dev        # DEM and coarse-graining linear algebra
  libfftw3-dev         # convolution and spectra
  libgsl-dev           # Bessel I0, quadrature, interpolation, linear least squares
  libhdf5-dev hdf5-tools  # the results format; h5dump for the foreign-reader test
  libcli11-dev         # the silo CLI
  libceres-dev         # every nonlinear fit
  libtomlplusplus-dev  # configuration and calibration records
  libserialport-dev    # listing serial ports
  libcpp-httplib-dev   # the live browser view (silo acquire --serve, silo view)
  libgtest-dev libbenchmark-dev
  gnuplot-nox          # figures (pdfcairo, pngcairo)
  # peers for the tests: scipy references, h5py as a foreign reader, socat pty pairs
  python3 python3-numpy python3-scipy python3-h5py socat
)
for arg in "$@"; do
  case $arg in
    --with-liggghts) packages+=(liggghts openmpi-bin) ;;
    --with-browser) packages+=(chromium) ;;  # the browser test of the live view (tests/live)
    --with-lint) packages+=(clang-format clang-tidy) ;;  # lint.format (ctest) and scripts/lint.sh
  esac
done

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
[[ ${#missing[@]} -eq 0 ]] && exit 0

echo "setup: installing ${missing[*]}"
sudo=""
if [[ $(id -u) -ne 0 ]]; then sudo="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq >/dev/null
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "setup: done"
