/*
 * refine.c -- N graded layers from a placed single layer (issue 12; DESIGN.md "Topology of
 * the layer" and "Chord-free disk triangulations").
 *
 * Hex (d1, d2, d3) of vertex v has local coordinates (u1, u2, u3) in [0, 1]^3: corner c of
 * the Gmsh order sits at bits CB[c] (u1 | u2 << 1 | u3 << 2), v at 0, P_i at e_i, Q_ij at
 * e_i + e_j, R at (1, 1, 1); direction i (the edges along u_i) is transverse when d_i is an
 * interior vertex of D_v, a wall direction when it is a boundary vertex.
 *
 * Why the classes do not mix when no D_v has a chord: inside one vertex's configuration a
 * node is a subset S of a triangle of D_v and a direction-d edge runs from S to S + {d},
 * so the class of an edge is the kind of d, the same in every hex at v that holds it. Across
 * an edge e = (a, b), the walk ctr(f_l), R(T_1), Q(E_1), ..., R(T_n), ctr(f_r) of D_a
 * (E_j = (b_e, y_j), y_0, y_n the boundary vertices of f_l, f_r) has edges Q(E_{j-1})-R(T_j)
 * of direction y_j and R(T_j)-Q(E_j) of direction y_{j-1}: without chords y_1 .. y_{n-1}
 * are interior, so exactly path edges 1 and 2n - 2 are wall edges, a pattern that the
 * reversed walk of D_b maps onto itself; and every path edge runs from its Q end (u = 0)
 * to its R end (u = 1) on both sides, so the orientation from the wall end agrees too.
 * This file does not rely on the argument: it checks both on every edge and fails
 * ("refine-mixed-class", "refine-orientation") if either is broken.
 *
 * Sub-nodes: the single layer's nodes keep their ids; then the N - 1 nodes of every
 * transverse edge (from its wall end), the (N - 1)^2 of every face whose two directions are
 * transverse, the (N - 1)^3 inside every hex with three, numbered in order of first
 * appearance over the hexes. Positions: an edge's from its two ends, a face's bilinear from
 * its four corners, a cell's trilinear from its eight, each computed once (so neighbours
 * share them bit for bit).
 */
#include "hbl_internal.h"

#include <math.h>

/* corner -> bits (u1 | u2 << 1 | u3 << 2) and back (the map is its own inverse) */
static const uint8_t CB[8] = {0, 1, 3, 2, 4, 5, 7, 6};
/* Q_I faces at d1, d2, d3 (layer.c): the face at u_i = 1, oriented out of the hex */
static const int8_t top_face[3][4] = {{1, 2, 6, 5}, {2, 3, 7, 6}, {4, 5, 6, 7}};

double hbl_layer_fraction(int32_t N, double g, int32_t j)
{
    if (N <= 0 || j <= 0) return 0;
    if (j >= N) return 1;
    if (!(g > 0) || g == 1 || !isfinite(g)) return (double)j / N;
    double lg = log(g);
    double den = expm1((double)N * lg);
    if (den == 0 || !isfinite(den)) return (double)j / N;
    return expm1((double)j * lg) / den;
}

/* Transverse directions of every hex of the single layer: bit i-1 set when d_i is interior
 * in D_v. Fails if the layer has no disks (a refined layer). */
static hbl_status transverse_masks(const hbl_surface *s, const hbl_layer *l, uint8_t *mask,
                                   hbl_diag *d)
{
    if (!l->disk_off || !l->disk_tri)
        return hbli_fail(d, HBL_ERR_USAGE, "refine-usage", 0, 0,
                         "refine.c: the layer has no disk triangulations (already refined?)");
    if (l->nv != s->nv || l->disk_off[s->nv] != l->n_hexes)
        return hbli_fail(d, HBL_ERR_USAGE, "refine-usage", 0, 0,
                         "refine.c: the layer was not built on this surface");
    for (int32_t v = 0; v < s->nv; v++) {
        int32_t m = (int32_t)(s->star_off[v + 1] - s->star_off[v]);
        for (int64_t h = l->disk_off[v]; h < l->disk_off[v + 1]; h++) {
            const int32_t *t = l->disk_tri + 3 * h;
            /* (d1, d2, d3) = (x1, x0, x2), as layer.c builds the hex */
            mask[h] = (uint8_t)((t[1] >= m) | (t[0] >= m) << 1 | (t[2] >= m) << 2);
        }
    }
    return HBL_OK;
}

static int popcount3(uint8_t m) { return (m & 1) + (m >> 1 & 1) + (m >> 2 & 1); }

static int64_t ipow(int64_t b, int k)
{
    int64_t r = 1;
    while (k-- > 0) r *= b;
    return r;
}

static uint64_t mix64(uint64_t x)
{
    x ^= x >> 30;
    x *= 0xbf58476d1ce4e5b9u;
    x ^= x >> 27;
    x *= 0x94d049bb133111ebu;
    x ^= x >> 31;
    return x;
}

