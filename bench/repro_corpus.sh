#!/bin/sh
# repro_corpus.sh -- the same answer every time, on a whole corpus (issue 13): every mesh of
# DIR (default ../shared/corpus) is meshed twice AT THE SAME TIME with the default budgets,
# once with --threads 1 and once with --threads 4 (more threads than this machine's cores),
# so that each run has a CPU-heavy job beside it; the two output files must be the same
# bytes and the two reports the same apart from times, CPU times and memory. One row per
# mesh (tab-separated, on stdout): mesh, same_bytes, same_report, reproducible (the report's
# own verdict: no wall clock decided anything), inverted, overlaps, outside nodes, min
# SICN, Eq. 4 energy, geometry work spent / budget, wall seconds of each run, and hexcheck
# --require-positive on the first output when HBL_CORPUS_HEXCHECK names it. Then a summary.
#
#   sh bench/repro_corpus.sh HEXBL [DIR]
#
# Writes only into a temporary folder. Needs POSIX sh, awk, cmp (gzip for .gz inputs).
HEXBL=${1:?usage: sh bench/repro_corpus.sh HEXBL [DIR]}
DIR=${2:-../shared/corpus}
if [ ! -d "$DIR" ]; then
  echo "repro: $DIR not found, skipped" >&2
  exit 0
fi
tmp=$(mktemp -d "${TMPDIR:-/tmp}/hexbl-repro-XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
trap 'exit 130' INT TERM
key() { sed -n "s/^[[:space:]]*\"$2\":[[:space:]]*\\([^,]*\\),\\{0,1\\}[[:space:]]*\$/\\1/p" "$1" | head -n 1 | tr -d '"'; }
stable() {
  awk '/^  "(stages|peak_rss_after)": \{/ { skip = 1; next }
       skip && /^  \}/ { skip = 0; next }
       skip { next }
       /"[a-z_]*(time|cpu|rss)[a-z_0-9]*":/ { next }
       { print }' "$1"
}
now() { awk 'BEGIN { srand(); print srand() }'; }
printf 'mesh\tsame_bytes\tsame_report\treproducible\tinverted\toverlaps\toutside\tmin_sicn\tenergy\twork\twork_budget\ts_threads1\ts_threads4\thexcheck\n'
for f in $(ls "$DIR" | LC_ALL=C sort); do
  case "$f" in
    *.msh.gz|*.obj.gz|*.off.gz|*.mesh.gz|*.vtk.gz)
      base=${f%.gz}; in="$tmp/in.${base##*.}"; gzip -dc "$DIR/$f" > "$in" || continue ;;
    *.msh|*.obj|*.off|*.mesh|*.vtk) in="$tmp/in.${f##*.}"; cp "$DIR/$f" "$in" ;;
    *) continue ;;
  esac
  rm -f "$tmp"/a.* "$tmp"/b.*
  t0=$(date +%s)
  ( "$HEXBL" "$in" -o "$tmp/a.msh" --report "$tmp/a.json" --threads 1 -q 2>"$tmp/a.err"; date +%s > "$tmp/a.t" ) &
  pa=$!
  ( "$HEXBL" "$in" -o "$tmp/b.msh" --report "$tmp/b.json" --threads 4 -q 2>"$tmp/b.err"; date +%s > "$tmp/b.t" ) &
  pb=$!
  wait "$pa" "$pb"
  if [ ! -s "$tmp/a.json" ] || [ ! -s "$tmp/b.json" ]; then
    printf '%s\tfailed\t-\t-\t-\t-\t-\t-\t-\t-\t-\t-\t-\t-\n' "$f"
    echo "repro: $f: a run failed: $(head -c 200 "$tmp/a.err") $(head -c 200 "$tmp/b.err")" >&2
    continue
  fi
  sb=no; cmp -s "$tmp/a.msh" "$tmp/b.msh" && sb=yes
  stable "$tmp/a.json" > "$tmp/a.s"; stable "$tmp/b.json" > "$tmp/b.s"
  sr=no; cmp -s "$tmp/a.s" "$tmp/b.s" && sr=yes
  hc=-
  if [ -n "${HBL_CORPUS_HEXCHECK:-}" ]; then
    if $HBL_CORPUS_HEXCHECK "$in" "$tmp/a.msh" --require-positive > "$tmp/hc" 2>&1; then hc=PASS; else hc=FAIL; fi
  fi
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$f" "$sb" "$sr" \
    "$(key "$tmp/a.json" reproducible)" "$(key "$tmp/a.json" inverted)" \
    "$(key "$tmp/a.json" overlaps)" "$(key "$tmp/a.json" outside_nodes)" \
    "$(key "$tmp/a.json" min_sicn)" "$(key "$tmp/a.json" energy)" "$(key "$tmp/a.json" work)" \
    "$(key "$tmp/a.json" work_budget)" "$(( $(cat "$tmp/a.t") - t0 ))" \
    "$(( $(cat "$tmp/b.t") - t0 ))" "$hc"
  echo "repro: $f done" >&2
done > "$tmp/rows"
cat "$tmp/rows"
awk -F'\t' '$2 != "failed" { n++; sb += $2 == "yes"; sr += $3 == "yes"; rp += $4 == "true";
              if ($2 != "yes") bad = bad " " $1 }
            $2 == "failed" { nf++ }
            END { printf "\nsummary over %d meshes (%d failed to run)\n", n, nf;
                  printf "  same bytes (threads 1 vs 4, side by side)   %d/%d%s\n", sb, n, bad ? " (differ:" bad ")" : "";
                  printf "  same report (times and memory aside)        %d/%d\n", sr, n;
                  printf "  reported reproducible                       %d/%d\n", rp, n }' "$tmp/rows"
