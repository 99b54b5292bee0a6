/*
 * t_refine.c -- N graded layers (issue 12; refine.c, the n_e >= 2 solver mode of the
 * pipeline, chord-free configurations): the refined layers are conformal (faces in one or
 * two hexes, the single ones exactly Q_s and Q_I), the wall is the single layer's, Q_I is
 * closed; hex counts follow from each single hex's number k of interior triangle vertices
 * (counted here from the disks, independently of refine.c); the fan of an L-block's
 * concave edge becomes an N x N block; the grading on a flat wall is s_j to 1e-9.
 */
#include "test.h"

#include "hexbl.h"
#include "testmesh.h"

#include <stdint.h>

/* The whole pipeline with N layers on a soup; returns the status, out filled. */
static hbl_status run_layers_fixed(hbl_soup *soup, int32_t N, double g, double h1,
                                   int64_t n_fixed, const int32_t *fe, const int8_t *fv,
                                   hbl_mesh_result *out)
{
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.valences.n_fixed = n_fixed;
    o.valences.fixed_edge = fe;
    o.valences.fixed_value = fv;
    o.valences.cp.time_init = o.valences.cp.time_improve = -1;
    o.valences.cp.max_nodes = 2000;
    o.layers = N;
    o.growth = g;
    o.first_height = h1;
    o.geometry.time_geometry = 60;
    hbl_diag d = {0};
    hbl_status st = hbl_mesh_soup(soup, "test", &o, out, &d);
    if (st != HBL_OK) printf("  pipeline: %s\n", d.message);
    return st;
}

static hbl_status run_layers(hbl_soup *soup, int32_t N, double g, double h1, hbl_mesh_result *out)
{
    return run_layers_fixed(soup, N, g, h1, 0, NULL, NULL, out);
}

/* k of every single-layer hex: interior vertices among its triangle's three. */
static int hex_k(const hbl_mesh_result *r, int64_t h, int32_t v)
{
    int32_t m = (int32_t)(r->surface.star_off[v + 1] - r->surface.star_off[v]);
    const int32_t *t = r->layer.disk_tri + 3 * h;
    return (t[0] >= m) + (t[1] >= m) + (t[2] >= m);
}

static int64_t ipow(int64_t b, int k)
{
    int64_t x = 1;
    while (k-- > 0) x *= b;
    return x;
}

static int64_t g_ks[4]; /* k counts of the last check_counts */

/* Per-layer hex counts predicted from the k's: layer l of a hex with k transverse
 * directions holds l^k - (l-1)^k of its sub-hexes. */
static int check_counts(const hbl_mesh_result *r, int32_t N)
{
    int64_t *want = calloc((size_t)N + 2, sizeof(int64_t)), *got = calloc((size_t)N + 2, sizeof(int64_t));
    int64_t total = 0, ks[4] = {0, 0, 0, 0};
    for (int32_t v = 0; v < r->surface.nv; v++)
        for (int64_t h = r->layer.disk_off[v]; h < r->layer.disk_off[v + 1]; h++) {
            int k = hex_k(r, h, v);
            ks[k]++;
            total += ipow(N, k);
            for (int32_t l = 1; l <= N; l++) want[l] += ipow(l, k) - ipow(l - 1, k);
        }
    for (int64_t h = 0; h < r->refined.n_hexes; h++)
        if (r->refined.hex_layer[h] >= 1 && r->refined.hex_layer[h] <= N) got[r->refined.hex_layer[h]]++;
    memcpy(g_ks, ks, sizeof ks);
    int ok = ks[0] == 0 && total == r->refined.n_hexes;
    for (int32_t l = 1; l <= N; l++) ok &= want[l] == got[l];
    if (!ok)
        printf("  counts: k=0..3: %lld %lld %lld %lld, %lld hexes predicted, %lld made\n",
               (long long)ks[0], (long long)ks[1], (long long)ks[2], (long long)ks[3],
               (long long)total, (long long)r->refined.n_hexes);
    free(want);
    free(got);
    return ok;
}

