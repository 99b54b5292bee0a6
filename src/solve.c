/*
 * solve.c -- the global integer problem of Eq. 3 by decomposition (paper 4.2, 4.4):
 * starting guess n* (with the user's fixed valences and groups), seeds, sub-domains of
 * radius d_t around them, one branch-and-bound solve per sub-domain (cp.c); a sub-domain
 * without a solution grows its seeds' radius and is rebuilt (merging with neighbours as
 * it touches them), the last resort being the whole surface component with the all-2
 * extrusion as incumbent. The result is checked vertex by vertex before it is returned.
 *
 * User constraints (4.2) can make the problem infeasible (Fig. 5.a: a pyramid apex whose
 * four ridges are all fixed to 1). Before any search, infeasibility is looked for where it
 * can be pinned on one vertex: a vertex whose star edges are all fixed (directly, or as
 * members of a group with a fixed value) to a sequence without disk triangulation; else
 * the root propagation of the whole problem (every edge free in its domain except the
 * user's values) emptying a vertex's choices. What only the search can prove is reported
 * for the surface component; a search stopped by its budget is a budget failure, never
 * "infeasible".
 *
 * The sub-problems of a round run through hbl_valence_options.parallel (threads, or the
 * host's runner): they are vertex-disjoint and each search reads only its own problem, so
 * the values are the same for any thread count; hooks and log lines stay in domain order.
 */
#include "hbl_internal.h"

#include <math.h>
#include <stdint.h>

double hbl_valence_energy(int32_t ne, const double *x, const int8_t *n)
{
    double E = 0;
    for (int32_t e = 0; e < ne; e++) {
        double xs = lround(x[e]) == 2 ? 2.0 : x[e];
        double dx = (double)n[e] - xs;
        E += dx * dx;
    }
    return E;
}

void hbl_valences_free(hbl_valences *v)
{
    if (!v) return;
    free(v->n);
    free(v->n0);
    free(v->dist);
    free(v->seeds);
    free(v->sub);
    memset(v, 0, sizeof *v);
}

/* A sub-domain solved in an earlier round, kept while its edge set stays the same. */
typedef struct solved_dom {
    int32_t first, count;
    uint64_t hash;
    hbl_subproblem_stats st;
} solved_dom;

typedef struct gctx {
    const hbl_surface *s;
    const hbl_ideal *id;
    hbl_valence_options o;
    hbl_diag *d;
    int8_t *n0, *n, *fixed, *gval;
    int8_t *gfix;             /* per group: the fixed value of one of its edges, or 0 */
    int32_t *group, *dist, *seeds, *radius, *e_comp, *comp_edges, *comp_off, *seed_of_v;
    int32_t *surf_comp_edges; /* edges per surface component */
    int32_t ns;
    solved_dom *done;
    int64_t n_done, cap_done;
    int32_t n_solved;
    int32_t n_time_stops; /* solves a wall clock stopped (a time budget or a safety cap) */
    int user_constraints;
} gctx;

static uint64_t edges_hash(const int32_t *e, int32_t n)
{
    uint64_t h = 1469598103934665603u;
    for (int32_t i = 0; i < n; i++) h = (h ^ (uint64_t)(uint32_t)e[i]) * 1099511628211u;
    return h;
}

static const solved_dom *find_done(const gctx *g, const int32_t *e, int32_t n, uint64_t h)
{
    for (int64_t i = 0; i < g->n_done; i++)
        if (g->done[i].first == e[0] && g->done[i].count == n && g->done[i].hash == h)
            return &g->done[i];
    return NULL;
}