static int64_t pow2_at_least(int64_t n)
{
    int64_t c = 16;
    while (c < n) c *= 2;
    return c;
}

/* ---- refinement ----------------------------------------------------------------------- */

/* Edges of the single layer (both kinds, to catch mixing) and faces of two transverse
 * directions, open addressing. */
typedef struct rtables {
    int64_t ecap, fcap;
    uint64_t *ekey;   /* (min << 32 | max) + 1, 0 = empty */
    int32_t *elo, *ehi, *ebase; /* wall end, other end, first sub-node (-1: wall edge) */
    uint64_t *fkey;   /* (c00 << 32 | c11) + 1 */
    int32_t *fa, *fb, *fbase;   /* the other two corners, a < b: a is the (1, 0) corner */
} rtables;

static void rtables_free(rtables *t)
{
    free(t->ekey);
    free(t->elo);
    free(t->ehi);
    free(t->ebase);
    free(t->fkey);
    free(t->fa);
    free(t->fb);
    free(t->fbase);
}

/* The hex edges along direction a (0..2): corner pairs (low u_a, high u_a). */
static void dir_edges(int a, int lo[4], int hi[4])
{
    int k = 0;
    for (int b = 0; b < 8; b++)
        if (!(b >> a & 1)) {
            lo[k] = CB[b];
            hi[k] = CB[b | 1 << a];
            k++;
        }
}

typedef struct rstate {
    const hbl_surface *s;
    const hbl_layer *l;
    hbl_layer *out;
    hbl_diag *d;
    int32_t N;
    double *sf;     /* [N + 1] fractions */
    uint8_t *mask;  /* [l->n_hexes] */
    rtables t;
    int64_t next;   /* next node id */
} rstate;

static hbl_status edge_entry(rstate *r, int64_t h, int32_t lo, int32_t hi, int transverse,
                             int32_t *base)
{
    rtables *t = &r->t;
    int32_t a = lo < hi ? lo : hi, b = lo < hi ? hi : lo;
    uint64_t key = ((uint64_t)(uint32_t)a << 32 | (uint32_t)b) + 1;
    /* slots by the smaller node id (spread over 8 by the other): the edges of nearby nodes
     * (nodes of one hex have nearby ids) sit in nearby slots, which keeps the cache warm */
    int64_t i = (int64_t)((((uint64_t)(uint32_t)a << 3) + ((uint32_t)b & 7u)) & (uint64_t)(t->ecap - 1));
    while (t->ekey[i] && t->ekey[i] != key) i = (i + 1) & (t->ecap - 1);
    if (!t->ekey[i]) {
        t->ekey[i] = key;
        t->elo[i] = lo;
        t->ehi[i] = hi;
        t->ebase[i] = -1;
        if (transverse) {
            t->ebase[i] = (int32_t)r->next;
            r->next += r->N - 1;
        }
    } else if ((t->ebase[i] >= 0) != (transverse != 0)) {
        return hbli_fail(r->d, HBL_ERR_INFEASIBLE, "refine-mixed-class", 0, h + 1,
                         "hex %lld: its edge (nodes %d, %d) is a %s edge here and a %s edge "
                         "in another hex (some disk triangulation has a chord)",
                         (long long)h + 1, a + 1, b + 1, transverse ? "transverse" : "wall",
                         transverse ? "wall" : "transverse");
    } else if (transverse && t->elo[i] != lo) {
        return hbli_fail(r->d, HBL_ERR_INFEASIBLE, "refine-orientation", 0, h + 1,
                         "hex %lld: its transverse edge (nodes %d, %d) starts at the wall "
                         "side from node %d, another hex says from node %d",
                         (long long)h + 1, a + 1, b + 1, lo + 1, t->elo[i] + 1);
    }
    *base = t->ebase[i];
    return HBL_OK;
}

/* Face of corners c00 (wall-most), cx (along one transverse direction), cy (the other),
 * c11: its entry, created if new; *swap = 1 when the entry's first axis is cy's. */
static int64_t face_entry(rstate *r, int32_t c00, int32_t cx, int32_t cy, int32_t c11,
                          int create, int *swap)
{
    rtables *t = &r->t;
    int32_t a = cx < cy ? cx : cy, b = cx < cy ? cy : cx;
    *swap = cx > cy;
    uint64_t key = ((uint64_t)(uint32_t)c00 << 32 | (uint32_t)c11) + 1;
    int64_t i = (int64_t)((((uint64_t)(uint32_t)c00 << 2) + ((uint32_t)a & 3u)) &
                          (uint64_t)(t->fcap - 1));
    while (t->fkey[i] && !(t->fkey[i] == key && t->fa[i] == a && t->fb[i] == b))
        i = (i + 1) & (t->fcap - 1);
    if (!t->fkey[i]) {
        if (!create) return -1;
        t->fkey[i] = key;
        t->fa[i] = a;
        t->fb[i] = b;
        t->fbase[i] = (int32_t)r->next;
        r->next += (int64_t)(r->N - 1) * (r->N - 1);
    }
    return i;
}

