/*
 * bench_geometry.c -- layer geometry benchmark (issue 6, paper 5.1 and Table/Fig. of the
 * timings: the paper reports a median of 1.4 s and at most 26 s per 10k hexes for its
 * geometry stage). One mesh per run:
 *
 *   bench_geometry FILE extrude|solve [laplace] [nocap]
 *
 * reads FILE, builds the surface, the valences (extrude: n_e = 2; solve:
 * hbl_valences_compute with node budgets, so that runs are reproducible), the layer
 * topology, then times hbl_layer_geometry alone (placement, untangling with the wall
 * fixed, overlaps and thinning rounds; `laplace`: with the Laplacian averaging of the
 * irregular configurations' nodes; `nocap`: without the thickness caps in acute wedges). Prints one key=value line: the valence solve's CPU
 * seconds apart (solve_s, not part of the geometry figures), hexes, geometry wall
 * and CPU seconds, CPU seconds per 10k hexes, the parts (placement, untangling, overlap
 * tests), rounds, hexes inverted after the placement and at the end, overlaps left, and
 * min / mean SICN and scaled Jacobian.
 */
#include "hexbl.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double cpu(void) { return (double)clock() / CLOCKS_PER_SEC; }

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int fail(const char *what, const hbl_diag *d)
{
    printf("error=%s kind=%s message=\"%s\"\n", what, d->kind, d->message);
    return 1;
}

int main(int argc, char **argv)
{
    int laplace = 0, nocap = 0, bad = argc < 3 || (strcmp(argv[2], "extrude") && strcmp(argv[2], "solve"));
    for (int i = 3; i < argc; i++) {
        if (!strcmp(argv[i], "laplace")) laplace = 1;
        else if (!strcmp(argv[i], "nocap")) nocap = 1;
        else bad = 1;
    }
    if (bad) {
        fprintf(stderr, "usage: bench_geometry FILE extrude|solve [laplace] [nocap]\n");
        return 2;
    }
    hbl_diag d;
    memset(&d, 0, sizeof d);
    hbl_soup soup;
    hbl_surface s;
    if (hbl_read(argv[1], HBL_FMT_AUTO, &soup, &d) != HBL_OK) return fail("read", &d);
    if (hbl_surface_build_take(&soup, argv[1], &s, &d) != HBL_OK) return fail("surface", &d);
    hbl_ideal id;
    if (hbl_ideal_compute(&s, &id, &d) != HBL_OK) return fail("ideal", &d);
    int8_t *n = malloc((size_t)s.ne + 1);
    if (!n) return 1;
    memset(n, 2, (size_t)s.ne);
    double s0 = cpu();
    if (!strcmp(argv[2], "solve")) {
        hbl_valence_options o;
        memset(&o, 0, sizeof o);
        o.cp.time_init = o.cp.time_improve = -1;
        o.cp.max_nodes = 20000;
        hbl_valences v;
        if (hbl_valences_compute(&s, &id, &o, &v, &d) != HBL_OK) return fail("valences", &d);
        memcpy(n, v.n, (size_t)s.ne);
        hbl_valences_free(&v);
    }
    double solve_s = cpu() - s0;
    hbl_layer l;
    if (hbl_layer_build(&s, n, &id, NULL, &l, &d) != HBL_OK) return fail("layer", &d);
    hbl_geometry_result r;
    double w0 = now(), c0 = cpu();
    hbl_geometry_options go;
    memset(&go, 0, sizeof go);
    go.laplace_irregular = laplace;
    go.no_wedge_caps = nocap;
    hbl_status st = hbl_layer_geometry(&s, &l, &go, &r, &d);
    double wall = now() - w0, cs = cpu() - c0;
    if (st != HBL_OK) return fail("geometry", &d);
    printf("mode=%s%s%s solve_s=%.3f hexes=%lld wall_s=%.3f cpu_s=%.3f cpu_s_per_10k=%.3f place_s=%.3f "
           "untangle_s=%.3f overlap_s=%.3f rounds=%d placed_inverted=%lld inverted=%lld "
           "overlaps=%lld thinned=%lld min_sicn=%.3f mean_sicn=%.3f min_sj=%.3f mean_sj=%.3f\n",
           argv[2], laplace ? "+laplace" : "", nocap ? "+nocap" : "", solve_s, (long long)l.n_hexes, wall, cs,
           l.n_hexes ? cs * 1e4 / (double)l.n_hexes : 0.0, r.t_place, r.t_untangle, r.t_overlap,
           r.rounds, (long long)r.inverted_placed, (long long)r.quality.n_inverted,
           (long long)r.n_overlaps, (long long)r.n_thinned, r.quality.min_sicn,
           r.quality.mean_sicn, r.quality.min_sj, r.quality.mean_sj);
    hbl_geometry_result_free(&r);
    hbl_layer_free(&l);
    free(n);
    hbl_ideal_free(&id);
    hbl_surface_free(&s);
    return 0;
}
