/*
 * layer.c -- the hex boundary layer topology: Algorithm 1 at every surface vertex and the
 * gluing of the vertex configurations across every edge (paper 3.1, 3.4, 4.1, Fig. 7;
 * DESIGN.md "Topology of the layer").
 *
 * At vertex v with star e_1 f_1 ... e_m f_m and disk triangulation D_v (boundary vertex k
 * dual to e_k, boundary edge (k, k+1) dual to the corner of f_k at v):
 *   dual vertex d  -> node P(d): mid(e_k) for boundary k, a new node for interior d;
 *   dual edge       -> node Q: ctr(f_k) for boundary edge (k, k+1), else a new node;
 *   dual triangle t -> node R(t) (new) and the hex {v, P1, Q12, P2, P3, Q31, R, Q23}.
 * D_v is stored counter-clockwise seen from outside; a hex is positive (bottom face
 * v,P1,Q12,P2 with its normal towards P3, i.e. into the volume) when (d1, d2, d3) runs the
 * other way, so the triangle (x0, x1, x2) is used as (d1, d2, d3) = (x1, x0, x2). This is
 * decided here from the surface orientation; nothing is flipped afterwards.
 *
 * Gluing across e = (a, b): walking around the boundary vertex dual to e in D_a from the
 * boundary edge of one face of e to that of the other gives T_1, E_1, ..., E_{n-1}, T_n
 * (n = n_e). The nodes R(T_1), Q(E_1), ..., R(T_n) bound a's faces at mid(e); the same walk
 * in D_b gives b's, and the two node paths are identified one by one with a union-find.
 * The union keeps the smaller id as the root and the final numbering follows the roots in
 * increasing order, so the output does not depend on the order of the unions.
 *
 * D_v comes from hbl_disk_lookup (triangle count closest to w_v), or is the fan when all
 * its n_e are 2, or is given by the caller. Classes follow DESIGN.md "Colours". Q_I is the
 * set of hex faces at interior dual vertices (the face (P(d), Q, R, Q') away from v).
 * Node positions are provisional (surface nodes exact, inner ones pushed along the inward
 * normal, merged ones averaged) until the geometry stage places them.
 *
 * Node counts (derived in validate.c, check 7): with T_v triangles, m_v boundary and I_v
 * interior vertices in D_v (T_v = m_v + 2 I_v - 2), a vertex creates I_v + (3 T_v - m_v)/2
 * + T_v = 3 T_v - m_v + 1 provisional nodes, so 3H - 2 ne + nv in all (H = sum T_v).
 */
#include "hbl_internal.h"

#include <math.h>

/* Working state of one build. */
typedef struct lbuild {
    const hbl_surface *s;
    const int8_t *n_e;
    hbl_layer *l;
    hbl_diag *d;
    int32_t ns;          /* surface nodes nv + ne + nf */
    int64_t *prov_off;   /* [nv+1] first provisional node of each vertex (from ns) */
    int64_t *walk_off;   /* [2ne+1] per star slot: start of its walk in walk[] */
    int32_t *walk;       /* R(T_1), Q(E_1), ..., R(T_n) of every star slot */
    int32_t *parent;     /* union-find over provisional nodes (index - ns) */
    int chord_free;      /* hbl_layer_options.chord_free */
} lbuild;

/* Local view of one disk triangulation while its hexes are built. */
typedef struct ldisk {
    int32_t m, nvd, nt;
    const int32_t *tri;
    int32_t n_edges;
    int32_t *edge_a, *edge_b; /* [n_edges] undirected local edges, a < b */
    int32_t *tri_edge;        /* [3*nt] edge of (x_j, x_{j+1}) */
} ldisk;

static int32_t imin(int32_t a, int32_t b) { return a < b ? a : b; }
static int32_t imax(int32_t a, int32_t b) { return a > b ? a : b; }

/* ---- disk triangulations per vertex --------------------------------------------------- */

/* The fan: one interior vertex m joined to every boundary vertex; triangle k on boundary
 * edge (k, k+1), counter-clockwise. It is what the tables hold for (2, ..., 2). */
static void write_fan(int32_t m, int32_t *tri)
{
    for (int32_t k = 0; k < m; k++) {
        tri[3 * k] = k;
        tri[3 * k + 1] = (k + 1) % m;
        tri[3 * k + 2] = m;
    }
}

static hbl_status vertex_fail(lbuild *b, int32_t v, const char *kind, const char *what)
{
    const double *x = b->s->xyz + 3 * (int64_t)v;
    return hbli_fail(b->d, HBL_ERR_INPUT, kind, 0, b->s->v_input[v] + 1,
                     "vertex %d (%g %g %g): %s", b->s->v_input[v] + 1, x[0], x[1], x[2], what);
}

/* Valences of v's star edges in star order into n[] (m entries). */
static void star_valences(const lbuild *b, int32_t v, int *n)
{
    int64_t o = b->s->star_off[v], m = b->s->star_off[v + 1] - o;
    for (int64_t k = 0; k < m; k++) n[k] = b->n_e[b->s->star_edge[o + k]];
}

/*
 * A vertex with two edges (two faces meeting along a curve) is a digon, boundary vertices
 * 0 and 1 joined by the boundary edges 0 -> 1 and 1 -> 0. With valences (n, n) (what the
 * solver allows there): interior vertices c_1 .. c_{n-1} each joined to 0 and 1, the
 * triangles (0,1,c_1), then (0,c_k,c_k+1) and (c_k,1,c_k+1), then (1,0,c_n-1): 2n - 2
 * triangles, n at each boundary vertex, counter-clockwise like hbl_disk. n = 2 is the fan.
 */
