/*
 * cli_valences.c -- `hexbl valences IN -o VALENCES.txt`: ideal valences, decomposition
 * and branch and bound (paper 4.2-4.4) on a surface mesh; one line per edge "a b n"
 * (1-based vertex ids as in the input) and a summary on stdout. User constraints on CAD
 * feature curves (4.2): --fix-curve TAG1,TAG2=N|same, --same-valence-per-curve.
 */
#include "cli.h"

#include <errno.h>
#include <limits.h>
#include <stdlib.h>
#include <string.h>

static void valences_usage(FILE *f)
{
    fprintf(f, "usage: hexbl valences IN -o VALENCES.txt [--dump-subproblems DIR] [--dt N]\n"
               "                     [--time-init S] [--time-improve S] [--nodes N]\n"
               "                     [--propagation prop1|table] [--no-lns] [--no-exact]\n"
               "                     [--format FMT]\n"
               "                     [--fix-curve TAG1,TAG2=N|same]... [--same-valence-per-curve]\n"
               "                     [--allow-self-intersections]\n"
               "Ideal valences, decomposition into sub-problems (distance d_t, default 2) and\n"
               "branch and bound on each, then a large neighbourhood search on the incumbent\n"
               "(--no-lns: branch and bound alone, the whole budget: 150000 nodes per\n"
               "sub-problem by default, wall seconds with --time-init / --time-improve); a sub-problem\n"
               "narrow enough is solved by the exact method instead (variable elimination,\n"
               "proved optimal; --no-exact: never). Writes one line\n"
               "per edge \"a b n\" (1-based input\n"
               "vertex ids, a < b) and prints a summary.\n"
               "A CAD feature curve is where faces of entity tags TAG1 and TAG2 meet.\n"
               "  --fix-curve T1,T2=N     every edge of that curve gets valence N (1..4);\n"
               "                          =same: one valence along each of its chains\n"
               "  --same-valence-per-curve  one valence along every curve of the surface\n"
               "Constraints that leave no solution fail with exit code 2, naming the vertex.\n");
}

/* One line "a b n" per edge, written under a temporary name and renamed when whole, so a
 * failure leaves no partial file (as every other output). */
static int write_valences(const char *path, const hbl_surface *s, const hbl_valences *v)
{
    size_t cap = (size_t)s->ne * 28 + 1, len = 0; /* two 10-digit ids, a valence, 3 separators */
    char *text = malloc(cap);
    if (!text) {
        fprintf(stderr, "error: out-of-memory: the valences of %s\n", path);
        return HBL_EXIT_INTERNAL;
    }
    for (int32_t e = 0; e < s->ne; e++) {
        int32_t a = s->v_input[s->e_vtx[2 * e]] + 1, b = s->v_input[s->e_vtx[2 * e + 1]] + 1;
        if (a > b) {
            int32_t t = a;
            a = b;
            b = t;
        }
        int k = snprintf(text + len, cap - len, "%d %d %d\n", a, b, v->n[e]);
        if (k < 0 || (size_t)k >= cap - len) {
            free(text);
            fprintf(stderr, "error: internal: the valences of %s do not fit\n", path);
            return HBL_EXIT_INTERNAL;
        }
        len += (size_t)k;
    }
    hbl_diag d;
    memset(&d, 0, sizeof d);
    hbl_output staged;
    memset(&staged, 0, sizeof staged);
    int rc = HBL_EXIT_OK;
    if (hbl_text_write_staged(path, text, &staged, &d) != HBL_OK ||
        hbl_output_commit(&staged, &d) != HBL_OK)
        rc = hbl_cli_report(&d);
    hbl_output_discard(&staged);
    free(text);
    return rc;
}

