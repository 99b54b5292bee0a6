/*
 * t_overlap.c -- the geometric checks of a layer (overlap.c, predicates.c, the exact sign
 * of quality.c's corner determinants), against references written here independently:
 *  - orient3d / orient2d: signs of determinants of doubles evaluated in 256-bit integers;
 *  - the overlap of two triangles (overlap.c's header: they meet outside the hull of their
 *    common nodes): a linear-programming reference. The points x = sum l_i t_i = sum m_j u_j
 *    (l, m >= 0, sums 1) form a polytope whose vertices are basic solutions, enumerated
 *    exactly in integer arithmetic on small integer coordinates; the triangles overlap iff
 *    a vertex maps to a point outside the common hull. No orientation test involved;
 *  - nodes outside the volume: voxel lookups on integer and half-integer points (rays along
 *    the axes then run through wall edges and vertices all the time), and the box test;
 *  - hexes with an exactly zero corner determinant: the integer determinant.
 * Properties on built layers: the thin slab with a thickness asked far above its own has
 * overlaps and nodes outside (the check before this one found none); two nearly touching
 * components with a proper thin layer have none; a cavity close to the wall with a thick
 * layer has both; random layers with nodes on a coarse lattice (contacts everywhere) give
 * exactly the pairs of the brute force over all quad pairs; the check of what moved from a
 * layer without contacts gives the full checks' lists.
 */
#include "test.h"
#include "testmesh.h"

#include "hbl_internal.h"

#include <stdint.h>

/* ---- 256-bit two's complement integers (references for the predicates) ------------- */

typedef struct big {
    uint32_t w[8];
} big;

static big big_of(int64_t x)
{
    big r;
    uint64_t u = (uint64_t)x;
    r.w[0] = (uint32_t)u;
    r.w[1] = (uint32_t)(u >> 32);
    for (int i = 2; i < 8; i++) r.w[i] = x < 0 ? 0xffffffffu : 0;
    return r;
}

static big big_add(big a, big b)
{
    big r;
    uint64_t c = 0;
    for (int i = 0; i < 8; i++) {
        c += (uint64_t)a.w[i] + b.w[i];
        r.w[i] = (uint32_t)c;
        c >>= 32;
    }
    return r;
}

static big big_neg(big a)
{
    for (int i = 0; i < 8; i++) a.w[i] = ~a.w[i];
    return big_add(a, big_of(1));
}

static big big_mul(big a, big b) /* modulo 2^256: exact while the product fits */
{
    uint32_t r[8] = {0};
    for (int i = 0; i < 8; i++) {
        uint64_t c = 0;
        for (int j = 0; i + j < 8; j++) {
            c += (uint64_t)a.w[i] * b.w[j] + r[i + j];
            r[i + j] = (uint32_t)c;
            c >>= 32;
        }
    }
    big o;
    memcpy(o.w, r, sizeof r);
    return o;
}

static int big_sign(big a)
{
    if (a.w[7] & 0x80000000u) return -1;
    for (int i = 0; i < 8; i++)
        if (a.w[i]) return 1;
    return 0;
}

/* Sign of det[b - a, c - a, d - a] for integer points (|coordinates| < 2^61). */
static int ref_orient3d(const int64_t *a, const int64_t *b, const int64_t *c, const int64_t *d)
{
    big u[3], v[3], w[3];
    for (int k = 0; k < 3; k++) {
        u[k] = big_of(b[k] - a[k]);
        v[k] = big_of(c[k] - a[k]);
        w[k] = big_of(d[k] - a[k]);
    }
    big s = big_of(0);
    for (int k = 0; k < 3; k++) {
        int i = (k + 1) % 3, j = (k + 2) % 3;
        big m = big_add(big_mul(v[i], w[j]), big_neg(big_mul(v[j], w[i])));
        s = big_add(s, big_mul(u[k], m));
    }
    return big_sign(s);
}

static int ref_orient2d(const int64_t *a, const int64_t *b, const int64_t *c, int k)
{
    int i = (k + 1) % 3, j = (k + 2) % 3;
    big l = big_mul(big_of(b[i] - a[i]), big_of(c[j] - a[j]));
    big r = big_mul(big_of(b[j] - a[j]), big_of(c[i] - a[i]));
    return big_sign(big_add(l, big_neg(r)));
}

static uint64_t rng_next(uint64_t *s)
{
    *s ^= *s << 13;
    *s ^= *s >> 7;
    *s ^= *s << 17;
    return *s;
}

static int64_t rnd_range(uint64_t *s, int64_t lo, int64_t hi) /* [lo, hi] */
{
    return lo + (int64_t)(rng_next(s) % (uint64_t)(hi - lo + 1));
}

/* A coordinate exactly representable as a double: a big multiple of 2^10 (53 bits at
 * most) or a small odd number, so that differences between the two kinds need more than
 * 53 bits (the exact stage with two-term differences). */
static int64_t rnd_coord(uint64_t *s)
{
    switch (rng_next(s) % 3) {
    case 0: return rnd_range(s, -(INT64_C(1) << 47), INT64_C(1) << 47) * 1024;
    case 1: return rnd_range(s, -1000, 1000);
    default: return rnd_range(s, -(INT64_C(1) << 40), INT64_C(1) << 40) * 1024 + 1;
    }
}

static int representable(int64_t x)
{
    double d = (double)x;
    return d >= -9.2e18 && d <= 9.2e18 && (int64_t)d == x;
}

static void to_double(const int64_t *p, double *q)
{
    for (int k = 0; k < 3; k++) q[k] = (double)p[k];
}

TEST(predicates_exact)
{
    uint64_t s = 0x9E3779B97F4A7C15ull;
    int n3 = 0, zero3 = 0, n2 = 0, zero2 = 0, tested = 0;
    while (tested < 40000) {
        int64_t P[4][3];
        for (int i = 0; i < 3; i++)
            for (int k = 0; k < 3; k++) P[i][k] = rnd_coord(&s);
        int kind = (int)(rng_next(&s) % 4);
        for (int k = 0; k < 3; k++) {
            int64_t i = rnd_range(&s, -3, 3), j = rnd_range(&s, -3, 3);
            if (kind == 0) P[3][k] = rnd_coord(&s);                 /* general */
            else if (kind == 1) P[3][k] = P[0][k] + i * (P[1][k] - P[0][k]) + j * (P[2][k] - P[0][k]);
            else if (kind == 2) P[3][k] = P[1][k] + (P[2][k] - P[0][k]); /* parallelogram */
            else P[3][k] = P[0][k] + i * (P[1][k] - P[0][k]) + j * (P[2][k] - P[0][k]) + (k == 2);
        }
        int ok = 1;
        for (int i = 0; i < 4; i++)
            for (int k = 0; k < 3; k++)
                if (!representable(P[i][k]) || P[i][k] > (INT64_C(1) << 60) ||
                    P[i][k] < -(INT64_C(1) << 60))
                    ok = 0;
        if (!ok) continue;
        tested++;
        double D[4][3];
        for (int i = 0; i < 4; i++) to_double(P[i], D[i]);
        int r = ref_orient3d(P[0], P[1], P[2], P[3]);
        int g = hbli_orient3d(D[0], D[1], D[2], D[3]);
        CHECKF(r == g, "orient3d case %d: exact %d, computed %d", tested, r, g);
        n3++;
        zero3 += r == 0;
        int k = (int)(rng_next(&s) % 3);
        /* orient2d of (0, 1, 3) along k: collinear in kinds 1 and 3 when j == 0 */
        r = ref_orient2d(P[0], P[1], P[3], k);
        g = hbli_orient2d_axis(D[0], D[1], D[3], k);
        CHECKF(r == g, "orient2d case %d: exact %d, computed %d", tested, r, g);
        n2++;
        zero2 += r == 0;
    }
    /* both signs and many exact zeros were exercised */
    CHECKF(zero3 > n3 / 20 && zero3 < n3, "%d zeros of %d", zero3, n3);
    CHECK(zero2 > 0 && zero2 < n2);
}

/* ---- the linear-programming reference of the triangle predicate ----------------------- */

