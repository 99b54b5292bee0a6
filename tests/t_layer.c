/*
 * t_layer.c -- hex layer topology (layer.c) and its validator (validate.c).
 *
 * Properties asserted: the validator accepts layers built on many surfaces with the
 * extrusion (n_e = 2) and with hand-chosen valences; the extrusion has one hex per corner
 * quad and its Q_I is a copy of Q_s (an explicit node bijection is checked); on the cube
 * with n_e = 1 on the ridges the layer is the outer shell of a (2s)^3 grid (node and hex
 * counts of that grid); class counts follow the rule applied by the test itself; every
 * mutation of a valid layer is caught; same input, same bytes.
 *
 * Disk triangulations for hand-chosen valences come from a small exhaustive search in
 * this file (fewest interior vertices first), independent of the library's tables.
 */
#include "test.h"

#include "hexbl.h"
#include "testmesh.h"

#include <math.h>

/* ---- a small disk-triangulation search (test side) ------------------------------------- */

#define DS_MAXT 64
typedef struct dsearch {
    int32_t tri[3 * DS_MAXT];
    int nt, next_id;
} dsearch;

static int ds_has_directed(const dsearch *S, int32_t a, int32_t b)
{
    for (int t = 0; t < S->nt; t++)
        for (int j = 0; j < 3; j++)
            if (S->tri[3 * t + j] == a && S->tri[3 * t + (j + 1) % 3] == b) return 1;
    return 0;
}

/* Push triangle (a, b, c) unless one of its directed edges is already used (then the
 * result would not be an oriented simple disk). */
static int ds_push(dsearch *S, int32_t a, int32_t b, int32_t c)
{
    if (S->nt >= DS_MAXT || ds_has_directed(S, a, b) || ds_has_directed(S, b, c) ||
        ds_has_directed(S, c, a))
        return 0;
    S->tri[3 * S->nt] = a;
    S->tri[3 * S->nt + 1] = b;
    S->tri[3 * S->nt + 2] = c;
    S->nt++;
    return 1;
}

static int ds_solve(dsearch *S, int L, const int32_t *ids, const int *need, int budget,
                    int *used);

/* Smallest number of interior vertices (<= budget) with which the polygon triangulates. */
static int ds_solve_min(dsearch *S, int L, const int32_t *ids, const int *need, int budget,
                        int *used)
{
    for (int b = 0; b <= budget; b++) {
        int u = 0;
        int nt = S->nt, nid = S->next_id;
        if (ds_solve(S, L, ids, need, b, &u)) {
            *used = u;
            return 1;
        }
        S->nt = nt;
        S->next_id = nid;
    }
    return 0;
}

/* Triangulate the polygon ids[0..L-1] (counter-clockwise) so that vertex i lies in
 * need[i] more triangles, with at most `budget` new interior vertices. The triangle on
 * edge (ids[0], ids[1]) has its apex at another polygon vertex or at a new vertex. */
static int ds_solve(dsearch *S, int L, const int32_t *ids, const int *need, int budget,
                    int *used)
{
    for (int i = 0; i < L; i++)
        if (need[i] < 1) return 0;
    *used = 0;
    int nt0 = S->nt, nid0 = S->next_id;
    if (L == 3 && need[0] == 1 && need[1] == 1 && need[2] == 1)
        if (ds_push(S, ids[0], ids[1], ids[2])) return 1;
    S->nt = nt0;
    for (int k = 2; k < L; k++) {
        int r0 = need[0] - 1, r1 = need[1] - 1, rk = need[k] - 1;
        for (int s1 = 0; s1 <= rk; s1++) {
            int s2 = rk - s1, len1 = k, len2 = L - k + 1;
            if (len1 == 2 ? (r1 != 0 || s1 != 0) : (r1 < 1 || s1 < 1)) continue;
            if (len2 == 2 ? (s2 != 0 || r0 != 0) : (s2 < 1 || r0 < 1)) continue;
            S->nt = nt0;
            S->next_id = nid0;
            if (!ds_push(S, ids[0], ids[1], ids[k])) continue;
            int32_t i1[32], i2[32];
            int n1[32], n2[32];
            for (int j = 0; j < len1; j++) {
                i1[j] = ids[1 + j];
                n1[j] = need[1 + j];
            }
            n1[0] = r1;
            n1[len1 - 1] = s1;
            for (int j = 0; j < len2 - 1; j++) {
                i2[j] = ids[k + j];
                n2[j] = need[k + j];
            }
            i2[len2 - 1] = ids[0];
            n2[0] = s2;
            n2[len2 - 1] = r0;
            int u1 = 0, u2 = 0;
            if (len1 > 2 && !ds_solve_min(S, len1, i1, n1, budget, &u1)) continue;
            if (len2 > 2 && !ds_solve_min(S, len2, i2, n2, budget - u1, &u2)) continue;
            *used = u1 + u2;
            return 1;
        }
    }
    if (budget > 0 && need[0] >= 2 && need[1] >= 2 && L < 30) {
        for (int val = 3; val <= 6; val++) {
            S->nt = nt0;
            S->next_id = nid0;
            int32_t x = S->next_id++;
            if (!ds_push(S, ids[0], ids[1], x)) continue;
            int32_t i1[32];
            int n1[32];
            i1[0] = ids[0];
            n1[0] = need[0] - 1;
            i1[1] = x;
            n1[1] = val - 1;
            i1[2] = ids[1];
            n1[2] = need[1] - 1;
            for (int j = 2; j < L; j++) {
                i1[j + 1] = ids[j];
                n1[j + 1] = need[j];
            }
            int u = 0;
            if (ds_solve(S, L + 1, i1, n1, budget - 1, &u)) {
                *used = u + 1;
                return 1;
            }
        }
    }
    S->nt = nt0;
    S->next_id = nid0;
    return 0;
}

