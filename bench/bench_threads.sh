#!/bin/sh
# Threads (issue 13): the main job with --threads 1 and --threads 2 on the same mesh, side
# by side in one run: wall time of the geometry stage and of the untangling, and whether the
# layer files are identical (they must be unless a time budget cut the work: the column
# budget_hit says so). Meshes: tests/data/own_skijump.msh, and mambo_S24 and mambo_S9 from
# ../shared/corpus when it is there (their untangling rounds have many separate cavities).
B=${1:-build/bench}
tmp=$(mktemp -d "${TMPDIR:-/tmp}/hexbl-bthr-XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
val() { sed -n "s/^    \"$2\": \\([^,]*\\),\\{0,1\\}\$/\\1/p" "$1" | head -n 1; }
set -- tests/data/own_skijump.msh
for f in mambo_S24.msh mambo_S9.off; do
  [ -f "../shared/corpus/$f" ] && set -- "$@" "../shared/corpus/$f"
done
[ -d ../shared/corpus ] || echo "corpus: ../shared/corpus not found, only tests/data" >&2
printf 'mesh\thexes\tgeometry_1\tgeometry_2\tratio\tuntangling_1\tuntangling_2\tidentical\tbudget_hit\n'
for m in "$@"; do
  for t in 1 2; do
    "$B/hexbl" "$m" -o "$tmp/o$t.msh" --report "$tmp/r$t.json" --no-compare -q --threads $t ||
      echo "$m --threads $t: exit $?"
  done
  g1=$(val "$tmp/r1.json" time_geometry); g2=$(val "$tmp/r2.json" time_geometry)
  u1=$(val "$tmp/r1.json" time_untangling); u2=$(val "$tmp/r2.json" time_untangling)
  same=no; cmp -s "$tmp/o1.msh" "$tmp/o2.msh" && same=yes
  hit="$(val "$tmp/r1.json" geometry_budget_hit)/$(val "$tmp/r2.json" geometry_budget_hit)"
  printf '%s\t%s\t%.3f\t%.3f\t%.2f\t%.3f\t%.3f\t%s\t%s\n' "${m##*/}" "$(val "$tmp/r1.json" hexes)" \
    "$g1" "$g2" "$(echo "$g1 $g2" | awk '{print ($2 > 0 ? $1 / $2 : 0)}')" "$u1" "$u2" "$same" "$hit"
done
