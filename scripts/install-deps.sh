#!/usr/bin/env bash
# Installs the Debian packages mocarc needs to build, test and benchmark. Safe to re-run: it installs only
# what is missing. Needs root (or sudo).
set -euo pipefail
packages=(
  build-essential cmake pkg-config
  libfftw3-dev libzstd-dev libhdf5-dev libaec-dev zlib1g-dev libcli11-dev libgtest-dev nlohmann-json3-dev libssl-dev
  libcairo2-dev libzfp-dev
  hdf5-tools python3 python3-numpy python3-h5py python3-zstandard
  chromium fonts-dejavu-core
  clang libclang-rt-14-dev
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
