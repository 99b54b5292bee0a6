/* t_bvh.c -- the bounding-volume hierarchy of bvh.c against brute force: self pairs, box
 * queries, nearest items and first ray hits on random boxes of widely spread sizes (the
 * case a uniform grid handles badly), on degenerate inputs (one item, equal boxes, flat
 * boxes), and the same answers in the same order from two builds. */
#include "test.h"

#include "hbl_internal.h"

#include <stdint.h>

/* Deterministic generator (xorshift64*), so a failure reproduces. */
static uint64_t rng_state = 88172645463325252ull;
static double urand(void)
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return (double)((rng_state * 2685821657736338717ull) >> 11) / 9007199254740992.0;
}

/* n boxes: most small, some of them huge (sizes spread over 4 decades), some flat. */
static void random_boxes(int32_t n, double *lo, double *hi)
{
    for (int32_t i = 0; i < n; i++) {
        double size = pow(10.0, -3.0 + 4.0 * urand() * urand() * urand());
        for (int c = 0; c < 3; c++) {
            double x = 10 * urand(), e = (i % 7 == 3 && c == 2) ? 0 : size * urand();
            lo[3 * i + c] = x;
            hi[3 * i + c] = x + e;
        }
    }
}

static int meet(const double *lo, const double *hi, int32_t i, int32_t j)
{
    for (int c = 0; c < 3; c++)
        if (lo[3 * i + c] > hi[3 * j + c] || lo[3 * j + c] > hi[3 * i + c]) return 0;
    return 1;
}

typedef struct pairs {
    int32_t n, cap;
    uint8_t *seen; /* [n_items^2] count of reports of (i, j) */
    int32_t n_items;
    int bad_order;
    int32_t *log; /* reported pairs in order */
} pairs;

static int on_pair(void *u, int32_t i, int32_t j)
{
    pairs *P = u;
    if (!(i < j)) P->bad_order = 1;
    else if (P->seen) P->seen[(int64_t)i * P->n_items + j]++;
    if (P->n < P->cap) {
        P->log[2 * P->n] = i;
        P->log[2 * P->n + 1] = j;
    }
    P->n++;
    return 0;
}

TEST(self_pairs_match_brute_force)
{
    const int32_t sizes[] = {0, 1, 2, 5, 37, 600};
    for (size_t s = 0; s < sizeof sizes / sizeof *sizes; s++) {
        int32_t n = sizes[s];
        double *lo = malloc(3 * (size_t)(n + 1) * sizeof(double));
        double *hi = malloc(3 * (size_t)(n + 1) * sizeof(double));
        random_boxes(n, lo, hi);
        hbli_bvh b;
        CHECK(hbli_bvh_build(&b, n, lo, hi, NULL) == HBL_OK);
        pairs P = {0, 1 << 20, calloc((size_t)n * (size_t)n + 1, 1), n, 0,
                   malloc(sizeof(int32_t) << 21)};
        hbli_bvh_self_pairs(&b, on_pair, &P);
        CHECK(!P.bad_order);
        int64_t expect = 0, wrong = 0;
        for (int32_t i = 0; i < n; i++)
            for (int32_t j = i + 1; j < n; j++) {
                int m = meet(lo, hi, i, j);
                expect += m;
                wrong += P.seen[(int64_t)i * n + j] != (uint8_t)m;
            }
        CHECKF(wrong == 0 && P.n == expect, "n=%d: %lld pairs reported, %lld expected, %lld wrong",
               n, (long long)P.n, (long long)expect, (long long)wrong);
        /* a second build gives the same pairs in the same order */
        hbli_bvh b2;
        CHECK(hbli_bvh_build(&b2, n, lo, hi, NULL) == HBL_OK);
        pairs Q = {0, 1 << 20, calloc((size_t)n * (size_t)n + 1, 1), n, 0,
                   malloc(sizeof(int32_t) << 21)};
        hbli_bvh_self_pairs(&b2, on_pair, &Q);
        CHECK(Q.n == P.n && memcmp(Q.log, P.log, 2 * sizeof(int32_t) * (size_t)P.n) == 0);
        hbli_bvh_free(&b2);
        free(Q.seen);
        free(Q.log);
        free(P.seen);
        free(P.log);
        hbli_bvh_free(&b);
        free(lo);
        free(hi);
    }
}

/* The walk in pieces (hbli_bvh_pair_jobs, for the parallel-for of the overlap checks):
 * the jobs one after the other report the pairs of hbli_bvh_self_pairs in its order, for
 * any target count, on trees of every size (a leaf root, 600 spread boxes, 20000). */
