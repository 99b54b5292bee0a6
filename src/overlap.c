/*
 * overlap.c -- self-intersections of the layer's inner boundary Q_I and intersections of
 * Q_I with the wall Q_s (paper 5.4: where the layer is too thick for the volume, e.g. in
 * thin parts or opposite concave regions, its inner boundary crosses itself or the wall).
 *
 * Each quad is split into the triangles (0,1,2) and (0,2,3). Candidate pairs come from a
 * uniform grid, hashed so that its memory is linear in the number of quads whatever the
 * extent: each quad is entered in every cell its bounding box touches, and a pair is tested
 * only in the cell holding the low corner of the two boxes' intersection, so each pair is
 * tested once. Two triangles cross when an edge of one crosses the other (for triangles
 * that are not coplanar this is exactly the intersection); every sign is a 3x3
 * determinant in doubles, and a zero counts as "apart", so touching is not an overlap.
 */
#include "hbl_internal.h"

#include <math.h>

typedef struct cell_entry {
    uint64_t hash;
    int32_t ix, iy, iz;
    int32_t quad;
} cell_entry;

static int entry_cmp(const void *pa, const void *pb)
{
    const cell_entry *a = pa, *b = pb;
    if (a->hash != b->hash) return a->hash < b->hash ? -1 : 1;
    if (a->ix != b->ix) return a->ix < b->ix ? -1 : 1;
    if (a->iy != b->iy) return a->iy < b->iy ? -1 : 1;
    if (a->iz != b->iz) return a->iz < b->iz ? -1 : 1;
    return (a->quad > b->quad) - (a->quad < b->quad);
}

static uint64_t cell_hash(int32_t x, int32_t y, int32_t z)
{
    uint64_t h = (uint64_t)(uint32_t)x * 0x9E3779B97F4A7C15ull;
    h ^= (uint64_t)(uint32_t)y * 0xC2B2AE3D27D4EB4Full + (h << 6) + (h >> 2);
    h ^= (uint64_t)(uint32_t)z * 0x165667B19E3779F9ull + (h << 6) + (h >> 2);
    return h;
}

static double orient(const double *a, const double *b, const double *c, const double *p)
{
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    double v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double w[3] = {p[0] - a[0], p[1] - a[1], p[2] - a[2]};
    return u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0]) +
           u[2] * (v[0] * w[1] - v[1] * w[0]);
}

/* Does the open segment pq cross the open triangle abc? */
static int segment_crosses(const double *p, const double *q, const double *a, const double *b,
                           const double *c)
{
    double sp = orient(a, b, c, p), sq = orient(a, b, c, q);
    if (!((sp > 0 && sq < 0) || (sp < 0 && sq > 0))) return 0;
    double s1 = orient(p, q, a, b), s2 = orient(p, q, b, c), s3 = orient(p, q, c, a);
    return (s1 > 0 && s2 > 0 && s3 > 0) || (s1 < 0 && s2 < 0 && s3 < 0);
}

static int triangles_cross(const double *t[3], const double *u[3])
{
    for (int i = 0; i < 3; i++) {
        if (segment_crosses(t[i], t[(i + 1) % 3], u[0], u[1], u[2])) return 1;
        if (segment_crosses(u[i], u[(i + 1) % 3], t[0], t[1], t[2])) return 1;
    }
    return 0;
}

static int quads_share_node(const int32_t *a, const int32_t *b)
{
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++)
            if (a[i] == b[j]) return 1;
    return 0;
}

static int quads_cross(const double *xyz, const int32_t *a, const int32_t *b)
{
    static const int split[2][3] = {{0, 1, 2}, {0, 2, 3}};
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2; j++) {
            const double *t[3], *u[3];
            for (int k = 0; k < 3; k++) {
                t[k] = xyz + 3 * (int64_t)a[split[i][k]];
                u[k] = xyz + 3 * (int64_t)b[split[j][k]];
            }
            if (triangles_cross(t, u)) return 1;
        }
    return 0;
}

typedef struct qbox {
    double lo[3], hi[3];
} qbox;

static const int32_t *quad_of(const hbl_layer *l, int64_t q)
{
    return q < l->n_wall ? l->wall_vtx + 4 * q : l->inner_vtx + 4 * (q - l->n_wall);
}

/* Cell index of coordinate x along axis c, clamped to the int32 range. */
static int32_t cell_of(double x, double origin, double size)
{
    double c = floor((x - origin) / size);
    if (c > 1e9) c = 1e9;
    if (c < -1e9) c = -1e9;
    return (int32_t)c;
}

typedef struct pair_list {
    int32_t *v;
    int64_t n, cap;
} pair_list;

static int pair_cmp(const void *pa, const void *pb)
{
    const int32_t *a = pa, *b = pb;
    if (a[0] != b[0]) return a[0] < b[0] ? -1 : 1;
    return (a[1] > b[1]) - (a[1] < b[1]);
}

