/*
 * t_thickness.c -- the thickness field before placement (thickness.c, place.c's
 * base_thickness and hex_targets; paper 5.4).
 *
 * Shapes (testmesh.h): thin slabs (1/50 and 1/1000 of their width), the same slab beside a
 * large component far away, a channel (a slot-shaped part of the volume between two
 * blocks), two fins with the slot between them, nested shells (a box with a cavity, walls
 * of 1/20), two cubes nearly touching (a gap outside the volume), knife edges.
 *
 * Properties asserted, with every geometric quantity recomputed here from positions
 * (brute force over the faces, independently of thickness.c and overlap.c):
 *  - after placement and untangling through hbl_layer_geometry: no hex inverted; every
 *    inner node inside the volume (winding number); every inner node of a vertex's hexes
 *    strictly nearer to that vertex's own wall than to the opposite wall (faces within
 *    60 degrees of facing it), i.e. a layer never reaches the mid-surface;
 *  - the field: h_w <= max((1 + g) h_v / a_v a_w, h_v + g |vw|) on every edge (a: asked),
 *    the largest such field below the input; h never above the asked thickness, the
 *    proximity distance of a slab vertex is the slab's thickness, a cavity wall counts, a
 *    gap between two components does not, a component far away changes nothing;
 *  - a thin slab with a tiny asked thickness stays within it after untangling;
 *  - same input, same field and positions (bytes).
 * HBL_VERBOSE=1 prints the measured numbers.
 */
#include "test.h"

#include "hbl_internal.h"
#include "testmesh.h"

#include <math.h>

static int verbose;

/* ---- test-side geometry ---------------------------------------------------------------- */

static double tnorm(const double *a) { return sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]); }


/* Distance from p to segment ab. */
static double seg_dist(const double *p, const double *a, const double *b)
{
    double u[3], w[3];
    for (int j = 0; j < 3; j++) {
        u[j] = b[j] - a[j];
        w[j] = p[j] - a[j];
    }
    double uu = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
    double t = uu > 0 ? (w[0] * u[0] + w[1] * u[1] + w[2] * u[2]) / uu : 0;
    t = t < 0 ? 0 : t > 1 ? 1 : t;
    for (int j = 0; j < 3; j++) w[j] -= t * u[j];
    return tnorm(w);
}

/* Distance from p to triangle abc: the plane when the foot is inside, else the edges. */
static double tri_dist(const double *p, const double *a, const double *b, const double *c)
{
    double u[3], v[3], n[3], w[3];
    for (int j = 0; j < 3; j++) {
        u[j] = b[j] - a[j];
        v[j] = c[j] - a[j];
        w[j] = p[j] - a[j];
    }
    n[0] = u[1] * v[2] - u[2] * v[1];
    n[1] = u[2] * v[0] - u[0] * v[2];
    n[2] = u[0] * v[1] - u[1] * v[0];
    double nn = tnorm(n);
    if (nn > 0) {
        double h = (w[0] * n[0] + w[1] * n[1] + w[2] * n[2]) / nn, q[3];
        for (int j = 0; j < 3; j++) q[j] = p[j] - h * n[j] / nn;
        /* barycentric signs of the foot */
        const double *T[3] = {a, b, c};
        int inside = 1;
        for (int e = 0; e < 3 && inside; e++) {
            const double *x = T[e], *y = T[(e + 1) % 3];
            double d1[3], d2[3], cr[3];
            for (int j = 0; j < 3; j++) {
                d1[j] = y[j] - x[j];
                d2[j] = q[j] - x[j];
            }
            cr[0] = d1[1] * d2[2] - d1[2] * d2[1];
            cr[1] = d1[2] * d2[0] - d1[0] * d2[2];
            cr[2] = d1[0] * d2[1] - d1[1] * d2[0];
            inside = cr[0] * n[0] + cr[1] * n[1] + cr[2] * n[2] >= 0;
        }
        if (inside) return fabs(h);
    }
    double d = seg_dist(p, a, b), d2 = seg_dist(p, b, c), d3 = seg_dist(p, c, a);
    return d < d2 ? (d < d3 ? d : d3) : (d2 < d3 ? d2 : d3);
}