/* A disk triangulation with boundary valences n[0..m-1], fewest interior vertices. */
static int find_disk(int m, const int *n, hbl_disk *out)
{
    dsearch S;
    S.nt = 0;
    S.next_id = m;
    int32_t ids[32];
    for (int i = 0; i < m; i++) ids[i] = i;
    int used = 0;
    if (m > 16 || !ds_solve_min(&S, m, ids, n, 4, &used)) return 0;
    out->m = m;
    out->nv = S.next_id;
    out->nt = S.nt;
    out->tri = malloc((size_t)S.nt * 3 * sizeof(int32_t));
    memcpy(out->tri, S.tri, (size_t)S.nt * 3 * sizeof(int32_t));
    return 1;
}

/* ---- helpers -------------------------------------------------------------------------------- */

static int make_surface(hbl_soup *soup, hbl_surface *s)
{
    hbl_diag d = {0};
    int ok = hbl_surface_build(soup, "test", s, &d) == HBL_OK;
    if (!ok) printf("surface: %s: %s\n", d.kind, d.message);
    hbl_soup_free(soup);
    return ok;
}

static int8_t *valences_all(const hbl_surface *s, int v)
{
    int8_t *n = malloc((size_t)s->ne);
    for (int32_t e = 0; e < s->ne; e++) n[e] = (int8_t)v;
    return n;
}

/* Disks for every vertex by the search; NULL if some sequence has none. */
static hbl_disk *disks_for(const hbl_surface *s, const int8_t *n_e)
{
    hbl_disk *D = calloc((size_t)s->nv, sizeof *D);
    for (int32_t v = 0; v < s->nv; v++) {
        int m = (int)(s->star_off[v + 1] - s->star_off[v]), n[32];
        for (int k = 0; k < m && k < 32; k++) n[k] = n_e[s->star_edge[s->star_off[v] + k]];
        if (!find_disk(m, n, &D[v])) {
            printf("no disk triangulation found for vertex %d (m = %d:", v, m);
            for (int k = 0; k < m; k++) printf(" %d", n[k]);
            printf(")\n");
            for (int32_t w = 0; w < v; w++) free(D[w].tri);
            free(D);
            return NULL;
        }
    }
    return D;
}

static void disks_free(hbl_disk *D, int32_t nv)
{
    if (!D) return;
    for (int32_t v = 0; v < nv; v++) free(D[v].tri);
    free(D);
}

/* Class of v by the rule, computed here from the valences and the ideal ones. */
static int class_of(const hbl_surface *s, const hbl_ideal *id, const int8_t *n_e, int32_t v)
{
    int irr = 0, feat = 0;
    for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++) {
        int32_t e = s->star_edge[k];
        irr |= n_e[e] != id->nstar[e];
        feat |= n_e[e] != 2;
    }
    return irr ? HBL_CLASS_IRREGULAR : feat ? HBL_CLASS_IDEAL_FEATURE : HBL_CLASS_EXTRUSION;
}

/* The layer's hexes per class equal sum over vertices of that class of the triangle counts
 * (expected[c] from the test's own rule and the disks' sizes). */
static void check_classes(const hbl_surface *s, const int8_t *n_e, const hbl_layer *l,
                          const int64_t *tri_count)
{
    hbl_ideal id;
    hbl_diag d = {0};
    CHECK(hbl_ideal_compute(s, &id, &d) == HBL_OK);
    int64_t want[4] = {0, 0, 0, 0}, got[4] = {0, 0, 0, 0};
    for (int32_t v = 0; v < s->nv; v++) want[class_of(s, &id, n_e, v)] += tri_count[v];
    for (int64_t h = 0; h < l->n_hexes; h++) {
        int c = l->hex_class[h];
        CHECK(c >= 1 && c <= 3);
        if (c >= 1 && c <= 3) got[c]++;
    }
    for (int c = 1; c <= 3; c++) {
        CHECKF(got[c] == want[c], "class %d: %lld hexes, expected %lld", c, (long long)got[c],
               (long long)want[c]);
        CHECK(l->n_class[c] == got[c]);
    }
    hbl_ideal_free(&id);
}

static int validate_ok(const hbl_surface *s, const int8_t *n_e, const hbl_layer *l)
{
    hbl_diag d = {0};
    hbl_status st = hbl_layer_validate(s, n_e, l, &d);
    if (st != HBL_OK) printf("validator: %s: %s\n", d.kind, d.message);
    return st == HBL_OK;
}

/* Extrusion: Q_I must be a copy of Q_s. Each hex stands on exactly one Q_s quad (its
 * bottom) and its top face is a Q_I quad; node i of the bottom maps to the node above it.
 * The map must be well defined on all Q_s nodes, injective, onto Q_I's nodes, and send
 * the Q_s quads onto the Q_I quads. */
