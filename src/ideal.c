/*
 * ideal.c -- ideal hexahedral valences from the geometry (paper section 3 and 4.3).
 *
 * For an edge e: alpha_e, the dihedral angle measured inside the volume (pi flat, pi/2 a
 * cube ridge, 3pi/2 a concave ridge), x_e = alpha_e / (pi/2), the domain of n_e
 * ({1,2} below 135 degrees, {2,3} up to 225, {2,3,4} above) and n*_e = round(x_e)
 * clamped to it. For a vertex v: omega_v, the solid angle inside the volume, and
 * w_v = 8 omega_v / 4 pi (the ideal number of hexahedra at v).
 *
 * Robustness for non-planar polygons: the normal of a face "near an edge" is the average
 * of the unit normals of its two corners on that edge, and the solid angle at a vertex
 * is that of the polyhedral cone spanned by the edge rays, from the spherical polygon's
 * interior angles (Gauss-Bonnet: omega = sum beta_k - (m - 2) pi), each beta_k measured
 * with the planes of the two corners at v. This is exact for a polyhedral cone: a flat
 * vertex gives 2 pi, a cube corner pi/2, a concave cube corner 3 pi / 2.
 */
#include "hbl_internal.h"

#include <math.h>

static int normalise3(double *a)
{
    double l = sqrt(hbli_dot3(a, a));
    if (!(l > 0)) return -1;
    a[0] /= l;
    a[1] /= l;
    a[2] /= l;
    return 0;
}

/* Newell normal of face f (unit), the fallback when a corner is straight. */
static void face_normal(const hbl_surface *s, int32_t f, double *n)
{
    n[0] = n[1] = n[2] = 0;
    int64_t o = s->f_off[f], m = s->f_off[f + 1] - o;
    for (int64_t k = 0; k < m; k++) {
        const double *a = s->xyz + 3 * (int64_t)s->f_vtx[o + k];
        const double *b = s->xyz + 3 * (int64_t)s->f_vtx[o + (k + 1) % m];
        n[0] += (a[1] - b[1]) * (a[2] + b[2]);
        n[1] += (a[2] - b[2]) * (a[0] + b[0]);
        n[2] += (a[0] - b[0]) * (a[1] + b[1]);
    }
    normalise3(n);
}

/* Unit outward normal of the plane of face f's corner c (spanned by its two edges):
 * (next - v) x (prev - v) for a face counter-clockwise seen from outside. A straight or
 * degenerate corner falls back to the face normal. */
static void corner_normal(const hbl_surface *s, int32_t f, int64_t c, double *n)
{
    int64_t o = s->f_off[f], m = s->f_off[f + 1] - o, k = c - o;
    const double *v = s->xyz + 3 * (int64_t)s->f_vtx[c];
    const double *nx = s->xyz + 3 * (int64_t)s->f_vtx[o + (k + 1) % m];
    const double *pv = s->xyz + 3 * (int64_t)s->f_vtx[o + (k + m - 1) % m];
    double a[3], b[3];
    hbli_sub3(nx, v, a);
    hbli_sub3(pv, v, b);
    hbli_cross3(a, b, n);
    double ln2 = hbli_dot3(n, n);
    if (!(ln2 > 1e-16 * hbli_dot3(a, a) * hbli_dot3(b, b))) { /* sin(corner) < 1e-8 */
        face_normal(s, f, n);
        return;
    }
    double inv = 1.0 / sqrt(ln2);
    n[0] *= inv;
    n[1] *= inv;
    n[2] *= inv;
}

/*
 * Interior dihedral angle in [0, 2 pi) at an edge with unit direction t, between face 1
 * (unit outward normal n1, traversing the edge along t, so lying to the left of t seen
 * from outside) and face 2 (normal n2, on the other side). In the plane orthogonal to t,
 * u1 = n1 x t points into face 1 and u2 = t x n2 into face 2; the angle from u1 to u2 is
 * measured turning towards -n1, i.e. through the inside of the volume.
 */
