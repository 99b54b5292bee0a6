/*
 * lns.c -- large neighbourhood search after the branch and bound of one sub-problem
 * (paper 4.3-4.4: the same integer problem of Eq. 3 and the same budgets, time_init to a
 * first solution and time_improve after it).
 *
 * Why: on sub-problems of some hundreds of unknowns, depth-first branch and bound (cp.c)
 * finds a first solution in milliseconds but then spends the improvement budget deep in
 * one corner of the tree, and stays far from the optimum. Re-optimising small parts of
 * the problem at a time, everything else held at the incumbent, moves the whole
 * assignment: each small problem is solved (often proved) by the same branch and bound.
 *
 * Scheme: the branch and bound gets LNS_BB_SHARE of the improvement budget (time, and
 * nodes when max_nodes is set). Then, until the budget is spent: a neighbourhood of K
 * free variables grown breadth first in the variable-polygon graph from a centre
 * (centres: free variables by decreasing cost in the incumbent, then index, skipping those
 * already inside a neighbourhood of the current cycle); the reduced problem holds those K
 * variables and every polygon touching them, the other variables of those polygons fixed
 * to the incumbent; it is solved with the incumbent restricted to it, so only strictly
 * better solutions come back, under a node budget. A cycle of centres without improvement
 * doubles K; once K would cover every free variable, the rest of the budget goes to
 * the branch and bound on the whole problem from the improved incumbent (which cuts much
 * more of the tree than the first one could), and if that search completes the result
 * is proved optimal.
 *
 * Determinism: the order of centres and neighbourhoods and the node budgets of the
 * small problems do not depend on time; only the overall stop does (time_improve, the
 * paper's budget). With max_nodes set and time_improve < 0 the result is reproducible.
 * Proved means proved: an LNS result is reported proved only when the branch and bound
 * completed on the whole problem.
 */
#include "hbl_internal.h"

#include <math.h>
#include <stdint.h>

/* Share of the improvement budget left to the plain branch and bound. */
#define LNS_BB_SHARE (1.0 / 3.0)
/* Defaults of hbli_lns_params: first neighbourhood size (free variables), node budget of
 * one small problem. */
#define LNS_K0 24
/* Problems this small are left to the branch and bound alone: a neighbourhood would be
 * the whole problem. */
#define LNS_MIN_FREE LNS_K0
#define LNS_NODES 2000
/* Work cap of the exact method on one neighbourhood (some tens of ms): it reads no clock,
 * so this bounds how far a neighbourhood can overrun the budget. */
#define LNS_EXACT_WORK ((int64_t)1 << 27)
/* Under a node budget (max_nodes) the LNS counts what it does in estimated microseconds of
 * this machine (node_us, exact_us) and charges LNS_NODE_US per node of the budget: the
 * searches of the neighbourhoods and of the whole problem differ a hundredfold in the
 * cost of a node, and a neighbourhood solved exactly costs no node at all. Charging raw
 * nodes (and a neighbourhood its unknowns) stopped the LNS of the widest sub-problems
 * (2637 unknowns on mambo_S5) after 1.2 to 1.9 s and half the neighbourhoods that 3 s of
 * wall budget allow, 12 to 40 % above that run's cost. Measured on the 9 sub-problems of
 * the corpus that end unproved (mambo_S5, M5, M7, three of M9, own_lblock_tri, two of
 * gmshbench_laufrad), one at a time on an idle machine: a node of the first branch and
 * bound costs 8 to 38 us, growing with the unknowns; an exact neighbourhood 80 us at 24
 * free unknowns, 1 ms at 81, 16 to 29 ms at 406, more with a large planned work. With
 * these estimates and the default 150000 nodes all 9 reach the cost of the 3 s wall
 * budget exactly, in 2.4 to 3.5 s. */