static void check_copy(const hbl_surface *s, const hbl_layer *l)
{
    int64_t NS = (int64_t)s->nv + s->ne + s->nf;
    int32_t *up = malloc((size_t)NS * sizeof(int32_t));
    for (int64_t i = 0; i < NS; i++) up[i] = -1;
    int bad = 0;
    for (int64_t h = 0; h < l->n_hexes; h++) {
        const int32_t *x = l->hex_vtx + 8 * h;
        for (int c = 0; c < 4; c++) {
            if (x[c] >= NS || x[c + 4] < NS) {
                bad++;
                continue;
            }
            if (up[x[c]] >= 0 && up[x[c]] != x[c + 4]) bad++;
            up[x[c]] = x[c + 4];
        }
    }
    CHECKF(bad == 0, "%d hex corners do not pair a Q_s node with one Q_I node", bad);
    /* injective and onto the inner nodes */
    int64_t n_in = l->n_nodes - NS;
    CHECK(n_in == NS);
    uint8_t *hit = calloc((size_t)(n_in > 0 ? n_in : 1), 1);
    int64_t mapped = 0, dup = 0;
    for (int64_t i = 0; i < NS; i++) {
        if (up[i] < 0) continue;
        mapped++;
        if (up[i] - NS < n_in && hit[up[i] - NS]++) dup++;
    }
    CHECK(mapped == NS && dup == 0);
    /* Q_I quads are exactly the images of the Q_s quads */
    CHECK(l->n_inner == l->n_wall);
    int64_t missing = 0;
    for (int64_t w = 0; w < l->n_wall && w < l->n_inner; w++) {
        const int32_t *q = l->wall_vtx + 4 * w;
        int found = 0;
        for (int64_t j = 0; j < l->n_inner && !found; j++) {
            const int32_t *r = l->inner_vtx + 4 * j;
            int all = 1;
            for (int c = 0; c < 4 && all; c++) {
                int in = 0;
                for (int k = 0; k < 4; k++) in |= r[k] == up[q[c]];
                all &= in;
            }
            found = all;
        }
        missing += !found;
        if (l->n_wall > 2000) break; /* quadratic search: enough on the first quads */
    }
    CHECK(missing == 0);
    free(hit);
    free(up);
}

static int64_t *tri_counts(const hbl_layer *l)
{
    int64_t *t = malloc((size_t)l->nv * sizeof(int64_t));
    for (int32_t v = 0; v < l->nv; v++) t[v] = l->disk_off[v + 1] - l->disk_off[v];
    return t;
}

/* Build the extrusion on a surface and check all of its properties. */
static void check_extrusion(hbl_soup *soup, const char *what)
{
    hbl_surface s;
    if (!make_surface(soup, &s)) {
        CHECKF(0, "%s: surface refused", what);
        return;
    }
    int8_t *n = valences_all(&s, 2);
    hbl_layer l;
    hbl_diag d = {0};
    hbl_status st = hbl_layer_build(&s, n, NULL, NULL, &l, &d);
    CHECKF(st == HBL_OK, "%s: %s: %s", what, d.kind, d.message);
    if (st == HBL_OK) {
        CHECKF(validate_ok(&s, n, &l), "%s", what);
        CHECK(l.n_hexes == 2 * (int64_t)s.ne); /* one per corner quad of Q_s */
        CHECK(l.n_wall == 2 * (int64_t)s.ne);
        CHECK(l.n_nodes == 2 * ((int64_t)s.nv + s.ne + s.nf));
        check_copy(&s, &l);
        int64_t *tc = tri_counts(&l);
        for (int32_t v = 0; v < s.nv; v++) CHECK(tc[v] == s.star_off[v + 1] - s.star_off[v]);
        check_classes(&s, n, &l, tc);
        free(tc);
    }
    hbl_layer_free(&l);
    free(n);
    hbl_surface_free(&s);
}

/* ---- extrusion -------------------------------------------------------------------------------- */

TEST(extrusion_cube)
{
    for (int sub = 1; sub <= 3; sub++) {
        hbl_soup soup;
        tm_cube(&soup, sub);
        check_extrusion(&soup, "cube");
    }
}

TEST(extrusion_lblock_torus_cavity)
{
    hbl_soup soup;
    tm_lblock(&soup, 2);
    check_extrusion(&soup, "lblock");
    tm_torus(&soup, 2);
    check_extrusion(&soup, "torus");
    tm_cavity_box(&soup, 1);
    check_extrusion(&soup, "cavity box");
}

TEST(extrusion_polygons_of_any_size)
{
    hbl_soup soup;
    tm_pyramid(&soup, 2.0, 1.5); /* a quad and 4 triangles */
    check_extrusion(&soup, "pyramid");
    tm_pyramid_split(&soup, 2.0, 1.5);
    check_extrusion(&soup, "split pyramid");
    tm_cube(&soup, 2);
    tm_triangulate(&soup); /* triangle-only, vertex valences 3 to 6 */
    check_extrusion(&soup, "triangulated cube");
}

/* A vertex with only two edges (two quads of a cube side sharing the path a - x - c, as
 * in a corpus mesh): the extrusion puts two hexes there, glued on two faces. */
