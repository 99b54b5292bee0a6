/*
 * polish.c -- the geometry's last step: raise the worst hex quality the untangler leaves
 * (paper 4.5, "untangling and shape optimization").
 *
 * The untangler (untangle.c) minimises a sum over hex corners towards per-hex targets, so
 * a layer it leaves valid may keep a few hexes with one poor corner where a configuration
 * is irregular: measured 12/2026 on hexme_n07 the worst SICN was 0.21 against 0.51 for
 * the extrusion, while moving inner nodes alone reaches 0.48 there. So the free (inner)
 * nodes of the worst hexes move one at a time, worst first, each by a compass search
 * (steps along +-x, +-y, +-z from a quarter of its shortest edge, halved when none helps)
 * to where the lowest SICN among the hex corners it belongs to is highest. A step is taken
 * only if it raises that minimum, adds no hex below POLISH_POOR among the node's hexes
 * and keeps the node within its shortest edge (POLISH_REACH) of where it started (a thin
 * layer stays thin: measured 12/2026, half that edge left hexme_s07 at 0.39 where the whole
 * edge reaches 0.46); nodes of inverted hexes do not move (the degradation named
 * them). Sweeps repeat while they raise the minimum.
 *
 * The contact checks then run again. If the moves added overlapping quad pairs or inner
 * nodes outside the volume, the polish is undone and redone from the start with the nodes
 * around the offending quads frozen, and undone for good if that does not help either.
 * Nodes near the contacts the layer had before are frozen from the start.
 *
 * One node at a time, in one order: the same moves for any thread count. Work is counted
 * in hex evaluations (the untangler's unit) against the stage's budget.
 */
#include "hbl_internal.h"

#include <math.h>

#define POLISH_BELOW 0.3      /* hexes below this SICN are polished ... */
#define POLISH_BAND 0.05      /* ... and those within this of the worst */
#define POLISH_POOR 0.2       /* the report's poor hexes (pipeline.c HBL_POOR_SICN) */
#define POLISH_REACH 1.0      /* of the node's shortest edge at its first move */
#define POLISH_SWEEPS 12
#define POLISH_ITERS 16       /* compass iterations per node and sweep */
#define POLISH_MIN_GAIN 1e-4  /* a sweep raising the minimum by less ends the polish */
#define POLISH_WORK_PER_HEX 20
#define POLISH_WORK_BASE 2000000

typedef struct polish {
    hbl_layer *l;
    int64_t ns;              /* wall nodes: 0 .. ns-1, never moved */
    const hbl_parallel *par;
    double *sicn;            /* [nh] movable_sicn per hex, kept current */
    uint8_t *frozen;         /* [n_nodes] */
    int32_t *slot;           /* [n_nodes] -1, or the node's index in the moved list */
    int32_t *moved;          /* nodes moved, in first-move order */
    double *orig;            /* [3 n_moved] their positions before the polish */
    double *reach;           /* [n_moved] */
    int64_t n_moved, cap_moved;
    int32_t *cidx;           /* [n_nodes] -1, or the node's candidate index this sweep */
    int64_t work, work_cap;
    hbli_budget *b;
    int stopped;             /* the budget ended it */
} polish;

/* ---- per-hex SICN ------------------------------------------------------------------------ */

/* The lowest SICN among the corners of hex h that have a free node (2: none): what moving
 * inner nodes can change. A corner made of wall nodes alone is the surface's and the
 * configuration's (a valence-1 hex over a nearly flat edge), not the polish's. */
static double movable_sicn(const hbl_layer *l, int64_t ns, int64_t h)
{
    double p[8][3];
    const int32_t *hv = l->hex_vtx + 8 * h;
    hbli_hex_gather(l->xyz, hv, p);
    double q = 2;
    for (int c = 0; c < 8; c++) {
        int free_node = 0;
        for (int t = 0; t < 4; t++) free_node |= hv[hbli_hex_corner[c][t]] >= ns;
        if (!free_node) continue;
        double s = hbli_hex_corner_sicn((const double(*)[3])p, c);
        if (s < q) q = s;
    }
    return q;
}

