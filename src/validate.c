/*
 * validate.c -- independent checker of a hex boundary layer (paper 3.1, Algorithm 1, 4.1).
 *
 * Everything is recomputed from the hex list and the surface; of the builder's output only
 * the hexes, the Q_s / Q_I lists it claims, and the disk triangulations it says it used
 * (for the counts of checks 4 and 7) are read. Checks, in order, each failing with kind
 * "layer-<name>" and the first offending element:
 *   1 hex       every hex has 8 distinct nodes in range (so 6 proper quad faces);
 *   2 face      every face lies in one or two hexes, two hexes see a shared face with
 *               opposite orientations, the single faces are exactly Q_s (the midpoint
 *               subdivision of the surface, face for face, oriented like it) plus Q_I, and
 *               the layer's wall / inner lists are exactly those sets;
 *   3 valence   n_e hexes around every layer edge (v, mid(e)), at both ends of e;
 *   4 vertex    every hex has exactly one corner on a surface vertex, and v has as many
 *               hexes as D_v has triangles;
 *   5 manifold  the hexes around every layer edge form one cycle (inner edge) or one fan
 *               (boundary edge, two boundary faces);
 *   6 inner     Q_I is a closed, consistently oriented 2-manifold (every edge in two Q_I
 *               faces used in opposite directions, every node's faces one cycle), with the
 *               Euler characteristic of Q on every component;
 *   7 count     hex count, node count and the Euler characteristic of the layer match the
 *               formulas below.
 *
 * Check 7, the counts. Let D_v have T_v triangles, m_v boundary vertices, I_v interior
 * ones; a triangulated disk has T_v = m_v + 2 I_v - 2 and (3 T_v - m_v)/2 interior edges.
 * Hexes: H = sum_v T_v. Nodes: the nv + ne + nf nodes of Q_s; at v, Algorithm 1 makes
 * I_v + (3 T_v - m_v)/2 + T_v = 3 T_v - m_v + 1 further ones (P of interior vertices, Q
 * of interior edges, R of triangles). Gluing across edge e identifies 2 n_e - 1 pairs of
 * them (n_e nodes R and n_e - 1 nodes Q). In the graph G whose vertices are those local
 * nodes and whose edges are the identified pairs, the merged nodes are the connected
 * components, so their number is |V(G)| - |E(G)| + c with c the cycle rank of G. Hence
 *     N = nv + ne + nf + sum_v (3 T_v - m_v + 1) - sum_e (2 n_e - 1) + c
 *       = 2 nv + nf + 3 H - 2 S + c,      S = sum_e n_e   (sum_v m_v = 2 ne).
 * c is computed here from the triangulations alone (walking every D_v around its boundary
 * vertices). For the extrusion (fans, n_e = 2) G is one cycle per face, c = nf, and
 * N = 2 (nv + ne + nf): two copies of Q_s's nodes, as expected.
 * Euler: the layer is a compact 3-manifold with boundary Q_s + Q_I, so
 *     N - E + F - H = (chi(Q) + chi(Q_I)) / 2,
 * with E and F the distinct edges and faces of the hexes.
 */
#include "hbl_internal.h"

#define NONE UINT32_MAX

/* Hex faces, outward, and edges in Gmsh/VTK order. */
static const int8_t hex_face[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4},
                                      {1, 2, 6, 5}, {2, 3, 7, 6}, {3, 0, 4, 7}};
static const int8_t hex_edge[12][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 0}, {4, 5}, {5, 6},
                                       {6, 7}, {7, 4}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};

enum { KIND_INNER_FACE = 0, KIND_QS = 1, KIND_QI = 2 };

/* The 3 faces and the 3 edges at each corner (filled from the tables above). */
typedef struct corner_tables {
    uint8_t face[8][3];
    uint8_t edge[8][3];
} corner_tables;

typedef struct vstate {
    const hbl_surface *s;
    const int8_t *n_e;
    const hbl_layer *l;
    hbl_diag *d;
    int64_t N, H, NS;
    uint8_t edge_faces[12][2]; /* the two local faces containing each local edge */
    corner_tables ct;
    int64_t *inc_off;         /* [N+1] node -> hex corners */
    uint32_t *inc;            /* 8h + corner */
    uint32_t *nbr;            /* [6H] the other instance of each face, NONE on the boundary */
    uint8_t *fkind;           /* [6H] KIND_* for boundary instances */
    int32_t *hex_comp;        /* [H] surface component of each hex */
    int64_t n_faces, n_edges; /* distinct */
    int64_t qi_v, qi_e, qi_f; /* Q_I totals */
    int64_t *comp_chi_qi;     /* [n_comp] V - E + F of Q_I */
    int64_t *comp_qi_faces;   /* [n_comp] */
} vstate;

static int64_t in_id(const hbl_surface *s, int32_t v) { return (int64_t)s->v_input[v] + 1; }

/* ---- 1. hexes ---------------------------------------------------------------------------- */

static hbl_status check_hexes(vstate *st)
{
    const int32_t *hv = st->l->hex_vtx;
    for (int64_t h = 0; h < st->H; h++)
        for (int i = 0; i < 8; i++) {
            int32_t x = hv[8 * h + i];
            if (x < 0 || x >= st->N)
                return hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-hex", 0, h + 1,
                                 "hex %lld: node %d (corner %d) out of range 0..%lld",
                                 (long long)h + 1, x, i, (long long)st->N - 1);
            for (int j = 0; j < i; j++)
                if (hv[8 * h + j] == x)
                    return hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-hex", 0, h + 1,
                                     "hex %lld: node %d is both corner %d and corner %d",
                                     (long long)h + 1, x, j, i);
        }
    return HBL_OK;
}

