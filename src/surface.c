/*
 * surface.c -- polygon soup -> validated, oriented, manifold surface with cyclic stars.
 *
 * Stage 1 of the pipeline (DESIGN.md). The layer construction of the paper (section 3.1,
 * Algorithm 1, section 4.1) needs, at every vertex, the cyclic sequence of incident edges
 * and faces, and at every edge its two faces; this file builds exactly that and refuses
 * any input on which it would not be well defined, naming the fault and the place.
 *
 * Steps, each a function below:
 *   1. check_points: finite coordinates, face indices in range;
 *   2. merge_points: identify points with exactly equal coordinates (hash, O(n)),
 *      drop unused points;
 *   3. copy_faces: faces on merged ids; fewer than 3 distinct corners, repeated corners,
 *      zero area are refused;
 *   4. build_edges: undirected edges by bucketing corners on their smaller endpoint;
 *      open / non-manifold edges and duplicate faces are refused;
 *   5. orient_components: breadth-first walk over faces, flipping faces to agree with
 *      their neighbours (non-orientable input is refused), components numbered;
 *   6. orient_outward: the sign of each component's enclosed volume plus its nesting
 *      depth (winding number of one of its vertices with respect to the others): an odd
 *      depth is a cavity shell, whose normals must point into the cavity;
 *   7. build_stars: walk around every vertex; a vertex whose faces form more than one
 *      cycle is non-manifold.
 */
#include "hbl_internal.h"

#include <math.h>
#include <stdint.h>

/* Working state of one build: the input, the output being filled, and where to report. */
typedef struct builder {
    hbl_soup *soup;   /* consumed: its point and face arrays move into the surface */
    const char *name;
    hbl_surface *s;
    hbl_diag *d;
    int32_t *pmap;    /* input point -> surface vertex, -1 if unused */
    uint8_t *flipped; /* per face: orientation parity against the input */
    uint8_t *edir;    /* per edge, bit k: e_face[2e+k] traversed it a -> b in the input */
} builder;

/* "file:line: " prefix for messages about input face f. */
static void face_place(const builder *b, int64_t f, char *buf, size_t n)
{
    int64_t line = b->soup->face_line ? b->soup->face_line[f] : 0;
    if (line > 0) snprintf(buf, n, "%s:%lld: face %lld", b->name, (long long)line, (long long)(f + 1));
    else snprintf(buf, n, "%s: face %lld", b->name, (long long)(f + 1));
}

static int64_t face_line(const builder *b, int64_t f)
{
    return b->soup->face_line ? b->soup->face_line[f] : 0;
}

/* ---- 1. points and indices ------------------------------------------------------------ */

static hbl_status check_points(builder *b)
{
    const hbl_soup *p = b->soup;
    for (int64_t i = 0; i < p->n_points; i++) {
        const double *x = p->xyz + 3 * i;
        if (!isfinite(x[0]) || !isfinite(x[1]) || !isfinite(x[2]))
            return hbli_fail(b->d, HBL_ERR_INPUT, "nan-coordinate", 0, i + 1,
                             "%s: vertex %lld has a non-finite coordinate (%g, %g, %g)",
                             b->name, (long long)(i + 1), x[0], x[1], x[2]);
    }
    if (p->n_faces == 0)
        return hbli_fail(b->d, HBL_ERR_INPUT, "no-faces", 0, 0,
                         "%s: no triangles, quads or polygons in the file", b->name);
    if (p->n_points > INT32_MAX || p->n_faces > INT32_MAX || p->face_off[p->n_faces] > INT32_MAX)
        return hbli_fail(b->d, HBL_ERR_INPUT, "too-large", 0, 0,
                         "%s: more than 2^31 points, faces or corners", b->name);
    for (int64_t f = 0; f < p->n_faces; f++)
        for (int64_t k = p->face_off[f]; k < p->face_off[f + 1]; k++)
            if (p->face_vtx[k] < 0 || p->face_vtx[k] >= p->n_points) {
                char where[600];
                face_place(b, f, where, sizeof where);
                return hbli_fail(b->d, HBL_ERR_INPUT, "bad-index", face_line(b, f), f + 1,
                                 "%s refers to vertex %lld, but there are %lld vertices",
                                 where, (long long)p->face_vtx[k] + 1, (long long)p->n_points);
            }
    return HBL_OK;
}

/* ---- 2. merge exactly equal points ------------------------------------------------- */

static uint64_t mix64(uint64_t h)
{
    h ^= h >> 33;
    h *= 0xff51afd7ed558ccdULL;
    h ^= h >> 33;
    h *= 0xc4ceb9fe1a85ec53ULL;
    h ^= h >> 33;
    return h;
}

static uint64_t point_hash(const double *x)
{
    uint64_t h = 0x9E3779B97F4A7C15ULL;
    for (int c = 0; c < 3; c++) {
        double v = x[c] + 0.0; /* -0.0 + 0.0 == +0.0: equal positions hash equally */
        uint64_t u;
        memcpy(&u, &v, sizeof u);
        h = mix64(h ^ u) + (uint64_t)c;
    }
    return h;
}

static int same_point(const double *a, const double *b)
{
    return a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
}

/*
 * Every used input point gets the surface vertex of the first used point (in input
 * order) at the same position. Open addressing on a power-of-two table of input indices.
 */