/* Every edge valence >= 2 and every D_v without a chord (test-side check). */
static int check_mode(const hbl_mesh_result *r)
{
    for (int32_t e = 0; e < r->surface.ne; e++)
        if (r->valences.n[e] < 2) return 0;
    for (int32_t v = 0; v < r->surface.nv; v++) {
        int32_t m = (int32_t)(r->surface.star_off[v + 1] - r->surface.star_off[v]);
        for (int64_t h = r->layer.disk_off[v]; h < r->layer.disk_off[v + 1]; h++)
            for (int k = 0; k < 3; k++) {
                int32_t x = r->layer.disk_tri[3 * h + k], y = r->layer.disk_tri[3 * h + (k + 1) % 3];
                if (x < m && y < m && y != (x + 1) % m) return 0;
            }
    }
    return 1;
}

static void check_refined(hbl_soup *soup, int32_t N, const char *what)
{
    hbl_mesh_result r;
    hbl_status st = run_layers(soup, N, 1.2, 0, &r);
    CHECKF(st == HBL_OK, "%s N=%d", what, N);
    if (st == HBL_OK) {
        CHECKF(check_mode(&r), "%s: valence 1 or a chord", what);
        CHECKF(r.report.refined_valid == 1, "%s N=%d: refined layer not validated", what, N);
        CHECKF(r.refine_check.coverage == 1.0, "%s N=%d: coverage %g", what, N, r.refine_check.coverage);
        CHECKF(check_counts(&r, N), "%s N=%d: hex counts", what, N);
        /* the validator again, standalone, and the wall nodes in place */
        hbl_refine_check c;
        hbl_diag d = {0};
        CHECK(hbl_layer_validate_refined(&r.surface, &r.layer, &r.refined, &c, &d) == HBL_OK);
        CHECK(c.covered == r.layer.n_wall);
        int same = r.refined.n_wall == r.layer.n_wall;
        for (int64_t i = 0; same && i < 4 * r.layer.n_wall; i++)
            same = r.refined.wall_vtx[i] == r.layer.wall_vtx[i];
        int64_t ns = (int64_t)r.surface.nv + r.surface.ne + r.surface.nf;
        for (int64_t i = 0; same && i < 3 * ns; i++) same = r.refined.xyz[i] == r.layer.xyz[i];
        CHECKF(same, "%s: wall changed", what);
        /* midpoint subdivision: a mid-edge node is the mean of its edge's ends */
        for (int32_t e = 0; e < r.surface.ne; e++) {
            const double *a = r.surface.xyz + 3 * (int64_t)r.surface.e_vtx[2 * e];
            const double *b = r.surface.xyz + 3 * (int64_t)r.surface.e_vtx[2 * e + 1];
            const double *p = r.refined.xyz + 3 * ((int64_t)r.surface.nv + e);
            for (int k = 0; k < 3; k++) CHECK(fabs(p[k] - 0.5 * (a[k] + b[k])) <= 1e-15 * (1 + fabs(p[k])));
        }
    }
    hbl_mesh_result_free(&r);
}

TEST(refined_layers_are_conformal_and_counted)
{
    hbl_soup s;
    int32_t Ns[3] = {2, 3, 5};
    for (int i = 0; i < 3; i++) {
        tm_cube(&s, 2);
        check_refined(&s, Ns[i], "cube");
        hbl_soup_free(&s);
        tm_lblock(&s, 2);
        check_refined(&s, Ns[i], "lblock");
        hbl_soup_free(&s);
    }
    tm_cavity_box(&s, 1); /* concave corners of the cavity: k = 3 hexes */
    check_refined(&s, 3, "cavity box");
    CHECKF(g_ks[2] > 0 && g_ks[3] > 0, "cavity box: %lld fan hexes, %lld corner hexes",
           (long long)g_ks[2], (long long)g_ks[3]);
    hbl_soup_free(&s);
    tm_torus(&s, 1);
    check_refined(&s, 4, "torus");
    hbl_soup_free(&s);
    tm_pyramid_split(&s, 1.0, 0.8);
    check_refined(&s, 3, "pyramid (split)");
    hbl_soup_free(&s);
}

/* The cube: with layers every corner keeps (2,2,2) (the extrusion), N stacked hexes on
 * every wall quad. */
