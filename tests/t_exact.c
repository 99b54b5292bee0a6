/*
 * t_exact.c -- the exact method (exact.c) against exhaustive enumeration and against the
 * branch and bound's proved optima.
 *
 * Problems: random polygon systems (random sizes, variables, domains, ideals, weights),
 * patches of the real sub-problems of ../shared/problems (a ball of at most 12 unknowns
 * around a variable, the others fixed to the exact optimum of the whole problem, so that
 * the patch is feasible), and the whole files of ../shared/problems and bench/problems.
 * Properties: same optimum as the enumeration (or infeasibility proved), proved set,
 * values feasible and costing what is reported, bound = cost, the branch and bound's
 * bound never above the optimum, the same bytes on a second run, a declined problem
 * (too wide) reported as such with nothing found.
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

static double var_cost(const hbl_problem *p, int v, int a)
{
    double dx = a - p->ideal[v];
    return p->weight ? p->weight[v] * (dx * dx) : dx * dx; /* as the solvers sum it */
}

static double cost_of(const hbl_problem *p, const int8_t *x)
{
    double c = 0;
    for (int v = 0; v < p->n_vars; v++) c += var_cost(p, v, x[v]);
    return c;
}

/* Proposition 1 (prop1.c) as the oracle, not the tables exact.c reads. */
static int feasible(const hbl_problem *p, const int8_t *x)
{
    int buf[64];
    for (int v = 0; v < p->n_vars; v++)
        if (x[v] < p->lo[v] || x[v] > p->hi[v]) return 0;
    for (int q = 0; q < p->n_polys; q++) {
        int m = (int)(p->poly_off[q + 1] - p->poly_off[q]);
        for (int i = 0; i < m; i++) buf[i] = x[p->poly_var[p->poly_off[q] + i]];
        if (m == 2 ? !(buf[0] == buf[1] && buf[0] >= 2) : !hbl_prop1_realizable(m, buf)) return 0;
    }
    return 1;
}

/* Minimum cost over the product of the domains (HUGE_VAL: infeasible; -1: no memory). */
static double enumerate(const hbl_problem *p)
{
    double best = HUGE_VAL;
    int8_t *x = malloc((size_t)p->n_vars + 1);
    if (!x) return -1;
    for (int v = 0; v < p->n_vars; v++) x[v] = p->lo[v];
    for (;;) {
        if (feasible(p, x)) {
            double c = cost_of(p, x);
            if (c < best) best = c;
        }
        int v = 0;
        while (v < p->n_vars && x[v] == p->hi[v]) x[v] = p->lo[v], v++;
        if (v == p->n_vars) break;
        x[v]++;
    }
    free(x);
    return best;
}

/* Solve twice; check the result against ref (HUGE_VAL: infeasible) and the two runs
 * against each other bit for bit. Returns the number of failed properties. */
static int check_exact(const hbl_problem *p, double ref, const char *what, int idx)
{
    hbl_cp_result a, b;
    hbl_diag d = {0};
    if (hbl_problem_solve_exact(p, NULL, &a, NULL, &d) != HBL_OK) {
        printf("  %s %d: %s\n", what, idx, d.message);
        return 1;
    }
    if (hbl_problem_solve_exact(p, NULL, &b, NULL, &d) != HBL_OK) {
        hbl_cp_result_free(&a);
        return 1;
    }
    int bad = 0;
    if (!a.proved || a.stopped != HBL_STOP_NONE) bad++;
    if (a.found != (ref < HUGE_VAL)) bad++;
    if (a.found) {
        if (!feasible(p, a.values) || fabs(a.cost - ref) > 1e-9 || a.cost != cost_of(p, a.values) ||
            a.bound != a.cost)
            bad++;
    } else if (a.bound != HUGE_VAL) {
        bad++;
    }
    if (a.found != b.found || memcmp(&a.cost, &b.cost, sizeof a.cost) ||
        (a.found && memcmp(a.values, b.values, (size_t)p->n_vars)))
        bad++;
    if (bad)
        printf("  %s %d: found %d proved %d cost %.12g bound %.12g, enumeration %.12g\n", what,
               idx, a.found, a.proved, a.cost, a.bound, ref);
    hbl_cp_result_free(&a);
    hbl_cp_result_free(&b);
    return bad;
}

