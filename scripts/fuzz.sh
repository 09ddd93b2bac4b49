#!/usr/bin/env bash
# Builds the libFuzzer targets (fuzz/, clang, -fsanitize=fuzzer,address,undefined) into build-fuzz/ and runs
# each for a bounded time, seeded from ../shared/data (TRC, CSV, C3D), samples/ and the golden archives.
# Fails on any crash, sanitizer report, leak of the time limit per input, or out-of-memory.
# Usage: scripts/fuzz.sh [seconds per target, default 60]
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${1:-60}"
CC=clang CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMOCARC_FUZZ=ON \
  -DMOCARC_BUILD_TESTS=OFF -DMOCARC_BUILD_BENCH=OFF >/dev/null
cmake --build build-fuzz -j"$(nproc)" --target fuzz_trc fuzz_csv fuzz_c3d fuzz_archive fuzz_segment
shared=../shared/data
seeds=build-fuzz/seeds
rm -rf "$seeds"; mkdir -p "$seeds"/{trc,csv,c3d,archive,segment}
copy() { [ -e "$1" ] && cp "$1" "$seeds/$2/" || true; }
for f in "$shared"/*/*.trc tests/golden/sources/*.trc tests/golden-errors/*.trc; do copy "$f" trc; done
for f in "$shared"/*/*.csv samples/*.csv tests/golden-errors/*.csv; do copy "$f" csv; done
for f in samples/*.c3d tests/golden-errors/*.c3d; do copy "$f" c3d; done
# The real C3D files of ../shared/data, at most 2 MB each (libFuzzer mutates better on small inputs).
for f in "$shared"/*/*.c3d; do [ -e "$f" ] && [ "$(stat -c %s "$f")" -le 2000000 ] && cp "$f" "$seeds/c3d/"; done || true
for f in tests/golden/*/*.mocarc tests/golden-errors/*.mocarc; do copy "$f" archive; done
# The segment target's seeds: the segments of the golden mocarc-dct archives, each after its selector byte (version
# and block length, fuzz/fuzz_segment.cpp), when h5py is there to read them.
py=python3; [ -x /usr/bin/python3 ] && py=/usr/bin/python3
"$py" - "$seeds/segment" tests/golden/*/*mocarc-dct*.mocarc <<'PY' || echo "fuzz: no segment seeds (h5py missing)"
import sys, h5py
out, files = sys.argv[1], sys.argv[2:]
lengths = [240, 400, 450, 2048]  # fuzz_segment.cpp's; the goldens are one block each
for i, path in enumerate(files):
    with h5py.File(path, "r") as f:
        payload = f["codec/payload"][()].tobytes()
        sizes = f["codec/segment_sizes"][()]
        version = int(f["codec/payload"].attrs["version"])
        frames = int(f["recording"].attrs["n_frames"])
    offsets = [0]
    for size in sizes:
        offsets.append(offsets[-1] + int(size))
    for j in range(min(len(sizes), 40)):
        sel = (version - 3) % 10 + 10 * (lengths.index(frames) if frames in lengths else 3)
        with open("%s/%d-%d" % (out, i, j), "wb") as g:
            g.write(bytes([sel]) + payload[offsets[j]:offsets[j + 1]])
PY
export ASAN_OPTIONS="detect_leaks=0:${ASAN_OPTIONS:-}"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:${UBSAN_OPTIONS:-}"
status=0
for t in trc csv c3d archive segment; do
  corpus=build-fuzz/corpus/$t
  mkdir -p "$corpus" build-fuzz/artifacts/$t
  # Small inputs mutate fast; seeds longer than this are cut (a cut input is a test case too).
  maxlen=65536; [ "$t" = archive ] && maxlen=160000
  echo "fuzz: $t for ${secs}s ($(ls "$seeds/$t" | wc -l) seeds)"
  if ! build-fuzz/bin/fuzz_$t "$corpus" "$seeds/$t" -max_total_time="$secs" -timeout=30 -rss_limit_mb=2048 \
      -max_len="$maxlen" -artifact_prefix=build-fuzz/artifacts/$t/ -print_final_stats=1 2>build-fuzz/fuzz_$t.log; then
    echo "fuzz: $t FAILED; see build-fuzz/fuzz_$t.log and build-fuzz/artifacts/$t/"; tail -40 build-fuzz/fuzz_$t.log
    status=1
  fi
  grep -E "stat::number_of_executed_units|stat::peak_rss_mb" build-fuzz/fuzz_$t.log | sed "s/^/fuzz: $t /" || true
done
exit $status