/* Test the pairs of one cell (entries [i0, i1) share the cell). */
static int test_cell(const hbl_layer *l, const qbox *box, const cell_entry *e, int64_t i0,
                     int64_t i1, double size, const double *origin, pair_list *out)
{
    for (int64_t i = i0; i < i1; i++)
        for (int64_t j = i + 1; j < i1; j++) {
            int32_t a = e[i].quad, b = e[j].quad;
            if (a < l->n_wall && b < l->n_wall) continue; /* the wall itself is valid */
            const qbox *A = &box[a], *B = &box[b];
            int apart = 0;
            double low[3];
            for (int c = 0; c < 3; c++) {
                if (A->hi[c] < B->lo[c] || B->hi[c] < A->lo[c]) apart = 1;
                low[c] = A->lo[c] > B->lo[c] ? A->lo[c] : B->lo[c];
            }
            if (apart) continue;
            if (cell_of(low[0], origin[0], size) != e[i].ix ||
                cell_of(low[1], origin[1], size) != e[i].iy ||
                cell_of(low[2], origin[2], size) != e[i].iz)
                continue; /* tested in the cell of the boxes' low corner */
            const int32_t *qa = quad_of(l, a), *qb = quad_of(l, b);
            if (quads_share_node(qa, qb) || !quads_cross(l->xyz, qa, qb)) continue;
            if (hbli_grow((void **)&out->v, &out->cap, 2 * out->n + 2, sizeof(int32_t))) return -1;
            out->v[2 * out->n] = a < b ? a : b;
            out->v[2 * out->n + 1] = a < b ? b : a;
            out->n++;
        }
    return 0;
}

/* Boxes of all quads, the grid's origin and its cell size (the mean largest box extent,
 * so a typical quad touches a few cells). */
static void quad_boxes(const hbl_layer *l, int64_t nq, qbox *box, double *origin, double *size)
{
    double sum = 0;
    for (int c = 0; c < 3; c++) origin[c] = HUGE_VAL;
    for (int64_t q = 0; q < nq; q++) {
        const int32_t *v = quad_of(l, q);
        double ext = 0;
        for (int c = 0; c < 3; c++) {
            double lo = HUGE_VAL, hi = -HUGE_VAL;
            for (int k = 0; k < 4; k++) {
                double x = l->xyz[3 * (int64_t)v[k] + c];
                lo = x < lo ? x : lo;
                hi = x > hi ? x : hi;
            }
            box[q].lo[c] = lo;
            box[q].hi[c] = hi;
            if (hi - lo > ext) ext = hi - lo;
            if (lo < origin[c]) origin[c] = lo;
        }
        sum += ext;
    }
    *size = nq > 0 && sum > 0 ? sum / (double)nq : 1.0;
}

hbl_status hbl_layer_overlaps(const hbl_layer *l, int64_t *n, int32_t **pairs, hbl_diag *d)
{
    *n = 0;
    *pairs = NULL;
    if (!l || !l->xyz)
        return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0, "hbl_layer_overlaps: no layer");
    int64_t nq = l->n_wall + l->n_inner;
    for (int64_t i = 0; i < 3 * l->n_nodes; i++)
        if (!isfinite(l->xyz[i]))
            return hbli_fail(d, HBL_ERR_INPUT, "non-finite", 0, i / 3 + 1,
                             "layer node %lld has a non-finite coordinate", (long long)(i / 3 + 1));
    qbox *box = hbli_malloc((size_t)nq, sizeof(qbox));
    if (!box) return hbli_nomem(d, "overlap boxes");
    double origin[3], size;
    quad_boxes(l, nq, box, origin, &size);
    int64_t ne = 0, cap = 0;
    cell_entry *e = NULL;
    hbl_status st = HBL_OK;
    for (int64_t q = 0; q < nq && st == HBL_OK; q++) {
        int32_t lo[3], hi[3];
        for (int c = 0; c < 3; c++) {
            lo[c] = cell_of(box[q].lo[c], origin[c], size);
            hi[c] = cell_of(box[q].hi[c], origin[c], size);
            /* a quad over 64 cells wide (64 times the mean size) is entered in its first 64
             * cells only, to bound the memory: a crossing beyond them is not seen */
            if (hi[c] - lo[c] > 64) hi[c] = lo[c] + 64;
        }
        for (int32_t x = lo[0]; x <= hi[0] && st == HBL_OK; x++)
            for (int32_t y = lo[1]; y <= hi[1] && st == HBL_OK; y++)
                for (int32_t z = lo[2]; z <= hi[2]; z++) {
                    if (hbli_grow((void **)&e, &cap, ne + 1, sizeof(cell_entry))) {
                        st = hbli_nomem(d, "overlap grid");
                        break;
                    }
                    e[ne++] = (cell_entry){cell_hash(x, y, z), x, y, z, (int32_t)q};
                }
    }
    pair_list out = {NULL, 0, 0};
    if (st == HBL_OK) {
        qsort(e, (size_t)ne, sizeof(cell_entry), entry_cmp);
        for (int64_t i = 0; i < ne && st == HBL_OK;) {
            int64_t j = i + 1;
            while (j < ne && e[j].ix == e[i].ix && e[j].iy == e[i].iy && e[j].iz == e[i].iz) j++;
            if (test_cell(l, box, e, i, j, size, origin, &out)) st = hbli_nomem(d, "overlap pairs");
            i = j;
        }
    }
    free(e);
    free(box);
    if (st != HBL_OK) {
        free(out.v);
        return st;
    }
    if (out.n) qsort(out.v, (size_t)out.n, 2 * sizeof(int32_t), pair_cmp);
    *n = out.n;
    *pairs = out.v;
    return HBL_OK;
}