/* User constraints -> per-edge fixed values and groups, and the starting guess n0. */
static hbl_status apply_user_constraints(gctx *g)
{
    const hbl_surface *s = g->s;
    const hbl_valence_options *o = &g->o;
    for (int32_t e = 0; e < s->ne; e++) {
        g->n0[e] = g->id->nstar[e];
        g->group[e] = -1;
    }
    for (int64_t i = 0; i < o->n_fixed; i++) {
        int32_t e = o->fixed_edge[i];
        int8_t v = o->fixed_value[i];
        if (e < 0 || e >= s->ne || v < 1 || v > HBL_CP_MAX_VALUE)
            return hbli_fail(g->d, HBL_ERR_USAGE, "bad-constraint", 0, i + 1,
                             "fixed valence %lld: edge %d value %d (edges 0..%d, values 1..%d)",
                             (long long)i + 1, e, v, s->ne - 1, HBL_CP_MAX_VALUE);
        if (g->fixed[e] && g->fixed[e] != v)
            return hbli_fail(g->d, HBL_ERR_INFEASIBLE, "conflicting-constraints", 0, e + 1,
                             "edge %d (%d-%d) is fixed both to %d and to %d", e,
                             s->e_vtx[2 * e] + 1, s->e_vtx[2 * e + 1] + 1, g->fixed[e], v);
        g->fixed[e] = v;
        g->n0[e] = v;
    }
    for (int32_t k = 0; k < o->n_groups; k++) {
        double sum = 0;
        int8_t fv = 0;
        for (int64_t j = o->group_off[k]; j < o->group_off[k + 1]; j++) {
            int32_t e = o->group_edge[j];
            if (e < 0 || e >= s->ne)
                return hbli_fail(g->d, HBL_ERR_USAGE, "bad-constraint", 0, k + 1,
                                 "group %d names edge %d (edges 0..%d)", k + 1, e, s->ne - 1);
            if (g->group[e] >= 0 && g->group[e] != k)
                return hbli_fail(g->d, HBL_ERR_USAGE, "bad-constraint", 0, k + 1,
                                 "edge %d is in groups %d and %d: merge them", e,
                                 g->group[e] + 1, k + 1);
            g->group[e] = k;
            sum += g->id->x[e];
            if (g->fixed[e]) {
                if (fv && fv != g->fixed[e])
                    return hbli_fail(g->d, HBL_ERR_INFEASIBLE, "conflicting-constraints", 0, e + 1,
                                     "group %d has edges fixed to %d and to %d", k + 1, fv,
                                     g->fixed[e]);
                fv = g->fixed[e];
            }
        }
        g->gfix[k] = fv;
        int64_t cnt = o->group_off[k + 1] - o->group_off[k];
        if (!cnt) continue;
        long r = lround(sum / (double)cnt);
        int8_t v = fv ? fv : (int8_t)(r < 1 ? 1 : r > HBL_CP_MAX_VALUE ? HBL_CP_MAX_VALUE : r);
        for (int64_t j = o->group_off[k]; j < o->group_off[k + 1]; j++) g->n0[o->group_edge[j]] = v;
    }
    return HBL_OK;
}

/* The value the user constraints force on edge e (directly or through its group), 0 if
 * none. */
static int8_t forced_value(const gctx *g, int32_t e)
{
    if (g->fixed[e]) return g->fixed[e];
    return g->group[e] >= 0 ? g->gfix[g->group[e]] : 0;
}

/* "(1,1,{1,2},1)": v's star in star order, forced values as numbers, free edges as the
 * values their domain allows. */
static void format_star(const gctx *g, int32_t v, char *buf, size_t size)
{
    const hbl_surface *s = g->s;
    size_t at = 0;
    int k = snprintf(buf, size, "(");
    at = k > 0 ? (size_t)k : 0;
    for (int64_t j = s->star_off[v]; j < s->star_off[v + 1] && at + 16 < size; j++) {
        int32_t e = s->star_edge[j];
        int8_t f = forced_value(g, e);
        const char *sep = j > s->star_off[v] ? "," : "";
        if (f) k = snprintf(buf + at, size - at, "%s%d", sep, f);
        else {
            k = snprintf(buf + at, size - at, "%s{", sep);
            for (int a = g->id->lo[e]; a <= g->id->hi[e] && k > 0; a++)
                k += snprintf(buf + at + (size_t)k, size - at - (size_t)k, "%s%d",
                              a > g->id->lo[e] ? "," : "", a);
            if (k > 0) k += snprintf(buf + at + (size_t)k, size - at - (size_t)k, "}");
        }
        if (k < 0) break;
        at += (size_t)k;
    }
    if (at + 1 < size) snprintf(buf + at, size - at, ")");
}

/* Infeasibility pinned on vertex v: fail naming it as in the input, with its position and
 * its star. */
static hbl_status blame_vertex(gctx *g, int32_t v, const char *why)
{
    const hbl_surface *s = g->s;
    char star[384];
    format_star(g, v, star, sizeof star);
    const double *x = s->xyz + 3 * (size_t)v;
    return hbli_fail(g->d, HBL_ERR_INFEASIBLE, "infeasible-constraints", 0,
                     (int64_t)s->v_input[v] + 1,
                     "vertex %d at (%.6g, %.6g, %.6g): edge valences %s around it (fixed "
                     "values as numbers, free edges as the values they allow): %s",
                     s->v_input[v] + 1, x[0], x[1], x[2], star, why);
}

