/*
 * cli_layer.c -- `hexbl layer IN -o OUT`: the hex boundary layer topology (layer.c, paper
 * 3.4 Algorithm 1 and 4.1) on a surface mesh, with the extrusion, solver or given
 * valences, written in any writer format; --check runs the validator (validate.c).
 */
#define _POSIX_C_SOURCE 200809L
#include "cli.h"

#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

static void layer_usage(FILE *f)
{
    fprintf(f,
            "usage: hexbl layer IN -o OUT [--valences extrude|solve|FILE] [--inner INNER_OUT]\n"
            "                  [--check] [--thickness H | --thickness-ratio R] [--no-geometry]\n"
            "                  [--fraction F] [--format FMT] [--out-format FMT]\n"
            "                  [--allow-self-intersections]\n"
            "Builds the all-hex boundary layer on the surface IN, conformal with its\n"
            "midpoint subdivision, and writes it to OUT (format from the extension):\n"
            "hexahedra with their class (extrusion / ideal_feature / irregular), the wall\n"
            "quads Q_s and the inner boundary quads Q_I.\n"
            "  --valences extrude  n_e = 2 on every edge (default): the inward extrusion\n"
            "  --valences solve    the solver: seeds, sub-problems, branch and bound\n"
            "                      (as hexbl valences with its defaults)\n"
            "  --valences FILE     one line per surface edge 'a b n', 1-based vertex ids of\n"
            "                      IN, n in 1..4; '#' starts a comment\n"
            "  --inner INNER_OUT   also write Q_I alone, oriented outward from the volume\n"
            "                      the layer leaves free (input convention)\n"
            "  --check             validate the layer before writing (exit 3 if invalid)\n"
            "  --thickness H       layer thickness H (absolute)\n"
            "  --thickness-ratio R thickness R x the local Q_s edge length (default 0.5)\n"
            "  --no-geometry       keep the provisional positions of the topology stage (no\n"
            "                      placement, untangling or overlap handling)\n"
            "  --fraction F        with --no-geometry: inner nodes at F x the local edge\n"
            "                      length (default 0.3)\n"
            "  --allow-self-intersections  build on a surface that crosses itself (by\n"
            "                      default refused, exit 2)\n"
            "The summary line gives the hex quality (min/mean SICN and scaled Jacobian,\n"
            "inverted hexes) and the overlapping quad pairs of Q_I that remain.\n");
}

/* ---- valences from a file ----------------------------------------------------------------- */

typedef struct vkey {
    double x[3];
    int32_t v;
} vkey;

static int vkey_cmp(const void *pa, const void *pb)
{
    const vkey *a = pa, *b = pb;
    for (int c = 0; c < 3; c++)
        if (a->x[c] != b->x[c]) return a->x[c] < b->x[c] ? -1 : 1;
    return 0;
}

/* Input point (0-based) -> surface vertex, -1 for points no face uses. Points merged by
 * position map to the vertex at that position. */
static int32_t *point_to_vertex(const hbl_soup *soup, const hbl_surface *s)
{
    int32_t *map = malloc((size_t)(soup->n_points > 0 ? soup->n_points : 1) * sizeof(int32_t));
    vkey *keys = malloc((size_t)(s->nv > 0 ? s->nv : 1) * sizeof(vkey));
    if (!map || !keys) {
        free(map);
        free(keys);
        return NULL;
    }
    for (int64_t p = 0; p < soup->n_points; p++) map[p] = -1;
    for (int32_t v = 0; v < s->nv; v++) {
        memcpy(keys[v].x, s->xyz + 3 * (int64_t)v, sizeof keys[v].x);
        keys[v].v = v;
    }
    qsort(keys, (size_t)s->nv, sizeof(vkey), vkey_cmp);
    for (int64_t p = 0; p < soup->n_points; p++) {
        vkey k;
        memcpy(k.x, soup->xyz + 3 * p, sizeof k.x);
        for (int c = 0; c < 3; c++) k.x[c] += 0.0; /* -0 and +0 are one position */
        vkey *hit = bsearch(&k, keys, (size_t)s->nv, sizeof(vkey), vkey_cmp);
        if (hit) map[p] = hit->v;
    }
    free(keys);
    return map;
}

