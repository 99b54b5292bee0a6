/*
 * pipeline.c -- the whole pipeline as one library call: surface validation, ideal
 * valences (paper 4.3), user constraints on feature curves (4.2), decomposition and
 * branch and bound (4.4), layer topology (3.4 Algorithm 1, 4.1), validation, placement
 * and untangling (4.5), quality (5.1), and the same geometry on the all-2 extrusion for
 * comparison. Fills the hbl_report (report.c prints it). The "drop-in" entry point
 * hbl_mesh_arrays takes an HPC code's arrays directly, no files.
 */
#include "hbl_internal.h"

#include <math.h>
#include <time.h>

/* Hexes below this SICN are counted as poor in the report. */
#define HBL_POOR_SICN 0.2

/* Processor time of the process in seconds (wall time on a shared machine says little). */
static double cpu_now(void)
{
    clock_t c = clock();
    return c == (clock_t)-1 ? NAN : (double)c / CLOCKS_PER_SEC;
}

/* The run's parallel-for for a stage, unless the stage's options name their own. */
static void inherit_parallel(hbl_parallel *stage, const hbl_parallel *run)
{
    if (!stage->run && stage->threads <= 1) *stage = *run;
}

static void report_init(hbl_report *r, const char *name)
{
    memset(r, 0, sizeof *r);
    snprintf(r->input, sizeof r->input, "%s", name ? name : "");
    r->t_read = r->t_surface = r->t_ideal = r->t_constraints = r->t_solve = r->t_layer =
        r->t_validate = r->t_geometry = r->t_extrusion = r->t_write = r->t_total = NAN;
    r->cpu_solve = r->cpu_geometry = r->cpu_extrusion = r->cpu_total = NAN;
    r->rss_read = r->rss_surface = r->rss_ideal = r->rss_solve = r->rss_layer = r->rss_validate =
        r->rss_geometry = r->rss_extrusion = r->rss_write = r->peak_rss = -1;
    r->energy = r->energy_extrusion = r->energy_reduction_pct = r->energy_before_choice = NAN;
    r->time_init = r->time_improve = NAN;
    r->quality.min_sicn = r->quality.mean_sicn = r->quality.min_sj = r->quality.mean_sj = NAN;
    r->extrusion_quality = r->quality;
    r->energy_solved = r->degrade_energy = r->time_geometry_budget = NAN;
    r->t_geometry_place = r->t_geometry_untangle = r->t_geometry_overlaps = r->t_degrade = NAN;
    r->t_polish = r->polish_min_sicn_before = NAN;
    r->full_thickness_fraction = r->wall_min_sicn = NAN;
    r->extrusion_poor_hexes = -1;
    r->reproducible = 1; /* until a wall clock decides something */
    r->layers = 1;
    r->growth = r->first_height_asked = r->first_height_asked_min = r->first_height_asked_median =
        r->first_height_asked_max = r->first_height_min = r->first_height_median =
            r->first_height_max = r->first_height_within_10pct = NAN;
    r->thickness_min = r->thickness_median = r->thickness_max = r->coverage = NAN;
    r->t_refine = r->t_refine_check = r->refine_hexes_per_s = r->energy_single_layer = NAN;
    r->t_single_layer_solve = NAN;
    r->single_quality.min_sicn = r->single_quality.mean_sicn = r->single_quality.min_sj =
        r->single_quality.mean_sj = NAN;
    r->single_poor_hexes = -1;
    r->refined_overlaps = -1;
    r->refined_inverted_split = -1;
}

static int cmp_i32(const void *pa, const void *pb)
{
    int32_t a = *(const int32_t *)pa, b = *(const int32_t *)pb;
    return (a > b) - (a < b);
}

/* ---- valences --------------------------------------------------------------------------- */

/* n = n0 = 2 everywhere: the inward extrusion, in the same form as a solver result. */
static hbl_status extrusion_valences(const hbl_surface *s, const hbl_ideal *id,
                                     hbl_valences *v, hbl_diag *d)
{
    memset(v, 0, sizeof *v);
    v->ne = s->ne;
    v->n = hbli_malloc((size_t)s->ne, 1);
    v->n0 = hbli_malloc((size_t)s->ne, 1);
    if (!v->n || !v->n0) return hbli_nomem(d, "extrusion valences");
    memset(v->n, 2, (size_t)s->ne);
    memset(v->n0, 2, (size_t)s->ne);
    v->energy = v->energy_all2 = v->energy_solver = hbl_valence_energy(s->ne, id->x, v->n);
    return HBL_OK;
}

/* Sub-problem figures of the report: counts, unknowns min/median/max, largest radius. */
static hbl_status report_subproblems(hbl_report *r, const hbl_valences *v, hbl_diag *d)
{
    r->seeds = v->n_seeds;
    r->n_sub = v->n_sub;
    r->n_solved = v->n_solved;
    if (v->n_sub == 0) return HBL_OK;
    r->sub = hbli_malloc((size_t)v->n_sub, sizeof *r->sub);
    int32_t *u = hbli_malloc((size_t)v->n_sub, sizeof(int32_t));
    if (!r->sub || !u) {
        free(u);
        return hbli_nomem(d, "report");
    }
    memcpy(r->sub, v->sub, (size_t)v->n_sub * sizeof *r->sub);
    for (int32_t i = 0; i < v->n_sub; i++) {
        u[i] = v->sub[i].n_unknowns;
        r->n_proved += v->sub[i].proved != 0;
        r->n_whole_component += v->sub[i].whole_component != 0;
        if (v->sub[i].radius > r->radius_max) r->radius_max = v->sub[i].radius;
    }
    qsort(u, (size_t)v->n_sub, sizeof(int32_t), cmp_i32);
    r->unknowns_min = u[0];
    r->unknowns_max = u[v->n_sub - 1];
    r->unknowns_median = u[(v->n_sub - 1) / 2];
    free(u);
    return HBL_OK;
}

/* Seeds, sub-problems and solve, with the user's curve rules turned into edge
 * constraints first. */
static hbl_status solve_valences(hbl_mesh_result *out, const hbl_mesh_options *o,
                                 hbl_valence_options *vop, hbl_constraints *cp, hbl_diag *d)
{
    hbl_report *r = &out->report;
    hbl_valence_options vo = o->valences;
    hbl_constraints c;
    memset(&c, 0, sizeof c);
    if (o->n_rules > 0 || o->same_valence_per_curve) {
        double t = hbli_now();
        hbl_status st = hbl_constraints_from_curves(&out->surface, o->n_rules, o->rules,
                                                    o->same_valence_per_curve, &c, d);
        if (st != HBL_OK) {
            hbl_constraints_free(&c);
            return st;
        }
        hbl_constraints_apply(&c, &vo);
        r->t_constraints = hbli_now() - t;
        r->fixed_edges = c.n_fixed;
        r->edge_groups = c.n_groups;
        hbli_info(d, 1, "constraints: %d curve rule%s, %lld fixed edges, %d edge groups (%.3f s)",
                  o->n_rules, o->n_rules == 1 ? "" : "s", (long long)c.n_fixed, c.n_groups,
                  r->t_constraints);
    } else {
        r->fixed_edges = vo.n_fixed;
        r->edge_groups = vo.n_groups;
    }
    if (o->layers > 1)
        for (int64_t i = 0; i < vo.n_fixed; i++)
            if (vo.fixed_value && vo.fixed_value[i] < 2) {
                int32_t e = vo.fixed_edge[i];
                *cp = c;
                *vop = vo;
                return hbli_fail(d, HBL_ERR_USAGE, "valence-1-with-layers", 0, e + 1,
                                 "%s: edge %d is fixed to valence %d, but %d graded layers "
                                 "need n_e >= 2 on every edge (a valence-1 edge is an ear of "
                                 "its vertices' disk triangulations, i.e. a chord)",
                                 r->input, e + 1, vo.fixed_value[i], o->layers);
            }
    r->dt = vo.dt > 0 ? vo.dt : 2;
    inherit_parallel(&vo.parallel, &o->parallel);
    hbl_cp_options eff = vo.cp;
    hbli_cp_budgets(&eff);
    r->time_init = eff.time_init > 0 ? eff.time_init : INFINITY;
    r->time_improve = eff.time_improve > 0 ? eff.time_improve : INFINITY;
    r->solver_max_nodes = eff.max_nodes;
    double t = hbli_now(), cpu = cpu_now();
    hbl_status st = hbl_valences_compute(&out->surface, &out->ideal, &vo, &out->valences, d);
    r->t_solve = hbli_now() - t;
    r->rss_solve = r->peak_rss = hbl_peak_rss_bytes();
    r->cpu_solve = cpu_now() - cpu;
    /* the constraints stay the caller's: the degradation keeps them */
    *cp = c;
    *vop = vo;
    if (st != HBL_OK) return st;
    st = report_subproblems(r, &out->valences, d);
    if (st != HBL_OK) return st;
    r->solver_time_stops = out->valences.n_time_stops;
    if (r->solver_time_stops > 0) r->reproducible = 0;
    if (r->solver_time_stops > 0 && r->solver_max_nodes > 0)
        hbli_warn(d, "valences: the wall-clock safety cap (%.3g s to a first solution, %.3g s "
                  "after it) stopped %d sub-problem solve%s before %lld nodes: these valences "
                  "depend on the machine's speed and load",
                  r->time_init, r->time_improve, r->solver_time_stops,
                  r->solver_time_stops == 1 ? "" : "s", (long long)r->solver_max_nodes);
    hbli_info(d, 1,
              "solving %d sub-problem%s (%d..%d unknowns, %d seed%s, d_t %d, largest radius %d): "
              "%d proved optimal, %.3f s",
              r->n_sub, r->n_sub == 1 ? "" : "s", r->unknowns_min, r->unknowns_max, r->seeds,
              r->seeds == 1 ? "" : "s", r->dt, r->radius_max, r->n_proved, r->t_solve);
    return HBL_OK;
}