static hbl_status build_incidence(vstate *st)
{
    st->inc_off = hbli_calloc((size_t)st->N + 1, sizeof(int64_t));
    st->inc = hbli_malloc((size_t)st->H * 8, sizeof(uint32_t));
    if (!st->inc_off || !st->inc) return hbli_nomem(st->d, "validator incidence");
    const int32_t *hv = st->l->hex_vtx;
    for (int64_t i = 0; i < 8 * st->H; i++) st->inc_off[hv[i] + 1]++;
    for (int64_t x = 0; x < st->N; x++) st->inc_off[x + 1] += st->inc_off[x];
    int64_t *fill = hbli_malloc((size_t)st->N, sizeof(int64_t));
    if (!fill) return hbli_nomem(st->d, "validator incidence");
    memcpy(fill, st->inc_off, (size_t)st->N * sizeof(int64_t));
    for (int64_t i = 0; i < 8 * st->H; i++) st->inc[fill[hv[i]]++] = (uint32_t)i;
    free(fill);
    return HBL_OK;
}

/* ---- 2. faces ---------------------------------------------------------------------------- */

static void face_nodes(const vstate *st, uint32_t inst, int32_t q[4])
{
    const int32_t *hv = st->l->hex_vtx + 8 * (int64_t)(inst / 6);
    for (int c = 0; c < 4; c++) q[c] = hv[hex_face[inst % 6][c]];
}

/* +1: b is a as the same cycle, -1: the reversed cycle, 0: neither. */
static int cycle_relation(const int32_t a[4], const int32_t b[4])
{
    int i = 0;
    while (i < 4 && b[i] != a[0]) i++;
    if (i == 4) return 0;
    int same = 1, rev = 1;
    for (int k = 0; k < 4; k++) {
        same &= b[(i + k) % 4] == a[k];
        rev &= b[(i + 4 - k) % 4] == a[k];
    }
    return same ? 1 : rev ? -1 : 0;
}

typedef struct fcand {
    int32_t key[3];
    uint32_t inst;
} fcand;

static int fcand_less(const fcand *a, const fcand *b)
{
    for (int i = 0; i < 3; i++)
        if (a->key[i] != b->key[i]) return a->key[i] < b->key[i];
    return a->inst < b->inst;
}

/* Faces whose smallest node is x, with their other three nodes sorted. */
static int64_t faces_at_min_node(const vstate *st, int32_t x, fcand **buf, int64_t *cap)
{
    int64_t n = 0;
    for (int64_t i = st->inc_off[x]; i < st->inc_off[x + 1]; i++) {
        uint32_t hc = st->inc[i], h = hc / 8, c = hc % 8;
        const int32_t *hv = st->l->hex_vtx + 8 * (int64_t)h;
        for (int j = 0; j < 3; j++) {
            uint32_t lf = st->ct.face[c][j];
            const int8_t *fl = hex_face[lf];
            /* only the face's smallest node collects it */
            if (hv[fl[0]] < x || hv[fl[1]] < x || hv[fl[2]] < x || hv[fl[3]] < x) continue;
            int32_t q[4] = {hv[fl[0]], hv[fl[1]], hv[fl[2]], hv[fl[3]]};
            hbli_sort4(q);
            if (hbli_grow((void **)buf, cap, n + 1, sizeof(fcand))) return -1;
            fcand *f = *buf + n++;
            f->key[0] = q[1];
            f->key[1] = q[2];
            f->key[2] = q[3];
            f->inst = 6 * h + lf;
        }
    }
    /* insertion sort: a node has a handful of faces */
    for (int64_t i = 1; i < n; i++)
        for (int64_t j = i; j > 0 && fcand_less(*buf + j, *buf + j - 1); j--) {
            fcand t = (*buf)[j];
            (*buf)[j] = (*buf)[j - 1];
            (*buf)[j - 1] = t;
        }
    return n;
}

static int same_key(const fcand *a, const fcand *b)
{
    return a->key[0] == b->key[0] && a->key[1] == b->key[1] && a->key[2] == b->key[2];
}

static hbl_status match_faces(vstate *st)
{
    st->nbr = hbli_malloc((size_t)st->H * 6, sizeof(uint32_t));
    st->fkind = hbli_calloc((size_t)st->H * 6, 1);
    if (!st->nbr || !st->fkind) return hbli_nomem(st->d, "validator faces");
    fcand *buf = NULL;
    int64_t cap = 0;
    hbl_status rc = HBL_OK;
    for (int32_t x = 0; x < st->N && rc == HBL_OK; x++) {
        int64_t n = faces_at_min_node(st, x, &buf, &cap);
        if (n < 0) {
            rc = hbli_nomem(st->d, "validator faces");
            break;
        }
        for (int64_t i = 0; i < n && rc == HBL_OK;) {
            int64_t j = i + 1;
            while (j < n && same_key(buf + i, buf + j)) j++;
            uint32_t a = buf[i].inst;
            if (j - i == 1) {
                st->nbr[a] = NONE;
            } else if (j - i == 2) {
                uint32_t c = buf[i + 1].inst;
                int32_t qa[4], qc[4];
                face_nodes(st, a, qa);
                face_nodes(st, c, qc);
                if (cycle_relation(qa, qc) != -1)
                    rc = hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-face", 0, a / 6 + 1,
                                   "face (%d %d %d %d) of hex %u and face (%d %d %d %d) of hex "
                                   "%u: same nodes, not opposite orientations", qa[0], qa[1],
                                   qa[2], qa[3], a / 6 + 1, qc[0], qc[1], qc[2], qc[3], c / 6 + 1);
                st->nbr[a] = c;
                st->nbr[c] = a;
            } else {
                rc = hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-face", 0, a / 6 + 1,
                               "face with nodes %d %d %d %d lies in %lld hexes (hex %u, %u, "
                               "...)", x, buf[i].key[0], buf[i].key[1], buf[i].key[2],
                               (long long)(j - i), a / 6 + 1, buf[i + 1].inst / 6 + 1);
            }
            st->n_faces++;
            i = j;
        }
    }
    free(buf);
    return rc;
}

/* Face instance with exactly these nodes (any order), NONE if no hex has it: among the
 * 3 faces at each corner that holds the smallest of them. */