static double interior_angle(const double *t, const double *n1, const double *n2)
{
    double u1[3], u2[3], w[3];
    hbli_cross3(n1, t, u1);
    hbli_cross3(t, n2, u2);
    /* a normal along the edge carries no information */
    if (!(hbli_dot3(u1, u1) > 0) || !(hbli_dot3(u2, u2) > 0)) return HBL_PI;
    /* w = u1 x t = -(n1 projected orthogonally to t), as long as u1 (t is unit). atan2 of
     * (u2.w, u2.u1) does not depend on the lengths of u1 and u2, so neither is normalised */
    hbli_cross3(u1, t, w);
    double c = hbli_dot3(u2, u1), sn = hbli_dot3(u2, w);
    double a = atan2(sn, c);
    return a >= 0 ? a : a + 2.0 * HBL_PI;
}

/* The corner of face f where it leaves edge e's endpoint first, i.e. f_edge[c] == e. */
static int64_t corner_of_edge(const hbl_surface *s, int32_t f, int32_t e)
{
    for (int64_t c = s->f_off[f]; c < s->f_off[f + 1]; c++)
        if (s->f_edge[c] == e) return c;
    return s->f_off[f]; /* unreachable on a validated surface */
}

static int64_t next_corner(const hbl_surface *s, int32_t f, int64_t c)
{
    return c + 1 < s->f_off[f + 1] ? c + 1 : s->f_off[f];
}

/*
 * One pass over the edges computes everything: at edge e = (a, b), face 1 = e_face[2e]
 * traverses a -> b and face 2 the other way. Their four corner normals at a and b give
 *  - alpha_e, from the average normal of each face near the edge;
 *  - the interior angle beta of the cone of a at its ray towards b (the sector of face 1
 *    lies to the left of that ray seen from outside) and of b at its ray towards a (there
 *    face 2 is the left one).
 * omega_v = sum of its betas - (m - 2) pi (Gauss-Bonnet on the spherical polygon of the
 * edge rays); the betas are summed into omega as they come and corrected at the end.
 */
static void edge_and_cone_angles(const hbl_surface *s, int32_t e, double *alpha,
                                 double *beta_a, double *beta_b, double *into1)
{
    int32_t a = s->e_vtx[2 * e], b = s->e_vtx[2 * e + 1];
    int32_t f1 = s->e_face[2 * e], f2 = s->e_face[2 * e + 1];
    int64_t c1a = corner_of_edge(s, f1, e), c1b = next_corner(s, f1, c1a);
    int64_t c2b = corner_of_edge(s, f2, e), c2a = next_corner(s, f2, c2b);
    double n1a[3], n1b[3], n2a[3], n2b[3], t[3];
    corner_normal(s, f1, c1a, n1a);
    corner_normal(s, f1, c1b, n1b);
    corner_normal(s, f2, c2a, n2a);
    corner_normal(s, f2, c2b, n2b);
    hbli_sub3(s->xyz + 3 * (int64_t)b, s->xyz + 3 * (int64_t)a, t);
    if (normalise3(t)) { /* cannot happen: zero-length edges are zero-area faces */
        *alpha = *beta_a = *beta_b = HBL_PI;
        into1[0] = into1[1] = into1[2] = 0;
        return;
    }
    double m1[3], m2[3];
    for (int c = 0; c < 3; c++) {
        m1[c] = n1a[c] + n1b[c];
        m2[c] = n2a[c] + n2b[c];
    }
    if (normalise3(m1)) face_normal(s, f1, m1);
    if (normalise3(m2)) face_normal(s, f2, m2);
    *alpha = interior_angle(t, m1, m2);
    *beta_a = interior_angle(t, n1a, n2a);
    double tb[3] = {-t[0], -t[1], -t[2]};
    *beta_b = interior_angle(tb, n2b, n1b);
    hbli_cross3(m1, t, into1); /* in face 1's plane, orthogonal to the edge, into face 1 */
    if (normalise3(into1)) into1[0] = into1[1] = into1[2] = 0;
}

