/*
 * decompose.c -- the decomposition of the global integer problem into independent
 * sub-problems (paper 4.4): seeds (vertices whose starting valences have no disk
 * triangulation), edge distances to the seeds, sub-domains (edges within a radius of a
 * seed, two sets sharing a vertex being one), and the sub-problem of one sub-domain.
 */
#include "hbl_internal.h"

#include <math.h>
#include <stdint.h>

/* Does vertex v's cyclic sequence of n[] over its star have a disk triangulation? */
int hbli_vertex_realizable(const hbl_surface *s, const int8_t *n, int32_t v)
{
    int buf[HBLI_P1_MAX_M];
    int64_t o = s->star_off[v], m = s->star_off[v + 1] - o;
    if (m > HBLI_P1_MAX_M) {
        int *big = hbli_malloc((size_t)m, sizeof *big);
        if (!big) return 0;
        for (int64_t k = 0; k < m; k++) big[k] = n[s->star_edge[o + k]];
        int ok = hbli_realizable((int)m, big);
        free(big);
        return ok;
    }
    for (int64_t k = 0; k < m; k++) buf[k] = n[s->star_edge[o + k]];
    return hbli_realizable((int)m, buf);
}

int hbli_realizable(int m, const int *n)
{
    /* A vertex with two edges (two faces meeting flat along a curve) is a digon: its
     * disk triangulations have equal boundary valences, at least 2 (one interior vertex
     * for (2,2); a valence-1 corner would need one hex with two faces sharing two
     * edges). */
    if (m == 2) return n[0] == n[1] && n[0] >= 2;
    return hbl_disk_realizable(m, n);
}

int32_t hbli_find_seeds(const hbl_surface *s, const int8_t *n, int32_t *seeds)
{
    int32_t k = 0;
    for (int32_t v = 0; v < s->nv; v++)
        if (!hbli_vertex_realizable(s, n, v)) seeds[k++] = v;
    return k;
}

/* Breadth-first over edges (adjacent when they share a vertex) from the star edges of
 * the seeds: unit weights make Dijkstra a BFS. */
int hbli_edge_distances(const hbl_surface *s, const int32_t *seeds, int32_t ns, int32_t *dist)
{
    int32_t *queue = hbli_malloc((size_t)s->ne + 1, sizeof *queue);
    if (!queue) return -1;
    for (int32_t e = 0; e < s->ne; e++) dist[e] = -1;
    int64_t head = 0, tail = 0;
    for (int32_t i = 0; i < ns; i++)
        for (int64_t k = s->star_off[seeds[i]]; k < s->star_off[seeds[i] + 1]; k++) {
            int32_t e = s->star_edge[k];
            if (dist[e] < 0) {
                dist[e] = 0;
                queue[tail++] = e;
            }
        }
    while (head < tail) {
        int32_t e = queue[head++];
        for (int j = 0; j < 2; j++) {
            int32_t v = s->e_vtx[2 * e + j];
            for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++) {
                int32_t f = s->star_edge[k];
                if (dist[f] >= 0) continue;
                dist[f] = dist[e] + 1;
                queue[tail++] = f;
            }
        }
    }
    free(queue);
    return 0;
}