static uint32_t find_face(const vstate *st, const int32_t q[4])
{
    int32_t x = q[0];
    for (int c = 1; c < 4; c++) x = q[c] < x ? q[c] : x;
    if (x < 0 || x >= st->N) return NONE;
    for (int64_t i = st->inc_off[x]; i < st->inc_off[x + 1]; i++) {
        uint32_t h = st->inc[i] / 8, c = st->inc[i] % 8;
        const int32_t *hv = st->l->hex_vtx + 8 * (int64_t)h;
        for (int j = 0; j < 3; j++) {
            uint32_t lf = st->ct.face[c][j];
            int all = 1;
            for (int k = 0; k < 4 && all; k++) {
                int32_t y = hv[hex_face[lf][k]];
                all = y == q[0] || y == q[1] || y == q[2] || y == q[3];
            }
            if (all) return 6 * h + lf;
        }
    }
    return NONE;
}

/*
 * Q_s recomputed from the surface: corner i (p, v, q) of face f gives the quad
 * (v, mid(v q), ctr(f), mid(p v)), oriented like f. A quad with one node v < nv and one
 * node ctr(f) names its corner directly (node numbering of hbl_layer), so matching costs
 * a scan of f's corners; corner_seen[] catches a corner met twice or never.
 */
static int32_t quad_corner(const vstate *st, const int32_t q[4], int32_t want[4])
{
    const hbl_surface *s = st->s;
    int32_t v = -1, f = -1;
    for (int c = 0; c < 4; c++) {
        if (q[c] >= 0 && q[c] < s->nv) v = v < 0 ? q[c] : -2;
        if (q[c] >= s->nv + s->ne && q[c] < st->NS) f = f < 0 ? q[c] - s->nv - s->ne : -2;
    }
    if (v < 0 || f < 0) return -1;
    int64_t o = s->f_off[f], k = s->f_off[f + 1] - o;
    for (int64_t i = 0; i < k; i++)
        if (s->f_vtx[o + i] == v) {
            want[0] = v;
            want[1] = s->nv + s->f_edge[o + i];
            want[2] = (int32_t)(s->nv + s->ne + f);
            want[3] = s->nv + s->f_edge[o + (i + k - 1) % k];
            return cycle_relation(want, q) == 1 ? (int32_t)(o + i) : -1;
        }
    return -1;
}

static hbl_status check_wall(vstate *st)
{
    const hbl_surface *s = st->s;
    int64_t nc = s->f_off[s->nf];
    uint8_t *seen = hbli_calloc((size_t)nc, 1);
    if (!seen) return hbli_nomem(st->d, "validator Q_s");
    hbl_status rc = HBL_OK;
    /* every boundary face at a surface vertex is a corner quad, each corner once */
    for (int64_t i = 0; i < 6 * st->H && rc == HBL_OK; i++) {
        if (st->nbr[i] != NONE) continue;
        int32_t q[4], want[4];
        face_nodes(st, (uint32_t)i, q);
        if (q[0] >= s->nv && q[1] >= s->nv && q[2] >= s->nv && q[3] >= s->nv) continue;
        int32_t c = quad_corner(st, q, want);
        if (c < 0 || seen[c])
            rc = hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-face", 0, i / 6 + 1,
                           "boundary face (%d %d %d %d) of hex %lld touches the surface but is "
                           "%s", q[0], q[1], q[2], q[3], (long long)(i / 6 + 1),
                           c < 0 ? "not a corner quad of Q_s as oriented" : "a second copy of one");
        else {
            seen[c] = 1;
            st->fkind[i] = KIND_QS;
        }
    }
    for (int32_t f = 0; f < s->nf && rc == HBL_OK; f++)
        for (int64_t c = s->f_off[f]; c < s->f_off[f + 1] && rc == HBL_OK; c++)
            if (!seen[c]) {
                int32_t v = s->f_vtx[c];
                rc = hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-face", 0, in_id(s, v),
                               "the corner quad of input face %d at vertex %lld is not a "
                               "boundary face of the layer", s->f_input[f] + 1,
                               (long long)in_id(s, v));
            }
    /* the layer's wall list: the same corners, each once, oriented like the surface */
    const hbl_layer *l = st->l;
    if (rc == HBL_OK && l->n_wall != nc)
        rc = hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-face", 0, 0,
                       "the layer lists %lld wall quads, Q_s has %lld", (long long)l->n_wall,
                       (long long)nc);
    if (rc == HBL_OK) memset(seen, 0, (size_t)nc);
    for (int64_t w = 0; w < l->n_wall && rc == HBL_OK; w++) {
        int32_t want[4];
        int32_t c = quad_corner(st, l->wall_vtx + 4 * w, want);
        if (c < 0 || seen[c])
            rc = hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-face", 0, w + 1,
                           "wall quad %lld (%d %d %d %d) is %s", (long long)w + 1,
                           l->wall_vtx[4 * w], l->wall_vtx[4 * w + 1], l->wall_vtx[4 * w + 2],
                           l->wall_vtx[4 * w + 3],
                           c < 0 ? "not a quad of Q_s as oriented" : "listed twice");
        else
            seen[c] = 1;
    }
    free(seen);
    return rc;
}

