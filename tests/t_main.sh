#!/bin/sh
# t_main.sh -- the main job `hexbl IN -o OUT [options]` end to end through the binary:
# exit codes, files written (and none on failure), the JSON report's summary keys,
# --extrude energies, -q silence, stdout empty unless --report -, --strict, dumps,
# determinism, --help listing the main job first.
. tests/sh_harness.sh
P=tests/data/tiny_schneiders_pyramid_64q.msh
T=$T_TMP

# ---- a full run on the paper's Fig. 10 pyramid
expect_rc 0 "pyramid run" -- "$HEXBL" "$P" -o "$T/out.msh" --inner "$T/inner.msh" --report "$T/r.json"
for f in out.msh inner.msh r.json; do
  if [ -s "$T/$f" ]; then ok; else bad "pyramid run: $f not written"; fi
done
if [ -s "$T/out" ]; then bad "stdout not empty without --report -"; else ok; fi
if grep -q '^Info    : ' "$T/err" && grep -q '^summary of ' "$T/err"; then ok; else bad "no progress / summary on stderr"; fi

# the summary object: first, flat, one key per line, every key the corpus script greps
keys="input valid extrude surface_vertices surface_faces hexes energy energy_extrusion
energy_reduction_pct min_sicn mean_sicn min_sj inverted overlaps extrusion_min_sicn
extrusion_mean_sicn extrusion_inverted subproblems subproblems_proved time_solve
time_geometry time_total time_geometry_per_10k_hexes time_total_per_10k_hexes"
summary=$(sed -n '/^  "summary": {$/,/^  },*$/p' "$T/r.json")
[ "$(sed -n 2p "$T/r.json")" = '  "summary": {' ] && ok || bad "JSON does not start with the summary"
for k in $keys; do
  if printf '%s\n' "$summary" | grep -q "^    \"$k\": "; then ok; else bad "summary key $k missing"; fi
  # a grep for the key finds the summary's line and nothing else
  n=$(grep -c "\"$k\":" "$T/r.json")
  [ "$n" -eq 1 ] && ok || bad "summary key $k appears $n times in the JSON"
done
printf '%s\n' "$summary" | grep -q '^    "valid": true,$' && ok || bad "summary: valid is not true"
if grep -qi 'nan\|inf' "$T/r.json"; then bad "non-finite number in the JSON"; else ok; fi
hexes=$(printf '%s\n' "$summary" | sed -n 's/^    "hexes": \([0-9]*\),$/\1/p')
[ "${hexes:-0}" -gt 0 ] && ok || bad "hexes not a positive count"
if command -v python3 >/dev/null 2>&1; then
  if python3 -c 'import json,sys; r=json.load(open(sys.argv[1])); s=r["summary"]; assert s["valid"] is True and s["hexes"] > 0 and s["energy"] <= s["energy_extrusion"]' "$T/r.json" 2>"$T/py"; then ok; else bad "JSON does not parse: $(head -c 200 "$T/py")"; fi
else
  skip "python3 not found: full JSON parse not checked"
fi
# the inner surface is a valid closed surface for the other commands
expect_rc 0 "inner surface reads back" -- "$HEXBL" info "$T/inner.msh"

# ---- same input, same bytes
expect_rc 0 "second run" -- "$HEXBL" "$P" -o "$T/out2.msh" -q
cmp -s "$T/out.msh" "$T/out2.msh" && ok || bad "two runs differ"

# ---- -q prints nothing; --report - writes the JSON to stdout only
"$HEXBL" "$P" -o "$T/q.msh" -q >"$T/qout" 2>"$T/qerr"; rc=$?
[ "$rc" -eq 0 ] && [ ! -s "$T/qout" ] && [ ! -s "$T/qerr" ] && ok || bad "-q: exit $rc, output $(head -c 200 "$T/qerr")"
"$HEXBL" "$P" -o "$T/q.msh" -q --report - >"$T/qout" 2>"$T/qerr"; rc=$?
[ "$rc" -eq 0 ] && [ "$(head -n 1 "$T/qout")" = "{" ] && grep -q '"summary"' "$T/qout" && [ ! -s "$T/qerr" ] && ok || bad "--report -: exit $rc"

# ---- -v adds detail lines to the default ones
"$HEXBL" "$P" -o "$T/v.msh" -v 2>"$T/verr" >/dev/null
"$HEXBL" "$P" -o "$T/v.msh" 2>"$T/derr" >/dev/null
[ "$(wc -l < "$T/verr")" -gt "$(wc -l < "$T/derr")" ] && ! grep -q '^Info    :   ' "$T/derr" && grep -q '^Info    :   ' "$T/verr" && ok || bad "-v adds nothing"

