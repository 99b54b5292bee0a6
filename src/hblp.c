/*
 * hblp.c -- reader and writer of the .hblp sub-problem file (../shared/formats/hblp.md):
 * one integer problem of Eq. 3 (paper 4.2-4.4) as plain text, so that any solver can be
 * run on exactly the same work. Every fault names the file line.
 */
#define _POSIX_C_SOURCE 200809L
#include "hbl_internal.h"

#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <unistd.h>

void hbl_problem_free(hbl_problem *p)
{
    if (!p) return;
    free(p->lo);
    free(p->hi);
    free(p->ideal);
    free(p->priority);
    free(p->weight);
    free(p->poly_off);
    free(p->poly_var);
    memset(p, 0, sizeof *p);
}

/* ---- reader ------------------------------------------------------------------------- */

typedef struct lines {
    const char *p, *end;
    const char *name;
    int64_t line;    /* number of the current line */
    const char *tok; /* cursor inside the current line */
    const char *eol;
} lines;

/* Next line that is neither a comment nor blank. Returns 0 at the end of the data. */
static int next_line(lines *L)
{
    while (L->p < L->end) {
        const char *s = L->p, *e = memchr(s, '\n', (size_t)(L->end - s));
        if (!e) e = L->end;
        L->p = e < L->end ? e + 1 : e;
        L->line++;
        if (e > s && e[-1] == '\r') e--;
        const char *t = s;
        while (t < e && (*t == ' ' || *t == '\t')) t++;
        if (t == e || *s == '#') continue;
        L->tok = t;
        L->eol = e;
        return 1;
    }
    L->line++; /* the fault is "after the last line" */
    return 0;
}

/* Next token of the current line as [*s, *e). 0 if none is left. */
static int next_tok(lines *L, const char **s, const char **e)
{
    const char *t = L->tok;
    while (t < L->eol && (*t == ' ' || *t == '\t')) t++;
    if (t == L->eol) return 0;
    const char *u = t;
    while (u < L->eol && *u != ' ' && *u != '\t') u++;
    *s = t;
    *e = u;
    L->tok = u;
    return 1;
}

static int tok_is(const char *s, const char *e, const char *word)
{
    size_t n = strlen(word);
    return (size_t)(e - s) == n && !memcmp(s, word, n);
}

static int tok_long(const char *s, const char *e, long long *out)
{
    int neg = 0;
    if (s < e && (*s == '-' || *s == '+')) neg = *s++ == '-';
    if (s == e) return -1;
    long long v = 0;
    for (; s < e; s++) {
        if (*s < '0' || *s > '9') return -1;
        if (v > (LLONG_MAX - 9) / 10) return -1;
        v = v * 10 + (*s - '0');
    }
    *out = neg ? -v : v;
    return 0;
}

#define BAD(L, ...) hbli_fail(d, HBL_ERR_FORMAT, "hblp", (L)->line, 0, __VA_ARGS__)

static hbl_status int_tok(lines *L, hbl_diag *d, const char *what, long long lo, long long hi,
                          long long *out)
{
    const char *s, *e;
    if (!next_tok(L, &s, &e))
        return BAD(L, "%s:%lld: missing %s", L->name, (long long)L->line, what);
    if (tok_long(s, e, out) || *out < lo || *out > hi)
        return BAD(L, "%s:%lld: %s '%.*s' is not an integer in %lld..%lld", L->name,
                   (long long)L->line, what, (int)(e - s), s, lo, hi);
    return HBL_OK;
}

static hbl_status line_done(lines *L, hbl_diag *d)
{
    const char *s, *e;
    if (next_tok(L, &s, &e))
        return BAD(L, "%s:%lld: unexpected '%.*s' at the end of the line", L->name,
                   (long long)L->line, (int)(e - s), s);
    return HBL_OK;
}

/* "KEYWORD count" line; the count must fit in what is left of the file (each item is a
 * line of at least min_bytes) so that nothing is allocated for a lie. */
