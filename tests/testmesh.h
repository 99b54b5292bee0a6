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

#include <math.h>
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

static inline void tm_cube(hbl_soup *out, int sub)
{
    unsigned char f[1] = {1};
    voxel_soup(out, 1, 1, 1, f, sub);
}

/* L-block: 2x2x1 voxels minus one, extruded in z. Concave vertical edge at (1,1,z). */
static inline void tm_lblock(hbl_soup *out, int sub)
{
    unsigned char f[4] = {1, 1, 1, 0};
    voxel_soup(out, 2, 2, 1, f, sub);
}

/* Square pyramid: base [-a/2,a/2]^2 at z=0 as one quad, apex (0,0,h), 4 triangles. */
static inline void tm_pyramid(hbl_soup *out, double a, double h)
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

/* Retag every face of a soup by its centroid: face_tag[f] = tag_of(centroid, user).
 * Builds CAD-like entities (one tag per geometric side) on the surfaces above. */
static inline void tm_tag_faces(hbl_soup *s, int32_t (*tag_of)(const double c[3], void *user),
                                void *user)
{
    for (int64_t f = 0; f < s->n_faces; f++) {
        double c[3] = {0, 0, 0};
        int64_t o = s->face_off[f], n = s->face_off[f + 1] - o;
        for (int64_t k = 0; k < n; k++)
            for (int i = 0; i < 3; i++) c[i] += s->xyz[3 * (int64_t)s->face_vtx[o + k] + i] / (double)n;
        s->face_tag[f] = tag_of(c, user);
    }
}

/* Reverse the corner order of face f of a soup (to test orientation repair). */
static inline void tm_flip(hbl_soup *s, int64_t f)
{
    int64_t o = s->face_off[f], n = s->face_off[f + 1] - o;
    for (int64_t i = 0, j = n - 1; i < j; i++, j--) {
        int32_t t = s->face_vtx[o + i];
        s->face_vtx[o + i] = s->face_vtx[o + j];
        s->face_vtx[o + j] = t;
    }
}


/* Split every quad of a soup into two triangles along its 0-2 diagonal (same orientation):
 * a triangle-only surface. Other polygons are kept. */
static inline void tm_triangulate(hbl_soup *s)
{
    hbl_soup t;
    memset(&t, 0, sizeof t);
    tm_builder b = {&t, 0, 0, 0, 0};
    for (int64_t i = 0; i < s->n_points; i++)
        tm_point(&b, s->xyz[3 * i], s->xyz[3 * i + 1], s->xyz[3 * i + 2]);
    for (int64_t f = 0; f < s->n_faces; f++) {
        int64_t o = s->face_off[f], n = s->face_off[f + 1] - o;
        const int32_t *v = s->face_vtx + o;
        int32_t tag = s->face_tag ? s->face_tag[f] : 0;
        if (n == 4) {
            int32_t a[3] = {v[0], v[1], v[2]}, c[3] = {v[0], v[2], v[3]};
            tm_face(&b, 3, a, tag);
            tm_face(&b, 3, c, tag);
        } else {
            tm_face(&b, (int)n, v, tag);
        }
    }
    hbl_soup_free(s);
    *s = t;
}

/* Square pyramid (base [-a/2,a/2]^2 at z=0, apex at height h) with every triangle split
 * into 3 quads (corner, edge midpoints, centroid) and the base into 4: 16 quads, the
 * Schneiders-pyramid surface. */
