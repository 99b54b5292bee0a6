#!/bin/sh
# The main job `hexbl IN -o OUT --report R.json` on the tests/data meshes and a few corpus
# meshes (skipped without ../shared/corpus): one row per mesh with the report's stage
# times (read, surface, ideal, solve, layer, validate, geometry, extrusion comparison,
# write, total, seconds) and sizes. make bench-corpus runs the whole corpus experiment.
B=${1:-build/bench}
tmp=$(mktemp -d "${TMPDIR:-/tmp}/hexbl-bench-XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
# value of a key at the given indentation (4: members of the top-level objects)
val() { sed -n "s/^    \"$2\": \\([^,]*\\),\\{0,1\\}\$/\\1/p" "$1" | head -n 1; }
stage() { sed -n "/^  \"stages\": {/,/^  }/s/^    \"$2\": \\([^,]*\\),\\{0,1\\}\$/\\1/p" "$1"; }
printf 'mesh\tfaces\thexes\tsubproblems\tread\tsurface\tideal\tsolve\tlayer\tvalidate\tgeometry\textrusion\twrite\ttotal\n'
set -- tests/data/tiny_schneiders_pyramid_64q.msh tests/data/structured_cube_864q.msh \
  tests/data/own_skijump.msh tests/data/own_pyramid_trisplit.msh
for f in own_cylinder.msh own_lblock.msh hexme_s07_notch.msh; do
  [ -f "../shared/corpus/$f" ] && set -- "$@" "../shared/corpus/$f"
done
[ -d ../shared/corpus ] || echo "corpus: ../shared/corpus not found, only tests/data meshes" >&2
for m in "$@"; do
  "$B/hexbl" "$m" -o "$tmp/out.msh" --report "$tmp/r.json" -q || { echo "$m: exit $?"; continue; }
  printf '%s\t%s\t%s\t%s' "${m##*/}" "$(val "$tmp/r.json" surface_faces)" \
    "$(val "$tmp/r.json" hexes)" "$(val "$tmp/r.json" subproblems)"
  for s in read surface ideal solve layer validate geometry extrusion_comparison write total; do
    printf '\t%.4f' "$(stage "$tmp/r.json" $s | sed 's/null/0/')"
  done
  printf '\n'
done
