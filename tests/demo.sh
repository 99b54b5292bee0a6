#!/bin/sh
# make demo: run hexbl on a mesh shipped in tests/data and show what it did.
B=${1:-build}
set -e
echo "\$ $B/hexbl info tests/data/cube_2x2.msh"
"$B/hexbl" info tests/data/cube_2x2.msh
