/*
 * intersect.c -- the self-intersection test of a validated surface (issue 15.3).
 *
 * A surface that crosses itself has no inside: two overlapping cubes written as one
 * closed surface, a face poking through another, a self-crossing knot. The validator of
 * surface.c sees only topology (closed, manifold, oriented), so such a surface used to be
 * meshed silently; this test refuses it, naming two crossing faces and a point.
 *
 * Crossing. Face (c0, ..., c_{n-1}) is the fan of triangles (c0, c_k, c_{k+1}). Two faces
 * cross when an edge of a triangle of one passes through the inside of the other face:
 * its ends strictly on either side of the other triangle's plane and the line through
 * them strictly inside that triangle or on one of its diagonals (edges inside the face).
 * Every sign is an exact orient3d (predicates.c). Touching is not crossing: a vertex on
 * another face, an edge along one, coplanar contact, a gap however small are accepted. An
 * edge with an end at a vertex common to both faces cannot cross (that end lies on the
 * other face), so faces sharing a vertex or an edge are tested beyond it -- and since
 * their other edges then meet the other face only in a fold, which the next rules do not
 * count either, such pairs are skipped before any geometry.
 *
 * Warped quads. A non-planar quad is two surfaces (its two diagonals: the lower and upper
 * faces of the tetrahedron of its corners), and which one is meant is the reader's guess.
 * Two faces cross only when they do for every choice of diagonals of their quads.
 *
 * What is not counted (found on the shared corpus, whose models must stay accepted; each
 * such crossing is counted and one warning gives the totals):
 *   - crossings of neighbouring faces, a vertex of one within NEAR_RINGS = 2 vertex rings
 *     of the other: a local defect of the mesh (mambo_S24 has 14 such pairs, faces 8087
 *     and 8092 with 8409), not a surface without an inside. Those whose normals are within
 *     45 degrees of opposite are counted apart as folds, a sheet folded flat onto itself
 *     (mambo_S24's 2 and mambo_M5's 1 are adjacent faces lying on each other).
 *   Crossings farther apart count, at any angle. own_pinched_ridge used to be accepted by
 *   a rule that tolerated folds at any distance: its 115 flat crossings are 1 to more
 *   than 30 rings apart, a curve along which the lofted arc passes through the two ridge
 *   sides (its cross-sections are figure eights for 1.76 < x < 2.7 and turned inside out
 *   beyond, signed volume 0.015); more than half of any layer's inner nodes then lay
 *   outside the volume (9751 of 17228 by ../shared/tools/layercheck.py).
 *
 * Candidates: the self pairs of a bounding-volume hierarchy (bvh.c) over the faces' boxes.
 * Time O(n log n + pairs), memory linear; the first crossing pair in the tree's
 * (deterministic) order is reported, at a point computed in floating point (only for the
 * message).
 */
#include "hbl_internal.h"

#include <math.h>
#include <stdlib.h>

#define NEAR_RINGS 2
#define FAN_MIN 64 /* faces at a vertex from which its faces' boxes are clipped */
#define FOLD_COS 0.70710678118654752 /* cos 45 degrees */

typedef struct tri_set {
    const hbl_surface *s;
    int64_t pairs; /* candidate face pairs tested */
    int32_t hit_t[3], hit_u[3]; /* a crossing triangle pair, for the witness point */
    int32_t hit_f, hit_g;       /* and its faces */
    int64_t local;              /* crossings of neighbouring faces, not counted */
    int64_t folds;              /* crossings of faces folded flat onto each other, idem */
    int32_t *mark, *queue, epoch; /* near_faces: [nv] stamps, [nv] breadth-first queue,
                                     allocated when first needed (NULL until then) */
    int32_t skip;                 /* face_d2: faces with this vertex are skipped */
    int want_marks;               /* collect the faces of local defects: */
    int32_t *marked;              /* [n_marked] faces, to be marked by the caller */
    int64_t n_marked, cap_marked;
    int nomem;                    /* the walk stopped out of memory */
} tri_set;

static void sub3(const double *a, const double *b, double *r)
{
    for (int c = 0; c < 3; c++) r[c] = a[c] - b[c];
}