static hbl_status merge_points(builder *b)
{
    const hbl_soup *p = b->soup;
    int64_t np = p->n_points;
    uint8_t *used = hbli_calloc((size_t)np, 1);
    b->pmap = hbli_malloc((size_t)np, sizeof(int32_t));
    if (!used || !b->pmap) {
        free(used);
        return hbli_nomem(b->d, "vertex map");
    }
    for (int64_t k = 0; k < p->face_off[p->n_faces]; k++) used[p->face_vtx[k]] = 1;

    uint64_t cap = 16;
    while (cap < (uint64_t)np * 2) cap <<= 1;
    int32_t *table = hbli_malloc((size_t)cap, sizeof(int32_t));
    if (!table) {
        free(used);
        return hbli_nomem(b->d, "vertex hash table");
    }
    memset(table, 0xff, (size_t)cap * sizeof(int32_t));

    int32_t nv = 0;
    int64_t merged = 0, unused = 0;
    for (int64_t i = 0; i < np; i++) {
        if (!used[i]) {
            b->pmap[i] = -1;
            unused++;
            continue;
        }
        const double *x = p->xyz + 3 * i;
        uint64_t h = point_hash(x) & (cap - 1);
        while (table[h] >= 0 && !same_point(p->xyz + 3 * table[h], x)) h = (h + 1) & (cap - 1);
        if (table[h] >= 0) {
            b->pmap[i] = b->pmap[table[h]];
            merged++;
        } else {
            table[h] = (int32_t)i;
            b->pmap[i] = nv++;
        }
    }
    free(table);
    free(used);

    hbl_surface *s = b->s;
    s->nv = nv;
    s->n_merged = merged;
    s->n_unused = unused;
    s->v_input = hbli_malloc((size_t)nv, sizeof(int32_t));
    if (!s->v_input) return hbli_nomem(b->d, "vertices");
    for (int64_t i = np - 1; i >= 0; i--) /* last write wins: the first input index */
        if (b->pmap[i] >= 0) s->v_input[b->pmap[i]] = (int32_t)i;
    /* compact the points in place: v <= v_input[v], so ascending order never overwrites a
     * point that is still to be read */
    double *xyz = b->soup->xyz;
    for (int32_t v = 0; v < nv; v++)
        if (s->v_input[v] != v) memmove(xyz + 3 * v, xyz + 3 * (int64_t)s->v_input[v], 3 * sizeof(double));
    double *shrunk = realloc(xyz, (size_t)(nv > 0 ? nv : 1) * 3 * sizeof(double));
    s->xyz = shrunk ? shrunk : xyz;
    b->soup->xyz = NULL;
    return HBL_OK;
}

/* ---- 3. faces ------------------------------------------------------------------------- */

/* A polygon is degenerate when its vector area is negligible against its size: the
 * relative threshold keeps the test independent of the model's units. */
static int zero_area(const hbl_surface *s, int64_t f)
{
    int64_t o = s->f_off[f], n = s->f_off[f + 1] - o;
    const double *p0 = s->xyz + 3 * (int64_t)s->f_vtx[o];
    double area[3] = {0, 0, 0}, maxlen2 = 0;
    for (int64_t k = 1; k + 1 < n; k++) {
        double a[3], c[3], cr[3];
        hbli_sub3(s->xyz + 3 * (int64_t)s->f_vtx[o + k], p0, a);
        hbli_sub3(s->xyz + 3 * (int64_t)s->f_vtx[o + k + 1], p0, c);
        hbli_cross3(a, c, cr);
        area[0] += cr[0];
        area[1] += cr[1];
        area[2] += cr[2];
    }
    for (int64_t k = 0; k < n; k++) {
        double e[3];
        hbli_sub3(s->xyz + 3 * (int64_t)s->f_vtx[o + (k + 1) % n], s->xyz + 3 * (int64_t)s->f_vtx[o + k], e);
        double l2 = hbli_dot3(e, e);
        if (l2 > maxlen2) maxlen2 = l2;
    }
    return sqrt(hbli_dot3(area, area)) <= 1e-12 * maxlen2;
}

