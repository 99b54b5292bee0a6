/*
 * t_cp.c -- the integer solver (cp.c) against exhaustive enumeration.
 *
 * Problems: random polygon systems (random sizes, variables, domains, ideals) and patches
 * of the real sub-problems in ../shared/problems (a connected set of at most 12 unknowns,
 * the other variables fixed). The reference enumerates the product of the domains and
 * checks every polygon with hbl_prop1_realizable; the solver must reach the same optimum
 * with "proved" set, and in all-solutions mode count the same number of feasible
 * assignments, in every propagation and bound mode.
 */
#include "test.h"

#include "hbl_internal.h"
#include "testproblem.h"

#include <dirent.h>
#include <stdint.h>

static uint64_t rng(uint64_t *s)
{
    *s = *s * 6364136223846793005u + 1442695040888963407u;
    return *s >> 33;
}

typedef struct built {
    hbl_problem p;
    int64_t cap;
} built;


/* Exhaustive reference: number of feasible assignments and the minimum cost. */
typedef struct enum_result {
    int64_t feasible;
    double best;
} enum_result;

static enum_result enumerate(const hbl_problem *p)
{
    enum_result r = {0, HUGE_VAL};
    int n[64], buf[64];
    for (int v = 0; v < p->n_vars; v++) n[v] = p->lo[v];
    for (;;) {
        int ok = 1;
        for (int q = 0; q < p->n_polys && ok; q++) {
            int m = (int)(p->poly_off[q + 1] - p->poly_off[q]);
            for (int i = 0; i < m; i++) buf[i] = n[p->poly_var[p->poly_off[q] + i]];
            ok = hbl_prop1_realizable(m, buf);
        }
        if (ok) {
            r.feasible++;
            double c = 0;
            for (int v = 0; v < p->n_vars; v++) c += (n[v] - p->ideal[v]) * (n[v] - p->ideal[v]);
            if (c < r.best) r.best = c;
        }
        int v = 0;
        while (v < p->n_vars && n[v] == p->hi[v]) n[v] = p->lo[v], v++;
        if (v == p->n_vars) break;
        n[v]++;
    }
    return r;
}

static int solution_feasible(const hbl_problem *p, const int8_t *x)
{
    int buf[64];
    for (int v = 0; v < p->n_vars; v++)
        if (x[v] < p->lo[v] || x[v] > p->hi[v]) return 0;
    for (int q = 0; q < p->n_polys; q++) {
        int m = (int)(p->poly_off[q + 1] - p->poly_off[q]);
        if (m > 64) return 0;
        for (int i = 0; i < m; i++) buf[i] = x[p->poly_var[p->poly_off[q] + i]];
        if (!hbl_prop1_realizable(m, buf)) return 0;
    }
    return 1;
}

static double cost_of(const hbl_problem *p, const int8_t *x)
{
    double c = 0;
    for (int v = 0; v < p->n_vars; v++) c += (x[v] - p->ideal[v]) * (x[v] - p->ideal[v]);
    return c;
}

