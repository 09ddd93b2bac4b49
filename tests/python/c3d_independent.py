#!/usr/bin/env python3
"""An independent C3D reader (numpy only), written from FORMATS.md §1 without looking at mocarc's C++ reader.

It is used to check files that `mocarc unpack -o X.c3d` writes, the way a stranger's tool would read them,
and to make DEC- and MIPS-float variants of Intel-float files for the tests.

    c3d_independent.py compare ORIGINAL.c3d REBUILT.c3d BOUND_MM   -> exit 0 if every valid coordinate of
        REBUILT is within BOUND_MM of ORIGINAL, gaps, labels, frame count and rate identical; prints a summary
    c3d_independent.py convert IN.c3d OUT.c3d dec|mips [--metres]  -> IN must be Intel float; rewrites every
        number in the requested processor format (optionally scaling coordinates and POINT:UNITS to metres)
"""
import struct
import sys

import numpy as np

INTEL, DEC, MIPS = 84, 85, 86


def dec_to_float(raw4):
    """raw4: uint8 array (..., 4) of DEC F-floats -> float32 values."""
    b = raw4[..., [2, 3, 0, 1]].copy()
    v = b.view("<f4")[..., 0].astype(np.float64)
    return v / 4.0


def float_to_dec(values):
    b = (np.asarray(values, dtype=np.float64) * 4.0).astype("<f4").view(np.uint8).reshape(-1, 4)
    return b[:, [2, 3, 0, 1]].copy()


class Reader:
    def __init__(self, data):
        self.d = data
        p = data[0]
        self.pblock = p
        self.proc = data[(p - 1) * 512 + 3]
        self.ie = ">" if self.proc == MIPS else "<"

    def i16(self, off):
        return struct.unpack_from(self.ie + "h", self.d, off)[0]

    def u8(self, off):
        return self.d[off]

    def f32(self, off):
        if self.proc == DEC:
            return float(dec_to_float(np.frombuffer(self.d, np.uint8, 4, off))[()])
        return struct.unpack_from(self.ie + "f", self.d, off)[0]

    def params(self):
        """{(GROUP, NAME): (type, dims, offset_of_data)}"""
        base = (self.pblock - 1) * 512
        nblocks = self.d[base + 2]
        end = base + 512 * max(nblocks, 1)
        pos = base + 4
        groups, params = {}, {}
        while pos + 2 <= len(self.d):
            nlen = abs(struct.unpack_from("b", self.d, pos)[0])
            gid = struct.unpack_from("b", self.d, pos + 1)[0]
            if nlen == 0 or gid == 0:
                break
            name = self.d[pos + 2:pos + 2 + nlen].decode("ascii", "replace").upper()
            q = pos + 2 + nlen
            nxt = self.i16(q)
            body = q + 2
            if gid < 0:
                groups[-gid] = name
            else:
                t = struct.unpack_from("b", self.d, body)[0]
                nd = self.d[body + 1]
                dims = list(self.d[body + 2:body + 2 + nd])
                params[(gid, name)] = (t, dims, body + 2 + nd, body + 1)
            if nxt == 0:
                break
            pos = q + nxt
        return {(groups.get(g, "?"), n): v for (g, n), v in params.items()}

    def value(self, params, key, index=0):
        t, dims, off, _ = params[key]
        if t == 2:
            return self.i16(off + 2 * index)
        if t == 4:
            return self.f32(off + 4 * index)
        if t == 1:
            return self.d[off + index]
        raise ValueError("not numeric")

    def strings(self, params, key):
        t, dims, off, _ = params[key]
        if not dims:
            return []
        width = dims[0]
        count = dims[1] if len(dims) > 1 else 1
        return [self.d[off + i * width: off + (i + 1) * width].decode("latin-1").rstrip(" \x00")
                for i in range(count)]


