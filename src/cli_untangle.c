/*
 * cli_untangle.c -- `hexbl untangle IN -o OUT [--fixed boundary|tag] [options]`: untangle
 * and smooth any hex mesh with the library's untangler (paper section 4.5), the fixed
 * vertices being those of the boundary faces (default) or those the file marks (MEDIT
 * RequiredVertices, Gmsh entity / physical group named "fixed").
 *
 * Prints one summary line; writes OUT even when some hexes stay inverted (the best
 * positions reached), and then exits with the error that says so.
 */
#include "cli.h"

#include <stdlib.h>
#include <string.h>

static void usage(FILE *f)
{
    fprintf(f,
            "usage: hexbl untangle IN -o OUT [--fixed boundary|tag] [--theta T]\n"
            "                      [--layers K] [--sj S] [--time-limit SECONDS]\n"
            "                      [--format FMT] [--out-format FMT]\n\n"
            "Moves the free vertices of the hex mesh IN so that every hex corner has a\n"
            "positive Jacobian, smoothing towards cubes (Winslow energy with the\n"
            "regularisation of Garanzha et al. 2021, in cavities around bad hexes).\n\n"
            "  --fixed boundary  vertices of boundary faces do not move (default)\n"
            "  --fixed tag       vertices the file marks do not move: MEDIT RequiredVertices,\n"
            "                    Gmsh entity or physical group named \"fixed\"\n"
            "  --theta T         weight of the volume term in [0,1] (default 0.5)\n"
            "  --layers K        cavity growth (default 2); 0: the whole mesh at once\n"
            "  --sj S            hexes with scaled Jacobian below S are improved too (0.5)\n"
            "  --time-limit S    stop after S seconds (reports what it reached)\n"
            "  --threads N       threads for separate cavities, 1..256 (default: the online\n"
            "                    processors; the result is the same for any N)\n"
            "  --format FMT      input format (default: from the extension)\n"
            "  --out-format FMT  output format (default: from the extension)\n");
}

typedef struct face_key {
    int32_t v[4]; /* sorted */
    int64_t face; /* hex * 6 + local face */
} face_key;

static int cmp_face(const void *a, const void *b)
{
    const face_key *x = a, *y = b;
    for (int i = 0; i < 4; i++)
        if (x->v[i] != y->v[i]) return x->v[i] < y->v[i] ? -1 : 1;
    return x->face < y->face ? -1 : x->face > y->face;
}

/* Mark the vertices of faces that belong to one hex only. 0 ok, -1 out of memory. */
static int mark_boundary(const hbl_soup *s, uint8_t *fixed)
{
    static const int F[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4},
                                {1, 2, 6, 5}, {2, 3, 7, 6}, {3, 0, 4, 7}};
    int64_t n = 6 * s->n_hexes;
    face_key *k = malloc(sizeof *k * (size_t)(n > 0 ? n : 1));
    if (!k) return -1;
    for (int64_t h = 0; h < s->n_hexes; h++)
        for (int f = 0; f < 6; f++) {
            face_key *q = &k[6 * h + f];
            for (int i = 0; i < 4; i++) q->v[i] = s->hex_vtx[8 * h + F[f][i]];
            for (int i = 1; i < 4; i++) /* insertion sort of 4 */
                for (int j = i; j > 0 && q->v[j - 1] > q->v[j]; j--) {
                    int32_t t = q->v[j];
                    q->v[j] = q->v[j - 1];
                    q->v[j - 1] = t;
                }
            q->face = 6 * h + f;
        }
    qsort(k, (size_t)n, sizeof *k, cmp_face);
    for (int64_t a = 0; a < n;) {
        int64_t b = a + 1;
        while (b < n && !memcmp(k[a].v, k[b].v, sizeof k[a].v)) b++;
        if (b - a == 1)
            for (int i = 0; i < 4; i++) fixed[k[a].v[i]] = 1;
        a = b;
    }
    free(k);
    return 0;
}

