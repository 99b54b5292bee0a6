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
 * Where nodes of many quads (fans) make long slivers, whose boxes overlap a fixed
 * fraction of each other, the candidates come from the star rules and angular frames
 * around the fan centres, and the rays from a tree of wall pieces, each ray going to the
 * nearest face of the wall's box (below): the same pairs and the same nodes, without the
 * m^2 of a fan of valence m.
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

/* Tree over n quads v[4 n] (built through par). */
static hbl_status quad_tree(const double *xyz, int64_t n, const int32_t *v,
                            const hbl_parallel *par, hbli_bvh *t, hbl_diag *d)
{
    memset(t, 0, sizeof *t);
    double *box = hbli_malloc((size_t)(n > 0 ? n : 1) * 6, sizeof(double));
    if (!box) return hbli_nomem(d, "quad boxes");
    for (int64_t q = 0; q < n; q++)
        for (int c = 0; c < 3; c++) {
            double a = INFINITY, b = -INFINITY;
            for (int k = 0; k < 4; k++) {
                double x = xyz[3 * (int64_t)v[4 * q + k] + c];
                a = x < a ? x : a;
                b = x > b ? x : b;
            }
            box[6 * q + c] = a;
            box[6 * q + 3 + c] = b;
        }
    return hbli_bvh_build_boxes(t, (int32_t)n, box, par, d); /* (takes box) */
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

/* Fixed pieces of the parallel loops (hbl_parallel): their split depends on the input
 * only, never on the thread count, and every piece writes its own buffer, concatenated
 * in piece order afterwards. */
#define PAIR_JOBS 1024     /* pieces of the Q_I self-pair walk (hbli_bvh_pair_jobs) */
#define QUERY_CHUNK 2048   /* Q_I quads per piece of the wall queries */
#define OUTSIDE_CHUNK 16384 /* nodes per piece of the outside test */

/* The pieces of the reference pair search: out[k] for job k of the Q_I walk (k < n_jobs),
 * out[n_jobs + i] for the wall queries of the Q_I quads of chunk i. */
typedef struct pair_task {
    const hbl_layer *l;
    const hbli_bvh *ti, *tw;
    const int32_t *jobs;
    int64_t n_jobs;
    pair_ctx *out;
    uint8_t *failed;
} pair_task;

static void self_piece(void *user, int64_t k)
{
    pair_task *T = user;
    pair_ctx *c = &T->out[k];
    c->l = T->l;
    if (hbli_bvh_job_pairs(T->ti, T->jobs + 2 * k, inner_pair, c)) T->failed[k] = 1;
}

static void wall_piece(void *user, int64_t i)
{
    pair_task *T = user;
    int64_t k = T->n_jobs + i;
    pair_ctx *c = &T->out[k];
    c->l = T->l;
    int64_t q0 = i * QUERY_CHUNK, q1 = q0 + QUERY_CHUNK;
    if (q1 > T->l->n_inner) q1 = T->l->n_inner;
    for (int64_t q = q0; q < q1; q++) {
        double lo[3], hi[3];
        corners_box(T->l->xyz, T->l->inner_vtx + 4 * q, 4, lo, hi);
        c->inner = (int32_t)q;
        if (hbli_bvh_query_box(T->tw, lo, hi, wall_pair, c)) {
            T->failed[k] = 1;
            return;
        }
    }
}

/* The pairs of the pieces [0, n) one after the other into one list (freeing theirs); -1
 * out of memory (then everything is freed). */
static int concat_pairs(pair_ctx *out, int64_t n, int32_t **v, int64_t *cnt)
{
    int64_t total = 0;
    for (int64_t k = 0; k < n; k++) total += out[k].n;
    int32_t *all = total ? hbli_malloc((size_t)total * 2, sizeof(int32_t)) : NULL;
    int64_t at = 0;
    for (int64_t k = 0; k < n; k++) {
        if (all && out[k].n)
            memcpy(all + 2 * at, out[k].v, (size_t)out[k].n * 2 * sizeof(int32_t));
        at += out[k].n;
        free(out[k].v);
        out[k].v = NULL;
    }
    if (total && !all) return -1;
    *v = all;
    *cnt = total;
    return 0;
}

/* The candidates of every pair of intersecting quad boxes, tested exactly: what
 * hbl_layer_overlaps computes, the slow way (for the tests). The Q_I self pairs in
 * PAIR_JOBS pieces of the tree walk, the wall queries in chunks of Q_I quads, through
 * par's parallel-for (NULL: in order on this thread); the list is sorted at the end. */
static hbl_status overlaps_by_boxes(const hbl_layer *l, const hbl_parallel *par, int64_t *n,
                                    int32_t **pairs, hbl_diag *d)
{
    /* one tree at a time (the Q_I tree is done once its self pairs are): half the peak
     * memory of the check on big layers */
    hbli_bvh ti, tw;
    memset(&tw, 0, sizeof tw);
    hbl_status st = quad_tree(l->xyz, l->n_inner, l->inner_vtx, par, &ti, d);
    int32_t *v = NULL, *jobs = NULL;
    int64_t cnt = 0;
    pair_ctx *out = NULL;
    uint8_t *failed = NULL;
    int64_t nj = st == HBL_OK ? hbli_bvh_pair_jobs(&ti, PAIR_JOBS, &jobs) : 0;
    int64_t nc = (l->n_inner + QUERY_CHUNK - 1) / QUERY_CHUNK;
    if (st == HBL_OK && nj < 0) st = hbli_nomem(d, "overlap pairs");
    if (st == HBL_OK) {
        out = hbli_calloc((size_t)(nj + nc), sizeof(pair_ctx));
        failed = hbli_calloc((size_t)(nj + nc), 1);
        if (!out || !failed) st = hbli_nomem(d, "overlap pairs");
    }
    pair_task T = {l, &ti, &tw, jobs, nj, out, failed};
    if (st == HBL_OK) hbli_parallel_for(par, nj, self_piece, &T);
    hbli_bvh_free(&ti);
    if (st == HBL_OK) st = quad_tree(l->xyz, l->n_wall, l->wall_vtx, par, &tw, d);
    if (st == HBL_OK && l->n_wall > 0) hbli_parallel_for(par, nc, wall_piece, &T);
    hbli_bvh_free(&tw);
    free(jobs);
    int any_failed = 0;
    for (int64_t k = 0; out && k < nj + nc; k++) any_failed |= failed[k];
    if (out && concat_pairs(out, nj + nc, &v, &cnt)) any_failed = 1;
    free(out);
    free(failed);
    if (st == HBL_OK && any_failed) st = hbli_nomem(d, "overlap pairs");
    if (st != HBL_OK) {
        free(v);
        return st;
    }
    if (cnt) qsort(v, (size_t)cnt, 2 * sizeof(int32_t), pair_cmp);
    *n = cnt;
    *pairs = v;
    return HBL_OK;
}

hbl_status hbli_layer_overlaps_reference(const hbl_layer *l, int64_t *n, int32_t **pairs,
                                         hbl_diag *d)
{
    *n = 0;
    *pairs = NULL;
    hbl_status st = check_layer(l, "hbl_layer_overlaps", d);
    if (st != HBL_OK) return st;
    return overlaps_by_boxes(l, NULL, n, pairs, d);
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

/* The part of triangle v outside the balls of radius r[node] (> 0 for centres) around its
 * corners lies in the convex hull of these points (up to 6): an unclipped corner, or the
 * two points at distance <= r along the edges from a clipped one (the corner triangle they
 * cut off lies in the ball). Returns their count. */
static int clipped_points(const double *xyz, const int32_t v[3], const double *r,
                          double pts[6][3])
{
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
    return np;
}

/* Box of triangle v minus the balls of radius r[node] (> 0 for centres) around its
 * corners: the box of the cut points (clipped_points), grown a little for the rounding of
 * the cut points. */
void hbli_clipped_triangle_box(const double *xyz, const int32_t v[3], const double *r,
                               double *lo, double *hi)
{
    double pts[6][3];
    int np = clipped_points(xyz, v, r, pts);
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

/* ---- frames: angular boxes around the star centres -----------------------------------
 *
 * Around a centre c the long slivers of its fan, and the slivers beyond them that point
 * at c (the rest of a split fan face, the other fan of a cone), have axis-aligned boxes
 * that each overlap a fixed fraction of the others: m radial slivers give m^2 / const
 * candidate pairs, however the slivers are cut into pieces. Seen from an axis through c
 * they are thin: each spans a tiny angle about it. So every centre has a frame, the
 * linear map p -> (u, w, z) = ((p - c).e1, (p - c).e2, (p - c).a) with a the mean normal
 * of its fan, and a triangle's box in that frame is the box of the arc of directions
 * (cos, sin of atan2(w, u)) over the hull of its clipped points, times the range of z. A
 * linear map sends the hull to the hull of the images, so the box holds the image of every
 * point of the (clipped) triangle: two triangles that meet have overlapping boxes in every
 * frame, whatever a, e1, e2 are (rounding is covered by slack). The angles are those of
 * the vertices when they lie within an angle < pi (the hull then misses the axis); the
 * whole circle otherwise, or when a point is too near the axis for its angle to be
 * accurate.
 *
 * Groups. Every triangle belongs to one group: a triangle with a centre corner to the
 * frame of its first one (its star), another to the frame of the nearest centre within
 * FRAME_REACH times its fan's extent, else to the main group (Cartesian clipped boxes).
 * Every pair of triangles to test (Q_I-Q_I, Q_I-Q_s) is enumerated once, in the frame
 * of the later of their two groups (the main group first): within a group by the trees
 * of its members, across groups by the members of earlier groups that come near the
 * group (their Cartesian boxes meet its bounding box) queried in its frame. Pairs of two
 * triangles at one Q_I centre are left to the wedges (above), as before. */

#define FRAME_REACH 3.0 /* a triangle joins a centre's group within this many times the
                           centre's fan extent (farther, its angle about the axis is
                           small anyway and the main group serves) */

typedef struct frame {
    double c[3], a[3], e1[3], e2[3]; /* origin and map (see above) */
    double reach2;                   /* squared radius of the group's catchment */
    double blo[3], bhi[3];           /* Cartesian box of the group's triangles */
    int32_t node;
} frame;

typedef struct cand_ctx {
    cand_set *cs;
    const tri_side *I, *W;
    int64_t ni;            /* unified triangle ids: inner t, wall ni + t */
    const int32_t *map;    /* tree item -> unified id */
    int64_t u;             /* the query triangle */
} cand_ctx;

static const tri_side *tri_side_of(const cand_ctx *c, int64_t u, int64_t *t)
{
    if (u < c->ni) {
        *t = u;
        return c->I;
    }
    *t = u - c->ni;
    return c->W;
}

/* Triangles u1, u2 (unified ids) overlap (the exact predicate): then their quads are a
 * pair. Deciding here keeps the pair list short; a quad pair is listed once per
 * overlapping triangle pair, made unique at the end. */
static void cand_test(cand_ctx *c, int64_t u1, int64_t u2)
{
    int64_t ta, tb;
    const tri_side *A = tri_side_of(c, u1, &ta), *B = tri_side_of(c, u2, &tb);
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
    cand_test(c, c->map[i], c->map[j]);
    return c->cs->failed;
}

static int cand_query(void *user, int32_t j)
{
    cand_ctx *c = user;
    cand_test(c, c->u, c->map[j]);
    return c->cs->failed;
}

static void unified_corners(const tri_side *I, const tri_side *W, int64_t ni, int64_t u,
                            int32_t v[3])
{
    if (u < ni) tri_corners(I, u, v);
    else tri_corners(W, u - ni, v);
}

/* Extend the box [lo, hi] (2D) by the points of the unit circle at angles t in [a, b]
 * (b - a < 2 pi): the ends and every quarter point (axis extreme) in between. */
static void arc_range_box(double a, double b, double lo[2], double hi[2])
{
    double e[2][2] = {{cos(a), sin(a)}, {cos(b), sin(b)}};
    for (int i = 0; i < 2; i++)
        for (int k = 0; k < 2; k++) {
            lo[k] = e[i][k] < lo[k] ? e[i][k] : lo[k];
            hi[k] = e[i][k] > hi[k] ? e[i][k] : hi[k];
        }
    for (int q = 0; q < 4; q++) { /* angle q pi / 2: (1, 0), (0, 1), (-1, 0), (0, -1) */
        double t = q * HBL_PI / 2, n = ceil((a - t) / (2 * HBL_PI));
        if (t + 2 * HBL_PI * n > b) continue;
        int k = q % 2;
        double x = q < 2 ? 1 : -1;
        lo[k] = x < lo[k] ? x : lo[k];
        hi[k] = x > hi[k] ? x : hi[k];
    }
}

/* Box in frame F of the hull of the points pts[0..np) (see above): the box of the arc of
 * directions about the axis (cos, sin of the angle) and the range of z. */
static int frame_box(const frame *F, double pts[6][3], int np, double lo[3], double hi[3])
{
    double th[6] = {0}, m = 0, rmin = INFINITY;
    lo[2] = INFINITY;
    hi[2] = -INFINITY;
    for (int c = 0; c < 3; c++) m = fabs(F->c[c]) > m ? fabs(F->c[c]) : m;
    for (int i = 0; i < np; i++) {
        double d[3], z = 0, u = 0, w = 0;
        for (int c = 0; c < 3; c++) {
            m = fabs(pts[i][c]) > m ? fabs(pts[i][c]) : m;
            d[c] = pts[i][c] - F->c[c];
            z += d[c] * F->a[c];
            u += d[c] * F->e1[c];
            w += d[c] * F->e2[c];
        }
        th[i] = atan2(w, u);
        double rho = sqrt(u * u + w * w);
        rmin = rho < rmin ? rho : rmin;
        lo[2] = z < lo[2] ? z : lo[2];
        hi[2] = z > hi[2] ? z : hi[2];
    }
    /* delta: a bound far above the rounding of the cut points and of the map, relative to
     * the largest coordinate m (the map's rows have length ~1) */
    double delta = 1e-13 * (m > 0 ? m : 1);
    lo[2] -= delta;
    hi[2] += delta;
    lo[0] = lo[1] = -1.5;
    hi[0] = hi[1] = 1.5;
    if (!(rmin >= 1e4 * delta)) return 1; /* too near the axis: every angle */
    double dmin = 0, dmax = 0;
    for (int i = 1; i < np; i++) {
        double dt = th[i] - th[0];
        if (dt > HBL_PI) dt -= 2 * HBL_PI;
        if (dt < -HBL_PI) dt += 2 * HBL_PI;
        dmin = dt < dmin ? dt : dmin;
        dmax = dt > dmax ? dt : dmax;
    }
    /* an angle of at least pi (less a margin) may wrap around the axis: every angle */
    if (dmax - dmin >= 3.0) return 1;
    double slack = 2 * delta / rmin + 1e-12;
    lo[0] = lo[1] = INFINITY;
    hi[0] = hi[1] = -INFINITY;
    arc_range_box(th[0] + dmin - slack, th[0] + dmax + slack, lo, hi);
    for (int k = 0; k < 2; k++) {
        lo[k] -= 1e-12;
        hi[k] += 1e-12;
    }
    return 0;
}

/* Box of unified triangle u in frame k (-1: the Cartesian clipped box). Returns 1 when
 * the box has every angle (then the Cartesian box serves better). */
static int tri_frame_box(const frame *fr, int32_t k, const tri_side *I, const tri_side *W,
                         int64_t ni, int64_t u, const double *r, double lo[3], double hi[3])
{
    int32_t v[3];
    unified_corners(I, W, ni, u, v);
    if (k < 0) {
        hbli_clipped_triangle_box(I->xyz, v, r, lo, hi);
        return 0;
    }
    double pts[6][3];
    int np = clipped_points(I->xyz, v, r, pts);
    return frame_box(&fr[k], pts, np, lo, hi);
}

/* Frame of centre node cv from the triangles around it (unified ids at[0..n)). */
static void frame_init(frame *F, const double *xyz, int32_t cv, const tri_side *I,
                       const tri_side *W, int64_t ni, const int32_t *at, int64_t n)
{
    memset(F, 0, sizeof *F);
    F->node = cv;
    const double *c = xyz + 3 * (int64_t)cv;
    for (int k = 0; k < 3; k++) F->c[k] = c[k];
    double ext2 = 0;
    for (int64_t i = 0; i < n; i++) {
        int32_t v[3];
        unified_corners(I, W, ni, at[i], v);
        const double *p0 = xyz + 3 * (int64_t)v[0], *p1 = xyz + 3 * (int64_t)v[1],
                     *p2 = xyz + 3 * (int64_t)v[2];
        double e[3], f[3];
        for (int k = 0; k < 3; k++) {
            e[k] = p1[k] - p0[k];
            f[k] = p2[k] - p0[k];
        }
        F->a[0] += e[1] * f[2] - e[2] * f[1];
        F->a[1] += e[2] * f[0] - e[0] * f[2];
        F->a[2] += e[0] * f[1] - e[1] * f[0];
        for (int j = 0; j < 3; j++) {
            const double *p = xyz + 3 * (int64_t)v[j];
            double d2 = 0;
            for (int k = 0; k < 3; k++) d2 += (p[k] - c[k]) * (p[k] - c[k]);
            ext2 = d2 > ext2 ? d2 : ext2;
        }
    }
    double na = sqrt(F->a[0] * F->a[0] + F->a[1] * F->a[1] + F->a[2] * F->a[2]);
    if (!(na > 0) || !isfinite(na)) { /* any axis is correct, this one maybe slower */
        F->a[0] = F->a[1] = 0;
        F->a[2] = na = 1;
    }
    for (int k = 0; k < 3; k++) F->a[k] /= na;
    /* e1: a x (the coordinate axis least along a), normalised; e2 = a x e1 */
    int m = 0;
    for (int k = 1; k < 3; k++) m = fabs(F->a[k]) < fabs(F->a[m]) ? k : m;
    double x[3] = {0, 0, 0};
    x[m] = 1;
    F->e1[0] = F->a[1] * x[2] - F->a[2] * x[1];
    F->e1[1] = F->a[2] * x[0] - F->a[0] * x[2];
    F->e1[2] = F->a[0] * x[1] - F->a[1] * x[0];
    double n1 = sqrt(F->e1[0] * F->e1[0] + F->e1[1] * F->e1[1] + F->e1[2] * F->e1[2]);
    for (int k = 0; k < 3; k++) F->e1[k] /= n1;
    F->e2[0] = F->a[1] * F->e1[2] - F->a[2] * F->e1[1];
    F->e2[1] = F->a[2] * F->e1[0] - F->a[0] * F->e1[2];
    F->e2[2] = F->a[0] * F->e1[1] - F->a[1] * F->e1[0];
    F->reach2 = FRAME_REACH * FRAME_REACH * ext2;
    for (int k = 0; k < 3; k++) {
        F->blo[k] = INFINITY;
        F->bhi[k] = -INFINITY;
    }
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

/* Clip radius r[v] of every centre (0 elsewhere): half its distance to the nearest
 * triangle it is not a corner of (Q_I and Q_s for a Q_I centre, Q_I for a wall one,
 * whose wall triangles are tested against inner ones only). */
static hbl_status clip_radii(const hbl_layer *l, const tri_side *I, const tri_side *W,
                             const int32_t *cnt, double *r, hbl_diag *d)
{
    int64_t ni = 2 * l->n_inner, nw = 2 * l->n_wall, nn = l->n_nodes;
    hbli_bvh ti_full, tw_full;
    memset(&ti_full, 0, sizeof ti_full);
    memset(&tw_full, 0, sizeof tw_full);
    double *lo = hbli_malloc((size_t)(ni > nw ? ni : nw) * 3 + 3, sizeof(double));
    double *hi = hbli_malloc((size_t)(ni > nw ? ni : nw) * 3 + 3, sizeof(double));
    hbl_status st = HBL_OK;
    if (!lo || !hi) st = hbli_nomem(d, "overlap boxes");
    for (int side = 0; st == HBL_OK && side < 2; side++) {
        const tri_side *S = side ? W : I;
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
        near_ctx nc = {I, (int32_t)v};
        if (ni > 0) best = hbli_bvh_nearest(&ti_full, p, best, near_tri, &nc, &hit);
        if (inner && nw > 0) {
            near_ctx nw_c = {W, -1};
            double b2 = hbli_bvh_nearest(&tw_full, p, best, near_tri, &nw_c, &hit);
            best = b2 < best ? b2 : best;
        }
        if (isfinite(best) && best > 0) r[v] = 0.5 * sqrt(best) * (1 - 1e-9);
    }
    hbli_bvh_free(&ti_full);
    hbli_bvh_free(&tw_full);
    return st;
}

/* Wedge pairs of the triangles at the Q_I centre cv (see the star rules). */
static hbl_status star_wedges(cand_ctx *c, int32_t cv, int32_t *buf, hbl_diag *d)
{
    const tri_side *I = c->I;
    const double *pc = I->xyz + 3 * (int64_t)cv;
    int64_t m = 0;
    for (int64_t t = 0; t < 2 * I->nq; t++) {
        int32_t v[3];
        tri_corners(I, t, v);
        if (v[0] == cv || v[1] == cv || v[2] == cv) buf[m++] = (int32_t)t;
    }
    double *lo = hbli_malloc((size_t)(m > 0 ? m : 1) * 3, sizeof(double));
    double *hi = hbli_malloc((size_t)(m > 0 ? m : 1) * 3, sizeof(double));
    if (!lo || !hi) {
        free(lo);
        free(hi);
        return hbli_nomem(d, "overlap arcs");
    }
    for (int64_t i = 0; i < m; i++) {
        int32_t v[3];
        tri_corners(I, buf[i], v);
        int j = v[0] == cv ? 0 : v[1] == cv ? 1 : 2;
        arc_box(pc, I->xyz + 3 * (int64_t)v[(j + 1) % 3], I->xyz + 3 * (int64_t)v[(j + 2) % 3],
                lo + 3 * i, hi + 3 * i);
    }
    hbli_bvh ta;
    hbl_status st = m > 0 ? hbli_bvh_build(&ta, (int32_t)m, lo, hi, d) : HBL_OK;
    free(lo);
    free(hi);
    if (st == HBL_OK && m > 0) {
        c->map = buf; /* inner triangle ids are their unified ids */
        hbli_bvh_self_pairs(&ta, cand_self, c);
        hbli_bvh_free(&ta);
    }
    return st;
}

/* The members of one list of a group in its frame k: the angular tree over those whose
 * box there is not the whole circle (ids a[]), the Cartesian trees over the others (ids
 * f[]) and over all (ids all[]). A triangle with every angle about the axis (it passes
 * near it) is paired by Cartesian boxes instead, with every member: both are necessary
 * conditions, each pair is still enumerated. */
typedef struct mset {
    const int32_t *all;
    int32_t *a, *f;
    int64_t n, na, nf;
    hbli_bvh ta, tf, tall;
} mset;

static void mset_free(mset *M)
{
    free(M->a);
    free(M->f);
    hbli_bvh_free(&M->ta);
    hbli_bvh_free(&M->tf);
    hbli_bvh_free(&M->tall);
    memset(M, 0, sizeof *M);
}

static hbl_status mset_build(const cand_ctx *c, const frame *fr, int32_t k, const double *r,
                             const int32_t *ids, int64_t n, mset *M, hbl_diag *d)
{
    memset(M, 0, sizeof *M);
    M->all = ids;
    M->n = n;
    if (n == 0) return HBL_OK;
    size_t nz = (size_t)n;
    double *alo = hbli_malloc(nz * 3, sizeof(double)), *ahi = hbli_malloc(nz * 3, sizeof(double));
    double *clo = hbli_malloc(nz * 3, sizeof(double)), *chi = hbli_malloc(nz * 3, sizeof(double));
    double *flo = hbli_malloc(nz * 3, sizeof(double)), *fhi = hbli_malloc(nz * 3, sizeof(double));
    M->a = hbli_malloc(nz, sizeof(int32_t));
    M->f = hbli_malloc(nz, sizeof(int32_t));
    hbl_status st = HBL_OK;
    if (!alo || !ahi || !clo || !chi || !flo || !fhi || !M->a || !M->f)
        st = hbli_nomem(d, "overlap boxes");
    for (int64_t i = 0; st == HBL_OK && i < n; i++) {
        double lo[3], hi[3];
        tri_frame_box(fr, -1, c->I, c->W, c->ni, ids[i], r, clo + 3 * i, chi + 3 * i);
        if (tri_frame_box(fr, k, c->I, c->W, c->ni, ids[i], r, lo, hi)) {
            memcpy(flo + 3 * M->nf, clo + 3 * i, 3 * sizeof(double));
            memcpy(fhi + 3 * M->nf, chi + 3 * i, 3 * sizeof(double));
            M->f[M->nf++] = ids[i];
        } else {
            memcpy(alo + 3 * M->na, lo, 3 * sizeof(double));
            memcpy(ahi + 3 * M->na, hi, 3 * sizeof(double));
            M->a[M->na++] = ids[i];
        }
    }
    if (st == HBL_OK && M->na) st = hbli_bvh_build(&M->ta, (int32_t)M->na, alo, ahi, d);
    if (st == HBL_OK && M->nf) st = hbli_bvh_build(&M->tf, (int32_t)M->nf, flo, fhi, d);
    /* (any query may have every angle and need the Cartesian boxes of all) */
    if (st == HBL_OK && k >= 0) st = hbli_bvh_build(&M->tall, (int32_t)n, clo, chi, d);
    free(alo);
    free(ahi);
    free(clo);
    free(chi);
    free(flo);
    free(fhi);
    return st;
}

static void tree_query(cand_ctx *c, const hbli_bvh *t, const int32_t *map, int64_t u,
                       const double *lo, const double *hi)
{
    if (t->n_items == 0 || c->cs->failed) return;
    c->map = map;
    c->u = u;
    hbli_bvh_query_box(t, lo, hi, cand_query, c);
}

/* Every member of M that may meet unified triangle u, tested. */
static void mset_query(cand_ctx *c, const frame *fr, int32_t k, const double *r,
                       const mset *M, int64_t u)
{
    if (M->n == 0) return;
    double lo[3], hi[3], clo[3], chi[3];
    int full = tri_frame_box(fr, k, c->I, c->W, c->ni, u, r, lo, hi);
    if (full || M->nf) tri_frame_box(fr, -1, c->I, c->W, c->ni, u, r, clo, chi);
    if (full) { /* (k >= 0: the main frame's boxes are Cartesian, never full) */
        tree_query(c, &M->tall, M->all, u, clo, chi);
        return;
    }
    tree_query(c, &M->ta, M->a, u, lo, hi);
    if (M->nf) tree_query(c, &M->tf, M->f, u, clo, chi);
}

/* Every pair within M, tested. */
static void mset_self(cand_ctx *c, const double *r, const mset *M)
{
    if (M->na) {
        c->map = M->a;
        hbli_bvh_self_pairs(&M->ta, cand_self, c);
    }
    for (int64_t i = 0; i < M->nf && !c->cs->failed; i++) {
        double lo[3], hi[3];
        tri_frame_box(NULL, -1, c->I, c->W, c->ni, M->f[i], r, lo, hi);
        tree_query(c, &M->tall, M->all, M->f[i], lo, hi);
    }
}

/* Every pair enumerated in frame k (-1: main): members of group k in three lists (gi
 * inner off the centre, gs inner at it, gw wall), and the members of earlier groups near
 * it, near[0..n_near). */
static hbl_status frame_pairs(cand_ctx *c, const frame *fr, int32_t k, const double *r,
                              const int32_t *gi, int64_t n_gi, const int32_t *gs, int64_t n_gs,
                              const int32_t *gw, int64_t n_gw, const int32_t *near,
                              int64_t n_near, hbl_diag *d)
{
    mset mi, ms, mw;
    memset(&ms, 0, sizeof ms);
    memset(&mw, 0, sizeof mw);
    hbl_status st = mset_build(c, fr, k, r, gi, n_gi, &mi, d);
    if (st == HBL_OK) st = mset_build(c, fr, k, r, gs, n_gs, &ms, d);
    if (st == HBL_OK) st = mset_build(c, fr, k, r, gw, n_gw, &mw, d);
    if (st == HBL_OK) {
        mset_self(c, r, &mi);
        for (int64_t i = 0; i < n_gs; i++) mset_query(c, fr, k, r, &mi, gs[i]);
        for (int64_t i = 0; i < n_gi; i++) mset_query(c, fr, k, r, &mw, gi[i]);
        for (int64_t i = 0; i < n_gs; i++) mset_query(c, fr, k, r, &mw, gs[i]);
        for (int64_t i = 0; i < n_near; i++) {
            int64_t u = near[i];
            mset_query(c, fr, k, r, &mi, u);
            mset_query(c, fr, k, r, &ms, u);
            if (u < c->ni) mset_query(c, fr, k, r, &mw, u);
        }
    }
    mset_free(&mi);
    mset_free(&ms);
    mset_free(&mw);
    return st;
}

typedef struct near_list {
    const frame *fr;
    const int32_t *group;
    int64_t u;
    int32_t **v;     /* per frame: earlier-group triangles near it */
    int64_t *n, *cap;
    int failed;
} near_list;

static int near_visit(void *user, int32_t k)
{
    near_list *L = user;
    if (k <= L->group[L->u]) return 0; /* enumerated in its own group's frame or later */
    if (hbli_grow((void **)&L->v[k], &L->cap[k], L->n[k] + 1, sizeof(int32_t))) {
        L->failed = 1;
        return 1;
    }
    L->v[k][L->n[k]++] = (int32_t)L->u;
    return 0;
}

typedef struct catch_ctx {
    const frame *fr;
    double p[3];
    int32_t best;
    double best_d2;
} catch_ctx;

static int catch_visit(void *user, int32_t k)
{
    catch_ctx *c = user;
    double d2 = 0;
    for (int j = 0; j < 3; j++) d2 += (c->p[j] - c->fr[k].c[j]) * (c->p[j] - c->fr[k].c[j]);
    if (d2 < c->fr[k].reach2 && (c->best < 0 || d2 < c->best_d2 || (d2 == c->best_d2 && k < c->best))) {
        c->best = k;
        c->best_d2 = d2;
    }
    return 0;
}

/* Groups of the triangles that have no centre corner: the nearest catchment (see the
 * frames), by their centroid; the Cartesian box of every group's members. */
static hbl_status assign_groups(frame *fr, int32_t nf, const tri_side *I, const tri_side *W,
                                int64_t ni, int64_t nt, int32_t *group, hbl_diag *d)
{
    hbl_status st = HBL_OK;
    hbli_bvh ct;
    memset(&ct, 0, sizeof ct);
    if (nf > 0) {
        double *lo = hbli_malloc((size_t)nf * 3, sizeof(double));
        double *hi = hbli_malloc((size_t)nf * 3, sizeof(double));
        if (!lo || !hi) st = hbli_nomem(d, "overlap frames");
        for (int32_t k = 0; st == HBL_OK && k < nf; k++)
            for (int j = 0; j < 3; j++) {
                double e = sqrt(fr[k].reach2);
                lo[3 * k + j] = fr[k].c[j] - e;
                hi[3 * k + j] = fr[k].c[j] + e;
            }
        if (st == HBL_OK) st = hbli_bvh_build(&ct, nf, lo, hi, d);
        free(lo);
        free(hi);
    }
    for (int64_t u = 0; st == HBL_OK && u < nt; u++) {
        int32_t v[3];
        unified_corners(I, W, ni, u, v);
        double lo[3], hi[3];
        corners_box(I->xyz, v, 3, lo, hi);
        if (group[u] < 0 && nf > 0) {
            catch_ctx c = {fr, {0, 0, 0}, -1, 0};
            for (int j = 0; j < 3; j++)
                for (int k = 0; k < 3; k++) c.p[j] += I->xyz[3 * (int64_t)v[k] + j] / 3;
            hbli_bvh_query_box(&ct, c.p, c.p, catch_visit, &c);
            group[u] = c.best;
        }
        if (group[u] >= 0)
            for (int j = 0; j < 3; j++) {
                frame *F = &fr[group[u]];
                F->blo[j] = lo[j] < F->blo[j] ? lo[j] : F->blo[j];
                F->bhi[j] = hi[j] > F->bhi[j] ? hi[j] : F->bhi[j];
            }
    }
    hbli_bvh_free(&ct);
    return st;
}

/* Per frame, the triangles of earlier groups whose box meets the group's box. */
static hbl_status near_lists(const frame *fr, int32_t nf, const tri_side *I, const tri_side *W,
                             int64_t ni, int64_t nt, const int32_t *group, int32_t **v,
                             int64_t *n, int64_t *cap, hbl_diag *d)
{
    if (nf == 0) return HBL_OK;
    double *lo = hbli_malloc((size_t)nf * 3, sizeof(double));
    double *hi = hbli_malloc((size_t)nf * 3, sizeof(double));
    hbl_status st = HBL_OK;
    if (!lo || !hi) st = hbli_nomem(d, "overlap frames");
    for (int32_t k = 0; st == HBL_OK && k < nf; k++)
        for (int j = 0; j < 3; j++) {
            /* an empty group: a box that meets nothing */
            int empty = !(fr[k].blo[j] <= fr[k].bhi[j]);
            lo[3 * k + j] = empty ? 1 : fr[k].blo[j];
            hi[3 * k + j] = empty ? 0 : fr[k].bhi[j];
        }
    hbli_bvh bt;
    memset(&bt, 0, sizeof bt);
    if (st == HBL_OK) st = hbli_bvh_build(&bt, nf, lo, hi, d);
    free(lo);
    free(hi);
    near_list L = {fr, group, 0, v, n, cap, 0};
    for (int64_t u = 0; st == HBL_OK && u < nt && !L.failed; u++) {
        int32_t c[3];
        double a[3], b[3];
        unified_corners(I, W, ni, u, c);
        corners_box(I->xyz, c, 3, a, b);
        L.u = u;
        hbli_bvh_query_box(&bt, a, b, near_visit, &L);
    }
    if (st == HBL_OK && L.failed) st = hbli_nomem(d, "overlap frames");
    hbli_bvh_free(&bt);
    return st;
}

/* Stable counting sort of 0..n-1 by key[] in [0, nk): ord[], group j at off[j]..off[j+1]. */
static void key_sort(int64_t n, const int32_t *key, int64_t nk, int32_t *ord, int64_t *off)
{
    for (int64_t j = 0; j <= nk; j++) off[j] = 0;
    for (int64_t u = 0; u < n; u++) off[key[u] + 1]++;
    for (int64_t j = 0; j < nk; j++) off[j + 1] += off[j];
    for (int64_t u = 0; u < n; u++) ord[off[key[u]]++] = (int32_t)u;
    for (int64_t j = nk; j > 0; j--) off[j] = off[j - 1];
    off[0] = 0;
}

/* Candidate quad pairs of the overlap test (see the star rules and the frames). */
static hbl_status overlap_candidates(const hbl_layer *l, cand_set *cs, hbl_diag *d)
{
    tri_side I = {l->xyz, l->inner_vtx, l->n_inner, l->n_wall};
    tri_side W = {l->xyz, l->wall_vtx, l->n_wall, 0};
    int64_t ni = 2 * l->n_inner, nw = 2 * l->n_wall, nt = ni + nw, nn = l->n_nodes;
    size_t ntz = (size_t)(nt > 0 ? nt : 1);
    hbl_status st = HBL_OK;
    int32_t *cnt = hbli_malloc((size_t)nn, sizeof(int32_t));
    double *r = hbli_malloc((size_t)nn, sizeof(double)); /* clip radius, 0: not a centre */
    int32_t *fidx = hbli_malloc((size_t)nn, sizeof(int32_t)); /* node -> frame */
    int32_t *group = hbli_malloc(ntz, sizeof(int32_t));
    int32_t *ord = hbli_malloc(ntz, sizeof(int32_t));
    int32_t *key = hbli_malloc(ntz, sizeof(int32_t));
    frame *fr = NULL;
    int64_t *off = NULL, *nnear = NULL, *cap = NULL;
    int32_t **near = NULL, nf = 0;
    if (!cnt || !r || !fidx || !group || !ord || !key) {
        st = hbli_nomem(d, "overlap candidates");
        goto done;
    }
    for (int64_t v = 0; v < nn; v++) {
        cnt[v] = 0;
        r[v] = 0;
        fidx[v] = -1;
    }
    /* (a node is in up to 2 triangles per incident quad: count quads, compare with half) */
    for (int64_t k = 0; k < 4 * l->n_inner; k++) cnt[l->inner_vtx[k]]++;
    for (int64_t k = 0; k < 4 * l->n_wall; k++) cnt[l->wall_vtx[k]]++;
    st = clip_radii(l, &I, &W, cnt, r, d);
    if (st != HBL_OK) goto done;
    for (int64_t v = 0; v < nn; v++)
        if (r[v] > 0) fidx[v] = nf++;
    size_t nfz = (size_t)(nf > 0 ? nf : 1);
    fr = hbli_malloc(nfz, sizeof(frame));
    off = hbli_malloc(3 * ((size_t)nf + 1) + 1, sizeof(int64_t));
    nnear = hbli_calloc(nfz, sizeof(int64_t));
    cap = hbli_calloc(nfz, sizeof(int64_t));
    near = hbli_calloc(nfz, sizeof(int32_t *));
    if (!fr || !off || !nnear || !cap || !near) {
        st = hbli_nomem(d, "overlap candidates");
        goto done;
    }
    /* a triangle at a centre joins the group of its first one; each frame is set from
     * those triangles */
    for (int64_t u = 0; u < nt; u++) {
        int32_t v[3];
        unified_corners(&I, &W, ni, u, v);
        group[u] = -1;
        for (int k = 0; k < 3 && group[u] < 0; k++) group[u] = fidx[v[k]];
        key[u] = group[u] + 1;
    }
    key_sort(nt, key, (int64_t)nf + 1, ord, off);
    for (int64_t v = 0; v < nn; v++)
        if (fidx[v] >= 0) {
            int32_t k = fidx[v];
            frame_init(&fr[k], l->xyz, (int32_t)v, &I, &W, ni, ord + off[k + 1],
                       off[k + 2] - off[k + 1]);
        }
    st = assign_groups(fr, nf, &I, &W, ni, nt, group, d);
    if (st != HBL_OK) goto done;
    /* members by group and kind: key 3 (g + 1) + 0 inner off the group's centre, 1
     * inner at it, 2 wall */
    for (int64_t u = 0; u < nt; u++) {
        int kind = 2;
        if (u < ni) {
            int32_t v[3];
            unified_corners(&I, &W, ni, u, v);
            int32_t cv = group[u] >= 0 ? fr[group[u]].node : -1;
            kind = v[0] == cv || v[1] == cv || v[2] == cv;
        }
        key[u] = 3 * (group[u] + 1) + kind;
    }
    key_sort(nt, key, 3 * ((int64_t)nf + 1), ord, off);
    st = near_lists(fr, nf, &I, &W, ni, nt, group, near, nnear, cap, d);
    cand_ctx c = {cs, &I, &W, ni, NULL, 0};
    for (int32_t g = -1; st == HBL_OK && g < nf && !cs->failed; g++) {
        const int64_t *o = off + 3 * (g + 1);
        st = frame_pairs(&c, fr, g, r, ord + o[0], o[1] - o[0], ord + o[1], o[2] - o[1],
                         ord + o[2], o[3] - o[2], g >= 0 ? near[g] : NULL,
                         g >= 0 ? nnear[g] : 0, d);
    }
    /* pairs of two triangles at one Q_I centre: through the wedges */
    for (int32_t k = 0; st == HBL_OK && k < nf && !cs->failed; k++)
        if (fr[k].node >= l->nv + l->ne + l->nf) st = star_wedges(&c, fr[k].node, key, d);
    if (st == HBL_OK && cs->failed) st = hbli_nomem(d, "overlap pairs");
done:
    free(cnt);
    free(r);
    free(fidx);
    free(group);
    free(ord);
    free(key);
    free(fr);
    free(off);
    for (int32_t k = 0; near && k < nf; k++) free(near[k]);
    free(near);
    free(nnear);
    free(cap);
    return st;
}

hbl_status hbl_layer_overlaps(const hbl_layer *l, int64_t *n, int32_t **pairs, hbl_diag *d)
{
    return hbl_layer_overlaps_parallel(l, NULL, n, pairs, d);
}

hbl_status hbl_layer_overlaps_parallel(const hbl_layer *l, const hbl_parallel *par, int64_t *n,
                                       int32_t **pairs, hbl_diag *d)
{
    *n = 0;
    *pairs = NULL;
    hbl_status st = check_layer(l, "hbl_layer_overlaps", d);
    if (st != HBL_OK) return st;
    /* without star centres the plain quad boxes are faster (half the items) */
    if (!has_star(l)) return overlaps_by_boxes(l, par, n, pairs, d);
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

/* ---- wall pieces for the rays -----------------------------------------------------------
 *
 * A ray along +x meets the boxes of every long wall sliver whose y and z ranges hold its
 * start, so through a fan of m slivers each ray tests O(m) of them and the nodes O(m^2).
 * The ray tree is therefore over pieces: a wall triangle much longer than wide is cut
 * into up to PIECES_MAX strips across its longest extent (from the corner opposite its
 * shortest edge, at equal fractions along the two edges from it), whose union is the
 * triangle, each with the box of its four corners grown for their rounding. A ray that
 * meets the closed triangle meets a piece, so testing the triangles of the pieces whose
 * boxes it meets (each once per ray) counts the same crossings. */

#define PIECES_MAX 16

typedef struct piece_set {
    int32_t *tri;     /* [n] wall triangle (2 q + i) of each piece, or -1 - q: quad q */
    int64_t n;
    hbli_bvh tree;
} piece_set;

/* Strips of wall triangle t: their boxes into lo, hi (room for PIECES_MAX; NULL: only
 * counted); their count. */
static int tri_pieces(const hbl_layer *l, int64_t t, double *lo, double *hi)
{
    const int32_t *q = l->wall_vtx + 4 * (t / 2);
    const double *x[3];
    for (int k = 0; k < 3; k++) x[k] = l->xyz + 3 * (int64_t)q[quad_split[t % 2][k]];
    double len[3]; /* len[k]: the edge opposite corner k */
    for (int k = 0; k < 3; k++) {
        double d2 = 0;
        for (int c = 0; c < 3; c++) {
            double e = x[(k + 1) % 3][c] - x[(k + 2) % 3][c];
            d2 += e * e;
        }
        len[k] = sqrt(d2);
    }
    int a = 0;
    for (int k = 1; k < 3; k++) a = len[k] < len[a] ? k : a;
    double lmax = len[0] > len[1] ? len[0] : len[1];
    lmax = len[2] > lmax ? len[2] : lmax;
    double ratio = len[a] > 0 ? lmax / len[a] : PIECES_MAX * 4.0;
    int n = ratio > 4.0 * PIECES_MAX ? PIECES_MAX : (int)ceil(ratio / 4);
    n = n < 1 ? 1 : n;
    if (!lo) return n;
    const double *A = x[a], *B = x[(a + 1) % 3], *C = x[(a + 2) % 3];
    double m = 0;
    for (int k = 0; k < 3; k++)
        for (int c = 0; c < 3; c++) m = fabs(x[k][c]) > m ? fabs(x[k][c]) : m;
    m *= 1e-12;
    for (int i = 0; i < n; i++) {
        double t0 = (double)i / n, t1 = (double)(i + 1) / n;
        if (i == n - 1) t1 = 1;
        for (int c = 0; c < 3; c++) {
            double p[4] = {A[c] + t0 * (B[c] - A[c]), A[c] + t0 * (C[c] - A[c]),
                           i == n - 1 ? B[c] : A[c] + t1 * (B[c] - A[c]),
                           i == n - 1 ? C[c] : A[c] + t1 * (C[c] - A[c])};
            double lo_c = p[0], hi_c = p[0];
            for (int k = 1; k < 4; k++) {
                lo_c = p[k] < lo_c ? p[k] : lo_c;
                hi_c = p[k] > hi_c ? p[k] : hi_c;
            }
            lo[3 * i + c] = lo_c - m;
            hi[3 * i + c] = hi_c + m;
        }
    }
    return n;
}

static void piece_set_free(piece_set *P)
{
    free(P->tri);
    hbli_bvh_free(&P->tree);
    memset(P, 0, sizeof *P);
}

/* Box of wall quad q (both its triangles), grown like the pieces'. */
static void quad_piece(const hbl_layer *l, int64_t q, double *lo, double *hi)
{
    corners_box(l->xyz, l->wall_vtx + 4 * q, 4, lo, hi);
    double m = 0;
    for (int c = 0; c < 3; c++) {
        m = fabs(lo[c]) > m ? fabs(lo[c]) : m;
        m = fabs(hi[c]) > m ? fabs(hi[c]) : m;
    }
    for (int c = 0; c < 3; c++) {
        lo[c] -= 1e-12 * m;
        hi[c] += 1e-12 * m;
    }
}

/* Pieces of every wall quad: the quad's box when neither triangle is cut (item -1 - q:
 * both triangles; half the items of a tree of triangles), else the strips of each
 * triangle (item 2 q + i). The quads in chunks through par: their piece counts, then
 * (after the offsets, in quad order) their pieces at those offsets. */
typedef struct piece_task {
    const hbl_layer *l;
    piece_set *P;
    int64_t *off; /* [n_wall + 1]: pieces before quad q (counts first) */
    double *box;  /* [6 pieces]: lo then hi of each (the tree takes it) */
} piece_task;

/* k boxes lo[3 j], hi[3 j] to box[6 j], box[6 j + 3]. */
static void interleave_boxes(int k, const double *lo, const double *hi, double *box)
{
    for (int j = 0; j < k; j++) {
        memcpy(box + 6 * j, lo + 3 * j, 3 * sizeof(double));
        memcpy(box + 6 * j + 3, hi + 3 * j, 3 * sizeof(double));
    }
}

static void piece_counts(void *user, int64_t i)
{
    piece_task *T = user;
    int64_t q1 = (i + 1) * QUERY_CHUNK < T->l->n_wall ? (i + 1) * QUERY_CHUNK : T->l->n_wall;
    for (int64_t q = i * QUERY_CHUNK; q < q1; q++) {
        int a = tri_pieces(T->l, 2 * q, NULL, NULL), b = tri_pieces(T->l, 2 * q + 1, NULL, NULL);
        T->off[q + 1] = a == 1 && b == 1 ? 1 : a + b;
    }
}

static void piece_fill(void *user, int64_t i)
{
    piece_task *T = user;
    const hbl_layer *l = T->l;
    int64_t q1 = (i + 1) * QUERY_CHUNK < l->n_wall ? (i + 1) * QUERY_CHUNK : l->n_wall;
    for (int64_t q = i * QUERY_CHUNK; q < q1; q++) {
        int64_t at = T->off[q];
        double lo[3 * PIECES_MAX], hi[3 * PIECES_MAX];
        if (T->off[q + 1] - at == 1) {
            quad_piece(l, q, lo, hi);
            interleave_boxes(1, lo, hi, T->box + 6 * at);
            T->P->tri[at] = (int32_t)(-1 - q);
            continue;
        }
        for (int i2 = 0; i2 < 2; i2++) {
            int k = tri_pieces(l, 2 * q + i2, lo, hi);
            interleave_boxes(k, lo, hi, T->box + 6 * at);
            for (int j = 0; j < k; j++) T->P->tri[at + j] = (int32_t)(2 * q + i2);
            at += k;
        }
    }
}

static hbl_status piece_set_build(const hbl_layer *l, const hbl_parallel *par, piece_set *P,
                                  hbl_diag *d)
{
    memset(P, 0, sizeof *P);
    int64_t nch = (l->n_wall + QUERY_CHUNK - 1) / QUERY_CHUNK;
    piece_task T = {l, P, hbli_malloc((size_t)l->n_wall + 1, sizeof(int64_t)), NULL};
    if (!T.off) return hbli_nomem(d, "wall pieces");
    T.off[0] = 0;
    hbli_parallel_for(par, nch, piece_counts, &T);
    for (int64_t q = 0; q < l->n_wall; q++) T.off[q + 1] += T.off[q];
    int64_t np = T.off[l->n_wall];
    if (np > INT32_MAX) {
        free(T.off);
        return hbli_nomem(d, "wall pieces");
    }
    size_t nz = (size_t)(np > 0 ? np : 1);
    T.box = hbli_malloc(nz * 6, sizeof(double));
    P->tri = hbli_malloc(nz, sizeof(int32_t));
    hbl_status st = HBL_OK;
    if (!T.box || !P->tri) st = hbli_nomem(d, "wall pieces");
    if (st == HBL_OK) {
        hbli_parallel_for(par, nch, piece_fill, &T);
        P->n = np;
    }
    free(T.off); /* (before the tree: it is not needed there) */
    if (st == HBL_OK && P->n > 0) st = hbli_bvh_build_morton_boxes(&P->tree, (int32_t)P->n, T.box, d);
    else free(T.box);
    return st;
}

typedef struct ray_ctx {
    const hbl_layer *l;
    const piece_set *P;
    int32_t *stamp;  /* [2 n_wall] the last ray that tested each triangle (+1) */
    int32_t ray;
    int axis, sign;  /* the ray goes along sign e_axis */
    double p[3];     /* its start, in the ray's frame (ray_frame) */
    int crossings;
    int on_wall;
} ray_ctx;

/* x in the frame where the ray's direction sign e_axis is +x: (sign x_axis, x_axis+1,
 * x_axis+2), a signed permutation, exact. The parity of the crossings, and being on the
 * wall, do not depend on the frame; the ray, tilted symbolically in it, still passes
 * through no edge or vertex. */
static void ray_frame(int axis, int sign, const double *x, double *y)
{
    y[0] = sign * x[axis];
    y[1] = x[(axis + 1) % 3];
    y[2] = x[(axis + 2) % 3];
}

/* Wall triangle t against the ray, once per ray. */
static void ray_tri(ray_ctx *c, int64_t t)
{
    if (c->stamp[t] == c->ray) return; /* tested already */
    c->stamp[t] = c->ray;
    const int32_t *q = c->l->wall_vtx + 4 * (t / 2);
    double x[3][3];
    for (int k = 0; k < 3; k++)
        ray_frame(c->axis, c->sign, c->l->xyz + 3 * (int64_t)q[quad_split[t % 2][k]], x[k]);
    hbli_ray_triangle(c->p, x[0], x[1], x[2], &c->crossings, &c->on_wall);
}

static int ray_piece(void *user, int32_t i)
{
    ray_ctx *c = user;
    int32_t t = c->P->tri[i];
    if (t < 0) { /* a whole quad */
        ray_tri(c, 2 * (int64_t)(-1 - t));
        if (!c->on_wall) ray_tri(c, 2 * (int64_t)(-1 - t) + 1);
    } else {
        ray_tri(c, t);
    }
    return c->on_wall; /* on the wall: no need to look further */
}

/* The pieces of the outside test: OUTSIDE_CHUNK nodes each, every piece with its own
 * stamps (ray ids 1, 2, ... within the piece), writing its nodes' flags. */
typedef struct outside_task {
    const hbl_layer *l;
    const piece_set *P;
    double blo[3], bhi[3]; /* the wall's box */
    int64_t first;         /* first node off the wall */
    const int32_t *list;   /* the nodes tested (ascending), NULL: every node from first */
    int64_t m;             /* their count */
    uint8_t *flag;         /* [m] 1: outside; 2: the piece ran out of memory */
} outside_task;

/* Node v outside (see hbl_layer_outside_nodes), its ray ray > 0 against stamps. */
static int node_outside(const outside_task *T, int32_t *stamp, int32_t ray, int64_t v)
{
    const double *p = T->l->xyz + 3 * v;
    ray_ctx c = {T->l, T->P, stamp, ray, 0, 1, {0, 0, 0}, 0, 0};
    int inbox = T->P->n > 0;
    double best = INFINITY;
    for (int k = 0; k < 3; k++) {
        if (!(p[k] >= T->blo[k] && p[k] <= T->bhi[k])) inbox = 0; /* outside the box */
        if (T->bhi[k] - p[k] < best) {
            best = T->bhi[k] - p[k];
            c.axis = k;
            c.sign = 1;
        }
        if (p[k] - T->blo[k] < best) {
            best = p[k] - T->blo[k];
            c.axis = k;
            c.sign = -1;
        }
    }
    if (inbox) {
        double lo[3], hi[3];
        for (int k = 0; k < 3; k++) lo[k] = hi[k] = p[k];
        if (c.sign > 0) hi[c.axis] = T->bhi[c.axis];
        else lo[c.axis] = T->blo[c.axis];
        ray_frame(c.axis, c.sign, p, c.p);
        hbli_bvh_query_box(&T->P->tree, lo, hi, ray_piece, &c);
    }
    return c.on_wall || c.crossings % 2 == 0;
}

static void outside_piece(void *user, int64_t i)
{
    outside_task *T = user;
    int64_t k0 = i * OUTSIDE_CHUNK, k1 = k0 + OUTSIDE_CHUNK;
    if (k1 > T->m) k1 = T->m;
    int32_t *stamp = hbli_calloc((size_t)(2 * T->l->n_wall > 0 ? 2 * T->l->n_wall : 1),
                                 sizeof(int32_t));
    if (!stamp) {
        T->flag[k0] = 2;
        return;
    }
    for (int64_t k = k0; k < k1; k++) {
        int64_t v = T->list ? T->list[k] : T->first + k;
        T->flag[k] = (uint8_t)node_outside(T, stamp, (int32_t)(k - k0 + 1), v);
    }
    free(stamp);
}

hbl_status hbl_layer_outside_nodes(const hbl_layer *l, int64_t *n, int32_t **nodes,
                                   hbl_diag *d)
{
    return hbl_layer_outside_nodes_parallel(l, NULL, n, nodes, d);
}

/* The outside flags of the m nodes list[] (NULL: every node off the wall), ascending. */
static hbl_status outside_nodes(const hbl_layer *l, const hbl_parallel *par,
                                const int32_t *list, int64_t m, int64_t *n, int32_t **nodes,
                                hbl_diag *d)
{
    int64_t first = (int64_t)l->nv + l->ne + l->nf;
    piece_set P;
    hbl_status st = piece_set_build(l, par, &P, d);
    outside_task T;
    memset(&T, 0, sizeof T);
    T.l = l;
    T.P = &P;
    T.first = first;
    T.list = list;
    T.m = m;
    T.flag = hbli_calloc((size_t)(m > 0 ? m : 1), 1);
    if (st == HBL_OK && !T.flag) st = hbli_nomem(d, "outside nodes");
    if (st != HBL_OK) {
        piece_set_free(&P);
        free(T.flag);
        return st;
    }
    /* the wall's box: each ray goes to its nearest face (short rays meet few pieces) */
    for (int k = 0; k < 3; k++) {
        T.blo[k] = INFINITY;
        T.bhi[k] = -INFINITY;
    }
    for (int64_t i = 0; i < 4 * l->n_wall; i++)
        for (int k = 0; k < 3; k++) {
            double x = l->xyz[3 * (int64_t)l->wall_vtx[i] + k];
            T.blo[k] = x < T.blo[k] ? x : T.blo[k];
            T.bhi[k] = x > T.bhi[k] ? x : T.bhi[k];
        }
    hbli_parallel_for(par, (m + OUTSIDE_CHUNK - 1) / OUTSIDE_CHUNK, outside_piece, &T);
    piece_set_free(&P);
    int64_t cnt = 0;
    int oom = 0;
    for (int64_t i = 0; i < m; i++) {
        cnt += T.flag[i] == 1;
        oom |= T.flag[i] == 2;
    }
    int32_t *out = cnt > 0 && !oom ? hbli_malloc((size_t)cnt, sizeof(int32_t)) : NULL;
    if (oom || (cnt > 0 && !out)) {
        free(T.flag);
        return hbli_nomem(d, "outside nodes");
    }
    cnt = 0;
    for (int64_t i = 0; i < m; i++)
        if (T.flag[i] == 1) out[cnt++] = list ? list[i] : (int32_t)(first + i);
    free(T.flag);
    *n = cnt;
    *nodes = out;
    return HBL_OK;
}

hbl_status hbl_layer_outside_nodes_parallel(const hbl_layer *l, const hbl_parallel *par,
                                            int64_t *n, int32_t **nodes, hbl_diag *d)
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
    return outside_nodes(l, par, NULL, l->n_nodes - first, n, nodes, d);
}

/* ---- contacts of what moved ---------------------------------------------------------------- */

/* The Q_I quads with a moved node in a tree; every Q_I quad (then every wall quad) queries
 * it with the box the full check gives it, so the pairs tested are the full check's pairs
 * that have a moved quad in them, each once (two moved quads from the lower id). */
typedef struct moved_task {
    const hbl_layer *l;
    const uint8_t *qm; /* [n_inner] 1: the quad has a moved node */
    const int32_t *cq; /* tree item -> Q_I quad */
    hbli_bvh tree;
    int64_t n_ichunks; /* the pieces over Q_I, before those over the wall */
    pair_ctx *out;     /* one per piece */
    uint8_t *failed;
} moved_task;

typedef struct moved_visit {
    const moved_task *T;
    pair_ctx *c;
    int64_t q;
    int wall; /* q is a wall quad */
} moved_visit;

static int moved_hit(void *user, int32_t item)
{
    moved_visit *m = user;
    const hbl_layer *l = m->T->l;
    int64_t j = m->T->cq[item], i = m->q;
    if (m->wall) {
        if (!quads_overlap(l->xyz, l->inner_vtx + 4 * j, l->wall_vtx + 4 * i)) return 0;
        return add_pair(m->c, i, l->n_wall + j);
    }
    if (i == j || (m->T->qm[i] && j < i)) return 0;
    int64_t a = i < j ? i : j, b = i < j ? j : i; /* (the full walk's order) */
    if (!quads_overlap(l->xyz, l->inner_vtx + 4 * a, l->inner_vtx + 4 * b)) return 0;
    return add_pair(m->c, l->n_wall + a, l->n_wall + b);
}

static void moved_piece(void *user, int64_t k)
{
    moved_task *T = user;
    const hbl_layer *l = T->l;
    moved_visit m = {T, &T->out[k], 0, k >= T->n_ichunks};
    m.c->l = l;
    int64_t n = m.wall ? l->n_wall : l->n_inner;
    int64_t q0 = (m.wall ? k - T->n_ichunks : k) * QUERY_CHUNK, q1 = q0 + QUERY_CHUNK;
    if (q1 > n) q1 = n;
    const int32_t *v = m.wall ? l->wall_vtx : l->inner_vtx;
    for (int64_t q = q0; q < q1; q++) {
        double lo[3], hi[3];
        corners_box(l->xyz, v + 4 * q, 4, lo, hi);
        m.q = q;
        if (hbli_bvh_query_box(&T->tree, lo, hi, moved_hit, &m)) {
            T->failed[k] = 1;
            return;
        }
    }
}

#define MOVED_SHARE_MAX 0.5 /* beyond this share of moved Q_I quads, the full check (mambo_M6:
                              * the untangler moves about a quarter of the nodes) */

/* a[na] and the entries of b[nb] with keep[k] (both sorted by pair_cmp on their first w
 * ints, w = 1 or 2, no entry in both) as one sorted list into *out (NULL when empty); -1
 * out of memory. */
static int merge_kept(const int32_t *a, int64_t na, const int32_t *b, int64_t nb,
                      const uint8_t *keep, int w, int32_t **out, int64_t *n)
{
    int64_t nk = 0;
    for (int64_t k = 0; k < nb; k++) nk += keep[k];
    *out = NULL;
    *n = na + nk;
    if (*n == 0) return 0;
    int32_t *v = hbli_malloc((size_t)*n * (size_t)w, sizeof(int32_t));
    if (!v) return -1;
    int64_t i = 0, j = 0, m = 0;
    for (;;) {
        while (j < nb && !keep[j]) j++;
        if (i == na && j == nb) break;
        int from_a = j == nb || (i < na && (a[w * i] < b[w * j] ||
                                            (a[w * i] == b[w * j] && w == 2 &&
                                             a[w * i + 1] < b[w * j + 1])));
        memcpy(v + w * m++, from_a ? a + w * i++ : b + w * j++, (size_t)w * sizeof(int32_t));
    }
    *out = v;
    return 0;
}

hbl_status hbli_layer_contacts_moved(const hbl_layer *l, const hbl_parallel *par,
                                     const uint8_t *moved, const hbli_contacts *before,
                                     int64_t *n_ov, int32_t **ov, int64_t *n_out, int32_t **out,
                                     int64_t *n_tested, int *done, hbl_diag *d)
{
    *n_ov = *n_out = *n_tested = 0;
    *ov = *out = NULL;
    *done = 0;
    hbl_status st = check_layer(l, "hbli_layer_contacts_moved", d);
    if (st != HBL_OK || has_star(l)) return st;
    int64_t first = (int64_t)l->nv + l->ne + l->nf, nc = 0, nm = 0;
    for (int64_t v = first; v < l->n_nodes; v++) nm += moved[v] != 0;
    uint8_t *qm = hbli_calloc((size_t)(l->n_inner > 0 ? l->n_inner : 1), 1);
    if (!qm) return hbli_nomem(d, "overlap pairs");
    for (int64_t q = 0; q < l->n_inner; q++) {
        const int32_t *v = l->inner_vtx + 4 * q;
        qm[q] = moved[v[0]] || moved[v[1]] || moved[v[2]] || moved[v[3]];
        nc += qm[q];
    }
    if ((double)nc > MOVED_SHARE_MAX * (double)l->n_inner) {
        free(qm);
        return HBL_OK;
    }
    moved_task T;
    memset(&T, 0, sizeof T);
    T.l = l;
    T.qm = qm;
    int32_t *cq = hbli_malloc((size_t)(nc > 0 ? nc : 1), sizeof(int32_t));
    int32_t *list = hbli_malloc((size_t)(nm > 0 ? nm : 1), sizeof(int32_t));
    double *box = hbli_malloc((size_t)(nc > 0 ? nc : 1) * 6, sizeof(double));
    if (!cq || !list || !box) {
        free(qm);
        free(cq);
        free(list);
        free(box);
        return hbli_nomem(d, "overlap pairs");
    }
    T.cq = cq;
    for (int64_t q = 0, k = 0; q < l->n_inner; q++)
        if (qm[q]) {
            corners_box(l->xyz, l->inner_vtx + 4 * q, 4, box + 6 * k, box + 6 * k + 3);
            cq[k++] = (int32_t)q;
        }
    for (int64_t v = first, k = 0; v < l->n_nodes; v++)
        if (moved[v]) list[k++] = (int32_t)v;
    if (nc > 0) st = hbli_bvh_build_boxes(&T.tree, (int32_t)nc, box, par, d); /* (takes box) */
    else free(box);
    T.n_ichunks = (l->n_inner + QUERY_CHUNK - 1) / QUERY_CHUNK;
    int64_t np = T.n_ichunks + (l->n_wall + QUERY_CHUNK - 1) / QUERY_CHUNK;
    if (st == HBL_OK) {
        T.out = hbli_calloc((size_t)(np > 0 ? np : 1), sizeof(pair_ctx));
        T.failed = hbli_calloc((size_t)(np > 0 ? np : 1), 1);
        if (!T.out || !T.failed) st = hbli_nomem(d, "overlap pairs");
    }
    if (st == HBL_OK && nc > 0) hbli_parallel_for(par, np, moved_piece, &T);
    hbli_bvh_free(&T.tree);
    int32_t *v = NULL;
    int64_t cnt = 0;
    int any_failed = 0;
    for (int64_t k = 0; T.out && k < np; k++) any_failed |= T.failed[k];
    if (T.out && concat_pairs(T.out, np, &v, &cnt)) any_failed = 1;
    free(T.out);
    free(T.failed);
    free(cq);
    if (st == HBL_OK && any_failed) st = hbli_nomem(d, "overlap pairs");
    if (st == HBL_OK && cnt) qsort(v, (size_t)cnt, 2 * sizeof(int32_t), pair_cmp);
    int64_t no = 0;
    int32_t *o = NULL;
    if (st == HBL_OK) st = outside_nodes(l, par, list, nm, &no, &o, d);
    free(list);
    if (st == HBL_OK && before && before->n_ov + before->n_out > 0) {
        /* what did not move keeps its answer: before's pairs of unmoved quads (wall quads
         * never move) and its unmoved nodes */
        int64_t nb = before->n_ov > before->n_out ? before->n_ov : before->n_out;
        uint8_t *keep = hbli_malloc((size_t)(nb > 0 ? nb : 1), 1);
        int32_t *mv = NULL, *mo = NULL;
        int64_t nmv = 0, nmo = 0;
        if (!keep) st = hbli_nomem(d, "overlap pairs");
        for (int64_t k = 0; keep && k < before->n_ov; k++) {
            int32_t a = before->ov[2 * k] - (int32_t)l->n_wall;
            int32_t b = before->ov[2 * k + 1] - (int32_t)l->n_wall;
            keep[k] = !(a >= 0 && qm[a]) && !(b >= 0 && qm[b]);
        }
        if (keep && merge_kept(v, cnt, before->ov, before->n_ov, keep, 2, &mv, &nmv))
            st = hbli_nomem(d, "overlap pairs");
        for (int64_t k = 0; st == HBL_OK && k < before->n_out; k++) keep[k] = !moved[before->out[k]];
        if (st == HBL_OK && merge_kept(o, no, before->out, before->n_out, keep, 1, &mo, &nmo))
            st = hbli_nomem(d, "outside nodes");
        free(keep);
        free(v);
        free(o);
        v = mv;
        o = mo;
        cnt = nmv;
        no = nmo;
    }
    free(qm);
    if (st != HBL_OK) {
        free(v);
        free(o);
        return st;
    }
    *n_ov = cnt;
    *ov = v;
    *n_out = no;
    *out = o;
    *n_tested = nc + nm;
    *done = 1;
    return HBL_OK;
}
