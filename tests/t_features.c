/*
 * t_features.c -- the placement at hard features (place.c; paper 4.5, 5.4): shapes built
 * here, valences solved (node budget, reproducible), then hbl_layer_geometry with its
 * defaults (placement, untangling with the wall fixed, overlap rounds).
 *
 * Shapes (each quad-meshed by midpoint subdivision of a coarse polygon mesh, so
 * triangles become three quads and every face of the result is a quad):
 *  - knife prisms: a triangular prism whose cross-section has an angle of 5 or 0.5
 *    degrees, so one edge of the solid is a knife edge of that dihedral angle;
 *  - a needle pyramid: square base, apex 12 times higher than the base is wide;
 *  - a saddle: a box whose top is a hyperbolic paraboloid (the centre vertex of the top
 *    is a saddle, its star faces tilted by 45 degrees alternately up and down).
 * Properties:
 *  - no hex is inverted after hbl_layer_geometry (every corner determinant > 0,
 *    recomputed here), except on the 0.5 degree knife, where the count is asserted not to
 *    exceed what this placement reaches (see knife_half_degree);
 *  - every inner node lies inside the volume (winding number of the input surface,
 *    computed here from solid angles): after the placement alone with an absolute
 *    thickness that the solid can hold away from the feature (so that what is tested is
 *    the placement at the feature, not the thickness field in the thin parts), and after
 *    the whole geometry stage with the default thickness;
 *  - hbl_inward_directions: the direction it returns reaches the margin it returns
 *    (min over the star's face corners of c_k . d, recomputed here), a search over 20000
 *    directions plus local refinement never beats it and comes within 2e-3 of it, the
 *    marks are the vertices of margin <= 0; on a box whose top has a dart quad (reflex
 *    corner) exactly its centre is marked, on the needle, the saddle and the knife none;
 *  - the same with the option sphere_layout, and on a concave voxel corner;
 *  - same input, same positions (bytes).
 * HBL_TEST_VERBOSE=1 prints the counts; HBL_FEATURES_DUMP=DIR writes each surface there
 * as DIR/NAME.msh (to run the command on them).
 */
#include "test.h"

#include "hexbl.h"
#include "testmesh.h"

#include <math.h>

static const double PI = 3.14159265358979323846;

/* Midpoint subdivision of every face of soup s: a face with corners c_0 .. c_{n-1} gets
 * its centroid g and the quads (c_k, mid(c_k, c_k+1), g, mid(c_k-1, c_k)). Points are
 * emitted per face; the surface build merges the equal copies (mid(a, b) and mid(b, a)
 * are the same doubles). */
static void subdivide(hbl_soup *s)
{
    hbl_soup t;
    memset(&t, 0, sizeof t);
    tm_builder b = {&t, 0, 0, 0, 0};
    for (int64_t f = 0; f < s->n_faces; f++) {
        int64_t o = s->face_off[f], n = s->face_off[f + 1] - o;
        const double *P[16];
        double g[3] = {0, 0, 0};
        for (int64_t k = 0; k < n && k < 16; k++) {
            P[k] = s->xyz + 3 * (int64_t)s->face_vtx[o + k];
            for (int c = 0; c < 3; c++) g[c] += P[k][c] / (double)n;
        }
        for (int64_t k = 0; k < n; k++) {
            const double *a = P[(k + n - 1) % n], *v = P[k], *q = P[(k + 1) % n];
            int32_t quad[4];
            quad[0] = tm_point(&b, v[0], v[1], v[2]);
            quad[1] = tm_point(&b, (v[0] + q[0]) * 0.5, (v[1] + q[1]) * 0.5, (v[2] + q[2]) * 0.5);
            quad[2] = tm_point(&b, g[0], g[1], g[2]);
            quad[3] = tm_point(&b, (a[0] + v[0]) * 0.5, (a[1] + v[1]) * 0.5, (a[2] + v[2]) * 0.5);
            tm_face(&b, 4, quad, s->face_tag ? s->face_tag[f] : 0);
        }
    }
    hbl_soup_free(s);
    *s = t;
}

