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
  function best(name, cur,   i, kv) { for (i = 2; i <= NF; i++) { split($i, kv, "="); if (kv[1] == name && (cur == "" || kv[2] + 0 < cur + 0)) cur = kv[2] } return cur }
  /^bare/ { bt = best("seconds", bt); bc = best("cpu", bc); print }
  /^full/ { ft = best("seconds", ft); fc = best("cpu", fc); print }
  END { if (bt > 0) printf("summary: best full %.3f s (cpu %.3f) vs best bare pass %.3f s (cpu %.3f): ratio %.2f wall, %.2f cpu (goal <= 2)\n", ft, fc, bt, bc, ft / bt, fc / bc) }'