def read(path):
    data = open(path, "rb").read()
    r = Reader(data)
    P = r.params()
    used = r.value(P, ("POINT", "USED"))
    scale = r.value(P, ("POINT", "SCALE"))
    rate = r.value(P, ("POINT", "RATE"))
    start = r.value(P, ("POINT", "DATA_START"))
    frames = r.value(P, ("POINT", "FRAMES"))
    if frames < 0:
        frames += 65536
    labels = r.strings(P, ("POINT", "LABELS"))[:used]
    units = r.strings(P, ("POINT", "UNITS"))[0].strip() if ("POINT", "UNITS") in P else "mm"
    first = struct.unpack_from(r.ie + "H", data, 6)[0]
    a_used = r.value(P, ("ANALOG", "USED")) if ("ANALOG", "USED") in P else 0
    a_per = round(r.value(P, ("ANALOG", "RATE")) / rate) if a_used else 0
    is_float = scale < 0
    word = 4 if is_float else 2
    frame_bytes = used * 4 * word + a_used * a_per * word
    off = (start - 1) * 512
    n = min(frames, (len(data) - off) // frame_bytes)
    xyz = np.full((n, used, 3), np.nan)
    valid = np.zeros((n, used), bool)
    for f in range(n):
        base = off + f * frame_bytes
        raw = np.frombuffer(data, np.uint8, used * 4 * word, base).reshape(used, 4, word)
        if is_float:
            if r.proc == DEC:
                vals = dec_to_float(raw)
            else:
                vals = raw.copy().view(r.ie + "f4")[..., 0].astype(np.float64)
            w = np.round(vals[:, 3]).astype(np.int64)
            pts = vals[:, :3]
        else:
            vals = raw.copy().view(r.ie + "i2")[..., 0].astype(np.float64)
            w = vals[:, 3].astype(np.int64)
            pts = vals[:, :3] * scale
        ok = (w >= 0) & np.all(np.isfinite(pts), axis=1) & ~np.all(pts == 0, axis=1)
        valid[f] = ok
        xyz[f][ok] = pts[ok]
    return dict(labels=labels, rate=rate, first=first, units=units, xyz=xyz, valid=valid)


def mm_per(units):
    return {"mm": 1.0, "cm": 10.0, "m": 1000.0}[units.lower()]


def compare(a_path, b_path, bound_mm):
    a, b = read(a_path), read(b_path)
    problems = []
    if a["labels"] != b["labels"]:
        problems.append("labels differ")
    if abs(a["rate"] - b["rate"]) > 1e-6 * a["rate"]:
        problems.append("rate differs: %r vs %r" % (a["rate"], b["rate"]))
    if a["xyz"].shape != b["xyz"].shape:
        problems.append("shape differs: %s vs %s" % (a["xyz"].shape, b["xyz"].shape))
    else:
        if not np.array_equal(a["valid"], b["valid"]):
            problems.append("gaps differ at %d samples" % int(np.sum(a["valid"] != b["valid"])))
        v = a["valid"] & b["valid"]
        err = np.abs(a["xyz"][v] * mm_per(a["units"]) - b["xyz"][v] * mm_per(b["units"]))
        worst = float(err.max()) if err.size else 0.0
        print("frames %d markers %d valid %d gaps %d max_abs_error_mm %.6f" %
              (a["xyz"].shape[0], a["xyz"].shape[1], int(v.sum()), int((~a["valid"]).sum()), worst))
        if worst > bound_mm:
            problems.append("max error %.6f mm exceeds %.6f mm" % (worst, bound_mm))
    for p in problems:
        print("PROBLEM:", p)
    return 1 if problems else 0


def convert(src, dst, target, metres):
    """Rewrites an Intel-float C3D in DEC or MIPS float (and optionally in metres)."""
    data = bytearray(open(src, "rb").read())
    r = Reader(bytes(data))
    if r.proc != INTEL:
        raise SystemExit("convert needs an Intel file")
    P = r.params()
    if r.value(P, ("POINT", "SCALE")) >= 0:
        raise SystemExit("convert needs a float file")
    used = r.value(P, ("POINT", "USED"))
    rate = r.value(P, ("POINT", "RATE"))
    start = r.value(P, ("POINT", "DATA_START"))
    frames = r.value(P, ("POINT", "FRAMES"))
    a_used = r.value(P, ("ANALOG", "USED")) if ("ANALOG", "USED") in P else 0
    a_per = round(r.value(P, ("ANALOG", "RATE")) / rate) if a_used else 0

    def enc_f(values):
        v = np.asarray(values, dtype=np.float64)
        if target == "dec":
            return float_to_dec(v).tobytes()
        return v.astype(">f4").tobytes()

    def enc_i16(values):
        return np.asarray(values, dtype=np.int64).astype("<i2" if target == "dec" else ">i2").tobytes()

    # Parameters: every int16 and float element, every offset field.
    base = (r.pblock - 1) * 512
    pos = base + 4
    while True:
        nlen = abs(struct.unpack_from("b", data, pos)[0])
        gid = struct.unpack_from("b", data, pos + 1)[0]
        if nlen == 0 or gid == 0:
            break
        q = pos + 2 + nlen
        nxt = struct.unpack_from("<h", data, q)[0]
        if gid > 0:
            body = q + 2
            t = struct.unpack_from("b", data, body)[0]
            nd = data[body + 1]
            dims = list(data[body + 2:body + 2 + nd])
            count = int(np.prod(dims)) if dims else 1
            off = body + 2 + nd
            if t == 2:
                vals = np.frombuffer(bytes(data), "<i2", count, off)
                data[off:off + 2 * count] = enc_i16(vals)
            elif t == 4:
                vals = np.frombuffer(bytes(data), "<f4", count, off).astype(np.float64)
                data[off:off + 4 * count] = enc_f(vals)
        if target == "mips":
            data[q:q + 2] = struct.pack(">h", nxt)
        if nxt == 0:
            break
        pos = q + nxt
    data[base + 3] = DEC if target == "dec" else MIPS
    # Header: words are int16 except 7-8 (scale) and 11-12 (rate) and event times (floats).
    hdr = bytes(data[0:512])
    words = list(struct.unpack_from("<256h", hdr))
    out = bytearray(hdr)
    struct.pack_into("BB", out, 0, hdr[0], hdr[1])
    for wi in range(1, 256):
        if wi in (6, 7, 10, 11) or 152 <= wi < 188 or 188 <= wi < 198 or 198 <= wi < 234:
            continue
        out[2 * wi:2 * wi + 2] = enc_i16([words[wi]])
    for fo in (12, 20):
        out[fo:fo + 4] = enc_f([struct.unpack_from("<f", hdr, fo)[0]])
    for e in range(18):
        fo = 2 * 152 + 4 * e
        out[fo:fo + 4] = enc_f([struct.unpack_from("<f", hdr, fo)[0]])
    data[0:512] = out
    # Data: all float32.
    frame_floats = used * 4 + a_used * a_per
    off = (start - 1) * 512
    n = min(frames if frames >= 0 else frames + 65536, (len(data) - off) // (4 * frame_floats))
    vals = np.frombuffer(bytes(data), "<f4", n * frame_floats, off).astype(np.float64).reshape(n, frame_floats)
    if metres:
        pts = vals[:, :used * 4].reshape(n, used, 4)
        pts[:, :, :3] /= 1000.0
        vals[:, :used * 4] = pts.reshape(n, used * 4)
    data[off:off + 4 * n * frame_floats] = enc_f(vals.reshape(-1))
    if metres:
        t, dims, uoff, _ = P[("POINT", "UNITS")]
        data[uoff:uoff + dims[0]] = b"m".ljust(dims[0])
        so = P[("POINT", "SCALE")][2]
        sc = struct.unpack_from("<f", bytes(r.d), so)[0] / 1000.0
        data[so:so + 4] = enc_f([sc])
        data[12:16] = enc_f([sc])  # the header's copy of POINT:SCALE
    open(dst, "wb").write(bytes(data))


if __name__ == "__main__":
    if len(sys.argv) >= 5 and sys.argv[1] == "compare":
        sys.exit(compare(sys.argv[2], sys.argv[3], float(sys.argv[4])))
    if len(sys.argv) >= 5 and sys.argv[1] == "convert":
        convert(sys.argv[2], sys.argv[3], sys.argv[4], "--metres" in sys.argv)
        sys.exit(0)
    print(__doc__)
    sys.exit(2)