static hbl_status digon_disk(int n, hbl_disk *out, hbl_diag *d)
{
    out->m = 2;
    out->nv = n + 1;
    out->nt = 2 * n - 2;
    out->tri = hbli_malloc((size_t)out->nt * 3, sizeof(int32_t));
    if (!out->tri) return hbli_nomem(d, "digon triangulation");
    int32_t *t = out->tri, c = 2; /* c_k is vertex k + 1 */
    t[0] = 0, t[1] = 1, t[2] = c;
    t += 3;
    for (int k = 1; k + 1 < n; k++, t += 6) {
        int32_t ck = k + 1, ck1 = k + 2;
        t[0] = 0, t[1] = ck, t[2] = ck1;
        t[3] = ck, t[4] = 1, t[5] = ck1;
    }
    t[0] = 1, t[1] = 0, t[2] = n;
    return HBL_OK;
}

static int all_twos(const lbuild *b, int32_t v)
{
    for (int64_t k = b->s->star_off[v]; k < b->s->star_off[v + 1]; k++)
        if (b->n_e[b->s->star_edge[k]] != 2) return 0;
    return 1;
}

static hbl_status lookup_disk(lbuild *b, int32_t v, double w, hbl_disk *out)
{
    int32_t m = (int32_t)(b->s->star_off[v + 1] - b->s->star_off[v]);
    int *n = hbli_malloc((size_t)m, sizeof(int));
    if (!n) return hbli_nomem(b->d, "valence sequence");
    star_valences(b, v, n);
    hbl_status st;
    if (m == 2 && n[0] == n[1] && n[0] >= 2) {
        st = digon_disk(n[0], out, b->d);
    } else if (m < 3) {
        st = hbli_fail(b->d, HBL_ERR_INFEASIBLE, "no-disk-triangulation", 0,
                       b->s->v_input[v] + 1,
                       "vertex %d has two edges with valences %d and %d: a digon needs two "
                       "equal valences >= 2", b->s->v_input[v] + 1, n[0], n[1]);
    } else {
        int ok = 0;
        st = b->chord_free ? hbl_disk_lookup_chord_free(m, n, w, out, &ok, b->d)
                           : hbl_disk_lookup(m, n, w, out, &ok, b->d);
        if (st == HBL_OK && !ok && b->chord_free) {
            char seq[256];
            size_t p = 0;
            for (int32_t k = 0; k < m && p + 8 < sizeof seq; k++)
                p += (size_t)snprintf(seq + p, sizeof seq - p, "%d%s", n[k], k + 1 < m ? "," : "");
            const double *x = b->s->xyz + 3 * (int64_t)v;
            st = hbli_fail(b->d, HBL_ERR_INFEASIBLE, "no-chord-free-disk", 0,
                           b->s->v_input[v] + 1,
                           "vertex %d (%g %g %g): no chord-free disk triangulation has the "
                           "boundary valences (%s) of its edges in star order (graded layers "
                           "need every n_e >= 2)", b->s->v_input[v] + 1, x[0], x[1], x[2], seq);
        } else if (st == HBL_OK && !ok) {
            char seq[256];
            size_t p = 0;
            for (int32_t k = 0; k < m && p + 8 < sizeof seq; k++)
                p += (size_t)snprintf(seq + p, sizeof seq - p, "%s%d", k ? "," : "", n[k]);
            const double *x = b->s->xyz + 3 * (int64_t)v;
            st = hbli_fail(b->d, HBL_ERR_INFEASIBLE, "no-disk-triangulation", 0,
                           b->s->v_input[v] + 1,
                           "vertex %d (%g %g %g): no disk triangulation has the boundary "
                           "valences (%s) of its edges in star order", b->s->v_input[v] + 1,
                           x[0], x[1], x[2], seq);
        }
    }
    free(n);
    return st;
}

/* A caller-given triangulation must fit v: boundary size, ids in range, boundary
 * valences equal to n_e. Anything subtler shows up as a failed walk or in the validator. */
static hbl_status check_given_disk(lbuild *b, int32_t v, const hbl_disk *t)
{
    int32_t m = (int32_t)(b->s->star_off[v + 1] - b->s->star_off[v]);
    char msg[300];
    if (t->m != m || t->nv < m || t->nt < 1 || !t->tri) {
        snprintf(msg, sizeof msg, "given disk triangulation has %d boundary vertices, the "
                 "vertex has %d edges", t->m, m);
        return vertex_fail(b, v, "disk-mismatch", msg);
    }
    int *n = hbli_malloc((size_t)m, sizeof(int));
    int *cnt = hbli_calloc((size_t)t->nv, sizeof(int));
    if (!n || !cnt) {
        free(n);
        free(cnt);
        return hbli_nomem(b->d, "disk check");
    }
    star_valences(b, v, n);
    hbl_status st = HBL_OK;
    for (int64_t i = 0; i < 3 * (int64_t)t->nt && st == HBL_OK; i++) {
        if (t->tri[i] < 0 || t->tri[i] >= t->nv) {
            snprintf(msg, sizeof msg, "given disk triangulation: triangle %lld uses vertex %d "
                     "of %d", (long long)(i / 3), t->tri[i], t->nv);
            st = vertex_fail(b, v, "disk-mismatch", msg);
        } else {
            cnt[t->tri[i]]++;
        }
    }
    for (int32_t k = 0; k < m && st == HBL_OK; k++)
        if (cnt[k] != n[k]) {
            snprintf(msg, sizeof msg, "given disk triangulation has valence %d at boundary "
                     "vertex %d, its edge has n_e = %d", cnt[k], k, n[k]);
            st = vertex_fail(b, v, "disk-mismatch", msg);
        }
    free(n);
    free(cnt);
    return st;
}

