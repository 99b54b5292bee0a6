/*
 * gen_disk_tables.c -- exhaustive enumerator of simplicial disk triangulations with m = 3..8
 * boundary vertices and boundary valences 1..4 (paper 3.2: "a tabulation of disk
 * triangulations"; the paper used plantri, which we do not have). Writes
 * tables/disk_tables.c and tables/disk_tables.h. Run by `make tables`; never by the build.
 *
 * Usage: gen_disk_tables OUTDIR
 *
 * Method. A disk triangulation is grown by "hole filling": the unfilled part of the disk is
 * a set of holes (simple cycles of vertices). A step takes one directed hole edge (a, b)
 * and places the triangle (a, b, x) on it; x is either a new vertex (the hole grows by
 * one) or another vertex of the same hole (the hole splits in two; both new edges must not
 * exist yet, unless they are hole edges themselves). The edge is chosen by a fixed rule
 * from the current state, so every labelled triangulation is produced by exactly one path:
 * the triangle on the chosen edge is the one the target triangulation has there, and its
 * apex lies in the closed hole, so it is either on the hole or not created yet.
 *
 * The rule always takes the hole edge leaving the smallest boundary vertex that still lies
 * on a hole. The search therefore places exactly the triangles that touch the boundary
 * (the "boundary neighbourhood"), and stops when every boundary star is closed: the
 * boundary valences are then final. Every placed triangle contains a boundary vertex with
 * at most 4 triangles, so the search is finite with no cap on interior vertices: each new
 * vertex is an inner neighbour of a boundary vertex, at most 3 per boundary vertex.
 *
 * What is left are holes whose vertices are all interior. Fact (proved here, checked by
 * the counts the program prints): a triangulation with the fewest triangles for its
 * boundary valences has no interior vertex off the boundary. Proof: let v be interior
 * with no boundary neighbour. If some edge vz satisfies the link condition (v and z have
 * exactly the two common neighbours of the edge's triangles), contracting it removes two
 * triangles, neither with a boundary vertex (their third vertices are neighbours of v), so
 * every boundary valence is unchanged and T drops by 2. Otherwise every edge at v lies on a
 * separating 3-cycle; take one, C, with the fewest vertices inside. The triangle inside C
 * on an edge vu of C has its apex z strictly inside C, and an edge vz on a separating
 * 3-cycle would give a 3-cycle inside C with fewer vertices inside (z is no longer inside):
 * so vz contracts; z is off the boundary too. Hence the minimum is reached by a leaf whose
 * holes can be triangulated without new vertices ("Steiner-free"), and every realizable
 * sequence is found that way. Only such leaves are recorded. The achievable T values are
 * then: T of each Steiner-free leaf, and T + 2k (k >= 1) for each leaf that has a hole
 * (contract deep vertices of any realization back to such a leaf; conversely inserting a
 * degree-3 vertex into a triangle without boundary vertices keeps the valences).
 *
 * Symmetry: a rotation class is found from labellings whose vertex 0 carries the smallest
 * valence (pruned early); the recorded triangulation is rotated to the canonical key
 * (smallest rotation, orientation kept). Reflections are separate keys, found on their own.
 *
 * Output tables (see disk_tables.h for the layout) hold for every realizable canonical
 * sequence the triangulation with the fewest triangles, then one per T = Tmin+2, ..., 12
 * when such T exist. Deterministic: fixed search order, first found wins.
 */
#define _POSIX_C_SOURCE 200809L
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define MAX_M 8
#define MAX_N 4
#define MAXV 64
#define MAXT 128
#define MAXSLOT 160
#define MAXHOLE 40
#define T_VARIANT_MAX 12
#define TSLOTS 80

typedef struct holes {
    int n;                   /* number of holes */
    int start[MAXHOLE + 1];  /* hole h is v[start[h] .. start[h+1]-1] */
    uint8_t v[MAXSLOT];
} holes;

typedef struct tri_list {
    int nt, nv;
    uint8_t t[MAXT][3];
} tri_list;

/* One recorded triangulation per (canonical sequence, T). */
typedef struct seq_rec {
    int found;
    int tmin;
    tri_list *min;                    /* fewest triangles */
    tri_list *exact[T_VARIANT_MAX + 1];   /* first leaf with exactly T */
    tri_list *holey[T_VARIANT_MAX + 1];   /* first leaf with exactly T and a hole */
} seq_rec;

typedef struct search {
    int m;
    int nv;
    uint8_t adj[MAXV][MAXV];
    int cnt[MAXV];
    tri_list tl;
    int64_t nodes, leaves, steiner_free_leaves;
    int max_new_vertices;
    seq_rec *recs; /* indexed by packed key */
} search;

