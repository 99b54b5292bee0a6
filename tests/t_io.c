/* t_io.c -- readers and writers: small hand-written files in tests/data (expected values
 * worked out by hand from the files), write -> read round trips for every format, crafted
 * bad files (each must fail with a kind and a file:line message), and the shared corpus. */
#include "test.h"

#include "hbl_internal.h"

#include <math.h>
#include <stdint.h>

#define DATA "tests/data/"

/* Corners of face f as coordinates, compared with an expected list of points. */
static int face_is(const hbl_soup *s, int64_t f, int n, const double (*want)[3])
{
    if (f >= s->n_faces || s->face_off[f + 1] - s->face_off[f] != n) return 0;
    for (int k = 0; k < n; k++) {
        const double *p = s->xyz + 3 * s->face_vtx[s->face_off[f] + k];
        if (p[0] != want[k][0] || p[1] != want[k][1] || p[2] != want[k][2]) return 0;
    }
    return 1;
}

/* The text of line `line` (1-based) of a file, for checking face_line. */
static int line_starts_with(const char *path, int64_t line, const char *prefix)
{
    FILE *f = fopen(path, "rb");
    if (!f) return 0;
    char buf[512];
    int64_t k = 0;
    int ok = 0;
    while (fgets(buf, sizeof buf, f))
        if (++k == line) {
            ok = strncmp(buf, prefix, strlen(prefix)) == 0;
            break;
        }
    fclose(f);
    return ok;
}

static const hbl_group *find_group(const hbl_soup *s, int dim, int tag)
{
    for (int i = 0; i < s->n_groups; i++)
        if (s->groups[i].dim == dim && s->groups[i].tag == tag) return &s->groups[i];
    return NULL;
}