/* Compare one problem in all modes; returns the number of disagreements. */
static int compare_modes(const hbl_problem *p, const char *what, int idx)
{
    enum_result ref = enumerate(p);
    int bad = 0;
    for (int mode = 0; mode < 4; mode++) {
        hbl_cp_options o;
        memset(&o, 0, sizeof o);
        o.time_init = o.time_improve = -1;
        o.propagation = (mode & 1) ? HBL_PROP_PROP1 : HBL_PROP_TABLE;
        o.bound = (mode & 2) ? HBL_BOUND_VAR : HBL_BOUND_POLY;
        hbl_cp_result r;
        hbl_diag d = {0};
        if (hbl_problem_solve(p, &o, &r, &d) != HBL_OK) {
            printf("  %s %d mode %d: %s\n", what, idx, mode, d.message);
            bad++;
            continue;
        }
        int ok = r.proved && r.found == (ref.feasible > 0);
        if (ok && r.found) {
            ok = solution_feasible(p, r.values) && fabs(r.cost - ref.best) < 1e-8 &&
                 fabs(cost_of(p, r.values) - r.cost) < 1e-12;
        }
        if (!ok) {
            printf("  %s %d mode %d: found %d proved %d cost %.9g, enumeration %lld feasible best %.9g\n",
                   what, idx, mode, r.found, r.proved, r.cost, (long long)ref.feasible, ref.best);
            bad++;
        }
        hbl_cp_result_free(&r);
        if (mode >= 2) continue;
        o.all_solutions = 1;
        if (hbl_problem_solve(p, &o, &r, &d) != HBL_OK || r.n_solutions != ref.feasible || !r.proved) {
            printf("  %s %d mode %d: %lld solutions, enumeration %lld\n", what, idx, mode,
                   (long long)r.n_solutions, (long long)ref.feasible);
            bad++;
        }
        hbl_cp_result_free(&r);
    }
    return bad;
}

static int random_problem(uint64_t *s, hbl_problem *p)
{
    int nv = 4 + (int)(rng(s) % 11);  /* 4..14 */
    int np = 1 + (int)(rng(s) % 5);   /* 1..5 */
    int sizes[8], total = 0;
    for (int q = 0; q < np; q++) {
        sizes[q] = 3 + (int)(rng(s) % 4);
        if (sizes[q] > nv) sizes[q] = nv;
        total += sizes[q];
    }
    if (tp_alloc_problem(p, nv, np, total)) return -1;
    int64_t prod = 1;
    for (int v = 0; v < nv; v++) {
        int kind = (int)(rng(s) % 6);
        int lo, hi;
        switch (kind) {
        case 0: lo = 1, hi = 2; break;
        case 1: lo = 2, hi = 3; break;
        case 2: lo = 2, hi = 4; break;
        case 3: lo = 1, hi = 4; break;
        case 4: lo = hi = 1 + (int)(rng(s) % 4); break;
        default: lo = 1 + (int)(rng(s) % 3), hi = lo + 1; break;
        }
        /* keep the enumeration small */
        while (prod * (hi - lo + 1) > 200000 && hi > lo) hi--;
        prod *= hi - lo + 1;
        p->lo[v] = (int8_t)lo;
        p->hi[v] = (int8_t)hi;
        p->ideal[v] = 0.5 + (double)(rng(s) % 4000) / 1000.0;
        p->priority[v] = (int32_t)(rng(s) % 3);
    }
    int at = 0;
    for (int q = 0; q < np; q++) {
        int perm[16];
        for (int v = 0; v < nv; v++) perm[v] = v;
        for (int i = 0; i < sizes[q]; i++) {
            int j = i + (int)(rng(s) % (uint64_t)(nv - i));
            int t = perm[i];
            perm[i] = perm[j];
            perm[j] = t;
            p->poly_var[at++] = perm[i];
        }
        p->poly_off[q + 1] = at;
    }
    return 0;
}

TEST(random_polygons_match_enumeration)
{
    uint64_t s = 0xC0FFEE;
    int bad = 0, n = 0, feasible = 0, infeasible = 0;
    for (int i = 0; i < 250; i++) {
        hbl_problem p;
        if (random_problem(&s, &p)) {
            CHECKF(0, "allocation failed");
            hbl_problem_free(&p);
            return;
        }
        enum_result ref = enumerate(&p);
        if (ref.feasible) feasible++;
        else infeasible++;
        bad += compare_modes(&p, "random", i);
        n++;
        hbl_problem_free(&p);
    }
    CHECKF(bad == 0, "%d disagreements over %d problems", bad, n);
    CHECK(feasible > 50 && infeasible > 10); /* both kinds exercised */
}

/* A connected patch of at most max_unknowns unknowns of a real sub-problem: variables
 * reached from `start` through shared polygons stay free, the rest are fixed (to lo or
 * hi at random); only polygons touching a free variable are kept. */