static void die(const char *msg)
{
    fprintf(stderr, "gen_disk_tables: %s\n", msg);
    exit(1);
}

/* Key: valences packed 2 bits each, n_0 in the highest pair, so that numeric order is
 * lexicographic order of the sequence. */
static uint32_t pack_seq(int m, const int *n)
{
    uint32_t k = 0;
    for (int i = 0; i < MAX_M; i++) k = (k << 2) | (uint32_t)(i < m ? n[i] - 1 : 0);
    return ((uint32_t)m << 16) | k;
}

/* Smallest rotation (first one on ties). */
static int canonical_rotation(int m, const int *n)
{
    int best = 0;
    for (int r = 1; r < m; r++) {
        for (int i = 0; i < m; i++) {
            int a = n[(r + i) % m], b = n[(best + i) % m];
            if (a != b) {
                if (a < b) best = r;
                break;
            }
        }
    }
    return best;
}

/* ---- polygon triangulation without new vertices (interval DP) ----------------------- */

/* Can hole c[0..s-1] be triangulated with no new vertex and no edge that already exists
 * (other than its own sides)? Fills choice[i][j] = apex index for interval (i, j). */
static int poly_dp(const search *S, const uint8_t *c, int s, int8_t choice[][MAXSLOT])
{
    static int8_t ok[MAXSLOT][MAXSLOT];
    for (int i = 0; i + 1 < s; i++) ok[i][i + 1] = 1;
    for (int len = 2; len < s; len++) {
        for (int i = 0; i + len < s; i++) {
            int j = i + len;
            ok[i][j] = 0;
            /* the chord (i, j) itself must be free unless it is the closing side */
            if (!(i == 0 && j == s - 1) && S->adj[c[i]][c[j]]) continue;
            for (int k = i + 1; k < j; k++) {
                if (ok[i][k] && ok[k][j]) {
                    ok[i][j] = 1;
                    choice[i][j] = (int8_t)k;
                    break;
                }
            }
        }
    }
    return ok[0][s - 1];
}

static void add_tri(search *S, int a, int b, int c)
{
    if (S->tl.nt >= MAXT) die("too many triangles");
    S->tl.t[S->tl.nt][0] = (uint8_t)a;
    S->tl.t[S->tl.nt][1] = (uint8_t)b;
    S->tl.t[S->tl.nt][2] = (uint8_t)c;
    S->tl.nt++;
    S->cnt[a]++;
    S->cnt[b]++;
    S->cnt[c]++;
}

static void pop_tri(search *S)
{
    S->tl.nt--;
    S->cnt[S->tl.t[S->tl.nt][0]]--;
    S->cnt[S->tl.t[S->tl.nt][1]]--;
    S->cnt[S->tl.t[S->tl.nt][2]]--;
}

static void set_edge(search *S, int a, int b, uint8_t on)
{
    S->adj[a][b] = S->adj[b][a] = on;
}

/* Emit the triangles of interval (i, j) of a DP solution; marks the chords. */
static void poly_emit(search *S, const uint8_t *c, int8_t choice[][MAXSLOT], int i, int j,
                      uint8_t (*chords)[2], int *nchords)
{
    if (j - i < 2) return;
    int k = choice[i][j];
    add_tri(S, c[i], c[k], c[j]);
    if (k - i >= 2) {
        set_edge(S, c[i], c[k], 1);
        chords[*nchords][0] = c[i];
        chords[*nchords][1] = c[k];
        (*nchords)++;
    }
    if (j - k >= 2) {
        set_edge(S, c[k], c[j], 1);
        chords[*nchords][0] = c[k];
        chords[*nchords][1] = c[j];
        (*nchords)++;
    }
    poly_emit(S, c, choice, i, k, chords, nchords);
    poly_emit(S, c, choice, k, j, chords, nchords);
}

/* Exhaustive joint Steiner-free filling, used only when hole-by-hole DP choices collide
 * (two holes sharing two vertices). Returns 1 with the triangles added. */
