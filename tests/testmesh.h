/*
 * testmesh.h -- surfaces built in code for tests (no files needed).
 *
 * voxel_soup: the boundary of a union of unit voxels on an integer grid, each voxel face
 * subdivided into s x s quads, oriented outward (counter-clockwise seen from outside).
 * Points are emitted per face (duplicated along face borders), so building a surface also
 * exercises the exact-position merge. With the right voxel sets this gives a cube, an
 * L-block, a box with an inner cavity (two nested components), a torus (genus 1), two
 * cubes touching at a vertex (non-manifold vertex) or along an edge (non-manifold edge).
 */
#ifndef HBL_TESTMESH_H
#define HBL_TESTMESH_H

#include "hexbl.h"

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

typedef struct tm_builder {
    hbl_soup *s;
    int64_t pcap, fcap, ccap, tcap;
} tm_builder;

static int tm_grow(void **p, int64_t *cap, int64_t need, size_t size)
{
    if (need <= *cap) return 0;
    int64_t nc = *cap ? *cap : 64;
    while (nc < need) nc *= 2;
    void *q = realloc(*p, (size_t)nc * size);
    if (!q) return -1;
    *p = q;
    *cap = nc;
    return 0;
}

static int32_t tm_point(tm_builder *b, double x, double y, double z)
{
    hbl_soup *s = b->s;
    if (tm_grow((void **)&s->xyz, &b->pcap, 3 * (s->n_points + 1), sizeof(double))) abort();
    s->xyz[3 * s->n_points] = x;
    s->xyz[3 * s->n_points + 1] = y;
    s->xyz[3 * s->n_points + 2] = z;
    return (int32_t)s->n_points++;
}

/* Append a face with n corners given as point ids, tag t. */
static void tm_face(tm_builder *b, int n, const int32_t *v, int32_t tag)
{
    hbl_soup *s = b->s;
    if (tm_grow((void **)&s->face_tag, &b->tcap, s->n_faces + 1, sizeof(int32_t))) abort();
    if (tm_grow((void **)&s->face_off, &b->fcap, s->n_faces + 2, sizeof(int64_t))) abort();
    if (s->n_faces == 0) s->face_off[0] = 0;
    int64_t o = s->face_off[s->n_faces];
    if (tm_grow((void **)&s->face_vtx, &b->ccap, o + n, sizeof(int32_t))) abort();
    for (int k = 0; k < n; k++) s->face_vtx[o + k] = v[k];
    s->face_tag[s->n_faces] = tag;
    s->face_off[s->n_faces + 1] = o + n;
    s->n_faces++;
}

/* Emit the s x s subdivided unit square at origin o spanned by unit axes u, w (counter-
 * clockwise about u x w). */
static void tm_square(tm_builder *b, const double *o, const double *u, const double *w, int sub,
                      int32_t tag)
{
    for (int i = 0; i < sub; i++)
        for (int j = 0; j < sub; j++) {
            int32_t v[4];
            const int di[4] = {0, 1, 1, 0}, dj[4] = {0, 0, 1, 1};
            for (int k = 0; k < 4; k++) {
                double a = (double)(i + di[k]) / sub, c = (double)(j + dj[k]) / sub;
                v[k] = tm_point(b, o[0] + a * u[0] + c * w[0], o[1] + a * u[1] + c * w[1],
                                o[2] + a * u[2] + c * w[2]);
            }
            tm_face(b, 4, v, tag);
        }
}