static inline void tm_pyramid_split(hbl_soup *out, double a, double h)
{
    memset(out, 0, sizeof *out);
    tm_builder b = {out, 0, 0, 0, 0};
    double r = a / 2;
    double P[5][3] = {{-r, -r, 0}, {r, -r, 0}, {r, r, 0}, {-r, r, 0}, {0, 0, h}};
    int32_t id[5];
    for (int i = 0; i < 5; i++) id[i] = tm_point(&b, P[i][0], P[i][1], P[i][2]);
    /* points of a triangle (i, j, k) split: its corners, midpoints, centroid */
    const int tri[4][3] = {{0, 1, 4}, {1, 2, 4}, {2, 3, 4}, {3, 0, 4}};
    int32_t mid[5][5];
    for (int i = 0; i < 5; i++)
        for (int j = 0; j < 5; j++) mid[i][j] = -1;
    for (int i = 0; i < 5; i++)
        for (int j = i + 1; j < 5; j++) {
            int used = (j == 4) || (j == i + 1) || (i == 0 && j == 3);
            if (!used) continue;
            mid[i][j] = mid[j][i] = tm_point(&b, (P[i][0] + P[j][0]) / 2, (P[i][1] + P[j][1]) / 2,
                                             (P[i][2] + P[j][2]) / 2);
        }
    for (int t = 0; t < 4; t++) {
        const int *c = tri[t];
        double g[3];
        for (int k = 0; k < 3; k++) g[k] = (P[c[0]][k] + P[c[1]][k] + P[c[2]][k]) / 3;
        int32_t ctr = tm_point(&b, g[0], g[1], g[2]);
        for (int k = 0; k < 3; k++) {
            int p = c[(k + 2) % 3], v = c[k], q = c[(k + 1) % 3];
            int32_t quad[4] = {id[v], mid[v][q], ctr, mid[p][v]};
            tm_face(&b, 4, quad, 2);
        }
    }
    /* base, seen from below: corners 0, 3, 2, 1 counter-clockwise */
    int32_t o = tm_point(&b, 0, 0, 0);
    const int base[4] = {0, 3, 2, 1};
    for (int k = 0; k < 4; k++) {
        int p = base[(k + 3) % 4], v = base[k], q = base[(k + 1) % 4];
        int32_t quad[4] = {id[v], mid[v][q], o, mid[p][v]};
        tm_face(&b, 4, quad, 1);
    }
}

/* Ring of 8 voxels around a hole (a genus-1 solid), each voxel side split sub x sub. */
static inline void tm_torus(hbl_soup *out, int sub)
{
    unsigned char f[9] = {1, 1, 1, 1, 0, 1, 1, 1, 1};
    voxel_soup(out, 3, 3, 1, f, sub);
}

/* 3x3x3 voxels minus the centre: an outer shell and a cavity shell (two components). */
static inline void tm_cavity_box(hbl_soup *out, int sub)
{
    unsigned char f[27];
    for (int i = 0; i < 27; i++) f[i] = i != 13;
    voxel_soup(out, 3, 3, 3, f, sub);
}


/* Regular octahedron with vertices at +-r on the axes: 8 triangles, every dihedral angle
 * 109.5 degrees. */
static inline void tm_octahedron(hbl_soup *out, double r)
{
    memset(out, 0, sizeof *out);
    tm_builder b = {out, 0, 0, 0, 0};
    int32_t px = tm_point(&b, r, 0, 0), nx = tm_point(&b, -r, 0, 0);
    int32_t py = tm_point(&b, 0, r, 0), ny = tm_point(&b, 0, -r, 0);
    int32_t pz = tm_point(&b, 0, 0, r), nz = tm_point(&b, 0, 0, -r);
    int32_t ring[4] = {px, py, nx, ny}; /* counter-clockwise about +z */
    for (int k = 0; k < 4; k++) {
        int32_t up[3] = {ring[k], ring[(k + 1) % 4], pz};
        int32_t dn[3] = {ring[(k + 1) % 4], ring[k], nz};
        tm_face(&b, 3, up, 1);
        tm_face(&b, 3, dn, 1);
    }
}

/* Hex h (8 node ids into xyz, Gmsh order) has a corner with det <= 0: counted here with our
 * own corner edges, independently of quality.c. */
