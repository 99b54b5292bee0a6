#!/bin/sh
# LNS benchmark (issue 7): every ../shared/problems/*.hblp and bench/problems/*.hblp,
# branch and bound alone for the whole improvement budget (3 s) against B&B (1 s) + large
# neighbourhood search (2 s), default budgets. Columns of bench_lns: name unknowns
# cost_bb_alone cost_bb_phase cost_lns proved neighbourhoods improvements k_final
# t_total_ms_bb t_total_ms_lns t_last_ms_lns. Costs depend on the CPU the machine gives.
B=${1:-build/bench}
D=$(cd "$(dirname "$0")/.." && pwd)
S="$D/../shared/problems"
files=""
[ -d "$S" ] && files="$S/*.hblp"
[ -d "$D/bench/problems" ] && files="$files $D/bench/problems/*.hblp"
if [ -z "$files" ]; then echo "SKIP: no problems found"; exit 0; fi
echo "name unknowns cost_bb_alone cost_bb_phase cost_lns proved neighbourhoods improvements k_final t_bb_ms t_lns_ms t_last_lns_ms"
for f in $files; do
  [ -f "$f" ] || continue
  "$B/bench_lns" "$f" || echo "$(basename "$f") error"
done