/* Determinant of the r x r matrix m (small integers), by fraction-free elimination. */
static int64_t small_det(int r, int64_t m[5][5])
{
    int64_t a[5][5];
    memcpy(a, m, sizeof a);
    int64_t prev = 1, sign = 1;
    for (int k = 0; k < r; k++) {
        int p = k;
        while (p < r && a[p][k] == 0) p++;
        if (p == r) return 0;
        if (p != k) {
            for (int j = 0; j < r; j++) {
                int64_t t = a[p][j];
                a[p][j] = a[k][j];
                a[k][j] = t;
            }
            sign = -sign;
        }
        for (int i = k + 1; i < r; i++) {
            for (int j = k + 1; j < r; j++) a[i][j] = (a[i][j] * a[k][k] - a[i][k] * a[k][j]) / prev;
            a[i][k] = 0;
        }
        prev = a[k][k];
    }
    return sign * a[r - 1][r - 1];
}

/* x = X / D (D > 0) on the closed segment [v, w] (integer points). */
static int ref_on_segment(const int64_t *X, int64_t D, const int64_t *v, const int64_t *w)
{
    int64_t d[3], e[3];
    for (int k = 0; k < 3; k++) {
        d[k] = X[k] - v[k] * D;
        e[k] = w[k] - v[k];
    }
    for (int k = 0; k < 3; k++)
        if (d[(k + 1) % 3] * e[(k + 2) % 3] - d[(k + 2) % 3] * e[(k + 1) % 3] != 0) return 0;
    int64_t t = d[0] * e[0] + d[1] * e[1] + d[2] * e[2], l = e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
    return t >= 0 && t <= l * D;
}

/*
 * Triangles t, u (ids, integer points) overlap: some vertex of the polytope of (l, m) maps
 * to a point outside the hull of the common corners (none: any vertex; one: not that
 * point; two: off the segment); three common corners: overlap by definition.
 */
static int ref_overlap(const int32_t *t, const int64_t (*pt)[3], const int32_t *u,
                       const int64_t (*pu)[3])
{
    int common_t[3], k = 0;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            if (t[i] == u[j]) common_t[k++] = i;
    if (k == 3) return 1;
    int64_t A[5][6], b[5] = {0, 0, 0, 1, 1};
    for (int c = 0; c < 3; c++) {
        A[c][0] = pt[0][c], A[c][1] = pt[1][c], A[c][2] = pt[2][c];
        A[c][3] = -pu[0][c], A[c][4] = -pu[1][c], A[c][5] = -pu[2][c];
    }
    for (int j = 0; j < 6; j++) {
        A[3][j] = j < 3;
        A[4][j] = j >= 3;
    }
    for (int B = 1; B < 64; B++) {
        int col[6], r = 0;
        for (int j = 0; j < 6; j++)
            if (B >> j & 1) col[r++] = j;
        if (r > 5) continue;
        /* r rows making A_B square and regular */
        for (int R = 0; R < 32; R++) {
            int row[5], nr = 0;
            for (int i = 0; i < 5; i++)
                if (R >> i & 1) row[nr++] = i;
            if (nr != r) continue;
            int64_t M[5][5];
            for (int i = 0; i < r; i++)
                for (int j = 0; j < r; j++) M[i][j] = A[row[i]][col[j]];
            int64_t D = small_det(r, M);
            if (D == 0) continue;
            int64_t num[6] = {0};
            for (int j = 0; j < r; j++) {
                int64_t Mj[5][5];
                memcpy(Mj, M, sizeof Mj);
                for (int i = 0; i < r; i++) Mj[i][j] = b[row[i]];
                num[col[j]] = small_det(r, Mj);
            }
            if (D < 0) {
                D = -D;
                for (int j = 0; j < 6; j++) num[j] = -num[j];
            }
            int ok = 1; /* z = num / D >= 0 and every row holds */
            for (int j = 0; j < 6; j++) ok &= num[j] >= 0;
            for (int i = 0; i < 5 && ok; i++) {
                int64_t s = 0;
                for (int j = 0; j < 6; j++) s += A[i][j] * num[j];
                ok = s == b[i] * D;
            }
            if (ok) {
                int64_t X[3] = {0, 0, 0};
                for (int c = 0; c < 3; c++)
                    for (int i = 0; i < 3; i++) X[c] += num[i] * pt[i][c];
                if (k == 0) return 1;
                if (k == 1) {
                    const int64_t *v = pt[common_t[0]];
                    if (X[0] != v[0] * D || X[1] != v[1] * D || X[2] != v[2] * D) return 1;
                } else if (!ref_on_segment(X, D, pt[common_t[0]], pt[common_t[1]]))
                    return 1;
            }
            break; /* A_B has full column rank: one regular choice of rows is enough */
        }
    }
    return 0;
}

static int ref_collinear(const int64_t (*p)[3])
{
    for (int k = 0; k < 3; k++)
        if (ref_orient2d(p[0], p[1], p[2], k)) return 0;
    return 1;
}

/* overlap.c's predicate on integer points. */
static int lib_overlap(const int32_t *t, const int64_t (*pt)[3], const int32_t *u,
                       const int64_t (*pu)[3])
{
    double dt[3][3], du[3][3];
    const double *qt[3], *qu[3];
    for (int i = 0; i < 3; i++) {
        to_double(pt[i], dt[i]);
        to_double(pu[i], du[i]);
        qt[i] = dt[i];
        qu[i] = du[i];
    }
    return hbli_triangles_overlap(t, qt, u, qu);
}

TEST(triangle_pairs_brute_force)
{
    uint64_t s = 12345;
    int count[3][2] = {{0, 0}, {0, 0}, {0, 0}}, degenerate = 0;
    for (int it = 0; it < 30000; it++) {
        int k = it % 3, range = 1 + (int)(rng_next(&s) % 3);
        int64_t pt[3][3], pu[3][3];
        int32_t t[3] = {0, 1, 2}, u[3] = {3, 4, 5};
        for (int i = 0; i < 3; i++)
            for (int c = 0; c < 3; c++) {
                pt[i][c] = rnd_range(&s, 0, range);
                pu[i][c] = rnd_range(&s, 0, range);
            }
        /* k common corners, at random places in u */
        int slot[3] = {0, 1, 2};
        for (int i = 2; i > 0; i--) {
            int j = (int)(rng_next(&s) % (uint64_t)(i + 1)), x = slot[i];
            slot[i] = slot[j];
            slot[j] = x;
        }
        for (int i = 0; i < k; i++) {
            u[slot[i]] = t[i];
            memcpy(pu[slot[i]], pt[i], sizeof pt[i]);
        }
        int r = ref_overlap(t, (const int64_t(*)[3])pt, u, (const int64_t(*)[3])pu);
        int g = lib_overlap(t, (const int64_t(*)[3])pt, u, (const int64_t(*)[3])pu);
        int g2 = lib_overlap(u, (const int64_t(*)[3])pu, t, (const int64_t(*)[3])pt);
        CHECKF(g == g2, "not symmetric: case %d", it);
        if (k > 0 && (ref_collinear((const int64_t(*)[3])pt) || ref_collinear((const int64_t(*)[3])pu))) {
            /* a degenerate triangle with common corners: tested in part only, but what
             * is reported is an overlap */
            CHECKF(!g || r, "case %d (degenerate, %d common): reported, not an overlap", it, k);
            degenerate++;
            continue;
        }
        CHECKF(r == g, "case %d (%d common, range %d): reference %d, overlap.c %d", it, k, range, r, g);
        count[k][r]++;
    }
    for (int k = 0; k < 3; k++) CHECKF(count[k][0] > 100 && count[k][1] > 100, "k %d: %d / %d", k, count[k][0], count[k][1]);
    CHECK(degenerate > 0);
}

/* ---- crafted pairs, through hbl_layer_overlaps on hand-made layers ----------------------- */

/* A layer of inner quads only (no wall) over the given points. */
static int64_t overlaps_of(int n_nodes, const double *xyz, int n_quads, const int32_t *q)
{
    hbl_layer l;
    memset(&l, 0, sizeof l);
    l.n_nodes = n_nodes;
    l.xyz = (double *)xyz;
    l.n_inner = n_quads;
    l.inner_vtx = (int32_t *)q;
    int64_t n = -1;
    int32_t *pairs = NULL;
    hbl_diag d = {0};
    if (hbl_layer_overlaps(&l, &n, &pairs, &d) != HBL_OK) return -1;
    free(pairs);
    return n;
}

