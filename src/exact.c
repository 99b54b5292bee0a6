/*
 * exact.c -- the integer problem of Eq. 3 solved exactly by variable elimination
 * (bucket elimination: dynamic programming over the tree decomposition an elimination
 * order induces), for the sub-problems the branch and bound (cp.c) cannot prove.
 *
 * Why it works here: a sub-problem is a band of surface edges around seeds, and each
 * polygon constraint (one surface vertex) touches only the edges of one vertex star. The
 * graph linking two variables that share a polygon is nearly planar and narrow, so
 * eliminating the variables one at a time, each time in the order that keeps the new
 * table smallest, never meets more than some twenty variables at once. The time and
 * memory are exponential in that width only, not in the problem size; the result is the
 * exact optimum (or a proof that there is none), with no budget in sight.
 *
 * Steps:
 *  1. domains: arc consistency of the polygon constraints (each polygon's tuples within
 *     the current domains, values without support removed) to a fixpoint, so that the
 *     tables below only span live values;
 *  2. one factor per polygon over its non-fixed variables: 0 where the tuple has a disk
 *     triangulation, +inf elsewhere;
 *  3. elimination order: greedily the variable whose neighbourhood has the smallest
 *     product of domain sizes (ties: fewer neighbours, then smaller index), simulated on
 *     the interaction graph first, so that the memory (the tables alive at once plus the
 *     argmin tables kept for the way back) and the work are known before any table is
 *     filled; above the caps the method declines (stopped = "width") and the caller
 *     falls back on the branch and bound;
 *  4. elimination of v: the factors holding v and v's own cost are summed and v is
 *     minimised out, giving a table over v's neighbours and the argmin (2 bits an entry);
 *  5. way back, in reverse order: each variable takes its argmin given its neighbours'
 *     values, already chosen.
 *
 * Every step is deterministic (no clock is read but for the reported times), so the same
 * problem always gives the same values. The cost is recomputed in variable order, as
 * cp.c sums it, so that costs of both solvers compare exactly.
 */
#include "hbl_internal.h"

#include <math.h>
#include <stdint.h>

#define NVAL HBL_CP_MAX_VALUE
_Static_assert(NVAL <= 4, "argmin digits are packed in 2 bits");
/* Defaults of hbl_exact_options. */
#define EX_MAX_BYTES ((int64_t)64 << 20)
#define EX_MAX_WORK ((int64_t)1 << 31)
/* A polygon whose live tuples exceed this is too wide for a dense table. */
#define EX_POLY_MAX_TUPLES ((int64_t)1 << 18)

typedef struct factor {
    int32_t k;       /* scope size */
    int32_t *var;    /* [k] scope, ascending; var[0] is the fastest digit */
    int64_t *stride; /* [k] */
    int64_t size;
    double *val;     /* [size] */
    int live;        /* not yet eliminated into a message */
} factor;

/* Dynamic int32 list. */
typedef struct ilist {
    int32_t *a;
    int64_t n, cap;
} ilist;

typedef struct step {
    int32_t v;       /* variable eliminated */
    int32_t k;       /* its neighbours when eliminated */
    int32_t *nb;     /* [k] ascending */
    uint8_t *arg;    /* argmin digit of v per neighbour assignment, 2 bits each */
} step;

typedef struct ex {
    const hbl_problem *P;
    hbl_exact_options o;
    int32_t nv;
    uint8_t *dom;    /* [nv] bitmask of values 1..NVAL */
    int8_t *nd;      /* [nv] domain size */
    int8_t *dval;    /* [nv][NVAL] live values, ascending */
    factor *f;
    int64_t nf, capf;
    ilist *inc;      /* [nv] factors whose scope holds the variable */
    step *st;
    int32_t nst;
    int32_t *digit;  /* [nv] chosen digit on the way back */
    int64_t bytes, peak;
    int infeasible;
} ex;

static int ilist_push(ilist *l, int32_t x)
{
    if (hbli_grow((void **)&l->a, &l->cap, l->n + 1, sizeof *l->a)) return -1;
    l->a[l->n++] = x;
    return 0;
}

static int popcount4(unsigned d)
{
    int c = 0;
    for (; d; d &= d - 1) c++;
    return c;
}

static double var_cost(const hbl_problem *P, int32_t v, int a)
{
    double dx = (double)a - P->ideal[v];
    return P->weight ? P->weight[v] * (dx * dx) : dx * dx;
}