static int random_problem(uint64_t *s, hbl_problem *p)
{
    int nv = 4 + (int)(rng(s) % 11); /* 4..14 */
    int np = 1 + (int)(rng(s) % 6);  /* 1..6 */
    int sizes[8], total = 0;
    for (int q = 0; q < np; q++) {
        sizes[q] = 2 + (int)(rng(s) % 6); /* digons too */
        if (sizes[q] > nv) sizes[q] = nv;
        total += sizes[q];
    }
    if (tp_alloc_problem(p, nv, np, total)) return -1;
    if (rng(s) % 3 == 0 && !(p->weight = calloc((size_t)nv, sizeof *p->weight))) return -1;
    int64_t prod = 1;
    for (int v = 0; v < nv; v++) {
        int lo = 1 + (int)(rng(s) % 4), hi = lo + (int)(rng(s) % 3);
        if (hi > 4) hi = 4;
        while (prod * (hi - lo + 1) > 100000 && hi > lo) hi--;
        prod *= hi - lo + 1;
        p->lo[v] = (int8_t)lo;
        p->hi[v] = (int8_t)hi;
        p->ideal[v] = 0.5 + (double)(rng(s) % 4000) / 1000.0;
        if (p->weight) p->weight[v] = (double)(1 + rng(s) % 4);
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

TEST(random_problems_match_enumeration)
{
    uint64_t s = 0xE4AC7;
    int bad = 0, n = 0, nfeas = 0, ninf = 0;
    for (int i = 0; i < 400; i++) {
        hbl_problem p;
        if (random_problem(&s, &p)) {
            CHECKF(0, "allocation failed");
            hbl_problem_free(&p);
            return;
        }
        double ref = enumerate(&p);
        if (ref < HUGE_VAL) nfeas++;
        else ninf++;
        bad += check_exact(&p, ref, "random", i) != 0;
        n++;
        hbl_problem_free(&p);
    }
    CHECKF(bad == 0, "%d disagreements over %d problems", bad, n);
    CHECKF(nfeas > 100 && ninf > 20, "feasible %d, infeasible %d: both kinds", nfeas, ninf);
}

/* The branch and bound's bound, whatever its budget, is never above the optimum. */
TEST(bb_bound_below_optimum)
{
    uint64_t s = 0xB0B;
    int bad = 0, n = 0;
    for (int i = 0; i < 200; i++) {
        hbl_problem p;
        if (random_problem(&s, &p)) {
            CHECKF(0, "allocation failed");
            hbl_problem_free(&p);
            return;
        }
        double ref = enumerate(&p);
        for (int64_t nodes = 1; nodes <= 64; nodes *= 4) {
            hbl_cp_options o;
            memset(&o, 0, sizeof o);
            o.max_nodes = nodes;
            o.time_init = o.time_improve = -1;
            hbl_cp_result r;
            hbl_diag d = {0};
            if (hbl_problem_solve(&p, &o, &r, &d) != HBL_OK) {
                bad++;
                continue;
            }
            n++;
            if (r.bound > ref + 1e-9 || (r.found && r.bound > r.cost + 1e-9) ||
                (r.proved && r.found && r.bound != r.cost)) {
                printf("  problem %d nodes %lld: bound %.12g cost %.12g optimum %.12g\n", i,
                       (long long)nodes, r.bound, r.cost, ref);
                bad++;
            }
            hbl_cp_result_free(&r);
        }
        hbl_problem_free(&p);
    }
    CHECKF(bad == 0, "%d of %d", bad, n);
}

static int read_problem(const char *path, hbl_problem *p)
{
    hbl_diag d = {0};
    if (hbl_problem_read(path, p, &d) == HBL_OK) return 0;
    printf("  %s\n", d.message);
    return -1;
}

/* A copy of src with the variables outside a ball of at most k unknowns (grown through
 * shared polygons from a random unknown) fixed to x. */
static int patch(const hbl_problem *src, const int8_t *x, uint64_t *s, int k, hbl_problem *p)
{
    int nv = src->n_vars;
    int64_t nvp = src->poly_off[src->n_polys];
    if (tp_alloc_problem(p, nv, src->n_polys, nvp)) return -1;
    memcpy(p->ideal, src->ideal, (size_t)nv * sizeof *p->ideal);
    memcpy(p->poly_off, src->poly_off, ((size_t)src->n_polys + 1) * sizeof *p->poly_off);
    memcpy(p->poly_var, src->poly_var, (size_t)nvp * sizeof *p->poly_var);
    unsigned char *in = calloc((size_t)nv, 1);
    int *queue = malloc((size_t)nv * sizeof *queue);
    if (!in || !queue) {
        free(in);
        free(queue);
        return -1;
    }
    int start;
    do start = (int)(rng(s) % (uint64_t)nv);
    while (src->lo[start] == src->hi[start]);
    int nq = 0, head = 0;
    queue[nq++] = start;
    in[start] = 1;
    while (head < nq && nq < k) {
        int v = queue[head++];
        for (int q = 0; q < src->n_polys && nq < k; q++) {
            int has = 0;
            for (int64_t j = src->poly_off[q]; j < src->poly_off[q + 1]; j++) has |= src->poly_var[j] == v;
            for (int64_t j = src->poly_off[q]; has && j < src->poly_off[q + 1] && nq < k; j++) {
                int w = src->poly_var[j];
                if (in[w] || src->lo[w] == src->hi[w]) continue;
                in[w] = 1;
                queue[nq++] = w;
            }
        }
    }
    for (int v = 0; v < nv; v++) {
        p->lo[v] = in[v] ? src->lo[v] : x[v];
        p->hi[v] = in[v] ? src->hi[v] : x[v];
    }
    free(in);
    free(queue);
    return 0;
}

/* Enumeration over the unknowns of a patch only (the fixed variables have one value). */
TEST(patches_of_real_problems_match_enumeration)
{
    char dir[1024];
    snprintf(dir, sizeof dir, "%s/problems", test_shared_dir());
    if (!test_dir_exists(dir)) SKIP("../shared/problems not found");
    const char *files[] = {"s036_pyramid_apex.hblp", "s096_egg2x2.hblp", "s207_egg3x2_r3.hblp"};
    uint64_t s = 99;
    int bad = 0, n = 0;
    for (size_t f = 0; f < sizeof files / sizeof files[0]; f++) {
        char path[1200];
        snprintf(path, sizeof path, "%s/%s", dir, files[f]);
        hbl_problem src;
        if (read_problem(path, &src)) {
            CHECKF(0, "%s", path);
            continue;
        }
        hbl_cp_result whole;
        hbl_diag d = {0};
        if (hbl_problem_solve_exact(&src, NULL, &whole, NULL, &d) != HBL_OK || !whole.found) {
            CHECKF(0, "%s: no exact solution", files[f]);
            hbl_problem_free(&src);
            continue;
        }
        for (int i = 0; i < 10; i++) {
            hbl_problem p;
            if (patch(&src, whole.values, &s, 8 + (int)(rng(&s) % 5), &p)) {
                CHECKF(0, "allocation failed");
                hbl_problem_free(&p);
                break;
            }
            double ref = enumerate(&p);
            bad += check_exact(&p, ref, files[f], i) != 0;
            /* the optimum of a patch around the whole optimum is at most its cost */
            CHECK(ref <= whole.cost + 1e-9);
            n++;
            hbl_problem_free(&p);
        }
        hbl_cp_result_free(&whole);
        hbl_problem_free(&src);
    }
    CHECKF(bad == 0, "%d disagreements over %d patches", bad, n);
    CHECK(n == 30);
}

/* On every file of dir: where the branch and bound proves (under a node budget, so the
 * test does not depend on the clock), the exact method proves the same optimum; where it
 * does not, the exact optimum is at most its cost and its bound at most the exact
 * optimum. Declined problems: nothing found, the branch and bound's bound below its
 * cost. Returns the files compared. */
static int compare_dir(const char *dir, const char *const *files, size_t nfiles, int64_t nodes,
                       int *n_exact)
{
    int n = 0;
    for (size_t f = 0; f < nfiles; f++) {
        char path[1200];
        snprintf(path, sizeof path, "%s/%s", dir, files[f]);
        hbl_problem p;
        if (read_problem(path, &p)) {
            CHECKF(0, "%s", path);
            continue;
        }
        hbl_cp_options o;
        memset(&o, 0, sizeof o);
        o.time_init = o.time_improve = -1;
        o.max_nodes = nodes;
        hbl_cp_result bb, ex;
        hbl_diag d = {0};
        hbl_exact_stats es;
        if (hbl_problem_solve(&p, &o, &bb, &d) != HBL_OK ||
            hbl_problem_solve_exact(&p, NULL, &ex, &es, &d) != HBL_OK) {
            CHECKF(0, "%s: %s", files[f], d.message);
            hbl_problem_free(&p);
            continue;
        }
        CHECKF(bb.found, "%s: the branch and bound finds a solution", files[f]);
        CHECKF(!bb.found || bb.bound <= bb.cost + 1e-9, "%s: bb bound %.9g above its cost %.9g",
               files[f], bb.bound, bb.cost);
        CHECKF(es.peak_bytes <= ((int64_t)64 << 20), "%s: %lld bytes", files[f],
               (long long)es.peak_bytes);
        if (ex.stopped == HBL_STOP_WIDTH) {
            CHECKF(!ex.found && !ex.proved, "%s: declined yet found", files[f]);
        } else {
            ++*n_exact;
            CHECKF(ex.found && ex.proved && feasible(&p, ex.values), "%s: exact", files[f]);
            if (ex.found && bb.found) {
                if (bb.proved)
                    CHECKF(fabs(ex.cost - bb.cost) <= 1e-9, "%s: exact %.12g, proved bb %.12g",
                           files[f], ex.cost, bb.cost);
                CHECKF(ex.cost <= bb.cost + 1e-9 && bb.bound <= ex.cost + 1e-9,
                       "%s: bb bound %.9g, exact %.9g, bb cost %.9g", files[f], bb.bound, ex.cost,
                       bb.cost);
            }
        }
        n++;
        hbl_cp_result_free(&bb);
        hbl_cp_result_free(&ex);
        hbl_problem_free(&p);
    }
    return n;
}

TEST(shared_problems_match_bb)
{
    char dir[1024];
    snprintf(dir, sizeof dir, "%s/problems", test_shared_dir());
    if (!test_dir_exists(dir)) SKIP("../shared/problems not found");
    static const char *const files[] = {
        "s012_skijump_d1.hblp", "s036_pyramid_apex.hblp", "s045_pyramid5_apex.hblp",
        "s052_egg2x1.hblp",     "s096_egg2x2.hblp",       "s132_egg3x2.hblp",
        "s207_egg3x2_r3.hblp",  "s384_egg5x5.hblp",       "t1_apex4_ones.hblp",
        "t1w_apex4_ones_1to4.hblp", "t2_1222.hblp",       "t2w_1222_1to4.hblp",
        "t3_12122.hblp",        "t3w_12122_1to4.hblp"};
    int n_exact = 0;
    int n = compare_dir(dir, files, sizeof files / sizeof files[0], 2000000, &n_exact);
    CHECK(n == 14);
    CHECKF(n_exact == 14, "exact on %d of 14", n_exact); /* s384 too: 22.8 bits, 33 MB planned */
}

/* The dumped corpus sub-problems committed in bench/problems (no ../shared needed). */
TEST(bench_problems_exact_not_worse)
{
    static const char *const files[] = {
        "c_gmshbench_component8_008_a0.hblp", "c_gmshbench_crankshaft_018_a0.hblp",
        "c_gmshbench_io1_pe_203_002_a0.hblp", "c_hexme_n11_limit_cycle_001_a0.hblp",
        "c_hexme_s05_cube_sphere_012_a0.hblp", "c_mambo_M6_006_a0.hblp",
        "c_mambo_M7_018_a0.hblp",             "c_mambo_S24_010_a0.hblp",
        "c_mambo_S6_002_a0.hblp",             "c_mambo_S9_026_a0.hblp"};
    if (!test_dir_exists("bench/problems")) SKIP("bench/problems not found (run from the top)");
    int n_exact = 0;
    int n = compare_dir("bench/problems", files, sizeof files / sizeof files[0], 20000, &n_exact);
    CHECK(n == 10);
    CHECK(n_exact == 10);
}

/* Caps: a problem too wide for them is declined before any work, nothing found. */
TEST(declined_when_too_wide)
{
    hbl_problem p;
    /* a cycle of 6 polygons sharing variables around a ring: width > 1 */
    int np = 6, nv = 12;
    if (tp_alloc_problem(&p, nv, np, (int64_t)np * 4)) {
        CHECKF(0, "allocation failed");
        hbl_problem_free(&p);
        return;
    }
    for (int v = 0; v < nv; v++) {
        p.lo[v] = 1;
        p.hi[v] = 2;
        p.ideal[v] = 1.6 + 0.01 * v;
    }
    for (int q = 0; q < np; q++) {
        p.poly_var[4 * q] = 2 * q;
        p.poly_var[4 * q + 1] = 2 * q + 1;
        p.poly_var[4 * q + 2] = (2 * q + 2) % nv;
        p.poly_var[4 * q + 3] = (2 * q + 3) % nv;
        p.poly_off[q + 1] = 4 * (q + 1);
    }
    hbl_exact_options eo;
    memset(&eo, 0, sizeof eo);
    eo.max_bytes = 64; /* less than one table */
    hbl_cp_result r;
    hbl_diag d = {0};
    hbl_exact_stats es;
    CHECK(hbl_problem_solve_exact(&p, &eo, &r, &es, &d) == HBL_OK);
    CHECK(r.stopped == HBL_STOP_WIDTH && !r.found && !r.proved && !r.values);
    CHECK(strcmp(hbl_stop_string(r.stopped), "width") == 0);
    hbl_cp_result_free(&r);
    CHECK(hbl_problem_solve_exact(&p, NULL, &r, &es, &d) == HBL_OK);
    CHECK(r.found && r.proved && es.log2_width > 2);
    double ref = enumerate(&p);
    CHECK_NEAR(r.cost, ref, 1e-9);
    hbl_cp_result_free(&r);
    hbl_problem_free(&p);
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    RUN(random_problems_match_enumeration);
    RUN(bb_bound_below_optimum);
    RUN(patches_of_real_problems_match_enumeration);
    RUN(shared_problems_match_bb);
    RUN(bench_problems_exact_not_worse);
    RUN(declined_when_too_wide);
    TEST_MAIN_END();
}