static hbl_status copy_faces(builder *b)
{
    hbl_soup *p = b->soup;
    hbl_surface *s = b->s;
    int64_t nf = p->n_faces, nc = p->face_off[nf];
    s->nf = (int32_t)nf;
    /* the soup's face arrays become the surface's; corners are renumbered in place */
    s->f_off = p->face_off;
    p->face_off = NULL;
    s->f_vtx = p->face_vtx;
    p->face_vtx = NULL;
    s->f_tag = p->face_tag ? p->face_tag : hbli_calloc((size_t)nf, sizeof(int32_t));
    p->face_tag = NULL;
    s->f_edge = hbli_malloc((size_t)nc, sizeof(int32_t));
    s->f_input = hbli_malloc((size_t)nf, sizeof(int32_t));
    b->flipped = hbli_calloc((size_t)nf, 1);
    if (!s->f_tag || !s->f_edge || !s->f_input || !b->flipped) return hbli_nomem(b->d, "faces");
    for (int64_t f = 0; f < nf; f++) {
        int64_t o = s->f_off[f], n = s->f_off[f + 1] - o;
        s->f_input[f] = (int32_t)f;
        int distinct = 0, repeated = 0;
        for (int64_t k = 0; k < n; k++) {
            int32_t v = b->pmap[s->f_vtx[o + k]];
            s->f_vtx[o + k] = v;
            int seen = 0;
            for (int64_t j = 0; j < k; j++) seen |= s->f_vtx[o + j] == v;
            if (seen) repeated = 1;
            else distinct++;
        }
        if (distinct < 3 || repeated) {
            char where[600];
            face_place(b, f, where, sizeof where);
            return hbli_fail(b->d, HBL_ERR_INPUT, "degenerate-face", face_line(b, f), f + 1,
                             "%s has %d distinct vertices among its %lld corners%s", where,
                             distinct, (long long)n,
                             distinct >= 3 ? " (a vertex repeats)" : " (needs at least 3)");
        }
        if (zero_area(s, f)) {
            char where[600];
            face_place(b, f, where, sizeof where);
            const double *x = s->xyz + 3 * (int64_t)s->f_vtx[o];
            return hbli_fail(b->d, HBL_ERR_INPUT, "zero-area-face", face_line(b, f), f + 1,
                             "%s has zero area (first corner at %g %g %g)", where, x[0],
                             x[1], x[2]);
        }
    }
    return HBL_OK;
}

/* ---- 4. edges ------------------------------------------------------------------------- */

static int same_vertex_set(const hbl_surface *s, int32_t f, int32_t g)
{
    int64_t fo = s->f_off[f], fn = s->f_off[f + 1] - fo;
    int64_t go = s->f_off[g], gn = s->f_off[g + 1] - go;
    if (fn != gn) return 0;
    for (int64_t i = 0; i < fn; i++) {
        int found = 0;
        for (int64_t j = 0; j < gn && !found; j++) found = s->f_vtx[fo + i] == s->f_vtx[go + j];
        if (!found) return 0;
    }
    return 1;
}

static int64_t corner_next(const hbl_surface *s, int32_t f, int64_t c)
{
    return c + 1 < s->f_off[f + 1] ? c + 1 : s->f_off[f];
}

static hbl_status edge_fault(builder *b, const char *kind, int32_t f, int32_t a, int32_t c,
                             const char *what)
{
    char where[600];
    int64_t fin = b->s->f_input[f];
    face_place(b, fin, where, sizeof where);
    const double *xa = b->s->xyz + 3 * (int64_t)a, *xc = b->s->xyz + 3 * (int64_t)c;
    return hbli_fail(b->d, HBL_ERR_INPUT, kind, face_line(b, fin), fin + 1,
                     "%s: edge between vertices %d (%g %g %g) and %d (%g %g %g) %s", where,
                     b->s->v_input[a] + 1, xa[0], xa[1], xa[2], b->s->v_input[c] + 1, xc[0],
                     xc[1], xc[2], what);
}

/*
 * Edges are numbered in order of their smaller endpoint, then of first appearance: a
 * deterministic numbering that needs no sort. Corners are bucketed by the smaller end of
 * the edge that leaves them; within a bucket (a vertex's few edges) matches are found by
 * a linear scan.
 */