/* ---- geometry ----------------------------------------------------------------------------- */

static void log_quality(hbl_diag *d, const char *what, const hbl_geometry_result *g, double t)
{
    hbli_info(d, 1,
              "%s: SICN min %.3f mean %.3f, scaled Jacobian min %.3f mean %.3f, %lld inverted, "
              "%lld overlaps, %lld nodes outside, %d round%s, %.3f s",
              what, g->quality.min_sicn, g->quality.mean_sicn, g->quality.min_sj,
              g->quality.mean_sj, (long long)g->quality.n_inverted, (long long)g->n_overlaps,
              (long long)g->n_outside, g->rounds, g->rounds == 1 ? "" : "s", t);
}

/* Place and untangle the all-2 layer too: the baseline the solver's choices are judged
 * against (paper 5.1 compares with the extrusion). Its own diag: its troubles are not
 * the run's. */

static hbl_status compare_extrusion(hbl_mesh_result *out, const hbl_mesh_options *o,
                                    hbl_diag *d)
{
    hbl_report *r = &out->report;
    double t = hbli_now(), c = cpu_now();
    int8_t *two = hbli_malloc((size_t)out->surface.ne, 1);
    if (!two) return hbli_nomem(d, "extrusion comparison");
    memset(two, 2, (size_t)out->surface.ne);
    hbl_layer l;
    hbl_geometry_result g;
    memset(&l, 0, sizeof l);
    memset(&g, 0, sizeof g);
    hbl_diag dd;
    memset(&dd, 0, sizeof dd);
    /* a reference figure, not the product: half the geometry budget, so that a default
     * run of the largest corpus models stays within 300 s */
    hbl_geometry_options go = o->geometry;
    inherit_parallel(&go.parallel, &o->parallel);
    double tg = go.time_geometry;
    int64_t mw = go.max_work;
    if (tg == 0 && mw == 0) {
        go.time_geometry = 0.5 * HBL_GEOMETRY_WALL_CAP;
        go.max_work = HBL_GEOMETRY_DEFAULT_WORK / 2;
    } else {
        if (tg > 0) go.time_geometry = 0.5 * tg;
        if (mw > 0) go.max_work = mw / 2 + 1;
    }
    if (!go.edge_alpha) go.edge_alpha = out->ideal.alpha;
    hbl_status st = hbl_layer_build(&out->surface, two, &out->ideal, &o->layer, &l, &dd);
    if (st == HBL_OK) st = hbl_layer_geometry(&out->surface, &l, &go, &g, &dd);
    if (st == HBL_OK && !o->no_polish && !go.no_untangle) {
        /* the same geometry as the layer's, polish included (paper 5.1) */
        hbli_budget B;
        hbli_geometry_budget(&go, t, &B);
        B.work = g.work;
        hbli_polish_result pr;
        st = hbli_polish(&l, &go.parallel, &B, &g, &pr, &dd);
        r->extrusion_polish_moved = pr.moved;
    }
    r->t_extrusion = hbli_now() - t;
    r->rss_extrusion = r->peak_rss = hbl_peak_rss_bytes();
    r->cpu_extrusion = cpu_now() - c;
    if (st == HBL_OK) {
        r->compared = 1;
        r->extrusion_quality = g.quality;
        r->extrusion_overlaps = g.n_overlaps;
        r->extrusion_hexes = l.n_hexes;
        r->extrusion_poor_hexes = hbli_count_poor_hexes(&l, HBL_POOR_SICN);
        log_quality(d, "extrusion comparison", &g, r->t_extrusion);
        if (g.budget_hit)
            hbli_info(d, 1, "extrusion comparison: its %s ended its geometry",
                      g.wall_cap_hit ? "wall-clock safety cap"
                      : g.work_budget > 0 ? "work budget" : "time budget");
        if (g.budget_hit && (g.wall_cap_hit || g.work_budget == 0)) r->reproducible = 0;
    } else {
        hbli_warn(d, "extrusion comparison failed: %s", dd.message);
    }
    hbl_geometry_result_free(&g);
    hbl_layer_free(&l);
    free(two);
    return st == HBL_ERR_NOMEM ? hbli_nomem(d, "extrusion comparison") : HBL_OK;
}

static void report_layer(hbl_report *r, const hbl_mesh_result *out)
{
    const hbl_layer *l = &out->layer;
    r->irregular_vertices = r->feature_vertices = 0;
    r->hexes = l->n_hexes;
    r->nodes = l->n_nodes;
    r->wall_quads = l->n_wall;
    r->inner_quads = l->n_inner;
    memcpy(r->n_class, l->n_class, sizeof r->n_class);
    for (int32_t v = 0; v < l->nv; v++) {
        r->irregular_vertices += l->v_class[v] == HBL_CLASS_IRREGULAR;
        r->feature_vertices += l->v_class[v] == HBL_CLASS_IDEAL_FEATURE;
    }
}

static int all_two(const hbl_valences *v)
{
    for (int32_t e = 0; e < v->ne; e++)
        if (v->n[e] != 2) return 0;
    return 1;
}

static void report_energy(hbl_report *r, const hbl_mesh_result *out)
{
    const hbl_valences *v = &out->valences;
    r->energy = v->energy;
    r->energy_extrusion = v->energy_all2;
    r->energy_before_choice = v->energy_solver;
    r->extruded_parts = v->n_extruded_parts;
    r->energy_reduction_pct =
        v->energy_all2 > 0 ? 100.0 * (v->energy_all2 - v->energy) / v->energy_all2 : 0.0;
    for (int32_t e = 0; e < out->surface.ne; e++)
        r->changed_from_nstar += v->n[e] != out->ideal.nstar[e];
}

/* ---- geometry and degradation ------------------------------------------------------------ */

/* The geometry stage's warnings become detail lines: after the degradation the pipeline
 * says once what is left. */
static void stage_log(void *user, int level, const char *line)
{
    hbl_diag *d = user;
    if (d && d->log) d->log(d->log_user, level == 0 ? 2 : level, line);
}


/* Below this min SICN the first geometry pass is followed by one with the untangler's node
 * bounds 3 times looser where nothing capped the thickness (hbl_geometry_options
 * node_bound_free, place.c's node_bounds has the measurements), and the better state of the
 * two by the stage's rule is kept. Costs a second pass on poor layers only. */
#define LOOSE_PASS_BELOW_SICN 0.1
#define LOOSE_PASS_FREE_FACTOR 3.0
#define LOOSE_PASS_MAX_HEXES 500000 /* larger layers keep the first pass */

static hbl_status looser_bound_pass(const hbl_surface *s, hbl_layer *l,
                                    hbl_geometry_options *go, hbli_budget *b,
                                    hbl_geometry_result *g, hbl_diag *d)
{
    if (g->budget_hit || go->no_untangle || go->node_bound < 0 || go->node_bound_free > 0 ||
        !(g->quality.min_sicn < LOOSE_PASS_BELOW_SICN))
        return HBL_OK;
    /* an untangler that had nothing to do in any round never met its bounds: the pass
     * would repeat the first one step for step (a cone whose apex has valence 2000: every
     * poor hex is a fan hex no motion can improve, and the pass doubled the geometry's
     * 0.7 s) */
    if (g->untangled_rounds == 0) return HBL_OK;
    hbl_geometry_options loose = *go;
    loose.node_bound_free = LOOSE_PASS_FREE_FACTOR;
    /* not on the largest layers: on big_mambo_M8_200k (10^6 hexes, 45 s a pass on a
     * loaded machine) the second pass ran into the budget and the run took 166 s instead
     * of 64. By size, not by the first pass's time (the rule of 1942ccc: a quarter of the
     * time left), so that the layer does not depend on the machine's load: under load
     * mambo_M9 lost its second pass that way (min SICN 0.080 -> 0.016, session 6 corpus
     * run) */
    if (l->n_hexes > LOOSE_PASS_MAX_HEXES) return HBL_OK;
    if (b->work_end <= 0 && !(hbli_budget_time_left(b) > 1.0)) return HBL_OK;
    if (!hbli_geometry_give(&loose, b)) return HBL_OK;
    size_t bytes = (size_t)l->n_nodes * 3 * sizeof(double);
    double *first = hbli_malloc(bytes, 1);
    if (!first) return hbli_nomem(d, "layer geometry");
    memcpy(first, l->xyz, bytes);
    hbl_geometry_result g2;
    hbl_status st = hbl_layer_geometry(s, l, &loose, &g2, d);
    if (st != HBL_OK) {
        free(first);
        return st;
    }
    hbli_geometry_charge(b, &g2);
    int better = hbli_geometry_better(&g2, g);
    hbli_info(d, 1, "geometry: second pass with looser node bounds: %lld inverted, %lld "
              "overlaps, SICN min %.3f (first pass %lld, %lld, %.3f): %s",
              (long long)g2.quality.n_inverted, (long long)g2.n_overlaps, g2.quality.min_sicn,
              (long long)g->quality.n_inverted, (long long)g->n_overlaps, g->quality.min_sicn,
              better ? "kept" : "not kept");
    if (better) {
        /* the time of both passes is what the stage cost */
        g2.t_place += g->t_place;
        g2.t_untangle += g->t_untangle;
        g2.t_overlap += g->t_overlap;
        g2.seconds += g->seconds;
        g2.work += g->work;
        g2.inverted_placed = g->inverted_placed;
        hbl_geometry_result_free(g);
        *g = g2;
        *go = loose;
    } else {
        g->t_place += g2.t_place;
        g->t_untangle += g2.t_untangle;
        g->t_overlap += g2.t_overlap;
        g->seconds += g2.seconds;
        g->work += g2.work;
        /* a pass cut by the budget and not kept leaves the first state, which is whole */
        if (g2.budget_hit)
            hbli_info(d, 1, "geometry: the budget ended the second pass; the first is kept");
        hbl_geometry_result_free(&g2);
        memcpy(l->xyz, first, bytes);
    }
    free(first);
    return HBL_OK;
}

