#!/bin/sh
# Solver benchmark (issue 4): every ../shared/problems/*.hblp and bench/problems/*.hblp,
# table and prop1 propagation side by side, default budgets (30 s first, 3 s improve),
# with the authors' Gecode figures of ../shared/problems/README.md as gecode_ms /
# gecode_cost_3s. Times are wall-clock ms of the search (setup excluded, as in the
# reference); t_proof = the search completed within the improve budget. cons: table
# constraints (+ Prop. 1 guarded constraints for polygons the tables do not cover);
# cons_p1: Prop. 1 guarded constraints of the prop1 mode.
B=${1:-build/bench}
D=$(cd "$(dirname "$0")/.." && pwd)
S="$D/../shared/problems"
files=""
[ -d "$S" ] && files="$S/*.hblp"
[ -d "$D/bench/problems" ] && files="$files $D/bench/problems/*.hblp"
if [ -z "$files" ]; then echo "SKIP: ../shared/problems not found"; exit 0; fi
gecode() { # name -> first-solution ms and best cost in 3 s (README.md)
  case "$1" in
    s012_skijump_d1*) echo "0.25 8.4254" ;;  s036_pyramid_apex*) echo "1.2 12.2891" ;;
    s045_pyramid5_apex*) echo "1.75 13.6732" ;; s052_egg2x1*) echo "0.72 3.5005" ;;
    s096_egg2x2*) echo "2.0 8.2324" ;; s132_egg3x2*) echo "2.9 13.3280" ;;
    s207_egg3x2_r3*) echo "8.4 19.9939" ;; s384_egg5x5*) echo "31 67.7202" ;;
    *) echo "- -" ;;
  esac
}
# The machine is shared: each run is made 3 times and every time column keeps its
# minimum (the search itself is the same each time unless a time budget cuts it).
best3() {
  for i in 1 2 3; do "$B/bench_solve" "$1" "$2" || return 1; done | awk '
    { for (c = 5; c <= 7; c++) if (NR == 1 || ($c ~ /^[0-9.]+$/ && $c + 0 < m[c])) m[c] = $c
      if (NR == 1) row = $0 }
    END { n = split(row, f, " "); f[5] = m[5]; f[6] = m[6]; f[7] = m[7]
          s = f[1]; for (i = 2; i <= n; i++) s = s " " f[i]; print s }'
}
printf "%-34s %5s %5s %6s %7s | %-6s %9s %9s %12s %9s %10s %6s | %-6s %9s %9s %12s %9s %10s %6s | %9s %10s\n" \
  problem unk polys cons cons_p1 mode t_first t_last t_proof nodes cost rssMB mode t_first t_last t_proof nodes cost rssMB gecode_ms gecode_3s
tmp=$(mktemp "${TMPDIR:-/tmp}/hexbl-bench-XXXXXX") || exit 1
trap 'rm -f "$tmp"' EXIT
for f in $files; do
  [ -f "$f" ] || continue
  a=$(best3 "$f" table) || { echo "$f: table run failed"; continue; }
  b=$(best3 "$f" prop1) || { echo "$f: prop1 run failed"; continue; }
  g=$(gecode "$(basename "$f")")
  echo "$a | $b | $g" >>"$tmp"
  echo "$a" "$b" "$g" | awk '{ printf "%-34s %5s %5s %6s %7s | %-6s %9s %9s %12s %9s %10s %6s | %-6s %9s %9s %12s %9s %10s %6s | %9s %10s\n",
      $1, $2, $3, $4, $16, "table", $5, $6, $7, $8, $10, $11, "prop1", $17, $18, $19, $20, $22, $23, $25, $26 }'
done
awk -F' [|] ' '
  { split($1, a, " "); split($2, b, " "); split($3, g, " "); n++
    if (a[7] !~ /^not/) pa++; if (b[7] !~ /^not/) pb++
    if (a[11] > ma) ma = a[11]; if (b[11] > mb) mb = b[11]
    if (g[1] != "-") { ng++; r = g[1] / (a[5] > 0.001 ? a[5] : 0.001); if (minr == "" || r < minr) minr = r
      if (a[10] <= g[2] + 1e-4) beat++ } }
  END { printf "summary: %d problems; proved table %d, prop1 %d; peak RSS table %.1f MB, prop1 %.1f MB;\n", n, pa, pb, ma, mb
        if (ng) printf "         vs Gecode (%d problems): first solution at least %.0fx faster (table); cost <= Gecode 3 s cost on %d of %d\n", ng, minr, beat, ng }' "$tmp"
