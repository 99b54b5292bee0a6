/*
 * disk.c -- disk triangulations with prescribed boundary valences (paper 3.1-3.3).
 *
 * Within the tables (m <= HBL_DISK_TABLE_MAX_M, every n_i <= HBL_DISK_TABLE_MAX_N) the
 * answer comes from tables/disk_tables.c, an exhaustive enumeration (see the generator,
 * scripts/gen_disk_tables.c). Beyond them a triangulation is built on the fly:
 *
 * 1. Ears. If n_i = 1 (and the polygon has more than 3 vertices) the only triangle at i is
 *    (i-1, i, i+1): removing it leaves a disk with i gone and both neighbours one lower
 *    (paper Fig. 6a). Conversely any realization of that smaller sequence plus the ear is
 *    a realization. So realizability is unchanged by ablating any ear, in any order; a
 *    neighbour falling to 0 (two consecutive 1s) means "not realizable". A triangle
 *    (m = 3) with a 1 is realizable only as (1,1,1), the single triangle.
 *
 * 2. Core: all n_i >= 2 on k >= 3 vertices. Realizable iff #(n_i = 2) != k - 1.
 *    Necessity is the paper's Condition 2. Sufficiency, by construction: boundary vertex
 *    b_i gets n_i - 1 inner neighbours, consecutive ones forming a ring walk, the last of
 *    b_i equal to the first of b_{i+1} (the apex of the triangle on edge b_i b_{i+1}).
 *    Vertex b_i owns n_i - 2 edges of the walk, so it has length L = sum (n_i - 2).
 *      L = 0 (all 2): one centre vertex, the wheel. T = k.
 *      L = 1: exactly one n_i = 3, the others 2: excluded by the count.
 *      L even, L >= 2, and a "tree plan" exists (see tree_plan; always for L = 2, where
 *         the two owners are the two vertices with n_i = 3): the walk goes around a plane
 *         tree of L/2 edges, each tree edge used once in each direction. T = k + L, the
 *         fewest a chordless core can have (every triangle holds a boundary vertex).
 *      Otherwise L >= 3 (L = 2 always has a plan): the walk is a simple cycle of L new
 *         vertices, and the inner L-gon gets a fan from its first vertex. b_i's n_i - 1
 *         inner neighbours are distinct because n_i - 1 <= L: at least two vertices have
 *         n >= 3 (else #2 = k - 1), so some other vertex owns a walk edge. Ring vertices
 *         are adjacent only to boundary vertices and to their ring neighbours, so the fan
 *         diagonals are new edges; each boundary vertex meets a contiguous arc, so all
 *         links are paths or cycles. T = k + 2L - 2, with L interior vertices.
 *    The triangulations produced have T = (number of ears) + core T; tests check each one
 *    with an independent disk validator.
 *
 * 3. hbl_disk_lookup beyond the tables: when the core left by the ears fits the tables
 *    (k <= 8, values <= 4), the core comes from the tables (T closest to w_target minus
 *    the ears) and only the ears are added; otherwise the strip of step 2 is used, whose
 *    T is fixed (w_target is not used there).
 *
 * Orientation (hexbl.h): boundary 0..m-1 counter-clockwise, every triangle the same way,
 * the triangle on boundary edge (k, k+1) stored as a rotation of (k, k+1, x).
 */
#include "hbl_internal.h"

#include "disk_tables.h"

#include <math.h>

/* ---- tables --------------------------------------------------------------------------- */

static int in_table_range(int m, const int n[])
{
    if (m < 3 || m > HBL_DISK_TABLE_MAX_M) return 0;
    for (int i = 0; i < m; i++)
        if (n[i] < 1 || n[i] > HBL_DISK_TABLE_MAX_N) return 0;
    return 1;
}

/* Rotation r whose sequence n[r], n[r+1], ... is lexicographically smallest (first on
 * ties): the key of the tables. */
static int smallest_rotation(int m, const int n[])
{
    int best = 0;
    for (int r = 1; r < m; r++)
        for (int i = 0; i < m; i++) {
            int a = n[(r + i) % m], b = n[(best + i) % m];
            if (a != b) {
                if (a < b) best = r;
                break;
            }
        }
    return best;
}

static uint32_t table_key(int m, const int n[], int rot)
{
    uint32_t k = 0;
    for (int i = 0; i < HBL_DISK_TABLE_MAX_M; i++)
        k = (k << 2) | (uint32_t)(i < m ? n[(rot + i) % m] - 1 : 0);
    return ((uint32_t)m << 16) | k;
}

