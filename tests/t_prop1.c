/*
 * t_prop1.c -- Proposition 1 (hbl_prop1_realizable) and its reductions (hbli_p1_reduce).
 *
 * The reference is an independent enumerator of simplicial disk triangulations written
 * here: every disk triangulation is shellable, so growing from one triangle by the two
 * shelling steps (glue a triangle with a new vertex on a boundary edge; close a boundary
 * vertex by gluing a triangle on its two boundary edges) reaches all of them. States
 * are deduplicated by a canonical code, and the boundary valences of every state with at
 * most 6 boundary vertices, all <= 4, are recorded.
 */
#include "test.h"

#include "hbl_internal.h"

#include <stdint.h>

/* ---- reference enumerator ------------------------------------------------------------ */

enum { EN_MAXV = 16, EN_MAXT = 24, EN_MAXB = 16, SEQ_M = 6, SEQ_N = 4 };

typedef struct en_state {
    int nv, nt, nb;
    int tri[EN_MAXT][3]; /* counter-clockwise */
    int bnd[EN_MAXB];    /* boundary cycle, counter-clockwise (interior on the left) */
} en_state;

typedef struct en_set {
    uint64_t *keys;
    size_t cap, count;
} en_set;

static int set_insert(en_set *s, uint64_t k)
{
    if (k == 0) k = 1;
    if (2 * (s->count + 1) > s->cap) {
        size_t nc = s->cap ? 2 * s->cap : 1024;
        uint64_t *nk = calloc(nc, sizeof *nk);
        if (!nk) return -1;
        for (size_t i = 0; i < s->cap; i++) {
            if (!s->keys[i]) continue;
            size_t j = (size_t)(s->keys[i] * 0x9E3779B97F4A7C15u >> 20) & (nc - 1);
            while (nk[j]) j = (j + 1) & (nc - 1);
            nk[j] = s->keys[i];
        }
        free(s->keys);
        s->keys = nk;
        s->cap = nc;
    }
    size_t j = (size_t)(k * 0x9E3779B97F4A7C15u >> 20) & (s->cap - 1);
    while (s->keys[j]) {
        if (s->keys[j] == k) return 0;
        j = (j + 1) & (s->cap - 1);
    }
    s->keys[j] = k;
    s->count++;
    return 1;
}

/* third[a][b] = c for each triangle (a, b, c) counter-clockwise, else -1 */
static void en_third(const en_state *s, signed char third[EN_MAXV][EN_MAXV])
{
    memset(third, -1, sizeof(signed char) * EN_MAXV * EN_MAXV);
    for (int t = 0; t < s->nt; t++)
        for (int r = 0; r < 3; r++)
            third[s->tri[t][r]][s->tri[t][(r + 1) % 3]] = (signed char)s->tri[t][(r + 2) % 3];
}

/* Canonical code: relabel by a walk over triangles from boundary edge r, hash the
 * sequence of relabelled triangles; minimum over the starting edges. */
static uint64_t en_code(const en_state *s)
{
    signed char third[EN_MAXV][EN_MAXV];
    en_third(s, third);
    uint64_t best = UINT64_MAX;
    for (int r = 0; r < s->nb; r++) {
        int lab[EN_MAXV], qa[3 * EN_MAXT + 1], qb[3 * EN_MAXT + 1];
        unsigned char seen[EN_MAXV][EN_MAXV] = {{0}};
        for (int v = 0; v < s->nv; v++) lab[v] = -1;
        int nl = 0, qh = 0, qt = 0;
        int a0 = s->bnd[r], b0 = s->bnd[(r + 1) % s->nb];
        lab[a0] = nl++;
        lab[b0] = nl++;
        qa[qt] = a0;
        qb[qt++] = b0;
        uint64_t h = 1469598103934665603u;
        while (qh < qt) {
            int a = qa[qh], b = qb[qh++], c = third[a][b];
            if (c < 0 || seen[a][b]) continue;
            /* mark the triangle through all three of its directed edges */
            seen[a][b] = seen[b][c] = seen[c][a] = 1;
            if (lab[c] < 0) lab[c] = nl++;
            h = (h ^ (uint64_t)(lab[a] * 256 + lab[b] * 16 + lab[c])) * 1099511628211u;
            qa[qt] = b;
            qb[qt++] = a;
            qa[qt] = c;
            qb[qt++] = b;
            qa[qt] = a;
            qb[qt++] = c;
        }
        h = (h ^ (uint64_t)s->nt) * 1099511628211u;
        if (h < best) best = h;
    }
    return best;
}

static int en_edge(const en_state *s, int a, int b)
{
    for (int t = 0; t < s->nt; t++)
        for (int r = 0; r < 3; r++) {
            int x = s->tri[t][r], y = s->tri[t][(r + 1) % 3];
            if ((x == a && y == b) || (x == b && y == a)) return 1;
        }
    return 0;
}