/* A vertex with only two edges, as in a corpus mesh: the middle quad (a, b, c, d) of the
 * top side of a 3 x 3-split cube replaced by (a, b, c, x) and (a, x, c, d), x inside it,
 * joined to a and c only. */
static void digon_cube(hbl_soup *out)
{
    tm_cube(out, 3);
    tm_builder b = {out, out->n_points, out->n_faces + 1, out->face_off[out->n_faces], out->n_faces};
    for (int64_t f = 0; f < out->n_faces; f++) {
        int64_t o = out->face_off[f];
        double g[3] = {0, 0, 0};
        for (int k = 0; k < 4; k++)
            for (int c = 0; c < 3; c++) g[c] += out->xyz[3 * (int64_t)out->face_vtx[o + k] + c] / 4;
        if (fabs(g[0] - 0.5) > 1e-9 || fabs(g[1] - 0.5) > 1e-9 || fabs(g[2] - 1) > 1e-9) continue;
        int32_t a = out->face_vtx[o], c2 = out->face_vtx[o + 2], d = out->face_vtx[o + 3];
        int32_t x = tm_point(&b, 0.55, 0.45, 1);
        out->face_vtx[o + 3] = x;
        int32_t q[4] = {a, x, c2, d};
        tm_face(&b, 4, q, 6);
        break;
    }
}

TEST(extrusion_vertex_with_two_edges)
{
    hbl_soup soup;
    digon_cube(&soup);
    check_extrusion(&soup, "valence-2 vertex");
}

/* The digon with valence 3 on both of its edges (fixed for the solver, which completes
 * the rest): the library's digon triangulation (4 triangles) is used and validates. */
TEST(digon_vertex_with_valence_three)
{
    hbl_soup soup;
    digon_cube(&soup);
    hbl_surface s;
    if (!make_surface(&soup, &s)) return;
    int32_t x = -1, fixed[2];
    for (int32_t v = 0; v < s.nv; v++)
        if (s.star_off[v + 1] - s.star_off[v] == 2) x = v;
    CHECK(x >= 0);
    if (x < 0) return;
    fixed[0] = s.star_edge[s.star_off[x]];
    fixed[1] = s.star_edge[s.star_off[x] + 1];
    int8_t val[2] = {3, 3};
    hbl_valence_options o;
    memset(&o, 0, sizeof o);
    o.n_fixed = 2;
    o.fixed_edge = fixed;
    o.fixed_value = val;
    hbl_ideal id;
    hbl_valences V;
    hbl_diag d = {0};
    CHECK(hbl_ideal_compute(&s, &id, &d) == HBL_OK);
    hbl_status st = hbl_valences_compute(&s, &id, &o, &V, &d);
    CHECKF(st == HBL_OK, "%s: %s", d.kind, d.message);
    if (st == HBL_OK) {
        CHECK(V.n[fixed[0]] == 3 && V.n[fixed[1]] == 3);
        hbl_layer l;
        st = hbl_layer_build(&s, V.n, &id, NULL, &l, &d);
        CHECKF(st == HBL_OK, "%s: %s", d.kind, d.message);
        if (st == HBL_OK) {
            CHECK(validate_ok(&s, V.n, &l));
            CHECK(l.disk_off[x + 1] - l.disk_off[x] == 4); /* 2n - 2 hexes at the digon */
        }
        hbl_layer_free(&l);
        hbl_valences_free(&V);
    }
    hbl_ideal_free(&id);
    hbl_surface_free(&s);
}

/* Extrusion on a cube with the placeholder placement: every hex corner positive. */
TEST(extrusion_cube_hexes_positive)
{
    hbl_soup soup;
    tm_cube(&soup, 3);
    hbl_surface s;
    if (!make_surface(&soup, &s)) return;
    int8_t *n = valences_all(&s, 2);
    hbl_layer l;
    hbl_diag d = {0};
    CHECK(hbl_layer_build(&s, n, NULL, NULL, &l, &d) == HBL_OK);
    int64_t bad = 0;
    for (int64_t h = 0; h < l.n_hexes; h++) {
        double p[8][3], det[8];
        for (int c = 0; c < 8; c++)
            for (int k = 0; k < 3; k++) p[c][k] = l.xyz[3 * (int64_t)l.hex_vtx[8 * h + c] + k];
        hbl_hex_corner_dets((const double(*)[3])p, det);
        for (int c = 0; c < 8; c++) bad += det[c] <= 0;
    }
    CHECKF(bad == 0, "%lld non-positive corners", (long long)bad);
    /* surface nodes exactly where they belong */
    for (int32_t v = 0; v < s.nv; v++)
        for (int k = 0; k < 3; k++) CHECK(l.xyz[3 * v + k] == s.xyz[3 * v + k]);
    hbl_layer_free(&l);
    free(n);
    hbl_surface_free(&s);
}

/* ---- hand-chosen valences --------------------------------------------------------------------- */

/* n_e = nstar (1 on convex ridges, 3 on concave ones, 2 on flat edges). */
static int8_t *valences_ideal(const hbl_surface *s)
{
    hbl_ideal id;
    hbl_diag d = {0};
    if (hbl_ideal_compute(s, &id, &d) != HBL_OK) return NULL;
    int8_t *n = malloc((size_t)s->ne);
    memcpy(n, id.nstar, (size_t)s->ne);
    hbl_ideal_free(&id);
    return n;
}

