#!/usr/bin/env python3
"""Reference decoder of a whole mocarc archive (spec/FORMAT.md §4, §8), h5py + numpy + zstandard only.

    decode_archive.py ARCHIVE OUTPUT.csv [--check-fixity] [--attachments DIR]

Opens the archive with h5py, checks format_name and the major version (spec §6, §7), reads the presence mask
from /recording/gaps, the layout from /codec and /codec/params, decodes every segment with the scheme's
reference decoder (mocarc_dct.py or study_fft.py, beside this file) and writes mocarc's plain CSV
(spec/CSV.md): `frame,time,<name>_X,<name>_Y,<name>_Z,...`, a blank field for a missing sample, every value
printed with repr() (shortest round trip). With --check-fixity it also recomputes every object's
fixity_sha256 (spec §8.1) and the decoded-content sums (spec §8.2), and fails on a difference.
With --attachments DIR it writes every attachment (spec §3.4) to DIR/<name>, after undoing its lane-delta
transform and checking its SHA-256.
Exit status: 0 ok, 1 damaged, 3 not a readable mocarc archive of major version 1.
"""
import hashlib
import math
import os
import struct
import sys

import h5py
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mocarc_dct  # noqa: E402
import study_fft  # noqa: E402


def text(v):
    return v.decode("utf-8") if isinstance(v, (bytes, np.bytes_)) else str(v)


# ---- spec §8.1: the canonical serialisation of one object ----
def _u64(v):
    return struct.pack("<Q", v & 0xFFFFFFFFFFFFFFFF)


def _text(b):
    return _u64(len(b)) + b


def _attr_bytes(obj, name):
    a = obj.attrs.get_id(name.encode())
    t = a.get_type()
    v = obj.attrs[name]
    out = _text(name.encode())
    scalar = a.shape == () or int(np.prod(a.shape)) == 1
    if scalar and isinstance(t, h5py.h5t.TypeStringID):
        b = v if isinstance(v, bytes) else (v.encode() if isinstance(v, str) else bytes(np.asarray(v).item()))
        return out + b"S" + _text(b.split(b"\0")[0])
    if scalar and isinstance(t, h5py.h5t.TypeIntegerID):
        signed = t.get_sign() == h5py.h5t.SGN_2
        return out + b"I" + bytes([t.get_size(), 1 if signed else 0]) + _u64(int(np.asarray(v).item()))
    if scalar and isinstance(t, h5py.h5t.TypeFloatID):
        return out + b"F" + bytes([t.get_size()]) + struct.pack("<d", float(np.asarray(v).item()))
    raw = np.asarray(v).tobytes()
    return out + b"R" + bytes([t.get_class()]) + _u64(t.get_size()) + _u64(int(np.prod(a.shape))) + raw


def fixity_digest(f, path):
    obj = f[path]
    h = hashlib.sha256()
    h.update(b"mocarc-fixity-1\0" + _text(path.encode()))
    is_group = isinstance(obj, h5py.Group)
    h.update(b"G" if is_group else b"D")
    names = sorted((n for n in obj.attrs.keys() if n != "fixity_sha256"), key=lambda n: n.encode())
    h.update(_u64(len(names)))
    for n in names:
        h.update(_attr_bytes(obj, n))
    if is_group:
        links = sorted((n.encode() for n in obj.keys()))
        h.update(_u64(len(links)))
        for n in links:
            h.update(_text(n))
    else:
        t = obj.id.get_type()
        cls = t.get_class()
        signed = isinstance(t, h5py.h5t.TypeIntegerID) and t.get_sign() == h5py.h5t.SGN_2
        h.update(bytes([cls]) + _u64(t.get_size()) + bytes([1 if signed else 0, len(obj.shape)]))
        for d in obj.shape:
            h.update(_u64(d))
        if obj.size:
            data = obj[()]
            if isinstance(t, (h5py.h5t.TypeIntegerID, h5py.h5t.TypeFloatID)):
                data = np.asarray(data).astype(np.asarray(data).dtype.newbyteorder("<"))
            h.update(np.ascontiguousarray(data).tobytes())
    return h.digest()