TEST(pair_jobs_same_walk)
{
    const int32_t sizes[] = {0, 3, 600, 20000};
    const int64_t targets[] = {1, 2, 7, 1024};
    for (size_t s = 0; s < sizeof sizes / sizeof *sizes; s++) {
        int32_t n = sizes[s];
        double *lo = malloc(3 * (size_t)(n + 1) * sizeof(double));
        double *hi = malloc(3 * (size_t)(n + 1) * sizeof(double));
        random_boxes(n, lo, hi);
        hbli_bvh b;
        CHECK(hbli_bvh_build(&b, n, lo, hi, NULL) == HBL_OK);
        pairs P = {0, 1 << 22, NULL, 0, 0, malloc(sizeof(int32_t) << 23)};
        hbli_bvh_self_pairs(&b, on_pair, &P);
        CHECK(P.n <= P.cap);
        for (size_t t = 0; t < sizeof targets / sizeof *targets; t++) {
            int32_t *jobs;
            int64_t nj = hbli_bvh_pair_jobs(&b, targets[t], &jobs);
            CHECK(nj >= 0 && (n == 0 || nj >= 1));
            pairs Q = {0, 1 << 22, NULL, 0, 0, malloc(sizeof(int32_t) << 23)};
            for (int64_t k = 0; k < nj; k++) hbli_bvh_job_pairs(&b, jobs + 2 * k, on_pair, &Q);
            CHECKF(Q.n == P.n && memcmp(Q.log, P.log, 2 * sizeof(int32_t) * (size_t)P.n) == 0,
                   "n=%d target %lld: %lld jobs, %d pairs, the walk %d", n, (long long)targets[t],
                   (long long)nj, Q.n, P.n);
            if (n > 1000 && targets[t] > 1) CHECK(nj > 1);
            free(Q.log);
            free(jobs);
        }
        free(P.log);
        hbli_bvh_free(&b);
        free(lo);
        free(hi);
    }
}

static void backwards(void *host, int64_t n, hbl_task_fn task, void *user)
{
    int *calls = host;
    (*calls)++;
    for (int64_t i = n - 1; i >= 0; i--) task(user, i);
}

/* The build through a parallel-for (3 threads, a host runner running the tasks backwards)
 * gives the plain build's tree bit for bit: nodes, leaf order, boxes; sizes around the
 * parallel threshold and odd ones (every split of the node count) and equal boxes. */
TEST(parallel_build_same_tree)
{
    const int32_t sizes[] = {5, 32768, 32769, 100001};
    int calls = 0;
    for (size_t s = 0; s < sizeof sizes / sizeof *sizes; s++) {
        int32_t n = sizes[s];
        double *lo = malloc(3 * (size_t)n * sizeof(double));
        double *hi = malloc(3 * (size_t)n * sizeof(double));
        random_boxes(n, lo, hi);
        if (s == 2)
            for (int64_t i = 0; i < 3 * (int64_t)n; i++) lo[i] = hi[i] = 1; /* all equal */
        hbli_bvh b0;
        CHECK(hbli_bvh_build(&b0, n, lo, hi, NULL) == HBL_OK);
        int32_t leaves = 0;
        for (int32_t k = 0; k < b0.n_nodes; k++) leaves += b0.node[k].count > 0;
        CHECK(b0.n_nodes == 2 * leaves - 1);
        for (int run = 0; run < 2; run++) {
            hbl_parallel par = {3, NULL, NULL};
            if (run == 1) {
                par.threads = 0;
                par.run = backwards;
                par.host = &calls;
            }
            hbli_bvh b;
            CHECK(hbli_bvh_build_parallel(&b, n, lo, hi, &par, NULL) == HBL_OK);
            CHECKF(b.n_nodes == b0.n_nodes &&
                       !memcmp(b.node, b0.node, (size_t)b.n_nodes * sizeof *b.node) &&
                       !memcmp(b.item, b0.item, (size_t)n * sizeof *b.item) &&
                       !memcmp(b.ibox, b0.ibox, 6 * (size_t)n * sizeof *b.ibox),
                   "n=%d run %d: another tree", n, run);
            hbli_bvh_free(&b);
        }
        hbli_bvh_free(&b0);
        free(lo);
        free(hi);
    }
    CHECK(calls > 2);
}

/* The builds that take interleaved boxes and put them into leaf order in place give the
 * trees of the builds from lo, hi bit for bit (nodes, leaf order, boxes), median split
 * (plain and through a parallel runner) and Morton alike; a bad box is refused the same
 * way (and the taken array freed: the sanitizer build would report a leak). */
