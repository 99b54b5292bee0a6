/*
 * thickness.c -- the layer's thickness field before placement (paper 5.4: layers from
 * facing walls must not meet): a cap from the distance to the opposite wall, then a bound
 * on the ratio between neighbouring vertices.
 *
 * Proximity. For every wall vertex v (position x, inward unit normal n_v: the area
 * weighted mean of its corners' inward normals) the distance to the nearest wall reached
 * through the inside, within the radius R_v = h_v / fraction beyond which it cannot matter:
 * the closest point c, found with a bounding-volume hierarchy of the wall faces (bvh.c;
 * a face is the fan of triangles from its corner 0, as Q_s is split elsewhere), of the
 * faces f that
 *  (a) are not incident to v;
 *  (b) face v's wall: fn_f . n_v <= -1/2, within 60 degrees of anti-parallel. The faces of
 *      v's own sheet, of a convex ridge (90 degrees) or of a concave corner are never
 *      "opposite", whatever the k-ring they are in: on a slab of one row of rim quads the
 *      opposite face is two rings away, so a k-ring rule could not tell it from the own
 *      sheet;
 *  (c) have x on their inner side, (x - c) . fn_f > 0: the volume lies between them and v.
 *      The gap between two separate components is seen from the outer side of the other
 *      component's faces and never counts (each layer lies inside its own volume), while
 *      the wall of a cavity inside a solid (a nested shell) does;
 *  (d) are in front of v (c - x within 60 degrees of n_v) and do not touch it (|c - x|
 *      above 1e-3 of v's mean edge): mambo_M5 folds onto itself in places (two quads of
 *      an edge at a dihedral angle of 0, v at 1e-16 from the other one), no layer fits
 *      there whatever its thickness, and the gradation carried that cap over the whole
 *      model (97 % of its vertices thinned).
 * The cap is h_v <= fraction x |x - c|: two facing layers then fill at most 2 x fraction
 * of the gap (0.4: 80 %). A convex wedge of angle alpha < 60 degrees is seen at
 * d sin(alpha) from a vertex at distance d from its ridge (the wedge caps of place.c add
 * 0.7 d tan(alpha) below 90 degrees). A first version also cast a ray along n_v (the
 * first crossing, if from the inner side): it found nothing more on the corpus and the
 * test shapes once the wedge caps run, and cost 40 % of the field's time.
 *
 * Gradation: over every surface edge (v, w), h_w <= max((1 + g) s_v H_w, h_v + g |vw|),
 * s = h / H_asked: the thinning factor may grow by 1 + g per edge, or the thickness by g
 * per unit of length, whichever allows more. Thinning one vertex alone would fold the
 * hexes of its neighbours; the slope bound is what keeps the inner surface from tilting
 * too fast, the ratio alone carried tiny caps over many rings (a wall at 2 % of the edge
 * length by a sliver of mambo_S24 thinned 4 % of the model and made 30 more hexes
 * inverted). Grading the factor rather than h itself leaves the asked field alone where
 * nothing was capped (with a thickness ratio it follows the mesh size, which may change
 * faster than 1 + g from one vertex to the next: grading h thinned 10 % of mambo_S7's
 * vertices for nothing); with an absolute thickness the two are the same. Dijkstra's
 * sweep with the bound for the sum (it never lies below h_v): vertices leave a binary
 * heap in increasing h (ties by vertex id, so the result depends on nothing but the
 * input), each lowering its neighbours to the bound. It only ever lowers h, and the
 * result is the largest field below the input that satisfies the bound.
 */
#include "hbl_internal.h"

#include <math.h>

/* ---- geometry of one face ---------------------------------------------------------------- */

static int face_has_vertex(const hbl_surface *s, int32_t f, int32_t v)
{
    for (int64_t k = s->f_off[f]; k < s->f_off[f + 1]; k++)
        if (s->f_vtx[k] == v) return 1;
    return 0;
}

/* Closest point to p of triangle abc (Ericson, Real-Time Collision Detection 5.1.5). */
static void closest_on_triangle(const double *p, const double *a, const double *b,
                                const double *c, double *q)
{
    double ab[3], ac[3], ap[3], bp[3], cp[3];
    hbli_sub3(b, a, ab);
    hbli_sub3(c, a, ac);
    hbli_sub3(p, a, ap);
    double d1 = hbli_dot3(ab, ap), d2 = hbli_dot3(ac, ap);
    if (d1 <= 0 && d2 <= 0) {
        memcpy(q, a, 3 * sizeof(double));
        return;
    }
    hbli_sub3(p, b, bp);
    double d3 = hbli_dot3(ab, bp), d4 = hbli_dot3(ac, bp);
    if (d3 >= 0 && d4 <= d3) {
        memcpy(q, b, 3 * sizeof(double));
        return;
    }
    double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) {
        double t = d1 / (d1 - d3);
        for (int i = 0; i < 3; i++) q[i] = a[i] + t * ab[i];
        return;
    }
    hbli_sub3(p, c, cp);
    double d5 = hbli_dot3(ab, cp), d6 = hbli_dot3(ac, cp);
    if (d6 >= 0 && d5 <= d6) {
        memcpy(q, c, 3 * sizeof(double));
        return;
    }
    double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) {
        double t = d2 / (d2 - d6);
        for (int i = 0; i < 3; i++) q[i] = a[i] + t * ac[i];
        return;
    }
    double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
        double t = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        for (int i = 0; i < 3; i++) q[i] = b[i] + t * (c[i] - b[i]);
        return;
    }
    double den = va + vb + vc;
    if (!(den != 0)) { /* degenerate triangle */
        memcpy(q, a, 3 * sizeof(double));
        return;
    }
    double v = vb / den, w = vc / den;
    for (int i = 0; i < 3; i++) q[i] = a[i] + v * ab[i] + w * ac[i];
}

