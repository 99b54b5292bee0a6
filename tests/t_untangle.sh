#!/bin/sh
# hexbl untangle: exit codes, --fixed boundary|tag, the output is untangled and keeps the
# fixed vertices; the shared grid of ../shared/untangle when present.
. tests/sh_harness.sh

# A 2x2x2 grid of unit cubes in MEDIT with the centre vertex (the only one off the
# boundary) pushed far out of place, so that hexes are inverted.
awk 'BEGIN {
  print "MeshVersionFormatted 2\nDimension\n3\nVertices\n27"
  for (k = 0; k <= 2; k++) for (j = 0; j <= 2; j++) for (i = 0; i <= 2; i++) {
    x = i; y = j; z = k
    if (i == 1 && j == 1 && k == 1) { x = 1.9; y = 1.8; z = 0.3 }
    print x, y, z, 1
  }
  print "Hexahedra\n8"
  for (k = 0; k < 2; k++) for (j = 0; j < 2; j++) for (i = 0; i < 2; i++) {
    v0 = 1 + i + 3 * j + 9 * k
    print v0, v0 + 1, v0 + 4, v0 + 3, v0 + 9, v0 + 10, v0 + 13, v0 + 12, 1
  }
  print "End"
}' >"$T_TMP/grid.mesh"

expect_rc 0 "untangle boundary-fixed grid" -- "$HEXBL" untangle "$T_TMP/grid.mesh" -o "$T_TMP/out.mesh"
if grep -q 'inverted [1-9][0-9]* -> 0,' "$T_TMP/out"; then ok; else bad "summary: $(cat "$T_TMP/out")"; fi
# the output, untangled again, has nothing inverted to start with
expect_rc 0 "untangle the output" -- "$HEXBL" untangle "$T_TMP/out.mesh" -o "$T_TMP/out2.mesh"
if grep -q 'inverted 0 -> 0,' "$T_TMP/out"; then ok; else bad "output still tangled: $(cat "$T_TMP/out")"; fi
# every vertex but the centre is fixed: those lines are unchanged
awk '/^Vertices/ { n = 1; next } n == 1 { n = 2; next } n == 2 && NF == 4 { print } n == 2 && NF != 4 { exit }' \
  "$T_TMP/out.mesh" >"$T_TMP/v_out"
awk '/^Vertices/ { n = 1; next } n == 1 { n = 2; next } n == 2 && NF == 4 { print } n == 2 && NF != 4 { exit }' \
  "$T_TMP/grid.mesh" >"$T_TMP/v_in"
if [ "$(wc -l <"$T_TMP/v_out")" -eq 27 ]; then ok; else bad "output has $(wc -l <"$T_TMP/v_out") vertices"; fi
# centre is vertex 14: the only line allowed to differ (numbers compared as numbers)
if awk 'NR == FNR { a[FNR] = $0; next }
        FNR != 14 { split(a[FNR], p, " "); for (c = 1; c <= 3; c++) if (p[c] + 0 != $c + 0) bad = 1 }
        FNR == 14 { split(a[FNR], p, " "); if (p[1] + 0 == $1 + 0) moved = 0; else moved = 1 }
        END { exit bad || !moved }' "$T_TMP/v_in" "$T_TMP/v_out"; then ok
else bad "fixed vertices changed or the centre did not move"; fi

# --fixed tag on a file that marks nothing: bad input (exit 2) with a reason
expect_rc 2 "--fixed tag without tags" -- "$HEXBL" untangle "$T_TMP/grid.mesh" -o "$T_TMP/x.mesh" --fixed tag
if grep -q 'no-fixed-tag' "$T_TMP/err"; then ok; else bad "message: $(cat "$T_TMP/err")"; fi
# usage errors
expect_rc 1 "no output" -- "$HEXBL" untangle "$T_TMP/grid.mesh"
expect_rc 1 "bad --fixed" -- "$HEXBL" untangle "$T_TMP/grid.mesh" -o "$T_TMP/x.mesh" --fixed wall
expect_rc 1 "bad --theta" -- "$HEXBL" untangle "$T_TMP/grid.mesh" -o "$T_TMP/x.mesh" --theta 3
expect_rc 0 "--help" -- "$HEXBL" untangle --help
# a surface mesh has no hexes: bad input
printf 'OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 1 2 3\n3 0 3 2\n' >"$T_TMP/tet.off"
expect_rc 2 "no hexahedra" -- "$HEXBL" untangle "$T_TMP/tet.off" -o "$T_TMP/x.mesh"

# the shared grid, fixed vertices from its RequiredVertices (MEDIT) and group "fixed" (MSH)
S=${HBL_SHARED:-../shared}/untangle
if [ -f "$S/hex_n10_perturb_init.mesh.gz" ] && [ -f "$S/hex_n10_twist120_init.msh.gz" ]; then
  gzip -dc "$S/hex_n10_perturb_init.mesh.gz" >"$T_TMP/p.mesh"
  expect_rc 0 "shared n10 perturb (tag)" -- "$HEXBL" untangle "$T_TMP/p.mesh" -o "$T_TMP/p_out.mesh" --fixed tag
  if grep -q 'inverted 764 -> 0,' "$T_TMP/out"; then ok; else bad "n10 perturb: $(cat "$T_TMP/out")"; fi
  gzip -dc "$S/hex_n10_twist120_init.msh.gz" >"$T_TMP/t.msh"
  expect_rc 0 "shared n10 twist (msh, tag)" -- "$HEXBL" untangle "$T_TMP/t.msh" -o "$T_TMP/t_out.msh" --fixed tag
  if grep -q 'inverted 168 -> 0,' "$T_TMP/out"; then ok; else bad "n10 twist: $(cat "$T_TMP/out")"; fi
else
  skip "../shared/untangle not found"
fi
done_tests