/* Triangular prism over z in [0, 0.6]: cross-section A = (0, 0), B, C at distance 1 from
 * A symmetric about the x axis, angle theta at A (the knife edge along z through A). */
static void knife_prism(hbl_soup *out, double theta_deg, int levels)
{
    memset(out, 0, sizeof *out);
    tm_builder b = {out, 0, 0, 0, 0};
    double t = 0.5 * theta_deg * PI / 180, Z = 0.6;
    double P[3][2] = {{0, 0}, {cos(t), -sin(t)}, {cos(t), sin(t)}};
    int32_t lo[3], hi[3];
    for (int i = 0; i < 3; i++) {
        lo[i] = tm_point(&b, P[i][0], P[i][1], 0);
        hi[i] = tm_point(&b, P[i][0], P[i][1], Z);
    }
    int32_t bottom[3] = {lo[0], lo[2], lo[1]}, top[3] = {hi[0], hi[1], hi[2]};
    tm_face(&b, 3, bottom, 1);
    tm_face(&b, 3, top, 2);
    for (int i = 0; i < 3; i++) {
        int j = (i + 1) % 3;
        int32_t side[4] = {lo[i], lo[j], hi[j], hi[i]};
        tm_face(&b, 4, side, 3 + i);
    }
    for (int k = 0; k < levels; k++) subdivide(out);
}

/* Square pyramid, base [-a/2, a/2]^2 at z = 0, apex at height h. */
static void needle_pyramid(hbl_soup *out, double a, double h, int levels)
{
    memset(out, 0, sizeof *out);
    tm_builder b = {out, 0, 0, 0, 0};
    double r = a / 2;
    int32_t p0 = tm_point(&b, -r, -r, 0), p1 = tm_point(&b, r, -r, 0);
    int32_t p2 = tm_point(&b, r, r, 0), p3 = tm_point(&b, -r, r, 0);
    int32_t ap = tm_point(&b, 0, 0, h);
    int32_t base[4] = {p0, p3, p2, p1};
    tm_face(&b, 4, base, 1);
    int32_t t0[3] = {p0, p1, ap}, t1[3] = {p1, p2, ap}, t2[3] = {p2, p3, ap}, t3[3] = {p3, p0, ap};
    tm_face(&b, 3, t0, 2);
    tm_face(&b, 3, t1, 3);
    tm_face(&b, 3, t2, 4);
    tm_face(&b, 3, t3, 5);
    for (int k = 0; k < levels; k++) subdivide(out);
}

/* Box [-1, 1]^2 x [0, top] whose top is z = 1.2 + c x y over a 2 x 2 grid of bilinear
 * quads (a hyperbolic paraboloid: the centre vertex is a saddle), sides as 2 x 1 quads. */
static void saddle_box(hbl_soup *out, double c, int levels)
{
    memset(out, 0, sizeof *out);
    tm_builder b = {out, 0, 0, 0, 0};
    int32_t top[3][3], bot[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double x = i - 1.0, y = j - 1.0;
            top[i][j] = tm_point(&b, x, y, 1.2 + c * x * y);
            bot[i][j] = tm_point(&b, x, y, 0);
        }
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2; j++) {
            int32_t qt[4] = {top[i][j], top[i + 1][j], top[i + 1][j + 1], top[i][j + 1]};
            int32_t qb[4] = {bot[i][j], bot[i][j + 1], bot[i + 1][j + 1], bot[i + 1][j]};
            tm_face(&b, 4, qt, 1);
            tm_face(&b, 4, qb, 2);
        }
    /* sides: walk the boundary of the 3 x 3 grid counter-clockwise seen from above */
    int ring[8][2] = {{0, 0}, {1, 0}, {2, 0}, {2, 1}, {2, 2}, {1, 2}, {0, 2}, {0, 1}};
    for (int k = 0; k < 8; k++) {
        const int *u = ring[k], *w = ring[(k + 1) % 8];
        int32_t q[4] = {bot[u[0]][u[1]], bot[w[0]][w[1]], top[w[0]][w[1]], top[u[0]][u[1]]};
        tm_face(&b, 4, q, 3 + k / 2);
    }
    for (int k = 0; k < levels; k++) subdivide(out);
}