typedef struct sicn_job {
    const hbl_layer *l;
    int64_t ns;
    double *sicn;
    int64_t chunk;
} sicn_job;

static void sicn_piece(void *user, int64_t i)
{
    const sicn_job *J = user;
    int64_t a = i * J->chunk, e = a + J->chunk;
    if (e > J->l->n_hexes) e = J->l->n_hexes;
    for (int64_t h = a; h < e; h++) J->sicn[h] = movable_sicn(J->l, J->ns, h);
}

static void all_sicn(const hbl_layer *l, int64_t ns, const hbl_parallel *par, double *sicn)
{
    sicn_job J = {l, ns, sicn, 4096};
    hbli_parallel_for(par, (l->n_hexes + J.chunk - 1) / J.chunk, sicn_piece, &J);
}

static double min_positive(const polish *P)
{
    double m = 2;
    for (int64_t h = 0; h < P->l->n_hexes; h++)
        if (P->sicn[h] > 0 && P->sicn[h] < m) m = P->sicn[h];
    return m;
}

/* ---- one node ---------------------------------------------------------------------------- */

/* The hexes of one node: points, the node's local index, the minimum over the corners it
 * takes no part in (constant while it moves). */
typedef struct node_hexes {
    int64_t k, cap;
    double (*p)[8][3];
    int8_t *j;
    uint8_t *mask;           /* corners the node takes part in */
    double *fixed_min;
    int64_t *hex;
} node_hexes;

static int node_hexes_fit(node_hexes *N, int64_t k)
{
    if (k <= N->cap) return 1;
    void *p = realloc(N->p, (size_t)k * sizeof *N->p);
    if (p) N->p = p;
    void *j = realloc(N->j, (size_t)k);
    if (j) N->j = j;
    void *m = realloc(N->mask, (size_t)k);
    if (m) N->mask = m;
    void *f = realloc(N->fixed_min, (size_t)k * sizeof(double));
    if (f) N->fixed_min = f;
    void *h = realloc(N->hex, (size_t)k * sizeof(int64_t));
    if (h) N->hex = h;
    if (!p || !j || !m || !f || !h) return 0;
    N->cap = k;
    return 1;
}

static void node_hexes_free(node_hexes *N)
{
    free(N->p);
    free(N->j);
    free(N->mask);
    free(N->fixed_min);
    free(N->hex);
}

static uint8_t corners_of(int j)
{
    uint8_t m = 0;
    for (int c = 0; c < 8; c++)
        for (int t = 0; t < 4; t++)
            if (hbli_hex_corner[c][t] == j) m |= (uint8_t)(1u << c);
    return m;
}

/* The node at x: the lowest SICN over the corners it takes part in (*f) and its hexes
 * below POLISH_POOR. */
static void node_eval(node_hexes *N, const double *x, double *f, int64_t *poor, int64_t *worst)
{
    double fm = 2;
    int64_t np = 0, wi = 0;
    for (int64_t i = 0; i < N->k; i++) {
        double(*p)[3] = N->p[i];
        int j = N->j[i];
        p[j][0] = x[0];
        p[j][1] = x[1];
        p[j][2] = x[2];
        double q = 2;
        for (int c = 0; c < 8; c++)
            if ((unsigned)N->mask[i] >> c & 1u) {
                double s = hbli_hex_corner_sicn((const double(*)[3])p, c);
                if (s < q) q = s;
                if (s < fm) {
                    fm = s;
                    wi = i << 3 | c;
                }
            }
        double v = q < N->fixed_min[i] ? q : N->fixed_min[i];
        np += v < POLISH_POOR;
    }
    *f = fm;
    *poor = np;
    *worst = wi;
}

/* The direction in which the worst corner (hex i, corner c of worst) improves fastest at x:
 * central differences of its SICN, unit length (0 when flat). */
