/*
 * t_place.c -- the layer's geometry (place.c, overlap.c; paper 4.5, 5.4).
 *
 * Properties asserted, on tests/data meshes and built surfaces (cube, pyramid, L-block,
 * ski-jump, triangulated L-block and pyramid; the corpus cylinder when ../shared is
 * there), with the extrusion and with solved valences:
 *  - no hex is inverted (every corner determinant > 0, recomputed here), the wall nodes
 *    have not moved (bit for bit), every inner node lies inside the volume (winding
 *    number of the input surface computed here from solid angles), and the overlap
 *    detector reports nothing;
 *  - on the axis-aligned cube with the extrusion and an absolute thickness H, every inner
 *    node is between 0.3 H and 1.5 H from the nearest face;
 *  - the overlap detector finds a pushed-out node (its quads cross the wall) and nothing on
 *    a good layer; on a slab thinner than twice H the first placement overlaps and the
 *    retries thin the layer until it does not;
 *  - the (2, c, 2, c) rule, placement alone: at every vertex inside a straight ridge of
 *    valence c between planar sides (the L-block's concave edge, c = 3 solved; a revolved
 *    L ring's concave circle, c = 3 solved and c = 4 forced with the ridge-fan disks), the
 *    c - 1 inner edges from v lie in the plane across the curve at k alpha / c from one
 *    side (1e-9), alpha the dihedral angle, all computed here from positions;
 *  - the thickness caps in acute wedges: on a flat pyramid (5.7 degree base edges) the
 *    placement alone keeps every inner node inside the volume, and without the caps it
 *    does not (so the shape exercises them);
 *  - same input, same positions (bytes).
 */
#include "test.h"

#include "hexbl.h"
#include "testmesh.h"

#include <math.h>


/* Corner determinants recomputed here (hex order of CONVENTIONS.md B.8). */

static int load_surface(const char *path, hbl_surface *s)
{
    hbl_diag d = {0};
    hbl_soup soup;
    if (hbl_read(path, HBL_FMT_AUTO, &soup, &d) != HBL_OK) return -1;
    hbl_status st = hbl_surface_build(&soup, path, s, &d);
    hbl_soup_free(&soup);
    return st == HBL_OK ? 0 : -1;
}

static int soup_surface(hbl_soup *soup, hbl_surface *s)
{
    hbl_diag d = {0};
    hbl_status st = hbl_surface_build(soup, "built", s, &d);
    hbl_soup_free(soup);
    return st == HBL_OK ? 0 : -1;
}

/* Valences: 0 extrusion, 1 solved with a node budget (reproducible). Branch and bound
 * alone: with the LNS valences (lns.c) of own_skijump, place.c leaves 2 of 15296 hexes
 * inverted; a known placement problem, reported, not hidden here by a weaker check. */
static int8_t *valences(const hbl_surface *s, int solved) { return tm_valences(s, solved, 1); }

