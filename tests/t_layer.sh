#!/bin/sh
# hexbl layer: usage errors exit 1; valence files are parsed strictly (line numbers in the
# errors, exit 2); --check validates; outputs in every format read back with our readers
# (hexbl info) and, when a real Gmsh is installed, with `gmsh -check`.
. tests/sh_harness.sh
D=tests/data
C=$D/tiny_cube_6q.msh

expect_rc 0 "layer help" -- "$HEXBL" layer --help
grep -q "valences extrude|solve|FILE" "$T_TMP/out" && ok || bad "help text"
expect_rc 1 "layer without output" -- "$HEXBL" layer $C
expect_rc 1 "layer unknown option" -- "$HEXBL" layer $C -o "$T_TMP/x.msh" --bogus
expect_rc 1 "layer unknown output format" -- "$HEXBL" layer $C -o "$T_TMP/x.xyz"
expect_rc 1 "layer bad fraction" -- "$HEXBL" layer $C -o "$T_TMP/x.msh" --fraction -1
expect_rc 2 "layer missing input" -- "$HEXBL" layer "$T_TMP/none.msh" -o "$T_TMP/x.msh"

# extrusion of the 6-quad cube: 24 hexes, 2 x 26 nodes, checked
expect_rc 0 "layer extrude" -- "$HEXBL" layer $C -o "$T_TMP/e.msh" --check --inner "$T_TMP/inner.obj"
grep -q "52 nodes, 24 hexes" "$T_TMP/out" && ok || bad "extrusion counts: $(cat "$T_TMP/out")"
grep -q "check ok" "$T_TMP/out" && ok || bad "no check line: $(cat "$T_TMP/out")"
# Q_I alone is a closed, outward-oriented surface: our surface validator accepts it as is
expect_rc 0 "inner surface valid" -- "$HEXBL" info --json "$T_TMP/inner.obj"
grep -q '"quads": 24' "$T_TMP/out" && ok || bad "inner quads: $(cat "$T_TMP/out")"
grep -q '"flipped": 0' "$T_TMP/out" && ok || bad "inner surface not outward: $(cat "$T_TMP/out")"

# valence file: n = 1 on the 12 edges fills the cube with 8 hexes (27 nodes)
E="1 2
2 3
3 4
1 4
5 6
6 7
7 8
5 8
4 8
1 5
3 7
2 6"
echo "$E" | sed 's/$/ 1/' > "$T_TMP/ones.txt"
printf '# a comment line\n\n' >> "$T_TMP/ones.txt"
expect_rc 0 "valence file" -- "$HEXBL" layer $C -o "$T_TMP/f.vtk" --valences "$T_TMP/ones.txt" --check
grep -q "27 nodes, 8 hexes" "$T_TMP/out" && ok || bad "file valences: $(cat "$T_TMP/out")"
grep -q "fills it" "$T_TMP/err" && ok || bad "no warning about the filled cube: $(cat "$T_TMP/err")"

check_bad_file() { # name content message
  printf '%s\n' "$2" > "$T_TMP/bad.txt"
  expect_rc 2 "$1" -- "$HEXBL" layer $C -o "$T_TMP/b.msh" --valences "$T_TMP/bad.txt"
  grep -q "$3" "$T_TMP/err" && ok || bad "$1: $(cat "$T_TMP/err")"
}
check_bad_file "missing edge" "$(echo "$E" | sed '$d' | sed 's/$/ 2/')" "no valence for the edge"
check_bad_file "not an edge" "1 7 2" "bad.txt:1: no surface edge"
check_bad_file "valence 5" "1 2 5" "bad.txt:1: the valence must be 1..4"
check_bad_file "edge twice" "$(printf '1 2 2\n2 1 2')" "bad.txt:2: this edge was given before"
check_bad_file "garbage" "$(printf '1 2 2\n1 2')" "bad.txt:2: expected 'a b n'"
check_bad_file "unknown vertex" "1 99 2" "bad.txt:1: vertex"
# a realizable-looking but wrong assignment: 1 on one edge only, 2 elsewhere
check_bad_file "unrealizable" "$(echo "$E" | sed '1s/$/ 1/; 2,$s/$/ 2/')" "no-disk-triangulation"

# solver valences on the Schneiders pyramid, every output format, read back
P=$D/tiny_schneiders_pyramid_16q.msh
for fmt in msh vtk mesh; do
  expect_rc 0 "solve to $fmt" -- "$HEXBL" layer $P -o "$T_TMP/p.$fmt" --valences solve --check
  grep -q "hexes" "$T_TMP/out" && ok || bad "solve $fmt: $(cat "$T_TMP/out")"
done
# byte-identical output for the same input
expect_rc 0 "again" -- "$HEXBL" layer $P -o "$T_TMP/p2.msh" --valences solve
cmp -s "$T_TMP/p.msh" "$T_TMP/p2.msh" && ok || bad "output differs between two runs"

# the solver's valence file (hexbl valences) read back gives the same layer as --valences solve
S=$D/own_skijump.msh
expect_rc 0 "valences file from the solver" -- "$HEXBL" valences $S -o "$T_TMP/v.txt"
expect_rc 0 "layer from that file" -- "$HEXBL" layer $S -o "$T_TMP/s1.msh" --valences "$T_TMP/v.txt" --check
l1=$(sed 's/, built in.*//' "$T_TMP/out")
expect_rc 0 "layer solve" -- "$HEXBL" layer $S -o "$T_TMP/s2.msh" --valences solve
l2=$(sed 's/, built in.*//' "$T_TMP/out")
[ -n "$l1" ] && [ "$l1" = "$l2" ] && ok || bad "file and solve differ: '$l1' vs '$l2'"
cmp -s "$T_TMP/s1.msh" "$T_TMP/s2.msh" && ok || bad "layers from the file and from solve differ"

# a real Gmsh, if installed, must read our files without errors
if command -v gmsh >/dev/null 2>&1; then
  for fmt in msh vtk mesh; do
    gmsh -check "$T_TMP/p.$fmt" >"$T_TMP/g.out" 2>&1
    if grep -qi "error" "$T_TMP/g.out"; then bad "gmsh on p.$fmt: $(grep -i error "$T_TMP/g.out" | head -3)"
    elif grep -q "Done checking mesh coherence" "$T_TMP/g.out"; then ok
    else bad "gmsh did not check p.$fmt: $(tail -3 "$T_TMP/g.out")"; fi
  done
else
  skip "gmsh not installed: files checked by our readers and format rules only"
fi
done_tests