/* Index of the entry with this key, -1 if the sequence is not realizable. */
static int table_find(uint32_t key)
{
    int lo = 0, hi = HBLI_DISK_N_ENTRIES - 1;
    while (lo <= hi) {
        int mid = lo + (hi - lo) / 2;
        if (hbli_disk_keys[mid] == key) return mid;
        if (hbli_disk_keys[mid] < key) lo = mid + 1;
        else hi = mid - 1;
    }
    return -1;
}

/* Variant with the triangle count closest to w (ties: fewer triangles, the variants being
 * sorted by count). */
static uint32_t closest_variant(int entry, double w)
{
    uint32_t best = hbli_disk_var_off[entry];
    double bd = fabs((double)hbli_disk_var_nt[best] - w);
    for (uint32_t v = best + 1; v < hbli_disk_var_off[entry + 1]; v++) {
        double dv = fabs((double)hbli_disk_var_nt[v] - w);
        if (dv < bd) {
            bd = dv;
            best = v;
        }
    }
    return best;
}

static hbl_status table_lookup(int m, const int n[], double w, hbl_disk *out,
                               int *realizable, hbl_diag *d)
{
    int rot = smallest_rotation(m, n);
    int e = table_find(table_key(m, n, rot));
    if (e < 0) return HBL_OK;
    uint32_t v = closest_variant(e, w);
    int32_t nt = hbli_disk_var_nt[v];
    out->tri = hbli_malloc((size_t)nt * 3, sizeof *out->tri);
    if (!out->tri) return hbli_nomem(d, "disk triangulation");
    const uint8_t *src = hbli_disk_tri + 3 * (size_t)hbli_disk_var_tri[v];
    /* table boundary vertex i is the caller's (i + rot) mod m; interior ids stay */
    for (int32_t k = 0; k < 3 * nt; k++) {
        int32_t x = src[k];
        out->tri[k] = x < m ? (x + rot) % m : x;
    }
    out->m = m;
    out->nv = hbli_disk_var_nv[v];
    out->nt = nt;
    *realizable = 1;
    return HBL_OK;
}

/* ---- construction beyond the tables --------------------------------------------------- */

/* Working state of the ear ablation: a doubly linked cycle over the caller's indices.
 * Polygons up to this size are worked on in a stack buffer: hbl_disk_realizable, which
 * cannot report an allocation failure, allocates only beyond it (and answers 0 if that
 * allocation fails). */
enum { EAR_STACK_M = 64 };

typedef struct ear_state {
    int m, size;
    int *val, *prev, *next, *stack, *ears; /* ears: removal order */
    int nears;
    int *heap;                             /* the five arrays when not on the stack */
    int local[5 * EAR_STACK_M];
} ear_state;

static void ear_state_free(ear_state *s) { free(s->heap); }

static int ear_state_init(ear_state *s, int m, const int n[])
{
    s->m = s->size = m;
    s->nears = 0;
    s->heap = NULL;
    int *buf = s->local;
    if (m > EAR_STACK_M) {
        buf = s->heap = hbli_malloc((size_t)m * 5, sizeof(int));
        if (!buf) return -1;
    }
    size_t um = (size_t)m;
    s->val = buf;
    s->prev = buf + um;
    s->next = buf + 2 * um;
    s->stack = buf + 3 * um;
    s->ears = buf + 4 * um;
    for (int i = 0; i < m; i++) {
        s->val[i] = n[i];
        s->prev[i] = (i + m - 1) % m;
        s->next[i] = (i + 1) % m;
    }
    return 0;
}

/* Ablate valence-one vertices while more than 3 remain. Returns 0 if a contradiction
 * (a valence below 1) shows the sequence is not realizable, else 1 (undecided yet). */
static int ablate_ears(ear_state *s)
{
    int top = 0;
    for (int i = 0; i < s->m; i++) {
        if (s->val[i] < 1) return 0;
        if (s->val[i] == 1) s->stack[top++] = i;
    }
    while (top > 0 && s->size > 3) {
        int i = s->stack[--top];
        int p = s->prev[i], q = s->next[i];
        if (--s->val[p] < 1 || --s->val[q] < 1) return 0; /* two consecutive ones */
        s->next[p] = q; /* prev[i], next[i] still name p, q: the ear is rebuilt from them */
        s->prev[q] = p;
        s->val[i] = 0;
        s->ears[s->nears++] = i;
        s->size--;
        if (s->val[p] == 1) s->stack[top++] = p;
        if (s->val[q] == 1) s->stack[top++] = q;
    }
    return 1;
}

