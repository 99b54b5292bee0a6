/*
 * core.c -- status strings, diagnostics, allocation helpers, clock, number parsing.
 * Nothing here prints: messages go into the caller's hbl_diag or its log callback.
 */
#define _POSIX_C_SOURCE 200809L
#include "hbl_internal.h"

#include <errno.h>
#include <locale.h>
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

const char *hbl_version(void) { return HBL_VERSION_STRING; }

const char *hbl_status_string(hbl_status s)
{
    switch (s) {
    case HBL_OK: return "ok";
    case HBL_ERR_NOMEM: return "out of memory";
    case HBL_ERR_IO: return "i/o error";
    case HBL_ERR_FORMAT: return "bad file format";
    case HBL_ERR_INPUT: return "bad input mesh";
    case HBL_ERR_INFEASIBLE: return "infeasible constraints";
    case HBL_ERR_BUDGET: return "budget exhausted";
    case HBL_ERR_USAGE: return "bad usage";
    case HBL_ERR_INTERNAL: return "internal error";
    }
    return "unknown status";
}

hbl_status hbli_fail(hbl_diag *d, hbl_status st, const char *kind, int64_t line,
                     int64_t element, const char *fmt, ...)
{
    if (!d || d->status != HBL_OK) return st; /* keep the first error: it is the cause */
    d->status = st;
    snprintf(d->kind, sizeof d->kind, "%s", kind ? kind : "error");
    d->line = line;
    d->element = element;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(d->message, sizeof d->message, fmt, ap);
    va_end(ap);
    return st;
}

static void emit(hbl_diag *d, int level, const char *fmt, va_list ap)
{
    if (!d || !d->log) return;
    char buf[1024];
    vsnprintf(buf, sizeof buf, fmt, ap);
    d->log(d->log_user, level, buf);
}

void hbli_warn(hbl_diag *d, const char *fmt, ...)
{
    if (!d) return;
    d->n_warnings++;
    va_list ap;
    va_start(ap, fmt);
    emit(d, 0, fmt, ap);
    va_end(ap);
}

void hbli_info(hbl_diag *d, int level, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    emit(d, level, fmt, ap);
    va_end(ap);
}

void hbli_pass_error(hbl_diag *d, const hbl_diag *q)
{
    if (!d || d->status != HBL_OK || q->status == HBL_OK) return;
    d->status = q->status;
    memcpy(d->kind, q->kind, sizeof d->kind);
    memcpy(d->message, q->message, sizeof d->message);
    d->line = q->line;
    d->element = q->element;
}

hbl_status hbli_nomem(hbl_diag *d, const char *what)
{
    return hbli_fail(d, HBL_ERR_NOMEM, "out-of-memory", 0, 0, "out of memory allocating %s",
                     what);
}

void *hbli_malloc(size_t n, size_t size)
{
    if (size && n > SIZE_MAX / size) return NULL;
    size_t b = n * size;
    return malloc(b ? b : 1);
}

void *hbli_calloc(size_t n, size_t size)
{
    if (n == 0 || size == 0) return calloc(1, 1);
    return calloc(n, size);
}

void *hbli_realloc(void *p, size_t n, size_t size)
{
    if (size && n > SIZE_MAX / size) return NULL;
    size_t b = n * size;
    return realloc(p, b ? b : 1);
}

int hbli_grow(void **p, int64_t *cap, int64_t need, size_t size)
{
    if (need <= *cap) return 0;
    int64_t nc = *cap > 0 ? *cap : 16;
    while (nc < need) {
        if (nc > INT64_MAX / 2) return -1;
        nc *= 2;
    }
    if ((uint64_t)nc > SIZE_MAX / size) return -1;
    void *q = realloc(*p, (size_t)nc * size);
    if (!q) return -1;
    *p = q;
    *cap = nc;
    return 0;
}

int64_t hbl_peak_rss_bytes(void)
{
#if defined(__linux__)
    FILE *f = fopen("/proc/self/status", "r");
    if (!f) return -1;
    char line[256];
    long long kb = -1;
    while (fgets(line, sizeof line, f))
        if (!strncmp(line, "VmHWM:", 6)) {
            char *end;
            kb = strtoll(line + 6, &end, 10);
            if (end == line + 6) kb = -1;
            break;
        }
    fclose(f);
    return kb >= 0 ? (int64_t)kb * 1024 : -1;
#else
    return -1;
#endif
}

double hbli_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int hbli_budget_over(hbli_budget *b)
{
    if (!b) return 0;
    if (b->work_end > 0 && b->work >= b->work_end) return 1;
    if (b->deadline > 0 && hbli_now() >= b->deadline) {
        if (b->work_end > 0) b->wall_hit = 1;
        return 1;
    }
    return 0;
}

int64_t hbli_budget_work_left(const hbli_budget *b)
{
    if (!b || b->work_end <= 0) return -1;
    return b->work < b->work_end ? b->work_end - b->work : 0;
}

double hbli_budget_time_left(const hbli_budget *b)
{
    return b && b->deadline > 0 ? b->deadline - hbli_now() : HUGE_VAL;
}

/*
 * Locale-independent strtod with a fast path.
 *
 * Fast path (Clinger): a decimal with at most 15 significant digits and a power of ten
 * |k| <= 22 converts exactly as m * 10^k or m / 10^k, because m and 10^k are both exact
 * doubles and one IEEE operation rounds correctly. That covers nearly every coordinate a
 * mesher writes with %.16g or less. Everything else (17-digit round-trip output, huge
 * exponents, inf/nan) goes to strtod on a copy whose '.' is replaced by the locale's
 * decimal point, so a host program's setlocale() cannot change how we read "1.5".
 */
