#!/bin/sh
# gen_cone.sh N [poly|tri] > cone.obj -- a closed cone whose apex is a fan of valence N
# (t_fan.sh, bench_fan.sh): a high-valence vertex whose N long sliver faces stress the
# overlap checks, the placement and the untangler.
#   poly: a rim of N vertices on the unit circle, N side triangles and one N-gon base
#         (the main job splits it into N quads around its face node: a second fan);
#   tri:  the same side and N base triangles around a base centre (valence N too).
n=${1:-2000}; kind=${2:-poly}
awk -v n="$n" -v kind="$kind" 'BEGIN {
  pi = atan2(0, -1)
  printf "# %s cone, apex of valence %d\n", kind, n
  printf "v 0 0 1\n"                              # 1: apex
  for (i = 0; i < n; i++)                         # 2 .. n+1: rim
    printf "v %.17g %.17g 0\n", cos(2 * pi * i / n), sin(2 * pi * i / n)
  if (kind == "tri") printf "v 0 0 0\n"           # n+2: base centre
  for (i = 0; i < n; i++) {                       # counter-clockwise seen from outside
    a = 2 + i; b = 2 + (i + 1) % n
    printf "f 1 %d %d\n", a, b
    if (kind == "tri") printf "f %d %d %d\n", n + 2, b, a
  }
  if (kind != "tri") {
    printf "f"
    for (i = n - 1; i >= 0; i--) printf " %d", 2 + i
    printf "\n"
  }
}'