/* Fill l->disk_* with D_v for every vertex: given ones copied, else looked up. */
static hbl_status choose_disks(lbuild *b, const hbl_disk *given, const hbl_ideal *id)
{
    const hbl_surface *s = b->s;
    hbl_layer *l = b->l;
    l->disk_off = hbli_malloc((size_t)s->nv + 1, sizeof(int64_t));
    l->disk_nv = hbli_malloc((size_t)s->nv, sizeof(int32_t));
    if (!l->disk_off || !l->disk_nv) return hbli_nomem(b->d, "disk offsets");
    /* room for the extrusion (one triangle per corner); grown when disks are larger */
    int64_t cap = 3 * (int64_t)s->star_off[s->nv] + 64;
    l->disk_tri = hbli_malloc((size_t)cap, sizeof(int32_t));
    if (!l->disk_tri) return hbli_nomem(b->d, "disk triangulations");
    l->disk_off[0] = 0;
    for (int32_t v = 0; v < s->nv; v++) {
        hbl_disk own = {0, 0, 0, NULL};
        const hbl_disk *t = &own;
        hbl_status st;
        if (s->star_off[v + 1] - s->star_off[v] < 2)
            return vertex_fail(b, v, "vertex-valence-1", "has fewer than 2 edges");
        int32_t m = (int32_t)(s->star_off[v + 1] - s->star_off[v]);
        if (given) {
            t = &given[v];
            st = check_given_disk(b, v, t);
            if (st == HBL_OK && b->chord_free && hbl_disk_has_chord(t))
                st = hbli_fail(b->d, HBL_ERR_INFEASIBLE, "no-chord-free-disk", 0,
                               s->v_input[v] + 1,
                               "vertex %d: the given disk triangulation has a chord (graded "
                               "layers need chord-free ones)", s->v_input[v] + 1);
        } else if (all_twos(b, v)) {
            /* the extrusion needs no table: the fan is the only triangulation of (2,...,2);
             * written in place, no allocation per vertex */
            int64_t o = l->disk_off[v];
            if (hbli_grow((void **)&l->disk_tri, &cap, 3 * (o + m), sizeof(int32_t)))
                return hbli_nomem(b->d, "disk triangulations");
            write_fan(m, l->disk_tri + 3 * o);
            l->disk_off[v + 1] = o + m;
            l->disk_nv[v] = m + 1;
            continue;
        } else {
            st = lookup_disk(b, v, id->w[v], &own);
        }
        if (st != HBL_OK) {
            free(own.tri);
            return st;
        }
        int64_t o = l->disk_off[v];
        if (hbli_grow((void **)&l->disk_tri, &cap, 3 * (o + t->nt), sizeof(int32_t))) {
            free(own.tri);
            return hbli_nomem(b->d, "disk triangulations");
        }
        memcpy(l->disk_tri + 3 * o, t->tri, (size_t)t->nt * 3 * sizeof(int32_t));
        l->disk_off[v + 1] = o + t->nt;
        l->disk_nv[v] = t->nv;
        free(own.tri);
    }
    return HBL_OK;
}

/* ---- local edges of one disk ---------------------------------------------------------- */

/*
 * Number the edges of the disk (first appearance order). A boundary edge is the directed
 * edge k -> k+1 (mod m) of the triangle on it, keyed by its slot k, so that a vertex with
 * only two edges (m = 2, two boundary edges between the same two vertices) works too; an
 * interior edge is keyed by its two ends. Disks are small, so a linear search per edge is
 * cheaper than any table. edge_b[e] < 0 marks boundary edge slot -1 - edge_b[e].
 */
static void number_edges(ldisk *k)
{
    k->n_edges = 0;
    for (int32_t t = 0; t < k->nt; t++)
        for (int j = 0; j < 3; j++) {
            int32_t x = k->tri[3 * t + j], y = k->tri[3 * t + (j + 1) % 3];
            int32_t a, c;
            if (x < k->m && y == (x + 1) % k->m) {
                a = x;
                c = -1 - x;
            } else {
                a = imin(x, y);
                c = imax(x, y);
            }
            int32_t e = 0;
            while (e < k->n_edges && (k->edge_a[e] != a || k->edge_b[e] != c)) e++;
            if (e == k->n_edges) {
                k->edge_a[e] = a;
                k->edge_b[e] = c;
                k->n_edges++;
            }
            k->tri_edge[3 * t + j] = e;
        }
}

/* ---- one vertex: Algorithm 1 ----------------------------------------------------------- */

/* Scratch arrays sized for the largest disk. */
typedef struct lscratch {
    int32_t cap_v, cap_e;
    int32_t *pnode, *qnode, *edge_a, *edge_b, *tri_edge;
} lscratch;

static int scratch_fit(lscratch *sc, int32_t nvd, int32_t nt)
{
    int32_t ne = 3 * nt; /* bound on the edge count of a disk with nt triangles */
    if (nvd > sc->cap_v) {
        int32_t *p = realloc(sc->pnode, (size_t)nvd * sizeof(int32_t));
        if (!p) return -1;
        sc->pnode = p;
        sc->cap_v = nvd;
    }
    if (ne > sc->cap_e) {
        int32_t *q = realloc(sc->qnode, (size_t)ne * sizeof(int32_t));
        if (!q) return -1;
        sc->qnode = q;
        int32_t *a = realloc(sc->edge_a, (size_t)ne * sizeof(int32_t));
        if (!a) return -1;
        sc->edge_a = a;
        int32_t *c = realloc(sc->edge_b, (size_t)ne * sizeof(int32_t));
        if (!c) return -1;
        sc->edge_b = c;
        int32_t *t = realloc(sc->tri_edge, (size_t)ne * sizeof(int32_t));
        if (!t) return -1;
        sc->tri_edge = t;
        sc->cap_e = ne;
    }
    return 0;
}

/* Triangle of the disk holding the directed edge x -> y, and the position of x in it. */
static int32_t tri_with_directed(const ldisk *k, int32_t x, int32_t y, int *pos)
{
    for (int32_t t = 0; t < k->nt; t++)
        for (int j = 0; j < 3; j++)
            if (k->tri[3 * t + j] == x && k->tri[3 * t + (j + 1) % 3] == y) {
                *pos = j;
                return t;
            }
    return -1;
}

/*
 * Walk counter-clockwise around boundary vertex kk from boundary edge (kk, kk+1) (face f_kk)
 * to (kk-1, kk) (face f_kk-1), writing R(T_1), Q(E_1), ..., R(T_n) to w. Returns n, or -1
 * if the triangulation is not a disk there.
 */