static void account(ex *E, int64_t b)
{
    E->bytes += b;
    if (E->bytes > E->peak) E->peak = E->bytes;
}

static void factor_drop(ex *E, factor *f)
{
    if (f->val) account(E, -f->size * (int64_t)sizeof *f->val);
    free(f->val);
    free(f->var);
    free(f->stride);
    memset(f, 0, sizeof *f);
}

static void ex_free(ex *E)
{
    for (int64_t i = 0; i < E->nf; i++) factor_drop(E, &E->f[i]);
    free(E->f);
    for (int32_t v = 0; E->inc && v < E->nv; v++) free(E->inc[v].a);
    free(E->inc);
    for (int32_t i = 0; i < E->nst; i++) {
        free(E->st[i].nb);
        free(E->st[i].arg);
    }
    free(E->st);
    free(E->dom);
    free(E->nd);
    free(E->dval);
    free(E->digit);
}

/* ---- 1. domains --------------------------------------------------------------------- */

static int64_t live_tuples(const ex *E, const int32_t *pv, int64_t m)
{
    int64_t prod = 1;
    for (int64_t i = 0; i < m && prod <= EX_POLY_MAX_TUPLES; i++) prod *= E->nd[pv[i]];
    return prod;
}

/* Odometer over the live values of the m variables pv[]: digits d[], values n[]. Returns
 * 0 when it wraps around (every tuple visited). */
static int next_tuple(const ex *E, const int32_t *pv, int64_t m, int *d, int *n)
{
    for (int64_t i = 0; i < m; i++) {
        int32_t v = pv[i];
        if (++d[i] < E->nd[v]) {
            n[i] = E->dval[v * NVAL + d[i]];
            return 1;
        }
        d[i] = 0;
        n[i] = E->dval[v * NVAL];
    }
    return 0;
}

static void first_tuple(const ex *E, const int32_t *pv, int64_t m, int *d, int *n)
{
    for (int64_t i = 0; i < m; i++) {
        d[i] = 0;
        n[i] = E->dval[pv[i] * NVAL];
    }
}

static void set_domain(ex *E, int32_t v, unsigned mask)
{
    E->dom[v] = (uint8_t)mask;
    E->nd[v] = (int8_t)popcount4(mask);
    int k = 0;
    for (int a = 1; a <= NVAL; a++)
        if (mask & (1u << (a - 1))) E->dval[v * NVAL + k++] = (int8_t)a;
}

/* Values of polygon p's variables without a supporting tuple are removed. Returns 1 if
 * a domain changed, 0 if not, -1 if the polygon has no tuple at all (infeasible). */
static int revise_polygon(ex *E, int32_t p)
{
    const hbl_problem *P = E->P;
    const int32_t *pv = P->poly_var + P->poly_off[p];
    int64_t m = P->poly_off[p + 1] - P->poly_off[p];
    if (live_tuples(E, pv, m) > EX_POLY_MAX_TUPLES) return 0; /* left to step 3 */
    int d[HBLI_P1_MAX_M], n[HBLI_P1_MAX_M];
    unsigned sup[HBLI_P1_MAX_M] = {0};
    first_tuple(E, pv, m, d, n);
    do
        if (hbli_realizable((int)m, n))
            for (int64_t i = 0; i < m; i++) sup[i] |= 1u << (n[i] - 1);
    while (next_tuple(E, pv, m, d, n));
    int changed = 0;
    for (int64_t i = 0; i < m; i++) {
        if (!sup[i]) return -1;
        if (sup[i] != E->dom[pv[i]]) {
            set_domain(E, pv[i], sup[i]);
            changed = 1;
        }
    }
    return changed;
}

static int arc_consistency(ex *E)
{
    for (int changed = 1; changed;) {
        changed = 0;
        for (int32_t p = 0; p < E->P->n_polys; p++) {
            int rc = revise_polygon(E, p);
            if (rc < 0) return -1;
            changed |= rc;
        }
    }
    return 0;
}

/* ---- 2. polygon factors ------------------------------------------------------------- */

static int cmp_i32(const void *a, const void *b)
{
    int32_t x = *(const int32_t *)a, y = *(const int32_t *)b;
    return (x > y) - (x < y);
}