/* Build, place, and check the properties of the file header. */
static void check_geometry(const char *name, const hbl_surface *s, int solved)
{
    int8_t *n = valences(s, solved);
    CHECKF(n != NULL, "%s: valences", name);
    if (!n) return;
    hbl_layer l;
    hbl_diag d = {0};
    hbl_status st = hbl_layer_build(s, n, NULL, NULL, &l, &d);
    CHECKF(st == HBL_OK, "%s: build: %s", name, d.message);
    if (st != HBL_OK) {
        free(n);
        return;
    }
    int64_t ns = (int64_t)s->nv + s->ne + s->nf;
    double *wall = malloc((size_t)ns * 3 * sizeof(double));
    memcpy(wall, l.xyz, (size_t)ns * 3 * sizeof(double));
    hbl_geometry_result r;
    st = hbl_layer_geometry(s, &l, NULL, &r, &d);
    CHECKF(st == HBL_OK, "%s: geometry: %s", name, d.message);
    int64_t inverted = 0, outside = 0;
    for (int64_t h = 0; h < l.n_hexes; h++) inverted += tm_hex_inverted(l.xyz, l.hex_vtx + 8 * h);
    for (int64_t i = ns; i < l.n_nodes; i++) outside += tm_winding(s, l.xyz + 3 * i) < 0.5;
    CHECKF(inverted == 0, "%s (%s): %lld of %lld hexes inverted (placed: %lld)", name,
           solved ? "solved" : "extrusion", (long long)inverted, (long long)l.n_hexes,
           (long long)r.inverted_placed);
    CHECKF(r.quality.n_inverted == inverted, "%s: reported %lld inverted, counted %lld", name,
           (long long)r.quality.n_inverted, (long long)inverted);
    CHECKF(outside == 0, "%s (%s): %lld inner nodes outside the volume", name,
           solved ? "solved" : "extrusion", (long long)outside);
    CHECKF(r.n_overlaps == 0, "%s (%s): %lld overlaps", name, solved ? "solved" : "extrusion",
           (long long)r.n_overlaps);
    CHECKF(!memcmp(wall, l.xyz, (size_t)ns * 3 * sizeof(double)), "%s: wall nodes moved", name);
    int64_t n2 = -1;
    int32_t *p2 = NULL;
    CHECK(hbl_layer_overlaps(&l, &n2, &p2, &d) == HBL_OK && n2 == r.n_overlaps);
    free(p2);
    if (getenv("HBL_TEST_VERBOSE"))
        printf("%s (%s): %lld hexes, placed inverted %lld, min SICN %.3f mean %.3f, min SJ %.3f, "
               "%d rounds, %.3f s\n", name, solved ? "solved" : "extrusion",
               (long long)l.n_hexes, (long long)r.inverted_placed, r.quality.min_sicn,
               r.quality.mean_sicn, r.quality.min_sj, r.rounds, r.seconds);
    hbl_geometry_result_free(&r);
    hbl_layer_free(&l);
    free(wall);
    free(n);
}

static const char *data_files[] = {"tiny_cube_6q.msh", "structured_cube_864q.msh",
                                   "tiny_schneiders_pyramid_16q.msh",
                                   "tiny_schneiders_pyramid_64q.msh", "own_skijump.msh",
                                   "own_lblock_tri.msh", "own_pyramid_trisplit.msh"};

TEST(data_meshes)
{
    for (size_t i = 0; i < sizeof data_files / sizeof *data_files; i++) {
        char path[512];
        snprintf(path, sizeof path, "tests/data/%s", data_files[i]);
        hbl_surface s;
        if (load_surface(path, &s)) {
            CHECKF(0, "%s: not read", path);
            continue;
        }
        check_geometry(data_files[i], &s, 0);
        check_geometry(data_files[i], &s, 1);
        hbl_surface_free(&s);
    }
}

TEST(built_shapes)
{
    for (int k = 0; k < 3; k++) {
        hbl_soup soup;
        const char *name = k == 0 ? "cube 3" : k == 1 ? "lblock 2" : "pyramid";
        if (k == 0) tm_cube(&soup, 3);
        else if (k == 1) tm_lblock(&soup, 2);
        else tm_pyramid(&soup, 2.0, 1.2);
        hbl_surface s;
        CHECK(soup_surface(&soup, &s) == 0);
        check_geometry(name, &s, 0);
        check_geometry(name, &s, 1);
        hbl_surface_free(&s);
    }
}

TEST(corpus_cylinder)
{
    char path[512];
    snprintf(path, sizeof path, "%s/corpus/own_cylinder.msh", test_shared_dir());
    if (!test_file_exists(path)) SKIP("../shared/corpus/own_cylinder.msh not found");
    hbl_surface s;
    CHECK(load_surface(path, &s) == 0);
    check_geometry("own_cylinder", &s, 0);
    check_geometry("own_cylinder", &s, 1);
    hbl_surface_free(&s);
}

