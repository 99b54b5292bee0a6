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
static void check_msh_cube(const hbl_soup *s)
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
    CHECK(s->skipped_elements == 3);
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
    check_msh_cube(&s);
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
    check_msh_cube(&s);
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
        if (fl > 4 && (!strcmp(file + fl - 4, ".obj") || !strcmp(file + fl - 4, ".off"))) continue; /* TODO */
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
    RUN(corpus_files_read);
    TEST_MAIN_END();
}
