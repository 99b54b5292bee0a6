/*
 * constraints.c -- user constraints of paper 4.2 on CAD feature curves: curve rules
 * (a valence prescribed between two entities, or one valence per curve) turned into the
 * fixed edges and edge groups that the valence solver (solve.c) takes.
 *
 * A CAD feature curve is where two CAD surfaces meet: the surface edges whose two faces
 * carry different entity tags {a, b}. Edges of one pair of tags can form several
 * disconnected chains (a cylinder's side meets its cap along one circle, but two tags can
 * also meet in two separate places, e.g. a ring-shaped face touching one face twice).
 * A CAD curve is connected, so each connected chain (edges of the pair that share
 * vertices, transitively) is its own curve: "one valence per curve" makes one group per
 * chain. A prescribed value applies to every edge of the pair, whatever the chain: the
 * user named the two surfaces, and the value says what the layer does between them.
 *
 * The solver's feasibility checks (infeasible combinations, the vertex to blame) are in
 * solve.c; here only the rules themselves are checked: tags that do not meet, values out
 * of range, two different values for one pair.
 */
#include "hbl_internal.h"

#include <stdint.h>

/* A curve edge keyed by its unordered pair of tags. */
typedef struct curve_edge {
    int32_t lo, hi, e;
} curve_edge;

static int curve_edge_cmp(const void *pa, const void *pb)
{
    const curve_edge *a = pa, *b = pb;
    if (a->lo != b->lo) return a->lo < b->lo ? -1 : 1;
    if (a->hi != b->hi) return a->hi < b->hi ? -1 : 1;
    return (a->e > b->e) - (a->e < b->e);
}

/* The curves of a surface: pairs of tags (sorted), the edges of each pair (sorted by
 * edge), and the connected chains of each pair. */
typedef struct curve_set {
    int64_t n_edges;
    curve_edge *ce;     /* [n_edges] sorted by (lo, hi, e) */
    int32_t n_pairs;
    int64_t *pair_off;  /* [n_pairs+1] into ce */
    int32_t n_chains;
    int32_t *chain_of;  /* [n_edges] chain of ce[i]; chains numbered pair by pair, in order
                           of their smallest edge */
    int32_t *chain_pair; /* [n_chains] */
} curve_set;

static void curve_set_free(curve_set *c)
{
    free(c->ce);
    free(c->pair_off);
    free(c->chain_of);
    free(c->chain_pair);
    memset(c, 0, sizeof *c);
}

