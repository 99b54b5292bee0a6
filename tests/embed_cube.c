/*
 * embed_cube.c -- the "drop-in" use of hexbl: a program that has its surface in arrays
 * (no files) meshes it with the library API alone and checks the boundary layer it gets.
 * tests/t_amalgamation.sh compiles it against dist/hexbl.c (the amalgamation) and against
 * build/libhexbl.a, and runs both.
 *
 * The surface is the unit cube with every side cut into N x N quads, built here. What the
 * paper predicts for it (sections 3.1, 3.4): the cube edges have dihedral angle pi/2, ideal
 * valence 1; every other edge is flat, valence 2; each vertex sequence is realizable as it
 * is (corner (1,1,1): one triangle; ridge (1,2,1,2): two; flat (2,2,2,2): a fan of four),
 * so the solver keeps the ideal valences and the layer has 1 hex per cube corner, 2 per
 * ridge vertex and 4 per side-interior vertex. Expected values below come from that
 * reasoning on the coordinates, not from the program's output.
 *
 * The stages are called one by one (run_pipeline); once the one-call hbl_mesh_arrays of
 * src/pipeline.c is in the API, run_pipeline becomes that one call and the checks stay.
 *
 * Prints "embed_cube: H hexes, layer hash X, N passed, M failed"; exit 0 when every check
 * holds, 1 otherwise.
 */
#include "hexbl.h"

#include <stdio.h>
#include <string.h>

#define N 3                               /* quads per cube edge */
#define NP (6 * (N + 1) * (N + 1) - 12 * (N + 1) + 8)
#define NQ (6 * N * N)

static int n_pass, n_fail;

static void check(int ok, const char *what)
{
    if (ok) {
        n_pass++;
    } else {
        n_fail++;
        fprintf(stderr, "FAIL %s\n", what);
    }
}

/* ---- the input arrays --------------------------------------------------------------- */

typedef struct cube_arrays {
    double xyz[3 * NP];
    int64_t face_off[NQ + 1];
    int32_t face_vtx[4 * NQ];
    int32_t face_tag[NQ]; /* 1 + 2 axis + (side at 1): one CAD surface per cube side */
} cube_arrays;

static int on_surface(const int g[3])
{
    for (int k = 0; k < 3; k++)
        if (g[k] == 0 || g[k] == N) return 1;
    return 0;
}

/* Points are the surface nodes of the (N+1)^3 grid; quads counter-clockwise seen from
 * outside: on side x_a = 1 the corners run (u, v) -> (u+1, v) -> (u+1, v+1) -> (u, v+1)
 * with (a, u, v) a cyclic order of the axes (e_u x e_v = e_a outward); reversed on x_a = 0. */
static void build_cube(cube_arrays *c)
{
    static int32_t id[(N + 1) * (N + 1) * (N + 1)];
    int32_t np = 0;
    for (int i = 0; i <= N; i++)
        for (int j = 0; j <= N; j++)
            for (int k = 0; k <= N; k++) {
                int g[3] = {i, j, k};
                int32_t *slot = &id[(i * (N + 1) + j) * (N + 1) + k];
                *slot = -1;
                if (!on_surface(g)) continue;
                for (int a = 0; a < 3; a++) c->xyz[3 * np + a] = (double)g[a] / N;
                *slot = np++;
            }
    int32_t nq = 0;
    for (int a = 0; a < 3; a++) {
        int u = (a + 1) % 3, v = (a + 2) % 3;
        for (int side = 0; side <= 1; side++)
            for (int p = 0; p < N; p++)
                for (int q = 0; q < N; q++) {
                    const int du[4] = {0, 1, 1, 0}, dv[4] = {0, 0, 1, 1};
                    c->face_off[nq] = 4 * (int64_t)nq;
                    c->face_tag[nq] = 1 + 2 * a + side;
                    for (int t = 0; t < 4; t++) {
                        int tt = side ? t : 3 - t, g[3];
                        g[a] = side * N;
                        g[u] = p + du[tt];
                        g[v] = q + dv[tt];
                        c->face_vtx[4 * nq + t] = id[(g[0] * (N + 1) + g[1]) * (N + 1) + g[2]];
                    }
                    nq++;
                }
    }
    c->face_off[nq] = 4 * (int64_t)nq;
}