static inline int tm_hex_inverted(const double *xyz, const int32_t *h)
{
    static const int corner[8][4] = {{0, 1, 3, 4}, {1, 2, 0, 5}, {2, 3, 1, 6}, {3, 0, 2, 7},
                                     {4, 7, 5, 0}, {5, 4, 6, 1}, {6, 5, 7, 2}, {7, 6, 4, 3}};
    for (int c = 0; c < 8; c++) {
        double e[3][3];
        for (int k = 0; k < 3; k++)
            for (int j = 0; j < 3; j++)
                e[k][j] = xyz[3 * (int64_t)h[corner[c][k + 1]] + j] - xyz[3 * (int64_t)h[c] + j];
        double det = e[0][0] * (e[1][1] * e[2][2] - e[1][2] * e[2][1]) -
                     e[0][1] * (e[1][0] * e[2][2] - e[1][2] * e[2][0]) +
                     e[0][2] * (e[1][0] * e[2][1] - e[1][1] * e[2][0]);
        if (!(det > 0)) return 1;
    }
    return 0;
}

/* Every vertex sequence of valences n[] (star order) has a disk triangulation, checked
 * against the tables (hbl_disk_realizable), not the solver. */
static inline int tm_all_vertices_realizable(const hbl_surface *s, const int8_t *n)
{
    int buf[256];
    for (int32_t v = 0; v < s->nv; v++) {
        int64_t o = s->star_off[v], m = s->star_off[v + 1] - o;
        if (m > 256) return 0;
        for (int64_t k = 0; k < m; k++) buf[k] = n[s->star_edge[o + k]];
        /* a two-edge vertex (digon): equal valences, at least 2 */
        if (m == 2 ? !(buf[0] == buf[1] && buf[0] >= 2) : !hbl_disk_realizable((int)m, buf))
            return 0;
    }
    return 1;
}

/* ---- boxes (overlap tests) ---------------------------------------------------------------- */

/* Append the boundary of the box [lo, hi] to b, side a of it split n[b] x n[c] along the
 * two other axes (b, c) = (a + 1, a + 2) mod 3. Outward (counter-clockwise seen from
 * outside) unless inward: then every face is reversed, which makes the box a cavity when it
 * lies inside another one. Corner coordinates are computed by one expression per axis, so
 * faces meet at bitwise equal points. */
static inline void tm_box_add(tm_builder *b, const double lo[3], const double hi[3],
                              const int n[3], int inward, int32_t tag)
{
    for (int a = 0; a < 3; a++)
        for (int side = 0; side < 2; side++) {
            int u = (a + 1) % 3, w = (a + 2) % 3;
            if (side == 0) { /* normal -e_a: (e_w, e_u) is counter-clockwise seen from it */
                int t = u;
                u = w;
                w = t;
            }
            for (int i = 0; i < n[u]; i++)
                for (int j = 0; j < n[w]; j++) {
                    int32_t v[4];
                    const int di[4] = {0, 1, 1, 0}, dj[4] = {0, 0, 1, 1};
                    for (int k = 0; k < 4; k++) {
                        double x[3];
                        x[a] = side ? hi[a] : lo[a];
                        x[u] = lo[u] + (hi[u] - lo[u]) * (double)(i + di[k]) / n[u];
                        x[w] = lo[w] + (hi[w] - lo[w]) * (double)(j + dj[k]) / n[w];
                        v[k] = tm_point(b, x[0], x[1], x[2]);
                    }
                    if (inward) {
                        int32_t t = v[1];
                        v[1] = v[3];
                        v[3] = t;
                    }
                    tm_face(b, 4, v, tag);
                }
        }
}

/* One box [0, sx] x [0, sy] x [0, sz] split n[] (a slab when sz is small). */
static inline void tm_box(hbl_soup *out, double sx, double sy, double sz, const int n[3])
{
    memset(out, 0, sizeof *out);
    tm_builder b = {out, 0, 0, 0, 0};
    double lo[3] = {0, 0, 0}, hi[3] = {sx, sy, sz};
    tm_box_add(&b, lo, hi, n, 0, 1);
}

