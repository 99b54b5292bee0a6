#!/bin/sh
# Layer topology benchmark: a 1M-quad subdivided cube, hbl_layer_build and
# hbl_layer_validate timed apart, with the extrusion and with n_e = nstar (the cube's exact
# optimum of Eq. 3, i.e. the solver's solution). Each run is its own process (its own peak
# RSS); 3 runs per mode, the run with the best build CPU time repeated as 'best'.
B=${1:-build/bench}
N=${HBL_BENCH_QUADS:-1000000}
for mode in extrude ideal; do
  for i in 1 2 3; do "$B/bench_layer" $mode "$N" || echo "bench_layer $mode failed"; done |
  awk -v mode=$mode '
    { print }
    { for (i = 2; i <= NF; i++) { split($i, kv, "="); v[kv[1]] = kv[2] }
      if (best == "" || v["build_cpu_s"] < best) { best = v["build_cpu_s"]; line = $0 } }
    END { if (best != "") print "best " line }'
done
