/*
 * overlap.c -- the geometric checks of a placed layer (paper 5.4, 5.7): where the layer is
 * too thick for the volume (thin parts, opposite concave regions) its inner boundary Q_I
 * crosses itself or the wall Q_s, and its nodes leave the volume.
 *
 * Point sets. Each quad (q0, q1, q2, q3) is the two closed triangles (q0, q1, q2) and
 * (q0, q2, q3). A triangle is degenerate when its three corners are collinear (then it is
 * the segment they span); a degenerate triangle of a hex face gives that hex a corner
 * determinant of exactly 0 (the corner at q1 or q3 has two parallel edges), so the hex
 * counts as inverted (quality.c).
 *
 * Overlap. Two distinct quads overlap when a triangle T of one and a triangle U of the
 * other meet outside the hull of the nodes they have in common (nodes compared by id;
 * distinct nodes at equal positions are distinct points that touch):
 *   - no common node: T and U meet at all. Touching counts: a corner on the other
 *     triangle, an edge through the other's edge, coplanar overlap, a crossing exactly
 *     along an edge of either;
 *   - one common node v: T and U meet at a point other than v, e.g. an edge of one piercing
 *     the other beyond v, or the two coplanar and overlapping in the angle at v (a fold of
 *     Q_I around a node, which the check before this one skipped entirely);
 *   - two common nodes v, w: T and U meet outside the segment [v, w]. For two proper
 *     triangles this happens only when they are coplanar with their third corners on the
 *     same side of vw (a fold flat onto the neighbour); in different planes two triangles
 *     sharing an edge meet exactly along it;
 *   - three common nodes: the triangles coincide, which counts as an overlap.
 * A degenerate triangle is tested exactly against triangles it has no node in common
 * with; against one it shares nodes with, only the pieces that cannot reach the common
 * hull are tested (its edges with no common end and through no common node, and, with one
 * common node and a proper other triangle, its edges from that node) -- what is skipped
 * lies in a hex already counted inverted.
 * Pairs tested: Q_I with Q_I and Q_I with Q_s; Q_s with itself is the input surface.
 *
 * Legitimate sharing. Q_I quads share nodes and edges with their Q_I neighbours: that
 * is the adjacency the rules above exclude. With the wall they share nothing: layer.c's
 * Q_I is the set of hex faces at interior dual vertices d of the D_v, (P(d), Q(d, d'),
 * R(t), Q(d, d'')), and a node at an interior vertex, at an edge from it or at a triangle
 * is never a wall node (n_e = 1 ridges included: there the inner boundary passes inside
 * the ridge, and where every edge of a component has n_e = 1 it has no Q_I at all). So
 * every contact of Q_I with Q_s is an overlap; a shared node, if a caller's layer had one,
 * would be judged by the same rules.
 *
 * Exactness: every decision is a sign of orient3d or of a projected orient2d, computed
 * exactly (predicates.c), so no tie rule is needed: a zero is a zero, and touching is
 * decided as touching. The tests are the usual ones: a segment meets a proper triangle iff
 * it does not lie on one side of its plane and the line's side signs against the three
 * edges agree (or, coplanar, an end lies inside or it meets an edge in the plane's
 * projection on a coordinate plane it is not perpendicular to); the part of an edge [v, q]
 * beyond a common node v lies in the other triangle iff q is in its plane and q - v in its
 * closed angle at v.
 *
 * Outside nodes. A layer node off the wall (id >= nv + ne + nf) is outside when it is not
 * strictly inside the volume bounded by Q_s: outside it, or exactly on it. The test is the
 * parity of the crossings of Q_s's triangles by the ray from the node along +x, tilted
 * symbolically by (0, e, e^2) for an infinitesimal e (simulation of simplicity on the ray
 * direction): the tilted ray passes through no edge or vertex of the wall, so every sign
 * is that of the first non-zero one of three exact determinants and the parity is the
 * point's inside indicator, whatever the ray grazes.
 *
 * Candidates come from bounding-volume hierarchies (bvh.c) of the Q_I and of the Q_s
 * quad boxes: Q_I pairs from the self pairs of the Q_I tree, Q_I-Q_s pairs and the ray's
 * candidates from box queries in the wall tree. Memory is linear in the number of quads
 * plus the pairs found; time is output sensitive, whatever the spread of quad sizes.
 */
#include "hbl_internal.h"

#include <math.h>

/* ---- exact primitives ------------------------------------------------------------------- */

static int same_point(const double *a, const double *b)
{
    return a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
}

/* An axis k along which the projection of triangle abc is not degenerate, -1 if a, b, c
 * are collinear (or coincide). */
static int tri_axis(const double *a, const double *b, const double *c)
{
    for (int k = 0; k < 3; k++)
        if (hbli_orient2d_axis(a, b, c, k)) return k;
    return -1;
}

/* p in the closed segment [a, b], given p, a, b collinear. */
static int between(const double *p, const double *a, const double *b)
{
    for (int k = 0; k < 3; k++) {
        double lo = a[k] < b[k] ? a[k] : b[k], hi = a[k] < b[k] ? b[k] : a[k];
        if (p[k] < lo || p[k] > hi) return 0;
    }
    return 1;
}

static int on_segment(const double *p, const double *a, const double *b)
{
    return tri_axis(p, a, b) < 0 && between(p, a, b);
}

/* Closed segments [p, q] and [a, b] meet. */
static int seg_seg(const double *p, const double *q, const double *a, const double *b)
{
    if (same_point(p, q)) return on_segment(p, a, b);
    if (same_point(a, b)) return on_segment(a, p, q);
    if (hbli_orient3d(p, q, a, b)) return 0; /* not coplanar */
    int k = tri_axis(p, q, a);
    if (k < 0) k = tri_axis(p, q, b);
    if (k < 0) /* all four on one line */
        return between(p, a, b) || between(q, a, b) || between(a, p, q) || between(b, p, q);
    int o1 = hbli_orient2d_axis(p, q, a, k), o2 = hbli_orient2d_axis(p, q, b, k);
    int o3 = hbli_orient2d_axis(a, b, p, k), o4 = hbli_orient2d_axis(a, b, q, k);
    /* not all four collinear: the usual straddle test is exact, touching included */
    return o1 * o2 <= 0 && o3 * o4 <= 0;
}

