#!/bin/sh
# hexbl layer with the geometry stage (place.c): the summary reports the quality figures
# and no inverted hex or overlap on tests/data meshes (extrusion and solver valences);
# --no-geometry keeps the provisional positions (other bytes, no geometry figures);
# bad thickness values are usage errors; same input, same output bytes.
. tests/sh_harness.sh
D=tests/data

for f in own_lblock_tri.msh tiny_schneiders_pyramid_64q.msh structured_cube_864q.msh; do
  for v in extrude solve; do
    expect_rc 0 "layer $f $v" -- "$HEXBL" layer $D/$f -o "$T_TMP/g.msh" --valences $v --check
    grep -q "geometry: SICN min" "$T_TMP/out" && ok || bad "$f $v: no quality figures: $(cat "$T_TMP/out")"
    grep -q " 0 inverted, 0 overlaps" "$T_TMP/out" && ok || bad "$f $v: $(cat "$T_TMP/out")"
  done
done

C=$D/structured_cube_864q.msh
expect_rc 0 "geometry run" -- "$HEXBL" layer $C -o "$T_TMP/a.vtk"
expect_rc 0 "geometry rerun" -- "$HEXBL" layer $C -o "$T_TMP/b.vtk"
cmp -s "$T_TMP/a.vtk" "$T_TMP/b.vtk" && ok || bad "geometry output not deterministic"
expect_rc 0 "no geometry" -- "$HEXBL" layer $C -o "$T_TMP/p.vtk" --no-geometry
grep -q "geometry:" "$T_TMP/out" && bad "--no-geometry printed geometry figures" || ok
cmp -s "$T_TMP/a.vtk" "$T_TMP/p.vtk" && bad "--no-geometry wrote the placed positions" || ok
expect_rc 0 "absolute thickness" -- "$HEXBL" layer $C -o "$T_TMP/t.vtk" --thickness 0.01
grep -q " 0 inverted, 0 overlaps" "$T_TMP/out" && ok || bad "thickness 0.01: $(cat "$T_TMP/out")"
cmp -s "$T_TMP/a.vtk" "$T_TMP/t.vtk" && bad "--thickness changed nothing" || ok
expect_rc 0 "thickness ratio" -- "$HEXBL" layer $C -o "$T_TMP/r.vtk" --thickness-ratio 0.2
cmp -s "$T_TMP/a.vtk" "$T_TMP/r.vtk" && bad "--thickness-ratio changed nothing" || ok

expect_rc 1 "negative thickness" -- "$HEXBL" layer $C -o "$T_TMP/x.msh" --thickness -1
expect_rc 1 "zero ratio" -- "$HEXBL" layer $C -o "$T_TMP/x.msh" --thickness-ratio 0
expect_rc 1 "thickness not a number" -- "$HEXBL" layer $C -o "$T_TMP/x.msh" --thickness abc
done_tests