static factor *new_factor(ex *E, const int32_t *scope, int32_t k)
{
    if (hbli_grow((void **)&E->f, &E->capf, E->nf + 1, sizeof *E->f)) return NULL;
    factor *f = &E->f[E->nf];
    memset(f, 0, sizeof *f);
    f->k = k;
    f->var = hbli_malloc((size_t)k + 1, sizeof *f->var);
    f->stride = hbli_malloc((size_t)k + 1, sizeof *f->stride);
    if (!f->var || !f->stride) {
        factor_drop(E, f);
        return NULL;
    }
    f->size = 1;
    for (int32_t i = 0; i < k; i++) {
        f->var[i] = scope[i];
        f->stride[i] = f->size;
        f->size *= E->nd[scope[i]];
    }
    f->val = hbli_malloc((size_t)f->size, sizeof *f->val);
    if (!f->val) {
        factor_drop(E, f);
        return NULL;
    }
    account(E, f->size * (int64_t)sizeof *f->val);
    f->live = 1;
    for (int32_t i = 0; i < k; i++)
        if (ilist_push(&E->inc[scope[i]], (int32_t)E->nf)) {
            factor_drop(E, f);
            return NULL;
        }
    E->nf++;
    return f;
}

/* The factor of polygon p: over its variables with more than one value, each once (a
 * group of edges sharing one valence can put one variable twice in a polygon), in index
 * order. Returns 0, -1 on allocation failure, 1 if p has no tuple (infeasible). */
static int polygon_factor(ex *E, int32_t p)
{
    const hbl_problem *P = E->P;
    const int32_t *pv = P->poly_var + P->poly_off[p];
    int64_t m = P->poly_off[p + 1] - P->poly_off[p];
    int32_t scope[HBLI_P1_MAX_M], at[HBLI_P1_MAX_M];
    int32_t k = 0;
    for (int64_t i = 0; i < m; i++)
        if (E->nd[pv[i]] > 1) scope[k++] = pv[i];
    if (k > 1) qsort(scope, (size_t)k, sizeof *scope, cmp_i32);
    int32_t u = 0;
    for (int32_t i = 0; i < k; i++)
        if (!u || scope[i] != scope[u - 1]) scope[u++] = scope[i];
    k = u;
    /* at[i]: the scope digit of position i, -1 for a fixed variable */
    for (int64_t i = 0; i < m; i++) {
        at[i] = -1;
        for (int32_t j = 0; j < k; j++)
            if (scope[j] == pv[i]) at[i] = j;
    }
    factor *f = new_factor(E, scope, k);
    if (!f) return -1;
    int d[HBLI_P1_MAX_M], t[HBLI_P1_MAX_M], n[HBLI_P1_MAX_M];
    first_tuple(E, scope, k, d, t);
    int any = 0;
    int64_t idx = 0;
    do {
        for (int64_t i = 0; i < m; i++) n[i] = at[i] >= 0 ? t[at[i]] : E->dval[pv[i] * NVAL];
        int ok = hbli_realizable((int)m, n);
        f->val[idx++] = ok ? 0.0 : HUGE_VAL;
        any |= ok;
    } while (next_tuple(E, scope, k, d, t));
    return any ? 0 : 1;
}

/* ---- 3. the order, simulated -------------------------------------------------------- */

/* Sorted-set union of a and b into out, skipping x and y. */
static int64_t merge_skip(const int32_t *a, int64_t na, const int32_t *b, int64_t nb, int32_t x,
                          int32_t y, int32_t *out)
{
    int64_t i = 0, j = 0, k = 0;
    while (i < na || j < nb) {
        int32_t c;
        if (j >= nb || (i < na && a[i] < b[j])) c = a[i++];
        else if (i >= na || b[j] < a[i]) c = b[j++];
        else {
            c = a[i++];
            j++;
        }
        if (c != x && c != y) out[k++] = c;
    }
    return k;
}

typedef struct plan {
    int32_t *order;  /* [nfree] */
    int32_t nfree;
    double log2_width; /* largest log2 of (table size * domain) met */
    int64_t work, bytes;
} plan;

/* The interaction graph of the free variables (two are adjacent when a polygon holds
 * both), as sorted lists. */
