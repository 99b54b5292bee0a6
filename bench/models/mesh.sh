#!/bin/sh
# mesh.sh NAME H [ALG] [SUB]: NAME.msh, a quad mesh of NAME.geo (in the current folder) by
# Gmsh: element size H, Mesh.Algorithm ALG (default 6), SubdivisionAlgorithm SUB (default 1)
n=$1; h=$2; alg=${3:-6}; sub=${4:-1}
gmsh -2 $n.geo -format msh41 -o $n.msh -setnumber Mesh.MeshSizeMax $h -setnumber Mesh.MeshSizeMin $(echo "$h*0.2" | bc -l) \
  -setnumber Mesh.MeshSizeFromPoints 0 -setnumber Mesh.MeshSizeExtendFromBoundary 0 -setnumber Mesh.Algorithm $alg -setnumber Mesh.RecombineAll 1 \
  -setnumber Mesh.RecombinationAlgorithm 1 -setnumber Mesh.SubdivisionAlgorithm $sub -setnumber Mesh.Smoothing 5 > $n.log 2>&1 || echo "FAIL $n"
