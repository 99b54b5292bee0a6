/*
 * bvh.c -- a static bounding-volume hierarchy over axis-aligned boxes: the proximity
 * queries of the geometry stage (overlaps of Q_I, the distance to the opposite wall, rays
 * through the wall) in O(n log n) build and output-sensitive queries, whatever the spread
 * of the element sizes (a uniform grid sized from the mean element degrades on a small
 * slab beside a large far-away component; a tree does not).
 *
 * Build: top down, each node split at the median of its items' box centres along the
 * longest axis of their extent (ties broken by item id), down to leaves of at most
 * LEAF_MAX items. The median split keeps the depth at log2(n / LEAF_MAX) + 1 whatever
 * the distribution, and the selection is by a fixed rule, so the tree -- and the order
 * in which every query reports its items -- depends only on the input boxes.
 *
 * The tree stores the items' boxes in leaf order, so the pair and box queries touch only
 * contiguous memory until they call the user's exact test.
 */
#include "hbl_internal.h"

#include <math.h>

#define LEAF_MAX 4
#define STACK_MAX 128 /* far above the depth of a median-split tree of 2^31 items */

/* ---- build ---------------------------------------------------------------------------- */

typedef struct builder {
    const double *lo, *hi; /* the caller's boxes, by item id: lo + stride i, hi + stride i */
    const uint32_t *key;   /* Morton codes by slot, sorted (hbli_bvh_build_morton only) */
    int32_t *item;
    hbli_bvh_node *node;
    double *ibox; /* [6 n] boxes in leaf order */
    int32_t n_nodes;
    int in_place; /* the *_boxes builds: ibox is the caller's box array, put into leaf
                     order in place (permute_to_slots), not filled at the leaves */
    int64_t stride;
} builder;

/* The boxes by item id, box[6 i .. 6 i + 5], into leaf order where they are (slot j takes
 * the box of item[j]), cycle by cycle: the *_boxes builds hold the boxes once. 0, or -1
 * out of memory (box unchanged). */
static int permute_to_slots(double *box, const int32_t *item, int32_t n)
{
    uint8_t *done = hbli_calloc((size_t)(n > 0 ? n : 1), 1);
    if (!done) return -1;
    for (int32_t s0 = 0; s0 < n; s0++) {
        if (done[s0]) continue;
        double first[6];
        memcpy(first, box + 6 * (int64_t)s0, sizeof first);
        for (int32_t j = s0;;) {
            done[j] = 1;
            int32_t k = item[j];
            if (k == s0) {
                memcpy(box + 6 * (int64_t)j, first, sizeof first);
                break;
            }
            memcpy(box + 6 * (int64_t)j, box + 6 * (int64_t)k, sizeof first);
            j = k;
        }
    }
    free(done);
    return 0;
}

static double centre(const builder *B, int32_t it, int axis)
{
    return B->lo[B->stride * it + axis] + B->hi[B->stride * it + axis];
}

/* Order of items a, b along axis: by box centre, then by id (a strict total order). */
static int before(const builder *B, int32_t a, int32_t b, int axis)
{
    double ca = centre(B, a, axis), cb = centre(B, b, axis);
    if (ca != cb) return ca < cb;
    return a < b;
}

static void swap_items(int32_t *v, int32_t i, int32_t j)
{
    int32_t t = v[i];
    v[i] = v[j];
    v[j] = t;
}

/* Rearrange v[0..n) so that v[k] is the item of rank k along axis, those before it in
 * front and those after it behind (Hoare selection, median-of-three pivots). */
static void select_kth(const builder *B, int32_t *v, int32_t n, int32_t k, int axis)
{
    int32_t l = 0, r = n - 1;
    while (r > l) {
        int32_t m = l + (r - l) / 2;
        if (before(B, v[m], v[l], axis)) swap_items(v, m, l);
        if (before(B, v[r], v[l], axis)) swap_items(v, r, l);
        if (before(B, v[r], v[m], axis)) swap_items(v, r, m);
        int32_t pivot = v[m], i = l, j = r;
        while (i <= j) {
            while (before(B, v[i], pivot, axis)) i++;
            while (before(B, pivot, v[j], axis)) j--;
            if (i <= j) swap_items(v, i++, j--);
        }
        if (k <= j) r = j;
        else if (k >= i) l = i;
        else return;
    }
}