int hbl_cli_untangle(int argc, char **argv)
{
    const char *in = NULL, *out = NULL, *fixed_mode = "boundary", *fmt = NULL, *ofmt = NULL;
    const char *val = NULL;
    hbl_untangle_options o;
    hbl_untangle_default_options(&o);
    o.parallel.threads = hbl_cli_online_cpus();
    for (int i = 1; i < argc; i++) {
        int r;
        double dv;
        long lv;
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return HBL_EXIT_OK;
        } else if ((r = hbl_cli_opt(argc, argv, &i, "-o", &val)) != 0) {
            if (r < 0) goto missing;
            out = val;
        } else if ((r = hbl_cli_opt(argc, argv, &i, "--fixed", &val)) != 0) {
            if (r < 0) goto missing;
            if (strcmp(val, "boundary") && strcmp(val, "tag")) {
                fprintf(stderr, "error: --fixed takes 'boundary' or 'tag', not '%s'\n", val);
                return HBL_EXIT_USAGE;
            }
            fixed_mode = val;
        } else if ((r = hbl_cli_opt(argc, argv, &i, "--theta", &val)) != 0) {
            if (r < 0) goto missing;
            if (hbl_cli_num("--theta", val, NULL, 0, 0, 1, 0, &dv)) return HBL_EXIT_USAGE;
            o.theta = dv;
        } else if ((r = hbl_cli_opt(argc, argv, &i, "--sj", &val)) != 0) {
            if (r < 0) goto missing;
            if (hbl_cli_num("--sj", val, NULL, -1, 0, 2, 0, &dv)) return HBL_EXIT_USAGE;
            o.sj_threshold = dv;
        } else if ((r = hbl_cli_opt(argc, argv, &i, "--time-limit", &val)) != 0) {
            if (r < 0) goto missing;
            if (hbl_cli_num("--time-limit", val, "seconds", 0, 0, 1e9, 0, &dv))
                return HBL_EXIT_USAGE;
            o.time_limit = dv;
        } else if ((r = hbl_cli_opt(argc, argv, &i, "--threads", &val)) != 0) {
            if (r < 0) goto missing;
            if (hbl_cli_int("--threads", val, 1, 256, &lv)) return HBL_EXIT_USAGE;
            o.parallel.threads = (int)lv;
        } else if ((r = hbl_cli_opt(argc, argv, &i, "--layers", &val)) != 0) {
            if (r < 0) goto missing;
            if (hbl_cli_int("--layers", val, 0, 1000, &lv)) return HBL_EXIT_USAGE;
            o.cavity_layers = (int)lv;
        } else if ((r = hbl_cli_opt(argc, argv, &i, "--format", &val)) != 0) {
            if (r < 0) goto missing;
            fmt = val;
        } else if ((r = hbl_cli_opt(argc, argv, &i, "--out-format", &val)) != 0) {
            if (r < 0) goto missing;
            ofmt = val;
        } else if (argv[i][0] == '-' && argv[i][1]) {
            fprintf(stderr, "error: unknown option '%s' (hexbl untangle --help)\n", argv[i]);
            return HBL_EXIT_USAGE;
        } else if (!in) in = argv[i];
        else {
            fprintf(stderr, "error: more than one input file ('%s')\n", argv[i]);
            return HBL_EXIT_USAGE;
        }
        continue;
    missing:
        fprintf(stderr, "error: %s needs a value\n", argv[i]);
        return HBL_EXIT_USAGE;
    }
    if (!in || !out) {
        usage(stderr);
        return HBL_EXIT_USAGE;
    }
    hbl_format out_fmt = HBL_FMT_AUTO;
    if (ofmt && (out_fmt = hbl_format_from_name(ofmt)) == HBL_FMT_AUTO) {
        fprintf(stderr, "error: unknown output format '%s'\n", ofmt);
        return HBL_EXIT_USAGE;
    }
    {
        const char *what[] = {"input", "-o"};
        const char *paths[] = {in, out};
        int rc = hbl_cli_check_files(2, what, paths, 1);
        if (rc) return rc;
    }

    hbl_diag d = {0};
    d.log = hbl_cli_log_stderr;
    hbl_soup s = {0};
    int rc = hbl_cli_read(in, fmt, &s, &d);
    if (rc) return rc;
    if (s.n_hexes == 0) {
        fprintf(stderr, "error: no-hexahedra: %s has no hexahedra to untangle\n", in);
        hbl_soup_free(&s);
        return HBL_EXIT_INPUT;
    }
    uint8_t *fixed = calloc((size_t)s.n_points + 1, 1);
    if (!fixed) {
        fprintf(stderr, "error: out of memory\n");
        hbl_soup_free(&s);
        return HBL_EXIT_INTERNAL;
    }
    if (!strcmp(fixed_mode, "tag")) {
        if (!s.point_fixed) {
            fprintf(stderr, "error: no-fixed-tag: %s marks no fixed vertices (no MEDIT "
                            "RequiredVertices, no Gmsh group named \"fixed\"); use "
                            "--fixed boundary\n", in);
            free(fixed);
            hbl_soup_free(&s);
            return HBL_EXIT_INPUT;
        }
        memcpy(fixed, s.point_fixed, (size_t)s.n_points);
    } else if (mark_boundary(&s, fixed)) {
        fprintf(stderr, "error: out of memory\n");
        free(fixed);
        hbl_soup_free(&s);
        return HBL_EXIT_INTERNAL;
    }
    int64_t n_fixed = 0;
    for (int64_t v = 0; v < s.n_points; v++) n_fixed += fixed[v];

    hbl_untangle_result r;
    hbl_status st = hbl_untangle(s.n_points, s.xyz, fixed, s.n_hexes, s.hex_vtx, NULL, &o,
                                 &r, &d);
    rc = HBL_EXIT_OK;
    if (st == HBL_OK || st == HBL_ERR_BUDGET || st == HBL_ERR_INFEASIBLE) {
        printf("untangle: %lld hexes, %lld fixed vertices; inverted %lld -> %lld, min scaled "
               "Jacobian %.4f -> %.4f; %lld problems (largest %lld free), %lld outer / %lld "
               "L-BFGS iterations, %.3f s\n",
               (long long)s.n_hexes, (long long)n_fixed, (long long)r.inverted_before,
               (long long)r.inverted_after, r.min_sj_before, r.min_sj_after,
               (long long)r.n_problems, (long long)r.max_free, (long long)r.outer_iterations,
               (long long)r.inner_iterations, r.seconds);
        hbl_diag dw = {0};
        if (hbl_write(out, out_fmt, &s, NULL, &dw) != HBL_OK) rc = hbl_cli_report(&dw);
    }
    if (st != HBL_OK) {
        int rc2 = hbl_cli_report(&d);
        if (!rc) rc = rc2;
    }
    free(fixed);
    hbl_soup_free(&s);
    return rc;
}