/* Corners of the face of hex hx spanned by directions a < b at u_c = side (c the third):
 * c00, c10 (along a), c01 (along b), c11. */
static void face_corners(const int32_t *hx, int a, int b, int c, int side, int32_t q[4])
{
    int base = side << c;
    q[0] = hx[CB[base]];
    q[1] = hx[CB[base | 1 << a]];
    q[2] = hx[CB[base | 1 << b]];
    q[3] = hx[CB[base | 1 << a | 1 << b]];
}

/* Pass 1: tables, checks, sub-node ids. */
static hbl_status pass_tables(rstate *r)
{
    const hbl_layer *l = r->l;
    for (int64_t h = 0; h < l->n_hexes; h++) {
        const int32_t *hx = l->hex_vtx + 8 * h;
        uint8_t m = r->mask[h];
        for (int a = 0; a < 3; a++) {
            int lo[4], hi[4];
            dir_edges(a, lo, hi);
            for (int k = 0; k < 4; k++) {
                int32_t base;
                hbl_status st = edge_entry(r, h, hx[lo[k]], hx[hi[k]], m >> a & 1, &base);
                if (st != HBL_OK) return st;
            }
        }
        for (int c = 0; c < 3; c++) {
            int a = (c + 1) % 3, b = (c + 2) % 3;
            if (a > b) {
                int x = a;
                a = b;
                b = x;
            }
            if (!(m >> a & 1) || !(m >> b & 1)) continue;
            for (int side = 0; side < 2; side++) {
                int32_t q[4];
                int swap;
                face_corners(hx, a, b, c, side, q);
                face_entry(r, q[0], q[1], q[2], q[3], 1, &swap);
            }
        }
        if (r->next > INT32_MAX)
            return hbli_fail(r->d, HBL_ERR_INPUT, "too-large", 0, 0,
                             "refine.c: %d layers would give more than 2^31 nodes", r->N);
    }
    return HBL_OK;
}

static void lerp3(const double *a, const double *b, double t, double *p)
{
    for (int i = 0; i < 3; i++) p[i] = (1 - t) * a[i] + t * b[i];
}

/* Pass 2: positions of the edge and face sub-nodes. */
static void pass_positions(rstate *r)
{
    double *xyz = r->out->xyz;
    int32_t N = r->N;
    const rtables *t = &r->t;
    for (int64_t i = 0; i < t->ecap; i++) {
        if (!t->ekey[i] || t->ebase[i] < 0) continue;
        const double *a = xyz + 3 * (int64_t)t->elo[i], *b = xyz + 3 * (int64_t)t->ehi[i];
        for (int32_t j = 1; j < N; j++)
            lerp3(a, b, r->sf[j], xyz + 3 * ((int64_t)t->ebase[i] + j - 1));
    }
    for (int64_t i = 0; i < t->fcap; i++) {
        if (!t->fkey[i]) continue;
        int32_t c00 = (int32_t)((t->fkey[i] - 1) >> 32), c11 = (int32_t)((t->fkey[i] - 1) & 0xffffffffu);
        const double *p00 = xyz + 3 * (int64_t)c00, *p10 = xyz + 3 * (int64_t)t->fa[i];
        const double *p01 = xyz + 3 * (int64_t)t->fb[i], *p11 = xyz + 3 * (int64_t)c11;
        for (int32_t p = 1; p < N; p++)
            for (int32_t q = 1; q < N; q++) {
                double u = r->sf[p], w = r->sf[q], *o = xyz + 3 * ((int64_t)t->fbase[i] +
                                                                    (int64_t)(p - 1) * (N - 1) + q - 1);
                for (int c = 0; c < 3; c++)
                    o[c] = (1 - u) * (1 - w) * p00[c] + u * (1 - w) * p10[c] +
                           (1 - u) * w * p01[c] + u * w * p11[c];
            }
    }
}

/* Pass 3 for one hex: its grid of node ids (and its cell nodes' positions), then its
 * sub-hexes, layers and Q_I quads. */