/* ---- the chord-free fallback (hbl_mesh_options.no_chord_free_fallback) --------------- */

#define FALLBACK_FIRST_SHARE HBL_FALLBACK_FIRST_SHARE /* for a first pass that... */
#define FALLBACK_PLACED_INVERTED 0.005 /* ... starts with this fraction of hexes inverted */
#define FALLBACK_MIN_LEFT 0.2 /* of the budget, left for the fallback or it is skipped */
#define DEGRADE_RESERVE HBL_DEGRADE_RESERVE

static int has_ear(const hbl_surface *s, const int8_t *n)
{
    for (int32_t e = 0; e < s->ne; e++)
        if (n[e] < 2) return 1;
    return 0;
}

/* Does the first pass leave its share for a fallback? Only where one can differ (ears),
 * where the budget is finite and where the degradation may change valences at all. */
static int fallback_possible(const hbl_mesh_result *out, const hbl_mesh_options *o,
                             const hbli_budget *b)
{
    return o->no_chord_free_fallback <= 0 && (b->work_end > 0 || b->deadline > 0) &&
           !o->extrude && o->layers <= 1 &&
           !o->no_degrade && !o->geometry.no_untangle && has_ear(&out->surface, out->valences.n);
}

/* The domains of --layers N on the ideal valences (lo, hi, n* at least 2); the old ones
 * kept in keep[3 ne] (or NULL) to be put back. Returns how many lower bounds were raised. */
static int32_t raise_domains(hbl_ideal *id, int32_t ne, int8_t *keep)
{
    int32_t raised = 0;
    for (int32_t e = 0; e < ne; e++) {
        if (keep) {
            keep[3 * e] = id->lo[e];
            keep[3 * e + 1] = id->hi[e];
            keep[3 * e + 2] = id->nstar[e];
        }
        raised += id->lo[e] < 2;
        if (id->lo[e] < 2) id->lo[e] = 2;
        if (id->hi[e] < 2) id->hi[e] = 2;
        if (id->nstar[e] < 2) id->nstar[e] = 2;
    }
    return raised;
}

static void restore_domains(hbl_ideal *id, int32_t ne, const int8_t *keep)
{
    for (int32_t e = 0; e < ne; e++) {
        id->lo[e] = keep[3 * e];
        id->hi[e] = keep[3 * e + 1];
        id->nstar[e] = keep[3 * e + 2];
    }
}

/* Valences with n_e >= 2, their layer (built and validated), placed and untangled until
 * the budget b ends (its work charged there). Returns HBL_OK with *ok = 0 when no such configuration honours the user's
 * constraints (a fixed valence 1) or nothing is left of the budget. */
static hbl_status chord_free_state(hbl_mesh_result *out, const hbl_mesh_options *o,
                                   const hbl_valence_options *vo,
                                   const hbl_geometry_options *go, hbli_budget *b,
                                   hbl_valences *v, hbl_layer *l, hbl_geometry_result *g,
                                   int *ok, hbl_diag *d)
{
    const hbl_surface *s = &out->surface;
    *ok = 0;
    hbl_valence_options cv = *vo;
    /* sub-problems without ears are small and easy (gmshbench_laufrad: 28, all proved in
     * 0.3 s); their budgets are capped so that the solve never eats the geometry's: in
     * nodes (a tenth of the defaults) under a work budget, in time under a wall budget */
    double left = hbli_budget_time_left(b);
    if (b->work_end > 0) {
        hbli_cp_work_budgets(&cv.cp, 0.1);
    } else if (left != HUGE_VAL) {
        double ti = cv.cp.time_init > 0 ? cv.cp.time_init : 30, tm = cv.cp.time_improve > 0 ? cv.cp.time_improve : 3;
        cv.cp.time_init = fmin(ti, fmax(0.01, 0.05 * left));
        cv.cp.time_improve = fmin(tm, fmax(0.01, 0.01 * left));
    }
    hbl_diag sd = {0};
    sd.log = d->log;
    sd.log_user = d->log_user;
    hbl_status st = hbl_valences_compute(s, &out->ideal, &cv, v, &sd);
    if (st == HBL_ERR_INFEASIBLE) return HBL_OK;
    if (st != HBL_OK) {
        *d = sd;
        return st;
    }
    hbli_info(d, 1, "chord-free fallback: valences with n_e >= 2 solved (%d sub-problems), "
              "energy %.6g", v->n_sub, v->energy);
    if (v->n_time_stops > 0) out->report.reproducible = 0;
    st = hbl_layer_build(s, v->n, &out->ideal, &o->layer, l, d);
    if (st == HBL_OK) st = hbl_layer_validate(s, v->n, l, d);
    if (st != HBL_OK) return st;
    hbl_geometry_options cg = *go;
    if (b->work_end <= 0 && !(hbli_budget_time_left(b) > 0.5)) return HBL_OK;
    /* the degradation after it keeps its share of the stage's budget: the places the
     * fallback leaves inverted are its work */
    hbli_budget give = *b;
    if (give.work_end > 0) give.work_end -= (int64_t)(DEGRADE_RESERVE * (double)b->work_end);
    if (give.deadline > 0) give.deadline -= DEGRADE_RESERVE * out->report.time_geometry_budget;
    if (!hbli_geometry_give(&cg, &give)) return HBL_OK;
    st = hbl_layer_geometry(s, l, &cg, g, d);
    if (st == HBL_OK) {
        hbli_geometry_charge(b, g);
        *ok = 1;
    }
    return st;
}

/* The first pass was cut by its share of the budget with defects left: the chord-free
 * state is built with the time left and kept if the stage's rule prefers it (the domains
 * stay raised then, so that the degradation does not bring the ears back). */
static hbl_status chord_free_fallback(hbl_mesh_result *out, const hbl_mesh_options *o,
                                      const hbl_valence_options *vo,
                                      const hbl_geometry_options *go, hbli_budget *b,
                                      hbl_diag *d)
{
    hbl_report *r = &out->report;
    const hbl_surface *s = &out->surface;
    double t = hbli_now();
    /* a fallback needs a real pass: with less than a fifth of the budget left (the first
     * pass overran its share) it would only add its solve to the stage's time */
    if (b->work_end > 0 ? (double)hbli_budget_work_left(b) < FALLBACK_MIN_LEFT * (double)b->work_end
                        : !(hbli_budget_time_left(b) >= FALLBACK_MIN_LEFT * r->time_geometry_budget)) {
        hbli_info(d, 1, "chord-free fallback: skipped, %.3g %% of the geometry budget left",
                  b->work_end > 0 ? 100.0 * (double)hbli_budget_work_left(b) / (double)b->work_end
                                  : 100.0 * hbli_budget_time_left(b) / r->time_geometry_budget);
        return HBL_OK;
    }
    int8_t *keep = hbli_malloc((size_t)s->ne * 3 + 1, 1);
    if (!keep) return hbli_nomem(d, "chord-free fallback");
    raise_domains(&out->ideal, s->ne, keep);
    hbl_valences v;
    hbl_layer l;
    hbl_geometry_result g;
    memset(&v, 0, sizeof v);
    memset(&l, 0, sizeof l);
    memset(&g, 0, sizeof g);
    int ok = 0;
    hbl_status st = chord_free_state(out, o, vo, go, b, &v, &l, &g, &ok, d);
    r->chord_free_ran = 1;
    int kept = 0;
    if (st == HBL_OK && ok) {
        r->chord_free_inverted = g.quality.n_inverted;
        r->chord_free_overlaps = g.n_overlaps;
        r->chord_free_energy = v.energy;
        kept = hbli_geometry_better(&g, &out->geometry);
        hbli_info(d, 1, "chord-free fallback: %lld inverted, %lld overlaps, SICN min %.3f "
                  "(first pass %lld, %lld, %.3f): %s",
                  (long long)g.quality.n_inverted, (long long)g.n_overlaps, g.quality.min_sicn,
                  (long long)out->geometry.quality.n_inverted, (long long)out->geometry.n_overlaps,
                  out->geometry.quality.min_sicn, kept ? "kept" : "not kept");
    }
    if (kept) {
        g.t_place += out->geometry.t_place;
        g.t_untangle += out->geometry.t_untangle;
        g.t_overlap += out->geometry.t_overlap;
        g.work += out->geometry.work;
        g.inverted_placed = out->geometry.inverted_placed;
        hbl_valences_free(&out->valences);
        hbl_layer_free(&out->layer);
        hbl_geometry_result_free(&out->geometry);
        out->valences = v;
        out->layer = l;
        out->geometry = g;
        r->chord_free_kept = 1;
    } else {
        out->geometry.t_place += g.t_place;
        out->geometry.t_untangle += g.t_untangle;
        out->geometry.t_overlap += g.t_overlap;
        out->geometry.work += g.work;
        hbl_valences_free(&v);
        hbl_layer_free(&l);
        hbl_geometry_result_free(&g);
        restore_domains(&out->ideal, s->ne, keep);
    }
    free(keep);
    r->t_chord_free = hbli_now() - t;
    return st;
}

/* The first overlapping pairs and outside nodes of the final state, with positions, for
 * the report and the warnings: a user fixing the input or the thickness needs the place. */
