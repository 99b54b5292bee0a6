/*
 * bench_untangle.c -- time hbl_untangle on one MEDIT hex mesh (fixed vertices: its
 * RequiredVertices list, which is required) and print one line of figures:
 *   name hexes inverted_before wall_s cpu_s outer inner evals inverted_after min_sj peak_MB
 * Peak memory is the process's maximum resident set size (getrusage), mesh included.
 *
 * It parses the few MEDIT sections it needs itself, so that it measures the untangler
 * alone. Usage: bench_untangle FILE.mesh [NAME] [--theta T] [--layers K] [--harmonic 0|1]
 * [--precond 0|1] [--m M] [--gtol G] [--ftol F] [--pftol F] [--eps0 E] [--sj S] [--time T]
 *
 * Instead of FILE.mesh, "twist:N" builds the twisted grid of ../shared/untangle/README.md
 * for any N in memory (N^3 hexes; twist:22 is hex_n22_twist120_init.mesh to within 2 ulp
 * of its boundary coordinates, the interior and the numbering identical), and
 * "--write OUT.mesh" saves the input it untangles (for comparing with the shared files).
 */
#include "hexbl.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static void log_line(void *user, int level, const char *line)
{
    (void)user;
    fprintf(stderr, "[%d] %s\n", level, line);
}

/* The twisted grid: unit cube, n cells per side, vertex (i, j, k) at (i, j, k) / n with
 * number k + (n+1) (j + (n+1) i), hexes numbered the same way (k fastest), boundary
 * vertices fixed and rotated about the vertical axis through the centre by 120 degrees
 * times (z - 1/2), the interior left straight: the tangled hexes line the side walls. */
static int twist_grid(int n, double degrees, long *np, long *nh, double **xyz,
                      uint8_t **fixed, int32_t **hv)
{
    long m = n + 1;
    *np = m * m * m;
    *nh = (long)n * n * n;
    *xyz = malloc(sizeof(double) * 3 * (size_t)*np);
    *fixed = malloc((size_t)*np);
    *hv = malloc(sizeof(int32_t) * 8 * (size_t)*nh);
    if (!*xyz || !*fixed || !*hv) return -1;
    const double rad = degrees * 3.14159265358979323846 / 180.0;
    for (long i = 0; i <= n; i++)
        for (long j = 0; j <= n; j++)
            for (long k = 0; k <= n; k++) {
                long v = k + m * (j + m * i);
                double x = (double)i / n, y = (double)j / n, z = (double)k / n;
                int b = i == 0 || j == 0 || k == 0 || i == n || j == n || k == n;
                if (b) {
                    double t = rad * (z - 0.5), c = cos(t), s = sin(t);
                    double X = x - 0.5, Y = y - 0.5;
                    x = 0.5 + c * X - s * Y;
                    y = 0.5 + s * X + c * Y;
                }
                (*xyz)[3 * v] = x;
                (*xyz)[3 * v + 1] = y;
                (*xyz)[3 * v + 2] = z;
                (*fixed)[v] = (uint8_t)b;
            }
    long h = 0;
    for (long i = 0; i < n; i++)
        for (long j = 0; j < n; j++)
            for (long k = 0; k < n; k++) {
                int32_t *q = *hv + 8 * h++;
                q[0] = (int32_t)(k + m * (j + m * i));
                q[1] = (int32_t)(k + m * (j + m * (i + 1)));
                q[2] = (int32_t)(k + m * (j + 1 + m * (i + 1)));
                q[3] = (int32_t)(k + m * (j + 1 + m * i));
                for (int c = 0; c < 4; c++) q[4 + c] = q[c] + 1;
            }
    return 0;
}

static void write_medit(const char *path, long np, const double *xyz, const uint8_t *fixed,
                        long nh, const int32_t *hv)
{
    FILE *f = fopen(path, "w");
    if (!f) {
        perror(path);
        return;
    }
    long nr = 0;
    fprintf(f, "MeshVersionFormatted 2\n\nDimension\n3\n\nVertices\n%ld\n", np);
    for (long v = 0; v < np; v++) {
        fprintf(f, "%.17g %.17g %.17g %d\n", xyz[3 * v], xyz[3 * v + 1], xyz[3 * v + 2],
                fixed[v]);
        nr += fixed[v];
    }
    fprintf(f, "\nHexahedra\n%ld\n", nh);
    for (long h = 0; h < nh; h++) {
        for (int k = 0; k < 8; k++) fprintf(f, "%d ", hv[8 * h + k] + 1);
        fprintf(f, "1\n");
    }
    fprintf(f, "\nRequiredVertices\n%ld\n", nr);
    for (long v = 0; v < np; v++)
        if (fixed[v]) fprintf(f, "%ld\n", v + 1);
    fprintf(f, "\nEnd\n");
    fclose(f);
}