/* A vertex all of whose star edges the user fixed, to a sequence with no disk
 * triangulation (e.g. 1,1,1,1 at a pyramid apex, paper Fig. 5.a). */
static hbl_status check_fully_fixed_vertices(gctx *g)
{
    const hbl_surface *s = g->s;
    for (int32_t v = 0; v < s->nv; v++) {
        int all = 1;
        for (int64_t j = s->star_off[v]; j < s->star_off[v + 1] && all; j++)
            all = forced_value(g, s->star_edge[j]) != 0;
        if (all && !hbli_vertex_realizable(s, g->n0, v))
            return blame_vertex(g, v,
                                "the user constraints fix all of them, to a sequence with no "
                                "disk triangulation");
    }
    return HBL_OK;
}

/* Root propagation of the whole problem under the user's constraints: a wipe-out proves
 * infeasibility and names a polygon, i.e. a vertex. */
static hbl_status check_root_propagation(gctx *g)
{
    const hbl_surface *s = g->s;
    int32_t *all = hbli_malloc((size_t)s->ne + 1, sizeof *all);
    if (!all) return hbli_nomem(g->d, "constraint check");
    for (int32_t e = 0; e < s->ne; e++) all[e] = e;
    hbli_subproblem sp;
    int rc = hbli_build_subproblem(s, g->id, g->n0, all, s->ne, g->group, g->fixed, g->dist, &sp);
    free(all);
    if (rc) return hbli_nomem(g->d, "constraint check");
    int32_t poly = -1;
    rc = hbli_problem_root_conflict(&sp.p, &poly);
    hbl_status st = HBL_OK;
    if (rc < 0) st = hbli_nomem(g->d, "constraint check");
    else if (rc > 0) {
        /* with every edge in the domain, every vertex has a polygon, in vertex order */
        if (poly < 0 || poly >= s->nv)
            st = hbli_fail(g->d, HBL_ERR_INTERNAL, "constraint-check", 0, 0,
                           "root propagation blamed polygon %d of %d vertices", poly, s->nv);
        else if (rc == 1)
            st = blame_vertex(g, poly,
                              "no choice of the free ones gives a disk triangulation");
        else
            st = blame_vertex(g, poly,
                              "propagating the user constraints over the whole surface leaves "
                              "no valid choice here (the conflict runs through the constraints "
                              "of its neighbourhood)");
    }
    hbli_subproblem_free(&sp);
    return st;
}

/* Seeds also include the vertices of user-constrained edges whose value differs from n*:
 * their neighbourhood has to adapt even if the new sequence happens to be realizable. */
static int32_t collect_seeds(gctx *g)
{
    const hbl_surface *s = g->s;
    unsigned char *is = hbli_calloc((size_t)s->nv + 1, 1);
    if (!is) return -1;
    for (int32_t v = 0; v < s->nv; v++)
        if (!hbli_vertex_realizable(s, g->n0, v)) is[v] = 1;
    for (int32_t e = 0; e < s->ne; e++)
        if ((g->fixed[e] || g->group[e] >= 0) && g->n0[e] != g->id->nstar[e])
            is[s->e_vtx[2 * e]] = is[s->e_vtx[2 * e + 1]] = 1;
    int32_t k = 0;
    for (int32_t v = 0; v < s->nv; v++)
        if (is[v]) g->seeds[k++] = v;
    free(is);
    return k;
}

static int grow_done(gctx *g)
{
    return hbli_grow((void **)&g->done, &g->cap_done, g->n_done + 1, sizeof *g->done);
}

/* Node budget of the first, short branch and bound (below). */
#define QUICK_BB_NODES 1000

/*
 * One sub-problem: a short branch and bound first (QUICK_BB_NODES nodes and no time
 * limit: a node budget, not a clock, so the outcome is reproducible), which proves the easy ones in a
 * millisecond with the values the branch and bound always gave them; then the exact
 * method (exact.c), a proof whenever the problem is narrow enough; the full search
 * (branch and bound and LNS, under the time budgets) only for the wide ones. *exact: the
 * exact method gave the result.
 */