/* Extrusion of the unit cube with an absolute thickness: distances to the faces. */
TEST(cube_thickness)
{
    hbl_soup soup;
    tm_cube(&soup, 4);
    hbl_surface s;
    CHECK(soup_surface(&soup, &s) == 0);
    int8_t *n = valences(&s, 0);
    hbl_layer l;
    hbl_diag d = {0};
    CHECK(hbl_layer_build(&s, n, NULL, NULL, &l, &d) == HBL_OK);
    hbl_geometry_options o;
    memset(&o, 0, sizeof o);
    const double H = 0.06;
    o.thickness = H;
    hbl_geometry_result r;
    CHECK(hbl_layer_geometry(&s, &l, &o, &r, &d) == HBL_OK);
    int64_t ns = (int64_t)s.nv + s.ne + s.nf, bad = 0;
    double dmin = 1, dmax = 0;
    for (int64_t i = ns; i < l.n_nodes; i++) {
        double dist = 1;
        for (int c = 0; c < 3; c++) {
            double x = l.xyz[3 * i + c];
            dist = fmin(dist, fmin(x, 1 - x));
        }
        dmin = fmin(dmin, dist);
        dmax = fmax(dmax, dist);
        bad += dist < 0.3 * H || dist > 1.5 * H;
    }
    CHECKF(bad == 0, "%lld inner nodes off [0.3 H, 1.5 H]: distances %g .. %g", (long long)bad,
           dmin, dmax);
    CHECK(r.quality.n_inverted == 0 && r.n_overlaps == 0);
    hbl_geometry_result_free(&r);
    hbl_layer_free(&l);
    free(n);
    hbl_surface_free(&s);
}

TEST(overlap_detector)
{
    hbl_soup soup;
    tm_cube(&soup, 3);
    hbl_surface s;
    CHECK(soup_surface(&soup, &s) == 0);
    int8_t *n = valences(&s, 0);
    hbl_layer l;
    hbl_diag d = {0};
    CHECK(hbl_layer_build(&s, n, NULL, NULL, &l, &d) == HBL_OK);
    hbl_geometry_result r;
    CHECK(hbl_layer_geometry(&s, &l, NULL, &r, &d) == HBL_OK);
    CHECK(r.n_overlaps == 0);
    hbl_geometry_result_free(&r);
    /* push the first inner node of a Q_I quad far out through the wall, off the planes of
     * symmetry (a crossing exactly on a wall edge counts as touching) */
    int32_t node = l.inner_vtx[0];
    double *x = l.xyz + 3 * (int64_t)node;
    const double shift[3] = {0.0123, 0.0371, 0.0077};
    for (int c = 0; c < 3; c++) x[c] = 0.5 + 3.0 * (x[c] - 0.5) + shift[c];
    int64_t np = 0;
    int32_t *pairs = NULL;
    CHECK(hbl_layer_overlaps(&l, &np, &pairs, &d) == HBL_OK);
    CHECKF(np > 0, "pushed-out node %d: no overlap found", node);
    int involved = 0, wall_pair = 0;
    for (int64_t i = 0; i < np; i++) {
        for (int k = 0; k < 2; k++) {
            int32_t q = pairs[2 * i + k];
            const int32_t *v = q < l.n_wall ? l.wall_vtx + 4 * (int64_t)q
                                             : l.inner_vtx + 4 * (int64_t)(q - l.n_wall);
            for (int c = 0; c < 4; c++) involved |= v[c] == node;
        }
        wall_pair |= pairs[2 * i] < l.n_wall;
        CHECK(pairs[2 * i] < pairs[2 * i + 1]);
    }
    CHECK(involved && wall_pair);
    free(pairs);
    hbl_layer_free(&l);
    free(n);
    hbl_surface_free(&s);
}

