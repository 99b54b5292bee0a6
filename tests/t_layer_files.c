/*
 * t_layer_files.c -- the hex layer on real meshes and in files.
 *
 *  - Extrusion (n_e = 2) on every surface mesh of tests/data and of ../shared/corpus
 *    (MSH 4.1 files, .gz unpacked into a temporary folder; the few over 40000 faces are
 *    left to `make bench`): the validator accepts the layer, it has one hex per corner
 *    quad of Q_s and twice Q_s's nodes, and Q_I has as many quads as Q_s.
 *  - Output files (MSH 4.1, VTK, MEDIT): read back with our readers they give the same
 *    nodes, hexes and classes, and the hexes read back pass the validator again; the
 *    format rules of CONVENTIONS.md B.2-B.5 are checked on the text (hexahedra type 5 in
 *    one block per class with physical names, VTK cell type 12 and a `class` array,
 *    MEDIT Hexahedra with the class as reference).
 */
#include "test.h"

#include "hexbl.h"
#include "testmesh.h"

#include <dirent.h>

/* Extrusion on one mesh file; returns 1 if it was a valid surface and the layer checked. */
/* Files of tests/data that are not closed surfaces on purpose: the crafted refusals
 * (surf_*) and the reader's open test file for "fixed" groups (see tests/data/README.md). */
static int not_a_closed_surface(const char *label)
{
    return !strncmp(label, "surf_", 5) || !strcmp(label, "fixed41.msh");
}

static int extrude_file(const char *path, const char *label)
{
    hbl_diag d = {0};
    hbl_soup soup;
    if (hbl_read(path, HBL_FMT_AUTO, &soup, &d) != HBL_OK) {
        /* only the crafted refusal files (surf_*) may fail to read */
        CHECKF(not_a_closed_surface(label), "%s: read failed: %s: %s", label, d.kind, d.message);
        return 0;
    }
    if (soup.n_hexes > 0) { /* a volume mesh (untangler input), not a surface to extrude */
        hbl_soup_free(&soup);
        return 0;
    }
    hbl_surface s;
    hbl_status st = hbl_surface_build(&soup, label, &s, &d);
    hbl_soup_free(&soup);
    if (st != HBL_OK) {
        CHECKF(not_a_closed_surface(label), "%s: refused: %s: %s", label, d.kind, d.message);
        return 0; /* a crafted refusal file: not a surface */
    }
    int8_t *n = malloc((size_t)s.ne + 1);
    memset(n, 2, (size_t)s.ne);
    hbl_layer l;
    hbl_diag b = {0};
    st = hbl_layer_build(&s, n, NULL, NULL, &l, &b);
    CHECKF(st == HBL_OK, "%s: build: %s: %s", label, b.kind, b.message);
    if (st == HBL_OK) {
        hbl_diag v = {0};
        st = hbl_layer_validate(&s, n, &l, &v);
        CHECKF(st == HBL_OK, "%s: validator: %s: %s", label, v.kind, v.message);
        CHECKF(l.n_hexes == 2 * (int64_t)s.ne, "%s: %lld hexes for %d edges", label,
               (long long)l.n_hexes, s.ne);
        CHECK(l.n_nodes == 2 * ((int64_t)s.nv + s.ne + s.nf));
        CHECK(l.n_inner == l.n_wall);
    }
    hbl_layer_free(&l);
    free(n);
    hbl_surface_free(&s);
    return st == HBL_OK;
}

static int ends_with(const char *s, const char *suf)
{
    size_t a = strlen(s), b = strlen(suf);
    return a >= b && !strcmp(s + a - b, suf);
}

TEST(extrusion_on_test_data)
{
    DIR *dir = opendir("tests/data");
    if (!dir) SKIP("tests/data not found (run from the repository root)");
    char names[256][200];
    int n = 0;
    struct dirent *e;
    while ((e = readdir(dir)) && n < 256)
        if (ends_with(e->d_name, ".msh") || ends_with(e->d_name, ".obj") ||
            ends_with(e->d_name, ".off") || ends_with(e->d_name, ".mesh") ||
            ends_with(e->d_name, ".vtk"))
            snprintf(names[n++], sizeof names[0], "%.190s", e->d_name);
    closedir(dir);
    /* directory order is not deterministic: sort the names */
    for (int i = 1; i < n; i++)
        for (int j = i; j > 0 && strcmp(names[j - 1], names[j]) > 0; j--) {
            char t[200];
            memcpy(t, names[j], sizeof t);
            memcpy(names[j], names[j - 1], sizeof t);
            memcpy(names[j - 1], t, sizeof t);
        }
    int ok = 0;
    for (int i = 0; i < n; i++) {
        char path[512];
        snprintf(path, sizeof path, "tests/data/%.199s", names[i]);
        ok += extrude_file(path, names[i]);
    }
    printf("tests/data: extrusion validated on %d of %d mesh files (the others are refusal cases)\n",
           ok, n);
    CHECK(ok >= 5);
}