static hbl_status solve_problem(gctx *g, const hbl_problem *P, const hbl_cp_options *co,
                                hbl_cp_result *r, hbli_lns_stats *ls, int *exact, hbl_diag *d)
{
    *exact = 0;
    if (!g->o.no_exact) {
        hbl_cp_options quick = *co;
        if (quick.max_nodes <= 0 || quick.max_nodes > QUICK_BB_NODES) quick.max_nodes = QUICK_BB_NODES;
        /* nodes only: a clock here would make the outcome (and the layer) depend on the
         * machine's load */
        quick.time_init = quick.time_improve = -1;
        hbl_status st = hbl_problem_solve(P, &quick, r, d);
        if (st != HBL_OK || r->proved) return st;
        hbl_cp_result_free(r);
        st = hbl_problem_solve_exact(P, NULL, r, NULL, d);
        if (st != HBL_OK) return st;
        if (r->stopped != HBL_STOP_WIDTH) {
            *exact = 1;
            return HBL_OK;
        }
        hbl_cp_result_free(r);
    }
    hbli_lns_params lp;
    hbli_lns_defaults(&lp);
    lp.exact = !g->o.no_exact;
    return g->o.no_lns ? hbl_problem_solve(P, co, r, d) : hbli_lns_solve(P, co, &lp, r, ls, d);
}

/* One sub-domain's solve, in three steps: prepare (serial: build the sub-problem, call
 * the user's hook), run (any thread: the search reads only the job and the options) and
 * finish (serial, in domain order: values into g->n, figures, log lines). Domains are
 * vertex-disjoint (decompose.c), so a sub-problem reads no edge another one of the same
 * round writes: the sub-problems of a round run in parallel with the same result as one
 * after the other. */
typedef struct domain_job {
    int32_t comp, radius, attempt, whole, ne_dom;
    const int32_t *edges;
    uint64_t hash;
    hbli_subproblem sp;
    int8_t *two;          /* the all-2 incumbent of a whole component, or NULL */
    hbl_cp_options co;
    hbl_cp_result r;
    hbli_lns_stats ls;
    int exact;
    hbl_status st;
    hbl_diag d;
} domain_job;

static int prepare_domain(gctx *g, domain_job *j)
{
    if (hbli_build_subproblem(g->s, g->id, g->n, j->edges, j->ne_dom,
                              g->user_constraints ? g->group : NULL,
                              g->user_constraints ? g->fixed : NULL, g->dist, &j->sp))
        return -1;
    if (g->o.on_subproblem)
        g->o.on_subproblem(g->o.user, j->comp, j->attempt, j->radius, &j->sp.p, j->sp.var_edge);
    j->co = g->o.cp;
    j->co.all_solutions = 0;
    j->co.incumbent = NULL;
    if (j->whole) {
        j->two = hbli_malloc((size_t)j->sp.p.n_vars + 1, 1);
        if (!j->two) {
            hbli_subproblem_free(&j->sp);
            return -1;
        }
        for (int32_t v = 0; v < j->sp.p.n_vars; v++)
            j->two[v] = (int8_t)(j->sp.p.lo[v] == j->sp.p.hi[v] ? j->sp.p.lo[v] : 2);
        j->co.incumbent = j->two;
    }
    return 0;
}

typedef struct round_jobs {
    gctx *g;
    domain_job *job;
} round_jobs;

static void run_domain(void *user, int64_t k)
{
    round_jobs *R = user;
    domain_job *j = R->job + k;
    j->st = solve_problem(R->g, &j->sp.p, &j->co, &j->r, &j->ls, &j->exact, &j->d);
}

/* 1 solved (values written to g->n), 0 not solved, <0 error. Frees the job's data. */
static int finish_domain(gctx *g, domain_job *j, hbl_subproblem_stats *st)
{
    hbl_cp_result *r = &j->r;
    free(j->two);
    j->two = NULL;
    g->n_solved++;
    if (j->st != HBL_OK) {
        hbli_fail(g->d, j->st, j->d.kind, 0, 0, "%s", j->d.message);
        hbli_subproblem_free(&j->sp);
        return -2;
    }
    const hbli_subproblem *sp = &j->sp;
    memset(st, 0, sizeof *st);
    st->n_unknowns = sp->n_unknowns;
    st->n_vars = sp->p.n_vars;
    st->n_polys = sp->p.n_polys;
    st->radius = j->radius;
    st->attempts = j->attempt;
    st->whole_component = j->whole;
    st->found = r->found;
    st->proved = r->proved;
    st->stopped = r->stopped;
    g->n_time_stops += r->stopped == HBL_STOP_TIME_INIT || r->stopped == HBL_STOP_TIME_IMPROVE;
    st->cost = r->cost;
    st->t_first = r->t_first;
    st->t_last = r->t_last;
    st->t_total = r->t_total;
    st->nodes = r->nodes;
    st->fails = r->fails;
    st->cost_bb = g->o.no_lns || j->exact ? r->cost : j->ls.cost_bb;
    st->exact = j->exact;
    st->bound = r->bound;
    st->lns_neighbourhoods = j->ls.neighbourhoods;
    st->lns_improvements = j->ls.improvements;
    hbli_info(g->d, 2, "sub-problem %d: %d unknowns, %d polygons, radius %d%s: %s%s%s, %.1f ms, %lld nodes",
              j->comp, sp->n_unknowns, sp->p.n_polys, j->radius, j->whole ? " (whole component)" : "",
              r->found ? "found" : "not found", r->proved ? " proved" : "",
              j->exact ? " (exact)" : "", r->t_total * 1e3, (long long)r->nodes);
    if (r->found) {
        /* every edge of the sub-domain is a variable or in a group that has one */
        for (int32_t v = 0; v < sp->p.n_vars; v++) {
            int32_t e = sp->var_edge[v];
            if (g->e_comp[e] == j->comp) g->n[e] = r->values[v];
            if (g->user_constraints && g->group[e] >= 0) g->gval[g->group[e]] = r->values[v];
        }
        if (g->user_constraints)
            for (int32_t i = 0; i < j->ne_dom; i++)
                if (g->group[j->edges[i]] >= 0) g->n[j->edges[i]] = g->gval[g->group[j->edges[i]]];
    }
    hbl_cp_result_free(r);
    hbli_subproblem_free(&j->sp);
    return st->found ? 1 : 0;
}