/* Box [0, 1]^3 whose top is 2 x 2 quads around the point c = (0.9, 0.9, 1): the top
 * quad (c, (1, .5), (1, 1), (.5, 1)) is a dart with its reflex corner at c, so at c no
 * direction is inward for every face corner. */
static void dart_box(hbl_soup *out)
{
    memset(out, 0, sizeof *out);
    tm_builder b = {out, 0, 0, 0, 0};
    int32_t t[3][3], g[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double x = 0.5 * i, y = 0.5 * j;
            if (i == 1 && j == 1) x = y = 0.9;
            t[i][j] = tm_point(&b, x, y, 1);
            g[i][j] = tm_point(&b, 0.5 * i, 0.5 * j, 0);
        }
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2; j++) {
            int32_t qt[4] = {t[i][j], t[i + 1][j], t[i + 1][j + 1], t[i][j + 1]};
            int32_t qb[4] = {g[i][j], g[i][j + 1], g[i + 1][j + 1], g[i + 1][j]};
            tm_face(&b, 4, qt, 1);
            tm_face(&b, 4, qb, 2);
        }
    int ring[8][2] = {{0, 0}, {1, 0}, {2, 0}, {2, 1}, {2, 2}, {1, 2}, {0, 2}, {0, 1}};
    for (int k = 0; k < 8; k++) {
        const int *u = ring[k], *w = ring[(k + 1) % 8];
        int32_t q[4] = {g[u[0]][u[1]], g[w[0]][w[1]], t[w[0]][w[1]], t[u[0]][u[1]]};
        tm_face(&b, 4, q, 3 + k / 2);
    }
}

/* Unit inward corner normals of vertex v's star, computed here: minus the cross product
 * of the edges of face f_k at v (star edges k and k + 1). Returns their count. */
static int test_corner_normals(const hbl_surface *s, int32_t v, double (*cn)[3])
{
    const double *x = s->xyz + 3 * (int64_t)v;
    int64_t o = s->star_off[v], m = s->star_off[v + 1] - o;
    int cnt = 0;
    for (int64_t k = 0; k < m && cnt < 32; k++) {
        double a[3], b[3];
        for (int j = 0; j < 2; j++) {
            int32_t e = s->star_edge[o + (k + j) % m];
            int32_t w = s->e_vtx[2 * e] == v ? s->e_vtx[2 * e + 1] : s->e_vtx[2 * e];
            for (int i = 0; i < 3; i++) (j ? b : a)[i] = s->xyz[3 * (int64_t)w + i] - x[i];
        }
        double c[3] = {b[1] * a[2] - b[2] * a[1], b[2] * a[0] - b[0] * a[2],
                       b[0] * a[1] - b[1] * a[0]};
        double l = sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
        if (!(l > 0)) continue;
        for (int i = 0; i < 3; i++) cn[cnt][i] = c[i] / l;
        cnt++;
    }
    return cnt;
}

static double test_min_dot(double (*cn)[3], int cnt, const double *d)
{
    double mn = HUGE_VAL;
    for (int k = 0; k < cnt; k++) {
        double t = cn[k][0] * d[0] + cn[k][1] * d[1] + cn[k][2] * d[2];
        if (t < mn) mn = t;
    }
    return mn;
}

/* hbl_inward_directions against a search over 20000 directions (a Fibonacci sphere, then
 * a local refinement around the best): the returned direction reaches the returned margin
 * (recomputed here), no direction of the search does better, the search comes within 2e-3
 * of it, and the vertices marked are exactly those of margin <= 0. Returns the marks. */
