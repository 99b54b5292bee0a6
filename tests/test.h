/*
 * test.h -- the project's own small test harness (header only, no dependencies).
 *
 * Each tests/t_*.c is one test program:
 *
 *     #include "test.h"
 *     TEST(cube_reads) { CHECK(x == 1); CHECK_NEAR(a, b, 1e-12); }
 *     TEST(needs_corpus) { if (!dir_exists(...)) SKIP("../shared/corpus not found"); }
 *     int main(int argc, char **argv) {
 *         TEST_MAIN_BEGIN(argc, argv); RUN(cube_reads); RUN(needs_corpus); TEST_MAIN_END();
 *     }
 *
 * Each file lists its tests in main between TEST_MAIN_BEGIN and TEST_MAIN_END with
 * RUN(name), so no shared registration table is needed. A program prints one line per
 * failed check and per skip, and ends with "N passed, N failed" (and "N skipped" before it
 * when any). Exit status 1 if any test failed. tests/run.sh adds the programs up.
 * Include this header first: it sets the POSIX level for mkdtemp.
 */
#ifndef HBL_TEST_H
#define HBL_TEST_H

#ifndef _POSIX_C_SOURCE
#define _POSIX_C_SOURCE 200809L
#endif
#undef NDEBUG
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct test_state {
    int failed_checks; /* checks failed in the current test */
    int skipped;       /* current test called SKIP */
    int n_pass, n_fail, n_skip;
    const char *name;
} test_state;

static test_state test_g; /* one per test program; the library itself has no globals */

#define TEST(name) static void test_##name(void)

#define CHECK(cond)                                                                      \
    do {                                                                                 \
        if (!(cond)) {                                                                   \
            test_g.failed_checks++;                                                      \
            printf("FAIL %s: %s:%d: %s\n", test_g.name, __FILE__, __LINE__, #cond);      \
        }                                                                                \
    } while (0)

#define CHECKF(cond, ...)                                                                \
    do {                                                                                 \
        if (!(cond)) {                                                                   \
            test_g.failed_checks++;                                                      \
            printf("FAIL %s: %s:%d: %s: ", test_g.name, __FILE__, __LINE__, #cond);      \
            printf(__VA_ARGS__);                                                         \
            printf("\n");                                                                \
        }                                                                                \
    } while (0)

#define CHECK_NEAR(a, b, tol)                                                            \
    do {                                                                                 \
        double a_ = (double)(a), b_ = (double)(b);                                       \
        if (!(fabs(a_ - b_) <= (tol))) {                                                 \
            test_g.failed_checks++;                                                      \
            printf("FAIL %s: %s:%d: %s = %.17g, expected %s = %.17g (tol %g)\n",         \
                   test_g.name, __FILE__, __LINE__, #a, a_, #b, b_, (double)(tol));      \
        }                                                                                \
    } while (0)

/* Mark the current test as skipped (with a reason) and leave it. */
#define SKIP(reason)                                                                     \
    do {                                                                                 \
        test_g.skipped = 1;                                                              \
        printf("SKIP %s: %s\n", test_g.name, reason);                                    \
        return;                                                                          \
    } while (0)

/* Run one test if it matches the optional filter argv[1]. */
#define RUN(tname)                                                                        \
    do {                                                                                 \
        if (test_filter && !strstr(#tname, test_filter)) break;                           \
        test_g.name = #tname;                                                             \
        test_g.failed_checks = 0;                                                        \
        test_g.skipped = 0;                                                              \
        test_##tname();                                                                   \
        if (test_g.failed_checks) test_g.n_fail++;                                       \
        else if (test_g.skipped) test_g.n_skip++;                                        \
        else test_g.n_pass++;                                                            \
    } while (0)

#define TEST_MAIN_BEGIN(argc, argv)                                                      \
    const char *test_filter = (argc) > 1 ? (argv)[1] : NULL;                             \
    (void)test_filter

#define TEST_MAIN_END()                                                                  \
    do {                                                                                 \
        if (test_g.n_skip) printf("%d skipped\n", test_g.n_skip);                        \
        printf("%d passed, %d failed\n", test_g.n_pass, test_g.n_fail);                  \
        return test_g.n_fail ? 1 : 0;                                                    \
    } while (0)

/* ---- helpers shared by test programs ------------------------------------------------ */

#include <sys/stat.h>
#include <unistd.h>

static inline int test_dir_exists(const char *p)
{
    struct stat st;
    return stat(p, &st) == 0 && S_ISDIR(st.st_mode);
}

static inline int test_file_exists(const char *p)
{
    struct stat st;
    return stat(p, &st) == 0 && S_ISREG(st.st_mode);
}

/* A fresh temporary directory (mkdtemp under $TMPDIR or /tmp); the caller removes it
 * with test_rmdir_rf. Returns a static-lifetime-per-call malloc'd string. */
static inline char *test_tmpdir(void)
{
    const char *base = getenv("TMPDIR");
    if (!base || !*base) base = "/tmp";
    size_t n = strlen(base) + 32;
    char *p = malloc(n);
    if (!p) return NULL;
    snprintf(p, n, "%s/hexbl-test-XXXXXX", base);
    if (!mkdtemp(p)) {
        free(p);
        return NULL;
    }
    return p;
}

static inline void test_rmdir_rf(char *dir)
{
    if (!dir) return;
    char cmd[4096];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    if (system(cmd) != 0) printf("warning: could not remove %s\n", dir);
    free(dir);
}

/* Where the shared folder is: $HBL_SHARED or ../shared relative to the repository. */
static inline const char *test_shared_dir(void)
{
    const char *e = getenv("HBL_SHARED");
    if (e && *e) return e;
    return "../shared";
}

/* A path our readers can open for dir/file: the file itself, or for "x.gz" a copy unpacked
 * with gzip -dc into tmp as "x" (so the format still follows from the extension). The
 * shared folder is never written. Returns 0, or -1 if the unpacking failed. */
static inline int test_readable_copy(const char *dir, const char *file, const char *tmp, char *out,
                                     size_t n)
{
    size_t len = strlen(file);
    if (len > 3 && !strcmp(file + len - 3, ".gz")) {
        snprintf(out, n, "%s/%.*s", tmp, (int)(len - 3), file);
        size_t cn = strlen(dir) + strlen(file) + strlen(out) + 32;
        char *cmd = malloc(cn);
        if (!cmd) return -1;
        snprintf(cmd, cn, "gzip -dc '%s/%s' > '%s'", dir, file, out);
        int rc = system(cmd);
        free(cmd);
        return rc == 0 ? 0 : -1;
    }
    snprintf(out, n, "%s/%s", dir, file);
    return 0;
}

#endif /* HBL_TEST_H */