static hbl_status emit_hex(rstate *r, int64_t h, int32_t *grid, int64_t *cell_next,
                           int64_t *hout, int64_t *qout)
{
    const hbl_layer *l = r->l;
    hbl_layer *o = r->out;
    const int32_t *hx = l->hex_vtx + 8 * h;
    uint8_t m = r->mask[h];
    int32_t N = r->N, n[3];
    for (int a = 0; a < 3; a++) n[a] = m >> a & 1 ? N : 1;
    int32_t s1 = n[0] + 1, s2 = n[1] + 1;
#define GRID(i, j, k) grid[((int64_t)(k) * s2 + (j)) * s1 + (i)]
    /* the hex's transverse edges and faces looked up once: ebase[a][corner bits of the
     * wall end], fbase[c][side] for the face of normal direction c */
    int32_t ebase[3][8], fbase[3][2], fswap[3][2];
    for (int a = 0; a < 3; a++) {
        if (!(m >> a & 1)) continue;
        for (int b = 0; b < 8; b++) {
            if (b >> a & 1) continue;
            hbl_status st = edge_entry(r, h, hx[CB[b]], hx[CB[b | 1 << a]], 1, &ebase[a][b]);
            if (st != HBL_OK) return st;
        }
    }
    for (int c = 0; c < 3; c++) {
        int a = c == 0 ? 1 : 0, b = c == 2 ? 1 : 2;
        if (!(m >> a & 1) || !(m >> b & 1)) continue;
        for (int side = 0; side < 2; side++) {
            int32_t q[4];
            int swap;
            face_corners(hx, a, b, c, side, q);
            int64_t e = face_entry(r, q[0], q[1], q[2], q[3], 0, &swap);
            if (e < 0)
                return hbli_fail(r->d, HBL_ERR_INTERNAL, "refine-face", 0, h + 1,
                                 "refine.c: hex %lld: face missing from the table",
                                 (long long)h + 1);
            fbase[c][side] = r->t.fbase[e];
            fswap[c][side] = swap;
        }
    }
    int32_t cell0 = -1;
    if (m == 7) {
        cell0 = (int32_t)*cell_next;
        *cell_next += (int64_t)(N - 1) * (N - 1) * (N - 1);
    }
    int32_t iv[3];
    for (iv[2] = 0; iv[2] <= n[2]; iv[2]++)
        for (iv[1] = 0; iv[1] <= n[1]; iv[1]++)
            for (iv[0] = 0; iv[0] <= n[0]; iv[0]++) {
                int inner[3], ni = 0, bits = 0;
                for (int a = 0; a < 3; a++) {
                    if (iv[a] > 0 && iv[a] < n[a]) inner[ni++] = a;
                    else if (iv[a] == n[a]) bits |= 1 << a;
                }
                int32_t id;
                if (ni == 0) {
                    id = hx[CB[bits]];
                } else if (ni == 1) {
                    int a = inner[0];
                    id = ebase[a][bits] + iv[a] - 1;
                } else if (ni == 2) {
                    int a = inner[0], b = inner[1], c = 3 - a - b, side = bits >> c & 1;
                    int swap = fswap[c][side];
                    int32_t p = swap ? iv[b] : iv[a], qq = swap ? iv[a] : iv[b];
                    id = fbase[c][side] + (p - 1) * (N - 1) + qq - 1;
                } else {
                    id = cell0 + ((iv[2] - 1) * (N - 1) + iv[1] - 1) * (N - 1) + iv[0] - 1;
                    double u[3] = {r->sf[iv[0]], r->sf[iv[1]], r->sf[iv[2]]};
                    double *p = o->xyz + 3 * (int64_t)id;
                    p[0] = p[1] = p[2] = 0;
                    for (int c = 0; c < 8; c++) {
                        double w = 1;
                        for (int a = 0; a < 3; a++) w *= CB[c] >> a & 1 ? u[a] : 1 - u[a];
                        const double *x = l->xyz + 3 * (int64_t)hx[c];
                        for (int k = 0; k < 3; k++) p[k] += w * x[k];
                    }
                }
                GRID(iv[0], iv[1], iv[2]) = id;
            }
    int32_t j[3];
    for (j[2] = 0; j[2] < n[2]; j[2]++)
        for (j[1] = 0; j[1] < n[1]; j[1]++)
            for (j[0] = 0; j[0] < n[0]; j[0]++) {
                int32_t *sh = o->hex_vtx + 8 * *hout;
                for (int c = 0; c < 8; c++) {
                    int b = CB[c];
                    sh[c] = GRID(j[0] + (b & 1), j[1] + (b >> 1 & 1), j[2] + (b >> 2 & 1));
                }
                int32_t lay = 0;
                for (int a = 0; a < 3; a++)
                    if (m >> a & 1 && j[a] > lay) lay = j[a];
                o->hex_layer[*hout] = (uint8_t)(lay + 1);
                o->hex_class[*hout] = l->hex_class[h];
                for (int a = 0; a < 3; a++)
                    if (m >> a & 1 && j[a] == N - 1) {
                        for (int c = 0; c < 4; c++)
                            o->inner_vtx[4 * *qout + c] = sh[top_face[a][c]];
                        (*qout)++;
                    }
                (*hout)++;
            }
#undef GRID
    return HBL_OK;
}

