/*
 * bench_solve.c -- solver benchmark driver (issue 4): one .hblp problem, one propagation
 * mode, default budgets (time to first 30 s, improvement 3 s) unless told otherwise; one
 * process per run so that the peak RSS is this problem's own.
 *
 *   bench_solve FILE.hblp table|prop1 [TIME_IMPROVE_S]
 *
 * Prints one row: name unknowns polys constraints t_first_ms t_last_ms t_proof_ms
 * (or "not-proved") nodes fails cost peak_rss_mb solver_mb.
 */
#include "hexbl.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>

static double peak_rss_mb(void)
{
    struct rusage ru;
    if (getrusage(RUSAGE_SELF, &ru) != 0) return -1;
    return (double)ru.ru_maxrss / 1024.0; /* Linux: kilobytes */
}

int main(int argc, char **argv)
{
    if (argc < 3) {
        fprintf(stderr, "usage: bench_solve FILE.hblp table|prop1 [TIME_IMPROVE_S]\n");
        return 1;
    }
    hbl_problem p;
    hbl_diag d;
    memset(&d, 0, sizeof d);
    if (hbl_problem_read(argv[1], &p, &d) != HBL_OK) {
        fprintf(stderr, "error: %s\n", d.message);
        return 2;
    }
    hbl_cp_options o;
    memset(&o, 0, sizeof o);
    o.propagation = strcmp(argv[2], "prop1") ? HBL_PROP_TABLE : HBL_PROP_PROP1;
    if (argc > 3) o.time_improve = atof(argv[3]);
    hbl_cp_result r;
    if (hbl_problem_solve(&p, &o, &r, &d) != HBL_OK) {
        fprintf(stderr, "error: %s\n", d.message);
        return 3;
    }
    int unknowns = 0;
    for (int v = 0; v < p.n_vars; v++) unknowns += p.lo[v] < p.hi[v];
    const char *name = strrchr(argv[1], '/');
    name = name ? name + 1 : argv[1];
    char proof[32];
    if (r.proved) snprintf(proof, sizeof proof, "%.3f", r.t_total * 1e3);
    else snprintf(proof, sizeof proof, "not-proved(%s)", hbl_stop_string(r.stopped));
    printf("%s %d %d %lld %.3f %.3f %s %lld %lld %.4f %.1f %.2f\n", name, unknowns, p.n_polys,
           (long long)r.n_constraints, r.found ? r.t_first * 1e3 : -1.0,
           r.found ? r.t_last * 1e3 : -1.0, proof, (long long)r.nodes, (long long)r.fails,
           r.found ? r.cost : -1.0, peak_rss_mb(), (double)r.peak_bytes / 1048576.0);
    hbl_cp_result_free(&r);
    hbl_problem_free(&p);
    return 0;
}