static void node_box(const builder *B, const int32_t *v, int32_t n, hbli_bvh_node *nd,
                     double clo[3], double chi[3])
{
    for (int c = 0; c < 3; c++) {
        nd->lo[c] = clo[c] = HUGE_VAL;
        nd->hi[c] = chi[c] = -HUGE_VAL;
    }
    for (int32_t i = 0; i < n; i++) {
        int64_t o = B->stride * v[i];
        /* plain comparisons, not fmin/fmax: the boxes are finite (checked), and the
         * library calls were half of the build time */
        for (int c = 0; c < 3; c++) {
            double l = B->lo[o + c], h = B->hi[o + c], x = l + h;
            if (l < nd->lo[c]) nd->lo[c] = l;
            if (h > nd->hi[c]) nd->hi[c] = h;
            if (x < clo[c]) clo[c] = x;
            if (x > chi[c]) chi[c] = x;
        }
    }
}

/* Nodes below a node of m items (its descendants), g(m), and g(m + 1): the median split
 * halves m into m / 2 and m - m / 2, so g(2h) = 2 + 2 g(h), g(2h + 1) = 2 + g(h) + g(h + 1),
 * g(2h + 2) = 2 + 2 g(h + 1); O(log m). */
static void below_pair(int32_t m, int32_t *a, int32_t *b)
{
    if (m + 1 <= LEAF_MAX) {
        *a = *b = 0;
        return;
    }
    int32_t h = m / 2, x, y;
    below_pair(h, &x, &y);
    if (m % 2 == 0) {
        *a = m <= LEAF_MAX ? 0 : 2 + 2 * x;
        *b = 2 + x + y;
    } else {
        *a = m <= LEAF_MAX ? 0 : 2 + x + y;
        *b = 2 + 2 * y;
    }
}

static int32_t nodes_below(int32_t m)
{
    int32_t a, b;
    below_pair(m, &a, &b);
    return a;
}

/* Node `at` over item[first .. first + n), the ones below it from `start` on, in the
 * order of a depth-first build: its children are the pair (start, start + 1), the left
 * child's nodes follow them, then the right child's. Returns the split (0: a leaf). */
static int32_t build_one(builder *B, int32_t at, int32_t first, int32_t n, int32_t start)
{
    hbli_bvh_node *nd = &B->node[at];
    double clo[3], chi[3];
    node_box(B, B->item + first, n, nd, clo, chi);
    if (n <= LEAF_MAX) {
        nd->first = first;
        nd->count = n;
        for (int32_t i = 0; i < n && !B->in_place; i++) {
            int64_t o = 3 * (int64_t)B->item[first + i], q = 6 * ((int64_t)first + i);
            for (int c = 0; c < 3; c++) {
                B->ibox[q + c] = B->lo[o + c];
                B->ibox[q + 3 + c] = B->hi[o + c];
            }
        }
        return 0;
    }
    int axis = 0;
    for (int c = 1; c < 3; c++)
        if (chi[c] - clo[c] > chi[axis] - clo[axis]) axis = c;
    int32_t half = n / 2;
    select_kth(B, B->item + first, n, half, axis);
    nd->first = start;
    nd->count = 0;
    return half;
}

static void build_node(builder *B, int32_t at, int32_t first, int32_t n, int32_t start)
{
    int32_t half = build_one(B, at, first, n, start);
    if (!half) return;
    build_node(B, start, first, half, start + 2);
    build_node(B, start + 1, first + half, n - half, start + 2 + nodes_below(half));
}

/* The build through a parallel-for: the top levels one level at a time (the nodes of a
 * level at once), then the subtrees below them as separate tasks. Every node lands where
 * the depth-first build puts it, so the tree is the same bit for bit. */
#define BUILD_PIECES 64      /* subtrees built as tasks */
#define BUILD_PAR_MIN 32768  /* fewer items: the plain build */

typedef struct build_job {
    int32_t at, first, n, start;
} build_job;

typedef struct build_task {
    builder *B;
    const build_job *job;
    build_job *next; /* [2 per job]: children (n = 0: none) */
} build_task;