/* Read, validate, ideal valences, curve constraints, solve, write. An exit code. */
static int run_valences(const char *in, const char *out, const char *fmt, const char *dump,
                        hbl_valence_options *o, const hbl_curve_rule *rules, int32_t n_rules,
                        int same_per_curve, int allow_x)
{
    int mk = dump ? hbl_cli_mkdir(dump) : 0;
    if (mk) return mk == -2 ? HBL_EXIT_USAGE : HBL_EXIT_INPUT;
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
    if (!allow_x && hbl_surface_check_self_intersections(&s, in, &d) != HBL_OK) {
        hbl_soup_free(&soup);
        hbl_surface_free(&s);
        return hbl_cli_report(&d);
    }
    hbl_soup_free(&soup);
    hbl_ideal id;
    if (hbl_ideal_compute(&s, &id, &d) != HBL_OK) {
        hbl_surface_free(&s);
        return hbl_cli_report(&d);
    }
    hbl_cli_dump dc = {dump, in, 0};
    if (dump) {
        o->on_subproblem = hbl_cli_dump_subproblem;
        o->user = &dc;
    }
    hbl_constraints cons;
    memset(&cons, 0, sizeof cons);
    if ((n_rules > 0 || same_per_curve) &&
        hbl_constraints_from_curves(&s, n_rules, rules, same_per_curve, &cons, &d) != HBL_OK) {
        hbl_ideal_free(&id);
        hbl_surface_free(&s);
        return hbl_cli_report(&d);
    }
    hbl_constraints_apply(&cons, o);
    hbl_valences v;
    if (hbl_valences_compute(&s, &id, o, &v, &d) != HBL_OK) {
        hbl_constraints_free(&cons);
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
           "changed_from_nstar=%d energy=%.6f energy_all2=%.6f energy_solver=%.6f "
           "extruded_parts=%d t_ms=%.1f\n",
           s.ne, s.nv, v.n_seeds, v.n_sub, v.n_solved, umin, umax, (long long)usum, proved, whole,
           changed, v.energy, v.energy_all2, v.energy_solver, v.n_extruded_parts, v.t_total * 1e3);
    for (int32_t i = 0; i < v.n_sub; i++) {
        const hbl_subproblem_stats *t = &v.sub[i];
        printf("sub %d: unknowns=%d vars=%d polys=%d radius=%d attempts=%d found=%d proved=%d "
               "stopped=%s t_first_ms=%.3f t_last_ms=%.3f t_total_ms=%.3f nodes=%lld cost=%.6f "
               "cost_bb=%.6f lns_neighbourhoods=%lld lns_improvements=%lld method=%s "
               "bound=%.6f\n",
               i, t->n_unknowns, t->n_vars, t->n_polys, t->radius, t->attempts, t->found, t->proved,
               hbl_stop_string(t->stopped), t->t_first * 1e3, t->t_last * 1e3, t->t_total * 1e3,
               (long long)t->nodes, t->cost, t->cost_bb, (long long)t->lns_neighbourhoods,
               (long long)t->lns_improvements, t->exact ? "exact" : "bb", t->bound);
    }
    if (n_rules > 0 || same_per_curve)
        printf("constraints: rules=%d fixed_edges=%lld groups=%d\n", n_rules,
               (long long)cons.n_fixed, cons.n_groups);
    hbl_valences_free(&v);
    hbl_constraints_free(&cons);
    hbl_ideal_free(&id);
    hbl_surface_free(&s);
    if (dc.failed) fprintf(stderr, "warning: %d sub-problems could not be dumped\n", dc.failed);
    return rc;
}

