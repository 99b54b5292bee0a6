/*
 * cli_solve.c -- `hexbl solve FILE.hblp`: run the integer solver (cp.c, paper 4.3) on one
 * sub-problem and print one result line.
 */
#include "cli.h"

#include <limits.h>

#include <stdlib.h>
#include <string.h>

static void solve_usage(FILE *f)
{
    fprintf(f, "usage: hexbl solve FILE.hblp [--time-init S] [--time-improve S] [--nodes N]\n"
               "                  [--fails N] [--propagation prop1|table] [--bound poly|var]\n"
               "                  [--all-solutions] [--values] [--method auto|exact|bb]\n"
               "Solves one .hblp sub-problem and prints\n"
               "  found= stopped= proved= t_first_ms= t_last_ms= t_total_ms= nodes= fails=\n"
               "  method= bound= cost= n=...\n"
               "(n= the values in variable order; --values puts them one per line instead).\n"
               "--method exact: variable elimination, exact (proved=1) unless the problem is\n"
               "too wide for its 64 MB cap (stopped=width, nothing found); bb: branch and\n"
               "bound under the budgets below; auto (default, as the pipeline): branch and\n"
               "bound for 1000 nodes, then exact if that did not prove it, then branch and\n"
               "bound again if too wide. method= says which one gave the result.\n"
               "proved=1 only with a proof of optimality (or of infeasibility, found=0);\n"
               "bound= is a lower bound of the optimum (= cost when proved, inf when proved\n"
               "infeasible), so cost - bound is the gap of an unproved result.\n"
               "Defaults: 150000 search nodes (the same result on any machine and load)\n"
               "under wall-clock safety caps of 60 s to a first solution and 30 s after it;\n"
               "--time-init / --time-improve: wall budgets instead (with one given, the other\n"
               "is 30 or 3 s; no node limit unless --nodes), table propagation.\n"
               "A negative time means no limit.\n");
}

int hbl_cli_solve(int argc, char **argv)
{
    const char *path = NULL, *val = NULL;
    hbl_cp_options o;
    memset(&o, 0, sizeof o);
    int values_lines = 0;
    int method = 0; /* 0 auto, 1 exact, 2 bb */
    for (int i = 1; i < argc; i++) {
        int rc;
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            solve_usage(stdout);
            return HBL_EXIT_OK;
        }
        if (!strcmp(argv[i], "--all-solutions")) {
            o.all_solutions = 1;
            continue;
        }
        if (!strcmp(argv[i], "--values")) {
            values_lines = 1;
            continue;
        }
        if ((rc = hbl_cli_opt(argc, argv, &i, "--time-init", &val)) != 0 ||
            (rc = hbl_cli_opt(argc, argv, &i, "--time-improve", &val)) != 0) {
            double t;
            if (hbl_cli_num(argv[i - (rc > 0)], rc < 0 ? NULL : val, "seconds", 0, 0, 1e9, 0, &t))
                goto bad;
            if (!strcmp(argv[i - 1], "--time-init")) o.time_init = t == 0 ? 1e-9 : t;
            else o.time_improve = t == 0 ? 1e-9 : t;
            continue;
        }
        if ((rc = hbl_cli_opt(argc, argv, &i, "--nodes", &val)) != 0 ||
            (rc = hbl_cli_opt(argc, argv, &i, "--fails", &val)) != 0) {
            long n;
            if (hbl_cli_int(argv[i - (rc > 0)], rc < 0 ? NULL : val, 0, LONG_MAX, &n)) goto bad;
            if (!strcmp(argv[i - 1], "--nodes")) o.max_nodes = n;
            else o.max_fails = n;
            continue;
        }
        if ((rc = hbl_cli_opt(argc, argv, &i, "--propagation", &val)) != 0) {
            if (rc < 0) goto bad;
            if (!strcmp(val, "prop1")) o.propagation = HBL_PROP_PROP1;
            else if (!strcmp(val, "table")) o.propagation = HBL_PROP_TABLE;
            else goto bad;
            continue;
        }
        if ((rc = hbl_cli_opt(argc, argv, &i, "--bound", &val)) != 0) {
            if (rc < 0) goto bad;
            if (!strcmp(val, "poly")) o.bound = HBL_BOUND_POLY;
            else if (!strcmp(val, "var")) o.bound = HBL_BOUND_VAR;
            else goto bad;
            continue;
        }
        if ((rc = hbl_cli_opt(argc, argv, &i, "--method", &val)) != 0) {
            if (rc < 0) goto bad;
            if (!strcmp(val, "auto")) method = 0;
            else if (!strcmp(val, "exact")) method = 1;
            else if (!strcmp(val, "bb")) method = 2;
            else goto bad;
            continue;
        }
        if (argv[i][0] == '-' || path) goto bad;
        path = argv[i];
    }
    if (!path) goto bad;

    hbl_diag d;
    memset(&d, 0, sizeof d);
    d.log = hbl_cli_log_stderr;
    hbl_problem p;
    if (hbl_problem_read(path, &p, &d) != HBL_OK) return hbl_cli_report(&d);
    hbl_cp_result r;
    const char *used = "bb";
    hbl_status st = HBL_OK;
    int done = 0;
    if (method == 0 && !o.all_solutions) {
        /* as the pipeline (solve.c): a short branch and bound proves the easy ones */
        hbl_cp_options quick = o;
        if (quick.max_nodes <= 0 || quick.max_nodes > 1000) quick.max_nodes = 1000;
        quick.time_init = quick.time_improve = -1; /* nodes only: reproducible */
        st = hbl_problem_solve(&p, &quick, &r, &d);
        if (st == HBL_OK && !r.proved) hbl_cp_result_free(&r);
        else done = 1;
    }
    /* counting solutions is the branch and bound's alone */
    if (!done && method != 2 && !o.all_solutions) {
        used = "exact";
        st = hbl_problem_solve_exact(&p, NULL, &r, NULL, &d);
        if (st == HBL_OK && method == 0 && r.stopped == HBL_STOP_WIDTH) {
            hbl_cp_result_free(&r);
            used = "bb";
        } else {
            done = 1;
        }
    }
    if (st == HBL_OK && !done) st = hbl_problem_solve(&p, &o, &r, &d);
    if (st != HBL_OK) {
        hbl_problem_free(&p);
        return hbl_cli_report(&d);
    }
    printf("found=%d stopped=%s proved=%d t_first_ms=%.3f t_last_ms=%.3f t_total_ms=%.3f "
           "nodes=%lld fails=%lld method=%s bound=%.6f cost=%.6f",
           r.found, hbl_stop_string(r.stopped), r.proved, r.t_first * 1e3, r.t_last * 1e3,
           r.t_total * 1e3, (long long)r.nodes, (long long)r.fails, used, r.bound,
           r.found ? r.cost : -1.0);
    if (o.all_solutions) printf(" solutions=%lld", (long long)r.n_solutions);
    if (!values_lines) {
        printf(" n=");
        for (int32_t v = 0; r.values && v < p.n_vars; v++) printf("%s%d", v ? "," : "", r.values[v]);
        printf("\n");
    } else {
        printf("\n");
        for (int32_t v = 0; r.values && v < p.n_vars; v++) printf("%d %d\n", v, r.values[v]);
    }
    hbl_cp_result_free(&r);
    hbl_problem_free(&p);
    return HBL_EXIT_OK;
bad:
    solve_usage(stderr);
    return HBL_EXIT_USAGE;
}