TEST(cube_corners_are_222)
{
    hbl_soup s;
    tm_cube(&s, 2);
    hbl_mesh_result r;
    CHECK(run_layers(&s, 4, 1.2, 0, &r) == HBL_OK);
    for (int32_t e = 0; e < r.surface.ne; e++) CHECK(r.valences.n[e] == 2);
    for (int32_t v = 0; v < r.surface.nv; v++)
        if (r.surface.star_off[v + 1] - r.surface.star_off[v] == 3)
            CHECK(r.layer.disk_off[v + 1] - r.layer.disk_off[v] == 3);
    CHECK(r.refined.n_hexes == 4 * r.layer.n_wall);
    CHECK(r.layer.n_wall == 6 * 4 * 4);
    CHECK(r.refine_check.coverage == 1.0);
    hbl_mesh_result_free(&r);
    hbl_soup_free(&s);
}

/* Faces of hex hx (corners by direction and side, as sets) shared between the hexes of
 * one group: the count of shared faces tells an N x N block (2 N (N - 1)) apart. */
static int same_face(const int32_t *a, int fa, const int32_t *b, int fb)
{
    static const int8_t F[6][4] = {{0, 3, 4, 7}, {1, 2, 5, 6}, {0, 1, 4, 5},
                                   {3, 2, 7, 6}, {0, 1, 2, 3}, {4, 5, 6, 7}};
    int hit = 0;
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) hit += a[F[fa][i]] == b[F[fb][j]];
    return hit == 4;
}

/* L-block with 5 layers: the concave vertical edge (n_e = 3) has a fan hex at each of its
 * vertices' configurations; each becomes 25 sub-hexes forming a 5 x 5 block (40 faces
 * shared inside the block), 2l - 1 of them in layer l. The refined hexes of single hex h
 * are consecutive, N^k each, in the order of h (hexbl.h).
 * The concave edge is fixed to 3 here: left to itself the n_e >= 2 solver extrudes it (at
 * its ends, where it meets the convex top and bottom ridges, a 3 needs a partner valence
 * != 2; the single layer takes 1 on a ridge, n_e >= 2 leaves only 3 or 4 there, whose cost
 * (3 - 1)^2 exceeds the 1 per edge that extruding the concave edge costs). */
TEST(lblock_concave_edge_has_5x5_fan)
{
    hbl_soup s;
    tm_lblock(&s, 2);
    hbl_mesh_result r;
    const int32_t N = 5;
    hbl_surface sf;
    hbl_ideal id;
    hbl_diag d0 = {0};
    CHECK(hbl_surface_build(&s, "lblock", &sf, &d0) == HBL_OK);
    CHECK(hbl_ideal_compute(&sf, &id, &d0) == HBL_OK);
    int32_t fe[64];
    int8_t fv[64];
    int64_t nfix = 0;
    for (int32_t e = 0; e < sf.ne && nfix < 64; e++)
        if (fabs(id.alpha[e] - 1.5 * 3.14159265358979) < 1e-6) fe[nfix] = e, fv[nfix++] = 3;
    CHECK(nfix == 2);
    hbl_ideal_free(&id);
    hbl_surface_free(&sf);
    CHECK(run_layers_fixed(&s, N, 1.2, 0, nfix, fe, fv, &r) == HBL_OK);
    CHECK(check_mode(&r));
    CHECK(r.report.refined_valid && r.refine_check.coverage == 1.0);
    int concave = 0;
    for (int32_t e = 0; e < r.surface.ne; e++) concave += r.valences.n[e] == 3;
    CHECK(concave >= 2);
    int64_t at = 0, fans = 0;
    for (int32_t v = 0; v < r.surface.nv; v++)
        for (int64_t h = r.layer.disk_off[v]; h < r.layer.disk_off[v + 1]; h++) {
            int k = hex_k(&r, h, v);
            int64_t cnt = ipow(N, k);
            if (k == 2) {
                fans++;
                int per_layer[6] = {0, 0, 0, 0, 0, 0}, shared = 0;
                for (int64_t i = at; i < at + cnt; i++) {
                    per_layer[r.refined.hex_layer[i]]++;
                    for (int64_t j = i + 1; j < at + cnt; j++)
                        for (int fa = 0; fa < 6; fa++)
                            for (int fb = 0; fb < 6; fb++)
                                shared += same_face(r.refined.hex_vtx + 8 * i, fa,
                                                    r.refined.hex_vtx + 8 * j, fb);
                }
                CHECKF(shared == 2 * N * (N - 1), "fan block: %d shared faces", shared);
                for (int l = 1; l <= N; l++) CHECK(per_layer[l] == 2 * l - 1);
            }
            at += cnt;
        }
    CHECK(at == r.refined.n_hexes);
    CHECKF(fans >= 2 * (concave - 1), "%lld fan hexes", (long long)fans);
    hbl_mesh_result_free(&r);
    hbl_soup_free(&s);
}

