#!/bin/sh
# bench_untangle.sh -- hbl_untangle on the tangled grids of ../shared/untangle/, one core,
# side by side with the best anchor of ../shared/untangle/README.md (its table, copied
# below as the reference). Reports; never fails on timing.
# Usage: sh bench/bench_untangle.sh BUILD_BENCH_DIR   (make bench passes build/bench)
B=${1:-build/bench}
SHARED=${HBL_SHARED:-../shared}
DIR="$SHARED/untangle"
if [ ! -x "$B/bench_untangle" ]; then
  echo "SKIP bench_untangle: $B/bench_untangle not built"
  exit 0
fi

# The twisted grid built in memory for any n (bench_untangle twist:N; twist:22 is the
# shared hex_n22_twist120 file to within 2 ulp): the cost should grow like the size.
# Anchor: the best public implementation on the 97k grid (n = 46, README.md of
# ../shared/untangle); goals of issue 11: n = 46 in <= 6 s, n = 100 in <= 90 s, under 1 KB
# per hex, min SJ within 0.01 of 0.56. n = 100 (1M hexes, ~1 GB) only with HBL_BENCH_LONG=1.
twist_table() {
sizes="22 34 46 64"
[ -n "${HBL_BENCH_LONG:-}" ] && sizes="$sizes 100"
printf '%-18s %6s %6s %7s %7s %5s %6s %6s %6s %7s %7s | %7s %7s | %6s\n' \
  case hexes inv0 wall_s cpu_s outer inner evals inv1 minSJ peakMB anc_s goal_s B/hex
for n in $sizes; do
  line=$(taskset -c 0 "$B/bench_untangle" "twist:$n" "twist_n$n" 2>/dev/null ||
         "$B/bench_untangle" "twist:$n" "twist_n$n")
  hexes=$(echo "$line" | awk '{print $2}')
  mb=$(echo "$line" | awk '{print $11}')
  bph=$(awk -v m="$mb" -v h="$hexes" 'BEGIN { if (h > 0) printf "%.0f", m * 1048576 / h; else print "-" }')
  case $n in 46) anc=29.3 goal=6 ;; 100) anc=- goal=90 ;; *) anc=- goal=- ;; esac
  printf '%s | %7s %7s | %6s\n' "$line" "$anc" "$goal" "$bph"
done
}
echo "# twisted grids, defaults"
twist_table

if [ ! -d "$DIR" ]; then
  echo "SKIP bench_untangle: $DIR not found"
  exit 0
fi
T=$(mktemp -d "${TMPDIR:-/tmp}/hexbl-bench-XXXXXX") || exit 1
trap 'rm -rf "$T"' EXIT

# case, best anchor: seconds, min SJ after, peak MB (README.md of ../shared/untangle)
anchors="hex_n10_perturb 0.20 1.000 8
hex_n10_twist120 0.29 0.560 8
hex_n22_perturb 1.22 1.000 47
hex_n22_collapse 3.01 1.000 47
hex_n22_twist120 2.41 0.560 47"

run_table() { # extra options for the driver, e.g. --harmonic 0
printf '%-18s %6s %6s %7s %7s %5s %6s %6s %6s %7s %7s | %7s %7s %6s | %6s %6s\n' \
  case hexes inv0 wall_s cpu_s outer inner evals inv1 minSJ peakMB \
  anc_s anc_SJ anc_MB speedup mem%
echo "$anchors" | while read -r c at asj amb; do
  f="$DIR/${c}_init.mesh.gz"
  [ -f "$f" ] || { echo "$c: missing"; continue; }
  gzip -dc "$f" >"$T/$c.mesh" || continue
  line=$(taskset -c 0 "$B/bench_untangle" "$T/$c.mesh" "$c" "$@" 2>/dev/null ||
         "$B/bench_untangle" "$T/$c.mesh" "$c" "$@")
  rm -f "$T/$c.mesh"
  # speed-up against the anchor on CPU time (the machine is shared: wall time is noisy)
  cpu=$(echo "$line" | awk '{print $5}')
  mb=$(echo "$line" | awk '{print $11}')
  su=$(awk -v a="$at" -v b="$cpu" 'BEGIN { if (b > 0) printf "%.1fx", a / b; else print "-" }')
  mp=$(awk -v a="$amb" -v b="$mb" 'BEGIN { printf "%.0f%%", 100 * b / a }')
  printf '%s | %7s %7s %6s | %6s %6s\n' "$line" "$at" "$asj" "$amb" "$su" "$mp"
done
}


echo "# defaults (harmonic start on: on these structured grids the Laplace solution is the"
echo "# rest grid for perturb and collapse, so those rows measure mostly the CG start)"
run_table
echo "# the optimiser alone (--harmonic 0): L-BFGS on the regularised energy from the input"
run_table --harmonic 0
echo "# the optimiser alone without its preconditioner (--harmonic 0 --precond 0: the scaled"
echo "# identity as initial inverse Hessian, as before the preconditioner)"
run_table --harmonic 0 --precond 0
