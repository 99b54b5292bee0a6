/*
 * degrade.c -- degrade, never fail (paper 5.4): where hexes stay inverted after the
 * geometry stage's thinning rounds (or, with none inverted, inner quads Q_I still overlap:
 * the vertices whose hexes carry them), the configuration is made simpler where they are,
 * in order of cost, until they are not:
 *
 *   level 1  the non-2 valences of the vertex move one step towards 2 (3 -> at most 2..
 *            the rest of the domain below 3, 4 -> at most 3, 1 -> at least 2): the
 *            offending valences are excluded;
 *   level 2  every edge of the vertex at 2 (the extrusion there);
 *   level 3  every edge of its 1-ring at 2;  level 4  of its 2-ring.
 *
 * A vertex whose star is already all 2 (an extrusion vertex whose hexes are bent by its
 * neighbours' configurations) starts at level 3. The restrictions are the domains of a
 * local sub-problem of Eq. 3 (hbli_build_subproblem, the edges around the vertices changed
 * this round; the edges outside stay as they are and are fixed in its polygons), solved by
 * branch and bound, so every vertex sequence stays realizable (Prop. 1 / the disk tables);
 * a sub-problem with no solution is grown (twice), then the whole surface component is
 * solved with all-2 as incumbent (feasible unless user constraints forbid it). Then the
 * layer is rebuilt (hbl_layer_build), validated (hbl_layer_validate must pass), placed and
 * untangled again from the thicknesses reached so far, within the geometry budget. Every
 * state is compared by the rule of the geometry stage (fewest defects: inverted hexes,
 * overlapping quad pairs and outside nodes together; then fewest inverted hexes, then
 * highest minimum SICN) and the best one is kept.
 *
 * What stays inverted is blamed on its surface vertex (corner 0 of the hex): the surface
 * ("wall-quad": a Q_s quad at the vertex is already inverted or flat; "wall-crossing":
 * a face at the vertex crosses a neighbouring face of the input, or lies folded flat on
 * another, hbl_mesh_result.crossing_face; "folded-wall": the
 * wall folds flat onto itself within a ring of it, hbli_flat_fold_vertices, where no layer
 * has room and the ladder does not try), the user's fixed
 * valences or curve groups ("user-constraint"), the ladder's end
 * ("no-placeable-configuration"), the budget ("budget"), or nothing tried ("not-tried").
 */
#include "hbl_internal.h"

#include <math.h>

enum { LEVEL_MAX = 4 };
#define POOR_SICN 0.2 /* a poor hex (the report's count) */

/* SICN of the Q_s quad of star slot q (vertex v, face f), signed against f's normal
 * (Newell's, from the face's corners): <= 0 when the surface is inverted or flat there. */
static double wall_quad_sicn(const hbl_surface *s, const hbl_layer *l, int64_t q)
{
    int32_t f = l->wall_vtx[4 * q + 2] - s->nv - s->ne;
    double n[3] = {0, 0, 0};
    for (int64_t k = s->f_off[f]; k < s->f_off[f + 1]; k++) {
        int64_t k1 = k + 1 < s->f_off[f + 1] ? k + 1 : s->f_off[f];
        const double *a = s->xyz + 3 * (int64_t)s->f_vtx[k], *b = s->xyz + 3 * (int64_t)s->f_vtx[k1];
        n[0] += (a[1] - b[1]) * (a[2] + b[2]);
        n[1] += (a[2] - b[2]) * (a[0] + b[0]);
        n[2] += (a[0] - b[0]) * (a[1] + b[1]);
    }
    double p[4][3];
    for (int c = 0; c < 4; c++)
        memcpy(p[c], l->xyz + 3 * (int64_t)l->wall_vtx[4 * q + c], 3 * sizeof(double));
    return hbl_quad_sicn((const double(*)[3])p, n);
}

double hbli_wall_min_sicn(const hbl_surface *s, const hbl_layer *l)
{
    double mn = l->n_wall > 0 ? HUGE_VAL : 1;
    for (int64_t q = 0; q < l->n_wall; q++) {
        double v = wall_quad_sicn(s, l, q);
        if (v < mn || !isfinite(v)) mn = isfinite(v) ? v : -1;
    }
    return mn;
}

int64_t hbli_count_poor_hexes(const hbl_layer *l, double threshold)
{
    int64_t n = 0;
    for (int64_t h = 0; h < l->n_hexes; h++) {
        double p[8][3];
        hbli_hex_gather(l->xyz, l->hex_vtx + 8 * h, p);
        double q = hbl_hex_sicn((const double(*)[3])p);
        n += !(q >= threshold);
    }
    return n;
}

/* ---- one state: valences, layer, geometry ---------------------------------------------- */

typedef struct dstate {
    int8_t *n;
    hbl_layer l;
    hbl_geometry_result g;
    int polished; /* pr is the polish of these positions */
    hbli_polish_result pr;
    int64_t poor; /* hexes with SICN < POOR_SICN once polished (-1 before) */
} dstate;

static void dstate_free(dstate *x)
{
    free(x->n);
    hbl_layer_free(&x->l);
    hbl_geometry_result_free(&x->g);
    memset(x, 0, sizeof *x);
}

/* Better by the geometry stage's rule? */
int64_t hbli_geometry_defects(const hbl_geometry_result *g)
{
    return g->quality.n_inverted + g->n_overlaps + g->n_outside;
}

int hbli_geometry_better(const hbl_geometry_result *a, const hbl_geometry_result *b)
{
    int64_t da = hbli_geometry_defects(a), db = hbli_geometry_defects(b);
    if (da != db) return da < db;
    if (a->quality.n_inverted != b->quality.n_inverted)
        return a->quality.n_inverted < b->quality.n_inverted;
    return a->quality.min_sicn > b->quality.min_sicn;
}

