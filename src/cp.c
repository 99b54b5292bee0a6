/*
 * cp.c -- our own small finite-domain solver for the integer problem of Eq. 3 (paper
 * 4.2-4.3), replacing Gecode.
 *
 * Model: one variable per surface edge (domain a bitmask of 1..HBL_CP_MAX_VALUE), one
 * polygon constraint per surface vertex ("a disk triangulation with these boundary
 * valences exists", section 3.3), and the objective sum (n_i - x_i)^2.
 *
 * Polygon constraints come in two forms, selectable so that each checks the other:
 *  - extensional: the allowed tuples within the initial domains, with generalised arc
 *    consistency computed compact-table style (a bitset of still-valid tuples, ANDed
 *    with per-value support masks of the variables whose domain changed);
 *  - Proposition 1 as guarded counting constraints (Appendix A): each reduced polygon of
 *    hbli_p1_reduce is "guard literals => body", propagated both ways.
 *
 * Bound (the objective propagator): each variable's cost is split evenly among the
 * polygons it belongs to; the minimum over a polygon's still-valid tuples of its share is
 * a lower bound of that part, and the sum over polygons bounds the whole. Per value, the
 * same scan gives the bound with the variable fixed to that value (reduced-cost
 * filtering). Strictly better solutions only: a subtree is cut when its bound is within
 * CP_EPS of the incumbent.
 *
 * Search (4.3): depth first; variable of highest priority, then smallest domain, then
 * index; values closest to the ideal first; after a value's subtree, the value is
 * removed at the parent (binary branching), which re-propagates the new incumbent.
 * State changes go on trails (domains; snapshots of table states taken once per search
 * node) and are undone on backtrack: nothing is copied per node.
 *
 * No global state: one solver per call, so independent sub-problems may run in threads.
 */
#include "hbl_internal.h"

#include <math.h>
#include <stdint.h>

#define NVAL HBL_CP_MAX_VALUE
#define BIT(a) ((dom_t)(1u << ((a) - 1)))
#define CP_EPS 1e-9
/* Largest product of initial domain sizes turned into a tuple table. */
#define CP_TABLE_MAX_TUPLES 8192
#define CP_CLOCK_EVERY 64
#define CP_STOP_FIRST 100
#define CP_STOP_PHASE 101
/* Share of the improvement budget (time or nodes) given to the AND/OR search. */
#define CP_SPLIT_SHARE 0.3
/* Rounds of min-sum diffusion at the root (it stops earlier once the bound is flat). */
#define CP_DIFFUSION_ROUNDS 200

typedef uint8_t dom_t;
_Static_assert(NVAL <= 8, "domains are 8-bit masks");
_Static_assert(NVAL <= 15, "tuples pack values in 4 bits");

const char *hbl_stop_string(hbl_stop s)
{
    switch (s) {
    case HBL_STOP_NONE: return "none";
    case HBL_STOP_TIME_INIT: return "time-init";
    case HBL_STOP_TIME_IMPROVE: return "time-improve";
    case HBL_STOP_NODES: return "nodes";
    case HBL_STOP_FAILS: return "fails";
    case HBL_STOP_WIDTH: return "width";
    }
    return "unknown";
}

/* ---- constraint data ---------------------------------------------------------------- */

typedef struct table_con {
    int m;
    const int32_t *var; /* [m] into the problem's poly_var */
    int64_t nt;         /* allowed tuples */
    int nw;             /* 64-bit words of a tuple bitset */
    uint32_t *tup;      /* [nt] value at position i in bits 4i..4i+3 */
    double *tc;         /* [nt] sum of the positions' cost shares */
    uint64_t *sup;      /* [m][NVAL][nw] tuples with value a at position i */
    size_t off;         /* of the dynamic state in the solver's arena */
    int prunes;         /* filters domains (table mode, and digons in every mode) */
    size_t size;
} table_con;

/* Dynamic state of a table constraint, laid out in the arena at `off`:
 * double polymin; double minv[m*NVAL]; uint64_t valid[nw]; dom_t last[m] (padded). */
static double *tab_polymin(unsigned char *a, const table_con *t) { return (double *)(void *)(a + t->off); }
static double *tab_minv(unsigned char *a, const table_con *t) { return tab_polymin(a, t) + 1; }
static uint64_t *tab_valid(unsigned char *a, const table_con *t)
{
    return (uint64_t *)(void *)(tab_minv(a, t) + (size_t)t->m * NVAL);
}
static dom_t *tab_last(unsigned char *a, const table_con *t)
{
    return (dom_t *)(void *)(tab_valid(a, t) + t->nw);
}

typedef struct p1_con {
    int64_t count;      /* reduced polygons */
    int32_t *k, *ng;
    int64_t *g_off, *r_off;
    int32_t *g_var, *g_val; /* guard literal: variable == value */
    int32_t *r_var, *r_shift;
} p1_con;

typedef struct dtrail_entry {
    int32_t v;
    dom_t old;
} dtrail_entry;

typedef struct ptrail_entry {
    int32_t t;    /* table constraint */
    size_t bytes; /* offset of the snapshot in pbytes */
} ptrail_entry;

/*
 * A set of variables searched on its own (AND/OR search): once the free variables split
 * into groups that share no polygon, each group is optimised separately against what is
 * left of the bound, and the optima add up. f_C, the part of the objective that depends
 * on C, is the sum of the tuple costs of C's polygons (plus the costs of C's variables
 * that are in no polygon); it is exact at a leaf.
 */
typedef struct comp {
    int32_t *vars;   /* by priority desc, index asc */
    int32_t nvars;
    int32_t *polys;  /* polygons with a variable in vars */
    int32_t npolys;
    int root;        /* the whole problem: solutions go to the incumbent */
    double ub;       /* only f_C < ub - CP_EPS is of interest */
    double best;     /* best f_C found, HUGE_VAL if none */
    int8_t *bestval; /* [nvars] */
} comp;

typedef struct solver {
    const hbl_problem *P;
    hbl_cp_options o;
    int32_t nv, np;
    dom_t *dom;
    dom_t *init;
    double *cost;  /* [nv*NVAL] (a - x)^2 at [v*NVAL + a-1] */
    double *share; /* cost / number of polygons of v (cost itself if none) */
    int32_t *cv;
    int64_t *vp_off;
    int32_t *vp, *vp_pos; /* polygons of v and v's position in each */
    dom_t *vord;          /* [nv*NVAL] values by closeness to the ideal, 0-terminated */

    int32_t *p_tab, *p_p1; /* per polygon: constraint index or -1 */
    table_con *tab;
    int32_t ntab;
    int tab_prunes; /* table constraints filter domains (table mode) */
    p1_con *p1;
    int32_t np1;
    unsigned char *arena;
    size_t arena_size;
    uint64_t *stamp;
    uint64_t cur_stamp, next_stamp;

    dtrail_entry *dtr;
    int64_t dtn, dtcap;
    ptrail_entry *ptr;
    int64_t ptn, ptcap;
    unsigned char *pbytes;
    int64_t pbn, pbcap;

    int32_t *queue;
    int64_t qhead, qlen;
    unsigned char *inq;

    int32_t *order; /* variables by priority desc, index asc */

    int have_best;
    double best_cost;
    double root_lb;    /* the bound at the root, after its reparametrisation if any */
    int8_t *best;

    double t0, deadline_init, deadline_improve;
    int stop;          /* an hbl_stop, or CP_STOP_FIRST */
    comp *cur;         /* component being searched (its bound drives the pruning) */
    int split;         /* look for independent components at each node */
    int32_t *cmark;    /* [nv] scratch for component detection */
    int32_t *pmark;    /* [np] */
    int32_t *cpos;     /* [nv] scratch: position of a variable in its component */
    int8_t *xbuf;      /* [nv] scratch: an assignment by variable */
    int32_t mark_id;
    comp rootc;        /* the whole problem */
    double phase_deadline; /* end of the AND/OR phase (s from t0), HUGE_VAL if none */
    int64_t phase_nodes;   /* node count ending it, 0 if none */
    int stop_at_first; /* the first solution ends this search */
    hbl_cp_result *r;
    int64_t bytes;
    int nomem;
    int32_t failed_poly; /* polygon whose propagation last emptied a domain or table */
} solver;