def check_fixity(f):
    """spec §8.1: the root attribute fixity_sha256 holds one 32-byte digest per object, objects sorted by path."""
    paths = ["/"]
    f.visit(lambda n: paths.append("/" + n))
    paths.sort(key=lambda p: p.encode())
    table = f.attrs.get("fixity_sha256")
    if table is None:
        return ["/ (fixity_sha256 is missing)"]
    table = np.asarray(table)
    if table.dtype.kind not in "ui" or table.dtype.itemsize != 1 or table.ndim != 2 or table.shape[1] != 32:
        return ["/ (fixity_sha256 is not a table of 32-byte digests)"]
    if table.shape[0] != len(paths):
        return ["/ (the archive holds %d objects, the digests cover %d)" % (len(paths), table.shape[0])]
    return [p for i, p in enumerate(paths) if table[i].astype(np.uint8).tobytes() != fixity_digest(f, p)]


def undo_lane_delta(b, w, lanes):
    """spec §3.4: byte planes, lanes, rows of per-lane differences of w-byte little-endian words -> the words."""
    rows = len(b) // (w * lanes)
    planes = np.frombuffer(b, dtype=np.uint8).reshape(w, lanes, rows).astype(np.uint64)
    d = sum(planes[i] << np.uint64(8 * i) for i in range(w))              # [lanes, rows]
    v = np.cumsum(d, axis=1, dtype=np.uint64) & np.uint64((1 << (8 * w)) - 1)  # wraps mod 2^64, then mod 2^(8w)
    words = v.T.reshape(-1)                                                # row-major: [rows, lanes]
    return np.stack([(words >> np.uint64(8 * i)) & np.uint64(0xFF) for i in range(w)], axis=1).astype(np.uint8).tobytes()


def read_attachments(f):
    """spec §3.4: one zstd frame of all attachments; yields (name, bytes, sha256 ok)."""
    if "attachments" not in f:
        return
    import zstandard
    d = f["attachments"]
    names = [text(n) for n in d.attrs["names"]]
    sizes = [int(n) for n in d.attrs["raw_sizes"]]
    shas = np.asarray(d.attrs["raw_sha256"], dtype=np.uint8)
    lanes = np.asarray(d.attrs["lane_delta"]) if "lane_delta" in d.attrs else np.zeros((len(names), 2), dtype=int)
    raw = zstandard.ZstdDecompressor().decompressobj().decompress(d[()].tobytes())
    if len(raw) != sum(sizes):
        raise ValueError("the attachments frame does not decompress to the stored sizes")
    at = 0
    for i, name in enumerate(names):
        b = raw[at:at + sizes[i]]
        at += sizes[i]
        w, l = int(lanes[i][0]), int(lanes[i][1])
        if w:
            b = undo_lane_delta(b, w, l)
        yield name, b, hashlib.sha256(b).digest() == shas[i].tobytes()