/* Build with the test's own disks, validate, check classes; returns the layer. */
static int build_hand(const hbl_surface *s, const int8_t *n, hbl_layer *l)
{
    hbl_disk *D = disks_for(s, n);
    CHECK(D != NULL);
    if (!D) return 0;
    hbl_diag d = {0};
    hbl_status st = hbl_layer_build_disks(s, n, D, NULL, NULL, l, &d);
    CHECKF(st == HBL_OK, "%s: %s", d.kind, d.message);
    int ok = st == HBL_OK;
    if (ok) {
        ok = validate_ok(s, n, l);
        CHECK(ok);
        int64_t *tc = malloc((size_t)s->nv * sizeof(int64_t));
        int64_t H = 0;
        for (int32_t v = 0; v < s->nv; v++) H += tc[v] = D[v].nt;
        CHECK(l->n_hexes == H);
        check_classes(s, n, l, tc);
        free(tc);
    }
    disks_free(D, s->nv);
    return ok;
}

TEST(cube_valence_one_on_ridges)
{
    for (int sub = 2; sub <= 3; sub++) {
        hbl_soup soup;
        tm_cube(&soup, sub);
        hbl_surface s;
        if (!make_surface(&soup, &s)) return;
        int8_t *n = valences_ideal(&s);
        int ridges = 0;
        for (int32_t e = 0; e < s.ne; e++) ridges += n[e] == 1;
        CHECK(ridges == 12 * sub); /* the 12 ridges, sub edges each */
        hbl_layer l;
        if (build_hand(&s, n, &l)) {
            /* the layer is the shell of one cell of the (2 sub)^3 grid of Q_s */
            int64_t g = 2 * sub;
            CHECK(l.n_hexes == g * g * g - (g - 2) * (g - 2) * (g - 2));
            CHECK(l.n_nodes == (g + 1) * (g + 1) * (g + 1) - (g - 3) * (g - 3) * (g - 3));
            CHECK(l.n_inner == 6 * (g - 2) * (g - 2));
            /* one hex at each corner, 2 at each ridge vertex, 4 at each face vertex */
            CHECK(l.n_class[HBL_CLASS_IDEAL_FEATURE] == 8 + 24 * (sub - 1));
            CHECK(l.n_class[HBL_CLASS_EXTRUSION] == 24 * (sub - 1) * (sub - 1));
            CHECK(l.n_class[HBL_CLASS_IRREGULAR] == 0);
        }
        hbl_layer_free(&l);
        free(n);
        hbl_surface_free(&s);
    }
}

/* One quad per side and n_e = 1 everywhere: 8 hexes fill the cube (2x2x2 grid, 27 nodes),
 * there is no inner boundary, and the validator says so with a warning. */
TEST(cube_filled_by_one_layer)
{
    hbl_soup soup;
    tm_cube(&soup, 1);
    hbl_surface s;
    if (!make_surface(&soup, &s)) return;
    int8_t *n = valences_all(&s, 1);
    hbl_disk *D = disks_for(&s, n);
    CHECK(D != NULL);
    hbl_layer l;
    hbl_diag d = {0};
    CHECK(D && hbl_layer_build_disks(&s, n, D, NULL, NULL, &l, &d) == HBL_OK);
    if (D && d.status == HBL_OK) {
        CHECK(l.n_hexes == 8 && l.n_nodes == 27 && l.n_inner == 0);
        hbl_diag v = {0};
        CHECK(hbl_layer_validate(&s, n, &l, &v) == HBL_OK);
        CHECK(v.n_warnings == 1);
    }
    hbl_layer_free(&l);
    disks_free(D, s.nv);
    free(n);
    hbl_surface_free(&s);
}

TEST(lblock_valence_three_on_concave_ridge)
{
    hbl_soup soup;
    tm_lblock(&soup, 2);
    hbl_surface s;
    if (!make_surface(&soup, &s)) return;
    int8_t *n = valences_ideal(&s);
    int concave = 0;
    for (int32_t e = 0; e < s.ne; e++) concave += n[e] == 3;
    CHECK(concave == 2); /* the concave vertical ridge, 2 edges */
    hbl_layer l;
    if (build_hand(&s, n, &l)) {
        CHECK(l.n_class[HBL_CLASS_IRREGULAR] == 0);
        CHECK(l.n_class[HBL_CLASS_IDEAL_FEATURE] > 0 && l.n_class[HBL_CLASS_EXTRUSION] > 0);
    }
    hbl_layer_free(&l);
    free(n);
    hbl_surface_free(&s);
}

/*
 * The paper's pyramid apex (Fig. 4, 5b): apex (1,2,1,2); on the two ridges with valence 1
 * at the apex the ridge midpoint has (1,3,2,3), the transition to valence 2 below; the
 * valence-3 edges continue through the face centres, the base edge midpoints and the base
 * centre, where they close up: C (3,2,3), M (3,2,3,2), O (3,3,3,3).
 */