static hbl_status build_edges(builder *b)
{
    hbl_surface *s = b->s;
    int64_t nc = s->f_off[s->nf];
    int64_t *boff = hbli_calloc((size_t)s->nv + 1, sizeof(int64_t));
    int32_t *bucket = hbli_malloc((size_t)nc, sizeof(int32_t));
    int32_t *cend = hbli_malloc((size_t)nc, sizeof(int32_t)); /* vertex at the next corner */
    int32_t *ecount = NULL, *evtx = NULL;
    hbl_status st = HBL_OK;
    if (!boff || !bucket || !cend) {
        st = hbli_nomem(b->d, "edge buckets");
        goto done;
    }
    for (int32_t f = 0; f < s->nf; f++)
        for (int64_t c = s->f_off[f]; c < s->f_off[f + 1]; c++) {
            int32_t a = s->f_vtx[c], e = s->f_vtx[corner_next(s, f, c)];
            cend[c] = e;
            boff[(a < e ? a : e) + 1]++;
        }
    for (int32_t v = 0; v < s->nv; v++) boff[v + 1] += boff[v];
    /* counting sort: place each corner at boff[lo]++, which leaves boff[v] at the end of
     * bucket v, i.e. the start of bucket v+1; shift back afterwards */
    for (int64_t c = 0; c < nc; c++) {
        int32_t a = s->f_vtx[c], e = cend[c];
        bucket[boff[a < e ? a : e]++] = (int32_t)c;
    }
    for (int32_t v = s->nv; v > 0; v--) boff[v] = boff[v - 1];
    boff[0] = 0;

    /* number edges: f_edge[c] for every corner; at most nc/2 edges if all is well, but
     * count as we go since a bad input may have more */
    /* at most one edge per corner: reserve that (pages not written cost nothing) instead
     * of growing by copies, and give back the rest at the end */
    int64_t ne = 0, ecap = 2 * nc;
    evtx = hbli_malloc((size_t)ecap, sizeof(int32_t));
    if (!evtx) {
        st = hbli_nomem(b->d, "edges");
        goto done;
    }
    for (int64_t i = 0; i < nc; i++) s->f_edge[i] = -1;
    for (int32_t v = 0; v < s->nv; v++) {
        for (int64_t i = boff[v]; i < boff[v + 1]; i++) {
            int32_t c = bucket[i];
            if (s->f_edge[c] >= 0) continue;
            int32_t a = s->f_vtx[c], o = cend[c];
            int32_t other = a == v ? o : a;
            if (ne >= INT32_MAX) {
                st = hbli_fail(b->d, HBL_ERR_INPUT, "too-large", 0, 0, "%s: too many edges", b->name);
                goto done;
            }
            evtx[2 * ne] = v;
            evtx[2 * ne + 1] = other;
            for (int64_t j = i; j < boff[v + 1]; j++) {
                int32_t c2 = bucket[j];
                if (s->f_edge[c2] >= 0) continue;
                int32_t a2 = s->f_vtx[c2], o2 = cend[c2];
                if ((a2 == v ? o2 : a2) == other) s->f_edge[c2] = (int32_t)ne;
            }
            ne++;
        }
    }
    s->ne = (int32_t)ne;
    {
        int32_t *shrunk = realloc(evtx, (size_t)(ne > 0 ? 2 * ne : 1) * sizeof(int32_t));
        s->e_vtx = shrunk ? shrunk : evtx;
    }
    evtx = NULL;

    /* incidences: exactly two faces per edge */
    /* cend is not needed any more: its memory counts the incidences (ne <= nc) */
    ecount = cend;
    cend = NULL;
    memset(ecount, 0, (size_t)ne * sizeof(int32_t));
    s->e_face = hbli_malloc((size_t)ne * 2, sizeof(int32_t));
    b->edir = hbli_calloc((size_t)ne, 1);
    if (!s->e_face || !b->edir) {
        st = hbli_nomem(b->d, "edge faces");
        goto done;
    }
    for (int32_t f = 0; f < s->nf; f++)
        for (int64_t c = s->f_off[f]; c < s->f_off[f + 1]; c++) {
            int32_t e = s->f_edge[c];
            if (ecount[e] < 2) {
                s->e_face[2 * e + ecount[e]] = f;
                if (s->f_vtx[c] == s->e_vtx[2 * e]) b->edir[e] |= (uint8_t)(1u << ecount[e]);
            }
            else {
                /* third face: a duplicate face or a non-manifold edge */
                int32_t a = s->e_vtx[2 * e], o = s->e_vtx[2 * e + 1];
                for (int k = 0; k < 2; k++)
                    if (same_vertex_set(s, f, s->e_face[2 * e + k])) {
                        char other[600];
                        face_place(b, s->f_input[s->e_face[2 * e + k]], other, sizeof other);
                        char what[700];
                        snprintf(what, sizeof what, "is shared with an identical face (%s): duplicate face", other);
                        st = edge_fault(b, "duplicate-face", f, a, o, what);
                        goto done;
                    }
                st = edge_fault(b, "non-manifold-edge", f, a, o,
                                "belongs to more than two faces (non-manifold edge)");
                goto done;
            }
            ecount[e]++;
        }
    for (int32_t e = 0; e < ne; e++) {
        if (ecount[e] == 1) {
            st = edge_fault(b, "open-edge", s->e_face[2 * e], s->e_vtx[2 * e], s->e_vtx[2 * e + 1],
                            "belongs to one face only: the surface is not watertight");
            goto done;
        }
        /* A duplicated face shows up above as an edge with a third face, except when the
         * two copies share all their edges with each other only: a two-face component,
         * checked in orient_components. */
    }
done:
    free(evtx);
    free(ecount);
    free(boff);
    free(bucket);
    free(cend);
    return st;
}

/* ---- 5. consistent orientation and components ----------------------------------------- */

/* Reverse the corner order of face f, keeping f_edge[c] = edge from corner c to c+1:
 * corners v0 v1 .. v_{n-1} become v0 v_{n-1} .. v1, and the edge leaving new corner k,
 * (v_{-k}, v_{-k-1}), is the old e_{n-1-k}: the edge list is simply reversed. */
static void flip_face(hbl_surface *s, int32_t f)
{
    int64_t o = s->f_off[f], n = s->f_off[f + 1] - o;
    for (int64_t i = 1, j = n - 1; i < j; i++, j--) {
        int32_t t = s->f_vtx[o + i];
        s->f_vtx[o + i] = s->f_vtx[o + j];
        s->f_vtx[o + j] = t;
    }
    for (int64_t i = 0, j = n - 1; i < j; i++, j--) {
        int32_t t = s->f_edge[o + i];
        s->f_edge[o + i] = s->f_edge[o + j];
        s->f_edge[o + j] = t;
    }
}

/* Two identical faces glued along all their edges (a "pillow") pass every edge test: the
 * only duplicate that build_edges cannot see. */
