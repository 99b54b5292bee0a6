/*
 * benchmesh.h -- surfaces built in code for the benchmarks (bench_layer, bench_constraints).
 */
#ifndef HBL_BENCHMESH_H
#define HBL_BENCHMESH_H

#include "hexbl.h"

#include <stdlib.h>
#include <string.h>

/* Unit cube, each side an s x s grid of quads, counter-clockwise seen from outside, side k
 * tagged k + 1. 0, or -1 when an allocation failed (free with hbl_soup_free either way). */
static inline int bench_cube_soup(int s, hbl_soup *out)
{
    memset(out, 0, sizeof *out);
    int64_t pps = (int64_t)(s + 1) * (s + 1), fps = (int64_t)s * s;
    out->n_points = 6 * pps;
    out->n_faces = 6 * fps;
    out->xyz = malloc((size_t)out->n_points * 3 * sizeof(double));
    out->face_off = malloc(((size_t)out->n_faces + 1) * sizeof(int64_t));
    out->face_vtx = malloc((size_t)out->n_faces * 4 * sizeof(int32_t));
    out->face_tag = malloc((size_t)out->n_faces * sizeof(int32_t));
    if (!out->xyz || !out->face_off || !out->face_vtx || !out->face_tag) return -1;
    /* origin, u, w with u x w outward */
    const double side[6][9] = {
        {0, 0, 0, 0, 0, 1, 0, 1, 0}, {1, 0, 0, 0, 1, 0, 0, 0, 1}, {0, 0, 0, 1, 0, 0, 0, 0, 1},
        {0, 1, 0, 0, 0, 1, 1, 0, 0}, {0, 0, 0, 0, 1, 0, 1, 0, 0}, {0, 0, 1, 1, 0, 0, 0, 1, 0}};
    int64_t p = 0, f = 0;
    for (int k = 0; k < 6; k++) {
        const double *o = side[k], *u = side[k] + 3, *w = side[k] + 6;
        int64_t base = p;
        for (int i = 0; i <= s; i++)
            for (int j = 0; j <= s; j++, p++)
                for (int c = 0; c < 3; c++)
                    out->xyz[3 * p + c] = o[c] + u[c] * (double)i / s + w[c] * (double)j / s;
        for (int i = 0; i < s; i++)
            for (int j = 0; j < s; j++, f++) {
                int32_t a = (int32_t)(base + (int64_t)i * (s + 1) + j);
                int32_t *q = out->face_vtx + 4 * f;
                q[0] = a;
                q[1] = a + (s + 1);
                q[2] = a + (s + 1) + 1;
                q[3] = a + 1;
                out->face_off[f] = 4 * f;
                out->face_tag[f] = k + 1;
            }
    }
    out->face_off[f] = 4 * f;
    return 0;
}

#endif
