/*
 * t_hblp.c -- the .hblp reader and writer (hblp.c): every malformed case of
 * ../shared/formats/hblp.md is refused with an error naming its line; a written problem
 * reads back identically.
 */
#include "test.h"

#include "hbl_internal.h"

static const char *good =
    "# comment\n"
    "hblp 1\n"          /* 2 */
    "vars 4\n"          /* 3 */
    "v 0 1 2 1.0 0\n"   /* 4 */
    "v 1 2 3 2.0 1\n"   /* 5 */
    "v 2 2 3 2.0 1\n"   /* 6 */
    "v 3 2 2 2.0 3\n"   /* 7 */
    "polys 1\n"         /* 8 */
    "p 4 0 1 2 3\n"     /* 9 */
    "end\n"             /* 10 */
    "anything after end is ignored\n";

TEST(good_file_reads)
{
    hbl_problem p;
    hbl_diag d = {0};
    CHECK(hbl_problem_read_buffer(good, strlen(good), "good", &p, &d) == HBL_OK);
    CHECK(p.n_vars == 4 && p.n_polys == 1);
    CHECK(p.lo[0] == 1 && p.hi[0] == 2 && p.lo[3] == 2 && p.hi[3] == 2);
    CHECK(p.ideal[1] == 2.0 && p.priority[3] == 3);
    CHECK(p.poly_off[1] == 4 && p.poly_var[2] == 2);
    hbl_problem_free(&p);
    /* CRLF and tabs are tolerated */
    const char *crlf = "hblp 1\r\nvars 3\r\nv 0 1 2 1.5 0\r\nv\t1 1 2 1.5 0\r\nv 2 1 2 1.5 0\r\n"
                       "polys 1\r\np 3 0 1 2\r\nend\r\n";
    CHECK(hbl_problem_read_buffer(crlf, strlen(crlf), "crlf", &p, &d) == HBL_OK);
    CHECK(p.n_vars == 3 && p.ideal[1] == 1.5);
    hbl_problem_free(&p);
}

/* Replace line `line` (1-based) of the good file by `text` (NULL: drop the rest from
 * that line on), then read; the error must name the expected line. */
static void expect_bad(const char *what, int line, const char *text, int64_t want_line)
{
    char buf[2048];
    size_t n = 0;
    const char *s = good;
    int cur = 1;
    while (*s) {
        const char *e = strchr(s, '\n');
        size_t len = (size_t)(e - s) + 1;
        if (cur == line) {
            if (!text) break;
            n += (size_t)snprintf(buf + n, sizeof buf - n, "%s\n", text);
        } else {
            memcpy(buf + n, s, len);
            n += len;
        }
        s += len;
        cur++;
    }
    hbl_problem p;
    hbl_diag d = {0};
    hbl_status st = hbl_problem_read_buffer(buf, n, "bad.hblp", &p, &d);
    CHECKF(st == HBL_ERR_FORMAT, "%s: status %d", what, st);
    CHECKF(d.line == want_line, "%s: line %lld, expected %lld (%s)", what, (long long)d.line,
           (long long)want_line, d.message);
    char tag[64];
    snprintf(tag, sizeof tag, "bad.hblp:%lld:", (long long)want_line);
    CHECKF(strstr(d.message, tag) != NULL, "%s: message '%s'", what, d.message);
    if (st == HBL_OK) hbl_problem_free(&p);
}

