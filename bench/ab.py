#!/usr/bin/python3
"""Before/after timing on a machine whose speed drifts: runs two (or more) binaries alternately, several rounds,
and prints the median of each. On this project's VM the same run varies by 10-30 % over minutes, so a "before"
measured now and an "after" measured later compare the VM, not the change.

  bench/ab.py wall ROUNDS PER BIN_A BIN_B ... -- ARGS...
      wall-clock milliseconds of `BIN ARGS...` (e.g. two builds of mocarc: pack FILE -o OUT --force), and the
      median CPU milliseconds (user + system) of the same runs
  bench/ab.py bench ROUNDS BIN_A BIN_B ... -- ARGS...
      mocarc_bench: the last mocarc-dct row's encode and decode MB/s, i.e. the total over the recordings (e.g.
      --bounds 0.5 --methods mocarc-dct --repeat 3; with --only 14.c3d, that recording's)
"""
import resource
import statistics
import subprocess
import sys
import time


def usage():
    sys.stderr.write(__doc__)
    sys.exit(2)


def main(argv):
    if len(argv) < 2 or "--" not in argv:
        usage()
    mode, cut = argv[1], argv.index("--")
    args = argv[cut + 1:]
    if mode == "wall":
        rounds, per, bins = int(argv[2]), int(argv[3]), argv[4:cut]
    elif mode == "bench":
        rounds, per, bins = int(argv[2]), 1, argv[3:cut]
    else:
        usage()
    if len(bins) < 2:
        usage()
    samples = {b: [] for b in bins}
    cpu = {b: [] for b in bins}  # user + system milliseconds of each wall run
    for _ in range(rounds):
        for b in bins:
            for _ in range(per):
                if mode == "wall":
                    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
                    t = time.perf_counter()
                    subprocess.run([b] + args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
                    samples[b].append((time.perf_counter() - t) * 1e3)
                    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                    cpu[b].append((r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime) * 1e3)
                    continue
                out = subprocess.run([b] + args, capture_output=True, text=True, check=False).stdout
                # the last row: the total over the recordings (the only row with --only)
                row = next((l for l in reversed(out.splitlines()) if l.startswith("| mocarc-dct")), None)
                if row is None:
                    sys.exit(f"{b}: no mocarc-dct row in its output")
                f = [x.strip() for x in row.strip("|").split("|")]
                samples[b].append((float(f[5]), float(f[6])))
    for b in bins:
        v = samples[b]
        if mode == "wall":
            v.sort()
            print(f"{b}: median {statistics.median(v):.2f} ms, p25 {v[len(v) // 4]:.2f}, min {v[0]:.2f}, n={len(v)}; "
                  f"CPU median {statistics.median(cpu[b]):.1f} ms")
        else:
            enc, dec = [e for e, _ in v], [d for _, d in v]
            print(f"{b}: encode median {statistics.median(enc):.1f} MB/s {enc}, "
                  f"decode median {statistics.median(dec):.1f} MB/s {dec}")


if __name__ == "__main__":
    main(sys.argv)
