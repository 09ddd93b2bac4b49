#!/usr/bin/env bash
# The whole set-up and the whole test suite on a fresh Debian machine: packages, build, ctest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh -DMOCARC_WERROR=ON
cd build
ctest --output-on-failure -j"$(nproc)"