static int dstate_better(const dstate *a, const dstate *b)
{
    return hbli_geometry_better(&a->g, &b->g);
}

/* The quality rounds compare states as the pipeline outputs them, polished (polish.c): the
 * untangler's minimum is a poor guide to the polished one (own_box_minus_pyramid: a round
 * at 0.25 before the polish beat the solved layer's 0.21, which the polish takes to 0.48
 * and the round's state only to 0.43). */
static hbl_status dstate_polish(const hbli_degrade_in *in, dstate *x, hbl_diag *d)
{
    if (x->polished || !in->polish || !in->budget || hbli_geometry_defects(&x->g) > 0)
        return HBL_OK;
    hbl_status st = hbli_polish(&x->l, &in->gopt->parallel, in->budget, &x->g, &x->pr, d);
    x->polished = st == HBL_OK;
    if (x->polished) x->poor = hbli_count_poor_hexes(&x->l, POOR_SICN);
    return st;
}

/* Quality rounds (once nothing is inverted): the vertices of the worst hexes, those with
 * SICN <= the layer's minimum + POOR_MARGIN and below POOR_GOAL, whose configuration is
 * not already the extrusion and whose wall quads leave room (wall_face_bound), take one
 * step towards 2 (levels 1 and 2 only: the rings around them stay), so the worst element
 * is not one that a simpler configuration would avoid. Every state is polished first
 * (dstate_polish), and one replaces the best only with no more defects and a minimum SICN
 * higher by QUALITY_MIN_GAIN: each costs Eq. 4 energy (mambo_M6: the fourth round raised
 * it from 0.238 to 0.239 and changed 273 vertices). A round goes on from the state the
 * last one reached, kept or not (tried and not kept, 12/2026: going on from the best with
 * the failed round's restrictions undone and the margin doubled, min SICN lower on hexme_n01
 * 0.50 -> 0.45, own_lblock_tri 0.47 -> 0.41, own_corner_notch 0.54 -> 0.46). Up to
 * in->quality_rounds of them; QUALITY_STALE_ROUNDS defect-free states in a row that are not
 * the best end them (each costs a geometry pass). Counts per vertex into
 * cnt[nv]; returns how many vertices. The margin is that of polished states, whose worst
 * hexes are close together (with 0.1, mambo_S8's first round took 71 vertices, changed
 * 778 and gained nothing). */
#define POOR_MARGIN 0.05
#define POOR_GOAL 0.5
#define POOR_FLOOR POOR_SICN /* every hex below it is a target */
#define QUALITY_MIN_GAIN 0.005
#define QUALITY_MIN_GAIN_REL 0.1 /* of the minimum, if less (hexme_n02: 0.012 -> 0.015) */
#define QUALITY_STALE_ROUNDS 2
/* The quality rounds' cost: each re-places, untangles and checks the whole layer, so
 * they may spend at most QUALITY_WORK_SHARE times the work the stage spent before them,
 * and none run on layers of more than QUALITY_MAX_HEXES hexes (big_mambo_M8_200k, 10^6
 * hexes: 4 rounds took the run from 60 to 249 s, for a min SICN of 0.091 against 0.071;
 * with 3 times the work, mambo_M7's run went from 86 to 206 s on a loaded machine and
 * kept none of its rounds) */
#define QUALITY_WORK_SHARE 1.0
#define QUALITY_WORK_MIN 10000000 /* work units, if more (about 6 s; a small layer's rounds:
                                     own_lblock_tri 0.39 with 1x, 0.47 with 3x) */
#define QUALITY_MAX_HEXES 500000

/* Does state a replace b as the best? The stage's rule; in the quality rounds, a gain
 * worth its energy. */
static int dstate_keeps(const dstate *a, const dstate *b, int quality)
{
    if (!quality || hbli_geometry_defects(&a->g) != hbli_geometry_defects(&b->g) ||
        a->g.quality.n_inverted != b->g.quality.n_inverted)
        return dstate_better(a, b);
    double gain = fmin(QUALITY_MIN_GAIN, QUALITY_MIN_GAIN_REL * fabs(b->g.quality.min_sicn));
    /* and no more poor hexes: hexme_n02's min 0.012 -> 0.017 came with 22 -> 139 of them */
    if (a->poor >= 0 && b->poor >= 0 && a->poor > b->poor) return 0;
    return a->g.quality.min_sicn > b->g.quality.min_sicn + gain;
}
static int32_t poor_per_vertex(const hbl_surface *s, const int8_t *n, const hbl_layer *l,
                               const uint8_t *level, const uint8_t *folded, int64_t *cnt);

/* Inverted hexes per surface vertex (corner 0) into cnt[nv]; returns the total. */
static int64_t inverted_per_vertex(const hbl_layer *l, int64_t *cnt)
{
    memset(cnt, 0, (size_t)l->nv * sizeof *cnt);
    int64_t n = 0;
    for (int32_t v = 0; v < l->nv; v++)
        for (int64_t h = l->disk_off[v]; h < l->disk_off[v + 1]; h++) {
            int bad = hbli_hex_inverted(l->xyz, l->hex_vtx + 8 * h);
            cnt[v] += bad;
            n += bad;
        }
    return n;
}

/* The surface vertices whose hexes carry the Q_I quads of the overlapping pairs of g
 * (counts per vertex into cnt[nv]; returns the quads counted, -1 out of memory). Hex h
 * belongs to the vertex whose disk_off range holds it. */