hbl_status hbl_layer_refine(const hbl_surface *s, const hbl_layer *l,
                            const hbl_refine_options *opt, hbl_layer *out, hbl_diag *d)
{
    if (!out) return hbli_fail(d, HBL_ERR_USAGE, "refine-usage", 0, 0, "hbl_layer_refine: out is NULL");
    memset(out, 0, sizeof *out);
    if (!s || !l || !l->hex_vtx || !l->xyz)
        return hbli_fail(d, HBL_ERR_USAGE, "refine-usage", 0, 0,
                         "hbl_layer_refine: NULL surface or empty layer");
    int32_t N = opt && opt->layers > 0 ? opt->layers : 1;
    double g = opt && opt->growth != 0 ? opt->growth : 1.2;
    if (N > HBL_MAX_LAYERS || !(g > 0) || !isfinite(g))
        return hbli_fail(d, HBL_ERR_USAGE, "refine-usage", 0, 0,
                         "hbl_layer_refine: %d layers (1..%d), growth %g (> 0)", N,
                         HBL_MAX_LAYERS, g);
    double t0 = hbli_now();
    rstate r;
    memset(&r, 0, sizeof r);
    r.s = s;
    r.l = l;
    r.out = out;
    r.d = d;
    r.N = N;
    hbl_status st = HBL_OK;
    int32_t *grid = NULL;
    r.sf = hbli_malloc((size_t)N + 1, sizeof(double));
    r.mask = hbli_malloc((size_t)l->n_hexes, 1);
    if (!r.sf || !r.mask) {
        st = hbli_nomem(d, "refinement");
        goto done;
    }
    for (int32_t j = 0; j <= N; j++) r.sf[j] = hbl_layer_fraction(N, g, j);
    st = transverse_masks(s, l, r.mask, d);
    if (st != HBL_OK) goto done;
    int64_t nh = 0, nq = 0;
    int kmax = 0;
    for (int64_t h = 0; h < l->n_hexes; h++) {
        int k = popcount3(r.mask[h]);
        if (k == 0) {
            st = hbli_fail(d, HBL_ERR_INFEASIBLE, "refine-mixed-class", 0, h + 1,
                           "hex %lld (at surface vertex %d) has no transverse direction (a "
                           "disk triangulation with a valence-1 triangle)", (long long)h + 1,
                           s->v_input[l->hex_vtx[8 * h]] + 1);
            goto done;
        }
        kmax = k > kmax ? k : kmax;
        nh += ipow(N, k);
        nq += k * ipow(N, k - 1);
        if (nh > INT32_MAX) break;
    }
    if (nh > INT32_MAX || nq > INT32_MAX) {
        st = hbli_fail(d, HBL_ERR_INPUT, "too-large", 0, 0,
                       "refine.c: %d layers would give more than 2^31 hexes", N);
        goto done;
    }
    /* more slots than the edges (12 per hex) and faces (6) could ever be */
    int64_t n_multi = 0; /* hexes with two or three transverse directions */
    for (int64_t h = 0; h < l->n_hexes; h++) n_multi += popcount3(r.mask[h]) >= 2;
    r.t.ecap = pow2_at_least(12 * l->n_hexes + 16);
    if (r.t.ecap < pow2_at_least(8 * l->n_nodes + 16)) r.t.ecap = pow2_at_least(8 * l->n_nodes + 16);
    r.t.fcap = pow2_at_least(6 * n_multi + 16);
    if (r.t.fcap < pow2_at_least(4 * l->n_nodes + 16) && n_multi > 0)
        r.t.fcap = pow2_at_least(4 * l->n_nodes + 16);
    r.t.ekey = hbli_calloc((size_t)r.t.ecap, sizeof(uint64_t));
    r.t.elo = hbli_malloc((size_t)r.t.ecap, sizeof(int32_t));
    r.t.ehi = hbli_malloc((size_t)r.t.ecap, sizeof(int32_t));
    r.t.ebase = hbli_malloc((size_t)r.t.ecap, sizeof(int32_t));
    r.t.fkey = hbli_calloc((size_t)r.t.fcap, sizeof(uint64_t));
    r.t.fa = hbli_malloc((size_t)r.t.fcap, sizeof(int32_t));
    r.t.fb = hbli_malloc((size_t)r.t.fcap, sizeof(int32_t));
    r.t.fbase = hbli_malloc((size_t)r.t.fcap, sizeof(int32_t));
    if (!r.t.ekey || !r.t.elo || !r.t.ehi || !r.t.ebase || !r.t.fkey || !r.t.fa || !r.t.fb ||
        !r.t.fbase) {
        st = hbli_nomem(d, "refinement tables");
        goto done;
    }
    r.next = l->n_nodes;
    double t1 = hbli_now();
    st = pass_tables(&r);
    double t2 = hbli_now();
    if (st != HBL_OK) goto done;
    /* the nodes inside hexes with three transverse directions come last, in hex order */
    int64_t n_cell_start = r.next;
    for (int64_t h = 0; h < l->n_hexes; h++)
        if (r.mask[h] == 7) r.next += (int64_t)(N - 1) * (N - 1) * (N - 1);
    if (r.next > INT32_MAX) {
        st = hbli_fail(d, HBL_ERR_INPUT, "too-large", 0, 0,
                       "refine.c: %d layers would give more than 2^31 nodes", N);
        goto done;
    }
    out->nv = l->nv;
    out->ne = l->ne;
    out->nf = l->nf;
    out->n_nodes = r.next;
    out->n_hexes = nh;
    out->n_wall = l->n_wall;
    out->n_inner = nq;
    out->n_layers = N;
    out->xyz = hbli_malloc((size_t)r.next * 3, sizeof(double));
    out->hex_vtx = hbli_malloc((size_t)nh * 8, sizeof(int32_t));
    out->hex_class = hbli_malloc((size_t)nh, 1);
    out->hex_layer = hbli_malloc((size_t)nh, 1);
    out->wall_vtx = hbli_malloc((size_t)l->n_wall * 4, sizeof(int32_t));
    out->inner_vtx = hbli_malloc((size_t)nq * 4, sizeof(int32_t));
    out->v_class = hbli_malloc((size_t)l->nv, 1);
    int64_t gsize = (int64_t)(N + 1) * (kmax >= 2 ? N + 1 : 2) * (kmax >= 3 ? N + 1 : 2);
    grid = hbli_malloc((size_t)gsize, sizeof(int32_t));
    if (!out->xyz || !out->hex_vtx || !out->hex_class || !out->hex_layer || !out->wall_vtx ||
        !out->inner_vtx || !out->v_class || !grid) {
        st = hbli_nomem(d, "refined layer");
        goto done;
    }
    memcpy(out->xyz, l->xyz, (size_t)l->n_nodes * 3 * sizeof(double));
    memcpy(out->wall_vtx, l->wall_vtx, (size_t)l->n_wall * 4 * sizeof(int32_t));
    memcpy(out->v_class, l->v_class, (size_t)l->nv);
    double t3 = hbli_now();
    pass_positions(&r);
    double t4 = hbli_now();
    {
        int64_t cell_next = n_cell_start, hout = 0, qout = 0;
        for (int64_t h = 0; h < l->n_hexes && st == HBL_OK; h++)
            st = emit_hex(&r, h, grid, &cell_next, &hout, &qout);
        if (st == HBL_OK && (hout != nh || qout != nq || cell_next != r.next))
            st = hbli_fail(d, HBL_ERR_INTERNAL, "refine-count", 0, 0,
                           "refine.c: %lld hexes, %lld inner quads, %lld nodes written; "
                           "%lld, %lld, %lld expected", (long long)hout, (long long)qout,
                           (long long)cell_next, (long long)nh, (long long)nq, (long long)r.next);
    }
    if (st == HBL_OK) {
        for (int64_t h = 0; h < nh; h++) out->n_class[out->hex_class[h]]++;
        double t5 = hbli_now();
        hbli_info(d, 2, "refine: %d layers, growth %g: %lld -> %lld hexes, %lld nodes, %.3f s "
                  "(set-up %.3f, tables %.3f, allocation %.3f, edge and face nodes %.3f, hexes "
                  "%.3f)", N, g, (long long)l->n_hexes, (long long)nh, (long long)r.next,
                  t5 - t0, t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4);
    }
done:
    free(grid);
    free(r.sf);
    free(r.mask);
    rtables_free(&r.t);
    if (st != HBL_OK) hbl_layer_free(out);
    return st;
}

