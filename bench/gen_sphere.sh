#!/bin/sh
# gen_sphere.sh N > sphere.obj -- a quad sphere: the cube [-1, 1]^3 with an N x N grid on
# each face, projected onto the unit sphere (6 N^2 quads, 6 N^2 + 2 vertices; N = 183:
# 200,934 quads, the 803,736-hex sphere of issue 15 item 5). Shared edge and corner
# vertices are written once per face and merged by the reader (the same bits).
n=${1:-183}
awk -v n="$n" '
# |p| summed smallest square first: the same bits for a point written by two faces (its
# coordinates permuted or negated), so that the reader merges it
function norm(x, y, z,   a, b, c, t) {
  a = x * x; b = y * y; c = z * z
  if (a > b) { t = a; a = b; b = t }
  if (b > c) { t = b; b = c; c = t }
  if (a > b) { t = a; a = b; b = t }
  return sqrt((a + b) + c)
}
BEGIN {
  nv = 0
  for (f = 0; f < 6; f++) {
    ax = int(f / 2); s = (f % 2) ? 1 : -1        # face normal: s e_ax
    for (j = 0; j <= n; j++) for (i = 0; i <= n; i++) {
      u = (2 * i - n) / n; w = (2 * j - n) / n    # exactly symmetric: -u is (2 (n - i) - n) / n
      if (ax == 0) { x = s; y = u * s; z = w }   # (u, w) oriented so that the quads face out
      if (ax == 1) { y = s; z = u * s; x = w }
      if (ax == 2) { z = s; x = u * s; y = w }
      r = norm(x, y, z)
      printf "v %.17g %.17g %.17g\n", x / r, y / r, z / r
    }
    for (j = 0; j < n; j++) for (i = 0; i < n; i++) {
      a = nv + j * (n + 1) + i + 1
      printf "f %d %d %d %d\n", a, a + 1, a + n + 2, a + n + 1
    }
    nv += (n + 1) * (n + 1)
  }
}'