/*
 * Folded edges. Where an edge's two faces fold onto each other (an interior angle within
 * FOLD of 0 or 2 pi) the normals hardly tell a knife edge (angle near 0: a fin) from a
 * crack (near 2 pi: a slit into the volume); with exactly opposite normals they cannot,
 * and interior_angle says 0. mambo_S27 has 8 crack edges of exactly coplanar faces that
 * came out 0 (valence 1 asked where 4 is needed; every hex left inverted there), and on
 * own_pinched_ridge, whose thin ridge pinches through itself, half of a fin's edges came
 * out as cracks of 351 to 359.8 degrees. The volume decides instead: the point just
 * beyond the edge, on the side away from its faces, is inside at a crack and outside at a
 * fin (exact ray parity against the fan triangles of all faces, bvh.c for the ray). The
 * edge's angle a is replaced by 2 pi - a when it lies on the wrong side, and so are its
 * cone angles at both ends that are folded the same way.
 */
#define FOLD (10.0 * HBL_PI / 180.0)
#define FOLD_PROBE 1e-3 /* the probe's distance beyond the edge, in edge lengths */

static int folded(double a) { return a < FOLD || a > 2 * HBL_PI - FOLD; }

typedef struct probe_ctx {
    const hbl_surface *s;
    const double *p;
    int crossings, on_wall;
} probe_ctx;

static int probe_face(void *user, int32_t f)
{
    probe_ctx *c = user;
    const hbl_surface *s = c->s;
    int64_t o = s->f_off[f], m = s->f_off[f + 1] - o;
    const double *x0 = s->xyz + 3 * (int64_t)s->f_vtx[o];
    for (int64_t k = 1; k + 1 < m; k++)
        hbli_ray_triangle(c->p, x0, s->xyz + 3 * (int64_t)s->f_vtx[o + k],
                          s->xyz + 3 * (int64_t)s->f_vtx[o + k + 1], &c->crossings,
                          &c->on_wall);
    return c->on_wall;
}

/* 1 inside, 0 outside, -1 on the surface. */
static int probe_inside(const hbl_surface *s, const hbli_bvh *t, double xmax, const double *p)
{
    probe_ctx c = {s, p, 0, 0};
    if (p[0] <= xmax) {
        double hi[3] = {xmax, p[1], p[2]};
        hbli_bvh_query_box(t, p, hi, probe_face, &c);
    }
    return c.on_wall ? -1 : c.crossings % 2;
}

/* Puts every folded edge's angles on the side the volume says; flip[e] = 1 where done. */
static hbl_status settle_folds(const hbl_surface *s, double *alpha, double *beta,
                               const double *into1, hbl_diag *d)
{
    int32_t e = 0;
    while (e < s->ne && !folded(alpha[e])) e++;
    if (e == s->ne) return HBL_OK; /* the common case: no tree built */
    hbli_bvh t;
    hbl_status st = hbli_face_tree(s, &t, d);
    double xmax = t.n_items > 0 ? t.node[0].hi[0] : -INFINITY; /* the ray's far end */
    for (; st == HBL_OK && e < s->ne; e++) {
        if (!folded(alpha[e])) continue;
        const double *xa = s->xyz + 3 * (int64_t)s->e_vtx[2 * e];
        const double *xb = s->xyz + 3 * (int64_t)s->e_vtx[2 * e + 1];
        double ab[3], p[3];
        hbli_sub3(xb, xa, ab);
        double len = sqrt(hbli_dot3(ab, ab));
        for (int c = 0; c < 3; c++)
            p[c] = 0.5 * (xa[c] + xb[c]) - FOLD_PROBE * len * into1[3 * (int64_t)e + c];
        int in = probe_inside(s, &t, xmax, p);
        if (in < 0 || (in == 1) == (alpha[e] > HBL_PI)) continue;
        alpha[e] = 2 * HBL_PI - alpha[e];
        for (int k = 0; k < 2; k++) {
            double *b = beta + 2 * (int64_t)e + k;
            if (folded(*b) && (*b > HBL_PI) != (alpha[e] > HBL_PI)) *b = 2 * HBL_PI - *b;
        }
    }
    hbli_bvh_free(&t);
    return st;
}

