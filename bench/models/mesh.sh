#!/bin/sh
# mesh.sh NAME H [ALG] [SUB]: NAME.msh (and Gmsh's log NAME.log) beside NAME.geo, a quad mesh
# by Gmsh: element size H, Mesh.Algorithm ALG (default 6), SubdivisionAlgorithm SUB (default 1).
# NAME is a path without the .geo (sh bench/models/mesh.sh bench/models/elbow 0.25).
n=$1; h=$2; alg=${3:-6}; sub=${4:-1}
gmsh -2 $n.geo -format msh41 -o $n.msh -setnumber Mesh.MeshSizeMax $h -setnumber Mesh.MeshSizeMin $(awk "BEGIN { print $h * 0.2 }") \
  -setnumber Mesh.MeshSizeFromPoints 0 -setnumber Mesh.MeshSizeExtendFromBoundary 0 -setnumber Mesh.Algorithm $alg -setnumber Mesh.RecombineAll 1 \
  -setnumber Mesh.RecombinationAlgorithm 1 -setnumber Mesh.SubdivisionAlgorithm $sub -setnumber Mesh.Smoothing 5 > $n.log 2>&1 || echo "FAIL $n"