static int64_t overlaps_per_vertex(const hbl_layer *l, const hbl_geometry_result *g,
                                   int64_t *cnt)
{
    memset(cnt, 0, (size_t)l->nv * sizeof *cnt);
    if (!g->n_overlaps || !g->overlap || l->n_inner == 0) return 0;
    int64_t *qh = hbli_malloc((size_t)l->n_inner, sizeof(int64_t));
    if (!qh || hbli_inner_quad_hexes(l, qh, NULL) != HBL_OK) {
        free(qh);
        return -1;
    }
    int64_t n = 0;
    for (int64_t i = 0; i < 2 * g->n_overlaps; i++) {
        int64_t id = (int64_t)g->overlap[i] - l->n_wall;
        if (id < 0 || id >= l->n_inner) continue;
        int64_t h = qh[id];
        int32_t lo = 0, hi = l->nv - 1;
        while (lo < hi) {
            int32_t m = lo + (hi - lo + 1) / 2;
            if (l->disk_off[m] <= h) lo = m;
            else hi = m - 1;
        }
        cnt[lo]++;
        n++;
    }
    free(qh);
    return n;
}

/* The geometry stage's log, its warnings told as detail (the stage is run again and
 * again here; the pipeline says once what is left). */
static void quiet_log(void *user, int level, const char *line)
{
    hbl_diag *d = user;
    if (d && d->log) d->log(d->log_user, level == 0 ? 2 : level < 2 ? 2 : level, line);
}


/* ---- the ladder ---------------------------------------------------------------------------- */

typedef struct dctx {
    const hbl_surface *s;
    const hbl_ideal *id;
    const hbli_degrade_in *in;
    int8_t *ufix;    /* [ne] user value or 0 */
    uint8_t *ugroup; /* [ne] 1: edge of a user group (kept as it is) */
    int8_t *dlo, *dhi; /* [ne] domain left to the edge by the simplifications */
    uint8_t *level;  /* [nv] */
    uint8_t *blocked;  /* [nv] 1: a user constraint stopped a simplification */
    uint8_t *folded;   /* [nv] or NULL: hbli_flat_fold_vertices */
    int32_t *depth;  /* [nv] BFS scratch, -1 */
    int32_t *queue;  /* [nv] */
    int32_t *edist;  /* [ne] */
    int32_t *edges;  /* [ne] */
    uint8_t *emark;  /* [ne] */
    hbl_diag *d;
} dctx;

static int32_t other_end(const hbl_surface *s, int32_t e, int32_t v)
{
    return s->e_vtx[2 * e] == v ? s->e_vtx[2 * e + 1] : s->e_vtx[2 * e];
}

/* Vertices within `radius` edges of the marked ones (depth[] >= 0 on entry for the
 * sources, -1 elsewhere); returns the number reached, their list in queue[]. */
static int32_t bfs(dctx *c, int32_t nq, int32_t radius)
{
    const hbl_surface *s = c->s;
    for (int32_t i = 0; i < nq; i++) {
        int32_t v = c->queue[i];
        if (c->depth[v] >= radius) continue;
        for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++) {
            int32_t w = other_end(s, s->star_edge[k], v);
            if (c->depth[w] >= 0) continue;
            c->depth[w] = c->depth[v] + 1;
            c->queue[nq++] = w;
        }
    }
    return nq;
}

static void clear_depth(dctx *c, int32_t nq)
{
    for (int32_t i = 0; i < nq; i++) c->depth[c->queue[i]] = -1;
}

/* Restrict edge e to [lo, hi] (within what it has). 0 if a user constraint is in the way. */
static int restrict_edge(dctx *c, int32_t e, int lo, int hi)
{
    if (c->ufix[e] || c->ugroup[e]) return (c->ufix[e] && c->ufix[e] >= lo && c->ufix[e] <= hi);
    if (lo > c->dlo[e]) c->dlo[e] = (int8_t)lo;
    if (hi < c->dhi[e]) c->dhi[e] = (int8_t)hi;
    if (c->dlo[e] > c->dhi[e]) c->dlo[e] = c->dhi[e] = 2; /* 2 is in every domain */
    return 1;
}

/* Apply vertex t's level to the domains. */
static void apply_level(dctx *c, const int8_t *n, int32_t t)
{
    const hbl_surface *s = c->s;
    int ok = 1;
    if (c->level[t] == 1) {
        for (int64_t k = s->star_off[t]; k < s->star_off[t + 1]; k++) {
            int32_t e = s->star_edge[k];
            if (n[e] > 2) ok &= restrict_edge(c, e, 1, n[e] - 1);
            else if (n[e] < 2) ok &= restrict_edge(c, e, 2, HBL_CP_MAX_VALUE);
        }
    } else {
        int32_t radius = c->level[t] - 2; /* 0: t's own edges, 1: 1-ring's, 2: 2-ring's */
        c->queue[0] = t;
        c->depth[t] = 0;
        int32_t nq = bfs(c, 1, radius);
        for (int32_t i = 0; i < nq; i++) {
            int32_t v = c->queue[i];
            for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++)
                ok &= restrict_edge(c, s->star_edge[k], 2, 2);
        }
        clear_depth(c, nq);
    }
    if (!ok) c->blocked[t] = 1;
}

/* Work units (hbl_geometry_options.max_work) a search node of a re-solve is charged: its
 * measured time over the untangler's time per hex evaluation (docs/SCALING.md). */
#define RESOLVE_WORK_PER_NODE 50

/* Re-solve the edges around the targets (queue[0..nt)) with the domains dlo/dhi:
 * the star edges of the vertices within `radius` (whole: every edge of their surface
 * components, all-2 as incumbent). n is updated on success. Returns 1 solved, 0 no
 * solution within the budget, -1 out of memory. */