/* ---- trails and domains ------------------------------------------------------------- */

static int enqueue(solver *s, int32_t p)
{
    if (s->inq[p]) return 0;
    s->inq[p] = 1;
    s->queue[(s->qhead + s->qlen) % s->np] = p;
    s->qlen++;
    return 0;
}

static void clear_queue(solver *s)
{
    while (s->qlen) {
        s->inq[s->queue[s->qhead]] = 0;
        s->qhead = (s->qhead + 1) % s->np;
        s->qlen--;
    }
}

/* Narrow dom[v] to nd (a subset). Returns -1 if empty (nothing changed), 1 if changed,
 * 0 if not. Wakes every polygon of v. */
static int set_dom(solver *s, int32_t v, dom_t nd)
{
    dom_t d = s->dom[v];
    nd &= d;
    if (nd == d) return 0;
    if (!nd) return -1;
    if (hbli_grow((void **)&s->dtr, &s->dtcap, s->dtn + 1, sizeof *s->dtr)) {
        s->nomem = 1;
        return -1;
    }
    s->dtr[s->dtn].v = v;
    s->dtr[s->dtn].old = d;
    s->dtn++;
    s->dom[v] = nd;
    for (int64_t j = s->vp_off[v]; j < s->vp_off[v + 1]; j++) enqueue(s, s->vp[j]);
    return 1;
}

/* Save table t's dynamic state once per search node before it changes. */
static int save_table(solver *s, int32_t t)
{
    if (s->stamp[t] == s->cur_stamp) return 0;
    const table_con *c = &s->tab[t];
    if (hbli_grow((void **)&s->ptr, &s->ptcap, s->ptn + 1, sizeof *s->ptr) ||
        hbli_grow((void **)&s->pbytes, &s->pbcap, s->pbn + (int64_t)c->size, 1)) {
        s->nomem = 1;
        return -1;
    }
    memcpy(s->pbytes + s->pbn, s->arena + c->off, c->size);
    s->ptr[s->ptn].t = t;
    s->ptr[s->ptn].bytes = (size_t)s->pbn;
    s->ptn++;
    s->pbn += (int64_t)c->size;
    s->stamp[t] = s->cur_stamp;
    return 0;
}

typedef struct mark {
    int64_t dtn, ptn, pbn;
} mark;

static mark take_mark(const solver *s)
{
    mark m = {s->dtn, s->ptn, s->pbn};
    return m;
}

static void undo_to(solver *s, mark m)
{
    while (s->dtn > m.dtn) {
        s->dtn--;
        s->dom[s->dtr[s->dtn].v] = s->dtr[s->dtn].old;
    }
    while (s->ptn > m.ptn) {
        s->ptn--;
        const table_con *c = &s->tab[s->ptr[s->ptn].t];
        memcpy(s->arena + c->off, s->pbytes + s->ptr[s->ptn].bytes, c->size);
    }
    s->pbn = m.pbn;
}

static int popcount8(dom_t d)
{
    int n = 0;
    for (; d; d &= (dom_t)(d - 1)) n++;
    return n;
}

/* ---- table propagator --------------------------------------------------------------- */

static int ctz64(uint64_t x)
{
    int n = 0;
    while (!(x & 1)) {
        x >>= 1;
        n++;
    }
    return n;
}

static int table_propagate(solver *s, int32_t ti)
{
    const table_con *c = &s->tab[ti];
    dom_t *last = tab_last(s->arena, c);
    int changed = 0;
    for (int i = 0; i < c->m; i++)
        if (s->dom[c->var[i]] != last[i]) changed = 1;
    if (!changed) return 0;
    if (save_table(s, ti)) return -1;
    last = tab_last(s->arena, c);
    uint64_t *valid = tab_valid(s->arena, c);
    int nw = c->nw;
    for (int i = 0; i < c->m; i++) {
        dom_t d = s->dom[c->var[i]];
        if (d == last[i]) continue;
        last[i] = d;
        for (int w = 0; w < nw; w++) {
            uint64_t mask = 0;
            for (int a = 1; a <= NVAL; a++)
                if (d & BIT(a)) mask |= c->sup[((size_t)i * NVAL + (size_t)(a - 1)) * (size_t)nw + (size_t)w];
            valid[w] &= mask;
        }
    }
    double *pm = tab_polymin(s->arena, c), *minv = tab_minv(s->arena, c);
    double best = HUGE_VAL;
    for (int j = 0; j < c->m * NVAL; j++) minv[j] = HUGE_VAL;
    dom_t supp[HBL_DISK_TABLE_MAX_M] = {0};
    for (int w = 0; w < nw; w++) {
        for (uint64_t bits = valid[w]; bits; bits &= bits - 1) {
            int64_t t = (int64_t)w * 64 + ctz64(bits);
            uint32_t tv = c->tup[t];
            double tc = c->tc[t];
            if (tc < best) best = tc;
            for (int i = 0; i < c->m; i++) {
                int a = (int)((tv >> (4 * i)) & 15u);
                supp[i] |= BIT(a);
                double *mv = &minv[i * NVAL + a - 1];
                if (tc < *mv) *mv = tc;
            }
        }
    }
    *pm = best;
    if (best == HUGE_VAL) return -1;
    if (!c->prunes) return 0;
    for (int i = 0; i < c->m; i++) {
        int rc = set_dom(s, c->var[i], supp[i]);
        if (rc < 0) return -1;
        last[i] = s->dom[c->var[i]]; /* the removed values had no valid tuple */
    }
    return 0;
}

/* ---- Proposition 1 propagator ------------------------------------------------------- */

/* Mask of the original values whose shifted value (a + sh) equals sv. */
static dom_t shifted_bit(int sv, int sh)
{
    int a = sv - sh;
    if (a < 1 || a > NVAL) return 0;
    return BIT(a);
}

/* Mask of the original values whose shifted value is >= 1. */
static dom_t positive_mask(int sh)
{
    dom_t m = 0;
    for (int a = 1; a <= NVAL; a++)
        if (a + sh >= 1) m |= BIT(a);
    return m;
}

/* The body of reduced polygon e on the current domains. enforce = 0: returns -1 only
 * when it is certainly false. enforce = 1: also removes the values it forbids. */
static int p1_body(solver *s, const p1_con *q, int64_t e, int enforce)
{
    int k = q->k[e];
    const int32_t *rv = q->r_var + q->r_off[e], *rs = q->r_shift + q->r_off[e];
    for (int i = 0; i < k; i++) {
        dom_t pm = positive_mask(rs[i]);
        if (!(s->dom[rv[i]] & pm)) return -1;
        if (enforce && set_dom(s, rv[i], pm) < 0) return -1;
    }
    int c2 = 0, p2 = 0, open2 = -1;
    for (int i = 0; i < k; i++) {
        dom_t b2 = shifted_bit(2, rs[i]), d = s->dom[rv[i]];
        if (!(d & b2)) continue;
        p2++;
        if (d == b2) c2++;
        else open2 = i;
    }
    if (c2 == k - 1 && p2 == k - 1) return -1;
    if (enforce && open2 >= 0) {
        dom_t b2 = shifted_bit(2, rs[open2]);
        if (c2 == k - 1 && p2 == k) {
            if (set_dom(s, rv[open2], b2) < 0) return -1;
        } else if (c2 == k - 2 && p2 == k - 1) {
            if (set_dom(s, rv[open2], (dom_t)~b2) < 0) return -1;
        }
    }
    if (k == 3) {
        int c1 = 0, p1 = 0;
        for (int i = 0; i < 3; i++) {
            dom_t b1 = shifted_bit(1, rs[i]), d = s->dom[rv[i]];
            if (d & b1) {
                p1++;
                if (d == b1) c1++;
            }
        }
        if (c1 > 0 && p1 < 3) return -1;
        if (enforce && (c1 > 0 || p1 < 3))
            for (int i = 0; i < 3; i++) {
                dom_t b1 = shifted_bit(1, rs[i]);
                if (set_dom(s, rv[i], c1 > 0 ? b1 : (dom_t)~b1) < 0) return -1;
            }
    }
    return 0;
}