/* p (in the plane of the proper triangle abc, projected along k) in the closed triangle. */
static int in_tri_2d(const double *p, const double *a, const double *b, const double *c, int k)
{
    int s = hbli_orient2d_axis(a, b, c, k);
    return s * hbli_orient2d_axis(a, b, p, k) >= 0 && s * hbli_orient2d_axis(b, c, p, k) >= 0 &&
           s * hbli_orient2d_axis(c, a, p, k) >= 0;
}

/* Closed segment [p, q] meets the closed triangle abc (which may be degenerate). */
static int seg_tri(const double *p, const double *q, const double *a, const double *b,
                   const double *c)
{
    int k = tri_axis(a, b, c);
    if (k < 0) return seg_seg(p, q, a, b) || seg_seg(p, q, b, c) || seg_seg(p, q, c, a);
    int sp = hbli_orient3d(a, b, c, p), sq = hbli_orient3d(a, b, c, q);
    if (sp * sq > 0) return 0;
    if (sp == 0 && sq == 0) /* in the plane */
        return in_tri_2d(p, a, b, c, k) || in_tri_2d(q, a, b, c, k) || seg_seg(p, q, a, b) ||
               seg_seg(p, q, b, c) || seg_seg(p, q, c, a);
    /* the segment meets the plane at one point; the line through it passes through the
     * closed triangle iff its side signs against the three edges do not disagree */
    int s1 = hbli_orient3d(p, q, a, b), s2 = hbli_orient3d(p, q, b, c),
        s3 = hbli_orient3d(p, q, c, a);
    return (s1 >= 0 && s2 >= 0 && s3 >= 0) || (s1 <= 0 && s2 <= 0 && s3 <= 0);
}

/* The edge [v, q] goes from v, a corner of the proper triangle (v, c, d), into it: q is in
 * its plane and q - v in its closed angle at v (q != v). */
static int enters_at(const double *v, const double *q, const double *c, const double *d)
{
    if (same_point(v, q) || hbli_orient3d(v, c, d, q)) return 0;
    int k = tri_axis(v, c, d);
    int s = hbli_orient2d_axis(v, c, d, k);
    return s * hbli_orient2d_axis(v, c, q, k) >= 0 && s * hbli_orient2d_axis(v, q, d, k) >= 0;
}

/* ---- triangle pairs ------------------------------------------------------------------- */

/* Edges of triangle X (ids x, points px) against triangle Y (ids y, points py), with the
 * common ids marked in cx[] (corner i of X is common) and cy[]; k common ids. */
static int edges_meet(const int32_t *x, const double *const *px, const int *cx, int x_proper,
                      const int32_t *y, const double *const *py, const int *cy, int y_proper,
                      int k)
{
    for (int i = 0; i < 3; i++) {
        int j = (i + 1) % 3;
        if (cx[i] && cx[j]) continue; /* inside the common hull */
        if (cx[i] || cx[j]) {
            /* from a common node v: beyond v only through Y's angle at v */
            int s = cx[i] ? i : j, o = cx[i] ? j : i;
            if (!y_proper || (k == 2 && !x_proper)) continue;
            int m = 0; /* Y's corner with the id of X's corner s */
            while (y[m] != x[s]) m++;
            if (enters_at(py[m], px[o], py[(m + 1) % 3], py[(m + 2) % 3])) return 1;
            continue;
        }
        /* an edge with no common end: through a common node only if X is degenerate (its
         * pieces are the edges from that node) */
        int through = 0;
        for (int m = 0; m < 3 && !through; m++)
            if (cy[m] && on_segment(py[m], px[i], px[j])) through = 1;
        if (!through && seg_tri(px[i], px[j], py[0], py[1], py[2])) return 1;
    }
    return 0;
}

/* The corners of triangle pu not marked common all strictly on one side of the plane of
 * triangle pt (never when pt is degenerate). */
static int one_side(const double *const *pt, const double *const *pu, const int *cu)
{
    int side = 0;
    for (int j = 0; j < 3; j++) {
        if (cu[j]) continue;
        int s = hbli_orient3d(pt[0], pt[1], pt[2], pu[j]);
        if (s == 0 || (side && s != side)) return 0;
        side = s;
    }
    return side != 0;
}

/* Triangles with corner ids t, u (points pt, pu) overlap in the sense of the header. */
static int tri_pair_overlap(const int32_t *t, const double *const *pt, const int32_t *u,
                            const double *const *pu)
{
    int ct[3] = {0, 0, 0}, cu[3] = {0, 0, 0}, k = 0;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            if (t[i] == u[j]) {
                ct[i] = cu[j] = 1;
                k++;
            }
    if (k >= 3) return 1;
    /* closed boxes apart: nothing in common (exact: comparisons only) */
    for (int c = 0; c < 3; c++) {
        double tlo = pt[0][c], thi = pt[0][c], ulo = pu[0][c], uhi = pu[0][c];
        for (int i = 1; i < 3; i++) {
            tlo = pt[i][c] < tlo ? pt[i][c] : tlo;
            thi = pt[i][c] > thi ? pt[i][c] : thi;
            ulo = pu[i][c] < ulo ? pu[i][c] : ulo;
            uhi = pu[i][c] > uhi ? pu[i][c] : uhi;
        }
        if (thi < ulo || uhi < tlo) return 0;
    }
    /* the corners of one that are not common strictly on one side of the other's plane:
     * the first meets that plane only in the common hull, so nothing beyond it (a
     * degenerate triangle has no plane: every sign is 0 and nothing is decided here) */
    if (one_side(pt, pu, cu) || one_side(pu, pt, ct)) return 0;
    int tp = tri_axis(pt[0], pt[1], pt[2]) >= 0, up = tri_axis(pu[0], pu[1], pu[2]) >= 0;
    return edges_meet(t, pt, ct, tp, u, pu, cu, up, k) ||
           edges_meet(u, pu, cu, up, t, pt, ct, tp, k);
}

