/*
 * cli_valences.c -- `hexbl valences IN -o VALENCES.txt`: ideal valences, decomposition
 * and branch and bound (paper 4.2-4.4) on a surface mesh; one line per edge "a b n"
 * (1-based vertex ids as in the input) and a summary on stdout.
 */
#include "cli.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

typedef struct dump_ctx {
    const char *dir;
    const char *mesh;
    int failed;
} dump_ctx;

static void dump_one(void *user, int32_t index, int32_t attempt, int32_t radius,
                     const hbl_problem *p, const int32_t *var_edge)
{
    (void)var_edge;
    dump_ctx *c = user;
    char path[4096], note[1024];
    snprintf(path, sizeof path, "%s/sub_%04d_a%d.hblp", c->dir, index, attempt);
    snprintf(note, sizeof note, "%s: sub-problem %d, attempt %d, radius %d", c->mesh, index,
             attempt, radius);
    hbl_diag d;
    memset(&d, 0, sizeof d);
    if (hbl_problem_write(path, p, note, &d) != HBL_OK) {
        fprintf(stderr, "warning: %s\n", d.message);
        c->failed++;
    }
}

static void valences_usage(FILE *f)
{
    fprintf(f, "usage: hexbl valences IN -o VALENCES.txt [--dump-subproblems DIR] [--dt N]\n"
               "                     [--time-init S] [--time-improve S] [--nodes N]\n"
               "                     [--propagation prop1|table] [--no-lns] [--format FMT]\n"
               "Ideal valences, decomposition into sub-problems (distance d_t, default 2) and\n"
               "branch and bound on each, then a large neighbourhood search on the incumbent\n"
               "(--no-lns: branch and bound alone, the whole --time-improve). Writes one line per edge \"a b n\" (1-based input\n"
               "vertex ids, a < b) and prints a summary.\n");
}

static int write_valences(const char *path, const hbl_surface *s, const hbl_valences *v)
{
    FILE *f = fopen(path, "w");
    if (!f) {
        fprintf(stderr, "error: open: %s: %s\n", path, strerror(errno));
        return HBL_EXIT_INPUT;
    }
    for (int32_t e = 0; e < s->ne; e++) {
        int32_t a = s->v_input[s->e_vtx[2 * e]] + 1, b = s->v_input[s->e_vtx[2 * e + 1]] + 1;
        if (a > b) {
            int32_t t = a;
            a = b;
            b = t;
        }
        fprintf(f, "%d %d %d\n", a, b, v->n[e]);
    }
    if (fclose(f) != 0) {
        fprintf(stderr, "error: write: %s\n", path);
        return HBL_EXIT_INPUT;
    }
    return HBL_EXIT_OK;
}

