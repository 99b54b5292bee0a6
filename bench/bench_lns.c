/*
 * bench_lns.c -- the large neighbourhood search (lns.c) against the branch and bound
 * alone on one .hblp problem, same budgets: B&B for the whole improvement budget, then
 * B&B (a third) + LNS (the rest).
 *
 *   bench_lns FILE.hblp [TIME_IMPROVE_S [MAX_NODES]]
 *
 * TIME_IMPROVE_S < 0 with MAX_NODES > 0: node budgets only (reproducible). Prints one row:
 * name unknowns cost_bb_alone cost_bb_phase cost_lns proved neighbourhoods improvements
 * k_final t_total_ms_bb t_total_ms_lns t_last_ms_lns.
 */
#include "hbl_internal.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: bench_lns FILE.hblp [TIME_IMPROVE_S [MAX_NODES]]\n");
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
    if (argc > 2) o.time_improve = atof(argv[2]);
    if (argc > 3) o.max_nodes = atoll(argv[3]);
    hbl_cp_result a, b;
    hbli_lns_stats st;
    if (hbl_problem_solve(&p, &o, &a, &d) != HBL_OK || hbli_lns_solve(&p, &o, NULL, &b, &st, &d) != HBL_OK) {
        fprintf(stderr, "error: %s\n", d.message);
        return 3;
    }
    int unknowns = 0;
    for (int v = 0; v < p.n_vars; v++) unknowns += p.lo[v] < p.hi[v];
    const char *name = strrchr(argv[1], '/');
    name = name ? name + 1 : argv[1];
    printf("%s %d %.4f %.4f %.4f %d %lld %lld %d %.1f %.1f %.1f\n", name, unknowns,
           a.found ? a.cost : -1.0, st.cost_bb, b.found ? b.cost : -1.0, b.proved,
           (long long)st.neighbourhoods, (long long)st.improvements, st.k_final,
           a.t_total * 1e3, b.t_total * 1e3, b.t_last * 1e3);
    hbl_cp_result_free(&a);
    hbl_cp_result_free(&b);
    hbl_problem_free(&p);
    return 0;
}