static int32_t walk_around(const ldisk *k, int32_t kk, int32_t rbase, const int32_t *qnode,
                           int32_t *w, int32_t wmax)
{
    int32_t x = (kk + 1) % k->m, last = (kk + k->m - 1) % k->m, n = 0, len = 0;
    for (;;) {
        int pos;
        int32_t t = tri_with_directed(k, kk, x, &pos);
        if (t < 0 || len >= wmax) return -1;
        w[len++] = rbase + t;
        n++;
        int32_t y = k->tri[3 * t + (pos + 2) % 3];
        if (y == last) return n;
        if (n >= k->nt || len >= wmax) return -1;
        w[len++] = qnode[k->tri_edge[3 * t + (pos + 2) % 3]];
        x = y;
    }
}

/*
 * Hexes of vertex v (with provisional node ids) and the walks of its star slots.
 * Provisional nodes of v, from prov_off[v]: interior dual vertices, then interior edges,
 * then triangles.
 */
static hbl_status build_vertex(lbuild *b, int32_t v, lscratch *sc)
{
    const hbl_surface *s = b->s;
    hbl_layer *l = b->l;
    int64_t so = s->star_off[v];
    ldisk k;
    k.m = (int32_t)(s->star_off[v + 1] - so);
    k.nvd = l->disk_nv[v];
    k.nt = (int32_t)(l->disk_off[v + 1] - l->disk_off[v]);
    k.tri = l->disk_tri + 3 * l->disk_off[v];
    if (scratch_fit(sc, k.nvd, k.nt)) return hbli_nomem(b->d, "vertex scratch");
    k.edge_a = sc->edge_a;
    k.edge_b = sc->edge_b;
    k.tri_edge = sc->tri_edge;
    number_edges(&k);

    int64_t next = b->prov_off[v];
    for (int32_t x = 0; x < k.m; x++) sc->pnode[x] = s->nv + s->star_edge[so + x];
    for (int32_t x = k.m; x < k.nvd; x++) sc->pnode[x] = (int32_t)next++;
    for (int32_t e = 0; e < k.n_edges; e++) {
        int32_t slot = -1 - k.edge_b[e];
        sc->qnode[e] = slot >= 0 ? s->nv + s->ne + s->star_face[so + slot] : (int32_t)next++;
    }
    int32_t rbase = (int32_t)next;
    next += k.nt;
    if (next != b->prov_off[v + 1]) {
        return hbli_fail(b->d, HBL_ERR_INPUT, "disk-not-a-disk", 0, s->v_input[v] + 1,
                         "vertex %d: its disk triangulation (%d vertices, %d triangles, %d "
                         "boundary) is not a triangulated disk (Euler count fails)",
                         s->v_input[v] + 1, k.nvd, k.nt, k.m);
    }

    int64_t h0 = l->disk_off[v];
    for (int32_t t = 0; t < k.nt; t++) {
        int32_t x0 = k.tri[3 * t], x1 = k.tri[3 * t + 1], x2 = k.tri[3 * t + 2];
        int32_t e01 = k.tri_edge[3 * t], e12 = k.tri_edge[3 * t + 1], e20 = k.tri_edge[3 * t + 2];
        /* (d1, d2, d3) = (x1, x0, x2): Q12 = Q(x0x1), Q31 = Q(x1x2), Q23 = Q(x2x0) */
        int32_t *h = l->hex_vtx + 8 * (h0 + t);
        h[0] = v;
        h[1] = sc->pnode[x1];
        h[2] = sc->qnode[e01];
        h[3] = sc->pnode[x0];
        h[4] = sc->pnode[x2];
        h[5] = sc->qnode[e12];
        h[6] = rbase + t;
        h[7] = sc->qnode[e20];
    }

    for (int32_t kk = 0; kk < k.m; kk++) {
        int64_t slot = so + kk, wo = b->walk_off[slot];
        int32_t want = b->n_e[s->star_edge[slot]];
        int32_t n = walk_around(&k, kk, rbase, sc->qnode, b->walk + wo,
                                (int32_t)(b->walk_off[slot + 1] - wo));
        if (n != want) {
            const double *xv = s->xyz + 3 * (int64_t)v;
            return hbli_fail(b->d, HBL_ERR_INPUT, "disk-not-a-disk", 0, s->v_input[v] + 1,
                             "vertex %d (%g %g %g): around its boundary vertex %d (edge to "
                             "vertex %d) the disk triangulation has %d triangles in a fan, "
                             "n_e = %d", s->v_input[v] + 1, xv[0], xv[1], xv[2], kk,
                             s->v_input[s->e_vtx[2 * s->star_edge[slot]] == v
                                            ? s->e_vtx[2 * s->star_edge[slot] + 1]
                                            : s->e_vtx[2 * s->star_edge[slot]]] + 1,
                             n, want);
        }
    }
    return HBL_OK;
}

/* ---- gluing ------------------------------------------------------------------------------ */