/* Every boundary face not in Q_s is Q_I; the layer's inner list must be that set. */
static hbl_status check_inner_list(vstate *st)
{
    const hbl_layer *l = st->l;
    int64_t n_qi = 0;
    for (int64_t i = 0; i < 6 * st->H; i++)
        if (st->nbr[i] == NONE && st->fkind[i] != KIND_QS) n_qi++;
    if (n_qi != l->n_inner)
        return hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-face", 0, 0,
                         "the layer lists %lld inner quads, its boundary outside Q_s has %lld",
                         (long long)l->n_inner, (long long)n_qi);
    for (int64_t w = 0; w < l->n_inner; w++) {
        const int32_t *q = l->inner_vtx + 4 * w;
        uint32_t inst = find_face(st, q);
        int32_t hq[4];
        if (inst != NONE) face_nodes(st, inst, hq);
        if (inst == NONE || st->nbr[inst] != NONE || st->fkind[inst] != KIND_INNER_FACE ||
            cycle_relation(q, hq) != 1)
            return hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-face", 0, w + 1,
                             "inner quad %lld (%d %d %d %d) is %s", (long long)w + 1, q[0],
                             q[1], q[2], q[3],
                             inst == NONE ? "in no hex"
                             : st->nbr[inst] != NONE ? "shared by two hexes"
                             : st->fkind[inst] == KIND_QS ? "a quad of Q_s"
                             : st->fkind[inst] == KIND_QI ? "listed twice"
                                                          : "oriented into the layer");
        st->fkind[inst] = KIND_QI;
    }
    return HBL_OK;
}

/* ---- 3 and 4. valences at the surface ------------------------------------------------------ */

/* Star slot of edge e at vertex v, -1 if e does not touch v. */
static int64_t slot_of(const hbl_surface *s, int32_t v, int32_t e)
{
    for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++)
        if (s->star_edge[k] == e) return k;
    return -1;
}

static hbl_status check_surface_valences(vstate *st)
{
    const hbl_surface *s = st->s;
    const int32_t *hv = st->l->hex_vtx;
    int32_t *slot_cnt = hbli_calloc((size_t)s->star_off[s->nv], sizeof(int32_t));
    int64_t *v_cnt = hbli_calloc((size_t)s->nv, sizeof(int64_t));
    st->hex_comp = hbli_malloc((size_t)st->H, sizeof(int32_t));
    hbl_status rc = HBL_OK;
    if (!slot_cnt || !v_cnt || !st->hex_comp) {
        rc = hbli_nomem(st->d, "validator counts");
        goto done;
    }
    for (int64_t h = 0; h < st->H && rc == HBL_OK; h++) {
        const int32_t *x = hv + 8 * h;
        int on = 0;
        int32_t v = -1;
        for (int i = 0; i < 8; i++)
            if (x[i] < s->nv) {
                on++;
                v = x[i];
            }
        if (on != 1) {
            rc = hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-vertex", 0, h + 1,
                           "hex %lld has %d corners on surface vertices (one expected)",
                           (long long)h + 1, on);
            break;
        }
        v_cnt[v]++;
        st->hex_comp[h] = s->v_comp[v];
        for (int k = 0; k < 12; k++) {
            int32_t a = x[hex_edge[k][0]], b = x[hex_edge[k][1]];
            if (a != v && b != v) continue;
            int32_t o = a == v ? b : a;
            if (o < s->nv || o >= s->nv + s->ne) continue;
            int64_t slot = slot_of(s, v, o - s->nv);
            if (slot < 0) {
                rc = hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-valence", 0, h + 1,
                               "hex %lld joins vertex %lld to the midpoint of edge %d, which "
                               "does not touch it", (long long)h + 1, (long long)in_id(s, v),
                               o - s->nv + 1);
                break;
            }
            slot_cnt[slot]++;
        }
    }
    for (int32_t v = 0; v < s->nv && rc == HBL_OK; v++)
        for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++) {
            int32_t e = s->star_edge[k];
            if (slot_cnt[k] != st->n_e[e]) {
                int32_t w = s->e_vtx[2 * e] == v ? s->e_vtx[2 * e + 1] : s->e_vtx[2 * e];
                rc = hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-valence", 0, in_id(s, v),
                               "layer edge from vertex %lld to the midpoint of its edge to "
                               "vertex %lld has %d hexes around it, n_e = %d",
                               (long long)in_id(s, v), (long long)in_id(s, w), slot_cnt[k],
                               st->n_e[e]);
                break;
            }
        }
    for (int32_t v = 0; v < s->nv && rc == HBL_OK; v++) {
        int64_t t = st->l->disk_off[v + 1] - st->l->disk_off[v];
        if (v_cnt[v] != t)
            rc = hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-vertex", 0, in_id(s, v),
                           "vertex %lld has %lld hexes, its disk triangulation %lld triangles",
                           (long long)in_id(s, v), (long long)v_cnt[v], (long long)t);
    }
done:
    free(slot_cnt);
    free(v_cnt);
    return rc;
}

/* ---- 5 and 6. edges: cycles and fans; Q_I as a closed surface --------------------------- */

typedef struct ecand {
    int32_t other;
    uint32_t hex;
    int8_t le;
} ecand;

static int ecand_less(const ecand *a, const ecand *b)
{
    return a->other != b->other ? a->other < b->other : a->hex < b->hex;
}

static int local_edge(const int32_t *x, int32_t a, int32_t b)
{
    for (int k = 0; k < 12; k++) {
        int32_t p = x[hex_edge[k][0]], q = x[hex_edge[k][1]];
        if ((p == a && q == b) || (p == b && q == a)) return k;
    }
    return -1;
}

/* Direction in which face instance f runs along a - b: +1 a->b, -1 b->a. */
static int face_direction(const vstate *st, uint32_t f, int32_t a, int32_t b)
{
    int32_t q[4];
    face_nodes(st, f, q);
    for (int i = 0; i < 4; i++) {
        if (q[i] == a && q[(i + 1) % 4] == b) return 1;
        if (q[i] == b && q[(i + 1) % 4] == a) return -1;
    }
    return 0;
}

/* Walk around edge (a, b) through the hexes: from hex h0 leaving through local face
 * `out`; returns the number of hexes seen (stops at the boundary or back at h0). */
static int64_t walk_edge(const vstate *st, uint32_t h0, int le0, int out, int32_t a, int32_t b,
                         int64_t limit)
{
    uint32_t h = h0;
    int le = le0;
    int64_t seen = 1;
    for (;;) {
        uint32_t nb = st->nbr[6 * h + st->edge_faces[le][out]];
        if (nb == NONE) return seen;
        h = nb / 6;
        if (h == h0) return seen;
        if (++seen > limit) return seen;
        le = local_edge(st->l->hex_vtx + 8 * (int64_t)h, a, b);
        if (le < 0) return -1;
        int in = st->edge_faces[le][0] == nb % 6 ? 0 : 1;
        out = 1 - in;
    }
}