static double face_dist(const hbl_surface *s, int32_t f, const double *p)
{
    int64_t o = s->f_off[f], k = s->f_off[f + 1] - o;
    double best = INFINITY;
    for (int64_t i = 1; i + 1 < k; i++) {
        double d = tri_dist(p, s->xyz + 3 * (int64_t)s->f_vtx[o], s->xyz + 3 * (int64_t)s->f_vtx[o + i],
                            s->xyz + 3 * (int64_t)s->f_vtx[o + i + 1]);
        if (d < best) best = d;
    }
    return best;
}

/* Inward unit normal of face f (Newell), computed here. */
static void tface_normal(const hbl_surface *s, int32_t f, double *n)
{
    n[0] = n[1] = n[2] = 0;
    int64_t o = s->f_off[f], k = s->f_off[f + 1] - o;
    for (int64_t i = 0; i < k; i++) {
        const double *a = s->xyz + 3 * (int64_t)s->f_vtx[o + i];
        const double *b = s->xyz + 3 * (int64_t)s->f_vtx[o + (i + 1) % k];
        n[0] -= (a[1] - b[1]) * (a[2] + b[2]);
        n[1] -= (a[2] - b[2]) * (a[0] + b[0]);
        n[2] -= (a[0] - b[0]) * (a[1] + b[1]);
    }
    double l = tnorm(n);
    for (int j = 0; j < 3; j++) n[j] /= l;
}

/* ---- running the geometry -------------------------------------------------------------- */

typedef struct run {
    hbl_surface s;
    hbl_layer l;
    hbl_geometry_result g;
    double *fn; /* inward face normals (test-side) */
    double *vn; /* vertex normals: mean of the star's face normals */
} run;

static void run_free(run *r)
{
    hbl_geometry_result_free(&r->g);
    hbl_layer_free(&r->l);
    hbl_surface_free(&r->s);
    free(r->fn);
    free(r->vn);
    memset(r, 0, sizeof *r);
}

/* Valences: 0 extrusion, 1 solved with a node budget (reproducible), branch and bound alone. */
static int8_t *valences(const hbl_surface *s, int solved) { return tm_valences(s, solved, 1); }

/* Surface, layer and geometry of a soup (freed). 0 on success. */
static int run_soup(hbl_soup *soup, int solved, const hbl_geometry_options *go, run *r)
{
    memset(r, 0, sizeof *r);
    hbl_diag d = {0};
    hbl_status st = hbl_surface_build(soup, "built", &r->s, &d);
    hbl_soup_free(soup);
    if (st != HBL_OK) return -1;
    int8_t *n = valences(&r->s, solved);
    if (!n) return -1;
    st = hbl_layer_build(&r->s, n, NULL, NULL, &r->l, &d);
    free(n);
    if (st != HBL_OK) return -1;
    st = hbl_layer_geometry(&r->s, &r->l, go, &r->g, &d);
    if (st != HBL_OK) return -1;
    r->fn = malloc((size_t)r->s.nf * 3 * sizeof(double));
    r->vn = calloc((size_t)r->s.nv * 3, sizeof(double));
    for (int32_t f = 0; f < r->s.nf; f++) tface_normal(&r->s, f, r->fn + 3 * (int64_t)f);
    for (int32_t v = 0; v < r->s.nv; v++) {
        double *n3 = r->vn + 3 * (int64_t)v;
        for (int64_t k = r->s.star_off[v]; k < r->s.star_off[v + 1]; k++)
            for (int j = 0; j < 3; j++) n3[j] += r->fn[3 * (int64_t)r->s.star_face[k] + j];
        double l = tnorm(n3);
        for (int j = 0; j < 3; j++) n3[j] /= l;
    }
    return 0;
}