static void build_level(void *user, int64_t k)
{
    build_task *T = user;
    const build_job *j = &T->job[k];
    int32_t half = build_one(T->B, j->at, j->first, j->n, j->start);
    build_job *c = T->next + 2 * k;
    if (!half) {
        c[0].n = c[1].n = 0;
        return;
    }
    c[0] = (build_job){j->start, j->first, half, j->start + 2};
    c[1] = (build_job){j->start + 1, j->first + half, j->n - half,
                       j->start + 2 + nodes_below(half)};
}

static void build_subtree(void *user, int64_t k)
{
    build_task *T = user;
    const build_job *j = &T->job[k];
    build_node(T->B, j->at, j->first, j->n, j->start);
}

/* 0, or -1 out of memory (then nothing was built). */
static int build_parallel(builder *B, int32_t n, const hbl_parallel *par)
{
    build_job *job = hbli_malloc(2 * BUILD_PIECES, sizeof(build_job));
    build_job *next = hbli_malloc(4 * BUILD_PIECES, sizeof(build_job));
    if (!job || !next) {
        free(job);
        free(next);
        return -1;
    }
    int64_t nj = 1;
    job[0] = (build_job){0, 0, n, 1};
    build_task T = {B, job, next};
    while (nj > 0 && nj < BUILD_PIECES) {
        hbli_parallel_for(par, nj, build_level, &T);
        int64_t m = 0;
        for (int64_t k = 0; k < 2 * nj; k++)
            if (next[k].n > 0) job[m++] = next[k];
        nj = m;
    }
    hbli_parallel_for(par, nj, build_subtree, &T);
    free(job);
    free(next);
    return 0;
}

hbl_status hbli_bvh_build(hbli_bvh *b, int32_t n, const double *lo, const double *hi,
                          hbl_diag *d)
{
    return hbli_bvh_build_parallel(b, n, lo, hi, NULL, d);
}

/* The arguments and every box lo + stride i, hi + stride i checked (finite, lo <= hi), and
 * the extent of the box centres into clo, chi (NULL: not wanted); on failure box (the
 * caller's array a *_boxes build takes, or NULL) is freed. */
static hbl_status check_boxes(int32_t n, const double *lo, const double *hi, int64_t stride,
                              double *box, double clo[3], double chi[3], hbl_diag *d)
{
    if (n < 0 || (n > 0 && (!lo || !hi))) {
        free(box);
        return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0, "hbli_bvh_build: bad boxes");
    }
    for (int c = 0; clo && c < 3; c++) {
        clo[c] = HUGE_VAL;
        chi[c] = -HUGE_VAL;
    }
    for (int64_t i = 0; i < n; i++)
        for (int c = 0; c < 3; c++) {
            double l = lo[stride * i + c], h = hi[stride * i + c];
            if (!isfinite(l) || !isfinite(h) || l > h) {
                free(box);
                return hbli_fail(d, HBL_ERR_INPUT, "non-finite", 0, i + 1,
                                 "element %lld has a non-finite or empty bounding box",
                                 (long long)(i + 1));
            }
            if (!clo) continue;
            double x = 0.5 * l + 0.5 * h;
            if (x < clo[c]) clo[c] = x;
            if (x > chi[c]) chi[c] = x;
        }
    return HBL_OK;
}

/* Boxes lo + stride i, hi + stride i; box: NULL, or the caller's [6 n] interleaved
 * boxes (lo = box, hi = box + 3, stride 6), which become the tree's ibox (freed on
 * failure). */