/* The unit cube of the tests/data cube files, node k of the comments = index k-1 here */
static const double C[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                               {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};

static void cube_face(int a, int b, int c, int d, double out[4][3])
{
    int id[4] = {a, b, c, d};
    for (int k = 0; k < 4; k++) memcpy(out[k], C[id[k] - 1], sizeof out[k]);
}

/* The six outward quads of the MSH cube files in file order (bottom, top, 4 sides). */
static void check_msh_cube(const hbl_soup *s, int64_t skipped)
{
    static const int q[6][4] = {{1, 4, 3, 2}, {5, 6, 7, 8}, {1, 2, 6, 5},
                                {3, 4, 8, 7}, {1, 5, 8, 4}, {2, 3, 7, 6}};
    CHECK(s->n_points == 8);
    CHECK(s->n_faces == 6);
    CHECK(s->n_hexes == 0);
    for (int f = 0; f < 6 && f < s->n_faces; f++) {
        double w[4][3];
        cube_face(q[f][0], q[f][1], q[f][2], q[f][3], w);
        CHECKF(face_is(s, f, 4, (const double(*)[3])w), "face %d", f);
        CHECKF(s->face_tag[f] == (f < 2 ? 1 : 2), "face %d tag %d", f, s->face_tag[f]);
    }
    CHECK(s->skipped_elements == skipped);
}

static void count_warning(void *user, int level, const char *line)
{
    (void)line;
    if (level == 0) ++*(int *)user;
}

TEST(msh41_ascii_cube)
{
    hbl_soup s;
    int warnings = 0;
    hbl_diag d = {0};
    d.log = count_warning;
    d.log_user = &warnings;
    if (hbl_read(DATA "cube41.msh", HBL_FMT_AUTO, &s, &d) != HBL_OK) {
        CHECKF(0, "%s", d.message);
        return;
    }
    check_msh_cube(&s, 3);
    CHECK(warnings == 1); /* one line for all skipped types */
    CHECK(s.point_tag != NULL);
    for (int64_t i = 0; s.point_tag && i < s.n_points; i++) CHECK(s.point_tag[i] == 1);
    const hbl_group *g1 = find_group(&s, 2, 1), *g2 = find_group(&s, 2, 2);
    CHECK(g1 && !strcmp(g1->name, "walls"));
    CHECK(g2 && !strcmp(g2->name, "sides"));
    CHECK(s.point_fixed == NULL);
    CHECK(s.face_line && line_starts_with(DATA "cube41.msh", s.face_line[0], "2 10 40 30 20"));
    CHECK(s.face_line && line_starts_with(DATA "cube41.msh", s.face_line[5], "7 20 30 70 60"));
    hbl_soup_free(&s);
}

TEST(msh22_ascii_cube)
{
    hbl_soup s;
    hbl_diag d = {0};
    if (hbl_read(DATA "cube22.msh", HBL_FMT_AUTO, &s, &d) != HBL_OK) {
        CHECKF(0, "%s", d.message);
        return;
    }
    check_msh_cube(&s, 3);
    CHECK(d.n_warnings == 1);
    const hbl_group *g1 = find_group(&s, 2, 1);
    CHECK(g1 && !strcmp(g1->name, "walls"));
    CHECK(find_group(&s, 2, 2) == NULL); /* physical 6 has no name */
    CHECK(s.face_line && line_starts_with(DATA "cube22.msh", s.face_line[2], "4 3 2 6 2"));
    hbl_soup_free(&s);
}

TEST(medit_cube)
{
    hbl_soup s;
    hbl_diag d = {0};
    if (hbl_read(DATA "cube.mesh", HBL_FMT_AUTO, &s, &d) != HBL_OK) {
        CHECKF(0, "%s", d.message);
        return;
    }
    CHECK(s.n_points == 8 && s.n_faces == 7 && s.n_hexes == 0);
    double w[4][3];
    cube_face(1, 4, 3, 1, w);
    CHECK(face_is(&s, 0, 3, (const double(*)[3])w));
    cube_face(1, 3, 2, 1, w);
    CHECK(face_is(&s, 1, 3, (const double(*)[3])w));
    cube_face(2, 3, 7, 6, w);
    CHECK(face_is(&s, 6, 4, (const double(*)[3])w));
    CHECK(s.face_tag[0] == 7 && s.face_tag[2] == 3 && s.face_tag[6] == 4);
    CHECK(s.point_tag && s.point_tag[0] == 1 && s.point_tag[7] == 2);
    CHECK(s.point_fixed && s.point_fixed[0] == 1 && s.point_fixed[4] == 1);
    int nfix = 0;
    for (int i = 0; s.point_fixed && i < 8; i++) nfix += s.point_fixed[i];
    CHECK(nfix == 2);
    CHECK(s.skipped_elements == 1); /* the edge */
    CHECK(s.face_line && line_starts_with(DATA "cube.mesh", s.face_line[0], "1 4 3 7"));
    hbl_soup_free(&s);
}

static int read_ok(const char *path, hbl_format fmt, hbl_soup *s)
{
    hbl_diag d = {0};
    if (hbl_read(path, fmt, s, &d) == HBL_OK) return 1;
    CHECKF(0, "%s: %s", path, d.message);
    return 0;
}

TEST(msh41_binary_cube)
{
    hbl_soup s;
    if (!read_ok(DATA "cube41_bin.msh", HBL_FMT_AUTO, &s)) return;
    check_msh_cube(&s, 1);
    const hbl_group *g1 = find_group(&s, 2, 1), *g2 = find_group(&s, 2, 2);
    CHECK(g1 && !strcmp(g1->name, "walls"));
    CHECK(g2 && !strcmp(g2->name, "sides"));
    CHECK(s.face_line && s.face_line[0] == 0); /* no lines in binary files */
    hbl_soup_free(&s);
}

TEST(msh22_binary_cube)
{
    hbl_soup s;
    if (!read_ok(DATA "cube22_bin.msh", HBL_FMT_AUTO, &s)) return;
    check_msh_cube(&s, 1);
    const hbl_group *g1 = find_group(&s, 2, 1);
    CHECK(g1 && !strcmp(g1->name, "walls"));
    hbl_soup_free(&s);
}

TEST(obj_cube)
{
    hbl_soup s;
    if (!read_ok(DATA "cube.obj", HBL_FMT_AUTO, &s)) return;
    static const int q[6][4] = {{1, 4, 3, 2}, {5, 6, 7, 8}, {1, 2, 6, 5},
                                {3, 4, 8, 7}, {1, 5, 8, 4}, {2, 3, 7, 6}};
    static const int tag[6] = {0, 1, 2, 2, 1, 2};
    CHECK(s.n_points == 8 && s.n_faces == 6);
    for (int f = 0; f < 6 && f < s.n_faces; f++) {
        double w[4][3];
        cube_face(q[f][0], q[f][1], q[f][2], q[f][3], w);
        CHECKF(face_is(&s, f, 4, (const double(*)[3])w), "face %d", f);
        CHECKF(s.face_tag[f] == tag[f], "face %d tag %d", f, s.face_tag[f]);
    }
    const hbl_group *g1 = find_group(&s, 2, 1), *g2 = find_group(&s, 2, 2);
    CHECK(g1 && !strcmp(g1->name, "top"));
    CHECK(g2 && !strcmp(g2->name, "sides"));
    CHECK(s.skipped_elements == 1);
    CHECK(s.face_line && line_starts_with(DATA "cube.obj", s.face_line[2], "f -8//1"));
    hbl_soup_free(&s);
}

TEST(off_cube)
{
    hbl_soup s;
    if (!read_ok(DATA "cube.off", HBL_FMT_AUTO, &s)) return;
    CHECK(s.n_points == 8 && s.n_faces == 7);
    double w[4][3];
    cube_face(1, 4, 3, 2, w);
    CHECK(face_is(&s, 0, 4, (const double(*)[3])w));
    cube_face(2, 3, 7, 7, w);
    CHECK(face_is(&s, 5, 3, (const double(*)[3])w));
    for (int f = 0; f < s.n_faces; f++) CHECK(s.face_tag[f] == 0);
    CHECK(s.face_line && line_starts_with(DATA "cube.off", s.face_line[1], "4 4 5 6 7"));
    hbl_soup_free(&s);
}

static void check_vtk_cube(const hbl_soup *s, int with_hex)
{
    static const int tag[7] = {1, 2, 3, 3, 3, 4, 4};
    CHECK(s->n_points == 8 && s->n_faces == 7);
    double w[4][3];
    cube_face(1, 4, 3, 2, w);
    CHECK(face_is(s, 0, 4, (const double(*)[3])w));
    cube_face(2, 7, 6, 6, w);
    CHECK(face_is(s, 6, 3, (const double(*)[3])w));
    for (int f = 0; f < 7 && f < s->n_faces; f++) CHECKF(s->face_tag[f] == tag[f], "face %d", f);
    CHECK(s->n_hexes == with_hex);
    if (with_hex && s->n_hexes == 1) {
        for (int j = 0; j < 8; j++) CHECK(s->hex_vtx[j] == j);
        CHECK(s->hex_tag[0] == 9);
    }
}

TEST(vtk_legacy_cube)
{
    hbl_soup s;
    if (!read_ok(DATA "cube42.vtk", HBL_FMT_AUTO, &s)) return;
    check_vtk_cube(&s, 1);
    CHECK(s.skipped_elements == 1); /* the vertex cell */
    CHECK(s.face_line && line_starts_with(DATA "cube42.vtk", s.face_line[5], "3 1 2 6"));
    hbl_soup_free(&s);
}

TEST(vtk51_cube)
{
    hbl_soup s;
    if (!read_ok(DATA "cube51.vtk", HBL_FMT_AUTO, &s)) return;
    check_vtk_cube(&s, 0);
    CHECK(s.face_line && line_starts_with(DATA "cube51.vtk", s.face_line[1], "4 5 6 7"));
    hbl_soup_free(&s);
}

TEST(format_override)
{
    /* an OFF file under a name that says nothing: --format decides */
    hbl_soup s;
    char *dir = test_tmpdir();
    if (!dir) SKIP("no temporary directory");
    char path[4096];
    snprintf(path, sizeof path, "%s/cube.data", dir);
    hbl_diag d = {0};
    CHECK(hbl_read(path, HBL_FMT_AUTO, &s, &d) == HBL_ERR_USAGE);
    CHECK(!strcmp(d.kind, "unknown-format"));
    FILE *in = fopen(DATA "cube.off", "rb"), *out = fopen(path, "wb");
    int c;
    while (in && out && (c = fgetc(in)) != EOF) fputc(c, out);
    if (in) fclose(in);
    if (out) fclose(out);
    if (read_ok(path, hbl_format_from_name("off"), &s)) {
        CHECK(s.n_faces == 7);
        hbl_soup_free(&s);
    }
    CHECK(hbl_format_from_path("a/b.c/x.MSH") == HBL_FMT_MSH41);
    CHECK(hbl_format_from_path("a.b/x") == HBL_FMT_AUTO);
    test_rmdir_rf(dir);
}

/* Windows line ends must not matter: cube41.msh with CRLF reads the same. */
TEST(crlf_line_ends)
{
    FILE *f = fopen(DATA "cube41.msh", "rb");
    if (!f) {
        CHECK(0);
        return;
    }
    char in[4096], out[8192];
    size_t n = fread(in, 1, sizeof in, f), m = 0;
    fclose(f);
    for (size_t i = 0; i < n; i++) {
        if (in[i] == '\n') out[m++] = '\r';
        out[m++] = in[i];
    }
    out[m] = '\0';
    hbl_soup s;
    hbl_diag d = {0};
    CHECKF(hbl_read_buffer(out, m, HBL_FMT_MSH41, "crlf.msh", &s, &d) == HBL_OK, "%s", d.message);
    if (d.status == HBL_OK) {
        check_msh_cube(&s, 3);
        const hbl_group *g1 = find_group(&s, 2, 1);
        CHECK(g1 && !strcmp(g1->name, "walls"));
        hbl_soup_free(&s);
    }
}

/* Node tags far apart take the sorted-pairs map; a repeated tag is an error. */
TEST(msh_sparse_and_duplicate_tags)
{
    const char *ok = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n3\n"
                     "1000000000000 0 0 0\n5 1 0 0\n77 0 1 0\n$EndNodes\n"
                     "$Elements\n1\n1 2 2 0 4 77 1000000000000 5\n$EndElements\n";
    hbl_soup s;
    hbl_diag d = {0};
    CHECKF(hbl_read_buffer(ok, strlen(ok), HBL_FMT_AUTO, "sparse.msh", &s, &d) == HBL_OK, "%s",
           d.message);
    if (d.status == HBL_OK) {
        static const double w[3][3] = {{0, 1, 0}, {0, 0, 0}, {1, 0, 0}};
        CHECK(face_is(&s, 0, 3, w));
        CHECK(s.face_tag[0] == 4);
        hbl_soup_free(&s);
    }
    const char *dup = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n3\n"
                      "1000000000000 0 0 0\n5 1 0 0\n5 0 1 0\n$EndNodes\n"
                      "$Elements\n0\n$EndElements\n";
    hbl_diag e = {0};
    CHECK(hbl_read_buffer(dup, strlen(dup), HBL_FMT_AUTO, "dup.msh", &s, &e) == HBL_ERR_FORMAT);
    CHECK(!strcmp(e.kind, "duplicate-node") && strstr(e.message, "node tag 5") != NULL);
    CHECKF(strstr(e.message, "dup.msh:8:") != NULL && e.line == 8, "%s", e.message);
    const char *dup2 = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n2\n"
                       "3 0 0 0\n3 1 0 0\n$EndNodes\n$Elements\n0\n$EndElements\n";
    hbl_diag e2 = {0};
    CHECK(hbl_read_buffer(dup2, strlen(dup2), HBL_FMT_AUTO, "dup2.msh", &s, &e2) == HBL_ERR_FORMAT);
    CHECKF(!strcmp(e2.kind, "duplicate-node") && strstr(e2.message, "dup2.msh:7:") &&
               strstr(e2.message, "first on line 6"), "%s", e2.message);
}

/* ---- crafted bad files ---------------------------------------------------------------- */

TEST(bad_files_fail_with_place)
{
    /* elem: the 1-based element / vertex the diag names (0: not checked) */
    static const struct { const char *file, *kind; int line, elem; } cases[] = {
        {"trunc_nodes.msh", "truncated", 12, 0},    {"count_nodes.msh", "bad-count", 12, 0},
        {"absurd_nodes.msh", "bad-count", 5, 0},    {"badnum.msh", "bad-number", 10, 1},
        {"unknown_node.msh", "unknown-node", 17, 7}, {"nan.msh", "nan-coordinate", 11, 2},
        {"version.msh", "unsupported-version", 2, 0}, {"short_block.msh", "bad-number", 18, 0},
        {"unknown_node22.msh", "unknown-node", 12, 1}, {"garbage.msh", "bad-header", 1, 0},
        {"inf.obj", "nan-coordinate", 3, 3},        {"index.obj", "bad-index", 5, 1},
        {"zero.obj", "bad-index", 4, 1},            {"short_face.obj", "bad-face", 4, 1},
        {"index.off", "bad-index", 6, 1},           {"absurd.off", "bad-count", 2, 0},
        {"trunc.off", "truncated", 5, 0},           {"index.mesh", "bad-index", 11, 1},
        {"absurd.mesh", "bad-count", 4, 0},         {"trunc.mesh", "truncated", 12, 2},
        {"index.vtk", "bad-index", 8, 1},           {"counts.vtk", "bad-number", 9, 0},
        {"nan.mesh", "nan-coordinate", 6, 2},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char path[256], where[300];
        snprintf(path, sizeof path, DATA "bad/%s", cases[i].file);
        snprintf(where, sizeof where, "%s:%d:", path, cases[i].line);
        hbl_soup s;
        hbl_diag d = {0};
        hbl_status st = hbl_read(path, HBL_FMT_AUTO, &s, &d);
        CHECKF(st == HBL_ERR_FORMAT, "%s: status %d", cases[i].file, (int)st);
        CHECKF(!strcmp(d.kind, cases[i].kind), "%s: kind %s, expected %s (%s)", cases[i].file,
               d.kind, cases[i].kind, d.message);
        CHECKF(strstr(d.message, where) != NULL && d.line == cases[i].line,
               "%s: message '%s' line %lld, expected %s", cases[i].file, d.message,
               (long long)d.line, where);
        CHECKF(!cases[i].elem || d.element == cases[i].elem, "%s: element %lld, expected %d",
               cases[i].file, (long long)d.element, cases[i].elem);
        CHECK(s.n_points == 0 && s.xyz == NULL); /* a failed read leaves an empty soup */
    }
}

/* Inputs the fuzzers found (each once crashed or tripped a sanitizer), kept as tests. */
TEST(fuzz_regressions)
{
    static const struct { const char *name, *text; hbl_status want; } cases[] = {
        /* a 19-digit count overflowed the integer parser */
        {"a.off", "OFF\n9999999999999999999 1 0\n", HBL_ERR_FORMAT},
        /* RequiredVertices before a second Vertices section wrote past point_fixed */
        {"b.mesh", "MeshVersionFormatted 2\nDimension 3\nVertices\n1\n0 0 0 0\n"
                   "RequiredVertices\n1\n1\nVertices\n2\n1 0 0 0\n0 1 0 0\nEnd\n", HBL_OK},
        /* a second CELL_TYPES leaked the first */
        {"c.vtk", "# vtk DataFile Version 2.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\n"
                  "POINTS 3 double\n0 0 0 1 0 0 0 1 0\nCELLS 1 4\n3 0 1 2\nCELL_TYPES 1\n5\n"
                  "CELL_TYPES 1\n5\n", HBL_ERR_FORMAT},
        /* physical tag INT32_MIN in $Entities was negated */
        {"d.msh", "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Entities\n0 0 1 0\n"
                  "1 0 0 0 1 1 1 1 -2147483648 0\n$EndEntities\n$Nodes\n0 0 0 0\n$EndNodes\n"
                  "$Elements\n0 0 0 0\n$EndElements\n", HBL_OK},
        /* a FIELD array of 10^18 tuples (x 16 components) overflowed the size check */
        {"f.vtk", "# vtk DataFile Version 2.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\n"
                  "POINTS 0 double\nCELL_DATA 0\nFIELD f 1\na 16 999999999999999999 int\n1\n",
         HBL_ERR_FORMAT},
        /* an empty node block indexed a NULL array */
        {"e.msh", "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 0 0 0\n2 1 0 0\n$EndNodes\n"
                  "$Elements\n0 0 0 0\n$EndElements\n", HBL_OK},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        hbl_soup s;
        hbl_diag d = {0};
        hbl_status st = hbl_read_buffer(cases[i].text, strlen(cases[i].text), HBL_FMT_AUTO,
                                        cases[i].name, &s, &d);
        CHECKF(st == cases[i].want, "%s: status %d (%s)", cases[i].name, (int)st, d.message);
        if (st == HBL_OK && !strcmp(cases[i].name, "b.mesh"))
            CHECK(s.n_points == 3 && s.point_fixed && s.point_fixed[0] == 1 &&
                  s.point_fixed[1] == 0 && s.point_fixed[2] == 0);
        hbl_soup_free(&s);
    }
}

/* ---- round trips ------------------------------------------------------------------ */

/* A soup exercising every field: coordinates that need 17 digits, triangles first then
 * quads (MEDIT groups faces by kind), tags in order of first appearance (OBJ numbers its
 * groups that way), one hexahedron, fixed points, group names. */
static void make_soup(hbl_soup *s, int with_polygon)
{
    memset(s, 0, sizeof *s);
    s->n_points = 9;
    s->xyz = malloc(27 * sizeof(double));
    for (int i = 0; i < 8; i++)
        for (int k = 0; k < 3; k++)
            s->xyz[3 * i + k] = C[i][k] * (1.0 / 3.0) + 0.1 * (k + 1) - (i == 5 ? 1e-300 : 0);
    s->xyz[24] = -2.5e17;
    s->xyz[25] = 4.9406564584124654e-324;
    s->xyz[26] = 0.30000000000000004;
    static const int32_t tri[2][3] = {{0, 3, 2}, {0, 2, 1}};
    static const int32_t quad[5][4] = {{4, 5, 6, 7}, {0, 1, 5, 4}, {2, 3, 7, 6},
                                       {0, 4, 7, 3}, {1, 2, 6, 5}};
    s->n_faces = 7 + with_polygon;
    s->face_off = malloc((size_t)(s->n_faces + 1) * sizeof(int64_t));
    s->face_vtx = malloc(40 * sizeof(int32_t));
    s->face_tag = malloc((size_t)s->n_faces * sizeof(int32_t));
    static const int32_t tags[8] = {1, 1, 2, 2, 3, 3, 3, 4};
    int64_t o = 0;
    s->face_off[0] = 0;
    for (int f = 0; f < s->n_faces; f++) {
        int k = f < 2 ? 3 : f < 7 ? 4 : 5;
        for (int j = 0; j < k; j++)
            s->face_vtx[o++] = f < 2 ? tri[f][j] : f < 7 ? quad[f - 2][j] : (int32_t)(j + 4);
        s->face_off[f + 1] = o;
        s->face_tag[f] = tags[f];
    }
    s->n_hexes = 1;
    s->hex_vtx = malloc(8 * sizeof(int32_t));
    s->hex_tag = malloc(sizeof(int32_t));
    for (int j = 0; j < 8; j++) s->hex_vtx[j] = j;
    s->hex_tag[0] = 7;
    s->point_fixed = calloc(9, 1);
    s->point_fixed[2] = s->point_fixed[8] = 1;
    s->n_groups = 2;
    s->groups = calloc(2, sizeof(hbl_group));
    s->groups[0] = (hbl_group){2, 2, "wall"};
    s->groups[1] = (hbl_group){3, 7, "boundary_layer"};
}

enum { KEEP_TAGS = 1, KEEP_HEX = 2, KEEP_GROUPS = 4, KEEP_FIXED = 8 };

static void compare_soups(const hbl_soup *a, const hbl_soup *b, int keep, const char *what)
{
    CHECKF(a->n_points == b->n_points, "%s: %lld points", what, (long long)b->n_points);
    if (a->n_points == b->n_points && a->n_points > 0)
        CHECKF(!memcmp(a->xyz, b->xyz, (size_t)(3 * a->n_points) * sizeof(double)),
               "%s: coordinates differ", what);
    CHECKF(a->n_faces == b->n_faces, "%s: %lld faces", what, (long long)b->n_faces);
    if (a->n_faces != b->n_faces) return;
    CHECKF(b->face_off != NULL && b->face_off[0] == 0, "%s: no face offsets", what);
    CHECKF(a->n_faces == 0 ||
               (!memcmp(a->face_off, b->face_off, (size_t)(a->n_faces + 1) * sizeof(int64_t)) &&
                !memcmp(a->face_vtx, b->face_vtx,
                        (size_t)a->face_off[a->n_faces] * sizeof(int32_t))),
           "%s: face corners differ", what);
    for (int64_t f = 0; f < a->n_faces; f++)
        CHECKF(b->face_tag[f] == ((keep & KEEP_TAGS) ? a->face_tag[f] : 0), "%s: face %lld tag %d",
               what, (long long)f, b->face_tag[f]);
    if (keep & KEEP_HEX) {
        CHECKF(b->n_hexes == a->n_hexes, "%s: %lld hexes", what, (long long)b->n_hexes);
        if (b->n_hexes == a->n_hexes && a->n_hexes > 0) {
            CHECKF(!memcmp(a->hex_vtx, b->hex_vtx, (size_t)(8 * a->n_hexes) * sizeof(int32_t)),
                   "%s: hex corners differ", what);
            for (int64_t h = 0; h < a->n_hexes; h++) CHECK(a->hex_tag[h] == b->hex_tag[h]);
        }
    } else {
        CHECKF(b->n_hexes == 0, "%s: hexes appeared", what);
    }
    if (keep & KEEP_GROUPS) {
        const hbl_group *g = find_group(b, 2, 2), *h = find_group(b, 3, 7);
        CHECKF(g && !strcmp(g->name, "wall"), "%s: face group name lost", what);
        if (keep & KEEP_HEX) CHECKF(h && !strcmp(h->name, "boundary_layer"), "%s: cell group", what);
    }
    if (keep & KEEP_FIXED) {
        CHECKF(b->point_fixed != NULL, "%s: no fixed points", what);
        for (int64_t i = 0; b->point_fixed && i < b->n_points; i++)
            CHECK(!a->point_fixed[i] == !b->point_fixed[i]);
    }
}

static void round_trip(const char *dir, const char *file, hbl_format fmt, int binary,
                       const hbl_soup *s, int keep)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", dir, file);
    hbl_write_options o;
    memset(&o, 0, sizeof o);
    o.binary = binary;
    hbl_diag d = {0};
    hbl_status st = hbl_write(path, fmt, s, &o, &d);
    CHECKF(st == HBL_OK, "write %s: %s", file, d.message);
    if (st != HBL_OK) return;
    hbl_soup r;
    if (!read_ok(path, HBL_FMT_AUTO, &r)) return;
    compare_soups(s, &r, keep, file);
    hbl_soup_free(&r);
}

