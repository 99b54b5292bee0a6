#!/bin/sh
# t_solve.sh -- `hexbl solve`: result line, options, refusal of malformed files.
. tests/sh_harness.sh
P="$T_TMP/apex.hblp"
# pyramid apex: four convex edges, ideal 1 each: (1,1,1,1) has no disk triangulation
cat >"$P" <<'X'
hblp 1
vars 4
v 0 1 2 1.0 0
v 1 1 2 1.0 0
v 2 1 2 1.0 0
v 3 1 2 1.0 0
polys 1
p 4 0 1 2 3
end
X
for prop in table prop1; do
  expect_rc 0 "solve $prop" -- "$HEXBL" solve "$P" --propagation $prop
  line=$(cat "$T_TMP/out")
  case "$line" in
    "found=1 stopped=none proved=1 "*"cost=2.000000 n="*) ok ;;
    *) bad "solve $prop: unexpected line '$line'" ;;
  esac
  # the optimum alternates 1 and 2 around the apex (cost 2 = two edges off by one)
  case "$line" in *"n=1,2,1,2"|*"n=2,1,2,1") ok ;; *) bad "solve $prop values: $line" ;; esac
done
# the exact method proves the same optimum; bound= is the cost once proved
for m in exact bb auto; do
  expect_rc 0 "solve --method $m" -- "$HEXBL" solve "$P" --method $m
  case "$(cat "$T_TMP/out")" in
    "found=1 stopped=none proved=1 "*" method="*" bound=2.000000 cost=2.000000 n="*) ok ;;
    *) bad "solve --method $m: $(cat "$T_TMP/out")" ;;
  esac
done
"$HEXBL" solve "$P" --method exact | grep -q " method=exact " && ok || bad "method=exact not reported"
"$HEXBL" solve "$P" --method bb | grep -q " method=bb " && ok || bad "method=bb not reported"
expect_rc 1 "bad method" -- "$HEXBL" solve "$P" --method gecode
# (1,1,1,1) fixed has no disk triangulation: proved infeasible, bound inf
cat >"$T_TMP/inf.hblp" <<'X'
hblp 1
vars 5
v 0 1 1 1.0 0
v 1 1 1 1.0 0
v 2 1 1 1.0 0
v 3 1 1 1.0 0
v 4 1 2 1.0 0
polys 2
p 4 0 1 2 3
p 3 2 3 4
end
X
for m in exact bb; do
  expect_rc 0 "infeasible --method $m" -- "$HEXBL" solve "$T_TMP/inf.hblp" --method $m
  grep -q "^found=0 stopped=none proved=1 .* bound=inf " "$T_TMP/out" && ok || bad "infeasible $m: $(cat "$T_TMP/out")"
done
expect_rc 0 "all solutions" -- "$HEXBL" solve "$P" --all-solutions
# realizable in {1,2}^4: (1,2,1,2), (2,1,2,1), (2,2,2,2)
grep -q "solutions=3 " "$T_TMP/out" && ok || bad "all solutions: $(cat "$T_TMP/out")"
expect_rc 0 "node budget" -- "$HEXBL" solve "$P" --nodes 1 --method bb
grep -q "stopped=nodes proved=0" "$T_TMP/out" && ok || bad "node budget: $(cat "$T_TMP/out")"
sed 's/^v 2 1 2/v 2 2 1/' "$P" >"$T_TMP/bad.hblp"
expect_rc 2 "lo > hi refused" -- "$HEXBL" solve "$T_TMP/bad.hblp"
grep -q "bad.hblp:5:" "$T_TMP/err" && ok || bad "error names the line: $(cat "$T_TMP/err")"
expect_rc 1 "unknown option" -- "$HEXBL" solve "$P" --frobnicate
expect_rc 1 "bad propagation" -- "$HEXBL" solve "$P" --propagation gecode
expect_rc 2 "missing file" -- "$HEXBL" solve "$T_TMP/none.hblp"
# hexbl valences on a small pyramid (needs the library's readers)
M=tests/data/tiny_schneiders_pyramid_16q.obj
"$HEXBL" valences "$M" -o "$T_TMP/v1.txt" >"$T_TMP/out" 2>"$T_TMP/err"; rc=$?
if [ $rc -eq 3 ] && grep -q "not-implemented" "$T_TMP/err"; then
  skip "valences: the OBJ reader is not in this branch yet"
else
  [ $rc -eq 0 ] && ok || bad "valences: exit $rc ($(head -c 300 "$T_TMP/err"))"
  # one "a b n" line per edge, a < b, 1 <= n <= 4
  awk 'NF != 3 || $1 >= $2 || $3 < 1 || $3 > 4 { bad = 1 } END { exit bad }' "$T_TMP/v1.txt" && ok || bad "valences: bad line"
  grep -q "^edges=.* seeds=" "$T_TMP/out" && ok || bad "valences: no summary"
  "$HEXBL" valences "$M" -o "$T_TMP/v2.txt" --dump-subproblems "$T_TMP/dump" >/dev/null 2>&1
  cmp -s "$T_TMP/v1.txt" "$T_TMP/v2.txt" && ok || bad "valences: not deterministic"
fi
expect_rc 1 "valences without -o" -- "$HEXBL" valences "$M"
done_tests