static hbl_status median_build(hbli_bvh *b, int32_t n, const double *lo, const double *hi,
                               int64_t stride, double *box, const hbl_parallel *par,
                               hbl_diag *d)
{
    memset(b, 0, sizeof *b);
    hbl_status st = check_boxes(n, lo, hi, stride, box, NULL, NULL, d);
    if (st != HBL_OK) return st;
    b->n_items = n;
    if (n == 0) {
        free(box);
        return HBL_OK;
    }
    b->item = hbli_malloc((size_t)n, sizeof(int32_t));
    b->node = hbli_malloc(2 * (size_t)n, sizeof(hbli_bvh_node));
    b->ibox = box ? box : hbli_malloc(6 * (size_t)n, sizeof(double));
    if (!b->item || !b->node || !b->ibox) {
        hbli_bvh_free(b);
        return hbli_nomem(d, "bounding-volume hierarchy");
    }
    for (int32_t i = 0; i < n; i++) b->item[i] = i;
    builder B = {lo, hi, NULL, b->item, b->node, b->ibox, 1, box != NULL, stride};
    if (!hbli_parallel_active(par) || n < BUILD_PAR_MIN || build_parallel(&B, n, par))
        build_node(&B, 0, 0, n, 1);
    b->n_nodes = 1 + nodes_below(n);
    if (box && permute_to_slots(box, b->item, n)) {
        hbli_bvh_free(b);
        return hbli_nomem(d, "bounding-volume hierarchy");
    }
    return HBL_OK;
}

hbl_status hbli_bvh_build_parallel(hbli_bvh *b, int32_t n, const double *lo, const double *hi,
                                   const hbl_parallel *par, hbl_diag *d)
{
    return median_build(b, n, lo, hi, 3, NULL, par, d);
}

hbl_status hbli_bvh_build_boxes(hbli_bvh *b, int32_t n, double *box, const hbl_parallel *par,
                                hbl_diag *d)
{
    return median_build(b, n, box, box ? box + 3 : NULL, 6, box, par, d);
}

/* ---- build along a space-filling curve --------------------------------------------------- */

/* 10 bits of x spread to every third bit. */
static uint32_t spread3(uint32_t x)
{
    x &= 0x3ff;
    x = (x | (x << 16)) & 0x030000ff;
    x = (x | (x << 8)) & 0x0300f00f;
    x = (x | (x << 4)) & 0x030c30c3;
    x = (x | (x << 2)) & 0x09249249;
    return x;
}

/* Node `at` over the sorted item[first .. first + n): halves by rank, boxes bottom up. */
static void morton_node(builder *B, int32_t at, int32_t first, int32_t n)
{
    hbli_bvh_node *nd = &B->node[at];
    if (n <= LEAF_MAX) {
        nd->first = first;
        nd->count = n;
        for (int c = 0; c < 3; c++) {
            nd->lo[c] = HUGE_VAL;
            nd->hi[c] = -HUGE_VAL;
        }
        for (int32_t i = 0; i < n; i++) {
            int64_t o = 3 * (int64_t)B->item[first + i], q = 6 * ((int64_t)first + i);
            for (int c = 0; c < 3; c++) {
                double l = B->in_place ? B->ibox[q + c] : B->lo[o + c];
                double h = B->in_place ? B->ibox[q + 3 + c] : B->hi[o + c];
                B->ibox[q + c] = l;
                B->ibox[q + 3 + c] = h;
                if (l < nd->lo[c]) nd->lo[c] = l;
                if (h > nd->hi[c]) nd->hi[c] = h;
            }
        }
        return;
    }
    /* split where the highest bit in which the codes of the range differ turns to 1
     * (an octree cell boundary: compact halves), by rank when the codes are all equal */
    int32_t half = n / 2, left = B->n_nodes;
    uint32_t ka = B->key[first], kb = B->key[first + n - 1];
    if (ka != kb) {
        uint32_t x = ka ^ kb, bit = 1u << 31;
        while (!(x & bit)) bit >>= 1;
        int32_t lo = 0, hi = n - 1; /* first rank whose code has the bit set */
        while (lo < hi) {
            int32_t mid = lo + (hi - lo) / 2;
            if (B->key[first + mid] & bit) hi = mid;
            else lo = mid + 1;
        }
        half = lo;
    }
    B->n_nodes += 2;
    nd->first = left;
    nd->count = 0;
    morton_node(B, left, first, half);
    morton_node(B, left + 1, first + half, n - half);
    nd = &B->node[at];
    const hbli_bvh_node *l = &B->node[left], *r = &B->node[left + 1];
    for (int c = 0; c < 3; c++) {
        nd->lo[c] = l->lo[c] < r->lo[c] ? l->lo[c] : r->lo[c];
        nd->hi[c] = l->hi[c] > r->hi[c] ? l->hi[c] : r->hi[c];
    }
}