TEST(extrusion_on_corpus)
{
    char dir[1024], index[1100];
    snprintf(dir, sizeof dir, "%s/corpus", test_shared_dir());
    snprintf(index, sizeof index, "%s/index.tsv", dir);
    FILE *f = fopen(index, "r");
    if (!f) SKIP("../shared/corpus/index.tsv not found");
    char *tmp = test_tmpdir();
    CHECK(tmp != NULL);
    char line[4096];
    int rows = 0, ok = 0, skipped_big = 0;
    while (tmp && fgets(line, sizeof line, f)) {
        if (!strncmp(line, "file\t", 5)) continue;
        char file[256], format[64];
        long nv = 0, nq = 0, nt = 0;
        if (sscanf(line, "%255[^\t]\t%63[^\t]\t%*[^\t]\t%ld\t%ld\t%ld", file, format, &nv, &nq, &nt) != 5)
            continue;
        if (strncmp(format, "msh4.1", 6)) continue; /* other formats repeat these meshes */
        rows++;
        if (nq + nt > 40000) {
            skipped_big++;
            continue;
        }
        char path[2400];
        if (test_readable_copy(dir, file, tmp, path, sizeof path) != 0) {
            CHECKF(0, "%s: cannot unpack", file);
            continue;
        }
        int good = extrude_file(path, file);
        CHECKF(good, "%s: not layered", file);
        ok += good;
        if (!strncmp(path, tmp, strlen(tmp))) remove(path);
    }
    fclose(f);
    printf("corpus: extrusion validated on %d of %d MSH 4.1 meshes (%d over 40000 faces left "
           "to the bench)\n", ok, rows, skipped_big);
    CHECK(rows >= 50 && ok == rows - skipped_big);
    test_rmdir_rf(tmp);
}

/* ---- files ------------------------------------------------------------------------------ */

static char *slurp(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *b = malloc((size_t)n + 1);
    if (b && fread(b, 1, (size_t)n, f) != (size_t)n) {
        free(b);
        b = NULL;
    }
    if (b) b[n] = '\0';
    fclose(f);
    return b;
}

/* A layer with two classes: the L-block with n_e = nstar (1 on the convex ridges, 3 on
 * the concave one): ideal-feature hexes along the ridges, extrusion hexes elsewhere. */
static int sample_layer(hbl_surface *s, int8_t **n_out, hbl_layer *l)
{
    hbl_soup soup;
    tm_lblock(&soup, 2);
    hbl_diag d = {0};
    hbl_status st = hbl_surface_build(&soup, "lblock", s, &d);
    hbl_soup_free(&soup);
    if (st != HBL_OK) return 0;
    hbl_ideal id;
    if (hbl_ideal_compute(s, &id, &d) != HBL_OK) return 0;
    int8_t *n = malloc((size_t)s->ne);
    memcpy(n, id.nstar, (size_t)s->ne);
    *n_out = n;
    st = hbl_layer_build(s, n, &id, NULL, l, &d);
    hbl_ideal_free(&id);
    return st == HBL_OK && l->n_class[HBL_CLASS_EXTRUSION] > 0 &&
           l->n_class[HBL_CLASS_IDEAL_FEATURE] > 0;
}

/* Hexes read back from a file, as a layer with the original's surface bookkeeping, must
 * pass the validator again and carry the same classes. */