static int32_t check_inward(const char *name, const hbl_surface *s)
{
    double *dir = malloc((size_t)s->nv * 3 * sizeof(double));
    double *mu = malloc((size_t)s->nv * sizeof(double));
    uint8_t *none = malloc((size_t)s->nv);
    int32_t n_none = hbl_inward_directions(s, dir, mu, none);
    int32_t marked = 0, bad_dir = 0, beaten = 0, far = 0, bad_mark = 0;
    for (int32_t v = 0; v < s->nv; v++) {
        double cn[32][3];
        int cnt = test_corner_normals(s, v, cn);
        double got = test_min_dot(cn, cnt, dir + 3 * (int64_t)v);
        if (fabs(got - mu[v]) > 1e-9) bad_dir++;
        double best = -HUGE_VAL, bd[3] = {0, 0, 1};
        const int N = 20000;
        for (int i = 0; i < N; i++) {
            double z = 1 - (2 * i + 1.0) / N, r = sqrt(fmax(0, 1 - z * z));
            double ph = i * PI * (3 - sqrt(5.0));
            double d[3] = {r * cos(ph), r * sin(ph), z};
            double t = test_min_dot(cn, cnt, d);
            if (t > best) {
                best = t;
                memcpy(bd, d, sizeof d);
            }
        }
        for (double step = 0.02; step > 1e-6; step *= 0.5)
            for (int it = 0; it < 40; it++) {
                int moved = 0;
                for (int ax = 0; ax < 27; ax++) {
                    if (ax == 13) continue;
                    double d[3] = {bd[0] + step * (ax % 3 - 1), bd[1] + step * (ax / 3 % 3 - 1),
                                   bd[2] + step * (ax / 9 - 1)};
                    double l = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
                    for (int i = 0; i < 3; i++) d[i] /= l;
                    double t = test_min_dot(cn, cnt, d);
                    if (t > best) {
                        best = t;
                        memcpy(bd, d, sizeof d);
                        moved = 1;
                    }
                }
                if (!moved) break;
            }
        if (best > mu[v] + 1e-9) beaten++;
        if (getenv("HBL_TEST_VERBOSE") && best > mu[v] + 1e-9) printf("  v %d: margin %.6f, search %.6f (%d corners)\n", v, mu[v], best, cnt);
        if (best < mu[v] - 2e-3) far++;
        if (none[v] != !(mu[v] > 0)) bad_mark++;
        marked += none[v];
    }
    CHECKF(bad_dir == 0, "%s: %d vertices whose direction does not reach their margin", name,
           bad_dir);
    CHECKF(beaten == 0, "%s: the search beats the margin at %d vertices", name, beaten);
    CHECKF(far == 0, "%s: the search stays 2e-3 below the margin at %d vertices", name, far);
    CHECKF(bad_mark == 0 && marked == n_none, "%s: marks disagree with the margins (%d)", name,
           bad_mark);
    free(dir);
    free(mu);
    free(none);
    return n_none;
}


/* Solved valences with a node budget (reproducible), with the LNS. NULL on failure. */
static int8_t *solved_valences(const hbl_surface *s) { return tm_valences(s, 1, 0); }

typedef struct outcome {
    int64_t hexes, inverted, inverted_placed, outside_placed, outside, overlaps;
    double min_sicn;
} outcome;

static int64_t nodes_outside(const hbl_surface *s, const hbl_layer *l)
{
    int64_t ns = (int64_t)s->nv + s->ne + s->nf, out = 0;
    for (int64_t i = ns; i < l->n_nodes; i++) out += tm_winding(s, l->xyz + 3 * i) < 0.5;
    return out;
}

/* Build the surface from soup (consumed), solve, place alone with the absolute thickness
 * H_place (0: the default ratio), then run the whole geometry stage with its defaults;
 * fill *o. 0 on success. */
