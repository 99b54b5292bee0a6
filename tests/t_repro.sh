#!/bin/sh
# t_repro.sh -- the same answer every time (issue 13): with the default budgets (nodes for
# the solver, work units for the geometry) the main job's output file is the same bytes, and
# its report the same apart from times, CPU times and memory, for --threads 1, 2 and 4 (more
# threads than cores), and for a run beside a CPU-bound job. Models: tests/data's
# own_lblock_tri (a sub-problem the exact method cannot take, ended by its node budget),
# own_skijump (inverted hexes after the placement: the untangler's cavities in parallel),
# and, when ../shared/corpus is there, mambo_S7 and hexme_s07_notch (skipped, and said so,
# when it is not).
. tests/sh_harness.sh
T=$T_TMP

# the report without what is allowed to differ: the per-stage time and memory objects and
# every key that is a time, a CPU time or a memory figure
stable() {
  awk '/^  "(stages|peak_rss_after)": \{/ { skip = 1; next }
       skip && /^  \}/ { skip = 0; next }
       skip { next }
       /"[a-z_]*(time|cpu|rss)[a-z_0-9]*":/ { next }
       { print }' "$1"
}

burn() { i=0; while [ $i -lt 4000000 ]; do i=$((i + 1)); done; }

# Under ThreadSanitizer (about ten times slower) the solver's wall-clock safety cap can end
# own_lblock_tri's unproved sub-problem before its node budget: the run is then not
# reproducible by its own report, and the two checks that need the node budget to end it
# are skipped there, and said so (the byte comparisons still run).
case "$(dirname "$HEXBL")" in *tsan*) tsan=1 ;; *) tsan=0 ;; esac

check_model() { # name file (expect_rc sets $name: not used here)
  m_name=$1; m_file=$2
  for t in 1 2 4; do
    expect_rc 0 "$m_name threads $t" -- "$HEXBL" "$m_file" -o "$T/$m_name.$t.msh" --report "$T/$m_name.$t.json" --threads "$t" -q
  done
  burn &
  b=$!
  expect_rc 0 "$m_name beside a CPU-bound job" -- "$HEXBL" "$m_file" -o "$T/$m_name.L.msh" --report "$T/$m_name.L.json" -q
  kill "$b" 2>/dev/null; wait "$b" 2>/dev/null
  if [ "$tsan" = 1 ] && ! grep -q '^    "reproducible": true,$' "$T/$m_name.1.json"; then
    skip "$m_name: not reported reproducible under ThreadSanitizer (a wall-clock cap fired)"
  else
    grep -q '^    "reproducible": true,$' "$T/$m_name.1.json" && ok || bad "$m_name: not reported reproducible"
  fi
  stable "$T/$m_name.1.json" > "$T/$m_name.1.s"
  for r in 2 4 L; do
    cmp -s "$T/$m_name.1.msh" "$T/$m_name.$r.msh" && ok || bad "$m_name: run $r wrote other bytes than --threads 1"
    stable "$T/$m_name.$r.json" > "$T/$m_name.$r.s"
    if cmp -s "$T/$m_name.1.s" "$T/$m_name.$r.s"; then ok; else
      bad "$m_name: run $r's report differs: $(diff "$T/$m_name.1.s" "$T/$m_name.$r.s" | head -n 4 | tr '\n' ' ')"
    fi
  done
}

check_model lblock_tri tests/data/own_lblock_tri.msh
check_model skijump tests/data/own_skijump.msh
# the unproved sub-problem really ran into its node budget (otherwise nothing was tested)
if [ "$tsan" = 1 ] && ! grep -q '"stopped": "nodes"' "$T/lblock_tri.1.json"; then
  skip "lblock_tri: no search ended on its node budget under ThreadSanitizer"
else
  grep -q '"stopped": "nodes"' "$T/lblock_tri.1.json" && ok || bad "lblock_tri: no search ended on its node budget"
fi
C=../shared/corpus
if [ -d "$C" ]; then
  for m in mambo_S7 hexme_s07_notch; do
    if [ -f "$C/$m.msh" ]; then check_model "$m" "$C/$m.msh"; else skip "$C/$m.msh not found"; fi
  done
else
  skip "$C not found: the corpus models' reproducibility not checked"
fi
done_tests