static double dot3(const double *a, const double *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void cross3(const double *a, const double *b, double *r)
{
    r[0] = a[1] * b[2] - a[2] * b[1];
    r[1] = a[2] * b[0] - a[0] * b[2];
    r[2] = a[0] * b[1] - a[1] * b[0];
}

static const double *P(const tri_set *T, int32_t v)
{
    return T->s->xyz + 3 * (int64_t)v;
}

/* v is a corner of face f. */
static int in_face(const hbl_surface *s, int32_t f, int32_t v)
{
    for (int64_t k = s->f_off[f]; k < s->f_off[f + 1]; k++)
        if (s->f_vtx[k] == v) return 1;
    return 0;
}

/* Triangle k of face f under split choice c: a fan from corner c (c = 0, or 1 for the
 * other diagonal of a quad). */
static void face_tri(const hbl_surface *s, int32_t f, int c, int64_t k, int32_t t[3])
{
    const int32_t *v = s->f_vtx + s->f_off[f];
    int64_t n = s->f_off[f + 1] - s->f_off[f];
    t[0] = v[c % n];
    t[1] = v[(c + k + 1) % n];
    t[2] = v[(c + k + 2) % n];
}

/* The closed segment [p, q] (ends not both ... ) crosses the triangle abc: p and q strictly
 * on either side of its plane and the line through them strictly inside it, or on one of
 * its edges that is inside the face (int_e[k]: edge k of abc, from corner k to corner
 * k + 1, is a diagonal of the face, not its boundary). Exact signs. */
static int seg_crosses(const double *p, const double *q, const double *const *pt,
                       const int *int_e)
{
    int sp = hbli_orient3d(pt[0], pt[1], pt[2], p);
    if (sp == 0) return 0;
    int sq = hbli_orient3d(pt[0], pt[1], pt[2], q);
    if (sq == 0 || sp == sq) return 0;
    int side = 0;
    for (int k = 0; k < 3; k++) {
        int o = hbli_orient3d(p, q, pt[k], pt[(k + 1) % 3]);
        if (o == 0) {
            if (!int_e[k]) return 0;
            continue;
        }
        if (side && o != side) return 0;
        side = o;
    }
    return side != 0;
}

/* Triangle t of face f and triangle u of face g cross: an edge of one passes through the
 * inside of the other's face (strictly: touching is not crossing). An edge with an end
 * at a vertex common to both faces cannot (that end lies on the other face). */
static int tris_cross(const tri_set *T, const int32_t *t, const int *int_t, const int32_t *u,
                      const int *int_u, int32_t f, int32_t g)
{
    /* A triangle strictly on one side of the other's plane meets neither it nor its
     * plane: no edge of either crosses the other (6 signs where the edge tests below take
     * 12; nearly every candidate pair of a thin part, two sides of a blade, ends here). */
    for (int side = 0; side < 2; side++) {
        const int32_t *x = side ? u : t, *y = side ? t : u;
        const double *a = P(T, y[0]), *b = P(T, y[1]), *c = P(T, y[2]);
        int o0 = hbli_orient3d(a, b, c, P(T, x[0]));
        if (o0 && hbli_orient3d(a, b, c, P(T, x[1])) == o0 &&
            hbli_orient3d(a, b, c, P(T, x[2])) == o0)
            return 0;
    }
    for (int side = 0; side < 2; side++) {
        const int32_t *x = side ? u : t, *y = side ? t : u;
        const int *int_y = side ? int_t : int_u;
        int32_t fy = side ? f : g;
        const double *py[3] = {P(T, y[0]), P(T, y[1]), P(T, y[2])};
        for (int i = 0; i < 3; i++) {
            int32_t a = x[i], b = x[(i + 1) % 3];
            if (in_face(T->s, fy, a) || in_face(T->s, fy, b)) continue;
            if (seg_crosses(P(T, a), P(T, b), py, int_y)) return 1;
        }
    }
    return 0;
}

/* Faces f and g, split by fans from corners cf and cg, cross (a triangle of one and a
 * triangle of the other do). */
static int faces_meet(tri_set *T, int32_t f, int cf, int32_t g, int cg)
{
    const hbl_surface *s = T->s;
    int64_t nf = s->f_off[f + 1] - s->f_off[f] - 2, ng = s->f_off[g + 1] - s->f_off[g] - 2;
    for (int64_t i = 0; i < nf; i++) {
        int32_t t[3];
        int it[3];
        face_tri(s, f, cf, i, t);
        /* fan triangle i: edge 0 (c0, c_i+1) is a diagonal unless i = 0, edge 1 is on the
         * boundary, edge 2 (c_i+2, c0) a diagonal unless it is the last */
        it[0] = i > 0;
        it[1] = 0;
        it[2] = i + 1 < nf;
        for (int64_t j = 0; j < ng; j++) {
            int32_t u[3];
            int iu[3] = {j > 0, 0, j + 1 < ng};
            face_tri(s, g, cg, j, u);
            if (tris_cross(T, t, it, u, iu, f, g)) {
                memcpy(T->hit_t, t, sizeof T->hit_t);
                memcpy(T->hit_u, u, sizeof T->hit_u);
                return 1;
            }
        }
    }
    return 0;
}

/* Squared distance from p to face f (its fan triangles), INFINITY if f has T->skip. */
static double face_d2(void *user, int32_t f, const double p[3])
{
    const tri_set *T = user;
    const hbl_surface *s = T->s;
    if (in_face(s, f, T->skip)) return INFINITY;
    double best = INFINITY;
    int64_t n = s->f_off[f + 1] - s->f_off[f];
    for (int64_t k = 0; k + 2 < n; k++) {
        int32_t t[3];
        face_tri(s, f, 0, k, t);
        double d2 = hbli_point_triangle_d2(p, P(T, t[0]), P(T, t[1]), P(T, t[2]));
        best = d2 < best ? d2 : best;
    }
    return best;
}

/* f and g are neighbours: a vertex of g is within NEAR_RINGS vertex rings of f (ring 0:
 * f's corners; ring k + 1: the corners of the faces around ring k). Breadth first over
 * vertices, stamped in T->mark with a fresh epoch per call. */
static int near_faces(tri_set *T, int32_t f, int32_t g)
{
    const hbl_surface *s = T->s;
    int32_t epoch = ++T->epoch;
    int64_t head = 0, tail = 0;
    for (int64_t i = s->f_off[f]; i < s->f_off[f + 1]; i++) {
        int32_t v = s->f_vtx[i];
        if (T->mark[v] != epoch) {
            T->mark[v] = epoch;
            T->queue[tail++] = v;
        }
    }
    for (int ring = 0; ring < NEAR_RINGS; ring++) {
        int64_t end = tail;
        for (; head < end; head++) {
            int32_t v = T->queue[head];
            for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++) {
                int32_t h = s->star_face[k];
                for (int64_t j = s->f_off[h]; j < s->f_off[h + 1]; j++) {
                    int32_t w = s->f_vtx[j];
                    if (T->mark[w] == epoch) continue;
                    T->mark[w] = epoch;
                    T->queue[tail++] = w;
                }
            }
        }
    }
    for (int64_t i = s->f_off[g]; i < s->f_off[g + 1]; i++)
        if (T->mark[s->f_vtx[i]] == epoch) return 1;
    return 0;
}

