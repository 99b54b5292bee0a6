/*
 * prop1.c -- Proposition 1 of the paper (section 3.3) and the recursive reduction of
 * Appendix A (Listing 1).
 *
 * Two uses:
 *  - hbl_prop1_realizable: the test on concrete valences. A valence-one boundary vertex
 *    always forms a triangle with its two neighbours (Fig. 6.a), so every polygon obtained
 *    by ablating such vertices must itself pass the counting conditions.
 *  - hbli_p1_reduce: the reduced polygons the solver needs before the values are known,
 *    enumerated from the domains (a vertex may be ablated only if the value that makes it
 *    1 after the shifts is in its domain). Each reduced polygon becomes a guarded
 *    constraint "guard literals hold => body holds" (Appendix A, "Example of integer
 *    constraints").
 */
#include "hbl_internal.h"

#include <stdint.h>

/* Counting conditions of Proposition 1 on one (reduced) polygon of k values. The
 * "no two consecutive 1s" condition is not tested here: it follows from the child
 * polygon in which one of the two is ablated (its neighbour then drops to 0). */
static int p1_body_holds(int k, const int *v)
{
    int n1 = 0, n2 = 0;
    for (int i = 0; i < k; i++) {
        if (v[i] <= 0) return 0;
        n1 += v[i] == 1;
        n2 += v[i] == 2;
    }
    if (n2 == k - 1) return 0;
    if (k == 3 && n1 != 0 && n1 != 3) return 0;
    return 1;
}

/* v[0..k-1]: current polygon. scratch: room for the deeper levels (k-1 + k-2 + ...). */
static int p1_check(int k, const int *v, int *scratch)
{
    if (!p1_body_holds(k, v)) return 0;
    if (k == 3) return 1;
    int *w = scratch;
    for (int i = 0; i < k; i++) {
        if (v[i] != 1) continue;
        int j = 0;
        for (int t = 1; t < k; t++) w[j++] = v[(i + t) % k];
        /* w[0] is the next vertex of i, w[k-2] the previous one: both lose the triangle */
        w[0]--;
        w[k - 2]--;
        if (!p1_check(k - 1, w, scratch + (k - 1))) return 0;
    }
    return 1;
}

int hbl_prop1_realizable(int m, const int n[])
{
    if (m < 3 || !n) return 0;
    /* levels need m-1 + m-2 + ... + 3 < m*m/2 ints */
    enum { STACK_M = 128 };
    int buf[STACK_M * STACK_M / 2];
    int *scratch = buf;
    if (m > STACK_M) {
        /* a vertex of valence > 128 never occurs in a mesh; an allocation failure there
         * answers "no", the safe side for a caller that then falls back to all-2 */
        scratch = hbli_malloc((size_t)m * (size_t)m / 2 + 1, sizeof *scratch);
        if (!scratch) return 0;
    }
    int ok = p1_check(m, n, scratch);
    if (scratch != buf) free(scratch);
    return ok;
}

/* ---- reductions over domains ------------------------------------------------------ */

typedef struct p1_builder {
    int m;
    const int *lo, *hi;
    hbli_p1_reductions *out;
    int64_t cap_k, cap_ng, cap_hash, cap_goff, cap_roff, cap_gpos, cap_gval, cap_rpos, cap_rsh;
    uint64_t *hash; /* one per reduced polygon, for duplicate detection */
    int failed;
} p1_builder;

static uint64_t mix64(uint64_t h, uint64_t x)
{
    h ^= x + 0x9E3779B97F4A7C15u + (h << 6) + (h >> 2);
    return h * 0xBF58476D1CE4E5B9u;
}

/* Key of a reduced polygon: its guard literal set (sorted by position) and its
 * remaining positions with shifts (in cyclic order starting from the smallest
 * position). Two ablation orders that commute give the same key. */
static uint64_t p1_key(int ng, const int *gpos_sorted, const int *gval_sorted, int k,
                       const int *rpos, const int *rsh)
{
    uint64_t h = (uint64_t)ng * 131u + (uint64_t)k;
    for (int i = 0; i < ng; i++)
        h = mix64(h, (uint64_t)(uint32_t)gpos_sorted[i] << 8 ^ (uint64_t)(uint32_t)gval_sorted[i]);
    for (int i = 0; i < k; i++)
        h = mix64(h, (uint64_t)(uint32_t)rpos[i] << 16 ^ (uint64_t)(uint32_t)(rsh[i] + 1024));
    return h;
}

static int p1_same(const hbli_p1_reductions *r, int64_t e, int ng, const int *gp,
                   const int *gv, int k, const int *rp, const int *rs)
{
    if (r->n_guard[e] != ng || r->k[e] != k) return 0;
    for (int i = 0; i < ng; i++)
        if (r->g_pos[r->g_off[e] + i] != gp[i] || r->g_val[r->g_off[e] + i] != gv[i]) return 0;
    for (int i = 0; i < k; i++)
        if (r->r_pos[r->r_off[e] + i] != rp[i] || r->r_shift[r->r_off[e] + i] != rs[i])
            return 0;
    return 1;
}

/* Appends one reduced polygon unless already present. Returns 1 if new, 0 if a
 * duplicate, -1 on allocation failure. */