TEST(crafted_pairs)
{
    /* two unit squares in z = 0 sharing the edge (1, 2): flat, side by side: none */
    double flat[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 2, 0, 0, 2, 1, 0};
    int32_t side[] = {0, 1, 2, 3, 1, 4, 5, 2};
    CHECK(overlaps_of(6, flat, 2, side) == 0);
    /* the second folded back onto the first across the shared edge: coplanar fold */
    double fold[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0.5, 0, 0, 0.5, 1, 0};
    CHECK(overlaps_of(6, fold, 2, side) == 1);
    /* folded to 90 degrees: meet along the edge only */
    double bent[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 1, 0, 1, 1, 1, 1};
    CHECK(overlaps_of(6, bent, 2, side) == 0);
    /* sharing node 0 only, in different planes, not crossing: none */
    double star[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 1, -1, 0, 1, -1, 0, 0};
    int32_t at0[] = {0, 1, 2, 3, 0, 4, 5, 6};
    CHECK(overlaps_of(7, star, 2, at0) == 0);
    /* sharing node 0 and crossing beyond it: the second quad dips through the first */
    double pierce[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0.5, 0.5, 1, 0.7, 0.3, -1, 0.2, 0.2, -1};
    CHECK(overlaps_of(7, pierce, 2, at0) == 1);
    /* sharing node 0, coplanar, overlapping in the angle at 0 (a fold around a node) */
    double node_fold[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0.5, 0.2, 0, 0.8, 0.9, 0, 0.1, 0.6, 0};
    CHECK(overlaps_of(7, node_fold, 2, at0) == 1);
    /* no common node, touching at a corner only: overlap (contact) */
    double touch[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 1, 1, 0, 2, 1, 0.5, 2, 2, 0.5, 1, 2, 0};
    int32_t apart[] = {0, 1, 2, 3, 4, 5, 6, 7};
    CHECK(overlaps_of(8, touch, 2, apart) == 1);
    /* the same moved by one ulp away: none */
    double touch2[24];
    memcpy(touch2, touch, sizeof touch);
    for (int i = 12; i < 24; i += 3) touch2[i] = nextafter(touch2[i], 3.0);
    CHECK(overlaps_of(8, touch2, 2, apart) == 0);
    /* no common node, crossing exactly along an edge of the other (the slab's case): a
     * vertical quad whose bottom edge lies on the diagonal 0-2 of the first */
    double along[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0.25, 0.25, -1, 0.75, 0.75, -1, 0.75, 0.75, 1, 0.25, 0.25, 1};
    CHECK(overlaps_of(8, along, 2, apart) == 1);
    /* coplanar overlapping, no common node */
    double copl[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0.5, 0.5, 0, 1.5, 0.5, 0, 1.5, 1.5, 0, 0.5, 1.5, 0};
    CHECK(overlaps_of(8, copl, 2, apart) == 1);
}

/* ---- layers: brute force over all pairs on coarse lattices -------------------------------- */

/* Quad pair reference: 1 overlap, 0 none, -1 undecided (a degenerate triangle with common
 * corners whose parts away from them the reference does not isolate). */
static int ref_quads(const int64_t (*P)[3], const int32_t *a, const int32_t *b)
{
    static const int split[2][3] = {{0, 1, 2}, {0, 2, 3}};
    int undecided = 0;
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2; j++) {
            int32_t t[3], u[3];
            int64_t pt[3][3], pu[3][3];
            int common = 0;
            for (int k = 0; k < 3; k++) {
                t[k] = a[split[i][k]];
                u[k] = b[split[j][k]];
                memcpy(pt[k], P[t[k]], sizeof pt[k]);
                memcpy(pu[k], P[u[k]], sizeof pu[k]);
            }
            for (int x = 0; x < 3; x++)
                for (int y = 0; y < 3; y++) common += t[x] == u[y];
            int r = ref_overlap(t, (const int64_t(*)[3])pt, u, (const int64_t(*)[3])pu);
            if (r) return 1;
            if (common && common < 3 &&
                (ref_collinear((const int64_t(*)[3])pt) || ref_collinear((const int64_t(*)[3])pu)))
                undecided = 1;
        }
    return undecided ? -1 : 0;
}

static int has_pair(int64_t n, const int32_t *pairs, int32_t a, int32_t b)
{
    int64_t lo = 0, hi = n - 1;
    while (lo <= hi) {
        int64_t m = (lo + hi) / 2;
        const int32_t *p = pairs + 2 * m;
        if (p[0] == a && p[1] == b) return 1;
        if (p[0] < a || (p[0] == a && p[1] < b)) lo = m + 1;
        else hi = m - 1;
    }
    return 0;
}

/* The topology of a cube's layer (solved valences: n_e = 1 on the ridges), wall nodes
 * scaled to integers, inner nodes at random lattice points near their places;
 * hbl_layer_overlaps against the reference on every pair. */
TEST(random_layers_brute_force)
{
    hbl_soup soup;
    tm_cube(&soup, 2);
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.no_geometry = 1;
    hbl_mesh_result res;
    hbl_diag d = {0};
    CHECK(hbl_mesh_soup(&soup, "cube", &o, &res, &d) == HBL_OK);
    hbl_soup_free(&soup);
    hbl_layer *l = &res.layer;
    int64_t ns = (int64_t)l->nv + l->ne + l->nf;
    CHECK(l->n_inner > 0);
    int shared = 0; /* Q_I corners that are wall nodes: none (overlap.c's header) */
    for (int64_t i = 0; i < 4 * l->n_inner; i++) shared += l->inner_vtx[i] < ns;
    CHECK(shared == 0);
    int64_t (*P)[3] = malloc((size_t)l->n_nodes * sizeof *P);
    double *orig = malloc((size_t)l->n_nodes * 3 * sizeof(double));
    memcpy(orig, l->xyz, (size_t)l->n_nodes * 3 * sizeof(double));
    uint64_t s = 777;
    int64_t found = 0, checked = 0, undecided = 0;
    for (int trial = 0; trial < 6; trial++) {
        int64_t scale = 4, jitter = trial < 2 ? 0 : trial < 4 ? 1 : 2;
        for (int64_t v = 0; v < l->n_nodes; v++)
            for (int c = 0; c < 3; c++) {
                int64_t x = (int64_t)lround(orig[3 * v + c] * (double)scale);
                if (v >= ns) x += rnd_range(&s, -jitter, jitter);
                P[v][c] = x;
                l->xyz[3 * v + c] = (double)x;
            }
        int64_t n;
        int32_t *pairs;
        CHECK(hbl_layer_overlaps(l, &n, &pairs, &d) == HBL_OK);
        for (int64_t i = 1; i < n; i++) /* sorted, no repeats */
            CHECK(pairs[2 * i - 2] < pairs[2 * i] ||
                  (pairs[2 * i - 2] == pairs[2 * i] && pairs[2 * i - 1] < pairs[2 * i + 1]));
        int64_t nq = l->n_wall + l->n_inner;
        for (int64_t a = 0; a < nq; a++)
            for (int64_t b = a + 1; b < nq; b++) {
                if (b < l->n_wall) continue; /* wall pairs are not tested */
                const int32_t *qa = a < l->n_wall ? l->wall_vtx + 4 * a : l->inner_vtx + 4 * (a - l->n_wall);
                const int32_t *qb = l->inner_vtx + 4 * (b - l->n_wall);
                int r = ref_quads((const int64_t(*)[3])P, qa, qb);
                int g = has_pair(n, pairs, (int32_t)a, (int32_t)b);
                if (r < 0) {
                    undecided++;
                    continue;
                }
                CHECKF(r == g, "trial %d: quads %lld, %lld: reference %d, overlap.c %d", trial,
                       (long long)a, (long long)b, r, g);
                checked++;
                found += r;
            }
        free(pairs);
    }
    CHECK(found > 0 && checked > found);
    (void)undecided;
    memcpy(l->xyz, orig, (size_t)l->n_nodes * 3 * sizeof(double));
    free(P);
    free(orig);
    hbl_mesh_result_free(&res);
}

/* ---- nodes outside the volume ------------------------------------------------------------ */

/* The L-block (voxels (0,0), (1,0), (0,1) of a 2 x 2 x 1 grid): its layer's inner nodes
 * moved to random points of the half-integer lattice of [-1, 3]^2 x [-1, 2], many on the
 * wall, its edges and vertex lines; outside iff not strictly inside, by voxel lookup. */
static int lblock_filled(int x, int y, int z)
{
    return x >= 0 && y >= 0 && z == 0 && x < 2 && y < 2 && !(x == 1 && y == 1);
}