static void worst_gradient(node_hexes *N, const double *x, int64_t worst, double h, double *g)
{
    int64_t i = worst >> 3;
    int c = (int)(worst & 7), j = N->j[i];
    double(*p)[3] = N->p[i];
    for (int a = 0; a < 3; a++) {
        double keep = x[a];
        p[j][0] = x[0];
        p[j][1] = x[1];
        p[j][2] = x[2];
        p[j][a] = keep + h;
        double up = hbli_hex_corner_sicn((const double(*)[3])p, c);
        p[j][a] = keep - h;
        double dn = hbli_hex_corner_sicn((const double(*)[3])p, c);
        g[a] = up - dn;
    }
    double n = sqrt(hbli_dot3(g, g));
    for (int a = 0; a < 3; a++) g[a] = n > 0 ? g[a] / n : 0;
}

static double dist3(const double *a, const double *b)
{
    double d[3];
    hbli_sub3(a, b, d);
    return sqrt(hbli_dot3(d, d));
}

static int remember(polish *P, int32_t v, double lmin)
{
    if (P->slot[v] >= 0) return 1;
    if (P->n_moved == P->cap_moved) {
        int64_t c = P->cap_moved ? 2 * P->cap_moved : 256;
        int32_t *m = realloc(P->moved, (size_t)c * sizeof(int32_t));
        if (m) P->moved = m;
        double *o = realloc(P->orig, (size_t)c * 3 * sizeof(double));
        if (o) P->orig = o;
        double *r = realloc(P->reach, (size_t)c * sizeof(double));
        if (r) P->reach = r;
        if (!m || !o || !r) return 0;
        P->cap_moved = c;
    }
    int64_t i = P->n_moved++;
    P->slot[v] = (int32_t)i;
    P->moved[i] = v;
    memcpy(P->orig + 3 * i, P->l->xyz + 3 * (int64_t)v, 3 * sizeof(double));
    P->reach[i] = POLISH_REACH * lmin;
    return 1;
}

/* Compass search for node v over its hexes hx[0..k-1] (hex id * 8 + local index).
 * Returns 1 if it moved, 0 if not, -1 out of memory. */
static int polish_node(polish *P, node_hexes *N, int32_t v, const int64_t *hx, int64_t k)
{
    hbl_layer *l = P->l;
    if (!node_hexes_fit(N, k)) return -1;
    N->k = k;
    double lmin = HUGE_VAL;
    double *x = l->xyz + 3 * (int64_t)v;
    for (int64_t i = 0; i < k; i++) {
        int64_t h = hx[i] >> 3;
        int j = (int)(hx[i] & 7);
        N->hex[i] = h;
        N->j[i] = (int8_t)j;
        N->mask[i] = corners_of(j);
        hbli_hex_gather(l->xyz, l->hex_vtx + 8 * h, N->p[i]);
        double fm = 2;
        for (int c = 0; c < 8; c++)
            if (!((unsigned)N->mask[i] >> c & 1u)) {
                double s = hbli_hex_corner_sicn((const double(*)[3])N->p[i], c);
                if (s < fm) fm = s;
            }
        N->fixed_min[i] = fm;
        for (int t = 1; t < 4; t++) {
            double e = dist3(N->p[i][j], N->p[i][hbli_hex_corner[j][t]]);
            if (e < lmin) lmin = e;
        }
    }
    if (!(lmin > 0) || !isfinite(lmin)) return 0;
    double f0, f;
    int64_t poor0, poor, worst, wb;
    node_eval(N, x, &f0, &poor0, &wb);
    P->work += k;
    if (!(f0 > 0)) return 0;
    int s = P->slot[v];
    const double *o = s >= 0 ? P->orig + 3 * s : x;
    double reach = s >= 0 ? P->reach[s] : POLISH_REACH * lmin;
    double best[3] = {x[0], x[1], x[2]}, fb = f0;
    double step = 0.25 * lmin;
    for (int it = 0; it < POLISH_ITERS && step > 1e-3 * lmin; it++) {
        double cand[3] = {0, 0, 0}, fc = fb;
        int found = 0;
        /* the worst corner's own ascent first, then the six axis directions */
        double g[3];
        worst_gradient(N, best, wb, 1e-6 * lmin, g);
        int64_t wc = wb;
        for (int dir = -1; dir < 6; dir++) {
            double t[3] = {best[0], best[1], best[2]};
            if (dir < 0)
                for (int a = 0; a < 3; a++) t[a] += step * g[a];
            else
                t[dir >> 1] += dir & 1 ? -step : step;
            if (dist3(t, o) > reach) continue;
            node_eval(N, t, &f, &poor, &worst);
            P->work += k;
            if (poor <= poor0 && f > fc + 1e-9) {
                fc = f;
                wc = worst;
                memcpy(cand, t, sizeof cand);
                found = 1;
            }
        }
        if (found) {
            memcpy(best, cand, sizeof best);
            fb = fc;
            wb = wc;
        } else {
            step *= 0.5;
        }
    }
    if (!(fb > f0 + 1e-9)) return 0;
    if (!remember(P, v, lmin)) return -1;
    memcpy(x, best, sizeof best);
    for (int64_t i = 0; i < k; i++) P->sicn[N->hex[i]] = movable_sicn(l, P->ns, N->hex[i]);
    return 1;
}

