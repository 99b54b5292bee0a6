#!/bin/sh
# Reader benchmark: 1M-quad MSH 4.1 ASCII torus; hexbl's read + validate + ideal valences
# against a bare strtod/strtol pass over the same file, side by side, 3 runs each (min).
B=${1:-build/bench}
N=${HBL_BENCH_QUADS:-1000000}
tmp=$(mktemp -d "${TMPDIR:-/tmp}/hexbl-bench-XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
"$B/bench_read" gen "$tmp/torus.msh" "$N" || { echo "generation failed"; exit 1; }
echo "file: $(du -m "$tmp/torus.msh" | cut -f1) MB, about $N quads"
for i in 1 2 3; do "$B/bench_read" bare "$tmp/torus.msh"; "$B/bench_read" full "$tmp/torus.msh"; done |
awk '
  /^bare/ { for (i = 2; i <= NF; i++) { split($i, kv, "="); if (kv[1] == "seconds" && (bt == "" || kv[2] < bt)) bt = kv[2] } print }
  /^full/ { for (i = 2; i <= NF; i++) { split($i, kv, "="); if (kv[1] == "seconds" && (ft == "" || kv[2] < ft)) ft = kv[2] } print }
  END { if (bt > 0) printf("summary: best full %.3f s vs best bare pass %.3f s: ratio %.2f (goal <= 2)\n", ft, bt, ft / bt) }'