/* Boxes lo + stride i, hi + stride i; box: NULL, or the caller's [6 n] interleaved
 * boxes (lo = box, hi = box + 3, stride 6), which become the tree's ibox. */
static hbl_status morton_build(hbli_bvh *b, int32_t n, const double *lo, const double *hi,
                               int64_t stride, double *box, hbl_diag *d)
{
    memset(b, 0, sizeof *b);
    double glo[3], ghi[3];
    hbl_status st = check_boxes(n, lo, hi, stride, box, glo, ghi, d);
    if (st != HBL_OK) return st;
    b->n_items = n;
    if (n == 0) {
        free(box);
        return HBL_OK;
    }
    b->item = hbli_malloc((size_t)n, sizeof(int32_t));
    b->node = hbli_malloc(2 * (size_t)n, sizeof(hbli_bvh_node));
    b->ibox = box ? box : hbli_malloc(6 * (size_t)n, sizeof(double));
    uint32_t *key = hbli_malloc((size_t)n, sizeof(uint32_t));
    uint64_t *pk = hbli_malloc((size_t)n, sizeof(uint64_t));
    uint64_t *tmp = hbli_malloc((size_t)n, sizeof(uint64_t));
    if (!b->item || !b->node || !b->ibox || !key || !pk || !tmp) {
        free(key);
        free(pk);
        free(tmp);
        hbli_bvh_free(b);
        return hbli_nomem(d, "bounding-volume hierarchy");
    }
    /* Morton code of each box centre on a 1024^3 grid over the centres' extent */
    double scale[3];
    for (int c = 0; c < 3; c++) scale[c] = ghi[c] > glo[c] ? 1023.0 / (ghi[c] - glo[c]) : 0;
    for (int32_t i = 0; i < n; i++) {
        uint32_t code = 0;
        for (int c = 0; c < 3; c++) {
            double x = (0.5 * lo[stride * i + c] + 0.5 * hi[stride * i + c] - glo[c]) *
                       scale[c];
            uint32_t q = x <= 0 ? 0 : x >= 1023 ? 1023 : (uint32_t)x;
            code |= spread3(q) << c;
        }
        pk[i] = (uint64_t)code << 32 | (uint32_t)i;
    }
    /* stable radix sort by code, 4 passes of 8 bits on (code, id) packed in 64 bits, read
     * in sequence (not through the ids): ties keep the id order */
    for (int pass = 0; pass < 4; pass++) {
        int32_t count[257];
        memset(count, 0, sizeof count);
        int sh = 32 + 8 * pass;
        for (int32_t i = 0; i < n; i++) count[((pk[i] >> sh) & 0xff) + 1]++;
        for (int k = 0; k < 256; k++) count[k + 1] += count[k];
        for (int32_t i = 0; i < n; i++) tmp[count[(pk[i] >> sh) & 0xff]++] = pk[i];
        uint64_t *x = pk;
        pk = tmp;
        tmp = x;
    }
    for (int32_t i = 0; i < n; i++) {
        b->item[i] = (int32_t)(uint32_t)pk[i];
        key[i] = (uint32_t)(pk[i] >> 32); /* from here on by slot */
    }
    free(pk);
    free(tmp);
    if (box && permute_to_slots(box, b->item, n)) {
        free(key);
        hbli_bvh_free(b);
        return hbli_nomem(d, "bounding-volume hierarchy");
    }
    builder B = {box ? NULL : lo, box ? NULL : hi, key, b->item, b->node, b->ibox, 1,
                 box != NULL, 3};
    morton_node(&B, 0, 0, n);
    free(key);
    b->n_nodes = B.n_nodes;
    return HBL_OK;
}

hbl_status hbli_bvh_build_morton(hbli_bvh *b, int32_t n, const double *lo, const double *hi,
                                 hbl_diag *d)
{
    return morton_build(b, n, lo, hi, 3, NULL, d);
}

hbl_status hbli_bvh_build_morton_boxes(hbli_bvh *b, int32_t n, double *box, hbl_diag *d)
{
    return morton_build(b, n, box, box ? box + 3 : NULL, 6, box, d);
}

