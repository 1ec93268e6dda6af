#!/usr/bin/env bash
# Installs every Debian 12 package sirvdb needs to build, test and benchmark.
# Safe to run again; needs root (or sudo) for apt-get. --interop adds Blender (about 400
# MB), for the interop test that imports our level sets (CI runs with it).
set -euo pipefail
pkgs=(
  build-essential cmake pkg-config clang
  libopenvdb-dev libopenvdb-tools libtbb-dev libblosc-dev libimath-dev
  libboost-iostreams-dev zlib1g-dev
  libopenmesh-dev
  ocl-icd-opencl-dev opencl-headers pocl-opencl-icd clinfo
  libopenmpi-dev openmpi-bin
  draco gnuplot-nox
  locales
)
[ "${1:-}" != --interop ] || pkgs+=(blender)
sudo=""
[ "$(id -u)" = 0 ] || sudo="sudo"
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#pkgs[@]} packages already installed"
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
$sudo apt-get update -q
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