/* Domain of n_e from alpha (section 4.3): convex {1,2}, flat {2,3}, concave {2,3,4}. */
static void edge_domain(double alpha, int8_t *lo, int8_t *hi)
{
    const double deg = 180.0 / HBL_PI * alpha;
    if (deg < 135.0) { *lo = 1; *hi = 2; }
    else if (deg <= 225.0) { *lo = 2; *hi = 3; }
    else { *lo = 2; *hi = 4; }
}

hbl_status hbl_ideal_compute(const hbl_surface *s, hbl_ideal *out, hbl_diag *d)
{
    memset(out, 0, sizeof *out);
    out->alpha = hbli_malloc((size_t)s->ne, sizeof(double));
    out->x = hbli_malloc((size_t)s->ne, sizeof(double));
    out->lo = hbli_malloc((size_t)s->ne, 1);
    out->hi = hbli_malloc((size_t)s->ne, 1);
    out->nstar = hbli_malloc((size_t)s->ne, 1);
    out->omega = hbli_malloc((size_t)s->nv, sizeof(double));
    out->w = hbli_malloc((size_t)s->nv, sizeof(double));
    if (!out->alpha || !out->x || !out->lo || !out->hi || !out->nstar || !out->omega || !out->w) {
        hbl_ideal_free(out);
        return hbli_nomem(d, "ideal valences");
    }
    double *beta = hbli_malloc((size_t)s->ne * 2, sizeof(double));
    double *into1 = hbli_malloc((size_t)s->ne * 3, sizeof(double));
    if (!beta || !into1) {
        free(beta);
        free(into1);
        hbl_ideal_free(out);
        return hbli_nomem(d, "ideal valences");
    }
    for (int32_t e = 0; e < s->ne; e++)
        edge_and_cone_angles(s, e, &out->alpha[e], &beta[2 * e], &beta[2 * e + 1],
                             into1 + 3 * (int64_t)e);
    hbl_status st = settle_folds(s, out->alpha, beta, into1, d);
    if (st != HBL_OK) {
        free(beta);
        free(into1);
        hbl_ideal_free(out);
        return st;
    }
    for (int32_t v = 0; v < s->nv; v++) out->omega[v] = 0;
    for (int32_t e = 0; e < s->ne; e++) {
        double a = out->alpha[e];
        out->omega[s->e_vtx[2 * e]] += beta[2 * e];
        out->omega[s->e_vtx[2 * e + 1]] += beta[2 * e + 1];
        out->x[e] = a / (0.5 * HBL_PI);
        edge_domain(a, &out->lo[e], &out->hi[e]);
        double r = floor(out->x[e] + 0.5);
        if (r < out->lo[e]) r = out->lo[e];
        if (r > out->hi[e]) r = out->hi[e];
        out->nstar[e] = (int8_t)r;
    }
    free(beta);
    free(into1);
    for (int32_t v = 0; v < s->nv; v++) {
        double m = (double)(s->star_off[v + 1] - s->star_off[v]);
        double omega = out->omega[v] - (m - 2.0) * HBL_PI;
        if (omega < 0) omega = 0; /* only a self-intersecting star can leave [0, 4 pi] */
        if (omega > 4 * HBL_PI) omega = 4 * HBL_PI;
        out->omega[v] = omega;
        out->w[v] = 8.0 * omega / (4.0 * HBL_PI);
    }
    return HBL_OK;
}

void hbl_ideal_free(hbl_ideal *id)
{
    if (!id) return;
    free(id->alpha);
    free(id->x);
    free(id->lo);
    free(id->hi);
    free(id->nstar);
    free(id->omega);
    free(id->w);
    memset(id, 0, sizeof *id);
}