static int p1_propagate(solver *s, int32_t qi)
{
    const p1_con *q = &s->p1[qi];
    for (;;) {
        int64_t before = s->dtn;
        for (int64_t e = 0; e < q->count; e++) {
            int open = 0;
            int64_t lit = -1;
            int holds = 1;
            for (int64_t j = q->g_off[e]; j < q->g_off[e + 1]; j++) {
                dom_t b = BIT(q->g_val[j]), d = s->dom[q->g_var[j]];
                if (!(d & b)) {
                    holds = 0;
                    break;
                }
                if (d != b) {
                    open++;
                    lit = j;
                }
            }
            if (!holds || open > 1) continue;
            if (open == 0) {
                if (p1_body(s, q, e, 1) < 0) return -1;
            } else if (p1_body(s, q, e, 0) < 0) {
                if (set_dom(s, q->g_var[lit], (dom_t)~BIT(q->g_val[lit])) < 0) return -1;
            }
        }
        if (s->dtn == before) return 0;
    }
}

/* ---- objective ---------------------------------------------------------------------- */

static double min_over(const double *c, dom_t d)
{
    double m = HUGE_VAL;
    for (int a = 1; a <= NVAL; a++)
        if ((d & BIT(a)) && c[a - 1] < m) m = c[a - 1];
    return m;
}

/* Bound of polygon p's share of the cost on the current domains. */
static double poly_bound(const solver *s, int32_t p)
{
    if (s->p_tab[p] >= 0) return *tab_polymin(s->arena, &s->tab[s->p_tab[p]]);
    double b = 0;
    for (int64_t j = s->P->poly_off[p]; j < s->P->poly_off[p + 1]; j++) {
        int32_t v = s->P->poly_var[j];
        b += min_over(s->share + (size_t)v * NVAL, s->dom[v]);
    }
    return b;
}

static double lower_bound(const solver *s)
{
    double lb = 0;
    if (s->o.bound == HBL_BOUND_VAR) {
        for (int32_t v = 0; v < s->nv; v++) lb += min_over(s->cost + (size_t)v * NVAL, s->dom[v]);
        return lb;
    }
    for (int32_t p = 0; p < s->np; p++) lb += poly_bound(s, p);
    for (int32_t v = 0; v < s->nv; v++)
        if (s->cv[v] == 0) lb += min_over(s->cost + (size_t)v * NVAL, s->dom[v]);
    return lb;
}

/* How much the bound rises if v takes value a. */
static double value_delta(const solver *s, int32_t v, int a)
{
    const double *cst = s->cost + (size_t)v * NVAL;
    if (s->o.bound == HBL_BOUND_VAR || s->cv[v] == 0) return cst[a - 1] - min_over(cst, s->dom[v]);
    double dl = 0;
    const double *sh = s->share + (size_t)v * NVAL;
    for (int64_t j = s->vp_off[v]; j < s->vp_off[v + 1]; j++) {
        int32_t p = s->vp[j];
        if (s->p_tab[p] >= 0) {
            const table_con *c = &s->tab[s->p_tab[p]];
            dl += tab_minv(s->arena, c)[s->vp_pos[j] * NVAL + a - 1] - *tab_polymin(s->arena, c);
        } else {
            dl += sh[a - 1] - min_over(sh, s->dom[v]);
        }
    }
    return dl;
}

/* ---- propagation to a fixpoint, bound included -------------------------------------- */

static int run_queue(solver *s)
{
    while (s->qlen) {
        int32_t p = s->queue[s->qhead];
        s->qhead = (s->qhead + 1) % s->np;
        s->qlen--;
        s->inq[p] = 0;
        int rc = 0;
        if (s->p_tab[p] >= 0) rc = table_propagate(s, s->p_tab[p]);
        if (rc == 0 && s->p_p1[p] >= 0) rc = p1_propagate(s, s->p_p1[p]);
        if (rc < 0) {
            s->failed_poly = p;
            clear_queue(s);
            return -1;
        }
    }
    return 0;
}

/* Bound of f_C on the current domains. */
static double comp_bound(const solver *s, const comp *c)
{
    double lb = 0;
    if (s->o.bound == HBL_BOUND_VAR) {
        for (int32_t i = 0; i < c->nvars; i++) {
            int32_t v = c->vars[i];
            lb += min_over(s->cost + (size_t)v * NVAL, s->dom[v]);
        }
        return lb;
    }
    for (int32_t i = 0; i < c->npolys; i++) lb += poly_bound(s, c->polys[i]);
    for (int32_t i = 0; i < c->nvars; i++) {
        int32_t v = c->vars[i];
        if (s->cv[v] == 0) lb += min_over(s->cost + (size_t)v * NVAL, s->dom[v]);
    }
    return lb;
}

static double comp_cut(const solver *s, const comp *c)
{
    double u = c->ub < c->best ? c->ub : c->best;
    if (c->root && s->have_best && s->best_cost < u) u = s->best_cost;
    return u - CP_EPS;
}

static int fixpoint(solver *s)
{
    for (;;) {
        if (run_queue(s) < 0) return -1;
        if (s->o.all_solutions || !s->cur) return 0;
        comp *c = s->cur;
        double cut = comp_cut(s, c);
        if (cut == HUGE_VAL) return 0;
        double lb = comp_bound(s, c);
        if (lb >= cut) return -1;
        int64_t before = s->dtn;
        for (int32_t i = 0; i < c->nvars; i++) {
            int32_t v = c->vars[i];
            dom_t d = s->dom[v];
            if (popcount8(d) < 2) continue;
            dom_t keep = d;
            for (int a = 1; a <= NVAL; a++)
                if ((d & BIT(a)) && lb + value_delta(s, v, a) >= cut) keep &= (dom_t)~BIT(a);
            /* each removal is implied by the bounds of the current state on its own, so
             * they can all be made before propagating */
            if (keep != d && set_dom(s, v, keep) < 0) {
                clear_queue(s);
                return -1;
            }
        }
        if (s->dtn == before) return 0;
    }
}

/* ---- root reparametrisation of the bound (min-sum diffusion) ------------------------ */

/* Minimum tuple cost of table c among its valid tuples with value a at position i. */
static double table_min_with(const solver *s, const table_con *c, int i, int a)
{
    const uint64_t *valid = tab_valid(s->arena, c);
    const uint64_t *sup = c->sup + ((size_t)i * NVAL + (size_t)(a - 1)) * (size_t)c->nw;
    double m = HUGE_VAL;
    for (int w = 0; w < c->nw; w++)
        for (uint64_t bits = valid[w] & sup[w]; bits; bits &= bits - 1) {
            int64_t t = (int64_t)w * 64 + ctz64(bits);
            if (c->tc[t] < m) m = c->tc[t];
        }
    return m;
}

/* Recompute every table's bound state from its tuple costs (root only: not trailed). */
static int refresh_tables(solver *s)
{
    for (int32_t t = 0; t < s->ntab; t++) {
        memset(tab_last(s->arena, &s->tab[t]), 0, (size_t)s->tab[t].m);
        if (table_propagate(s, t) < 0) return -1;
    }
    return 0;
}

/*
 * The split of each variable's cost among its polygons is arbitrary: any per-value
 * transfer between the polygons of a variable leaves every assignment's total unchanged
 * and keeps the bound valid. Min-sum diffusion moves, for each variable and value, the
 * polygons' minima with that value to their mean; each step can only raise the sum of
 * the polygon minima (block coordinate ascent on the LP dual). Done once at the root.
 */