static int32_t uf_find(int32_t *parent, int32_t x)
{
    while (parent[x] != x) {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    return x;
}

/* Chains of the pair ce[from..to): union-find over its vertices. parent and label are
 * per-vertex scratch, parent[v] == v and label[v] == -1 on entry and on return. */
static void label_chains(const hbl_surface *s, curve_set *c, int64_t from, int64_t to,
                         int32_t pair, int32_t *parent, int32_t *label)
{
    for (int64_t i = from; i < to; i++) {
        int32_t a = uf_find(parent, s->e_vtx[2 * c->ce[i].e]);
        int32_t b = uf_find(parent, s->e_vtx[2 * c->ce[i].e + 1]);
        if (a != b) parent[a < b ? b : a] = a < b ? a : b;
    }
    for (int64_t i = from; i < to; i++) {
        int32_t r = uf_find(parent, s->e_vtx[2 * c->ce[i].e]);
        if (label[r] < 0) {
            label[r] = c->n_chains;
            c->chain_pair[c->n_chains++] = pair;
        }
        c->chain_of[i] = label[r];
    }
    for (int64_t i = from; i < to; i++)
        for (int j = 0; j < 2; j++) {
            int32_t v = s->e_vtx[2 * c->ce[i].e + j];
            parent[v] = v;
            label[v] = -1;
        }
}

static int build_curve_set(const hbl_surface *s, curve_set *c)
{
    memset(c, 0, sizeof *c);
    int64_t n = 0;
    for (int32_t e = 0; e < s->ne; e++)
        n += s->f_tag[s->e_face[2 * e]] != s->f_tag[s->e_face[2 * e + 1]];
    c->ce = hbli_malloc((size_t)n + 1, sizeof *c->ce);
    c->chain_of = hbli_malloc((size_t)n + 1, sizeof *c->chain_of);
    c->chain_pair = hbli_malloc((size_t)n + 1, sizeof *c->chain_pair);
    c->pair_off = hbli_malloc((size_t)n + 2, sizeof *c->pair_off);
    int32_t *parent = hbli_malloc((size_t)s->nv + 1, sizeof *parent);
    int32_t *label = hbli_malloc((size_t)s->nv + 1, sizeof *label);
    if (!c->ce || !c->chain_of || !c->chain_pair || !c->pair_off || !parent || !label) {
        free(parent);
        free(label);
        curve_set_free(c);
        return -1;
    }
    for (int32_t e = 0; e < s->ne; e++) {
        int32_t ta = s->f_tag[s->e_face[2 * e]], tb = s->f_tag[s->e_face[2 * e + 1]];
        if (ta == tb) continue;
        curve_edge x = {ta < tb ? ta : tb, ta < tb ? tb : ta, e};
        c->ce[c->n_edges++] = x;
    }
    /* the key is a total order (edges are distinct), so qsort's result is unique */
    if (c->n_edges) qsort(c->ce, (size_t)c->n_edges, sizeof *c->ce, curve_edge_cmp);
    for (int32_t v = 0; v < s->nv; v++) {
        parent[v] = v;
        label[v] = -1;
    }
    c->pair_off[0] = 0;
    for (int64_t i = 0; i < c->n_edges;) {
        int64_t j = i;
        while (j < c->n_edges && c->ce[j].lo == c->ce[i].lo && c->ce[j].hi == c->ce[i].hi) j++;
        label_chains(s, c, i, j, c->n_pairs, parent, label);
        c->pair_off[++c->n_pairs] = j;
        i = j;
    }
    free(parent);
    free(label);
    return 0;
}

/* Index of pair (lo, hi) in c, -1 if the two tags share no edge. */
static int32_t find_pair(const curve_set *c, int32_t lo, int32_t hi)
{
    int32_t a = 0, b = c->n_pairs;
    while (a < b) {
        int32_t m = a + (b - a) / 2;
        const curve_edge *x = &c->ce[c->pair_off[m]];
        if (x->lo < lo || (x->lo == lo && x->hi < hi)) a = m + 1;
        else b = m;
    }
    if (a < c->n_pairs && c->ce[c->pair_off[a]].lo == lo && c->ce[c->pair_off[a]].hi == hi)
        return a;
    return -1;
}

/* "1-2, 1-3, ..." (the first few curves) for the no-such-curve message. */
static void list_pairs(const curve_set *c, char *buf, size_t size)
{
    size_t at = 0;
    buf[0] = 0;
    for (int32_t p = 0; p < c->n_pairs && at + 32 < size; p++) {
        if (p == 8) {
            snprintf(buf + at, size - at, ", ... (%d in all)", c->n_pairs);
            return;
        }
        int k = snprintf(buf + at, size - at, "%s%d-%d", p ? ", " : "", c->ce[c->pair_off[p]].lo,
                         c->ce[c->pair_off[p]].hi);
        if (k < 0) return;
        at += (size_t)k;
    }
}

/* Per pair: the prescribed value (0 none) and whether its chains are groups. */
static hbl_status read_rules(const curve_set *c, int32_t n_rules, const hbl_curve_rule *rules,
                             int8_t *value, unsigned char *same, hbl_diag *d)
{
    for (int32_t i = 0; i < n_rules; i++) {
        const hbl_curve_rule *r = &rules[i];
        if (r->tag_a == r->tag_b)
            return hbli_fail(d, HBL_ERR_USAGE, "bad-curve-rule", 0, i + 1,
                             "curve rule %d: tags %d and %d are the same (a curve lies between "
                             "two different surfaces)",
                             i + 1, r->tag_a, r->tag_b);
        if (r->value < 0 || r->value > HBL_CP_MAX_VALUE)
            return hbli_fail(d, HBL_ERR_USAGE, "bad-curve-rule", 0, i + 1,
                             "curve rule %d (tags %d,%d): value %d (1..%d, or 0 for one valence "
                             "along the curve)",
                             i + 1, r->tag_a, r->tag_b, r->value, HBL_CP_MAX_VALUE);
        int32_t lo = r->tag_a < r->tag_b ? r->tag_a : r->tag_b;
        int32_t hi = r->tag_a < r->tag_b ? r->tag_b : r->tag_a;
        int32_t p = find_pair(c, lo, hi);
        if (p < 0) {
            char have[400];
            list_pairs(c, have, sizeof have);
            return hbli_fail(d, HBL_ERR_USAGE, "no-such-curve", 0, i + 1,
                             "curve rule %d: no edge lies between faces of tags %d and %d "
                             "(curves of this surface: %s)",
                             i + 1, r->tag_a, r->tag_b, c->n_pairs ? have : "none");
        }
        if (r->value == 0) {
            same[p] = 1;
            continue;
        }
        if (value[p] && value[p] != r->value)
            return hbli_fail(d, HBL_ERR_INFEASIBLE, "conflicting-constraints", 0, i + 1,
                             "curve rule %d: the curve between tags %d and %d is prescribed "
                             "both %d and %d",
                             i + 1, lo, hi, value[p], r->value);
        value[p] = r->value;
    }
    return HBL_OK;
}

/* Fixed edges (sorted by edge) and groups (one per chain, chain order, edges sorted). */
static hbl_status emit(const curve_set *c, int32_t ne, const int8_t *value,
                       const unsigned char *same, int all_same, hbl_constraints *out,
                       hbl_diag *d)
{
    int64_t nf = 0, ng_edges = 0;
    int32_t ng = 0;
    for (int32_t p = 0; p < c->n_pairs; p++) {
        int64_t cnt = c->pair_off[p + 1] - c->pair_off[p];
        if (value[p]) nf += cnt;
        if (all_same || same[p]) ng_edges += cnt;
    }
    for (int32_t k = 0; k < c->n_chains; k++) ng += all_same || same[c->chain_pair[k]];
    out->fixed_edge = hbli_malloc((size_t)nf + 1, sizeof *out->fixed_edge);
    out->fixed_value = hbli_malloc((size_t)nf + 1, sizeof *out->fixed_value);
    out->group_off = hbli_calloc((size_t)ng + 1, sizeof *out->group_off);
    out->group_edge = hbli_malloc((size_t)ng_edges + 1, sizeof *out->group_edge);
    int32_t *gid = hbli_malloc((size_t)c->n_chains + 1, sizeof *gid);
    int64_t *fill = hbli_calloc((size_t)ng + 1, sizeof *fill);
    int8_t *val_of = hbli_calloc((size_t)ne + 1, 1);
    hbl_status st = HBL_OK;
    if (!out->fixed_edge || !out->fixed_value || !out->group_off || !out->group_edge || !gid ||
        !fill || !val_of) {
        st = hbli_nomem(d, "curve constraints");
        goto done;
    }
    /* fixed edges: every edge of a prescribed pair, listed by edge */
    for (int32_t p = 0; p < c->n_pairs; p++)
        for (int64_t i = c->pair_off[p]; i < c->pair_off[p + 1]; i++) val_of[c->ce[i].e] = value[p];
    for (int32_t e = 0; e < ne; e++)
        if (val_of[e]) {
            out->fixed_edge[out->n_fixed] = e;
            out->fixed_value[out->n_fixed++] = val_of[e];
        }
    /* groups: a chain's edges appear in ce in increasing edge order already */
    for (int32_t k = 0; k < c->n_chains; k++) {
        gid[k] = -1;
        if (all_same || same[c->chain_pair[k]]) gid[k] = out->n_groups++;
    }
    for (int64_t i = 0; i < c->n_edges; i++)
        if (gid[c->chain_of[i]] >= 0) out->group_off[gid[c->chain_of[i]] + 1]++;
    for (int32_t k = 0; k < out->n_groups; k++) out->group_off[k + 1] += out->group_off[k];
    for (int64_t i = 0; i < c->n_edges; i++) {
        int32_t g = gid[c->chain_of[i]];
        if (g >= 0) out->group_edge[out->group_off[g] + fill[g]++] = c->ce[i].e;
    }
done:
    free(gid);
    free(fill);
    free(val_of);
    return st;
}

hbl_status hbl_constraints_from_curves(const hbl_surface *s, int32_t n_rules,
                                       const hbl_curve_rule *rules,
                                       int same_valence_per_curve, hbl_constraints *out,
                                       hbl_diag *d)
{
    if (!out)
        return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0,
                         "hbl_constraints_from_curves: no output");
    memset(out, 0, sizeof *out);
    if (!s || n_rules < 0 || (n_rules > 0 && !rules))
        return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0,
                         "hbl_constraints_from_curves: NULL surface or bad rule list");
    curve_set c;
    if (build_curve_set(s, &c)) return hbli_nomem(d, "curves");
    int8_t *value = hbli_calloc((size_t)c.n_pairs + 1, 1);
    unsigned char *same = hbli_calloc((size_t)c.n_pairs + 1, 1);
    hbl_status st;
    if (!value || !same) st = hbli_nomem(d, "curve rules");
    else if ((st = read_rules(&c, n_rules, rules, value, same, d)) == HBL_OK)
        st = emit(&c, s->ne, value, same, same_valence_per_curve != 0, out, d);
    free(value);
    free(same);
    curve_set_free(&c);
    if (st != HBL_OK) hbl_constraints_free(out);
    return st;
}

void hbl_constraints_free(hbl_constraints *c)
{
    if (!c) return;
    free(c->fixed_edge);
    free(c->fixed_value);
    free(c->group_off);
    free(c->group_edge);
    memset(c, 0, sizeof *c);
}

void hbl_constraints_apply(const hbl_constraints *c, hbl_valence_options *o)
{
    if (!c || !o) return;
    o->n_fixed = c->n_fixed;
    o->fixed_edge = c->fixed_edge;
    o->fixed_value = c->fixed_value;
    o->n_groups = c->n_groups;
    o->group_off = c->group_off;
    o->group_edge = c->group_edge;
}