static void quad_centroid(const hbl_layer *l, int kind, int64_t q, double c[3])
{
    const int32_t *v = kind ? l->inner_vtx + 4 * q : l->wall_vtx + 4 * q;
    for (int k = 0; k < 3; k++) {
        c[k] = 0;
        for (int t = 0; t < 4; t++) c[k] += 0.25 * l->xyz[3 * (int64_t)v[t] + k];
    }
}

static void list_places(hbl_report *r, const hbl_layer *l, const hbl_geometry_result *g)
{
    r->n_overlap_places = 0;
    for (int64_t i = 0; i < g->n_overlaps && i < HBL_PLACES_LISTED && g->overlap; i++) {
        for (int s = 0; s < 2; s++) {
            int64_t id = g->overlap[2 * i + s];
            int kind = id >= l->n_wall;
            int64_t q = kind ? id - l->n_wall : id;
            r->overlap_places[i].kind[s] = (int8_t)kind;
            r->overlap_places[i].quad[s] = q;
            quad_centroid(l, kind, q, r->overlap_places[i].centroid[s]);
        }
        r->n_overlap_places++;
    }
    r->n_outside_places = 0;
    for (int64_t i = 0; i < g->n_outside && i < HBL_PLACES_LISTED && g->outside; i++) {
        int64_t v = g->outside[i];
        r->outside_places[i].node = v;
        memcpy(r->outside_places[i].xyz, l->xyz + 3 * v, 3 * sizeof(double));
        r->n_outside_places++;
    }
}

/* Degrade, never fail, last step: where the ladder leaves hexes inverted and the
 * extrusion comparison placed the all-2 layer with none (and no more overlaps), or did not
 * run, the all-2 layer is placed with what is left of the budget and, if it has no
 * inverted hex and no more overlaps and outside nodes than the ladder's, it is the output (measured 12/2026 on hexme_n02 with its
 * vertices moved by 5 % of their shortest edge: 2 hexes stayed inverted after the ladder
 * reached the 2-ring extrusion at both places, where the whole extrusion has none).
 * *adopted: 1 when it is. */
static hbl_status adopt_extrusion(hbl_mesh_result *out, const hbl_mesh_options *o,
                                  const hbl_geometry_options *go, hbli_budget *B,
                                  hbl_diag *gd, int *adopted)
{
    *adopted = 0;
    const hbl_report *r = &out->report;
    const hbl_geometry_result *g = &out->geometry;
    if (o->extrude || o->no_degrade || go->no_untangle || g->quality.n_inverted == 0)
        return HBL_OK;
    /* the comparison, when it ran, says whether the extrusion can do better (a surface
     * whose own quads are folded fails both); without it the extrusion is tried */
    if (r->compared &&
        (r->extrusion_quality.n_inverted != 0 || r->extrusion_overlaps > g->n_overlaps))
        return HBL_OK;
    hbl_geometry_options eg = *go;
    if (!hbli_geometry_give(&eg, B)) return HBL_OK;
    eg.thickness_scale = NULL;
    eg.keep_nodes = NULL;
    eg.short_fraction = eg.short_share = 0;
    const hbl_surface *s = &out->surface;
    int8_t *two = hbli_malloc((size_t)s->ne + 1, 1);
    if (!two) return hbli_nomem(gd, "extrusion");
    memset(two, 2, (size_t)s->ne);
    hbl_layer l;
    hbl_geometry_result g2;
    memset(&l, 0, sizeof l);
    memset(&g2, 0, sizeof g2);
    hbl_status st = hbl_layer_build(s, two, &out->ideal, &o->layer, &l, gd);
    if (st == HBL_OK) st = hbl_layer_geometry(s, &l, &eg, &g2, gd);
    if (st == HBL_OK) hbli_geometry_charge(B, &g2);
    int take = st == HBL_OK && g2.quality.n_inverted == 0 &&
               g2.n_overlaps + g2.n_outside <= g->n_overlaps + g->n_outside;
    if (st == HBL_OK)
        hbli_info(gd, 1, "degradation: %lld hexes stay inverted; the all-2 layer placed again "
                  "has %lld inverted, %lld overlapping pairs, %lld nodes outside: %s",
                  (long long)g->quality.n_inverted, (long long)g2.quality.n_inverted,
                  (long long)g2.n_overlaps, (long long)g2.n_outside,
                  take ? "it is the output" : "not taken");
    if (take) {
        /* the positions and what describes them are the extrusion's; the account of the
         * stage's first pass (its budget, rounds, times) stays */
        const hbl_geometry_result *f = &out->geometry;
        g2.inverted_placed = f->inverted_placed;
        g2.rounds = f->rounds;
        g2.best_round = f->best_round;
        g2.untangled_rounds = f->untangled_rounds;
        g2.untangle = f->untangle;
        g2.t_place = f->t_place;
        g2.t_untangle = f->t_untangle;
        g2.t_overlap = f->t_overlap;
        g2.t_thickness = f->t_thickness;
        g2.budget_hit = f->budget_hit;
        g2.time_budget = f->time_budget;
        g2.work_budget = f->work_budget;
        g2.work = f->work;
        g2.wall_cap_hit = f->wall_cap_hit;
        g2.shortened = f->shortened;
        hbl_layer_free(&out->layer);
        hbl_geometry_result_free(&out->geometry);
        out->layer = l;
        out->geometry = g2;
        memcpy(out->valences.n, two, (size_t)s->ne);
        *adopted = 1;
    } else {
        hbl_layer_free(&l);
        if (st == HBL_OK) hbl_geometry_result_free(&g2);
    }
    free(two);
    return st;
}

/* Placement and untangling within the budget, then the degradation of what stays
 * inverted (degrade.c) with the time left, then the report's geometry figures. */