# ---- --extrude: the energy is the extrusion's
expect_rc 0 "extrude" -- "$HEXBL" "$P" -o "$T/e.msh" --extrude --report "$T/e.json"
e=$(sed -n 's/^    "energy": \(.*\),$/\1/p' "$T/e.json")
ee=$(sed -n 's/^    "energy_extrusion": \(.*\),$/\1/p' "$T/e.json")
[ -n "$e" ] && [ "$e" = "$ee" ] && ok || bad "extrude: energy $e, extrusion $ee"
grep -q '^    "extrude": true,$' "$T/e.json" && ok || bad "extrude: not reported"
grep -q '^    "subproblems": 0,$' "$T/e.json" && ok || bad "extrude: sub-problems reported"
# the solver's energy is below the extrusion's on the pyramid (its apex needs it)
awk -v a="$(sed -n 's/^    "energy": \(.*\),$/\1/p' "$T/r.json")" -v b="$ee" 'BEGIN { exit !(a < b) }' \
  && ok || bad "solver energy not below the extrusion's"

# ---- --strict: placement only leaves inverted hexes on the pyramid: exit 4, file written
expect_rc 4 "strict with inverted hexes" -- "$HEXBL" "$P" -o "$T/s.msh" --no-untangle --strict
[ -s "$T/s.msh" ] && ok || bad "strict: output not written"
grep -q '^Warning : .*inverted' "$T/err" && ok || bad "strict: no warning about inverted hexes"
expect_rc 0 "inverted hexes without --strict" -- "$HEXBL" "$P" -o "$T/s2.msh" --no-untangle
expect_rc 0 "strict on a good layer" -- "$HEXBL" "$P" -o "$T/s3.msh" --strict

# ---- --time-geometry: a tiny budget on a mesh whose placement leaves inverted hexes (the
# untangler has work): exit 0, a warning, the layer written and valid, the report says so
SK=tests/data/own_skijump.msh
expect_rc 0 "tiny geometry budget" -- "$HEXBL" "$SK" -o "$T/b.msh" --time-geometry 0.01 --no-compare --report "$T/b.json"
grep -q '^Warning : .*budget' "$T/err" && ok || bad "tiny geometry budget: no warning"
grep -q '^    "geometry_budget_hit": true,$' "$T/b.json" && ok || bad "tiny geometry budget: not in the summary"
[ -s "$T/b.msh" ] && ok || bad "tiny geometry budget: no output"
if [ -x /usr/bin/python3 ] && [ -f ../shared/tools/hexcheck.py ] && /usr/bin/python3 -c 'import numpy' 2>/dev/null; then
  /usr/bin/python3 ../shared/tools/hexcheck.py "$SK" "$T/b.msh" >"$T/hc" 2>&1
  grep -q '^result: PASS' "$T/hc" && ok || bad "budgeted layer: hexcheck topology: $(tail -n 3 "$T/hc")"
else
  skip "hexcheck.py or numpy not found: the budgeted layer's topology not checked independently"
fi
grep -q '"time_budget": 0.01' "$T/b.json" && ok || bad "budget not in the geometry object"
grep -q '^    "reproducible": false,$' "$T/b.json" && ok || bad "a wall budget that fired: not reported as unreproducible"