static int run_shape_opt(const char *name, hbl_soup *soup, double H_place, int layout,
                         outcome *o)
{
    memset(o, 0, sizeof *o);
    const char *dump = getenv("HBL_FEATURES_DUMP");
    if (dump && *dump) {
        char path[512];
        snprintf(path, sizeof path, "%s/%s.msh", dump, name);
        hbl_diag dd = {0};
        hbl_write(path, HBL_FMT_AUTO, soup, NULL, &dd);
    }
    hbl_surface s;
    hbl_diag d = {0};
    hbl_status st = hbl_surface_build(soup, name, &s, &d);
    hbl_soup_free(soup);
    CHECKF(st == HBL_OK, "%s: surface: %s", name, d.message);
    if (st != HBL_OK) return -1;
    int8_t *n = solved_valences(&s);
    CHECKF(n != NULL, "%s: valences", name);
    hbl_layer l;
    st = n ? hbl_layer_build(&s, n, NULL, NULL, &l, &d) : HBL_ERR_INTERNAL;
    CHECKF(st == HBL_OK, "%s: layer: %s", name, d.message);
    if (st != HBL_OK) {
        free(n);
        hbl_surface_free(&s);
        return -1;
    }
    double *start = malloc((size_t)l.n_nodes * 3 * sizeof(double));
    memcpy(start, l.xyz, (size_t)l.n_nodes * 3 * sizeof(double));
    hbl_geometry_options go;
    memset(&go, 0, sizeof go);
    go.no_untangle = 1;
    go.no_overlaps = 1;
    go.max_retries = -1;
    go.thickness = H_place;
    go.sphere_layout = layout;
    hbl_geometry_result r;
    st = hbl_layer_geometry(&s, &l, &go, &r, &d);
    CHECKF(st == HBL_OK, "%s: placement: %s", name, d.message);
    o->outside_placed = nodes_outside(&s, &l);
    hbl_geometry_result_free(&r);
    memcpy(l.xyz, start, (size_t)l.n_nodes * 3 * sizeof(double));
    hbl_geometry_options full;
    memset(&full, 0, sizeof full);
    full.sphere_layout = layout;
    st = hbl_layer_geometry(&s, &l, &full, &r, &d);
    CHECKF(st == HBL_OK, "%s: geometry: %s", name, d.message);
    o->hexes = l.n_hexes;
    for (int64_t h = 0; h < l.n_hexes; h++) o->inverted += tm_hex_inverted(l.xyz, l.hex_vtx + 8 * h);
    o->inverted_placed = r.inverted_placed;
    o->outside = nodes_outside(&s, &l);
    o->overlaps = r.n_overlaps;
    o->min_sicn = r.quality.min_sicn;
    /* same input, same positions */
    double *first = malloc((size_t)l.n_nodes * 3 * sizeof(double));
    memcpy(first, l.xyz, (size_t)l.n_nodes * 3 * sizeof(double));
    memcpy(l.xyz, start, (size_t)l.n_nodes * 3 * sizeof(double));
    hbl_geometry_result r2;
    st = hbl_layer_geometry(&s, &l, &full, &r2, &d);
    CHECKF(st == HBL_OK && !memcmp(first, l.xyz, (size_t)l.n_nodes * 3 * sizeof(double)),
           "%s: a second run gives other positions", name);
    hbl_geometry_result_free(&r2);
    if (getenv("HBL_TEST_VERBOSE"))
        printf("%s: %lld hexes, inverted placed %lld, after %lld, nodes outside placed %lld, "
               "after %lld, overlaps %lld, min SICN %.4f\n", name, (long long)o->hexes,
               (long long)o->inverted_placed, (long long)o->inverted,
               (long long)o->outside_placed, (long long)o->outside, (long long)o->overlaps,
               o->min_sicn);
    hbl_geometry_result_free(&r);
    free(first);
    free(start);
    hbl_layer_free(&l);
    hbl_surface_free(&s);
    free(n);
    return 0;
}

static int run_shape(const char *name, hbl_soup *soup, double H_place, outcome *o)
{
    return run_shape_opt(name, soup, H_place, 0, o);
}