/* ---- sweeps ------------------------------------------------------------------------------ */

typedef struct cand {
    double key; /* the lowest SICN among the node's hexes */
    int32_t v;
} cand;

static int cmp_cand(const void *pa, const void *pb)
{
    const cand *a = pa, *b = pb;
    if (a->key != b->key) return a->key < b->key ? -1 : 1;
    return (a->v > b->v) - (a->v < b->v);
}

/* One sweep: the free nodes of the hexes below the threshold, worst first. Returns the
 * nodes moved, or -1 out of memory. */
static int64_t sweep(polish *P, node_hexes *N)
{
    hbl_layer *l = P->l;
    double m = min_positive(P);
    if (m > 1) return 0;
    double tau = m + POLISH_BAND > POLISH_BELOW ? m + POLISH_BAND : POLISH_BELOW;
    int64_t nc = 0;
    for (int64_t h = 0; h < l->n_hexes; h++) {
        if (!(P->sicn[h] > 0 && P->sicn[h] < tau)) continue;
        for (int j = 0; j < 8; j++) {
            int32_t v = l->hex_vtx[8 * h + j];
            if (v >= P->ns && !P->frozen[v] && P->cidx[v] < 0) P->cidx[v] = (int32_t)nc++;
        }
    }
    if (nc == 0) return 0;
    int64_t *off = hbli_calloc((size_t)nc + 1, sizeof(int64_t));
    cand *c = hbli_malloc((size_t)nc, sizeof(cand));
    int64_t *hx = NULL, *fill = NULL;
    int64_t moved = -1;
    if (!off || !c) goto done;
    for (int64_t h = 0; h < l->n_hexes; h++)
        for (int j = 0; j < 8; j++) {
            int32_t v = l->hex_vtx[8 * h + j];
            if (P->cidx[v] >= 0) off[P->cidx[v] + 1]++;
        }
    for (int64_t i = 0; i < nc; i++) off[i + 1] += off[i];
    hx = hbli_malloc((size_t)off[nc] + 1, sizeof(int64_t));
    if (!hx) goto done;
    for (int64_t i = 0; i < nc; i++) {
        c[i].key = 2;
        c[i].v = -1;
    }
    fill = hbli_malloc((size_t)nc, sizeof(int64_t));
    if (!fill) goto done;
    memcpy(fill, off, (size_t)nc * sizeof(int64_t));
    for (int64_t h = 0; h < l->n_hexes; h++)
        for (int j = 0; j < 8; j++) {
            int32_t v = l->hex_vtx[8 * h + j];
            int32_t ci = P->cidx[v];
            if (ci < 0) continue;
            hx[fill[ci]++] = h << 3 | j;
            c[ci].v = v;
            if (P->sicn[h] < c[ci].key) c[ci].key = P->sicn[h];
        }
    qsort(c, (size_t)nc, sizeof *c, cmp_cand);
    moved = 0;
    for (int64_t i = 0; i < nc; i++) {
        if (!(c[i].key > 0)) continue; /* a node of an inverted hex */
        if (P->work >= P->work_cap || ((i & 63) == 0 && hbli_budget_over(P->b))) {
            P->stopped = 1;
            break;
        }
        int32_t ci = P->cidx[c[i].v];
        int r = polish_node(P, N, c[i].v, hx + off[ci], off[ci + 1] - off[ci]);
        if (r < 0) {
            moved = -1;
            break;
        }
        moved += r;
    }
done:
    for (int64_t h = 0; h < l->n_hexes; h++)
        for (int j = 0; j < 8; j++) P->cidx[l->hex_vtx[8 * h + j]] = -1;
    free(off);
    free(c);
    free(hx);
    free(fill);
    return moved;
}