static hbl_status count_line(lines *L, hbl_diag *d, const char *kw, int min_bytes, int32_t *out)
{
    const char *s, *e;
    if (!next_line(L))
        return BAD(L, "%s:%lld: truncated file: '%s' line expected", L->name, (long long)L->line, kw);
    if (!next_tok(L, &s, &e) || !tok_is(s, e, kw))
        return BAD(L, "%s:%lld: '%s N' expected", L->name, (long long)L->line, kw);
    long long n;
    hbl_status st = int_tok(L, d, kw, 0, INT32_MAX - 1, &n);
    if (st != HBL_OK) return st;
    if (n > (long long)(L->end - L->p) / min_bytes + 1)
        return BAD(L, "%s:%lld: %s %lld is more than the rest of the file can hold", L->name,
                   (long long)L->line, kw, n);
    *out = (int32_t)n;
    return line_done(L, d);
}

static hbl_status read_var(lines *L, hbl_diag *d, hbl_problem *P, int32_t i)
{
    const char *s, *e;
    if (!next_line(L))
        return BAD(L, "%s:%lld: truncated file: %d of %d 'v' lines", L->name, (long long)L->line,
                   i, P->n_vars);
    if (!next_tok(L, &s, &e) || !tok_is(s, e, "v"))
        return BAD(L, "%s:%lld: 'v' line %d of %d expected", L->name, (long long)L->line, i + 1,
                   P->n_vars);
    long long ix, lo, hi, pr;
    hbl_status st = int_tok(L, d, "variable index", 0, INT32_MAX, &ix);
    if (st != HBL_OK) return st;
    if (ix != i)
        return BAD(L, "%s:%lld: variable index %lld, expected %d (in order)", L->name,
                   (long long)L->line, ix, i);
    if ((st = int_tok(L, d, "lo", 1, HBL_CP_MAX_VALUE, &lo)) != HBL_OK) return st;
    if ((st = int_tok(L, d, "hi", 1, HBL_CP_MAX_VALUE, &hi)) != HBL_OK) return st;
    if (lo > hi)
        return BAD(L, "%s:%lld: variable %d has lo %lld > hi %lld", L->name, (long long)L->line, i,
                   lo, hi);
    double x;
    if (!next_tok(L, &s, &e))
        return BAD(L, "%s:%lld: missing ideal of variable %d", L->name, (long long)L->line, i);
    if (hbli_parse_double(s, e, &x) != (size_t)(e - s) || !isfinite(x))
        return BAD(L, "%s:%lld: ideal '%.*s' of variable %d is not a number", L->name,
                   (long long)L->line, (int)(e - s), s, i);
    if ((st = int_tok(L, d, "priority", INT32_MIN, INT32_MAX, &pr)) != HBL_OK) return st;
    P->lo[i] = (int8_t)lo;
    P->hi[i] = (int8_t)hi;
    P->ideal[i] = x;
    P->priority[i] = (int32_t)pr;
    return line_done(L, d);
}