TEST(round_trips)
{
    char *dir = test_tmpdir();
    if (!dir) SKIP("no temporary directory");
    hbl_soup s;
    make_soup(&s, 0);
    round_trip(dir, "a.msh", HBL_FMT_MSH41, 0, &s, KEEP_TAGS | KEEP_HEX | KEEP_GROUPS);
    round_trip(dir, "b.msh", HBL_FMT_MSH41, 1, &s, KEEP_TAGS | KEEP_HEX | KEEP_GROUPS);
    round_trip(dir, "c.msh", HBL_FMT_MSH22, 0, &s, KEEP_TAGS | KEEP_HEX | KEEP_GROUPS);
    round_trip(dir, "d.mesh", HBL_FMT_MEDIT, 0, &s, KEEP_TAGS | KEEP_HEX | KEEP_FIXED);
    round_trip(dir, "e.vtk", HBL_FMT_VTK, 0, &s, KEEP_TAGS | KEEP_HEX);
    round_trip(dir, "f.obj", HBL_FMT_OBJ, 0, &s, KEEP_TAGS);
    round_trip(dir, "g.off", HBL_FMT_OFF, 0, &s, 0);
    hbl_soup_free(&s);
    /* polygons: VTK, OBJ, OFF keep them; MSH and MEDIT refuse them and leave no file */
    make_soup(&s, 1);
    round_trip(dir, "p.vtk", HBL_FMT_VTK, 0, &s, KEEP_TAGS | KEEP_HEX);
    round_trip(dir, "p.obj", HBL_FMT_OBJ, 0, &s, KEEP_TAGS);
    round_trip(dir, "p.off", HBL_FMT_OFF, 0, &s, 0);
    static const char *refuse[] = {"p.msh", "p.mesh"};
    for (int i = 0; i < 2; i++) {
        char path[4096];
        snprintf(path, sizeof path, "%s/%s", dir, refuse[i]);
        hbl_diag d = {0};
        CHECK(hbl_write(path, HBL_FMT_AUTO, &s, NULL, &d) == HBL_ERR_INPUT);
        CHECK(!strcmp(d.kind, "polygon") && strstr(d.message, "face 8") != NULL);
        CHECK(!test_file_exists(path));
    }
    hbl_soup_free(&s);
    /* nothing but the written files is left in the folder (no temporary files) */
    char cmd[4200];
    snprintf(cmd, sizeof cmd, "test $(ls -A '%s' | wc -l) -eq 10", dir);
    CHECK(system(cmd) == 0);
    test_rmdir_rf(dir);
}