/* Cosine of the angle between the normals of the crossing triangles (floating point). */
static double cross_cos(const tri_set *T)
{
    double n[2][3];
    for (int k = 0; k < 2; k++) {
        const int32_t *t = k ? T->hit_u : T->hit_t;
        double u[3], v[3];
        sub3(P(T, t[1]), P(T, t[0]), u);
        sub3(P(T, t[2]), P(T, t[0]), v);
        cross3(u, v, n[k]);
    }
    double nn = dot3(n[0], n[0]) * dot3(n[1], n[1]);
    return nn > 0 ? dot3(n[0], n[1]) / sqrt(nn) : 0;
}

/* Faces f and g cross and count (see the header): for every choice of diagonals of their
 * quads (triangles and larger polygons have one, the fan from their first corner), not
 * folded, not neighbours. Faces sharing a vertex are skipped. */
static int test_pair(void *user, int32_t f, int32_t g)
{
    tri_set *T = user;
    const hbl_surface *s = T->s;
    for (int64_t k = s->f_off[f]; k < s->f_off[f + 1]; k++)
        if (in_face(s, g, s->f_vtx[k])) return 0;
    T->pairs++;
    int nchoice_f = s->f_off[f + 1] - s->f_off[f] == 4 ? 2 : 1;
    int nchoice_g = s->f_off[g + 1] - s->f_off[g] == 4 ? 2 : 1;
    if (!faces_meet(T, f, 0, g, 0)) return 0;
    int32_t keep_t[3], keep_u[3];
    memcpy(keep_t, T->hit_t, sizeof keep_t);
    memcpy(keep_u, T->hit_u, sizeof keep_u);
    for (int cf = 0; cf < nchoice_f; cf++)
        for (int cg = 0; cg < nchoice_g; cg++)
            if ((cf || cg) && !faces_meet(T, f, cf, g, cg)) return 0;
    if (!T->mark) {
        size_t nv = (size_t)T->s->nv;
        T->mark = hbli_calloc(nv, sizeof(int32_t));
        T->queue = hbli_malloc(nv, sizeof(int32_t));
    }
    if (!T->mark || !T->queue ||
        (T->want_marks && hbli_grow((void **)&T->marked, &T->cap_marked, T->n_marked + 2,
                                    sizeof(int32_t)))) {
        T->nomem = 1;
        return 1;
    }
    if (near_faces(T, f, g)) {
        if (cross_cos(T) < -FOLD_COS) T->folds++;
        else T->local++;
        if (T->want_marks) {
            T->marked[T->n_marked++] = f;
            T->marked[T->n_marked++] = g;
        }
        return 0;
    }
    memcpy(T->hit_t, keep_t, sizeof keep_t);
    memcpy(T->hit_u, keep_u, sizeof keep_u);
    return 1;
}