typedef struct layer_stats {
    int64_t inverted, outside, past_mid;
    double max_depth;  /* largest distance of an inner node to the wall */
    double max_ratio;  /* of that distance to the asked thickness H (if H given) */
} layer_stats;

/* The checks of the file header on run r, H the asked absolute thickness (0: ratio). */
static layer_stats layer_check(const run *r, double H)
{
    layer_stats ls = {0, 0, 0, 0, 0};
    const hbl_surface *s = &r->s;
    const hbl_layer *l = &r->l;
    int64_t ns = (int64_t)s->nv + s->ne + s->nf;
    for (int64_t h = 0; h < l->n_hexes; h++) ls.inverted += tm_hex_inverted(l->xyz, l->hex_vtx + 8 * h);
    uint8_t *seen = calloc((size_t)l->n_nodes, 1);
    for (int32_t v = 0; v < s->nv; v++) {
        const double *nv = r->vn + 3 * (int64_t)v;
        for (int64_t t = 8 * l->disk_off[v]; t < 8 * l->disk_off[v + 1]; t++) {
            int32_t node = l->hex_vtx[t];
            if (node < ns) continue;
            const double *p = l->xyz + 3 * (int64_t)node;
            /* own wall: the nearest plane of v's faces (at a concave corner the node sits on
             * the diagonal, nearer to those planes than to their corner point; at a ridge
             * the copies of the other side's nodes are near that side's plane); the
             * opposite wall: the faces within 60 degrees of facing v */
            double own = INFINITY, opp = INFINITY, any = INFINITY;
            for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++) {
                int32_t f = s->star_face[k];
                const double *q = s->xyz + 3 * (int64_t)v, *nf = r->fn + 3 * (int64_t)f;
                double dp = fabs((p[0] - q[0]) * nf[0] + (p[1] - q[1]) * nf[1] + (p[2] - q[2]) * nf[2]);
                if (dp < own) own = dp;
            }
            for (int32_t f = 0; f < s->nf; f++) {
                double c = r->fn[3 * (int64_t)f] * nv[0] + r->fn[3 * (int64_t)f + 1] * nv[1] +
                           r->fn[3 * (int64_t)f + 2] * nv[2];
                double dd = face_dist(s, f, p);
                if (dd < any) any = dd;
                if (c < -0.5 && dd < opp) opp = dd;
            }
            if (!(own < opp)) {
                if (verbose && ls.past_mid < 3)
                    printf("    past mid: vertex %d (%g %g %g) n (%.2f %.2f %.2f) node (%g %g %g) own "
                           "%g opp %g\n",
                           v, s->xyz[3 * v], s->xyz[3 * v + 1], s->xyz[3 * v + 2], nv[0], nv[1],
                           nv[2], p[0], p[1], p[2], own, opp);
                ls.past_mid++;
            }
            if (!seen[node]) {
                seen[node] = 1;
                if (tm_winding(s, p) < 0.5) ls.outside++;
                if (any > ls.max_depth) ls.max_depth = any;
            }
        }
    }
    free(seen);
    if (H > 0) ls.max_ratio = ls.max_depth / H;
    return ls;
}

static void print_stats(const char *name, const run *r, const layer_stats *ls)
{
    if (!verbose) return;
    printf("  %-28s hexes %6lld  inverted %lld (placed %lld)  outside %lld  past-mid %lld  "
           "depth %.3g (x%.3g H)  full %.3f  proximity %d  rounds %d  thinned %lld  "
           "field %.2g s  place %.2g s\n",
           name, (long long)r->l.n_hexes, (long long)ls->inverted,
           (long long)r->g.inverted_placed, (long long)ls->outside, (long long)ls->past_mid,
           ls->max_depth, ls->max_ratio, r->g.frac_full_thickness, r->g.n_proximity,
           r->g.rounds, (long long)r->g.n_thinned, r->g.t_thickness, r->g.t_place);
}

/* ---- tests ------------------------------------------------------------------------------- */

