#!/usr/bin/env bash
# Configures and builds mocarc into build/ (Release).
# Usage: scripts/build.sh [--target NAME] [extra cmake args]   (default: everything)
set -euo pipefail
cd "$(dirname "$0")/.."
target=()
if [ "${1:-}" = "--target" ]; then target=(--target "$2"); shift 2; fi
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release "$@" >/dev/null
cmake --build build -j"$(nproc)" "${target[@]}"