/* ---- validation of a refined layer --------------------------------------------------------- */

/* The faces of a hex by direction and side: corners with u_a = side. */
static void hex_face(const int32_t *hx, int f, int32_t q[4])
{
    int a = f >> 1, side = f & 1, k = 0;
    for (int b = 0; b < 8; b++)
        if ((b >> a & 1) == side) q[k++] = hx[CB[b]];
}

typedef struct ftable {
    int64_t cap;
    uint32_t *r1, *r2;  /* refs hex * 8 + face + 1 (0: none); r2 = UINT32_MAX once a
                           boundary face is claimed by Q_s or Q_I */
    uint32_t *fp;       /* fingerprint of the slot's face */
    const int32_t *hex_vtx;
} ftable;

static uint64_t face_hash(const int32_t q[4])
{
    uint64_t h = (uint64_t)(uint32_t)q[0] * 0x9e3779b97f4a7c15u;
    h = mix64(h ^ (uint32_t)q[1]) ^ ((uint64_t)(uint32_t)q[2] << 32 | (uint32_t)q[3]);
    return mix64(h);
}

static int ref_nodes_eq(const ftable *t, uint32_t ref, const int32_t q[4])
{
    int32_t p[4];
    hex_face(t->hex_vtx + 8 * (int64_t)((ref - 1) >> 3), (int)((ref - 1) & 7), p);
    hbli_sort4(p);
    return p[0] == q[0] && p[1] == q[1] && p[2] == q[2] && p[3] == q[3];
}

/* Slot of face q (sorted), or of the empty slot where it would go. */
static int64_t ft_find(const ftable *t, const int32_t q[4])
{
    /* a fingerprint of the face skips most mismatches without reading the hex */
    uint64_t hh = face_hash(q);
    uint32_t fp = (uint32_t)(hh >> 32) | 1u;
    int64_t i = (int64_t)(hh & (uint64_t)(t->cap - 1));
    while (t->r1[i] && (t->fp[i] != fp || !ref_nodes_eq(t, t->r1[i], q))) i = (i + 1) & (t->cap - 1);
    return i;
}