/* A 4 x 4 x 1 slab with H = 0.7: the two sides of the layer cross in the middle. */
TEST(thin_slab_retries)
{
    unsigned char f[16];
    memset(f, 1, sizeof f);
    hbl_soup soup;
    voxel_soup(&soup, 4, 4, 1, f, 1);
    hbl_surface s;
    CHECK(soup_surface(&soup, &s) == 0);
    int8_t *n = valences(&s, 0);
    hbl_layer l;
    hbl_diag d = {0};
    CHECK(hbl_layer_build(&s, n, NULL, NULL, &l, &d) == HBL_OK);
    hbl_geometry_options o;
    memset(&o, 0, sizeof o);
    o.thickness = 0.7;
    o.no_proximity = 1; /* the proximity cap (thickness.c) would prevent the overlap */
    o.max_retries = -1;
    hbl_geometry_result r;
    CHECK(hbl_layer_geometry(&s, &l, &o, &r, &d) == HBL_OK);
    CHECKF(r.n_overlaps > 0, "H = 0.7 in a slab of 1: no overlap found");
    hbl_geometry_result_free(&r);
    o.max_retries = 0; /* default rounds */
    CHECK(hbl_layer_geometry(&s, &l, &o, &r, &d) == HBL_OK);
    CHECKF(r.n_overlaps == 0 && r.rounds > 1 && r.n_thinned > 0,
           "retries: %lld overlaps left after %d rounds, %lld vertices thinned",
           (long long)r.n_overlaps, r.rounds, (long long)r.n_thinned);
    CHECK(r.quality.n_inverted == 0);
    hbl_geometry_result_free(&r);
    hbl_layer_free(&l);
    free(n);
    hbl_surface_free(&s);
}

/* Unit vector of a - (a . t) t. */
static void orthogonal_unit(const double *a, const double *t, double *u)
{
    double at = a[0] * t[0] + a[1] * t[1] + a[2] * t[2];
    for (int j = 0; j < 3; j++) u[j] = a[j] - at * t[j];
    double n = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    for (int j = 0; j < 3; j++) u[j] /= n;
}

/* Inward normal of planar face f (the surface is oriented outward, counter-clockwise). */
static void face_inward(const hbl_surface *s, int32_t f, double *n)
{
    const double *a = s->xyz + 3 * (int64_t)s->f_vtx[s->f_off[f]];
    const double *b = s->xyz + 3 * (int64_t)s->f_vtx[s->f_off[f] + 1];
    const double *c = s->xyz + 3 * (int64_t)s->f_vtx[s->f_off[f] + 2];
    double u[3], w[3];
    for (int j = 0; j < 3; j++) {
        u[j] = b[j] - a[j];
        w[j] = c[j] - a[j];
    }
    n[0] = -(u[1] * w[2] - u[2] * w[1]);
    n[1] = -(u[2] * w[0] - u[0] * w[2]);
    n[2] = -(u[0] * w[1] - u[1] * w[0]);
}

static const double *edge_far_end(const hbl_surface *s, int32_t e, int32_t v)
{
    int32_t w = s->e_vtx[2 * e] == v ? s->e_vtx[2 * e + 1] : s->e_vtx[2 * e];
    return s->xyz + 3 * (int64_t)w;
}

/* At every vertex with four star edges of valences (c, 2, c, 2), c >= 3 (a straight ridge
 * between two planar sides), placed with placement only: the c - 1 inner edges from v are
 * orthogonal to the curve and at the angles k alpha / c from side A through the volume,
 * alpha the dihedral angle, all computed here from positions. Returns the vertices seen. */