static int read_count(FILE *f, long *n) { return fscanf(f, "%ld", n) == 1 && *n >= 0 ? 0 : -1; }

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: bench_untangle FILE.mesh [NAME] [--theta T] [--layers K]\n");
        return 1;
    }
    const char *name = argc > 2 && argv[2][0] != '-' ? argv[2] : argv[1];
    hbl_untangle_options o;
    hbl_untangle_default_options(&o);
    const char *write_to = NULL;
    for (int i = 2; i + 1 < argc; i++) {
        if (!strcmp(argv[i], "--theta")) o.theta = atof(argv[++i]);
        else if (!strcmp(argv[i], "--layers")) o.cavity_layers = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--harmonic")) o.harmonic_start = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--m")) o.lbfgs_m = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--gtol")) o.inner_gtol = atof(argv[++i]);
        else if (!strcmp(argv[i], "--ftol")) o.inner_ftol = atof(argv[++i]);
        else if (!strcmp(argv[i], "--pftol")) o.polish_ftol = atof(argv[++i]);
        else if (!strcmp(argv[i], "--eps0")) o.eps0 = atof(argv[++i]);
        else if (!strcmp(argv[i], "--sj")) o.sj_threshold = atof(argv[++i]);
        else if (!strcmp(argv[i], "--precond")) o.precondition = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--time")) o.time_limit = atof(argv[++i]);
        else if (!strcmp(argv[i], "--write")) write_to = argv[++i];
    }
    long np = 0, nh = 0, nr = 0;
    double *xyz = NULL;
    int32_t *hv = NULL;
    uint8_t *fixed = NULL;
    if (!strncmp(argv[1], "twist:", 6)) {
        int n = atoi(argv[1] + 6);
        if (n < 2 || n > 600 || twist_grid(n, 120.0, &np, &nh, &xyz, &fixed, &hv) != 0) {
            fprintf(stderr, "%s: cannot build (2 <= N <= 600)\n", argv[1]);
            return 1;
        }
        nr = 1;
    }
    FILE *f = xyz ? NULL : fopen(argv[1], "r");
    if (!xyz && !f) {
        perror(argv[1]);
        return 1;
    }
    char word[256];
    while (f && fscanf(f, "%255s", word) == 1) {
        if (!strcmp(word, "Vertices")) {
            if (read_count(f, &np)) return 1;
            xyz = malloc(sizeof(double) * 3 * (size_t)np);
            fixed = calloc((size_t)np, 1);
            for (long v = 0; v < np; v++) {
                int ref;
                if (fscanf(f, "%lf %lf %lf %d", &xyz[3 * v], &xyz[3 * v + 1], &xyz[3 * v + 2],
                           &ref) != 4)
                    return 1;
            }
        } else if (!strcmp(word, "Hexahedra")) {
            if (read_count(f, &nh)) return 1;
            hv = malloc(sizeof(int32_t) * 8 * (size_t)nh);
            for (long h = 0; h < nh; h++) {
                int ref;
                for (int k = 0; k < 8; k++) {
                    if (fscanf(f, "%d", &hv[8 * h + k]) != 1) return 1;
                    hv[8 * h + k]--;
                }
                if (fscanf(f, "%d", &ref) != 1) return 1;
            }
        } else if (!strcmp(word, "RequiredVertices")) {
            if (read_count(f, &nr) || !fixed) return 1;
            for (long i = 0; i < nr; i++) {
                long v;
                if (fscanf(f, "%ld", &v) != 1 || v < 1 || v > np) return 1;
                fixed[v - 1] = 1;
            }
        }
    }
    if (f) fclose(f);
    if (!xyz || !hv || !nr) {
        fprintf(stderr, "%s: needs Vertices, Hexahedra and RequiredVertices\n", argv[1]);
        return 1;
    }
    if (write_to) write_medit(write_to, np, xyz, fixed, nh, hv);
    double *before = malloc(sizeof(double) * 3 * (size_t)np);
    memcpy(before, xyz, sizeof(double) * 3 * (size_t)np);
    hbl_untangle_result r;
    hbl_diag d = {0};
    if (getenv("HEXBL_VERBOSE")) d.log = log_line;
    struct rusage ru0;
    getrusage(RUSAGE_SELF, &ru0);
    if (getenv("HEXBL_VERBOSE")) fprintf(stderr, "peak before untangling: %.1f MB\n", (double)ru0.ru_maxrss / 1024.0);
    double t0 = now();
    clock_t c0 = clock();
    hbl_status st = hbl_untangle(np, xyz, fixed, nh, hv, NULL, &o, &r, &d);
    double t = now() - t0, cpu = (double)(clock() - c0) / CLOCKS_PER_SEC;
    int moved = 0;
    for (long v = 0; v < np; v++)
        if (fixed[v] && memcmp(xyz + 3 * v, before + 3 * v, 3 * sizeof(double))) moved++;
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    printf("%-18s %6ld %6lld %7.3f %7.3f %5lld %6lld %6lld %6lld %7.3f %7.1f%s%s\n", name, nh,
           (long long)r.inverted_before, t, cpu, (long long)r.outer_iterations,
           (long long)r.inner_iterations, (long long)r.evaluations,
           (long long)r.inverted_after, r.min_sj_after, (double)ru.ru_maxrss / 1024.0,
           moved ? "  FIXED VERTICES MOVED" : "", st != HBL_OK ? "  (not untangled)" : "");
    free(xyz);
    free(before);
    free(hv);
    free(fixed);
    return st == HBL_OK && !moved ? 0 : 2;
}
