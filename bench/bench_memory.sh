#!/bin/sh
# Peak memory of the main job (issue 15 item 5, goal <= 400 bytes per output hex): the
# 200k-quad sphere (bench/gen_sphere.sh 183: 803,736 hexes) and the corpus's
# big_mambo_M8_200k (skipped without ../shared/corpus). One row per mesh: hexes, the
# report's peak_rss_bytes (VmHWM), /usr/bin/time's maximum resident set when it is there,
# bytes per hex beside the goal, then the peak when each stage ended (MB, in the order they
# run: the extrusion comparison before the layer) and seconds.
B=${1:-build/bench}
tmp=$(mktemp -d "${TMPDIR:-/tmp}/hexbl-bench-XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
val() { sed -n "s/^    \"$2\": \\([^,]*\\),\\{0,1\\}\$/\\1/p" "$1" | head -n 1; }
mem() { sed -n "/^  \"peak_rss_after\": {/,/^  }/s/^    \"$2\": \\([0-9]*\\),\\{0,1\\}\$/\\1/p" "$1"; }
TIMEV=""
[ -x /usr/bin/time ] && /usr/bin/time -v true >/dev/null 2>&1 && TIMEV="/usr/bin/time -v"
set --
sh bench/gen_sphere.sh 183 >"$tmp/sphere_200k.obj" && set -- "$tmp/sphere_200k.obj"
c=../shared/corpus/big_mambo_M8_200k.msh.gz
if [ -f "$c" ]; then gzip -dc "$c" >"$tmp/big_mambo_M8_200k.msh" && set -- "$@" "$tmp/big_mambo_M8_200k.msh"
else echo "corpus: $c not found, the sphere only" >&2; fi
printf 'mesh\thexes\tpeak_rss_MB\ttime_maxrss_MB\tbytes_per_hex\tgoal\tread\tsurface\textrusion\tlayer\tvalidate\tgeometry\twrite\tseconds\n'
for m in "$@"; do
  $TIMEV "$B/hexbl" "$m" -o "$tmp/out.msh" --report "$tmp/r.json" -q 2>"$tmp/time" ||
    { echo "$m: exit $?"; continue; }
  h=$(val "$tmp/r.json" hexes); p=$(val "$tmp/r.json" peak_rss_bytes)
  t=$(sed -n 's/.*Maximum resident set size (kbytes): \([0-9]*\).*/\1/p' "$tmp/time")
  printf '%s\t%s\t%s\t%s\t%s\t400' "$(basename "$m")" "$h" \
    "$(awk -v p="${p:-0}" 'BEGIN { printf "%.1f", p / 1048576 }')" \
    "$(awk -v t="${t:-0}" 'BEGIN { printf "%.1f", t / 1024 }')" \
    "$(awk -v p="${p:-0}" -v h="${h:-1}" 'BEGIN { printf "%.0f", p / h }')"
  for s in read surface extrusion_comparison layer validate geometry write; do
    printf '\t%s' "$(awk -v x="$(mem "$tmp/r.json" $s)" 'BEGIN { printf "%.0f", x / 1048576 }')"
  done
  printf '\t%s\n' "$(sed -n '/^  "stages": {/,/^  }/s/^    "total": \([^,]*\),$/\1/p' "$tmp/r.json")"
done