#define LNS_NODE_US 20.0
typedef struct lns {
    const hbl_problem *P;
    hbli_lns_params prm;
    hbl_cp_options o;  /* options of the small problems */
    int32_t nf;        /* free variables (lo < hi) */
    int32_t *free_var; /* [nf] */
    int64_t *vp_off;   /* variable -> polygons, [n_vars+1] */
    int32_t *vp_poly;
    int8_t *x;         /* incumbent [n_vars] */
    double cost;
    /* per neighbourhood scratch */
    uint8_t *in_nb;    /* [n_vars] selected free variable */
    uint8_t *seen;     /* [n_vars] BFS mark */
    uint8_t *poly_in;  /* [n_polys] polygon of the reduced problem */
    uint8_t *covered;  /* [n_vars] inside a neighbourhood of this cycle */
    int32_t *queue;    /* [n_vars] */
    int32_t *map;      /* [n_vars] index in the reduced problem, -1 if absent */
    int32_t *order;    /* [nf] centres */
    double *key;       /* [n_vars] centre order key */
    hbl_problem sub;   /* reduced problem, arrays sized for the whole problem */
    int8_t *sub_inc;   /* [n_vars] */
} lns;

static double var_cost(const hbl_problem *P, int32_t v, int a)
{
    double dx = (double)a - P->ideal[v];
    return P->weight ? P->weight[v] * (dx * dx) : dx * dx;
}

/* Cost in index order, as cp.c sums it, so that costs compare exactly. */
static double full_cost(const hbl_problem *P, const int8_t *x)
{
    double c = 0;
    for (int32_t v = 0; v < P->n_vars; v++) c += var_cost(P, v, x[v]);
    return c;
}

static void lns_free(lns *L)
{
    free(L->free_var);
    free(L->vp_off);
    free(L->vp_poly);
    free(L->x);
    free(L->in_nb);
    free(L->seen);
    free(L->poly_in);
    free(L->covered);
    free(L->queue);
    free(L->map);
    free(L->order);
    free(L->key);
    hbl_problem_free(&L->sub);
    free(L->sub_inc);
}

static int lns_init(lns *L, const hbl_problem *P, const int8_t *x)
{
    memset(L, 0, sizeof *L);
    L->P = P;
    size_t nv = (size_t)P->n_vars + 1, np = (size_t)P->n_polys + 1;
    int64_t nslots = P->poly_off[P->n_polys];
    L->free_var = hbli_malloc(nv, sizeof *L->free_var);
    L->vp_off = hbli_calloc(nv + 1, sizeof *L->vp_off);
    L->vp_poly = hbli_malloc((size_t)nslots + 1, sizeof *L->vp_poly);
    L->x = hbli_malloc(nv, 1);
    L->in_nb = hbli_calloc(nv, 1);
    L->seen = hbli_calloc(nv, 1);
    L->poly_in = hbli_calloc(np, 1);
    L->covered = hbli_calloc(nv, 1);
    L->queue = hbli_malloc(nv, sizeof *L->queue);
    L->map = hbli_malloc(nv, sizeof *L->map);
    L->order = hbli_malloc(nv, sizeof *L->order);
    L->key = hbli_malloc(nv, sizeof *L->key);
    L->sub.lo = hbli_malloc(nv, 1);
    L->sub.hi = hbli_malloc(nv, 1);
    L->sub.ideal = hbli_malloc(nv, sizeof *L->sub.ideal);
    L->sub.priority = hbli_malloc(nv, sizeof *L->sub.priority);
    L->sub.weight = P->weight ? hbli_malloc(nv, sizeof *L->sub.weight) : NULL;
    L->sub.poly_off = hbli_malloc(np, sizeof *L->sub.poly_off);
    L->sub.poly_var = hbli_malloc((size_t)nslots + 1, sizeof *L->sub.poly_var);
    L->sub_inc = hbli_malloc(nv, 1);
    if (!L->free_var || !L->vp_off || !L->vp_poly || !L->x || !L->in_nb || !L->seen ||
        !L->poly_in || !L->covered || !L->queue || !L->map || !L->order || !L->key ||
        !L->sub.lo || !L->sub.hi || !L->sub.ideal || !L->sub.priority ||
        (P->weight && !L->sub.weight) || !L->sub.poly_off || !L->sub.poly_var || !L->sub_inc)
        return -1;
    for (int32_t v = 0; v < P->n_vars; v++) {
        if (P->lo[v] < P->hi[v]) L->free_var[L->nf++] = v;
        L->map[v] = -1;
    }
    for (int64_t j = 0; j < nslots; j++) L->vp_off[P->poly_var[j] + 1]++;
    for (int32_t v = 0; v < P->n_vars; v++) L->vp_off[v + 1] += L->vp_off[v];
    int64_t *fill = hbli_malloc(nv, sizeof *fill);
    if (!fill) return -1;
    memcpy(fill, L->vp_off, (size_t)P->n_vars * sizeof *fill);
    for (int32_t p = 0; p < P->n_polys; p++)
        for (int64_t j = P->poly_off[p]; j < P->poly_off[p + 1]; j++) {
            int32_t v = P->poly_var[j];
            /* a polygon naming a variable twice is listed once for it */
            if (fill[v] > L->vp_off[v] && L->vp_poly[fill[v] - 1] == p) continue;
            L->vp_poly[fill[v]++] = p;
        }
    /* close the gaps left by repeated variables: the end of v's list is fill[v] */
    int64_t w = 0;
    for (int32_t v = 0; v < P->n_vars; v++) {
        int64_t a = L->vp_off[v], b = fill[v];
        L->vp_off[v] = w;
        for (int64_t j = a; j < b; j++) L->vp_poly[w++] = L->vp_poly[j];
    }
    L->vp_off[P->n_vars] = w;
    free(fill);
    memcpy(L->x, x, (size_t)P->n_vars);
    L->cost = full_cost(P, x);
    return 0;
}