/* Degenerate soups still round trip: nothing at all, and hexahedra without faces. */
TEST(round_trips_empty_and_hex_only)
{
    char *dir = test_tmpdir();
    if (!dir) SKIP("no temporary directory");
    hbl_soup e;
    memset(&e, 0, sizeof e);
    static const struct { const char *file; hbl_format fmt; int binary; } f[] = {
        {"e.msh", HBL_FMT_MSH41, 0}, {"eb.msh", HBL_FMT_MSH41, 1}, {"e2.msh", HBL_FMT_MSH22, 0},
        {"e.mesh", HBL_FMT_MEDIT, 0}, {"e.vtk", HBL_FMT_VTK, 0},     {"e.obj", HBL_FMT_OBJ, 0},
        {"e.off", HBL_FMT_OFF, 0}};
    for (size_t i = 0; i < sizeof f / sizeof f[0]; i++) round_trip(dir, f[i].file, f[i].fmt, f[i].binary, &e, 0);
    hbl_soup h;
    make_soup(&h, 0);
    h.n_faces = 0; /* the arrays stay allocated: a soup may own more than it uses */
    for (size_t i = 0; i < 5; i++)
        round_trip(dir, f[i].file, f[i].fmt, f[i].binary, &h, KEEP_TAGS | KEEP_HEX);
    hbl_soup_free(&h);
    test_rmdir_rf(dir);
}