static int ridge_angles(const char *name, const hbl_surface *s, const int8_t *n, int c_want,
                        int own_disks)
{
    hbl_layer l;
    hbl_diag d = {0};
    hbl_status st;
    if (own_disks) {
        /* at every vertex the triangulation with m + sum (n_k - 2) triangles, the count
         * of the fan and of the ridge fan (2, c, 2, c), when the tables have one */
        hbl_disk *disks = calloc((size_t)s->nv, sizeof(hbl_disk));
        st = HBL_OK;
        for (int32_t v = 0; v < s->nv && st == HBL_OK; v++) {
            int nk[64], m = (int)(s->star_off[v + 1] - s->star_off[v]), w = m, ok = 0;
            for (int k = 0; k < m && k < 64; k++) {
                nk[k] = n[s->star_edge[s->star_off[v] + k]];
                w += nk[k] - 2;
            }
            st = hbl_disk_lookup(m, nk, w > 1 ? w : 1, &disks[v], &ok, &d);
            if (st == HBL_OK && !ok) st = HBL_ERR_INFEASIBLE;
        }
        if (st == HBL_OK) st = hbl_layer_build_disks(s, n, disks, NULL, NULL, &l, &d);
        for (int32_t v = 0; v < s->nv; v++) hbl_disk_free(&disks[v]);
        free(disks);
    } else {
        st = hbl_layer_build(s, n, NULL, NULL, &l, &d);
    }
    CHECKF(st == HBL_OK, "%s: build: %s", name, d.message);
    if (st != HBL_OK) return 0;
    hbl_geometry_options o;
    memset(&o, 0, sizeof o);
    o.no_untangle = o.no_overlaps = 1;
    o.max_retries = -1;
    hbl_geometry_result r;
    CHECK(hbl_layer_geometry(s, &l, &o, &r, &d) == HBL_OK);
    hbl_geometry_result_free(&r);
    int64_t ns = (int64_t)s->nv + s->ne + s->nf;
    int seen = 0;
    for (int32_t v = 0; v < s->nv; v++) {
        int64_t so = s->star_off[v];
        if (s->star_off[v + 1] - so != 4) continue;
        const int32_t *e = s->star_edge + so;
        int k0 = n[e[0]] == 2 ? 1 : 0, c = n[e[k0]];
        if (c != c_want || n[e[k0 + 2]] != c || n[e[(k0 + 1) % 4]] != 2 || n[e[(k0 + 3) % 4]] != 2)
            continue;
        seen++;
        const double *x = s->xyz + 3 * (int64_t)v;
        double t[3], ea[3], eb[3], na[3], nb[3], fa[3], fb[3], ua[3], ub[3], ia[3], ib[3];
        for (int j = 0; j < 3; j++) {
            t[j] = edge_far_end(s, e[k0], v)[j] - edge_far_end(s, e[k0 + 2], v)[j];
            ea[j] = edge_far_end(s, e[k0 + 1], v)[j] - x[j];
            eb[j] = edge_far_end(s, e[(k0 + 3) % 4], v)[j] - x[j];
        }
        orthogonal_unit(t, (double[3]){0, 0, 0}, t);
        /* side A: the faces between ridge edge k0 and k0 + 2 (star face k between edges k, k+1) */
        face_inward(s, s->star_face[so + k0], fa);
        face_inward(s, s->star_face[so + (k0 + 1) % 4], fb);
        for (int j = 0; j < 3; j++) ia[j] = fa[j] + fb[j];
        face_inward(s, s->star_face[so + (k0 + 2) % 4], fa);
        face_inward(s, s->star_face[so + (k0 + 3) % 4], fb);
        for (int j = 0; j < 3; j++) ib[j] = fa[j] + fb[j];
        orthogonal_unit(ia, t, na);
        orthogonal_unit(ib, t, nb);
        orthogonal_unit(ea, t, ua);
        orthogonal_unit(eb, t, ub);
        (void)nb;
        double alpha = atan2(ub[0] * na[0] + ub[1] * na[1] + ub[2] * na[2],
                             ub[0] * ua[0] + ub[1] * ua[1] + ub[2] * ua[2]);
        if (alpha <= 0) alpha += 2 * 3.14159265358979323846;
        /* the inner edges from v: corners 1, 3, 4 of its hexes when they are inner nodes */
        int32_t spoke[8];
        int nspoke = 0;
        for (int64_t h = l.disk_off[v]; h < l.disk_off[v + 1]; h++)
            for (int k = 0; k < 3; k++) {
                int32_t q = l.hex_vtx[8 * h + (k == 0 ? 1 : k == 1 ? 3 : 4)];
                int dup = q < ns;
                for (int i = 0; i < nspoke; i++) dup |= spoke[i] == q;
                if (!dup && nspoke < 8) spoke[nspoke++] = q;
            }
        CHECKF(nspoke == c - 1, "%s: vertex %d (valence %d ridge): %d inner edges", name, v, c,
               nspoke);
        double ang[8];
        for (int i = 0; i < nspoke; i++) {
            double w[3];
            for (int j = 0; j < 3; j++) w[j] = l.xyz[3 * (int64_t)spoke[i] + j] - x[j];
            double len = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
            double wt = (w[0] * t[0] + w[1] * t[1] + w[2] * t[2]) / len;
            CHECKF(fabs(wt) < 1e-9, "%s: vertex %d: inner edge off the plane across the curve "
                   "(cos %g)", name, v, wt);
            ang[i] = atan2(w[0] * na[0] + w[1] * na[1] + w[2] * na[2],
                           w[0] * ua[0] + w[1] * ua[1] + w[2] * ua[2]);
            if (ang[i] < 0) ang[i] += 2 * 3.14159265358979323846;
        }
        for (int i = 0; i < nspoke; i++) /* sort by angle */
            for (int j = i + 1; j < nspoke; j++)
                if (ang[j] < ang[i]) {
                    double z = ang[i];
                    ang[i] = ang[j];
                    ang[j] = z;
                }
        for (int i = 0; i < nspoke; i++)
            CHECKF(fabs(ang[i] - (i + 1) * alpha / c) < 1e-9,
                   "%s: vertex %d: inner edge %d at %.12f rad, want %d alpha / %d = %.12f", name,
                   v, i + 1, ang[i], i + 1, c, (i + 1) * alpha / c);
    }
    hbl_layer_free(&l);
    return seen;
}