static const double pow10_exact[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                       1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                       1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

static size_t parse_double_slow(const char *s, size_t len, double *out)
{
    char buf[256];
    size_t n = 0;
    while (n < len && n < sizeof buf - 1) {
        char c = s[n];
        if ((c >= '0' && c <= '9') || c == '.' || c == '+' || c == '-' || c == 'e' ||
            c == 'E' || (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z'))
            buf[n] = c;
        else
            break;
        n++;
    }
    if (n == 0) return 0;
    buf[n] = '\0';
    const char *dp = localeconv()->decimal_point;
    if (dp && dp[0] && dp[0] != '.' && dp[1] == '\0')
        for (size_t i = 0; i < n; i++)
            if (buf[i] == '.') buf[i] = dp[0];
    char *ep = NULL;
    errno = 0;
    double v = strtod(buf, &ep);
    if (ep == buf) return 0;
    *out = v;
    return (size_t)(ep - buf);
}

/*
 * Second fast path, for the 16 to 19 significant digits that mesh writers print (%.16g,
 * %.17g), where m no longer fits a double's 53 bits. With the x87 80-bit long double, m
 * (< 10^19 < 2^64) and 10^k (k <= 27, since 5^27 < 2^64) are exact, so r = m * 10^k or
 * m / 10^k is the true value correctly rounded to 64 bits. Rounding r to 53 bits then gives
 * the correctly rounded double unless r itself lies exactly on a midpoint between two
 * doubles (its 11 low mantissa bits are 10000000000): r and the true value are within half
 * a 64-bit ulp, and the midpoints are 64-bit grid points, so they can only straddle one by
 * being equal to it. That single ambiguous pattern goes to strtod.
 */
#if defined(__x86_64__) && LDBL_MANT_DIG == 64
#define HBLI_X87_LONG_DOUBLE 1
static const long double pow10_ld[28] = {
    1e0L,  1e1L,  1e2L,  1e3L,  1e4L,  1e5L,  1e6L,  1e7L,  1e8L,  1e9L,
    1e10L, 1e11L, 1e12L, 1e13L, 1e14L, 1e15L, 1e16L, 1e17L, 1e18L, 1e19L,
    1e20L, 1e21L, 1e22L, 1e23L, 1e24L, 1e25L, 1e26L, 1e27L};

static int long_double_path(uint64_t m, int exp10, double *out)
{
    long double r = exp10 < 0 ? (long double)m / pow10_ld[-exp10] : (long double)m * pow10_ld[exp10];
    uint64_t mant; /* x87 extended: the explicit 64-bit significand comes first */
    memcpy(&mant, &r, sizeof mant);
    if ((mant & 0x7FF) == 0x400) return 0;
    *out = (double)r;
    return 1;
}
#else
#define HBLI_X87_LONG_DOUBLE 0
#endif

size_t hbli_parse_double(const char *s, const char *end, double *out)
{
    size_t len = (size_t)(end - s), i = 0;
    int neg = 0;
    if (i < len && (s[i] == '-' || s[i] == '+')) neg = s[i++] == '-';
    uint64_t m = 0;
    int ndig = 0, exp10 = 0, any = 0;
    while (i < len && s[i] == '0') { i++; any = 1; } /* leading zeros are not significant */
    while (i < len && s[i] >= '0' && s[i] <= '9') {
        if (ndig < 19) m = m * 10 + (uint64_t)(s[i] - '0');
        else exp10++;
        ndig++; i++; any = 1;
    }
    if (i < len && s[i] == '.') {
        i++;
        if (ndig == 0)
            while (i < len && s[i] == '0') { i++; exp10--; any = 1; }
        while (i < len && s[i] >= '0' && s[i] <= '9') {
            if (ndig < 19) { m = m * 10 + (uint64_t)(s[i] - '0'); exp10--; }
            ndig++; i++; any = 1;
        }
    }
    if (!any) return parse_double_slow(s, len, out); /* inf, nan, or not a number */
    if (i < len && (s[i] == 'e' || s[i] == 'E')) {
        size_t j = i + 1;
        int eneg = 0, e = 0, edig = 0;
        if (j < len && (s[j] == '-' || s[j] == '+')) eneg = s[j++] == '-';
        while (j < len && s[j] >= '0' && s[j] <= '9') {
            if (e < 100000) e = e * 10 + (s[j] - '0');
            j++; edig++;
        }
        if (edig) {
            exp10 += eneg ? -e : e;
            i = j;
        }
    }
    if (ndig <= 15 && exp10 >= -22 && exp10 <= 22) {
        double v = (double)m;
        v = exp10 < 0 ? v / pow10_exact[-exp10] : v * pow10_exact[exp10];
        *out = neg ? -v : v;
        return i;
    }
#if HBLI_X87_LONG_DOUBLE
    if (ndig <= 19 && exp10 >= -27 && exp10 <= 27 && m != 0) {
        double v;
        if (long_double_path(m, exp10, &v)) {
            *out = neg ? -v : v;
            return i;
        }
    }
#endif
    size_t k = parse_double_slow(s, len, out);
    return k ? k : i;
}
