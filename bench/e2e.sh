#!/usr/bin/env bash
# End-to-end timing of the CLI: `mocarc pack` then `mocarc unpack` (to .c3d) of each recording, one process
# per file as a user runs them, wall clock summed over the files. Prints MB of float32 coordinates, seconds
# and MB/s for each phase. The issue's goal: ~25 MB in ten files packed in <= 1 s and unpacked in <= 0.5 s.
#
# Usage: bench/e2e.sh [--bound MM] [--mocarc PATH] [--large] [FILE...]
#        (default: the ten largest dance and movement recordings of ../shared/data, 12.8 MB; --large: the five
#        largest dance recordings, 1.8-2.5 MB each, twice: ten files of 21.9 MB, near the issue's 25 MB in ten)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
M="$root/build/bin/mocarc"; bound=0.5; large=0
while [ $# -gt 0 ]; do
  case "$1" in
    --bound) bound="$2"; shift 2;;
    --mocarc) M="$2"; shift 2;;
    --large) large=1; shift;;
    *) break;;
  esac
done
data="$root/../shared/data"
if [ $# -eq 0 ] && [ "$large" = 1 ]; then
  five=("$data"/choreonet/14.c3d "$data"/choreonet/15.c3d "$data"/choreonet/ll_lb_06_2.c3d \
        "$data"/mocaprecovery/85_12.c3d "$data"/mocaprecovery/03_rolling.c3d)
  set -- "${five[@]}" "${five[@]}"
elif [ $# -eq 0 ]; then
  set -- "$data"/choreonet/14.c3d "$data"/choreonet/15.c3d "$data"/choreonet/ll_lb_06_2.c3d \
         "$data"/choreonet/mm_hez_03_1.c3d "$data"/choreonet/mm_tg_03_1.c3d "$data"/mocaprecovery/85_02.c3d \
         "$data"/mocaprecovery/85_12.c3d "$data"/mocaprecovery/03_rolling.c3d "$data"/c3dorg/Dance1.c3d \
         "$data"/kineticstoolkit/kinematics_tennis_serve.c3d
fi
tmp="$(mktemp -d)"; trap 'rm -rf "$tmp"' EXIT
# Wall clock from bash's $EPOCHREALTIME (no process of its own, unlike date), CPU seconds (user + system) of the
# children from the `times` builtin: on a shared machine the wall clock measures the other jobs too.
calc() { awk "BEGIN { printf \"%.9f\", $1 }"; }
# (`times` runs in this shell: in a $(...) subshell it would count that subshell's children only)
child_cpu() {  # sets $cpu
  times > "$tmp/times"
  cpu=$(tail -1 "$tmp/times" | awk '{ gsub(/s/, ""); split($1, u, "m"); split($2, y, "m"); printf "%.6f", u[1] * 60 + u[2] + y[1] * 60 + y[2] }')
}
pack_s=0; unpack_s=0; bytes=0; arch=0; i=0; pack_cpu=0; unpack_cpu=0
for f in "$@"; do
  i=$((i + 1))
  # (the clock is read straight from the variable: a $(...) would fork inside the timed interval)
  child_cpu; c0=$cpu; t0=$EPOCHREALTIME
  "$M" pack "$f" -o "$tmp/$i.mocarc" --max-error "$bound" --json > "$tmp/$i.json"
  t1=$EPOCHREALTIME; child_cpu; c1=$cpu; t1b=$EPOCHREALTIME
  "$M" unpack "$tmp/$i.mocarc" -o "$tmp/$i.c3d" > /dev/null
  t2=$EPOCHREALTIME; child_cpu; c2=$cpu
  pack_cpu=$(calc "$pack_cpu + $c1 - $c0"); unpack_cpu=$(calc "$unpack_cpu + $c2 - $c1")
  read -r fb ab < <(/usr/bin/python3 -c "import json,sys; s=json.load(open(sys.argv[1]))['sizes']; print(s['float32_bytes'], s['archive_bytes'])" "$tmp/$i.json" 2>/dev/null \
                    || sed -n 's/.*"float32_bytes": \([0-9]*\).*/\1 0/p' "$tmp/$i.json")
  bytes=$((bytes + fb)); arch=$((arch + ab))
  pack_s=$(calc "$pack_s + $t1 - $t0"); unpack_s=$(calc "$unpack_s + $t2 - $t1b")
  printf '%-40s %8.3f MB  pack %6.3f s  unpack %6.3f s\n' "$(basename "$f")" "$(calc "$fb / 1e6")" \
    "$(calc "$t1 - $t0")" "$(calc "$t2 - $t1b")"
done
mb=$(calc "$bytes / 1e6")
printf 'total: %d files, %.3f MB float32 coordinates, archives %.3f MB, bound %s mm\n' "$i" "$mb" "$(calc "$arch / 1e6")" "$bound"
printf 'pack   %.3f s  (%.1f MB/s; 25 MB would take %.2f s)\n' "$pack_s" "$(calc "$mb / $pack_s")" "$(calc "25 * $pack_s / $mb")"
printf 'unpack %.3f s  (%.1f MB/s; 25 MB would take %.2f s)\n' "$unpack_s" "$(calc "$mb / $unpack_s")" "$(calc "25 * $unpack_s / $mb")"
printf 'CPU (user+sys): pack %.2f s, unpack %.2f s; load average now %s\n' "$pack_cpu" "$unpack_cpu" "$(cut -d' ' -f1-3 /proc/loadavg)"
