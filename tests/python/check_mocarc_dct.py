#!/usr/bin/env python3
"""Checks spec/reference_decoder/mocarc_dct.py against mocarc's C++ decode.

Usage: check_mocarc_dct.py DIR
DIR holds meta.txt (lines "key value": bound, n_frames, n_channels, block_frames, n_blocks), seg_<i>.bin for
segment i = channel * n_blocks + block, and expected.f64 (the C++ decode, channel-major float64). The
mocarc_dct unit test writes such a folder; a golden-archive check can write the same from an HDF5 file.
Exit 0 if every value agrees within 1e-9 relative (of max(1, |value|)), 1 otherwise.
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "spec", "reference_decoder"))
from mocarc_dct import decode_segment  # noqa: E402


def main(d):
    meta = {}
    for line in open(os.path.join(d, "meta.txt")):
        k, v = line.split()
        meta[k] = float(v) if k == "bound" else int(v)
    nf, nc, bf, nb = meta["n_frames"], meta["n_channels"], meta["block_frames"], meta["n_blocks"]
    expected = np.fromfile(os.path.join(d, "expected.f64"), dtype="<f8").reshape(nc, nf)
    worst = 0.0
    caches = [{} for _ in range(nb)]  # per block: its segments resolved so far
    for c in range(nc):
        for b in range(nb):
            f0, f1 = b * bf, min(nf, (b + 1) * bf)
            def fetch(r, b=b):
                if not 0 <= r < nc:
                    raise ValueError("reference channel %d does not exist" % r)
                return open(os.path.join(d, "seg_%d.bin" % (r * nb + b)), "rb").read()
            x = decode_segment(fetch(c), f1 - f0, meta["bound"], fetch, c, cache=caches[b])
            e = expected[c, f0:f1]
            worst = max(worst, float(np.max(np.abs(x - e) / np.maximum(1.0, np.abs(e)))))
    print("reference decoder: worst relative difference %.3g over %d segments" % (worst, nc * nb))
    return 0 if worst <= 1e-9 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
