/*
 * t_disk.c -- disk-triangulation tables, lookup and the construction beyond the tables
 * (paper 3.1-3.3, Prop. 1 and 2). Every triangulation checked here goes through an
 * independent validator (links, boundary cycle, Euler characteristic, repeated edges and
 * triangles, valences), and the tables' sequence set is compared with a separate
 * brute-force enumerator for small m.
 */
#include "test.h"

#include "disk_tables.h"
#include "hbl_internal.h"

#include <stdint.h>

#define MAXM_TEST 12

/* ---- independent validator -------------------------------------------------------------- */

/* NULL if t is a simplicial disk whose boundary is 0..m-1 in this order, with every
 * triangle oriented like the boundary and boundary valences n[]; else the reason. */
static const char *disk_check(const hbl_disk *t, int m, const int n[])
{
    static char why[256];
    int nv = t->nv, nt = t->nt;
    if (t->m != m) return "wrong m";
    if (nv < m || nt < 1 || !t->tri) return "empty";
    int *dir = calloc((size_t)nv * (size_t)nv, sizeof *dir);
    int *cnt = calloc((size_t)nv, sizeof *cnt);
    int *succ = malloc((size_t)nv * sizeof *succ);
    const char *res = NULL;
    if (!dir || !cnt || !succ) {
        res = "out of memory";
        goto out;
    }
    for (int i = 0; i < nt && !res; i++) {
        const int32_t *x = t->tri + 3 * i;
        for (int k = 0; k < 3; k++)
            if (x[k] < 0 || x[k] >= nv) res = "vertex id out of range";
        if (res) break;
        if (x[0] == x[1] || x[1] == x[2] || x[0] == x[2]) res = "degenerate triangle";
        for (int k = 0; k < 3 && !res; k++) {
            cnt[x[k]]++;
            if (++dir[x[k] * nv + x[(k + 1) % 3]] > 1) res = "directed edge in two triangles";
        }
    }
    if (res) goto out;
    /* a repeated triangle (same vertex set) would need its three edges each used in
     * two triangles of the same orientation or in a third one; check directly anyway */
    for (int i = 0; i < nt && !res; i++)
        for (int j = i + 1; j < nt && !res; j++) {
            int same = 0;
            for (int a = 0; a < 3; a++)
                for (int b = 0; b < 3; b++) same += t->tri[3 * i + a] == t->tri[3 * j + b];
            if (same == 3) res = "repeated triangle";
        }
    if (res) goto out;
    int ne = 0;
    for (int a = 0; a < nv && !res; a++)
        for (int b = a + 1; b < nv && !res; b++) {
            int ab = dir[a * nv + b], ba = dir[b * nv + a];
            if (!ab && !ba) continue;
            ne++;
            int fwd_bnd = (b < m && b == a + 1) || (a == 0 && b == m - 1);
            if (fwd_bnd) {
                int fwd = b == a + 1 ? ab : ba, bwd = b == a + 1 ? ba : ab;
                if (fwd != 1 || bwd != 0) res = "boundary edge not used once, forward";
            } else if (ab != 1 || ba != 1) {
                snprintf(why, sizeof why, "edge %d-%d not in two opposite triangles", a, b);
                res = why;
            }
        }
    if (res) goto out;
    for (int k = 0; k < m && !res; k++)
        if (!dir[k * nv + (k + 1) % m]) res = "boundary edge missing";
    if (!res && nv - ne + nt != 1) res = "Euler characteristic is not 1";
    for (int v = 0; v < nv && !res; v++) {
        if (!cnt[v]) {
            res = "unused vertex";
            break;
        }
        for (int i = 0; i < nv; i++) succ[i] = -1;
        for (int i = 0; i < nt; i++)
            for (int k = 0; k < 3; k++)
                if (t->tri[3 * i + k] == v) succ[t->tri[3 * i + (k + 1) % 3]] =
                    t->tri[3 * i + (k + 2) % 3];
        int start = v < m ? (v + 1) % m : -1;
        if (start < 0)
            for (int i = 0; i < nv && start < 0; i++)
                if (succ[i] >= 0) start = i;
        int len = 0, u = start;
        while (succ[u] >= 0 && len <= cnt[v]) {
            u = succ[u];
            len++;
            if (u == start) break;
        }
        if (len != cnt[v]) res = "link is not one path or cycle";
        else if (v >= m && u != start) res = "interior vertex link is not a cycle";
        else if (v < m && u != (v + m - 1) % m) res = "boundary link does not end at the previous vertex";
        else if (v < m && cnt[v] != n[v]) {
            snprintf(why, sizeof why, "vertex %d has %d triangles, wanted %d", v, cnt[v], n[v]);
            res = why;
        }
    }
    if (!res && nt != m + 2 * (nv - m) - 2) res = "T != m + 2I - 2";
out:
    free(dir);
    free(cnt);
    free(succ);
    return res;
}