static hbl_status refuse_two_face_components(builder *b)
{
    hbl_surface *s = b->s;
    int32_t *count = hbli_calloc((size_t)s->n_comp, sizeof(int32_t));
    int32_t *pair = hbli_malloc((size_t)s->n_comp * 2, sizeof(int32_t));
    if (!count || !pair) {
        free(count);
        free(pair);
        return hbli_nomem(b->d, "components");
    }
    for (int32_t f = 0; f < s->nf; f++) {
        int32_t k = s->f_comp[f];
        if (count[k] < 2) pair[2 * k + count[k]] = f;
        count[k]++;
    }
    hbl_status st = HBL_OK;
    for (int32_t k = 0; k < s->n_comp && st == HBL_OK; k++) {
        if (count[k] != 2 || !same_vertex_set(s, pair[2 * k], pair[2 * k + 1])) continue;
        char other[600];
        face_place(b, s->f_input[pair[2 * k + 1]], other, sizeof other);
        char what[700];
        snprintf(what, sizeof what, "is shared with an identical face (%s): duplicate face", other);
        int32_t e = s->f_edge[s->f_off[pair[2 * k]]];
        st = edge_fault(b, "duplicate-face", pair[2 * k], s->e_vtx[2 * e], s->e_vtx[2 * e + 1], what);
    }
    free(count);
    free(pair);
    return st;
}

static hbl_status orient_components(builder *b)
{
    hbl_surface *s = b->s;
    hbl_status st;
    s->f_comp = hbli_malloc((size_t)s->nf, sizeof(int32_t));
    s->v_comp = hbli_malloc((size_t)s->nv, sizeof(int32_t));
    int32_t *queue = hbli_malloc((size_t)s->nf, sizeof(int32_t));
    if (!s->f_comp || !s->v_comp || !queue) {
        free(queue);
        return hbli_nomem(b->d, "components");
    }
    for (int32_t f = 0; f < s->nf; f++) s->f_comp[f] = -1;
    int32_t nc = 0;
    int64_t flipped = 0;
    for (int32_t seed = 0; seed < s->nf; seed++) {
        if (s->f_comp[seed] >= 0) continue;
        int32_t head = 0, tail = 0;
        queue[tail++] = seed;
        s->f_comp[seed] = nc;
        while (head < tail) {
            int32_t f = queue[head++];
            for (int64_t c = s->f_off[f]; c < s->f_off[f + 1]; c++) {
                int32_t e = s->f_edge[c];
                int32_t g = s->e_face[2 * e] == f ? s->e_face[2 * e + 1] : s->e_face[2 * e];
                /* f's direction from its current corners; g's from the input direction
                 * and the flips g has had so far */
                int up_f = s->f_vtx[c] == s->e_vtx[2 * e];
                int up_g = ((b->edir[e] >> (s->e_face[2 * e] == g ? 0 : 1)) & 1) ^ b->flipped[g];
                if (s->f_comp[g] < 0) {
                    if (up_f == up_g) {
                        flip_face(s, g);
                        b->flipped[g] ^= 1;
                        flipped++;
                    }
                    s->f_comp[g] = nc;
                    queue[tail++] = g;
                } else if (up_f == up_g) {
                    free(queue);
                    return edge_fault(b, "non-orientable", f, s->e_vtx[2 * e], s->e_vtx[2 * e + 1],
                                      "cannot be oriented consistently: the surface is non-orientable");
                }
            }
        }
        nc++;
    }
    free(queue);
    s->n_comp = nc;
    s->n_flipped = flipped;
    st = refuse_two_face_components(b);
    if (st != HBL_OK) return st;
    for (int32_t f = 0; f < s->nf; f++)
        for (int64_t c = s->f_off[f]; c < s->f_off[f + 1]; c++) s->v_comp[s->f_vtx[c]] = s->f_comp[f];
    return HBL_OK;
}

/* ---- 6. outward normals ----------------------------------------------------------------- */

/* Six times the signed volume enclosed by the faces of component k (fan triangulation). */
static double component_volume6(const hbl_surface *s, int32_t k)
{
    double v6 = 0;
    for (int32_t f = 0; f < s->nf; f++) {
        if (s->f_comp[f] != k) continue;
        int64_t o = s->f_off[f], n = s->f_off[f + 1] - o;
        const double *p0 = s->xyz + 3 * (int64_t)s->f_vtx[o];
        for (int64_t i = 1; i + 1 < n; i++) {
            double cr[3];
            hbli_cross3(s->xyz + 3 * (int64_t)s->f_vtx[o + i], s->xyz + 3 * (int64_t)s->f_vtx[o + i + 1], cr);
            v6 += hbli_dot3(p0, cr);
        }
    }
    return v6;
}

/* Solid angle of triangle (a,b,c) seen from q (Van Oosterom and Strackee), signed. */
static double triangle_solid_angle(const double *q, const double *a, const double *b, const double *c)
{
    double ra[3], rb[3], rc[3], cr[3];
    hbli_sub3(a, q, ra);
    hbli_sub3(b, q, rb);
    hbli_sub3(c, q, rc);
    double la = sqrt(hbli_dot3(ra, ra)), lb = sqrt(hbli_dot3(rb, rb)), lc = sqrt(hbli_dot3(rc, rc));
    hbli_cross3(rb, rc, cr);
    double num = hbli_dot3(ra, cr);
    double den = la * lb * lc + hbli_dot3(ra, rb) * lc + hbli_dot3(ra, rc) * lb + hbli_dot3(rb, rc) * la;
    return 2.0 * atan2(num, den);
}