static int ref_strictly_inside(const double *p) /* p on the half-integer lattice */
{
    /* every voxel whose closed cube holds p must be filled */
    int lo[3], hi[3];
    for (int c = 0; c < 3; c++) {
        double f = floor(p[c]);
        lo[c] = (int)f - (p[c] == f);
        hi[c] = (int)f;
    }
    for (int x = lo[0]; x <= hi[0]; x++)
        for (int y = lo[1]; y <= hi[1]; y++)
            for (int z = lo[2]; z <= hi[2]; z++)
                if (!lblock_filled(x, y, z)) return 0;
    return 1;
}

TEST(outside_nodes_lattice)
{
    hbl_soup soup;
    tm_lblock(&soup, 2);
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.no_geometry = 1;
    o.extrude = 1;
    hbl_mesh_result res;
    hbl_diag d = {0};
    CHECK(hbl_mesh_soup(&soup, "lblock", &o, &res, &d) == HBL_OK);
    hbl_soup_free(&soup);
    hbl_layer *l = &res.layer;
    int64_t ns = (int64_t)l->nv + l->ne + l->nf;
    int64_t n;
    int32_t *out;
    CHECK(hbl_layer_outside_nodes(l, &n, &out, &d) == HBL_OK);
    CHECKF(n == 0, "provisional extrusion: %lld nodes outside", (long long)n);
    free(out);
    uint64_t s = 4242;
    int64_t outside = 0, inside = 0;
    for (int trial = 0; trial < 20; trial++) {
        for (int64_t v = ns; v < l->n_nodes; v++)
            for (int c = 0; c < 3; c++)
                l->xyz[3 * v + c] = 0.5 * (double)rnd_range(&s, -2, c == 2 ? 4 : 6);
        CHECK(hbl_layer_outside_nodes(l, &n, &out, &d) == HBL_OK);
        int64_t j = 0;
        for (int64_t v = ns; v < l->n_nodes; v++) {
            int listed = j < n && out[j] == v;
            j += listed;
            int ref = !ref_strictly_inside(l->xyz + 3 * v);
            CHECKF(listed == ref, "trial %d node %lld at (%g %g %g): reference %d, listed %d",
                   trial, (long long)v, l->xyz[3 * v], l->xyz[3 * v + 1], l->xyz[3 * v + 2], ref,
                   listed);
            outside += ref;
            inside += !ref;
        }
        CHECK(j == n);
        free(out);
    }
    CHECK(outside > 0 && inside > 0);
    hbl_mesh_result_free(&res);
}

/* ---- built layers ---------------------------------------------------------------------------- */

/* Build and place (no untangling, no thinning rounds) the layer of soup with thickness H. */
static int placed_layer(hbl_soup *soup, double H, hbl_mesh_result *res)
{
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.geometry.thickness = H;
    o.geometry.max_retries = -1;
    o.geometry.no_untangle = 1;
    o.geometry.no_overlaps = 1;
    o.geometry.no_proximity = 1; /* the layer must be too thick: these tests detect it */
    hbl_diag d = {0};
    hbl_status st = hbl_mesh_soup(soup, "t", &o, res, &d);
    hbl_soup_free(soup);
    return st == HBL_OK;
}

/* Float check of the kind the grid check did: an edge strictly crossing the interior of
 * the other triangle, with a relative margin; every pair it finds must be reported. */
static int strictly_crosses(const double *p, const double *q, const double *a, const double *b,
                            const double *c)
{
    long double e1[3], e2[3], dd[3], h[3], sv[3], qv[3];
    for (int k = 0; k < 3; k++) {
        e1[k] = (long double)b[k] - a[k];
        e2[k] = (long double)c[k] - a[k];
        dd[k] = (long double)q[k] - p[k];
        sv[k] = (long double)p[k] - a[k];
    }
    h[0] = dd[1] * e2[2] - dd[2] * e2[1];
    h[1] = dd[2] * e2[0] - dd[0] * e2[2];
    h[2] = dd[0] * e2[1] - dd[1] * e2[0];
    long double det = e1[0] * h[0] + e1[1] * h[1] + e1[2] * h[2];
    long double scale = sqrtl((e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]) *
                              (e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2]) *
                              (dd[0] * dd[0] + dd[1] * dd[1] + dd[2] * dd[2]));
    if (!(fabsl(det) > 1e-9L * scale)) return 0; /* nearly parallel: no verdict */
    long double uu = (sv[0] * h[0] + sv[1] * h[1] + sv[2] * h[2]) / det;
    qv[0] = sv[1] * e1[2] - sv[2] * e1[1];
    qv[1] = sv[2] * e1[0] - sv[0] * e1[2];
    qv[2] = sv[0] * e1[1] - sv[1] * e1[0];
    long double vv = (dd[0] * qv[0] + dd[1] * qv[1] + dd[2] * qv[2]) / det;
    long double tt = (e2[0] * qv[0] + e2[1] * qv[1] + e2[2] * qv[2]) / det;
    const long double eps = 1e-9L;
    return uu > eps && vv > eps && uu + vv < 1 - eps && tt > eps && tt < 1 - eps;
}

static int quads_strictly_cross(const double *xyz, const int32_t *a, const int32_t *b)
{
    static const int split[2][3] = {{0, 1, 2}, {0, 2, 3}};
    for (int i = 0; i < 4; i++) /* as the old check: quads sharing a node are not judged */
        for (int j = 0; j < 4; j++)
            if (a[i] == b[j]) return 0;
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2; j++)
            for (int e = 0; e < 3; e++) {
                const double *t[3], *u[3];
                for (int k = 0; k < 3; k++) {
                    t[k] = xyz + 3 * (int64_t)a[split[i][k]];
                    u[k] = xyz + 3 * (int64_t)b[split[j][k]];
                }
                if (strictly_crosses(t[e], t[(e + 1) % 3], u[0], u[1], u[2]) ||
                    strictly_crosses(u[e], u[(e + 1) % 3], t[0], t[1], t[2]))
                    return 1;
            }
    return 0;
}

/* Every strict crossing (float, margin) of quads sharing no node is a reported pair. */
static void check_strict_subset(const hbl_layer *l, int64_t n, const int32_t *pairs)
{
    int64_t nq = l->n_wall + l->n_inner, missed = 0;
    for (int64_t a = 0; a < nq; a++)
        for (int64_t b = a + 1; b < nq; b++) {
            if (b < l->n_wall) continue;
            const int32_t *qa = a < l->n_wall ? l->wall_vtx + 4 * a : l->inner_vtx + 4 * (a - l->n_wall);
            const int32_t *qb = l->inner_vtx + 4 * (b - l->n_wall);
            if (quads_strictly_cross(l->xyz, qa, qb) && !has_pair(n, pairs, (int32_t)a, (int32_t)b)) {
                if (!missed++) {
                    printf("  missed %lld %lld:\n", (long long)a, (long long)b);
                    for (int k = 0; k < 8; k++) {
                        const double *x = l->xyz + 3 * (int64_t)(k < 4 ? qa[k] : qb[k - 4]);
                        printf("    %d %.17g %.17g %.17g\n", k < 4 ? qa[k] : qb[k - 4], x[0], x[1], x[2]);
                    }
                }
            }
        }
    CHECKF(missed == 0, "%lld strictly crossing pairs not reported", (long long)missed);
}

TEST(thin_slab)
{
    const double thick[2] = {1.0 / 50, 1.0 / 1000};
    for (int i = 0; i < 2; i++) {
        hbl_soup soup;
        int n[3] = {4, 4, 1};
        tm_box(&soup, 1, 1, thick[i], n);
        hbl_mesh_result res;
        CHECK(placed_layer(&soup, 0.5, &res));
        hbl_layer *l = &res.layer;
        hbl_diag d = {0};
        int64_t no, nout;
        int32_t *pairs, *out;
        CHECK(hbl_layer_overlaps(l, &no, &pairs, &d) == HBL_OK);
        CHECK(hbl_layer_outside_nodes(l, &nout, &out, &d) == HBL_OK);
        /* a layer 25 to 500 times thicker than the slab crosses it */
        CHECKF(no > 0, "slab %g: %lld overlaps", thick[i], (long long)no);
        check_strict_subset(l, no, pairs);
        /* outside nodes: exactly those not strictly inside the box */
        int64_t ns = (int64_t)l->nv + l->ne + l->nf, j = 0, ref_n = 0;
        for (int64_t v = ns; v < l->n_nodes; v++) {
            const double *p = l->xyz + 3 * v;
            int ref = !(p[0] > 0 && p[0] < 1 && p[1] > 0 && p[1] < 1 && p[2] > 0 && p[2] < thick[i]);
            int listed = j < nout && out[j] == v;
            j += listed;
            CHECK(ref == listed);
            ref_n += ref;
        }
        CHECKF(ref_n > 0, "slab %g: no node outside", thick[i]);
        free(pairs);
        free(out);
        hbl_mesh_result_free(&res);
    }
}