TEST(write_is_deterministic)
{
    char *dir = test_tmpdir();
    if (!dir) SKIP("no temporary directory");
    hbl_soup s;
    make_soup(&s, 0);
    char a[4096], b[4096], cmd[8300];
    snprintf(a, sizeof a, "%s/a.msh", dir);
    snprintf(b, sizeof b, "%s/b.msh", dir);
    CHECK(hbl_write(a, HBL_FMT_AUTO, &s, NULL, NULL) == HBL_OK);
    CHECK(hbl_write(b, HBL_FMT_AUTO, &s, NULL, NULL) == HBL_OK);
    snprintf(cmd, sizeof cmd, "cmp -s '%s' '%s'", a, b);
    CHECK(system(cmd) == 0);
    /* a folder that does not exist: a clean I/O error */
    snprintf(a, sizeof a, "%s/no/such/dir/x.vtk", dir);
    hbl_diag d = {0};
    CHECK(hbl_write(a, HBL_FMT_AUTO, &s, NULL, &d) == HBL_ERR_IO);
    hbl_soup_free(&s);
    test_rmdir_rf(dir);
}

static void io_backwards_runner(void *host, int64_t n, hbl_task_fn task, void *user)
{
    int *calls = host;
    (*calls)++;
    for (int64_t i = n - 1; i >= 0; i--) task(user, i);
}