static void undo_all(polish *P)
{
    for (int64_t i = 0; i < P->n_moved; i++) {
        int32_t v = P->moved[i];
        memcpy(P->l->xyz + 3 * (int64_t)v, P->orig + 3 * i, 3 * sizeof(double));
        P->slot[v] = -1;
    }
    P->n_moved = 0;
    all_sicn(P->l, P->ns, P->par, P->sicn);
}

/* Freeze the free nodes of every hex that has a node of the contacts: the Q_I quads of the
 * overlapping pairs and the nodes outside. */
static void freeze_around(polish *P, int64_t n_ov, const int32_t *ov, int64_t n_out,
                          const int32_t *out)
{
    hbl_layer *l = P->l;
    /* 1: a node of a contact, 2: frozen */
    for (int64_t i = 0; i < 2 * n_ov; i++) {
        int64_t q = (int64_t)ov[i] - l->n_wall;
        if (q < 0 || q >= l->n_inner) continue;
        for (int t = 0; t < 4; t++) {
            int32_t v = l->inner_vtx[4 * q + t];
            if (!P->frozen[v]) P->frozen[v] = 1;
        }
    }
    for (int64_t i = 0; i < n_out; i++)
        if (!P->frozen[out[i]]) P->frozen[out[i]] = 1;
    for (int64_t h = 0; h < l->n_hexes; h++) {
        const int32_t *hv = l->hex_vtx + 8 * h;
        int touch = 0;
        for (int j = 0; j < 8; j++) touch |= P->frozen[hv[j]] == 1;
        if (touch)
            for (int j = 0; j < 8; j++)
                if (!P->frozen[hv[j]]) P->frozen[hv[j]] = 2;
    }
    for (int64_t v = 0; v < l->n_nodes; v++)
        if (P->frozen[v]) P->frozen[v] = 2;
}

static hbl_status run_sweeps(polish *P, hbli_polish_result *pr, hbl_diag *d)
{
    node_hexes N;
    memset(&N, 0, sizeof N);
    double m = min_positive(P);
    int slow = 0;
    for (int s = 0; s < POLISH_SWEEPS && !P->stopped; s++) {
        int64_t mv = sweep(P, &N);
        if (mv < 0) {
            node_hexes_free(&N);
            return hbli_nomem(d, "quality polish");
        }
        pr->sweeps++;
        if (mv == 0) break;
        double m2 = min_positive(P);
        slow = m2 < m + POLISH_MIN_GAIN ? slow + 1 : 0;
        m = m2;
        if (slow >= 2) break;
    }
    node_hexes_free(&N);
    return HBL_OK;
}

/* The contacts after the moves: only the moved nodes and their quads are tested against
 * the state's lists g (the same answer as the full check). */
static hbl_status polish_contacts(const polish *P, const hbl_geometry_result *g, int64_t *n_ov,
                                  int32_t **ov, int64_t *n_out, int32_t **out, hbli_budget *cb,
                                  hbl_diag *d)
{
    const hbl_layer *l = P->l;
    uint8_t *moved = hbli_malloc((size_t)l->n_nodes + 1, 1);
    if (!moved) return hbli_nomem(d, "quality polish");
    for (int64_t v = 0; v < l->n_nodes; v++) moved[v] = P->slot[v] >= 0;
    hbli_contacts before = {g->overlap, g->outside, g->n_overlaps, g->n_outside};
    int full = 0;
    hbl_status st =
        hbli_layer_contacts_since(l, P->par, moved, &before, n_ov, ov, n_out, out, &full, cb, d);
    free(moved);
    return st;
}

