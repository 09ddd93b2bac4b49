#!/usr/bin/env bash
# Regenerates the golden archives of the current format version in tests/golden/v<VERSION>/, with their
# expected decoded output (<name>.expected.csv, shortest round-trip numbers) and inspect facts
# (<name>.inspect.json). golden_test.cpp decodes every archive under tests/golden/ in every test run.
#
# Run it when a new format version or a new mocarc-dct bitstream version appears (it makes the goldens that do
# not exist yet; keep the old ones: they are decoded for as long as the project exists). Never regenerate the
# archives of a released version: if they stop decoding, the reader is wrong.
#
# Usage: tests/golden/make_golden.sh [path/to/mocarc]      (default build/bin/mocarc)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
M="${1:-$root/build/bin/mocarc}"
version="$(sed -n 's/.*kVersion = "\(.*\)";/\1/p' "$root/libarchive_fmt/include/mocarc/format.hpp")"
out="$here/v$version"
src="$here/sources"
mkdir -p "$out" "$src"
tmp="$(mktemp -d)"; trap 'rm -rf "$tmp"' EXIT

# Sources (made once, then kept, so the goldens of a version always come from the same inputs).
if [ ! -f "$src/synthetic.trc" ]; then
  python3 - "$src/synthetic.trc" <<'PY'
import math, sys
n, rate = 400, 100
with open(sys.argv[1], "w") as f:
    f.write("PathFileType\t4\t(X/Y/Z)\tsynthetic.trc\n")
    f.write("DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n")
    f.write("%d\t%d\t%d\t3\tmm\t%d\t1\t%d\n" % (rate, rate, n, rate, n))
    f.write("Frame#\tTime\tP\t\t\tQ\t\t\tR\t\t\t\n\t\tX1\tY1\tZ1\tX2\tY2\tZ2\tX3\tY3\tZ3\n\n")
    for i in range(n):
        t = i / rate
        row = [str(i + 1), "%.2f" % t]
        for m in range(3):
            if m == 1 and 100 <= i < 130:
                row += ["", "", ""]
            else:
                row += ["%.5f" % (500 + 100 * math.sin(t * (1 + m))), "%.5f" % (900 + 40 * math.cos(2 * t + m)),
                        "%.5f" % (300 + 10 * t * t)]
        f.write("\t".join(row) + "\n")
PY
fi
if [ ! -f "$src/duplicate.trc" ]; then  # mocarc-dct version 10's copy segments (spec §3.4): R is P, S is Q with gaps
  python3 - "$src/duplicate.trc" <<'PY'
import math, sys
n, rate = 300, 100
with open(sys.argv[1], "w") as f:
    f.write("PathFileType\t4\t(X/Y/Z)\tduplicate.trc\n")
    f.write("DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n")
    f.write("%d\t%d\t%d\t4\tmm\t%d\t1\t%d\n" % (rate, rate, n, rate, n))
    f.write("Frame#\tTime\tP\t\t\tQ\t\t\tR\t\t\tS\t\t\t\n\t\tX1\tY1\tZ1\tX2\tY2\tZ2\tX3\tY3\tZ3\tX4\tY4\tZ4\n\n")
    for i in range(n):
        t = i / rate
        p = ["%.5f" % (400 + 80 * math.sin(1.3 * t)), "%.5f" % (700 + 30 * math.cos(2.1 * t)), "%.5f" % (950 + 5 * t)]
        q = ["%.5f" % (420 + 60 * math.sin(0.9 * t + 1)), "%.5f" % (650 + 35 * math.cos(1.7 * t)), "%.5f" % (1200 - 8 * t)]
        s = ["", "", ""] if i % 9 == 4 else q
        f.write("\t".join([str(i + 1), "%.2f" % t] + p + q + p + s) + "\n")
PY
fi
if [ ! -f "$src/jumpy.trc" ]; then  # mocarc-dct version 11's time-domain segments (spec §3.5): G jumps between points
  python3 - "$src/jumpy.trc" <<'PY'