void hbli_bvh_free(hbli_bvh *b)
{
    if (!b) return;
    free(b->item);
    free(b->node);
    free(b->ibox);
    memset(b, 0, sizeof *b);
}

/* ---- box queries -------------------------------------------------------------------------- */

static int boxes_meet(const double *alo, const double *ahi, const double *blo, const double *bhi)
{
    return alo[0] <= bhi[0] && blo[0] <= ahi[0] && alo[1] <= bhi[1] && blo[1] <= ahi[1] &&
           alo[2] <= bhi[2] && blo[2] <= ahi[2];
}

static int item_meets(const hbli_bvh *b, int32_t slot, const double *lo, const double *hi)
{
    const double *q = b->ibox + 6 * (int64_t)slot;
    return boxes_meet(q, q + 3, lo, hi);
}

static int report_pair(const hbli_bvh *b, int32_t sa, int32_t sb,
                       int (*pair)(void *, int32_t, int32_t), void *user)
{
    const double *qa = b->ibox + 6 * (int64_t)sa, *qb = b->ibox + 6 * (int64_t)sb;
    if (!boxes_meet(qa, qa + 3, qb, qb + 3)) return 0;
    int32_t i = b->item[sa], j = b->item[sb];
    return i < j ? pair(user, i, j) : pair(user, j, i);
}

/* Pairs with one item under node a and the other under node b (a != b, disjoint). */
static int cross_pairs(const hbli_bvh *b, int32_t a, int32_t c,
                       int (*pair)(void *, int32_t, int32_t), void *user)
{
    const hbli_bvh_node *A = &b->node[a], *C = &b->node[c];
    if (!boxes_meet(A->lo, A->hi, C->lo, C->hi)) return 0;
    if (A->count && C->count) {
        for (int32_t i = 0; i < A->count; i++)
            for (int32_t j = 0; j < C->count; j++) {
                int r = report_pair(b, A->first + i, C->first + j, pair, user);
                if (r) return r;
            }
        return 0;
    }
    /* descend the inner node (the wider one when both are inner) */
    int split_a = !A->count && (C->count || A->hi[0] - A->lo[0] + A->hi[1] - A->lo[1] +
                                                    A->hi[2] - A->lo[2] >=
                                                C->hi[0] - C->lo[0] + C->hi[1] - C->lo[1] +
                                                    C->hi[2] - C->lo[2]);
    int r;
    if (split_a) {
        if ((r = cross_pairs(b, A->first, c, pair, user))) return r;
        return cross_pairs(b, A->first + 1, c, pair, user);
    }
    if ((r = cross_pairs(b, a, C->first, pair, user))) return r;
    return cross_pairs(b, a, C->first + 1, pair, user);
}

static int self_pairs(const hbli_bvh *b, int32_t a, int (*pair)(void *, int32_t, int32_t),
                      void *user)
{
    const hbli_bvh_node *A = &b->node[a];
    int r;
    if (A->count) {
        for (int32_t i = 0; i < A->count; i++)
            for (int32_t j = i + 1; j < A->count; j++)
                if ((r = report_pair(b, A->first + i, A->first + j, pair, user))) return r;
        return 0;
    }
    if ((r = self_pairs(b, A->first, pair, user))) return r;
    if ((r = self_pairs(b, A->first + 1, pair, user))) return r;
    return cross_pairs(b, A->first, A->first + 1, pair, user);
}

int hbli_bvh_self_pairs(const hbli_bvh *b, int (*pair)(void *user, int32_t i, int32_t j),
                        void *user)
{
    return b->n_items > 0 ? self_pairs(b, 0, pair, user) : 0;
}

/* ---- the pair walk in pieces (for a parallel-for) ---------------------------------------
 * hbli_bvh_self_pairs is self(root), and self(a) = self(left) + self(right) + cross(left,
 * right), cross(a, c) = nothing when their boxes are apart, else the two crosses of the
 * node it descends. Replacing each job by its pieces, in that order, level by level,
 * keeps the concatenation of the jobs' pairs equal to the walk's, pair for pair. */

