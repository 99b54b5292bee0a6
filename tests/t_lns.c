/*
 * t_lns.c -- the large neighbourhood search after the branch and bound (lns.c).
 *
 * Properties: every result is feasible (each polygon checked here with
 * hbl_disk_realizable, a digon by n0 == n1 >= 2, every value in its range), its cost is
 * the sum recomputed here, never above the branch and bound phase it started from, never
 * below the optimum found by exhaustive enumeration on tiny problems, and equal to it when
 * the result says proved (or when the budget lets the final whole-problem search finish).
 * Node budgets only (time_improve < 0), so the runs are reproducible, which is checked too.
 * On ../shared/problems (SKIP if absent): feasible, not worse than the branch and bound
 * phase, and equal to the authors' proved optima of ../shared/problems/README.md when
 * proved. On a few corpus meshes: the energy with LNS is not above the energy without.
 */
#include "test.h"

#include "hbl_internal.h"
#include "testproblem.h"

#include <stdint.h>

static uint64_t rng(uint64_t *s)
{
    *s = *s * 6364136223846793005u + 1442695040888963407u;
    return *s >> 33;
}


static int poly_ok(int m, const int *n)
{
    if (m == 2) return n[0] == n[1] && n[0] >= 2;
    return hbl_disk_realizable(m, n);
}

static int feasible(const hbl_problem *p, const int8_t *x)
{
    int buf[HBLI_P1_MAX_M];
    for (int32_t v = 0; v < p->n_vars; v++)
        if (x[v] < p->lo[v] || x[v] > p->hi[v]) return 0;
    for (int32_t q = 0; q < p->n_polys; q++) {
        int m = (int)(p->poly_off[q + 1] - p->poly_off[q]);
        if (m > HBLI_P1_MAX_M) return 0;
        for (int i = 0; i < m; i++) buf[i] = x[p->poly_var[p->poly_off[q] + i]];
        if (!poly_ok(m, buf)) return 0;
    }
    return 1;
}

static double cost_of(const hbl_problem *p, const int8_t *x)
{
    double c = 0;
    for (int32_t v = 0; v < p->n_vars; v++) {
        double dx = x[v] - p->ideal[v];
        c += (p->weight ? p->weight[v] : 1.0) * dx * dx;
    }
    return c;
}

/* Exhaustive minimum (HUGE_VAL if infeasible); the dearest feasible assignment into
 * worst[] (a start that leaves the search everything to do). */
static double enumerate_best(const hbl_problem *p, int8_t *worst)
{
    int8_t n[64];
    double best = HUGE_VAL, top = -1;
    for (int v = 0; v < p->n_vars; v++) n[v] = p->lo[v];
    for (;;) {
        if (feasible(p, n)) {
            double c = cost_of(p, n);
            if (c < best) best = c;
            if (c > top) {
                top = c;
                memcpy(worst, n, (size_t)p->n_vars);
            }
        }
        int v = 0;
        while (v < p->n_vars && n[v] == p->hi[v]) n[v] = p->lo[v], v++;
        if (v == p->n_vars) break;
        n[v]++;
    }
    return best;
}

/* A strip of polygons along a random chain of variables: consecutive polygons share
 * variables, so neighbourhoods of a few variables leave most of the problem fixed. */
static int chain_problem(uint64_t *s, hbl_problem *p)
{
    int nv = 8 + (int)(rng(s) % 6); /* 8..13 */
    int np = 3 + (int)(rng(s) % 5); /* 3..7 */
    int sizes[8], total = 0;
    for (int q = 0; q < np; q++) {
        sizes[q] = 3 + (int)(rng(s) % 4);
        total += sizes[q];
    }
    if (tp_alloc_problem(p, nv, np, total)) return -1;
    int64_t prod = 1;
    for (int v = 0; v < nv; v++) {
        int lo = 1 + (int)(rng(s) % 2), hi = lo + 1 + (int)(rng(s) % 2);
        if (rng(s) % 5 == 0) hi = lo;
        while (prod * (hi - lo + 1) > 300000 && hi > lo) hi--;
        prod *= hi - lo + 1;
        p->lo[v] = (int8_t)lo;
        p->hi[v] = (int8_t)hi;
        p->ideal[v] = 0.6 + (double)(rng(s) % 3200) / 1000.0;
        p->priority[v] = (int32_t)(rng(s) % 2);
    }
    int at = 0;
    for (int q = 0; q < np; q++) {
        int start = (int)(((int64_t)q * nv) / np), used[16] = {0};
        for (int i = 0; i < sizes[q]; i++) {
            int v = (start + i + (int)(rng(s) % 2)) % nv;
            while (used[v]) v = (v + 1) % nv;
            used[v] = 1;
            p->poly_var[at++] = v;
        }
        p->poly_off[q + 1] = at;
    }
    return 0;
}