static int8_t pyramid_valence(const hbl_surface *s, int32_t e, double h)
{
    const double *a = s->xyz + 3 * (int64_t)s->e_vtx[2 * e], *b = s->xyz + 3 * (int64_t)s->e_vtx[2 * e + 1];
    const double eps = 1e-9;
    /* vertex kinds by position */
    int apex[2], ridge_mid_even[2], face_ctr[2], base_mid[2], base_ctr[2];
    const double *p[2] = {a, b};
    for (int i = 0; i < 2; i++) {
        const double *x = p[i];
        apex[i] = fabs(x[2] - h) < eps;
        ridge_mid_even[i] = fabs(x[2] - h / 2) < eps && x[0] * x[1] > 0; /* ridges to B0, B2 */
        face_ctr[i] = fabs(x[2] - h / 3) < eps;
        base_ctr[i] = fabs(x[2]) < eps && fabs(x[0]) < eps && fabs(x[1]) < eps;
        base_mid[i] = fabs(x[2]) < eps && !base_ctr[i] && (fabs(x[0]) < eps || fabs(x[1]) < eps);
    }
    if ((apex[0] && ridge_mid_even[1]) || (apex[1] && ridge_mid_even[0])) return 1;
    if ((ridge_mid_even[0] && face_ctr[1]) || (ridge_mid_even[1] && face_ctr[0])) return 3;
    if ((face_ctr[0] && base_mid[1]) || (face_ctr[1] && base_mid[0])) return 3;
    if ((base_mid[0] && base_ctr[1]) || (base_mid[1] && base_ctr[0])) return 3;
    return 2;
}

/* Is the cyclic sequence n[0..m-1] a rotation or reflection of want[0..m-1]? */
static int cyclic_equal(int m, const int *n, const int *want)
{
    for (int r = 0; r < m; r++)
        for (int dir = -1; dir <= 1; dir += 2) {
            int ok = 1;
            for (int k = 0; k < m && ok; k++) ok = n[(r + dir * k + 2 * m) % m] == want[k];
            if (ok) return 1;
        }
    return 0;
}

TEST(pyramid_apex_transition)
{
    const double h = 1.5;
    hbl_soup soup;
    tm_pyramid_split(&soup, 2.0, h);
    hbl_surface s;
    if (!make_surface(&soup, &s)) return;
    int8_t *n = malloc((size_t)s.ne);
    for (int32_t e = 0; e < s.ne; e++) n[e] = pyramid_valence(&s, e, h);
    int seen_apex = 0, seen_transition = 0;
    for (int32_t v = 0; v < s.nv; v++) {
        int m = (int)(s.star_off[v + 1] - s.star_off[v]), q[16];
        for (int k = 0; k < m; k++) q[k] = n[s.star_edge[s.star_off[v] + k]];
        const int apex[4] = {1, 2, 1, 2}, trans[4] = {1, 3, 2, 3};
        if (m == 4 && fabs(s.xyz[3 * v + 2] - h) < 1e-9) seen_apex += cyclic_equal(4, q, apex);
        if (m == 4) seen_transition += cyclic_equal(4, q, trans);
    }
    CHECK(seen_apex == 1);
    CHECK(seen_transition == 2);
    hbl_layer l;
    build_hand(&s, n, &l);
    hbl_layer_free(&l);
    free(n);
    hbl_surface_free(&s);
}

/* Triangle-only surface, every vertex irregular: on the octahedron every edge has
 * nstar = 1 (dihedral 109.5 degrees), which no vertex of valence 4 realizes, so any valid
 * layer is irregular everywhere. Extrusion, then n_e = 2 on the edges at +-y and 1 on the
 * others: (1,2,1,2) at +-x and +-z (2 hexes each), fans at +-y (4 hexes each). */
TEST(triangle_surface_all_irregular)
{
    hbl_soup soup;
    tm_octahedron(&soup, 1.0);
    check_extrusion(&soup, "octahedron");
    tm_octahedron(&soup, 1.0);
    hbl_surface s;
    if (!make_surface(&soup, &s)) return;
    int8_t *n = malloc((size_t)s.ne);
    for (int32_t e = 0; e < s.ne; e++) {
        const double *a = s.xyz + 3 * (int64_t)s.e_vtx[2 * e], *b = s.xyz + 3 * (int64_t)s.e_vtx[2 * e + 1];
        n[e] = (int8_t)(fabs(a[1]) > 0.5 || fabs(b[1]) > 0.5 ? 2 : 1);
    }
    hbl_layer l;
    if (build_hand(&s, n, &l)) {
        CHECK(l.n_hexes == 4 * 2 + 2 * 4);
        CHECK(l.n_class[HBL_CLASS_IRREGULAR] == l.n_hexes);
    }
    hbl_layer_free(&l);
    free(n);
    hbl_surface_free(&s);
}

/* The same hand-chosen valences with the library's own lookup (hbl_disk_lookup). */
static void check_lookup(const hbl_surface *s, const int8_t *n, const char *what)
{
    hbl_layer l;
    hbl_diag d = {0};
    hbl_status st = hbl_layer_build(s, n, NULL, NULL, &l, &d);
    CHECKF(st == HBL_OK, "%s: %s: %s", what, d.kind, d.message);
    if (st == HBL_OK) {
        CHECKF(validate_ok(s, n, &l), "%s", what);
        int64_t *tc = tri_counts(&l);
        check_classes(s, n, &l, tc);
        free(tc);
    }
    hbl_layer_free(&l);
}