static int diffuse(solver *s, int rounds)
{
    enum { MAXP = 16 };
    for (int round = 0; round < rounds; round++) {
        double before = lower_bound(s);
        for (int32_t v = 0; v < s->nv; v++) {
            if (popcount8(s->dom[v]) < 2) continue;
            int32_t tj[MAXP], pos[MAXP];
            int k = 0;
            for (int64_t j = s->vp_off[v]; j < s->vp_off[v + 1] && k < MAXP; j++)
                if (s->p_tab[s->vp[j]] >= 0) {
                    tj[k] = s->p_tab[s->vp[j]];
                    pos[k++] = s->vp_pos[j];
                }
            if (k < 2) continue;
            for (int a = 1; a <= NVAL; a++) {
                if (!(s->dom[v] & BIT(a))) continue;
                double mv[MAXP], mean = 0;
                int finite = 1;
                for (int j = 0; j < k; j++) {
                    mv[j] = table_min_with(s, &s->tab[tj[j]], pos[j], a);
                    if (mv[j] == HUGE_VAL) finite = 0;
                    mean += mv[j];
                }
                if (!finite) continue;
                mean /= k;
                for (int j = 0; j < k; j++) {
                    double shift = mean - mv[j];
                    if (shift == 0) continue;
                    table_con *c = &s->tab[tj[j]];
                    for (int64_t t = 0; t < c->nt; t++)
                        if ((int)((c->tup[t] >> (4 * pos[j])) & 15u) == a) c->tc[t] += shift;
                }
            }
        }
        if (refresh_tables(s) < 0 || run_queue(s) < 0) return -1;
        if (lower_bound(s) - before < 1e-7) break;
    }
    return 0;
}

/* ---- search ------------------------------------------------------------------------- */

static int32_t select_var(const solver *s, const comp *c)
{
    int32_t best = -1;
    int best_size = NVAL + 1;
    for (int32_t j = 0; j < c->nvars; j++) {
        int32_t v = c->vars[j];
        int sz = popcount8(s->dom[v]);
        if (sz < 2) continue;
        if (best >= 0 && s->P->priority[v] < s->P->priority[best]) break;
        if (sz < best_size) {
            best = v;
            best_size = sz;
        }
    }
    return best;
}

static int value_of(dom_t d)
{
    for (int a = 1; a <= NVAL; a++)
        if (d == BIT(a)) return a;
    return 0;
}

static void record_solution(solver *s)
{
    hbl_cp_result *r = s->r;
    r->n_solutions++;
    if (s->o.all_solutions) {
        if (!r->found) r->t_first = hbli_now() - s->t0;
        r->found = 1;
        return;
    }
    double c = 0;
    for (int32_t v = 0; v < s->nv; v++) {
        double dx = (double)value_of(s->dom[v]) - s->P->ideal[v];
        c += s->P->weight ? s->P->weight[v] * (dx * dx) : dx * dx;
    }
    if (s->have_best && !(c < s->best_cost)) return;
    double now = hbli_now() - s->t0;
    if (!s->have_best) {
        r->t_first = now;
        s->deadline_improve = s->o.time_improve < 0 ? HUGE_VAL : now + s->o.time_improve;
    }
    s->have_best = 1;
    s->best_cost = c;
    for (int32_t v = 0; v < s->nv; v++) s->best[v] = (int8_t)value_of(s->dom[v]);
    r->found = 1;
    r->t_last = now;
    r->cost = c;
    if (s->stop_at_first) s->stop = CP_STOP_FIRST;
}

static void check_budgets(solver *s)
{
    hbl_cp_result *r = s->r;
    if (s->phase_nodes > 0 && r->nodes >= s->phase_nodes) s->stop = CP_STOP_PHASE;
    if (s->o.max_nodes > 0 && r->nodes >= s->o.max_nodes) s->stop = HBL_STOP_NODES;
    if (s->o.max_fails > 0 && r->fails >= s->o.max_fails) s->stop = HBL_STOP_FAILS;
    if (s->stop || r->nodes % CP_CLOCK_EVERY) return;
    double now = hbli_now() - s->t0;
    if (!s->have_best && !r->found && now > s->deadline_init) s->stop = HBL_STOP_TIME_INIT;
    if ((s->have_best || r->found) && now > s->deadline_improve) s->stop = HBL_STOP_TIME_IMPROVE;
    else if (now > s->phase_deadline) s->stop = CP_STOP_PHASE;
}

static void search(solver *s, comp *c);

static void comp_free(comp *c)
{
    free(c->vars);
    free(c->polys);
    free(c->bestval);
}

/* A full assignment of the whole problem: keep it if it is the best so far. */
static void record_values(solver *s, const int8_t *x)
{
    hbl_cp_result *r = s->r;
    r->n_solutions++;
    double c = 0;
    for (int32_t v = 0; v < s->nv; v++) {
        double dx = (double)x[v] - s->P->ideal[v];
        c += s->P->weight ? s->P->weight[v] * (dx * dx) : dx * dx;
    }
    if (s->have_best && !(c < s->best_cost)) return;
    double now = hbli_now() - s->t0;
    if (!s->have_best) {
        r->t_first = now;
        s->deadline_improve = s->o.time_improve < 0 ? HUGE_VAL : now + s->o.time_improve;
    }
    s->have_best = 1;
    s->best_cost = c;
    memcpy(s->best, x, (size_t)s->nv);
    r->found = 1;
    r->t_last = now;
    r->cost = c;
    if (s->stop_at_first) s->stop = CP_STOP_FIRST;
}

/* Leaf of component c: every variable of c is fixed. */
static void comp_leaf(solver *s, comp *c)
{
    if (s->o.all_solutions || (c->root && !s->split)) {
        record_solution(s);
        return;
    }
    double f = comp_bound(s, c);
    if (!(f < comp_cut(s, c))) return;
    c->best = f;
    for (int32_t i = 0; i < c->nvars; i++) c->bestval[i] = (int8_t)value_of(s->dom[c->vars[i]]);
    if (c->root) {
        /* bestval follows c's variable order; the incumbent is indexed by variable */
        for (int32_t i = 0; i < c->nvars; i++) s->xbuf[c->vars[i]] = c->bestval[i];
        record_values(s, s->xbuf);
    }
}

/*
 * Split c's free variables into groups joined by shared polygons. Returns the number of
 * groups (0 or 1: no split), or -1 on allocation failure; on a split, kids[] are set.
 */