/* Centres: free variables by decreasing cost in the incumbent (where the cost is, there
 * is most to gain), ties by index. Insertion of a heap would do; nf is small enough for
 * a plain merge sort. */
static void sort_centres(lns *L)
{
    const hbl_problem *P = L->P;
    for (int32_t i = 0; i < L->nf; i++) {
        int32_t v = L->free_var[i];
        L->order[i] = v;
        L->key[v] = var_cost(P, v, L->x[v]);
    }
    /* bottom-up merge sort into queue[] and back: stable, deterministic */
    int32_t *a = L->order, *b = L->queue;
    for (int32_t width = 1; width < L->nf; width *= 2) {
        for (int32_t lo = 0; lo < L->nf; lo += 2 * width) {
            int32_t mid = lo + width < L->nf ? lo + width : L->nf;
            int32_t hi = lo + 2 * width < L->nf ? lo + 2 * width : L->nf;
            int32_t i = lo, j = mid, k = lo;
            while (i < mid && j < hi) b[k++] = L->key[a[j]] > L->key[a[i]] ? a[j++] : a[i++];
            while (i < mid) b[k++] = a[i++];
            while (j < hi) b[k++] = a[j++];
        }
        int32_t *t = a;
        a = b;
        b = t;
    }
    if (a != L->order) memcpy(L->order, a, (size_t)L->nf * sizeof *a);
}

/* Breadth first from centre through polygons: the first k free variables reached go into
 * the neighbourhood (in_nb); returns how many. The first half of them count as covered
 * for this cycle, so that centres spread over the problem (all of them when the search
 * reached the whole connected part). */
static int32_t grow_neighbourhood(lns *L, int32_t centre, int32_t k)
{
    const hbl_problem *P = L->P;
    int32_t head = 0, tail = 0, got = 0;
    L->queue[tail++] = centre;
    L->seen[centre] = 1;
    while (head < tail && got < k) {
        int32_t v = L->queue[head++];
        if (P->lo[v] < P->hi[v]) {
            L->in_nb[v] = 1;
            if (got < (k + 1) / 2) L->covered[v] = 1;
            got++;
        }
        for (int64_t j = L->vp_off[v]; j < L->vp_off[v + 1]; j++) {
            int32_t p = L->vp_poly[j];
            for (int64_t q = P->poly_off[p]; q < P->poly_off[p + 1]; q++) {
                int32_t u = P->poly_var[q];
                if (!L->seen[u]) {
                    L->seen[u] = 1;
                    L->queue[tail++] = u;
                }
            }
        }
    }
    for (int32_t i = 0; i < tail; i++) L->seen[L->queue[i]] = 0;
    if (got < k) /* the whole connected part: none of it needs to be a centre again */
        for (int32_t i = 0; i < tail; i++) L->covered[L->queue[i]] = 1;
    return got;
}

/* The reduced problem: every polygon with a neighbourhood variable, its other variables
 * fixed to the incumbent. Polygons left out keep their incumbent values, so any solution
 * of the reduced problem put back into the incumbent is feasible. */