/* Build, place, untangle and check; returns the stats (and the run in *keep if given). */
static layer_stats check_shape_opts(const char *name, hbl_soup *soup, int solved,
                                    const hbl_geometry_options *go, int assert_props)
{
    run r;
    layer_stats ls = {-1, -1, -1, 0, 0};
    int rc = run_soup(soup, solved, go, &r);
    CHECKF(rc == 0, "%s: pipeline", name);
    if (rc) {
        run_free(&r);
        return ls;
    }
    ls = layer_check(&r, go->thickness);
    print_stats(name, &r, &ls);
    if (assert_props) {
        CHECKF(ls.inverted == 0, "%s: %lld inverted hexes", name, (long long)ls.inverted);
        CHECKF(ls.outside == 0, "%s: %lld inner nodes outside the volume", name,
               (long long)ls.outside);
        CHECKF(ls.past_mid == 0, "%s: %lld inner nodes past the mid-surface", name,
               (long long)ls.past_mid);
    }
    run_free(&r);
    return ls;
}

static layer_stats check_shape(const char *name, hbl_soup *soup, int solved, double H)
{
    hbl_geometry_options go;
    memset(&go, 0, sizeof go);
    go.thickness = H;
    return check_shape_opts(name, soup, solved, &go, 1);
}

/* Slabs of 1/50 and 1/1000 of their width, with the ratio thickness and absolute ones
 * far above, near and far below the slab's: valid, inside, never past the mid-plane, and
 * an asked thickness below the proximity cap is kept (no inner node deeper than it). */
TEST(thin_slabs)
{
    const double ts[2] = {1.0 / 50, 1.0 / 1000};
    const double Hs[4] = {0, 0.1, 1e-3, 1e-4};
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 4; j++) {
            char name[64];
            snprintf(name, sizeof name, "slab t=%g H=%g", ts[i], Hs[j]);
            hbl_soup soup;
            tm_slab(&soup, ts[i], 6);
            layer_stats ls = check_shape(name, &soup, 0, Hs[j]);
            CHECKF(ls.max_depth < 0.5 * ts[i], "%s: depth %g", name, ls.max_depth);
            if (Hs[j] > 0 && Hs[j] < 0.4 * ts[i])
                CHECKF(ls.max_depth <= 1.0001 * Hs[j], "%s: depth %g > H", name, ls.max_depth);
        }
}

/* The slab beside a large component far away: the field of the slab does not change
 * (same distances, bit for bit), and the layer of both keeps the properties. */
TEST(slab_beside_far_component)
{
    hbl_soup a, b, big;
    tm_slab(&a, 1.0 / 1000, 6);
    tm_slab(&b, 1.0 / 1000, 6);
    tm_cube(&big, 4);
    for (int64_t p = 0; p < big.n_points; p++)
        for (int c = 0; c < 3; c++) big.xyz[3 * p + c] *= 50;
    tm_append(&b, &big, 100, 0, 0);
    hbl_surface sa, sb;
    hbl_diag d = {0};
    CHECK(hbl_surface_build(&a, "slab", &sa, &d) == HBL_OK);
    CHECK(hbl_surface_build(&b, "slab+cube", &sb, &d) == HBL_OK);
    hbl_soup_free(&a);
    CHECK(sb.n_comp == 2);
    double *fa = malloc((size_t)sa.nf * 3 * sizeof(double)), *fb = malloc((size_t)sb.nf * 3 * sizeof(double));
    for (int32_t f = 0; f < sa.nf; f++) tface_normal(&sa, f, fa + 3 * (int64_t)f);
    for (int32_t f = 0; f < sb.nf; f++) tface_normal(&sb, f, fb + 3 * (int64_t)f);
    double *ra = malloc((size_t)sb.nv * sizeof(double)), *da = malloc((size_t)sa.nv * sizeof(double));
    double *db = malloc((size_t)sb.nv * sizeof(double));
    for (int32_t v = 0; v < sb.nv; v++) ra[v] = 1000;
    CHECK(hbli_wall_proximity(&sa, fa, ra, da, &d) == HBL_OK);
    CHECK(hbli_wall_proximity(&sb, fb, ra, db, &d) == HBL_OK);
    /* the slab's vertices come first in both (same points, same order) */
    int same = 1;
    for (int32_t v = 0; v < sa.nv; v++) same &= memcmp(&da[v], &db[v], sizeof(double)) == 0;
    CHECK(same);
    /* a top vertex inside the slab sees the bottom at the slab's thickness */
    int32_t inside = 0;
    for (int32_t v = 0; v < sa.nv; v++) {
        const double *x = sa.xyz + 3 * (int64_t)v;
        if (x[0] > 0.01 && x[0] < 0.99 && x[1] > 0.01 && x[1] < 0.99) {
            CHECK_NEAR(da[v], 1.0 / 1000, 1e-12);
            inside++;
        }
    }
    CHECK(inside == 2 * 25);
    free(fa);
    free(fb);
    free(ra);
    free(da);
    free(db);
    hbl_surface_free(&sa);
    hbl_surface_free(&sb);
    check_shape("slab t=0.001 + far cube", &b, 0, 0);
}

