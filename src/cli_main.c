/*
 * cli_main.c -- the main job, `hexbl IN -o OUT [options]`: every stage of the pipeline
 * (read, validate, ideal valences, decomposition and solve, layer topology, placement,
 * untangling, quality, write; paper 4.1-4.5, 5.1) through hbl_mesh_soup, with Gmsh-style
 * progress lines on stderr, the summary block at the end and the JSON report on request.
 * Uses only hexbl.h (and the command's own cli.h).
 */
#include "cli.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

enum { HBL_EXIT_STRICT = 4, MAX_RULES = 1024 };

static void main_usage(FILE *f)
{
    fprintf(f,
            "usage: hexbl IN -o OUT [options]\n"
            "Builds the all-hexahedral boundary layer of the watertight surface mesh IN and\n"
            "writes it to OUT (format from the extension: .msh .mesh .vtk): ideal valences,\n"
            "decomposition into sub-problems solved exactly (by branch and bound when too\n"
            "wide), layer topology, placement and untangling, validation and quality.\n"
            "options:\n"
            "  -o OUT                  the layer: hexes by class, wall quads Q_s, inner quads Q_I\n"
            "  --inner FILE            also write Q_I alone, oriented outward from the volume\n"
            "                          the layer leaves free (for a core mesher)\n"
            "  --report FILE.json      write the JSON report ('-': to stdout)\n"
            "  --extrude               n_e = 2 everywhere (the plain inward extrusion), no solver\n"
            "  --dt N                  distance threshold of the decomposition (default 2)\n"
            "  --nodes N               search nodes per sub-problem (default 150000; the\n"
            "                          neighbourhood search charges its work by estimated\n"
            "                          cost, a node of a wide search counting more): the\n"
            "                          budget of the search, the same on any machine, load and\n"
            "                          thread count (wall-clock safety caps: 60 s to a first\n"
            "                          solution, 30 s after it, a warning if one fires)\n"
            "  --time-init S           wall seconds to a first solution per sub-problem, and\n"
            "  --time-improve S        seconds of improvement after it, instead of the node\n"
            "                          budget (with neither: nodes; with one, the other is 30\n"
            "                          or 3 s): the valences may then differ between runs\n"
            "  --no-exact              the search alone, no exact method first\n");
    fprintf(f,
            "  --fix-curve A,B=N       valence N (1..4, or same: one along each chain) on every\n"
            "                          edge between the faces of entity tags A and B\n"
            "                          (repeatable)\n"
            "  --same-valence-per-curve  every feature curve (pair of adjacent tags) takes one\n"
            "                          valence along its whole length\n"
            "  --dump-subproblems DIR  write every sub-problem as DIR/sub_<i>_a<attempt>.hblp\n"
            "  --layers N              N graded layers (default 1: the single layer). N > 1:\n"
            "                          valences solved with n_e >= 2 on every edge (convex\n"
            "                          ridges extruded; a concave fan that would need a\n"
            "                          valence 1 beside it may be extruded too: --fix-curve),\n"
            "                          chord-free configurations, the single layer placed at\n"
            "                          the total thickness, then every hex split into N, N^2\n"
            "                          or N^3 along its wall-to-inside edges (not untangled\n"
            "                          again); hexes carry their layer (1 at the wall): VTK\n"
            "                          cell array 'layer', MSH physical groups layer_<i>\n"
            "  --growth G              height ratio of consecutive layers (default 1.2)\n"
            "  --first-height h        absolute first-layer height; the total thickness is\n"
            "                          h (G^N - 1) / (G - 1) (not with --thickness or\n"
            "                          --thickness-ratio, which give the total: then h follows)\n"
            "  --thickness H           absolute layer thickness (all layers together)\n"
            "  --thickness-ratio R     thickness R x the local Q_s edge length (default 0.5)\n"
            "  --proximity-fraction F  thickness at most F x the distance to the opposite wall\n"
            "                          reached through the inside (default 0.4)\n"
            "  --thickness-gradation G from a vertex to its neighbour the thinning factor grows\n"
            "                          by at most 1 + G, or the thickness by G x the edge\n"
            "                          (default 0.25; negative: none)\n"
            "  --no-proximity          no proximity cap on the thickness\n"
            "  --node-bound F          untangling keeps each inner node within F x its\n"
            "                          thickness of its placed position where the thickness\n"
            "                          was capped, 3 F elsewhere (default 1; <= 0: none)\n"
            "  --work-geometry N       work units for placement, untangling and degradation\n"
            "                          (default 2e8, about 120 s on one core of a 2026 x86\n"
            "                          machine): when they end, the best state reached is kept\n"
            "                          and a warning says so; the same layer on any machine,\n"
            "                          load and thread count (a wall-clock safety cap of 250 s\n"
            "                          stays, a warning if it fires)\n"
            "  --time-geometry S       wall seconds for them instead (the layer then depends\n"
            "                          on the machine's speed and load)\n"
            "  --no-degrade            keep the solved configuration where hexes stay inverted\n"
            "                          (default: simpler configurations there, down to the\n"
            "                          extrusion)\n");
    fprintf(f,
            "  --threads N             threads for the independent parts of the work (the\n"
            "                          sub-problems, the geometry's checks, placement and\n"
            "                          untangling cavities), 1..256 (default: the online\n"
            "                          processors); the output is the same for any N unless\n"
            "                          a wall clock cuts the work (the report's reproducible)\n"
            "  --no-fallback           where valence-1 edges exist and the first placement\n"
            "                          leaves >= 0.5%% of the hexes inverted, the first\n"
            "                          geometry pass gets %.0f%% of the budget; if that ends\n"
            "                          it with defects left, the valences are solved again\n"
            "                          with n_e >= 2 everywhere, placed with the rest but\n"
            "                          %.0f%% (kept for the degradation), and the better\n"
            "                          layer is kept (default);\n"
            "                          this option keeps the solved valences and gives the\n"
            "                          first pass the whole budget\n"
            "  --quality-rounds N      then up to N rounds that simplify the configuration at\n"
            "                          the worst hexes while the polished min SICN rises\n"
            "                          (default 4, 0: none; each round is a geometry pass)\n"
            "  --no-polish             keep the untangler's positions: no last pass moving\n"
            "                          the inner nodes of the worst hexes to raise their\n"
            "                          lowest SICN (default: that pass, on the layer and on\n"
            "                          the extrusion comparison)\n"
            "  --no-untangle           placement only\n"
            "  --no-geometry           topology only: the provisional node positions\n"
            "  --no-compare            skip the extrusion comparison (its quality in the report;\n"
            "                          it gets half the geometry budget)\n",
            100 * HBL_FALLBACK_FIRST_SHARE, 100 * HBL_DEGRADE_RESERVE);
    fprintf(f,
            "  --strict                exit 4 if hexes are left inverted, quads overlap or\n"
            "                          inner nodes lie outside the volume\n"
            "  --allow-self-intersections  mesh IN even if it crosses itself (by default\n"
            "                          refused, exit 2, naming two crossing faces and a point)\n"
            "  --format FMT            format of IN (msh, msh22, obj, off, mesh, vtk)\n"
            "  --out-format FMT        format of OUT and of --inner\n"
            "  -v                      more detail on stderr;  -q  errors only\n"
            "Every value is checked before IN is read: finite numbers, --dt in [1, 1000000],\n"
            "seconds in [0, 1e9] (--time-geometry > 0), --nodes in [1, 1e12],\n"
            "--work-geometry in [1, 1e15], --thickness in (0, 1e15],\n"
            "--thickness-ratio in (0, 100], --proximity-fraction in (0, 1],\n"
            "--thickness-gradation and --node-bound <= 100, --quality-rounds in [0, 1000],\n"
            "--layers in [1, 200], --growth in (0, 100], --first-height in (0, 1e15];\n"
            "a bad one is an error line naming the option, the value and the range, exit 1.\n"
            "exit codes: 0 ok (inverted hexes, overlaps or outside nodes left: a warning),\n"
            "1 usage (also an output that is IN or another output), 2 bad input or\n"
            "infeasible constraints (no output written), 3 internal error, 4 with --strict:\n"
            "inverted hexes, overlaps or nodes outside the volume left (the output is\n"
            "written).\n");
}