static int fill_backtrack(search *S, const holes *H)
{
    if (H->n == 0) return 1;
    int8_t choice[MAXSLOT][MAXSLOT];
    for (int h = 0; h < H->n; h++)
        if (!poly_dp(S, H->v + H->start[h], H->start[h + 1] - H->start[h], choice)) return 0;
    const uint8_t *c = H->v + H->start[0];
    int N = H->start[1] - H->start[0];
    for (int j = 2; j < N; j++) {
        int e1 = j == 2, e2 = j == N - 1;
        if ((!e1 && S->adj[c[1]][c[j]]) || (!e2 && S->adj[c[j]][c[0]])) continue;
        holes H2;
        H2.n = 0;
        int w = 0;
        H2.start[0] = 0;
        if (!e1) {
            for (int k = 1; k <= j; k++) H2.v[w++] = c[k];
            H2.start[++H2.n] = w;
        }
        if (!e2) {
            for (int k = j; k < N; k++) H2.v[w++] = c[k];
            H2.v[w++] = c[0];
            H2.start[++H2.n] = w;
        }
        for (int h = 1; h < H->n; h++) {
            for (int k = H->start[h]; k < H->start[h + 1]; k++) H2.v[w++] = H->v[k];
            H2.start[++H2.n] = w;
        }
        add_tri(S, c[0], c[1], c[j]);
        if (!e1) set_edge(S, c[1], c[j], 1);
        if (!e2) set_edge(S, c[j], c[0], 1);
        if (fill_backtrack(S, &H2)) return 1;
        if (!e1) set_edge(S, c[1], c[j], 0);
        if (!e2) set_edge(S, c[j], c[0], 0);
        pop_tri(S);
    }
    return 0;
}

/* Fill every remaining hole without new vertices. Returns 1 (triangles added, chords
 * listed for undo) or 0 (state unchanged). */
static int fill_steiner_free(search *S, const holes *H, uint8_t (*chords)[2], int *nchords)
{
    static int8_t choice[MAXSLOT][MAXSLOT];
    int nt0 = S->tl.nt;
    *nchords = 0;
    for (int h = 0; h < H->n; h++) {
        const uint8_t *c = H->v + H->start[h];
        int s = H->start[h + 1] - H->start[h];
        if (!poly_dp(S, c, s, choice)) goto collide;
        poly_emit(S, c, choice, 0, s - 1, chords, nchords);
    }
    return 1;
collide:
    while (S->tl.nt > nt0) pop_tri(S);
    for (int k = 0; k < *nchords; k++) set_edge(S, chords[k][0], chords[k][1], 0);
    *nchords = 0;
    if (H->n < 2) return 0;
    /* The first hole alone is fine only if DP says so; a failure may come from an
     * earlier hole's chords: retry jointly and exactly. Record chords by diffing adj. */
    uint8_t before[MAXV][MAXV];
    memcpy(before, S->adj, sizeof before);
    if (!fill_backtrack(S, H)) return 0;
    for (int a = 0; a < S->nv; a++)
        for (int b = a + 1; b < S->nv; b++)
            if (S->adj[a][b] && !before[a][b]) {
                chords[*nchords][0] = (uint8_t)a;
                chords[*nchords][1] = (uint8_t)b;
                (*nchords)++;
            }
    return 1;
}

/* ---- recording ------------------------------------------------------------------------ */

static int cmp_tri(const void *pa, const void *pb)
{
    const uint8_t *a = pa, *b = pb;
    for (int i = 0; i < 3; i++)
        if (a[i] != b[i]) return a[i] < b[i] ? -1 : 1;
    return 0;
}

/* Rotate triangle so its smallest vertex comes first (orientation kept); sort list. */
static void normalise(tri_list *t)
{
    for (int i = 0; i < t->nt; i++) {
        uint8_t *x = t->t[i];
        while (x[0] > x[1] || x[0] > x[2]) {
            uint8_t a = x[0];
            x[0] = x[1];
            x[1] = x[2];
            x[2] = a;
        }
    }
    qsort(t->t, (size_t)t->nt, sizeof t->t[0], cmp_tri);
}

static tri_list *copy_rotated(const search *S, int rot)
{
    tri_list *t = malloc(sizeof *t);
    if (!t) die("out of memory");
    int m = S->m;
    t->nt = S->tl.nt;
    t->nv = S->nv;
    /* canonical boundary i is labelled-search vertex (i + rot) mod m */
    for (int i = 0; i < t->nt; i++)
        for (int k = 0; k < 3; k++) {
            int v = S->tl.t[i][k];
            t->t[i][k] = (uint8_t)(v < m ? (v - rot + m) % m : v);
        }
    normalise(t);
    return t;
}

