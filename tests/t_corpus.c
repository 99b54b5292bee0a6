/*
 * t_corpus.c -- every mesh of ../shared/corpus/index.tsv reads, validates, and matches the
 * index: vertex, quad and triangle counts, genus, outward orientation (nothing flipped),
 * and the minimum quad SICN that Gmsh 4.8.4 reported (our quality.c must agree). At every
 * folded edge (interior angle within 10 degrees of 0 or 360, where the normals hardly tell
 * a fin from a crack) the ideal angle is on the side the volume says: a crack (> 180) when
 * the point just beyond the edge, away from its faces, is inside (tm_winding, independent
 * of ideal.c's ray parity), a fin otherwise.
 * Skipped, and said so, when ../shared/corpus is absent.
 */
#include "test.h"

#include "hexbl.h"
#include "testmesh.h"

#include <ctype.h>

typedef struct row {
    char file[256], format[32], notes[512];
    long n_vertices, n_quads, n_triangles, genus;
    double min_quad_sicn;
    int has_sicn;
} row;

/* Split a TSV line in place into at most n fields. */
static int split_tab(char *line, char **fields, int n)
{
    int k = 0;
    fields[k++] = line;
    for (char *c = line; *c && k < n; c++)
        if (*c == '\t') {
            *c = '\0';
            fields[k++] = c + 1;
        }
    for (char *c = fields[k - 1]; *c; c++)
        if (*c == '\n' || *c == '\r') *c = '\0';
    return k;
}

static int parse_row(char *line, row *r)
{
    char *f[16];
    int n = split_tab(line, f, 16);
    if (n < 14) return -1;
    memset(r, 0, sizeof *r);
    snprintf(r->file, sizeof r->file, "%s", f[0]);
    snprintf(r->format, sizeof r->format, "%s", f[1]);
    r->n_vertices = strtol(f[3], NULL, 10);
    r->n_quads = strtol(f[4], NULL, 10);
    r->n_triangles = strtol(f[5], NULL, 10);
    r->has_sicn = f[7][0] != '\0';
    r->min_quad_sicn = r->has_sicn ? strtod(f[7], NULL) : 0;
    r->genus = strtol(f[10], NULL, 10);
    snprintf(r->notes, sizeof r->notes, "%s", f[13]);
    return 0;
}

/* The fold check of the file header on one surface; counts folded and crack edges. */
static void folds_agree_with_volume(const hbl_surface *s, const hbl_ideal *id, const char *name,
                                    int *n_folds, int *n_cracks)
{
    const double fold = 10.0 * 3.14159265358979323846 / 180.0;
    for (int32_t e = 0; e < s->ne; e++) {
        double a = id->alpha[e];
        if (a > fold && a < 2 * 3.14159265358979323846 - fold) continue;
        const double *xa = s->xyz + 3 * (int64_t)s->e_vtx[2 * e];
        const double *xb = s->xyz + 3 * (int64_t)s->e_vtx[2 * e + 1];
        int32_t f = s->e_face[2 * e];
        double t[3], mid[3], g[3] = {0, 0, 0};
        int64_t o = s->f_off[f], m = s->f_off[f + 1] - o;
        for (int c = 0; c < 3; c++) {
            t[c] = xb[c] - xa[c];
            mid[c] = 0.5 * (xa[c] + xb[c]);
            for (int64_t k = 0; k < m; k++) g[c] += s->xyz[3 * (int64_t)s->f_vtx[o + k] + c] / (double)m;
            g[c] -= mid[c];
        }
        double len = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
        double gt = (g[0] * t[0] + g[1] * t[1] + g[2] * t[2]) / (len * len);
        for (int c = 0; c < 3; c++) g[c] -= gt * t[c];
        double lg = sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
        double p[3];
        for (int c = 0; c < 3; c++) p[c] = mid[c] - 1e-3 * len * g[c] / lg;
        int inside = tm_winding(s, p) > 0.5;
        (*n_folds)++;
        *n_cracks += inside;
        CHECKF(inside == (a > 3.14159265358979323846), "%s: edge %d-%d: angle %.2f degrees, but beyond it the volume is %s",
               name, s->e_vtx[2 * e] + 1, s->e_vtx[2 * e + 1] + 1, a * 180 / 3.14159265358979323846,
               inside ? "inside (a crack)" : "outside (a fin)");
    }
}