static int patch_problem(const hbl_problem *src, uint64_t *s, int max_unknowns, hbl_problem *p)
{
    int nv = src->n_vars;
    int *newid = malloc((size_t)nv * sizeof *newid), *queue = malloc((size_t)nv * sizeof *queue);
    if (!newid || !queue) {
        free(newid);
        free(queue);
        return -1;
    }
    for (int v = 0; v < nv; v++) newid[v] = -1;
    int start;
    do start = (int)(rng(s) % (uint64_t)nv);
    while (src->lo[start] == src->hi[start]);
    int nq = 0, head = 0, nfree = 0;
    queue[nq++] = start;
    newid[start] = 0;
    nfree = 1;
    while (head < nq && nfree < max_unknowns) {
        int v = queue[head++];
        for (int q = 0; q < src->n_polys && nfree < max_unknowns; q++) {
            int has = 0;
            for (int64_t j = src->poly_off[q]; j < src->poly_off[q + 1]; j++) has |= src->poly_var[j] == v;
            if (!has) continue;
            for (int64_t j = src->poly_off[q]; j < src->poly_off[q + 1] && nfree < max_unknowns; j++) {
                int w = src->poly_var[j];
                if (newid[w] >= 0 || src->lo[w] == src->hi[w]) continue;
                newid[w] = 0;
                queue[nq++] = w;
                nfree++;
            }
        }
    }
    /* variables: the free ones, then those fixed that share a kept polygon */
    unsigned char *keep = calloc((size_t)src->n_polys + 1, 1);
    int *id = malloc((size_t)nv * sizeof *id);
    if (!keep || !id) {
        free(newid);
        free(queue);
        free(keep);
        free(id);
        return -1;
    }
    int np = 0, n_new = 0;
    int64_t nvp = 0;
    for (int q = 0; q < src->n_polys; q++) {
        for (int64_t j = src->poly_off[q]; j < src->poly_off[q + 1]; j++)
            if (newid[src->poly_var[j]] >= 0) keep[q] = 1;
        if (keep[q]) {
            np++;
            nvp += src->poly_off[q + 1] - src->poly_off[q];
        }
    }
    for (int v = 0; v < nv; v++) id[v] = -1;
    for (int q = 0; q < src->n_polys; q++)
        if (keep[q])
            for (int64_t j = src->poly_off[q]; j < src->poly_off[q + 1]; j++)
                if (id[src->poly_var[j]] < 0) id[src->poly_var[j]] = n_new++;
    int rc = tp_alloc_problem(p, n_new, np, nvp);
    if (rc == 0) {
        for (int v = 0; v < nv; v++) {
            if (id[v] < 0) continue;
            int k = id[v];
            p->ideal[k] = src->ideal[v];
            p->priority[k] = src->priority[v];
            if (newid[v] >= 0) {
                p->lo[k] = src->lo[v];
                p->hi[k] = src->hi[v];
            } else {
                int x = (rng(s) % 4) ? 2 : src->hi[v];
                if (x < src->lo[v] || x > src->hi[v]) x = src->lo[v];
                p->lo[k] = p->hi[k] = (int8_t)x;
            }
        }
        int q2 = 0;
        int64_t at = 0;
        for (int q = 0; q < src->n_polys; q++) {
            if (!keep[q]) continue;
            for (int64_t j = src->poly_off[q]; j < src->poly_off[q + 1]; j++) p->poly_var[at++] = id[src->poly_var[j]];
            p->poly_off[++q2] = at;
        }
    }
    free(newid);
    free(queue);
    free(keep);
    free(id);
    return rc;
}