static void record(search *S, int has_hole)
{
    int m = S->m, n[MAX_M];
    for (int i = 0; i < m; i++) n[i] = S->cnt[i];
    int rot = canonical_rotation(m, n);
    int c[MAX_M];
    for (int i = 0; i < m; i++) c[i] = n[(i + rot) % m];
    seq_rec *r = &S->recs[pack_seq(m, c) & 0xFFFFu];
    int T = S->tl.nt;
    if (!r->found || T < r->tmin) {
        free(r->min);
        r->min = copy_rotated(S, rot);
        r->tmin = T;
        r->found = 1;
    }
    if (T <= T_VARIANT_MAX) {
        if (!r->exact[T]) r->exact[T] = copy_rotated(S, rot);
        if (has_hole && !r->holey[T]) r->holey[T] = copy_rotated(S, rot);
    }
}

static void leaf(search *S, const holes *H)
{
    S->leaves++;
    uint8_t chords[MAXT][2];
    int nchords = 0, nt0 = S->tl.nt;
    if (!fill_steiner_free(S, H, chords, &nchords)) return;
    S->steiner_free_leaves++;
    record(S, H->n > 0);
    while (S->tl.nt > nt0) pop_tri(S);
    for (int k = 0; k < nchords; k++) set_edge(S, chords[k][0], chords[k][1], 0);
}

/* ---- the boundary-neighbourhood search --------------------------------------------- */

static void grow(search *S, const holes *H)
{
    S->nodes++;
    int m = S->m, occ[MAX_M] = {0};
    int b = -1, hb = -1, pb = -1;
    for (int h = 0; h < H->n; h++)
        for (int k = H->start[h]; k < H->start[h + 1]; k++) {
            int v = H->v[k];
            if (v < m) {
                occ[v]++;
                if (b < 0 || v < b) {
                    b = v;
                    hb = h;
                    pb = k - H->start[h];
                }
            }
        }
    for (int k = 0; k < m; k++) {
        /* every hole through k still needs a triangle at k */
        if (S->cnt[k] + occ[k] > MAX_N) return;
        /* vertex 0 must carry the smallest valence: a closed k below cnt[0] cannot */
        if (occ[k] == 0 && S->cnt[k] < S->cnt[0]) return;
    }
    if (b < 0) {
        leaf(S, H);
        return;
    }
    const uint8_t *hv = H->v + H->start[hb];
    int N = H->start[hb + 1] - H->start[hb];
    uint8_t c[MAXSLOT];
    for (int i = 0; i < N; i++) c[i] = hv[(pb + i) % N];

    /* apex = a new vertex */
    if (S->nv < MAXV && S->tl.nt < MAXT) {
        int x = S->nv++;
        if (x - m > S->max_new_vertices) S->max_new_vertices = x - m;
        holes H2;
        int w = 0;
        H2.n = 0;
        H2.start[0] = 0;
        for (int h = 0; h < H->n; h++) {
            if (h == hb) {
                H2.v[w++] = c[0];
                H2.v[w++] = (uint8_t)x;
                for (int i = 1; i < N; i++) H2.v[w++] = c[i];
            } else {
                for (int k = H->start[h]; k < H->start[h + 1]; k++) H2.v[w++] = H->v[k];
            }
            H2.start[++H2.n] = w;
        }
        S->cnt[x] = 0;
        add_tri(S, c[0], c[1], x);
        set_edge(S, c[0], x, 1);
        set_edge(S, c[1], x, 1);
        grow(S, &H2);
        set_edge(S, c[0], x, 0);
        set_edge(S, c[1], x, 0);
        pop_tri(S);
        S->nv--;
    }
    /* apex = another vertex of the same hole */
    for (int j = 2; j < N; j++) {
        int e1 = j == 2, e2 = j == N - 1;
        if ((!e1 && S->adj[c[1]][c[j]]) || (!e2 && S->adj[c[j]][c[0]])) continue;
        holes H2;
        int w = 0;
        H2.n = 0;
        H2.start[0] = 0;
        for (int h = 0; h < H->n; h++) {
            if (h == hb) {
                if (!e1) {
                    for (int k = 1; k <= j; k++) H2.v[w++] = c[k];
                    H2.start[++H2.n] = w;
                }
                if (!e2) {
                    for (int k = j; k < N; k++) H2.v[w++] = c[k];
                    H2.v[w++] = c[0];
                    H2.start[++H2.n] = w;
                }
            } else {
                for (int k = H->start[h]; k < H->start[h + 1]; k++) H2.v[w++] = H->v[k];
                H2.start[++H2.n] = w;
            }
        }
        add_tri(S, c[0], c[1], c[j]);
        if (!e1) set_edge(S, c[1], c[j], 1);
        if (!e2) set_edge(S, c[j], c[0], 1);
        grow(S, &H2);
        if (!e1) set_edge(S, c[1], c[j], 0);
        if (!e2) set_edge(S, c[j], c[0], 0);
        pop_tri(S);
    }
}