static hbl_status check_edge(vstate *st, int32_t a, int32_t b, const ecand *g, int64_t k)
{
    int nbound = 0;
    uint32_t bface[2] = {NONE, NONE};
    int64_t start = 0;
    int start_out = 0;
    for (int64_t i = 0; i < k; i++)
        for (int j = 0; j < 2; j++) {
            uint32_t f = 6 * g[i].hex + st->edge_faces[g[i].le][j];
            if (st->nbr[f] != NONE) continue;
            if (nbound < 2) bface[nbound] = f;
            nbound++;
            start = i;
            start_out = 1 - j;
        }
    if (nbound != 0 && nbound != 2)
        return hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-manifold", 0, g[0].hex + 1,
                         "layer edge (%d, %d): %d boundary faces meet at it (0 or 2 expected)",
                         a, b, nbound);
    int64_t seen = walk_edge(st, g[start].hex, g[start].le, start_out, a, b, k);
    if (seen != k)
        return hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-manifold", 0, g[start].hex + 1,
                         "layer edge (%d, %d): %lld hexes around it, but walking from hex %u "
                         "reaches %lld: not one %s", a, b, (long long)k, g[start].hex + 1,
                         (long long)seen, nbound ? "fan" : "cycle");
    st->n_edges++;
    if (nbound == 0) return HBL_OK;
    int k0 = st->fkind[bface[0]], k1 = st->fkind[bface[1]];
    if (k0 == KIND_QS && k1 == KIND_QS) return HBL_OK;
    if (k0 != k1)
        return hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-inner", 0, g[start].hex + 1,
                         "layer edge (%d, %d) is on both Q_s and Q_I: Q_I is not closed", a, b);
    if (face_direction(st, bface[0], a, b) + face_direction(st, bface[1], a, b) != 0)
        return hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-inner", 0, bface[0] / 6 + 1,
                         "Q_I quads of hexes %u and %u run the same way along edge (%d, %d): "
                         "not consistently oriented", bface[0] / 6 + 1, bface[1] / 6 + 1, a, b);
    st->qi_e++;
    st->comp_chi_qi[st->hex_comp[bface[0] / 6]]--;
    return HBL_OK;
}

static hbl_status check_edges(vstate *st)
{
    ecand *buf = NULL;
    int64_t cap = 0;
    hbl_status rc = HBL_OK;
    const int32_t *hv = st->l->hex_vtx;
    for (int32_t a = 0; a < st->N && rc == HBL_OK; a++) {
        int64_t n = 0;
        for (int64_t i = st->inc_off[a]; i < st->inc_off[a + 1]; i++) {
            uint32_t h = st->inc[i] / 8, c = st->inc[i] % 8;
            for (int j = 0; j < 3; j++) {
                int k = st->ct.edge[c][j];
                int32_t p = hv[8 * (int64_t)h + hex_edge[k][0]], q = hv[8 * (int64_t)h + hex_edge[k][1]];
                int32_t o = p == a ? q : p;
                if (o <= a) continue;
                if (hbli_grow((void **)&buf, &cap, n + 1, sizeof(ecand))) {
                    free(buf);
                    return hbli_nomem(st->d, "validator edges");
                }
                buf[n].other = o;
                buf[n].hex = h;
                buf[n].le = (int8_t)k;
                n++;
            }
        }
        for (int64_t i = 1; i < n; i++)
            for (int64_t j = i; j > 0 && ecand_less(buf + j, buf + j - 1); j--) {
                ecand t = buf[j];
                buf[j] = buf[j - 1];
                buf[j - 1] = t;
            }
        for (int64_t i = 0; i < n && rc == HBL_OK;) {
            int64_t j = i + 1;
            while (j < n && buf[j].other == buf[i].other) j++;
            rc = check_edge(st, a, buf[i].other, buf + i, j - i);
            i = j;
        }
    }
    free(buf);
    return rc;
}

/* Every node of Q_I: its Q_I quads form a single cycle (a disk around it). Counts Q_I
 * nodes and faces per component. */
static hbl_status check_inner_nodes(vstate *st)
{
    int32_t (*pn)[3] = NULL; /* prev, next, used */
    int64_t cap = 0;
    hbl_status rc = HBL_OK;
    for (int64_t i = 0; i < 6 * st->H; i++)
        if (st->fkind[i] == KIND_QI && st->nbr[i] == NONE) {
            st->qi_f++;
            st->comp_qi_faces[st->hex_comp[i / 6]]++;
            st->comp_chi_qi[st->hex_comp[i / 6]]++;
        }
    for (int32_t x = 0; x < st->N && rc == HBL_OK; x++) {
        int64_t n = 0;
        int32_t comp = -1;
        for (int64_t i = st->inc_off[x]; i < st->inc_off[x + 1]; i++) {
            uint32_t h = st->inc[i] / 8, c = st->inc[i] % 8;
            for (int jf = 0; jf < 3; jf++) {
                uint32_t lf = st->ct.face[c][jf];
                uint32_t f = 6 * h + lf;
                if (st->nbr[f] != NONE || st->fkind[f] != KIND_QI) continue;
                for (int k = 0; k < 4; k++)
                    if (hex_face[lf][k] == (int8_t)c) {
                        if (hbli_grow((void **)&pn, &cap, n + 1, sizeof *pn)) {
                            free(pn);
                            return hbli_nomem(st->d, "validator inner nodes");
                        }
                        const int32_t *hx = st->l->hex_vtx + 8 * (int64_t)h;
                        pn[n][0] = hx[hex_face[lf][(k + 3) % 4]];
                        pn[n][1] = hx[hex_face[lf][(k + 1) % 4]];
                        pn[n][2] = 0;
                        n++;
                        comp = st->hex_comp[h];
                    }
            }
        }
        if (n == 0) continue;
        st->qi_v++;
        st->comp_chi_qi[comp]++;
        /* follow next -> the quad whose prev it is, n steps back to the start */
        int64_t cur = 0, steps = 0;
        do {
            pn[cur][2] = 1;
            int64_t nx = -1;
            for (int64_t j = 0; j < n; j++)
                if (pn[j][0] == pn[cur][1]) {
                    if (nx >= 0) nx = -2;
                    else if (nx == -1) nx = j;
                }
            if (nx < 0) {
                rc = hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-inner", 0, x + 1,
                               "Q_I around node %d: %s after node %d", x,
                               nx == -1 ? "no next quad (open)" : "two next quads (pinched)",
                               pn[cur][1]);
                break;
            }
            cur = nx;
            steps++;
        } while (cur != 0 && steps <= n);
        if (rc == HBL_OK && steps != n)
            rc = hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-inner", 0, x + 1,
                           "Q_I around node %d: its %lld quads form more than one cycle "
                           "(non-manifold node)", x, (long long)n);
    }
    free(pn);
    return rc;
}