static int p1_add(p1_builder *b, int ng, const int *gpos, const int *gval, int k,
                  const int *rpos, const int *rsh)
{
    hbli_p1_reductions *r = b->out;
    int gp[HBLI_P1_MAX_M], gv[HBLI_P1_MAX_M];
    for (int i = 0; i < ng; i++) {
        int j = i;
        while (j > 0 && gp[j - 1] > gpos[i]) {
            gp[j] = gp[j - 1];
            gv[j] = gv[j - 1];
            j--;
        }
        gp[j] = gpos[i];
        gv[j] = gval[i];
    }
    uint64_t h = p1_key(ng, gp, gv, k, rpos, rsh);
    for (int64_t e = 0; e < r->count; e++)
        if (b->hash[e] == h && p1_same(r, e, ng, gp, gv, k, rpos, rsh)) return 0;
    int64_t c = r->count;
    int64_t g0 = r->g_off[c], r0 = r->r_off[c];
    if (hbli_grow((void **)&r->k, &b->cap_k, c + 1, sizeof *r->k) ||
        hbli_grow((void **)&r->n_guard, &b->cap_ng, c + 1, sizeof *r->n_guard) ||
        hbli_grow((void **)&b->hash, &b->cap_hash, c + 1, sizeof *b->hash) ||
        hbli_grow((void **)&r->g_off, &b->cap_goff, c + 2, sizeof *r->g_off) ||
        hbli_grow((void **)&r->r_off, &b->cap_roff, c + 2, sizeof *r->r_off) ||
        hbli_grow((void **)&r->g_pos, &b->cap_gpos, g0 + ng + 1, sizeof *r->g_pos) ||
        hbli_grow((void **)&r->g_val, &b->cap_gval, g0 + ng + 1, sizeof *r->g_val) ||
        hbli_grow((void **)&r->r_pos, &b->cap_rpos, r0 + k, sizeof *r->r_pos) ||
        hbli_grow((void **)&r->r_shift, &b->cap_rsh, r0 + k, sizeof *r->r_shift))
        return -1;
    for (int i = 0; i < ng; i++) {
        r->g_pos[g0 + i] = (int32_t)gp[i];
        r->g_val[g0 + i] = (int32_t)gv[i];
    }
    for (int i = 0; i < k; i++) {
        r->r_pos[r0 + i] = (int32_t)rpos[i];
        r->r_shift[r0 + i] = (int32_t)rsh[i];
    }
    r->k[c] = (int32_t)k;
    r->n_guard[c] = (int32_t)ng;
    b->hash[c] = h;
    r->g_off[c + 1] = g0 + ng;
    r->r_off[c + 1] = r0 + k;
    r->count = c + 1;
    return 1;
}

/* Listing 1 with domains: rpos/rsh hold the k remaining positions in cyclic order and
 * their shifts (<= 0); gpos/gval the ablations made so far. */
static void p1_recurse(p1_builder *b, int ng, int *gpos, int *gval, int k, const int *rpos,
                       const int *rsh)
{
    if (b->failed) return;
    int added = p1_add(b, ng, gpos, gval, k, rpos, rsh);
    if (added < 0) {
        b->failed = 1;
        return;
    }
    /* a duplicate has had its children generated already */
    if (added == 0 || k == 3) return;
    int np[HBLI_P1_MAX_M], ns[HBLI_P1_MAX_M];
    for (int i = 0; i < k; i++) {
        int need = 1 - rsh[i]; /* original value that makes this vertex 1 after shifts */
        int p = rpos[i];
        if (need < b->lo[p] || need > b->hi[p]) continue;
        /* rotate so that the remaining ones start after i: next of i first, prev last */
        for (int t = 1; t < k; t++) {
            np[t - 1] = rpos[(i + t) % k];
            ns[t - 1] = rsh[(i + t) % k];
        }
        ns[0]--;
        ns[k - 2]--;
        /* a shift that leaves no value of the domain above 0 makes the child's body false
         * whatever happens; it is still listed, so that the guard literal gets pruned */
        gpos[ng] = p;
        gval[ng] = need;
        /* canonical rotation: start from the smallest position so equal polygons match */
        int best = 0;
        for (int t = 1; t < k - 1; t++)
            if (np[t] < np[best]) best = t;
        int cp_[HBLI_P1_MAX_M], cs[HBLI_P1_MAX_M];
        for (int t = 0; t < k - 1; t++) {
            cp_[t] = np[(best + t) % (k - 1)];
            cs[t] = ns[(best + t) % (k - 1)];
        }
        p1_recurse(b, ng + 1, gpos, gval, k - 1, cp_, cs);
    }
}

int hbli_p1_reduce(int m, const int lo[], const int hi[], hbli_p1_reductions *out)
{
    memset(out, 0, sizeof *out);
    if (m < 3 || m > HBLI_P1_MAX_M) return -1;
    out->m = m;
    p1_builder b = {0};
    b.m = m;
    b.lo = lo;
    b.hi = hi;
    b.out = out;
    int rpos[HBLI_P1_MAX_M], rsh[HBLI_P1_MAX_M], gpos[HBLI_P1_MAX_M], gval[HBLI_P1_MAX_M];
    for (int i = 0; i < m; i++) {
        rpos[i] = i;
        rsh[i] = 0;
    }
    out->g_off = hbli_calloc(1, sizeof *out->g_off);
    out->r_off = hbli_calloc(1, sizeof *out->r_off);
    b.cap_goff = b.cap_roff = 1;
    if (!out->g_off || !out->r_off) b.failed = 1;
    if (!b.failed) p1_recurse(&b, 0, gpos, gval, m, rpos, rsh);
    free(b.hash);
    if (b.failed) {
        hbli_p1_reductions_free(out);
        return -1;
    }
    return 0;
}

void hbli_p1_reductions_free(hbli_p1_reductions *r)
{
    if (!r) return;
    free(r->k);
    free(r->n_guard);
    free(r->g_off);
    free(r->g_pos);
    free(r->g_val);
    free(r->r_off);
    free(r->r_pos);
    free(r->r_shift);
    memset(r, 0, sizeof *r);
}