TEST(library_lookup_hand_valences)
{
    hbl_soup soup;
    hbl_surface s;
    tm_cube(&soup, 3);
    if (make_surface(&soup, &s)) {
        int8_t *n = valences_ideal(&s);
        check_lookup(&s, n, "cube ridges");
        free(n);
        hbl_surface_free(&s);
    }
    tm_lblock(&soup, 2);
    if (make_surface(&soup, &s)) {
        int8_t *n = valences_ideal(&s);
        check_lookup(&s, n, "lblock");
        free(n);
        hbl_surface_free(&s);
    }
    tm_pyramid_split(&soup, 2.0, 1.5);
    if (make_surface(&soup, &s)) {
        int8_t *n = malloc((size_t)s.ne);
        for (int32_t e = 0; e < s.ne; e++) n[e] = pyramid_valence(&s, e, 1.5);
        check_lookup(&s, n, "pyramid");
        free(n);
        hbl_surface_free(&s);
    }
}

/* nstar on the triangulated cube puts (1,2,1,2,1,2) at some corners, which no disk
 * triangulation has (ablating a 1 leaves two adjacent 1s): refused, naming the vertex. */
TEST(refuses_unrealizable_sequence)
{
    hbl_soup soup;
    tm_cube(&soup, 2);
    tm_triangulate(&soup);
    hbl_surface s;
    if (!make_surface(&soup, &s)) return;
    int8_t *n = valences_ideal(&s);
    hbl_layer l;
    hbl_diag d = {0};
    CHECK(hbl_layer_build(&s, n, NULL, NULL, &l, &d) == HBL_ERR_INFEASIBLE);
    CHECK(!strcmp(d.kind, "no-disk-triangulation") && d.element > 0);
    CHECK(strstr(d.message, "1,2,1,2,1,2") || strstr(d.message, "2,1,2,1,2,1"));
    free(n);
    hbl_surface_free(&s);
}

/* ---- the validator catches broken layers ------------------------------------------------------- */

static uint64_t rng_next(uint64_t *x)
{
    *x ^= *x << 13;
    *x ^= *x >> 7;
    *x ^= *x << 17;
    return *x;
}

static int expect_invalid(const hbl_surface *s, const int8_t *n, const hbl_layer *l,
                          const char *what)
{
    hbl_diag d = {0};
    hbl_status st = hbl_layer_validate(s, n, l, &d);
    int ok = st == HBL_ERR_INTERNAL && !strncmp(d.kind, "layer-", 6) && d.message[0];
    CHECKF(ok, "%s not detected (status %d, kind '%s')", what, (int)st, d.kind);
    return ok;
}

TEST(validator_catches_mutations)
{
    hbl_soup soup;
    tm_lblock(&soup, 2);
    hbl_surface s;
    if (!make_surface(&soup, &s)) return;
    int8_t *n = valences_all(&s, 2);
    hbl_layer l;
    hbl_diag d = {0};
    CHECK(hbl_layer_build(&s, n, NULL, NULL, &l, &d) == HBL_OK);
    CHECK(validate_ok(&s, n, &l));
    uint64_t r = 0x243F6A8885A308D3u;
    int caught = 0, tries = 200;
    for (int t = 0; t < tries; t++) {
        int64_t i = (int64_t)(rng_next(&r) % (uint64_t)(8 * l.n_hexes));
        int32_t old = l.hex_vtx[i];
        int32_t nw = (int32_t)(rng_next(&r) % (uint64_t)l.n_nodes);
        if (nw == old) nw = (nw + 1) % (int32_t)l.n_nodes;
        l.hex_vtx[i] = nw;
        caught += expect_invalid(&s, n, &l, "corrupted node id");
        l.hex_vtx[i] = old;
    }
    CHECK(caught == tries);
    /* a node id out of range names the hex */
    l.hex_vtx[8 * 7 + 3] = (int32_t)l.n_nodes;
    hbl_diag v = {0};
    CHECK(hbl_layer_validate(&s, n, &l, &v) == HBL_ERR_INTERNAL);
    CHECK(!strcmp(v.kind, "layer-hex") && v.element == 8);
    hbl_layer_free(&l);
    CHECK(hbl_layer_build(&s, n, NULL, NULL, &l, &d) == HBL_OK);
    /* one hex turned inside out (bottom and top swapped) */
    {
        int32_t *x = l.hex_vtx + 8 * 11, t4[4];
        memcpy(t4, x, sizeof t4);
        memcpy(x, x + 4, sizeof t4);
        memcpy(x + 4, t4, sizeof t4);
        expect_invalid(&s, n, &l, "inverted hex");
        memcpy(x + 4, x, sizeof t4);
        memcpy(x, t4, sizeof t4);
        CHECK(validate_ok(&s, n, &l));
    }
    /* an inner quad dropped from the list, a wall quad reversed */
    l.n_inner--;
    expect_invalid(&s, n, &l, "missing inner quad");
    l.n_inner++;
    {
        int32_t *w = l.wall_vtx + 4 * 5, t = w[1];
        w[1] = w[3];
        w[3] = t;
        expect_invalid(&s, n, &l, "reversed wall quad");
        w[3] = w[1];
        w[1] = t;
    }
    /* valences that do not match the hexes */
    n[3] = 3;
    expect_invalid(&s, n, &l, "wrong n_e");
    n[3] = 2;
    CHECK(validate_ok(&s, n, &l));
    hbl_layer_free(&l);
    free(n);
    hbl_surface_free(&s);
}