static const int quad_split[2][3] = {{0, 1, 2}, {0, 2, 3}};

static int quads_overlap(const double *xyz, const int32_t *a, const int32_t *b)
{
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2; j++) {
            int32_t t[3], u[3];
            const double *pt[3], *pu[3];
            for (int k = 0; k < 3; k++) {
                t[k] = a[quad_split[i][k]];
                u[k] = b[quad_split[j][k]];
                pt[k] = xyz + 3 * (int64_t)t[k];
                pu[k] = xyz + 3 * (int64_t)u[k];
            }
            if (tri_pair_overlap(t, pt, u, pu)) return 1;
        }
    return 0;
}

/* For the tests: the triangle predicate on explicit corner ids and points. */
int hbli_triangles_overlap(const int32_t t[3], const double *const pt[3], const int32_t u[3],
                           const double *const pu[3])
{
    return tri_pair_overlap(t, pt, u, pu);
}

/* ---- trees ------------------------------------------------------------------------------ */

static hbl_status check_layer(const hbl_layer *l, const char *fn, hbl_diag *d)
{
    if (!l || !l->xyz || (l->n_wall && !l->wall_vtx) || (l->n_inner && !l->inner_vtx) ||
        l->n_wall > INT32_MAX || l->n_inner > INT32_MAX)
        return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0, "%s: no layer", fn);
    for (int64_t i = 0; i < 3 * l->n_nodes; i++)
        if (!isfinite(l->xyz[i]))
            return hbli_fail(d, HBL_ERR_INPUT, "non-finite", 0, i / 3 + 1,
                             "layer node %lld has a non-finite coordinate", (long long)(i / 3 + 1));
    int64_t nq = 4 * (l->n_wall + l->n_inner);
    for (int64_t i = 0; i < nq; i++) {
        int32_t v = i < 4 * l->n_wall ? l->wall_vtx[i] : l->inner_vtx[i - 4 * l->n_wall];
        if (v < 0 || v >= l->n_nodes)
            return hbli_fail(d, HBL_ERR_INPUT, "bad-index", 0, i / 4 + 1,
                             "%s: quad %lld has node %ld out of range", fn,
                             (long long)(i / 4 + 1), (long)v);
    }
    return HBL_OK;
}

/* Tree over n quads v[4 n]. */
static hbl_status quad_tree(const double *xyz, int64_t n, const int32_t *v, hbli_bvh *t,
                            hbl_diag *d)
{
    memset(t, 0, sizeof *t);
    double *lo = hbli_malloc((size_t)n * 3, sizeof(double));
    double *hi = hbli_malloc((size_t)n * 3, sizeof(double));
    hbl_status st = HBL_OK;
    if (!lo || !hi) st = hbli_nomem(d, "quad boxes");
    for (int64_t q = 0; st == HBL_OK && q < n; q++)
        for (int c = 0; c < 3; c++) {
            double a = INFINITY, b = -INFINITY;
            for (int k = 0; k < 4; k++) {
                double x = xyz[3 * (int64_t)v[4 * q + k] + c];
                a = x < a ? x : a;
                b = x > b ? x : b;
            }
            lo[3 * q + c] = a;
            hi[3 * q + c] = b;
        }
    if (st == HBL_OK) st = hbli_bvh_build(t, (int32_t)n, lo, hi, d);
    free(lo);
    free(hi);
    return st;
}

/* Bounding box of the n corners v[0..n-1] (node ids into xyz). */
static void corners_box(const double *xyz, const int32_t *v, int n, double *lo, double *hi)
{
    for (int c = 0; c < 3; c++) {
        lo[c] = INFINITY;
        hi[c] = -INFINITY;
        for (int k = 0; k < n; k++) {
            double x = xyz[3 * (int64_t)v[k] + c];
            lo[c] = x < lo[c] ? x : lo[c];
            hi[c] = x > hi[c] ? x : hi[c];
        }
    }
}

/* ---- overlaps ---------------------------------------------------------------------------- */

typedef struct pair_ctx {
    const hbl_layer *l;
    int32_t inner;   /* the inner quad of the wall queries */
    int32_t *v;      /* found pairs */
    int64_t n, cap;
} pair_ctx;

static int add_pair(pair_ctx *c, int64_t a, int64_t b)
{
    if (hbli_grow((void **)&c->v, &c->cap, 2 * c->n + 2, sizeof(int32_t))) return -1;
    c->v[2 * c->n] = (int32_t)(a < b ? a : b);
    c->v[2 * c->n + 1] = (int32_t)(a < b ? b : a);
    c->n++;
    return 0;
}

static int inner_pair(void *user, int32_t i, int32_t j)
{
    pair_ctx *c = user;
    const hbl_layer *l = c->l;
    if (!quads_overlap(l->xyz, l->inner_vtx + 4 * (int64_t)i, l->inner_vtx + 4 * (int64_t)j))
        return 0;
    return add_pair(c, l->n_wall + i, l->n_wall + j);
}

static int wall_pair(void *user, int32_t w)
{
    pair_ctx *c = user;
    const hbl_layer *l = c->l;
    if (!quads_overlap(l->xyz, l->inner_vtx + 4 * (int64_t)c->inner, l->wall_vtx + 4 * (int64_t)w))
        return 0;
    return add_pair(c, w, l->n_wall + c->inner);
}

static int pair_cmp(const void *pa, const void *pb)
{
    const int32_t *a = pa, *b = pb;
    if (a[0] != b[0]) return a[0] < b[0] ? -1 : 1;
    return (a[1] > b[1]) - (a[1] < b[1]);
}

/* The candidates of every pair of intersecting quad boxes, tested exactly: what
 * hbl_layer_overlaps computes, the slow way (for the tests). */
