#!/bin/sh
# Layer topology benchmark: a 1M-quad subdivided cube, hbl_layer_build and
# hbl_layer_validate timed apart, with the extrusion and with the solver's valences (on the
# cube: nstar, the exact optimum of Eq. 3). Each run is its own process (its own peak
# RSS); 3 runs per mode, the run with the best build CPU time repeated as 'best'.
B=${1:-build/bench}
N=${HBL_BENCH_QUADS:-1000000}
for mode in extrude solve; do
  for i in 1 2 3; do "$B/bench_layer" $mode "$N" || echo "bench_layer $mode failed"; done |
  awk -v mode=$mode '
    { print }
    { for (i = 2; i <= NF; i++) { split($i, kv, "="); v[kv[1]] = kv[2] }
      if (best == "" || v["build_cpu_s"] < best) { best = v["build_cpu_s"]; line = $0 } }
    END { if (best != "") print "best " line }'
done
# The corpus meshes over 40000 faces (left out of make check): extrusion + validator via
# the command, extrusion and solver valences, output written as MSH 4.1. Skipped when ../shared/corpus is absent.
C=../shared/corpus
if [ -f "$C/index.tsv" ]; then
  tmp=$(mktemp -d "${TMPDIR:-/tmp}/hexbl-bench-XXXXXX") || exit 1
  trap 'rm -rf "$tmp"' EXIT
  awk -F'\t' 'NR > 1 && $2 ~ /^msh4.1/ && $5 + $6 > 40000 { print $1 }' "$C/index.tsv" |
  while read -r f; do
    case "$f" in
      *.gz) gzip -dc "$C/$f" > "$tmp/in.msh" ;;
      *) cp "$C/$f" "$tmp/in.msh" ;;
    esac
    for v in extrude solve; do
      printf '%s %s: ' "$f" "$v"
      "$B/hexbl" layer "$tmp/in.msh" -o "$tmp/out.msh" --valences $v --check 2>"$tmp/err" | tail -n 1
      grep '^valences:' "$tmp/err"
    done
  done
else
  echo "corpus: ../shared/corpus not found, big-mesh runs skipped"
fi
# HBL_BENCH_CORPUS_SOLVE=1: also every other MSH 4.1 corpus mesh with the solver's valences
# and the validator (about 8 minutes on 2 shared cores; each line ends with rc=).
if [ "${HBL_BENCH_CORPUS_SOLVE:-0}" = 1 ] && [ -f "$C/index.tsv" ]; then
  tmp2=$(mktemp -d "${TMPDIR:-/tmp}/hexbl-bench-XXXXXX") || exit 1
  awk -F'\t' 'NR > 1 && $2 ~ /^msh4.1/ && $5 + $6 <= 40000 { print $1 }' "$C/index.tsv" |
  while read -r f; do
    case "$f" in *.gz) gzip -dc "$C/$f" > "$tmp2/in.msh" ;; *) cp "$C/$f" "$tmp2/in.msh" ;; esac
    out=$("$B/hexbl" layer "$tmp2/in.msh" -o "$tmp2/out.msh" --valences solve --check 2>"$tmp2/err")
    echo "$f rc=$? $out $(grep -E '^(valences|error)' "$tmp2/err" | tr '\n' ' ')"
  done
  rm -rf "$tmp2"
fi