TEST(boxes_build_same_tree)
{
    const int32_t sizes[] = {1, 5, 4097, 40000};
    for (size_t s = 0; s < sizeof sizes / sizeof *sizes; s++) {
        int32_t n = sizes[s];
        double *lo = malloc(3 * (size_t)n * sizeof(double));
        double *hi = malloc(3 * (size_t)n * sizeof(double));
        random_boxes(n, lo, hi);
        for (int morton = 0; morton < 2; morton++)
            for (int threads = 1; threads <= 2; threads++) {
                if (morton && threads == 2) continue;
                hbl_parallel par = {threads, NULL, NULL};
                double *box = malloc(6 * (size_t)n * sizeof(double));
                for (int64_t i = 0; i < n; i++) {
                    memcpy(box + 6 * i, lo + 3 * i, 3 * sizeof(double));
                    memcpy(box + 6 * i + 3, hi + 3 * i, 3 * sizeof(double));
                }
                hbli_bvh b0, b;
                CHECK((morton ? hbli_bvh_build_morton(&b0, n, lo, hi, NULL)
                              : hbli_bvh_build(&b0, n, lo, hi, NULL)) == HBL_OK);
                CHECK((morton ? hbli_bvh_build_morton_boxes(&b, n, box, NULL)
                              : hbli_bvh_build_boxes(&b, n, box, &par, NULL)) == HBL_OK);
                CHECKF(b.n_nodes == b0.n_nodes &&
                           !memcmp(b.node, b0.node, (size_t)b.n_nodes * sizeof *b.node) &&
                           !memcmp(b.item, b0.item, (size_t)n * sizeof *b.item) &&
                           !memcmp(b.ibox, b0.ibox, 6 * (size_t)n * sizeof *b.ibox),
                       "n=%d morton %d threads %d: another tree", n, morton, threads);
                hbli_bvh_free(&b);
                hbli_bvh_free(&b0);
            }
        free(lo);
        free(hi);
    }
    for (int morton = 0; morton < 2; morton++) {
        double *box = calloc(12, sizeof(double));
        box[6 + 1] = NAN;
        hbli_bvh b;
        hbl_diag d;
        memset(&d, 0, sizeof d);
        CHECK((morton ? hbli_bvh_build_morton_boxes(&b, 2, box, &d)
                      : hbli_bvh_build_boxes(&b, 2, box, NULL, &d)) == HBL_ERR_INPUT);
        CHECKF(strstr(d.message, "element 2") != NULL, "message: %s", d.message);
        hbli_bvh_free(&b);
    }
}

TEST(equal_boxes_all_pair)
{
    /* 50 identical boxes (the median split cannot separate them): every pair, once */
    enum { N = 50 };
    double lo[3 * N], hi[3 * N];
    for (int i = 0; i < 3 * N; i++) {
        lo[i] = 1;
        hi[i] = 2;
    }
    hbli_bvh b;
    CHECK(hbli_bvh_build(&b, N, lo, hi, NULL) == HBL_OK);
    pairs P = {0, 1 << 12, calloc(N * N, 1), N, 0, malloc(sizeof(int32_t) << 13)};
    hbli_bvh_self_pairs(&b, on_pair, &P);
    int once = 1;
    for (int i = 0; i < N; i++)
        for (int j = i + 1; j < N; j++) once &= P.seen[i * N + j] == 1;
    CHECK(P.n == N * (N - 1) / 2 && once && !P.bad_order);
    free(P.seen);
    free(P.log);
    hbli_bvh_free(&b);
}

TEST(bad_boxes_refused)
{
    double lo[6] = {0, 0, 0, 0, NAN, 0}, hi[6] = {1, 1, 1, 1, 1, 1};
    hbl_diag d = {0};
    hbli_bvh b;
    CHECK(hbli_bvh_build(&b, 2, lo, hi, &d) == HBL_ERR_INPUT);
    CHECK(strstr(d.message, "element 2") != NULL);
    double lo2[3] = {0, 2, 0}, hi2[3] = {1, 1, 1}; /* lo > hi */
    CHECK(hbli_bvh_build(&b, 1, lo2, hi2, NULL) == HBL_ERR_INPUT);
}

typedef struct visit_log {
    uint8_t *hit;
    int32_t n;
} visit_log;

static int on_visit(void *u, int32_t i)
{
    visit_log *V = u;
    V->hit[i]++;
    V->n++;
    return 0;
}

TEST(box_query_matches_brute_force)
{
    enum { N = 400 };
    double lo[3 * N], hi[3 * N];
    random_boxes(N, lo, hi);
    hbli_bvh b;
    CHECK(hbli_bvh_build(&b, N, lo, hi, NULL) == HBL_OK);
    for (int q = 0; q < 50; q++) {
        double qlo[3], qhi[3];
        for (int c = 0; c < 3; c++) {
            qlo[c] = 10 * urand();
            qhi[c] = qlo[c] + 2 * urand();
        }
        uint8_t hit[N] = {0};
        visit_log V = {hit, 0};
        hbli_bvh_query_box(&b, qlo, qhi, on_visit, &V);
        int wrong = 0;
        for (int32_t i = 0; i < N; i++) {
            int m = 1;
            for (int c = 0; c < 3; c++)
                if (lo[3 * i + c] > qhi[c] || qlo[c] > hi[3 * i + c]) m = 0;
            wrong += hit[i] != m;
        }
        CHECK(wrong == 0);
    }
    hbli_bvh_free(&b);
}