hbl_status hbli_layer_overlaps_reference(const hbl_layer *l, int64_t *n, int32_t **pairs,
                                         hbl_diag *d)
{
    *n = 0;
    *pairs = NULL;
    hbl_status st = check_layer(l, "hbl_layer_overlaps", d);
    if (st != HBL_OK) return st;
    hbli_bvh ti, tw;
    st = quad_tree(l->xyz, l->n_inner, l->inner_vtx, &ti, d);
    if (st == HBL_OK) st = quad_tree(l->xyz, l->n_wall, l->wall_vtx, &tw, d);
    else memset(&tw, 0, sizeof tw);
    pair_ctx c = {l, 0, NULL, 0, 0};
    if (st == HBL_OK && hbli_bvh_self_pairs(&ti, inner_pair, &c)) st = hbli_nomem(d, "overlap pairs");
    for (int64_t q = 0; st == HBL_OK && q < l->n_inner; q++) {
        double lo[3], hi[3];
        corners_box(l->xyz, l->inner_vtx + 4 * q, 4, lo, hi);
        c.inner = (int32_t)q;
        if (hbli_bvh_query_box(&tw, lo, hi, wall_pair, &c)) st = hbli_nomem(d, "overlap pairs");
    }
    hbli_bvh_free(&ti);
    hbli_bvh_free(&tw);
    if (st != HBL_OK) {
        free(c.v);
        return st;
    }
    if (c.n) qsort(c.v, (size_t)c.n, 2 * sizeof(int32_t), pair_cmp);
    *n = c.n;
    *pairs = c.v;
    return HBL_OK;
}

/* ---- candidate pairs around high-valence nodes (stars) ---------------------------------
 *
 * Boxes of quads that share a node all contain it, so where many quads meet at one node
 * (the fan of a vertex of valence m: m slivers around the vertex on Q_s and around the
 * inner node above it on Q_I) every pair of them is a candidate, m^2 exact tests per
 * check. The candidates are therefore gathered per triangle of the quads (q0 q1 q2, q0
 * q2 q3), with two rules for the nodes of at least STAR_MIN triangles, the star centres:
 *   - triangles that share a centre c are paired through their wedges at c: two such
 *     triangles meet beyond c iff their wedges do (their intersection is convex and
 *     contains c, so with a point p != c it contains [c, p]), i.e. iff the arcs the
 *     wedges cut from the unit sphere around c meet: a small tree over the arcs' boxes
 *     (chord box grown by the sagitta) pairs only neighbouring wedges;
 *   - every other triangle stays at least rho_c away from c (rho_c: its distance to the
 *     nearest triangle not containing c), so a triangle at c meets them only outside the
 *     ball of radius rho_c / 2 around c: its box is that of the triangle with the corner
 *     at c cut off there. The triangles of a star are kept in a tree of their own, so the
 *     pairs inside a star (already covered by the arcs) are never enumerated.
 * Each candidate triangle pair is decided by the exact test at once (tri_pair_overlap,
 * what quads_overlap runs on the four triangle pairs of two quads), and the quad pairs of
 * the overlapping ones are made unique: the result is that of testing every pair of
 * intersecting quad boxes (hbli_layer_overlaps_reference). */

#define STAR_MIN 256 /* triangles at a node that make it a star centre (below, the m^2
                         pairs of the plain boxes cost less than the star rules) */

typedef struct cand_set {
    int32_t *v; /* quad pairs (a < b), ids in the overlap numbering (wall first) */
    int64_t n, cap;
    int failed;
} cand_set;

static void cand_add(cand_set *c, int64_t a, int64_t b)
{
    if (a == b || c->failed) return;
    if (hbli_grow((void **)&c->v, &c->cap, 2 * c->n + 2, sizeof(int32_t))) {
        c->failed = 1;
        return;
    }
    c->v[2 * c->n] = (int32_t)(a < b ? a : b);
    c->v[2 * c->n + 1] = (int32_t)(a < b ? b : a);
    c->n++;
}

/* The triangles of one side (Q_I or Q_s): triangle 2 q + i is quad q's quad_split[i]. */
typedef struct tri_side {
    const double *xyz;
    const int32_t *qv; /* [4 nq] */
    int64_t nq;
    int64_t base;      /* id of quad 0 in the overlap numbering */
} tri_side;

static void tri_corners(const tri_side *S, int64_t t, int32_t c[3])
{
    const int32_t *q = S->qv + 4 * (t / 2);
    for (int k = 0; k < 3; k++) c[k] = q[quad_split[t % 2][k]];
}

/* Squared distance from p to the triangle abc (Ericson, Real-Time Collision Detection
 * 5.1.5), floating point. */
double hbli_point_triangle_d2(const double *p, const double *a, const double *b,
                              const double *c)
{
    double ab[3], ac[3], ap[3], x[3];
    for (int k = 0; k < 3; k++) {
        ab[k] = b[k] - a[k];
        ac[k] = c[k] - a[k];
        ap[k] = p[k] - a[k];
    }
    double d1 = ab[0] * ap[0] + ab[1] * ap[1] + ab[2] * ap[2];
    double d2 = ac[0] * ap[0] + ac[1] * ap[1] + ac[2] * ap[2];
    if (d1 <= 0 && d2 <= 0) {
        for (int k = 0; k < 3; k++) x[k] = a[k];
    } else {
        double bp[3], cp[3];
        for (int k = 0; k < 3; k++) {
            bp[k] = p[k] - b[k];
            cp[k] = p[k] - c[k];
        }
        double d3 = ab[0] * bp[0] + ab[1] * bp[1] + ab[2] * bp[2];
        double d4 = ac[0] * bp[0] + ac[1] * bp[1] + ac[2] * bp[2];
        double d5 = ab[0] * cp[0] + ab[1] * cp[1] + ab[2] * cp[2];
        double d6 = ac[0] * cp[0] + ac[1] * cp[1] + ac[2] * cp[2];
        double vc = d1 * d4 - d3 * d2, vb = d5 * d2 - d1 * d6, va = d3 * d6 - d5 * d4;
        if (d3 >= 0 && d4 <= d3) {
            for (int k = 0; k < 3; k++) x[k] = b[k];
        } else if (d6 >= 0 && d5 <= d6) {
            for (int k = 0; k < 3; k++) x[k] = c[k];
        } else if (vc <= 0 && d1 >= 0 && d3 <= 0) {
            double v = d1 / (d1 - d3);
            for (int k = 0; k < 3; k++) x[k] = a[k] + v * ab[k];
        } else if (vb <= 0 && d2 >= 0 && d6 <= 0) {
            double w = d2 / (d2 - d6);
            for (int k = 0; k < 3; k++) x[k] = a[k] + w * ac[k];
        } else if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) {
            double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
            for (int k = 0; k < 3; k++) x[k] = b[k] + w * (c[k] - b[k]);
        } else {
            double den = va + vb + vc;
            double v = den != 0 ? vb / den : 0, w = den != 0 ? vc / den : 0;
            for (int k = 0; k < 3; k++) x[k] = a[k] + ab[k] * v + ac[k] * w;
        }
    }
    double s = 0;
    for (int k = 0; k < 3; k++) s += (p[k] - x[k]) * (p[k] - x[k]);
    return s;
}