static void node_options(hbl_cp_options *o, int64_t nodes)
{
    memset(o, 0, sizeof *o);
    o->time_init = 30;
    o->time_improve = -1;
    o->max_nodes = nodes;
}

/* Small neighbourhoods even on tiny problems, so that the LNS loop itself runs. */
static void tiny_params(hbli_lns_params *prm)
{
    hbli_lns_defaults(prm);
    prm->k0 = 2;
    prm->nodes = 3;
    prm->min_free = 0;
    prm->bb_share = 0; /* from the given incumbent: a first B&B proves most of them */
}

/* Check one LNS result against the problem and its B&B phase; returns the failures. */
static int check_result(const hbl_problem *p, const hbl_cp_result *r, const hbli_lns_stats *st,
                        double best, const char *what, int idx)
{
    if (!r->found) {
        if (best == HUGE_VAL) return 0;
        printf("  %s %d: not found, enumeration best %.9g\n", what, idx, best);
        return 1;
    }
    int ok = feasible(p, r->values) && fabs(cost_of(p, r->values) - r->cost) < 1e-9 &&
             r->cost <= st->cost_bb + 1e-12 && r->cost >= best - 1e-9;
    if (ok && r->proved) ok = fabs(r->cost - best) < 1e-9;
    if (!ok)
        printf("  %s %d: feasible %d cost %.9g (recomputed %.9g) bb %.9g best %.9g proved %d\n",
               what, idx, feasible(p, r->values), r->cost, cost_of(p, r->values), st->cost_bb,
               best, r->proved);
    return !ok;
}

TEST(tiny_problems_against_enumeration)
{
    uint64_t s = 0x15A5EED;
    int bad = 0, n = 0, lns_ran = 0, improved = 0, proved = 0;
    for (int i = 0; i < 150; i++) {
        hbl_problem p;
        if (chain_problem(&s, &p)) {
            CHECKF(0, "allocation failed");
            hbl_problem_free(&p);
            return;
        }
        int8_t worst[64];
        double best = enumerate_best(&p, worst);
        if (best == HUGE_VAL) {
            hbl_problem_free(&p);
            continue;
        }
        hbli_lns_params prm;
        tiny_params(&prm);
        /* a small budget (the LNS loop does most of the work) and a large one (the final
         * whole-problem search must then finish and prove the optimum) */
        for (int big = 0; big < 2; big++) {
            hbl_cp_options o;
            node_options(&o, big ? 1000000 : 100);
            o.incumbent = worst;
            hbl_cp_result r;
            hbli_lns_stats st;
            hbl_diag d = {0};
            if (hbli_lns_solve(&p, &o, &prm, &r, &st, &d) != HBL_OK) {
                CHECKF(0, "problem %d: %s", i, d.message);
                continue;
            }
            bad += check_result(&p, &r, &st, best, big ? "tiny/big" : "tiny", i);
            if (big && r.found && !r.proved) {
                printf("  tiny/big %d: not proved with a budget of 1e6 nodes\n", i);
                bad++;
            }
            lns_ran += st.neighbourhoods > 0;
            improved += st.improvements > 0;
            proved += r.proved;
            hbl_cp_result_free(&r);
        }
        n++;
        hbl_problem_free(&p);
    }
    CHECKF(bad == 0, "%d of %d tiny problems disagree", bad, n);
    /* the property checks above mean something only if the loop ran and moved */
    CHECKF(lns_ran > 50, "LNS ran on %d runs only", lns_ran);
    CHECKF(proved > 0, "no run proved");
    printf("  tiny: %d problems, LNS ran %d times, improved %d, proved %d\n", n, lns_ran, improved,
           proved);
}

