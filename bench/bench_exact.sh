#!/bin/sh
# Exact method (exact.c, issue 14) against the branch and bound, side by side in one run.
# 1. every ../shared/problems/*.hblp and bench/problems/*.hblp: `hexbl solve --method bb`
#    (the branch and bound, default budgets 30 s / 3 s) and `--method exact`; t_ms is the
#    solver's own total (setup excluded for bb, everything for exact), so for a proved row
#    it is the time to the proof; rss = peak RSS of the process (MB, /usr/bin/time).
# 2. corpus models (../shared/corpus; EXACT_MODELS="a.msh b.msh" to choose): the pipeline's
#    valences (`hexbl valences`) with --no-exact (branch and bound + LNS, as before) and
#    with the exact method: sub-problems, proved, energy, time; then every sub-problem of
#    the model dumped (--dump-subproblems) and solved with --method bb and --method exact.
B=${1:-build/bench}
D=$(cd "$(dirname "$0")/.." && pwd)
S="$D/../shared"
H="$B/hexbl"
[ -x "$H" ] || { echo "SKIP: $H not built"; exit 0; }
tmp=$(mktemp -d "${TMPDIR:-/tmp}/hexbl-bexact-XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
TIME=""; [ -x /usr/bin/time ] && TIME="/usr/bin/time -f %M -o $tmp/rss"
field() { echo "$2" | tr ' ' '\n' | sed -n "s/^$1=//p"; }
# one solve: prints "proved t_ms cost bound rssMB"
run() {
  line=$($TIME "$H" solve "$1" --method "$2" 2>/dev/null) || { echo "- - - - -"; return; }
  rss=-; [ -n "$TIME" ] && rss=$(awk '{ printf "%.1f", $1 / 1024 }' "$tmp/rss")
  c=$(field cost "$line"); [ "$(field found "$line")" = 1 ] || c=none
  echo "$(field proved "$line") $(field t_total_ms "$line") $c $(field bound "$line") $rss $(field stopped "$line")"
}
# a mesh as the readers take it: x.msh.gz unpacked into $tmp as x.msh
unpacked() {
  [ -f "$1" ] || return 1
  case "$1" in
    *.gz) b=$(basename "$1" .gz); gzip -dc "$1" >"$tmp/$b" || return 1; echo "$tmp/$b" ;;
    *) echo "$1" ;;
  esac
}
files=""
[ -d "$S/problems" ] && files="$S/problems/*.hblp"
[ -d "$D/bench/problems" ] && files="$files $D/bench/problems/*.hblp"
printf "%-44s %5s | %-3s %9s %11s %11s %6s | %-3s %9s %11s %6s %-6s | %s\n" problem unk \
  bb t_ms cost bound rssMB ex t_ms cost rssMB stop "cost_bb-cost_ex"
for f in $files; do
  [ -f "$f" ] || continue
  unk=$(awk '$1 == "v" && $3 < $4 { n++ } END { print n + 0 }' "$f")
  a=$(run "$f" bb); b=$(run "$f" exact)
  echo "$(basename "$f" .hblp) $unk $a $b" | awk '{
    d = ($11 == "none" || $5 == "none") ? "-" : sprintf("%.6f", $5 - $11)
    printf "%-44s %5s | %-3s %9s %11s %11s %6s | %-3s %9s %11s %6s %-6s | %s\n",
      $1, $2, $3, $4, $5, $6, $7, $9, $10, $11, $13, $14, d }' | tee -a "$tmp/rows"
done
awk '{ n++; if ($4 == 1) pb++; if ($10 == 1) pe++; if ($10 == 1 || $4 == 1) pa++ }
  END { printf "summary: %d problems; proved by bb %d, by exact %d, by either %d\n", n, pb, pe, pa }' "$tmp/rows"

[ -d "$S/corpus" ] || { echo "SKIP corpus part: ../shared/corpus not found"; exit 0; }
models=${EXACT_MODELS:-"mambo_S7.msh mambo_M6.msh mambo_S1_quaddominant.msh gmshbench_component8.msh gmshbench_io1_pe_203.msh mambo_S22.msh"}
echo "pipeline valences per model (old: --no-exact, new: default)"
printf "%-28s | %4s %6s %12s %9s | %4s %6s %12s %9s | %5s %5s %s\n" model subs proved energy t_ms \
  subs proved energy t_ms d_bb d_ex "(dumped sub-problems proved by bb / exact)"
for m in $models; do
  f=$(unpacked "$S/corpus/$m") || { echo "$m: not found"; continue; }
  o=$("$H" valences "$f" -o "$tmp/v_old.txt" --no-exact 2>/dev/null | head -n 1)
  rm -rf "$tmp/dump"; mkdir -p "$tmp/dump"
  n=$("$H" valences "$f" -o "$tmp/v_new.txt" --dump-subproblems "$tmp/dump" 2>/dev/null | head -n 1)
  [ -n "$o" ] && [ -n "$n" ] || { echo "$m: valences failed"; continue; }
  pb=0; pe=0
  for p in "$tmp"/dump/*.hblp; do
    [ -f "$p" ] || continue
    [ "$("$H" solve "$p" --method bb 2>/dev/null | tr ' ' '\n' | sed -n 's/^proved=//p')" = 1 ] && pb=$((pb + 1))
    [ "$("$H" solve "$p" --method exact 2>/dev/null | tr ' ' '\n' | sed -n 's/^proved=//p')" = 1 ] && pe=$((pe + 1))
  done
  nd=$(ls "$tmp"/dump/*.hblp 2>/dev/null | wc -l)
  printf "%-28s | %4s %6s %12s %9s | %4s %6s %12s %9s | %5s %5s of %s\n" "$m" \
    "$(field subproblems "$o")" "$(field proved "$o")" "$(field energy "$o")" "$(field t_ms "$o")" \
    "$(field subproblems "$n")" "$(field proved "$n")" "$(field energy "$n")" "$(field t_ms "$n")" \
    "$pb" "$pe" "$nd"
done

# 3. EXACT_ALL=1: every mesh of ../shared/corpus (files of index.tsv below 60k vertices),
#    the default pipeline's valences only: sub-problems proved, how many by the exact
#    method, energy, time.
[ "${EXACT_ALL:-0}" = 1 ] || exit 0
echo "every corpus model, default valences: sub-problems proved (exact method) energy t_ms"
awk -F'\t' 'NR > 1 && $4 + 0 < 60000 { print $1 }' "$S/corpus/index.tsv" | sort -u | while read -r m; do
  f=$(unpacked "$S/corpus/$m") || continue
  out=$("$H" valences "$f" -o "$tmp/v.txt" 2>/dev/null) || { echo "$m: valences failed"; continue; }
  l=$(echo "$out" | head -n 1)
  ne=$(echo "$out" | grep -c '^sub .*method=exact')
  printf "%-40s %4s %4s (%s) %12s %9s\n" "$m" "$(field subproblems "$l")" "$(field proved "$l")" \
    "$ne" "$(field energy "$l")" "$(field t_ms "$l")"
done | tee "$tmp/all"
awk '$2 ~ /^[0-9]+$/ { n++; s += $2; p += $3; if ($2 != $3) u++ } !($2 ~ /^[0-9]+$/) { f++ }
  END { printf "summary: %d models, %d sub-problems, %d proved; %d models with an unproved one; %d failed\n", n, s, p, u + 0, f + 0 }' "$tmp/all"