static int resolve(dctx *c, int8_t *n, const int32_t *targets, int32_t nt, int32_t radius,
                   int whole, hbli_budget *b, int32_t *n_vars_out, int32_t *n_unknowns_out)
{
    const hbl_surface *s = c->s;
    int32_t nq = 0;
    for (int32_t i = 0; i < nt; i++)
        if (c->depth[targets[i]] < 0) {
            c->depth[targets[i]] = 0;
            c->queue[nq++] = targets[i];
        }
    nq = bfs(c, nq, whole ? INT32_MAX : radius);
    int32_t ned = 0;
    for (int32_t i = 0; i < nq; i++) {
        int32_t v = c->queue[i];
        for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++) {
            int32_t e = s->star_edge[k], w = other_end(s, e, v);
            /* an edge between two vertices at the rim stays out: the rim is fixed */
            if (!whole && c->depth[v] == radius && c->depth[w] == radius) continue;
            if (c->emark[e]) continue;
            c->emark[e] = 1;
            int32_t dv = c->depth[v], dw = c->depth[w] >= 0 ? c->depth[w] : dv + 1;
            c->edist[e] = dv < dw ? dv : dw;
            c->edges[ned++] = e;
        }
    }
    clear_depth(c, nq);
    /* sorted, as the sub-problem builder wants */
    int32_t cnt = 0;
    for (int32_t e = 0; e < s->ne && cnt < ned; e++)
        if (c->emark[e]) {
            c->edges[cnt++] = e;
            c->emark[e] = 0;
        }
    /* user groups are kept as they are: fixed at their current (common) value */
    int8_t *fix = hbli_malloc((size_t)s->ne, 1);
    int32_t *pri = hbli_malloc((size_t)s->ne, sizeof(int32_t));
    if (!fix || !pri) {
        free(fix);
        free(pri);
        return -1;
    }
    for (int32_t e = 0; e < s->ne; e++) {
        fix[e] = c->ufix[e] ? c->ufix[e] : c->ugroup[e] ? n[e] : 0;
        pri[e] = 0;
    }
    for (int32_t i = 0; i < cnt; i++) pri[c->edges[i]] = radius + 1 - c->edist[c->edges[i]];
    hbli_subproblem sp;
    int rc = hbli_build_subproblem(s, c->id, n, c->edges, cnt, NULL, fix, pri, &sp);
    free(fix);
    free(pri);
    if (rc) return -1;
    hbl_problem *p = &sp.p;
    int8_t *inc = hbli_malloc((size_t)(p->n_vars > 0 ? p->n_vars : 1), 1);
    if (!inc) {
        hbli_subproblem_free(&sp);
        return -1;
    }
    int32_t nfree = 0;
    for (int32_t i = 0; i < p->n_vars; i++) {
        int32_t e = sp.var_edge[i];
        if (i < cnt && p->lo[i] < p->hi[i]) {
            if (c->dlo[e] > p->lo[i]) p->lo[i] = c->dlo[e];
            if (c->dhi[e] < p->hi[i]) p->hi[i] = c->dhi[e];
            if (p->lo[i] > p->hi[i]) p->lo[i] = p->hi[i] = 2;
        }
        nfree += p->lo[i] < p->hi[i];
        inc[i] = (int8_t)(p->lo[i] <= 2 && 2 <= p->hi[i] ? 2 : p->lo[i]);
    }
    *n_vars_out = cnt;
    *n_unknowns_out = nfree;
    hbl_cp_options co;
    memset(&co, 0, sizeof co);
    /* nodes are the budget; the time caps are the stage's (a wall budget's 10 s / 2 s
     * shares, or a work budget's safety cap, which then only guards the run) */
    double left = hbli_budget_time_left(b);
    if (b && b->work_end > 0) {
        co.time_init = co.time_improve = left == HUGE_VAL ? -1 : left > 0.05 ? left : 0.05;
    } else {
        if (left == HUGE_VAL) left = 30;
        if (!(left > 0.05)) left = 0.05;
        co.time_init = left < 10 ? left : 10;
        co.time_improve = left < 2 ? left : 2;
    }
    co.max_nodes = whole ? 2000000 : 200000;
    co.incumbent = whole ? inc : NULL;
    hbl_cp_result res;
    memset(&res, 0, sizeof res);
    hbl_diag sd = {0};
    hbl_status st = hbl_problem_solve(p, &co, &res, &sd);
    if (b) b->work += RESOLVE_WORK_PER_NODE * (res.nodes + p->n_vars);
    int out = 0;
    if (st == HBL_ERR_NOMEM) out = -1;
    else if (st == HBL_OK && res.found) {
        for (int32_t i = 0; i < p->n_vars; i++) n[sp.var_edge[i]] = res.values[i];
        out = 1;
    }
    hbl_cp_result_free(&res);
    hbli_subproblem_free(&sp);
    free(inc);
    return out;
}

/* Same disk triangulation at v in both layers (hence the same hexes, in the same order)? */
static int same_disk(const hbl_layer *a, const hbl_layer *b, int32_t v)
{
    int64_t na = a->disk_off[v + 1] - a->disk_off[v], nb = b->disk_off[v + 1] - b->disk_off[v];
    if (na != nb || a->disk_nv[v] != b->disk_nv[v]) return 0;
    return !memcmp(a->disk_tri + 3 * a->disk_off[v], b->disk_tri + 3 * b->disk_off[v],
                   (size_t)na * 3 * sizeof(int32_t));
}

/* Warm start of the rebuilt layer nl from the old one: the inner nodes of the hexes of
 * every vertex whose disk triangulation is unchanged take their old positions and are
 * kept (not placed again), unless a hex of a changed vertex uses them too. Returns the
 * keep map [nl->n_nodes] (malloc'ed), NULL on allocation failure. */
