#!/usr/bin/env bash
# The main job on a bundled dance recording (CMU subject 85, 41 markers, 120 Hz): set-up, build, then
# pack at 0.5 mm, inspect, verify against the original, and unpack to TRC. Outputs go to out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh --target mocarc
mkdir -p out
set -x
build/bin/mocarc pack samples/cmu_85_02_dance.c3d -o out/dance.mocarc --max-error 0.5 --force \
  --meta performer="CMU subject 85" --meta piece="Jumps and breakdance (CMU 85_02)" --meta section="whole take"
build/bin/mocarc inspect out/dance.mocarc | head -20
build/bin/mocarc verify out/dance.mocarc --against samples/cmu_85_02_dance.c3d
build/bin/mocarc unpack out/dance.mocarc -o out/dance.trc --force