/* ---- proximity ------------------------------------------------------------------------------ */

typedef struct prox_ctx {
    const hbl_surface *s;
    const double *fn; /* inward unit face normals */
    int32_t v;        /* the query vertex */
    const double *nv; /* its inward unit normal */
    double touch2;    /* squared distance below which a face touches v (1e-3 x its mean
                         edge): a fold of the surface, not a thin part */
} prox_ctx;

/* Squared distance from p to face f, if f is an opposite wall of the query vertex. */
static double opposite_dist2(void *user, int32_t f, const double p[3])
{
    const prox_ctx *c = user;
    const hbl_surface *s = c->s;
    const double *nf = c->fn + 3 * (int64_t)f;
    if (!(hbli_dot3(nf, c->nv) <= -0.5) || face_has_vertex(s, f, c->v)) return INFINITY;
    int64_t o = s->f_off[f], k = s->f_off[f + 1] - o;
    const double *a = s->xyz + 3 * (int64_t)s->f_vtx[o];
    double best = INFINITY, bq[3] = {0, 0, 0};
    for (int64_t i = 1; i + 1 < k; i++) {
        double q[3], w[3];
        closest_on_triangle(p, a, s->xyz + 3 * (int64_t)s->f_vtx[o + i],
                            s->xyz + 3 * (int64_t)s->f_vtx[o + i + 1], q);
        hbli_sub3(p, q, w);
        double d2 = hbli_dot3(w, w);
        if (d2 < best) {
            best = d2;
            memcpy(bq, q, sizeof bq);
        }
    }
    double w[3];
    hbli_sub3(p, bq, w);
    if (!(hbli_dot3(w, nf) > 0)) return INFINITY; /* p not on the inner side of f */
    /* c in front of v, within 60 degrees of its normal; and not touching v: a surface
     * folded onto itself leaves no room for any layer there, the cap could not help */
    if (!(-hbli_dot3(w, c->nv) >= 0.5 * sqrt(best)) || !(best > c->touch2)) return INFINITY;
    return best;
}


/* The proximity queries in chunks of PROXIMITY_CHUNK vertices (a split of the input
 * only), each vertex's distance written by its own query. */
#define PROXIMITY_CHUNK 2048

typedef struct prox_task {
    const hbl_surface *s;
    const double *fn, *radius;
    const hbli_bvh *bvh;
    double *dist;
} prox_task;

static void prox_piece(void *user, int64_t i)
{
    const prox_task *T = user;
    const hbl_surface *s = T->s;
    const double *radius = T->radius;
    double *dist = T->dist;
    int32_t v1 = (int32_t)((i + 1) * PROXIMITY_CHUNK < s->nv ? (i + 1) * PROXIMITY_CHUNK : s->nv);
    for (int32_t v = (int32_t)(i * PROXIMITY_CHUNK); v < v1; v++) {
        double R = radius[v];
        dist[v] = INFINITY;
        if (!(R > 0)) continue;
        double n[3];
        hbli_vertex_inward_normal(s, v, n);
        if (!(hbli_dot3(n, n) > 0)) continue;
        double len = 0;
        for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++) {
            int32_t e = s->star_edge[k];
            double u[3];
            hbli_sub3(s->xyz + 3 * (int64_t)s->e_vtx[2 * e], s->xyz + 3 * (int64_t)s->e_vtx[2 * e + 1], u);
            len += sqrt(hbli_dot3(u, u));
        }
        len = 1e-3 * len / (double)(s->star_off[v + 1] - s->star_off[v]);
        prox_ctx c = {s, T->fn, v, n, len * len};
        int32_t near = -1;
        double d2 = hbli_bvh_nearest(T->bvh, s->xyz + 3 * (int64_t)v, R * R, opposite_dist2, &c,
                                     &near);
        if (near >= 0) dist[v] = sqrt(d2);
    }
}

hbl_status hbli_wall_proximity(const hbl_surface *s, const double *fn, const double *radius,
                               double *dist, hbl_diag *d)
{
    return hbli_wall_proximity_parallel(s, fn, radius, NULL, dist, d);
}

