#!/bin/sh
# The main job on cones whose apex has valence N (tests/gen_cone.sh; issue 15 item 6, goal
# <= 1 s at N = 2000): one row per cone with the report's stage times (seconds), the
# geometry stage split into placement, untangling and overlap checks, and what is left
# (inverted hexes, overlapping pairs). extrusion: the comparison run (--extrude), part of total.
B=${1:-build/bench}
tmp=$(mktemp -d "${TMPDIR:-/tmp}/hexbl-bench-XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
val() { sed -n "s/^    \"$2\": \\([^,]*\\),\\{0,1\\}\$/\\1/p" "$1" | head -n 1; }
stage() { sed -n "/^  \"stages\": {/,/^  }/s/^    \"$2\": \\([^,]*\\),\\{0,1\\}\$/\\1/p" "$1"; }
printf 'cone\thexes\tread\tsurface\tsolve\tlayer\tvalidate\tgeometry\tplace\tuntangle\toverlaps\textrusion\twrite\ttotal\tinverted\toverlaps\n'
for c in "500 poly" "2000 poly" "2000 tri"; do
  set -- $c
  sh tests/gen_cone.sh "$1" "$2" >"$tmp/cone.obj"
  "$B/hexbl" "$tmp/cone.obj" -o "$tmp/out.msh" --report "$tmp/r.json" -q || { echo "$c: exit $?"; continue; }
  printf '%s_%s\t%s' "$2" "$1" "$(val "$tmp/r.json" hexes)"
  for s in read surface solve layer validate geometry; do
    printf '\t%.3f' "$(stage "$tmp/r.json" $s | sed 's/null/0/')"
  done
  for k in time_placement time_untangling time_overlap_checks; do printf '\t%.3f' "$(val "$tmp/r.json" $k)"; done
  for s in extrusion_comparison write total; do printf '\t%.3f' "$(stage "$tmp/r.json" $s | sed 's/null/0/')"; done
  printf '\t%s\t%s\n' "$(val "$tmp/r.json" inverted)" "$(val "$tmp/r.json" overlaps)"
done