static hbl_status read_poly(lines *L, hbl_diag *d, hbl_problem *P, int32_t i, int64_t *cap,
                            unsigned char *seen)
{
    const char *s, *e;
    if (!next_line(L))
        return BAD(L, "%s:%lld: truncated file: %d of %d 'p' lines", L->name, (long long)L->line,
                   i, P->n_polys);
    if (!next_tok(L, &s, &e) || !tok_is(s, e, "p"))
        return BAD(L, "%s:%lld: 'p' line %d of %d expected", L->name, (long long)L->line, i + 1,
                   P->n_polys);
    long long m;
    hbl_status st = int_tok(L, d, "polygon size", 0, INT32_MAX, &m);
    if (st != HBL_OK) return st;
    if (m < 3)
        return BAD(L, "%s:%lld: polygon of %lld variables (at least 3)", L->name,
                   (long long)L->line, m);
    if (m > (long long)(L->eol - L->tok) / 2 + 1)
        return BAD(L, "%s:%lld: polygon of %lld variables, fewer on the line", L->name,
                   (long long)L->line, m);
    int64_t at = P->poly_off[i];
    if (hbli_grow((void **)&P->poly_var, cap, at + m, sizeof *P->poly_var))
        return hbli_nomem(d, "hblp polygons");
    for (long long j = 0; j < m; j++) {
        long long v;
        if ((st = int_tok(L, d, "polygon variable", 0, P->n_vars - 1, &v)) != HBL_OK) {
            for (long long t = 0; t < j; t++) seen[P->poly_var[at + t]] = 0;
            return st;
        }
        if (seen[v]) {
            for (long long t = 0; t < j; t++) seen[P->poly_var[at + t]] = 0;
            return BAD(L, "%s:%lld: variable %lld appears twice in polygon %d", L->name,
                       (long long)L->line, v, i);
        }
        seen[v] = 1;
        P->poly_var[at + j] = (int32_t)v;
    }
    for (long long j = 0; j < m; j++) seen[P->poly_var[at + j]] = 0;
    P->poly_off[i + 1] = at + m;
    return line_done(L, d);
}

static hbl_status parse(lines *L, hbl_problem *P, hbl_diag *d)
{
    const char *s, *e;
    if (!next_line(L) || !next_tok(L, &s, &e) || !tok_is(s, e, "hblp"))
        return BAD(L, "%s:%lld: missing 'hblp 1' header", L->name, (long long)L->line);
    long long ver;
    hbl_status st = int_tok(L, d, "version", 0, 1000, &ver);
    if (st != HBL_OK) return st;
    if (ver != 1)
        return BAD(L, "%s:%lld: version %lld not supported (1)", L->name, (long long)L->line, ver);
    if ((st = line_done(L, d)) != HBL_OK) return st;
    if ((st = count_line(L, d, "vars", 2, &P->n_vars)) != HBL_OK) return st;
    size_t n = (size_t)P->n_vars + 1;
    P->lo = hbli_calloc(n, 1);
    P->hi = hbli_calloc(n, 1);
    P->ideal = hbli_calloc(n, sizeof *P->ideal);
    P->priority = hbli_calloc(n, sizeof *P->priority);
    if (!P->lo || !P->hi || !P->ideal || !P->priority) return hbli_nomem(d, "hblp variables");
    for (int32_t i = 0; i < P->n_vars; i++)
        if ((st = read_var(L, d, P, i)) != HBL_OK) return st;
    if ((st = count_line(L, d, "polys", 2, &P->n_polys)) != HBL_OK) return st;
    P->poly_off = hbli_calloc((size_t)P->n_polys + 1, sizeof *P->poly_off);
    unsigned char *seen = hbli_calloc(n, 1);
    int64_t cap = 0;
    if (!P->poly_off || !seen) {
        free(seen);
        return hbli_nomem(d, "hblp polygons");
    }
    for (int32_t i = 0; i < P->n_polys && st == HBL_OK; i++) st = read_poly(L, d, P, i, &cap, seen);
    free(seen);
    if (st != HBL_OK) return st;
    if (!P->poly_var && !(P->poly_var = hbli_malloc(1, sizeof *P->poly_var)))
        return hbli_nomem(d, "hblp polygons");
    if (!next_line(L))
        return BAD(L, "%s:%lld: truncated file: 'end' expected", L->name, (long long)L->line);
    if (!next_tok(L, &s, &e) || !tok_is(s, e, "end"))
        return BAD(L, "%s:%lld: 'end' expected after %d polygons", L->name, (long long)L->line,
                   P->n_polys);
    return line_done(L, d);
}

hbl_status hbl_problem_read_buffer(const char *data, size_t size, const char *name,
                                   hbl_problem *out, hbl_diag *d)
{
    if (!out || (!data && size))
        return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0, "hbl_problem_read_buffer: NULL");
    memset(out, 0, sizeof *out);
    lines L = {0};
    L.p = data ? data : "";
    L.end = L.p + size;
    L.name = name ? name : "<buffer>";
    hbl_status st = parse(&L, out, d);
    if (st != HBL_OK) hbl_problem_free(out);
    return st;
}