/* The MSH 4.1 ASCII coordinates formatted in pieces on threads (more than one batch of
 * pieces: 70,001 points; values of every size and sign, -0, a denormal) give the bytes of
 * the one-thread writer, with hexbl's threads and with a host runner, and read back to the
 * same bits. */
TEST(msh41_threads_same_bytes)
{
    char *dir = test_tmpdir();
    if (!dir) SKIP("no temporary directory");
    enum { N = 70001 };
    hbl_soup s;
    memset(&s, 0, sizeof s);
    s.n_points = N;
    s.xyz = malloc(sizeof(double) * 3 * N);
    uint64_t r = 12345;
    for (int64_t i = 0; i < 3 * N; i++) {
        r = r * 6364136223846793005ull + 1442695040888963407ull;
        double m = (double)(r >> 11) / 9007199254740992.0 - 0.5;
        int e = (int)((r >> 3) % 41) - 20;
        s.xyz[i] = ldexp(m, 3 * e);
    }
    s.xyz[0] = -0.0;
    s.xyz[1] = 4.9406564584124654e-324;
    s.xyz[2] = -1.7976931348623157e308;
    int64_t off[2] = {0, 3};
    int32_t vtx[3] = {0, 1, 2};
    s.n_faces = 1;
    s.face_off = off;
    s.face_vtx = vtx;
    char path[3][4096], cmd[8300];
    int calls = 0;
    for (int k = 0; k < 3; k++) {
        snprintf(path[k], sizeof path[k], "%s/t%d.msh", dir, k);
        hbl_write_options o;
        memset(&o, 0, sizeof o);
        if (k == 1) o.parallel.threads = 3;
        if (k == 2) {
            o.parallel.run = io_backwards_runner;
            o.parallel.host = &calls;
        }
        hbl_diag d = {0};
        CHECKF(hbl_write(path[k], HBL_FMT_MSH41, &s, &o, &d) == HBL_OK, "%s", d.message);
    }
    CHECKF(calls >= 2, "the host runner was called %d times (2 batches of pieces)", calls);
    for (int k = 1; k < 3; k++) {
        snprintf(cmd, sizeof cmd, "cmp -s '%s' '%s'", path[0], path[k]);
        CHECKF(system(cmd) == 0, "writer %d: other bytes than the one-thread writer", k);
    }
    hbl_soup back;
    hbl_diag d = {0};
    CHECKF(hbl_read(path[1], HBL_FMT_AUTO, &back, &d) == HBL_OK, "%s", d.message);
    CHECK(back.n_points == N && !memcmp(back.xyz, s.xyz, sizeof(double) * 3 * N));
    hbl_soup_free(&back);
    free(s.xyz);
    test_rmdir_rf(dir);
}