static int test_pair_top(void *user, int32_t f, int32_t g)
{
    tri_set *T = user;
    if (!test_pair(user, f, g)) return 0;
    T->hit_f = f;
    T->hit_g = g;
    return 1;
}

/* ---- a point to name (floating point: only for the message) ----------------------------- */

/* x (in the plane of abc, roughly) inside the closed triangle abc, with a tolerance. */
static int inside(const double *x, const double *a, const double *b, const double *c)
{
    double ab[3], ac[3], n[3], e[3], w[3], m[3];
    sub3(b, a, ab);
    sub3(c, a, ac);
    cross3(ab, ac, n);
    double nn = dot3(n, n);
    if (!(nn > 0)) return 0;
    const double *v[3] = {a, b, c};
    for (int k = 0; k < 3; k++) {
        sub3(v[(k + 1) % 3], v[k], e);
        sub3(x, v[k], w);
        cross3(e, w, m);
        if (dot3(m, n) < -1e-9 * nn) return 0;
    }
    return 1;
}

/* Where an edge of triangle X (corners px, ids x) not ending at a common vertex crosses
 * the plane of triangle Y inside it; 0 if there is none (coplanar contact, say). */
static int edge_point(const int32_t *x, const double *const *px, const int32_t *y,
                      const double *const *py, double *out)
{
    double ab[3], ac[3], n[3], w[3];
    sub3(py[1], py[0], ab);
    sub3(py[2], py[0], ac);
    cross3(ab, ac, n);
    for (int i = 0; i < 3; i++) {
        int j = (i + 1) % 3;
        if ((x[i] == y[0] || x[i] == y[1] || x[i] == y[2]) &&
            (x[j] == y[0] || x[j] == y[1] || x[j] == y[2]))
            continue;
        sub3(px[i], py[0], w);
        double si = dot3(n, w);
        sub3(px[j], py[0], w);
        double sj = dot3(n, w);
        if (si == sj || si * sj > 0) continue;
        double t = si / (si - sj), p[3];
        for (int c = 0; c < 3; c++) p[c] = px[i][c] + t * (px[j][c] - px[i][c]);
        if (inside(p, py[0], py[1], py[2])) {
            for (int c = 0; c < 3; c++) out[c] = p[c];
            return 1;
        }
    }
    return 0;
}

static void witness(const tri_set *T, double *out)
{
    const int32_t *t = T->hit_t, *u = T->hit_u;
    const double *pt[3] = {P(T, t[0]), P(T, t[1]), P(T, t[2])};
    const double *pu[3] = {P(T, u[0]), P(T, u[1]), P(T, u[2])};
    if (edge_point(t, pt, u, pu, out) || edge_point(u, pu, t, pt, out)) return;
    /* coplanar: a corner of one that is not common and lies in the other, else the
     * centroid of the first */
    for (int k = 0; k < 6; k++) {
        const int32_t *x = k < 3 ? t : u, *y = k < 3 ? u : t;
        const double *const *py = k < 3 ? pu : pt;
        int32_t v = x[k % 3];
        if (v == y[0] || v == y[1] || v == y[2]) continue;
        if (inside(P(T, v), py[0], py[1], py[2])) {
            for (int c = 0; c < 3; c++) out[c] = P(T, v)[c];
            return;
        }
    }
    for (int c = 0; c < 3; c++) out[c] = (pt[0][c] + pt[1][c] + pt[2][c]) / 3;
}