def main(argv):
    if len(argv) < 3:
        print(__doc__)
        return 2
    path, out = argv[1], argv[2]
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        print("%s: not an HDF5 file: %s" % (path, e), file=sys.stderr)
        return 3
    if text(f.attrs.get("format_name", b"")) != "mocarc":
        print("%s: not a mocarc archive" % path, file=sys.stderr)
        return 3
    version = text(f.attrs["format_version"])
    if int(version.split(".")[0]) != 1:
        print("%s: format %s, this decoder reads 1.x" % (path, version), file=sys.stderr)
        return 3
    rec = f["recording"]
    nf, nm = int(rec.attrs["n_frames"]), int(rec.attrs["n_markers"])
    rate = float(rec.attrs["rate_hz"])
    names = [text(n) for n in rec["marker_names"][()]]
    present = np.ones((nf, nm), dtype=bool)
    gaps = rec["gaps"][()] if "gaps" in rec else np.zeros((0, 3), dtype=np.uint32)  # absent: nothing missing
    for m, f0, n in gaps.reshape(-1, 3):
        present[f0:f0 + n, m] = False
    codec = f["codec"]
    scheme = text(codec.attrs["scheme"])
    L = int(codec.attrs["block_frames"])
    K = -(-nf // L) if nf else 0  # spec §3.6: K = ceil(N / L), C = 3 M
    C = 3 * nm
    params = {k: (text(v) if isinstance(v, (bytes, np.bytes_, str)) else v.item()) for k, v in codec["payload"].attrs.items()
              if k != "fixity_sha256"}
    sizes = codec["segment_sizes"][()].astype(np.uint64)  # spec §3.6: offsets are the running sums
    index = np.concatenate([np.zeros(1, dtype=np.uint64), np.cumsum(sizes, dtype=np.uint64)])
    payload = codec["payload"][()].tobytes()

    def segment(c, b):
        s = c * K + b
        return payload[int(index[s]):int(index[s + 1])]

    if scheme == "mocarc-dct" and int(params.get("version", 0)) not in mocarc_dct.VERSIONS:
        print("%s: mocarc-dct bitstream version %s, this decoder reads %s" % (path, params.get("version"),
              " and ".join(map(str, mocarc_dct.VERSIONS))), file=sys.stderr)
        return 3
    x = np.zeros((C, nf))
    caches = [{} for _ in range(K)]  # per block: its segments resolved so far (each parsed once)
    for c in range(C):
        if scheme == "mocarc-dct":
            for b in range(K):
                f0, f1 = b * L, min(nf, (b + 1) * L)
                def fetch(r, b=b):
                    if not 0 <= r < C:
                        raise ValueError("reference channel %d does not exist" % r)
                    return segment(r, b)
                x[c, f0:f1] = mocarc_dct.decode_segment(segment(c, b), f1 - f0, float(params["bound"]), fetch, c,
                                                            int(params["version"]), caches[b])
        elif scheme == "study-fft":
            p = dict(params, n_frames=nf, block_frames=L, n_blocks=K, n_channels=C)
            x[c] = study_fft.decode_channel(p, lambda b, c=c: segment(c, b))
        else:
            print("%s: unknown scheme %s" % (path, scheme), file=sys.stderr)
            return 3
    status = 0
    if "--attachments" in argv:
        folder = argv[argv.index("--attachments") + 1]
        os.makedirs(folder, exist_ok=True)
        for name, b, ok in read_attachments(f):
            if not ok:
                print("%s: attachment %s is damaged (its SHA-256 does not match)" % (path, name), file=sys.stderr)
                status = 1
            with open(os.path.join(folder, name), "wb") as fh:
                fh.write(b)
    if "--check-fixity" in argv:
        bad = check_fixity(f)
        for p in bad:
            print("%s: %s: digest mismatch" % (path, p), file=sys.stderr)
        table = codec["markers"][()]
        sums = np.asarray(table["decoded_sum"], dtype=np.float64)
        # spec §8.2: per marker, weight 1 + ((k * 40503) mod 65536) / 65536 of sample k = 3 f + axis
        k = np.arange(3 * nf, dtype=np.uint64).reshape(nf, 3)
        w = 1.0 + ((k * 40503) % 65536).astype(np.float64) / 65536.0
        if sums.shape != (nm,):
            print("%s: /codec/markers has the wrong shape" % path, file=sys.stderr)
            bad.append("markers")
            sums = np.full(nm, np.nan)
        for m in range(nm):
            keep = present[:, m]
            v = x[3 * m:3 * m + 3, :].T[keep]  # [present frames, 3], frame order
            wv = w[keep]
            s, a = float(np.sum(wv * v)), float(np.sum(wv * np.abs(v)))
            if not (math.isfinite(s) and math.isfinite(sums[m]) and abs(s - sums[m]) <= 1e-9 * a):
                print("%s: marker %s: decoded content differs" % (path, names[m]), file=sys.stderr)
                bad.append(m)
        status = 1 if bad or status else 0
    first = int(rec.attrs["first_frame"])
    with open(out, "w") as fh:
        fh.write("# rate_hz: %r\n# units: %s\n# first_frame: %d\n" % (rate, text(rec.attrs["units"]), first))
        fh.write("frame,time," + ",".join("%s_%s" % (n, a) for n in names for a in "XYZ") + "\n")
        for fr in range(nf):
            row = [str(first + fr), repr(fr / rate)]
            for m in range(nm):
                for a in range(3):
                    row.append(repr(float(x[3 * m + a, fr])) if present[fr, m] else "")
            fh.write(",".join(row) + "\n")
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv))