static uint32_t ft_print(const int32_t q[4]) { return (uint32_t)(face_hash(q) >> 32) | 1u; }

/* Directed edges of Q_I: each must appear once, and its reverse once. */
static hbl_status check_inner_closed(const hbl_layer *r, hbl_diag *d)
{
    int64_t cap = pow2_at_least(8 * r->n_inner + 16);
    uint64_t *key = hbli_calloc((size_t)cap, sizeof(uint64_t));
    if (!key) return hbli_nomem(d, "refined check");
    hbl_status st = HBL_OK;
    for (int pass = 0; pass < 2 && st == HBL_OK; pass++)
        for (int64_t q = 0; q < r->n_inner && st == HBL_OK; q++)
            for (int c = 0; c < 4 && st == HBL_OK; c++) {
                int32_t a = r->inner_vtx[4 * q + c], b = r->inner_vtx[4 * q + (c + 1) % 4];
                uint64_t k = pass == 0 ? ((uint64_t)(uint32_t)a << 32 | (uint32_t)b) + 1
                                       : ((uint64_t)(uint32_t)b << 32 | (uint32_t)a) + 1;
                int64_t i = (int64_t)(mix64(k) & (uint64_t)(cap - 1));
                while (key[i] && key[i] != k) i = (i + 1) & (cap - 1);
                if (pass == 0) {
                    if (key[i])
                        st = hbli_fail(d, HBL_ERR_INTERNAL, "refined-inner", 0, q + 1,
                                       "inner quad %lld: its edge %d -> %d is in another inner "
                                       "quad the same way", (long long)q + 1, a + 1, b + 1);
                    key[i] = k;
                } else if (!key[i]) {
                    st = hbli_fail(d, HBL_ERR_INTERNAL, "refined-inner", 0, q + 1,
                                   "inner quad %lld: its edge %d -> %d is in no other inner "
                                   "quad (Q_I is not closed)", (long long)q + 1, a + 1, b + 1);
                }
            }
    free(key);
    return st;
}