static int build_graph(const ex *E, ilist *adj)
{
    const hbl_problem *P = E->P;
    int32_t buf[HBLI_P1_MAX_M];
    for (int32_t p = 0; p < P->n_polys; p++) {
        int32_t k = 0;
        for (int64_t j = P->poly_off[p]; j < P->poly_off[p + 1]; j++)
            if (E->nd[P->poly_var[j]] > 1) buf[k++] = P->poly_var[j];
        for (int32_t a = 0; a < k; a++)
            for (int32_t b = 0; b < k; b++)
                if (buf[a] != buf[b] && ilist_push(&adj[buf[a]], buf[b])) return -1;
    }
    for (int32_t v = 0; v < E->nv; v++) {
        ilist *l = &adj[v];
        if (l->n > 1) qsort(l->a, (size_t)l->n, sizeof *l->a, cmp_i32);
        int64_t k = 0;
        for (int64_t i = 0; i < l->n; i++)
            if (!k || l->a[i] != l->a[k - 1]) l->a[k++] = l->a[i];
        l->n = k;
    }
    return 0;
}

static double log2_table(const ex *E, const ilist *l)
{
    double s = 0;
    for (int64_t i = 0; i < l->n; i++) s += log2((double)E->nd[l->a[i]]);
    return s;
}

/* Memory of the simulation: messages alive (created, not yet eliminated into another)
 * and argmin tables (kept to the end). msg_of[v]: messages whose scope holds v. */
typedef struct sim {
    ilist *msg_of;
    int64_t *msg_bytes;
    uint8_t *msg_gone;
    int64_t live, kept, peak, nmsg;
} sim;

static void sim_step(sim *S, int32_t v, int64_t size)
{
    S->live += size * (int64_t)sizeof(double);
    S->kept += (size + 3) / 4;
    if (S->live + S->kept > S->peak) S->peak = S->live + S->kept;
    for (int64_t i = 0; i < S->msg_of[v].n; i++) {
        int32_t m = S->msg_of[v].a[i];
        if (!S->msg_gone[m]) {
            S->msg_gone[m] = 1;
            S->live -= S->msg_bytes[m];
        }
    }
}

/* Order key of a variable: the fill edges its elimination would add and log2 of its
 * table, compared in one of three ways (EX_ORDERS): min-fill (fill, then size),
 * min-size (size, then fill), and fill + 4 size. No one of them is best on every band:
 * on the sub-problems the first misses, one of the others often fits the caps (s384:
 * 25.8, 25.8 and 22.8 bits; a 401-unknown sub-problem of gmshbench_io1_pe_203: 24, 23 and
 * 24), so each is planned and the cheapest that fits is run. */
typedef struct okey {
    int64_t fill;
    double lsz;
} okey;

#define EX_ORDERS 3

static int key_less(int mode, const okey *a, const okey *b)
{
    if (mode == 1) return a->lsz < b->lsz || (a->lsz == b->lsz && a->fill < b->fill);
    if (mode == 2) return (double)a->fill + 4 * a->lsz < (double)b->fill + 4 * b->lsz;
    return a->fill < b->fill || (a->fill == b->fill && a->lsz < b->lsz);
}

static int in_sorted(const ilist *l, int32_t x)
{
    int64_t lo = 0, hi = l->n;
    while (lo < hi) {
        int64_t mid = (lo + hi) / 2;
        if (l->a[mid] < x) lo = mid + 1;
        else hi = mid;
    }
    return lo < l->n && l->a[lo] == x;
}

static void score(const ex *E, const ilist *adj, int32_t v, okey *k)
{
    const ilist *nb = &adj[v];
    k->lsz = log2_table(E, nb);
    k->fill = 0;
    for (int64_t i = 0; i < nb->n; i++)
        for (int64_t j = i + 1; j < nb->n; j++) k->fill += !in_sorted(&adj[nb->a[i]], nb->a[j]);
}

/* After v's elimination only the keys of its neighbours and theirs can change. */
static int rescore(const ex *E, const ilist *adj, const uint8_t *done, int32_t v, okey *key,
                   int32_t *mark, int32_t stamp)
{
    const ilist *nb = &adj[v];
    for (int64_t i = 0; i < nb->n; i++) {
        int32_t u = nb->a[i];
        if (mark[u] != stamp && !done[u]) {
            mark[u] = stamp;
            score(E, adj, u, &key[u]);
        }
        for (int64_t j = 0; j < adj[u].n; j++) {
            int32_t w = adj[u].a[j];
            if (mark[w] != stamp && !done[w]) {
                mark[w] = stamp;
                score(E, adj, w, &key[w]);
            }
        }
    }
    return 0;
}

