/* t_core.c -- diagnostics and the locale-independent number parser. */
#include "test.h"

#include "hbl_internal.h"

#include <locale.h>
#include <stdint.h>

/* Deterministic xorshift so that failures reproduce. */
static uint64_t rng_next(uint64_t *s)
{
    *s ^= *s << 13;
    *s ^= *s >> 7;
    *s ^= *s << 17;
    return *s;
}

static int same_bits(double a, double b) { return memcmp(&a, &b, sizeof a) == 0; }

TEST(parse_double_matches_strtod)
{
    const char *cases[] = {"0",        "-0",         "1",          "1.5",
                           "-2.25e3",  "3.14159265358979311600", "1e-300", "1e308",
                           "2.2250738585072014e-308", "0.1",      "123456789012345678",
                           ".5",       "5.",         "+7",         "1E5",
                           "4.9406564584124654e-324", "0.000000000000000000000000123"};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        double a = 0, b = strtod(cases[i], NULL);
        size_t n = hbli_parse_double(cases[i], cases[i] + strlen(cases[i]), &a);
        CHECKF(n == strlen(cases[i]), "%s consumed %zu", cases[i], n);
        CHECKF(same_bits(a, b), "%s -> %.17g, strtod %.17g", cases[i], a, b);
    }
    /* random doubles printed with 6, 12, 16 and 17 significant digits */
    uint64_t s = 0x9E3779B97F4A7C15u;
    int bad = 0;
    for (int i = 0; i < 200000; i++) {
        uint64_t r = rng_next(&s);
        double x = (double)(int64_t)(r >> 11) / 9007199254740992.0 *
                   pow(10.0, (double)((int)(r % 41) - 20));
        if (r & 1) x = -x;
        char buf[64];
        snprintf(buf, sizeof buf, "%.*g", (int)(6 + (r >> 3) % 12), x);
        double a = 0, b = strtod(buf, NULL);
        hbli_parse_double(buf, buf + strlen(buf), &a);
        if (!same_bits(a, b) && bad++ < 5) CHECKF(0, "%s -> %.17g, strtod %.17g", buf, a, b);
    }
    CHECK(bad == 0);
}

/* 16-19 significant digits (the long-double fast path), including decimal strings just
 * around the midpoint of two neighbouring doubles, where double rounding would show. */
TEST(parse_double_long_mantissas_exact)
{
    uint64_t s = 0x2545F4914F6CDD1Du;
    int bad = 0;
    for (int i = 0; i < 300000; i++) {
        uint64_t r = rng_next(&s);
        double x = (double)(r >> 11) / 9007199254740992.0 * pow(10.0, (double)((int)(r % 31) - 15));
        if (x == 0) continue;
        char buf[64];
        if (i % 3 == 2) {
            /* a point within 1e-19 relative of the midpoint of x and its successor */
            long double mid = ((long double)x + (long double)nextafter(x, INFINITY)) / 2;
            snprintf(buf, sizeof buf, "%.*Lg", 17 + (int)(r >> 40) % 3, mid);
        } else
            snprintf(buf, sizeof buf, "%.*g", 16 + (int)((r >> 5) % 4), x);
        double a = 0, b = strtod(buf, NULL);
        size_t n = hbli_parse_double(buf, buf + strlen(buf), &a);
        if ((n != strlen(buf) || !same_bits(a, b)) && bad++ < 5)
            CHECKF(0, "%s -> %.17g, strtod %.17g", buf, a, b);
    }
    CHECK(bad == 0);
}

TEST(parse_double_rejects_garbage)
{
    double v = 42;
    const char *abc = "abc", *empty = "", *minus = "-";
    CHECK(hbli_parse_double(abc, abc + 3, &v) == 0);
    CHECK(hbli_parse_double(empty, empty, &v) == 0);
    CHECK(hbli_parse_double(minus, minus + 1, &v) == 0);
    CHECK(v == 42);
    const char *t = "12x";
    CHECK(hbli_parse_double(t, t + 3, &v) == 2 && v == 12);
}

TEST(parse_double_ignores_locale)
{
    /* If a comma-decimal locale exists here, a host that selected it must not change how
     * we read "1.5". Where none is installed the test still checks the C locale. */
    const char *l = setlocale(LC_NUMERIC, "de_DE.UTF-8");
    if (!l) l = setlocale(LC_NUMERIC, "fr_FR.UTF-8");
    double v = 0;
    const char *t = "1.5e0000000000001";
    CHECK(hbli_parse_double(t, t + strlen(t), &v) == strlen(t));
    CHECK(v == 15.0);
    t = "1.25";
    CHECK(hbli_parse_double(t, t + 4, &v) == 4 && v == 1.25);
    setlocale(LC_NUMERIC, "C");
}

TEST(diag_keeps_first_error)
{
    hbl_diag d = {0};
    CHECK(hbli_fail(&d, HBL_ERR_INPUT, "open-edge", 12, 7, "edge %d open", 3) ==
          HBL_ERR_INPUT);
    hbli_fail(&d, HBL_ERR_FORMAT, "other", 1, 1, "second");
    CHECK(d.status == HBL_ERR_INPUT);
    CHECK(!strcmp(d.kind, "open-edge"));
    CHECK(strstr(d.message, "edge 3 open") != NULL);
    CHECK(d.line == 12 && d.element == 7);
    CHECK(hbli_fail(NULL, HBL_ERR_IO, "x", 0, 0, "y") == HBL_ERR_IO);
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    RUN(parse_double_matches_strtod);
    RUN(parse_double_long_mantissas_exact);
    RUN(parse_double_rejects_garbage);
    RUN(parse_double_ignores_locale);
    RUN(diag_keeps_first_error);
    TEST_MAIN_END();
}
