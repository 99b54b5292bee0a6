/*
 * cli_info.c -- `hexbl info FILE [--format NAME] [--json]`: what the surface is, whether it
 * is usable, and what the geometry asks of the layer (ideal valences, section 3).
 */
#include "cli.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define DEG (180.0 / 3.14159265358979323846)
#define N_ALPHA_BINS 24 /* 15-degree bins over [0, 360) */
#define MAX_VALENCE_BIN 16 /* valences above are counted in the last bin */

typedef struct info {
    int64_t tri, quad, poly;
    double bbox[6];
    int64_t convex, flat, concave;
    int64_t alpha_hist[N_ALPHA_BINS];
    int64_t valence_hist[MAX_VALENCE_BIN + 1];
    int32_t *genus; /* per component; -1 if the Euler characteristic is odd */
    double sicn_min, sicn_sum;
    int64_t sicn_n, skipped;
} info;

static void usage(FILE *f)
{
    fprintf(f, "usage: hexbl info FILE [--format NAME] [--json] [--allow-self-intersections]\n\n"
               "Reads a surface mesh, validates it (watertight, manifold, orientable, not\n"
               "crossing itself; faces re-oriented outward), computes the dihedral angle of every edge and the solid\n"
               "angle of every vertex, and prints counts, genus per component, bounding box,\n"
               "edges by class (convex < 135 deg <= flat <= 225 deg < concave) with a histogram\n"
               "of the dihedral angles, the vertex valence histogram and the SICN of the quads.\n\n"
               "  --format NAME  msh, msh22, obj, off, mesh, vtk (default: from the extension)\n"
               "  --json         one JSON object on stdout instead of text\n"
               "  --allow-self-intersections  skip the test of faces crossing each other\n\n"
               "Refusals go to stderr as one line 'error: <kind>: <message>', exit code 2.\n");
}

static int collect(const hbl_surface *s, const hbl_ideal *id, info *in)
{
    memset(in, 0, sizeof *in);
    for (int32_t f = 0; f < s->nf; f++) {
        int64_t o = s->f_off[f], n = s->f_off[f + 1] - o;
        if (n == 3) in->tri++;
        else if (n == 4) {
            in->quad++;
            double p[4][3];
            for (int k = 0; k < 4; k++)
                memcpy(p[k], s->xyz + 3 * (int64_t)s->f_vtx[o + k], sizeof p[k]);
            double q = hbl_quad_sicn((const double(*)[3])p, NULL);
            if (in->sicn_n == 0 || q < in->sicn_min) in->sicn_min = q;
            in->sicn_sum += q;
            in->sicn_n++;
        } else
            in->poly++;
    }
    for (int c = 0; c < 3; c++) {
        in->bbox[c] = INFINITY;
        in->bbox[3 + c] = -INFINITY;
    }
    for (int32_t v = 0; v < s->nv; v++)
        for (int c = 0; c < 3; c++) {
            double x = s->xyz[3 * (int64_t)v + c];
            if (x < in->bbox[c]) in->bbox[c] = x;
            if (x > in->bbox[3 + c]) in->bbox[3 + c] = x;
        }
    for (int32_t e = 0; e < s->ne; e++) {
        double a = id->alpha[e] * DEG;
        if (a < 135.0) in->convex++;
        else if (a <= 225.0) in->flat++;
        else in->concave++;
        int bin = (int)(a / 15.0);
        if (bin < 0) bin = 0;
        if (bin >= N_ALPHA_BINS) bin = N_ALPHA_BINS - 1;
        in->alpha_hist[bin]++;
    }
    for (int32_t v = 0; v < s->nv; v++) {
        int64_t deg = s->star_off[v + 1] - s->star_off[v];
        in->valence_hist[deg > MAX_VALENCE_BIN ? MAX_VALENCE_BIN : deg]++;
    }
    /* genus from the Euler characteristic of each closed component */
    int64_t *chi = calloc((size_t)s->n_comp + 1, sizeof(int64_t));
    in->genus = malloc(((size_t)s->n_comp + 1) * sizeof(int32_t));
    if (!chi || !in->genus) {
        free(chi);
        return -1;
    }
    for (int32_t v = 0; v < s->nv; v++) chi[s->v_comp[v]]++;
    for (int32_t e = 0; e < s->ne; e++) chi[s->v_comp[s->e_vtx[2 * e]]]--;
    for (int32_t f = 0; f < s->nf; f++) chi[s->f_comp[f]]++;
    for (int32_t k = 0; k < s->n_comp; k++)
        in->genus[k] = chi[k] % 2 ? -1 : (int32_t)((2 - chi[k]) / 2);
    free(chi);
    return 0;
}