/* The greedy order and its cost; 0, -1 on allocation failure, 1 if above the caps. */
static int make_plan(ex *E, int mode, plan *pl, int64_t base_bytes)
{
    int32_t nv = E->nv;
    memset(pl, 0, sizeof *pl);
    ilist *adj = hbli_calloc((size_t)nv + 1, sizeof *adj);
    uint8_t *done = hbli_calloc((size_t)nv + 1, 1);
    int32_t *buf = hbli_malloc((size_t)nv + 1, sizeof *buf);
    int32_t *npoly = hbli_calloc((size_t)nv + 1, sizeof *npoly); /* polygons per variable */
    okey *key = hbli_malloc((size_t)nv + 1, sizeof *key);
    int32_t *mark = hbli_calloc((size_t)nv + 1, sizeof *mark);
    pl->order = hbli_malloc((size_t)nv + 1, sizeof *pl->order);
    sim S;
    memset(&S, 0, sizeof S);
    S.msg_of = hbli_calloc((size_t)nv + 1, sizeof *S.msg_of);
    S.msg_bytes = hbli_malloc((size_t)nv + 1, sizeof *S.msg_bytes);
    S.msg_gone = hbli_calloc((size_t)nv + 1, 1);
    S.live = base_bytes;
    int rc = -1;
    if (!adj || !done || !buf || !npoly || !key || !mark || !pl->order || !S.msg_of || !S.msg_bytes ||
        !S.msg_gone || build_graph(E, adj))
        goto out;
    for (int64_t j = 0; j < E->P->poly_off[E->P->n_polys]; j++) npoly[E->P->poly_var[j]]++;
    int32_t nfree = 0;
    for (int32_t v = 0; v < nv; v++) nfree += E->nd[v] > 1;
    for (int32_t v = 0; v < nv; v++)
        if (E->nd[v] > 1) score(E, adj, v, &key[v]);
    rc = 0;
    for (int32_t t = 0; t < nfree; t++) {
        int32_t best = -1;
        for (int32_t v = 0; v < nv; v++)
            if (!done[v] && E->nd[v] > 1 && (best < 0 || key_less(mode, &key[v], &key[best]))) best = v;
        double bs = key[best].lsz;
        int32_t v = best;
        ilist *nb = &adj[v];
        double lw = bs + log2((double)E->nd[v]);
        if (lw > pl->log2_width) pl->log2_width = lw;
        if (bs > 40) { /* far above any cap: size below would overflow */
            rc = 1;
            break;
        }
        int64_t size = 1;
        for (int64_t i = 0; i < nb->n; i++) size *= E->nd[nb->a[i]];
        pl->work += size * E->nd[v] * (int64_t)(npoly[v] + S.msg_of[v].n + 1);
        sim_step(&S, v, size);
        if (S.peak > E->o.max_bytes || pl->work > E->o.max_work) {
            rc = 1;
            break;
        }
        /* the new message's scope is v's neighbourhood */
        S.msg_bytes[t] = size * (int64_t)sizeof(double);
        for (int64_t i = 0; i < nb->n; i++)
            if (ilist_push(&S.msg_of[nb->a[i]], t)) goto oom;
        /* eliminate v: its neighbours become a clique */
        for (int64_t i = 0; i < nb->n; i++) {
            ilist *l = &adj[nb->a[i]];
            if (hbli_grow((void **)&l->a, &l->cap, l->n + nb->n + 1, sizeof *l->a)) goto oom;
            int64_t k = merge_skip(l->a, l->n, nb->a, nb->n, nb->a[i], v, buf);
            memcpy(l->a, buf, (size_t)k * sizeof *buf);
            l->n = k;
        }
        done[v] = 1;
        pl->order[pl->nfree++] = v;
        if (rescore(E, adj, done, v, key, mark, t + 1)) goto oom;
    }
    pl->bytes = S.peak;
    goto out;
oom:
    rc = -1;
out:
    for (int32_t v = 0; adj && v < nv; v++) free(adj[v].a);
    for (int32_t v = 0; S.msg_of && v < nv; v++) free(S.msg_of[v].a);
    free(adj);
    free(done);
    free(buf);
    free(npoly);
    free(key);
    free(mark);
    free(S.msg_of);
    free(S.msg_bytes);
    free(S.msg_gone);
    return rc;
}