# ---- budgets in work (the defaults): a tiny --work-geometry cuts the stage like a wall
# budget, but the run says it is reproducible, and two runs, one beside a CPU-bound job, with
# 1 and 2 threads, give the same bytes; a tiny --nodes stops searches without a clock
expect_rc 0 "tiny work budget" -- "$HEXBL" "$SK" -o "$T/w1.msh" --work-geometry 100000 --no-compare --threads 1 --report "$T/w1.json"
grep -q '^Warning : .*work budget' "$T/err" && ok || bad "tiny work budget: no warning"
grep -q '^    "geometry_budget_hit": true,$' "$T/w1.json" && ok || bad "tiny work budget: not in the summary"
grep -q '^    "reproducible": true,$' "$T/w1.json" && ok || bad "tiny work budget: not reported reproducible"
grep -q '"work_budget": 100000,' "$T/w1.json" && ok || bad "work budget not in the geometry object"
( i=0; while [ $i -lt 3000000 ]; do i=$((i + 1)); done ) &
burner=$!
expect_rc 0 "tiny work budget, loaded, 2 threads" -- "$HEXBL" "$SK" -o "$T/w2.msh" --work-geometry 100000 --no-compare --threads 2 -q
kill "$burner" 2>/dev/null; wait "$burner" 2>/dev/null
cmp -s "$T/w1.msh" "$T/w2.msh" && ok || bad "a work budget gave other bytes under load / with 2 threads"
expect_rc 0 "node budget" -- "$HEXBL" "$SK" -o "$T/n.msh" --nodes 60 --no-exact --no-geometry --report "$T/n.json"
grep -q '"max_nodes": 60,' "$T/n.json" && ok || bad "--nodes not reported"
grep -q '"time_stops": 0,' "$T/n.json" && ok || bad "--nodes: a clock stopped a search"
grep -q '"stopped": "nodes"' "$T/n.json" && ok || bad "--nodes 60 stopped no search"
expect_rc 1 "--nodes 0" -- "$HEXBL" "$SK" -o "$T/n0.msh" --nodes 0
grep -q "^error: --nodes '0': out of range" "$T/err" && ok || bad "--nodes 0: $(head -n 1 "$T/err")"
expect_rc 1 "--work-geometry nan" -- "$HEXBL" "$SK" -o "$T/n0.msh" --work-geometry nan
grep -q "^error: --work-geometry 'nan'" "$T/err" && ok || bad "--work-geometry nan: $(head -n 1 "$T/err")"

# ---- options
expect_rc 0 "dump sub-problems" -- "$HEXBL" "$P" -o "$T/d.msh" --dump-subproblems "$T/dump" -q
ls "$T/dump"/sub_*.hblp >/dev/null 2>&1 && ok || bad "no .hblp dumped"
expect_rc 0 "thickness, budgets, dt, no compare" -- "$HEXBL" "$P" -o "$T/t.vtk" --thickness 0.05 \
  --time-init 5 --time-improve 1 --dt 3 --no-compare --report "$T/t.json"
grep -q '"extrusion_quality": null' "$T/t.json" && ok || bad "--no-compare: extrusion quality reported"
grep -q '^    "dt": 3,$' "$T/t.json" && ok || bad "--dt 3 not reported"
expect_rc 0 "out-format" -- "$HEXBL" "$P" -o "$T/x.out" --out-format mesh -q
head -c 40 "$T/x.out" | grep -q MeshVersionFormatted && ok || bad "--out-format mesh: not MEDIT"

# ---- curve rules: cube41.msh has entity 1 (bottom + top) and 2 (the sides), so the curve
# 1|2 is the 8 horizontal edges
"$HEXBL" tests/data/cube41.msh -o "$T/fc.msh" --fix-curve 1,2=2 --report "$T/fc.json" -q 2>"$T/fcerr"; rc=$?
[ "$rc" -eq 0 ] && grep -q '^    "fixed_edges": 8,$' "$T/fc.json" && ok || bad "--fix-curve 1,2=2: exit $rc, $(grep fixed_edges "$T/fc.json")"
expect_rc 1 "--fix-curve on no curve" -- "$HEXBL" tests/data/cube41.msh -o "$T/fc2.msh" --fix-curve 1,7=2
[ ! -e "$T/fc2.msh" ] && ok || bad "--fix-curve on no curve: output written"
# an impossible prescription: tests/data/tagged/pyramid.obj, a square pyramid whose four
# sides are OBJ groups 2..5 around the apex (vertex 5); its four ridges at valence 1 ask for (1,1,1,1) at the apex, which no
# disk triangulation has (paper Fig. 5.a): exit 2, the apex named, no output file
expect_rc 2 "--fix-curve infeasible" -- "$HEXBL" tests/data/tagged/pyramid.obj -o "$T/fc3.msh" \
  --fix-curve 2,3=1 --fix-curve 3,4=1 --fix-curve 4,5=1 --fix-curve 5,2=1
grep -q "vertex 5 at (0, 0, 1.2)" "$T/err" && ok || bad "infeasible --fix-curve: apex not named: $(cat "$T/err")"
[ ! -e "$T/fc3.msh" ] && ok || bad "infeasible --fix-curve: output written"