static int32_t uf_find(int32_t *parent, int32_t x)
{
    while (parent[x] != x) {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    return x;
}

/* The smaller root wins: the final numbering is then independent of the union order. */
static void uf_union(int32_t *parent, int32_t x, int32_t y)
{
    x = uf_find(parent, x);
    y = uf_find(parent, y);
    if (x < y) parent[y] = x;
    else if (y < x) parent[x] = y;
}

/* Star slot of edge e at its end vertex w. */
static int64_t slot_of(const hbl_surface *s, int32_t w, int32_t e)
{
    for (int64_t k = s->star_off[w]; k < s->star_off[w + 1]; k++)
        if (s->star_edge[k] == e) return k;
    return -1;
}

/*
 * Glue across every edge e = (a, b). Face F0 = e_face[2e] runs a -> b, so it is f_k in a's
 * star (k the slot of e) and f_{j-1} in b's: a's walk goes F0 -> F1, b's walk F1 -> F0, so
 * a's i-th node meets b's (len-1-i)-th.
 */
static hbl_status glue(lbuild *b)
{
    const hbl_surface *s = b->s;
    for (int32_t e = 0; e < s->ne; e++) {
        int32_t a = s->e_vtx[2 * e], c = s->e_vtx[2 * e + 1];
        int64_t sa = slot_of(s, a, e), sc = slot_of(s, c, e);
        if (sa < 0 || sc < 0)
            return hbli_fail(b->d, HBL_ERR_INTERNAL, "bad-star", 0, e + 1,
                             "edge %d missing from the star of one of its ends", e + 1);
        const int32_t *wa = b->walk + b->walk_off[sa], *wc = b->walk + b->walk_off[sc];
        int64_t len = b->walk_off[sa + 1] - b->walk_off[sa];
        for (int64_t i = 0; i < len; i++)
            uf_union(b->parent, wa[i] - b->ns, wc[len - 1 - i] - b->ns);
    }
    return HBL_OK;
}

/* ---- placement (until the geometry stage) ------------------------------------------------ */

/* Area-weighted outward normal at v (sum of the corner cross products), unit length, and
 * the mean length of the incident edges. */
static void vertex_frame(const hbl_surface *s, int32_t v, double *n, double *h)
{
    const double *x = s->xyz + 3 * (int64_t)v;
    double sum[3] = {0, 0, 0}, len = 0;
    int64_t o = s->star_off[v], m = s->star_off[v + 1] - o;
    for (int64_t k = 0; k < m; k++) {
        int32_t e1 = s->star_edge[o + k], e2 = s->star_edge[o + (k + 1) % m];
        const double *q1 = s->xyz + 3 * (int64_t)(s->e_vtx[2 * e1] == v ? s->e_vtx[2 * e1 + 1] : s->e_vtx[2 * e1]);
        const double *q2 = s->xyz + 3 * (int64_t)(s->e_vtx[2 * e2] == v ? s->e_vtx[2 * e2 + 1] : s->e_vtx[2 * e2]);
        double u[3], w[3];
        hbli_sub3(q1, x, u);
        hbli_sub3(q2, x, w);
        /* f_k lies between e_k and e_{k+1}, counter-clockwise seen from outside */
        double c[3];
        hbli_cross3(u, w, c);
        for (int i = 0; i < 3; i++) sum[i] += c[i];
        len += sqrt(hbli_dot3(u, u));
    }
    double nn = sqrt(sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]);
    for (int c = 0; c < 3; c++) n[c] = nn > 0 ? sum[c] / nn : 0;
    *h = m ? len / (double)m : 0;
}

/* Surface node positions: vertices, edge midpoints, face centroids. */
static void place_surface_nodes(const hbl_surface *s, double *xyz)
{
    memcpy(xyz, s->xyz, (size_t)s->nv * 3 * sizeof(double));
    for (int32_t e = 0; e < s->ne; e++)
        for (int c = 0; c < 3; c++)
            xyz[3 * ((int64_t)s->nv + e) + c] =
                0.5 * (s->xyz[3 * (int64_t)s->e_vtx[2 * e] + c] + s->xyz[3 * (int64_t)s->e_vtx[2 * e + 1] + c]);
    for (int32_t f = 0; f < s->nf; f++) {
        double *p = xyz + 3 * ((int64_t)s->nv + s->ne + f);
        p[0] = p[1] = p[2] = 0;
        int64_t o = s->f_off[f], k = s->f_off[f + 1] - o;
        for (int64_t i = 0; i < k; i++)
            for (int c = 0; c < 3; c++) p[c] += s->xyz[3 * (int64_t)s->f_vtx[o + i] + c];
        for (int c = 0; c < 3; c++) p[c] /= (double)k;
    }
}

/*
 * Provisional positions at v: each dual vertex d gets a displacement D(d) from v (a
 * boundary one towards mid(e_k), an interior one along the inward normal plus half the mean
 * of its boundary neighbours' displacements, so that several interior vertices separate),
 * and P = v + D(d), Q = v + D(d) + D(d'), R = v + D1 + D2 + D3 (parallelogram rule, which
 * reproduces ctr(f) on a flat parallelogram face). Each provisional node is added once to
 * the sum of its final node.
 */
static void place_vertex_nodes(const lbuild *b, int32_t v, double frac, double *disp,
                               int32_t *nb, const int32_t *final_id, uint8_t *seen,
                               double *xyz, int32_t *cnt)
{
    const hbl_surface *s = b->s;
    const hbl_layer *l = b->l;
    int32_t m = (int32_t)(s->star_off[v + 1] - s->star_off[v]), nvd = l->disk_nv[v];
    const int32_t *tri = l->disk_tri + 3 * l->disk_off[v];
    int64_t nt = l->disk_off[v + 1] - l->disk_off[v];
    const double *x = s->xyz + 3 * (int64_t)v;
    double n[3], h;
    vertex_frame(s, v, n, &h);
    for (int32_t k = 0; k < m; k++) {
        const double *mid = l->xyz + 3 * ((int64_t)s->nv + s->star_edge[s->star_off[v] + k]);
        hbli_sub3(mid, x, disp + 3 * k);
    }
    for (int32_t dv = m; dv < nvd; dv++) {
        double *p = disp + 3 * dv;
        p[0] = p[1] = p[2] = 0;
        nb[dv] = 0;
    }
    for (int64_t t = 0; t < nt; t++)
        for (int j = 0; j < 3; j++) {
            int32_t dv = tri[3 * t + j], y = tri[3 * t + (j + 1) % 3];
            if (dv >= m && y < m) {
                for (int c = 0; c < 3; c++) disp[3 * dv + c] += disp[3 * y + c];
                nb[dv]++;
            }
        }
    for (int32_t dv = m; dv < nvd; dv++)
        for (int c = 0; c < 3; c++)
            disp[3 * dv + c] = (nb[dv] ? 0.5 * disp[3 * dv + c] / nb[dv] : 0) - frac * h * n[c];

    memset(seen, 0, (size_t)(b->prov_off[v + 1] - b->prov_off[v]));
    for (int64_t t = 0; t < nt; t++) {
        const int32_t *hx = l->hex_vtx + 8 * (l->disk_off[v] + t);
        int32_t d1 = tri[3 * t + 1], d2 = tri[3 * t], d3 = tri[3 * t + 2];
        /* corner role -> the dual vertices whose displacements add up to it */
        const int32_t role[8][3] = {{-1, -1, -1}, {d1, -1, -1}, {d1, d2, -1}, {d2, -1, -1},
                                    {d3, -1, -1}, {d3, d1, -1}, {d1, d2, d3}, {d2, d3, -1}};
        for (int c = 1; c < 8; c++) {
            int32_t p = hx[c];
            /* v's own provisional nodes are prov_off[v] ..: seen[] is local to v */
            if (p < b->ns || seen[p - b->prov_off[v]]) continue;
            seen[p - b->prov_off[v]] = 1;
            int32_t f = final_id[p - b->ns];
            double q[3] = {x[0], x[1], x[2]};
            for (int r = 0; r < 3 && role[c][r] >= 0; r++)
                for (int i = 0; i < 3; i++) q[i] += disp[3 * role[c][r] + i];
            for (int i = 0; i < 3; i++) xyz[3 * (int64_t)f + i] += q[i];
            cnt[f - b->ns]++;
        }
    }
}