static hbl_status check_result(gctx *g)
{
    const hbl_surface *s = g->s;
    for (int32_t v = 0; v < s->nv; v++)
        if (!hbli_vertex_realizable(s, g->n, v))
            return hbli_fail(g->d, HBL_ERR_INTERNAL, "unrealizable-vertex", 0, v + 1,
                             "vertex %d: final valences have no disk triangulation", v + 1);
    for (int32_t e = 0; e < s->ne; e++) {
        if (g->fixed[e] && g->n[e] != g->fixed[e])
            return hbli_fail(g->d, HBL_ERR_INTERNAL, "constraint-lost", 0, e + 1,
                             "edge %d: fixed to %d, got %d", e, g->fixed[e], g->n[e]);
        if (g->n[e] < 1 || g->n[e] > HBL_CP_MAX_VALUE)
            return hbli_fail(g->d, HBL_ERR_INTERNAL, "bad-valence", 0, e + 1, "edge %d: %d", e, g->n[e]);
    }
    return HBL_OK;
}

/* The whole component had no solution: infeasible if the search proved it, a budget
 * failure if its budget stopped it first (without user constraints, all-2 is always a
 * solution: a bug). */
static void report_whole_failure(gctx *g, const int32_t *E, int32_t n,
                                 const hbl_subproblem_stats *st)
{
    const hbl_surface *s = g->s;
    int32_t v = s->e_vtx[2 * E[0]];
    const double *x = s->xyz + 3 * (size_t)v;
    if (!g->user_constraints)
        hbli_fail(g->d, HBL_ERR_INTERNAL, "no-solution", 0, E[0] + 1,
                  "surface component of edge %d (%d edges): no solution although all-2 "
                  "always is one", E[0], n);
    else if (st->proved)
        hbli_fail(g->d, HBL_ERR_INFEASIBLE, "infeasible-constraints", 0, 0,
                  "surface component of vertex %d at (%.6g, %.6g, %.6g) (%d edges): the "
                  "search proved that the user's fixed valences / groups leave no solution; "
                  "no single vertex was found to blame (every vertex can be triangulated on "
                  "its own and root propagation finds no conflict)",
                  s->v_input[v] + 1, x[0], x[1], x[2], n);
    else
        hbli_fail(g->d, HBL_ERR_BUDGET, "solver-budget", 0, 0,
                  "surface component of vertex %d at (%.6g, %.6g, %.6g) (%d edges): the search "
                  "of the whole component stopped on its budget (%s, %lld nodes) before it "
                  "found a solution or proved there is none; the user's constraints may be "
                  "infeasible (raise the time / node budget to decide)",
                  s->v_input[v] + 1, x[0], x[1], x[2], n, hbl_stop_string(st->stopped),
                  (long long)st->nodes);
}

static uint8_t *locked_edges(const gctx *g)
{
    uint8_t *locked = hbli_calloc((size_t)g->s->ne + 1, 1);
    if (locked)
        for (int32_t e = 0; e < g->s->ne; e++) locked[e] = g->fixed[e] || g->group[e] >= 0;
    return locked;
}

/* The last step (choose.c): parts dearer than the extrusion go back to all 2; the edges the
 * user constrained stay as solved. */