static int expand_job(const hbli_bvh *b, const int32_t job[2], int32_t out[3][2])
{
    const hbli_bvh_node *A = &b->node[job[0]];
    if (job[0] == job[1]) {
        if (A->count) return -1; /* a leaf: kept */
        int32_t l = A->first, r = A->first + 1;
        out[0][0] = out[0][1] = l;
        out[1][0] = out[1][1] = r;
        out[2][0] = l;
        out[2][1] = r;
        return 3;
    }
    const hbli_bvh_node *C = &b->node[job[1]];
    if (!boxes_meet(A->lo, A->hi, C->lo, C->hi)) return 0;
    if (A->count && C->count) return -1;
    int split_a = !A->count && (C->count || A->hi[0] - A->lo[0] + A->hi[1] - A->lo[1] +
                                                    A->hi[2] - A->lo[2] >=
                                                C->hi[0] - C->lo[0] + C->hi[1] - C->lo[1] +
                                                    C->hi[2] - C->lo[2]);
    for (int k = 0; k < 2; k++) {
        out[k][0] = split_a ? A->first + k : job[0];
        out[k][1] = split_a ? job[1] : C->first + k;
    }
    return 2;
}

int64_t hbli_bvh_pair_jobs(const hbli_bvh *b, int64_t target, int32_t **jobs)
{
    *jobs = NULL;
    if (b->n_items == 0) return 0;
    int64_t n = 1, cap = 0;
    int32_t *v = NULL;
    if (hbli_grow((void **)&v, &cap, 2, sizeof(int32_t))) return -1;
    v[0] = v[1] = 0;
    while (n < target) {
        int32_t *w = NULL;
        int64_t m = 0, wcap = 0, changed = 0;
        for (int64_t k = 0; k < n; k++) {
            int32_t out[3][2];
            int c = expand_job(b, v + 2 * k, out);
            if (hbli_grow((void **)&w, &wcap, 2 * (m + (c < 0 ? 1 : c)), sizeof(int32_t))) {
                free(v);
                free(w);
                return -1;
            }
            if (c < 0) {
                w[2 * m] = v[2 * k];
                w[2 * m + 1] = v[2 * k + 1];
                m++;
                continue;
            }
            changed = 1;
            for (int i = 0; i < c; i++, m++) {
                w[2 * m] = out[i][0];
                w[2 * m + 1] = out[i][1];
            }
        }
        free(v);
        v = w;
        n = m;
        if (!changed || n == 0) break;
    }
    if (n == 0) {
        free(v);
        v = NULL;
    }
    *jobs = v;
    return n;
}

int hbli_bvh_job_pairs(const hbli_bvh *b, const int32_t job[2],
                       int (*pair)(void *user, int32_t i, int32_t j), void *user)
{
    if (b->n_items == 0) return 0;
    return job[0] == job[1] ? self_pairs(b, job[0], pair, user)
                            : cross_pairs(b, job[0], job[1], pair, user);
}

int hbli_bvh_query_box(const hbli_bvh *b, const double lo[3], const double hi[3],
                       int (*visit)(void *user, int32_t item), void *user)
{
    if (b->n_items == 0) return 0;
    int32_t stack[STACK_MAX], top = 0;
    stack[top++] = 0;
    while (top > 0) {
        const hbli_bvh_node *nd = &b->node[stack[--top]];
        if (!boxes_meet(nd->lo, nd->hi, lo, hi)) continue;
        if (nd->count) {
            for (int32_t i = 0; i < nd->count; i++)
                if (item_meets(b, nd->first + i, lo, hi)) {
                    int r = visit(user, b->item[nd->first + i]);
                    if (r) return r;
                }
            continue;
        }
        /* right pushed first: the left subtree is visited first */
        stack[top++] = nd->first + 1;
        stack[top++] = nd->first;
    }
    return 0;
}

/* ---- nearest item and first hit --------------------------------------------------------- */

static double box_dist2(const hbli_bvh_node *nd, const double p[3])
{
    double s = 0;
    for (int c = 0; c < 3; c++) {
        double t = p[c] < nd->lo[c] ? nd->lo[c] - p[c] : p[c] > nd->hi[c] ? p[c] - nd->hi[c] : 0;
        s += t * t;
    }
    return s;
}