/* ---- classes, Q_s, Q_I ------------------------------------------------------------------- */

static void classify(lbuild *b, const hbl_ideal *id)
{
    const hbl_surface *s = b->s;
    hbl_layer *l = b->l;
    for (int32_t v = 0; v < s->nv; v++) {
        int irregular = 0, feature = 0;
        for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++) {
            int32_t e = s->star_edge[k];
            irregular |= b->n_e[e] != id->nstar[e];
            feature |= b->n_e[e] != 2;
        }
        l->v_class[v] = (int8_t)(irregular ? HBL_CLASS_IRREGULAR
                                           : feature ? HBL_CLASS_IDEAL_FEATURE : HBL_CLASS_EXTRUSION);
    }
    for (int64_t h = 0; h < l->n_hexes; h++) {
        l->hex_class[h] = l->v_class[l->hex_vtx[8 * h]];
        l->n_class[l->hex_class[h]]++;
    }
}

/* Q_s: the corner quads (v, mid e_k, ctr f_k, mid e_k+1) of every vertex, in star order. */
static void wall_quads(const hbl_surface *s, hbl_layer *l)
{
    int64_t q = 0;
    for (int32_t v = 0; v < s->nv; v++) {
        int64_t o = s->star_off[v], m = s->star_off[v + 1] - o;
        for (int64_t k = 0; k < m; k++, q++) {
            int32_t *w = l->wall_vtx + 4 * q;
            w[0] = v;
            w[1] = s->nv + s->star_edge[o + k];
            w[2] = s->nv + s->ne + s->star_face[o + k];
            w[3] = s->nv + s->star_edge[o + (k + 1) % m];
        }
    }
}

/* Q_I: the hex faces at interior dual vertices (the face at d away from v), as the hex
 * sees them from inside-out. Faces at d1, d2, d3 are (1,2,6,5), (2,3,7,6), (4,5,6,7). */
static const int8_t dual_face[3][5] = {{1, 1, 2, 6, 5}, {3, 2, 3, 7, 6}, {4, 4, 5, 6, 7}};

static hbl_status inner_quads(lbuild *b)
{
    hbl_layer *l = b->l;
    /* one quad per (interior dual vertex, triangle at it): 3 T_v - S_v at v, in all
     * 3 H - 2 S with S the sum of the n_e */
    int64_t n = 3 * l->n_hexes;
    for (int32_t e = 0; e < b->s->ne; e++) n -= 2 * b->n_e[e];
    l->inner_vtx = hbli_malloc((size_t)n * 4, sizeof(int32_t));
    if (!l->inner_vtx) return hbli_nomem(b->d, "inner quads");
    l->n_inner = n;
    int64_t q = 0;
    for (int64_t h = 0; h < l->n_hexes; h++)
        for (int j = 0; j < 3; j++) {
            const int32_t *hx = l->hex_vtx + 8 * h;
            if (hx[dual_face[j][0]] < b->ns) continue;
            if (q >= n) return hbli_fail(b->d, HBL_ERR_INTERNAL, "layer-count", 0, 0,
                                         "more inner quads than 3 H - 2 S = %lld", (long long)n);
            for (int c = 0; c < 4; c++) l->inner_vtx[4 * q + c] = hx[dual_face[j][1 + c]];
            q++;
        }
    if (q != n)
        return hbli_fail(b->d, HBL_ERR_INTERNAL, "layer-count", 0, 0,
                         "%lld inner quads, 3 H - 2 S = %lld", (long long)q, (long long)n);
    return HBL_OK;
}

/* ---- driver -------------------------------------------------------------------------------- */

static hbl_status allocate(lbuild *b)
{
    const hbl_surface *s = b->s;
    hbl_layer *l = b->l;
    b->prov_off = hbli_malloc((size_t)s->nv + 1, sizeof(int64_t));
    b->walk_off = hbli_malloc((size_t)s->star_off[s->nv] + 1, sizeof(int64_t));
    if (!b->prov_off || !b->walk_off) return hbli_nomem(b->d, "layer offsets");
    b->prov_off[0] = b->ns;
    for (int32_t v = 0; v < s->nv; v++) {
        int64_t m = s->star_off[v + 1] - s->star_off[v];
        int64_t t = l->disk_off[v + 1] - l->disk_off[v];
        /* 3T - m + 1 nodes when the disk is a disk; a wrong count is caught per vertex */
        int64_t nodes = (l->disk_nv[v] - m) + (3 * t - m) / 2 + t;
        b->prov_off[v + 1] = b->prov_off[v] + nodes;
    }
    int64_t n_prov = b->prov_off[s->nv] - b->ns;
    if (b->prov_off[s->nv] > INT32_MAX)
        return hbli_fail(b->d, HBL_ERR_INPUT, "too-large", 0, 0,
                         "the layer would have more than 2^31 nodes");
    b->walk_off[0] = 0;
    for (int64_t k = 0; k < s->star_off[s->nv]; k++)
        b->walk_off[k + 1] = b->walk_off[k] + 2 * b->n_e[s->star_edge[k]] - 1;
    l->n_hexes = l->disk_off[s->nv];
    l->n_wall = s->star_off[s->nv];
    b->walk = hbli_malloc((size_t)b->walk_off[s->star_off[s->nv]], sizeof(int32_t));
    b->parent = hbli_malloc((size_t)n_prov, sizeof(int32_t));
    l->hex_vtx = hbli_malloc((size_t)l->n_hexes * 8, sizeof(int32_t));
    l->hex_class = hbli_malloc((size_t)l->n_hexes, 1);
    l->wall_vtx = hbli_malloc((size_t)l->n_wall * 4, sizeof(int32_t));
    l->v_class = hbli_malloc((size_t)s->nv, 1);
    if (!b->walk || !b->parent || !l->hex_vtx || !l->hex_class ||
        !l->wall_vtx || !l->v_class)
        return hbli_nomem(b->d, "layer");
    for (int64_t i = 0; i < n_prov; i++) b->parent[i] = (int32_t)i;
    return HBL_OK;
}