/* Two unit cubes side by side along x, gap apart (two components), each side split sub. */
static inline void tm_two_cubes(hbl_soup *out, double gap, int sub)
{
    memset(out, 0, sizeof *out);
    tm_builder b = {out, 0, 0, 0, 0};
    int n[3] = {sub, sub, sub};
    double lo1[3] = {0, 0, 0}, hi1[3] = {1, 1, 1};
    double lo2[3] = {1 + gap, 0, 0}, hi2[3] = {2 + gap, 1, 1};
    tm_box_add(&b, lo1, hi1, n, 0, 1);
    tm_box_add(&b, lo2, hi2, n, 0, 2);
}

/* The unit cube with a cubic cavity [0.25, 0.75]^2 x [0.25, 1 - gap]: its top wall is gap
 * below the cube's (a thin plate between two components). */
static inline void tm_cavity_near_wall(hbl_soup *out, double gap, int sub)
{
    memset(out, 0, sizeof *out);
    tm_builder b = {out, 0, 0, 0, 0};
    int n[3] = {sub, sub, sub};
    double lo1[3] = {0, 0, 0}, hi1[3] = {1, 1, 1};
    double lo2[3] = {0.25, 0.25, 0.25}, hi2[3] = {0.75, 0.75, 1 - gap};
    tm_box_add(&b, lo1, hi1, n, 0, 1);
    tm_box_add(&b, lo2, hi2, n, 1, 2);
}

/* ---- shapes for the thickness field (t_thickness): thin parts from voxels by remapping
 * coordinates ----------------------------------------------------------------------------- */

/* Map coordinate `axis` of every point piecewise linearly: the integer knot i (0 .. n-1)
 * goes to to[i], linear in between (and beyond the ends, from the nearest interval). On a
 * voxel_soup this turns unit voxels into thin slabs, fins, channels and shells. */
static inline void tm_remap_axis(hbl_soup *s, int axis, int n, const double *to)
{
    for (int64_t p = 0; p < s->n_points; p++) {
        double *x = s->xyz + 3 * p + axis;
        int i = (int)floor(*x);
        if (i < 0) i = 0;
        if (i > n - 2) i = n - 2;
        double t = *x - i;
        *x = to[i] + t * (to[i + 1] - to[i]);
    }
}

/* Append soup b (moved by (dx, dy, dz)) to soup a: a second component. b is freed. */
static inline void tm_append(hbl_soup *a, hbl_soup *b, double dx, double dy, double dz)
{
    tm_builder t = {a, a->n_points * 3, a->n_faces + 1, a->n_faces ? a->face_off[a->n_faces] : 0,
                    a->n_faces};
    int32_t base = (int32_t)a->n_points;
    for (int64_t p = 0; p < b->n_points; p++)
        tm_point(&t, b->xyz[3 * p] + dx, b->xyz[3 * p + 1] + dy, b->xyz[3 * p + 2] + dz);
    for (int64_t f = 0; f < b->n_faces; f++) {
        int64_t o = b->face_off[f], n = b->face_off[f + 1] - o;
        int32_t v[16];
        for (int64_t k = 0; k < n && k < 16; k++) v[k] = base + b->face_vtx[o + k];
        tm_face(&t, (int)n, v, b->face_tag ? b->face_tag[f] : 0);
    }
    hbl_soup_free(b);
}

/* A slab [0,1] x [0,1] x [0,t]: n x n quads on the top and bottom, one row of quads
 * (height t) around the rim. */
static inline void tm_slab(hbl_soup *out, double t, int n)
{
    unsigned char *f = malloc((size_t)n * (size_t)n);
    memset(f, 1, (size_t)n * (size_t)n);
    voxel_soup(out, n, n, 1, f, 1);
    free(f);
    double *k = malloc((size_t)(n + 1) * sizeof(double));
    for (int i = 0; i <= n; i++) k[i] = (double)i / n;
    tm_remap_axis(out, 0, n + 1, k);
    tm_remap_axis(out, 1, n + 1, k);
    const double z[2] = {0, t};
    tm_remap_axis(out, 2, 2, z);
    free(k);
}

/* Two blocks [0,1] x [0,1] x [0,2+w] and [2,3] x ... joined by a channel x in [1,2],
 * z in [1,1+w] (a slot-shaped part of the volume of height w). */
