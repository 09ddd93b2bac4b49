"""Reference decoder of one mocarc-dct segment (spec/CODEC-mocarc-dct.md), clarity first.

Laid out like the spec: §3 header, §5 range decoder, §5.4 gamma codes, §6 symbols, §7 reconstruction.
Needs numpy only. Usage:

    from mocarc_dct import decode_segment
    x = decode_segment(segment_bytes, n_frames_in_block, bound, fetch, channel)   # numpy float64 array of n values

`bound` is the codec group's parameter "bound" (spec §2); `fetch(r)` returns the bytes of channel r's segment
of the same block (spec §3.1: a predicted segment needs its reference's), `channel` is this segment's channel.
Raises ValueError on a damaged segment.
"""
import numpy as np

VERSION = 3  # spec §2: the codec parameter "version" this decoder reads

# spec §5.2
PROB_BITS = 11
ADAPT_SHIFT = 4
TOP = 1 << 24
# spec §3
ALL_GAP = 0xFF
STEP_CODE_BIAS = 128
# spec §6.1
BANDS = 16
CLASSES = 7
GAMMA_LEN = 64
MAX_MAGNITUDE = 1 << 62
# spec §3.1
WEIGHT_SHIFT = 4
MAX_REFERENCE_BYTES = 5
MAX_REFERENCE_DEPTH = 8

# spec Appendix A: initial P(bit = 0) * 2048 of every model, in the order of the model table of spec §5.2.
INIT_PROBS = [
    31, 1024, 1024, 1024, 1024, 1024, 1024, 293, 158, 228, 128, 323, 100, 31, 1024, 1024,
    1024, 512, 683, 205, 31, 1024, 1024, 1024, 1024, 512, 205, 31, 1024, 1024, 1024, 1024,
    683, 228, 31, 1024, 1024, 1024, 1024, 683, 267, 31, 1024, 1024, 1024, 512, 171, 79,
    31, 1024, 1024, 1024, 683, 71, 158, 31, 1024, 1024, 1024, 410, 328, 154, 31, 585,
    742, 536, 538, 306, 194, 31, 1191, 874, 720, 553, 333, 202, 31, 1134, 1067, 792,
    573, 315, 178, 33, 1278, 1001, 821, 496, 310, 172, 40, 1196, 1017, 808, 518, 305,
    183, 59, 1186, 1026, 796, 532, 341, 201, 66, 1340, 1166, 985, 637, 349, 204, 93,
    31, 158, 228, 114, 186, 32, 31, 1024, 1024, 1024, 410, 333, 140, 31, 1772, 1608,
    1345, 925, 531, 273, 37, 1864, 1705, 1439, 1004, 557, 312, 100, 31, 158, 228, 114,
    98, 95, 31, 1024, 1024, 1024, 819, 111, 189, 31, 1707, 1473, 1330, 973, 592, 297,
    36, 1741, 1563, 1355, 1010, 616, 336, 98, 91, 48, 31, 31, 57, 96, 172, 242,
    387, 518, 618, 731, 828, 1141, 1182, 1131, 1519, 1820, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1277, 1583, 1662, 1434, 630, 410, 683, 1170,
    512, 1536, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1175, 1526, 1741, 1730, 1401, 1170, 1024, 683,
    683, 1365, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 962, 1403, 1719, 1849, 1644, 819, 614, 1024,
    819, 1024, 1365, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 648, 1103, 1572, 1810, 1864, 1631, 853, 768,
    683, 819, 1024, 683, 683, 1365, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 363, 709, 1205, 1632, 1820, 1824, 1342, 1073,
    1117, 1024, 512, 1024, 1365, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 66, 130, 246, 396, 520, 599, 670, 758,
    853, 939, 1046, 1184, 1342, 1378, 1508, 1577, 1552, 1820, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 31, 31, 31, 31, 31, 31, 190, 256,
    1087, 1912, 2017, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 31, 31, 31, 31, 31, 31, 31, 59,
    105, 181, 288, 424, 581, 654, 805, 1018, 1202, 1352, 1479, 1862, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 31, 31, 56, 179, 469, 562, 692,
    552, 318, 875, 2017, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1030, 1045, 821, 753, 862, 982, 1139,
    1232, 1429, 1658, 2017, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1551, 1772, 1741, 1717, 1675, 1324, 1268,
    1807, 1365, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1221, 465, 861, 1327, 1520, 1245, 835,
    751, 800, 948, 1116, 1511, 1754, 1991, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
    1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024, 1024,
]