static hbl_status geometry_stage(hbl_mesh_result *out, const hbl_mesh_options *o,
                                 const hbl_valence_options *vo, hbl_diag *d)
{
    hbl_report *r = &out->report;
    const hbl_surface *s = &out->surface;
    double t = hbli_now(), c = cpu_now();
    /* the stage's budget (hbl_layer_geometry's rule): in work by default, a wall-clock
     * safety cap beside it; every pass below spends from it */
    hbli_budget B;
    double budget = hbli_geometry_budget(&o->geometry, t, &B);
    r->time_geometry_budget = budget;
    r->geometry_work_budget = B.work_end;
    hbl_diag gd = {0};
    gd.log = stage_log;
    gd.log_user = d;
    hbl_geometry_options go = o->geometry;
    if (!go.edge_alpha) go.edge_alpha = out->ideal.alpha;
    inherit_parallel(&go.parallel, &o->parallel);
    /* with a fallback possible, the first pass (and its looser second pass) get a share */
    int fallback = fallback_possible(out, o, &B);
    hbl_geometry_options first = go;
    if (fallback) {
        first.short_fraction = FALLBACK_PLACED_INVERTED;
        first.short_share = FALLBACK_FIRST_SHARE;
    }
    hbl_status st = hbl_layer_geometry(s, &out->layer, &first, &out->geometry, &gd);
    if (st == HBL_OK) {
        hbli_geometry_charge(&B, &out->geometry);
    }
    int shortened = out->geometry.shortened;
    /* the looser pass shares the first pass's part of the budget */
    hbli_budget B1 = B;
    if (shortened && B.work_end > 0) B1.work_end = (int64_t)(FALLBACK_FIRST_SHARE * (double)B.work_end) + 1;
    else if (shortened) B1.deadline = t + FALLBACK_FIRST_SHARE * budget;
    if (st == HBL_OK) {
        st = looser_bound_pass(s, &out->layer, &first, &B1, &out->geometry, &gd);
        B.work = B1.work;
        B.wall_hit |= B1.wall_hit && B1.deadline == B.deadline;
    }
    if (st == HBL_OK && fallback &&
        ((shortened && out->geometry.budget_hit && hbli_geometry_defects(&out->geometry) > 0) ||
         o->no_chord_free_fallback < 0))
        st = chord_free_fallback(out, o, vo, &go, &B, &gd);
    /* the degradation places with the bound of the state it starts from */
    if (!out->report.chord_free_kept) go.node_bound_free = first.node_bound_free;
    if (st != HBL_OK) {
        hbli_pass_error(d, &gd);
        return st;
    }
    r->inverted_placed = out->geometry.inverted_placed;
    r->t_geometry_place = out->geometry.t_place;
    r->t_geometry_untangle = out->geometry.t_untangle;
    r->t_geometry_overlaps = out->geometry.t_overlap;
    double t_first = hbli_now();
    int64_t inverted0 = out->geometry.quality.n_inverted;
    hbli_degrade_in din;
    memset(&din, 0, sizeof din);
    din.s = s;
    din.id = &out->ideal;
    din.lopt = &o->layer;
    din.gopt = &go;
    din.n_fixed = vo->n_fixed;
    din.fixed_edge = vo->fixed_edge;
    din.fixed_value = vo->fixed_value;
    din.n_groups = vo->n_groups;
    din.group_off = vo->group_off;
    din.group_edge = vo->group_edge;
    /* placement only (no_untangle) is a diagnosis of the placement: nothing is degraded */
    din.max_rounds = o->no_degrade || o->geometry.no_untangle ? 0
                     : o->max_degrade_rounds > 0             ? o->max_degrade_rounds
                                                             : 8;
    din.quality_rounds = din.max_rounds == 0 || o->quality_rounds < 0 ? 0
                         : o->quality_rounds > 0                     ? o->quality_rounds
                                                                     : HBL_QUALITY_ROUNDS;
    din.polish = !o->no_polish && !o->geometry.no_untangle;
    din.crossing_face = out->crossing_face;
    din.force = o->force_simplify;
    din.n_force = o->force_simplify ? o->n_force_simplify : 0;
    din.budget = &B;
    hbli_degrade_out dout;
    int8_t *solved = hbli_malloc((size_t)s->ne + 1, 1);
    if (!solved) return hbli_nomem(d, "degradation");
    memcpy(solved, out->valences.n, (size_t)s->ne);
    st = hbli_degrade(&din, out->valences.n, &out->layer, &out->geometry, &dout, d);
    int adopted = 0;
    if (st == HBL_OK) st = adopt_extrusion(out, o, &go, &B, &gd, &adopted);
    if (st == HBL_OK && adopted) {
        /* nothing is stuck any more; every vertex with a non-2 edge was simplified */
        free(dout.stuck);
        dout.stuck = NULL;
        dout.n_stuck = 0;
        dout.simplified = 0;
        for (int32_t v = 0; v < s->nv; v++) {
            int non2 = 0;
            for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++)
                non2 |= solved[s->star_edge[k]] != 2;
            dout.simplified += non2;
        }
        r->extrusion_adopted = 1;
        hbli_warn(d, "layer geometry: the solved configuration kept hexes inverted where the "
                  "all-2 extrusion has none: the extrusion is the output");
    }
    free(solved);
    if (st != HBL_OK) {
        hbli_pass_error(d, &gd);
        free(dout.stuck);
        return st;
    }
    r->t_degrade = hbli_now() - t_first;
    if (!o->no_polish && !o->geometry.no_untangle) {
        /* (the quality rounds polished the state they give back) */
        hbli_polish_result pr = dout.polish;
        if (adopted || !dout.polished)
            st = hbli_polish(&out->layer, &go.parallel, &B, &out->geometry, &pr, d);
        if (st != HBL_OK) {
            free(dout.stuck);
            return st;
        }
        r->polish_moved = pr.moved;
        r->polish_min_sicn_before = pr.min_before;
        r->polish_undone = pr.undone;
        r->t_polish = pr.seconds;
        dout.budget_hit |= pr.budget_hit && hbli_budget_over(&B);
        if (pr.moved > 0)
            hbli_info(d, 1, "quality polish: %lld inner nodes moved in %d sweeps, min SICN "
                      "%.4f -> %.4f%s (%.3f s)", (long long)pr.moved, pr.sweeps, pr.min_before,
                      pr.min_after, pr.undone ? ", a first attempt made contacts and was undone" : "",
                      pr.seconds);
    }
    r->n_stuck = dout.n_stuck;
    r->stuck = dout.stuck;
    r->simplified_vertices = dout.simplified;
    r->degrade_rounds = dout.rounds;
    r->geometry_budget_hit = out->geometry.budget_hit || dout.budget_hit;
    r->geometry_work = B.work;
    r->geometry_wall_cap_hit = B.wall_hit;
    if (B.wall_hit || (r->geometry_budget_hit && B.work_end == 0)) r->reproducible = 0;
    /* the valences used are the degraded ones: energy, classes and sizes follow them */
    out->valences.energy = hbl_valence_energy(s->ne, out->ideal.x, out->valences.n);
    report_energy(r, out);
    /* what the ladder cost, from the state it started at (the fallback's, if kept) */
    r->degrade_energy = r->energy - (r->chord_free_kept ? r->chord_free_energy : r->energy_solved);
    report_layer(r, out);
    r->t_geometry = hbli_now() - t;
    r->rss_geometry = r->peak_rss = hbl_peak_rss_bytes();
    r->cpu_geometry = cpu_now() - c;
    r->geometry = 1;
    r->quality = out->geometry.quality;
    r->overlaps = out->geometry.n_overlaps;
    r->outside_nodes = out->geometry.n_outside;
    r->geometry_rounds = out->geometry.rounds;
    r->thinned_vertices = out->geometry.n_thinned;
    r->full_thickness_fraction =
        out->geometry.frac_full_thickness;
    if (dout.rounds > 0)
        hbli_info(d, 1, "degradation: %d round%s, %lld -> %lld inverted hexes, %d vertices "
                  "simplified (energy %+.6g), %lld vertices thinned",
                  dout.rounds, dout.rounds == 1 ? "" : "s", (long long)inverted0,
                  (long long)r->quality.n_inverted, r->simplified_vertices, r->degrade_energy,
                  (long long)r->thinned_vertices);
    log_quality(d, "geometry", &out->geometry, r->t_geometry);
    if (r->geometry_budget_hit && B.wall_hit)
        hbli_warn(d, "layer geometry: the wall-clock safety cap (%.3g s) ended the stage before "
                  "its work budget: this layer depends on the machine's speed and load; the "
                  "best state seen is kept (%lld inverted hexes, %lld overlapping quad pairs)",
                  budget, (long long)r->quality.n_inverted, (long long)r->overlaps);
    else if (r->geometry_budget_hit && B.work_end > 0)
        hbli_warn(d, "layer geometry: the work budget (%lld units) ended the stage; the best "
                  "state seen is kept (%lld inverted hexes, %lld overlapping quad pairs)",
                  (long long)B.work_end, (long long)r->quality.n_inverted, (long long)r->overlaps);
    else if (r->geometry_budget_hit)
        hbli_warn(d, "layer geometry: the time budget (%.3g s) ended the stage; the best state "
                  "seen is kept (%lld inverted hexes, %lld overlapping quad pairs)",
                  budget, (long long)r->quality.n_inverted, (long long)r->overlaps);
    list_places(r, &out->layer, &out->geometry);
    if (r->overlaps) {
        hbli_warn(d, "layer geometry: %lld overlapping quad pairs remain",
                  (long long)r->overlaps);
        for (int32_t i = 0; i < r->n_overlap_places && i < 5; i++) {
            const double *a = r->overlap_places[i].centroid[0], *b = r->overlap_places[i].centroid[1];
            hbli_warn(d, "  %s quad %lld at (%.6g, %.6g, %.6g) with %s quad %lld at (%.6g, "
                      "%.6g, %.6g)", r->overlap_places[i].kind[0] ? "inner" : "wall",
                      (long long)r->overlap_places[i].quad[0], a[0], a[1], a[2],
                      r->overlap_places[i].kind[1] ? "inner" : "wall",
                      (long long)r->overlap_places[i].quad[1], b[0], b[1], b[2]);
        }
        if (r->overlaps > 5)
            hbli_warn(d, "  ... and %lld more pairs (the first %d in the report)",
                      (long long)(r->overlaps - 5), HBL_PLACES_LISTED);
    }
    if (r->outside_nodes) {
        hbli_warn(d, "layer geometry: %lld inner nodes lie outside the volume",
                  (long long)r->outside_nodes);
        for (int32_t i = 0; i < r->n_outside_places && i < 5; i++)
            hbli_warn(d, "  node %lld at (%.6g, %.6g, %.6g)",
                      (long long)r->outside_places[i].node + 1, r->outside_places[i].xyz[0],
                      r->outside_places[i].xyz[1], r->outside_places[i].xyz[2]);
    }
    if (r->quality.n_inverted) {
        hbli_warn(d, "layer geometry: %lld hexes remain inverted at %lld surface vertices",
                  (long long)r->quality.n_inverted, (long long)r->n_stuck);
        for (int64_t i = 0; i < r->n_stuck && i < 10; i++) {
            const hbl_stuck_vertex *x = &r->stuck[i];
            hbli_warn(d, "  vertex %lld (%.6g, %.6g, %.6g): %lld inverted hex%s (SICN down to "
                      "%.2g; its wall quads %.2g), %s",
                      (long long)x->input_id, x->xyz[0], x->xyz[1], x->xyz[2],
                      (long long)x->hexes, x->hexes == 1 ? "" : "es", x->min_sicn,
                      x->wall_sicn, x->reason);
        }
        if (r->n_stuck > 10)
            hbli_warn(d, "  ... and %lld more vertices (listed in the report)",
                      (long long)(r->n_stuck - 10));
    }
    return HBL_OK;
}

/* ---- N graded layers --------------------------------------------------------------------- */

static int cmp_dbl(const void *pa, const void *pb)
{
    double a = *(const double *)pa, b = *(const double *)pb;
    return (a > b) - (a < b);
}

/* min, median, max of the finite values of a[0..n) (sorted in place); NAN if none. */
static void min_med_max(double *a, int64_t n, double *mn, double *md, double *mx)
{
    int64_t k = 0;
    for (int64_t i = 0; i < n; i++)
        if (isfinite(a[i])) a[k++] = a[i];
    if (!k) {
        *mn = *md = *mx = NAN;
        return;
    }
    qsort(a, (size_t)k, sizeof *a, cmp_dbl);
    *mn = a[0];
    *mx = a[k - 1];
    *md = k % 2 ? a[k / 2] : 0.5 * (a[k / 2 - 1] + a[k / 2]);
}

/* Height of point p above the wall at vertex v: the largest of its distances to the
 * planes of v's face corners (signed, positive inside), so that a node on the inward
 * normal of a flat vertex, on the offset corner of a convex ridge, or on one face's normal
 * in a concave fan is at its distance from the wall it stands on. */
static double wall_height(const hbl_surface *s, int32_t v, const double *p)
{
    int64_t m = s->star_off[v + 1] - s->star_off[v];
    double best = -HUGE_VAL, dp[3];
    hbli_sub3(p, s->xyz + 3 * (int64_t)v, dp);
    for (int64_t k = 0; k < m; k++) {
        double c[3];
        hbli_star_corner_cross(s, v, k, c); /* outward */
        double n = sqrt(hbli_dot3(c, c));
        if (n > 0 && -hbli_dot3(c, dp) / n > best) best = -hbli_dot3(c, dp) / n;
    }
    return m ? best : NAN;
}