/* Every proper prefix of an MSH file lacks its last $End line: each must fail cleanly. */
TEST(msh_prefixes_fail)
{
    char *dir = test_tmpdir();
    if (!dir) SKIP("no temporary directory");
    hbl_soup s;
    make_soup(&s, 0);
    for (int binary = 0; binary < 2; binary++) {
        char path[4096];
        snprintf(path, sizeof path, "%s/x.msh", dir);
        hbl_write_options o;
        memset(&o, 0, sizeof o);
        o.binary = binary;
        CHECK(hbl_write(path, HBL_FMT_MSH41, &s, &o, NULL) == HBL_OK);
        FILE *f = fopen(path, "rb");
        char buf[1 << 16];
        size_t n = f ? fread(buf, 1, sizeof buf - 1, f) : 0;
        if (f) fclose(f);
        CHECK(n > 100 && n < sizeof buf - 1);
        int bad = 0;
        for (size_t len = 0; len + 1 < n; len++) { /* the last byte is the final newline */
            char *copy = malloc(len + 1);
            memcpy(copy, buf, len);
            copy[len] = '\0';
            hbl_soup r;
            hbl_diag d = {0};
            if (hbl_read_buffer(copy, len, HBL_FMT_MSH41, "prefix.msh", &r, &d) != HBL_ERR_FORMAT)
                bad++;
            hbl_soup_free(&r);
            free(copy);
        }
        CHECKF(bad == 0, "binary=%d: %d prefixes did not fail", binary, bad);
    }
    hbl_soup_free(&s);
    test_rmdir_rf(dir);
}

/* Nodes on the curves and points of a surface in group "fixed" are fixed too (Gmsh
 * classifies each node on the lowest-dimensional entity); nodes elsewhere are not. */
TEST(msh41_fixed_closure)
{
    hbl_soup s;
    if (!read_ok(DATA "fixed41.msh", HBL_FMT_AUTO, &s)) return;
    static const uint8_t want[5] = {1, 1, 1, 0, 0};
    CHECK(s.n_points == 5 && s.point_fixed != NULL);
    for (int i = 0; s.point_fixed && i < 5 && i < s.n_points; i++)
        CHECKF(s.point_fixed[i] == want[i], "node %d fixed %d", i + 1, s.point_fixed[i]);
    static const int32_t ptag[5] = {1, 1, 1, 2, 1};
    for (int i = 0; s.point_tag && i < 5 && i < s.n_points; i++) CHECK(s.point_tag[i] == ptag[i]);
    const hbl_group *g = find_group(&s, 2, 1), *v = find_group(&s, 3, 1);
    CHECK(g && !strcmp(g->name, "fixed"));
    CHECK(v && !strcmp(v->name, "domain"));
    CHECK(find_group(&s, 2, 2) == NULL);
    hbl_soup_free(&s);
}