static int32_t find_groups(solver *s, const comp *c, comp **kids_out)
{
    int32_t nfree = 0, first = -1;
    for (int32_t i = 0; i < c->nvars; i++)
        if (popcount8(s->dom[c->vars[i]]) > 1) {
            nfree++;
            if (first < 0) first = c->vars[i];
        }
    if (nfree < 2) return 0;
    /* flood from the first free variable; if it reaches all free ones, no split */
    int32_t id = ++s->mark_id;
    int32_t *stack = hbli_malloc((size_t)nfree, sizeof *stack);
    if (!stack) return -1;
    int32_t top = 0, reached = 0, ngroups = 0;
    /* cmark[v] = group stamp: mark_id + group index, assigned group by group */
    for (int32_t i = 0; i < c->nvars && reached < nfree; i++) {
        int32_t v0 = c->vars[i];
        if (popcount8(s->dom[v0]) < 2 || s->cmark[v0] >= id) continue;
        int32_t g = id + ngroups++;
        s->cmark[v0] = g;
        stack[top++] = v0;
        while (top) {
            int32_t v = stack[--top];
            reached++;
            for (int64_t j = s->vp_off[v]; j < s->vp_off[v + 1]; j++) {
                int32_t p = s->vp[j];
                if (s->pmark[p] == g) continue;
                s->pmark[p] = g;
                for (int64_t k = s->P->poly_off[p]; k < s->P->poly_off[p + 1]; k++) {
                    int32_t w = s->P->poly_var[k];
                    if (popcount8(s->dom[w]) < 2 || s->cmark[w] >= id) continue;
                    s->cmark[w] = g;
                    stack[top++] = w;
                }
            }
        }
        if (ngroups == 1 && reached == nfree) break;
    }
    free(stack);
    s->mark_id += ngroups;
    if (ngroups < 2) return ngroups;
    comp *kids = hbli_calloc((size_t)ngroups, sizeof *kids);
    if (!kids) return -1;
    int32_t *cnt = hbli_calloc((size_t)ngroups, sizeof *cnt), *pc = hbli_calloc((size_t)ngroups, sizeof *pc);
    int bad = !cnt || !pc;
    for (int32_t i = 0; i < c->nvars && !bad; i++) {
        int32_t v = c->vars[i];
        if (popcount8(s->dom[v]) > 1) cnt[s->cmark[v] - id]++;
    }
    /* a polygon belongs to the group of its free variables (all in one group) */
    for (int32_t i = 0; i < c->npolys && !bad; i++) {
        int32_t p = c->polys[i], g = -1;
        for (int64_t k = s->P->poly_off[p]; k < s->P->poly_off[p + 1] && g < 0; k++) {
            int32_t w = s->P->poly_var[k];
            if (popcount8(s->dom[w]) > 1) g = s->cmark[w] - id;
        }
        s->pmark[p] = g; /* reused: group index or -1 (fully fixed) */
        if (g >= 0) pc[g]++;
    }
    for (int32_t g = 0; g < ngroups && !bad; g++) {
        kids[g].vars = hbli_malloc((size_t)cnt[g], sizeof(int32_t));
        kids[g].polys = hbli_malloc((size_t)pc[g], sizeof(int32_t));
        kids[g].bestval = hbli_malloc((size_t)cnt[g], 1);
        if (!kids[g].vars || !kids[g].polys || !kids[g].bestval) bad = 1;
        kids[g].best = HUGE_VAL;
    }
    for (int32_t i = 0; i < c->nvars && !bad; i++) {
        int32_t v = c->vars[i];
        if (popcount8(s->dom[v]) > 1) {
            comp *k = &kids[s->cmark[v] - id];
            k->vars[k->nvars++] = v;
        }
    }
    for (int32_t i = 0; i < c->npolys && !bad; i++) {
        int32_t p = c->polys[i];
        if (s->pmark[p] >= 0) {
            comp *k = &kids[s->pmark[p]];
            k->polys[k->npolys++] = p;
        }
        s->pmark[p] = 0; /* below every future stamp */
    }
    free(cnt);
    free(pc);
    if (bad) {
        for (int32_t g = 0; g < ngroups; g++) comp_free(&kids[g]);
        free(kids);
        return -1;
    }
    *kids_out = kids;
    return ngroups;
}

/* Optimise each group against what is left of c's cut; a failure in one fails all. */
static void search_groups(solver *s, comp *c, comp *kids, int32_t ng)
{
    double fixed_part = 0, lbsum = 0, *lb = hbli_malloc((size_t)ng, sizeof *lb);
    int8_t *x = NULL;
    if (!lb) {
        s->nomem = 1;
        return;
    }
    /* f_C = (polygons of c now fully fixed, fixed polygon-less variables) + sum f_Ci */
    double whole = comp_bound(s, c);
    for (int32_t g = 0; g < ng; g++) {
        lb[g] = comp_bound(s, &kids[g]);
        lbsum += lb[g];
    }
    fixed_part = whole - lbsum;
    double cut = comp_cut(s, c) + CP_EPS, total = fixed_part, rest = lbsum;
    comp *saved = s->cur;
    int ok = 1;
    for (int32_t g = 0; g < ng && ok; g++) {
        rest -= lb[g];
        kids[g].ub = cut - total - rest;
        s->cur = &kids[g];
        mark mk = take_mark(s);
        uint64_t parent = s->cur_stamp;
        s->cur_stamp = ++s->next_stamp;
        if (fixpoint(s) == 0) search(s, &kids[g]);
        undo_to(s, mk);
        s->cur_stamp = parent;
        s->cur = saved;
        if (s->stop || s->nomem || kids[g].best == HUGE_VAL) ok = 0;
        else total += kids[g].best;
    }
    if (ok && total < cut - CP_EPS) {
        c->best = total;
        x = c->root ? hbli_malloc((size_t)s->nv, 1) : NULL;
        if (c->root && !x) s->nomem = 1;
        for (int32_t i = 0; i < c->nvars; i++) {
            int32_t v = c->vars[i];
            c->bestval[i] = (int8_t)value_of(s->dom[v]);
        }
        /* the free ones from their group's optimum */
        for (int32_t i = 0; i < c->nvars; i++) s->cpos[c->vars[i]] = i;
        for (int32_t g = 0; g < ng; g++)
            for (int32_t k = 0; k < kids[g].nvars; k++)
                c->bestval[s->cpos[kids[g].vars[k]]] = kids[g].bestval[k];
        if (x) {
            for (int32_t i = 0; i < c->nvars; i++) x[c->vars[i]] = c->bestval[i];
            record_values(s, x);
        }
    } else if (ok) {
        s->r->fails++;
    }
    free(x);
    free(lb);
}

static void search(solver *s, comp *c)
{
    hbl_cp_result *r = s->r;
    r->nodes++;
    check_budgets(s);
    if (s->stop) return;
    int32_t v = select_var(s, c);
    if (v < 0) {
        comp_leaf(s, c);
        return;
    }
    if (s->split) {
        comp *kids = NULL;
        int32_t ng = find_groups(s, c, &kids);
        if (ng < 0) {
            s->nomem = 1;
            return;
        }
        if (ng >= 2) {
            search_groups(s, c, kids, ng);
            for (int32_t g = 0; g < ng; g++) comp_free(&kids[g]);
            free(kids);
            return;
        }
    }
    const dom_t *vals = s->vord + (size_t)v * NVAL;
    for (int j = 0; j < NVAL && vals[j]; j++) {
        dom_t b = vals[j];
        if (!(s->dom[v] & b)) continue;
        mark mk = take_mark(s);
        uint64_t parent = s->cur_stamp;
        s->cur_stamp = ++s->next_stamp;
        if (set_dom(s, v, b) >= 0 && fixpoint(s) == 0) search(s, c);
        else r->fails++;
        undo_to(s, mk);
        s->cur_stamp = parent;
        if (s->stop || s->nomem) return;
        /* binary branching: v != value from here on, propagated with the new bound */
        if (set_dom(s, v, (dom_t)~b) < 0 || fixpoint(s) < 0) {
            r->fails++;
            return;
        }
    }
}

/*
 * The bound only matters once there is an incumbent, and its reparametrisation costs
 * some milliseconds: search first without it, and at the first solution go back to the
 * root, diffuse, and search again against that incumbent.
 */
static void run_search(solver *s)
{
    int optimise = !s->o.all_solutions;
    int tighten = optimise && s->o.bound == HBL_BOUND_POLY && s->ntab > 0;
    comp *root = &s->rootc;
    if (optimise && !s->have_best) {
        mark mk = take_mark(s);
        s->stop_at_first = 1;
        search(s, root);
        s->stop_at_first = 0;
        undo_to(s, mk);
        s->cur_stamp = 0;
        if (s->stop != CP_STOP_FIRST) return; /* done: proved, infeasible or out of budget */
        s->stop = HBL_STOP_NONE;
    }
    if (tighten && diffuse(s, CP_DIFFUSION_ROUNDS) < 0) {
        s->r->fails++;
        return;
    }
    if (optimise && fixpoint(s) < 0) {
        s->r->fails++;
        return;
    }
    if (optimise && lower_bound(s) > s->root_lb) s->root_lb = lower_bound(s);
    if (!optimise || !s->have_best) {
        search(s, root);
        return;
    }
    /*
     * Two strategies share the improvement budget. Independent groups searched apart
     * (AND/OR) often prove optimality in a few nodes where plain depth first never ends,
     * but they report an improvement only when a whole split completes; so they get the
     * first CP_SPLIT_SHARE of the budget, and plain depth first, which improves the
     * incumbent as it goes, the rest.
     */
    mark mk = take_mark(s);
    double now = hbli_now() - s->t0;
    /* (under a node budget the phase ends by nodes only: a clock here made the values
     * depend on the load, own_lblock_tri beside a CPU-bound job) */
    s->phase_deadline = s->deadline_improve == HUGE_VAL || (s->o.caps && s->o.max_nodes > 0)
                            ? HUGE_VAL
                            : now + CP_SPLIT_SHARE * (s->deadline_improve - now);
    s->phase_nodes = s->o.max_nodes > 0
                         ? s->r->nodes + (int64_t)(CP_SPLIT_SHARE * (double)(s->o.max_nodes - s->r->nodes))
                         : 0;
    s->split = 1;
    search(s, root);
    s->split = 0;
    s->phase_deadline = HUGE_VAL;
    s->phase_nodes = 0;
    if (s->stop != CP_STOP_PHASE) return;
    undo_to(s, mk);
    s->cur_stamp = 0;
    s->stop = HBL_STOP_NONE;
    if (fixpoint(s) < 0) { /* the incumbent may have improved: root can be closed */
        s->r->fails++;
        return;
    }
    search(s, root);
}