static int32_t extrude_costly_parts(gctx *g)
{
    uint8_t *locked = NULL;
    if (g->user_constraints && !(locked = locked_edges(g))) return -1;
    int32_t r = hbli_extrude_costly_parts(g->s, g->id->x, locked, g->n);
    free(locked);
    return r;
}

/* One round over the current sub-domains. Returns the number that failed, <0 on error. */
static int run_round(gctx *g, int32_t nc, int final, hbl_valences *out)
{
    const hbl_surface *s = g->s;
    int32_t ne = s->ne;
    /* edges of each component, in edge order */
    for (int32_t c = 0; c <= nc; c++) g->comp_off[c] = 0;
    for (int32_t e = 0; e < ne; e++)
        if (g->e_comp[e] >= 0) g->comp_off[g->e_comp[e] + 1]++;
    for (int32_t c = 0; c < nc; c++) g->comp_off[c + 1] += g->comp_off[c];
    {
        int32_t *fill = hbli_calloc((size_t)nc + 1, sizeof *fill);
        if (!fill) return -1;
        for (int32_t e = 0; e < ne; e++)
            if (g->e_comp[e] >= 0) g->comp_edges[g->comp_off[g->e_comp[e]] + fill[g->e_comp[e]]++] = e;
        free(fill);
    }
    int failed = 0;
    if (final) {
        out->sub = hbli_calloc((size_t)nc + 1, sizeof *out->sub);
        if (!out->sub) return -1;
        out->n_sub = nc;
    }
    /* the domains not solved before (same edges), prepared in order */
    domain_job *job = hbli_calloc((size_t)nc + 1, sizeof *job);
    if (!job) return -1;
    int32_t nj = 0, rc = 0;
    for (int32_t c = 0; c < nc && rc == 0; c++) {
        const int32_t *E = g->comp_edges + g->comp_off[c];
        int32_t n = g->comp_off[c + 1] - g->comp_off[c];
        uint64_t h = edges_hash(E, n);
        const solved_dom *sd = find_done(g, E, n, h);
        if (sd) {
            if (final) out->sub[c] = sd->st;
            continue;
        }
        if (final) { /* cannot happen: the final round only has solved domains */
            rc = -3;
            break;
        }
        int32_t radius = 0, attempt = 0;
        for (int32_t i = 0; i < g->ns; i++) {
            int32_t v = g->seeds[i];
            int64_t k = s->star_off[v];
            if (g->e_comp[s->star_edge[k]] != c) continue;
            if (g->radius[i] > radius) radius = g->radius[i];
        }
        attempt = radius - (g->o.dt > 0 ? g->o.dt : 2);
        int whole = n == g->surf_comp_edges[s->v_comp[s->e_vtx[2 * E[0]]]];
        if (whole && g->user_constraints) {
            /* a decomposition that grew to the whole component is worth a word: its
             * search can take the whole budget */
            hbl_cp_options eff = g->o.cp;
            int by_nodes = hbli_cp_budgets(&eff);
            char budget[128];
            if (by_nodes)
                snprintf(budget, sizeof budget, "%lld nodes, a %.3g s safety cap to a first "
                         "solution", (long long)eff.max_nodes, eff.time_init);
            else if (eff.time_init < 0)
                snprintf(budget, sizeof budget, "no time limit%s", eff.max_nodes > 0 ? ", node limit" : "");
            else
                snprintf(budget, sizeof budget, "%.3g s to a first solution%s", eff.time_init,
                         eff.max_nodes > 0 ? ", node limit" : "");
            hbli_info(g->d, attempt > 0 ? 1 : 2,
                      "valences: sub-domains grown to a whole surface component (%d edges); "
                      "searching it under the user constraints (%s)", n, budget);
        }
        domain_job *j = job + nj;
        j->comp = c;
        j->radius = radius;
        j->attempt = attempt;
        j->whole = whole;
        j->edges = E;
        j->ne_dom = n;
        j->hash = h;
        if (prepare_domain(g, j)) rc = -1;
        else nj++;
    }
    if (rc == 0) {
        round_jobs R = {g, job};
        hbli_parallel_for(nj > 1 ? &g->o.parallel : NULL, nj, run_domain, &R);
    }
    /* in domain order: values, figures, the first error or whole-component failure */
    int32_t finished = 0;
    for (int32_t k = 0; k < nj && rc == 0; k++) {
        domain_job *j = job + k;
        hbl_subproblem_stats st;
        int r1 = finish_domain(g, j, &st);
        finished = k + 1;
        if (r1 < 0) {
            rc = r1;
            break;
        }
        if (r1 == 1) {
            if (grow_done(g)) {
                rc = -1;
                break;
            }
            solved_dom *nd = &g->done[g->n_done++];
            nd->first = j->edges[0];
            nd->count = j->ne_dom;
            nd->hash = j->hash;
            nd->st = st;
            continue;
        }
        failed++;
        if (j->whole) {
            report_whole_failure(g, j->edges, j->ne_dom, &st);
            rc = -2;
            break;
        }
        for (int32_t i = 0; i < g->ns; i++) {
            int32_t v = g->seeds[i];
            if (g->e_comp[s->star_edge[s->star_off[v]]] == j->comp) g->radius[i]++;
        }
    }
    /* what an error left unfinished */
    for (int32_t k = finished; k < nj; k++) {
        free(job[k].two);
        if (job[k].st == HBL_OK) hbl_cp_result_free(&job[k].r);
        hbli_subproblem_free(&job[k].sp);
    }
    free(job);
    return rc < 0 ? rc : failed;
}