/* ---- validation (independent of the search) ------------------------------------------- */

/* Is t a simplicial disk with boundary 0..m-1 in this order, all triangles oriented like
 * the boundary, and the given valences? Returns NULL if so, else a reason. */
static const char *validate(const tri_list *t, int m, const int *n)
{
    int nv = t->nv, nt = t->nt;
    static int dir[MAXV][MAXV]; /* directed edge use count */
    memset(dir, 0, sizeof dir);
    int cnt[MAXV] = {0};
    for (int i = 0; i < nt; i++) {
        const uint8_t *x = t->t[i];
        if (x[0] == x[1] || x[1] == x[2] || x[0] == x[2]) return "degenerate triangle";
        for (int k = 0; k < 3; k++) {
            if (x[k] >= nv) return "vertex out of range";
            cnt[x[k]]++;
            if (++dir[x[k]][x[(k + 1) % 3]] > 1) return "directed edge used twice";
        }
    }
    for (int i = 0; i < nt; i++)
        for (int j = i + 1; j < nt; j++) {
            uint8_t a[3], b[3];
            memcpy(a, t->t[i], 3);
            memcpy(b, t->t[j], 3);
            int same = 1;
            for (int k = 0; k < 3; k++)
                if (!memchr(b, a[k], 3)) same = 0;
            if (same) return "repeated triangle";
        }
    int ne = 0;
    for (int a = 0; a < nv; a++)
        for (int b = a + 1; b < nv; b++) {
            int u = dir[a][b] + dir[b][a];
            if (!u) continue;
            ne++;
            int bnd = b == a + 1 && b < m ? 1 : (a == 0 && b == m - 1 ? 1 : 0);
            if (bnd) {
                /* boundary edge k -> k+1 must be used in that direction only */
                int fwd = (b == a + 1) ? dir[a][b] : dir[b][a];
                if (u != 1 || fwd != 1) return "boundary edge not used once forward";
            } else if (dir[a][b] != 1 || dir[b][a] != 1) {
                return "interior edge not in two opposite triangles";
            }
        }
    if (nv - ne + nt != 1) return "Euler characteristic is not 1";
    for (int v = 0; v < nv; v++) {
        if (cnt[v] == 0) return "unused vertex";
        /* the link: successor map around v must be one path (boundary) or one cycle */
        int succ[MAXV], nsucc = 0, start = -1;
        for (int i = 0; i < MAXV; i++) succ[i] = -1;
        for (int i = 0; i < nt; i++)
            for (int k = 0; k < 3; k++)
                if (t->t[i][k] == v) {
                    int p = t->t[i][(k + 1) % 3], q = t->t[i][(k + 2) % 3];
                    if (succ[p] >= 0) return "link not a path or cycle";
                    succ[p] = q;
                    nsucc++;
                }
        if (v < m) start = (v + 1) % m; /* the link path starts at the next boundary vertex */
        else
            for (int i = 0; i < MAXV && start < 0; i++)
                if (succ[i] >= 0) start = i;
        int len = 0, u = start;
        while (u >= 0 && succ[u] >= 0 && len <= nsucc) {
            u = succ[u];
            len++;
            if (v >= m && u == start) break;
        }
        if (len != nsucc) return "link not connected";
        if (v >= m && u != start) return "interior link not a cycle";
        if (v < m && u != (v + m - 1) % m) return "boundary link does not end at previous";
        if (v < m && cnt[v] != n[v]) return "boundary valence mismatch";
    }
    return NULL;
}

/* Add degree-3 vertices into triangles without boundary vertices until nt == target. */
static tri_list *inflate(const tri_list *src, int m, int target)
{
    tri_list *t = malloc(sizeof *t);
    if (!t) die("out of memory");
    *t = *src;
    while (t->nt < target) {
        int i = 0;
        while (i < t->nt && (t->t[i][0] < m || t->t[i][1] < m || t->t[i][2] < m)) i++;
        if (i == t->nt) die("inflate: no interior triangle");
        uint8_t a = t->t[i][0], b = t->t[i][1], c = t->t[i][2], z = (uint8_t)t->nv++;
        t->t[i][0] = a; t->t[i][1] = b; t->t[i][2] = z;
        t->t[t->nt][0] = b; t->t[t->nt][1] = c; t->t[t->nt][2] = z;
        t->nt++;
        t->t[t->nt][0] = c; t->t[t->nt][1] = a; t->t[t->nt][2] = z;
        t->nt++;
    }
    normalise(t);
    return t;
}