/* ---- setup -------------------------------------------------------------------------- */

/* Allowed tuples: the disk tables in table mode; Proposition 1 in prop1 mode (where the
 * tuples only feed the bound), so that the two modes check each other. */
static int oracle(hbl_propagation mode, int m, const int *n)
{
    if (m == 2) return hbli_realizable(m, n);
    return mode == HBL_PROP_TABLE ? hbl_disk_realizable(m, n) : hbl_prop1_realizable(m, n);
}

static void *track(solver *s, void *p, size_t n, size_t size)
{
    if (!p) s->nomem = 1;
    else s->bytes += (int64_t)(n * size);
    return p;
}

static int build_table(solver *s, int32_t p, table_con *c, int64_t product)
{
    const hbl_problem *P = s->P;
    int m = (int)(P->poly_off[p + 1] - P->poly_off[p]);
    c->m = m;
    c->var = P->poly_var + P->poly_off[p];
    c->tup = track(s, hbli_malloc((size_t)product, sizeof *c->tup), (size_t)product, sizeof *c->tup);
    c->tc = track(s, hbli_malloc((size_t)product, sizeof *c->tc), (size_t)product, sizeof *c->tc);
    if (s->nomem) return -1;
    int n[HBL_DISK_TABLE_MAX_M];
    for (int i = 0; i < m; i++) n[i] = P->lo[c->var[i]];
    int64_t nt = 0;
    /* a variable listed twice (edges of a group sharing one valence) takes one value */
    int same[HBL_DISK_TABLE_MAX_M];
    for (int i = 0; i < m; i++) {
        same[i] = -1;
        for (int j = 0; j < i; j++)
            if (c->var[j] == c->var[i]) same[i] = j;
    }
    for (;;) {
        int agree = 1;
        for (int i = 0; i < m; i++)
            if (same[i] >= 0 && n[same[i]] != n[i]) agree = 0;
        if (agree && oracle(s->o.propagation, m, n)) {
            uint32_t tv = 0;
            double tc = 0;
            for (int i = 0; i < m; i++) {
                tv |= (uint32_t)n[i] << (4 * i);
                tc += s->share[(size_t)c->var[i] * NVAL + (size_t)(n[i] - 1)];
            }
            c->tup[nt] = tv;
            c->tc[nt] = tc;
            nt++;
        }
        int i = 0;
        while (i < m && n[i] == P->hi[c->var[i]]) {
            n[i] = P->lo[c->var[i]];
            i++;
        }
        if (i == m) break;
        n[i]++;
    }
    c->nt = nt;
    c->nw = (int)((nt + 63) / 64);
    if (c->nw == 0) c->nw = 1;
    size_t ns = (size_t)m * NVAL * (size_t)c->nw;
    c->sup = track(s, hbli_calloc(ns, sizeof *c->sup), ns, sizeof *c->sup);
    if (s->nomem) return -1;
    for (int64_t t = 0; t < nt; t++)
        for (int i = 0; i < m; i++) {
            int a = (int)((c->tup[t] >> (4 * i)) & 15u);
            c->sup[((size_t)i * NVAL + (size_t)(a - 1)) * (size_t)c->nw + (size_t)(t / 64)] |=
                (uint64_t)1 << (t % 64);
        }
    c->size = sizeof(double) * (1 + (size_t)m * NVAL) + sizeof(uint64_t) * (size_t)c->nw +
              (((size_t)m + 7) & ~(size_t)7);
    return 0;
}

static int build_p1(solver *s, int32_t p, p1_con *q)
{
    const hbl_problem *P = s->P;
    int m = (int)(P->poly_off[p + 1] - P->poly_off[p]);
    const int32_t *var = P->poly_var + P->poly_off[p];
    int lo[HBLI_P1_MAX_M], hi[HBLI_P1_MAX_M];
    for (int i = 0; i < m; i++) {
        lo[i] = P->lo[var[i]];
        hi[i] = P->hi[var[i]];
    }
    hbli_p1_reductions red;
    if (hbli_p1_reduce(m, lo, hi, &red) != 0) {
        s->nomem = 1;
        return -1;
    }
    q->count = red.count;
    q->k = red.k;
    q->ng = red.n_guard;
    q->g_off = red.g_off;
    q->r_off = red.r_off;
    q->g_val = red.g_val;
    q->r_shift = red.r_shift;
    /* positions -> variables, in place */
    q->g_var = red.g_pos;
    q->r_var = red.r_pos;
    for (int64_t j = 0; j < red.g_off[red.count]; j++) q->g_var[j] = var[q->g_var[j]];
    for (int64_t j = 0; j < red.r_off[red.count]; j++) q->r_var[j] = var[q->r_var[j]];
    s->bytes += (int64_t)(red.g_off[red.count] * 8 + red.r_off[red.count] * 8 + red.count * 24);
    return 0;
}

static void free_p1(p1_con *q)
{
    hbli_p1_reductions red = {0};
    red.k = q->k;
    red.n_guard = q->ng;
    red.g_off = q->g_off;
    red.r_off = q->r_off;
    red.g_pos = q->g_var;
    red.g_val = q->g_val;
    red.r_pos = q->r_var;
    red.r_shift = q->r_shift;
    hbli_p1_reductions_free(&red);
}

static void solver_free(solver *s)
{
    free(s->dom);
    free(s->init);
    free(s->cost);
    free(s->share);
    free(s->cv);
    free(s->vp_off);
    free(s->vp);
    free(s->vp_pos);
    free(s->vord);
    free(s->p_tab);
    free(s->p_p1);
    for (int32_t t = 0; t < s->ntab; t++) {
        free(s->tab[t].tup);
        free(s->tab[t].tc);
        free(s->tab[t].sup);
    }
    free(s->tab);
    for (int32_t q = 0; q < s->np1; q++) free_p1(&s->p1[q]);
    free(s->p1);
    free(s->arena);
    free(s->stamp);
    free(s->dtr);
    free(s->ptr);
    free(s->pbytes);
    free(s->queue);
    free(s->inq);
    free(s->order);
    free(s->best);
    free(s->cmark);
    free(s->cpos);
    free(s->xbuf);
    free(s->pmark);
    comp_free(&s->rootc);
}

hbl_status hbli_problem_check(const hbl_problem *P, hbl_diag *d)
{
    if (!P || P->n_vars < 0 || P->n_polys < 0 || (P->n_vars && (!P->lo || !P->hi || !P->ideal || !P->priority)) ||
        !P->poly_off)
        return hbli_fail(d, HBL_ERR_USAGE, "bad-problem", 0, 0, "hbl_problem_solve: incomplete problem");
    for (int32_t v = 0; v < P->n_vars; v++)
        if (P->lo[v] < 1 || P->hi[v] > NVAL || P->lo[v] > P->hi[v] || !isfinite(P->ideal[v]) ||
            (P->weight && !(P->weight[v] >= 0 && isfinite(P->weight[v]))))
            return hbli_fail(d, HBL_ERR_USAGE, "bad-problem", 0, v + 1,
                             "hbl_problem_solve: variable %d has range %d..%d (allowed 1..%d)", v,
                             P->lo[v], P->hi[v], NVAL);
    for (int32_t p = 0; p < P->n_polys; p++) {
        int64_t m = P->poly_off[p + 1] - P->poly_off[p];
        if (m < 2 || m > HBLI_P1_MAX_M)
            return hbli_fail(d, HBL_ERR_USAGE, "bad-problem", 0, p + 1,
                             "hbl_problem_solve: polygon %d has %lld variables (2..%d)", p,
                             (long long)m, HBLI_P1_MAX_M);
        for (int64_t j = P->poly_off[p]; j < P->poly_off[p + 1]; j++)
            if (P->poly_var[j] < 0 || P->poly_var[j] >= P->n_vars)
                return hbli_fail(d, HBL_ERR_USAGE, "bad-problem", 0, p + 1,
                                 "hbl_problem_solve: polygon %d names variable %d of %d", p,
                                 P->poly_var[j], P->n_vars);
    }
    return HBL_OK;
}