int hbl_cli_valences(int argc, char **argv)
{
    const char *in = NULL, *out = NULL, *dump = NULL, *fmt = NULL, *val = NULL;
    hbl_valence_options o;
    memset(&o, 0, sizeof o);
    for (int i = 1; i < argc; i++) {
        int rc;
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            valences_usage(stdout);
            return HBL_EXIT_OK;
        }
        if ((rc = hbl_cli_opt(argc, argv, &i, "-o", &val)) != 0) {
            if (rc < 0) goto bad;
            out = val;
        } else if ((rc = hbl_cli_opt(argc, argv, &i, "--dump-subproblems", &val)) != 0) {
            if (rc < 0) goto bad;
            dump = val;
        } else if ((rc = hbl_cli_opt(argc, argv, &i, "--format", &val)) != 0) {
            if (rc < 0) goto bad;
            fmt = val;
        } else if ((rc = hbl_cli_opt(argc, argv, &i, "--dt", &val)) != 0) {
            long n;
            if (rc < 0 || hbl_cli_parse_long(val, &n) || n < 0 || n > 1000000) goto bad;
            o.dt = (int32_t)n;
        } else if ((rc = hbl_cli_opt(argc, argv, &i, "--nodes", &val)) != 0) {
            long n;
            if (rc < 0 || hbl_cli_parse_long(val, &n) || n < 0) goto bad;
            o.cp.max_nodes = n;
        } else if ((rc = hbl_cli_opt(argc, argv, &i, "--time-init", &val)) != 0 ||
                   (rc = hbl_cli_opt(argc, argv, &i, "--time-improve", &val)) != 0) {
            double t;
            if (rc < 0 || hbl_cli_parse_double(val, &t)) goto bad;
            if (!strcmp(argv[i - 1], "--time-init")) o.cp.time_init = t == 0 ? 1e-9 : t;
            else o.cp.time_improve = t == 0 ? 1e-9 : t;
        } else if (!strcmp(argv[i], "--no-lns")) {
            o.no_lns = 1;
        } else if ((rc = hbl_cli_opt(argc, argv, &i, "--propagation", &val)) != 0) {
            if (rc < 0) goto bad;
            if (!strcmp(val, "prop1")) o.cp.propagation = HBL_PROP_PROP1;
            else if (!strcmp(val, "table")) o.cp.propagation = HBL_PROP_TABLE;
            else goto bad;
        } else if (argv[i][0] == '-' || in) {
            goto bad;
        } else {
            in = argv[i];
        }
    }
    if (!in || !out) goto bad;
    if (dump && mkdir(dump, 0777) != 0 && errno != EEXIST) {
        fprintf(stderr, "error: cannot create %s: %s\n", dump, strerror(errno));
        return HBL_EXIT_INPUT;
    }
    hbl_diag d;
    memset(&d, 0, sizeof d);
    d.log = hbl_cli_log_stderr;
    hbl_soup soup;
    int rc = hbl_cli_read(in, fmt, &soup, &d);
    if (rc) return rc;
    hbl_surface s;
    if (hbl_surface_build(&soup, in, &s, &d) != HBL_OK) {
        hbl_soup_free(&soup);
        return hbl_cli_report(&d);
    }
    hbl_soup_free(&soup);
    hbl_ideal id;
    if (hbl_ideal_compute(&s, &id, &d) != HBL_OK) {
        hbl_surface_free(&s);
        return hbl_cli_report(&d);
    }
    dump_ctx dc = {dump, in, 0};
    if (dump) {
        o.on_subproblem = dump_one;
        o.user = &dc;
    }
    hbl_valences v;
    if (hbl_valences_compute(&s, &id, &o, &v, &d) != HBL_OK) {
        hbl_ideal_free(&id);
        hbl_surface_free(&s);
        return hbl_cli_report(&d);
    }
    rc = write_valences(out, &s, &v);
    int32_t umin = 0, umax = 0, proved = 0, whole = 0;
    int64_t usum = 0;
    for (int32_t i = 0; i < v.n_sub; i++) {
        int32_t u = v.sub[i].n_unknowns;
        if (i == 0 || u < umin) umin = u;
        if (u > umax) umax = u;
        usum += u;
        proved += v.sub[i].proved;
        whole += v.sub[i].whole_component;
    }
    int32_t changed = 0;
    for (int32_t e = 0; e < s.ne; e++) changed += v.n[e] != id.nstar[e];
    printf("edges=%d vertices=%d seeds=%d subproblems=%d solves=%d unknowns_min=%d "
           "unknowns_max=%d unknowns_total=%lld proved=%d whole_component=%d "
           "changed_from_nstar=%d energy=%.6f energy_all2=%.6f t_ms=%.1f\n",
           s.ne, s.nv, v.n_seeds, v.n_sub, v.n_solved, umin, umax, (long long)usum, proved, whole,
           changed, v.energy, v.energy_all2, v.t_total * 1e3);
    for (int32_t i = 0; i < v.n_sub; i++) {
        const hbl_subproblem_stats *t = &v.sub[i];
        printf("sub %d: unknowns=%d vars=%d polys=%d radius=%d attempts=%d found=%d proved=%d "
               "stopped=%s t_first_ms=%.3f t_last_ms=%.3f t_total_ms=%.3f nodes=%lld cost=%.6f "
               "cost_bb=%.6f lns_neighbourhoods=%lld lns_improvements=%lld\n",
               i, t->n_unknowns, t->n_vars, t->n_polys, t->radius, t->attempts, t->found, t->proved,
               hbl_stop_string(t->stopped), t->t_first * 1e3, t->t_last * 1e3, t->t_total * 1e3,
               (long long)t->nodes, t->cost, t->cost_bb, (long long)t->lns_neighbourhoods,
               (long long)t->lns_improvements);
    }
    hbl_valences_free(&v);
    hbl_ideal_free(&id);
    hbl_surface_free(&s);
    if (dc.failed) fprintf(stderr, "warning: %d sub-problems could not be dumped\n", dc.failed);
    return rc;
bad:
    valences_usage(stderr);
    return HBL_EXIT_USAGE;
}