hbl_status hbl_surface_check_self_intersections(const hbl_surface *s, const char *name,
                                                hbl_diag *d)
{
    return hbli_surface_self_intersections(s, name, NULL, NULL, d);
}

/* The pair walk in PAIR_JOBS fixed pieces (hbli_bvh_pair_jobs) through a parallel-for:
 * each piece has its own state, and the pieces are read in order afterwards, so the first
 * crossing, the counts and the marks are those of the walk in one piece. */
#define PAIR_JOBS 256

typedef struct walk_task {
    const hbli_bvh *tree;
    const int32_t *jobs;
    tri_set *piece; /* [n_jobs] */
    int *hit;       /* [n_jobs] */
} walk_task;

static void walk_piece(void *user, int64_t k)
{
    walk_task *W = user;
    tri_set *T = &W->piece[k];
    W->hit[k] = hbli_bvh_job_pairs(W->tree, W->jobs + 2 * k, test_pair_top, T) != 0;
    free(T->mark);
    free(T->queue);
    T->mark = T->queue = NULL;
}

/* The walk over the tree; *hit: a crossing was found (its faces and triangles in *T).
 * Local defects add to T's counts and, with face_mark, mark their faces. */
static hbl_status walk_pairs(tri_set *T, const hbli_bvh *tree, const hbl_parallel *par,
                             uint8_t *face_mark, int *hit, hbl_diag *d)
{
    *hit = 0;
    int32_t *jobs = NULL;
    int64_t nj = hbli_bvh_pair_jobs(tree, PAIR_JOBS, &jobs);
    tri_set *piece = nj > 0 ? hbli_calloc((size_t)nj, sizeof(tri_set)) : NULL;
    int *hits = nj > 0 ? hbli_calloc((size_t)nj, sizeof(int)) : NULL;
    if (nj < 0 || (nj > 0 && (!piece || !hits))) {
        free(jobs);
        free(piece);
        free(hits);
        return hbli_nomem(d, "self-intersection test");
    }
    for (int64_t k = 0; k < nj; k++) {
        piece[k] = *T;
        piece[k].want_marks = face_mark != NULL;
    }
    walk_task W = {tree, jobs, piece, hits};
    hbli_parallel_for(par, nj, walk_piece, &W);
    int nomem = 0;
    for (int64_t k = 0; k < nj && !*hit; k++) {
        const tri_set *p = &piece[k];
        T->pairs += p->pairs;
        T->local += p->local;
        T->folds += p->folds;
        for (int64_t i = 0; face_mark && i < p->n_marked; i++) face_mark[p->marked[i]] = 1;
        if (hits[k] && !p->nomem) {
            *hit = 1;
            T->hit_f = p->hit_f;
            T->hit_g = p->hit_g;
            memcpy(T->hit_t, p->hit_t, sizeof T->hit_t);
            memcpy(T->hit_u, p->hit_u, sizeof T->hit_u);
        }
    }
    for (int64_t k = 0; k < nj; k++) {
        nomem |= piece[k].nomem;
        free(piece[k].marked);
    }
    free(jobs);
    free(piece);
    free(hits);
    return nomem ? hbli_nomem(d, "self-intersection test") : HBL_OK;
}