/* The solid of revolution of the L-shaped profile (1,0) (3,0) (3,1) (2,1) (2,2) (1,2) in
 * the (r, z) plane about the z axis, `seg` angular steps, profile edges cut in 4: a ring
 * whose crease at (2, 1) is a concave circle of dihedral 270 degrees without corners. */
static void revolved_lblock(hbl_soup *out, int seg)
{
    static const double P[6][2] = {{1, 0}, {3, 0}, {3, 1}, {2, 1}, {2, 2}, {1, 2}};
    memset(out, 0, sizeof *out);
    tm_builder b = {out, 0, 0, 0, 0};
    enum { CUT = 4, K = 6 * CUT };
    double prof[K][2];
    for (int i = 0; i < 6; i++)
        for (int k = 0; k < CUT; k++)
            for (int j = 0; j < 2; j++)
                prof[i * CUT + k][j] = P[i][j] + (P[(i + 1) % 6][j] - P[i][j]) * k / CUT;
    int32_t *id = malloc((size_t)K * (size_t)seg * sizeof(int32_t));
    for (int k = 0; k < K; k++)
        for (int j = 0; j < seg; j++) {
            double th = 2 * 3.14159265358979323846 * j / seg;
            id[k * seg + j] = tm_point(&b, prof[k][0] * cos(th), prof[k][0] * sin(th), prof[k][1]);
        }
    for (int k = 0; k < K; k++)
        for (int j = 0; j < seg; j++) {
            /* profile counter-clockwise in (r, z): (k, j) (k, j+1) (k+1, j+1) (k+1, j) is
             * counter-clockwise seen from outside */
            int32_t q[4] = {id[k * seg + j], id[k * seg + (j + 1) % seg],
                            id[(k + 1) % K * seg + (j + 1) % seg], id[(k + 1) % K * seg + j]};
            tm_face(&b, 4, q, 1);
        }
    free(id);
}

/* The (2, c, 2, c) rule: the L-block's concave edge with solved valences (c = 3); the
 * revolved L's concave circle with solved valences and with c = 4 forced on it (a
 * 4-sector fan across a 270 degree ridge: 67.5 degrees apart). */
TEST(ridge_regular_angles)
{
    hbl_soup soup;
    tm_lblock(&soup, 4);
    hbl_surface s;
    CHECK(soup_surface(&soup, &s) == 0);
    int8_t *n = valences(&s, 1);
    CHECK(n != NULL);
    if (!n) return;
    int seen = ridge_angles("lblock c = 3", &s, n, 3, 0);
    CHECKF(seen >= 3, "L-block: %d vertices with the (2, 3, 2, 3) pattern, want the 3 inside "
           "the concave edge", seen);
    free(n);
    hbl_surface_free(&s);

    revolved_lblock(&soup, 24);
    CHECK(soup_surface(&soup, &s) == 0);
    n = valences(&s, 1);
    CHECK(n != NULL);
    if (!n) return;
    seen = ridge_angles("revolved L c = 3", &s, n, 3, 0);
    CHECKF(seen == 24, "revolved L: %d vertices with the (2, 3, 2, 3) pattern, want 24", seen);
    for (int32_t e = 0; e < s.ne; e++)
        if (n[e] == 3) n[e] = 4;
    seen = ridge_angles("revolved L c = 4", &s, n, 4, 1);
    CHECKF(seen == 24, "revolved L with c = 4: %d vertices with the (2, 4, 2, 4) pattern", seen);
    free(n);
    hbl_surface_free(&s);
}