/* ---- untangler inputs: fixed vertices in both formats ------------------------------ */

TEST(untangle_inputs_fixed_vertices)
{
    char src[1024];
    snprintf(src, sizeof src, "%s/untangle/hex_n10_perturb_init.msh.gz", test_shared_dir());
    if (!test_file_exists(src)) SKIP("../shared/untangle not found");
    if (system("gzip --version >/dev/null 2>&1") != 0) SKIP("gzip not available");
    char *dir = test_tmpdir();
    if (!dir) SKIP("no temporary directory");
    char cmd[4096];
    snprintf(cmd, sizeof cmd,
             "gzip -dc '%s/untangle/hex_n10_perturb_init.msh.gz' > '%s/u.msh' && "
             "gzip -dc '%s/untangle/hex_n10_perturb_init.mesh.gz' > '%s/u.mesh'",
             test_shared_dir(), dir, test_shared_dir(), dir);
    CHECK(system(cmd) == 0);
    hbl_soup a, b;
    char pa[4096], pb[4096];
    snprintf(pa, sizeof pa, "%s/u.msh", dir);
    snprintf(pb, sizeof pb, "%s/u.mesh", dir);
    if (read_ok(pa, HBL_FMT_AUTO, &a)) {
        if (read_ok(pb, HBL_FMT_AUTO, &b)) {
            /* README: 1,000 hexes, boundary vertices fixed (11^3 - 9^3 = 602 of 1331) */
            CHECK(a.n_hexes == 1000 && b.n_hexes == 1000);
            CHECK(a.n_points == 1331 && b.n_points == 1331);
            int64_t fa = 0, fb = 0, same = 1;
            for (int64_t i = 0; a.point_fixed && b.point_fixed && i < a.n_points; i++) {
                fa += a.point_fixed[i];
                fb += b.point_fixed[i];
            }
            CHECKF(fa == 602 && fb == 602, "fixed: msh %lld, mesh %lld", (long long)fa,
                   (long long)fb);
            /* a fixed point lies on the boundary of the unit cube */
            for (int64_t i = 0; a.point_fixed && i < a.n_points; i++) {
                if (!a.point_fixed[i]) continue;
                const double *p = a.xyz + 3 * i;
                int on = 0;
                for (int k = 0; k < 3; k++) on |= fabs(p[k]) < 1e-9 || fabs(p[k] - 1) < 1e-9;
                if (!on) same = 0;
            }
            CHECK(same);
            const hbl_group *g = find_group(&a, 3, 1);
            CHECK(g && !strcmp(g->name, "domain"));
            hbl_soup_free(&b);
        }
        hbl_soup_free(&a);
    }
    test_rmdir_rf(dir);
}

/* ---- shared corpus ----------------------------------------------------------------- */

TEST(corpus_files_read)
{
    char path[1024];
    snprintf(path, sizeof path, "%s/corpus/index.tsv", test_shared_dir());
    FILE *f = fopen(path, "r");
    if (!f) SKIP("shared corpus (../shared/corpus/index.tsv) not found");
    char line[4096];
    int n_read = 0;
    int first = 1;
    while (fgets(line, sizeof line, f)) {
        if (first) {
            first = 0;
            continue;
        }
        char *cols[8] = {0};
        int nc = 0;
        for (char *p = strtok(line, "\t\n"); p && nc < 8; p = strtok(NULL, "\t\n")) cols[nc++] = p;
        if (nc < 6) continue;
        const char *file = cols[0];
        size_t fl = strlen(file);
        if (fl > 3 && !strcmp(file + fl - 3, ".gz")) continue;
        long nv = atol(cols[3]), nq = atol(cols[4]), nt = atol(cols[5]);
        snprintf(path, sizeof path, "%s/corpus/%s", test_shared_dir(), file);
        hbl_soup s;
        hbl_diag d = {0};
        hbl_status st = hbl_read(path, HBL_FMT_AUTO, &s, &d);
        CHECKF(st == HBL_OK, "%s: %s", file, d.message);
        if (st != HBL_OK) continue;
        long q = 0, t = 0;
        for (int64_t i = 0; i < s.n_faces; i++) {
            int64_t k = s.face_off[i + 1] - s.face_off[i];
            q += k == 4;
            t += k == 3;
        }
        CHECKF(s.n_points == nv && q == nq && t == nt,
               "%s: %lld points %ld quads %ld triangles, index says %ld %ld %ld", file,
               (long long)s.n_points, q, t, nv, nq, nt);
        n_read++;
        hbl_soup_free(&s);
    }
    fclose(f);
    CHECK(n_read > 10);
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    RUN(msh41_ascii_cube);
    RUN(msh22_ascii_cube);
    RUN(medit_cube);
    RUN(msh41_binary_cube);
    RUN(msh22_binary_cube);
    RUN(obj_cube);
    RUN(off_cube);
    RUN(vtk_legacy_cube);
    RUN(vtk51_cube);
    RUN(format_override);
    RUN(crlf_line_ends);
    RUN(msh_sparse_and_duplicate_tags);
    RUN(bad_files_fail_with_place);
    RUN(fuzz_regressions);
    RUN(round_trips);
    RUN(round_trips_empty_and_hex_only);
    RUN(write_is_deterministic);
    RUN(msh41_threads_same_bytes);
    RUN(msh_prefixes_fail);
    RUN(msh41_fixed_closure);
    RUN(untangle_inputs_fixed_vertices);
    RUN(corpus_files_read);
    TEST_MAIN_END();
}
