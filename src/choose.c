/*
 * choose.c -- the last step of the valence stage (paper 4.2, 4.4, Eq. 4): keep, in every
 * connected part of the solution, whichever of the solver's valences and the plain
 * extrusion (all 2) has the lower energy.
 *
 * Why: the decomposition solves each sub-domain with the edges outside it held at n*
 * (4.4). Where feature curves hesitate around a dihedral angle of 135 degrees (x near
 * 1.5, so n* flips between 1 and 2 along the curve), every flip is a seed whose
 * transition costs more than the whole curve would cost as an extrusion; the global
 * optimum is then all 2 on that curve, which no sub-problem can reach because its
 * boundary is held at n*. The all-2 assignment is always feasible, and so is any mix in
 * which whole parts are set back to 2:
 *
 *   Let P be a connected component of the edges with n_e != 2, two such edges being
 *   connected when they share a vertex. Setting every edge of P to 2 leaves each vertex
 *   of P with only valence-2 edges (all its edges with n_e != 2 were in P), a fan, which
 *   is realizable; vertices outside P keep their sequences. Edges with n_e = 2 cost the
 *   same either way, so the energy of the result is the sum over parts of min(solver,
 *   extrusion) and is never above either of the two.
 *
 * Parts holding an edge under a user constraint (a prescribed value or a group) are kept
 * as the solver left them: the user asked for them.
 */
#include "hbl_internal.h"

static int32_t uf_root(int32_t *parent, int32_t a)
{
    while (parent[a] != a) {
        parent[a] = parent[parent[a]];
        a = parent[a];
    }
    return a;
}

static double edge_energy(const double *x, const int8_t *n, int32_t e)
{
    return hbl_valence_energy(1, x + e, n + e);
}

int32_t hbli_extrude_costly_parts(const hbl_surface *s, const double *x, const uint8_t *locked,
                                  int8_t *n)
{
    int32_t ne = s->ne;
    int32_t *parent = hbli_malloc((size_t)ne + 1, sizeof *parent);
    double *gain = hbli_calloc((size_t)ne + 1, sizeof *gain);
    uint8_t *keep = hbli_calloc((size_t)ne + 1, 1);
    if (!parent || !gain || !keep) {
        free(parent);
        free(gain);
        free(keep);
        return -1;
    }
    for (int32_t e = 0; e < ne; e++) parent[e] = e;
    for (int32_t v = 0; v < s->nv; v++) {
        int32_t first = -1;
        for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++) {
            int32_t e = s->star_edge[k];
            if (n[e] == 2) continue;
            if (first < 0) {
                first = e;
                continue;
            }
            int32_t a = uf_root(parent, first), b = uf_root(parent, e);
            if (a != b) parent[a < b ? b : a] = a < b ? a : b;
        }
    }
    /* gain of a part = its solver energy minus its extrusion energy */
    const int8_t two = 2;
    for (int32_t e = 0; e < ne; e++) {
        if (n[e] == 2) continue;
        int32_t r = uf_root(parent, e);
        gain[r] += edge_energy(x, n, e) - hbl_valence_energy(1, x + e, &two);
        if (locked && locked[e]) keep[r] = 1;
    }
    int32_t reset = 0;
    for (int32_t e = 0; e < ne; e++)
        if (n[e] != 2 && uf_root(parent, e) == e && !keep[e] && gain[e] > 0) reset++;
    for (int32_t e = 0; e < ne; e++) {
        if (n[e] == 2) continue;
        int32_t r = uf_root(parent, e);
        if (!keep[r] && gain[r] > 0) n[e] = 2;
    }
    free(parent);
    free(gain);
    free(keep);
    return reset;
}

