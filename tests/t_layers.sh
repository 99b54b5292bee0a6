#!/bin/sh
# hexbl --layers N (issue 12): --layers 1 writes the same bytes as no option; the option
# ranges are checked before the mesh is read; the refined output carries the layer of
# every hex (VTK cell array "layer", MSH physical groups layer_<i>) and reads back.
. tests/sh_harness.sh
D=tests/data
C=$D/tiny_cube_6q.msh
P=$D/tiny_schneiders_pyramid_64q.msh

# --layers 1 is today's output, byte for byte (MSH 4.1 and VTK, --inner too)
for ext in msh vtk; do
  expect_rc 0 "default $ext" -- "$HEXBL" $P -o "$T_TMP/a.$ext" --inner "$T_TMP/ai.$ext" -q
  expect_rc 0 "layers 1 $ext" -- "$HEXBL" $P -o "$T_TMP/b.$ext" --inner "$T_TMP/bi.$ext" --layers 1 --growth 1.5 -q
  cmp -s "$T_TMP/a.$ext" "$T_TMP/b.$ext" && ok || bad "--layers 1 changes the $ext output"
  cmp -s "$T_TMP/ai.$ext" "$T_TMP/bi.$ext" && ok || bad "--layers 1 changes the $ext inner output"
done

# ranges, before reading (a missing input is not reached)
expect_rc 1 "layers 0" -- "$HEXBL" "$T_TMP/none.msh" -o "$T_TMP/x.msh" --layers 0
expect_rc 1 "layers 201" -- "$HEXBL" "$T_TMP/none.msh" -o "$T_TMP/x.msh" --layers 201
expect_rc 1 "layers not an integer" -- "$HEXBL" "$T_TMP/none.msh" -o "$T_TMP/x.msh" --layers 2.5
expect_rc 1 "growth 0" -- "$HEXBL" "$T_TMP/none.msh" -o "$T_TMP/x.msh" --growth 0
expect_rc 1 "growth nan" -- "$HEXBL" "$T_TMP/none.msh" -o "$T_TMP/x.msh" --growth nan
expect_rc 1 "first height negative" -- "$HEXBL" "$T_TMP/none.msh" -o "$T_TMP/x.msh" --first-height -1
expect_rc 1 "first height and thickness" -- "$HEXBL" "$T_TMP/none.msh" -o "$T_TMP/x.msh" --first-height 0.01 --thickness 0.1
expect_rc 0 "help" -- "$HEXBL" $C --help
grep -q -- "--layers N" "$T_TMP/out" && grep -q -- "--first-height" "$T_TMP/out" && grep -q -- "--growth G" "$T_TMP/out" && ok || bad "help lacks the layer options"

# 3 layers on the 6-quad cube: 24 wall quads x 3 stacked hexes
expect_rc 0 "cube 3 layers vtk" -- "$HEXBL" $C -o "$T_TMP/c3.vtk" --layers 3 --report "$T_TMP/c3.json" -q
grep -q '"hexes": 72,' "$T_TMP/c3.json" && ok || bad "cube: $(grep '"hexes"' "$T_TMP/c3.json")"
grep -q '"coverage": 1,' "$T_TMP/c3.json" && ok || bad "cube coverage: $(grep coverage "$T_TMP/c3.json")"
grep -q '"refined_valid": true' "$T_TMP/c3.json" && ok || bad "cube not validated"
grep -q '"layers": 3$' "$T_TMP/c3.json" && ok || bad "no layers key"
grep -q "^SCALARS layer int 1" "$T_TMP/c3.vtk" && ok || bad "no layer cell array"
# 24 hexes in each layer
for l in 1 2 3; do
  n=$(sed -n '/^SCALARS layer/,$p' "$T_TMP/c3.vtk" | tail -n +3 | grep -c "^$l\$")
  [ "$n" -eq 24 ] && ok || bad "layer $l has $n hexes"
done
# MSH: one physical group per layer, and our reader takes it back
expect_rc 0 "cube 3 layers msh" -- "$HEXBL" $C -o "$T_TMP/c3.msh" --layers 3 -q
for l in 1 2 3; do
  grep -q "\"layer_$l\"" "$T_TMP/c3.msh" && ok || bad "no physical group layer_$l"
done
expect_rc 0 "read back msh" -- "$HEXBL" convert "$T_TMP/c3.msh" "$T_TMP/c3b.vtk"
n=$(sed -n '/^CELL_TYPES/,/^CELL_DATA/p' "$T_TMP/c3b.vtk" | grep -c '^12$')
[ "$n" -eq 72 ] && ok || bad "msh read back: $n hexes"
expect_rc 0 "cube 3 layers msh22" -- "$HEXBL" $C -o "$T_TMP/c3_22.msh" --out-format msh22 --layers 3 -q
expect_rc 0 "read back msh22" -- "$HEXBL" convert "$T_TMP/c3_22.msh" "$T_TMP/c3c.vtk"
n=$(sed -n '/^CELL_TYPES/,/^CELL_DATA/p' "$T_TMP/c3c.vtk" | grep -c '^12$')
[ "$n" -eq 72 ] && ok || bad "msh22 read back: $n hexes"
# the inner surface of the refined layer is closed and outward
expect_rc 0 "inner of layers" -- "$HEXBL" $P -o "$T_TMP/p.msh" --layers 4 --inner "$T_TMP/pi.obj" -q
expect_rc 0 "inner valid" -- "$HEXBL" info --json "$T_TMP/pi.obj"
grep -q '"flipped": 0' "$T_TMP/out" && ok || bad "inner surface not outward: $(head -c 300 "$T_TMP/out")"
# --first-height: the total follows; the report gives what was asked
expect_rc 0 "first height" -- "$HEXBL" $C -o "$T_TMP/f.vtk" --layers 4 --growth 1.25 --first-height 0.01 --report "$T_TMP/f.json" -q
grep -q '"first_height_asked": 0.01,' "$T_TMP/f.json" && ok || bad "first height asked: $(grep first_height_asked "$T_TMP/f.json")"
# a curve fixed to valence 1 cannot be layered (an ear is a chord): usage error, exit 1
expect_rc 1 "valence 1 with layers" -- "$HEXBL" $D/tagged/pyramid.obj -o "$T_TMP/y.vtk" --layers 3 --fix-curve 1,2=1
grep -q "valence-1-with-layers" "$T_TMP/err" && ok || bad "no valence-1-with-layers error: $(cat "$T_TMP/err")"
# with Gmsh installed, Gmsh reads the layered file too
if command -v gmsh >/dev/null 2>&1; then
  expect_rc 0 "gmsh reads layers" -- gmsh -check "$T_TMP/c3.msh"
else
  skip "gmsh not installed: layered MSH not checked by Gmsh"
fi
done_tests