/* Distances the proximity rule must see and must not see: the wall of a cavity counts
 * (nested shells), the gap between two components does not (each layer lies in its own
 * volume), a channel's floor sees its ceiling. */
TEST(proximity_rules)
{
    hbl_diag d = {0};
    for (int shape = 0; shape < 3; shape++) {
        hbl_soup soup;
        if (shape == 0) tm_thin_shell(&soup, 0.05, 3);
        else if (shape == 1) tm_cube_pair(&soup, 0.01, 3);
        else tm_channel(&soup, 0.05, 3);
        hbl_surface s;
        CHECK(hbl_surface_build(&soup, "shape", &s, &d) == HBL_OK);
        hbl_soup_free(&soup);
        double *fn = malloc((size_t)s.nf * 3 * sizeof(double));
        double *rad = malloc((size_t)s.nv * sizeof(double)), *dist = malloc((size_t)s.nv * sizeof(double));
        for (int32_t f = 0; f < s.nf; f++) tface_normal(&s, f, fn + 3 * (int64_t)f);
        for (int32_t v = 0; v < s.nv; v++) rad[v] = 10;
        CHECK(hbli_wall_proximity(&s, fn, rad, dist, &d) == HBL_OK);
        int32_t checked = 0;
        for (int32_t v = 0; v < s.nv; v++) {
            const double *x = s.xyz + 3 * (int64_t)v;
            if (shape == 0 && x[1] > 0.1 && x[1] < 0.9 && x[2] > 0.1 && x[2] < 0.9 &&
                (x[0] == 0 || x[0] == 0.05)) {
                CHECKF(fabs(dist[v] - 0.05) < 1e-12, "shell: vertex %d sees %g", v, dist[v]);
                checked++;
            }
            /* the facing sides of the pair: their own cube's far side, not the gap */
            if (shape == 1 && (x[0] == 1 || x[0] == 1.01) && x[1] > 0.1 && x[1] < 0.9 &&
                x[2] > 0.1 && x[2] < 0.9) {
                CHECKF(fabs(dist[v] - 1) < 1e-12, "pair: vertex %d sees %g", v, dist[v]);
                checked++;
            }
            if (shape == 2 && x[0] > 1.1 && x[0] < 1.9 && x[1] > 0.1 && x[1] < 0.9 &&
                (x[2] == 1 || x[2] == 1.05)) {
                CHECKF(fabs(dist[v] - 0.05) < 1e-12, "channel: vertex %d sees %g", v, dist[v]);
                checked++;
            }
        }
        CHECKF(checked >= 4, "shape %d: %d vertices checked", shape, checked);
        free(fn);
        free(rad);
        free(dist);
        hbl_surface_free(&s);
    }
}

