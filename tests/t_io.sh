#!/bin/sh
# hexbl convert: exit codes, messages naming file:line, --format/--to/--binary, and
# conversions through every format that come back to the same file.
. tests/sh_harness.sh
D=tests/data

expect_rc 0 "msh41 -> vtk" -- "$HEXBL" convert $D/cube41.msh "$T_TMP/a.vtk"
expect_rc 0 "vtk -> msh" -- "$HEXBL" convert "$T_TMP/a.vtk" "$T_TMP/b.msh"
# the same soup through OBJ, MEDIT, MSH 2.2 and binary MSH gives the same MSH 4.1 bytes
# (OFF drops the tags, so it is not in the chain)
expect_rc 0 "msh -> obj" -- "$HEXBL" convert "$T_TMP/b.msh" "$T_TMP/c.obj"
expect_rc 0 "obj -> mesh" -- "$HEXBL" convert "$T_TMP/c.obj" "$T_TMP/d.mesh"
expect_rc 0 "mesh -> msh22" -- "$HEXBL" convert "$T_TMP/d.mesh" "$T_TMP/e.msh" --to msh22
expect_rc 0 "msh22 -> binary" -- "$HEXBL" convert "$T_TMP/e.msh" "$T_TMP/f.msh" --binary
expect_rc 0 "binary -> msh" -- "$HEXBL" convert "$T_TMP/f.msh" "$T_TMP/g.msh"
if cmp -s "$T_TMP/b.msh" "$T_TMP/g.msh"; then ok; else bad "chain of conversions changed the mesh"; fi
if head -c 20 "$T_TMP/f.msh" | grep -q '4.1 1 8'; then ok; else bad "--binary did not write binary"; fi
if grep -q '^\$MeshFormat' "$T_TMP/e.msh" && sed -n 2p "$T_TMP/e.msh" | grep -q '^2.2 0 8$'; then ok
else bad "--to msh22 did not write MSH 2.2"; fi

# a bad file: exit 2, the message names the file and line
expect_rc 2 "bad index" -- "$HEXBL" convert $D/bad/index.off "$T_TMP/x.vtk"
if grep -q 'bad-index: tests/data/bad/index.off:6:' "$T_TMP/err"; then ok; else bad "message: $(cat "$T_TMP/err")"; fi
if [ ! -e "$T_TMP/x.vtk" ]; then ok; else bad "a failed conversion left a file"; fi
# an unknown extension: usage error, unless --format says what it is
cp $D/cube.off "$T_TMP/cube.data"
expect_rc 1 "unknown input format" -- "$HEXBL" convert "$T_TMP/cube.data" "$T_TMP/y.vtk"
expect_rc 0 "--format off" -- "$HEXBL" convert "$T_TMP/cube.data" "$T_TMP/y.vtk" --format off
expect_rc 1 "unknown output format" -- "$HEXBL" convert $D/cube.off "$T_TMP/y.xyz"
expect_rc 1 "bad option" -- "$HEXBL" convert --frobnicate
gzip -c $D/cube41.msh > "$T_TMP/cube.msh.gz" 2>/dev/null
expect_rc 1 "gz input" -- "$HEXBL" convert "$T_TMP/cube.msh.gz" "$T_TMP/z.vtk"
if grep -q 'gzip -dc' "$T_TMP/err"; then ok; else bad "gz message: $(cat "$T_TMP/err")"; fi
# polygons cannot go to MSH: exit 2 naming the face
printf 'v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv -1 0.5 0\nf 1 2 3 4 5\n' > "$T_TMP/p.obj"
expect_rc 2 "polygon to msh" -- "$HEXBL" convert "$T_TMP/p.obj" "$T_TMP/p.msh"
if grep -q 'face 1 has 5 corners' "$T_TMP/err"; then ok; else bad "polygon message: $(cat "$T_TMP/err")"; fi
expect_rc 0 "polygon to vtk" -- "$HEXBL" convert "$T_TMP/p.obj" "$T_TMP/p.vtk"
done_tests