typedef struct near_ctx {
    const tri_side *S;
    int32_t node; /* triangles containing it are skipped (-1: none) */
} near_ctx;

static double near_tri(void *user, int32_t t, const double p[3])
{
    const near_ctx *c = user;
    int32_t v[3];
    tri_corners(c->S, t, v);
    if (v[0] == c->node || v[1] == c->node || v[2] == c->node) return INFINITY;
    const double *x = c->S->xyz;
    return hbli_point_triangle_d2(p, x + 3 * (int64_t)v[0], x + 3 * (int64_t)v[1], x + 3 * (int64_t)v[2]);
}

/* Box of triangle v minus the balls of radius r[node] (> 0 for centres) around its
 * corners: the box of the cut points (the part outside the corner triangles, each inside
 * its ball), grown a little for the rounding of the cut points. */
void hbli_clipped_triangle_box(const double *xyz, const int32_t v[3], const double *r,
                               double *lo, double *hi)
{
    double pts[6][3];
    int np = 0;
    for (int k = 0; k < 3; k++) {
        const double *x = xyz + 3 * (int64_t)v[k];
        double rk = r ? r[v[k]] : 0;
        if (!(rk > 0)) {
            for (int c = 0; c < 3; c++) pts[np][c] = x[c];
            np++;
            continue;
        }
        const double *y = xyz + 3 * (int64_t)v[(k + 1) % 3], *z = xyz + 3 * (int64_t)v[(k + 2) % 3];
        double ly = 0, lz = 0;
        for (int c = 0; c < 3; c++) {
            ly += (y[c] - x[c]) * (y[c] - x[c]);
            lz += (z[c] - x[c]) * (z[c] - x[c]);
        }
        double lmax = sqrt(ly > lz ? ly : lz);
        double sc = lmax > rk ? rk / lmax : 1;
        for (int c = 0; c < 3; c++) {
            pts[np][c] = x[c] + sc * (y[c] - x[c]);
            pts[np + 1][c] = x[c] + sc * (z[c] - x[c]);
        }
        np += 2;
    }
    for (int c = 0; c < 3; c++) {
        lo[c] = INFINITY;
        hi[c] = -INFINITY;
        for (int k = 0; k < np; k++) {
            lo[c] = pts[k][c] < lo[c] ? pts[k][c] : lo[c];
            hi[c] = pts[k][c] > hi[c] ? pts[k][c] : hi[c];
        }
    }
    double m = 0;
    for (int c = 0; c < 3; c++) {
        double e = fabs(lo[c]) > fabs(hi[c]) ? fabs(lo[c]) : fabs(hi[c]);
        m = e > m ? e : m;
    }
    m *= 1e-12;
    for (int c = 0; c < 3; c++) {
        lo[c] -= m;
        hi[c] += m;
    }
}

/* Box of the arc the wedge of triangle (c, a, b) at c cuts from the unit sphere around c:
 * the chord box grown by the sagitta 1 - cos(theta / 2), plus slack for the rounding;
 * the whole sphere's box for a degenerate wedge. */
static void arc_box(const double *c, const double *a, const double *b, double *lo, double *hi)
{
    double u[3], w[3], nu = 0, nw = 0;
    for (int k = 0; k < 3; k++) {
        u[k] = a[k] - c[k];
        w[k] = b[k] - c[k];
        nu += u[k] * u[k];
        nw += w[k] * w[k];
    }
    nu = sqrt(nu);
    nw = sqrt(nw);
    if (!(nu > 0) || !(nw > 0) || !isfinite(nu) || !isfinite(nw)) {
        for (int k = 0; k < 3; k++) {
            lo[k] = -2;
            hi[k] = 2;
        }
        return;
    }
    double cs = 0;
    for (int k = 0; k < 3; k++) {
        u[k] /= nu;
        w[k] /= nw;
        cs += u[k] * w[k];
    }
    double half = (1 + cs) / 2;
    double sag = 1 - sqrt(half > 0 ? half : 0) + 1e-9;
    for (int k = 0; k < 3; k++) {
        lo[k] = (u[k] < w[k] ? u[k] : w[k]) - sag;
        hi[k] = (u[k] > w[k] ? u[k] : w[k]) + sag;
    }
}

typedef struct cand_ctx {
    cand_set *cs;
    const tri_side *A, *B; /* items of the query / of the tree */
    const int32_t *amap, *bmap; /* tree item -> triangle id (NULL: identity) */
    int64_t t;             /* the query triangle (box queries) */
    int self;              /* self pairs within one side */
} cand_ctx;

/* Triangle ta of side A and triangle tb of side B overlap (the exact predicate): then
 * their quads are a pair. Deciding here keeps the pair list short; a quad pair is
 * listed once per overlapping triangle pair, made unique at the end. */
static void cand_test(cand_ctx *c, const tri_side *A, int64_t ta, const tri_side *B,
                      int64_t tb)
{
    if (A->base + ta / 2 == B->base + tb / 2) return; /* the two triangles of one quad */
    int32_t t[3], u[3];
    tri_corners(A, ta, t);
    tri_corners(B, tb, u);
    const double *pt[3], *pu[3];
    for (int k = 0; k < 3; k++) {
        pt[k] = A->xyz + 3 * (int64_t)t[k];
        pu[k] = B->xyz + 3 * (int64_t)u[k];
    }
    if (tri_pair_overlap(t, pt, u, pu)) cand_add(c->cs, A->base + ta / 2, B->base + tb / 2);
}