hbl_status hbli_polish(hbl_layer *l, const hbl_parallel *par, hbli_budget *b,
                       hbl_geometry_result *g, hbli_polish_result *pr, hbl_diag *d)
{
    memset(pr, 0, sizeof *pr);
    double t0 = hbli_now();
    pr->min_before = pr->min_after = g->quality.min_sicn;
    if (l->n_hexes == 0 || hbli_budget_over(b)) return HBL_OK;
    polish P;
    memset(&P, 0, sizeof P);
    P.l = l;
    P.ns = (int64_t)l->nv + l->ne + l->nf;
    P.par = par;
    P.b = b;
    int64_t left = hbli_budget_work_left(b);
    P.work_cap = POLISH_WORK_PER_HEX * l->n_hexes + POLISH_WORK_BASE;
    if (left >= 0 && left < P.work_cap) P.work_cap = left;
    P.sicn = hbli_malloc((size_t)l->n_hexes, sizeof(double));
    P.frozen = hbli_calloc((size_t)l->n_nodes, 1);
    P.slot = hbli_malloc((size_t)l->n_nodes, sizeof(int32_t));
    P.cidx = hbli_malloc((size_t)l->n_nodes, sizeof(int32_t));
    hbl_status st = HBL_OK;
    int64_t n_ov = 0, n_out = 0;
    int32_t *ov = NULL, *out = NULL;
    if (!P.sicn || !P.frozen || !P.slot || !P.cidx) {
        st = hbli_nomem(d, "quality polish");
        goto end;
    }
    for (int64_t v = 0; v < l->n_nodes; v++) P.slot[v] = P.cidx[v] = -1;
    all_sicn(l, P.ns, par, P.sicn);
    P.work += l->n_hexes;
    int64_t before = g->n_overlaps + g->n_outside;
    freeze_around(&P, g->n_overlaps, g->overlap, g->n_outside, g->outside);
    for (int attempt = 0; attempt < 2; attempt++) {
        pr->attempts = attempt + 1;
        st = run_sweeps(&P, pr, d);
        if (st != HBL_OK || P.n_moved == 0) break;
        hbli_budget cb = {0};
        st = polish_contacts(&P, g, &n_ov, &ov, &n_out, &out, &cb, d);
        P.work += cb.work;
        if (st != HBL_OK) break;
        if (n_ov + n_out <= before) break; /* kept */
        /* the moves made contacts: from the start again, away from them */
        undo_all(&P);
        freeze_around(&P, n_ov, ov, n_out, out);
        free(ov);
        free(out);
        ov = out = NULL;
        n_ov = n_out = 0;
        pr->undone = 1;
    }
    if (st == HBL_OK && P.n_moved > 0 && n_ov + n_out > before) undo_all(&P);
    if (st != HBL_OK) {
        undo_all(&P);
        goto end;
    }
    if (P.n_moved > 0) {
        hbl_mesh_quality q;
        hbl_mesh_hex_quality_parallel(l->xyz, l->n_hexes, l->hex_vtx, par, &q);
        if (q.n_inverted > g->quality.n_inverted || !(q.min_sicn >= g->quality.min_sicn)) {
            undo_all(&P); /* never worse by our hand */
        } else {
            g->quality = q;
            free(g->overlap);
            free(g->outside);
            g->overlap = ov;
            g->outside = out;
            g->n_overlaps = n_ov;
            g->n_outside = n_out;
            ov = out = NULL;
        }
    }
    pr->moved = P.n_moved;
    pr->min_after = g->quality.min_sicn;
    pr->budget_hit = P.stopped;
end:
    b->work += P.work;
    pr->work = P.work;
    pr->seconds = hbli_now() - t0;
    free(ov);
    free(out);
    free(P.sicn);
    free(P.frozen);
    free(P.slot);
    free(P.cidx);
    free(P.moved);
    free(P.orig);
    free(P.reach);
    return st;
}
