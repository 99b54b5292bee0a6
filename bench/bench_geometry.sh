#!/bin/sh
# Layer geometry benchmark (issue 6): every MSH 4.1 corpus mesh up to HBL_BENCH_GEOM_FACES
# faces (default 40000; the bigger ones take minutes each on the shared machine) through
# the valences (extrusion and solver), the topology and hbl_layer_geometry; one line per
# mesh and mode from bench_geometry (CPU seconds per 10k hexes among them), then per mode
# the median and the largest CPU seconds per 10k hexes next to the paper's geometry stage
# (median 1.4 s, at most 26 s per 10k hexes; goal here: median <= 0.2 s; a mesh over
# HBL_BENCH_TIMEOUT seconds, default 120, counts as slower than all), and how many
# meshes ended with inverted hexes or overlaps. Skipped when ../shared/corpus is absent.
B=${1:-build/bench}
C=../shared/corpus
MAXF=${HBL_BENCH_GEOM_FACES:-40000}
if [ ! -f "$C/index.tsv" ]; then
  echo "corpus: ../shared/corpus not found, geometry benchmark skipped"
  exit 0
fi
tmp=$(mktemp -d "${TMPDIR:-/tmp}/hexbl-bench-geom-XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
awk -F'\t' -v m="$MAXF" 'NR > 1 && $2 ~ /^msh4.1/ && $5 + $6 <= m { print $1 }' "$C/index.tsv" \
  > "$tmp/list"
for mode in extrude solve; do
  : > "$tmp/rows"
  while read -r f; do
    case "$f" in
      *.gz) gzip -dc "$C/$f" > "$tmp/in.msh" ;;
      *) cp "$C/$f" "$tmp/in.msh" ;;
    esac
    line=$(timeout "${HBL_BENCH_TIMEOUT:-120}" "$B/bench_geometry" "$tmp/in.msh" $mode 2>/dev/null)
    [ -n "$line" ] || line="error=timeout-or-crash"
    echo "$f $line"
    echo "$f $line" >> "$tmp/rows"
  done < "$tmp/list"
  awk -v mode=$mode '
    { for (i = 2; i <= NF; i++) { split($i, kv, "="); v[kv[1]] = kv[2] }
      # a timeout or failure counts as slower than every finished mesh
      if (v["cpu_s_per_10k"] == "") { failed++; t[n++] = 1e30; delete v; next }
      t[n++] = v["cpu_s_per_10k"] + 0
      if (v["inverted"] + 0 > 0) inv++
      if (v["overlaps"] + 0 > 0) ovl++
      delete v }
    END {
      for (i = 0; i < n; i++) for (j = i + 1; j < n; j++) if (t[j] < t[i]) { x = t[i]; t[i] = t[j]; t[j] = x }
      med = n ? (n % 2 ? t[(n - 1) / 2] : 0.5 * (t[n / 2 - 1] + t[n / 2])) : 0
      mx = n ? t[n - 1] : 0
      smed = (med >= 1e29) ? "timeout" : sprintf("%.3f", med)
      smx = (mx >= 1e29) ? "timeout" : sprintf("%.3f", mx)
      printf "summary mode=%s meshes=%d failed_or_timeout=%d cpu_s_per_10k_median=%s max=%s " \
             "(paper: median 1.4, max 26; goal median <= 0.2) with_inverted=%d with_overlaps=%d\n",
             mode, n, failed + 0, smed, smx, inv + 0, ovl + 0 }' "$tmp/rows"
done