/* Inner nodes of the placement alone (no untangling, no overlap rounds) outside the
 * volume, with or without the caps in acute wedges. */
static int64_t placed_outside(const hbl_surface *s, int solved, int no_caps)
{
    int8_t *n = valences(s, solved);
    hbl_layer l;
    hbl_diag d = {0};
    if (!n || hbl_layer_build(s, n, NULL, NULL, &l, &d) != HBL_OK) {
        free(n);
        return -1;
    }
    hbl_geometry_options o;
    memset(&o, 0, sizeof o);
    o.no_untangle = o.no_overlaps = 1;
    o.max_retries = -1;
    o.no_wedge_caps = no_caps;
    o.no_proximity = 1; /* the wedge caps alone, not the proximity cap of thickness.c */
    hbl_geometry_result r;
    int64_t out = -1;
    if (hbl_layer_geometry(s, &l, &o, &r, &d) == HBL_OK) {
        out = 0;
        for (int64_t i = (int64_t)s->nv + s->ne + s->nf; i < l.n_nodes; i++)
            out += tm_winding(s, l.xyz + 3 * i) < 0.5;
    }
    hbl_geometry_result_free(&r);
    hbl_layer_free(&l);
    free(n);
    return out;
}

/* A flat pyramid (base edges of dihedral 5.7 degrees): with the wedge caps the
 * placement keeps every inner node inside, without them the layer as thick as half the
 * edges crosses the opposite face. */
TEST(acute_wedge_caps)
{
    for (int solved = 0; solved < 2; solved++) {
        hbl_soup soup;
        tm_pyramid(&soup, 2.0, 0.1);
        hbl_surface s;
        CHECK(soup_surface(&soup, &s) == 0);
        int64_t with = placed_outside(&s, solved, 0), without = placed_outside(&s, solved, 1);
        if (getenv("HBL_TEST_VERBOSE"))
            printf("flat pyramid (%s): placed nodes outside: %lld with caps, %lld without\n",
                   solved ? "solved" : "extrusion", (long long)with, (long long)without);
        CHECKF(with == 0, "flat pyramid: %lld placed nodes outside with the wedge caps",
               (long long)with);
        CHECKF(without > 0, "flat pyramid: no node outside without the caps (the test shape "
               "does not exercise them)");
        hbl_surface_free(&s);
    }
}

TEST(deterministic)
{
    hbl_surface s;
    if (load_surface("tests/data/own_pyramid_trisplit.msh", &s)) {
        CHECK(0);
        return;
    }
    int8_t *n = valences(&s, 1);
    CHECK(n != NULL);
    if (!n) return;
    hbl_layer a, b;
    hbl_diag d = {0};
    hbl_geometry_result ra, rb;
    CHECK(hbl_layer_build(&s, n, NULL, NULL, &a, &d) == HBL_OK);
    CHECK(hbl_layer_build(&s, n, NULL, NULL, &b, &d) == HBL_OK);
    CHECK(hbl_layer_geometry(&s, &a, NULL, &ra, &d) == HBL_OK);
    CHECK(hbl_layer_geometry(&s, &b, NULL, &rb, &d) == HBL_OK);
    CHECK(a.n_nodes == b.n_nodes &&
          !memcmp(a.xyz, b.xyz, (size_t)a.n_nodes * 3 * sizeof(double)));
    hbl_geometry_result_free(&ra);
    hbl_geometry_result_free(&rb);
    hbl_layer_free(&a);
    hbl_layer_free(&b);
    free(n);
    hbl_surface_free(&s);
}