typedef struct en_ctx {
    en_set states;
    unsigned char *real; /* [SEQ_M+1][5^SEQ_M] realizable sequences, index base 5 */
    int max_t, max_b;
    int failed;
} en_ctx;

static size_t seq_index(int m, const int *n)
{
    size_t ix = 0;
    for (int i = 0; i < m; i++) ix = ix * 5 + (size_t)n[i];
    return (size_t)m * 15625u + ix;
}

static void en_record(en_ctx *c, const en_state *s)
{
    if (s->nb > SEQ_M) return;
    int val[EN_MAXV] = {0}, n[SEQ_M];
    for (int t = 0; t < s->nt; t++)
        for (int r = 0; r < 3; r++) val[s->tri[t][r]]++;
    for (int i = 0; i < s->nb; i++) {
        n[i] = val[s->bnd[i]];
        if (n[i] > SEQ_N) return;
    }
    /* existence does not depend on where the cycle starts nor on its direction */
    int m = s->nb, r[SEQ_M];
    for (int rot = 0; rot < m; rot++) {
        for (int i = 0; i < m; i++) r[i] = n[(i + rot) % m];
        c->real[seq_index(m, r)] = 1;
        for (int i = 0; i < m; i++) r[i] = n[(rot + m - i) % m];
        c->real[seq_index(m, r)] = 1;
    }
}

static void en_grow(en_ctx *c, const en_state *s)
{
    int ins = set_insert(&c->states, en_code(s));
    if (ins < 0) c->failed = 1;
    if (ins <= 0) return;
    en_record(c, s);
    if (s->nt >= c->max_t) return;
    /* a final boundary of <= SEQ_M vertices of valence <= SEQ_N must be reachable: each
     * closing step removes one boundary vertex and costs one triangle */
    int left = c->max_t - s->nt, val[EN_MAXV] = {0}, over = 0;
    for (int t = 0; t < s->nt; t++)
        for (int r = 0; r < 3; r++) val[s->tri[t][r]]++;
    for (int i = 0; i < s->nb; i++) over += val[s->bnd[i]] > SEQ_N;
    if (over > left || s->nb - left > SEQ_M) return;
    /* glue a triangle with a new vertex on boundary edge (b_i, b_i+1) */
    if (s->nb < c->max_b && s->nv < EN_MAXV)
        for (int i = 0; i < s->nb; i++) {
            en_state n = *s;
            int a = s->bnd[i], b = s->bnd[(i + 1) % s->nb], w = n.nv++;
            n.tri[n.nt][0] = b;
            n.tri[n.nt][1] = a;
            n.tri[n.nt][2] = w;
            n.nt++;
            n.nb = 0;
            for (int j = 0; j < s->nb; j++) {
                n.bnd[n.nb++] = s->bnd[j];
                if (j == i) n.bnd[n.nb++] = w;
            }
            en_grow(c, &n);
        }
    /* close boundary vertex b_i: triangle (b_i+1, b_i, b_i-1), new edge b_i-1 -- b_i+1 */
    if (s->nb > 3)
        for (int i = 0; i < s->nb; i++) {
            int p = s->bnd[(i + s->nb - 1) % s->nb], v = s->bnd[i], q = s->bnd[(i + 1) % s->nb];
            if (en_edge(s, p, q)) continue; /* would not be simplicial */
            en_state n = *s;
            n.tri[n.nt][0] = q;
            n.tri[n.nt][1] = v;
            n.tri[n.nt][2] = p;
            n.nt++;
            n.nb = 0;
            for (int j = 0; j < s->nb; j++)
                if (j != i) n.bnd[n.nb++] = s->bnd[j];
            en_grow(c, &n);
        }
}

static unsigned char *enumerate_realizable(int max_t, int max_b)
{
    en_ctx c = {0};
    c.real = calloc((size_t)(SEQ_M + 1) * 15625u, 1);
    if (!c.real) return NULL;
    c.max_t = max_t;
    c.max_b = max_b;
    en_state s0 = {0};
    s0.nv = 3;
    s0.nt = 1;
    s0.nb = 3;
    for (int i = 0; i < 3; i++) s0.tri[0][i] = s0.bnd[i] = i;
    en_grow(&c, &s0);
    free(c.states.keys);
    if (c.failed) {
        free(c.real);
        return NULL;
    }
    return c.real;
}

/* ---- tests ----------------------------------------------------------------------------- */