static void print_text(const char *path, const hbl_surface *s, const info *in)
{
    printf("file        %s\n", path);
    printf("vertices    %d\n", s->nv);
    printf("edges       %d\n", s->ne);
    printf("faces       %d (triangles %lld, quads %lld, other polygons %lld)\n", s->nf,
           (long long)in->tri, (long long)in->quad, (long long)in->poly);
    printf("components  %d, genus", s->n_comp);
    for (int32_t k = 0; k < s->n_comp; k++) printf(" %d", in->genus[k]);
    printf("\n");
    printf("bbox        [%g %g %g] - [%g %g %g], diagonal %g\n", in->bbox[0], in->bbox[1],
           in->bbox[2], in->bbox[3], in->bbox[4], in->bbox[5],
           sqrt((in->bbox[3] - in->bbox[0]) * (in->bbox[3] - in->bbox[0]) +
                (in->bbox[4] - in->bbox[1]) * (in->bbox[4] - in->bbox[1]) +
                (in->bbox[5] - in->bbox[2]) * (in->bbox[5] - in->bbox[2])));
    printf("merged      %lld duplicate points, %lld unused points dropped\n",
           (long long)s->n_merged, (long long)s->n_unused);
    printf("flipped     %lld faces re-oriented (outward normals)\n", (long long)s->n_flipped);
    printf("edges by class: convex %lld, flat %lld, concave %lld\n", (long long)in->convex,
           (long long)in->flat, (long long)in->concave);
    printf("dihedral angle histogram (degrees):\n");
    for (int b = 0; b < N_ALPHA_BINS; b++)
        if (in->alpha_hist[b])
            printf("  [%3d, %3d)  %lld\n", 15 * b, 15 * b + 15, (long long)in->alpha_hist[b]);
    printf("vertex valence histogram:\n");
    for (int k = 0; k <= MAX_VALENCE_BIN; k++)
        if (in->valence_hist[k])
            printf("  %2d%s  %lld\n", k, k == MAX_VALENCE_BIN ? "+" : " ",
                   (long long)in->valence_hist[k]);
    if (in->sicn_n)
        printf("quad SICN   min %.4f, mean %.4f\n", in->sicn_min,
               in->sicn_sum / (double)in->sicn_n);
    else
        printf("quad SICN   (no quads)\n");
}