/* ---- input checks, determinism, soup ---------------------------------------------------------- */

TEST(refuses_bad_valences_and_disks)
{
    hbl_soup soup;
    tm_cube(&soup, 1);
    hbl_surface s;
    if (!make_surface(&soup, &s)) return;
    int8_t *n = valences_all(&s, 2);
    hbl_layer l;
    hbl_diag d = {0};
    n[4] = 5;
    CHECK(hbl_layer_build(&s, n, NULL, NULL, &l, &d) == HBL_ERR_USAGE);
    CHECK(!strcmp(d.kind, "bad-valence") && d.element == 5);
    n[4] = 2;
    /* a fan given at a vertex whose valences are not all 2 */
    hbl_disk *D = disks_for(&s, n);
    n[0] = 1;
    hbl_diag d2 = {0};
    CHECK(hbl_layer_build_disks(&s, n, D, NULL, NULL, &l, &d2) == HBL_ERR_INPUT);
    CHECK(!strcmp(d2.kind, "disk-mismatch"));
    CHECK(l.n_hexes == 0 && l.hex_vtx == NULL);
    disks_free(D, s.nv);
    free(n);
    hbl_surface_free(&s);
}

TEST(deterministic)
{
    hbl_layer a, b;
    hbl_soup soup;
    tm_torus(&soup, 2);
    hbl_surface s;
    if (!make_surface(&soup, &s)) return;
    int8_t *n = valences_all(&s, 2);
    hbl_diag d = {0};
    CHECK(hbl_layer_build(&s, n, NULL, NULL, &a, &d) == HBL_OK);
    CHECK(hbl_layer_build(&s, n, NULL, NULL, &b, &d) == HBL_OK);
    CHECK(a.n_nodes == b.n_nodes && a.n_hexes == b.n_hexes && a.n_inner == b.n_inner);
    CHECK(!memcmp(a.xyz, b.xyz, (size_t)a.n_nodes * 3 * sizeof(double)));
    CHECK(!memcmp(a.hex_vtx, b.hex_vtx, (size_t)a.n_hexes * 8 * sizeof(int32_t)));
    CHECK(!memcmp(a.inner_vtx, b.inner_vtx, (size_t)a.n_inner * 4 * sizeof(int32_t)));
    hbl_layer_free(&a);
    hbl_layer_free(&b);
    hbl_layer_free(&b); /* freeing twice is harmless: the object is zeroed */
    free(n);
    hbl_surface_free(&s);
}

TEST(soup_groups_and_tags)
{
    hbl_soup soup;
    tm_lblock(&soup, 1);
    hbl_surface s;
    if (!make_surface(&soup, &s)) return;
    int8_t *n = valences_ideal(&s);
    hbl_layer l;
    if (!build_hand(&s, n, &l)) {
        free(n);
        hbl_surface_free(&s);
        return;
    }
    hbl_soup o;
    hbl_diag d = {0};
    CHECK(hbl_layer_to_soup(&l, &o, &d) == HBL_OK);
    CHECK(o.n_points == l.n_nodes && o.n_hexes == l.n_hexes);
    CHECK(o.n_faces == l.n_wall + l.n_inner);
    int64_t tags[3] = {0, 0, 0};
    for (int64_t f = 0; f < o.n_faces; f++) {
        CHECK(o.face_off[f + 1] - o.face_off[f] == 4);
        if (o.face_tag[f] >= 1 && o.face_tag[f] <= 2) tags[o.face_tag[f]]++;
    }
    CHECK(tags[1] == l.n_wall && tags[2] == l.n_inner);
    int64_t per[4] = {0, 0, 0, 0};
    int sorted = 1;
    for (int64_t h = 0; h < o.n_hexes; h++) {
        per[o.hex_tag[h]]++;
        if (h && o.hex_tag[h] < o.hex_tag[h - 1]) sorted = 0;
    }
    CHECK(sorted);
    for (int c = 1; c <= 3; c++) CHECK(per[c] == l.n_class[c]);
    const char *names[5] = {"wall", "bl_top", "extrusion", "ideal_feature", "irregular"};
    CHECK(o.n_groups == 5);
    for (int g = 0; g < o.n_groups && g < 5; g++) CHECK(!strcmp(o.groups[g].name, names[g]));
    hbl_soup_free(&o);
    hbl_layer_free(&l);
    free(n);
    hbl_surface_free(&s);
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    (void)tm_flip; /* shared test meshes: not every helper is used here */
    RUN(extrusion_cube);
    RUN(extrusion_lblock_torus_cavity);
    RUN(extrusion_polygons_of_any_size);
    RUN(extrusion_vertex_with_two_edges);
    RUN(digon_vertex_with_valence_three);
    RUN(extrusion_cube_hexes_positive);
    RUN(cube_valence_one_on_ridges);
    RUN(cube_filled_by_one_layer);
    RUN(lblock_valence_three_on_concave_ridge);
    RUN(pyramid_apex_transition);
    RUN(triangle_surface_all_irregular);
    RUN(library_lookup_hand_valences);
    RUN(refuses_unrealizable_sequence);
    RUN(validator_catches_mutations);
    RUN(refuses_bad_valences_and_disks);
    RUN(deterministic);
    RUN(soup_groups_and_tags);
    TEST_MAIN_END();
}