/* Mean height above the wall (wall_height) of the ends of the hex edges from each wall
 * vertex v to a node off the wall, into len[v] (NAN where there is none). */
static void wall_edge_heights(const hbl_surface *s, const hbl_layer *l, double *len,
                              int32_t *cnt)
{
    static const int8_t E[12][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 0}, {4, 5}, {5, 6},
                                    {6, 7}, {7, 4}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
    int64_t ns = (int64_t)l->nv + l->ne + l->nf;
    for (int32_t v = 0; v < l->nv; v++) len[v] = 0, cnt[v] = 0;
    for (int64_t h = 0; h < l->n_hexes; h++) {
        const int32_t *hx = l->hex_vtx + 8 * h;
        for (int k = 0; k < 12; k++) {
            int32_t a = hx[E[k][0]], b = hx[E[k][1]];
            if (b < l->nv) {
                int32_t x = a;
                a = b;
                b = x;
            }
            if (a >= l->nv || b < ns) continue;
            len[a] += wall_height(s, a, l->xyz + 3 * (int64_t)b);
            cnt[a]++;
        }
    }
    for (int32_t v = 0; v < l->nv; v++) len[v] = cnt[v] ? len[v] / cnt[v] : NAN;
}

/* First heights and thicknesses achieved against those asked (report). */
static hbl_status report_heights(hbl_mesh_result *out, const hbl_mesh_options *o, hbl_diag *d)
{
    hbl_report *r = &out->report;
    const hbl_surface *s = &out->surface;
    int32_t nv = s->nv;
    double *asked = hbli_malloc((size_t)nv + 1, sizeof(double));
    double *h1 = hbli_malloc((size_t)nv + 1, sizeof(double));
    double *H = hbli_malloc((size_t)nv + 1, sizeof(double));
    double *tmp = hbli_malloc((size_t)nv + 1, sizeof(double));
    int32_t *cnt = hbli_malloc((size_t)nv + 1, sizeof(int32_t));
    if (!asked || !h1 || !H || !tmp || !cnt) {
        free(asked), free(h1), free(H), free(tmp), free(cnt);
        return hbli_nomem(d, "layer heights");
    }
    double s1 = hbl_layer_fraction(o->layers, r->growth, 1);
    double ratio = o->geometry.thickness_ratio > 0 ? o->geometry.thickness_ratio : 0.5;
    hbli_asked_thickness(s, o->geometry.thickness, ratio, asked);
    for (int32_t v = 0; v < nv; v++) asked[v] *= s1;
    wall_edge_heights(s, &out->refined, h1, cnt);
    wall_edge_heights(s, &out->layer, H, cnt);
    int64_t within = 0, n = 0, within_full = 0, n_full = 0;
    for (int32_t v = 0; v < nv; v++) {
        if (!isfinite(h1[v])) continue;
        n++;
        int ok = fabs(h1[v] - asked[v]) <= 0.1 * asked[v];
        within += ok;
        /* where the stack has its whole thickness (total within 10 % of asked): there a
         * first height off the mark is the grading's fault, not a cap's */
        if (isfinite(H[v]) && fabs(H[v] - asked[v] / s1) <= 0.1 * asked[v] / s1) {
            n_full++;
            within_full += ok;
        }
    }
    r->first_height_within_10pct = n ? (double)within / (double)n : NAN;
    r->full_stack_fraction = n ? (double)n_full / (double)n : NAN;
    r->first_height_within_10pct_full = n_full ? (double)within_full / (double)n_full : NAN;
    memcpy(tmp, asked, (size_t)nv * sizeof(double));
    min_med_max(tmp, nv, &r->first_height_asked_min, &r->first_height_asked_median,
                &r->first_height_asked_max);
    min_med_max(h1, nv, &r->first_height_min, &r->first_height_median, &r->first_height_max);
    min_med_max(H, nv, &r->thickness_min, &r->thickness_median, &r->thickness_max);
    free(asked), free(h1), free(H), free(tmp), free(cnt);
    return HBL_OK;
}

/* Sub-hexes that the refinement leaves inverted where their single hex is not (its 8
 * corners positive, its trilinear map not: near-degenerate hexes, e.g. over
 * gmshbench_laufrad's sliver quads, 0 -> 598 inverted with 8 layers) are untangled with
 * everything of the single layer fixed: only the new sub-nodes of the inverted hexes and
 * of two rings of hexes around them move, and only the hexes holding such a node are
 * handed to the untangler (its memory is per hex). Nothing runs, and nothing changes, when
 * the refinement inverted nothing. Returns the count before (r->refined_inverted_split). */
static hbl_status repair_refined(hbl_mesh_result *out, hbl_diag *d)
{
    hbl_layer *f = &out->refined;
    int64_t n_single = out->layer.n_nodes, nh = f->n_hexes, nn = f->n_nodes;
    uint8_t *bad = hbli_calloc((size_t)(nh > 0 ? nh : 1), 1);
    uint8_t *fixed = hbli_malloc((size_t)(nn > 0 ? nn : 1), 1);
    int32_t *sub = NULL;
    hbl_status st = HBL_OK;
    if (!bad || !fixed) {
        st = hbli_nomem(d, "refined layer repair");
        goto out;
    }
    int64_t n_bad = 0;
    for (int64_t h = 0; h < nh; h++) {
        bad[h] = (uint8_t)hbli_hex_inverted(f->xyz, f->hex_vtx + 8 * h);
        n_bad += bad[h];
    }
    out->report.refined_inverted_split = n_bad;
    if (n_bad == 0) goto out;
    /* free: the sub-nodes of the inverted hexes, then of every hex touching one of them */
    memset(fixed, 1, (size_t)nn);
    uint8_t *touch = hbli_calloc((size_t)nn, 1);
    if (!touch) {
        st = hbli_nomem(d, "refined layer repair");
        goto out;
    }
    for (int64_t h = 0; h < nh; h++)
        if (bad[h])
            for (int c = 0; c < 8; c++) touch[f->hex_vtx[8 * h + c]] = 1;
    /* one more ring of hexes around them (mark 2: reached in this sweep) */
    for (int64_t h = 0; h < nh; h++) {
        int near = 0;
        for (int c = 0; c < 8 && !near; c++) near = touch[f->hex_vtx[8 * h + c]] == 1;
        if (near)
            for (int c = 0; c < 8; c++)
                if (!touch[f->hex_vtx[8 * h + c]]) touch[f->hex_vtx[8 * h + c]] = 2;
    }
    for (int64_t h = 0; h < nh; h++) {
        int near = 0;
        for (int c = 0; c < 8 && !near; c++) near = touch[f->hex_vtx[8 * h + c]];
        if (near)
            for (int c = 0; c < 8; c++) {
                int32_t v = f->hex_vtx[8 * h + c];
                if (v >= n_single) fixed[v] = 0;
            }
    }
    free(touch);
    /* the hexes that hold a free node (bad[] now marks them) */
    int64_t ns = 0;
    for (int64_t h = 0; h < nh; h++) {
        bad[h] = 0;
        for (int c = 0; c < 8 && !bad[h]; c++) bad[h] = !fixed[f->hex_vtx[8 * h + c]];
        ns += bad[h];
    }
    sub = hbli_malloc((size_t)(ns > 0 ? ns : 1) * 8, sizeof(int32_t));
    if (!sub) {
        st = hbli_nomem(d, "refined layer repair");
        goto out;
    }
    for (int64_t h = 0, k = 0; h < nh; h++)
        if (bad[h]) memcpy(sub + 8 * k++, f->hex_vtx + 8 * h, 8 * sizeof(int32_t));
    hbl_untangle_result ur;
    hbl_diag ud = {0};
    hbl_status us = hbl_untangle(nn, f->xyz, fixed, ns, sub, NULL, NULL, &ur, &ud);
    if (us == HBL_ERR_NOMEM || us == HBL_ERR_USAGE || us == HBL_ERR_INPUT) {
        hbli_pass_error(d, &ud);
        st = us;
        goto out;
    }
    hbli_info(d, 1, "layers: %lld sub-hexes inverted by the refinement, %lld after "
              "untangling %lld hexes around them (%lld locked: an inverted corner of fixed "
              "nodes only; %lld problems, %.3f s)",
              (long long)n_bad, (long long)ur.inverted_after, (long long)ns,
              (long long)ur.inverted_locked, (long long)ur.n_problems, ur.seconds);
out:
    free(bad);
    free(fixed);
    free(sub);
    return st;
}

/* Split the placed single layer into o->layers graded ones (refine.c), check them, and
 * make the report describe them. */