/* First vertex still in the polygon after ablation. */
static int core_start(const ear_state *s)
{
    for (int i = 0; i < s->m; i++)
        if (s->val[i] > 0) return i;
    return -1;
}

/* Realizability of the ablated core (see the file comment). */
static int core_realizable(const ear_state *s)
{
    int k = s->size, ones = 0, twos = 0, start = core_start(s), v = start;
    do {
        if (s->val[v] == 1) ones++;
        if (s->val[v] == 2) twos++;
        v = s->next[v];
    } while (v != start);
    if (ones) return k == 3 && ones == 3; /* ones remain only when k == 3 */
    return twos != k - 1;
}

static int construct_decide(int m, const int n[])
{
    ear_state s;
    if (ear_state_init(&s, m, n) != 0) return 0;
    int ok = ablate_ears(&s) && core_realizable(&s);
    ear_state_free(&s);
    return ok;
}

static void put_tri(int32_t *t, int32_t *nt, int32_t a, int32_t b, int32_t c)
{
    t[3 * *nt] = a;
    t[3 * *nt + 1] = b;
    t[3 * *nt + 2] = c;
    (*nt)++;
}

/*
 * Tree plan for an even walk length L >= 2: the walk around a plane tree with L/2 edges,
 * read as heights h(p) (distance to the root). Vertex b's n_b - 2 walk steps are taken as
 * "up" steps (towards the root) followed by "down" steps, so the walk turns back (a leaf)
 * only between two boundary vertices' steps; the root is placed where the first
 * nonempty step block starts, so a root with one child turns back there too. Inside a
 * block the walk never turns back, so b's inner neighbours are distinct (a walk on a tree
 * without backtracking is a simple path), every tree edge is walked once each way by two
 * different boundary vertices, and every corner of a tree vertex holds boundary vertices:
 * all links are cycles. The root block goes all down, the last block all up; a middle
 * block of s steps moves the height from h to any of |h - s|, |h - s| + 2, ..., h + s,
 * so the heights reachable after each block form a parity interval and one pass per
 * choice of root block decides. T = k + L, with L/2 + 1 interior vertices.
 * Fills P[0..L-1] (tree vertex of each walk position, 0 = root) and *first (the boundary
 * vertex whose block starts at position 0). Returns 1, 0 if no plan exists, -1 on NOMEM.
 */
static int tree_plan(const ear_state *s, int64_t L, int *first, int32_t *P)
{
    int k = s->size, r = 0, v = core_start(s);
    int *arc = hbli_malloc((size_t)k, sizeof *arc);
    int64_t *lo = hbli_malloc((size_t)k, sizeof *lo), *hi = hbli_malloc((size_t)k, sizeof *hi);
    int64_t *up = hbli_malloc((size_t)k, sizeof *up);
    int found = -1;
    if (!arc || !lo || !hi || !up) goto done;
    for (int j = 0; j < k; j++, v = s->next[v])
        if (s->val[v] > 2) arc[r++] = v;
    found = 0;
    if (r < 2) goto done; /* one block alone would turn back inside it */
    for (int rho = 0; rho < r && !found; rho++) {
#define STEPS(i) ((int64_t)s->val[arc[(rho + (i)) % r]] - 2)
        lo[1] = hi[1] = STEPS(0);
        for (int i = 1; i + 1 < r; i++) {
            int64_t st = STEPS(i);
            lo[i + 1] = st < lo[i] ? lo[i] - st : (st > hi[i] ? st - hi[i] : (st - lo[i]) % 2);
            hi[i + 1] = hi[i] + st;
        }
        int64_t last = STEPS(r - 1);
        if (last < lo[r - 1] || last > hi[r - 1] || (last - lo[r - 1]) % 2) continue;
        /* back from the last block: a height in each interval that reaches the next one */
        int64_t t = last;
        int consistent = 1;
        for (int i = r - 2; i >= 1 && consistent; i--) {
            /* h with |h - st| <= t <= h + st, i.e. h >= |t - st|, and h in [lo, hi] */
            int64_t st = STEPS(i), h = t > st ? t - st : st - t;
            if (h < lo[i]) h = lo[i];
            if (h > hi[i] || h > t + st) consistent = 0; /* cannot happen: t came from [lo, hi] */
            up[i] = (h + st - t) / 2;
            t = h;
        }
        if (!consistent || t != STEPS(0)) continue;
        /* the walk: heights give tree vertices through a stack of ancestors */
        int64_t p = 0, depth = 0;
        int32_t next_id = 1;
        int32_t *anc = hbli_malloc((size_t)(L / 2 + 1), sizeof *anc);
        if (!anc) {
            found = -1;
            break;
        }
        anc[0] = 0;
        for (int i = 0; i < r; i++) {
            int64_t st = STEPS(i), u = i == 0 ? 0 : (i == r - 1 ? st : up[i]);
            for (int64_t q = 0; q < st; q++) {
                P[p++] = anc[depth];
                if (q < u) depth--;
                else anc[++depth] = next_id++;
            }
        }
        free(anc);
        *first = arc[rho];
        found = 1;
#undef STEPS
    }
done:
    free(arc);
    free(lo);
    free(hi);
    free(up);
    return found;
}