# spec §5.2: the model table; offsets into one flat list of 1004 probabilities.
def _layout():
    sizes = [("zero", BANDS * CLASSES), ("gt1", 4 * CLASSES), ("gt2", 4 * CLASSES), ("rest", CLASSES * GAMMA_LEN),
             ("count", GAMMA_LEN), ("dc_zero", 1), ("dc", GAMMA_LEN), ("ncorr", GAMMA_LEN), ("gap", GAMMA_LEN),
             ("cmag", GAMMA_LEN), ("csign", 3), ("gap_run", GAMMA_LEN)]
    off, o = {}, 0
    for name, size in sizes:
        off[name] = o
        o += size
    assert o == len(INIT_PROBS)
    return off


OFFSET = _layout()


class RangeDecoder:
    """spec §5.1: LZMA's range decoder without the leading zero byte."""

    def __init__(self, data):
        self.data, self.pos, self.range, self.code, self.overrun = data, 0, 0xFFFFFFFF, 0, False
        for _ in range(4):
            self.code = ((self.code << 8) | self._byte()) & 0xFFFFFFFF

    def _byte(self):
        if self.pos < len(self.data):
            self.pos += 1
            return self.data[self.pos - 1]
        self.overrun = True
        return 0

    def _normalize(self):
        while self.range < TOP:
            self.range = (self.range << 8) & 0xFFFFFFFF
            self.code = ((self.code << 8) | self._byte()) & 0xFFFFFFFF

    def bit(self, probs, i):
        p = probs[i]
        bound = (self.range >> PROB_BITS) * p
        if self.code < bound:
            self.range = bound
            probs[i] = p + (((1 << PROB_BITS) - p) >> ADAPT_SHIFT)
            b = 0
        else:
            self.code -= bound
            self.range -= bound
            probs[i] = p - (p >> ADAPT_SHIFT)
            b = 1
        self._normalize()
        return b

    def direct(self, n):
        v = 0
        for _ in range(n):
            self.range >>= 1
            b = 0
            if self.code >= self.range:
                self.code -= self.range
                b = 1
            v = (v << 1) | b
            self._normalize()
        return v

    def finished_cleanly(self):
        return not self.overrun and self.pos == len(self.data) and self.code == 0


def _gamma(rc, probs, base):
    """spec §5.4: adaptive Elias-gamma code of v >= 1."""
    length = 1
    while length < GAMMA_LEN and rc.bit(probs, base + length - 1) == 1:
        length += 1
    v = (1 << (length - 1)) | rc.direct(length - 1)
    if rc.overrun:
        raise ValueError("segment is truncated")
    return v


def coefficient_band(k):
    """spec §6.1"""
    if k < 4:
        return k - 1
    l = k.bit_length() - 1
    half = 1 if k >= (3 << (l - 1)) else 0
    return min(3 + 2 * (l - 2) + half, BANDS - 1)


def magnitude_class(s):
    """spec §6.1"""
    if s <= 2:
        return s
    if s <= 4:
        return 3
    if s <= 8:
        return 4
    if s <= 16:
        return 5
    return 6


def idct(coef):
    """spec §7.1: orthonormal DCT-III (inverse of the orthonormal DCT-II)."""
    n = len(coef)
    k = np.arange(n)[:, None]
    t = np.arange(n)[None, :]
    basis = np.cos(np.pi * k * (2 * t + 1) / (2 * n)) * np.sqrt(2.0 / n)
    basis[0, :] = np.sqrt(1.0 / n)
    return coef @ basis


def transform_length(n):
    """spec §7.1: the smallest 2^a 3^b 5^c >= n."""
    m = max(n, 1)
    while True:
        r = m
        for f in (2, 3, 5):
            while r % f == 0:
                r //= f
        if r == 1:
            return m
        m += 1


