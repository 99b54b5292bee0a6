#!/bin/sh
# t_fan.sh -- issue 15 item 6 through the binary: a cone whose apex has valence 2000 (2000
# sliver triangles over a 2000-gon base, tests/gen_cone.sh) gets a valid layer: exit 0 with
# --strict (no inverted hex, no overlap, no node outside left), the report says valid,
# every hex is written and the inner surface reads back. No timing here: bench_fan.sh
# times it (make bench).
. tests/sh_harness.sh
T=$T_TMP
if ! command -v awk >/dev/null 2>&1; then
  skip "awk not found: no cone generated"
  done_tests; exit $?
fi
sh tests/gen_cone.sh 2000 poly >"$T/cone.obj"
expect_rc 0 "cone of valence 2000" -- "$HEXBL" "$T/cone.obj" -o "$T/out.msh" \
  --inner "$T/inner.msh" --report "$T/r.json" --strict -q
grep -q '^    "valid": true,$' "$T/r.json" && ok || bad "cone: the report does not say valid"
for k in inverted overlaps outside_nodes; do
  grep -q "^    \"$k\": 0,\$" "$T/r.json" && ok || bad "cone: $k is not 0 ($(grep "\"$k\"" "$T/r.json" | head -n 1))"
done
hexes=$(sed -n 's/^    "hexes": \([0-9]*\),$/\1/p' "$T/r.json" | head -n 1)
[ "${hexes:-0}" -ge 8000 ] && ok || bad "cone: $hexes hexes, expected 8000 (3 per side triangle, 1 per base quad)"
expect_rc 0 "cone: inner surface reads back" -- "$HEXBL" info "$T/inner.msh"
done_tests
