/*
 * bench_layer.c -- layer topology benchmark (issue 5): a cube with every side split into
 * s x s quads (about N quads), hbl_layer_build then hbl_layer_validate, timed apart.
 *
 *   bench_layer extrude N   n_e = 2 everywhere (the extrusion, fans)
 *   bench_layer solve N     n_e from the solver (hbl_valences_compute, timed apart): on the
 *                           cube it returns nstar (1 on the ridges, 2 elsewhere; no seeds),
 *                           the exact optimum; disks from hbl_disk_lookup
 *
 * Prints one line: mode, quads, hexes, nodes, build wall and CPU seconds, hexes per CPU
 * second, validate wall and CPU seconds, their CPU ratio, the layer's own bytes per hex,
 * and the peak RSS of the process (surface and validator work arrays included). CPU time
 * is the fair single-core figure on a shared machine; both are printed.
 */
#include "hexbl.h"
#include "benchmesh.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double peak_rss_mb(void)
{
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return (double)ru.ru_maxrss / 1024.0;
}

/* The 6 sides of [0,1]^3, each an (s+1)^2 grid of points (shared corners and edges are
 * repeated per side; the surface build merges them, the coordinates being equal). */

static void log_stderr(void *user, int level, const char *line)
{
    (void)user;
    (void)level;
    fprintf(stderr, "  %s\n", line);
}

static size_t layer_bytes(const hbl_layer *l)
{
    return (size_t)l->n_nodes * 3 * sizeof(double) + (size_t)l->n_hexes * (8 * 4 + 1) +
           (size_t)(l->n_wall + l->n_inner) * 4 * 4 +
           (size_t)l->disk_off[l->nv] * 3 * 4 + (size_t)l->nv * (8 + 4 + 1);
}

int main(int argc, char **argv)
{
    if (argc != 3 || (strcmp(argv[1], "extrude") && strcmp(argv[1], "solve"))) {
        fprintf(stderr, "usage: bench_layer extrude|solve N\n");
        return 1;
    }
    long n = strtol(argv[2], NULL, 10);
    int s = (int)floor(sqrt((double)n / 6.0) + 0.5);
    if (s < 2) s = 2;
    hbl_soup soup;
    hbl_surface surf;
    hbl_ideal id;
    hbl_diag d;
    memset(&d, 0, sizeof d);
    if (getenv("HEXBL_VERBOSE")) {
        d.log = log_stderr;
        d.log_user = NULL;
    }
    if (bench_cube_soup(s, &soup) || hbl_surface_build(&soup, "cube", &surf, &d) != HBL_OK ||
        hbl_ideal_compute(&surf, &id, &d) != HBL_OK) {
        fprintf(stderr, "surface: %s\n", d.message);
        return 1;
    }
    hbl_soup_free(&soup);
    int8_t *ne = malloc((size_t)surf.ne);
    if (!ne) return 1;
    double t_solve = 0;
    if (!strcmp(argv[1], "extrude")) {
        memset(ne, 2, (size_t)surf.ne);
    } else {
        hbl_valences v;
        double ts = now();
        if (hbl_valences_compute(&surf, &id, NULL, &v, &d) != HBL_OK) {
            fprintf(stderr, "solve: %s: %s\n", d.kind, d.message);
            return 1;
        }
        t_solve = now() - ts;
        memcpy(ne, v.n, (size_t)surf.ne);
        hbl_valences_free(&v);
    }
    hbl_layer l;
    clock_t c0 = clock();
    double t0 = now();
    if (hbl_layer_build(&surf, ne, &id, NULL, &l, &d) != HBL_OK) {
        fprintf(stderr, "build: %s: %s\n", d.kind, d.message);
        return 1;
    }
    double tb = now() - t0, cb = (double)(clock() - c0) / CLOCKS_PER_SEC;
    c0 = clock();
    t0 = now();
    hbl_status st = hbl_layer_validate(&surf, ne, &l, &d);
    double tv = now() - t0, cv = (double)(clock() - c0) / CLOCKS_PER_SEC;
    if (st != HBL_OK) {
        fprintf(stderr, "validate: %s: %s\n", d.kind, d.message);
        return 1;
    }
    printf("%s quads=%d solve_s=%.3f hexes=%lld nodes=%lld build_s=%.3f build_cpu_s=%.3f "
           "hexes_per_cpu_s=%.3gM validate_s=%.3f validate_cpu_s=%.3f cpu_ratio=%.2f "
           "layer_bytes_per_hex=%.1f peak_rss_mb=%.0f\n",
           argv[1], surf.nf, t_solve, (long long)l.n_hexes, (long long)l.n_nodes, tb, cb,
           (double)l.n_hexes / cb / 1e6, tv, cv, cv / cb,
           (double)layer_bytes(&l) / (double)l.n_hexes, peak_rss_mb());
    hbl_layer_free(&l);
    free(ne);
    hbl_ideal_free(&id);
    hbl_surface_free(&surf);
    return 0;
}