static inline void tm_channel(hbl_soup *out, double w, int sub)
{
    unsigned char f[9];
    for (int z = 0; z < 3; z++)
        for (int x = 0; x < 3; x++) f[z * 3 + x] = x != 1 || z == 1;
    voxel_soup(out, 3, 1, 3, f, sub);
    const double z[4] = {0, 1, 1 + w, 2 + w};
    tm_remap_axis(out, 2, 4, z);
}

/* A base [0,1+2w] x [0,1] x [0,1] with two fins of width w on top (x in [0,w] and
 * [1+w,1+2w], z in [1,2]) and the slot between them. */
static inline void tm_fins(hbl_soup *out, double w, int sub)
{
    unsigned char f[6] = {1, 1, 1, 1, 0, 1};
    voxel_soup(out, 3, 1, 2, f, sub);
    const double x[4] = {0, w, 1 + w, 1 + 2 * w};
    tm_remap_axis(out, 0, 4, x);
}

/* Nested shells: the box [0,1]^3 with the cavity [w,1-w]^3 (walls of thickness w). */
static inline void tm_thin_shell(hbl_soup *out, double w, int sub)
{
    tm_cavity_box(out, sub);
    const double k[4] = {0, w, 1 - w, 1};
    for (int a = 0; a < 3; a++) tm_remap_axis(out, a, 4, k);
}

/* Two unit cubes side by side, a gap of g between them (two components). */
static inline void tm_cube_pair(hbl_soup *out, double g, int sub)
{
    unsigned char f[3] = {1, 0, 1};
    voxel_soup(out, 3, 1, 1, f, sub);
    const double x[4] = {0, 1, 1 + g, 2 + g};
    tm_remap_axis(out, 0, 4, x);
}

/* A wedge prism (knife edge) of dihedral angle alpha (radians) along y, length 1, depth 1
 * from the edge: cross-section the triangle (0,0), (1, -tan(alpha/2)), (1, tan(alpha/2))
 * in (x, z); faces split sub x sub (triangle ends: fans of quads from the centroid). */
static inline void tm_knife(hbl_soup *out, double alpha, int sub)
{
    memset(out, 0, sizeof *out);
    tm_builder b = {out, 0, 0, 0, 0};
    double th = tan(alpha / 2);
    /* grid points of the cross-section triangle, barycentric steps 1/sub: row i (x = i/sub),
     * column j from -i..i by 2 (z = j th / sub): use a quad grid in (x, s), s in [-1, 1] */
    int n = sub;
    /* side faces: x in [0,1] (n steps), y in [0,1] (n steps); top z = +x th, bottom -x th */
    for (int side = 0; side < 2; side++) {
        double sg = side ? 1 : -1;
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                double x0 = (double)i / n, x1 = (double)(i + 1) / n;
                double y0 = (double)j / n, y1 = (double)(j + 1) / n;
                int32_t p[4] = {tm_point(&b, x0, y0, sg * x0 * th), tm_point(&b, x1, y0, sg * x1 * th),
                                tm_point(&b, x1, y1, sg * x1 * th), tm_point(&b, x0, y1, sg * x0 * th)};
                /* outward: top (+z side) normal ~ +z, counter-clockwise seen from above */
                int32_t q[4] = {p[0], p[1], p[2], p[3]};
                if (!side) {
                    q[1] = p[3];
                    q[3] = p[1];
                }
                tm_face(&b, 4, q, side ? 1 : 2);
            }
    }
    /* back face x = 1: z in [-th, th] (n steps), y in [0,1] (n steps), outward +x */
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            double z0 = (-1 + 2.0 * i / n) * 1.0 * th, z1 = (-1 + 2.0 * (i + 1) / n) * 1.0 * th;
            double y0 = (double)j / n, y1 = (double)(j + 1) / n;
            int32_t q[4] = {tm_point(&b, 1, y0, z0), tm_point(&b, 1, y1, z0), tm_point(&b, 1, y1, z1),
                            tm_point(&b, 1, y0, z1)};
            tm_face(&b, 4, q, 3);
        }
    /* end caps y = 0 (outward -y) and y = 1 (+y): the triangle, rows of quads between
     * the lines x = i/n, each row split into n quads in z (the first row's quads have two
     * corners at the edge point: degenerate, so the apex row is a fan of triangles) */
    for (int cap = 0; cap < 2; cap++) {
        double y = cap;
        for (int i = 0; i < n; i++)
            for (int k = 0; k < n; k++) {
                double x0 = (double)i / n, x1 = (double)(i + 1) / n;
                double a0 = -1 + 2.0 * k / n, a1 = -1 + 2.0 * (k + 1) / n;
                int32_t p00 = tm_point(&b, x0, y, a0 * x0 * th), p01 = tm_point(&b, x0, y, a1 * x0 * th);
                int32_t p10 = tm_point(&b, x1, y, a0 * x1 * th), p11 = tm_point(&b, x1, y, a1 * x1 * th);
                if (i == 0) {
                    int32_t t3[3] = {p00, p10, p11};
                    if (cap) {
                        t3[1] = p11;
                        t3[2] = p10;
                    }
                    tm_face(&b, 3, t3, 4 + cap);
                } else {
                    int32_t q[4] = {p00, p10, p11, p01};
                    if (cap) {
                        q[1] = p01;
                        q[3] = p10;
                    }
                    tm_face(&b, 4, q, 4 + cap);
                }
            }
    }
}