static int cand_self(void *user, int32_t i, int32_t j)
{
    cand_ctx *c = user;
    int64_t ti = c->bmap ? c->bmap[i] : i, tj = c->bmap ? c->bmap[j] : j;
    cand_test(c, c->B, ti, c->B, tj);
    return c->cs->failed;
}

static int cand_query(void *user, int32_t j)
{
    cand_ctx *c = user;
    int64_t tj = c->bmap ? c->bmap[j] : j;
    cand_test(c, c->A, c->t, c->B, tj);
    return c->cs->failed;
}

/* Tree over the clipped boxes of the triangles ids[0..n). */
static hbl_status clipped_tree(const tri_side *S, const int32_t *ids, int64_t n,
                               const double *r, hbli_bvh *t, hbl_diag *d)
{
    memset(t, 0, sizeof *t);
    double *lo = hbli_malloc((size_t)n * 3, sizeof(double));
    double *hi = hbli_malloc((size_t)n * 3, sizeof(double));
    hbl_status st = HBL_OK;
    if (n > 0 && (!lo || !hi)) st = hbli_nomem(d, "overlap boxes");
    for (int64_t i = 0; st == HBL_OK && i < n; i++) {
        int32_t v[3];
        tri_corners(S, ids[i], v);
        hbli_clipped_triangle_box(S->xyz, v, r, lo + 3 * i, hi + 3 * i);
    }
    if (st == HBL_OK && n > 0) st = hbli_bvh_build(t, (int32_t)n, lo, hi, d);
    free(lo);
    free(hi);
    return st;
}

/* Some node is a star centre (the count of overlap_candidates). */
static int has_star(const hbl_layer *l)
{
    int32_t *cnt = calloc((size_t)(l->n_nodes > 0 ? l->n_nodes : 1), sizeof(int32_t));
    if (!cnt) return 1; /* overlap_candidates reports the lack of memory */
    int any = 0;
    for (int64_t k = 0; k < 4 * l->n_inner && !any; k++) any = 2 * ++cnt[l->inner_vtx[k]] >= STAR_MIN;
    for (int64_t k = 0; k < 4 * l->n_wall && !any; k++) any = 2 * ++cnt[l->wall_vtx[k]] >= STAR_MIN;
    free(cnt);
    return any;
}

