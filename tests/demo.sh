#!/bin/sh
# make demo: run hexbl on a mesh shipped in tests/data and show what it did.
B=${1:-build}
set -e
echo "\$ $B/hexbl info tests/data/tiny_schneiders_pyramid_64q.msh"
"$B/hexbl" info tests/data/tiny_schneiders_pyramid_64q.msh