/* filled(x,y,z) over [0,nx)x[0,ny)x[0,nz); faces between filled and empty cells. */
static void voxel_soup(hbl_soup *out, int nx, int ny, int nz, const unsigned char *filled, int sub)
{
    memset(out, 0, sizeof *out);
    tm_builder b = {out, 0, 0, 0, 0};
#define TM_FILLED(x, y, z)                                                                   \
    ((x) >= 0 && (y) >= 0 && (z) >= 0 && (x) < nx && (y) < ny && (z) < nz &&                 \
     filled[((z) * ny + (y)) * nx + (x)])
    for (int z = 0; z < nz; z++)
        for (int y = 0; y < ny; y++)
            for (int x = 0; x < nx; x++) {
                if (!TM_FILLED(x, y, z)) continue;
                double X = x, Y = y, Z = z;
                /* for each of the 6 directions: origin and in-plane axes with u x w outward */
                if (!TM_FILLED(x - 1, y, z)) {
                    double o[3] = {X, Y, Z}, u[3] = {0, 0, 1}, w[3] = {0, 1, 0};
                    tm_square(&b, o, u, w, sub, 1);
                }
                if (!TM_FILLED(x + 1, y, z)) {
                    double o[3] = {X + 1, Y, Z}, u[3] = {0, 1, 0}, w[3] = {0, 0, 1};
                    tm_square(&b, o, u, w, sub, 2);
                }
                if (!TM_FILLED(x, y - 1, z)) {
                    double o[3] = {X, Y, Z}, u[3] = {1, 0, 0}, w[3] = {0, 0, 1};
                    tm_square(&b, o, u, w, sub, 3);
                }
                if (!TM_FILLED(x, y + 1, z)) {
                    double o[3] = {X, Y + 1, Z}, u[3] = {0, 0, 1}, w[3] = {1, 0, 0};
                    tm_square(&b, o, u, w, sub, 4);
                }
                if (!TM_FILLED(x, y, z - 1)) {
                    double o[3] = {X, Y, Z}, u[3] = {0, 1, 0}, w[3] = {1, 0, 0};
                    tm_square(&b, o, u, w, sub, 5);
                }
                if (!TM_FILLED(x, y, z + 1)) {
                    double o[3] = {X, Y, Z + 1}, u[3] = {1, 0, 0}, w[3] = {0, 1, 0};
                    tm_square(&b, o, u, w, sub, 6);
                }
            }
#undef TM_FILLED
    if (out->n_faces == 0) {
        out->face_off = calloc(1, sizeof(int64_t));
    }
}

static void tm_cube(hbl_soup *out, int sub)
{
    unsigned char f[1] = {1};
    voxel_soup(out, 1, 1, 1, f, sub);
}

/* L-block: 2x2x1 voxels minus one, extruded in z. Concave vertical edge at (1,1,z). */
static void tm_lblock(hbl_soup *out, int sub)
{
    unsigned char f[4] = {1, 1, 1, 0};
    voxel_soup(out, 2, 2, 1, f, sub);
}

/* Square pyramid: base [-a/2,a/2]^2 at z=0 as one quad, apex (0,0,h), 4 triangles. */
static void tm_pyramid(hbl_soup *out, double a, double h)
{
    memset(out, 0, sizeof *out);
    tm_builder b = {out, 0, 0, 0, 0};
    double r = a / 2;
    int32_t p0 = tm_point(&b, -r, -r, 0), p1 = tm_point(&b, r, -r, 0);
    int32_t p2 = tm_point(&b, r, r, 0), p3 = tm_point(&b, -r, r, 0);
    int32_t ap = tm_point(&b, 0, 0, h);
    int32_t base[4] = {p0, p3, p2, p1}; /* seen from below (outside): counter-clockwise */
    tm_face(&b, 4, base, 1);
    int32_t t0[3] = {p0, p1, ap}, t1[3] = {p1, p2, ap}, t2[3] = {p2, p3, ap}, t3[3] = {p3, p0, ap};
    tm_face(&b, 3, t0, 2);
    tm_face(&b, 3, t1, 2);
    tm_face(&b, 3, t2, 2);
    tm_face(&b, 3, t3, 2);
}

/* Reverse the corner order of face f of a soup (to test orientation repair). */
static void tm_flip(hbl_soup *s, int64_t f)
{
    int64_t o = s->face_off[f], n = s->face_off[f + 1] - o;
    for (int64_t i = 0, j = n - 1; i < j; i++, j--) {
        int32_t t = s->face_vtx[o + i];
        s->face_vtx[o + i] = s->face_vtx[o + j];
        s->face_vtx[o + j] = t;
    }
}

#endif