static hbl_status refine_stage(hbl_mesh_result *out, const hbl_mesh_options *o, hbl_diag *d)
{
    hbl_report *r = &out->report;
    r->single_hexes = r->hexes;
    r->single_nodes = r->nodes;
    r->single_quality = r->quality;
    r->single_poor_hexes = r->poor_hexes;
    hbl_refine_options ro = {o->layers, r->growth};
    double t = hbli_now();
    hbl_status st = hbl_layer_refine(&out->surface, &out->layer, &ro, &out->refined, d);
    r->t_refine = hbli_now() - t;
    if (st != HBL_OK) return st;
    const hbl_layer *f = &out->refined;
    r->refine_hexes_per_s = r->t_refine > 0 ? (double)f->n_hexes / r->t_refine : NAN;
    if (!o->no_check) {
        t = hbli_now();
        st = hbl_layer_validate_refined(&out->surface, &out->layer, f, &out->refine_check, d);
        r->t_refine_check = hbli_now() - t;
        if (st != HBL_OK) return st;
        r->refined_valid = 1;
        r->coverage = out->refine_check.coverage;
        r->covered_wall_quads = out->refine_check.covered;
    }
    if (!o->no_geometry && !o->geometry.no_untangle) {
        st = repair_refined(out, d);
        if (st != HBL_OK) return st;
    }
    hbl_mesh_hex_quality(f->xyz, f->n_hexes, f->hex_vtx, &r->quality);
    r->poor_hexes = hbli_count_poor_hexes(f, HBL_POOR_SICN);
    r->hexes = f->n_hexes;
    r->nodes = f->n_nodes;
    r->inner_quads = f->n_inner;
    memcpy(r->n_class, f->n_class, sizeof r->n_class);
    if (!o->no_geometry && !o->geometry.no_overlaps) {
        int64_t n = 0;
        int32_t *pairs = NULL;
        st = hbl_layer_overlaps(f, &n, &pairs, d);
        free(pairs);
        if (st != HBL_OK) return st;
        r->refined_overlaps = n;
    }
    st = report_heights(out, o, d);
    if (st != HBL_OK) return st;
    hbli_info(d, 1,
              "layers: %d graded (growth %g), %lld -> %lld hexes, %lld nodes (%.3f s, %.3g "
              "hexes/s), coverage %s%.4g%%, first height %.4g .. %.4g (asked %.4g .. %.4g), "
              "%lld inverted",
              o->layers, r->growth, (long long)r->single_hexes, (long long)f->n_hexes,
              (long long)f->n_nodes, r->t_refine, r->refine_hexes_per_s,
              isfinite(r->coverage) ? "" : "not checked ", 100 * r->coverage,
              r->first_height_min, r->first_height_max, r->first_height_asked_min,
              r->first_height_asked_max, (long long)r->quality.n_inverted);
    if (r->refined_valid && r->coverage < 1)
        hbli_warn(d, "layers: only %lld of %lld wall quads have %d stacked hexes",
                  (long long)r->covered_wall_quads, (long long)out->refine_check.wall_quads,
                  o->layers);
    return HBL_OK;
}

/* The energy the single layer's solve reaches (the domains before --layers raised them,
 * keep[3 ne] from raise_domains), beside the n_e >= 2 one the layers are built from: the
 * price of the graded layers' chord-free disks. A second solve with the same options and
 * budgets; its valences are dropped. */
static hbl_status single_layer_energy(hbl_mesh_result *out, const hbl_valence_options *vo,
                                      const int8_t *keep, hbl_diag *d)
{
    hbl_report *r = &out->report;
    int32_t ne = out->surface.ne;
    hbl_ideal id = out->ideal;
    int8_t *dom = hbli_malloc(3 * (size_t)ne + 1, 1);
    if (!dom) return hbli_nomem(d, "graded layers");
    id.lo = dom;
    id.hi = dom + ne;
    id.nstar = dom + 2 * (int64_t)ne;
    for (int32_t e = 0; e < ne; e++) {
        id.lo[e] = keep[3 * e];
        id.hi[e] = keep[3 * e + 1];
        id.nstar[e] = keep[3 * e + 2];
    }
    hbl_valence_options so = *vo;
    hbl_valences v;
    memset(&v, 0, sizeof v);
    hbl_diag dd;
    memset(&dd, 0, sizeof dd);
    double t = hbli_now();
    hbl_status st = hbl_valences_compute(&out->surface, &id, &so, &v, &dd);
    r->t_single_layer_solve = hbli_now() - t;
    if (st == HBL_OK) {
        r->energy_single_layer = v.energy;
        r->single_layer_subproblems = v.n_sub;
        for (int32_t i = 0; i < v.n_sub; i++) r->single_layer_proved += v.sub[i].proved != 0;
        if (v.n_time_stops > 0) r->reproducible = 0;
        hbli_info(d, 1, "layers: the single layer's solve reaches energy %.6g (%d of %d "
                  "sub-problems proved), the n_e >= 2 one %.6g, %.3f s",
                  v.energy, r->single_layer_proved, v.n_sub, out->valences.energy,
                  r->t_single_layer_solve);
    } else if (st == HBL_ERR_NOMEM) {
        hbli_pass_error(d, &dd);
    } else {
        hbli_warn(d, "layers: the single layer's solve failed: %s", dd.message);
        st = HBL_OK;
    }
    hbl_valences_free(&v);
    free(dom);
    return st;
}

/* ---- the pipeline ------------------------------------------------------------------------- */

static hbl_status run_stages(hbl_mesh_result *out, const hbl_mesh_options *o,
                             hbl_valence_options *vo, hbl_constraints *uc, hbl_diag *d)
{
    hbl_report *r = &out->report;
    const hbl_surface *s = &out->surface;
    double t = hbli_now();
    hbl_status st = hbl_ideal_compute(s, &out->ideal, d);
    if (st != HBL_OK) return st;
    r->t_ideal = hbli_now() - t;
    r->rss_ideal = r->peak_rss = hbl_peak_rss_bytes();
    int8_t *keep = NULL; /* the domains before they are raised */
    if (o->layers > 1) {
        /* graded layers: no valence-1 edge (its hexes would have a chord in D_v) */
        keep = o->extrude ? NULL : hbli_malloc((size_t)s->ne * 3 + 1, 1);
        if (!o->extrude && !keep) return hbli_nomem(d, "graded layers");
        int32_t raised = raise_domains(&out->ideal, s->ne, keep);
        hbli_info(d, 1, "layers: %d graded layers, n_e >= 2 on every edge (%d edge domain%s "
                  "raised from 1)", o->layers, raised, raised == 1 ? "" : "s");
    }
    int32_t features = 0;
    for (int32_t e = 0; e < s->ne; e++) features += out->ideal.nstar[e] != 2;
    hbli_info(d, 1, "ideal valences: %d feature edge%s (n* != 2), %.3f s", features,
              features == 1 ? "" : "s", r->t_ideal);

    if (o->extrude) {
        if (o->n_rules > 0 || o->same_valence_per_curve)
            return hbli_fail(d, HBL_ERR_USAGE, "extrude-with-constraints", 0, 0,
                             "%s: curve constraints need the solver; they cannot be combined "
                             "with the extrusion",
                             r->input);
        t = hbli_now();
        st = extrusion_valences(s, &out->ideal, &out->valences, d);
        r->t_solve = hbli_now() - t;
        r->rss_solve = r->peak_rss = hbl_peak_rss_bytes();
        hbli_info(d, 1, "valences: extrusion, n_e = 2 on all %d edges", s->ne);
    } else {
        st = solve_valences(out, o, vo, uc, d);
        if (st == HBL_OK && keep) st = single_layer_energy(out, vo, keep, d);
    }
    free(keep);
    if (st != HBL_OK) return st;
    report_energy(r, out);
    r->energy_solved = r->energy;
    r->degrade_energy = 0;
    hbli_info(d, 1, "energy (Eq. 4) %.6g, extrusion %.6g (%.1f%% lower), %d edges off n*",
              r->energy, r->energy_extrusion, r->energy_reduction_pct, r->changed_from_nstar);

    /* The comparison needs neither the layer nor the valences (beyond knowing that they
     * are not the extrusion's own): before the layer exists, its peak is not added on top
     * of the layer's (big_mambo_M8_200k: 125 MB, the layer itself) */
    int compare = o->compare_extrusion && !o->no_geometry;
    int self_compare = compare && all_two(&out->valences);
    if (compare && !self_compare) {
        st = compare_extrusion(out, o, d);
        if (st != HBL_OK) return st;
    }

    t = hbli_now();
    st = hbl_layer_build(s, out->valences.n, &out->ideal, &o->layer, &out->layer, d);
    if (st != HBL_OK) return st;
    r->t_layer = hbli_now() - t;
    r->rss_layer = r->peak_rss = hbl_peak_rss_bytes();
    report_layer(r, out);
    hbli_info(d, 1,
              "layer: %lld hexes (extrusion %lld, ideal feature %lld, irregular %lld), %lld nodes, "
              "%d irregular vertices, %.3f s",
              (long long)r->hexes, (long long)r->n_class[HBL_CLASS_EXTRUSION],
              (long long)r->n_class[HBL_CLASS_IDEAL_FEATURE],
              (long long)r->n_class[HBL_CLASS_IRREGULAR], (long long)r->nodes,
              r->irregular_vertices, r->t_layer);

    if (!o->no_check) {
        t = hbli_now();
        st = hbl_layer_validate(s, out->valences.n, &out->layer, d);
        r->t_validate = hbli_now() - t;
        r->rss_validate = r->peak_rss = hbl_peak_rss_bytes();
        r->validated = 1;
        if (st != HBL_OK) return st;
        r->valid = 1;
        hbli_info(d, 1, "validation: the layer is conformal with Q_s, Q_I is closed, %.3f s",
                  r->t_validate);
    }

    if (!o->no_geometry) {
        st = geometry_stage(out, o, vo, d);
        if (st != HBL_OK) return st;
    } else {
        hbl_mesh_hex_quality(out->layer.xyz, out->layer.n_hexes, out->layer.hex_vtx, &r->quality);
    }
    r->wall_min_sicn = hbli_wall_min_sicn(s, &out->layer);
    r->poor_hexes = hbli_count_poor_hexes(&out->layer, HBL_POOR_SICN);

    if (self_compare) {
        /* the solved valences are the extrusion's: its run is this one */
        r->compared = 1;
        r->extrusion_quality = r->quality;
        r->extrusion_overlaps = r->overlaps;
        r->extrusion_hexes = r->hexes;
        r->extrusion_poor_hexes = r->poor_hexes;
        r->t_extrusion = 0;
    }
    if (o->layers > 1) {
        st = refine_stage(out, o, d);
        if (st != HBL_OK) return st;
    }
    /* inverted hexes and overlaps left: hbl_layer_geometry has warned; without the
     * geometry stage the provisional positions are not expected to be good */
    return HBL_OK;
}