/* The validator itself must reject broken triangulations, or every test above is void. */
TEST(validator_rejects_broken_disks)
{
    /* the wheel on 4: centre 4 */
    int32_t good[12] = {0, 1, 4, 1, 2, 4, 2, 3, 4, 3, 0, 4};
    int n[4] = {2, 2, 2, 2};
    int32_t b[16];
    hbl_disk t = {4, 5, 4, b};
    memcpy(b, good, sizeof good);
    CHECK(disk_check(&t, 4, n) == NULL);
    int wrong[4] = {2, 2, 2, 3};
    CHECK(disk_check(&t, 4, wrong) != NULL);               /* valence */
    b[0] = 1, b[1] = 0;                                     /* one triangle flipped */
    CHECK(disk_check(&t, 4, n) != NULL);
    memcpy(b, good, sizeof good);
    b[2] = 2;                                               /* (0,1,2): 0-2 a chord, 4 off */
    CHECK(disk_check(&t, 4, n) != NULL);
    memcpy(b, good, sizeof good);
    t.nv = 6;                                               /* an unused vertex */
    CHECK(disk_check(&t, 4, n) != NULL);
    t.nv = 5;
    /* the octahedron, a sphere: its boundary edges are used in both directions */
    int32_t sph[24] = {0, 1, 4, 1, 2, 4, 2, 3, 4, 3, 0, 4, 1, 0, 5, 2, 1, 5, 3, 2, 5, 0, 3, 5};
    hbl_disk s6 = {4, 6, 8, sph};
    int n4[4] = {4, 4, 4, 4};
    CHECK(disk_check(&s6, 4, n4) != NULL);
    /* a bow-tie: two triangles meeting only at vertex 0, boundary edges 2-3, 4-0 absent */
    int32_t bow[6] = {0, 1, 2, 0, 3, 4};
    hbl_disk bt = {5, 5, 2, bow};
    int n5[5] = {2, 1, 1, 1, 1};
    CHECK(disk_check(&bt, 5, n5) != NULL);
}

/* ---- helpers ---------------------------------------------------------------------------- */

static void key_unpack(uint32_t key, int *m, int n[8])
{
    *m = (int)(key >> 16);
    for (int i = 0; i < 8; i++) n[i] = (int)((key >> (2 * (7 - i))) & 3u) + 1;
}

static int smallest_rot(int m, const int *n)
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

static uint32_t key_of(int m, const int *n)
{
    int r = smallest_rot(m, n);
    uint32_t k = 0;
    for (int i = 0; i < 8; i++) k = (k << 2) | (uint32_t)(i < m ? n[(r + i) % m] - 1 : 0);
    return ((uint32_t)m << 16) | k;
}

static int table_has(uint32_t key)
{
    for (int lo = 0, hi = HBLI_DISK_N_ENTRIES - 1; lo <= hi;) {
        int mid = (lo + hi) / 2;
        if (hbli_disk_keys[mid] == key) return mid;
        if (hbli_disk_keys[mid] < key) lo = mid + 1;
        else hi = mid - 1;
    }
    return -1;
}

static hbl_disk variant_as_disk(int m, uint32_t v, int32_t *buf)
{
    hbl_disk t = {m, hbli_disk_var_nv[v], hbli_disk_var_nt[v], buf};
    for (int k = 0; k < 3 * t.nt; k++) buf[k] = hbli_disk_tri[3 * hbli_disk_var_tri[v] + (uint32_t)k];
    return t;
}

/* Next sequence of [1..top]^m in lexicographic order; 0 after the last. */
static int next_seq(int m, int *n, int top)
{
    for (int i = m - 1; i >= 0; i--) {
        if (n[i] < top) {
            n[i]++;
            return 1;
        }
        n[i] = 1;
    }
    return 0;
}

static int is_canonical(int m, const int *n) { return smallest_rot(m, n) == 0; }

/* ---- tables ------------------------------------------------------------------------------ */

static uint32_t fnv(uint32_t h, uint32_t x, int bytes)
{
    for (int i = 0; i < bytes; i++) {
        h ^= (x >> (8 * i)) & 0xFFu;
        h *= 16777619u;
    }
    return h;
}

TEST(tables_checksum)
{
    uint32_t h = 2166136261u;
    for (int i = 0; i < HBLI_DISK_N_ENTRIES; i++) h = fnv(h, hbli_disk_keys[i], 4);
    for (int i = 0; i <= HBLI_DISK_N_ENTRIES; i++) h = fnv(h, hbli_disk_var_off[i], 4);
    for (int v = 0; v < HBLI_DISK_N_VARIANTS; v++) {
        h = fnv(h, hbli_disk_var_nt[v], 1);
        h = fnv(h, hbli_disk_var_nv[v], 1);
        h = fnv(h, hbli_disk_var_tri[v], 4);
    }
    for (int k = 0; k < 3 * HBLI_DISK_N_TRIANGLES; k++) h = fnv(h, hbli_disk_tri[k], 1);
    CHECKF(h == HBLI_DISK_CHECKSUM, "checksum 0x%08x, header says 0x%08x", h,
           (unsigned)HBLI_DISK_CHECKSUM);
    /* README states the same number */
    FILE *f = fopen("tables/README", "r");
    if (!f) {
        CHECKF(0, "tables/README missing");
        return;
    }
    char buf[8192];
    size_t len = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[len] = '\0';
    char want[32];
    snprintf(want, sizeof want, "0x%08x", h);
    CHECKF(strstr(buf, want) != NULL, "tables/README does not mention checksum %s", want);
}