TEST(node_budgets_are_reproducible)
{
    uint64_t s = 0xD5;
    for (int i = 0; i < 30; i++) {
        hbl_problem p;
        if (chain_problem(&s, &p)) {
            CHECKF(0, "allocation failed");
            hbl_problem_free(&p);
            return;
        }
        int8_t worst[64];
        if (enumerate_best(&p, worst) == HUGE_VAL) {
            hbl_problem_free(&p);
            continue;
        }
        hbli_lns_params prm;
        tiny_params(&prm);
        hbl_cp_options o;
        node_options(&o, 60);
        o.incumbent = worst;
        hbl_cp_result a, b;
        hbli_lns_stats sa, sb;
        hbl_diag d = {0};
        CHECK(hbli_lns_solve(&p, &o, &prm, &a, &sa, &d) == HBL_OK);
        CHECK(hbli_lns_solve(&p, &o, &prm, &b, &sb, &d) == HBL_OK);
        CHECK(a.found == b.found && a.proved == b.proved && a.nodes == b.nodes);
        CHECK(sa.neighbourhoods == sb.neighbourhoods && sa.improvements == sb.improvements);
        if (a.found && b.found) CHECK(!memcmp(a.values, b.values, (size_t)p.n_vars));
        hbl_cp_result_free(&a);
        hbl_cp_result_free(&b);
        hbl_problem_free(&p);
    }
}

/* The authors' proved optima (../shared/problems/README.md), 0 where not proved. */
static double reference_optimum(const char *name)
{
    static const struct {
        const char *name;
        double cost;
    } ref[] = {{"s012_skijump_d1", 8.4254}, {"s036_pyramid_apex", 12.2891},
               {"s045_pyramid5_apex", 13.6732}, {"s052_egg2x1", 3.5005},
               {"s096_egg2x2", 8.2324}, {"s132_egg3x2", 13.3280}};
    for (size_t i = 0; i < sizeof ref / sizeof ref[0]; i++)
        if (!strncmp(name, ref[i].name, strlen(ref[i].name))) return ref[i].cost;
    return 0;
}

TEST(shared_problems)
{
    char dir[4096];
    snprintf(dir, sizeof dir, "%s/problems", test_shared_dir());
    if (!test_dir_exists(dir)) SKIP("../shared/problems not found");
    static const char *names[] = {"s012_skijump_d1", "s036_pyramid_apex", "s045_pyramid5_apex",
                                  "s052_egg2x1", "s096_egg2x2", "s132_egg3x2",
                                  "s207_egg3x2_r3", "s384_egg5x5"};
    int tested = 0, lns_ran = 0;
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        char path[4200];
        snprintf(path, sizeof path, "%s/%s.hblp", dir, names[i]);
        hbl_problem p;
        hbl_diag d = {0};
        if (hbl_problem_read(path, &p, &d) != HBL_OK) {
            CHECKF(0, "%s: %s", names[i], d.message);
            continue;
        }
        int8_t *start = malloc((size_t)p.n_vars + 1);
        if (!start) {
            CHECKF(0, "allocation failed");
            hbl_problem_free(&p);
            continue;
        }
        /* the default parameters, and small neighbourhoods from a given start, which make
         * the loop run */
        for (int small = 0; small < 2; small++) {
            hbli_lns_params prm;
            hbli_lns_defaults(&prm);
            if (small) {
                prm.k0 = 6;
                prm.nodes = 50;
                prm.min_free = 0;
                prm.bb_share = 0;
            }
            hbl_cp_options o;
            node_options(&o, small ? 20000 : 6000);
            if (small) {
                /* start: a short branch and bound (few nodes, reproducible) */
                hbl_cp_options o1;
                node_options(&o1, 600);
                hbl_cp_result r1;
                if (hbl_problem_solve(&p, &o1, &r1, &d) != HBL_OK || !r1.found) {
                    CHECKF(0, "%s: no start in 600 nodes", names[i]);
                    hbl_cp_result_free(&r1);
                    continue;
                }
                memcpy(start, r1.values, (size_t)p.n_vars);
                hbl_cp_result_free(&r1);
                o.incumbent = start;
            }
            hbl_cp_result r, r2;
            hbli_lns_stats st, st2;
            if (hbli_lns_solve(&p, &o, &prm, &r, &st, &d) != HBL_OK) {
                CHECKF(0, "%s: %s", names[i], d.message);
                continue;
            }
            CHECKF(r.found, "%s: nothing found", names[i]);
            if (r.found) {
                CHECKF(feasible(&p, r.values), "%s: infeasible result", names[i]);
                CHECKF(fabs(cost_of(&p, r.values) - r.cost) < 1e-9, "%s: cost %.9g, recomputed %.9g",
                       names[i], r.cost, cost_of(&p, r.values));
                CHECKF(r.cost <= st.cost_bb + 1e-12, "%s: LNS %.9g above its B&B phase %.9g",
                       names[i], r.cost, st.cost_bb);
                double ref = reference_optimum(names[i]);
                if (r.proved && ref > 0)
                    CHECKF(fabs(r.cost - ref) < 1e-3, "%s: proved %.6f, reference optimum %.4f",
                           names[i], r.cost, ref);
            }
            lns_ran += st.neighbourhoods > 0;
            /* same input, same output */
            if (hbli_lns_solve(&p, &o, &prm, &r2, &st2, &d) == HBL_OK && r.found && r2.found)
                CHECKF(r.cost == r2.cost && !memcmp(r.values, r2.values, (size_t)p.n_vars),
                       "%s: two runs differ", names[i]);
            hbl_cp_result_free(&r);
            hbl_cp_result_free(&r2);
        }
        tested++;
        free(start);
        hbl_problem_free(&p);
    }
    CHECKF(tested == 8, "%d of 8 problems tested", tested);
    CHECKF(lns_ran >= 2, "the LNS loop ran on %d runs only", lns_ran);
    printf("  shared: the LNS loop ran on %d of 16 runs (the others were proved first)\n", lns_ran);
}