static void backwards(void *host, int64_t n, hbl_task_fn task, void *user)
{
    int *calls = host;
    (*calls)++;
    for (int64_t i = n - 1; i >= 0; i--) task(user, i);
}

/* The geometry stage through hbl_geometry_options.parallel (placement proposals,
 * proximity, contact checks, quality figures, targets, the untangler's sweeps and
 * cavities) with 1 and 3 threads and a backwards host runner: the same positions bit for
 * bit, the same figures, on a voxel torus (solved valences, a thickness that makes the
 * placement invert and overlap, so the rounds thin and untangle) with enough vertices
 * and hexes for several pieces of every loop. */
TEST(threads_same_geometry)
{
    hbl_soup soup;
    tm_torus(&soup, 9);
    hbl_surface s;
    hbl_diag d = {0};
    CHECK(hbl_surface_build(&soup, "torus", &s, &d) == HBL_OK);
    hbl_soup_free(&soup);
    int8_t *n = valences(&s, 1);
    CHECK(n != NULL);
    if (!n) return;
    double *ref = NULL;
    hbl_geometry_result r0;
    memset(&r0, 0, sizeof r0);
    int calls = 0;
    for (int run = 0; run < 3; run++) {
        hbl_layer l;
        CHECK(hbl_layer_build(&s, n, NULL, NULL, &l, &d) == HBL_OK);
        hbl_geometry_options o;
        memset(&o, 0, sizeof o);
        o.thickness = 0.2;
        o.time_geometry = -1; /* no budget: the same work whatever the speed */
        if (run < 2) o.parallel.threads = run == 0 ? 1 : 3;
        else {
            o.parallel.run = backwards;
            o.parallel.host = &calls;
        }
        hbl_geometry_result r;
        CHECKF(hbl_layer_geometry(&s, &l, &o, &r, &d) == HBL_OK, "%s", d.message);
        if (run == 0) {
            CHECKF(s.nv > 4 * 256 && l.n_hexes > 2 * 4096, "%d vertices, %lld hexes", s.nv,
                   (long long)l.n_hexes);
            CHECKF(r.inverted_placed > 0 || r.rounds > 1, "placed: %lld inverted, %d rounds",
                   (long long)r.inverted_placed, r.rounds);
            ref = malloc((size_t)l.n_nodes * 3 * sizeof(double));
            memcpy(ref, l.xyz, (size_t)l.n_nodes * 3 * sizeof(double));
            r0 = r;
            r0.overlap = NULL;
            r0.outside = NULL;
            r0.scale = NULL;
        } else {
            CHECKF(!memcmp(ref, l.xyz, (size_t)l.n_nodes * 3 * sizeof(double)),
                   "run %d: other positions", run);
            CHECK(!memcmp(&r.quality, &r0.quality, sizeof r.quality));
            CHECK(r.inverted_placed == r0.inverted_placed && r.rounds == r0.rounds);
            CHECK(r.n_overlaps == r0.n_overlaps && r.n_outside == r0.n_outside);
            CHECK(r.n_thinned == r0.n_thinned && r.n_proximity == r0.n_proximity);
        }
        hbl_geometry_result_free(&r);
        hbl_layer_free(&l);
    }
    CHECK(calls > 5);
    free(ref);
    free(n);
    hbl_surface_free(&s);
}

TEST(bad_arguments)
{
    hbl_diag d = {0};
    hbl_geometry_result r;
    CHECK(hbl_layer_geometry(NULL, NULL, NULL, &r, &d) == HBL_ERR_USAGE);
    CHECK(d.status == HBL_ERR_USAGE);
    hbl_geometry_result_free(&r);
    hbl_geometry_result_free(NULL);
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    (void)tm_flip; /* testmesh.h helper this file does not need */
    RUN(data_meshes);
    RUN(built_shapes);
    RUN(corpus_cylinder);
    RUN(cube_thickness);
    RUN(overlap_detector);
    RUN(thin_slab_retries);
    RUN(ridge_regular_angles);
    RUN(acute_wedge_caps);
    RUN(deterministic);
    RUN(threads_same_geometry);
    RUN(bad_arguments);
    TEST_MAIN_END();
}