TEST(corpus_meshes_match_index)
{
    int n_folds = 0, n_cracks = 0;
    char dir[1024], index[1100];
    snprintf(dir, sizeof dir, "%s/corpus", test_shared_dir());
    snprintf(index, sizeof index, "%s/index.tsv", dir);
    FILE *f = fopen(index, "r");
    if (!f) SKIP("../shared/corpus/index.tsv not found");
    char *tmp = test_tmpdir();
    CHECK(tmp != NULL);
    char line[4096];
    int n_rows = 0, n_ok = 0;
    double worst_sicn_diff = 0;
    while (tmp && fgets(line, sizeof line, f)) {
        row r;
        if (!strncmp(line, "file\t", 5) || parse_row(line, &r) != 0) continue;
        n_rows++;
        char path[2048];
        if (test_readable_copy(dir, r.file, tmp, path, sizeof path) != 0) {
            CHECKF(0, "%s: cannot unpack", r.file);
            continue;
        }
        hbl_diag d = {0};
        hbl_soup soup;
        if (hbl_read(path, HBL_FMT_AUTO, &soup, &d) != HBL_OK) {
            CHECKF(0, "%s: read failed: %s: %s", r.file, d.kind, d.message);
            continue;
        }
        int64_t nq = 0, nt = 0;
        for (int64_t i = 0; i < soup.n_faces; i++) {
            int64_t m = soup.face_off[i + 1] - soup.face_off[i];
            nq += m == 4;
            nt += m == 3;
        }
        CHECKF(soup.n_points == r.n_vertices, "%s: %lld points, index says %ld", r.file,
               (long long)soup.n_points, r.n_vertices);
        CHECKF(nq == r.n_quads && nt == r.n_triangles, "%s: %lld quads %lld triangles, index %ld %ld",
               r.file, (long long)nq, (long long)nt, r.n_quads, r.n_triangles);
        hbl_surface s;
        if (hbl_surface_build(&soup, r.file, &s, &d) != HBL_OK) {
            CHECKF(0, "%s: refused: %s: %s", r.file, d.kind, d.message);
            hbl_soup_free(&soup);
            continue;
        }
        CHECKF(s.nv == r.n_vertices, "%s: %d vertices after merging", r.file, s.nv);
        CHECKF(s.n_comp == 1, "%s: %d components", r.file, s.n_comp);
        CHECKF(s.n_flipped == 0, "%s: %lld faces flipped, but the corpus is outward-oriented",
               r.file, (long long)s.n_flipped);
        long chi = (long)s.nv - s.ne + s.nf;
        CHECKF((2 - chi) / 2 == r.genus, "%s: genus %ld, index %ld", r.file, (2 - chi) / 2, r.genus);
        hbl_ideal id;
        CHECK(hbl_ideal_compute(&s, &id, &d) == HBL_OK);
        folds_agree_with_volume(&s, &id, r.file, &n_folds, &n_cracks);
        /* the quad SICN minimum against Gmsh's (the index rounds to 4 decimals) */
        if (r.has_sicn && nq > 0) {
            double mn = 2;
            for (int32_t fi = 0; fi < s.nf; fi++) {
                int64_t o = s.f_off[fi];
                if (s.f_off[fi + 1] - o != 4) continue;
                double p[4][3];
                for (int k = 0; k < 4; k++) memcpy(p[k], s.xyz + 3 * (int64_t)s.f_vtx[o + k], sizeof p[k]);
                double q = hbl_quad_sicn((const double(*)[3])p, NULL);
                if (q < mn) mn = q;
            }
            double diff = fabs(mn - r.min_quad_sicn);
            if (diff > worst_sicn_diff) worst_sicn_diff = diff;
            CHECKF(diff <= 6e-5, "%s: min quad SICN %.6f, Gmsh %.4f", r.file, mn, r.min_quad_sicn);
        }
        hbl_ideal_free(&id);
        hbl_surface_free(&s);
        hbl_soup_free(&soup);
        n_ok++;
        if (!strncmp(path, tmp, strlen(tmp))) remove(path); /* only our unpacked copies */
    }
    fclose(f);
    printf("corpus: %d of %d meshes read and validated; worst min-SICN difference to Gmsh %.2g; "
           "%d folded edges, %d of them cracks\n", n_ok, n_rows, worst_sicn_diff, n_folds, n_cracks);
    CHECK(n_rows >= 60);
    test_rmdir_rf(tmp);
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    RUN(corpus_meshes_match_index);
    TEST_MAIN_END();
}