hbl_status hbli_wall_proximity_parallel(const hbl_surface *s, const double *fn,
                                        const double *radius, const hbl_parallel *par,
                                        double *dist, hbl_diag *d)
{
    hbli_bvh bvh;
    hbl_status st = hbli_face_tree_parallel(s, par, &bvh, d);
    if (st != HBL_OK) return st;
    prox_task T = {s, fn, radius, &bvh, dist};
    int64_t nch = ((int64_t)s->nv + PROXIMITY_CHUNK - 1) / PROXIMITY_CHUNK;
    hbli_parallel_for(par, nch, prox_piece, &T);
    hbli_bvh_free(&bvh);
    return HBL_OK;
}

/* ---- gradation ------------------------------------------------------------------------------ */

/* Min-heap of vertices keyed by (h, id), with positions for decrease-key. */
typedef struct vheap {
    int32_t n, *a, *pos;
    const double *h;
} vheap;

static int vless(const vheap *q, int32_t x, int32_t y)
{
    return q->h[x] < q->h[y] || (q->h[x] == q->h[y] && x < y);
}

static void vswap(vheap *q, int32_t i, int32_t j)
{
    int32_t t = q->a[i];
    q->a[i] = q->a[j];
    q->a[j] = t;
    q->pos[q->a[i]] = i;
    q->pos[q->a[j]] = j;
}

static void vup(vheap *q, int32_t i)
{
    while (i > 0 && vless(q, q->a[i], q->a[(i - 1) / 2])) {
        vswap(q, i, (i - 1) / 2);
        i = (i - 1) / 2;
    }
}

static void vdown(vheap *q, int32_t i)
{
    for (;;) {
        int32_t l = 2 * i + 1, r = l + 1, m = i;
        if (l < q->n && vless(q, q->a[l], q->a[m])) m = l;
        if (r < q->n && vless(q, q->a[r], q->a[m])) m = r;
        if (m == i) return;
        vswap(q, i, m);
        i = m;
    }
}

hbl_status hbli_thickness_grade(const hbl_surface *s, double g, const double *asked, double *h,
                                int32_t *n_lowered, hbl_diag *d)
{
    if (n_lowered) *n_lowered = 0;
    if (!(g >= 0) || s->nv == 0) return HBL_OK;
    vheap q = {s->nv, hbli_malloc((size_t)s->nv, sizeof(int32_t)),
               hbli_malloc((size_t)s->nv, sizeof(int32_t)), h};
    if (!q.a || !q.pos) {
        free(q.a);
        free(q.pos);
        return hbli_nomem(d, "thickness gradation");
    }
    for (int32_t v = 0; v < s->nv; v++) {
        q.a[v] = v;
        q.pos[v] = v;
    }
    for (int32_t i = s->nv / 2; i-- > 0;) vdown(&q, i);
    int32_t lowered = 0;
    while (q.n > 0) {
        int32_t v = q.a[0];
        vswap(&q, 0, q.n - 1);
        q.n--;
        q.pos[v] = -1;
        vdown(&q, 0);
        for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++) {
            int32_t e = s->star_edge[k];
            int32_t w = s->e_vtx[2 * e] == v ? s->e_vtx[2 * e + 1] : s->e_vtx[2 * e];
            if (q.pos[w] < 0) continue;
            double u[3];
            hbli_sub3(s->xyz + 3 * (int64_t)w, s->xyz + 3 * (int64_t)v, u);
            double ratio = asked && asked[v] > 0 ? asked[w] / asked[v] : 1;
            double cap = fmax((1 + g) * h[v] * ratio, h[v] + g * sqrt(hbli_dot3(u, u)));
            if (!(cap < h[w])) continue;
            h[w] = cap;
            vup(&q, q.pos[w]);
            lowered++;
        }
    }
    free(q.a);
    free(q.pos);
    if (n_lowered) *n_lowered = lowered;
    return HBL_OK;
}

/* ---- the field -------------------------------------------------------------------------------- */

hbl_status hbli_thickness_field(const hbl_surface *s, const double *fn,
                                const hbli_thickness_params *p, double *h,
                                hbli_thickness_stats *st, hbl_diag *d)
{
    hbli_thickness_stats z;
    if (!st) st = &z;
    memset(st, 0, sizeof *st);
    double t0 = hbli_now();
    hbl_status rc = HBL_OK;
    if (p->fraction > 0 && s->nv > 0) {
        double *buf = hbli_malloc((size_t)s->nv * 2, sizeof(double));
        if (!buf) return hbli_nomem(d, "thickness field");
        double *radius = buf, *dist = buf + s->nv;
        for (int32_t v = 0; v < s->nv; v++) radius[v] = h[v] / p->fraction;
        rc = hbli_wall_proximity_parallel(s, fn, radius, p->par, dist, d);
        for (int32_t v = 0; v < s->nv && rc == HBL_OK; v++) {
            /* never 0 (a surface that touches itself): gradation could not recover */
            double cap = fmax(p->fraction * dist[v], 1e-6 * h[v]);
            if (cap < h[v]) {
                h[v] = cap;
                st->n_proximity++;
            }
        }
        free(buf);
    }
    if (rc == HBL_OK && p->gradation >= 0)
        rc = hbli_thickness_grade(s, p->gradation, p->asked, h, &st->n_graded, d);
    st->seconds = hbli_now() - t0;
    return rc;
}