static hbl_status check_inner_euler(vstate *st)
{
    const hbl_surface *s = st->s;
    int64_t *chi = hbli_calloc((size_t)s->n_comp, sizeof(int64_t));
    if (!chi) return hbli_nomem(st->d, "validator euler");
    for (int32_t v = 0; v < s->nv; v++) chi[s->v_comp[v]]++;
    for (int32_t e = 0; e < s->ne; e++) chi[s->v_comp[s->e_vtx[2 * e]]]--;
    for (int32_t f = 0; f < s->nf; f++) chi[s->f_comp[f]]++;
    hbl_status rc = HBL_OK;
    for (int32_t c = 0; c < s->n_comp && rc == HBL_OK; c++) {
        if (st->comp_qi_faces[c] == 0) {
            /* a single layer of hexes can fill a small solid (e.g. n_e = 1 on every ridge of
             * a cube with one quad per side): then there is no Q_I to check */
            hbli_warn(st->d, "surface component %d: the layer fills it (no inner boundary)", c + 1);
            continue;
        }
        if (st->comp_chi_qi[c] != chi[c])
            rc = hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-inner", 0, c + 1,
                           "surface component %d: Q_I has Euler characteristic %lld, Q has %lld",
                           c + 1, (long long)st->comp_chi_qi[c], (long long)chi[c]);
    }
    free(chi);
    return rc;
}

/* ---- 7. counts ------------------------------------------------------------------------------ */

static int32_t uf_find(int32_t *p, int32_t x)
{
    while (p[x] != x) {
        p[x] = p[p[x]];
        x = p[x];
    }
    return x;
}

/* Items of D_v (triangles, then edges in first-appearance order) get global ids from
 * item_off[v]. The triangle fan around boundary vertex j of D_v that starts at the
 * triangle on the boundary edge dual to surface face f0: its triangles and the interior
 * edges between them, as item ids t1, e1, t2, ..., tn into out. Returns n, or -1. */
typedef struct vdisk {
    int32_t m, nt;
    const int32_t *tri;
    int32_t n_edges;
    int32_t *ea, *eb; /* [3 nt] */
} vdisk;

static int32_t vd_edge(const vdisk *k, int32_t a, int32_t b)
{
    int32_t lo = a < b ? a : b, hi = a < b ? b : a;
    for (int32_t e = 0; e < k->n_edges; e++)
        if (k->ea[e] == lo && k->eb[e] == hi) return e;
    return -1;
}

static void vd_edges(vdisk *k)
{
    k->n_edges = 0;
    for (int32_t t = 0; t < k->nt; t++)
        for (int j = 0; j < 3; j++) {
            int32_t a = k->tri[3 * t + j], b = k->tri[3 * t + (j + 1) % 3];
            if (vd_edge(k, a, b) >= 0) continue;
            k->ea[k->n_edges] = a < b ? a : b;
            k->eb[k->n_edges] = a < b ? b : a;
            k->n_edges++;
        }
}

static int tri_has(const int32_t *t, int32_t x) { return t[0] == x || t[1] == x || t[2] == x; }

static int32_t tri_third(const int32_t *t, int32_t a, int32_t b)
{
    for (int j = 0; j < 3; j++)
        if (t[j] != a && t[j] != b) return t[j];
    return -1;
}

/* Triangle holding the directed edge a -> b, -1 if none. */
static int32_t vd_directed(const vdisk *k, int32_t a, int32_t b)
{
    for (int32_t u = 0; u < k->nt; u++)
        for (int i = 0; i < 3; i++)
            if (k->tri[3 * u + i] == a && k->tri[3 * u + (i + 1) % 3] == b) return u;
    return -1;
}

/* Walk around boundary vertex j from triangle t (entered across edge (j, prev)) to the
 * triangle t_end, crossing interior edges (j, y); writes t1, e1, t2, ..., tn. Returns n or
 * -1. Undirected steps, so the walk does not depend on the orientation convention. */
static int32_t vd_fan(const vdisk *k, int32_t j, int32_t t, int32_t prev, int32_t t_end,
                      int64_t tbase, int64_t ebase, int64_t *out, int32_t maxn)
{
    int32_t n = 0, len = 0;
    while (t >= 0) {
        if (n >= maxn) return -1;
        out[len++] = tbase + t;
        n++;
        if (t == t_end) return n;
        int32_t y = tri_third(k->tri + 3 * t, j, prev);
        int32_t e = y >= 0 ? vd_edge(k, j, y) : -1;
        if (e < 0) return -1;
        out[len++] = ebase + e;
        int32_t nt2 = -1;
        for (int32_t u = 0; u < k->nt && nt2 < 0; u++)
            if (u != t && tri_has(k->tri + 3 * u, j) && tri_has(k->tri + 3 * u, y)) nt2 = u;
        prev = y;
        t = nt2;
    }
    return -1;
}