import math, sys
n, rate = 300, 100
with open(sys.argv[1], "w") as f:
    f.write("PathFileType\t4\t(X/Y/Z)\tjumpy.trc\n")
    f.write("DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n")
    f.write("%d\t%d\t%d\t2\tmm\t%d\t1\t%d\n" % (rate, rate, n, rate, n))
    f.write("Frame#\tTime\tP\t\t\tG\t\t\t\n\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n\n")
    for i in range(n):
        t = i / rate
        p = ["%.5f" % (400 + 80 * math.sin(1.3 * t)), "%.5f" % (700 + 30 * math.cos(2.1 * t)), "%.5f" % (950 + 5 * t)]
        k = (i // 7) * 2654435761 % 1000       # the point G stands for changes every 7 frames
        g = ["%.5f" % (k * 3.1 + 20 * t), "%.5f" % ((k * 7) % 1000 * 1.7 - 9 * t), "%.5f" % ((k * 13) % 1000 + 0.5 * i)]
        if i % 11 == 5:
            g = ["", "", ""]
        f.write("\t".join([str(i + 1), "%.2f" % t] + p + g) + "\n")
PY
fi
if [ ! -f "$src/cmu_85_02_slice.trc" ]; then
  "$M" pack "$root/samples/cmu_85_02_dance.c3d" -o "$tmp/fine.mocarc" --max-error 0.001 >/dev/null
  "$M" unpack "$tmp/fine.mocarc" -o "$src/cmu_85_02_slice.trc" --from 1 --to 3 >/dev/null
fi

# mocarc-dct's bitstream has its own version (spec/CODEC-mocarc-dct.md §2): its goldens of version 4 on are
# named -mocarc-dct-v<N> (those without a suffix are version 3's, kept since mocarc reads them). An existing
# golden is never overwritten: delete it first to remake it (only for a version not yet released).
dct="$(sed -n 's/.*kFormatVersion = \([0-9]*\);.*/\1/p' "$root/libarchive_fmt/src/codec/mocarc_dct_format.hpp")"
make() {  # name source [pack options]
  local name="$1" input="$2"; shift 2
  if [ -f "$out/$name.mocarc" ]; then echo "golden: $out/$name.mocarc exists, kept"; return; fi
  "$M" pack "$input" -o "$out/$name.mocarc" --meta title="mocarc golden archive $name" "$@" >/dev/null
  "$M" unpack "$out/$name.mocarc" -o "$out/$name.expected.csv" >/dev/null
  "$M" inspect --json "$out/$name.mocarc" >"$out/$name.inspect.json"
  echo "golden: $out/$name.mocarc ($(stat -c %s "$out/$name.mocarc") bytes)"
}
make "synthetic-mocarc-dct-v$dct" "$src/synthetic.trc" --scheme mocarc-dct --max-error 0.05
make synthetic-study-fft "$src/synthetic.trc" --scheme study-fft --window 128 --overlap 32 --max-error 0.5
make "cmu-slice-mocarc-dct-v$dct" "$src/cmu_85_02_slice.trc" --scheme mocarc-dct --max-error 0.5
make cmu-slice-study-fft "$src/cmu_85_02_slice.trc" --scheme study-fft --window 64 --max-error 1
make "eb015pi-mocarc-dct-v$dct" "$root/samples/Eb015pi.c3d" --scheme mocarc-dct --max-error 0.5
if [ "$dct" -ge 10 ]; then make "duplicate-mocarc-dct-v$dct" "$src/duplicate.trc" --scheme mocarc-dct --max-error 0.1; fi
if [ "$dct" -ge 11 ]; then make "jumpy-mocarc-dct-v$dct" "$src/jumpy.trc" --scheme mocarc-dct --max-error 0.5; fi
# version 12's Rice-coded time-domain bodies (spec §3.5.2): the dance slice at a bound below its capture noise
if [ "$dct" -ge 12 ]; then make "cmu-slice-fine-mocarc-dct-v$dct" "$src/cmu_85_02_slice.trc" --scheme mocarc-dct --max-error 0.05; fi