/* ---- 4. elimination ----------------------------------------------------------------- */

/* The live factors holding v, gathered in bucket[] (factor indices); their count. */
static int64_t gather_bucket(ex *E, int32_t v, int32_t *bucket)
{
    int64_t nb = 0;
    for (int64_t i = 0; i < E->inc[v].n; i++) {
        int32_t fi = E->inc[v].a[i];
        if (E->f[fi].live) bucket[nb++] = fi;
    }
    return nb;
}

/* Scope of v's message: the union of its bucket's scopes without v, ascending. */
static int32_t message_scope(const ex *E, int32_t v, const int32_t *bucket, int64_t nb,
                             int32_t *scope, int32_t *tmp)
{
    int64_t k = 0;
    for (int64_t b = 0; b < nb; b++) {
        const factor *f = &E->f[bucket[b]];
        k = merge_skip(scope, k, f->var, f->k, v, v, tmp);
        memcpy(scope, tmp, (size_t)k * sizeof *scope);
    }
    return (int32_t)k;
}

static int64_t stride_of(const factor *f, int32_t v)
{
    for (int32_t i = 0; i < f->k; i++)
        if (f->var[i] == v) return f->stride[i];
    return 0;
}

typedef struct scratch {
    int32_t *bucket, *scope, *tmp;
    int64_t *sf;     /* [nb][k] stride of scope digit j in bucket factor b */
    int64_t *sv;     /* [nb] stride of v */
    int64_t *idx;    /* [nb] */
    int *d;          /* [k] digits */
    int64_t cap_nb, cap_k;
} scratch;

static int scratch_fit(scratch *W, int64_t nb, int64_t k)
{
    if (nb * (k + 1) > W->cap_nb * (W->cap_k + 1) || nb > W->cap_nb || k > W->cap_k) {
        int64_t cnb = nb > W->cap_nb ? nb : W->cap_nb, ck = k > W->cap_k ? k : W->cap_k;
        free(W->sf);
        free(W->sv);
        free(W->idx);
        free(W->d);
        W->sf = hbli_malloc((size_t)(cnb * (ck + 1)), sizeof *W->sf);
        W->sv = hbli_malloc((size_t)cnb, sizeof *W->sv);
        W->idx = hbli_malloc((size_t)cnb, sizeof *W->idx);
        W->d = hbli_malloc((size_t)ck + 1, sizeof *W->d);
        if (!W->sf || !W->sv || !W->idx || !W->d) return -1;
        W->cap_nb = cnb;
        W->cap_k = ck;
    }
    return 0;
}

/* Fill message table out (over scope[0..k)) and the argmin of v. The inner loop adds,
 * for each value of v, v's cost and every bucket factor at its running index. */
static void minimise_out(ex *E, int32_t v, int64_t nb, int32_t k, scratch *W, factor *out,
                         uint8_t *arg)
{
    const hbl_problem *P = E->P;
    double cv[NVAL];
    for (int a = 0; a < E->nd[v]; a++) cv[a] = var_cost(P, v, E->dval[v * NVAL + a]);
    for (int64_t b = 0; b < nb; b++) {
        const factor *f = &E->f[W->bucket[b]];
        W->sv[b] = stride_of(f, v);
        for (int32_t j = 0; j < k; j++) W->sf[b * k + j] = stride_of(f, W->scope[j]);
        W->idx[b] = 0;
    }
    for (int32_t j = 0; j < k; j++) W->d[j] = 0;
    for (int64_t e = 0; e < out->size; e++) {
        double best = HUGE_VAL;
        int ba = 0;
        for (int a = 0; a < E->nd[v]; a++) {
            double s = cv[a];
            for (int64_t b = 0; b < nb && s < HUGE_VAL; b++)
                s += E->f[W->bucket[b]].val[W->idx[b] + a * W->sv[b]];
            if (s < best) { /* strict: the smallest value wins ties */
                best = s;
                ba = a;
            }
        }
        out->val[e] = best;
        arg[e >> 2] = (uint8_t)(arg[e >> 2] | (ba << ((e & 3) * 2)));
        /* odometer over the scope, scope[0] fastest */
        for (int32_t j = 0; j < k; j++) {
            int32_t u = W->scope[j];
            if (++W->d[j] < E->nd[u]) {
                for (int64_t b = 0; b < nb; b++) W->idx[b] += W->sf[b * k + j];
                break;
            }
            W->d[j] = 0;
            for (int64_t b = 0; b < nb; b++) W->idx[b] -= (E->nd[u] - 1) * W->sf[b * k + j];
        }
    }
}