/*
 * c = identified pairs - local items + merged classes (the cycle rank of the glue graph).
 * Pass 1, vertex by vertex: number D_v's items (triangles, then edges) from item_off[v]
 * and write, for every star slot (edge e at v), the fan t1, e1, ..., tn around e's dual
 * vertex, walked from the boundary edge dual to e_face[2e] at both ends of e. Pass 2: the
 * two fans of every edge, item by item, are the identified pairs.
 */
static hbl_status glue_cycle_rank(vstate *st, int64_t *c_out)
{
    const hbl_surface *s = st->s;
    const hbl_layer *l = st->l;
    int64_t ns = s->star_off[s->nv];
    int64_t *item_off = hbli_malloc((size_t)s->nv + 1, sizeof(int64_t));
    int64_t *fan_off = hbli_malloc((size_t)ns + 1, sizeof(int64_t));
    int32_t *ea = NULL, *eb = NULL, *parent = NULL, *fan = NULL;
    int64_t *w = NULL;
    hbl_status rc = HBL_OK;
    int32_t maxt = 1;
    for (int32_t v = 0; v < s->nv; v++) {
        int64_t t = l->disk_off[v + 1] - l->disk_off[v];
        if (t > maxt) maxt = (int32_t)t;
    }
    ea = hbli_malloc((size_t)maxt * 3, sizeof(int32_t));
    eb = hbli_malloc((size_t)maxt * 3, sizeof(int32_t));
    w = hbli_malloc((size_t)maxt * 2 + 2, sizeof(int64_t));
    if (!item_off || !fan_off || !ea || !eb || !w) {
        rc = hbli_nomem(st->d, "validator glue graph");
        goto done;
    }
    fan_off[0] = 0;
    for (int64_t k = 0; k < ns; k++) fan_off[k + 1] = fan_off[k] + 2 * st->n_e[s->star_edge[k]] - 1;
    fan = hbli_malloc((size_t)fan_off[ns], sizeof(int32_t));
    if (!fan) {
        rc = hbli_nomem(st->d, "validator glue graph");
        goto done;
    }
    item_off[0] = 0;
    for (int32_t v = 0; v < s->nv && rc == HBL_OK; v++) {
        int64_t so = s->star_off[v];
        int32_t m = (int32_t)(s->star_off[v + 1] - so);
        vdisk k = {m, (int32_t)(l->disk_off[v + 1] - l->disk_off[v]), l->disk_tri + 3 * l->disk_off[v],
                   0, ea, eb};
        vd_edges(&k);
        item_off[v + 1] = item_off[v] + k.nt + k.n_edges;
        if (item_off[v + 1] > INT32_MAX) {
            rc = hbli_fail(st->d, HBL_ERR_INPUT, "too-large", 0, 0, "layer too large to validate");
            break;
        }
        for (int32_t j = 0; j < m && rc == HBL_OK; j++) {
            int32_t e = s->star_edge[so + j], f0 = s->e_face[2 * e];
            /* f0 is f_j or f_{j-1} at v: the boundary edges dual to f0 and to the other face
             * are slots kf and ko, each the directed edge k -> k+1 of its triangle */
            int32_t kf = s->star_face[so + j] == f0 ? j : (j + m - 1) % m;
            int32_t ko = kf == j ? (j + m - 1) % m : j;
            int32_t first = kf == j ? (j + 1) % m : kf;
            int32_t t0 = vd_directed(&k, kf, (kf + 1) % m), t1 = vd_directed(&k, ko, (ko + 1) % m);
            int32_t n = t0 < 0 || t1 < 0 || s->star_face[so + kf] != f0
                            ? -1
                            : vd_fan(&k, j, t0, first, t1, item_off[v], item_off[v] + k.nt, w, maxt);
            if (n != st->n_e[e]) {
                rc = hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-count", 0, in_id(s, v),
                               "vertex %lld: its disk triangulation has %d triangles around "
                               "the dual of edge %d, n_e = %d", (long long)in_id(s, v), n,
                               e + 1, st->n_e[e]);
                break;
            }
            for (int64_t i = 0; i < 2 * (int64_t)n - 1; i++) fan[fan_off[so + j] + i] = (int32_t)w[i];
        }
    }
    int64_t items = item_off[s->nv];
    if (rc == HBL_OK && !(parent = hbli_malloc((size_t)items, sizeof(int32_t))))
        rc = hbli_nomem(st->d, "validator glue graph");
    if (rc == HBL_OK) {
        for (int64_t i = 0; i < items; i++) parent[i] = (int32_t)i;
        int64_t pairs = 0;
        for (int32_t e = 0; e < s->ne; e++) {
            int64_t sa = -1, sb = -1;
            int32_t a = s->e_vtx[2 * e], b = s->e_vtx[2 * e + 1];
            for (int64_t k = s->star_off[a]; k < s->star_off[a + 1]; k++)
                if (s->star_edge[k] == e) sa = k;
            for (int64_t k = s->star_off[b]; k < s->star_off[b + 1]; k++)
                if (s->star_edge[k] == e) sb = k;
            for (int64_t i = 0; i < 2 * (int64_t)st->n_e[e] - 1; i++) {
                int32_t x = uf_find(parent, fan[fan_off[sa] + i]), y = uf_find(parent, fan[fan_off[sb] + i]);
                if (x != y) parent[x < y ? y : x] = x < y ? x : y;
                pairs++;
            }
        }
        int64_t classes = 0;
        for (int64_t i = 0; i < items; i++) classes += uf_find(parent, (int32_t)i) == i;
        *c_out = pairs - items + classes;
    }
done:
    free(item_off);
    free(fan_off);
    free(fan);
    free(ea);
    free(eb);
    free(w);
    free(parent);
    return rc;
}