static uint8_t *keep_nodes(const hbl_surface *s, const hbl_layer *ol, hbl_layer *nl)
{
    int64_t ns = (int64_t)s->nv + s->ne + s->nf;
    uint8_t *keep = hbli_calloc((size_t)nl->n_nodes + 1, 1);
    uint8_t *same = hbli_malloc((size_t)s->nv + 1, 1);
    if (!keep || !same) {
        free(keep);
        free(same);
        return NULL;
    }
    for (int32_t v = 0; v < s->nv; v++) same[v] = (uint8_t)same_disk(ol, nl, v);
    for (int32_t v = 0; v < s->nv; v++) {
        if (!same[v]) continue;
        for (int64_t t = 8 * nl->disk_off[v], u = 8 * ol->disk_off[v]; t < 8 * nl->disk_off[v + 1];
             t++, u++) {
            int32_t b = nl->hex_vtx[t], a = ol->hex_vtx[u];
            if (b < ns) continue;
            memcpy(nl->xyz + 3 * (int64_t)b, ol->xyz + 3 * (int64_t)a, 3 * sizeof(double));
            keep[b] = 1;
        }
    }
    for (int32_t v = 0; v < s->nv; v++)
        if (!same[v])
            for (int64_t t = 8 * nl->disk_off[v]; t < 8 * nl->disk_off[v + 1]; t++)
                keep[nl->hex_vtx[t]] = 0;
    free(same);
    return keep;
}

static int star_all_two(const hbl_surface *s, const int8_t *n, int32_t v)
{
    for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++)
        if (n[s->star_edge[k]] != 2) return 0;
    return 1;
}

static int star_changed(const hbl_surface *s, const int8_t *a, const int8_t *b, int32_t v)
{
    for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++)
        if (a[s->star_edge[k]] != b[s->star_edge[k]]) return 1;
    return 0;
}

/* The best SICN a hex can have on its wall faces, 2 when no face lies on the wall. A corner
 * of a face made of wall nodes only has two edges u, w fixed; over every third edge its
 * SICN, 3 det J / (|J|_F |adj J|_F), is largest for the edge normal to both with squared
 * length P = |u x w|, where it is 3 P / (|u|^2 + |w|^2 + P) (1 for a square corner). */
static double wall_face_bound(const hbl_layer *l, int64_t h)
{
    static const int8_t face[6][4] = {{0, 1, 2, 3}, {4, 5, 6, 7}, {0, 1, 5, 4},
                                      {1, 2, 6, 5}, {2, 3, 7, 6}, {3, 0, 4, 7}};
    int64_t ns = (int64_t)l->nv + l->ne + l->nf;
    const int32_t *hv = l->hex_vtx + 8 * h;
    double bound = 2;
    for (int f = 0; f < 6; f++) {
        int wall = 1;
        for (int k = 0; k < 4; k++) wall &= hv[face[f][k]] < ns;
        if (!wall) continue;
        for (int k = 0; k < 4; k++) {
            const double *p = l->xyz + 3 * (int64_t)hv[face[f][k]];
            const double *a = l->xyz + 3 * (int64_t)hv[face[f][(k + 1) % 4]];
            const double *b = l->xyz + 3 * (int64_t)hv[face[f][(k + 3) % 4]];
            double u[3], w[3], x[3];
            hbli_sub3(a, p, u);
            hbli_sub3(b, p, w);
            hbli_cross3(u, w, x);
            double P = sqrt(hbli_dot3(x, x)), A = hbli_dot3(u, u) + hbli_dot3(w, w);
            double sn = A + P > 0 ? 3 * P / (A + P) : 0;
            if (sn < bound) bound = sn;
        }
    }
    return bound;
}

/* A hex within this of its wall_face_bound is as good as its wall quad lets it be: no
 * configuration changes it (each Q_s quad carries exactly one hex), so it is no target
 * (gmshbench_crankshaft: 4 quality rounds simplified 485 vertices, energy 471 -> 832,
 * for the same min SICN, set by its wall quads) */
#define WALL_BOUND_MARGIN 0.02

static int32_t poor_per_vertex(const hbl_surface *s, const int8_t *n, const hbl_layer *l,
                               const uint8_t *level, const uint8_t *folded, int64_t *cnt)
{
    double mn = HUGE_VAL;
    for (int32_t v = 0; v < s->nv; v++) cnt[v] = 0;
    double *q = hbli_malloc((size_t)(l->n_hexes > 0 ? l->n_hexes : 1), sizeof(double));
    if (!q) return -1;
    for (int64_t h = 0; h < l->n_hexes; h++) {
        double p[8][3];
        hbli_hex_gather(l->xyz, l->hex_vtx + 8 * h, p);
        q[h] = hbl_hex_sicn((const double(*)[3])p);
        if (q[h] < mn) mn = q[h];
    }
    int32_t nt = 0;
    double thr = fmin(fmax(mn + POOR_MARGIN, POOR_FLOOR), POOR_GOAL);
    for (int64_t h = 0; h < l->n_hexes; h++) {
        int32_t v = l->hex_vtx[8 * h];
        if (!(q[h] <= thr) || level[v] >= 2 || (folded && folded[v]) || star_all_two(s, n, v))
            continue;
        if (q[h] >= wall_face_bound(l, h) - WALL_BOUND_MARGIN) continue;
        nt += cnt[v] == 0;
        cnt[v]++;
    }
    free(q);
    return nt;
}