static int eliminate(ex *E, int32_t v, scratch *W)
{
    int64_t nb = gather_bucket(E, v, W->bucket);
    int32_t k = message_scope(E, v, W->bucket, nb, W->scope, W->tmp);
    if (scratch_fit(W, nb, k)) return -1;
    step *s = &E->st[E->nst];
    memset(s, 0, sizeof *s);
    s->v = v;
    s->k = k;
    s->nb = hbli_malloc((size_t)k + 1, sizeof *s->nb);
    if (!s->nb) return -1;
    memcpy(s->nb, W->scope, (size_t)k * sizeof *s->nb);
    E->nst++;
    /* the scope array is copied before new_factor may move E->f */
    factor *out = new_factor(E, s->nb, k);
    if (!out) return -1;
    s->arg = hbli_calloc((size_t)((out->size + 3) / 4), 1);
    if (!s->arg) return -1;
    account(E, (out->size + 3) / 4);
    minimise_out(E, v, nb, k, W, out, s->arg);
    for (int64_t b = 0; b < nb; b++) {
        factor *f = &E->f[W->bucket[b]];
        f->live = 0;
        account(E, -f->size * (int64_t)sizeof *f->val);
        free(f->val);
        f->val = NULL;
    }
    return 0;
}

/* ---- 5. the way back ---------------------------------------------------------------- */

static void decode(ex *E, int8_t *values)
{
    for (int32_t v = 0; v < E->nv; v++) E->digit[v] = 0;
    for (int32_t i = E->nst - 1; i >= 0; i--) {
        const step *s = &E->st[i];
        int64_t e = 0, stride = 1;
        for (int32_t j = 0; j < s->k; j++) {
            e += E->digit[s->nb[j]] * stride;
            stride *= E->nd[s->nb[j]];
        }
        E->digit[s->v] = (s->arg[e >> 2] >> ((e & 3) * 2)) & 3;
    }
    for (int32_t v = 0; v < E->nv; v++) values[v] = E->dval[v * NVAL + E->digit[v]];
}

/* Is the optimum finite? The messages with an empty scope are the minima of the
 * independent parts, and the polygon factors with one they leave behind: fixed-only
 * polygons were checked when their factor was built. */
static int optimum_finite(const ex *E)
{
    for (int64_t i = 0; i < E->nf; i++)
        if (E->f[i].k == 0 && E->f[i].val && !(E->f[i].val[0] < HUGE_VAL)) return 0;
    return 1;
}

/* ---- driver ------------------------------------------------------------------------- */

/* E is zeroed first, so that ex_free may follow any failure. */
static int ex_init(ex *E, const hbl_problem *P, const hbl_exact_options *opt)
{
    memset(E, 0, sizeof *E);
    E->P = P;
    if (opt) E->o = *opt;
    if (E->o.max_bytes <= 0) E->o.max_bytes = EX_MAX_BYTES;
    if (E->o.max_work <= 0) E->o.max_work = EX_MAX_WORK;
    E->nv = P->n_vars;
    size_t n = (size_t)P->n_vars + 1;
    E->dom = hbli_calloc(n, 1);
    E->nd = hbli_calloc(n, 1);
    E->dval = hbli_calloc(n * NVAL, 1);
    E->inc = hbli_calloc(n, sizeof *E->inc);
    E->st = hbli_calloc(n, sizeof *E->st);
    E->digit = hbli_calloc(n, sizeof *E->digit);
    if (!E->dom || !E->nd || !E->dval || !E->inc || !E->st || !E->digit) return -1;
    for (int32_t v = 0; v < P->n_vars; v++) {
        unsigned mask = 0;
        for (int a = P->lo[v]; a <= P->hi[v]; a++) mask |= 1u << (a - 1);
        set_domain(E, v, mask);
    }
    return 0;
}

