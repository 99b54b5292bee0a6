#!/bin/sh
# t_constraints.sh -- `hexbl valences --fix-curve / --same-valence-per-curve` end to end:
# exit 0 with the prescribed values written, exit 2 naming the vertex when the
# constraints leave no solution, exit 1 on bad syntax or a curve that does not exist.
. tests/sh_harness.sh
# OBJ groups become entity tags in order of appearance (1, 2, ...).
# Unit cube, one quad per side: bottom 1, top 2, front (y=0) 3, back 4, left (x=0) 5, right 6.
C="$T_TMP/cube.obj"
cat >"$C" <<'X'
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 0 0 1
v 1 0 1
v 1 1 1
v 0 1 1
g bottom
f 1 4 3 2
g top
f 5 6 7 8
g front
f 1 2 6 5
g back
f 4 8 7 3
g left
f 1 5 8 4
g right
f 2 3 7 6
X
# Square pyramid, one triangle per side: base 1, sides 2..5 around the apex (vertex 5),
# ridges 2-3 (edge 2-5), 3-4 (3-5), 4-5 (4-5), 5-2 (1-5).
P=tests/data/tagged/pyramid.obj
# front/left edge (1-5) prescribed 2: a cube corner (three convex edges) can only be
# (1,1,1) or (2,2,2), so the 2 spreads to every edge
expect_rc 0 "fix-curve feasible" -- "$HEXBL" valences "$C" -o "$T_TMP/c.txt" --fix-curve 3,5=2
grep -qx "1 5 2" "$T_TMP/c.txt" && ok || bad "fixed edge 1-5: $(tr '\n' ';' <"$T_TMP/c.txt")"
awk '$3 != 2 { bad = 1 } END { exit bad || NR != 12 }' "$T_TMP/c.txt" && ok || bad "all-2 cube: $(tr '\n' ';' <"$T_TMP/c.txt")"
grep -q "^constraints: rules=1 fixed_edges=1 groups=0" "$T_TMP/out" && ok || bad "summary: $(cat "$T_TMP/out")"
# tags in either order, and the same run twice gives the same file
expect_rc 0 "fix-curve reversed" -- "$HEXBL" valences "$C" -o "$T_TMP/c2.txt" --fix-curve 5,3=2
cmp -s "$T_TMP/c.txt" "$T_TMP/c2.txt" && ok || bad "tag order changes the result"
# without constraints the cube edges are 1 (ideal of a right angle): the rule did something
expect_rc 0 "no constraints" -- "$HEXBL" valences "$C" -o "$T_TMP/c0.txt"
grep -qx "1 5 1" "$T_TMP/c0.txt" && ok || bad "unconstrained cube: $(tr '\n' ';' <"$T_TMP/c0.txt")"
# one valence along each of the 12 curves
expect_rc 0 "same valence per curve" -- "$HEXBL" valences "$C" -o "$T_TMP/c3.txt" --same-valence-per-curve
grep -q "^constraints: rules=0 fixed_edges=0 groups=12" "$T_TMP/out" && ok || bad "groups: $(cat "$T_TMP/out")"
expect_rc 0 "fix-curve same" -- "$HEXBL" valences "$C" -o "$T_TMP/c4.txt" --fix-curve 1,3=same --fix-curve 2,4=1
grep -q "^constraints: rules=2 fixed_edges=1 groups=1" "$T_TMP/out" && ok || bad "same + value: $(cat "$T_TMP/out")"
# pyramid apex with its four ridges at 1: (1,1,1,1) has no disk triangulation (Fig. 5.a)
expect_rc 2 "apex infeasible" -- "$HEXBL" valences "$P" -o "$T_TMP/p.txt" \
  --fix-curve 2,3=1 --fix-curve 3,4=1 --fix-curve 4,5=1 --fix-curve 5,2=1
grep -q "infeasible-constraints" "$T_TMP/err" && ok || bad "kind: $(cat "$T_TMP/err")"
grep -q "vertex 5 at (0, 0, 1.2)" "$T_TMP/err" && ok || bad "apex not named: $(cat "$T_TMP/err")"
grep -q "(1,1,1,1)" "$T_TMP/err" && ok || bad "sequence not shown: $(cat "$T_TMP/err")"
[ ! -e "$T_TMP/p.txt" ] && ok || bad "an output file was written for an infeasible problem"
# one ridge at 1 is infeasible on this coarse pyramid too (a base corner is a triangle:
# none or all of its three edges at 1), found by propagation: still exit 2 with a vertex
expect_rc 2 "one ridge infeasible" -- "$HEXBL" valences "$P" -o "$T_TMP/p.txt" --fix-curve 2,3=1
grep -q "error: infeasible-constraints: vertex [1-5] at (" "$T_TMP/err" && ok || bad "no vertex: $(cat "$T_TMP/err")"
# a pair of tags that never meet along an edge (sides 1 and 3 touch at the apex only)
expect_rc 1 "no such curve" -- "$HEXBL" valences "$P" -o "$T_TMP/p.txt" --fix-curve 2,4=1
grep -q "no-such-curve" "$T_TMP/err" && grep -q "tags 2 and 4" "$T_TMP/err" && ok || bad "no-such-curve: $(cat "$T_TMP/err")"
# bad syntax
for a in "2,3" "2=1" "a,b=1" "2,3=0" "2,3=5" "2,3=" "2,3=same2" ",3=1" "2,3,4=1" "2,3=1=1" " 2,3=1" "2,99999999999=1"; do
  expect_rc 1 "bad --fix-curve '$a'" -- "$HEXBL" valences "$P" -o "$T_TMP/p.txt" --fix-curve "$a"
done
expect_rc 1 "--fix-curve without value" -- "$HEXBL" valences "$P" -o "$T_TMP/p.txt" --fix-curve
expect_rc 1 "equal tags" -- "$HEXBL" valences "$P" -o "$T_TMP/p.txt" --fix-curve 3,3=1
done_tests