static void check_clean(const char *name, const outcome *o)
{
    CHECKF(o->inverted == 0, "%s: %lld of %lld hexes inverted (placed: %lld)", name,
           (long long)o->inverted, (long long)o->hexes, (long long)o->inverted_placed);
    CHECKF(o->outside_placed == 0, "%s: %lld placed inner nodes outside the volume", name,
           (long long)o->outside_placed);
    CHECKF(o->outside == 0, "%s: %lld inner nodes outside the volume after untangling", name,
           (long long)o->outside);
}

TEST(knife_5_degrees)
{
    hbl_soup soup;
    knife_prism(&soup, 5.0, 2);
    outcome o;
    if (run_shape("knife5", &soup, 0.004, &o)) return;
    check_clean("knife 5 degrees", &o);
}

/* Not reached at 0.5 degrees: 36 of 222 hexes stay inverted. 30 of them stand on wall
 * quads of SICN < 0.05 (the back face of the prism, 0.0087 wide for 0.6 high, split into
 * quads 0.0022 x 0.15, and the cap's kite at the knife tip), the other 6 are the hexes
 * that wrap the knife edge itself (n_e = 1 along it): their inner corner must lie beyond
 * the chord between the mid-edges of the two sides, and the offset corner of place.c
 * (sin theta floored at 0.3) puts it at 6.7 H, short of it. Asserted: no more than
 * that, and every node inside the volume. */
TEST(knife_half_degree)
{
    hbl_soup soup;
    knife_prism(&soup, 0.5, 2);
    outcome o;
    if (run_shape("knife05", &soup, 0.0005, &o)) return;
    CHECKF(o.inverted <= 36, "knife 0.5 degrees: %lld of %lld hexes inverted (36 at 12/2026)",
           (long long)o.inverted, (long long)o.hexes);
    CHECKF(o.outside_placed == 0, "knife 0.5 degrees: %lld placed inner nodes outside",
           (long long)o.outside_placed);
    CHECKF(o.outside == 0, "knife 0.5 degrees: %lld inner nodes outside after untangling",
           (long long)o.outside);
}

/* The whole pipeline (geometry, then the degradation) on a shape: nothing inverted (by the
 * test's own corner determinants), no overlapping quad pair, no inner node outside the
 * volume (the test's winding number). The geometry stage alone ends the needle with 4
 * inverted hexes and no overlap (the state with the fewest defects; the rule before
 * 12/2026 kept one with none inverted and 36 overlapping pairs, which check_clean did not
 * see); the degradation then simplifies the configurations at the 4. */
static void check_pipeline_clean(const char *name, hbl_soup *soup, int layout)
{
    hbl_mesh_options mo;
    memset(&mo, 0, sizeof mo);
    mo.geometry.sphere_layout = layout;
    hbl_mesh_result res;
    hbl_diag d = {0};
    hbl_status st = hbl_mesh_soup(soup, name, &mo, &res, &d);
    hbl_soup_free(soup);
    CHECKF(st == HBL_OK, "%s: pipeline: %s", name, d.message);
    if (st != HBL_OK) return;
    int64_t inverted = 0;
    for (int64_t h = 0; h < res.layer.n_hexes; h++)
        inverted += tm_hex_inverted(res.layer.xyz, res.layer.hex_vtx + 8 * h);
    CHECKF(inverted == 0 && res.report.quality.n_inverted == 0, "%s: %lld inverted hexes "
           "(report %lld)", name, (long long)inverted, (long long)res.report.quality.n_inverted);
    CHECKF(res.report.overlaps == 0, "%s: %lld overlapping quad pairs", name,
           (long long)res.report.overlaps);
    int64_t out = nodes_outside(&res.surface, &res.layer);
    CHECKF(out == 0 && res.report.outside_nodes == 0, "%s: %lld inner nodes outside (report "
           "%lld)", name, (long long)out, (long long)res.report.outside_nodes);
    hbl_mesh_result_free(&res);
}