TEST(patches_of_real_problems_match_enumeration)
{
    char dir[1024];
    snprintf(dir, sizeof dir, "%s/problems", test_shared_dir());
    if (!test_dir_exists(dir)) SKIP("../shared/problems not found");
    const char *files[] = {"s036_pyramid_apex.hblp", "s045_pyramid5_apex.hblp", "s096_egg2x2.hblp",
                           "s207_egg3x2_r3.hblp", "s384_egg5x5.hblp"};
    uint64_t s = 77;
    int bad = 0, n = 0;
    for (size_t f = 0; f < sizeof files / sizeof files[0]; f++) {
        char path[1200];
        snprintf(path, sizeof path, "%s/%s", dir, files[f]);
        hbl_problem src;
        hbl_diag d = {0};
        if (hbl_problem_read(path, &src, &d) != HBL_OK) {
            CHECKF(0, "%s", d.message);
            continue;
        }
        for (int i = 0; i < 14; i++) {
            hbl_problem p;
            if (patch_problem(&src, &s, 8 + (int)(rng(&s) % 5), &p)) {
                CHECKF(0, "allocation failed");
                break;
            }
            bad += compare_modes(&p, files[f], i);
            n++;
            hbl_problem_free(&p);
        }
        hbl_problem_free(&src);
    }
    CHECKF(bad == 0, "%d disagreements over %d patches", bad, n);
    CHECK(n == 70);
}

/* Every assignment of a single polygon of m = 3..8 in 1..4: propagation to a fixpoint
 * accepts exactly what the disk tables accept, in both modes (prop1 mode builds no
 * table from them: its tuples come from Proposition 1 and its bound is per variable
 * here). */
TEST(prop1_encoding_matches_oracle)
{
    int bad = 0, total = 0;
    for (int m = 3; m <= 8; m++) {
        hbl_problem p;
        if (tp_alloc_problem(&p, m, 1, m)) {
            CHECKF(0, "allocation failed");
            hbl_problem_free(&p);
            return;
        }
        for (int i = 0; i < m; i++) {
            p.poly_var[i] = i;
            p.ideal[i] = 2;
        }
        p.poly_off[1] = m;
        int n[8];
        for (int i = 0; i < m; i++) n[i] = 1;
        for (;;) {
            for (int i = 0; i < m; i++) p.lo[i] = p.hi[i] = (int8_t)n[i];
            int want = hbl_disk_realizable(m, n); /* the tables */
            for (int mode = 0; mode < 2; mode++) {
                hbl_cp_options o;
                memset(&o, 0, sizeof o);
                o.all_solutions = 1;
                o.bound = HBL_BOUND_VAR;
                o.propagation = mode ? HBL_PROP_PROP1 : HBL_PROP_TABLE;
                hbl_cp_result r;
                if (hbl_problem_solve(&p, &o, &r, NULL) != HBL_OK || r.n_solutions != want) bad++;
                hbl_cp_result_free(&r);
            }
            total++;
            int i = 0;
            while (i < m && n[i] == 4) n[i++] = 1;
            if (i == m) break;
            n[i]++;
        }
        hbl_problem_free(&p);
    }
    CHECKF(bad == 0, "%d of %d", bad, total);
    CHECK(total == 64 + 256 + 1024 + 4096 + 16384 + 65536);
}

/* Reference figures of ../shared/problems/README.md (Gecode proved these optimal; the
 * Gecode model rounds ideals to 0.01, hence the tolerance). */
