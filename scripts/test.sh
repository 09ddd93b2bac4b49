#!/usr/bin/env bash
# The whole set-up and the whole test suite on a fresh Debian machine: packages, build, ctest; then the same
# tests under AddressSanitizer + UndefinedBehaviorSanitizer (scripts/sanitize.sh) and every fuzz target for a
# bounded time (scripts/fuzz.sh, FUZZ_SECONDS each, default 30). SKIP_SANITIZE=1 / SKIP_FUZZ=1 leave them out.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh -DMOCARC_WERROR=ON
(cd build && ctest --output-on-failure -j"$(nproc)")
if [ "${SKIP_SANITIZE:-0}" != 1 ]; then bash scripts/sanitize.sh; fi
if [ "${SKIP_FUZZ:-0}" != 1 ]; then bash scripts/fuzz.sh "${FUZZ_SECONDS:-30}"; fi