static hbl_status check_counts(vstate *st)
{
    const hbl_surface *s = st->s;
    int64_t H = st->l->disk_off[s->nv], S = 0, c = 0;
    for (int32_t e = 0; e < s->ne; e++) S += st->n_e[e];
    if (st->H != H)
        return hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-count", 0, 0,
                         "%lld hexes, the triangulations have %lld triangles", (long long)st->H,
                         (long long)H);
    hbl_status rc = glue_cycle_rank(st, &c);
    if (rc != HBL_OK) return rc;
    int64_t n_pred = 2 * (int64_t)s->nv + s->nf + 3 * H - 2 * S + c;
    if (st->N != n_pred)
        return hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-count", 0, 0,
                         "%lld nodes, the triangulations predict 2 nv + nf + 3 H - 2 S + c = "
                         "%lld (nv %d, nf %d, H %lld, S %lld, c %lld)", (long long)st->N,
                         (long long)n_pred, s->nv, s->nf, (long long)H, (long long)S,
                         (long long)c);
    int64_t chi_q = (int64_t)s->nv - s->ne + s->nf;
    int64_t chi_qi = st->qi_v - st->qi_e + st->qi_f;
    int64_t chi_l = st->N - st->n_edges + st->n_faces - st->H;
    if (2 * chi_l != chi_q + chi_qi)
        return hbli_fail(st->d, HBL_ERR_INTERNAL, "layer-count", 0, 0,
                         "Euler characteristic of the layer %lld (nodes %lld, edges %lld, faces "
                         "%lld, hexes %lld), half that of its boundary is (%lld + %lld)/2",
                         (long long)chi_l, (long long)st->N, (long long)st->n_edges,
                         (long long)st->n_faces, (long long)st->H, (long long)chi_q,
                         (long long)chi_qi);
    return HBL_OK;
}

/* ---- driver ---------------------------------------------------------------------------------- */

static void init_corner_tables(corner_tables *ct)
{
    for (int c = 0; c < 8; c++) {
        int nf = 0, ne = 0;
        for (int f = 0; f < 6; f++)
            for (int k = 0; k < 4; k++)
                if (hex_face[f][k] == c) ct->face[c][nf++] = (uint8_t)f;
        for (int k = 0; k < 12; k++)
            if (hex_edge[k][0] == c || hex_edge[k][1] == c) ct->edge[c][ne++] = (uint8_t)k;
    }
}

static void init_edge_faces(vstate *st)
{
    init_corner_tables(&st->ct);
    for (int k = 0; k < 12; k++) {
        int n = 0;
        for (int f = 0; f < 6 && n < 2; f++) {
            int ha = 0, hb = 0;
            for (int c = 0; c < 4; c++) {
                ha |= hex_face[f][c] == hex_edge[k][0];
                hb |= hex_face[f][c] == hex_edge[k][1];
            }
            if (ha && hb) st->edge_faces[k][n++] = (uint8_t)f;
        }
    }
}

hbl_status hbl_layer_validate(const hbl_surface *s, const int8_t *n_e, const hbl_layer *l,
                              hbl_diag *d)
{
    if (!s || !n_e || !l)
        return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0, "hbl_layer_validate: NULL argument");
    if (l->nv != s->nv || l->ne != s->ne || l->nf != s->nf || !l->disk_off)
        return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0,
                         "hbl_layer_validate: the layer was built on another surface");
    if (l->n_hexes > (int64_t)(UINT32_MAX / 8) - 1 || l->n_nodes > INT32_MAX)
        return hbli_fail(d, HBL_ERR_INPUT, "too-large", 0, 0, "layer too large to validate");
    vstate st;
    memset(&st, 0, sizeof st);
    st.s = s;
    st.n_e = n_e;
    st.l = l;
    st.d = d;
    st.N = l->n_nodes;
    st.H = l->n_hexes;
    st.NS = (int64_t)s->nv + s->ne + s->nf;
    init_edge_faces(&st);
    st.comp_chi_qi = hbli_calloc((size_t)s->n_comp, sizeof(int64_t));
    st.comp_qi_faces = hbli_calloc((size_t)s->n_comp, sizeof(int64_t));
    hbl_status rc = st.comp_chi_qi && st.comp_qi_faces ? HBL_OK : hbli_nomem(d, "validator");
    if (rc == HBL_OK && st.N < st.NS)
        rc = hbli_fail(d, HBL_ERR_INTERNAL, "layer-count", 0, 0,
                       "%lld nodes, fewer than the %lld of Q_s", (long long)st.N, (long long)st.NS);
    double t[8];
    t[0] = hbli_now();
    if (rc == HBL_OK) rc = check_hexes(&st);
    if (rc == HBL_OK) rc = build_incidence(&st);
    t[1] = hbli_now();
    if (rc == HBL_OK) rc = match_faces(&st);
    t[2] = hbli_now();
    if (rc == HBL_OK) rc = check_wall(&st);
    if (rc == HBL_OK) rc = check_inner_list(&st);
    t[3] = hbli_now();
    if (rc == HBL_OK) rc = check_surface_valences(&st);
    t[4] = hbli_now();
    if (rc == HBL_OK) rc = check_edges(&st);
    t[5] = hbli_now();
    if (rc == HBL_OK) rc = check_inner_nodes(&st);
    if (rc == HBL_OK) rc = check_inner_euler(&st);
    t[6] = hbli_now();
    if (rc == HBL_OK) rc = check_counts(&st);
    t[7] = hbli_now();
    if (rc == HBL_OK)
        hbli_info(d, 2, "validate: hexes %.3f s, faces %.3f s, Q_s and Q_I lists %.3f s, "
                  "valences %.3f s, edges %.3f s, Q_I %.3f s, counts %.3f s", t[1] - t[0],
                  t[2] - t[1], t[3] - t[2], t[4] - t[3], t[5] - t[4], t[6] - t[5], t[7] - t[6]);
    free(st.inc_off);
    free(st.inc);
    free(st.nbr);
    free(st.fkind);
    free(st.hex_comp);
    free(st.comp_chi_qi);
    free(st.comp_qi_faces);
    return rc;
}