/* Items are points (the boxes' low corners); item 7 is excluded as a caller would exclude
 * the faces around its own vertex. */
static double point_dist2(void *u, int32_t it, const double p[3])
{
    const double *x = (const double *)u + 3 * (int64_t)it;
    if (it == 7) return INFINITY;
    double s = 0;
    for (int c = 0; c < 3; c++) s += (x[c] - p[c]) * (x[c] - p[c]);
    return s;
}

TEST(nearest_matches_brute_force)
{
    enum { N = 500 };
    double lo[3 * N], hi[3 * N];
    random_boxes(N, lo, hi);
    hbli_bvh b;
    CHECK(hbli_bvh_build(&b, N, lo, lo, NULL) == HBL_OK); /* point boxes */
    int wrong = 0;
    for (int q = 0; q < 200; q++) {
        double p[3] = {12 * urand() - 1, 12 * urand() - 1, 12 * urand() - 1};
        int32_t best, bf = -1;
        double d = hbli_bvh_nearest(&b, p, INFINITY, point_dist2, lo, &best);
        double bd = INFINITY;
        for (int32_t i = 0; i < N; i++) {
            double di = point_dist2(lo, i, p);
            if (di < bd) bd = di, bf = i;
        }
        wrong += best != bf || d != bd;
        /* with a cap below the answer nothing is found */
        int32_t none;
        double capped = hbli_bvh_nearest(&b, p, 0.5 * bd, point_dist2, lo, &none);
        wrong += none != -1 || capped != 0.5 * bd;
    }
    CHECK(wrong == 0);
    hbli_bvh_free(&b);
}

/* Items are boxes; the hit parameter is the ray's entry into the box. */
typedef struct boxes {
    const double *lo, *hi;
} boxes;

static double box_hit(void *u, int32_t it, const double o[3], const double dir[3], double tmax)
{
    const boxes *B = u;
    double t0 = 0, t1 = tmax;
    for (int c = 0; c < 3; c++) {
        double l = B->lo[3 * it + c], h = B->hi[3 * it + c];
        if (dir[c] == 0) {
            if (o[c] < l || o[c] > h) return INFINITY;
            continue;
        }
        double a = (l - o[c]) / dir[c], z = (h - o[c]) / dir[c];
        if (a > z) {
            double t = a;
            a = z;
            z = t;
        }
        if (a > t0) t0 = a;
        if (z < t1) t1 = z;
        if (t0 > t1) return INFINITY;
    }
    return t0 > 0 ? t0 : INFINITY;
}

TEST(ray_matches_brute_force)
{
    enum { N = 300 };
    double lo[3 * N], hi[3 * N];
    random_boxes(N, lo, hi);
    for (int i = 0; i < 3 * N; i++) hi[i] += 0.3; /* big enough to be hit */
    boxes B = {lo, hi};
    hbli_bvh b;
    CHECK(hbli_bvh_build(&b, N, lo, hi, NULL) == HBL_OK);
    int wrong = 0, hits = 0;
    for (int q = 0; q < 300; q++) {
        double o[3] = {-1, 10 * urand(), 10 * urand()};
        double dir[3] = {1, urand() - 0.5, urand() - 0.5};
        if (q % 10 == 0) dir[1] = dir[2] = 0; /* axis-parallel rays */
        int32_t best, bf = -1;
        double t = hbli_bvh_ray(&b, o, dir, 100, box_hit, &B, &best), bt = 100;
        for (int32_t i = 0; i < N; i++) {
            double ti = box_hit(&B, i, o, dir, 100);
            if (ti < bt || (ti == bt && bf >= 0 && i < bf)) bt = ti, bf = i;
        }
        wrong += best != bf || t != bt;
        hits += best >= 0;
    }
    CHECK(wrong == 0);
    CHECKF(hits > 30, "%d rays hit", hits); /* the test means something: many rays hit */
    hbli_bvh_free(&b);
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    RUN(self_pairs_match_brute_force);
    RUN(pair_jobs_same_walk);
    RUN(parallel_build_same_tree);
    RUN(boxes_build_same_tree);
    RUN(equal_boxes_all_pair);
    RUN(bad_boxes_refused);
    RUN(box_query_matches_brute_force);
    RUN(nearest_matches_brute_force);
    RUN(ray_matches_brute_force);
    TEST_MAIN_END();
}