/* Energy with and without LNS on corpus meshes, node budgets (reproducible). */
static int corpus_energies(const char *path, double *with, double *without, int *checked)
{
    hbl_soup soup;
    hbl_diag d = {0};
    if (hbl_read(path, HBL_FMT_AUTO, &soup, &d) != HBL_OK) return -1;
    hbl_surface s;
    if (hbl_surface_build(&soup, path, &s, &d) != HBL_OK) {
        hbl_soup_free(&soup);
        return -1;
    }
    hbl_soup_free(&soup);
    hbl_ideal id;
    if (hbl_ideal_compute(&s, &id, &d) != HBL_OK) {
        hbl_surface_free(&s);
        return -1;
    }
    int rc = 0;
    *checked = 0;
    for (int no = 0; no < 2 && rc == 0; no++) {
        hbl_valence_options o;
        memset(&o, 0, sizeof o);
        o.cp.time_improve = -1;
        o.cp.max_nodes = 6000;
        o.no_lns = no;
        o.no_exact = 1; /* LNS against the branch and bound alone, not the exact method */
        hbl_valences v;
        if (hbl_valences_compute(&s, &id, &o, &v, &d) != HBL_OK) {
            rc = -1;
            break;
        }
        if (no) *without = v.energy;
        else *with = v.energy;
        int32_t bad = 0;
        for (int32_t x = 0; x < s.nv; x++) bad += !hbli_vertex_realizable(&s, v.n, x);
        if (bad) rc = -2;
        for (int32_t k = 0; k < v.n_sub && !no; k++) *checked += v.sub[k].lns_neighbourhoods > 0;
        hbl_valences_free(&v);
    }
    hbl_ideal_free(&id);
    hbl_surface_free(&s);
    return rc;
}

TEST(corpus_energy_not_above_plain_bb)
{
    char dir[4096];
    snprintf(dir, sizeof dir, "%s/corpus", test_shared_dir());
    if (!test_dir_exists(dir)) SKIP("../shared/corpus not found");
    static const char *meshes[] = {"own_pyramid.msh", "own_skijump.msh", "hexme_n13_acute_line.msh"};
    int ran = 0;
    for (size_t i = 0; i < sizeof meshes / sizeof meshes[0]; i++) {
        char path[4200];
        snprintf(path, sizeof path, "%s/%s", dir, meshes[i]);
        if (!test_file_exists(path)) {
            printf("  %s not found\n", meshes[i]);
            continue;
        }
        double with = 0, without = 0;
        int checked = 0;
        int rc = corpus_energies(path, &with, &without, &checked);
        CHECKF(rc == 0, "%s: %s", meshes[i], rc == -2 ? "unrealizable vertex" : "failed");
        if (rc) continue;
        CHECKF(with <= without + 1e-9, "%s: energy with LNS %.6f, without %.6f", meshes[i], with,
               without);
        printf("  %s: energy %.6f with LNS, %.6f without (%d sub-problems searched by LNS)\n",
               meshes[i], with, without, checked);
        ran += checked > 0;
    }
    CHECKF(ran > 0, "LNS ran on none of the meshes");
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    RUN(tiny_problems_against_enumeration);
    RUN(node_budgets_are_reproducible);
    RUN(shared_problems);
    RUN(corpus_energy_not_above_plain_bb);
    TEST_MAIN_END();
}