/* Grading on a flat wall: at a vertex in the middle of a cube face, the N + 1 nodes on the
 * layer edge into the volume sit at s_j of it (1e-9), successive heights grow by g, and with
 * --first-height the first one is h1. */
TEST(grading_on_flat_wall)
{
    const int32_t N = 6;
    const double g = 1.3, h1 = 0.004;
    hbl_soup s;
    tm_cube(&s, 4);
    hbl_mesh_result r;
    CHECK(run_layers(&s, N, g, h1, &r) == HBL_OK);
    /* the face centre (0.5, 0.5, 0) */
    int32_t v = -1;
    for (int32_t i = 0; i < r.surface.nv; i++) {
        const double *x = r.surface.xyz + 3 * (int64_t)i;
        if (fabs(x[0] - 0.5) < 1e-12 && fabs(x[1] - 0.5) < 1e-12 && fabs(x[2]) < 1e-12) v = i;
    }
    CHECK(v >= 0);
    if (v < 0) goto out;
    /* its layer edge in the single layer: the corner-4 node of its hexes (P3) */
    int64_t h0 = r.layer.disk_off[v];
    int32_t top = r.layer.hex_vtx[8 * h0 + 4];
    const double *a = r.layer.xyz + 3 * (int64_t)v, *b = r.layer.xyz + 3 * (int64_t)top;
    double ab[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    double L2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2], L = sqrt(L2);
    double t[64];
    int n = 0;
    for (int64_t p = 0; p < r.refined.n_nodes && n < 64; p++) {
        const double *x = r.refined.xyz + 3 * p;
        double ap[3] = {x[0] - a[0], x[1] - a[1], x[2] - a[2]};
        double dot = ap[0] * ab[0] + ap[1] * ab[1] + ap[2] * ab[2];
        double c[3] = {ap[1] * ab[2] - ap[2] * ab[1], ap[2] * ab[0] - ap[0] * ab[2],
                       ap[0] * ab[1] - ap[1] * ab[0]};
        double off = sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]) / L;
        if (off <= 1e-12 * L && dot >= -1e-12 * L2 && dot <= L2 * (1 + 1e-12)) t[n++] = dot / L2;
    }
    CHECKF(n == N + 1, "%d nodes on the layer edge", n);
    for (int i = 1; i < n; i++)
        for (int j = i; j > 0 && t[j - 1] > t[j]; j--) {
            double x = t[j];
            t[j] = t[j - 1];
            t[j - 1] = x;
        }
    if (n == N + 1) {
        double den = pow(g, N) - 1;
        for (int j = 0; j <= N; j++)
            CHECKF(fabs(t[j] - (pow(g, j) - 1) / den) <= 1e-9, "s_%d = %.12g, want %.12g", j, t[j],
                   (pow(g, j) - 1) / den);
        for (int j = 1; j + 1 <= N; j++)
            CHECK(fabs((t[j + 1] - t[j]) / (t[j] - t[j - 1]) - g) <= 1e-9);
        /* the face centre is far from everything: the first height is the asked one, up to
         * the placement's own regularisation (place.c offset_vector: H / 1.001 on a flat
         * wall), not the refinement's */
        CHECKF(fabs(t[1] * L - h1) <= 2e-3 * h1, "first height %.12g, asked %.12g", t[1] * L, h1);
        CHECK(fabs(L - h1 / hbl_layer_fraction(N, g, 1)) <= 2e-3 * L);
        CHECK(fabs(ab[0]) < 1e-9 && fabs(ab[1]) < 1e-9); /* along the normal */
    }
    CHECK(fabs(r.report.first_height_asked - h1) == 0);
    CHECK(r.report.first_height_within_10pct > 0.5);
    /* where nothing capped the stack, the grading alone sets the first height */
    CHECK(r.report.full_stack_fraction > 0 && r.report.full_stack_fraction <= 1);
    CHECKF(r.report.first_height_within_10pct_full >= 0.9, "%.3f of the full stacks within 10 %%",
           r.report.first_height_within_10pct_full);