static void build_reduced(lns *L)
{
    const hbl_problem *P = L->P;
    hbl_problem *R = &L->sub;
    int32_t nr = 0, npr = 0;
    for (int32_t v = 0; v < P->n_vars; v++) {
        if (!L->in_nb[v]) continue;
        L->map[v] = 0; /* also when it is in no polygon: its cost alone decides it */
        for (int64_t j = L->vp_off[v]; j < L->vp_off[v + 1]; j++) L->poly_in[L->vp_poly[j]] = 1;
    }
    /* variables numbered in index order */
    for (int32_t p = 0; p < P->n_polys; p++) {
        if (!L->poly_in[p]) continue;
        for (int64_t q = P->poly_off[p]; q < P->poly_off[p + 1]; q++) L->map[P->poly_var[q]] = 0;
    }
    for (int32_t v = 0; v < P->n_vars; v++) {
        if (L->map[v] < 0) continue;
        L->map[v] = nr;
        R->lo[nr] = L->in_nb[v] ? P->lo[v] : L->x[v];
        R->hi[nr] = L->in_nb[v] ? P->hi[v] : L->x[v];
        R->ideal[nr] = P->ideal[v];
        R->priority[nr] = P->priority[v];
        if (R->weight) R->weight[nr] = P->weight[v];
        L->sub_inc[nr] = L->x[v];
        nr++;
    }
    int64_t w = 0;
    R->poly_off[0] = 0;
    for (int32_t p = 0; p < P->n_polys; p++) {
        if (!L->poly_in[p]) continue;
        for (int64_t q = P->poly_off[p]; q < P->poly_off[p + 1]; q++)
            R->poly_var[w++] = L->map[P->poly_var[q]];
        R->poly_off[++npr] = w;
        L->poly_in[p] = 0;
    }
    R->n_vars = nr;
    R->n_polys = npr;
}

/* Put the reduced solution back; keep it if the whole cost went down. 1 kept, 0 not. */
static int accept(lns *L, const int8_t *vals)
{
    const hbl_problem *P = L->P;
    int8_t *old = L->sub_inc; /* the incumbent of the reduced problem, to restore */
    for (int32_t v = 0; v < P->n_vars; v++)
        if (L->map[v] >= 0) L->x[v] = vals[L->map[v]];
    double c = full_cost(P, L->x);
    if (c < L->cost) {
        L->cost = c;
        return 1;
    }
    for (int32_t v = 0; v < P->n_vars; v++)
        if (L->map[v] >= 0) L->x[v] = old[L->map[v]];
    return 0;
}

static void clear_neighbourhood(lns *L)
{
    for (int32_t v = 0; v < L->P->n_vars; v++) {
        L->in_nb[v] = 0;
        L->map[v] = -1;
    }
}

/* Budgets of the whole LNS phase. */
typedef struct lns_budget {
    double deadline;     /* hbli_now() time, HUGE_VAL: none */
    double left;         /* node budget left, in nodes (LNS_NODE_US each); < 0: none */
} lns_budget;

static int budget_spent(const lns_budget *b)
{
    return b->left == 0 || hbli_now() >= b->deadline;
}

static void charge(lns_budget *b, double us)
{
    if (b->left > 0) b->left = us / LNS_NODE_US >= b->left ? 0 : b->left - us / LNS_NODE_US;
}

/* Estimated cost of one search node over nfree free unknowns (its propagation and bound
 * visit every unknown of its component), and of a neighbourhood solved exactly (the
 * elimination order grows like the square of its unknowns, the tables with its planned
 * work); fitted on the unproved corpus sub-problems, see LNS_NODE_US. */
static double node_us(int32_t nfree) { return 6 + nfree / 50.0; }
static double exact_us(int32_t nfree, int64_t work)
{
    return 20 + 0.14 * (double)nfree * nfree + 0.0007 * (double)work;
}

static int32_t count_free(const hbl_problem *P)
{
    int32_t n = 0;
    if (P && P->lo && P->hi)
        for (int32_t v = 0; v < P->n_vars; v++) n += P->lo[v] < P->hi[v];
    return n;
}

/* Solve the current neighbourhood. Returns 1 improved, 0 not, -1 error; *proved: the
 * small search completed. */