/* ---- output ---------------------------------------------------------------------------- */

typedef struct out_entry {
    uint32_t key;
    int nvar;
    const tri_list *var[TSLOTS];
    int var_owned[TSLOTS];
} out_entry;

static uint32_t fnv(uint32_t h, uint32_t x, int bytes)
{
    for (int i = 0; i < bytes; i++) {
        h ^= (x >> (8 * i)) & 0xFFu;
        h *= 16777619u;
    }
    return h;
}

static void unpack(uint32_t key, int *m, int *n)
{
    *m = (int)(key >> 16);
    for (int i = 0; i < MAX_M; i++) n[i] = (int)((key >> (2 * (MAX_M - 1 - i))) & 3u) + 1;
}

int main(int argc, char **argv)
{
    if (argc != 2) die("usage: gen_disk_tables OUTDIR");
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    out_entry *ents = NULL;
    size_t nents = 0, cap = 0;
    int count_m[MAX_M + 1] = {0};
    int hist[MAX_M + 1][MAXV] = {{0}};
    int maxI[MAX_M + 1] = {0};
    search *S = calloc(1, sizeof *S);
    if (!S) die("out of memory");
    printf("m  nodes        leaves       steiner-free  new-vertices(max)  sequences  time(s)\n");
    for (int m = 3; m <= MAX_M; m++) {
        struct timespec a, z;
        clock_gettime(CLOCK_MONOTONIC, &a);
        memset(S, 0, sizeof *S);
        S->m = m;
        S->nv = m;
        S->recs = calloc(65536, sizeof *S->recs);
        if (!S->recs) die("out of memory");
        for (int i = 0; i < m; i++) set_edge(S, i, (i + 1) % m, 1);
        holes H;
        H.n = 1;
        H.start[0] = 0;
        H.start[1] = m;
        for (int i = 0; i < m; i++) H.v[i] = (uint8_t)i;
        grow(S, &H);
        int nseq = 0;
        for (uint32_t k = 0; k < 65536; k++) {
            seq_rec *r = &S->recs[k];
            if (!r->found) continue;
            nseq++;
            uint32_t key = ((uint32_t)m << 16) | k;
            int mm, n[MAX_M];
            unpack(key, &mm, n);
            if (nents == cap) {
                cap = cap ? 2 * cap : 1024;
                ents = realloc(ents, cap * sizeof *ents);
                if (!ents) die("out of memory");
            }
            out_entry *e = &ents[nents++];
            memset(e, 0, sizeof *e);
            e->key = key;
            e->var[e->nvar++] = r->min;
            int I = (r->tmin - m + 2) / 2;
            hist[m][I]++;
            if (I > maxI[m]) maxI[m] = I;
            for (int T = r->tmin + 2; T <= T_VARIANT_MAX; T += 2) {
                if (r->exact[T]) {
                    e->var[e->nvar++] = r->exact[T];
                    continue;
                }
                int Tp = T - 2;
                while (Tp >= r->tmin && !r->holey[Tp]) Tp -= 2;
                if (Tp < r->tmin) continue;
                e->var_owned[e->nvar] = 1;
                e->var[e->nvar++] = inflate(r->holey[Tp], m, T);
            }
            for (int v = 0; v < e->nvar; v++) {
                const char *why = validate(e->var[v], m, n);
                if (why) {
                    fprintf(stderr, "invalid triangulation for key %06x: %s\n", key, why);
                    exit(1);
                }
                if (v && e->var[v]->nt <= e->var[v - 1]->nt) die("variants out of order");
            }
        }
        count_m[m] = nseq;
        clock_gettime(CLOCK_MONOTONIC, &z);
        printf("%d  %-12lld %-12lld %-13lld %-18d %-10d %.2f\n", m, (long long)S->nodes,
               (long long)S->leaves, (long long)S->steiner_free_leaves, S->max_new_vertices,
               nseq, (double)(z.tv_sec - a.tv_sec) + 1e-9 * (double)(z.tv_nsec - a.tv_nsec));
        free(S->recs); /* the tri_lists it points to live on in ents */
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    double secs = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);

    /* Saturation: sequences whose fewest-triangle realization needs I interior vertices. */
    char sat[4096];
    size_t sl = 0;
    for (int m = 3; m <= MAX_M; m++) {
        int cum = 0;
        sl += (size_t)snprintf(sat + sl, sizeof sat - sl, " * m=%d:", m);
        for (int I = 0; I <= maxI[m] + 1; I++) {
            cum += hist[m][I];
            sl += (size_t)snprintf(sat + sl, sizeof sat - sl, " I<=%d:%d", I, cum);
        }
        sl += (size_t)snprintf(sat + sl, sizeof sat - sl,
                               "  (last new at I=%d; structural cap 3m=%d)\n", maxI[m], 3 * m);
    }
    printf("realizable sequences with <= I interior vertices (cumulative):\n%s", sat);

    /* Flatten. Entries come out in key order already (m ascending, then packed valences). */
    size_t nvar = 0, ntri = 0;
    for (size_t i = 0; i < nents; i++) {
        nvar += (size_t)ents[i].nvar;
        for (int v = 0; v < ents[i].nvar; v++) ntri += (size_t)ents[i].var[v]->nt;
    }
    uint32_t h = 2166136261u;
    for (size_t i = 0; i < nents; i++) h = fnv(h, ents[i].key, 4);
    {
        uint32_t off = 0;
        for (size_t i = 0; i < nents; i++) {
            h = fnv(h, off, 4);
            off += (uint32_t)ents[i].nvar;
        }
        h = fnv(h, off, 4);
    }
    {
        uint32_t toff = 0;
        for (size_t i = 0; i < nents; i++)
            for (int v = 0; v < ents[i].nvar; v++) {
                h = fnv(h, (uint32_t)ents[i].var[v]->nt, 1);
                h = fnv(h, (uint32_t)ents[i].var[v]->nv, 1);
                h = fnv(h, toff, 4);
                toff += (uint32_t)ents[i].var[v]->nt;
            }
    }
    for (size_t i = 0; i < nents; i++)
        for (int v = 0; v < ents[i].nvar; v++)
            for (int t = 0; t < ents[i].var[v]->nt; t++)
                for (int k = 0; k < 3; k++) h = fnv(h, ents[i].var[v]->t[t][k], 1);

    char path[4096];
    snprintf(path, sizeof path, "%s/disk_tables.h", argv[1]);
    FILE *f = fopen(path, "w");
    if (!f) die("cannot write disk_tables.h");
    fprintf(f, "/*\n * disk_tables.h -- GENERATED by scripts/gen_disk_tables.c (`make tables`); do not edit.\n");
    fprintf(f, " *\n * Every realizable boundary valence sequence of a simplicial disk triangulation with\n"
               " * m = 3..%d boundary vertices and valences 1..%d (paper 3.2, Prop. 2), found by exhaustive\n"
               " * enumeration (no plantri: our own enumerator, method in the generator's header).\n *\n",
            MAX_M, MAX_N);
    fprintf(f, " * Key: (m << 16) | valences packed 2 bits each as (n_i - 1), n_0 in bits 15..14, unused\n"
               " * pairs 0. The sequence stored is its smallest rotation, orientation kept: a sequence\n"
               " * and its reverse are separate keys. Keys are sorted ascending (binary search).\n *\n"
               " * Layout: entry e has variants hbli_disk_var_off[e] .. hbli_disk_var_off[e+1]-1, sorted\n"
               " * by triangle count; the first has the fewest triangles, the others T = Tmin+2, ..., %d\n"
               " * where they exist. Variant v has hbli_disk_var_nt[v] triangles on hbli_disk_var_nv[v]\n"
               " * vertices (0..m-1 the boundary in order, the rest interior) stored at\n"
               " * hbli_disk_tri[3*hbli_disk_var_tri[v] ...], counter-clockwise like the boundary.\n *\n",
            T_VARIANT_MAX);
    fprintf(f, " * Counts of realizable rotation classes (orientation kept):");
    for (int m = 3; m <= MAX_M; m++) fprintf(f, " m=%d: %d;", m, count_m[m]);
    fprintf(f, "\n * %zu entries, %zu triangulations, %zu triangles.\n *\n", nents, nvar, ntri);
    fprintf(f, " * Completeness: the search places every triangle that touches the boundary with no cap\n"
               " * on interior vertices (each is an inner neighbour of a boundary vertex of valence <= 4),\n"
               " * and a fewest-triangle realization has no interior vertex off the boundary. Cumulative\n"
               " * number of sequences whose fewest-triangle realization has <= I interior vertices:\n%s",
            sat);
    fprintf(f, " *\n * Checksum (FNV-1a 32 over keys (4 bytes LE), var_off (4), per variant nt (1), nv (1),\n"
               " * tri offset (4), then every triangle vertex (1)): 0x%08x\n */\n", h);
    fprintf(f, "#ifndef HBL_DISK_TABLES_H\n#define HBL_DISK_TABLES_H\n\n#include <stdint.h>\n\n");
    fprintf(f, "#define HBLI_DISK_N_ENTRIES %zu\n#define HBLI_DISK_N_VARIANTS %zu\n"
               "#define HBLI_DISK_N_TRIANGLES %zu\n#define HBLI_DISK_CHECKSUM 0x%08xu\n\n",
            nents, nvar, ntri, h);
    fprintf(f, "extern const uint32_t hbli_disk_keys[HBLI_DISK_N_ENTRIES];\n"
               "extern const uint32_t hbli_disk_var_off[HBLI_DISK_N_ENTRIES + 1];\n"
               "extern const uint8_t hbli_disk_var_nt[HBLI_DISK_N_VARIANTS];\n"
               "extern const uint8_t hbli_disk_var_nv[HBLI_DISK_N_VARIANTS];\n"
               "extern const uint32_t hbli_disk_var_tri[HBLI_DISK_N_VARIANTS];\n"
               "extern const uint8_t hbli_disk_tri[3 * HBLI_DISK_N_TRIANGLES];\n\n"
               "#endif\n");
    fclose(f);

    snprintf(path, sizeof path, "%s/disk_tables.c", argv[1]);
    f = fopen(path, "w");
    if (!f) die("cannot write disk_tables.c");
    fprintf(f, "/* disk_tables.c -- GENERATED by scripts/gen_disk_tables.c (`make tables`); do not edit.\n"
               " * Layout, key and checksum: see disk_tables.h. */\n#include \"disk_tables.h\"\n\n");
    fprintf(f, "const uint32_t hbli_disk_keys[HBLI_DISK_N_ENTRIES] = {");
    for (size_t i = 0; i < nents; i++)
        fprintf(f, "%s0x%06x,", i % 10 ? " " : "\n    ", ents[i].key);
    fprintf(f, "\n};\n\nconst uint32_t hbli_disk_var_off[HBLI_DISK_N_ENTRIES + 1] = {");
    {
        uint32_t off = 0;
        for (size_t i = 0; i <= nents; i++) {
            fprintf(f, "%s%u,", i % 12 ? " " : "\n    ", off);
            if (i < nents) off += (uint32_t)ents[i].nvar;
        }
    }
    fprintf(f, "\n};\n\nconst uint8_t hbli_disk_var_nt[HBLI_DISK_N_VARIANTS] = {");
    {
        size_t k = 0;
        for (size_t i = 0; i < nents; i++)
            for (int v = 0; v < ents[i].nvar; v++, k++)
                fprintf(f, "%s%d,", k % 20 ? " " : "\n    ", ents[i].var[v]->nt);
    }
    fprintf(f, "\n};\n\nconst uint8_t hbli_disk_var_nv[HBLI_DISK_N_VARIANTS] = {");
    {
        size_t k = 0;
        for (size_t i = 0; i < nents; i++)
            for (int v = 0; v < ents[i].nvar; v++, k++)
                fprintf(f, "%s%d,", k % 20 ? " " : "\n    ", ents[i].var[v]->nv);
    }
    fprintf(f, "\n};\n\nconst uint32_t hbli_disk_var_tri[HBLI_DISK_N_VARIANTS] = {");
    {
        size_t k = 0;
        uint32_t toff = 0;
        for (size_t i = 0; i < nents; i++)
            for (int v = 0; v < ents[i].nvar; v++, k++) {
                fprintf(f, "%s%u,", k % 12 ? " " : "\n    ", toff);
                toff += (uint32_t)ents[i].var[v]->nt;
            }
    }
    fprintf(f, "\n};\n\nconst uint8_t hbli_disk_tri[3 * HBLI_DISK_N_TRIANGLES] = {\n");
    for (size_t i = 0; i < nents; i++)
        for (int v = 0; v < ents[i].nvar; v++) {
            const tri_list *t = ents[i].var[v];
            fprintf(f, "    /* %06x T=%d */", ents[i].key, t->nt);
            for (int j = 0; j < t->nt; j++)
                fprintf(f, " %d,%d,%d,", t->t[j][0], t->t[j][1], t->t[j][2]);
            fprintf(f, "\n");
        }
    fprintf(f, "};\n");
    fclose(f);

    size_t bytes = nents * 4 + (nents + 1) * 4 + nvar * (1 + 1 + 4) + ntri * 3;
    printf("tables: %zu entries, %zu triangulations, %zu triangles, %zu bytes of arrays\n",
           nents, nvar, ntri, bytes);
    printf("checksum 0x%08x\ngeneration time %.2f s\n", h, secs);
    return 0;
}