static int cmp_order(const solver *s, int32_t a, int32_t b)
{
    if (s->P->priority[a] != s->P->priority[b]) return s->P->priority[a] > s->P->priority[b] ? -1 : 1;
    return a < b ? -1 : a > b;
}

static void sort_order(solver *s)
{
    /* merge sort would do; insertion on runs of equal priority is fine at these sizes,
     * but stay O(n log n) for whole components: bottom-up merge */
    int32_t n = s->nv;
    int32_t *a = s->order, *tmp = hbli_malloc((size_t)n, sizeof *tmp);
    if (!tmp) {
        s->nomem = 1;
        return;
    }
    for (int32_t w = 1; w < n; w *= 2) {
        for (int32_t lo = 0; lo < n; lo += 2 * w) {
            int32_t mid = lo + w < n ? lo + w : n, hi = lo + 2 * w < n ? lo + 2 * w : n;
            int32_t i = lo, j = mid, k = lo;
            while (i < mid && j < hi) tmp[k++] = cmp_order(s, a[i], a[j]) <= 0 ? a[i++] : a[j++];
            while (i < mid) tmp[k++] = a[i++];
            while (j < hi) tmp[k++] = a[j++];
        }
        memcpy(a, tmp, (size_t)n * sizeof *a);
    }
    free(tmp);
}

static int setup(solver *s)
{
    const hbl_problem *P = s->P;
    int32_t nv = P->n_vars, np = P->n_polys;
    s->nv = nv;
    s->np = np;
    size_t unv = (size_t)nv + 1, unp = (size_t)np + 1;
    s->dom = track(s, hbli_calloc(unv, 1), unv, 1);
    s->init = track(s, hbli_calloc(unv, 1), unv, 1);
    s->cost = track(s, hbli_calloc(unv * NVAL, sizeof(double)), unv * NVAL, sizeof(double));
    s->share = track(s, hbli_calloc(unv * NVAL, sizeof(double)), unv * NVAL, sizeof(double));
    s->cv = track(s, hbli_calloc(unv, sizeof(int32_t)), unv, sizeof(int32_t));
    s->vp_off = track(s, hbli_calloc(unv + 1, sizeof(int64_t)), unv + 1, sizeof(int64_t));
    s->vord = track(s, hbli_calloc(unv * NVAL, 1), unv * NVAL, 1);
    s->p_tab = track(s, hbli_calloc(unp, sizeof(int32_t)), unp, sizeof(int32_t));
    s->p_p1 = track(s, hbli_calloc(unp, sizeof(int32_t)), unp, sizeof(int32_t));
    s->tab = track(s, hbli_calloc(unp, sizeof(table_con)), unp, sizeof(table_con));
    s->p1 = track(s, hbli_calloc(unp, sizeof(p1_con)), unp, sizeof(p1_con));
    s->queue = track(s, hbli_calloc(unp, sizeof(int32_t)), unp, sizeof(int32_t));
    s->inq = track(s, hbli_calloc(unp, 1), unp, 1);
    s->order = track(s, hbli_calloc(unv, sizeof(int32_t)), unv, sizeof(int32_t));
    s->best = track(s, hbli_calloc(unv, 1), unv, 1);
    s->cmark = track(s, hbli_calloc(unv, sizeof(int32_t)), unv, sizeof(int32_t));
    s->cpos = track(s, hbli_calloc(unv, sizeof(int32_t)), unv, sizeof(int32_t));
    s->xbuf = track(s, hbli_calloc(unv, 1), unv, 1);
    s->pmark = track(s, hbli_calloc(unp, sizeof(int32_t)), unp, sizeof(int32_t));
    s->rootc.vars = track(s, hbli_calloc(unv, sizeof(int32_t)), unv, sizeof(int32_t));
    s->rootc.polys = track(s, hbli_calloc(unp, sizeof(int32_t)), unp, sizeof(int32_t));
    s->rootc.bestval = track(s, hbli_calloc(unv, 1), unv, 1);
    if (s->nomem) return -1;
    int64_t nvp = P->poly_off[np];
    s->vp = track(s, hbli_calloc((size_t)nvp + 1, sizeof(int32_t)), (size_t)nvp + 1, sizeof(int32_t));
    s->vp_pos = track(s, hbli_calloc((size_t)nvp + 1, sizeof(int32_t)), (size_t)nvp + 1, sizeof(int32_t));
    if (s->nomem) return -1;

    for (int32_t v = 0; v < nv; v++) {
        dom_t d = 0;
        for (int a = P->lo[v]; a <= P->hi[v]; a++) d |= BIT(a);
        s->dom[v] = s->init[v] = d;
        s->order[v] = v;
        double wt = P->weight ? P->weight[v] : 1.0;
        for (int a = 1; a <= NVAL; a++) {
            double dx = (double)a - P->ideal[v];
            s->cost[(size_t)v * NVAL + (size_t)(a - 1)] = wt * (dx * dx);
        }
        /* values of the domain by distance to the ideal, ties to the smaller value */
        int j = 0;
        dom_t *vo = s->vord + (size_t)v * NVAL;
        for (int a = P->lo[v]; a <= P->hi[v]; a++) {
            int t = j++;
            double da = fabs((double)a - P->ideal[v]);
            while (t > 0 && fabs((double)value_of(vo[t - 1]) - P->ideal[v]) > da) {
                vo[t] = vo[t - 1];
                t--;
            }
            vo[t] = BIT(a);
        }
    }
    for (int64_t j = 0; j < nvp; j++) s->cv[P->poly_var[j]]++;
    for (int32_t v = 0; v < nv; v++) {
        s->vp_off[v + 1] = s->vp_off[v] + s->cv[v];
        for (int a = 0; a < NVAL; a++)
            s->share[(size_t)v * NVAL + (size_t)a] =
                s->cv[v] ? s->cost[(size_t)v * NVAL + (size_t)a] / s->cv[v] : s->cost[(size_t)v * NVAL + (size_t)a];
    }
    {
        int64_t *fill = hbli_calloc(unv, sizeof *fill);
        if (!fill) return -1;
        for (int32_t p = 0; p < np; p++)
            for (int64_t j = P->poly_off[p]; j < P->poly_off[p + 1]; j++) {
                int32_t v = P->poly_var[j];
                int64_t at = s->vp_off[v] + fill[v]++;
                s->vp[at] = p;
                s->vp_pos[at] = (int32_t)(j - P->poly_off[p]);
            }
        free(fill);
    }
    sort_order(s);
    if (s->nomem) return -1;
    comp *rc = &s->rootc;
    rc->root = 1;
    rc->ub = rc->best = HUGE_VAL;
    rc->nvars = nv;
    rc->npolys = np;
    memcpy(rc->vars, s->order, (size_t)nv * sizeof *rc->vars);
    for (int32_t p = 0; p < np; p++) rc->polys[p] = p;
    s->cur = rc;

    /* constraints */
    int want_tables = s->o.propagation == HBL_PROP_TABLE || s->o.bound == HBL_BOUND_POLY;
    s->tab_prunes = s->o.propagation == HBL_PROP_TABLE;
    size_t arena = 0;
    for (int32_t p = 0; p < np; p++) {
        int64_t m = P->poly_off[p + 1] - P->poly_off[p];
        int64_t product = 1;
        for (int64_t j = P->poly_off[p]; j < P->poly_off[p + 1] && product <= CP_TABLE_MAX_TUPLES; j++)
            product *= P->hi[P->poly_var[j]] - P->lo[P->poly_var[j]] + 1;
        int fits = m <= HBL_DISK_TABLE_MAX_M && product <= CP_TABLE_MAX_TUPLES;
        int digon = m == 2; /* no Proposition 1 form: the table is the constraint */
        s->p_tab[p] = s->p_p1[p] = -1;
        if ((want_tables || digon) && fits) {
            table_con *c = &s->tab[s->ntab];
            if (build_table(s, p, c, product)) return -1;
            c->off = arena;
            c->prunes = s->tab_prunes || digon;
            arena += c->size;
            s->p_tab[p] = s->ntab++;
        }
        if (!digon && (s->o.propagation == HBL_PROP_PROP1 || !fits)) {
            if (build_p1(s, p, &s->p1[s->np1])) return -1;
            s->p_p1[p] = s->np1++;
        }
    }
    s->arena_size = arena;
    s->arena = track(s, hbli_calloc(arena + 8, 1), arena + 8, 1);
    s->stamp = track(s, hbli_calloc((size_t)s->ntab + 1, sizeof(uint64_t)), (size_t)s->ntab + 1, sizeof(uint64_t));
    if (s->nomem) return -1;
    for (int32_t t = 0; t < s->ntab; t++) {
        const table_con *c = &s->tab[t];
        uint64_t *valid = tab_valid(s->arena, c);
        for (int w = 0; w < c->nw; w++) valid[w] = ~(uint64_t)0;
        if (c->nt % 64) valid[c->nw - 1] = ((uint64_t)1 << (c->nt % 64)) - 1;
        if (c->nt == 0) valid[0] = 0;
        s->stamp[t] = UINT64_MAX; /* root changes are never undone, but saving is harmless */
    }
    int64_t ncon = s->ntab;
    for (int32_t q = 0; q < s->np1; q++) ncon += s->p1[q].count;
    s->r->n_constraints = ncon;
    return 0;
}