static void check_read_back(const hbl_surface *s, const int8_t *n, const hbl_layer *l,
                            const char *path)
{
    hbl_soup r;
    hbl_diag d = {0};
    hbl_status st = hbl_read(path, HBL_FMT_AUTO, &r, &d);
    CHECKF(st == HBL_OK, "%s: %s: %s", path, d.kind, d.message);
    if (st != HBL_OK) return;
    CHECKF(r.n_points == l->n_nodes, "%s: %lld points", path, (long long)r.n_points);
    CHECKF(r.n_hexes == l->n_hexes, "%s: %lld hexes", path, (long long)r.n_hexes);
    CHECKF(r.n_faces == l->n_wall + l->n_inner, "%s: %lld faces", path, (long long)r.n_faces);
    if (r.n_points == l->n_nodes && r.n_hexes == l->n_hexes) {
        double maxd = 0;
        for (int64_t i = 0; i < 3 * r.n_points; i++) {
            double dd = fabs(r.xyz[i] - l->xyz[i]);
            if (dd > maxd) maxd = dd;
        }
        CHECKF(maxd == 0, "%s: coordinates differ by %g", path, maxd);
        /* the soup groups hexes by class: compare class counts and validate the hexes */
        int64_t per[4] = {0, 0, 0, 0};
        for (int64_t h = 0; h < r.n_hexes; h++)
            if (r.hex_tag && r.hex_tag[h] >= 1 && r.hex_tag[h] <= 3) per[r.hex_tag[h]]++;
        for (int c = 1; c <= 3; c++)
            CHECKF(per[c] == l->n_class[c], "%s: class %d: %lld hexes", path, c, (long long)per[c]);
        hbl_layer copy = *l;
        copy.hex_vtx = r.hex_vtx;
        hbl_diag v = {0};
        st = hbl_layer_validate(s, n, &copy, &v);
        CHECKF(st == HBL_OK, "%s: hexes read back: %s: %s", path, v.kind, v.message);
    }
    hbl_soup_free(&r);
}

TEST(output_files_read_back)
{
    hbl_surface s;
    int8_t *n = NULL;
    hbl_layer l;
    memset(&l, 0, sizeof l);
    CHECK(sample_layer(&s, &n, &l));
    hbl_soup o;
    hbl_diag d = {0};
    CHECK(hbl_layer_to_soup(&l, &o, &d) == HBL_OK);
    char *tmp = test_tmpdir();
    CHECK(tmp != NULL);
    const char *ext[3] = {"msh", "vtk", "mesh"};
    for (int k = 0; tmp && k < 3; k++) {
        char path[600];
        snprintf(path, sizeof path, "%s/layer.%s", tmp, ext[k]);
        hbl_diag w = {0};
        hbl_status st = hbl_write(path, HBL_FMT_AUTO, &o, NULL, &w);
        CHECKF(st == HBL_OK, "%s: %s: %s", path, w.kind, w.message);
        if (st != HBL_OK) continue;
        check_read_back(&s, n, &l, path);
        char *text = slurp(path);
        CHECK(text != NULL);
        if (!text) continue;
        char want[128];
        if (k == 0) {
            /* physical names, and hexahedra (type 5) in one block per class present */
            CHECK(strstr(text, "3 1 \"extrusion\"") != NULL);
            CHECK(strstr(text, "2 1 \"wall\"") && strstr(text, "2 2 \"bl_top\""));
            for (int c = 1; c <= 3; c++) {
                if (!l.n_class[c]) continue;
                snprintf(want, sizeof want, "\n3 %d 5 %lld\n", c, (long long)l.n_class[c]);
                CHECKF(strstr(text, want) != NULL, "msh: no block '%s'", want + 1);
            }
        } else if (k == 1) {
            CHECK(strstr(text, "# vtk DataFile Version") == text);
            CHECK(strstr(text, "class") != NULL);
            /* cell types: 9 for quads, 12 for hexes, one per line */
            const char *ct = strstr(text, "CELL_TYPES");
            CHECK(ct != NULL);
            if (ct) {
                long n12 = 0, n9 = 0, total = strtol(ct + 10, NULL, 10);
                const char *p = strchr(ct, '\n');
                for (long i = 0; p && i < total; i++) {
                    long t = strtol(p + 1, (char **)&p, 10);
                    n12 += t == 12;
                    n9 += t == 9;
                }
                CHECK(n12 == l.n_hexes && n9 == l.n_wall + l.n_inner);
            }
        } else {
            snprintf(want, sizeof want, "Hexahedra\n%lld\n", (long long)l.n_hexes);
            CHECKF(strstr(text, want) != NULL, "mesh: no '%s'", want);
        }
        free(text);
    }
    test_rmdir_rf(tmp);
    hbl_soup_free(&o);
    hbl_layer_free(&l);
    free(n);
    hbl_surface_free(&s);
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    (void)tm_flip; /* shared test meshes: not every helper is used here */
    (void)tm_pyramid;
    (void)tm_cube;
    RUN(extrusion_on_test_data);
    RUN(extrusion_on_corpus);
    RUN(output_files_read_back);
    TEST_MAIN_END();
}