static hbl_status stuck_list(dctx *c, const dstate *best, const int64_t *cnt, int budget_hit,
                             int tried, hbli_degrade_out *out)
{
    const hbl_surface *s = c->s;
    int64_t k = 0;
    for (int32_t v = 0; v < s->nv; v++) k += cnt[v] > 0;
    out->n_stuck = k;
    if (!k) return HBL_OK;
    out->stuck = hbli_calloc((size_t)k, sizeof *out->stuck);
    if (!out->stuck) return hbli_nomem(c->d, "degradation report");
    k = 0;
    for (int32_t v = 0; v < s->nv; v++) {
        if (!cnt[v]) continue;
        hbl_stuck_vertex *x = &out->stuck[k++];
        x->vertex = v;
        x->input_id = (int64_t)s->v_input[v] + 1;
        memcpy(x->xyz, s->xyz + 3 * (int64_t)v, sizeof x->xyz);
        x->hexes = cnt[v];
        double wmin = HUGE_VAL, hmin = HUGE_VAL;
        for (int64_t q = s->star_off[v]; q < s->star_off[v + 1]; q++) {
            double w = wall_quad_sicn(s, &best->l, q);
            wmin = w < wmin || !isfinite(w) ? (isfinite(w) ? w : -1) : wmin;
        }
        int wall = !(wmin > 0);
        for (int64_t h = best->l.disk_off[v]; h < best->l.disk_off[v + 1]; h++) {
            double p[8][3];
            hbli_hex_gather(best->l.xyz, best->l.hex_vtx + 8 * h, p);
            double q = hbl_hex_sicn((const double(*)[3])p);
            if (q < hmin) hmin = q;
        }
        x->wall_sicn = wmin;
        x->min_sicn = hmin;
        /* a vertex the ladder never reached was not tried (rounds off or out), one it
         * reached but did not finish was stopped by the budget or by nothing changing */
        int crossing = 0;
        for (int64_t j = s->star_off[v]; c->in->crossing_face && j < s->star_off[v + 1]; j++)
            crossing |= c->in->crossing_face[s->star_face[j]] != 0;
        const char *why = wall                         ? "wall-quad"
                          : crossing                   ? "wall-crossing"
                          : c->folded && c->folded[v]  ? "folded-wall"
                          : c->blocked[v]              ? "user-constraint"
                          : c->level[v] >= LEVEL_MAX   ? "no-placeable-configuration"
                          : budget_hit                 ? "budget"
                          : tried && c->level[v] > 0   ? "no-placeable-configuration"
                                                       : "not-tried";
        snprintf(x->reason, sizeof x->reason, "%s", why);
    }
    return HBL_OK;
}