static void print_json(const char *path, const hbl_surface *s, const info *in, int64_t warnings)
{
    printf("{\"file\": \"");
    for (const char *c = path; *c; c++) {
        if (*c == '"' || *c == '\\') printf("\\%c", *c);
        else if ((unsigned char)*c < 0x20) printf("\\u%04x", *c);
        else putchar(*c);
    }
    printf("\", \"vertices\": %d, \"edges\": %d, \"faces\": %d, \"triangles\": %lld, "
           "\"quads\": %lld, \"polygons\": %lld, \"components\": %d, \"genus\": [",
           s->nv, s->ne, s->nf, (long long)in->tri, (long long)in->quad, (long long)in->poly,
           s->n_comp);
    for (int32_t k = 0; k < s->n_comp; k++) printf("%s%d", k ? ", " : "", in->genus[k]);
    printf("], \"bbox\": [%.17g, %.17g, %.17g, %.17g, %.17g, %.17g]", in->bbox[0], in->bbox[1],
           in->bbox[2], in->bbox[3], in->bbox[4], in->bbox[5]);
    printf(", \"flipped\": %lld, \"merged\": %lld, \"unused\": %lld", (long long)s->n_flipped,
           (long long)s->n_merged, (long long)s->n_unused);
    printf(", \"edges_convex\": %lld, \"edges_flat\": %lld, \"edges_concave\": %lld",
           (long long)in->convex, (long long)in->flat, (long long)in->concave);
    printf(", \"alpha_histogram_deg15\": [");
    for (int b = 0; b < N_ALPHA_BINS; b++) printf("%s%lld", b ? ", " : "", (long long)in->alpha_hist[b]);
    printf("], \"valence_histogram\": {");
    int first = 1;
    for (int k = 0; k <= MAX_VALENCE_BIN; k++)
        if (in->valence_hist[k]) {
            printf("%s\"%d%s\": %lld", first ? "" : ", ", k, k == MAX_VALENCE_BIN ? "+" : "",
                   (long long)in->valence_hist[k]);
            first = 0;
        }
    printf("}");
    if (in->sicn_n)
        printf(", \"quad_sicn_min\": %.17g, \"quad_sicn_mean\": %.17g", in->sicn_min,
               in->sicn_sum / (double)in->sicn_n);
    else
        printf(", \"quad_sicn_min\": null, \"quad_sicn_mean\": null");
    printf(", \"skipped_elements\": %lld, \"warnings\": %lld}\n", (long long)in->skipped,
           (long long)warnings);
}

int hbl_cli_info(int argc, char **argv)
{
    const char *path = NULL, *fmt = NULL;
    int json = 0, allow_x = 0;
    for (int i = 1; i < argc; i++) {
        int r;
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return HBL_EXIT_OK;
        } else if (!strcmp(argv[i], "--json"))
            json = 1;
        else if (!strcmp(argv[i], "--allow-self-intersections"))
            allow_x = 1;
        else if ((r = hbl_cli_opt(argc, argv, &i, "--format", &fmt)) != 0) {
            if (r < 0) {
                fprintf(stderr, "error: --format needs a value\n");
                return HBL_EXIT_USAGE;
            }
        } else if (argv[i][0] == '-' && argv[i][1]) {
            fprintf(stderr, "error: unknown option '%s' (hexbl info --help)\n", argv[i]);
            return HBL_EXIT_USAGE;
        } else if (!path)
            path = argv[i];
        else {
            fprintf(stderr, "error: one input file expected, got '%s' too\n", argv[i]);
            return HBL_EXIT_USAGE;
        }
    }
    if (!path) {
        usage(stderr);
        return HBL_EXIT_USAGE;
    }
    hbl_diag d = {0};
    d.log = hbl_cli_log_stderr;
    hbl_soup soup;
    int rc = hbl_cli_read(path, fmt, &soup, &d);
    if (rc) return rc;
    hbl_surface s;
    int64_t skipped = soup.skipped_elements;
    if (hbl_surface_build_take(&soup, path, &s, &d) != HBL_OK) return hbl_cli_report(&d);
    if (!allow_x && hbl_surface_check_self_intersections(&s, path, &d) != HBL_OK) {
        hbl_surface_free(&s);
        return hbl_cli_report(&d);
    }
    hbl_ideal id;
    if (hbl_ideal_compute(&s, &id, &d) != HBL_OK) {
        hbl_surface_free(&s);
        return hbl_cli_report(&d);
    }
    info in;
    rc = HBL_EXIT_OK;
    if (collect(&s, &id, &in) != 0) {
        fprintf(stderr, "error: out-of-memory: statistics\n");
        rc = HBL_EXIT_INTERNAL;
    } else {
        in.skipped = skipped;
        if (json) print_json(path, &s, &in, d.n_warnings);
        else {
            print_text(path, &s, &in);
            printf("warnings    %lld%s\n", (long long)d.n_warnings,
                   d.n_warnings ? " (printed on stderr)" : "");
        }
    }
    free(in.genus);
    hbl_ideal_free(&id);
    hbl_surface_free(&s);
    return rc;
}