hbl_status hbl_problem_read(const char *path, hbl_problem *out, hbl_diag *d)
{
    if (!path || !out) return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0, "hbl_problem_read: NULL");
    memset(out, 0, sizeof *out);
    char *buf = NULL;
    size_t n = 0;
    hbl_status lst = hbli_load_file(path, &buf, &n, d);
    if (lst != HBL_OK) return lst;
    hbl_status st = hbl_problem_read_buffer(buf, n, path, out, d);
    free(buf);
    return st;
}

/* ---- writer ------------------------------------------------------------------------- */

static int write_body(FILE *f, const hbl_problem *P, const char *comment)
{
    if (comment) {
        const char *c = comment;
        while (*c) {
            const char *e = strchr(c, '\n');
            size_t n = e ? (size_t)(e - c) : strlen(c);
            fprintf(f, "# %.*s\n", (int)n, c);
            c += n + (e ? 1 : 0);
        }
    }
    fprintf(f, "hblp 1\nvars %d\n", P->n_vars);
    for (int32_t i = 0; i < P->n_vars; i++)
        fprintf(f, "v %d %d %d %.17g %d\n", i, P->lo[i], P->hi[i], P->ideal[i], P->priority[i]);
    fprintf(f, "polys %d\n", P->n_polys);
    for (int32_t p = 0; p < P->n_polys; p++) {
        fprintf(f, "p %lld", (long long)(P->poly_off[p + 1] - P->poly_off[p]));
        for (int64_t j = P->poly_off[p]; j < P->poly_off[p + 1]; j++) fprintf(f, " %d", P->poly_var[j]);
        fputc('\n', f);
    }
    fputs("end\n", f);
    return ferror(f) ? -1 : 0;
}

hbl_status hbl_problem_write(const char *path, const hbl_problem *P, const char *comment,
                             hbl_diag *d)
{
    if (!path || !P) return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0, "hbl_problem_write: NULL");
    for (int32_t v = 0; P->weight && v < P->n_vars; v++)
        if (P->weight[v] != 1.0)
            return hbli_fail(d, HBL_ERR_USAGE, "not-expressible", 0, v + 1,
                             "%s: variable %d has cost weight %g (a group of edges): .hblp "
                             "version 1 cannot hold it", path, v, P->weight[v]);
    for (int32_t q = 0; q < P->n_polys; q++)
        for (int64_t i = P->poly_off[q]; i < P->poly_off[q + 1]; i++)
            for (int64_t j = P->poly_off[q]; j < i; j++)
                if (P->poly_var[i] == P->poly_var[j])
                    return hbli_fail(d, HBL_ERR_USAGE, "not-expressible", 0, q + 1,
                                     "%s: polygon %d lists variable %d twice (grouped edges): "
                                     ".hblp version 1 cannot hold it", path, q, P->poly_var[i]);
    for (int32_t q = 0; q < P->n_polys; q++)
        if (P->poly_off[q + 1] - P->poly_off[q] < 3)
            return hbli_fail(d, HBL_ERR_USAGE, "not-expressible", 0, q + 1,
                             "%s: polygon %d has fewer than 3 variables (a two-edge vertex): "
                             ".hblp version 1 cannot hold it", path, q);
    char *tmp = NULL;
    FILE *f = NULL;
    hbl_status tst = hbli_tmp_create(path, &f, &tmp, d);
    if (tst != HBL_OK) return tst;
    int bad = write_body(f, P, comment);
    if (fclose(f) != 0) bad = 1;
    if (bad || rename(tmp, path) != 0) {
        remove(tmp);
        free(tmp);
        return hbli_fail(d, HBL_ERR_IO, "write", 0, 0, "%s: cannot write", path);
    }
    free(tmp);
    return HBL_OK;
}