/* Winding number of point q with respect to the (closed) component k. */
static double winding_number(const hbl_surface *s, int32_t k, const double *q)
{
    double w = 0;
    for (int32_t f = 0; f < s->nf; f++) {
        if (s->f_comp[f] != k) continue;
        int64_t o = s->f_off[f], n = s->f_off[f + 1] - o;
        const double *p0 = s->xyz + 3 * (int64_t)s->f_vtx[o];
        for (int64_t i = 1; i + 1 < n; i++)
            w += triangle_solid_angle(q, p0, s->xyz + 3 * (int64_t)s->f_vtx[o + i],
                                      s->xyz + 3 * (int64_t)s->f_vtx[o + i + 1]);
    }
    return w / (4.0 * HBL_PI);
}

static hbl_status orient_outward(builder *b)
{
    hbl_surface *s = b->s;
    int32_t nc = s->n_comp;
    double *bbox = hbli_malloc((size_t)nc * 6, sizeof(double));
    int32_t *rep = hbli_malloc((size_t)nc, sizeof(int32_t)); /* one vertex per component */
    if (!bbox || !rep) {
        free(bbox);
        free(rep);
        return hbli_nomem(b->d, "component boxes");
    }
    for (int32_t k = 0; k < nc; k++) {
        bbox[6 * k] = bbox[6 * k + 1] = bbox[6 * k + 2] = INFINITY;
        bbox[6 * k + 3] = bbox[6 * k + 4] = bbox[6 * k + 5] = -INFINITY;
        rep[k] = -1;
    }
    for (int32_t v = 0; v < s->nv; v++) {
        int32_t k = s->v_comp[v];
        if (rep[k] < 0) rep[k] = v;
        for (int c = 0; c < 3; c++) {
            double x = s->xyz[3 * (int64_t)v + c];
            if (x < bbox[6 * k + c]) bbox[6 * k + c] = x;
            if (x > bbox[6 * k + 3 + c]) bbox[6 * k + 3 + c] = x;
        }
    }
    for (int32_t k = 0; k < nc; k++) {
        /* nesting depth: how many other components enclose this one */
        int depth = 0;
        const double *q = s->xyz + 3 * (int64_t)rep[k];
        for (int32_t j = 0; j < nc && nc > 1; j++) {
            if (j == k) continue;
            int inside_box = 1;
            for (int c = 0; c < 3; c++)
                inside_box &= q[c] >= bbox[6 * j + c] && q[c] <= bbox[6 * j + 3 + c];
            if (inside_box && fabs(winding_number(s, j, q)) > 0.5) depth++;
        }
        double v6 = component_volume6(s, k);
        int want_positive = depth % 2 == 0;
        if ((v6 > 0) != want_positive)
            for (int32_t f = 0; f < s->nf; f++)
                if (s->f_comp[f] == k) {
                    flip_face(s, f);
                    b->flipped[f] ^= 1;
                }
    }
    free(bbox);
    free(rep);
    return HBL_OK;
}

/* Faces whose final orientation differs from the input's (what the user is told). */
static int64_t count_flipped_against_input(const builder *b)
{
    int64_t n = 0;
    for (int32_t f = 0; f < b->s->nf; f++) n += b->flipped[f];
    return n;
}

/* ---- 7. stars --------------------------------------------------------------------------- */

/* Corner of face f at vertex v. */
static int64_t corner_at(const hbl_surface *s, int32_t f, int32_t v)
{
    for (int64_t c = s->f_off[f]; c < s->f_off[f + 1]; c++)
        if (s->f_vtx[c] == v) return c;
    return -1;
}

static int64_t corner_prev(const hbl_surface *s, int32_t f, int64_t c)
{
    return c > s->f_off[f] ? c - 1 : s->f_off[f + 1] - 1;
}

/*
 * Star of v, counter-clockwise seen from outside: in face f_k with corners (.., p, v, q, ..)
 * e_k = (v,q) is the edge leaving v's corner and e_{k+1} = (v,p) the edge entering it;
 * f_{k+1} is the other face of e_{k+1}.
 */
static hbl_status build_stars(builder *b)
{
    hbl_surface *s = b->s;
    int64_t nc = s->f_off[s->nf];
    s->star_off = hbli_calloc((size_t)s->nv + 1, sizeof(int64_t));
    s->star_edge = hbli_malloc((size_t)nc, sizeof(int32_t));
    s->star_face = hbli_malloc((size_t)nc, sizeof(int32_t));
    int32_t *first_face = hbli_malloc((size_t)s->nv, sizeof(int32_t));
    if (!s->star_off || !s->star_edge || !s->star_face || !first_face) {
        free(first_face);
        return hbli_nomem(b->d, "vertex stars");
    }
    for (int32_t v = 0; v < s->nv; v++) first_face[v] = -1;
    for (int32_t f = 0; f < s->nf; f++)
        for (int64_t c = s->f_off[f]; c < s->f_off[f + 1]; c++) {
            s->star_off[s->f_vtx[c] + 1]++;
            if (first_face[s->f_vtx[c]] < 0) first_face[s->f_vtx[c]] = f;
        }
    for (int32_t v = 0; v < s->nv; v++) s->star_off[v + 1] += s->star_off[v];
    for (int32_t v = 0; v < s->nv; v++) {
        int64_t base = s->star_off[v], deg = s->star_off[v + 1] - base, k = 0;
        int32_t f = first_face[v];
        do {
            int64_t c = corner_at(s, f, v);
            s->star_edge[base + k] = s->f_edge[c];       /* e_k = (v, q) */
            s->star_face[base + k] = f;
            k++;
            int32_t e_in = s->f_edge[corner_prev(s, f, c)]; /* e_{k+1} = (p, v) */
            f = s->e_face[2 * e_in] == f ? s->e_face[2 * e_in + 1] : s->e_face[2 * e_in];
        } while (f != first_face[v] && k < deg);
        if (k != deg || f != first_face[v]) {
            free(first_face);
            const double *x = s->xyz + 3 * (int64_t)v;
            return hbli_fail(b->d, HBL_ERR_INPUT, "non-manifold-vertex", 0, s->v_input[v] + 1,
                             "%s: vertex %d (%g %g %g): its %lld faces form more than one fan "
                             "(non-manifold vertex; first cycle has %lld)",
                             b->name, s->v_input[v] + 1, x[0], x[1], x[2], (long long)deg,
                             (long long)k);
        }
    }
    free(first_face);
    return HBL_OK;
}