TEST(every_stored_triangulation_is_a_disk)
{
    static int32_t buf[3 * 256];
    int bad = 0;
    for (int e = 0; e < HBLI_DISK_N_ENTRIES; e++) {
        int m, n[8];
        key_unpack(hbli_disk_keys[e], &m, n);
        CHECK(m >= 3 && m <= HBL_DISK_TABLE_MAX_M);
        CHECKF(is_canonical(m, n), "key %06x is not its smallest rotation", hbli_disk_keys[e]);
        for (int k = m; k < 8; k++) CHECK(n[k] == 1); /* unused pairs are zero */
        if (e) CHECK(hbli_disk_keys[e - 1] < hbli_disk_keys[e]);
        CHECK(hbli_disk_var_off[e] < hbli_disk_var_off[e + 1]);
        int prev_t = 0;
        for (uint32_t v = hbli_disk_var_off[e]; v < hbli_disk_var_off[e + 1]; v++) {
            hbl_disk t = variant_as_disk(m, v, buf);
            const char *why = disk_check(&t, m, n);
            if (why && bad++ < 5) CHECKF(0, "key %06x T=%d: %s", hbli_disk_keys[e], t.nt, why);
            if (v > hbli_disk_var_off[e]) {
                CHECK(t.nt > prev_t); /* sorted, same parity */
                CHECK((t.nt - prev_t) % 2 == 0);
                CHECK(t.nt <= 12);
            }
            prev_t = t.nt;
        }
    }
    CHECK(bad == 0);
    CHECK(hbli_disk_var_off[HBLI_DISK_N_ENTRIES] == HBLI_DISK_N_VARIANTS);
}

TEST(tables_closed_under_reflection)
{
    for (int e = 0; e < HBLI_DISK_N_ENTRIES; e++) {
        int m, n[8], r[8];
        key_unpack(hbli_disk_keys[e], &m, n);
        for (int i = 0; i < m; i++) r[i] = n[m - 1 - i];
        CHECKF(table_has(key_of(m, r)) >= 0, "reverse of %06x missing", hbli_disk_keys[e]);
    }
}