TEST(nearly_touching_components)
{
    /* two cubes 1e-9 apart, a thin layer: nothing overlaps, nothing leaves (the walls
     * face each other across the gap) */
    hbl_soup soup;
    tm_two_cubes(&soup, 1e-9, 2);
    hbl_mesh_result res;
    CHECK(placed_layer(&soup, 0.05, &res));
    hbl_diag d = {0};
    int64_t no, nout;
    int32_t *pairs, *out;
    CHECK(hbl_layer_overlaps(&res.layer, &no, &pairs, &d) == HBL_OK);
    CHECK(hbl_layer_outside_nodes(&res.layer, &nout, &out, &d) == HBL_OK);
    CHECKF(no == 0 && nout == 0, "two cubes: %lld overlaps, %lld outside", (long long)no, (long long)nout);
    free(pairs);
    free(out);
    hbl_mesh_result_free(&res);
    /* a cavity 1e-3 below the top wall, layer 0.05: the cavity's layer goes through the
     * plate above it and the cube's layer into the cavity */
    tm_cavity_near_wall(&soup, 1e-3, 2);
    CHECK(placed_layer(&soup, 0.05, &res));
    CHECK(hbl_layer_overlaps(&res.layer, &no, &pairs, &d) == HBL_OK);
    CHECK(hbl_layer_outside_nodes(&res.layer, &nout, &out, &d) == HBL_OK);
    CHECKF(no > 0 && nout > 0, "cavity: %lld overlaps, %lld outside", (long long)no, (long long)nout);
    check_strict_subset(&res.layer, no, pairs);
    free(pairs);
    free(out);
    hbl_mesh_result_free(&res);
    /* the same cavity 0.2 below: a layer of 0.05 fits */
    tm_cavity_near_wall(&soup, 0.2, 2);
    CHECK(placed_layer(&soup, 0.05, &res));
    CHECK(hbl_layer_overlaps(&res.layer, &no, &pairs, &d) == HBL_OK);
    CHECK(hbl_layer_outside_nodes(&res.layer, &nout, &out, &d) == HBL_OK);
    CHECKF(no == 0 && nout == 0, "cavity 0.2: %lld overlaps, %lld outside", (long long)no, (long long)nout);
    free(pairs);
    free(out);
    hbl_mesh_result_free(&res);
}

/* ---- inverted: a corner determinant of exactly 0 ------------------------------------------- */