hbl_status hbl_layer_validate_refined(const hbl_surface *s, const hbl_layer *l,
                                      const hbl_layer *r, hbl_refine_check *c, hbl_diag *d)
{
    hbl_refine_check own;
    if (!c) c = &own;
    memset(c, 0, sizeof *c);
    c->coverage = 1;
    if (!s || !l || !r || !r->hex_vtx || r->n_layers < 1 || !r->hex_layer)
        return hbli_fail(d, HBL_ERR_USAGE, "refined-usage", 0, 0,
                         "hbl_layer_validate_refined: missing layer or not refined");
    int32_t N = r->n_layers;
    uint8_t *mask = hbli_malloc((size_t)l->n_hexes + 1, 1);
    if (!mask) return hbli_nomem(d, "refined check");
    hbl_status st = transverse_masks(s, l, mask, d);
    for (int64_t h = 0; h < l->n_hexes && st == HBL_OK; h++)
        c->expected_hexes += ipow(N, popcount3(mask[h]));
    free(mask);
    if (st != HBL_OK) return st;
    if (c->expected_hexes != r->n_hexes)
        return hbli_fail(d, HBL_ERR_INTERNAL, "refined-count", 0, 0,
                         "%lld hexes, the single layer's k predict %lld", (long long)r->n_hexes,
                         (long long)c->expected_hexes);
    if (r->n_hexes >= (int64_t)1 << 29)
        return hbli_fail(d, HBL_ERR_USAGE, "too-large", 0, 0,
                         "hbl_layer_validate_refined: more than 2^29 hexes");
    /* Q_s and the single layer's nodes unchanged */
    if (r->n_wall != l->n_wall ||
        memcmp(r->wall_vtx, l->wall_vtx, (size_t)l->n_wall * 4 * sizeof(int32_t)) != 0)
        return hbli_fail(d, HBL_ERR_INTERNAL, "refined-wall", 0, 0,
                         "the wall quads differ from the single layer's");
    if (r->n_nodes < l->n_nodes || memcmp(r->xyz, l->xyz, (size_t)l->n_nodes * 3 * sizeof(double)) != 0)
        return hbli_fail(d, HBL_ERR_INTERNAL, "refined-wall", 0, 0,
                         "the single layer's nodes moved (the wall must stay)");
    for (int64_t i = 0; i < 8 * r->n_hexes; i++)
        if (r->hex_vtx[i] < 0 || r->hex_vtx[i] >= r->n_nodes)
            return hbli_fail(d, HBL_ERR_INTERNAL, "refined-hex", 0, i / 8 + 1,
                             "hex %lld: node index %d out of range", (long long)(i / 8 + 1),
                             r->hex_vtx[i]);
    ftable t;
    t.cap = pow2_at_least(4 * r->n_hexes + r->n_wall + r->n_inner + 16);
    t.r1 = hbli_calloc((size_t)t.cap, sizeof(uint32_t));
    t.r2 = hbli_calloc((size_t)t.cap, sizeof(uint32_t));
    t.fp = hbli_malloc((size_t)t.cap, sizeof(uint32_t));
    t.hex_vtx = r->hex_vtx;
    if (!t.r1 || !t.r2 || !t.fp) {
        st = hbli_nomem(d, "refined check");
        goto done;
    }
    for (int64_t h = 0; h < r->n_hexes && st == HBL_OK; h++)
        for (int f = 0; f < 6; f++) {
            int32_t q[4];
            hex_face(r->hex_vtx + 8 * h, f, q);
            hbli_sort4(q);
            if (q[0] == q[1] || q[1] == q[2] || q[2] == q[3]) {
                st = hbli_fail(d, HBL_ERR_INTERNAL, "refined-hex", 0, h + 1,
                               "hex %lld has a face with a repeated node", (long long)h + 1);
                break;
            }
            int64_t i = ft_find(&t, q);
            uint32_t ref = (uint32_t)(h * 8 + f + 1);
            if (!t.r1[i]) {
                t.r1[i] = ref;
                t.fp[i] = ft_print(q);
            } else if (!t.r2[i]) t.r2[i] = ref;
            else {
                st = hbli_fail(d, HBL_ERR_INTERNAL, "refined-face", 0, h + 1,
                               "hex %lld: its face (nodes %d %d %d %d) is in three hexes",
                               (long long)h + 1, q[0] + 1, q[1] + 1, q[2] + 1, q[3] + 1);
                break;
            }
        }
    if (st != HBL_OK) goto done;
    int64_t boundary = 0;
    for (int64_t i = 0; i < t.cap; i++) boundary += t.r1[i] && !t.r2[i];
    if (boundary != r->n_wall + r->n_inner) {
        st = hbli_fail(d, HBL_ERR_INTERNAL, "refined-boundary", 0, 0,
                       "%lld faces in one hex, Q_s + Q_I has %lld", (long long)boundary,
                       (long long)(r->n_wall + r->n_inner));
        goto done;
    }
    for (int64_t k = 0; k < r->n_wall + r->n_inner && st == HBL_OK; k++) {
        int32_t q[4];
        const int32_t *src = k < r->n_wall ? r->wall_vtx + 4 * k : r->inner_vtx + 4 * (k - r->n_wall);
        memcpy(q, src, sizeof q);
        hbli_sort4(q);
        int64_t i = ft_find(&t, q);
        if (!t.r1[i] || t.r2[i])
            st = hbli_fail(d, HBL_ERR_INTERNAL, "refined-boundary", 0, k + 1,
                           "%s quad %lld is %s", k < r->n_wall ? "wall" : "inner",
                           (long long)(k < r->n_wall ? k + 1 : k - r->n_wall + 1),
                           !t.r1[i] ? "no hex face" : t.r2[i] == UINT32_MAX
                                                        ? "listed twice"
                                                        : "inside the layer (in two hexes)");
        else t.r2[i] = UINT32_MAX;
    }
    if (st != HBL_OK) goto done;
    st = check_inner_closed(r, d);
    if (st != HBL_OK) goto done;
    /* coverage: from every wall quad through opposite faces */
    c->wall_quads = r->n_wall;
    for (int64_t w = 0; w < r->n_wall; w++) {
        int32_t q[4];
        memcpy(q, r->wall_vtx + 4 * w, sizeof q);
        hbli_sort4(q);
        uint32_t ref = t.r1[ft_find(&t, q)];
        int32_t count = 0, ok = 1;
        for (;;) {
            int64_t h = (int64_t)((ref - 1) >> 3);
            int f = (int)((ref - 1) & 7);
            count++;
            if (count > N || r->hex_layer[h] != count) {
                ok = 0;
                break;
            }
            hex_face(r->hex_vtx + 8 * h, f ^ 1, q);
            hbli_sort4(q);
            int64_t i = ft_find(&t, q);
            if (t.r2[i] == UINT32_MAX) break; /* a boundary face: Q_s or Q_I */
            ref = t.r1[i] == (uint32_t)(h * 8 + (f ^ 1) + 1) ? t.r2[i] : t.r1[i];
        }
        /* the walk ends on a boundary face; a wall quad cannot be reached from the wall
         * side in N steps of a conformal stack, but check that it is Q_I anyway */
        if (ok && count == N) {
            int is_wall = 0;
            for (int k = 0; k < 4 && !is_wall; k++) is_wall = q[k] < r->nv;
            c->covered += !is_wall;
        }
    }
    c->coverage = r->n_wall ? (double)c->covered / (double)r->n_wall : 1.0;
done:
    free(t.r1);
    free(t.r2);
    free(t.fp);
    return st;
}