/* Store e_vtx as (a < b) and e_face[2e] = the face traversing a -> b. */
static void normalise_edges(hbl_surface *s)
{
    /* e_vtx is already (a < b) from build_edges; after orientation each edge is traversed
     * once each way, so one pass over the corners puts every face in its slot */
    for (int32_t f = 0; f < s->nf; f++)
        for (int64_t c = s->f_off[f]; c < s->f_off[f + 1]; c++) {
            int32_t e = s->f_edge[c];
            s->e_face[2 * e + (s->f_vtx[c] == s->e_vtx[2 * e] ? 0 : 1)] = f;
        }
}

hbl_status hbl_surface_build_take(hbl_soup *soup, const char *name, hbl_surface *out,
                                  hbl_diag *d)
{
    memset(out, 0, sizeof *out);
    builder b = {soup, name ? name : "<surface>", out, d, NULL, NULL, NULL};
    /* each step's time goes to the log (level 2): the first place to look when a big
     * surface is slow */
    double t[8];
    t[0] = hbli_now();
    hbl_status st = check_points(&b);
    t[1] = hbli_now();
    if (st == HBL_OK) st = merge_points(&b);
    t[2] = hbli_now();
    if (st == HBL_OK) st = copy_faces(&b);
    t[3] = hbli_now();
    if (st == HBL_OK) st = build_edges(&b);
    t[4] = hbli_now();
    if (st == HBL_OK) st = orient_components(&b);
    if (st == HBL_OK) st = orient_outward(&b);
    t[5] = hbli_now();
    if (st == HBL_OK) {
        normalise_edges(out);
        out->n_flipped = count_flipped_against_input(&b);
        st = build_stars(&b);
    }
    t[6] = hbli_now();
    if (st == HBL_OK)
        hbli_info(d, 2, "surface %s: %d vertices, %d edges, %d faces: check %.3f s, merge %.3f s, "
                  "faces %.3f s, edges %.3f s, orientation %.3f s, stars %.3f s",
                  b.name, out->nv, out->ne, out->nf, t[1] - t[0], t[2] - t[1], t[3] - t[2],
                  t[4] - t[3], t[5] - t[4], t[6] - t[5]);
    free(b.pmap);
    free(b.flipped);
    free(b.edir);
    hbl_soup_free(soup);
    if (st != HBL_OK) hbl_surface_free(out);
    return st;
}


void hbli_star_corner_cross(const hbl_surface *s, int32_t v, int64_t k, double *c)
{
    const double *x = s->xyz + 3 * (int64_t)v;
    int64_t o = s->star_off[v], m = s->star_off[v + 1] - o;
    int32_t e1 = s->star_edge[o + k], e2 = s->star_edge[o + (k + 1) % m];
    int32_t a = s->e_vtx[2 * e1] == v ? s->e_vtx[2 * e1 + 1] : s->e_vtx[2 * e1];
    int32_t b = s->e_vtx[2 * e2] == v ? s->e_vtx[2 * e2 + 1] : s->e_vtx[2 * e2];
    double u[3], w[3];
    hbli_sub3(s->xyz + 3 * (int64_t)a, x, u);
    hbli_sub3(s->xyz + 3 * (int64_t)b, x, w);
    hbli_cross3(u, w, c);
}

void hbli_vertex_inward_normal(const hbl_surface *s, int32_t v, double *n)
{
    n[0] = n[1] = n[2] = 0;
    for (int64_t k = 0, m = s->star_off[v + 1] - s->star_off[v]; k < m; k++) {
        double c[3];
        hbli_star_corner_cross(s, v, k, c);
        for (int j = 0; j < 3; j++) n[j] -= c[j];
    }
    double len = sqrt(hbli_dot3(n, n));
    if (len > 0)
        for (int j = 0; j < 3; j++) n[j] /= len;
}