TEST(needle_pyramid)
{
    hbl_soup soup;
    needle_pyramid(&soup, 1.0, 12.0, 2);
    outcome o;
    if (run_shape("needle", &soup, 0.01, &o)) return;
    CHECKF(o.outside_placed == 0 && o.outside == 0, "needle: inner nodes outside: %lld placed, "
           "%lld after untangling", (long long)o.outside_placed, (long long)o.outside);
    needle_pyramid(&soup, 1.0, 12.0, 2);
    check_pipeline_clean("needle pyramid", &soup, 0);
}

TEST(saddle)
{
    hbl_soup soup;
    saddle_box(&soup, 1.0, 2);
    outcome o;
    if (run_shape("saddle", &soup, 0, &o)) return;
    check_clean("saddle", &o);
}

/* The option sphere_layout on a concave corner (2 x 2 x 2 voxels minus one: the (3, 3, 3)
 * corner and its transitions) and on the shapes above: still no inverted hex, every node
 * inside. */
TEST(sphere_layout_option)
{
    hbl_soup soup;
    outcome o;
    unsigned char filled[8] = {1, 1, 1, 1, 1, 1, 1, 0};
    voxel_soup(&soup, 2, 2, 2, filled, 4);
    if (run_shape_opt("notch_layout", &soup, 0, 1, &o)) return;
    check_clean("notch (sphere layout)", &o);
    knife_prism(&soup, 5.0, 2);
    if (run_shape_opt("knife5_layout", &soup, 0.004, 1, &o)) return;
    check_clean("knife 5 degrees (sphere layout)", &o);
    needle_pyramid(&soup, 1.0, 12.0, 2);
    check_pipeline_clean("needle pyramid (sphere layout)", &soup, 1);
    saddle_box(&soup, 1.0, 2);
    if (run_shape_opt("saddle_layout", &soup, 0, 1, &o)) return;
    check_clean("saddle (sphere layout)", &o);
}

static int shape_surface(hbl_soup *soup, hbl_surface *s)
{
    hbl_diag d = {0};
    hbl_status st = hbl_surface_build(soup, "built", s, &d);
    hbl_soup_free(soup);
    CHECKF(st == HBL_OK, "surface: %s", d.message);
    return st == HBL_OK ? 0 : -1;
}

TEST(inward_directions)
{
    hbl_soup soup;
    hbl_surface s;
    dart_box(&soup);
    if (shape_surface(&soup, &s)) return;
    int32_t n = check_inward("dart box", &s);
    /* the centre of the top only (its dart corner is reflex, the others are flat) */
    CHECKF(n == 1, "dart box: %d vertices without an inward direction, expected 1", n);
    uint8_t *none = malloc((size_t)s.nv);
    hbl_inward_directions(&s, NULL, NULL, none);
    for (int32_t v = 0; v < s.nv; v++)
        if (none[v])
            CHECKF(fabs(s.xyz[3 * v] - 0.9) < 1e-12 && fabs(s.xyz[3 * v + 1] - 0.9) < 1e-12,
                   "dart box: vertex %d (%g %g %g) marked", v, s.xyz[3 * v], s.xyz[3 * v + 1],
                   s.xyz[3 * v + 2]);
    free(none);
    hbl_surface_free(&s);
    needle_pyramid(&soup, 1.0, 12.0, 2);
    if (shape_surface(&soup, &s)) return;
    CHECK(check_inward("needle", &s) == 0);
    hbl_surface_free(&s);
    saddle_box(&soup, 1.0, 2);
    if (shape_surface(&soup, &s)) return;
    CHECK(check_inward("saddle", &s) == 0);
    hbl_surface_free(&s);
    knife_prism(&soup, 0.5, 2);
    if (shape_surface(&soup, &s)) return;
    CHECK(check_inward("knife 0.5", &s) == 0);
    hbl_surface_free(&s);
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    RUN(knife_5_degrees);
    RUN(knife_half_degree);
    RUN(needle_pyramid);
    RUN(saddle);
    RUN(inward_directions);
    RUN(sphere_layout_option);
    TEST_MAIN_END();
}