TEST(paper_cases)
{
    static const struct {
        int m, n[5], yes;
    } cases[] = {
        {4, {1, 1, 1, 1}, 0}, {4, {1, 2, 1, 2}, 1}, {4, {1, 2, 2, 2}, 0},
        {4, {1, 3, 2, 3}, 1}, {4, {2, 2, 2, 2}, 1}, {5, {1, 2, 1, 2, 2}, 0},
        {5, {1, 3, 1, 2, 2}, 1}, {3, {1, 1, 1}, 1},  {3, {2, 2, 3}, 0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        int m = cases[i].m;
        const int *n = cases[i].n;
        CHECKF(hbl_disk_realizable(m, n) == cases[i].yes, "case %zu", i);
        CHECKF((table_has(key_of(m, n)) >= 0) == cases[i].yes, "table, case %zu", i);
        CHECKF(hbli_disk_construct_realizable(m, n) == cases[i].yes, "construction, case %zu", i);
    }
    /* all-2 has exactly one triangulation, the wheel: T = m */
    int two[8] = {2, 2, 2, 2, 2, 2, 2, 2};
    for (int m = 3; m <= 8; m++) {
        int e = table_has(key_of(m, two));
        CHECK(e >= 0 && hbli_disk_var_off[e + 1] - hbli_disk_var_off[e] == 1);
        CHECK(e >= 0 && hbli_disk_var_nt[hbli_disk_var_off[e]] == m);
    }
}

TEST(counts_per_m)
{
    /* printed for the record; the paper lists no totals to compare with */
    int count[9] = {0};
    for (int e = 0; e < HBLI_DISK_N_ENTRIES; e++) count[hbli_disk_keys[e] >> 16]++;
    printf("realizable rotation classes (orientation kept):");
    for (int m = 3; m <= 8; m++) printf(" m=%d:%d", m, count[m]);
    printf("\n");
    /* the same numbers by brute force over all sequences and the construction's test */
    for (int m = 3; m <= 8; m++) {
        int n[8], c = 0;
        for (int i = 0; i < m; i++) n[i] = 1;
        do {
            if (is_canonical(m, n) && hbli_disk_construct_realizable(m, n)) c++;
        } while (next_seq(m, n, 4));
        CHECKF(c == count[m], "m=%d: construction says %d, tables %d", m, c, count[m]);
    }
}

/* ---- an independent brute-force enumerator for small m ------------------------------------ */

/* Plain hole filling: always the first edge of the first hole, apex new or on the hole,
 * at most `cap` interior vertices, boundary valences <= 4. No other pruning, so it finds
 * every triangulation within the cap; its sequence set and minimum T must agree with the
 * tables for the sequences whose minimum needs <= cap interior vertices. */
typedef struct bf {
    int m, nv, cap;
    unsigned char adj[24][24];
    int cnt[24], nt;
    int *min_t;         /* [65536] by key low bits, 0 = not found */
    unsigned *t_mask;   /* [65536] bit T set when a triangulation with T <= 12 exists */
} bf;

static void bf_fill(bf *B, const unsigned char *hv, const int *hs, int nh)
{
    if (nh == 0) {
        for (int k = 0; k < B->m; k++)
            if (B->cnt[k] > 4) return;
        uint32_t key = key_of(B->m, B->cnt) & 0xFFFFu;
        if (!B->min_t[key] || B->nt < B->min_t[key]) B->min_t[key] = B->nt;
        if (B->nt <= 12) B->t_mask[key] |= 1u << B->nt;
        return;
    }
    unsigned char c[32], nvbuf[64];
    int N = hs[1] - hs[0];
    memcpy(c, hv, (size_t)N);
    int rest = hs[nh] - hs[1];
    int nhs[20];
    /* apex new */
    if (B->nv - B->m < B->cap) {
        int x = B->nv++;
        B->cnt[x] = 0;
        B->cnt[c[0]]++, B->cnt[c[1]]++, B->cnt[x]++, B->nt++;
        if ((c[0] >= B->m || B->cnt[c[0]] <= 4) && (c[1] >= B->m || B->cnt[c[1]] <= 4)) {
            B->adj[c[0]][x] = B->adj[x][c[0]] = B->adj[c[1]][x] = B->adj[x][c[1]] = 1;
            int w = 0;
            nvbuf[w++] = c[0];
            nvbuf[w++] = (unsigned char)x;
            for (int i = 1; i < N; i++) nvbuf[w++] = c[i];
            memcpy(nvbuf + w, hv + N, (size_t)rest);
            nhs[0] = 0;
            for (int h = 0; h < nh; h++) nhs[h + 1] = hs[h + 1] - hs[0] + 1;
            bf_fill(B, nvbuf, nhs, nh);
            B->adj[c[0]][x] = B->adj[x][c[0]] = B->adj[c[1]][x] = B->adj[x][c[1]] = 0;
        }
        B->cnt[c[0]]--, B->cnt[c[1]]--, B->nt--;
        B->nv--;
    }
    for (int j = 2; j < N; j++) {
        int e1 = j == 2, e2 = j == N - 1;
        if ((!e1 && B->adj[c[1]][c[j]]) || (!e2 && B->adj[c[j]][c[0]])) continue;
        B->cnt[c[0]]++, B->cnt[c[1]]++, B->cnt[c[j]]++, B->nt++;
        int okv = 1;
        for (int k = 0; k < 3; k++) {
            int v = k == 0 ? c[0] : k == 1 ? c[1] : c[j];
            if (v < B->m && B->cnt[v] > 4) okv = 0;
        }
        if (okv) {
            if (!e1) B->adj[c[1]][c[j]] = B->adj[c[j]][c[1]] = 1;
            if (!e2) B->adj[c[j]][c[0]] = B->adj[c[0]][c[j]] = 1;
            int w = 0, h2 = 0;
            nhs[0] = 0;
            if (!e1) {
                for (int k = 1; k <= j; k++) nvbuf[w++] = c[k];
                nhs[++h2] = w;
            }
            if (!e2) {
                for (int k = j; k < N; k++) nvbuf[w++] = c[k];
                nvbuf[w++] = c[0];
                nhs[++h2] = w;
            }
            for (int h = 1; h < nh; h++) {
                for (int k = hs[h]; k < hs[h + 1]; k++) nvbuf[w++] = hv[k - hs[0]];
                nhs[++h2] = w;
            }
            bf_fill(B, nvbuf, nhs, h2);
            if (!e1) B->adj[c[1]][c[j]] = B->adj[c[j]][c[1]] = 0;
            if (!e2) B->adj[c[j]][c[0]] = B->adj[c[0]][c[j]] = 0;
        }
        B->cnt[c[0]]--, B->cnt[c[1]]--, B->cnt[c[j]]--, B->nt--;
    }
}

TEST(tables_match_brute_force_small_m)
{
    static const int caps[] = {0, 0, 0, 5, 5, 6, 6, 7, 7};
    for (int m = 3; m <= 8; m++) {
        bf *B = calloc(1, sizeof *B);
        B->min_t = calloc(65536, sizeof *B->min_t);
        B->t_mask = calloc(65536, sizeof *B->t_mask);
        B->m = B->nv = m;
        B->cap = caps[m];
        for (int i = 0; i < m; i++) B->adj[i][(i + 1) % m] = B->adj[(i + 1) % m][i] = 1;
        unsigned char hv[8] = {0, 1, 2, 3, 4, 5, 6, 7}; /* (hv[i] = i for the m used) */
        int hs[2] = {0, m};
        bf_fill(B, hv, hs, 1);
        int agree = 0, beyond = 0;
        for (int e = 0; e < HBLI_DISK_N_ENTRIES; e++) {
            if ((int)(hbli_disk_keys[e] >> 16) != m) continue;
            int tmin = hbli_disk_var_nt[hbli_disk_var_off[e]];
            int imin = (tmin - m + 2) / 2;
            int got = B->min_t[hbli_disk_keys[e] & 0xFFFFu];
            if (imin <= B->cap) {
                CHECKF(got == tmin, "m=%d key %06x: brute force T=%d, table T=%d", m,
                       hbli_disk_keys[e], got, tmin);
                agree++;
            } else {
                CHECKF(got == 0, "m=%d key %06x: brute force found T=%d below table's %d", m,
                       hbli_disk_keys[e], got, tmin);
                beyond++;
            }
            /* T <= 12 needs at most 5 interior vertices (T = m + 2I - 2): within every
             * cap here, so the stored variants must be exactly the counts that exist */
            unsigned stored = 0;
            for (uint32_t v = hbli_disk_var_off[e]; v < hbli_disk_var_off[e + 1]; v++)
                if (hbli_disk_var_nt[v] <= 12) stored |= 1u << hbli_disk_var_nt[v];
            CHECKF(stored == B->t_mask[hbli_disk_keys[e] & 0xFFFFu],
                   "m=%d key %06x: variants T mask %#x, brute force %#x", m, hbli_disk_keys[e],
                   stored, B->t_mask[hbli_disk_keys[e] & 0xFFFFu]);
            B->min_t[hbli_disk_keys[e] & 0xFFFFu] = -1;
        }
        for (int k = 0; k < 65536; k++)
            CHECKF(B->min_t[k] <= 0, "m=%d: brute force found %04x, not in the tables", m, k);
        printf("m=%d brute force (<= %d interior vertices): %d sequences agree, %d need more\n",
               m, B->cap, agree, beyond);
        free(B->min_t);
        free(B->t_mask);
        free(B);
    }
}

/* ---- construction ------------------------------------------------------------------------ */

static int last_construct_t; /* T of the last successful construct_and_check */

static int construct_and_check(int m, const int *n, int *bad)
{
    hbl_disk t;
    int yes = -1;
    hbl_diag d = {0};
    hbl_status st = hbli_disk_construct(m, n, &t, &yes, &d);
    if (st != HBL_OK) {
        if ((*bad)++ < 5) CHECKF(0, "construct failed: %s", d.message);
        return -1;
    }
    if (yes) {
        last_construct_t = t.nt;
        const char *why = disk_check(&t, m, n);
        if (why && (*bad)++ < 5) {
            char s[256];
            int w = 0;
            for (int i = 0; i < m; i++) w += snprintf(s + w, sizeof s - (size_t)w, "%d,", n[i]);
            CHECKF(0, "construction for %s: %s", s, why);
        }
    } else if (t.tri || t.nt) {
        if ((*bad)++ < 5) CHECKF(0, "not realizable but a triangulation returned");
    }
    hbl_disk_free(&t);
    return yes;
}

TEST(construction_matches_tables_and_is_valid)
{
    int bad = 0;
    for (int m = 3; m <= 8; m++) {
        int n[8], at_min = 0, yes_count = 0;
        for (int i = 0; i < m; i++) n[i] = 1;
        do {
            int yes = construct_and_check(m, n, &bad);
            int e = table_has(key_of(m, n));
            if (yes != (e >= 0) && bad++ < 5)
                CHECKF(0, "m=%d key %06x: construction %d, tables %d", m, key_of(m, n), yes, e >= 0);
            if (yes == 1 && e >= 0) {
                /* the tables hold the fewest triangles: the construction cannot beat them */
                int tmin = hbli_disk_var_nt[hbli_disk_var_off[e]];
                if (last_construct_t < tmin && bad++ < 5)
                    CHECKF(0, "m=%d key %06x: construction T=%d below table minimum %d", m,
                           key_of(m, n), last_construct_t, tmin);
                at_min += last_construct_t == tmin;
                yes_count++;
            }
        } while (next_seq(m, n, 4));
        printf("m=%d: construction reaches the table minimum T for %d of %d sequences\n", m,
               at_min, yes_count);
    }
    CHECK(bad == 0);
}

TEST(construction_beyond_tables)
{
    int bad = 0;
    for (int m = 9; m <= 10; m++) {
        int n[10], yes_count = 0, total = 0;
        for (int i = 0; i < m; i++) n[i] = 1;
        do {
            if (!is_canonical(m, n)) continue;
            total++;
            yes_count += construct_and_check(m, n, &bad) == 1;
        } while (next_seq(m, n, 4));
        printf("m=%d: %d of %d rotation classes in [1..4]^m realizable (construction)\n", m,
               yes_count, total);
    }
    /* larger valences and sizes: deterministic pseudo-random sequences */
    uint64_t s = 0x2545F4914F6CDD1Du;
    int built = 0;
    for (int it = 0; it < 3000; it++) {
        s ^= s << 13, s ^= s >> 7, s ^= s << 17;
        /* every 50th beyond 64 vertices: the construction's heap path */
        int m = it % 50 ? 3 + (int)(s % 40) : 65 + (int)(s % 200), n[300];
        for (int i = 0; i < m; i++) {
            s ^= s << 13, s ^= s >> 7, s ^= s << 17;
            /* thirds: values 1..4, 1..9, and 2..9 with a few isolated ones (mostly
             * realizable, so that many constructions are checked) */
            int kind = it % 3;
            n[i] = kind == 0 ? 1 + (int)(s % 4) : kind == 1 ? 1 + (int)(s % 9)
                 : (i % 5 == 0 ? 1 : 2 + (int)(s % 8));
        }
        built += construct_and_check(m, n, &bad) == 1;
    }
    printf("random sequences: %d of 3000 realizable, each construction validated\n", built);
    CHECK(built > 800);
    CHECK(bad == 0);
}

/* ---- Proposition 1 (prop1.c, the solver's) against the tables and the construction ------ */

/* Proposition 2 extended: for every cyclic sequence in [1..4]^m, m = 3..8, Proposition 1
 * says "realizable" exactly when the tables contain it; for m = 9, 10 exactly when the
 * construction builds one (the construction is then checked as a disk above). */
TEST(prop1_equals_tables_and_construction)
{
    int bad = 0;
    for (int m = 3; m <= 10; m++) {
        int n[10], classes = 0, yes = 0;
        for (int i = 0; i < m; i++) n[i] = 1;
        do {
            if (!is_canonical(m, n)) continue;
            classes++;
            int p = hbl_prop1_realizable(m, n);
            int ref = m <= 8 ? table_has(key_of(m, n)) >= 0 : hbli_disk_construct_realizable(m, n);
            yes += p;
            if (p != ref && bad++ < 5) {
                char str[64];
                int w = 0;
                for (int i = 0; i < m; i++) w += snprintf(str + w, sizeof str - (size_t)w, "%d,", n[i]);
                CHECKF(0, "m=%d %s: Prop. 1 says %d, %s %d", m, str, p,
                       m <= 8 ? "tables" : "construction", ref);
            }
        } while (next_seq(m, n, 4));
        printf("m=%d: Prop. 1 realizable %d of %d rotation classes\n", m, yes, classes);
    }
    /* beyond valence 4: larger values, pseudo-random */
    uint64_t s = 0x9E3779B97F4A7C15u;
    for (int it = 0; it < 3000; it++) {
        s ^= s << 13, s ^= s >> 7, s ^= s << 17;
        int m = 3 + (int)(s % 12), n[16];
        for (int i = 0; i < m; i++) {
            s ^= s << 13, s ^= s >> 7, s ^= s << 17;
            n[i] = 1 + (int)(s % 7);
        }
        int p = hbl_prop1_realizable(m, n), c = hbl_disk_realizable(m, n);
        if (p != c && bad++ < 5) CHECKF(0, "random m=%d: Prop. 1 %d, disk %d", m, p, c);
    }
    CHECK(bad == 0);
}

/* ---- lookup ------------------------------------------------------------------------------ */

TEST(lookup_every_rotation_and_reflection)
{
    int bad = 0;
    for (int e = 0; e < HBLI_DISK_N_ENTRIES; e++) {
        int m, n[8], c[8];
        key_unpack(hbli_disk_keys[e], &m, n);
        for (int refl = 0; refl < 2; refl++)
            for (int r = 0; r < m; r++) {
                for (int i = 0; i < m; i++) c[i] = refl ? n[(2 * m - 1 - i + r) % m] : n[(i + r) % m];
                hbl_disk t;
                int yes = 0;
                hbl_diag d = {0};
                CHECK(hbl_disk_lookup(m, c, 4.0, &t, &yes, &d) == HBL_OK);
                if (!yes) {
                    if (bad++ < 5) CHECKF(0, "key %06x rot %d refl %d not found", hbli_disk_keys[e], r, refl);
                    continue;
                }
                const char *why = disk_check(&t, m, c);
                if (why && bad++ < 5) CHECKF(0, "key %06x rot %d refl %d: %s", hbli_disk_keys[e], r, refl, why);
                hbl_disk_free(&t);
                CHECK(t.tri == NULL && t.nt == 0);
            }
    }
    CHECK(bad == 0);
    /* not realizable: empty result, OK status */
    int no[4] = {1, 2, 2, 2};
    hbl_disk t;
    int yes = 7;
    CHECK(hbl_disk_lookup(4, no, 4.0, &t, &yes, NULL) == HBL_OK && yes == 0 && !t.tri);
    int zero[3] = {0, 2, 2};
    CHECK(hbl_disk_lookup(3, zero, 4.0, &t, &yes, NULL) == HBL_OK && yes == 0);
    hbl_diag d = {0};
    CHECK(hbl_disk_lookup(2, zero, 4.0, &t, &yes, &d) == HBL_ERR_USAGE);
    CHECK(d.status == HBL_ERR_USAGE && d.message[0]);
    /* beyond the tables by valence (m <= 8 but n_i = 6): the construction */
    int big[5] = {6, 2, 5, 1, 3};
    CHECK(hbl_disk_lookup(5, big, 4.0, &t, &yes, NULL) == HBL_OK && yes == 1);
    CHECK(yes && disk_check(&t, 5, big) == NULL);
    hbl_disk_free(&t);
}

TEST(lookup_takes_triangle_count_closest_to_w)
{
    int checked = 0;
    for (int e = 0; e < HBLI_DISK_N_ENTRIES; e++) {
        uint32_t v0 = hbli_disk_var_off[e], v1 = hbli_disk_var_off[e + 1];
        if (v1 - v0 < 2) continue;
        int m, n[8];
        key_unpack(hbli_disk_keys[e], &m, n);
        for (double w = 0; w <= 14; w += 0.5) {
            /* expected: the stored T nearest to w, the smaller on ties */
            int want = -1;
            for (uint32_t v = v0; v < v1; v++) {
                int T = hbli_disk_var_nt[v];
                if (want < 0 || fabs(T - w) < fabs(want - w) ||
                    (fabs(T - w) == fabs(want - w) && T < want))
                    want = T;
            }
            hbl_disk t;
            int yes = 0;
            CHECK(hbl_disk_lookup(m, n, w, &t, &yes, NULL) == HBL_OK && yes);
            CHECKF(t.nt == want, "key %06x w=%g: T=%d, want %d", hbli_disk_keys[e], w, t.nt, want);
            hbl_disk_free(&t);
        }
        checked++;
    }
    CHECK(checked > 0);
    /* (3,3,3) by hand: each boundary edge's triangle holds two boundary vertices (a third
     * would make it the whole disk), so 3 more triangles hold one each and T >= 6, i.e.
     * T >= 7 by parity (T = 3 + 2I - 2). T = 7: a ring of 3 interior vertices with a
     * triangle inside; a degree-3 vertex in that triangle gives 9, then 11. */
    int n[3] = {3, 3, 3};
    static const double w[] = {0, 8, 9, 10.5, 11, 100};
    static const int want[] = {7, 7, 9, 11, 11, 11};
    for (int i = 0; i < 6; i++) {
        hbl_disk t;
        int yes = 0;
        CHECK(hbl_disk_lookup(3, n, w[i], &t, &yes, NULL) == HBL_OK && yes);
        CHECKF(t.nt == want[i], "(3,3,3) w=%g: T=%d, want %d", w[i], t.nt, want[i]);
        hbl_disk_free(&t);
    }
}

/* Beyond the tables by size, hbl_disk_lookup takes the ablated core from the tables when
 * it fits: every answer is a valid disk, and with w = 0 never has more triangles than the
 * plain construction (the table core has the fewest). */
TEST(lookup_beyond_tables_m9_m10)
{
    int bad = 0;
    for (int m = 9; m <= 10; m++) {
        int n[10], fewer = 0, same = 0;
        for (int i = 0; i < m; i++) n[i] = 1;
        do {
            if (!is_canonical(m, n)) continue;
            hbl_disk a, b;
            int ya = 0, yb = 0;
            if (hbl_disk_lookup(m, n, 0.0, &a, &ya, NULL) != HBL_OK ||
                hbli_disk_construct(m, n, &b, &yb, NULL) != HBL_OK) {
                if (bad++ < 5) CHECKF(0, "m=%d: lookup or construct failed", m);
                continue;
            }
            if (ya != yb && bad++ < 5) CHECKF(0, "m=%d: lookup %d, construct %d", m, ya, yb);
            if (ya) {
                const char *why = disk_check(&a, m, n);
                if (why && bad++ < 5) CHECKF(0, "m=%d lookup: %s", m, why);
                if (a.nt > b.nt && bad++ < 5) CHECKF(0, "m=%d: lookup T=%d > construct T=%d", m, a.nt, b.nt);
                fewer += a.nt < b.nt;
                same += a.nt == b.nt;
            }
            hbl_disk_free(&a);
            hbl_disk_free(&b);
        } while (next_seq(m, n, 4));
        printf("m=%d lookup: %d with fewer triangles than the strip, %d the same\n", m, fewer, same);
        CHECK(fewer > 0);
    }
    CHECK(bad == 0);
}

/* ---- chord-free triangulations (N graded layers, issue 12) --------------------------------- */

/* Independent of disk.c: an edge of a triangle between two boundary vertices that is not
 * the boundary edge k -> k+1 is a chord. */
static int test_has_chord(const hbl_disk *t)
{
    for (int i = 0; i < t->nt; i++)
        for (int k = 0; k < 3; k++) {
            int x = t->tri[3 * i + k], y = t->tri[3 * i + (k + 1) % 3];
            if (x < t->m && y < t->m && y != (x + 1) % t->m) return 1;
        }
    return 0;
}

static int count_twos_rule(int m, const int *n)
{
    int twos = 0;
    for (int i = 0; i < m; i++) twos += n[i] == 2;
    return twos != m - 1;
}

/* The claim of issue 12 / DESIGN.md: every sequence with all n_i >= 2 that is realizable
 * has a chord-free realization. Checked over the whole table range ([2..4]^m, m = 3..8)
 * against three independent deciders (tables, Prop. 1, the count rule), and every
 * chord-free triangulation the lookup returns is validated as a disk. */
TEST(chord_free_realization_for_every_realizable_sequence_in_tables)
{
    int bad = 0;
    for (int m = 3; m <= 8; m++) {
        int n[8], total = 0, yes = 0, stored = 0;
        for (int i = 0; i < m; i++) n[i] = 2;
        do {
            int any1 = 0;
            for (int i = 0; i < m; i++) any1 |= n[i] < 2;
            if (any1) continue;
            total++;
            int e = table_has(key_of(m, n));
            int p1 = hbl_prop1_realizable(m, n), cr = count_twos_rule(m, n);
            if ((e >= 0) != p1 || p1 != cr) {
                if (bad++ < 5) CHECKF(0, "m=%d key %06x: tables %d, Prop. 1 %d, count rule %d", m,
                                      key_of(m, n), e >= 0, p1, cr);
                continue;
            }
            hbl_disk t;
            int ok = -1;
            hbl_diag d = {0};
            CHECK(hbl_disk_lookup_chord_free(m, n, 0, &t, &ok, &d) == HBL_OK);
            if (ok != p1 && bad++ < 5) CHECKF(0, "m=%d key %06x: chord-free lookup %d, realizable %d",
                                              m, key_of(m, n), ok, p1);
            if (ok == 1) {
                yes++;
                const char *why = disk_check(&t, m, n);
                if (why && bad++ < 5) CHECKF(0, "m=%d key %06x: %s", m, key_of(m, n), why);
                if (test_has_chord(&t) && bad++ < 5) CHECKF(0, "m=%d key %06x: has a chord", m, key_of(m, n));
                if (hbl_disk_has_chord(&t) && bad++ < 5) CHECKF(0, "hbl_disk_has_chord disagrees");
                /* did a stored variant serve (else the strip)? */
                for (uint32_t v = hbli_disk_var_off[e]; v < hbli_disk_var_off[e + 1]; v++) {
                    int32_t buf[3 * 64];
                    hbl_disk tv = variant_as_disk(m, v, buf);
                    if (!test_has_chord(&tv)) {
                        stored++;
                        break;
                    }
                }
            }
            hbl_disk_free(&t);
        } while (next_seq(m, n, 4));
        printf("m=%d: %d sequences in [2..4]^m, %d realizable, each with a chord-free "
               "realization (a stored chord-free variant for %d of them, the strip for the "
               "rest)\n", m, total, yes, stored);
    }
    CHECK(bad == 0);
}

/* Sequences with a 1: every stored triangulation has a chord, or is the bare triangle
 * (1,1,1), which has no interior vertex; the chord-free lookup refuses them. */
TEST(ears_always_bring_a_chord)
{
    int bad = 0, checked = 0;
    for (int e = 0; e < HBLI_DISK_N_ENTRIES; e++) {
        int m, n[8], any1 = 0;
        key_unpack(hbli_disk_keys[e], &m, n);
        for (int i = 0; i < m; i++) any1 |= n[i] == 1;
        if (!any1) continue;
        for (uint32_t v = hbli_disk_var_off[e]; v < hbli_disk_var_off[e + 1]; v++) {
            int32_t buf[3 * 64];
            hbl_disk tv = variant_as_disk(m, v, buf);
            checked++;
            if (!test_has_chord(&tv) && !(m == 3 && tv.nt == 1) && bad++ < 5)
                CHECKF(0, "m=%d key %06x variant %u: an ear without a chord", m,
                       hbli_disk_keys[e], v);
        }
        hbl_disk t;
        int ok = -1;
        CHECK(hbl_disk_lookup_chord_free(m, n, 0, &t, &ok, NULL) == HBL_OK);
        CHECK(ok == 0 && t.tri == NULL);
    }
    printf("%d stored triangulations with an ear checked\n", checked);
    CHECK(bad == 0);
}

/* Beyond the tables (m = 9..11 exhaustively over [2..4]^m rotation classes, then larger
 * valences and sizes at random): the chord-free lookup answers exactly what Prop. 1 says,
 * with a valid chord-free disk. */
TEST(chord_free_beyond_tables_matches_prop1)
{
    int bad = 0;
    for (int m = 9; m <= 11; m++) {
        int n[11], classes = 0, yes = 0;
        for (int i = 0; i < m; i++) n[i] = 2;
        do {
            int any1 = 0;
            for (int i = 0; i < m; i++) any1 |= n[i] < 2;
            if (any1 || !is_canonical(m, n)) continue;
            classes++;
            int p1 = hbl_prop1_realizable(m, n);
            hbl_disk t;
            int ok = -1;
            CHECK(hbl_disk_lookup_chord_free(m, n, 0, &t, &ok, NULL) == HBL_OK);
            if (ok != p1 || ok != count_twos_rule(m, n)) {
                if (bad++ < 5) CHECKF(0, "m=%d: chord-free %d, Prop. 1 %d", m, ok, p1);
            } else if (ok) {
                yes++;
                const char *why = disk_check(&t, m, n);
                if ((why || test_has_chord(&t)) && bad++ < 5)
                    CHECKF(0, "m=%d: %s", m, why ? why : "chord");
            }
            hbl_disk_free(&t);
        } while (next_seq(m, n, 4));
        printf("m=%d: %d rotation classes in [2..4]^m, %d realizable, all chord-free\n", m,
               classes, yes);
    }
    uint64_t s = 0x51ed270b27a4f1c3u;
    int built = 0;
    for (int it = 0; it < 2000; it++) {
        s ^= s << 13, s ^= s >> 7, s ^= s << 17;
        int m = 3 + (int)(s % 30), n[40];
        for (int i = 0; i < m; i++) {
            s ^= s << 13, s ^= s >> 7, s ^= s << 17;
            n[i] = 2 + (int)(s % (it % 2 ? 3 : 7)) * (s % 3 == 0);
        }
        int p1 = m <= HBLI_P1_MAX_M ? hbl_prop1_realizable(m, n) : count_twos_rule(m, n);
        hbl_disk t;
        int ok = -1;
        CHECK(hbl_disk_lookup_chord_free(m, n, 4.0 * m, &t, &ok, NULL) == HBL_OK);
        if (ok != p1 && bad++ < 5) CHECKF(0, "random m=%d: chord-free %d, Prop. 1 %d", m, ok, p1);
        if (ok == 1) {
            built++;
            const char *why = disk_check(&t, m, n);
            if ((why || test_has_chord(&t)) && bad++ < 5) CHECKF(0, "random m=%d: %s", m, why ? why : "chord");
        }
        hbl_disk_free(&t);
    }
    printf("random: %d of 2000 chord-free triangulations built and validated\n", built);
    CHECK(built > 500);
    CHECK(bad == 0);
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    RUN(validator_rejects_broken_disks);
    RUN(tables_checksum);
    RUN(every_stored_triangulation_is_a_disk);
    RUN(tables_closed_under_reflection);
    RUN(paper_cases);
    RUN(counts_per_m);
    RUN(tables_match_brute_force_small_m);
    RUN(construction_matches_tables_and_is_valid);
    RUN(construction_beyond_tables);
    RUN(prop1_equals_tables_and_construction);
    RUN(lookup_every_rotation_and_reflection);
    RUN(lookup_takes_triangle_count_closest_to_w);
    RUN(lookup_beyond_tables_m9_m10);
    RUN(chord_free_realization_for_every_realizable_sequence_in_tables);
    RUN(ears_always_bring_a_chord);
    RUN(chord_free_beyond_tables_matches_prop1);
    TEST_MAIN_END();
}