TEST(shapes)
{
    hbl_soup soup;
    tm_channel(&soup, 0.05, 3);
    check_shape("channel w=0.05", &soup, 0, 0);
    tm_fins(&soup, 0.05, 3);
    check_shape("fins w=0.05", &soup, 0, 0);
    tm_thin_shell(&soup, 0.05, 3);
    check_shape("shell w=0.05", &soup, 0, 0);
    tm_thin_shell(&soup, 0.05, 3);
    check_shape("shell w=0.05 solved", &soup, 1, 0);
    tm_cube_pair(&soup, 0.01, 4);
    layer_stats ls = check_shape("cube pair gap=0.01", &soup, 0, 0);
    tm_cube_pair(&soup, 0.01, 4);
    check_shape("cube pair gap=0.01 solved", &soup, 1, 0);
    (void)ls;
}

/* The gradation: the largest field below the input with h_w <= max((1 + g) s_v a_w,
 * h_v + g |vw|) on every edge (s = h / a, a the asked thickness); nothing rises. */
static double grade_bound(const hbl_surface *s, const double *a, const double *h, int32_t v,
                          int32_t w, double g)
{
    double L = 0;
    for (int c = 0; c < 3; c++) {
        double u = s->xyz[3 * (int64_t)w + c] - s->xyz[3 * (int64_t)v + c];
        L += u * u;
    }
    double r = (1 + g) * h[v] / a[v] * a[w], t = h[v] + g * sqrt(L);
    return r > t ? r : t;
}

TEST(gradation_bound)
{
    hbl_soup soup;
    tm_cube(&soup, 6);
    hbl_surface s;
    hbl_diag d = {0};
    CHECK(hbl_surface_build(&soup, "cube", &s, &d) == HBL_OK);
    hbl_soup_free(&soup);
    double *asked = malloc((size_t)s.nv * sizeof(double)), *h = malloc((size_t)s.nv * sizeof(double));
    double *h0 = malloc((size_t)s.nv * sizeof(double));
    uint32_t seed = 12345;
    for (int32_t v = 0; v < s.nv; v++) {
        seed = seed * 1664525u + 1013904223u;
        asked[v] = 0.5 + (double)(seed >> 8) / (double)(1u << 24);
        seed = seed * 1664525u + 1013904223u;
        h[v] = asked[v] * ((seed >> 8) % 7 == 0 ? 0.01 : 1.0);
        h0[v] = h[v];
    }
    const double g = 0.25;
    int32_t lowered = 0;
    CHECK(hbli_thickness_grade(&s, g, asked, h, &lowered, &d) == HBL_OK);
    CHECK(lowered > 0);
    int ok = 1, tight = 1;
    for (int32_t e = 0; e < s.ne; e++) {
        int32_t a = s.e_vtx[2 * e], b = s.e_vtx[2 * e + 1];
        ok &= h[b] <= grade_bound(&s, asked, h, a, b, g) * (1 + 1e-12);
        ok &= h[a] <= grade_bound(&s, asked, h, b, a, g) * (1 + 1e-12);
    }
    for (int32_t v = 0; v < s.nv; v++) {
        ok &= h[v] <= h0[v];
        /* largest: a lowered vertex is held down by a neighbour (equality up to rounding) */
        if (h[v] < h0[v]) {
            int held = 0;
            for (int64_t k = s.star_off[v]; k < s.star_off[v + 1]; k++) {
                int32_t e = s.star_edge[k], w = s.e_vtx[2 * e] == v ? s.e_vtx[2 * e + 1] : s.e_vtx[2 * e];
                held |= fabs(h[v] - grade_bound(&s, asked, h, w, v, g)) <= 1e-12 * h[v];
            }
            tight &= held;
        }
    }
    CHECK(ok);
    CHECK(tight);
    free(asked);
    free(h);
    free(h0);
    hbl_surface_free(&s);
}

/* Knife edges of 20, 5 and 0.5 degrees with the extrusion: the proximity cap (with the
 * wedge caps) keeps them valid and inside; the measured numbers without the caps and
 * with solved valences are printed with HBL_VERBOSE (not asserted: a valence-1 ridge
 * needs its hex as thick as a fair part of its quads, which a thin wedge cannot hold). */