out:
    hbl_mesh_result_free(&r);
    hbl_soup_free(&s);
}

TEST(fraction_function)
{
    CHECK(hbl_layer_fraction(5, 1.2, 0) == 0);
    CHECK(hbl_layer_fraction(5, 1.2, 5) == 1);
    CHECK(fabs(hbl_layer_fraction(4, 1.0, 1) - 0.25) < 1e-15);
    CHECK(fabs(hbl_layer_fraction(3, 2.0, 1) - 1.0 / 7) < 1e-15);
    CHECK(fabs(hbl_layer_fraction(3, 2.0, 2) - 3.0 / 7) < 1e-15);
    CHECK(fabs(hbl_layer_fraction(3, 0.5, 1) - 0.5 / 0.875) < 1e-14);
}

/* A single layer with chords (the octahedron's ridges want n_e = 1) cannot be refined:
 * refine.c says which edge mixes the classes. */
TEST(chords_are_refused)
{
    hbl_soup s;
    tm_octahedron(&s, 1.0);
    hbl_surface surf;
    hbl_diag d = {0};
    CHECK(hbl_surface_build(&s, "oct", &surf, &d) == HBL_OK);
    int8_t *n = tm_valences(&surf, 1, 1);
    CHECK(n != NULL);
    int ones = 0;
    for (int32_t e = 0; n && e < surf.ne; e++) ones += n[e] == 1;
    CHECK(ones > 0);
    hbl_layer l;
    CHECK(hbl_layer_build(&surf, n, NULL, NULL, &l, &d) == HBL_OK);
    hbl_layer rl;
    hbl_refine_options ro = {3, 1.2};
    hbl_diag d2 = {0};
    CHECK(hbl_layer_refine(&surf, &l, &ro, &rl, &d2) == HBL_ERR_INFEASIBLE);
    CHECK(!strcmp(d2.kind, "refine-mixed-class"));
    CHECK(rl.hex_vtx == NULL);
    /* and the chord-free layer build refuses those valences */
    hbl_layer_options lo = {0, 1};
    hbl_layer l2;
    hbl_diag d3 = {0};
    CHECK(hbl_layer_build(&surf, n, NULL, &lo, &l2, &d3) == HBL_ERR_INFEASIBLE);
    CHECK(!strcmp(d3.kind, "no-chord-free-disk"));
    hbl_layer_free(&l);
    free(n);
    hbl_surface_free(&surf);
    hbl_soup_free(&s);
    /* the pipeline with layers solves it with n_e >= 2 instead */
    tm_octahedron(&s, 1.0);
    hbl_mesh_result r;
    CHECK(run_layers(&s, 3, 1.2, 0, &r) == HBL_OK);
    CHECK(check_mode(&r));
    hbl_mesh_result_free(&r);
    hbl_soup_free(&s);
}

/* The validator must reject broken refined layers, or the tests above are void. */
TEST(validator_rejects_broken_refinements)
{
    hbl_soup s;
    tm_lblock(&s, 1);
    hbl_mesh_result r;
    CHECK(run_layers(&s, 3, 1.2, 0, &r) == HBL_OK);
    hbl_layer *f = &r.refined;
    hbl_diag d = {0};
    CHECK(hbl_layer_validate_refined(&r.surface, &r.layer, f, NULL, &d) == HBL_OK);
    /* a node of one hex replaced by another's: faces no longer match */
    int32_t keep = f->hex_vtx[8 * 7 + 6];
    f->hex_vtx[8 * 7 + 6] = f->hex_vtx[8 * 100 + 6];
    hbl_diag d1 = {0};
    CHECK(hbl_layer_validate_refined(&r.surface, &r.layer, f, NULL, &d1) == HBL_ERR_INTERNAL);
    f->hex_vtx[8 * 7 + 6] = keep;
    /* one hex fewer */
    f->n_hexes--;
    hbl_diag d2 = {0};
    CHECK(hbl_layer_validate_refined(&r.surface, &r.layer, f, NULL, &d2) == HBL_ERR_INTERNAL);
    f->n_hexes++;
    /* a wall node moved */
    f->xyz[3 * r.surface.nv] += 1e-9;
    hbl_diag d3 = {0};
    CHECK(hbl_layer_validate_refined(&r.surface, &r.layer, f, NULL, &d3) == HBL_ERR_INTERNAL);
    CHECK(!strcmp(d3.kind, "refined-wall"));
    f->xyz[3 * r.surface.nv] -= 1e-9;
    /* layers mislabelled: the coverage walk sees it */
    hbl_refine_check c;
    for (int64_t h = 0; h < f->n_hexes; h++)
        if (f->hex_layer[h] == 1) {
            f->hex_layer[h] = 2;
            break;
        }
    hbl_diag d4 = {0};
    CHECK(hbl_layer_validate_refined(&r.surface, &r.layer, f, &c, &d4) == HBL_OK);
    CHECK(c.covered == c.wall_quads - 1);
    hbl_mesh_result_free(&r);
    hbl_soup_free(&s);
}