typedef struct main_args {
    const char *in, *out, *inner, *report, *dump, *fmt, *ofmt;
    int verbosity; /* 0 errors only, 1 default, 2 detail */
    int strict;
    hbl_mesh_options opt;
    hbl_curve_rule rules[MAX_RULES];
} main_args;

/* The ranges of the numeric options (README and --help say the same). */
#define MAX_SECONDS 1e9   /* about 31 years: any budget a user means */
#define MAX_THICKNESS 1e15 /* absolute: the mesh is not read yet; thicker than the model is
                             capped by the proximity rule anyway */

static int parse_time(const char *opt, const char *v, double *out)
{
    double t;
    if (hbl_cli_num(opt, v, "seconds", 0, 0, MAX_SECONDS, 0, &t)) return -1;
    *out = t == 0 ? 1e-9 : t; /* 0 means "the default" in the library: keep it "none" */
    return 0;
}

static int takes_value(const char *arg)
{
    static const char *const names[] = {
        "-o", "--inner", "--report", "--dump-subproblems", "--format", "--out-format", "--dt",
        "--time-init", "--time-improve", "--time-geometry", "--thickness", "--thickness-ratio",
        "--proximity-fraction", "--thickness-gradation", "--node-bound", "--quality-rounds",
        "--fix-curve", "--layers", "--growth", "--first-height", "--threads", "--nodes",
        "--work-geometry"};
    for (size_t k = 0; k < sizeof names / sizeof names[0]; k++)
        if (!strcmp(arg, names[k])) return 1;
    return 0;
}