/* Build the core strip and the ears into out (the sequence is known realizable). */
static hbl_status build(const ear_state *s, hbl_disk *out, hbl_diag *d)
{
    int k = s->size, start = core_start(s);
    int64_t L = 0;
    int v = start;
    do {
        L += s->val[v] - 2;
        v = s->next[v];
    } while (v != start);
    if (s->val[start] == 1) L = -1; /* the single triangle (1,1,1) */
    if (L > INT32_MAX / 4)
        return hbli_fail(d, HBL_ERR_USAGE, "disk-too-large", 0, 0,
                         "disk.c: boundary valences too large for a triangulation");
    /* walk position -> interior vertex offset; the ring uses position p itself */
    int32_t *P = hbli_malloc(L > 0 ? (size_t)L : 1, sizeof *P);
    if (!P) return hbli_nomem(d, "disk construction");
    int tree = 0;
    if (L >= 2 && L % 2 == 0) {
        tree = tree_plan(s, L, &start, P);
        if (tree < 0) {
            free(P);
            return hbli_nomem(d, "disk construction");
        }
    }
    if (!tree)
        for (int64_t p = 0; p < L; p++) P[p] = (int32_t)p;
    int64_t interior = L < 0 ? 0 : (L == 0 ? 1 : (tree ? L / 2 + 1 : L));
    int64_t core_t = L < 0 ? 1 : (L == 0 ? k : (tree ? k + L : k + 2 * L - 2));
    int64_t total_t = core_t + s->nears;
    out->tri = hbli_malloc((size_t)total_t * 3, sizeof *out->tri);
    if (!out->tri) {
        free(P);
        return hbli_nomem(d, "disk triangulation");
    }
    int32_t *t = out->tri, nt = 0, m = s->m;
    if (L < 0) {
        put_tri(t, &nt, start, s->next[start], s->next[s->next[start]]);
    } else if (L == 0) {
        v = start;
        do {
            put_tri(t, &nt, v, s->next[v], m);
            v = s->next[v];
        } while (v != start);
    } else {
        int64_t a = 0; /* a: first walk position of the current boundary vertex */
        v = start;
        do {
            int w = s->next[v];
            int64_t last = a + s->val[v] - 2;
            for (int64_t p = a; p < last; p++)
                put_tri(t, &nt, v, m + P[(p + 1) % L], m + P[p % L]);
            put_tri(t, &nt, v, w, m + P[last % L]);
            a = last;
            v = w;
        } while (v != start);
        if (!tree) /* the ring's inner L-gon, a fan from its first vertex */
            for (int64_t q = 1; q + 1 < L; q++)
                put_tri(t, &nt, m, (int32_t)(m + q), (int32_t)(m + q + 1));
    }
    free(P);
    /* ears back in reverse order of removal, each on its then-boundary edge (p, q) */
    for (int e = s->nears - 1; e >= 0; e--) {
        int i = s->ears[e];
        put_tri(t, &nt, s->prev[i], i, s->next[i]);
    }
    out->m = m;
    out->nv = (int32_t)(m + interior);
    out->nt = nt;
    return HBL_OK;
}