/* Candidate quad pairs of the overlap test (see above). */
static hbl_status overlap_candidates(const hbl_layer *l, cand_set *cs, hbl_diag *d)
{
    tri_side I = {l->xyz, l->inner_vtx, l->n_inner, l->n_wall};
    tri_side W = {l->xyz, l->wall_vtx, l->n_wall, 0};
    int64_t ni = 2 * l->n_inner, nw = 2 * l->n_wall, nn = l->n_nodes;
    hbl_status st = HBL_OK;
    int32_t *cnt = hbli_malloc((size_t)nn, sizeof(int32_t));
    double *r = hbli_malloc((size_t)nn, sizeof(double)); /* clip radius, 0: not a centre */
    int32_t *star = hbli_malloc((size_t)nn, sizeof(int32_t)); /* node -> star index */
    int32_t *tstar = hbli_malloc((size_t)(ni > 0 ? ni : 1), sizeof(int32_t));
    int32_t *order = hbli_malloc((size_t)(ni > 0 ? ni : 1), sizeof(int32_t));
    int32_t *wall_ids = hbli_malloc((size_t)(nw > 0 ? nw : 1), sizeof(int32_t));
    int64_t *star_off = NULL;
    int32_t *centre = NULL, n_star = 0;
    hbli_bvh tw, ti_full, tw_full, *ts = NULL;
    memset(&tw, 0, sizeof tw);
    memset(&ti_full, 0, sizeof ti_full);
    memset(&tw_full, 0, sizeof tw_full);
    if (!cnt || !r || !star || !tstar || !order || !wall_ids) {
        st = hbli_nomem(d, "overlap candidates");
        goto done;
    }
    /* star centres: nodes of at least STAR_MIN inner triangles, or of wall triangles */
    for (int64_t v = 0; v < nn; v++) {
        cnt[v] = 0;
        r[v] = 0;
        star[v] = -1;
    }
    for (int64_t k = 0; k < 4 * l->n_inner; k++) cnt[l->inner_vtx[k]]++;
    for (int64_t k = 0; k < 4 * l->n_wall; k++) cnt[l->wall_vtx[k]]++;
    /* (a node is in up to 2 triangles per incident quad: count quads, compare with half) */
    int any = 0;
    for (int64_t v = 0; v < nn; v++)
        if (2 * cnt[v] >= STAR_MIN) any = 1;
    if (any) {
        /* the distance of every centre to the triangles not containing it: trees over the
         * full triangle boxes */
        double *lo = hbli_malloc((size_t)(ni > nw ? ni : nw) * 3 + 3, sizeof(double));
        double *hi = hbli_malloc((size_t)(ni > nw ? ni : nw) * 3 + 3, sizeof(double));
        if (!lo || !hi) st = hbli_nomem(d, "overlap boxes");
        for (int side = 0; st == HBL_OK && side < 2; side++) {
            const tri_side *S = side ? &W : &I;
            int64_t n = side ? nw : ni;
            for (int64_t t = 0; t < n; t++) {
                int32_t v[3];
                tri_corners(S, t, v);
                corners_box(S->xyz, v, 3, lo + 3 * t, hi + 3 * t);
            }
            if (n > 0) st = hbli_bvh_build(side ? &tw_full : &ti_full, (int32_t)n, lo, hi, d);
        }
        free(lo);
        free(hi);
        for (int64_t v = 0; st == HBL_OK && v < nn; v++) {
            if (2 * cnt[v] < STAR_MIN) continue;
            int inner = v >= l->nv + l->ne + l->nf; /* Q_I nodes are never wall nodes */
            const double *p = l->xyz + 3 * v;
            double best = INFINITY;
            int32_t hit;
            near_ctx nc = {&I, (int32_t)v};
            if (ni > 0) best = hbli_bvh_nearest(&ti_full, p, best, near_tri, &nc, &hit);
            if (inner && nw > 0) {
                near_ctx nw_c = {&W, -1};
                double b2 = hbli_bvh_nearest(&tw_full, p, best, near_tri, &nw_c, &hit);
                best = b2 < best ? b2 : best;
            }
            /* (a wall centre: its wall triangles are tested against inner ones only) */
            if (isfinite(best) && best > 0) r[v] = 0.5 * sqrt(best) * (1 - 1e-9);
            if (r[v] > 0 && inner) n_star++;
        }
    }
    if (st != HBL_OK) goto done;
    /* inner triangles: each in the star of one of its centre corners (the first), or in
     * the main group (-1); order[] lists the main group then each star's */
    centre = hbli_malloc((size_t)(n_star > 0 ? n_star : 1), sizeof(int32_t));
    star_off = hbli_malloc((size_t)n_star + 2, sizeof(int64_t));
    ts = hbli_malloc((size_t)(n_star > 0 ? n_star : 1), sizeof(hbli_bvh));
    if (!centre || !star_off || !ts) {
        st = hbli_nomem(d, "overlap candidates");
        goto done;
    }
    for (int32_t k = 0; k < n_star; k++) memset(&ts[k], 0, sizeof ts[k]);
    {
        int32_t k = 0;
        for (int64_t v = l->nv + l->ne + l->nf; v < nn; v++)
            if (r[v] > 0) {
                centre[k] = (int32_t)v;
                star[v] = k++;
            }
    }
    for (int64_t k = 0; k < n_star + 2; k++) star_off[k] = 0;
    for (int64_t t = 0; t < ni; t++) {
        int32_t v[3];
        tri_corners(&I, t, v);
        tstar[t] = -1;
        for (int k = 0; k < 3 && tstar[t] < 0; k++) tstar[t] = star[v[k]];
        star_off[tstar[t] + 2]++;
    }
    for (int64_t k = 0; k < n_star + 1; k++) star_off[k + 1] += star_off[k];
    for (int64_t t = 0; t < ni; t++) order[star_off[tstar[t] + 1]++] = (int32_t)t;
    /* star_off[g] .. star_off[g + 1]: group g - 1 (g = 0: main) */
    for (int64_t k = n_star; k >= 0; k--) star_off[k + 1] = star_off[k];
    star_off[0] = 0;
    for (int64_t t = 0; t < nw; t++) wall_ids[t] = (int32_t)t;
    /* trees over the clipped boxes: the wall, the main inner group, each star */
    st = clipped_tree(&W, wall_ids, nw, r, &tw, d);
    hbli_bvh tmain;
    memset(&tmain, 0, sizeof tmain);
    if (st == HBL_OK) st = clipped_tree(&I, order, star_off[1], r, &tmain, d);
    for (int32_t k = 0; st == HBL_OK && k < n_star; k++)
        st = clipped_tree(&I, order + star_off[k + 1], star_off[k + 2] - star_off[k + 1], r,
                          &ts[k], d);
    if (st == HBL_OK) {
        /* inner pairs: within the main group; a star with the main group and with the
         * later stars; Q_I with Q_s */
        cand_ctx c = {cs, &I, &I, NULL, order, 0, 1};
        if (star_off[1] > 0) hbli_bvh_self_pairs(&tmain, cand_self, &c);
        for (int64_t t = 0; t < ni && !cs->failed; t++) {
            int32_t v[3];
            double lo[3], hi[3];
            tri_corners(&I, t, v);
            hbli_clipped_triangle_box(l->xyz, v, r, lo, hi);
            c.t = t;
            int g = tstar[t];
            if (g >= 0) {
                c.bmap = order;
                if (star_off[1] > 0) hbli_bvh_query_box(&tmain, lo, hi, cand_query, &c);
                for (int32_t k = g + 1; k < n_star && !cs->failed; k++) {
                    c.bmap = order + star_off[k + 1];
                    hbli_bvh_query_box(&ts[k], lo, hi, cand_query, &c);
                }
            }
            cand_ctx cw = {cs, &I, &W, NULL, NULL, t, 0};
            if (nw > 0) hbli_bvh_query_box(&tw, lo, hi, cand_query, &cw);
        }
    }
    hbli_bvh_free(&tmain);
    /* pairs inside each star, through the wedges at its centre */
    for (int32_t k = 0; st == HBL_OK && k < n_star && !cs->failed; k++) {
        int32_t cv = centre[k];
        const double *pc = l->xyz + 3 * (int64_t)cv;
        int64_t m = 0;
        for (int64_t t = 0; t < ni; t++) {
            int32_t v[3];
            tri_corners(&I, t, v);
            if (v[0] == cv || v[1] == cv || v[2] == cv) order[m++] = (int32_t)t;
        }
        double *lo = hbli_malloc((size_t)m * 3, sizeof(double));
        double *hi = hbli_malloc((size_t)m * 3, sizeof(double));
        if (!lo || !hi) {
            free(lo);
            free(hi);
            st = hbli_nomem(d, "overlap arcs");
            break;
        }
        for (int64_t i = 0; i < m; i++) {
            int32_t v[3];
            tri_corners(&I, order[i], v);
            int j = v[0] == cv ? 0 : v[1] == cv ? 1 : 2;
            arc_box(pc, l->xyz + 3 * (int64_t)v[(j + 1) % 3], l->xyz + 3 * (int64_t)v[(j + 2) % 3],
                    lo + 3 * i, hi + 3 * i);
        }
        hbli_bvh ta;
        st = hbli_bvh_build(&ta, (int32_t)m, lo, hi, d);
        free(lo);
        free(hi);
        cand_ctx c = {cs, &I, &I, NULL, order, 0, 1};
        if (st == HBL_OK) hbli_bvh_self_pairs(&ta, cand_self, &c);
        hbli_bvh_free(&ta);
    }
    if (st == HBL_OK && cs->failed) st = hbli_nomem(d, "overlap pairs");
done:
    for (int32_t k = 0; ts && k < n_star; k++) hbli_bvh_free(&ts[k]);
    free(ts);
    hbli_bvh_free(&tw);
    hbli_bvh_free(&ti_full);
    hbli_bvh_free(&tw_full);
    free(cnt);
    free(r);
    free(star);
    free(tstar);
    free(order);
    free(wall_ids);
    free(star_off);
    free(centre);
    return st;
}

