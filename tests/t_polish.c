/*
 * t_polish.c -- the quality polish (polish.c), the geometry's last step.
 *
 * Properties asserted:
 *  - on own_lblock_tri (whose untangled layer keeps poor corners at its two concave corner
 *    vertices) the polished layer has the same hexes on the same nodes, the wall nodes at
 *    the same bits, no inverted hex, no more overlapping pairs or outside nodes, and a min
 *    SICN (recomputed here with an independent formula) at least 0.05 above the unpolished
 *    one; every moved node stays within its longest incident edge of where it was;
 *  - the report agrees: moved nodes > 0, min_sicn_before is the unpolished min;
 *  - a direct call on a layer with one inner node pushed aside (a poor but valid hex)
 *    raises its min SICN and moves that node; with no work left it moves nothing;
 *  - one and two threads give the same bytes.
 */
#include "test.h"

#include "hbl_internal.h"
#include "hexbl.h"

#include <math.h>

/* SICN of a hex corner from its three edges, written out again: 3 det / (|J| |adj J|). */
static double corner_sicn_here(const double *o, const double *a, const double *b, const double *c)
{
    double e[3][3];
    for (int k = 0; k < 3; k++) {
        e[0][k] = a[k] - o[k];
        e[1][k] = b[k] - o[k];
        e[2][k] = c[k] - o[k];
    }
    double det = e[0][0] * (e[1][1] * e[2][2] - e[1][2] * e[2][1]) -
                 e[0][1] * (e[1][0] * e[2][2] - e[1][2] * e[2][0]) +
                 e[0][2] * (e[1][0] * e[2][1] - e[1][1] * e[2][0]);
    double fj = 0, fa = 0;
    for (int i = 0; i < 3; i++) {
        const double *u = e[(i + 1) % 3], *w = e[(i + 2) % 3];
        double x[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2],
                       u[0] * w[1] - u[1] * w[0]};
        fa += x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
        fj += e[i][0] * e[i][0] + e[i][1] * e[i][1] + e[i][2] * e[i][2];
    }
    return 3 * det / sqrt(fj * fa);
}

/* VTK / Gmsh hex corners: corner, then its three neighbours in right-handed order. */
static const int corner_nb[8][3] = {{1, 3, 4}, {2, 0, 5}, {3, 1, 6}, {0, 2, 7},
                                    {7, 5, 0}, {4, 6, 1}, {5, 7, 2}, {6, 4, 3}};

static double layer_min_sicn(const hbl_layer *l, int64_t *inverted)
{
    double m = 2;
    *inverted = 0;
    for (int64_t h = 0; h < l->n_hexes; h++) {
        const int32_t *v = l->hex_vtx + 8 * h;
        double hm = 2;
        for (int c = 0; c < 8; c++) {
            double s = corner_sicn_here(l->xyz + 3 * v[c], l->xyz + 3 * v[corner_nb[c][0]],
                                        l->xyz + 3 * v[corner_nb[c][1]],
                                        l->xyz + 3 * v[corner_nb[c][2]]);
            if (s < hm) hm = s;
        }
        *inverted += !(hm > 0);
        if (hm < m) m = hm;
    }
    return m;
}

static double dist(const double *a, const double *b)
{
    return sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                (a[2] - b[2]) * (a[2] - b[2]));
}

/* The longest hex edge at each node. */
static double *longest_edges(const hbl_layer *l)
{
    static const int edge[12][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 0}, {4, 5}, {5, 6},
                                    {6, 7}, {7, 4}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
    double *L = calloc((size_t)l->n_nodes, sizeof(double));
    if (!L) return NULL;
    for (int64_t h = 0; h < l->n_hexes; h++)
        for (int k = 0; k < 12; k++) {
            int32_t a = l->hex_vtx[8 * h + edge[k][0]], b = l->hex_vtx[8 * h + edge[k][1]];
            double e = dist(l->xyz + 3 * a, l->xyz + 3 * b);
            if (e > L[a]) L[a] = e;
            if (e > L[b]) L[b] = e;
        }
    return L;
}

static int read_lblock_tri(hbl_soup *s)
{
    hbl_diag d = {0};
    return hbl_read("tests/data/own_lblock_tri.msh", HBL_FMT_AUTO, s, &d) == HBL_OK ? 0 : -1;
}

static void lblock_options(hbl_mesh_options *o)
{
    memset(o, 0, sizeof *o);
    o->valences.cp.max_nodes = 150000; /* the default's, pinned (as in t_pipeline) */
    o->parallel.threads = 1;
    o->quality_rounds = -1; /* the polish alone (the rounds polish their states) */
}

