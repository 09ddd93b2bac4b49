#!/usr/bin/env python3
"""Regenerates the files of tests/golden-errors/ from tests/golden/v1.1/synthetic-mocarc-dct.mocarc and the
samples. Each must be rejected as MANIFEST.tsv says (golden_errors_test.cpp). Needs h5py and numpy.
chunk-index-4gb.mocarc and chunk-index-4gb-walk.mocarc are not made here: they are fuzz_archive's finds of
2026-12-15 (the synthetic golden with a few bytes of its chunk index changed, so that HDF5 would allocate 4 GB
to read the payload's chunk; in the second the object walk fails too), kept verbatim.
Usage: /usr/bin/python3 tests/golden-errors/make_errors.py"""
import os, shutil, struct
import h5py, numpy as np

here = os.path.dirname(os.path.abspath(__file__))
root = os.path.dirname(os.path.dirname(here))
good = os.path.join(root, "tests/golden/v1.1/synthetic-mocarc-dct.mocarc")

def copy(name):
    p = os.path.join(here, name)
    shutil.copy(good, p)
    return p

def setattr_text(obj, key, value):
    del obj.attrs[key]
    obj.attrs.create(key, np.bytes_(value))

with h5py.File(copy("newer-major.mocarc"), "r+") as f:
    setattr_text(f, "format_version", "2.0")
with h5py.File(copy("missing-codec.mocarc"), "r+") as f:
    del f["codec"]
with h5py.File(copy("rate-hz-text.mocarc"), "r+") as f:
    setattr_text(f["recording"], "rate_hz", "100")
with h5py.File(copy("gaps-wrong-shape.mocarc"), "r+") as f:
    g = f["recording/gaps"][()].reshape(-1)
    del f["recording/gaps"]
    f["recording"].create_dataset("gaps", data=g)
with h5py.File(copy("attribute-changed.mocarc"), "r+") as f:
    setattr_text(f["metadata"], "title", "a title changed after packing")
data = open(good, "rb").read()
open(os.path.join(here, "truncated.mocarc"), "wb").write(data[: len(data) // 2])
with h5py.File(good, "r") as f:
    info = f["codec/payload"].id.get_chunk_info(0)
    off, n = info.byte_offset, info.size
b = bytearray(data)
b[off + n // 2] ^= 0x5A
open(os.path.join(here, "payload-flipped.mocarc"), "wb").write(bytes(b))
open(os.path.join(here, "empty.trc"), "w").close()
trc = open(os.path.join(root, "tests/golden/sources/synthetic.trc")).read()
open(os.path.join(here, "cut-mid-row.trc"), "w").write(trc[: len(trc) - 25])
c3d = bytearray(open(os.path.join(root, "samples/Eb015pi.c3d"), "rb").read())
struct.pack_into("<H", c3d, 8, 60000)  # header word 5: last frame, far beyond the data
open(os.path.join(here, "lying-frame-count.c3d"), "wb").write(bytes(c3d))
c3d = bytearray(open(os.path.join(root, "samples/Eb015pi.c3d"), "rb").read())
c3d[0] = 250  # header word 1: the first parameter block, far past the end of the file
open(os.path.join(here, "bad-parameter-pointer.c3d"), "wb").write(bytes(c3d))
open(os.path.join(here, "garbage.csv"), "wb").write(bytes((i * 7919 + 13) & 0xFF for i in range(5000)))