/* Valences for the layer tests: all 2 (solved = 0), or solved by branch and bound with a
 * node budget (reproducible, no time limits), with or without the LNS (no_lns). NULL on
 * failure; free() it. */
static inline int8_t *tm_valences(const hbl_surface *s, int solved, int no_lns)
{
    int8_t *n = malloc((size_t)s->ne + 1);
    if (!n) return NULL;
    memset(n, 2, (size_t)s->ne);
    if (!solved) return n;
    hbl_ideal id;
    hbl_diag d = {0};
    if (hbl_ideal_compute(s, &id, &d) != HBL_OK) {
        free(n);
        return NULL;
    }
    hbl_valence_options o;
    memset(&o, 0, sizeof o);
    o.cp.time_init = o.cp.time_improve = -1;
    o.cp.max_nodes = 1500;
    o.no_lns = no_lns;
    hbl_valences v;
    if (hbl_valences_compute(s, &id, &o, &v, &d) == HBL_OK) {
        memcpy(n, v.n, (size_t)s->ne);
        hbl_valences_free(&v);
    } else {
        free(n);
        n = NULL;
    }
    hbl_ideal_free(&id);
    return n;
}

/* Winding number of the closed outward surface s around p (1 inside, 0 outside): the
 * test-side point-in-volume predicate, independent of overlap.c's ray parity. */
static inline double tm_winding(const hbl_surface *s, const double *p)
{
    double total = 0;
    for (int32_t f = 0; f < s->nf; f++) {
        int64_t o = s->f_off[f], k = s->f_off[f + 1] - o;
        for (int64_t i = 1; i + 1 < k; i++) {
            const double *A = s->xyz + 3 * (int64_t)s->f_vtx[o];
            const double *B = s->xyz + 3 * (int64_t)s->f_vtx[o + i];
            const double *C = s->xyz + 3 * (int64_t)s->f_vtx[o + i + 1];
            double a[3], b[3], c[3];
            for (int j = 0; j < 3; j++) {
                a[j] = A[j] - p[j];
                b[j] = B[j] - p[j];
                c[j] = C[j] - p[j];
            }
            double la = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
            double lb = sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
            double lc = sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
            double det = a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
                         a[2] * (b[0] * c[1] - b[1] * c[0]);
            double ab = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
            double bc = b[0] * c[0] + b[1] * c[1] + b[2] * c[2];
            double ca = c[0] * a[0] + c[1] * a[1] + c[2] * a[2];
            total += 2 * atan2(det, la * lb * lc + ab * lc + bc * la + ca * lb);
        }
    }
    return total / (4 * 3.14159265358979323846);
}

#endif