static hbl_status check_valences(const hbl_surface *s, const int8_t *n_e, hbl_diag *d)
{
    for (int32_t e = 0; e < s->ne; e++)
        if (n_e[e] < 1 || n_e[e] > 4)
            return hbli_fail(d, HBL_ERR_USAGE, "bad-valence", 0, e + 1,
                             "edge %d (vertices %d %d): valence %d outside 1..4", e + 1,
                             s->v_input[s->e_vtx[2 * e]] + 1, s->v_input[s->e_vtx[2 * e + 1]] + 1,
                             n_e[e]);
    return HBL_OK;
}

/* Final ids: roots numbered in increasing order after the surface nodes; then positions
 * (averaged over the provisional nodes of each final one) and the hexes renumbered. */
static hbl_status finish_nodes(lbuild *b, double frac)
{
    const hbl_surface *s = b->s;
    hbl_layer *l = b->l;
    int64_t n_prov = b->prov_off[s->nv] - b->ns;
    int32_t *final_id = b->parent; /* reused: roots are resolved before being overwritten */
    int32_t next = b->ns;
    for (int64_t i = 0; i < n_prov; i++) b->parent[i] = uf_find(b->parent, (int32_t)i);
    for (int64_t i = 0; i < n_prov; i++) {
        int32_t r = b->parent[i]; /* a root, r <= i: its final id is already written */
        final_id[i] = r == i ? next++ : final_id[r];
    }
    l->n_nodes = next;
    l->xyz = hbli_calloc((size_t)next * 3, sizeof(double));
    int32_t *cnt = hbli_calloc((size_t)(next - b->ns), sizeof(int32_t));
    int32_t maxd = 1;
    int64_t maxp = 1;
    for (int32_t v = 0; v < s->nv; v++) {
        maxd = imax(maxd, l->disk_nv[v]);
        if (b->prov_off[v + 1] - b->prov_off[v] > maxp) maxp = b->prov_off[v + 1] - b->prov_off[v];
    }
    uint8_t *seen = hbli_malloc((size_t)maxp, 1);
    double *disp = hbli_malloc((size_t)maxd * 3, sizeof(double));
    int32_t *nb = hbli_malloc((size_t)maxd, sizeof(int32_t));
    hbl_status st = HBL_OK;
    if (!l->xyz || !cnt || !seen || !disp || !nb) {
        st = hbli_nomem(b->d, "node positions");
        goto done;
    }
    place_surface_nodes(s, l->xyz);
    for (int32_t v = 0; v < s->nv; v++)
        place_vertex_nodes(b, v, frac, disp, nb, final_id, seen, l->xyz, cnt);
    for (int64_t i = 0; i < next - b->ns; i++)
        for (int c = 0; c < 3; c++)
            if (cnt[i]) l->xyz[3 * ((int64_t)b->ns + i) + c] /= cnt[i];
    for (int64_t i = 0; i < 8 * l->n_hexes; i++)
        if (l->hex_vtx[i] >= b->ns) l->hex_vtx[i] = final_id[l->hex_vtx[i] - b->ns];
done:
    free(cnt);
    free(seen);
    free(disp);
    free(nb);
    return st;
}

static hbl_status build(const hbl_surface *s, const int8_t *n_e, const hbl_disk *disks,
                        const hbl_ideal *id_in, const hbl_layer_options *opts,
                        hbl_layer *out, hbl_diag *d)
{
    memset(out, 0, sizeof *out);
    if (!s || !n_e || !out)
        return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0, "hbl_layer_build: NULL argument");
    hbl_status st = check_valences(s, n_e, d);
    if (st != HBL_OK) return st;
    hbl_ideal own = {0};
    const hbl_ideal *id = id_in;
    if (!id) {
        if ((st = hbl_ideal_compute(s, &own, d)) != HBL_OK) return st;
        id = &own;
    }
    double frac = opts && opts->inner_fraction > 0 ? opts->inner_fraction : 0.3;
    lbuild b = {s, n_e, out, d, s->nv + s->ne + s->nf, NULL, NULL, NULL, NULL,
                opts && opts->chord_free};
    out->nv = s->nv;
    out->ne = s->ne;
    out->nf = s->nf;
    lscratch sc = {0, 0, NULL, NULL, NULL, NULL, NULL};
    double t[6];
    t[0] = hbli_now();
    st = choose_disks(&b, disks, id);
    t[1] = hbli_now();
    if (st == HBL_OK) st = allocate(&b);
    for (int32_t v = 0; v < s->nv && st == HBL_OK; v++) st = build_vertex(&b, v, &sc);
    t[2] = hbli_now();
    if (st == HBL_OK) st = glue(&b);
    t[3] = hbli_now();
    if (st == HBL_OK) st = finish_nodes(&b, frac);
    t[4] = hbli_now();
    if (st == HBL_OK) {
        wall_quads(s, out);
        classify(&b, id);
        st = inner_quads(&b);
    }
    t[5] = hbli_now();
    if (st == HBL_OK)
        hbli_info(d, 2, "layer: disks %.3f s, hexes %.3f s, gluing %.3f s, nodes %.3f s, "
                  "quads and classes %.3f s", t[1] - t[0], t[2] - t[1], t[3] - t[2],
                  t[4] - t[3], t[5] - t[4]);
    free(sc.pnode);
    free(sc.qnode);
    free(sc.edge_a);
    free(sc.edge_b);
    free(sc.tri_edge);
    free(b.prov_off);
    free(b.walk_off);
    free(b.walk);
    free(b.parent);
    hbl_ideal_free(&own);
    if (st != HBL_OK) hbl_layer_free(out);
    return st;
}