static int32_t edge_between(const hbl_surface *s, int32_t a, int32_t b)
{
    for (int64_t k = s->star_off[a]; k < s->star_off[a + 1]; k++) {
        int32_t e = s->star_edge[k];
        if ((s->e_vtx[2 * e] == a && s->e_vtx[2 * e + 1] == b) ||
            (s->e_vtx[2 * e] == b && s->e_vtx[2 * e + 1] == a))
            return e;
    }
    return -1;
}

static int read_valence_file(const char *path, const hbl_soup *soup, const hbl_surface *s,
                             int8_t *n)
{
    struct stat st;
    if (stat(path, &st) == 0 && !S_ISREG(st.st_mode)) {
        fprintf(stderr, "error: valence file %s: not a regular file\n", path);
        return HBL_EXIT_INPUT;
    }
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "error: cannot open valence file %s\n", path);
        return HBL_EXIT_INPUT;
    }
    int32_t *map = point_to_vertex(soup, s);
    if (!map) {
        fclose(f);
        fprintf(stderr, "error: out of memory\n");
        return HBL_EXIT_INTERNAL;
    }
    memset(n, 0, (size_t)s->ne);
    char line[512];
    long lineno = 0;
    int rc = 0;
    while (!rc && fgets(line, sizeof line, f)) {
        lineno++;
        char *hash = strchr(line, '#');
        if (hash) *hash = '\0';
        char *p = line;
        while (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\n') p++;
        if (!*p) continue;
        long a, b, v;
        char extra;
        if (sscanf(p, "%ld %ld %ld %c", &a, &b, &v, &extra) != 3) {
            fprintf(stderr, "error: %s:%ld: expected 'a b n'\n", path, lineno);
            rc = HBL_EXIT_INPUT;
            break;
        }
        if (a < 1 || b < 1 || a > soup->n_points || b > soup->n_points || map[a - 1] < 0 ||
            map[b - 1] < 0) {
            fprintf(stderr, "error: %s:%ld: vertex %ld or %ld is not a vertex of the surface\n",
                    path, lineno, a, b);
            rc = HBL_EXIT_INPUT;
            break;
        }
        int32_t e = edge_between(s, map[a - 1], map[b - 1]);
        if (e < 0 || v < 1 || v > 4 || n[e]) {
            fprintf(stderr, "error: %s:%ld: %s\n", path, lineno,
                    e < 0 ? "no surface edge joins these vertices"
                    : n[e] ? "this edge was given before"
                           : "the valence must be 1..4");
            rc = HBL_EXIT_INPUT;
            break;
        }
        n[e] = (int8_t)v;
    }
    for (int32_t e = 0; e < s->ne && !rc; e++)
        if (!n[e]) {
            fprintf(stderr, "error: %s: no valence for the edge %d %d\n", path,
                    s->v_input[s->e_vtx[2 * e]] + 1, s->v_input[s->e_vtx[2 * e + 1]] + 1);
            rc = HBL_EXIT_INPUT;
        }
    free(map);
    fclose(f);
    return rc;
}

/* ---- valences from the solver ---------------------------------------------------------------- */

/* Seeds, decomposition and branch and bound (hbl_valences_compute, paper 4.2-4.4), default
 * budgets; the summary goes to stderr. */
static int solve_valences(const hbl_surface *s, const hbl_ideal *id, int8_t *n, hbl_diag *d)
{
    hbl_valences v;
    if (hbl_valences_compute(s, id, NULL, &v, d) != HBL_OK) return hbl_cli_report(d);
    memcpy(n, v.n, (size_t)s->ne);
    fprintf(stderr, "valences: %d seeds, %d sub-problems, energy %.6g (extrusion %.6g), %.3f s\n",
            v.n_seeds, v.n_sub, v.energy, v.energy_all2, v.t_total);
    hbl_valences_free(&v);
    return 0;
}

/* ---- outputs --------------------------------------------------------------------------------- */

/* Q_I alone (hbl_layer_inner_soup: oriented out of the volume the layer leaves free),
 * staged. */
static int stage_inner(const char *path, const hbl_layer *l, hbl_output *staged, hbl_diag *d)
{
    hbl_soup o;
    if (hbl_layer_inner_soup(l, &o, d) != HBL_OK) return hbl_cli_report(d);
    int rc = hbl_write_staged(path, HBL_FMT_AUTO, &o, NULL, staged, d) != HBL_OK
                 ? hbl_cli_report(d) : 0;
    hbl_soup_free(&o);
    return rc;
}