hbl_status hbli_degrade(const hbli_degrade_in *in, int8_t *n, hbl_layer *l,
                        hbl_geometry_result *g, hbli_degrade_out *out, hbl_diag *d)
{
    const hbl_surface *s = in->s;
    memset(out, 0, sizeof *out);
    int32_t nv = s->nv, ne = s->ne;
    dctx c;
    memset(&c, 0, sizeof c);
    c.s = s;
    c.id = in->id;
    c.in = in;
    c.d = d;
    c.ufix = hbli_calloc((size_t)ne + 1, 1);
    c.ugroup = hbli_calloc((size_t)ne + 1, 1);
    c.dlo = hbli_malloc((size_t)ne + 1, 1);
    c.dhi = hbli_malloc((size_t)ne + 1, 1);
    c.level = hbli_calloc((size_t)nv + 1, 1);
    c.blocked = hbli_calloc((size_t)nv + 1, 1);
    c.depth = hbli_malloc((size_t)nv + 1, sizeof(int32_t));
    c.queue = hbli_malloc((size_t)nv + 1, sizeof(int32_t));
    c.edist = hbli_malloc((size_t)ne + 1, sizeof(int32_t));
    c.edges = hbli_malloc((size_t)ne + 1, sizeof(int32_t));
    c.emark = hbli_calloc((size_t)ne + 1, 1);
    int64_t *cnt = hbli_malloc((size_t)nv + 1, sizeof(int64_t));
    int32_t *targets = hbli_malloc((size_t)nv + 1, sizeof(int32_t));
    int8_t *solved = hbli_malloc((size_t)ne + 1, 1);
    uint8_t *force = hbli_calloc((size_t)nv + 1, 1);
    int8_t *qdlo = hbli_malloc((size_t)ne + 1, 1), *qdhi = hbli_malloc((size_t)ne + 1, 1);
    int fold_oom = 0;
    c.folded = hbli_flat_fold_vertices(s, in->id->alpha, &fold_oom);
    dstate best, cur;
    memset(&best, 0, sizeof best);
    memset(&cur, 0, sizeof cur);
    dstate *curp = &best; /* cur aliases best until a round produces a new state */
    hbl_status st = HBL_OK;
    if (!c.ufix || !c.ugroup || !c.dlo || !c.dhi || !c.level || !c.blocked || !c.depth ||
        !c.queue || !c.edist || !c.edges || !c.emark || !cnt || !targets || !solved || !force ||
        !qdlo || !qdhi || fold_oom) {
        st = hbli_nomem(d, "degradation");
        goto done;
    }
    memcpy(solved, n, (size_t)ne);
    for (int32_t v = 0; v < nv; v++) c.depth[v] = -1;
    for (int32_t e = 0; e < ne; e++) {
        c.dlo[e] = in->id->lo[e];
        c.dhi[e] = in->id->hi[e];
    }
    for (int64_t i = 0; i < in->n_fixed; i++)
        if (in->fixed_edge[i] >= 0 && in->fixed_edge[i] < ne)
            c.ufix[in->fixed_edge[i]] = in->fixed_value[i];
    for (int32_t gi = 0; gi < in->n_groups; gi++)
        for (int64_t k = in->group_off[gi]; k < in->group_off[gi + 1]; k++)
            if (in->group_edge[k] >= 0 && in->group_edge[k] < ne) c.ugroup[in->group_edge[k]] = 1;
    int any_force = 0;
    for (int32_t i = 0; i < in->n_force; i++)
        if (in->force[i] >= 0 && in->force[i] < nv) any_force = force[in->force[i]] = 1;

    /* the caller's state is the first one; the best one goes back to the caller */
    if (g->budget_hit) out->budget_hit = 1;
    best.poor = -1;
    best.n = hbli_malloc((size_t)ne + 1, 1);
    if (!best.n) {
        st = hbli_nomem(d, "degradation");
        goto done;
    }
    memcpy(best.n, n, (size_t)ne);
    best.l = *l;
    best.g = *g;
    memset(l, 0, sizeof *l);
    memset(g, 0, sizeof *g);
    int tried = 0;
    int32_t qdone = 0;
    int qstarted = 0, qstale = 0;
    int64_t qwork_end = INT64_MAX;
    for (int round = 1; round <= in->max_rounds + in->quality_rounds; round++) {
        if (qstale >= QUALITY_STALE_ROUNDS) break;
        if (qstarted && in->budget && in->budget->work >= qwork_end) break;
        int64_t inv = inverted_per_vertex(&curp->l, cnt);
        if (inv > 0 && round > in->max_rounds) break;
        int quality = 0, overlaps = 0;
        /* nothing inverted but quads overlapping: the thinning rounds could not separate
         * them, so the configurations under them are made simpler, as for inverted hexes
         * (hexme_n13 with its vertices moved by 5 % of their shortest edge: 15 pairs of
         * inner quads folded near the acute line's tip, 0 after 3 rounds) */
        if (inv == 0 && round <= in->max_rounds && !(round == 1 && any_force)) {
            int64_t nq = overlaps_per_vertex(&curp->l, &curp->g, cnt);
            if (nq < 0) {
                st = hbli_nomem(d, "degradation");
                break;
            }
            overlaps = nq > 0;
        }
        if (!overlaps && inv == 0 && !(round == 1 && any_force)) {
            if (qdone >= in->quality_rounds || curp->g.n_overlaps + curp->g.n_outside > 0) break;
            if (curp->l.n_hexes > QUALITY_MAX_HEXES) break;
            if (!qstarted) {
                if (in->budget)
                    qwork_end = in->budget->work +
                                (int64_t)fmax(QUALITY_WORK_SHARE * (double)in->budget->work,
                                              QUALITY_WORK_MIN);
                /* from the best state so far, polished as it would be output */
                qstarted = 1;
                if (curp != &best) {
                    if (dstate_better(&cur, &best)) {
                        dstate_free(&best);
                        best = cur;
                    } else {
                        dstate_free(&cur);
                    }
                    memset(&cur, 0, sizeof cur);
                    curp = &best;
                }
                st = dstate_polish(in, &best, d);
                if (st != HBL_OK) break;
            }
            int32_t np = poor_per_vertex(s, curp->n, &curp->l, c.level, c.folded, cnt);
            if (np < 0) {
                st = hbli_nomem(d, "degradation");
                break;
            }
            if (np == 0) break;
            quality = 1;
            qdone++;
        }
        if (hbli_budget_over(in->budget)) {
            out->budget_hit = 1;
            break;
        }
        /* targets: the vertices of the inverted hexes or of the overlapping inner quads
         * (and the forced ones at first) */
        int32_t nt = 0;
        for (int32_t v = 0; v < nv; v++) {
            if (!(cnt[v] > 0 || (round == 1 && force[v]))) continue;
            if (c.level[v] >= LEVEL_MAX || (c.folded && c.folded[v])) continue;
            if (c.level[v] < 2 && star_all_two(s, curp->n, v)) c.level[v] = 2;
            c.level[v]++;
            targets[nt++] = v;
        }
        if (nt == 0) break;
        tried = 1;
        if (quality) { /* to undo a round that inverts or overlaps */
            memcpy(qdlo, c.dlo, (size_t)ne);
            memcpy(qdhi, c.dhi, (size_t)ne);
        }
        for (int32_t i = 0; i < nt; i++) apply_level(&c, curp->n, targets[i]);
        int8_t *nn = hbli_malloc((size_t)ne, 1);
        if (!nn) {
            st = hbli_nomem(d, "degradation");
            break;
        }
        memcpy(nn, curp->n, (size_t)ne);
        int32_t maxlev = 0;
        for (int32_t i = 0; i < nt; i++)
            if (c.level[targets[i]] > maxlev) maxlev = c.level[targets[i]];
        int32_t radius = maxlev - 2 > 0 ? maxlev - 2 + 2 : 2;
        int32_t nvars = 0, nunk = 0;
        int rc = 0;
        for (int attempt = 0; attempt < 4 && rc == 0; attempt++) {
            rc = resolve(&c, nn, targets, nt, radius << attempt, attempt == 3, in->budget,
                         &nvars, &nunk);
            if (rc == 0)
                hbli_info(d, 2, "degrade round %d: no solution of the sub-problem of %d edges "
                          "(%d unknowns)%s", round, nvars, nunk,
                          attempt < 2 ? ", grown" : attempt == 2 ? ", whole component" : "");
        }
        if (rc < 0) {
            free(nn);
            st = hbli_nomem(d, "degradation");
            break;
        }
        if (rc == 0) {
            /* nothing realizable honours the restrictions (user constraints): stop here */
            for (int32_t i = 0; i < nt; i++) c.blocked[targets[i]] = 1;
            free(nn);
            hbli_info(d, 1, "degrade round %d: no configuration satisfies the restrictions at "
                      "%d vertices", round, nt);
            break;
        }
        for (int32_t v = 0; v < nv; v++)
            if (!hbli_vertex_realizable(s, nn, v)) {
                free(nn);
                st = hbli_fail(d, HBL_ERR_INTERNAL, "degrade-unrealizable", 0,
                               (int64_t)s->v_input[v] + 1,
                               "degradation left vertex %lld with a sequence without a disk "
                               "triangulation", (long long)s->v_input[v] + 1);
                goto done;
            }
        int32_t changed = 0;
        for (int32_t v = 0; v < nv; v++) changed += star_changed(s, nn, curp->n, v);
        if (changed == 0) {
            /* already that simple there (e.g. an extrusion ring): the next level is tried */
            free(nn);
            hbli_info(d, 2, "degrade round %d: %d vertices at level %d change nothing", round,
                      nt, maxlev);
            continue;
        }
        /* rebuild, validate, place and untangle from the thicknesses reached */
        dstate nx;
        memset(&nx, 0, sizeof nx);
        nx.poor = -1;
        nx.n = nn;
        hbl_diag qd = {0};
        qd.log = quiet_log;
        qd.log_user = d;
        st = hbl_layer_build(s, nn, in->id, in->lopt, &nx.l, &qd);
        if (st == HBL_OK) st = hbl_layer_validate(s, nn, &nx.l, &qd);
        if (st != HBL_OK) {
            hbli_pass_error(d, &qd);
            dstate_free(&nx);
            goto done;
        }
        /* the vertices whose configuration is unchanged keep their untangled nodes */
        uint8_t *keep = keep_nodes(s, &curp->l, &nx.l);
        if (!keep) {
            dstate_free(&nx);
            st = hbli_nomem(d, "degradation");
            goto done;
        }
        hbl_geometry_options go = *in->gopt;
        go.keep_nodes = keep;
        /* from a state without contacts only what moves needs the contact checks */
        go.keep_clean = !in->gopt->no_overlaps && curp->g.n_overlaps + curp->g.n_outside == 0;
        go.trial = quality;
        go.thickness_scale = curp->g.scale;
        go.no_overlap_thinning = 1; /* the first run thinned for them already */
        /* (an ended budget still gives the pass its minimum: the stage's own first
         * placement and check always run) */
        if (in->budget && !hbli_geometry_give(&go, in->budget)) {
            go.time_geometry = hbli_budget_time_left(in->budget) == HUGE_VAL ? -1 : 1e-6;
            go.max_work = in->budget->work_end > 0 ? 1 : -1;
        }
        st = hbl_layer_geometry(s, &nx.l, &go, &nx.g, &qd);
        if (in->budget) hbli_geometry_charge(in->budget, &nx.g);
        free(keep);
        if (st != HBL_OK) {
            hbli_pass_error(d, &qd);
            dstate_free(&nx);
            goto done;
        }
        out->rounds = round;
        if (nx.g.budget_hit) out->budget_hit = 1;
        if (qstarted) {
            st = dstate_polish(in, &nx, d);
            if (st != HBL_OK) {
                dstate_free(&nx);
                goto done;
            }
        }
        hbli_info(d, 1,
                  "degrade round %d: %s at %d vertices simplified (up to level "
                  "%d), %d edges re-solved (%d unknowns), %d vertices changed: %lld inverted, "
                  "%lld overlaps, SICN min %.3f",
                  round, quality ? "the worst hexes" : overlaps ? "overlapping inner quads" : "inverted hexes", nt, maxlev, nvars, nunk, changed,
                  (long long)nx.g.quality.n_inverted, (long long)nx.g.n_overlaps,
                  nx.g.quality.min_sicn);
        /* a forced simplification replaces the state it was forced on (which counts as
         * failed there); otherwise the new state goes on and the best one is kept apart */
        if (any_force && curp == &best && round == 1) {
            dstate_free(&best);
            best = nx;
            continue;
        }
        if (qstarted && hbli_geometry_defects(&nx.g) > 0) {
            /* a quality round that inverts or overlaps is dropped with the restrictions
             * that made it, not chased by the ladder: mambo_S27's first round inverted 7
             * hexes, the ladder's next 8, and the two cost 10 s for nothing */
            dstate_free(&nx);
            memcpy(c.dlo, qdlo, (size_t)ne);
            memcpy(c.dhi, qdhi, (size_t)ne);
            qstale++;
            continue;
        }
        if (qstarted) { /* (defect-free here) */
            const dstate *top = curp != &best && dstate_keeps(curp, &best, 1) ? curp : &best;
            qstale = dstate_keeps(&nx, top, 1) ? 0 : qstale + 1;
        }
        if (curp != &best) {
            if (dstate_keeps(curp, &best, qstarted)) {
                dstate_free(&best);
                best = cur;
            } else {
                dstate_free(&cur);
            }
        }
        cur = nx;
        curp = &cur;
    }
    if (curp != &best) {
        if (st == HBL_OK && dstate_keeps(&cur, &best, qstarted)) {
            dstate_free(&best);
            best = cur;
        } else {
            dstate_free(&cur);
        }
        memset(&cur, 0, sizeof cur);
    }
    if (st == HBL_OK) {
        out->polished = best.polished;
        out->polish = best.pr;
        inverted_per_vertex(&best.l, cnt);
        st = stuck_list(&c, &best, cnt, out->budget_hit, tried, out);
        for (int32_t v = 0; v < nv; v++) out->simplified += star_changed(s, best.n, solved, v);
    }
done:
    /* back to the caller: the best state (the caller's own if nothing was better) */
    if (best.n) {
        memcpy(n, best.n, (size_t)ne);
        free(best.n);
        best.n = NULL;
        *l = best.l;
        *g = best.g;
    }
    if (curp == &cur) dstate_free(&cur);
    free(c.ufix);
    free(c.ugroup);
    free(c.dlo);
    free(c.dhi);
    free(c.level);
    free(c.blocked);
    free(c.folded);
    free(c.depth);
    free(c.queue);
    free(c.edist);
    free(c.edges);
    free(c.emark);
    free(cnt);
    free(targets);
    free(solved);
    free(force);
    free(qdlo);
    free(qdhi);
    return st;
}