static int solve_neighbourhood(lns *L, lns_budget *b, int64_t nodes, hbl_cp_result *tot,
                               hbli_lns_stats *st, int *proved, hbl_diag *d)
{
    build_reduced(L);
    hbl_cp_options co = L->o;
    co.incumbent = L->sub_inc;
    int32_t nfree = count_free(&L->sub);
    double per_node = node_us(nfree) / LNS_NODE_US;
    int64_t affordable = b->left > 0 ? (int64_t)(b->left / per_node) + 1 : 0;
    co.max_nodes = affordable > 0 && (nodes <= 0 || affordable < nodes) ? affordable : nodes;
    if (b->deadline != HUGE_VAL) {
        double left = b->deadline - hbli_now();
        if (left <= 0) return 0;
        co.time_init = co.time_improve = left;
    } else {
        co.time_init = co.time_improve = -1;
    }
    hbl_cp_result r;
    hbl_status s = HBL_OK;
    if (L->prm.exact) {
        /* exact when narrow enough: the neighbourhood's optimum for no nodes; kept only
         * if clearly below the incumbent (equal optima differ in the last bits) */
        hbl_exact_options eo;
        memset(&eo, 0, sizeof eo);
        eo.max_work = LNS_EXACT_WORK;
        hbl_exact_stats es;
        s = hbl_problem_solve_exact(&L->sub, &eo, &r, &es, d);
        if (s != HBL_OK) return -1;
        if (r.stopped != HBL_STOP_WIDTH) {
            st->neighbourhoods++;
            charge(b, exact_us(nfree, es.work));
            *proved = 1;
            int better = r.found && r.cost < full_cost(&L->sub, L->sub_inc) - 1e-9 &&
                         accept(L, r.values);
            hbl_cp_result_free(&r);
            if (better) st->improvements++;
            return better;
        }
        hbl_cp_result_free(&r);
    }
    s = hbl_problem_solve(&L->sub, &co, &r, d);
    if (s != HBL_OK) return -1;
    st->neighbourhoods++;
    tot->nodes += r.nodes;
    tot->fails += r.fails;
    tot->n_solutions += r.n_solutions;
    if (r.peak_bytes > tot->peak_bytes) tot->peak_bytes = r.peak_bytes;
    /* each small problem is charged its setup too, so that a node budget also bounds the
     * number of small problems and the time spent building them */
    charge(b, exact_us(nfree, 0) + (double)r.nodes * node_us(nfree));
    *proved = r.proved;
    int better = r.found && r.n_solutions > 0 && accept(L, r.values);
    hbl_cp_result_free(&r);
    if (better) st->improvements++;
    return better;
}

/* The whole problem, every free variable in the neighbourhood, with the rest of the
 * budget: the branch and bound again, now from the improved incumbent, which cuts far
 * more of the tree. Returns as solve_neighbourhood. */
static int solve_whole(lns *L, lns_budget *b, hbl_cp_result *tot, hbli_lns_stats *st,
                       double t0, int *proved, hbl_diag *d)
{
    for (int32_t i = 0; i < L->nf; i++) L->in_nb[L->free_var[i]] = 1;
    int rc = solve_neighbourhood(L, b, 0, tot, st, proved, d);
    clear_neighbourhood(L);
    if (rc == 1) tot->t_last = hbli_now() - t0;
    return rc;
}

/* The LNS loop from the incumbent in L. Returns 0, -1 error; *proved_out when the search
 * of the whole problem completed. A cycle of centres without improvement grows K by half;
 * once K would cover every free variable, the rest of the budget goes to the whole
 * problem. */
static int lns_loop(lns *L, lns_budget *b, hbl_cp_result *tot, hbli_lns_stats *st,
                    double t0, int *proved_out, hbl_diag *d)
{
    int32_t k = L->prm.k0;
    *proved_out = 0;
    while (!budget_spent(b)) {
        if (k >= L->nf) {
            st->k_final = L->nf;
            return solve_whole(L, b, tot, st, t0, proved_out, d) < 0 ? -1 : 0;
        }
        int improved = 0;
        sort_centres(L);
        memset(L->covered, 0, (size_t)L->P->n_vars);
        for (int32_t i = 0; i < L->nf && !budget_spent(b); i++) {
            int32_t c = L->order[i];
            if (L->covered[c]) continue;
            grow_neighbourhood(L, c, k);
            int proved = 0;
            int rc = solve_neighbourhood(L, b, L->prm.nodes, tot, st, &proved, d);
            clear_neighbourhood(L);
            if (rc < 0) return -1;
            if (rc == 1) {
                improved = 1;
                tot->t_last = hbli_now() - t0;
            }
        }
        st->k_final = k;
        if (!improved) k += k / 2;
    }
    return 0;
}