static int parse_args(int argc, char **argv, const char **in, const char **out,
                      const char **valences, const char **inner, int *check, double *frac,
                      hbl_geometry_options *geo, int *no_geometry, int *allow_x,
                      const char **fmt, const char **ofmt)
{
    for (int i = 1; i < argc; i++) {
        const char *val = NULL;
        int rc;
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            layer_usage(stdout);
            return -1;
        }
        if (!strcmp(argv[i], "--check")) {
            *check = 1;
            continue;
        }
        if (!strcmp(argv[i], "--no-geometry")) {
            *no_geometry = 1;
            continue;
        }
        if (!strcmp(argv[i], "--allow-self-intersections")) {
            *allow_x = 1;
            continue;
        }
        if ((rc = hbl_cli_opt(argc, argv, &i, "--thickness", &val)) != 0) {
            if (hbl_cli_num("--thickness", rc < 0 ? NULL : val, NULL, 0, 1, 1e15, 0,
                            &geo->thickness))
                return 1;
            continue;
        }
        if ((rc = hbl_cli_opt(argc, argv, &i, "--thickness-ratio", &val)) != 0) {
            if (hbl_cli_num("--thickness-ratio", rc < 0 ? NULL : val, NULL, 0, 1, 100, 0,
                            &geo->thickness_ratio))
                return 1;
            continue;
        }
        if ((rc = hbl_cli_opt(argc, argv, &i, "-o", &val)) != 0) {
            if (rc < 0) return hbl_cli_missing(argv[i]);
            *out = val;
            continue;
        }
        if ((rc = hbl_cli_opt(argc, argv, &i, "--valences", &val)) != 0) {
            if (rc < 0) return hbl_cli_missing(argv[i]);
            *valences = val;
            continue;
        }
        if ((rc = hbl_cli_opt(argc, argv, &i, "--inner", &val)) != 0) {
            if (rc < 0) return hbl_cli_missing(argv[i]);
            *inner = val;
            continue;
        }
        if ((rc = hbl_cli_opt(argc, argv, &i, "--format", &val)) != 0) {
            if (rc < 0) return hbl_cli_missing(argv[i]);
            *fmt = val;
            continue;
        }
        if ((rc = hbl_cli_opt(argc, argv, &i, "--out-format", &val)) != 0) {
            if (rc < 0) return hbl_cli_missing(argv[i]);
            *ofmt = val;
            continue;
        }
        if ((rc = hbl_cli_opt(argc, argv, &i, "--fraction", &val)) != 0) {
            if (hbl_cli_num("--fraction", rc < 0 ? NULL : val, NULL, 0, 1, 10, 0, frac)) return 1;
            continue;
        }
        if (argv[i][0] == '-' || *in) {
            fprintf(stderr, "error: unknown option or extra argument '%s'\n", argv[i]);
            return 1;
        }
        *in = argv[i];
    }
    if (!*in || !*out) {
        fprintf(stderr, "error: %s\n", !*in ? "no input file" : "no output file (-o OUT)");
        return 1;
    }
    return 0;
}