# ---- usage errors: exit 1
expect_rc 1 "no -o" -- "$HEXBL" "$P"
expect_rc 1 "unknown option" -- "$HEXBL" "$P" -o "$T/u.msh" --bogus
expect_rc 1 "bad --fix-curve" -- "$HEXBL" "$P" -o "$T/u.msh" --fix-curve 1,1=2
expect_rc 1 "bad --fix-curve value" -- "$HEXBL" "$P" -o "$T/u.msh" --fix-curve 1,2=7
expect_rc 1 "extrude with curve rules" -- "$HEXBL" "$P" -o "$T/u.msh" --extrude --fix-curve 1,2=2
expect_rc 1 "bad --dt" -- "$HEXBL" "$P" -o "$T/u.msh" --dt x
for v in 0 -1 nan inf x ''; do
  expect_rc 1 "--time-geometry '$v'" -- "$HEXBL" "$P" -o "$T/u.msh" --time-geometry "$v"
  grep -q '^error: --time-geometry .*finite number > 0' "$T/err" && ok || bad "--time-geometry '$v': no error line naming the option and range"
done
expect_rc 1 "mistyped command" -- "$HEXBL" lyer "$P" -o "$T/u.msh"
grep -q "unknown command 'lyer'" "$T/err" && ok || bad "mistyped command: no message"
expect_rc 0 "no geometry" -- "$HEXBL" "$P" -o "$T/g.msh" --no-geometry --report "$T/g.json" -q
grep -q '"ran": false' "$T/g.json" && ok || bad "--no-geometry: geometry reported as run"
expect_rc 1 "unknown output format" -- "$HEXBL" "$P" -o "$T/u.xyz"
[ ! -e "$T/u.msh" ] && ok || bad "usage error left an output file"

# ---- bad inputs: exit 2 and no output file
for f in tests/data/bad/* tests/data/surf_bad_index.obj tests/data/surf_degenerate_face.obj \
         tests/data/surf_duplicate_face.obj tests/data/surf_nan.obj \
         tests/data/surf_nonmanifold_edge.obj tests/data/surf_nonmanifold_vertex.obj \
         tests/data/surf_open.obj tests/data/surf_zero_area.obj; do
  rm -f "$T/bad.msh" "$T/bad.json"
  expect_rc 2 "bad input $f" -- "$HEXBL" "$f" -o "$T/bad.msh" --report "$T/bad.json"
  [ ! -e "$T/bad.msh" ] && [ ! -e "$T/bad.json" ] && ok || bad "bad input $f: output written"
  grep -q '^error: ' "$T/err" && ok || bad "bad input $f: no error line"
done
expect_rc 2 "missing input file" -- "$HEXBL" "$T/nonexistent.msh" -o "$T/bad.msh"
expect_rc 2 "output folder missing" -- "$HEXBL" "$P" -o "$T/no/such/dir/o.msh"
# repaired orientations are not errors
expect_rc 0 "inward surface repaired" -- "$HEXBL" tests/data/surf_inward.obj -o "$T/in.msh" -q

# ---- --help lists the main job first
"$HEXBL" --help >"$T/help" 2>&1
head -n 1 "$T/help" | grep -q 'hexbl IN -o OUT' && ok || bad "--help: main job not first"
expect_rc 0 "main --help" -- "$HEXBL" "$P" --help
grep -q -- '--strict' "$T/out" && ok || bad "main --help does not document --strict"

# peak memory (issue 15 item 5): where /proc/self/status tells VmHWM, the summary has
# peak_rss_bytes (positive) and its bytes per hex, and peak_rss_after one value per stage
# that never decreases; elsewhere none of them
if grep -q '^VmHWM:' /proc/self/status 2>/dev/null; then
  p=$(printf '%s\n' "$summary" | sed -n 's/^    "peak_rss_bytes": \([0-9]*\),$/\1/p')
  [ "${p:-0}" -gt 0 ] && ok || bad "peak_rss_bytes missing or not positive"
  printf '%s\n' "$summary" | grep -q '^    "peak_rss_bytes_per_hex": ' && ok || bad "peak_rss_bytes_per_hex missing"
  vals=$(sed -n '/^  "peak_rss_after": {$/,/^  }/s/^    "[a-z_]*": \([0-9]*\),\{0,1\}$/\1/p' "$T/r.json")
  [ "$(printf '%s\n' "$vals" | wc -l)" -ge 7 ] && ok || bad "peak_rss_after: $(printf '%s' "$vals" | tr '\n' ' ')"
  printf '%s\n' "$vals" | awk 'NR > 1 && $1 < prev { bad = 1 } { prev = $1 } END { exit bad }' && ok ||
    bad "peak_rss_after decreases: $(printf '%s' "$vals" | tr '\n' ' ')"
  [ "$(printf '%s\n' "$vals" | tail -n 1)" = "$p" ] && ok || bad "peak_rss_bytes is not the last stage's"
else
  grep -q 'peak_rss' "$T/r.json" && bad "peak_rss without VmHWM" || ok
fi

done_tests
