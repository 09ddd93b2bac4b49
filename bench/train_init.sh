#!/usr/bin/env bash
# Retrains mocarc-dct's initial probabilities (spec/CODEC-mocarc-dct.md Appendix A, versions 8 and 9 share it) on the training
# recordings and writes them into libarchive_fmt/src/codec/mocarc_dct_init.hpp (kInitProbsV8), the spec's
# Appendix A and the reference decoder (spec/reference_decoder/mocarc_dct.py, INIT_PROBS_V8). The values are part
# of the bitstream: run it only with a new bitstream version (or before one is released), then rebuild, regenerate
# the goldens (tests/golden/make_golden.sh) and measure (mocarc_bench). (Versions 4 to 7's table, kInitProbs and
# Appendix C, and version 3's stay as they were: archives of those versions use them. Versions 8 and 9 share this table:
# a retrain must first give the new version a table of its own, leaving this one to the archives of 8 and 9.)
#
# Usage: bench/train_init.sh [build dir]   (default build; needs its mocarc_train_init)
# Training set: choreonet/14, choreonet/ll_lb_06_2 and mocaprecovery/85_12 (three of the nine dance recordings of
# mocarc_bench; the other six are not seen by the training).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
bin="${1:-$root/build}/bin/mocarc_train_init"
data="$root/../shared/data"
values="$(mktemp)"; trap 'rm -f "$values"' EXIT
"$bin" "$data/choreonet/14.c3d" "$data/choreonet/ll_lb_06_2.c3d" "$data/mocaprecovery/85_12.c3d" > "$values"
python3 - "$values" "$root/libarchive_fmt/src/codec/mocarc_dct_init.hpp" "$root/spec/CODEC-mocarc-dct.md" \
  "$root/spec/reference_decoder/mocarc_dct.py" <<'PY'
import re, sys
vals = [int(l) for l in open(sys.argv[1]) if l.strip()]
rows = [vals[i:i + 16] for i in range(0, len(vals), 16)]
hdr_path, spec_path = sys.argv[2], sys.argv[3]
hdr = open(hdr_path).read()
i0 = hdr.index("kInitProbsV8["); i1 = hdr.index("};", i0)
hdr = hdr[:i0] + "kInitProbsV8[%d] = {\n" % len(vals) + "".join("    " + ", ".join(map(str, r)) + ",\n" for r in rows) + hdr[i1:]
open(hdr_path, "w").write(hdr)
spec = open(spec_path).read()
a = spec.index("## Appendix A"); b = spec.index("```\n", a) + 4; c = spec.index("```", b)
title = re.sub(r"\d+ values", "%d values" % len(vals), spec[a:spec.index("\n", a)])
spec = spec[:a] + title + spec[spec.index("\n", a):b] + "".join(", ".join(map(str, r)) + "\n" for r in rows) + spec[c:]
open(spec_path, "w").write(spec)
py = open(sys.argv[4]).read()
a = py.index("INIT_PROBS_V8 = [\n") + len("INIT_PROBS_V8 = [\n"); b = py.index("]\n", a)
py = py[:a] + "".join("    " + ", ".join(map(str, r)) + ",\n" for r in rows) + py[b:]
open(sys.argv[4], "w").write(py)
print("%d values written" % len(vals))
PY
