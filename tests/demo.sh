#!/bin/sh
# make demo: run the main job of hexbl on a mesh shipped in tests/data and show what it did.
# The Schneiders pyramid of the paper's Fig. 10 (64 quads): its apex is a non-grid-like
# corner (four convex ridges meet, and no disk triangulation has boundary valences
# 1,1,1,1), so the layer needs the integer solver. Output goes to a temporary folder that
# is listed, then removed.
B=${1:-build}
set -e
M=tests/data/tiny_schneiders_pyramid_64q.msh
out=$(mktemp -d "${TMPDIR:-/tmp}/hexbl-demo-XXXXXX")
trap 'rm -rf "$out"' EXIT
echo "\$ hexbl $M -o $out/pyramid_layer.msh --inner $out/inner.msh --report $out/report.json"
"$B/hexbl" "$M" -o "$out/pyramid_layer.msh" --inner "$out/inner.msh" --report "$out/report.json"
echo
echo "\$ sed -n '/\"summary\"/,/}/p' $out/report.json   (the flat summary of the JSON report)"
sed -n '/"summary"/,/}/p' "$out/report.json"
echo
echo "\$ hexbl info $out/inner.msh   (the inner surface Q_I, to be filled with tets)"
"$B/hexbl" info "$out/inner.msh" | head -6
echo
ls -l "$out"