hbl_status hbli_surface_self_intersections(const hbl_surface *s, const char *name,
                                           uint8_t *face_mark, const hbl_parallel *par,
                                           hbl_diag *d)
{
    if (!s || (s->nf > 0 && (!s->f_off || !s->f_vtx || !s->xyz)))
        return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0,
                         "hbl_surface_check_self_intersections: no surface");
    if (!name) name = "surface";
    double t0 = hbli_now();
    tri_set T;
    memset(&T, 0, sizeof T);
    T.s = s;
    double *lo = hbli_malloc((size_t)s->nf * 3, sizeof(double));
    double *hi = hbli_malloc((size_t)s->nf * 3, sizeof(double));
    hbl_status st = HBL_OK;
    if (s->nf > 0 && (!lo || !hi)) st = hbli_nomem(d, "self-intersection test");
    if (st == HBL_OK) hbli_face_boxes_parallel(s, par, lo, hi);
    hbli_bvh tree;
    memset(&tree, 0, sizeof tree);
    if (st == HBL_OK && s->nf > 0) st = hbli_bvh_build_morton(&tree, s->nf, lo, hi, d);
    /* Where many faces meet at a vertex v (a fan), all their boxes hold v and every pair
     * of them would be a candidate. Faces that do not contain v stay rho_v away from it
     * (their distance to v), and faces sharing v are skipped: so a face at v needs only
     * its part outside the ball of radius rho_v / 2 around v, whose box is much smaller. */
    double *r = NULL;
    int any = 0;
    for (int32_t v = 0; st == HBL_OK && v < s->nv; v++)
        if (s->star_off[v + 1] - s->star_off[v] >= FAN_MIN) any = 1;
    if (st == HBL_OK && any) {
        r = hbli_malloc((size_t)s->nv, sizeof(double));
        if (!r) st = hbli_nomem(d, "self-intersection test");
        for (int32_t v = 0; st == HBL_OK && v < s->nv; v++) {
            r[v] = 0;
            if (s->star_off[v + 1] - s->star_off[v] < FAN_MIN) continue;
            T.skip = v;
            int32_t hit;
            double d2 = hbli_bvh_nearest(&tree, s->xyz + 3 * (int64_t)v, INFINITY, face_d2, &T,
                                         &hit);
            if (isfinite(d2) && d2 > 0) r[v] = 0.5 * sqrt(d2) * (1 - 1e-9);
        }
        for (int32_t f = 0; st == HBL_OK && f < s->nf; f++) {
            double *l = lo + 3 * (int64_t)f, *h = hi + 3 * (int64_t)f;
            for (int a = 0; a < 3; a++) {
                l[a] = HUGE_VAL;
                h[a] = -HUGE_VAL;
            }
            int64_t n = s->f_off[f + 1] - s->f_off[f];
            for (int64_t k = 0; k + 2 < n; k++) {
                int32_t t[3];
                double tl[3], th[3];
                face_tri(s, f, 0, k, t);
                hbli_clipped_triangle_box(s->xyz, t, r, tl, th);
                for (int a = 0; a < 3; a++) {
                    l[a] = tl[a] < l[a] ? tl[a] : l[a];
                    h[a] = th[a] > h[a] ? th[a] : h[a];
                }
            }
        }
        hbli_bvh_free(&tree);
        if (st == HBL_OK) st = hbli_bvh_build_morton(&tree, s->nf, lo, hi, d);
    }
    free(r);
    free(lo);
    free(hi);
    T.hit_f = T.hit_g = -1;
    int hit = 0;
    if (st == HBL_OK && s->nf > 0) st = walk_pairs(&T, &tree, par, face_mark, &hit, d);
    if (st == HBL_OK && hit) {
        int32_t fa = T.hit_f, fb = T.hit_g;
        if (fa > fb) {
            int32_t x = fa;
            fa = fb;
            fb = x;
        }
        double p[3];
        witness(&T, p);
        int32_t ia = s->f_input ? s->f_input[fa] + 1 : fa + 1;
        int32_t ib = s->f_input ? s->f_input[fb] + 1 : fb + 1;
        st = hbli_fail(d, HBL_ERR_INPUT, "self-intersection", 0, ia,
                       "%s: faces %d and %d cross at (%.9g, %.9g, %.9g): a surface that "
                       "crosses itself has no inside (--allow-self-intersections skips "
                       "this test)",
                       name, ia, ib, p[0], p[1], p[2]);
    }
    hbli_bvh_free(&tree);
    if (st == HBL_OK && (T.local || T.folds))
        hbli_warn(d, "%s: %lld crossings of neighbouring faces and %lld of faces folded flat "
                  "onto each other are local defects, not counted as self-intersections",
                  name, (long long)T.local, (long long)T.folds);
    if (st == HBL_OK)
        hbli_info(d, 2, "self-intersection test: %d faces, %lld candidate pairs, %.3f s", s->nf,
                  (long long)T.pairs, hbli_now() - t0);
    return st;
}