int hbl_cli_layer(int argc, char **argv)
{
    const char *in = NULL, *out = NULL, *valences = "extrude", *inner = NULL, *fmt = NULL,
               *ofmt = NULL;
    int check = 0, no_geometry = 0, allow_x = 0;
    double frac = 0.3;
    hbl_geometry_options geo;
    memset(&geo, 0, sizeof geo);
    int pa = parse_args(argc, argv, &in, &out, &valences, &inner, &check, &frac, &geo,
                        &no_geometry, &allow_x, &fmt, &ofmt);
    if (pa < 0) return HBL_EXIT_OK;
    if (pa > 0) {
        layer_usage(stderr);
        return HBL_EXIT_USAGE;
    }
    hbl_format out_fmt = ofmt ? hbl_format_from_name(ofmt) : hbl_format_from_path(out);
    if (out_fmt == HBL_FMT_AUTO) {
        fprintf(stderr, "error: cannot tell the output format of %s (use --out-format)\n", out);
        return HBL_EXIT_USAGE;
    }
    {
        int file = strcmp(valences, "extrude") && strcmp(valences, "solve");
        const char *what[] = {"input", "--valences", "-o", "--inner"};
        const char *paths[] = {in, file ? valences : NULL, out, inner};
        int rc = hbl_cli_check_files(4, what, paths, 2);
        if (rc) return rc;
    }
    hbl_diag d;
    memset(&d, 0, sizeof d);
    d.log = hbl_cli_log_stderr;
    hbl_soup soup;
    hbl_surface s;
    hbl_ideal id;
    hbl_layer l;
    memset(&s, 0, sizeof s);
    memset(&id, 0, sizeof id);
    memset(&l, 0, sizeof l);
    int8_t *n = NULL;
    int rc = hbl_cli_read(in, fmt, &soup, &d);
    if (rc) return rc;
    double t0 = 0, t_build = 0, t_check = 0;
    if (hbl_surface_build(&soup, in, &s, &d) != HBL_OK ||
        (!allow_x && hbl_surface_check_self_intersections(&s, in, &d) != HBL_OK) ||
        hbl_ideal_compute(&s, &id, &d) != HBL_OK) {
        rc = hbl_cli_report(&d);
        goto done;
    }
    n = malloc((size_t)s.ne + 1);
    if (!n) {
        rc = HBL_EXIT_INTERNAL;
        goto done;
    }
    if (!strcmp(valences, "extrude")) memset(n, 2, (size_t)s.ne);
    else if (!strcmp(valences, "solve")) rc = solve_valences(&s, &id, n, &d);
    else rc = read_valence_file(valences, &soup, &s, n);
    if (rc) goto done;
    hbl_layer_options lo = {frac, 0};
    t0 = (double)clock();
    if (hbl_layer_build(&s, n, &id, &lo, &l, &d) != HBL_OK) {
        rc = hbl_cli_report(&d);
        goto done;
    }
    t_build = ((double)clock() - t0) / CLOCKS_PER_SEC;
    if (check) {
        t0 = (double)clock();
        if (hbl_layer_validate(&s, n, &l, &d) != HBL_OK) {
            rc = hbl_cli_report(&d);
            goto done;
        }
        t_check = ((double)clock() - t0) / CLOCKS_PER_SEC;
    }
    hbl_geometry_result gr;
    memset(&gr, 0, sizeof gr);
    if (!no_geometry && hbl_layer_geometry(&s, &l, &geo, &gr, &d) != HBL_OK) {
        hbl_geometry_result_free(&gr);
        rc = hbl_cli_report(&d);
        goto done;
    }
    hbl_soup o;
    if (hbl_layer_to_soup(&l, &o, &d) != HBL_OK) {
        hbl_geometry_result_free(&gr);
        rc = hbl_cli_report(&d);
        goto done;
    }
    /* both files or neither */
    hbl_output staged[2];
    memset(staged, 0, sizeof staged);
    if (hbl_write_staged(out, out_fmt, &o, NULL, &staged[0], &d) != HBL_OK)
        rc = hbl_cli_report(&d);
    hbl_soup_free(&o);
    if (!rc && inner) rc = stage_inner(inner, &l, &staged[1], &d);
    for (int k = 0; k < 2 && !rc; k++)
        if (hbl_output_commit(&staged[k], &d) != HBL_OK) rc = hbl_cli_report(&d);
    for (int k = 0; k < 2; k++) hbl_output_discard(&staged[k]);
    if (!rc) {
        printf("layer: %lld nodes, %lld hexes (extrusion %lld, ideal_feature %lld, irregular "
               "%lld), %lld wall quads, %lld inner quads, built in %.3f s",
               (long long)l.n_nodes, (long long)l.n_hexes,
               (long long)l.n_class[HBL_CLASS_EXTRUSION],
               (long long)l.n_class[HBL_CLASS_IDEAL_FEATURE],
               (long long)l.n_class[HBL_CLASS_IRREGULAR], (long long)l.n_wall,
               (long long)l.n_inner, t_build);
        if (check) printf(", check ok in %.3f s", t_check);
        if (!no_geometry)
            printf("; geometry: SICN min %.3f mean %.3f, scaled Jacobian min %.3f mean %.3f, "
                   "%lld inverted, %lld overlaps, %d rounds, %.3f s",
                   gr.quality.min_sicn, gr.quality.mean_sicn, gr.quality.min_sj,
                   gr.quality.mean_sj, (long long)gr.quality.n_inverted,
                   (long long)gr.n_overlaps, gr.rounds, gr.seconds);
        printf("\n");
    }
    hbl_geometry_result_free(&gr);
done:
    free(n);
    hbl_layer_free(&l);
    hbl_ideal_free(&id);
    hbl_surface_free(&s);
    hbl_soup_free(&soup);
    return rc;
}