/* layers = 1 (and 0) change nothing: the same layer as without the fields. */
TEST(one_layer_is_todays_layer)
{
    hbl_soup s;
    tm_lblock(&s, 2);
    hbl_mesh_result a, b;
    CHECK(run_layers(&s, 0, 0, 0, &a) == HBL_OK);
    CHECK(run_layers(&s, 1, 1.5, 0, &b) == HBL_OK);
    CHECK(a.layer.n_hexes == b.layer.n_hexes && a.layer.n_nodes == b.layer.n_nodes);
    CHECK(!memcmp(a.layer.hex_vtx, b.layer.hex_vtx, (size_t)a.layer.n_hexes * 32));
    CHECK(!memcmp(a.layer.xyz, b.layer.xyz, (size_t)a.layer.n_nodes * 24));
    CHECK(b.refined.n_hexes == 0 && b.report.layers == 1);
    hbl_mesh_result_free(&a);
    hbl_mesh_result_free(&b);
    hbl_soup_free(&s);
}

/* The report's single-layer energy (a second solve with the domains before --layers
 * raised them) is the energy of the run with one layer, computed apart, and it is below
 * the n_e >= 2 energy on the L-block and the cube, whose convex ridges take n_e = 1 in a
 * single layer; not above it on a pyramid (whose apex is a sub-problem). */
TEST(single_layer_energy_beside)
{
    int subproblems = 0;
    for (int shape = 0; shape < 3; shape++) {
        hbl_soup s;
        if (shape == 0) tm_lblock(&s, 2);
        else if (shape == 1) tm_cube(&s, 3);
        else tm_pyramid(&s, 1, 0.6);
        hbl_mesh_result one, many;
        CHECK(run_layers(&s, 1, 0, 0, &one) == HBL_OK);
        CHECK(run_layers(&s, 4, 1.2, 0, &many) == HBL_OK);
        const hbl_report *a = &one.report, *b = &many.report;
        subproblems += b->single_layer_subproblems;
        CHECKF(b->single_layer_proved == b->single_layer_subproblems &&
                   b->single_layer_subproblems == a->n_sub &&
                   a->n_proved == a->n_sub,
               "shape %d: %d of %d proved (one layer: %d of %d)", shape, b->single_layer_proved,
               b->single_layer_subproblems, a->n_proved, a->n_sub);
        CHECKF(fabs(b->energy_single_layer - a->energy) <= 1e-9 * (1 + a->energy) &&
                   (shape == 2 ? b->energy_single_layer <= b->energy
                               : b->energy_single_layer < b->energy - 1e-9) &&
                   isfinite(b->t_single_layer_solve),
               "shape %d: single layer %.17g, one-layer run %.17g, n_e >= 2 %.17g", shape,
               b->energy_single_layer, a->energy, b->energy);
        CHECK(isnan(a->energy_single_layer));
        hbl_mesh_result_free(&one);
        hbl_mesh_result_free(&many);
        hbl_soup_free(&s);
    }
    CHECKF(subproblems > 0, "no sub-problem solved in %d shapes", 3);
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    RUN(fraction_function);
    RUN(refined_layers_are_conformal_and_counted);
    RUN(cube_corners_are_222);
    RUN(lblock_concave_edge_has_5x5_fan);
    RUN(grading_on_flat_wall);
    RUN(chords_are_refused);
    RUN(validator_rejects_broken_refinements);
    RUN(one_layer_is_todays_layer);
    RUN(single_layer_energy_beside);
    TEST_MAIN_END();
}