/* 0 solved (E->infeasible says how), 1 declined, -1 allocation failure. */
static int ex_run(ex *E, hbl_exact_stats *es, int8_t *values)
{
    if (arc_consistency(E) < 0) {
        E->infeasible = 1;
        return 0;
    }
    for (int32_t p = 0; p < E->P->n_polys; p++) {
        const int32_t *pv = E->P->poly_var + E->P->poly_off[p];
        if (live_tuples(E, pv, E->P->poly_off[p + 1] - E->P->poly_off[p]) > EX_POLY_MAX_TUPLES)
            return 1;
    }
    int64_t base = 0;
    for (int32_t p = 0; p < E->P->n_polys; p++) {
        const int32_t *pv = E->P->poly_var + E->P->poly_off[p];
        base += live_tuples(E, pv, E->P->poly_off[p + 1] - E->P->poly_off[p]) * (int64_t)sizeof(double);
    }
    /* every order is planned (ties: the first); a plan above the caps stops early */
    plan pl;
    memset(&pl, 0, sizeof pl);
    int rc = 1;
    for (int mode = 0; mode < EX_ORDERS; mode++) {
        plan q;
        int r = make_plan(E, mode, &q, base);
        if (r < 0) {
            free(q.order);
            free(pl.order);
            return -1;
        }
        if (r == 0 && (rc != 0 || q.work < pl.work)) {
            free(pl.order);
            pl = q;
            rc = 0;
        } else {
            if (rc != 0 && q.log2_width > pl.log2_width) pl.log2_width = q.log2_width;
            free(q.order);
        }
    }
    es->log2_width = pl.log2_width;
    es->work = pl.work;
    es->plan_bytes = pl.bytes;
    if (rc != 0) {
        free(pl.order);
        return rc;
    }
    for (int32_t p = 0; p < E->P->n_polys && rc == 0; p++) {
        rc = polygon_factor(E, p);
        if (rc == 1) {
            E->infeasible = 1;
            free(pl.order);
            return 0;
        }
    }
    scratch W;
    memset(&W, 0, sizeof W);
    size_t nfac = (size_t)(E->nf + pl.nfree) + 1;
    W.bucket = hbli_malloc(nfac, sizeof *W.bucket);
    W.scope = hbli_malloc((size_t)E->nv + 1, sizeof *W.scope);
    W.tmp = hbli_malloc((size_t)E->nv + 1, sizeof *W.tmp);
    if (rc < 0 || !W.bucket || !W.scope || !W.tmp) rc = -1;
    for (int32_t t = 0; t < pl.nfree && rc == 0; t++) rc = eliminate(E, pl.order[t], &W);
    free(W.bucket);
    free(W.scope);
    free(W.tmp);
    free(W.sf);
    free(W.sv);
    free(W.idx);
    free(W.d);
    free(pl.order);
    if (rc) return -1;
    if (!optimum_finite(E)) E->infeasible = 1;
    else decode(E, values);
    return 0;
}

hbl_status hbl_problem_solve_exact(const hbl_problem *P, const hbl_exact_options *opt,
                                   hbl_cp_result *res, hbl_exact_stats *stats, hbl_diag *d)
{
    if (!res) return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0, "hbl_problem_solve_exact: no result");
    memset(res, 0, sizeof *res);
    hbl_exact_stats es;
    memset(&es, 0, sizeof es);
    hbl_status st = hbli_problem_check(P, d);
    if (st != HBL_OK) return st;
    double t0 = hbli_now();
    ex E;
    int8_t *values = hbli_malloc((size_t)P->n_vars + 1, 1);
    int rc = ex_init(&E, P, opt);
    if (rc == 0 && !values) rc = -1;
    if (rc == 0) rc = ex_run(&E, &es, values);
    es.peak_bytes = E.peak;
    int infeasible = E.infeasible;
    ex_free(&E);
    if (rc < 0) {
        free(values);
        return hbli_nomem(d, "exact solver tables");
    }
    res->t_total = hbli_now() - t0;
    res->peak_bytes = es.peak_bytes;
    res->bound = 0;
    if (rc == 1) {
        res->stopped = HBL_STOP_WIDTH;
        free(values);
    } else if (infeasible) {
        res->proved = 1;
        res->bound = HUGE_VAL;
        free(values);
    } else {
        res->found = res->proved = 1;
        res->values = values;
        double c = 0;
        for (int32_t v = 0; v < P->n_vars; v++) c += var_cost(P, v, values[v]);
        res->cost = res->bound = c;
        res->n_solutions = 1;
        res->t_first = res->t_last = res->t_total;
    }
    if (stats) *stats = es;
    return HBL_OK;
}