def parse_segment(data, n):
    """spec §3-§6: the symbols of one segment of a block of n frames, or None for an all-gap block."""
    data = bytes(data)
    if len(data) == 0:
        raise ValueError("segment is empty")
    if data[0] == ALL_GAP:
        if len(data) != 1:
            raise ValueError("all-gap segment has trailing bytes")
        return None
    if len(data) < 7:
        raise ValueError("segment is shorter than its header")
    seg = {"bound_shift": data[0], "step_code": data[1], "reference": None, "weight": 1 << WEIGHT_SHIFT}
    pos, u = 2, 0                                                         # spec §3.1: LEB128 reference field
    for i in range(MAX_REFERENCE_BYTES + 1):
        if i == MAX_REFERENCE_BYTES or pos >= len(data):
            raise ValueError("reference field is damaged")
        byte = data[pos]
        pos += 1
        u |= (byte & 0x7F) << (7 * i)
        if byte & 0x80 == 0:
            if i > 0 and byte == 0:
                raise ValueError("reference field is not minimal")
            break
    if u != 0:
        if pos >= len(data) or data[pos] == 0:
            raise ValueError("prediction weight is 0 or missing")
        seg["reference"], seg["weight"] = u - 1, data[pos]
        pos += 1
    if len(data) < pos + 4:
        raise ValueError("segment is shorter than its header")
    probs = list(INIT_PROBS)
    rc = RangeDecoder(data[pos:])
    N = transform_length(n)
    K = _gamma(rc, probs, OFFSET["count"]) - 1                            # spec §4
    if K > N:
        raise ValueError("coefficient count out of range")
    q = [0] * K
    if K >= 1:
        if rc.bit(probs, OFFSET["dc_zero"]):
            neg = rc.direct(1)
            a = _gamma(rc, probs, OFFSET["dc"])
            if a >= MAX_MAGNITUDE:
                raise ValueError("DC out of range")
            q[0] = -a if neg else a
    prev1 = prev2 = prev3 = prev4 = 0
    for k in range(1, K):
        band, cls = coefficient_band(k), magnitude_class(prev1 + (prev2 + prev3 + prev4 + 1) // 2)  # spec §6.1
        a = 0
        if rc.bit(probs, OFFSET["zero"] + band * CLASSES + cls):
            neg = rc.direct(1)
            g = min(band // 4, 3) * CLASSES + cls
            a = 1
            if rc.bit(probs, OFFSET["gt1"] + g):
                a = 2
                if rc.bit(probs, OFFSET["gt2"] + g):
                    a = _gamma(rc, probs, OFFSET["rest"] + cls * GAMMA_LEN) + 2
                    if a - 2 >= MAX_MAGNITUDE:
                        raise ValueError("coefficient out of range")
            q[k] = -a if neg else a
        prev4, prev3, prev2, prev1 = prev3, prev2, prev1, min(a, 1 << 20)
    if K >= 1 and q[K - 1] == 0:
        raise ValueError("last coded coefficient is zero")
    n_corr = _gamma(rc, probs, OFFSET["ncorr"]) - 1                       # spec §4 step 5
    if n_corr > n:
        raise ValueError("correction count out of range")
    corrections, nxt, run = [], 0, False
    for i in range(n_corr):                                               # spec §4 step 6
        g = _gamma(rc, probs, OFFSET["gap_run" if run else "gap"]) - 1
        frame = nxt + g
        if frame >= n:
            raise ValueError("correction position out of range")
        run = i > 0 and g == 0
        if i == 0:
            neg = rc.direct(1)
        else:
            prev_frame, prev_v = corrections[-1]
            differs = rc.bit(probs, OFFSET["csign"] + min(frame - prev_frame, 3) - 1)
            neg = (prev_v < 0) != bool(differs)
        v = _gamma(rc, probs, OFFSET["cmag"])
        corrections.append((frame, -v if neg else v))
        nxt = frame + 1
    if not rc.finished_cleanly():
        raise ValueError("segment is damaged (range coder did not end cleanly)")
    seg["d"], seg["corrections"] = q, corrections
    return seg


def _coefficients(seg, n, fetch, channel, links):
    """spec §3.1: the coefficients q of a parsed segment reached after `links` references; returns (q, chain)."""
    if links > MAX_REFERENCE_DEPTH:
        raise ValueError("chain of references is longer than %d (or a cycle)" % MAX_REFERENCE_DEPTH)
    q, r = list(seg["d"]), seg["reference"]
    if r is None:
        return q, 0
    if fetch is None or r == channel:
        raise ValueError("reference channel %d is invalid" % r)
    ref = parse_segment(fetch(r), n)
    if ref is None:
        raise ValueError("reference channel %d is all-gap" % r)
    ref_q, chain = _coefficients(ref, n, fetch, r, links + 1)
    if links + chain + 1 > MAX_REFERENCE_DEPTH:
        raise ValueError("chain of references is longer than %d" % MAX_REFERENCE_DEPTH)
    q += [0] * max(0, len(ref_q) - len(q))
    for k, v in enumerate(ref_q):
        q[k] += (seg["weight"] * v + (1 << (WEIGHT_SHIFT - 1))) >> WEIGHT_SHIFT
        if abs(q[k]) >= MAX_MAGNITUDE:
            raise ValueError("predicted coefficient out of range")
    return q, chain + 1


def decode_segment(data, n, bound, fetch=None, channel=None):
    """Decodes one segment of a block of n frames (spec §3-§7). Returns float64[n].

    fetch(r): the bytes of channel r's segment of the same block, needed if this segment is predicted (§3.1)."""
    seg = parse_segment(data, n)
    if seg is None:
        return np.zeros(n)
    q, _ = _coefficients(seg, n, fetch, channel, 0)
    seg_bound = bound * 2.0 ** (-seg["bound_shift"] / 8.0)                # spec §3
    step = seg_bound * 2.0 ** ((seg["step_code"] - STEP_CODE_BIAS) / 16.0)  # spec §3
    N = transform_length(n)
    coef = np.zeros(N)
    coef[:len(q)] = np.array(q, dtype=np.float64) * step                 # spec §7
    x = idct(coef)[:n]
    for frame, v in seg["corrections"]:
        x[frame] += 2.0 * seg_bound * v
    return x