hbl_status hbli_disk_construct(int m, const int n[], hbl_disk *out, int *realizable,
                               hbl_diag *d)
{
    memset(out, 0, sizeof *out);
    *realizable = 0;
    ear_state s;
    if (ear_state_init(&s, m, n) != 0) return hbli_nomem(d, "disk construction");
    hbl_status st = HBL_OK;
    if (ablate_ears(&s) && core_realizable(&s)) {
        st = build(&s, out, d);
        if (st == HBL_OK) *realizable = 1;
    }
    ear_state_free(&s);
    return st;
}

int hbli_disk_construct_realizable(int m, const int n[])
{
    if (m < 3 || !n) return 0;
    return construct_decide(m, n);
}

/* Beyond the tables, when the ablated core fits them: the table's triangulation of the
 * core (T closest to w minus the ears) with the ears around it. Returns 0 when the core
 * does not fit (the caller then builds the strip). */
static int core_from_tables(const ear_state *s, double w, hbl_disk *out, hbl_status *st,
                            hbl_diag *d)
{
    int k = s->size, c[HBL_DISK_TABLE_MAX_M], val[HBL_DISK_TABLE_MAX_M];
    if (k > HBL_DISK_TABLE_MAX_M) return 0;
    int v = core_start(s);
    for (int j = 0; j < k; j++, v = s->next[v]) {
        c[j] = v;
        val[j] = s->val[v];
    }
    if (!in_table_range(k, val)) return 0;
    hbl_disk core;
    int yes = 0;
    memset(&core, 0, sizeof core);
    *st = table_lookup(k, val, w - s->nears, &core, &yes, d);
    if (*st != HBL_OK) return 1;
    if (!yes) {
        *st = hbli_fail(d, HBL_ERR_INTERNAL, "disk-tables", 0, 0,
                        "disk.c: ablated core on %d vertices realizable by count but absent "
                        "from the tables", k);
        return 1;
    }
    int m = s->m;
    out->tri = hbli_malloc((size_t)(core.nt + s->nears) * 3, sizeof *out->tri);
    if (!out->tri) {
        hbl_disk_free(&core);
        *st = hbli_nomem(d, "disk triangulation");
        return 1;
    }
    int32_t nt = 0;
    /* core boundary j is the caller's c[j]; core interior x becomes m + (x - k) */
    for (int32_t i = 0; i < core.nt; i++) {
        int32_t x[3];
        for (int q = 0; q < 3; q++) {
            int32_t y = core.tri[3 * i + q];
            x[q] = y < k ? c[y] : m + (y - k);
        }
        put_tri(out->tri, &nt, x[0], x[1], x[2]);
    }
    for (int e = s->nears - 1; e >= 0; e--) {
        int i = s->ears[e];
        put_tri(out->tri, &nt, s->prev[i], i, s->next[i]);
    }
    out->m = m;
    out->nv = m + (core.nv - k);
    out->nt = nt;
    hbl_disk_free(&core);
    *st = HBL_OK;
    return 1;
}

/* hbl_disk_lookup beyond the tables: ears, then the tables for a small core or the strip. */
static hbl_status lookup_beyond(int m, const int n[], double w, hbl_disk *out,
                                int *realizable, hbl_diag *d)
{
    ear_state s;
    if (ear_state_init(&s, m, n) != 0) return hbli_nomem(d, "disk construction");
    hbl_status st = HBL_OK;
    if (ablate_ears(&s) && core_realizable(&s)) {
        if (!core_from_tables(&s, w, out, &st, d)) st = build(&s, out, d);
        if (st == HBL_OK) *realizable = 1;
        else hbl_disk_free(out);
    }
    ear_state_free(&s);
    return st;
}

/* ---- public ------------------------------------------------------------------------------ */

int hbl_disk_realizable(int m, const int n[])
{
    if (m < 3 || !n) return 0;
    if (in_table_range(m, n)) return table_find(table_key(m, n, smallest_rotation(m, n))) >= 0;
    return construct_decide(m, n);
}

hbl_status hbl_disk_lookup(int m, const int n[], double w_target, hbl_disk *out,
                           int *realizable, hbl_diag *d)
{
    if (!out || !realizable || !n || m < 3)
        return hbli_fail(d, HBL_ERR_USAGE, "disk-usage", 0, 0,
                         "hbl_disk_lookup: need m >= 3 and non-NULL n, out, realizable "
                         "(m = %d)", m);
    memset(out, 0, sizeof *out);
    *realizable = 0;
    for (int i = 0; i < m; i++)
        if (n[i] < 1) return HBL_OK; /* a boundary vertex is in at least one triangle */
    if (isnan(w_target)) w_target = 0;
    if (in_table_range(m, n)) return table_lookup(m, n, w_target, out, realizable, d);
    return lookup_beyond(m, n, w_target, out, realizable, d);
}