TEST(knives)
{
    const double deg[3] = {20, 5, 0.5};
    for (int i = 0; i < 3; i++) {
        char name[64];
        hbl_soup soup;
        double a = deg[i] * 3.14159265358979323846 / 180;
        snprintf(name, sizeof name, "knife %g deg", deg[i]);
        tm_knife(&soup, a, 6);
        check_shape(name, &soup, 0, 0);
        if (!verbose) continue;
        hbl_geometry_options go;
        memset(&go, 0, sizeof go);
        go.no_wedge_caps = 1;
        snprintf(name, sizeof name, "knife %g deg, no wedge caps", deg[i]);
        tm_knife(&soup, a, 6);
        check_shape_opts(name, &soup, 0, &go, 0);
        go.no_wedge_caps = 0;
        go.no_proximity = 1;
        snprintf(name, sizeof name, "knife %g deg, no proximity", deg[i]);
        tm_knife(&soup, a, 6);
        check_shape_opts(name, &soup, 0, &go, 0);
        go.no_proximity = 0;
        snprintf(name, sizeof name, "knife %g deg solved", deg[i]);
        tm_knife(&soup, a, 6);
        check_shape_opts(name, &soup, 1, &go, 0);
    }
    if (verbose) {
        hbl_geometry_options go;
        memset(&go, 0, sizeof go);
        hbl_soup soup;
        tm_pyramid_split(&soup, 0.2, 2);
        check_shape_opts("needle pyramid", &soup, 0, &go, 0);
        tm_pyramid_split(&soup, 0.2, 2);
        check_shape_opts("needle pyramid solved", &soup, 1, &go, 0);
        go.no_proximity = 1;
        tm_pyramid_split(&soup, 0.2, 2);
        check_shape_opts("needle pyramid solved, no proximity", &soup, 1, &go, 0);
    }
}

/* hbli_flat_fold_vertices: the endpoints of the zero-angle edges and their neighbours
 * (brute force over the edge list), nothing without such an edge or without angles. */
TEST(flat_fold_vertices)
{
    hbl_soup soup;
    tm_cube(&soup, 3);
    hbl_surface s;
    hbl_diag d = {0};
    CHECK(hbl_surface_build(&soup, "cube", &s, &d) == HBL_OK);
    hbl_soup_free(&soup);
    double *alpha = malloc((size_t)s.ne * sizeof(double));
    for (int32_t e = 0; e < s.ne; e++) alpha[e] = 3.14159265358979323846;
    int oom = 1;
    CHECK(hbli_flat_fold_vertices(&s, NULL, &oom) == NULL && !oom);
    CHECK(hbli_flat_fold_vertices(&s, alpha, &oom) == NULL && !oom);
    int32_t folds[2] = {7 % s.ne, (s.ne / 2) % s.ne};
    for (int k = 0; k < 2; k++) alpha[folds[k]] = k ? 1e-9 : 0.0;
    alpha[(s.ne / 3) % s.ne] = 1e-3; /* a thin fin, not a flat fold */
    uint8_t *m = hbli_flat_fold_vertices(&s, alpha, &oom);
    CHECK(m != NULL && !oom);
    uint8_t *end = calloc((size_t)s.nv, 1), *want = calloc((size_t)s.nv, 1);
    for (int k = 0; k < 2; k++) end[s.e_vtx[2 * folds[k]]] = end[s.e_vtx[2 * folds[k] + 1]] = 1;
    for (int32_t e = 0; e < s.ne; e++) {
        int32_t a = s.e_vtx[2 * e], b = s.e_vtx[2 * e + 1];
        if (end[a] || end[b]) want[a] = want[b] = 1;
    }
    int32_t bad = 0, marked = 0;
    for (int32_t v = 0; m && v < s.nv; v++) {
        bad += (m[v] != 0) != want[v];
        marked += m[v] != 0;
    }
    CHECKF(bad == 0, "%d vertices marked wrongly (%d marked)", bad, marked);
    CHECK(marked > 4 && marked < s.nv);
    free(m);
    free(end);
    free(want);
    free(alpha);
    hbl_surface_free(&s);
}