/* 0 ok, 1 usage error (one error line printed), -1 --help printed. Every value is
 * checked here, before the mesh is read. */
static int parse_main_args(int argc, char **argv, main_args *a)
{
    hbl_mesh_options *o = &a->opt;
    o->compare_extrusion = 1;
    /* every online processor by default: the output does not depend on it */
    o->parallel.threads = hbl_cli_online_cpus();
    a->verbosity = 1;
    a->in = argv[0];
    for (int i = 1; i < argc; i++) {
        const char *val = NULL, *arg = argv[i];
        if (!strcmp(arg, "--help") || !strcmp(arg, "-h")) {
            main_usage(stdout);
            return -1;
        }
        if (!strcmp(arg, "--extrude")) o->extrude = 1;
        else if (!strcmp(arg, "--no-untangle")) o->geometry.no_untangle = 1;
        else if (!strcmp(arg, "--no-proximity")) o->geometry.no_proximity = 1;
        else if (!strcmp(arg, "--no-compare")) o->compare_extrusion = 0;
        else if (!strcmp(arg, "--no-degrade")) o->no_degrade = 1;
        else if (!strcmp(arg, "--no-polish")) o->no_polish = 1;
        else if (!strcmp(arg, "--no-fallback")) o->no_chord_free_fallback = 1;
        else if (!strcmp(arg, "--no-exact")) o->valences.no_exact = 1;
        else if (!strcmp(arg, "--no-geometry")) o->no_geometry = 1;
        else if (!strcmp(arg, "--same-valence-per-curve")) o->same_valence_per_curve = 1;
        else if (!strcmp(arg, "--strict")) a->strict = 1;
        else if (!strcmp(arg, "--allow-self-intersections")) o->allow_self_intersections = 1;
        else if (!strcmp(arg, "-v")) a->verbosity = 2;
        else if (!strcmp(arg, "-q")) a->verbosity = 0;
        else if (!takes_value(arg)) {
            fprintf(stderr, "error: unknown option or extra argument '%s'\n", arg);
            return 1;
        } else if (i + 1 >= argc) {
            return hbl_cli_missing(arg);
        } else if ((val = argv[++i]) == NULL) {
            return 1;
        } else if (!strcmp(arg, "-o")) a->out = val;
        else if (!strcmp(arg, "--inner")) a->inner = val;
        else if (!strcmp(arg, "--report")) a->report = val;
        else if (!strcmp(arg, "--dump-subproblems")) a->dump = val;
        else if (!strcmp(arg, "--format")) a->fmt = val;
        else if (!strcmp(arg, "--out-format")) a->ofmt = val;
        else if (!strcmp(arg, "--dt")) {
            long n;
            if (hbl_cli_int(arg, val, 1, 1000000, &n)) return 1;
            o->valences.dt = (int32_t)n;
        } else if (!strcmp(arg, "--time-init")) {
            if (parse_time(arg, val, &o->valences.cp.time_init)) return 1;
        } else if (!strcmp(arg, "--time-improve")) {
            if (parse_time(arg, val, &o->valences.cp.time_improve)) return 1;
        } else if (!strcmp(arg, "--nodes")) {
            double n; /* 4e4 as well as 40000 */
            if (hbl_cli_num(arg, val, "a count", 1, 0, 1e12, 0, &n)) return 1;
            o->valences.cp.max_nodes = (int64_t)n;
        } else if (!strcmp(arg, "--work-geometry")) {
            double n;
            if (hbl_cli_num(arg, val, "work units", 1, 0, 1e15, 0, &n)) return 1;
            o->geometry.max_work = (int64_t)n;
        } else if (!strcmp(arg, "--time-geometry")) {
            if (hbl_cli_num(arg, val, "seconds, a finite number > 0", 0, 1, MAX_SECONDS, 0,
                            &o->geometry.time_geometry))
                return 1;
        } else if (!strcmp(arg, "--thickness")) {
            if (hbl_cli_num(arg, val, NULL, 0, 1, MAX_THICKNESS, 0, &o->geometry.thickness))
                return 1;
        } else if (!strcmp(arg, "--thickness-ratio")) {
            if (hbl_cli_num(arg, val, NULL, 0, 1, 100, 0, &o->geometry.thickness_ratio))
                return 1;
        } else if (!strcmp(arg, "--proximity-fraction")) {
            if (hbl_cli_num(arg, val, NULL, 0, 1, 1, 0, &o->geometry.proximity_fraction))
                return 1;
        } else if (!strcmp(arg, "--thickness-gradation")) {
            double g;
            if (hbl_cli_num(arg, val, "a number (negative: no bound)", -HUGE_VAL, 1, 100, 0, &g))
                return 1;
            o->geometry.thickness_gradation = g == 0 ? 1e-12 : g; /* 0 is the default */
        } else if (!strcmp(arg, "--quality-rounds")) {
            long n;
            if (hbl_cli_int(arg, val, 0, 1000, &n)) return 1;
            o->quality_rounds = n == 0 ? -1 : (int32_t)n; /* 0 is the library's default */
        } else if (!strcmp(arg, "--node-bound")) {
            double f;
            if (hbl_cli_num(arg, val, "a number (<= 0: no bound)", -HUGE_VAL, 1, 100, 0, &f))
                return 1;
            o->geometry.node_bound = f > 0 ? f : -1;
        } else if (!strcmp(arg, "--threads")) {
            long n;
            if (hbl_cli_int(arg, val, 1, 256, &n)) return 1;
            o->parallel.threads = (int)n;
        } else if (!strcmp(arg, "--layers")) {
            long n;
            if (hbl_cli_int(arg, val, 1, HBL_MAX_LAYERS, &n)) return 1;
            o->layers = (int32_t)n;
        } else if (!strcmp(arg, "--growth")) {
            if (hbl_cli_num(arg, val, NULL, 0, 1, 100, 0, &o->growth)) return 1;
        } else if (!strcmp(arg, "--first-height")) {
            if (hbl_cli_num(arg, val, NULL, 0, 1, MAX_THICKNESS, 0, &o->first_height)) return 1;
        } else if (!strcmp(arg, "--fix-curve")) {
            if (o->n_rules >= MAX_RULES) {
                fprintf(stderr, "error: --fix-curve: more than %d rules\n", MAX_RULES);
                return 1;
            }
            if (hbl_cli_curve_option(val, &a->rules[o->n_rules])) return 1;
            o->n_rules++;
        } else {
            fprintf(stderr, "error: unknown option or extra argument '%s'\n", arg);
            return 1;
        }
    }
    o->rules = a->rules;
    if (!a->out) {
        fprintf(stderr, "error: no output file (-o OUT)\n");
        return 1;
    }
    if (o->first_height > 0 && (o->geometry.thickness > 0 || o->geometry.thickness_ratio > 0)) {
        fprintf(stderr, "error: --first-height gives the total thickness with --layers and "
                        "--growth: not with --thickness or --thickness-ratio\n");
        return 1;
    }
    if (o->extrude && (o->n_rules > 0 || o->same_valence_per_curve)) {
        fprintf(stderr, "error: --fix-curve / --same-valence-per-curve need the solver, not "
                        "--extrude\n");
        return 1;
    }
    return 0;
}