TEST(shared_problems_proved_optimal)
{
    struct {
        const char *file;
        double gecode_opt; /* < 0: Gecode did not prove it */
    } cases[] = {
        {"s012_skijump_d1.hblp", 8.4254},  {"s036_pyramid_apex.hblp", 12.2891},
        {"s045_pyramid5_apex.hblp", 13.6732}, {"s052_egg2x1.hblp", 3.5005},
        {"s096_egg2x2.hblp", 8.2324},      {"s132_egg3x2.hblp", 13.3280},
        {"s207_egg3x2_r3.hblp", 19.9939},  {"t1_apex4_ones.hblp", -1},
        {"t2_1222.hblp", -1},              {"t3_12122.hblp", -1},
        {"t1w_apex4_ones_1to4.hblp", -1},  {"t2w_1222_1to4.hblp", -1},
        {"t3w_12122_1to4.hblp", -1},
    };
    char dir[1024];
    snprintf(dir, sizeof dir, "%s/problems", test_shared_dir());
    if (!test_dir_exists(dir)) SKIP("../shared/problems not found");
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char path[1200];
        snprintf(path, sizeof path, "%s/%s", dir, cases[i].file);
        hbl_problem p;
        hbl_diag d = {0};
        if (hbl_problem_read(path, &p, &d) != HBL_OK) {
            CHECKF(0, "%s", d.message);
            continue;
        }
        for (int mode = 0; mode < 2; mode++) {
            hbl_cp_options o;
            memset(&o, 0, sizeof o);
            o.time_init = o.time_improve = -1;
            o.max_nodes = 2000000; /* reproducible; far above what is needed */
            o.propagation = mode ? HBL_PROP_PROP1 : HBL_PROP_TABLE;
            hbl_cp_result r;
            if (hbl_problem_solve(&p, &o, &r, &d) != HBL_OK) {
                CHECKF(0, "%s", d.message);
                continue;
            }
            CHECKF(r.found && r.proved, "%s mode %d", cases[i].file, mode);
            if (r.found) {
                CHECKF(solution_feasible(&p, r.values), "%s", cases[i].file);
                CHECK_NEAR(cost_of(&p, r.values), r.cost, 1e-12);
                if (cases[i].gecode_opt >= 0) CHECK_NEAR(r.cost, cases[i].gecode_opt, 2e-3);
            }
            hbl_cp_result_free(&r);
        }
        hbl_problem_free(&p);
    }
}

TEST(incumbent_and_budgets)
{
    char path[1200];
    snprintf(path, sizeof path, "%s/problems/s384_egg5x5.hblp", test_shared_dir());
    if (!test_file_exists(path)) SKIP("../shared/problems/s384_egg5x5.hblp not found");
    hbl_problem p;
    hbl_diag d = {0};
    if (hbl_problem_read(path, &p, &d) != HBL_OK) {
        CHECKF(0, "%s", d.message);
        return;
    }
    int8_t *two = malloc((size_t)p.n_vars);
    for (int v = 0; v < p.n_vars; v++) two[v] = (int8_t)(p.lo[v] == p.hi[v] ? p.lo[v] : 2);
    hbl_cp_options o;
    memset(&o, 0, sizeof o);
    o.max_nodes = 50;
    o.time_init = o.time_improve = -1;
    o.incumbent = two;
    hbl_cp_result r;
    CHECK(hbl_problem_solve(&p, &o, &r, &d) == HBL_OK);
    CHECK(r.stopped == HBL_STOP_NODES && !r.proved && r.nodes == 50);
    int incumbent_ok = solution_feasible(&p, two);
    if (incumbent_ok) CHECK(r.found && r.cost <= cost_of(&p, two) + 1e-12);
    if (r.found) CHECK(solution_feasible(&p, r.values));
    hbl_cp_result_free(&r);
    /* node budgets are reproducible: same values twice */
    hbl_cp_result r2;
    o.incumbent = NULL;
    o.max_nodes = 3000;
    CHECK(hbl_problem_solve(&p, &o, &r, &d) == HBL_OK);
    CHECK(hbl_problem_solve(&p, &o, &r2, &d) == HBL_OK);
    CHECK(r.found && r2.found && r.cost == r2.cost && r.nodes == r2.nodes);
    if (r.found && r2.found) CHECK(!memcmp(r.values, r2.values, (size_t)p.n_vars));
    hbl_cp_result_free(&r);
    hbl_cp_result_free(&r2);
    free(two);
    hbl_problem_free(&p);
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    RUN(random_polygons_match_enumeration);
    RUN(patches_of_real_problems_match_enumeration);
    RUN(prop1_encoding_matches_oracle);
    RUN(shared_problems_proved_optimal);
    RUN(incumbent_and_budgets);
    TEST_MAIN_END();
}
