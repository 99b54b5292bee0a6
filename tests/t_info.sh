#!/bin/sh
# hexbl info: counts and JSON keys on shipped meshes; every refusal kind on crafted files
# exits 2 with one 'error: <kind>:' line naming the file; repairs are reported, not refused.
. tests/sh_harness.sh
D=tests/data

expect_rc 0 "help" -- "$HEXBL" --help
expect_rc 0 "version" -- "$HEXBL" --version
grep -q "^hexbl [0-9]" "$T_TMP/out" && ok || bad "version line: $(cat "$T_TMP/out")"
expect_rc 1 "no command" -- "$HEXBL"
expect_rc 1 "unknown command" -- "$HEXBL" frobnicate
expect_rc 1 "info without file" -- "$HEXBL" info
expect_rc 1 "info unknown option" -- "$HEXBL" info --bogus $D/surf_cube.obj
expect_rc 0 "info help" -- "$HEXBL" info --help

# counts of the unit cube, as JSON
expect_rc 0 "info json cube" -- "$HEXBL" info --json $D/surf_cube.obj
j=$(cat "$T_TMP/out")
for kv in '"vertices": 8' '"edges": 12' '"faces": 6' '"triangles": 0' '"quads": 6' \
          '"components": 1' '"genus": \[0\]' '"flipped": 0' '"merged": 0' \
          '"edges_convex": 12' '"edges_flat": 0' '"edges_concave": 0'; do
  echo "$j" | grep -q "$kv" && ok || bad "cube json lacks $kv: $j"
done
# the quad SICN of a unit square is exactly 1
echo "$j" | grep -q '"quad_sicn_min": 1,' && ok || bad "cube SICN: $j"

# repairs: reversed faces are flipped back and reported
expect_rc 0 "info flipped" -- "$HEXBL" info --json $D/surf_flipped.obj
grep -q '"flipped": 2' "$T_TMP/out" && ok || bad "flipped count: $(cat "$T_TMP/out")"
expect_rc 0 "info inward" -- "$HEXBL" info --json $D/surf_inward.obj
grep -q '"flipped": 6' "$T_TMP/out" && ok || bad "inward count: $(cat "$T_TMP/out")"
# the 6-quad cube written with one point per face corner merges to 8 vertices
expect_rc 0 "info text pyramid" -- "$HEXBL" info $D/tiny_schneiders_pyramid_16q.msh
grep -q "^vertices    18" "$T_TMP/out" && ok || bad "pyramid text: $(head -3 "$T_TMP/out")"

# refusals: exit 2, one error line with the kind and the file name
check_refusal() { # file kind
  expect_rc 2 "refuse $1" -- "$HEXBL" info "$D/$1"
  n=$(wc -l < "$T_TMP/err")
  if grep -q "^error: $2: .*$1" "$T_TMP/err" && [ "$n" -eq 1 ]; then ok
  else bad "$1: expected one 'error: $2: ...$1...' line, got: $(cat "$T_TMP/err")"; fi
}
check_refusal surf_open.obj open-edge
check_refusal surf_nonmanifold_edge.obj non-manifold-edge
check_refusal surf_nonmanifold_vertex.obj non-manifold-vertex
check_refusal surf_degenerate_face.obj degenerate-face
check_refusal surf_zero_area.obj zero-area-face
check_refusal surf_nan.obj nan-coordinate
check_refusal surf_bad_index.obj bad-index
check_refusal surf_duplicate_face.obj duplicate-face
# the refusal names the file line of the face (line 10 holds face 1 of surf_open.obj)
expect_rc 2 "open edge line" -- "$HEXBL" info $D/surf_open.obj
grep -q "surf_open.obj:10: face 1" "$T_TMP/err" && ok || bad "open edge place: $(cat "$T_TMP/err")"
expect_rc 2 "missing file" -- "$HEXBL" info $D/does_not_exist.obj
grep -q "^error: cannot-open:" "$T_TMP/err" && ok || bad "missing file message: $(cat "$T_TMP/err")"
expect_rc 1 "unknown extension" -- "$HEXBL" info README.md
expect_rc 0 "format override" -- "$HEXBL" info --format obj $D/surf_cube.obj
done_tests