TEST(paper_cases)
{
    struct {
        int m, n[5], yes;
    } cases[] = {
        {4, {1, 1, 1, 1}, 0}, {4, {1, 2, 1, 2}, 1}, {4, {1, 2, 2, 2}, 0},
        {4, {1, 3, 2, 3}, 1}, {4, {2, 2, 2, 2}, 1}, {5, {1, 2, 1, 2, 2}, 0},
        {5, {1, 3, 1, 2, 2}, 1}, {3, {1, 1, 1}, 1},  {3, {2, 2, 2}, 1},
        {3, {1, 2, 2}, 0},       {3, {2, 2, 3}, 0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++)
        CHECKF(hbl_prop1_realizable(cases[i].m, cases[i].n) == cases[i].yes, "case %zu", i);
    int zero[4] = {0, 2, 2, 2};
    CHECK(hbl_prop1_realizable(4, zero) == 0);
    CHECK(hbl_prop1_realizable(2, zero) == 0);
}

/* Proposition 2 of the paper: Prop. 1 is exact for m <= 6 and n <= 4. Checked here
 * against the reference enumerator on every sequence. */
TEST(matches_enumerated_triangulations)
{
    unsigned char *real = enumerate_realizable(16, 8);
    if (!real) {
        CHECKF(0, "enumeration out of memory");
        return;
    }
    int bad_nec = 0, bad_suf = 0, n_real = 0;
    for (int m = 3; m <= SEQ_M; m++) {
        int n[SEQ_M], total = 1;
        for (int i = 0; i < m; i++) total *= 4;
        for (int code = 0; code < total; code++) {
            int c = code;
            for (int i = 0; i < m; i++) {
                n[i] = c % 4 + 1;
                c /= 4;
            }
            int ref = real[seq_index(m, n)];
            int p1 = hbl_prop1_realizable(m, n);
            n_real += ref;
            if (ref && !p1 && bad_nec++ < 5)
                printf("  triangulation exists but Prop.1 says no: m=%d %d%d%d%d%d%d\n", m,
                       n[0], n[1], n[2], m > 3 ? n[3] : 0, m > 4 ? n[4] : 0, m > 5 ? n[5] : 0);
            if (!ref && p1 && bad_suf++ < 5)
                printf("  Prop.1 says yes, none enumerated: m=%d %d%d%d%d%d%d\n", m, n[0], n[1],
                       n[2], m > 3 ? n[3] : 0, m > 4 ? n[4] : 0, m > 5 ? n[5] : 0);
        }
    }
    CHECK(bad_nec == 0);
    CHECK(bad_suf == 0);
    CHECK(n_real > 100); /* the enumerator found something substantial */
    free(real);
}

/* Reductions: for a full assignment inside the domains, "every guarded body whose guard
 * holds is true" must equal hbl_prop1_realizable. */
static int reductions_accept(const hbli_p1_reductions *r, const int *n)
{
    for (int64_t e = 0; e < r->count; e++) {
        int guard = 1;
        for (int64_t j = r->g_off[e]; j < r->g_off[e + 1]; j++)
            if (n[r->g_pos[j]] != r->g_val[j]) guard = 0;
        if (!guard) continue;
        int k = r->k[e], n1 = 0, n2 = 0;
        for (int64_t j = r->r_off[e]; j < r->r_off[e + 1]; j++) {
            int s = n[r->r_pos[j]] + r->r_shift[j];
            if (s <= 0) return 0;
            n1 += s == 1;
            n2 += s == 2;
        }
        if (n2 == k - 1) return 0;
        if (k == 3 && n1 != 0 && n1 != 3) return 0;
    }
    return 1;
}

TEST(reductions_match_realizable)
{
    uint64_t seed = 12345;
    int bad = 0, checked = 0;
    for (int m = 3; m <= 8; m++) {
        for (int trial = 0; trial < 12; trial++) {
            int lo[8], hi[8];
            for (int i = 0; i < m; i++) {
                seed = seed * 6364136223846793005u + 1442695040888963407u;
                int r = (int)(seed >> 33);
                lo[i] = 1 + r % 4;
                hi[i] = lo[i] + (r / 4) % (5 - lo[i]);
                if (trial == 0) {
                    lo[i] = 1;
                    hi[i] = 4;
                }
            }
            hbli_p1_reductions red;
            if (hbli_p1_reduce(m, lo, hi, &red) != 0) {
                CHECKF(0, "reduce failed");
                continue;
            }
            CHECK(red.count >= 1 && red.n_guard[0] == 0 && red.k[0] == m);
            int n[8];
            for (int i = 0; i < m; i++) n[i] = lo[i];
            for (;;) {
                checked++;
                if (reductions_accept(&red, n) != hbl_prop1_realizable(m, n)) bad++;
                int i = 0;
                while (i < m && n[i] == hi[i]) n[i] = lo[i], i++;
                if (i == m) break;
                n[i]++;
            }
            hbli_p1_reductions_free(&red);
        }
    }
    CHECKF(bad == 0, "%d of %d assignments disagree", bad, checked);
    CHECK(checked > 10000);
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    RUN(paper_cases);
    RUN(matches_enumerated_triangulations);
    RUN(reductions_match_realizable);
    TEST_MAIN_END();
}