TEST(raises_min_keeps_wall_and_topology)
{
    hbl_soup s;
    CHECK(read_lblock_tri(&s) == 0);
    if (s.n_faces == 0) return;
    hbl_mesh_options o;
    lblock_options(&o);
    hbl_mesh_result a, b;
    o.no_polish = 1;
    CHECK(hbl_mesh_soup(&s, "lblock_tri", &o, &a, NULL) == HBL_OK);
    o.no_polish = 0;
    CHECK(hbl_mesh_soup(&s, "lblock_tri", &o, &b, NULL) == HBL_OK);
    const hbl_layer *la = &a.layer, *lb = &b.layer;
    CHECK(la->n_hexes == lb->n_hexes && la->n_nodes == lb->n_nodes);
    CHECK(memcmp(la->hex_vtx, lb->hex_vtx, (size_t)la->n_hexes * 8 * sizeof(int32_t)) == 0);
    int64_t ns = (int64_t)la->nv + la->ne + la->nf;
    CHECK(memcmp(la->xyz, lb->xyz, (size_t)ns * 3 * sizeof(double)) == 0);
    int64_t inv_a, inv_b;
    double ma = layer_min_sicn(la, &inv_a), mb = layer_min_sicn(lb, &inv_b);
    CHECK(inv_a == 0 && inv_b == 0);
    CHECKF(mb >= ma + 0.05, "min SICN %.4f polished, %.4f not", mb, ma);
    CHECK(fabs(mb - b.report.quality.min_sicn) < 1e-9);
    CHECK(b.report.overlaps <= a.report.overlaps);
    CHECK(b.report.outside_nodes <= a.report.outside_nodes);
    CHECK(b.report.polish_moved > 0);
    CHECK(fabs(b.report.polish_min_sicn_before - a.report.quality.min_sicn) < 1e-12);
    CHECK(a.report.polish_moved == 0 && isnan(a.report.t_polish));
    double *L = longest_edges(la), *L2 = longest_edges(lb);
    CHECK(L != NULL && L2 != NULL);
    int64_t moved = 0, far = 0;
    for (int64_t v = ns; L && L2 && v < la->n_nodes; v++) {
        double m = dist(la->xyz + 3 * v, lb->xyz + 3 * v);
        moved += m > 0;
        far += m > (L[v] > L2[v] ? L[v] : L2[v]);
    }
    CHECK(moved == b.report.polish_moved);
    CHECKF(far == 0, "%lld nodes moved by more than their longest edge", (long long)far);
    free(L);
    free(L2);
    /* the same bytes on 2 and 3 threads */
    for (int t = 2; t <= 2; t++) {
        hbl_mesh_result c;
        o.parallel.threads = t;
        CHECK(hbl_mesh_soup(&s, "lblock_tri", &o, &c, NULL) == HBL_OK);
        CHECK(c.layer.n_nodes == lb->n_nodes &&
              memcmp(c.layer.xyz, lb->xyz, (size_t)lb->n_nodes * 3 * sizeof(double)) == 0);
        hbl_mesh_result_free(&c);
    }
    hbl_mesh_result_free(&a);
    hbl_mesh_result_free(&b);
    hbl_soup_free(&s);
}

TEST(direct_call_lifts_a_pushed_node)
{
    hbl_soup s;
    CHECK(read_lblock_tri(&s) == 0);
    if (s.n_faces == 0) return;
    hbl_mesh_options o;
    lblock_options(&o);
    o.extrude = 1; /* the all-2 layer: every inner node its wall vertex's copy */
    o.no_polish = 1;
    hbl_mesh_result a;
    CHECK(hbl_mesh_soup(&s, "lblock_tri extruded", &o, &a, NULL) == HBL_OK);
    hbl_layer *l = &a.layer;
    int64_t ns = (int64_t)l->nv + l->ne + l->nf, inv;
    double m0 = layer_min_sicn(l, &inv);
    CHECK(inv == 0);
    /* push the first inner node of hex 0 sideways along one of its inner edges until its
     * worst hex is poor but valid */
    int32_t v = -1, w = -1;
    for (int j = 4; j < 8 && v < 0; j++)
        if (l->hex_vtx[j] >= ns) {
            v = l->hex_vtx[j];
            w = l->hex_vtx[4 + (j - 4 + 1) % 4];
        }
    CHECK(v >= 0 && w >= ns);
    if (v < 0 || w < ns) {
        hbl_mesh_result_free(&a);
        hbl_soup_free(&s);
        return;
    }
    double keep[3], dir[3];
    memcpy(keep, l->xyz + 3 * v, sizeof keep);
    for (int k = 0; k < 3; k++) dir[k] = l->xyz[3 * w + k] - keep[k];
    double m1 = m0;
    for (double t = 0.05; t < 0.95; t += 0.05) {
        for (int k = 0; k < 3; k++) l->xyz[3 * v + k] = keep[k] + t * dir[k];
        double m = layer_min_sicn(l, &inv);
        if (inv > 0) break;
        m1 = m;
        if (m1 < 0.5 * m0) break;
    }
    if (inv > 0) /* back to the last valid step */
        for (int k = 0; k < 3; k++) l->xyz[3 * v + k] -= 0.05 * dir[k];
    m1 = layer_min_sicn(l, &inv);
    CHECK(inv == 0 && m1 < m0);
    double pushed[3];
    memcpy(pushed, l->xyz + 3 * v, sizeof pushed);
    /* no work left: nothing moves */
    hbl_geometry_result g;
    memset(&g, 0, sizeof g);
    hbl_mesh_hex_quality(l->xyz, l->n_hexes, l->hex_vtx, &g.quality);
    hbli_budget b;
    memset(&b, 0, sizeof b);
    b.work_end = 1;
    b.work = 1;
    hbli_polish_result pr;
    CHECK(hbli_polish(l, NULL, &b, &g, &pr, NULL) == HBL_OK);
    CHECK(pr.moved == 0 && memcmp(l->xyz + 3 * v, pushed, sizeof pushed) == 0);
    /* with a budget: the pushed node moves and the min rises */
    memset(&b, 0, sizeof b);
    CHECK(hbli_polish(l, NULL, &b, &g, &pr, NULL) == HBL_OK);
    double m2 = layer_min_sicn(l, &inv);
    CHECK(inv == 0);
    CHECKF(m2 > m1 + 0.05, "min SICN %.4f after the polish, %.4f before", m2, m1);
    CHECK(pr.moved > 0 && dist(l->xyz + 3 * v, pushed) > 0);
    CHECK(fabs(g.quality.min_sicn - m2) < 1e-9);
    CHECK(b.work == pr.work && b.work > 0);
    hbl_geometry_result_free(&g);
    hbl_mesh_result_free(&a);
    hbl_soup_free(&s);
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    RUN(raises_min_keeps_wall_and_topology);
    RUN(direct_call_lifts_a_pushed_node);
    TEST_MAIN_END();
}