double hbli_bvh_nearest(const hbli_bvh *b, const double p[3], double max_d2,
                        double (*dist2)(void *user, int32_t item, const double p[3]),
                        void *user, int32_t *best)
{
    *best = -1;
    double bd = max_d2;
    if (b->n_items == 0) return bd;
    int32_t stack[STACK_MAX], top = 0;
    double sd[STACK_MAX];
    stack[top] = 0;
    sd[top++] = box_dist2(&b->node[0], p);
    while (top > 0) {
        top--;
        if (!(sd[top] < bd)) continue;
        const hbli_bvh_node *nd = &b->node[stack[top]];
        if (nd->count) {
            for (int32_t i = 0; i < nd->count; i++) {
                int32_t it = b->item[nd->first + i];
                double dd = dist2(user, it, p);
                /* equal distances: the smaller id, so the answer does not depend on the
                 * tree's shape */
                if (dd < bd || (dd == bd && *best >= 0 && it < *best)) {
                    bd = dd;
                    *best = it;
                }
            }
            continue;
        }
        int32_t l = nd->first, r = nd->first + 1;
        double dl = box_dist2(&b->node[l], p), dr = box_dist2(&b->node[r], p);
        /* nearer child on top of the stack: visited first, it tightens bd soonest */
        if (dl <= dr) {
            stack[top] = r, sd[top++] = dr;
            stack[top] = l, sd[top++] = dl;
        } else {
            stack[top] = l, sd[top++] = dl;
            stack[top] = r, sd[top++] = dr;
        }
    }
    return bd;
}

/* Entry parameter of the ray into a node's box (INFINITY when it misses within tmax). */
static double box_entry(const hbli_bvh_node *nd, const double o[3], const double inv[3],
                        double tmax)
{
    double t0 = 0, t1 = tmax;
    for (int c = 0; c < 3; c++) {
        if (isinf(inv[c])) { /* parallel to the slab: inside it or never */
            if (o[c] < nd->lo[c] || o[c] > nd->hi[c]) return INFINITY;
            continue;
        }
        double a = (nd->lo[c] - o[c]) * inv[c], z = (nd->hi[c] - o[c]) * inv[c];
        if (a > z) {
            double t = a;
            a = z;
            z = t;
        }
        t0 = a > t0 ? a : t0;
        t1 = z < t1 ? z : t1;
        if (t0 > t1) return INFINITY;
    }
    return t0;
}

double hbli_bvh_ray(const hbli_bvh *b, const double o[3], const double dir[3], double tmax,
                    double (*hit)(void *user, int32_t item, const double o[3],
                                  const double dir[3], double tmax),
                    void *user, int32_t *best)
{
    *best = -1;
    double bt = tmax;
    if (b->n_items == 0) return bt;
    double inv[3];
    for (int c = 0; c < 3; c++) inv[c] = dir[c] != 0 ? 1.0 / dir[c] : INFINITY;
    int32_t stack[STACK_MAX], top = 0;
    double st[STACK_MAX];
    double t0 = box_entry(&b->node[0], o, inv, bt);
    if (isinf(t0)) return bt;
    stack[top] = 0;
    st[top++] = t0;
    while (top > 0) {
        top--;
        if (!(st[top] <= bt)) continue;
        const hbli_bvh_node *nd = &b->node[stack[top]];
        if (nd->count) {
            for (int32_t i = 0; i < nd->count; i++) {
                int32_t it = b->item[nd->first + i];
                double t = hit(user, it, o, dir, bt);
                if (t < bt || (t == bt && *best >= 0 && it < *best)) {
                    bt = t;
                    *best = it;
                }
            }
            continue;
        }
        int32_t l = nd->first, r = nd->first + 1;
        double tl = box_entry(&b->node[l], o, inv, bt), tr = box_entry(&b->node[r], o, inv, bt);
        if (tl <= tr) {
            if (!isinf(tr)) stack[top] = r, st[top++] = tr;
            if (!isinf(tl)) stack[top] = l, st[top++] = tl;
        } else {
            if (!isinf(tl)) stack[top] = l, st[top++] = tl;
            if (!isinf(tr)) stack[top] = r, st[top++] = tr;
        }
    }
    return bt;
}
