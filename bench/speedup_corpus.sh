#!/bin/sh
# speedup_corpus.sh -- issue 13's corpus goal: every mesh of DIR (default ../shared/corpus)
# meshed with the default options, --threads 1 then --threads 2, one run at a time (run it
# on an otherwise idle machine). One row per mesh (tab-separated): mesh, same_bytes, wall
# seconds of each run, and the stage times of each report (solve, geometry, extrusion,
# write). Then the sums, the whole-run ratio and, per stage, the share of its time that ran
# in parallel by Amdahl's law on 2 threads: p = 2 (1 - t2 / t1).
#
#   sh bench/speedup_corpus.sh HEXBL [DIR]
#
# Writes only into a temporary folder. Needs POSIX sh, awk, cmp (gzip for .gz inputs).
HEXBL=${1:?usage: sh bench/speedup_corpus.sh HEXBL [DIR]}
DIR=${2:-../shared/corpus}
if [ ! -d "$DIR" ]; then
  echo "speedup: $DIR not found, skipped" >&2
  exit 0
fi
tmp=$(mktemp -d "${TMPDIR:-/tmp}/hexbl-speedup-XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
trap 'exit 130' INT TERM
# a stage's wall seconds from the report's "stages" object
stage() { awk -v k="\"$2\":" '/^  "stages": \{/ { in_s = 1; next } in_s && /^  \}/ { in_s = 0 }
  in_s && $1 == k { v = $2; sub(/,$/, "", v); print v; exit }' "$1"; }
stamp() { date +%s.%N; }
printf 'mesh\tsame_bytes\twall_1\twall_2\tsolve_1\tsolve_2\tgeometry_1\tgeometry_2\textrusion_1\textrusion_2\twrite_1\twrite_2\n'
for f in $(ls "$DIR" | LC_ALL=C sort); do
  case "$f" in
    *.msh.gz|*.obj.gz|*.off.gz|*.mesh.gz|*.vtk.gz)
      base=${f%.gz}; in="$tmp/in.${base##*.}"; gzip -dc "$DIR/$f" > "$in" || continue ;;
    *.msh|*.obj|*.off|*.mesh|*.vtk) in="$tmp/in.${f##*.}"; cp "$DIR/$f" "$in" ;;
    *) continue ;;
  esac
  row="$f"
  for t in 1 2; do
    rm -f "$tmp/o$t.msh" "$tmp/r$t.json"
    s=$(stamp)
    "$HEXBL" "$in" -o "$tmp/o$t.msh" --report "$tmp/r$t.json" --threads $t -q 2>/dev/null
    e=$(stamp)
    eval "w$t=\$(echo \"\$s \$e\" | awk '{printf \"%.3f\", \$2 - \$1}')"
  done
  if [ ! -s "$tmp/r1.json" ] || [ ! -s "$tmp/r2.json" ]; then
    echo "speedup: $f: refused or failed, not counted" >&2
    continue
  fi
  same=no
  cmp -s "$tmp/o1.msh" "$tmp/o2.msh" && same=yes
  row="$row	$same	$w1	$w2"
  for k in solve geometry extrusion_comparison write; do
    row="$row	$(stage "$tmp/r1.json" $k)	$(stage "$tmp/r2.json" $k)"
  done
  printf '%s\n' "$row"
done | tee "$tmp/rows"
awk -F'\t' '
  { n++; same += $2 == "yes"; for (i = 3; i <= 12; i++) if ($i != "null" && $i != "") s[i] += $i }
  END {
    printf "\nsummary over %d meshes, --threads 1 -> 2 (outputs the same bytes: %d of %d)\n", n, same, n
    split("whole run,solve,geometry,extrusion,write", name, ",")
    for (j = 1; j <= 5; j++) {
      a = 2 * j + 1; b = a + 1
      r = s[b] > 0 ? s[a] / s[b] : 0
      printf "  %-10s %9.1f s -> %9.1f s  %5.2fx  parallel share %5.1f%%\n", name[j], s[a], s[b],
             r, (r > 0 ? 200 * (1 - 1 / r) : 0)
    }
    rest1 = s[3] - s[5] - s[7] - s[9] - s[11]; rest2 = s[4] - s[6] - s[8] - s[10] - s[12]
    printf "  %-10s %9.1f s -> %9.1f s (read, surface, ideal, layer, validation, report)\n", "rest", rest1, rest2
  }' "$tmp/rows"