/* The incumbent is feasible if it lies in the domains and every polygon is realizable. */
static int incumbent_ok(const solver *s, const int8_t *x)
{
    const hbl_problem *P = s->P;
    for (int32_t v = 0; v < P->n_vars; v++)
        if (x[v] < P->lo[v] || x[v] > P->hi[v]) return 0;
    int n[HBLI_P1_MAX_M];
    for (int32_t p = 0; p < P->n_polys; p++) {
        int m = (int)(P->poly_off[p + 1] - P->poly_off[p]);
        for (int i = 0; i < m; i++) n[i] = x[P->poly_var[P->poly_off[p] + i]];
        if (!hbli_realizable(m, n)) return 0;
    }
    return 1;
}

int hbli_cp_budgets(hbl_cp_options *o)
{
    if (o->time_init == 0 && o->time_improve == 0) {
        /* the defaults: nodes, the clock only as a safety cap */
        if (o->max_nodes == 0) o->max_nodes = HBL_CP_DEFAULT_NODES;
        else if (o->max_nodes < 0) o->max_nodes = 0;
        o->time_init = HBL_CP_CAP_INIT;
        o->time_improve = HBL_CP_CAP_IMPROVE;
        o->caps = 1;
        return 1;
    }
    if (o->time_init == 0) o->time_init = 30.0;
    if (o->time_improve == 0) o->time_improve = 3.0;
    if (o->max_nodes < 0) o->max_nodes = 0;
    return 0;
}

void hbli_cp_work_budgets(hbl_cp_options *o, double share)
{
    if (o->time_init != 0 || o->time_improve != 0) return;
    int64_t n = o->max_nodes > 0 ? o->max_nodes : o->max_nodes < 0 ? 0 : HBL_CP_DEFAULT_NODES;
    if (n > 0) o->max_nodes = (int64_t)(share * (double)n) + 1;
}

hbl_status hbl_problem_solve(const hbl_problem *P, const hbl_cp_options *opt,
                             hbl_cp_result *res, hbl_diag *d)
{
    if (!res) return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0, "hbl_problem_solve: no result");
    memset(res, 0, sizeof *res);
    hbl_status st = hbli_problem_check(P, d);
    if (st != HBL_OK) return st;
    solver s;
    memset(&s, 0, sizeof s);
    s.P = P;
    if (opt) s.o = *opt;
    hbli_cp_budgets(&s.o);
    s.r = res;
    double start = hbli_now();
    if (setup(&s) != 0) {
        solver_free(&s);
        return hbli_nomem(d, "solver tables");
    }
    s.deadline_init = s.o.time_init < 0 ? HUGE_VAL : s.o.time_init;
    s.deadline_improve = HUGE_VAL;
    s.phase_deadline = HUGE_VAL;
    if (s.o.incumbent && !s.o.all_solutions && incumbent_ok(&s, s.o.incumbent)) {
        double c = 0;
        for (int32_t v = 0; v < s.nv; v++) {
            double dx = (double)s.o.incumbent[v] - P->ideal[v];
            c += P->weight ? P->weight[v] * (dx * dx) : dx * dx;
            s.best[v] = s.o.incumbent[v];
        }
        s.have_best = 1;
        s.best_cost = c;
        res->found = 1;
        res->cost = c;
        s.deadline_improve = s.o.time_improve < 0 ? HUGE_VAL : s.o.time_improve;
    }
    for (int32_t p = 0; p < s.np; p++) enqueue(&s, p);
    int root = fixpoint(&s);
    s.root_lb = root == 0 && !s.o.all_solutions ? lower_bound(&s) : 0;
    res->t_setup = hbli_now() - start;
    s.t0 = hbli_now();
    if (root == 0) run_search(&s);
    else res->fails++;
    res->t_total = hbli_now() - s.t0;
    if (s.nomem) {
        solver_free(&s);
        memset(res, 0, sizeof *res);
        return hbli_nomem(d, "solver trail");
    }
    res->stopped = (hbl_stop)s.stop;
    res->proved = s.stop == HBL_STOP_NONE;
    /* a root bound taken with an incumbent bounds only the strictly better solutions */
    res->bound = res->proved ? (res->found ? res->cost : HUGE_VAL)
                 : res->found && s.root_lb > res->cost ? res->cost
                 : s.root_lb > 0 ? s.root_lb : 0;
    s.bytes += s.dtcap * (int64_t)sizeof *s.dtr + s.ptcap * (int64_t)sizeof *s.ptr + s.pbcap;
    res->peak_bytes = s.bytes;
    if (res->found && !s.o.all_solutions) {
        res->values = s.best;
        s.best = NULL;
    }
    solver_free(&s);
    return HBL_OK;
}

/*
 * Which polygon makes P infeasible at the root? First a polygon with no allowed tuple in
 * its initial domains on its own (the most direct culprit, found without propagation),
 * else the polygon whose propagation (extensional GAC, no bound) empties a domain.
 */
int hbli_problem_root_conflict(const hbl_problem *P, int32_t *poly)
{
    if (hbli_problem_check(P, NULL) != HBL_OK) return 0;
    solver s;
    memset(&s, 0, sizeof s);
    hbl_cp_result r;
    memset(&r, 0, sizeof r);
    s.P = P;
    s.o.propagation = HBL_PROP_TABLE;
    s.o.bound = HBL_BOUND_POLY;
    s.r = &r;
    s.failed_poly = -1;
    int rc = 0;
    if (setup(&s) != 0) {
        rc = -1;
        goto out;
    }
    s.cur = NULL; /* no incumbent, no bound: propagation of the constraints alone */
    for (int32_t p = 0; p < s.np; p++)
        if (s.p_tab[p] >= 0 && s.tab[s.p_tab[p]].nt == 0) {
            *poly = p;
            rc = 1;
            goto out;
        }
    for (int32_t p = 0; p < s.np; p++) enqueue(&s, p);
    if (run_queue(&s) < 0) {
        *poly = s.failed_poly;
        rc = s.nomem ? -1 : 2;
    } else if (s.nomem) {
        rc = -1;
    }
out:
    solver_free(&s);
    return rc;
}

void hbl_cp_result_free(hbl_cp_result *r)
{
    if (!r) return;
    free(r->values);
    memset(r, 0, sizeof *r);
}