static int32_t uf_find(int32_t *parent, int32_t x)
{
    while (parent[x] != x) {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    return x;
}

/*
 * Sub-domains for per-seed radii: an edge belongs to one if some seed s has it within
 * radius[s] (reach(e) = max over seeds of radius - distance >= 0, spread in decreasing
 * order of reach). Components: edges sharing a vertex are together. e_comp[e] = id
 * (numbered by smallest edge) or -1. Returns the number of components, -1 on failure.
 */
int32_t hbli_subdomains(const hbl_surface *s, const int32_t *seeds, int32_t ns,
                        const int32_t *radius, int32_t *e_comp)
{
    int32_t ne = s->ne, rmax = 0;
    int32_t *reach = hbli_malloc((size_t)ne + 1, sizeof *reach);
    int32_t *stack = hbli_malloc((size_t)ne + 1, sizeof *stack);
    int32_t *parent = hbli_malloc((size_t)s->nv + 1, sizeof *parent);
    int32_t *root_id = hbli_malloc((size_t)s->nv + 1, sizeof *root_id);
    if (!reach || !stack || !parent || !root_id) {
        free(reach);
        free(stack);
        free(parent);
        free(root_id);
        return -1;
    }
    for (int32_t e = 0; e < ne; e++) reach[e] = -1;
    for (int32_t i = 0; i < ns; i++) {
        if (radius[i] > rmax) rmax = radius[i];
        for (int64_t k = s->star_off[seeds[i]]; k < s->star_off[seeds[i] + 1]; k++)
            if (reach[s->star_edge[k]] < radius[i]) reach[s->star_edge[k]] = radius[i];
    }
    /* levels from rmax down: an edge at reach r gives its neighbours r - 1 */
    for (int32_t r = rmax; r > 0; r--) {
        int64_t top = 0;
        for (int32_t e = 0; e < ne; e++)
            if (reach[e] == r) stack[top++] = e;
        for (int64_t t = 0; t < top; t++) {
            int32_t e = stack[t];
            for (int j = 0; j < 2; j++) {
                int32_t v = s->e_vtx[2 * e + j];
                for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++)
                    if (reach[s->star_edge[k]] < r - 1) reach[s->star_edge[k]] = r - 1;
            }
        }
    }
    for (int32_t v = 0; v < s->nv; v++) {
        parent[v] = v;
        root_id[v] = -1;
    }
    for (int32_t e = 0; e < ne; e++)
        if (reach[e] >= 0) {
            int32_t a = uf_find(parent, s->e_vtx[2 * e]), b = uf_find(parent, s->e_vtx[2 * e + 1]);
            if (a != b) parent[a < b ? b : a] = a < b ? a : b;
        }
    int32_t nc = 0;
    for (int32_t e = 0; e < ne; e++) {
        e_comp[e] = -1;
        if (reach[e] < 0) continue;
        int32_t r = uf_find(parent, s->e_vtx[2 * e]);
        if (root_id[r] < 0) root_id[r] = nc++;
        e_comp[e] = root_id[r];
    }
    free(reach);
    free(stack);
    free(parent);
    free(root_id);
    return nc;
}

void hbli_subproblem_free(hbli_subproblem *sp)
{
    if (!sp) return;
    hbl_problem_free(&sp->p);
    free(sp->var_edge);
    memset(sp, 0, sizeof *sp);
}

/* A vertex with more edges than the solver's polygons take (HBLI_P1_MAX_M) keeps the
 * extrusion: its edges are fixed at 2 (the fan, realizable at any valence) and it has no
 * polygon; its neighbours' polygons see those edges as fixed. Without this a cone whose
 * apex has 2000 edges was refused with a usage error of the solver. */
static int star_too_large(const hbl_surface *s, int32_t v)
{
    return s->star_off[v + 1] - s->star_off[v] > HBLI_P1_MAX_M;
}

/*
 * The sub-problem of the sub-domain `edges` (sorted): one variable per edge (one per
 * group for grouped edges, fixed if part of the group lies outside), fixed variables for
 * the other edges of its polygons at n_out, one polygon per vertex touching a variable
 * (star_too_large: none, and its edges fixed at 2).
 * group[e]: group id or -1 (NULL: none). fixed[e]: user value or 0 (NULL: none).
 * in_sub: scratch of ne bytes, all 0 on entry and on return.
 */