int hbl_cli_valences(int argc, char **argv)
{
    const char *in = NULL, *out = NULL, *dump = NULL, *fmt = NULL, *val = NULL;
    hbl_valence_options o;
    memset(&o, 0, sizeof o);
    hbl_curve_rule *rules = NULL;
    int32_t n_rules = 0;
    int same_per_curve = 0, allow_x = 0;
    int exit_rc = HBL_EXIT_OK;
    for (int i = 1; i < argc; i++) {
        int rc;
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            valences_usage(stdout);
            return HBL_EXIT_OK;
        }
        if ((rc = hbl_cli_opt(argc, argv, &i, "-o", &val)) != 0) {
            if (rc < 0 && hbl_cli_missing(argv[i])) goto bad;
            out = val;
        } else if (!strcmp(argv[i], "--no-lns")) {
            o.no_lns = 1;
        } else if (!strcmp(argv[i], "--no-exact")) {
            o.no_exact = 1;
        } else if ((rc = hbl_cli_opt(argc, argv, &i, "--dump-subproblems", &val)) != 0) {
            if (rc < 0 && hbl_cli_missing(argv[i])) goto bad;
            dump = val;
        } else if ((rc = hbl_cli_opt(argc, argv, &i, "--format", &val)) != 0) {
            if (rc < 0 && hbl_cli_missing(argv[i])) goto bad;
            fmt = val;
        } else if ((rc = hbl_cli_opt(argc, argv, &i, "--dt", &val)) != 0) {
            long n;
            if (hbl_cli_int("--dt", rc < 0 ? NULL : val, 0, 1000000, &n)) goto bad;
            o.dt = (int32_t)n;
        } else if ((rc = hbl_cli_opt(argc, argv, &i, "--nodes", &val)) != 0) {
            long n;
            if (hbl_cli_int("--nodes", rc < 0 ? NULL : val, 0, LONG_MAX, &n)) goto bad;
            o.cp.max_nodes = n;
        } else if ((rc = hbl_cli_opt(argc, argv, &i, "--time-init", &val)) != 0 ||
                   (rc = hbl_cli_opt(argc, argv, &i, "--time-improve", &val)) != 0) {
            double t;
            if (hbl_cli_num(argv[i - (rc > 0)], rc < 0 ? NULL : val, "seconds", 0, 0, 1e9, 0, &t))
                goto bad;
            if (!strcmp(argv[i - 1], "--time-init")) o.cp.time_init = t == 0 ? 1e-9 : t;
            else o.cp.time_improve = t == 0 ? 1e-9 : t;
        } else if ((rc = hbl_cli_opt(argc, argv, &i, "--propagation", &val)) != 0) {
            if (rc < 0 && hbl_cli_missing(argv[i])) goto bad;
            if (!strcmp(val, "prop1")) o.cp.propagation = HBL_PROP_PROP1;
            else if (!strcmp(val, "table")) o.cp.propagation = HBL_PROP_TABLE;
            else {
                fprintf(stderr, "error: --propagation '%s': expected prop1 or table\n", val);
                goto bad;
            }
        } else if ((rc = hbl_cli_opt(argc, argv, &i, "--fix-curve", &val)) != 0) {
            hbl_curve_rule r;
            if (hbl_cli_curve_option(rc < 0 ? NULL : val, &r)) goto bad;
            hbl_curve_rule *nr = realloc(rules, ((size_t)n_rules + 1) * sizeof *nr);
            if (!nr) {
                fprintf(stderr, "error: out of memory\n");
                free(rules);
                return HBL_EXIT_INTERNAL;
            }
            rules = nr;
            rules[n_rules++] = r;
        } else if (!strcmp(argv[i], "--same-valence-per-curve")) {
            same_per_curve = 1;
        } else if (!strcmp(argv[i], "--allow-self-intersections")) {
            allow_x = 1;
        } else if (argv[i][0] == '-' || in) {
            fprintf(stderr, "error: unknown option or extra argument '%s'\n", argv[i]);
            goto bad;
        } else {
            in = argv[i];
        }
    }
    if (!in || !out) {
        fprintf(stderr, "error: %s\n", !in ? "no input file" : "no output file (-o VALENCES.txt)");
        goto bad;
    }
    {
        const char *what[] = {"input", "-o"};
        const char *paths[] = {in, out};
        if (hbl_cli_check_files(2, what, paths, 1)) {
            free(rules);
            return HBL_EXIT_USAGE;
        }
    }
    exit_rc = run_valences(in, out, fmt, dump, &o, rules, n_rules, same_per_curve, allow_x);
    free(rules);
    return exit_rc;
bad:
    free(rules);
    valences_usage(stderr);
    return HBL_EXIT_USAGE;
}