hbl_status hbl_layer_overlaps(const hbl_layer *l, int64_t *n, int32_t **pairs, hbl_diag *d)
{
    *n = 0;
    *pairs = NULL;
    hbl_status st = check_layer(l, "hbl_layer_overlaps", d);
    if (st != HBL_OK) return st;
    /* without star centres the plain quad boxes are faster (half the items) */
    if (!has_star(l)) return hbli_layer_overlaps_reference(l, n, pairs, d);
    cand_set cs = {NULL, 0, 0, 0};
    st = overlap_candidates(l, &cs, d);
    if (st != HBL_OK) {
        free(cs.v);
        return st;
    }
    if (cs.n) qsort(cs.v, (size_t)cs.n, 2 * sizeof(int32_t), pair_cmp);
    /* every listed pair overlaps (a triangle pair of theirs does): made unique, sorted */
    int64_t out = 0;
    for (int64_t k = 0; k < cs.n; k++) {
        if (k > 0 && cs.v[2 * k] == cs.v[2 * k - 2] && cs.v[2 * k + 1] == cs.v[2 * k - 1])
            continue;
        cs.v[2 * out] = cs.v[2 * k];
        cs.v[2 * out + 1] = cs.v[2 * k + 1];
        out++;
    }
    if (out == 0) {
        free(cs.v);
        cs.v = NULL;
    }
    *n = out;
    *pairs = cs.v;
    return HBL_OK;
}

/* ---- nodes outside the volume -------------------------------------------------------------- */

/* Sign of det[dir, a - p, b - p] for the tilted direction dir = (1, e, e^2): the first
 * non-zero component of (a - p) x (b - p); 0 only when p, a, b are collinear. */
static int ray_side(const double *p, const double *a, const double *b)
{
    for (int k = 0; k < 3; k++) {
        int s = hbli_orient2d_axis(p, a, b, k);
        if (s) return s;
    }
    return 0;
}

typedef struct ray_ctx {
    const hbl_layer *l;
    const double *p;
    int crossings;
    int on_wall;
} ray_ctx;

void hbli_ray_triangle(const double *p, const double *a, const double *b, const double *c3,
                       int *crossings, int *on_wall)
{
    int k = tri_axis(a, b, c3);
    if (k < 0) { /* a segment: a generic ray misses it; p may lie on it */
        if (on_segment(p, a, b) || on_segment(p, b, c3) || on_segment(p, c3, a)) *on_wall = 1;
        return;
    }
    int op = hbli_orient3d(a, b, c3, p);
    if (op == 0) { /* p in the plane: on the triangle, or the ray leaves the plane at p */
        if (in_tri_2d(p, a, b, c3, k)) *on_wall = 1;
        return;
    }
    /* normal . dir has the sign of the first non-zero normal component, k's or before */
    int nd = 0;
    for (int m = 0; m < 3 && !nd; m++) nd = hbli_orient2d_axis(a, b, c3, m);
    if (nd == op) return; /* the ray goes away from the plane */
    int s1 = ray_side(p, a, b), s2 = ray_side(p, b, c3), s3 = ray_side(p, c3, a);
    if (s1 == s2 && s2 == s3) (*crossings)++;
}

static int ray_quad(void *user, int32_t w)
{
    ray_ctx *c = user;
    const int32_t *q = c->l->wall_vtx + 4 * (int64_t)w;
    for (int i = 0; i < 2; i++) {
        const double *x[3];
        for (int k = 0; k < 3; k++) x[k] = c->l->xyz + 3 * (int64_t)q[quad_split[i][k]];
        hbli_ray_triangle(c->p, x[0], x[1], x[2], &c->crossings, &c->on_wall);
    }
    return c->on_wall; /* on the wall: no need to look further */
}

hbl_status hbl_layer_outside_nodes(const hbl_layer *l, int64_t *n, int32_t **nodes,
                                   hbl_diag *d)
{
    *n = 0;
    *nodes = NULL;
    hbl_status st = check_layer(l, "hbl_layer_outside_nodes", d);
    if (st != HBL_OK) return st;
    int64_t first = (int64_t)l->nv + l->ne + l->nf;
    if (first < 0 || first > l->n_nodes)
        return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0,
                         "hbl_layer_outside_nodes: %lld surface nodes in a layer of %lld",
                         (long long)first, (long long)l->n_nodes);
    hbli_bvh tw;
    st = quad_tree(l->xyz, l->n_wall, l->wall_vtx, &tw, d);
    if (st != HBL_OK) return st;
    double xmax = -INFINITY;
    for (int64_t i = 0; i < 4 * l->n_wall; i++) {
        double x = l->xyz[3 * (int64_t)l->wall_vtx[i]];
        xmax = x > xmax ? x : xmax;
    }
    int32_t *out = NULL;
    int64_t cnt = 0, cap = 0;
    for (int64_t v = first; v < l->n_nodes; v++) {
        const double *p = l->xyz + 3 * v;
        ray_ctx c = {l, p, 0, 0};
        if (l->n_wall && p[0] <= xmax) {
            double hi[3] = {xmax, p[1], p[2]};
            hbli_bvh_query_box(&tw, p, hi, ray_quad, &c);
        }
        if (c.on_wall || c.crossings % 2 == 0) {
            if (hbli_grow((void **)&out, &cap, cnt + 1, sizeof(int32_t))) {
                free(out);
                hbli_bvh_free(&tw);
                return hbli_nomem(d, "outside nodes");
            }
            out[cnt++] = (int32_t)v;
        }
    }
    hbli_bvh_free(&tw);
    *n = cnt;
    *nodes = out;
    return HBL_OK;
}