/* The const form: copy what the build consumes, borrow the rest. */
hbl_status hbl_surface_build(const hbl_soup *soup, const char *name, hbl_surface *out,
                             hbl_diag *d)
{
    memset(out, 0, sizeof *out);
    hbl_soup tmp;
    memset(&tmp, 0, sizeof tmp);
    tmp.n_points = soup->n_points;
    tmp.n_faces = soup->n_faces;
    int64_t nc = soup->face_off ? soup->face_off[soup->n_faces] : 0;
    tmp.xyz = hbli_malloc((size_t)soup->n_points * 3, sizeof(double));
    tmp.face_off = hbli_malloc((size_t)soup->n_faces + 1, sizeof(int64_t));
    tmp.face_vtx = hbli_malloc((size_t)nc, sizeof(int32_t));
    tmp.face_tag = soup->face_tag ? hbli_malloc((size_t)soup->n_faces, sizeof(int32_t)) : NULL;
    tmp.face_line = soup->face_line ? hbli_malloc((size_t)soup->n_faces, sizeof(int64_t)) : NULL;
    if (!tmp.xyz || !tmp.face_off || !tmp.face_vtx || (soup->face_tag && !tmp.face_tag) ||
        (soup->face_line && !tmp.face_line)) {
        hbl_soup_free(&tmp);
        return hbli_nomem(d, "surface copy");
    }
    /* a soup without points or faces has NULL arrays: memcpy from NULL is undefined even
     * for 0 bytes, so copy only what is there */
    if (soup->n_points > 0)
        memcpy(tmp.xyz, soup->xyz, (size_t)soup->n_points * 3 * sizeof(double));
    if (soup->face_off)
        memcpy(tmp.face_off, soup->face_off, ((size_t)soup->n_faces + 1) * sizeof(int64_t));
    else
        tmp.face_off[0] = 0;
    if (nc > 0) memcpy(tmp.face_vtx, soup->face_vtx, (size_t)nc * sizeof(int32_t));
    if (tmp.face_tag && soup->n_faces > 0)
        memcpy(tmp.face_tag, soup->face_tag, (size_t)soup->n_faces * sizeof(int32_t));
    if (tmp.face_line && soup->n_faces > 0)
        memcpy(tmp.face_line, soup->face_line, (size_t)soup->n_faces * sizeof(int64_t));
    return hbl_surface_build_take(&tmp, name, out, d);
}

void hbl_surface_free(hbl_surface *s)
{
    if (!s) return;
    free(s->xyz);
    free(s->v_input);
    free(s->f_off);
    free(s->f_vtx);
    free(s->f_edge);
    free(s->f_tag);
    free(s->f_input);
    free(s->e_vtx);
    free(s->e_face);
    free(s->star_off);
    free(s->star_edge);
    free(s->star_face);
    free(s->v_comp);
    free(s->f_comp);
    memset(s, 0, sizeof *s);
}

static void face_boxes_range(const hbl_surface *s, int32_t f0, int32_t f1, double *lo,
                             double *hi)
{
    for (int32_t f = f0; f < f1; f++) {
        double *l = lo + 3 * (int64_t)f, *h = hi + 3 * (int64_t)f;
        for (int j = 0; j < 3; j++) {
            l[j] = INFINITY;
            h[j] = -INFINITY;
        }
        for (int64_t k = s->f_off[f]; k < s->f_off[f + 1]; k++)
            for (int j = 0; j < 3; j++) {
                double c = s->xyz[3 * (int64_t)s->f_vtx[k] + j];
                if (c < l[j]) l[j] = c;
                if (c > h[j]) h[j] = c;
            }
    }
}

void hbli_face_boxes(const hbl_surface *s, double *lo, double *hi)
{
    face_boxes_range(s, 0, s->nf, lo, hi);
}

#define BOX_CHUNK 16384 /* faces per piece of hbli_face_boxes_parallel */

typedef struct box_task {
    const hbl_surface *s;
    double *lo, *hi;
} box_task;

static void box_piece(void *user, int64_t k)
{
    const box_task *B = user;
    int64_t f0 = k * BOX_CHUNK, f1 = f0 + BOX_CHUNK;
    face_boxes_range(B->s, (int32_t)f0, (int32_t)(f1 < B->s->nf ? f1 : B->s->nf), B->lo, B->hi);
}

void hbli_face_boxes_parallel(const hbl_surface *s, const hbl_parallel *par, double *lo,
                              double *hi)
{
    box_task B = {s, lo, hi};
    hbli_parallel_for(par, ((int64_t)s->nf + BOX_CHUNK - 1) / BOX_CHUNK, box_piece, &B);
}

hbl_status hbli_face_tree(const hbl_surface *s, hbli_bvh *t, hbl_diag *d)
{
    return hbli_face_tree_parallel(s, NULL, t, d);
}

hbl_status hbli_face_tree_parallel(const hbl_surface *s, const hbl_parallel *par, hbli_bvh *t,
                                   hbl_diag *d)
{
    memset(t, 0, sizeof *t);
    double *lo = hbli_malloc((size_t)s->nf * 3, sizeof(double));
    double *hi = hbli_malloc((size_t)s->nf * 3, sizeof(double));
    hbl_status st = HBL_OK;
    if (!lo || !hi) st = hbli_nomem(d, "face boxes");
    if (st == HBL_OK) {
        hbli_face_boxes_parallel(s, par, lo, hi);
        st = hbli_bvh_build_parallel(t, s->nf, lo, hi, par, d);
    }
    free(lo);
    free(hi);
    return st;
}