hbl_status hbl_layer_build(const hbl_surface *s, const int8_t *n_e, const hbl_ideal *id,
                           const hbl_layer_options *opts, hbl_layer *out, hbl_diag *d)
{
    return build(s, n_e, NULL, id, opts, out, d);
}

hbl_status hbl_layer_build_disks(const hbl_surface *s, const int8_t *n_e,
                                 const hbl_disk *disks, const hbl_ideal *id,
                                 const hbl_layer_options *opts, hbl_layer *out, hbl_diag *d)
{
    if (!disks)
        return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0,
                         "hbl_layer_build_disks: no triangulations given");
    return build(s, n_e, disks, id, opts, out, d);
}

void hbl_layer_free(hbl_layer *l)
{
    if (!l) return;
    free(l->xyz);
    free(l->hex_vtx);
    free(l->hex_class);
    free(l->wall_vtx);
    free(l->inner_vtx);
    free(l->disk_off);
    free(l->disk_nv);
    free(l->disk_tri);
    free(l->v_class);
    free(l->hex_layer);
    memset(l, 0, sizeof *l);
}

/* ---- soup for the writers ------------------------------------------------------------------ */

static void set_group(hbl_group *g, int32_t dim, int32_t tag, const char *name)
{
    g->dim = dim;
    g->tag = tag;
    snprintf(g->name, sizeof g->name, "%s", name);
}

hbl_status hbl_layer_to_soup(const hbl_layer *l, hbl_soup *out, hbl_diag *d)
{
    memset(out, 0, sizeof *out);
    int64_t nq = l->n_wall + l->n_inner;
    out->n_points = l->n_nodes;
    out->xyz = hbli_malloc((size_t)l->n_nodes * 3, sizeof(double));
    out->n_faces = nq;
    out->face_off = hbli_malloc((size_t)nq + 1, sizeof(int64_t));
    out->face_vtx = hbli_malloc((size_t)nq * 4, sizeof(int32_t));
    out->face_tag = hbli_malloc((size_t)nq, sizeof(int32_t));
    out->n_hexes = l->n_hexes;
    out->hex_vtx = hbli_malloc((size_t)l->n_hexes * 8, sizeof(int32_t));
    out->hex_tag = hbli_malloc((size_t)l->n_hexes, sizeof(int32_t));
    if (l->hex_layer) out->hex_layer = hbli_malloc((size_t)l->n_hexes, sizeof(int32_t));
    out->n_groups = 5;
    out->groups = hbli_calloc(5, sizeof(hbl_group));
    if (!out->xyz || !out->face_off || !out->face_vtx || !out->face_tag || !out->hex_vtx ||
        !out->hex_tag || !out->groups || (l->hex_layer && !out->hex_layer)) {
        hbl_soup_free(out);
        return hbli_nomem(d, "layer soup");
    }
    memcpy(out->xyz, l->xyz, (size_t)l->n_nodes * 3 * sizeof(double));
    for (int64_t q = 0; q <= nq; q++) out->face_off[q] = 4 * q;
    memcpy(out->face_vtx, l->wall_vtx, (size_t)l->n_wall * 4 * sizeof(int32_t));
    memcpy(out->face_vtx + 4 * l->n_wall, l->inner_vtx, (size_t)l->n_inner * 4 * sizeof(int32_t));
    for (int64_t q = 0; q < nq; q++) out->face_tag[q] = q < l->n_wall ? 1 : 2;
    /* hexes grouped by class (stable), so that each class is one block in the file; with
     * layers by (layer, class), one block per MSH entity */
    if (!l->hex_layer) {
        int64_t h = 0;
        for (int c = HBL_CLASS_EXTRUSION; c <= HBL_CLASS_IRREGULAR; c++)
            for (int64_t i = 0; i < l->n_hexes; i++)
                if (l->hex_class[i] == c) {
                    memcpy(out->hex_vtx + 8 * h, l->hex_vtx + 8 * i, 8 * sizeof(int32_t));
                    out->hex_tag[h++] = c;
                }
    } else { /* a stable counting sort by (layer, class) */
        int64_t *at = hbli_calloc((size_t)4 * 256 + 1, sizeof(int64_t));
        if (!at) {
            hbl_soup_free(out);
            return hbli_nomem(d, "layer soup");
        }
        for (int64_t i = 0; i < l->n_hexes; i++) at[1 + 4 * l->hex_layer[i] + (l->hex_class[i] & 3)]++;
        for (int k = 1; k <= 4 * 256; k++) at[k] += at[k - 1];
        for (int64_t i = 0; i < l->n_hexes; i++) {
            int64_t h = at[4 * l->hex_layer[i] + (l->hex_class[i] & 3)]++;
            memcpy(out->hex_vtx + 8 * h, l->hex_vtx + 8 * i, 8 * sizeof(int32_t));
            out->hex_layer[h] = l->hex_layer[i];
            out->hex_tag[h] = l->hex_class[i];
        }
        free(at);
    }
    set_group(&out->groups[0], 2, 1, "wall");
    set_group(&out->groups[1], 2, 2, "bl_top");
    set_group(&out->groups[2], 3, HBL_CLASS_EXTRUSION, "extrusion");
    set_group(&out->groups[3], 3, HBL_CLASS_IDEAL_FEATURE, "ideal_feature");
    set_group(&out->groups[4], 3, HBL_CLASS_IRREGULAR, "irregular");
    return HBL_OK;
}