/* ---- the library calls (what hbl_mesh_arrays will do in one) ------------------------- */

typedef struct pipeline {
    hbl_surface surface;
    hbl_ideal ideal;
    hbl_valences valences;
    hbl_layer layer;
    hbl_geometry_result geometry;
} pipeline;

static hbl_status run_pipeline(cube_arrays *c, pipeline *r, hbl_diag *d)
{
    hbl_soup soup;
    memset(&soup, 0, sizeof soup); /* optional arrays absent */
    soup.n_points = NP;
    soup.xyz = c->xyz;
    soup.n_faces = NQ;
    soup.face_off = c->face_off;
    soup.face_vtx = c->face_vtx;
    soup.face_tag = c->face_tag;
    hbl_status st = hbl_surface_build(&soup, "cube arrays", &r->surface, d);
    if (st == HBL_OK) st = hbl_ideal_compute(&r->surface, &r->ideal, d);
    if (st == HBL_OK) st = hbl_valences_compute(&r->surface, &r->ideal, NULL, &r->valences, d);
    if (st == HBL_OK)
        st = hbl_layer_build(&r->surface, r->valences.n, &r->ideal, NULL, &r->layer, d);
    if (st == HBL_OK) st = hbl_layer_geometry(&r->surface, &r->layer, NULL, &r->geometry, d);
    return st;
}

static void free_pipeline(pipeline *r)
{
    hbl_geometry_result_free(&r->geometry);
    hbl_layer_free(&r->layer);
    hbl_valences_free(&r->valences);
    hbl_ideal_free(&r->ideal);
    hbl_surface_free(&r->surface);
}

/* ---- checks ------------------------------------------------------------------------- */

/* Coordinates of a cube point that lie on a side (0 or 1): 3 corner, 2 ridge, 1 side. */
static int boundary_coords(const double *p)
{
    int n = 0;
    for (int k = 0; k < 3; k++) n += (p[k] == 0.0 || p[k] == 1.0);
    return n;
}

