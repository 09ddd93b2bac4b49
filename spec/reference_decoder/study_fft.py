#!/usr/bin/env python3
"""Reference decoder of the `study-fft` scheme (spec/CODEC-study-fft.md), numpy + zstandard only.

    study_fft.py --selftest DIR

DIR holds params.txt (one "key value" per line: n_frames, block_frames, n_blocks and the codec parameters),
segment_<c>_<b>.zst (the segment bytes of channel c, block b) and expected_<c>.f64 (little-endian float64, the
C++ decode of channel c). Decodes every channel found and compares; exit status 0 when all agree within 1e-9
relative to the channel's largest magnitude.
"""
import math
import os
import struct
import sys

import numpy as np
import zstandard


def geometry(n, window, overlap, wps):
    """Window placement, spec section "Window placement"."""
    if n <= window:
        N, o, H, J = n, 0, n, 1
    else:
        N, o, H = window, overlap, window - overlap
        J = 1 + (n - N + H - 1) // H
    starts = [min(j * H, n - N) for j in range(J)]
    B = H * wps
    return dict(n=n, N=N, o=o, H=H, J=J, B=B, starts=starts, n_blocks=(n + B - 1) // B)


def taper(g, j):
    """Un-normalised taper of window j over its N frames, spec section "Blend"."""
    N, o, J = g["N"], g["o"], g["J"]
    w = np.ones(N)
    if o == 0:
        return w
    t = np.arange(o, dtype=np.float64)
    ramp = 0.5 - 0.5 * np.cos(math.pi * (t + 0.5) / o)
    if j > 0:
        w[:o] *= ramp
    if j + 1 < J:
        w[N - o:] *= ramp[::-1]
    return w


def parse_segment(data, first_expected, count_expected, n_bins, power):
    """Segment layout, spec section "Segment layout". Returns [(bins, complex coefficients)] per window."""
    raw = zstandard.ZstdDecompressor().decompress(data)
    pos = 0

    def take(fmt):
        nonlocal pos
        size = struct.calcsize(fmt)
        if pos + size > len(raw):
            raise ValueError("segment truncated")
        v = struct.unpack_from(fmt, raw, pos)
        pos += size
        return v

    first, count = take("<II")
    if first != first_expected or count != count_expected:
        raise ValueError("segment header mismatch")
    windows = []
    for _ in range(count):
        k, flags = take("<IB")
        if k > n_bins or flags & ~1:
            raise ValueError("bad window header")
        bins = np.array(take("<%dI" % k), dtype=np.int64) if power else np.arange(k)
        vals = np.array(take("<%d%s" % (2 * k, "d" if flags & 1 else "f")), dtype=np.float64)
        windows.append((bins, vals[0::2] + 1j * vals[1::2]))
    if pos != len(raw):
        raise ValueError("trailing bytes")
    return windows


def decode_channel(p, read_segment):
    """All frames of one channel; read_segment(b) gives the bytes of block b."""
    g = geometry(p["n_frames"], p["window"], p["overlap"], p["windows_per_segment"])
    assert g["B"] == p["block_frames"] and g["n_blocks"] == p["n_blocks"], "parameters disagree with the layout"
    N, power = g["N"], p["select"] == "power"
    n_bins = N // 2 + 1
    acc = np.zeros(g["n"])
    den = np.zeros(g["n"])
    for b in range(g["n_blocks"]):
        js = [j for j, s in enumerate(g["starts"]) if b * g["B"] <= s < (b + 1) * g["B"]]
        first = js[0] if js else sum(1 for s in g["starts"] if s < b * g["B"])
        for i, (bins, coefs) in enumerate(parse_segment(read_segment(b), first, len(js), n_bins, power)):
            j = first + i
            spec = np.zeros(n_bins, dtype=np.complex128)
            spec[bins] = coefs
            y = np.fft.irfft(spec, n=N)  # inverse divides by N; imaginary parts of DC/Nyquist ignored
            s = g["starts"][j]
            w = taper(g, j)
            acc[s:s + N] += w * y
            den[s:s + N] += w
    return acc / den


def read_params(path):
    p = {}
    with open(path) as fh:
        for line in fh:
            key, _, value = line.strip().partition(" ")
            try:
                p[key] = int(value)
            except ValueError:
                p[key] = value
    return p


def selftest(d):
    p = read_params(os.path.join(d, "params.txt"))
    worst = 0.0
    for c in range(p["n_channels"]):
        path = os.path.join(d, "expected_%d.f64" % c)
        if not os.path.exists(path):
            continue
        expected = np.fromfile(path, dtype="<f8")

        def read_segment(b, c=c):
            with open(os.path.join(d, "segment_%d_%d.zst" % (c, b)), "rb") as fh:
                return fh.read()

        got = decode_channel(p, read_segment)
        scale = max(1.0, float(np.max(np.abs(expected))) if expected.size else 1.0)
        worst = max(worst, float(np.max(np.abs(got - expected))) / scale if expected.size else 0.0)
    ok = worst <= 1e-9
    print("study-fft reference decoder: worst relative difference %.3g (%s)" % (worst, "ok" if ok else "FAIL"))
    return 0 if ok else 1


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--selftest":
        sys.exit(selftest(sys.argv[2]))
    print(__doc__)
    sys.exit(2)
