/*
 * bench_constraints.c -- cost of user constraints on CAD feature curves (paper 4.2):
 * hbl_constraints_from_curves, and hbl_valences_compute with the constraints against the
 * same solve without them (the difference is the constraint checks before the search:
 * fully fixed vertices, root propagation of the whole problem).
 *
 *   bench_constraints cube S     a unit cube, each side one tag, split S x S (6 S^2 quads)
 *   bench_constraints FILE       a mesh file, faces retagged by their dominant normal
 *                                direction (+-x, +-y, +-z: curves where it changes)
 *
 * One line per case: case, quads, curve edges fixed, groups, status, constraint
 * extraction ms, valences ms (CPU time of this process: the machine is shared). Budgets: 20000 nodes per
 * sub-problem, no time limit.
 * Cases: none (no constraints), same (one valence per curve), fix2 (one curve at 2),
 * infeasible-fixed (a corner whose three curves are 1,1,2: no search needed, cube only),
 * infeasible-prop (one curve at 3: its ends have no choice, found by the whole-problem
 * propagation; cube only).
 * BENCH_CASE=name runs that case only; BENCH_VERBOSE=1 prints the solver's log lines.
 */
#include "hexbl.h"
#include "benchmesh.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double cpu(void) { return (double)clock() / CLOCKS_PER_SEC; }

/* Cube sides tagged -x 1, +x 2, -y 3, +y 4, -z 5, +z 6, each an S x S grid. */

/* Tag = dominant outward normal direction (1..6 as on the cube). */
static void tag_by_normal(hbl_surface *s)
{
    for (int32_t f = 0; f < s->nf; f++) {
        double n[3] = {0, 0, 0};
        int64_t o = s->f_off[f], m = s->f_off[f + 1] - o;
        const double *p0 = s->xyz + 3 * (int64_t)s->f_vtx[o];
        for (int64_t k = 1; k + 1 < m; k++) {
            const double *a = s->xyz + 3 * (int64_t)s->f_vtx[o + k], *b = s->xyz + 3 * (int64_t)s->f_vtx[o + k + 1];
            double u[3] = {a[0] - p0[0], a[1] - p0[1], a[2] - p0[2]};
            double v[3] = {b[0] - p0[0], b[1] - p0[1], b[2] - p0[2]};
            n[0] += u[1] * v[2] - u[2] * v[1];
            n[1] += u[2] * v[0] - u[0] * v[2];
            n[2] += u[0] * v[1] - u[1] * v[0];
        }
        int ax = 0;
        for (int c = 1; c < 3; c++)
            if (fabs(n[c]) > fabs(n[ax])) ax = c;
        s->f_tag[f] = 2 * ax + (n[ax] > 0 ? 2 : 1);
    }
}

static void log_line(void *user, int level, const char *line)
{
    (void)user;
    (void)level;
    fprintf(stderr, "  %s\n", line);
}

static void run_case(const char *name, const hbl_surface *s, const hbl_ideal *id, int32_t nr,
                     const hbl_curve_rule *r, int same)
{
    const char *only = getenv("BENCH_CASE");
    if (only && strcmp(only, name)) return;
    hbl_diag d = {0};
    if (getenv("BENCH_VERBOSE")) d.log = log_line;
    hbl_constraints c;
    memset(&c, 0, sizeof c);
    double t0 = cpu();
    hbl_status st = HBL_OK;
    if (nr || same) st = hbl_constraints_from_curves(s, nr, r, same, &c, &d);
    double t1 = cpu();
    if (st == HBL_OK) {
        hbl_valence_options o;
        memset(&o, 0, sizeof o);
        o.cp.max_nodes = 20000; /* reproducible: a node budget, not time */
        o.cp.time_init = o.cp.time_improve = -1;
        hbl_constraints_apply(&c, &o);
        hbl_valences v;
        st = hbl_valences_compute(s, id, &o, &v, &d);
        if (st == HBL_OK) hbl_valences_free(&v);
    }
    double t2 = cpu();
    printf("%-18s quads=%d fixed=%lld groups=%d status=%s t_curves_ms=%.1f t_valences_ms=%.1f\n",
           name, s->nf, (long long)c.n_fixed, c.n_groups,
           st == HBL_OK ? "ok" : d.kind, (t1 - t0) * 1e3, (t2 - t1) * 1e3);
    hbl_constraints_free(&c);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: bench_constraints cube S | FILE\n");
        return 1;
    }
    hbl_soup soup;
    hbl_diag d = {0};
    int cube = !strcmp(argv[1], "cube") && argc > 2;
    if (cube) {
        if (bench_cube_soup(atoi(argv[2]), &soup)) return 1;
    } else if (hbl_read(argv[1], HBL_FMT_AUTO, &soup, &d) != HBL_OK) {
        fprintf(stderr, "%s\n", d.message);
        return 1;
    }
    hbl_surface s;
    if (hbl_surface_build_take(&soup, argv[1], &s, &d) != HBL_OK) {
        fprintf(stderr, "%s\n", d.message);
        return 1;
    }
    if (!cube) tag_by_normal(&s);
    hbl_ideal id;
    if (hbl_ideal_compute(&s, &id, &d) != HBL_OK) return 1;
    run_case("none", &s, &id, 0, NULL, 0);
    run_case("same", &s, &id, 0, NULL, 1);
    if (cube) {
        hbl_curve_rule two[1] = {{1, 3, 2}};
        run_case("fix2", &s, &id, 1, two, 0);
        hbl_curve_rule corner[3] = {{1, 3, 1}, {1, 5, 1}, {3, 5, 2}};
        run_case("infeasible-fixed", &s, &id, 3, corner, 0);
        hbl_curve_rule three[1] = {{1, 3, 3}};
        run_case("infeasible-prop", &s, &id, 1, three, 0);
    } else {
        /* the first curve of the surface at 2 */
        hbl_constraints c;
        if (hbl_constraints_from_curves(&s, 0, NULL, 1, &c, &d) == HBL_OK && c.n_groups > 0) {
            int32_t e = c.group_edge[0];
            int32_t a = s.f_tag[s.e_face[2 * e]], b = s.f_tag[s.e_face[2 * e + 1]];
            hbl_curve_rule two[1] = {{a, b, 2}};
            run_case("fix2", &s, &id, 1, two, 0);
        }
        hbl_constraints_free(&c);
    }
    hbl_ideal_free(&id);
    hbl_surface_free(&s);
    return 0;
}