/* Same input, same positions (bytes). */
TEST(deterministic)
{
    hbl_geometry_options go;
    memset(&go, 0, sizeof go);
    run r1, r2;
    hbl_soup s1, s2;
    tm_thin_shell(&s1, 0.05, 3);
    tm_thin_shell(&s2, 0.05, 3);
    CHECK(run_soup(&s1, 0, &go, &r1) == 0);
    CHECK(run_soup(&s2, 0, &go, &r2) == 0);
    CHECK(r1.l.n_nodes == r2.l.n_nodes);
    if (r1.l.n_nodes == r2.l.n_nodes)
        CHECK(memcmp(r1.l.xyz, r2.l.xyz, (size_t)r1.l.n_nodes * 3 * sizeof(double)) == 0);
    CHECK(r1.g.frac_full_thickness == r2.g.frac_full_thickness);
    run_free(&r1);
    run_free(&r2);
}

static void backwards(void *host, int64_t n, hbl_task_fn task, void *user)
{
    int *calls = host;
    (*calls)++;
    for (int64_t i = n - 1; i >= 0; i--) task(user, i);
}

/* The proximity queries in chunks (hbli_wall_proximity_parallel) with 3 threads and a
 * backwards host runner: every distance the same bit for bit as the plain call, on a
 * thin shell of more than 4096 vertices (three chunks or more). */
TEST(threads_same_proximity)
{
    hbl_soup soup;
    tm_thin_shell(&soup, 0.05, 18);
    hbl_surface s;
    hbl_diag d = {0};
    CHECK(hbl_surface_build(&soup, "shell", &s, &d) == HBL_OK);
    hbl_soup_free(&soup);
    CHECKF(s.nv > 2 * 2048, "%d vertices", s.nv);
    double *fn = malloc((size_t)s.nf * 3 * sizeof(double));
    double *rad = malloc((size_t)s.nv * sizeof(double));
    double *d0 = malloc((size_t)s.nv * sizeof(double)), *d1 = malloc((size_t)s.nv * sizeof(double));
    for (int32_t f = 0; f < s.nf; f++) tface_normal(&s, f, fn + 3 * (int64_t)f);
    for (int32_t v = 0; v < s.nv; v++) rad[v] = v % 5 ? 10 : 0.02;
    CHECK(hbli_wall_proximity(&s, fn, rad, d0, &d) == HBL_OK);
    int32_t finite = 0;
    for (int32_t v = 0; v < s.nv; v++) finite += isfinite(d0[v]) != 0;
    CHECK(finite > 0 && finite < s.nv);
    int calls = 0;
    for (int k = 0; k < 2; k++) {
        hbl_parallel par = {3, NULL, NULL};
        if (k == 1) {
            par.threads = 0;
            par.run = backwards;
            par.host = &calls;
        }
        memset(d1, 0, (size_t)s.nv * sizeof(double));
        CHECK(hbli_wall_proximity_parallel(&s, fn, rad, &par, d1, &d) == HBL_OK);
        CHECKF(!memcmp(d0, d1, (size_t)s.nv * sizeof(double)), "run %d: other distances", k);
    }
    CHECKF(calls == 2, "host runner called %d times (the face boxes, the queries)", calls);
    free(fn);
    free(rad);
    free(d0);
    free(d1);
    hbl_surface_free(&s);
}

int main(int argc, char **argv)
{
    verbose = getenv("HBL_VERBOSE") != NULL;
    (void)tm_flip; /* testmesh.h builders this file does not use */
    (void)tm_pyramid;
    (void)tm_lblock;
    TEST_MAIN_BEGIN(argc, argv);
    RUN(thin_slabs);
    RUN(slab_beside_far_component);
    RUN(proximity_rules);
    RUN(threads_same_proximity);
    RUN(shapes);
    RUN(gradation_bound);
    RUN(knives);
    RUN(flat_fold_vertices);
    RUN(deterministic);
    TEST_MAIN_END();
}