/* take: NULL, or soup itself, freed once the surface is built (hbl_mesh_soup_take) */
static hbl_status mesh_soup(const hbl_soup *soup, hbl_soup *take, const char *name,
                            const hbl_mesh_options *opts, hbl_mesh_result *out, hbl_diag *d)
{
    if (!out) return hbli_fail(d, HBL_ERR_USAGE, "usage", 0, 0, "hbl_mesh_soup: out is NULL");
    memset(out, 0, sizeof *out);
    report_init(&out->report, name);
    if (!soup)
        return hbli_fail(d, HBL_ERR_USAGE, "usage", 0, 0, "hbl_mesh_soup: soup is NULL");
    hbl_mesh_options zero;
    memset(&zero, 0, sizeof zero);
    const hbl_mesh_options *o = opts ? opts : &zero;
    hbl_report *r = &out->report;
    /* graded layers: chord-free disks, and the total thickness from the first height */
    hbl_mesh_options lo;
    if (o->layers < 0 || o->layers > HBL_MAX_LAYERS || !(o->growth >= 0) || !isfinite(o->growth) ||
        !(o->first_height >= 0) || !isfinite(o->first_height))
        return hbli_fail(d, HBL_ERR_USAGE, "bad-layers", 0, 0,
                         "hbl_mesh_soup: layers %d (0..%d), growth %g (>= 0), first height %g "
                         "(>= 0)", o->layers, HBL_MAX_LAYERS, o->growth, o->first_height);
    if (o->layers > 1) {
        lo = *o;
        lo.layer.chord_free = 1;
        r->layers = o->layers;
        r->growth = o->growth > 0 ? o->growth : 1.2;
        lo.growth = r->growth;
        if (o->first_height > 0) {
            if (o->geometry.thickness > 0 || o->geometry.thickness_ratio > 0)
                return hbli_fail(d, HBL_ERR_USAGE, "bad-layers", 0, 0,
                                 "hbl_mesh_soup: a first height and a total thickness (or "
                                 "thickness ratio) both given: give one");
            lo.geometry.thickness = o->first_height / hbl_layer_fraction(o->layers, r->growth, 1);
            r->first_height_asked = o->first_height;
        }
        o = &lo;
    } else if (o->first_height > 0) {
        if (o->geometry.thickness > 0 || o->geometry.thickness_ratio > 0)
            return hbli_fail(d, HBL_ERR_USAGE, "bad-layers", 0, 0,
                             "hbl_mesh_soup: a first height and a total thickness (or "
                             "thickness ratio) both given: give one");
        /* one layer: its first height is its thickness */
        lo = *o;
        lo.geometry.thickness = o->first_height;
        r->first_height_asked = o->first_height;
        o = &lo;
    }
    r->extrude = o->extrude != 0;
    int64_t warnings0 = d ? d->n_warnings : 0;
    double t0 = hbli_now(), c0 = cpu_now();
    hbl_status st = hbl_surface_build(soup, name, &out->surface, d);
    hbl_soup_free(take); /* the surface has what the rest needs */
    if (st == HBL_OK && !o->allow_self_intersections) {
        out->crossing_face = hbli_calloc((size_t)out->surface.nf + 1, 1);
        st = out->crossing_face
                 ? hbli_surface_self_intersections(&out->surface, name, out->crossing_face,
                                                   &o->parallel, d)
                 : hbli_nomem(d, "self-intersection test");
    }
    r->t_surface = hbli_now() - t0;
    r->rss_surface = r->peak_rss = hbl_peak_rss_bytes();
    if (st == HBL_OK) {
        const hbl_surface *s = &out->surface;
        r->surface_vertices = s->nv;
        r->surface_edges = s->ne;
        r->surface_faces = s->nf;
        r->surface_components = s->n_comp;
        hbli_info(d, 1,
                  "surface: %d vertices, %d edges, %d faces, %d component%s (%lld points merged, "
                  "%lld faces flipped), %.3f s",
                  s->nv, s->ne, s->nf, s->n_comp, s->n_comp == 1 ? "" : "s",
                  (long long)s->n_merged, (long long)s->n_flipped, r->t_surface);
        hbl_valence_options vo = o->valences;
        hbl_constraints uc;
        memset(&uc, 0, sizeof uc);
        st = run_stages(out, o, &vo, &uc, d);
        hbl_constraints_free(&uc);
    }
    r->t_total = hbli_now() - t0;
    r->cpu_total = cpu_now() - c0;
    r->warnings = (d ? d->n_warnings : 0) - warnings0;
    return st;
}

hbl_status hbl_mesh_soup(const hbl_soup *soup, const char *name, const hbl_mesh_options *opts,
                         hbl_mesh_result *out, hbl_diag *d)
{
    return mesh_soup(soup, NULL, name, opts, out, d);
}

hbl_status hbl_mesh_soup_take(hbl_soup *soup, const char *name, const hbl_mesh_options *opts,
                              hbl_mesh_result *out, hbl_diag *d)
{
    hbl_status st = mesh_soup(soup, soup, name, opts, out, d);
    hbl_soup_free(soup); /* (already done unless the options were refused) */
    return st;
}

hbl_status hbl_mesh_arrays(int64_t n_points, const double *xyz, int64_t n_faces,
                           const int64_t *face_off, const int32_t *face_vtx,
                           const int32_t *face_tag, const hbl_mesh_options *opts,
                           hbl_mesh_result *out, hbl_diag *d)
{
    if (!out) return hbli_fail(d, HBL_ERR_USAGE, "usage", 0, 0, "hbl_mesh_arrays: out is NULL");
    if (n_points < 0 || n_faces < 0 || (n_points > 0 && !xyz) || !face_off ||
        (n_faces > 0 && !face_vtx)) {
        memset(out, 0, sizeof *out);
        report_init(&out->report, "arrays");
        return hbli_fail(d, HBL_ERR_USAGE, "usage", 0, 0,
                         "hbl_mesh_arrays: negative count or missing array");
    }
    /* A view on the caller's arrays: hbl_surface_build copies what it keeps and writes
     * nothing through a const soup. */
    hbl_soup view;
    memset(&view, 0, sizeof view);
    view.n_points = n_points;
    view.xyz = (double *)(uintptr_t)xyz;
    view.n_faces = n_faces;
    view.face_off = (int64_t *)(uintptr_t)face_off;
    view.face_vtx = (int32_t *)(uintptr_t)face_vtx;
    view.face_tag = (int32_t *)(uintptr_t)face_tag;
    return hbl_mesh_soup(&view, "arrays", opts, out, d);
}

void hbl_mesh_result_free(hbl_mesh_result *r)
{
    if (!r) return;
    hbl_surface_free(&r->surface);
    hbl_ideal_free(&r->ideal);
    hbl_valences_free(&r->valences);
    hbl_layer_free(&r->layer);
    hbl_layer_free(&r->refined);
    hbl_geometry_result_free(&r->geometry);
    free(r->report.sub);
    free(r->report.stuck);
    free(r->crossing_face);
    memset(r, 0, sizeof *r);
}

/* ---- the inner surface for a core mesher ------------------------------------------------ */

hbl_status hbl_layer_inner_soup(const hbl_layer *l, hbl_soup *out, hbl_diag *d)
{
    if (!out) return hbli_fail(d, HBL_ERR_USAGE, "usage", 0, 0, "hbl_layer_inner_soup: out is NULL");
    memset(out, 0, sizeof *out);
    if (!l) return hbli_fail(d, HBL_ERR_USAGE, "usage", 0, 0, "hbl_layer_inner_soup: no layer");
    int32_t *map = hbli_malloc((size_t)l->n_nodes, sizeof(int32_t));
    if (!map) return hbli_nomem(d, "inner surface");
    for (int64_t i = 0; i < l->n_nodes; i++) map[i] = -1;
    int32_t np = 0;
    for (int64_t i = 0; i < 4 * l->n_inner; i++)
        if (map[l->inner_vtx[i]] < 0) map[l->inner_vtx[i]] = np++;
    out->n_points = np;
    out->xyz = hbli_malloc((size_t)np * 3, sizeof(double));
    out->n_faces = l->n_inner;
    out->face_off = hbli_malloc((size_t)l->n_inner + 1, sizeof(int64_t));
    out->face_vtx = hbli_malloc((size_t)l->n_inner * 4, sizeof(int32_t));
    out->face_tag = hbli_malloc((size_t)l->n_inner, sizeof(int32_t));
    out->groups = hbli_calloc(1, sizeof(hbl_group));
    if (!out->xyz || !out->face_off || !out->face_vtx || !out->face_tag || !out->groups) {
        free(map);
        hbl_soup_free(out);
        return hbli_nomem(d, "inner surface");
    }
    for (int64_t i = 0; i < l->n_nodes; i++)
        if (map[i] >= 0) memcpy(out->xyz + 3 * (int64_t)map[i], l->xyz + 3 * i, 3 * sizeof(double));
    /* Q_I points out of the layer, i.e. into the free volume: reversed, it points out of
     * that volume as an input surface should. */
    for (int64_t q = 0; q < l->n_inner; q++) {
        out->face_off[q] = 4 * q;
        for (int c = 0; c < 4; c++) out->face_vtx[4 * q + c] = map[l->inner_vtx[4 * q + 3 - c]];
        out->face_tag[q] = 1;
    }
    out->face_off[l->n_inner] = 4 * l->n_inner;
    out->n_groups = 1;
    out->groups[0].dim = 2;
    out->groups[0].tag = 1;
    snprintf(out->groups[0].name, sizeof out->groups[0].name, "bl_top");
    free(map);
    return HBL_OK;
}