/* ---- chord-free triangulations (N graded layers, DESIGN.md) ---------------------------- */

/* A directed triangle edge x -> y between two boundary vertices that is not the boundary
 * edge x -> x+1 is half of a chord. */
static int tri_has_chord(int m, int nt, const int32_t *tri)
{
    for (int i = 0; i < 3 * nt; i += 3)
        for (int k = 0; k < 3; k++) {
            int32_t x = tri[i + k], y = tri[i + (k + 1) % 3];
            if (x < m && y < m && y != (x + 1) % m) return 1;
        }
    return 0;
}

int hbl_disk_has_chord(const hbl_disk *t)
{
    if (!t || !t->tri) return 0;
    return tri_has_chord(t->m, t->nt, t->tri);
}

/* Table variant v (of a sequence on m boundary vertices) has a chord? Rotation does not
 * change the answer. */
static int variant_has_chord(int m, uint32_t v)
{
    const uint8_t *src = hbli_disk_tri + 3 * (size_t)hbli_disk_var_tri[v];
    int nt = hbli_disk_var_nt[v];
    for (int i = 0; i < 3 * nt; i += 3)
        for (int k = 0; k < 3; k++) {
            int x = src[i + k], y = src[i + (k + 1) % 3];
            if (x < m && y < m && y != (x + 1) % m) return 1;
        }
    return 0;
}

hbl_status hbl_disk_lookup_chord_free(int m, const int n[], double w_target, hbl_disk *out,
                                      int *realizable, hbl_diag *d)
{
    if (!out || !realizable || !n || m < 3)
        return hbli_fail(d, HBL_ERR_USAGE, "disk-usage", 0, 0,
                         "hbl_disk_lookup_chord_free: need m >= 3 and non-NULL n, out, "
                         "realizable (m = %d)", m);
    memset(out, 0, sizeof *out);
    *realizable = 0;
    for (int i = 0; i < m; i++)
        if (n[i] < 2) return HBL_OK; /* an ear is a chord (or, m = 3, the bare triangle) */
    if (isnan(w_target)) w_target = 0;
    if (in_table_range(m, n)) {
        int rot = smallest_rotation(m, n);
        int e = table_find(table_key(m, n, rot));
        if (e < 0) return HBL_OK;
        uint32_t best = UINT32_MAX;
        double bd = HUGE_VAL;
        for (uint32_t v = hbli_disk_var_off[e]; v < hbli_disk_var_off[e + 1]; v++) {
            if (variant_has_chord(m, v)) continue;
            double dv = fabs((double)hbli_disk_var_nt[v] - w_target);
            if (dv < bd) {
                bd = dv;
                best = v;
            }
        }
        if (best != UINT32_MAX) {
            int32_t nt = hbli_disk_var_nt[best];
            out->tri = hbli_malloc((size_t)nt * 3, sizeof *out->tri);
            if (!out->tri) return hbli_nomem(d, "disk triangulation");
            const uint8_t *src = hbli_disk_tri + 3 * (size_t)hbli_disk_var_tri[best];
            for (int32_t k = 0; k < 3 * nt; k++) {
                int32_t x = src[k];
                out->tri[k] = x < m ? (x + rot) % m : x;
            }
            out->m = m;
            out->nv = hbli_disk_var_nv[best];
            out->nt = nt;
            *realizable = 1;
            return HBL_OK;
        }
        /* realizable, but every stored variant has a chord: the strip has none */
    }
    hbl_status st = hbli_disk_construct(m, n, out, realizable, d);
    if (st == HBL_OK && *realizable && hbl_disk_has_chord(out)) {
        hbl_disk_free(out);
        *realizable = 0;
        return hbli_fail(d, HBL_ERR_INTERNAL, "disk-chord", 0, 0,
                         "disk.c: the strip construction on %d boundary vertices (all "
                         "valences >= 2) has a chord", m);
    }
    return st;
}

void hbl_disk_free(hbl_disk *t)
{
    if (!t) return;
    free(t->tri);
    memset(t, 0, sizeof *t);
}