void hbli_lns_defaults(hbli_lns_params *prm)
{
    prm->bb_share = LNS_BB_SHARE;
    prm->k0 = LNS_K0;
    prm->nodes = LNS_NODES;
    prm->min_free = LNS_MIN_FREE;
    prm->exact = 0;
}

hbl_status hbli_lns_solve(const hbl_problem *P, const hbl_cp_options *opt,
                          const hbli_lns_params *params, hbl_cp_result *res, hbli_lns_stats *st,
                          hbl_diag *d)
{
    hbli_lns_params prm;
    hbli_lns_defaults(&prm);
    if (params) prm = *params;
    if (prm.k0 < 1) prm.k0 = 1;
    if (prm.nodes < 1) prm.nodes = 1;
    if (!(prm.bb_share > 0 && prm.bb_share <= 1) && !(prm.bb_share == 0 && opt && opt->incumbent))
        prm.bb_share = LNS_BB_SHARE;
    hbli_lns_stats dummy;
    if (!st) st = &dummy;
    memset(st, 0, sizeof *st);
    hbl_cp_options o;
    memset(&o, 0, sizeof o);
    if (opt) o = *opt;
    hbli_cp_budgets(&o);
    int32_t nfree = count_free(P);
    /* nothing to share: no budget to split, no objective, or too small to need it */
    if (o.all_solutions || (o.time_improve < 0 && o.max_nodes <= 0) || nfree <= prm.min_free) {
        hbl_status s = hbl_problem_solve(P, &o, res, d);
        if (s == HBL_OK) st->cost_bb = res->cost;
        return s;
    }
    hbl_cp_options bb = o;
    /* (a safety cap stays whole: a share of it would fire first under load) */
    if (o.time_improve > 0 && !o.caps) bb.time_improve = prm.bb_share * o.time_improve;
    double per_node = node_us(nfree) / LNS_NODE_US;
    if (o.max_nodes > 0) bb.max_nodes = (int64_t)(prm.bb_share * (double)o.max_nodes / per_node) + 1;
    if (prm.bb_share == 0) bb.max_nodes = 1; /* straight from the given incumbent */
    double start = hbli_now();
    hbl_status s = hbl_problem_solve(P, &bb, res, d);
    if (s != HBL_OK) return s;
    st->cost_bb = res->cost;
    if (!res->found || res->proved) return HBL_OK;
    double t0 = start + res->t_setup; /* the time origin of res */
    lns L;
    if (lns_init(&L, P, res->values)) {
        lns_free(&L);
        hbl_cp_result_free(res);
        return hbli_nomem(d, "neighbourhood search");
    }
    L.prm = prm;
    L.o = o;
    L.o.incumbent = NULL;
    L.o.max_fails = 0;
    lns_budget b;
    /* the paper's budget: time_improve from the first solution */
    b.deadline = o.time_improve < 0 ? HUGE_VAL : t0 + res->t_first + o.time_improve;
    b.left = o.max_nodes > 0 ? (double)o.max_nodes : -1;
    charge(&b, (double)res->nodes * node_us(nfree));
    int proved = 0;
    hbl_diag d2 = {0};
    int rc = lns_loop(&L, &b, res, st, t0, &proved, &d2);
    if (rc < 0) {
        lns_free(&L);
        hbl_cp_result_free(res);
        if (d2.status != HBL_OK) return hbli_fail(d, d2.status, d2.kind, 0, 0, "%s", d2.message);
        return hbli_nomem(d, "neighbourhood search");
    }
    memcpy(res->values, L.x, (size_t)P->n_vars);
    res->cost = L.cost;
    res->proved = proved;
    /* the first search's root bound stays valid; a completed search closes the gap */
    if (proved || res->bound > res->cost) res->bound = res->cost;
    res->stopped = proved ? HBL_STOP_NONE
                   : b.left == 0 ? HBL_STOP_NODES
                                       : HBL_STOP_TIME_IMPROVE;
    res->t_total = hbli_now() - t0;
    lns_free(&L);
    return HBL_OK;
}