static int32_t uf_root(int32_t *parent, int32_t x)
{
    while (parent[x] != x) {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    return x;
}

/*
 * A sub-domain that holds part of a group takes the whole group: a group's valence can
 * only change in a sub-problem that has all of it (decompose.c fixes a group cut by the
 * domain's border at its current value), and without this the domains around a long
 * feature curve would grow ring by ring until they reach its ends. Components are then
 * renumbered (by smallest edge, edges sharing a vertex together). Returns the new count,
 * -1 on allocation failure.
 */
static int32_t absorb_groups(gctx *g, int32_t nc)
{
    const hbl_surface *s = g->s;
    const hbl_valence_options *o = &g->o;
    int changed = 0;
    for (int32_t k = 0; k < o->n_groups; k++) {
        int any = 0;
        for (int64_t j = o->group_off[k]; j < o->group_off[k + 1] && !any; j++)
            any = g->e_comp[o->group_edge[j]] >= 0;
        if (!any) continue;
        for (int64_t j = o->group_off[k]; j < o->group_off[k + 1]; j++)
            if (g->e_comp[o->group_edge[j]] < 0) {
                g->e_comp[o->group_edge[j]] = 0; /* inside; renumbered below */
                changed = 1;
            }
    }
    if (!changed) return nc;
    int32_t *parent = hbli_malloc((size_t)s->nv + 1, sizeof *parent);
    int32_t *root_id = hbli_malloc((size_t)s->nv + 1, sizeof *root_id);
    if (!parent || !root_id) {
        free(parent);
        free(root_id);
        return -1;
    }
    for (int32_t v = 0; v < s->nv; v++) {
        parent[v] = v;
        root_id[v] = -1;
    }
    for (int32_t e = 0; e < s->ne; e++)
        if (g->e_comp[e] >= 0) {
            int32_t a = uf_root(parent, s->e_vtx[2 * e]), b = uf_root(parent, s->e_vtx[2 * e + 1]);
            if (a != b) parent[a < b ? b : a] = a < b ? a : b;
        }
    nc = 0;
    for (int32_t e = 0; e < s->ne; e++) {
        if (g->e_comp[e] < 0) continue;
        int32_t r = uf_root(parent, s->e_vtx[2 * e]);
        if (root_id[r] < 0) root_id[r] = nc++;
        g->e_comp[e] = root_id[r];
    }
    free(parent);
    free(root_id);
    return nc;
}

hbl_status hbl_valences_compute(const hbl_surface *s, const hbl_ideal *id,
                                const hbl_valence_options *opt, hbl_valences *out,
                                hbl_diag *d)
{
    if (!out) return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0, "hbl_valences_compute: no output");
    memset(out, 0, sizeof *out);
    if (!s || !id) return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0, "hbl_valences_compute: NULL input");
    double t0 = hbli_now();
    gctx g;
    memset(&g, 0, sizeof g);
    g.s = s;
    g.id = id;
    g.d = d;
    if (opt) g.o = *opt;
    if (g.o.dt <= 0) g.o.dt = 2;
    g.user_constraints = g.o.n_fixed > 0 || g.o.n_groups > 0;
    size_t ne = (size_t)s->ne + 1, nv = (size_t)s->nv + 1;
    g.n0 = hbli_calloc(ne, 1);
    g.n = hbli_calloc(ne, 1);
    g.fixed = hbli_calloc(ne, 1);
    g.group = hbli_calloc(ne, sizeof *g.group);
    g.dist = hbli_calloc(ne, sizeof *g.dist);
    g.seeds = hbli_calloc(nv, sizeof *g.seeds);
    g.radius = hbli_calloc(nv, sizeof *g.radius);
    g.e_comp = hbli_calloc(ne, sizeof *g.e_comp);
    g.comp_edges = hbli_calloc(ne, sizeof *g.comp_edges);
    g.comp_off = hbli_calloc(ne + 1, sizeof *g.comp_off);
    g.surf_comp_edges = hbli_calloc((size_t)s->n_comp + 1, sizeof *g.surf_comp_edges);
    g.gval = hbli_calloc((size_t)(g.o.n_groups > 0 ? g.o.n_groups : 0) + 1, 1);
    g.gfix = hbli_calloc((size_t)(g.o.n_groups > 0 ? g.o.n_groups : 0) + 1, 1);
    hbl_status st = HBL_OK;
    if (!g.n0 || !g.n || !g.fixed || !g.group || !g.dist || !g.seeds || !g.radius || !g.e_comp ||
        !g.comp_edges || !g.comp_off || !g.surf_comp_edges || !g.gval || !g.gfix) {
        st = hbli_nomem(d, "valences");
        goto out;
    }
    if ((st = apply_user_constraints(&g)) != HBL_OK) goto out;
    for (int32_t e = 0; e < s->ne; e++) g.surf_comp_edges[s->v_comp[s->e_vtx[2 * e]]]++;
    g.ns = collect_seeds(&g);
    if (g.ns < 0 || hbli_edge_distances(s, g.seeds, g.ns, g.dist)) {
        st = hbli_nomem(d, "seeds");
        goto out;
    }
    if (g.user_constraints &&
        ((st = check_fully_fixed_vertices(&g)) != HBL_OK || (st = check_root_propagation(&g)) != HBL_OK))
        goto out;
    for (int32_t i = 0; i < g.ns; i++) g.radius[i] = g.o.dt;
    memcpy(g.n, g.n0, (size_t)s->ne);
    for (;;) {
        int32_t nc = hbli_subdomains(s, g.seeds, g.ns, g.radius, g.e_comp);
        if (nc >= 0 && g.o.n_groups > 0) nc = absorb_groups(&g, nc);
        if (nc < 0) {
            st = hbli_nomem(d, "sub-domains");
            goto out;
        }
        /* n outside the domains must be n0 again (a grown domain may have left some) */
        for (int32_t e = 0; e < s->ne; e++)
            if (g.e_comp[e] < 0) g.n[e] = g.n0[e];
        int rc = run_round(&g, nc, 0, out);
        if (rc == -1) {
            st = hbli_nomem(d, "sub-problems");
            goto out;
        }
        if (rc < 0) {
            st = d && d->status != HBL_OK ? d->status : HBL_ERR_INTERNAL;
            goto out;
        }
        if (rc == 0) {
            if (run_round(&g, nc, 1, out) < 0) {
                st = hbli_fail(d, HBL_ERR_INTERNAL, "decomposition", 0, 0, "final round lost a domain");
                goto out;
            }
            break;
        }
    }
    out->energy_solver = hbl_valence_energy(s->ne, id->x, g.n);
    if ((out->n_extruded_parts = extrude_costly_parts(&g)) < 0) {
        st = hbli_nomem(d, "valences");
        goto out;
    }
    if ((st = check_result(&g)) != HBL_OK) goto out;
    out->ne = s->ne;
    out->n = g.n;
    out->n0 = g.n0;
    out->dist = g.dist;
    g.n = g.n0 = NULL;
    g.dist = NULL;
    out->n_seeds = g.ns;
    out->seeds = g.seeds;
    g.seeds = NULL;
    out->n_solved = g.n_solved;
    out->n_time_stops = g.n_time_stops;
    out->energy = hbl_valence_energy(s->ne, id->x, out->n);
    {
        int8_t *two = hbli_malloc(ne, 1);
        if (!two) {
            st = hbli_nomem(d, "energy");
            goto out;
        }
        memset(two, 2, ne);
        out->energy_all2 = hbl_valence_energy(s->ne, id->x, two);
        free(two);
    }
    out->t_total = hbli_now() - t0;
out:
    free(g.n0);
    free(g.n);
    free(g.fixed);
    free(g.group);
    free(g.dist);
    free(g.seeds);
    free(g.radius);
    free(g.e_comp);
    free(g.comp_edges);
    free(g.comp_off);
    free(g.surf_comp_edges);
    free(g.gval);
    free(g.gfix);
    free(g.done);
    if (st != HBL_OK) hbl_valences_free(out);
    return st;
}
