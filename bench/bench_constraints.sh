#!/bin/sh
# Curve-constraint benchmark (issue 7): curve extraction and the valence solve with and
# without constraints (bench_constraints.c) on tagged cubes of 2400 and 60000 quads, and
# on ../shared/corpus/mambo_M8 with faces tagged by dominant normal direction (skipped if
# ../shared is absent). CPU ms; node budgets, so the searches are reproducible.
B=${1:-build/bench}
D=$(cd "$(dirname "$0")/.." && pwd)
for s in 20 100; do "$B/bench_constraints" cube $s; done
M="$D/../shared/corpus/mambo_M8.msh.gz"
if [ -f "$M" ]; then
  tmp=$(mktemp -d "${TMPDIR:-/tmp}/hexbl-bench-XXXXXX") || exit 1
  trap 'rm -rf "$tmp"' EXIT
  gzip -dc "$M" >"$tmp/mambo_M8.msh" && "$B/bench_constraints" "$tmp/mambo_M8.msh"
else
  echo "SKIP: ../shared/corpus/mambo_M8.msh.gz not found"
fi