int hbli_build_subproblem(const hbl_surface *s, const hbl_ideal *id, const int8_t *n_out,
                          const int32_t *edges, int32_t n_edges, const int32_t *group,
                          const int8_t *fixed, const int32_t *dist, hbli_subproblem *sp)
{
    memset(sp, 0, sizeof *sp);
    int32_t ne = s->ne;
    int32_t *var_of = hbli_malloc((size_t)ne + 1, sizeof *var_of);
    int32_t *gvar = NULL;
    unsigned char *vmark = hbli_calloc((size_t)s->nv + 1, 1);
    unsigned char *inside = hbli_calloc((size_t)ne + 1, 1);
    int32_t ng = 0;
    if (group)
        for (int32_t e = 0; e < ne; e++)
            if (group[e] >= ng) ng = group[e] + 1;
    gvar = hbli_malloc((size_t)ng + 1, sizeof *gvar);
    /* upper bounds on sizes: every variable is an edge of a polygon */
    int64_t nvp = 0;
    int32_t npoly = 0;
    int rc = -1;
    if (!var_of || !vmark || !inside || !gvar) goto out;
    for (int32_t e = 0; e < ne; e++) var_of[e] = -1;
    for (int32_t g = 0; g < ng; g++) gvar[g] = -1;
    for (int32_t i = 0; i < n_edges; i++) inside[edges[i]] = 1;
    for (int32_t i = 0; i < n_edges; i++)
        for (int j = 0; j < 2; j++) {
            int32_t v = s->e_vtx[2 * edges[i] + j];
            if (vmark[v]) continue;
            vmark[v] = 1;
            npoly++;
            nvp += s->star_off[v + 1] - s->star_off[v];
        }
    hbl_problem *p = &sp->p;
    int64_t cap = nvp + 1;
    p->lo = hbli_calloc((size_t)cap, 1);
    p->hi = hbli_calloc((size_t)cap, 1);
    p->ideal = hbli_calloc((size_t)cap, sizeof *p->ideal);
    p->priority = hbli_calloc((size_t)cap, sizeof *p->priority);
    p->weight = hbli_calloc((size_t)cap, sizeof *p->weight);
    p->poly_off = hbli_calloc((size_t)npoly + 1, sizeof *p->poly_off);
    p->poly_var = hbli_calloc((size_t)nvp + 1, sizeof *p->poly_var);
    sp->var_edge = hbli_calloc((size_t)cap, sizeof *sp->var_edge);
    if (!p->lo || !p->hi || !p->ideal || !p->priority || !p->weight || !p->poly_off ||
        !p->poly_var || !sp->var_edge)
        goto out;
    /* a group has its variable free only if all its edges are inside */
    unsigned char *g_out = NULL;
    if (ng) {
        g_out = hbli_calloc((size_t)ng, 1);
        if (!g_out) goto out;
        for (int32_t e = 0; e < ne; e++)
            if (group[e] >= 0 && !inside[e]) g_out[group[e]] = 1;
    }
    int32_t nv = 0;
    int32_t maxd = 0;
    for (int32_t i = 0; i < n_edges; i++)
        if (dist[edges[i]] > maxd) maxd = dist[edges[i]];
    /* variables of the sub-domain first, in edge order */
    for (int32_t i = 0; i < n_edges; i++) {
        int32_t e = edges[i], g = group ? group[e] : -1;
        if (g >= 0 && gvar[g] >= 0) {
            int32_t v = gvar[g];
            var_of[e] = v;
            /* the group's cost is the sum of its edges' costs: weight and mean ideal */
            p->ideal[v] = (p->ideal[v] * p->weight[v] + id->x[e]) / (p->weight[v] + 1);
            p->weight[v] += 1;
            if (fixed && fixed[e]) {
                p->lo[v] = p->hi[v] = fixed[e];
            } else if (p->lo[v] < p->hi[v]) {
                if (id->lo[e] > p->lo[v]) p->lo[v] = id->lo[e];
                if (id->hi[e] < p->hi[v]) p->hi[v] = id->hi[e];
            }
            continue;
        }
        int32_t v = nv++;
        var_of[e] = v;
        if (g >= 0) gvar[g] = v;
        sp->var_edge[v] = e;
        p->ideal[v] = id->x[e];
        p->weight[v] = 1;
        p->priority[v] = dist[e] >= 0 ? dist[e] : maxd + 1;
        if (fixed && fixed[e]) p->lo[v] = p->hi[v] = fixed[e];
        else if (g >= 0 && g_out[g]) p->lo[v] = p->hi[v] = n_out[e];
        else if (star_too_large(s, s->e_vtx[2 * e]) || star_too_large(s, s->e_vtx[2 * e + 1]))
            p->lo[v] = p->hi[v] = 2;
        else {
            p->lo[v] = id->lo[e];
            p->hi[v] = id->hi[e];
        }
    }
    /* a group whose edges disagree on the domain keeps the intersection; an empty one
     * falls back to the starting value, which the user constraints allow */
    for (int32_t v = 0; v < nv; v++)
        if (p->lo[v] > p->hi[v]) p->lo[v] = p->hi[v] = n_out[sp->var_edge[v]];
    free(g_out);
    sp->n_unknowns = 0;
    for (int32_t v = 0; v < nv; v++) sp->n_unknowns += p->lo[v] < p->hi[v];
    /* polygons in vertex order, with fixed variables for the outside edges */
    memset(vmark, 0, (size_t)s->nv);
    for (int32_t i = 0; i < n_edges; i++)
        for (int j = 0; j < 2; j++) vmark[s->e_vtx[2 * edges[i] + j]] = 1;
    int64_t at = 0;
    int32_t q = 0;
    for (int32_t v = 0; v < s->nv; v++) {
        if (!vmark[v] || star_too_large(s, v)) continue;
        for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++) {
            int32_t e = s->star_edge[k];
            if (var_of[e] < 0) {
                int32_t w = nv++;
                var_of[e] = w;
                sp->var_edge[w] = e;
                p->lo[w] = p->hi[w] = n_out[e];
                p->ideal[w] = id->x[e];
                p->weight[w] = 1;
                p->priority[w] = maxd + 1;
            }
            p->poly_var[at++] = var_of[e];
        }
        p->poly_off[++q] = at;
    }
    p->n_vars = nv;
    p->n_polys = q;
    rc = 0;
out:
    free(var_of);
    free(gvar);
    free(vmark);
    free(inside);
    if (rc) hbli_subproblem_free(sp);
    return rc;
}