/* Gmsh-style lines on stderr, filtered by the verbosity. */
static void log_line(void *user, int level, const char *line)
{
    const main_args *a = user;
    if (level == 0 && a->verbosity >= 1) fprintf(stderr, "Warning : %s\n", line);
    else if (level == 1 && a->verbosity >= 1) fprintf(stderr, "Info    : %s\n", line);
    else if (level >= 2 && a->verbosity >= 2) fprintf(stderr, "Info    :   %s\n", line);
}

static double wall_now(void)
{
    struct timespec ts;
    if (timespec_get(&ts, TIME_UTC) != TIME_UTC) return 0;
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The layer and --inner, staged (written under temporary names, not yet renamed). */
static int stage_outputs(const main_args *a, hbl_format out_fmt, const hbl_mesh_result *res,
                         hbl_output staged[2], hbl_diag *d)
{
    hbl_soup o;
    /* N graded layers: the refined layer is the output (and its Q_I the top of layer N) */
    const hbl_layer *l = res->refined.n_hexes ? &res->refined : &res->layer;
    if (hbl_layer_to_soup(l, &o, d) != HBL_OK) return hbl_cli_report(d);
    int rc = 0;
    hbl_write_options wo;
    memset(&wo, 0, sizeof wo);
    wo.parallel = a->opt.parallel;
    if (hbl_write_staged(a->out, out_fmt, &o, &wo, &staged[0], d) != HBL_OK)
        rc = hbl_cli_report(d);
    hbl_soup_free(&o);
    if (rc || !a->inner) return rc;
    if (hbl_layer_inner_soup(l, &o, d) != HBL_OK) return hbl_cli_report(d);
    hbl_format inner_fmt = a->ofmt ? out_fmt : hbl_format_from_path(a->inner);
    if (inner_fmt == HBL_FMT_AUTO) inner_fmt = out_fmt;
    if (hbl_write_staged(a->inner, inner_fmt, &o, &wo, &staged[1], d) != HBL_OK)
        rc = hbl_cli_report(d);
    hbl_soup_free(&o);
    return rc;
}

/* The report staged, or printed to stdout for "-" (after the commit, by the caller). */
static int stage_report(const char *path, const hbl_report *r, hbl_output *staged,
                        char **json, hbl_diag *d)
{
    if (hbl_report_json(r, json, d) != HBL_OK) return hbl_cli_report(d);
    if (!strcmp(path, "-")) return 0;
    if (hbl_text_write_staged(path, *json, staged, d) != HBL_OK) {
        fprintf(stderr, "error: cannot write the report: %s\n", d->message);
        return HBL_EXIT_INPUT;
    }
    return 0;
}

static int run_main(main_args *a)
{
    hbl_format out_fmt = a->ofmt ? hbl_format_from_name(a->ofmt) : hbl_format_from_path(a->out);
    if (out_fmt == HBL_FMT_AUTO) {
        fprintf(stderr, "error: cannot tell the output format of %s (use --out-format)\n",
                a->out);
        return HBL_EXIT_USAGE;
    }
    {
        const char *what[] = {"input", "-o", "--inner", "--report"};
        const char *paths[] = {a->in, a->out, a->inner, a->report};
        int rc = hbl_cli_check_files(4, what, paths, 1);
        if (rc) return rc;
    }
    hbl_cli_dump dump = {a->dump, a->in, 0};
    if (a->dump) {
        int mk = hbl_cli_mkdir(a->dump);
        if (mk) return mk == -2 ? HBL_EXIT_USAGE : HBL_EXIT_INPUT;
        a->opt.valences.on_subproblem = hbl_cli_dump_subproblem;
        a->opt.valences.user = &dump;
    }
    hbl_diag d;
    memset(&d, 0, sizeof d);
    d.log = log_line;
    d.log_user = a;
    double t0 = wall_now();
    hbl_soup soup;
    int rc = hbl_cli_read(a->in, a->fmt, &soup, &d);
    if (rc) return rc;
    double t_read = wall_now() - t0;
    int64_t rss_read = hbl_peak_rss_bytes();
    if (a->verbosity >= 1)
        fprintf(stderr, "Info    : read %s: %lld points, %lld faces, %.3f s\n", a->in,
                (long long)soup.n_points, (long long)soup.n_faces, t_read);
    hbl_mesh_result res;
    hbl_status st = hbl_mesh_soup_take(&soup, a->in, &a->opt, &res, &d);
    if (st != HBL_OK) {
        rc = hbl_cli_report(&d);
        hbl_mesh_result_free(&res);
        return rc;
    }
    /* all outputs or none: every file is written under its temporary name first and
     * renamed only when all of them are */
    double t1 = wall_now();
    hbl_output staged[3];
    memset(staged, 0, sizeof staged);
    char *json = NULL;
    rc = stage_outputs(a, out_fmt, &res, staged, &d);
    hbl_report *r = &res.report;
    r->t_read = t_read;
    r->rss_read = rss_read;
    r->t_write = wall_now() - t1;
    r->rss_write = hbl_peak_rss_bytes();
    if (r->rss_write >= 0) r->peak_rss = r->rss_write;
    r->t_total += t_read + r->t_write;
    if (!rc && a->report) rc = stage_report(a->report, r, &staged[2], &json, &d);
    for (int k = 0; k < 3 && !rc; k++)
        if (hbl_output_commit(&staged[k], &d) != HBL_OK) rc = hbl_cli_report(&d);
    for (int k = 0; k < 3; k++) hbl_output_discard(&staged[k]);
    if (!rc && json && !strcmp(a->report, "-")) fputs(json, stdout);
    free(json);
    if (!rc && a->verbosity >= 1)
        fprintf(stderr, "Info    : wrote %s%s%s, %.3f s\n", a->out, a->inner ? " and " : "",
                a->inner ? a->inner : "", r->t_write);
    if (!rc && a->verbosity >= 1) {
        char *text = NULL;
        if (hbl_report_summary(r, &text, &d) == HBL_OK) fputs(text, stderr);
        free(text);
    }
    if (dump.failed && a->verbosity >= 1)
        fprintf(stderr, "Warning : %d sub-problems could not be dumped\n", dump.failed);
    if (!rc && a->strict && (r->quality.n_inverted > 0 || r->overlaps > 0 || r->outside_nodes > 0)) rc = HBL_EXIT_STRICT;
    hbl_mesh_result_free(&res);
    return rc;
}

int hbl_cli_main(int argc, char **argv)
{
    main_args *a = calloc(1, sizeof *a);
    if (!a) {
        fprintf(stderr, "error: out of memory\n");
        return HBL_EXIT_INTERNAL;
    }
    int rc = parse_main_args(argc, argv, a);
    if (rc < 0) rc = HBL_EXIT_OK;
    else if (rc > 0) {
        fprintf(stderr, "usage: hexbl IN -o OUT [options]  (hexbl IN --help lists them)\n");
        rc = HBL_EXIT_USAGE;
    } else {
        rc = run_main(a);
    }
    free(a);
    return rc;
}