TEST(zero_determinant_is_inverted)
{
    /* unit-ish hexes on a dyadic lattice; in three of four, one corner moved onto the
     * plane of its three neighbours (to n1 / 2 + n2 / 4 + n3 / 4), so that its determinant
     * is exactly 0 while the rounded evaluation often says otherwise */
    static const int corner[8][4] = {{0, 1, 3, 4}, {1, 2, 0, 5}, {2, 3, 1, 6}, {3, 0, 2, 7},
                                     {4, 7, 5, 0}, {5, 4, 6, 1}, {6, 5, 7, 2}, {7, 6, 4, 3}};
    static const int cube[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                                   {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
    enum { NH = 400 };
    double *xyz = malloc(NH * 24 * sizeof(double));
    int32_t *hv = malloc(NH * 8 * sizeof(int32_t));
    uint64_t s = 99;
    const int64_t unit = INT64_C(1) << 40; /* coordinates m / 2^40 */
    int64_t ref_inverted = 0, float_missed = 0;
    for (int h = 0; h < NH; h++) {
        int64_t P[8][3];
        for (int i = 0; i < 8; i++)
            for (int c = 0; c < 3; c++)
                P[i][c] = 4 * (cube[i][c] * (unit / 4) + rnd_range(&s, -(unit >> 6), unit >> 6));
        int c0 = (int)(rng_next(&s) % 8);
        const int *cc = corner[c0];
        if (h % 4)
            for (int c = 0; c < 3; c++)
                P[cc[0]][c] = P[cc[1]][c] / 2 + P[cc[2]][c] / 4 + P[cc[3]][c] / 4;
        int inv = 0, fl = 0;
        for (int k = 0; k < 8; k++) {
            const int *q = corner[k];
            int r = ref_orient3d(P[q[0]], P[q[1]], P[q[2]], P[q[3]]);
            if (r <= 0) inv = 1;
        }
        for (int i = 0; i < 8; i++) {
            for (int c = 0; c < 3; c++) xyz[24 * h + 3 * i + c] = (double)P[i][c] / (double)unit;
            hv[8 * h + i] = 8 * h + i;
        }
        fl = tm_hex_inverted(xyz, hv + 8 * h); /* the rounded determinant */
        ref_inverted += inv;
        float_missed += inv && !fl;
        double p[8][3];
        for (int i = 0; i < 8; i++)
            for (int c = 0; c < 3; c++) p[i][c] = xyz[24 * h + 3 * i + c];
        hbl_hex_quality_info qi;
        hbl_hex_quality((const double(*)[3])p, &qi);
        CHECKF((qi.min_det <= 0) == inv, "hex %d: min_det %g, exact inverted %d", h, qi.min_det, inv);
        if (inv) CHECK(qi.min_sj <= 0 && qi.min_sicn <= 0 && hbl_hex_sicn((const double(*)[3])p) <= 0);
        double det[8];
        hbl_hex_corner_dets((const double(*)[3])p, det);
        for (int k = 0; k < 8; k++) {
            const int *q = corner[k];
            int r = ref_orient3d(P[q[0]], P[q[1]], P[q[2]], P[q[3]]);
            CHECK((det[k] > 0) - (det[k] < 0) == r);
        }
    }
    hbl_mesh_quality mq;
    hbl_mesh_hex_quality(xyz, NH, hv, &mq);
    CHECKF(mq.n_inverted == ref_inverted, "%lld inverted, exact count %lld", (long long)mq.n_inverted,
           (long long)ref_inverted);
    CHECK(ref_inverted >= NH / 2 && float_missed > 0);
    printf("  zero determinants: %lld inverted hexes, %lld of them missed by the rounded "
           "determinant\n", (long long)ref_inverted, (long long)float_missed);
    free(xyz);
    free(hv);
}

/* ---- scale: a small slab far from a fine sphere-like box ----------------------------------- */

TEST(slab_beside_fine_far_component)
{
    /* 20 x 20 x 20 split far-away cube (9600 faces) of edge 0.02 and the thin slab: the
     * old grid sized its cells from the tiny quads; the trees do not care */
    hbl_soup soup;
    memset(&soup, 0, sizeof soup);
    tm_builder b = {&soup, 0, 0, 0, 0};
    int ns[3] = {4, 4, 1}, nc[3] = {20, 20, 20};
    double lo1[3] = {0, 0, 0}, hi1[3] = {1, 1, 0.001};
    double lo2[3] = {100, 0, 0}, hi2[3] = {100.02, 0.02, 0.02};
    tm_box_add(&b, lo1, hi1, ns, 0, 1);
    tm_box_add(&b, lo2, hi2, nc, 0, 2);
    hbl_mesh_result res;
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.extrude = 1;
    o.geometry.thickness_ratio = 0.3;
    o.geometry.max_retries = -1;
    o.geometry.no_untangle = 1;
    o.geometry.no_overlaps = 1;
    o.geometry.no_proximity = 1; /* the slab's layer must be too thick */
    hbl_diag d = {0};
    CHECK(hbl_mesh_soup(&soup, "t", &o, &res, &d) == HBL_OK);
    hbl_soup_free(&soup);
    /* the slab's layer with H = 0.3 x its edges crosses it */
    double t0 = hbli_now();
    int64_t no, nout;
    int32_t *pairs, *out;
    CHECK(hbl_layer_overlaps(&res.layer, &no, &pairs, &d) == HBL_OK);
    double t1 = hbli_now();
    CHECK(hbl_layer_outside_nodes(&res.layer, &nout, &out, &d) == HBL_OK);
    double t2 = hbli_now();
    CHECK(no > 0 && nout > 0);
    int64_t nq = res.layer.n_wall + res.layer.n_inner;
    printf("  %lld quads: overlaps %.3f s (%lld pairs), outside nodes %.3f s (%lld)\n",
           (long long)nq, t1 - t0, (long long)no, t2 - t1, (long long)nout);
    CHECK(t1 - t0 < 5 && t2 - t1 < 5); /* generous: a shared, loaded machine */
    free(pairs);
    free(out);
    hbl_mesh_result_free(&res);
}

/* ---- high-valence nodes: the star rules give the pairs of the plain box test --------- */

/* A drum: two fans of m triangles (top z = h, bottom z = 0) and m side quads; its centre
 * vertices have valence m, their layer a star of 2 m triangles on Q_s and on Q_I. */
static void drum_soup(hbl_soup *s, int m, double h)
{
    memset(s, 0, sizeof *s);
    s->n_points = 2 * m + 2;
    s->xyz = malloc((size_t)s->n_points * 3 * sizeof(double));
    s->n_faces = 3 * m;
    s->face_off = malloc(((size_t)s->n_faces + 1) * sizeof(int64_t));
    s->face_vtx = malloc((size_t)m * 10 * sizeof(int32_t));
    for (int z = 0; z < 2; z++)
        for (int k = 0; k < m; k++) {
            double a = 2 * 3.14159265358979323846 * k / m;
            double *p = s->xyz + 3 * (z * m + k);
            p[0] = cos(a);
            p[1] = sin(a);
            p[2] = z ? h : 0;
        }
    double *c = s->xyz + 3 * 2 * m;
    c[0] = c[1] = c[2] = 0;
    c[3] = c[4] = 0;
    c[5] = h;
    int64_t o = 0, f = 0;
    for (int k = 0; k < m; k++) {
        int j = (k + 1) % m;
        int32_t bot[3] = {j, k, 2 * m}, top[3] = {m + k, m + j, 2 * m + 1},
                side[4] = {k, j, m + j, m + k};
        s->face_off[f++] = o;
        for (int i = 0; i < 3; i++) s->face_vtx[o++] = bot[i];
        s->face_off[f++] = o;
        for (int i = 0; i < 3; i++) s->face_vtx[o++] = top[i];
        s->face_off[f++] = o;
        for (int i = 0; i < 4; i++) s->face_vtx[o++] = side[i];
    }
    s->face_off[f] = o;
}

TEST(stars_same_pairs_as_boxes)
{
    hbl_soup soup;
    drum_soup(&soup, 160, 1.0);
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.no_geometry = 1;
    o.extrude = 1;
    hbl_mesh_result res;
    hbl_diag d = {0};
    CHECK(hbl_mesh_soup(&soup, "drum", &o, &res, &d) == HBL_OK);
    hbl_soup_free(&soup);
    hbl_layer *l = &res.layer;
    double *orig = malloc((size_t)l->n_nodes * 3 * sizeof(double));
    memcpy(orig, l->xyz, (size_t)l->n_nodes * 3 * sizeof(double));
    int64_t ns = (int64_t)l->nv + l->ne + l->nf;
    uint64_t seed = 4242;
    int64_t total = 0;
    /* the layer as built, then inner nodes jittered more and more (folds around the
     * centres, contacts with the wall), continuous and on a coarse lattice */
    for (int trial = 0; trial < 8; trial++) {
        double amp = trial == 0 ? 0 : 0.02 * (double)(1 << (trial / 2));
        for (int64_t v = ns; v < l->n_nodes; v++)
            for (int c = 0; c < 3; c++) {
                double x = orig[3 * v + c] + amp * (double)rnd_range(&seed, -1000, 1000) / 1000;
                if (trial % 2) x = round(x * 16) / 16;
                l->xyz[3 * v + c] = x;
            }
        int64_t n1, n2;
        int32_t *p1, *p2;
        CHECK(hbl_layer_overlaps(l, &n1, &p1, &d) == HBL_OK);
        CHECK(hbli_layer_overlaps_reference(l, &n2, &p2, &d) == HBL_OK);
        CHECKF(n1 == n2, "trial %d: %lld pairs, the box test %lld", trial, (long long)n1,
               (long long)n2);
        if (n1 == n2 && n1 > 0) CHECK(!memcmp(p1, p2, (size_t)n1 * 2 * sizeof(int32_t)));
        total += n2;
        free(p1);
        free(p2);
    }
    CHECK(total > 0); /* the jitter made overlaps, some of them inside the stars */
    memcpy(l->xyz, orig, (size_t)l->n_nodes * 3 * sizeof(double));
    free(orig);
    hbl_mesh_result_free(&res);
}

/* A cone over an m-gon: an apex fan of m sliver triangles and one m-gon base (split
 * into m quads around its face node), the two centres of a fan of valence m. */
static void cone_soup(hbl_soup *s, int m)
{
    memset(s, 0, sizeof *s);
    s->n_points = m + 1;
    s->xyz = malloc((size_t)s->n_points * 3 * sizeof(double));
    s->n_faces = m + 1;
    s->face_off = malloc(((size_t)s->n_faces + 1) * sizeof(int64_t));
    s->face_vtx = malloc((size_t)m * 4 * sizeof(int32_t));
    s->xyz[0] = s->xyz[1] = 0;
    s->xyz[2] = 1;
    for (int k = 0; k < m; k++) {
        double a = 2 * 3.14159265358979323846 * k / m;
        s->xyz[3 * (k + 1)] = cos(a);
        s->xyz[3 * (k + 1) + 1] = sin(a);
        s->xyz[3 * (k + 1) + 2] = 0;
    }
    int64_t o = 0;
    for (int k = 0; k < m; k++) {
        s->face_off[k] = o;
        s->face_vtx[o++] = 0;
        s->face_vtx[o++] = 1 + k;
        s->face_vtx[o++] = 1 + (k + 1) % m;
    }
    s->face_off[m] = o;
    for (int k = m - 1; k >= 0; k--) s->face_vtx[o++] = 1 + k;
    s->face_off[m + 1] = o;
}

/* Nodes outside by the +x ray against every wall triangle (no tree, no pieces). */
static int64_t brute_outside(const hbl_layer *l, uint8_t *out)
{
    int64_t ns = (int64_t)l->nv + l->ne + l->nf, n = 0;
    static const int split[2][3] = {{0, 1, 2}, {0, 2, 3}};
    for (int64_t v = ns; v < l->n_nodes; v++) {
        int crossings = 0, on_wall = 0;
        for (int64_t q = 0; q < l->n_wall && !on_wall; q++)
            for (int i = 0; i < 2; i++) {
                const int32_t *w = l->wall_vtx + 4 * q;
                hbli_ray_triangle(l->xyz + 3 * v, l->xyz + 3 * (int64_t)w[split[i][0]],
                                  l->xyz + 3 * (int64_t)w[split[i][1]],
                                  l->xyz + 3 * (int64_t)w[split[i][2]], &crossings, &on_wall);
            }
        out[v - ns] = (uint8_t)(on_wall || crossings % 2 == 0);
        n += out[v - ns];
    }
    return n;
}

/* Fans of valence 300 (issue 15 item 6): the frames of the overlap candidates and the
 * wall pieces of the rays give what the plain box test and the brute-force rays give,
 * on the layer as built and jittered into folds, crossings of the wall and nodes outside;
 * and a real overlap is found: one inner node of the apex fan pushed through the base. */
TEST(fan_cone_same_as_brute_force)
{
    hbl_soup soup;
    cone_soup(&soup, 300);
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.no_geometry = 1;
    o.extrude = 1;
    hbl_mesh_result res;
    hbl_diag d = {0};
    CHECK(hbl_mesh_soup(&soup, "cone", &o, &res, &d) == HBL_OK);
    hbl_soup_free(&soup);
    hbl_layer *l = &res.layer;
    double *orig = malloc((size_t)l->n_nodes * 3 * sizeof(double));
    memcpy(orig, l->xyz, (size_t)l->n_nodes * 3 * sizeof(double));
    int64_t ns = (int64_t)l->nv + l->ne + l->nf;
    uint8_t *ref = malloc((size_t)(l->n_nodes - ns + 1));
    uint64_t seed = 777;
    int64_t total = 0, total_out = 0;
    for (int trial = 0; trial < 6; trial++) {
        double amp = trial == 0 ? 0 : 0.01 * (double)(1 << trial);
        for (int64_t v = ns; v < l->n_nodes; v++)
            for (int c = 0; c < 3; c++) {
                double x = orig[3 * v + c] + amp * (double)rnd_range(&seed, -1000, 1000) / 1000;
                if (trial % 2) x = round(x * 32) / 32;
                l->xyz[3 * v + c] = x;
            }
        int64_t n1, n2, no;
        int32_t *p1, *p2, *out;
        CHECK(hbl_layer_overlaps(l, &n1, &p1, &d) == HBL_OK);
        CHECK(hbli_layer_overlaps_reference(l, &n2, &p2, &d) == HBL_OK);
        CHECKF(n1 == n2, "trial %d: %lld pairs, the box test %lld", trial, (long long)n1,
               (long long)n2);
        if (n1 == n2 && n1 > 0) CHECK(!memcmp(p1, p2, (size_t)n1 * 2 * sizeof(int32_t)));
        CHECK(hbl_layer_outside_nodes(l, &no, &out, &d) == HBL_OK);
        int64_t nr = brute_outside(l, ref), j = 0, bad = 0;
        for (int64_t v = ns; v < l->n_nodes; v++) {
            int listed = j < no && out[j] == v;
            j += listed;
            bad += listed != ref[v - ns];
        }
        CHECKF(bad == 0 && no == nr, "trial %d: %lld nodes disagree (%lld listed, %lld)", trial,
               (long long)bad, (long long)no, (long long)nr);
        total += n2;
        total_out += nr;
        free(p1);
        free(p2);
        free(out);
    }
    CHECK(total > 0 && total_out > 0); /* the jitter made overlaps and outside nodes */
    /* the layer as built, then the inner node above the base's face node pushed 2 below it:
     * its quads cross the base (Q_s) and the nodes is outside */
    memcpy(l->xyz, orig, (size_t)l->n_nodes * 3 * sizeof(double));
    int64_t c = -1;
    for (int64_t v = ns; v < l->n_nodes; v++)
        if (fabs(l->xyz[3 * v]) < 1e-9 && fabs(l->xyz[3 * v + 1]) < 1e-9 && l->xyz[3 * v + 2] < 0.5)
            c = v;
    CHECK(c >= 0);
    if (c >= 0) {
        l->xyz[3 * c + 2] = -2;
        int64_t n1, no;
        int32_t *p1, *out;
        CHECK(hbl_layer_overlaps(l, &n1, &p1, &d) == HBL_OK);
        int wall_pair = 0;
        for (int64_t k = 0; k < n1; k++) wall_pair |= p1[2 * k] < l->n_wall;
        CHECKF(n1 > 0 && wall_pair, "%lld pairs, none with the wall", (long long)n1);
        CHECK(hbl_layer_outside_nodes(l, &no, &out, &d) == HBL_OK);
        int found = 0;
        for (int64_t k = 0; k < no; k++) found |= out[k] == c;
        CHECK(found);
        free(p1);
        free(out);
    }
    memcpy(l->xyz, orig, (size_t)l->n_nodes * 3 * sizeof(double));
    free(orig);
    free(ref);
    hbl_mesh_result_free(&res);
}

/* ---- threads (hbl_parallel) ------------------------------------------------------------- */

/* A host runner that runs the tasks backwards on its one thread: the order must not matter. */
static void backwards(void *host, int64_t n, hbl_task_fn task, void *user)
{
    int *calls = host;
    (*calls)++;
    for (int64_t i = n - 1; i >= 0; i--) task(user, i);
}

/* The contacts of l with the plain call, 1 and 3 of hexbl's threads and the backwards
 * runner: the same pairs and the same nodes bit for bit. Returns the pairs + nodes. */
static int64_t same_contacts(const hbl_layer *l, const char *what, int *calls)
{
    hbl_diag d = {0};
    int64_t n0, m0;
    int32_t *p0, *o0;
    CHECK(hbl_layer_overlaps(l, &n0, &p0, &d) == HBL_OK);
    CHECK(hbl_layer_outside_nodes(l, &m0, &o0, &d) == HBL_OK);
    for (int run = 0; run < 3; run++) {
        hbl_parallel par = {run == 0 ? 1 : 3, NULL, NULL};
        if (run == 2) {
            par.threads = 0;
            par.run = backwards;
            par.host = calls;
        }
        int64_t n, m;
        int32_t *p, *o;
        CHECK(hbl_layer_overlaps_parallel(l, &par, &n, &p, &d) == HBL_OK);
        CHECK(hbl_layer_outside_nodes_parallel(l, &par, &m, &o, &d) == HBL_OK);
        CHECKF(n == n0 && (n == 0 || !memcmp(p, p0, (size_t)n * 2 * sizeof(int32_t))),
               "%s, run %d: %lld pairs, not the same %lld", what, run, (long long)n,
               (long long)n0);
        CHECKF(m == m0 && (m == 0 || !memcmp(o, o0, (size_t)m * sizeof(int32_t))),
               "%s, run %d: %lld nodes outside, not the same %lld", what, run, (long long)m,
               (long long)m0);
        free(p);
        free(o);
    }
    free(p0);
    free(o0);
    return n0 + m0;
}

/* Overlaps and outside nodes (the parallel pieces: tree-walk jobs, chunks of Q_I quads
 * and of nodes) do not depend on the runner: a thin slab whose layer is 25 times too
 * thick (18424 Q_I quads, 18426 inner nodes: several chunks of each), as placed
 * and jittered on a lattice (touching contacts everywhere), and a fan cone (the star
 * rules, on the caller's thread) jittered into folds. */
TEST(threads_same_contacts)
{
    int calls = 0;
    hbl_soup soup;
    int nb[3] = {48, 48, 2};
    tm_box(&soup, 1, 1, 1.0 / 50, nb);
    hbl_mesh_result res;
    CHECK(placed_layer(&soup, 0.5, &res));
    hbl_layer *l = &res.layer;
    int64_t ns = (int64_t)l->nv + l->ne + l->nf;
    CHECKF(l->n_inner > 4 * 2048 && l->n_nodes - ns > 16384, "%lld Q_I quads, %lld nodes",
           (long long)l->n_inner, (long long)(l->n_nodes - ns));
    CHECK(same_contacts(l, "slab", &calls) > 0);
    uint64_t seed = 99;
    for (int64_t v = ns; v < l->n_nodes; v++)
        for (int c = 0; c < 3; c++)
            l->xyz[3 * v + c] = round((l->xyz[3 * v + c] + 0.01 * (double)rnd_range(&seed, -100, 100) / 100) * 64) / 64;
    CHECK(same_contacts(l, "slab on a lattice", &calls) > 0);
    hbl_mesh_result_free(&res);
    cone_soup(&soup, 300);
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.no_geometry = 1;
    o.extrude = 1;
    hbl_diag d = {0};
    CHECK(hbl_mesh_soup(&soup, "cone", &o, &res, &d) == HBL_OK);
    hbl_soup_free(&soup);
    l = &res.layer;
    ns = (int64_t)l->nv + l->ne + l->nf;
    for (int64_t v = ns; v < l->n_nodes; v++)
        for (int c = 0; c < 3; c++)
            l->xyz[3 * v + c] += 0.16 * (double)rnd_range(&seed, -1000, 1000) / 1000;
    CHECK(same_contacts(l, "cone", &calls) > 0);
    hbl_mesh_result_free(&res);
    CHECK(calls >= 3 * 2);
}

/* ---- contacts of what moved (hbli_layer_contacts_moved) ------------------------------------ */

/* The moved check against the full ones on l: the same pairs and nodes, bit for bit, for
 * one and three threads. Returns the pairs + nodes found. */
static int64_t moved_same_as_full(const hbl_layer *l, const uint8_t *moved, const char *what,
                                  int trial)
{
    hbl_diag d = {0};
    int64_t n0, m0;
    int32_t *p0, *o0;
    CHECK(hbl_layer_overlaps(l, &n0, &p0, &d) == HBL_OK);
    CHECK(hbl_layer_outside_nodes(l, &m0, &o0, &d) == HBL_OK);
    for (int run = 0; run < 2; run++) {
        hbl_parallel par = {run == 0 ? 1 : 3, NULL, NULL};
        int64_t n, m, tested;
        int32_t *p, *o;
        int done = 0;
        CHECK(hbli_layer_contacts_moved(l, &par, moved, NULL, &n, &p, &m, &o, &tested, &done, &d) ==
              HBL_OK);
        CHECKF(done, "%s, trial %d: the moved check did not apply", what, trial);
        CHECKF(n == n0 && (n == 0 || !memcmp(p, p0, (size_t)n * 2 * sizeof(int32_t))),
               "%s, trial %d, run %d: %lld pairs, the full check %lld", what, trial, run,
               (long long)n, (long long)n0);
        CHECKF(m == m0 && (m == 0 || !memcmp(o, o0, (size_t)m * sizeof(int32_t))),
               "%s, trial %d, run %d: %lld nodes outside, the full check %lld", what, trial,
               run, (long long)m, (long long)m0);
        free(p);
        free(o);
    }
    free(p0);
    free(o0);
    return n0 + m0;
}

/* From a layer with no contact, the nodes of a few random hexes moved (far: through the
 * wall and through other quads; or snapped onto a lattice the whole layer sits on, so that
 * faces touch, edges cross edges and nodes lie on the wall): the moved check finds what
 * the full checks find; from a state with contacts, hbli_layer_contacts_since adds its
 * unmoved entries to give the full checks' lists. Two thirds of Q_I moved are the full
 * check's (done = 0). */
TEST(moved_contacts_same_as_full)
{
    hbl_soup soup;
    int nb[3] = {12, 12, 6};
    tm_box(&soup, 1, 1, 0.5, nb);
    hbl_mesh_result res;
    CHECK(placed_layer(&soup, 0.0625, &res));
    hbl_layer *l = &res.layer;
    int64_t ns = (int64_t)l->nv + l->ne + l->nf, nn = l->n_nodes;
    /* the inner nodes onto the 1/128 lattice (the wall's nodes are on it already) */
    for (int64_t v = ns; v < nn; v++)
        for (int c = 0; c < 3; c++) l->xyz[3 * v + c] = round(l->xyz[3 * v + c] * 128) / 128;
    hbl_diag d = {0};
    int64_t n0, m0;
    int32_t *p0, *o0;
    CHECK(hbl_layer_overlaps(l, &n0, &p0, &d) == HBL_OK);
    CHECK(hbl_layer_outside_nodes(l, &m0, &o0, &d) == HBL_OK);
    CHECKF(n0 == 0 && m0 == 0, "the start has %lld pairs, %lld nodes outside", (long long)n0,
           (long long)m0);
    free(p0);
    free(o0);
    double *start = malloc((size_t)nn * 3 * sizeof(double));
    uint8_t *moved = calloc((size_t)nn, 1);
    CHECK(start && moved);
    memcpy(start, l->xyz, (size_t)nn * 3 * sizeof(double));
    uint64_t seed = 7;
    int64_t found = 0, nonzero = 0;
    for (int trial = 0; trial < 60; trial++) {
        int lattice = trial % 2, hexes = 1 + trial % 5;
        double reach = lattice ? 4.0 / 128 : trial % 3 == 0 ? 0.3 : 0.05;
        for (int k = 0; k < hexes; k++) {
            int64_t h = rnd_range(&seed, 0, l->n_hexes - 1);
            for (int c = 0; c < 8; c++) {
                int64_t v = l->hex_vtx[8 * h + c];
                if (v < ns) continue;
                moved[v] = 1;
                for (int x = 0; x < 3; x++) {
                    double t = reach * (double)rnd_range(&seed, -1000, 1000) / 1000;
                    l->xyz[3 * v + x] += lattice ? round(t * 128) / 128 : t;
                }
            }
        }
        int64_t f = moved_same_as_full(l, moved, "box", trial);
        found += f;
        nonzero += f > 0;
        memcpy(l->xyz, start, (size_t)nn * 3 * sizeof(double));
        memset(moved, 0, (size_t)nn);
    }
    CHECKF(nonzero >= 20, "only %lld of 60 trials made contacts (%lld)", (long long)nonzero,
           (long long)found);
    /* from a state with contacts: its lists, then other nodes moved (some of them back
     * home, some of those of the contacts): what did not move keeps its entries */
    for (int trial = 0; trial < 20; trial++) {
        for (int k = 0; k < 4; k++) {
            int64_t h = rnd_range(&seed, 0, l->n_hexes - 1);
            for (int c = 0; c < 8; c++) {
                int64_t v = l->hex_vtx[8 * h + c];
                for (int x = 0; v >= ns && x < 3; x++)
                    l->xyz[3 * v + x] += 0.3 * (double)rnd_range(&seed, -1000, 1000) / 1000;
            }
        }
        hbli_contacts before;
        CHECK(hbl_layer_overlaps(l, &before.n_ov, &before.ov, &d) == HBL_OK);
        CHECK(hbl_layer_outside_nodes(l, &before.n_out, &before.out, &d) == HBL_OK);
        CHECK(before.n_ov + before.n_out > 0);
        for (int k = 0; k < 3; k++) {
            int64_t h = rnd_range(&seed, 0, l->n_hexes - 1);
            for (int c = 0; c < 8; c++) {
                int64_t v = l->hex_vtx[8 * h + c];
                if (v < ns) continue;
                moved[v] = 1;
                for (int x = 0; x < 3; x++)
                    l->xyz[3 * v + x] = k == 0 ? start[3 * v + x]
                                               : l->xyz[3 * v + x] + 0.3 * (double)rnd_range(&seed, -1000, 1000) / 1000;
            }
        }
        if (before.n_ov) { /* the nodes of a quad of a contact pair moved back */
            int32_t q = before.ov[2 * rnd_range(&seed, 0, before.n_ov - 1) + 1] - (int32_t)l->n_wall;
            for (int k = 0; k < 4; k++) {
                int64_t v = l->inner_vtx[4 * (int64_t)q + k];
                if (v < ns) continue;
                moved[v] = 1;
                memcpy(l->xyz + 3 * v, start + 3 * v, 3 * sizeof(double));
            }
        }
        int64_t n1, m1, n2, m2;
        int32_t *p1, *o1, *p2, *o2;
        int full = 1;
        hbli_budget b = {0};
        CHECK(hbli_layer_contacts_since(l, NULL, moved, &before, &n1, &p1, &m1, &o1, &full, &b,
                                        &d) == HBL_OK);
        CHECK(!full);
        CHECK(hbl_layer_overlaps(l, &n2, &p2, &d) == HBL_OK);
        CHECK(hbl_layer_outside_nodes(l, &m2, &o2, &d) == HBL_OK);
        CHECKF(n1 == n2 && (n1 == 0 || !memcmp(p1, p2, (size_t)n1 * 2 * sizeof(int32_t))),
               "since a state with contacts, trial %d: %lld pairs, the full check %lld", trial,
               (long long)n1, (long long)n2);
        CHECKF(m1 == m2 && (m1 == 0 || !memcmp(o1, o2, (size_t)m1 * sizeof(int32_t))),
               "since a state with contacts, trial %d: %lld nodes outside, the full check %lld",
               trial, (long long)m1, (long long)m2);
        free(p1);
        free(o1);
        free(p2);
        free(o2);
        free(before.ov);
        free(before.out);
        memcpy(l->xyz, start, (size_t)nn * 3 * sizeof(double));
        memset(moved, 0, (size_t)nn);
    }
    /* two thirds of Q_I: left to the full check */
    for (int64_t q = 0; q < 2 * l->n_inner / 3; q++)
        for (int k = 0; k < 4; k++)
            if (l->inner_vtx[4 * q + k] >= ns) moved[l->inner_vtx[4 * q + k]] = 1;
    int64_t n, m, tested;
    int32_t *p, *o;
    int done = 1;
    CHECK(hbli_layer_contacts_moved(l, NULL, moved, NULL, &n, &p, &m, &o, &tested, &done, &d) ==
          HBL_OK);
    CHECK(!done && n == 0 && m == 0 && !p && !o);
    free(start);
    free(moved);
    hbl_mesh_result_free(&res);
}

int main(int argc, char **argv)
{
    (void)tm_flip; /* testmesh.h helpers this file does not need */
    (void)tm_pyramid;
    TEST_MAIN_BEGIN(argc, argv);
    RUN(predicates_exact);
    RUN(triangle_pairs_brute_force);
    RUN(crafted_pairs);
    RUN(random_layers_brute_force);
    RUN(outside_nodes_lattice);
    RUN(threads_same_contacts);
    RUN(moved_contacts_same_as_full);
    RUN(thin_slab);
    RUN(nearly_touching_components);
    RUN(zero_determinant_is_inverted);
    RUN(slab_beside_fine_far_component);
    RUN(stars_same_pairs_as_boxes);
    RUN(fan_cone_same_as_brute_force);
    TEST_MAIN_END();
}