static void check_result(const cube_arrays *c, const pipeline *r, hbl_diag *d)
{
    const hbl_surface *s = &r->surface;
    const hbl_layer *l = &r->layer;
    check(s->nv == NP && s->nf == NQ && s->ne == 2 * NQ, "surface sizes (V, F, E = 2F)");
    check(s->n_flipped == 0 && s->n_merged == 0, "input kept as given (oriented, no merges)");

    /* valences: 1 on the cube edges (faces of two sides), 2 on the flat edges */
    int32_t wrong_n = 0;
    for (int32_t e = 0; e < s->ne; e++) {
        int ridge = s->f_tag[s->e_face[2 * e]] != s->f_tag[s->e_face[2 * e + 1]];
        wrong_n += r->valences.n[e] != (ridge ? 1 : 2);
    }
    check(wrong_n == 0, "valences 1 on the cube edges, 2 elsewhere");
    check(r->valences.n_seeds == 0, "no seed: every ideal sequence is realizable");

    /* hexes per vertex as predicted from its position */
    int64_t want_hexes = 0;
    for (int32_t v = 0; v < s->nv; v++) {
        int b = boundary_coords(&s->xyz[3 * v]);
        want_hexes += b == 3 ? 1 : b == 2 ? 2 : 4;
    }
    check(want_hexes == 8 + 12 * (N - 1) * 2 + 6 * (N - 1) * (N - 1) * 4, "prediction adds up");
    check(l->n_hexes == want_hexes, "hex count as the valences predict");
    check(l->n_wall == 4 * (int64_t)NQ, "one wall quad per face corner");
    for (int32_t v = 0; v < s->nv; v++) {
        int b = boundary_coords(&s->xyz[3 * v]);
        if (l->disk_off[v + 1] - l->disk_off[v] != (b == 3 ? 1 : b == 2 ? 2 : 4)) {
            check(0, "hexes at each vertex");
            break;
        }
    }

    hbl_diag vd;
    memset(&vd, 0, sizeof vd);
    hbl_status vst = hbl_layer_validate(s, r->valences.n, l, &vd);
    check(vst == HBL_OK, "hbl_layer_validate");
    if (vst != HBL_OK) fprintf(stderr, "  %s: %s\n", vd.kind, vd.message);

    hbl_mesh_quality q;
    hbl_mesh_hex_quality(l->xyz, l->n_hexes, l->hex_vtx, &q);
    check(q.n_hexes == l->n_hexes && q.n_inverted == 0, "no inverted hex");
    check(q.min_sj > 0.0 && q.min_sicn > 0.0, "positive minimum scaled Jacobian and SICN");
    check(r->geometry.quality.n_inverted == 0, "geometry result reports no inverted hex");

    /* wall: vertex nodes exactly at the input points, edge and face nodes on the cube */
    int bad_v = 0, bad_wall = 0, bad_inner = 0;
    for (int32_t v = 0; v < s->nv; v++)
        bad_v += memcmp(&l->xyz[3 * v], &c->xyz[3 * s->v_input[v]], 3 * sizeof(double)) != 0;
    int64_t first_inner = (int64_t)s->nv + s->ne + s->nf;
    for (int64_t i = s->nv; i < first_inner; i++)
        bad_wall += boundary_coords(&l->xyz[3 * i]) == 0;
    for (int64_t i = first_inner; i < l->n_nodes; i++)
        for (int k = 0; k < 3; k++) {
            double x = l->xyz[3 * i + k];
            bad_inner += !(x > 0.0 && x < 1.0);
        }
    check(bad_v == 0, "wall vertex nodes at the input positions");
    check(bad_wall == 0, "edge and face nodes on the cube's sides");
    check(bad_inner == 0, "inner nodes strictly inside the cube");
    check(l->n_nodes > first_inner, "the layer has inner nodes");
    check(d->status == HBL_OK, "diag clean");
}

/* FNV-1a of the layer's node coordinates and hex corners: two builds of the same source
 * (the amalgamation and the library) must produce the same bits. */
static uint64_t layer_hash(const hbl_layer *l)
{
    uint64_t h = 1469598103934665603u;
    const unsigned char *p = (const unsigned char *)l->xyz;
    for (size_t i = 0; i < 3 * (size_t)l->n_nodes * sizeof(double); i++)
        h = (h ^ p[i]) * 1099511628211u;
    p = (const unsigned char *)l->hex_vtx;
    for (size_t i = 0; i < 8 * (size_t)l->n_hexes * sizeof(int32_t); i++)
        h = (h ^ p[i]) * 1099511628211u;
    return h;
}

int main(void)
{
    static cube_arrays c;
    build_cube(&c);
    pipeline r;
    memset(&r, 0, sizeof r);
    hbl_diag d;
    memset(&d, 0, sizeof d);
    hbl_status st = run_pipeline(&c, &r, &d);
    check(st == HBL_OK, "pipeline status");
    if (st != HBL_OK)
        fprintf(stderr, "  %s: %s (%s)\n", hbl_status_string(st), d.message, d.kind);
    else
        check_result(&c, &r, &d);
    printf("embed_cube: %lld hexes, layer hash %016llx, %d passed, %d failed\n",
           (long long)r.layer.n_hexes, (unsigned long long)layer_hash(&r.layer), n_pass,
           n_fail);
    free_pipeline(&r);
    return n_fail == 0 ? 0 : 1;
}