TEST(malformed_cases_name_the_line)
{
    expect_bad("missing header", 2, "vars 4", 2);
    expect_bad("wrong version", 2, "hblp 2", 2);
    expect_bad("vars count larger than lines", 3, "vars 5", 8);
    expect_bad("vars count smaller than lines", 3, "vars 3", 7);
    expect_bad("index out of order", 5, "v 2 2 3 2.0 1", 5);
    expect_bad("lo > hi", 5, "v 1 3 2 2.0 1", 5);
    expect_bad("value above 4", 5, "v 1 2 5 2.0 1", 5);
    expect_bad("value below 1", 5, "v 1 0 2 2.0 1", 5);
    expect_bad("bad ideal", 5, "v 1 2 3 two 1", 5);
    expect_bad("missing priority", 5, "v 1 2 3 2.0", 5);
    expect_bad("extra token", 5, "v 1 2 3 2.0 1 9", 5);
    expect_bad("polys count larger", 8, "polys 2", 10);
    expect_bad("m < 3", 9, "p 2 0 1", 9);
    expect_bad("m does not match", 9, "p 4 0 1 2", 9);
    expect_bad("m smaller than the list", 9, "p 3 0 1 2 3", 9);
    expect_bad("variable out of range", 9, "p 4 0 1 2 4", 9);
    expect_bad("negative variable", 9, "p 4 0 1 -2 3", 9);
    expect_bad("repeated variable", 9, "p 4 0 1 2 1", 9);
    expect_bad("truncated before end", 10, NULL, 10);
    expect_bad("truncated in the polygons", 9, NULL, 9);
    expect_bad("truncated in the variables", 6, NULL, 6);
    expect_bad("huge count", 3, "vars 2000000000", 3);
    expect_bad("no end keyword", 10, "fin", 10);
}

TEST(write_read_round_trip)
{
    hbl_problem p;
    hbl_diag d = {0};
    const char *src = "hblp 1\nvars 3\nv 0 1 2 0.84866700000000001 5\nv 1 2 4 2.718281828459045 -1\n"
                      "v 2 1 1 1 0\npolys 2\np 3 0 1 2\np 3 2 1 0\nend\n";
    CHECK(hbl_problem_read_buffer(src, strlen(src), "src", &p, &d) == HBL_OK);
    char *dir = test_tmpdir();
    if (!dir) {
        CHECKF(0, "tmpdir");
        hbl_problem_free(&p);
        return;
    }
    char path[1200];
    snprintf(path, sizeof path, "%s/x.hblp", dir);
    CHECK(hbl_problem_write(path, &p, "two lines\nof comment", &d) == HBL_OK);
    hbl_problem q;
    CHECK(hbl_problem_read(path, &q, &d) == HBL_OK);
    CHECK(q.n_vars == p.n_vars && q.n_polys == p.n_polys);
    for (int v = 0; v < p.n_vars && v < q.n_vars; v++) {
        CHECK(q.lo[v] == p.lo[v] && q.hi[v] == p.hi[v] && q.priority[v] == p.priority[v]);
        CHECK(memcmp(&q.ideal[v], &p.ideal[v], sizeof(double)) == 0);
    }
    CHECK(q.poly_off[2] == 6 && q.poly_var[3] == 2 && q.poly_var[5] == 0);
    hbl_problem_free(&q);
    /* what version 1 cannot hold is refused, not written wrong: a repeated variable
     * (grouped edges) and a two-variable polygon (two-edge vertex) */
    p.poly_var[1] = 0;
    hbl_diag d2 = {0};
    CHECK(hbl_problem_write(path, &p, NULL, &d2) == HBL_ERR_USAGE && !strcmp(d2.kind, "not-expressible"));
    p.poly_var[1] = 1;
    p.poly_off[1] = 2;
    hbl_diag d3 = {0};
    CHECK(hbl_problem_write(path, &p, NULL, &d3) == HBL_ERR_USAGE && !strcmp(d3.kind, "not-expressible"));
    p.poly_off[1] = 3;
    hbl_problem_free(&p);
    CHECK(hbl_problem_read("/nonexistent/x.hblp", &q, &d) == HBL_ERR_IO);
    test_rmdir_rf(dir);
}

TEST(shared_problems_read)
{
    const char *names[] = {"s012_skijump_d1", "s384_egg5x5", "t1w_apex4_ones_1to4"};
    char path[1200];
    snprintf(path, sizeof path, "%s/problems", test_shared_dir());
    if (!test_dir_exists(path)) SKIP("../shared/problems not found");
    for (size_t i = 0; i < 3; i++) {
        snprintf(path, sizeof path, "%s/problems/%s.hblp", test_shared_dir(), names[i]);
        hbl_problem p;
        hbl_diag d = {0};
        CHECKF(hbl_problem_read(path, &p, &d) == HBL_OK, "%s", d.message);
        CHECK(p.n_vars > 0 && p.n_polys > 0);
        hbl_problem_free(&p);
    }
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    RUN(good_file_reads);
    RUN(malformed_cases_name_the_line);
    RUN(write_read_round_trip);
    RUN(shared_problems_read);
    TEST_MAIN_END();
}
