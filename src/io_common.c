/*
 * io_common.c -- what every reader and writer shares: an in-place token scanner over the
 * whole file buffer, strict number parsing with file:line errors, and the growable soup
 * builder.
 *
 * Why in place: the readers are benchmarked against a bare strtod/strtol pass over the
 * same tokens, so they must not copy lines or allocate per token. Why growable: a reader
 * never trusts a header count; counts are only used to reserve memory after they have
 * been checked against the bytes that remain (hbli_count_fits), and the arrays still grow
 * as data actually arrives.
 */
#include "hbl_internal.h"

#include <stdint.h>

static int is_space(char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f';
}

void hbli_scan_init(hbli_scan *s, const char *data, size_t size, const char *name,
                    hbl_diag *d)
{
    s->p = data;
    s->end = data + size;
    s->name = name;
    s->line = 1;
    s->d = d;
}

int hbli_scan_skip(hbli_scan *s)
{
    const char *p = s->p, *e = s->end;
    int64_t line = s->line;
    while (p < e) {
        char c = *p;
        if (c == '\n') line++;
        else if (!is_space(c)) break;
        p++;
    }
    s->p = p;
    s->line = line;
    return p < e;
}

int hbli_scan_skip_inline(hbli_scan *s)
{
    const char *p = s->p, *e = s->end;
    while (p < e && *p != '\n' && is_space(*p)) p++;
    s->p = p;
    return p < e && *p != '\n';
}

void hbli_scan_next_line(hbli_scan *s)
{
    const char *nl = memchr(s->p, '\n', (size_t)(s->end - s->p));
    if (nl) {
        s->p = nl + 1;
        s->line++;
    } else {
        s->p = s->end;
    }
}

size_t hbli_scan_word(hbli_scan *s, const char **w)
{
    if (!hbli_scan_skip(s)) return 0;
    const char *p = s->p;
    while (p < s->end && !is_space(*p)) p++;
    *w = s->p;
    size_t n = (size_t)(p - s->p);
    s->p = p;
    return n;
}

int hbli_word_is(const char *w, size_t n, const char *lit)
{
    size_t m = strlen(lit);
    return n == m && memcmp(w, lit, n) == 0;
}

int hbli_scan_int(hbli_scan *s, int64_t *v)
{
    if (!hbli_scan_skip(s)) return HBLI_TOK_END;
    const char *p = s->p, *e = s->end;
    int neg = 0;
    if (*p == '-' || *p == '+') neg = *p++ == '-';
    const char *digits = p;
    int64_t x = 0;
    while (p < e && *p >= '0' && *p <= '9') {
        if (p - digits >= 18) return HBLI_TOK_BAD; /* a 19th digit could overflow int64 */
        x = x * 10 + (*p - '0');
        p++;
    }
    if (p == digits || (p < e && !is_space(*p))) return HBLI_TOK_BAD;
    *v = neg ? -x : x;
    s->p = p;
    return HBLI_TOK_OK;
}

int hbli_scan_real(hbli_scan *s, double *v)
{
    if (!hbli_scan_skip(s)) return HBLI_TOK_END;
    size_t n = hbli_parse_double(s->p, s->end, v);
    if (n == 0 || (s->p + n < s->end && !is_space(s->p[n]))) return HBLI_TOK_BAD;
    s->p += n;
    return HBLI_TOK_OK;
}

hbl_status hbli_scan_fail(hbli_scan *s, int rc, const char *bad_kind, int64_t element,
                          const char *fmt, ...)
{
    char what[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(what, sizeof what, fmt, ap);
    va_end(ap);
    if (rc == HBLI_TOK_END) {
        /* name the last line that has data, not the empty one after the final newline */
        int64_t line = s->line;
        if (line > 1 && s->p == s->end && s->p[-1] == '\n') line--;
        return hbli_fail(s->d, HBL_ERR_FORMAT, "truncated", line, element,
                         "%s:%lld: file ends while reading %s", s->name, (long long)line,
                         what);
    }
    /* quote the offending token, printable characters only, at most 24 of them */
    char tok[32];
    size_t n = 0;
    for (const char *p = s->p; p < s->end && n < 24 && !is_space(*p); p++)
        tok[n++] = (*p >= 32 && *p < 127) ? *p : '?';
    tok[n] = '\0';
    return hbli_fail(s->d, HBL_ERR_FORMAT, bad_kind, s->line, element,
                     "%s:%lld: bad %s '%s'", s->name, (long long)s->line, what, tok);
}

int hbli_count_fits(int64_t n, int64_t min_bytes, size_t remaining)
{
    if (n < 0 || min_bytes <= 0) return 0;
    if (n > INT64_MAX / min_bytes) return 0;
    return (uint64_t)(n * min_bytes) <= (uint64_t)remaining;
}

/* ---- soup builder --------------------------------------------------------------- */

void hbli_builder_init(hbli_builder *b, hbl_soup *s)
{
    memset(b, 0, sizeof *b);
    b->s = s;
}

static int grow(void *pp, int64_t *cap, int64_t need, size_t size)
{
    return hbli_grow((void **)pp, cap, need, size);
}

/* Grow the per-point arrays together; the builder's capacity is the smallest of them. */
static int grow_points(hbli_builder *b, int64_t need)
{
    hbl_soup *s = b->s;
    if (need <= b->cap_points) return 0;
    int64_t c1 = 3 * b->cap_points, c2 = b->cap_points;
    if (grow(&s->xyz, &c1, need * 3, sizeof(double)) != 0) return -1;
    if (b->with_point_tag && grow(&s->point_tag, &c2, need, sizeof(int32_t)) != 0) return -1;
    b->cap_points = c1 / 3;
    if (b->with_point_tag && c2 < b->cap_points) b->cap_points = c2;
    return 0;
}

static int grow_faces(hbli_builder *b, int64_t need)
{
    hbl_soup *s = b->s;
    if (need <= b->cap_faces) return 0;
    int64_t c1 = b->cap_faces + 1, c2 = b->cap_faces, c3 = b->cap_faces;
    if (grow(&s->face_off, &c1, need + 1, sizeof(int64_t)) != 0) return -1;
    if (s->n_faces == 0) s->face_off[0] = 0;
    if (grow(&s->face_tag, &c2, need, sizeof(int32_t)) != 0) return -1;
    if (grow(&s->face_line, &c3, need, sizeof(int64_t)) != 0) return -1;
    int64_t c = c1 - 1;
    if (c2 < c) c = c2;
    if (c3 < c) c = c3;
    b->cap_faces = c;
    return 0;
}

hbl_status hbli_builder_reserve(hbli_builder *b, int64_t points, int64_t faces,
                                int64_t fvtx, int64_t hexes, hbl_diag *d)
{
    hbl_soup *s = b->s;
    if (points > 0 && grow_points(b, s->n_points + points) != 0) return hbli_nomem(d, "points");
    if (faces > 0 && grow_faces(b, s->n_faces + faces) != 0) return hbli_nomem(d, "faces");
    int64_t used = s->face_off ? s->face_off[s->n_faces] : 0;
    if (fvtx > 0 && grow(&s->face_vtx, &b->cap_fvtx, used + fvtx, sizeof(int32_t)) != 0)
        return hbli_nomem(d, "face corners");
    if (hexes > 0) {
        int64_t c1 = b->cap_hexes * 8, c2 = b->cap_hexes;
        if (grow(&s->hex_vtx, &c1, (s->n_hexes + hexes) * 8, sizeof(int32_t)) != 0 ||
            grow(&s->hex_tag, &c2, s->n_hexes + hexes, sizeof(int32_t)) != 0)
            return hbli_nomem(d, "hexahedra");
        b->cap_hexes = c1 / 8 < c2 ? c1 / 8 : c2;
    }
    return HBL_OK;
}

hbl_status hbli_add_point(hbli_builder *b, double x, double y, double z, int32_t tag,
                          hbl_diag *d)
{
    hbl_soup *s = b->s;
    if (s->n_points >= INT32_MAX)
        return hbli_fail(d, HBL_ERR_FORMAT, "bad-count", 0, 0, "more than %d points",
                         INT32_MAX);
    if (s->n_points >= b->cap_points && grow_points(b, s->n_points + 1) != 0)
        return hbli_nomem(d, "points");
    double *p = s->xyz + 3 * s->n_points;
    p[0] = x;
    p[1] = y;
    p[2] = z;
    if (b->with_point_tag) s->point_tag[s->n_points] = tag;
    s->n_points++;
    return HBL_OK;
}

hbl_status hbli_add_face(hbli_builder *b, const int32_t *v, int n, int32_t tag,
                         int64_t line, hbl_diag *d)
{
    hbl_soup *s = b->s;
    if (s->n_faces >= INT32_MAX)
        return hbli_fail(d, HBL_ERR_FORMAT, "bad-count", line, 0, "more than %d faces",
                         INT32_MAX);
    if (s->n_faces >= b->cap_faces && grow_faces(b, s->n_faces + 1) != 0)
        return hbli_nomem(d, "faces");
    int64_t o = s->face_off[s->n_faces];
    if (o + n > b->cap_fvtx && grow(&s->face_vtx, &b->cap_fvtx, o + n, sizeof(int32_t)) != 0)
        return hbli_nomem(d, "face corners");
    memcpy(s->face_vtx + o, v, (size_t)n * sizeof(int32_t));
    s->face_tag[s->n_faces] = tag;
    s->face_line[s->n_faces] = line;
    s->face_off[++s->n_faces] = o + n;
    return HBL_OK;
}

hbl_status hbli_add_hex(hbli_builder *b, const int32_t *v, int32_t tag, hbl_diag *d)
{
    hbl_soup *s = b->s;
    if (s->n_hexes >= INT32_MAX)
        return hbli_fail(d, HBL_ERR_FORMAT, "bad-count", 0, 0, "more than %d hexahedra",
                         INT32_MAX);
    if (s->n_hexes >= b->cap_hexes) {
        hbl_status st = hbli_builder_reserve(b, 0, 0, 0, 1, d);
        if (st != HBL_OK) return st;
    }
    memcpy(s->hex_vtx + 8 * s->n_hexes, v, 8 * sizeof(int32_t));
    s->hex_tag[s->n_hexes++] = tag;
    return HBL_OK;
}

hbl_status hbli_add_group(hbli_builder *b, int32_t dim, int32_t tag, const char *name,
                          size_t name_len, hbl_diag *d)
{
    hbl_soup *s = b->s;
    for (int32_t i = 0; i < s->n_groups; i++)
        if (s->groups[i].dim == dim && s->groups[i].tag == tag) return HBL_OK;
    if (grow(&s->groups, &b->cap_groups, (int64_t)s->n_groups + 1, sizeof(hbl_group)) != 0)
        return hbli_nomem(d, "groups");
    hbl_group *g = &s->groups[s->n_groups++];
    memset(g, 0, sizeof *g);
    g->dim = dim;
    g->tag = tag;
    if (name_len > sizeof g->name - 1) name_len = sizeof g->name - 1;
    memcpy(g->name, name, name_len);
    return HBL_OK;
}

/* Give back the unused tail of an array; keeping the old block if realloc fails. */
static void shrink(void *pp, int64_t n, size_t size)
{
    void **p = (void **)pp;
    if (!*p) return;
    void *q = realloc(*p, (size_t)(n > 0 ? n : 1) * size);
    if (q) *p = q;
}

hbl_status hbli_builder_finish(hbli_builder *b, hbl_diag *d)
{
    hbl_soup *s = b->s;
    if (!s->face_off) {
        s->face_off = calloc(1, sizeof(int64_t));
        if (!s->face_off) return hbli_nomem(d, "faces");
    }
    if (!s->xyz) {
        s->xyz = calloc(1, sizeof(double));
        if (!s->xyz) return hbli_nomem(d, "points");
    }
    shrink(&s->xyz, 3 * s->n_points, sizeof(double));
    shrink(&s->point_tag, s->n_points, sizeof(int32_t));
    shrink(&s->face_off, s->n_faces + 1, sizeof(int64_t));
    shrink(&s->face_vtx, s->face_off[s->n_faces], sizeof(int32_t));
    shrink(&s->face_tag, s->n_faces, sizeof(int32_t));
    shrink(&s->face_line, s->n_faces, sizeof(int64_t));
    shrink(&s->hex_vtx, 8 * s->n_hexes, sizeof(int32_t));
    shrink(&s->hex_tag, s->n_hexes, sizeof(int32_t));
    b->cap_points = b->cap_faces = b->cap_fvtx = b->cap_hexes = 0;
    return HBL_OK;
}

/* ---- writer helpers --------------------------------------------------------------- */

const char *hbli_group_name(const hbl_soup *s, int32_t dim, int32_t tag)
{
    for (int32_t i = 0; i < s->n_groups; i++)
        if (s->groups[i].dim == dim && s->groups[i].tag == tag && s->groups[i].name[0])
            return s->groups[i].name;
    return NULL;
}

hbl_status hbli_check_tri_quad(const hbl_soup *s, const char *format, hbl_diag *d)
{
    for (int64_t f = 0; f < s->n_faces; f++) {
        int64_t n = s->face_off[f + 1] - s->face_off[f];
        if (n != 3 && n != 4)
            return hbli_fail(d, HBL_ERR_INPUT, "polygon", 0, f + 1,
                             "face %lld has %lld corners: %s stores only triangles and "
                             "quadrilaterals (write VTK, OBJ or OFF instead)",
                             (long long)(f + 1), (long long)n, format);
    }
    return HBL_OK;
}

hbl_status hbli_check_soup(const hbl_soup *s, hbl_diag *d)
{
    if (s->n_points < 0 || s->n_faces < 0 || s->n_hexes < 0 || s->n_points > INT32_MAX ||
        (s->n_points > 0 && !s->xyz) || (s->n_faces > 0 && (!s->face_off || !s->face_vtx)) ||
        (s->n_hexes > 0 && !s->hex_vtx))
        return hbli_fail(d, HBL_ERR_USAGE, "bad-soup", 0, 0,
                         "soup to write has inconsistent counts or missing arrays");
    for (int64_t f = 0; f < s->n_faces; f++) {
        if (s->face_off[f + 1] - s->face_off[f] < 3)
            return hbli_fail(d, HBL_ERR_USAGE, "bad-soup", 0, f + 1,
                             "face %lld to write has fewer than 3 corners", (long long)(f + 1));
        for (int64_t k = s->face_off[f]; k < s->face_off[f + 1]; k++)
            if (s->face_vtx[k] < 0 || s->face_vtx[k] >= s->n_points)
                return hbli_fail(d, HBL_ERR_USAGE, "bad-soup", 0, f + 1,
                                 "face %lld to write uses point %d of %lld", (long long)(f + 1),
                                 s->face_vtx[k], (long long)s->n_points);
    }
    for (int64_t h = 0; h < 8 * s->n_hexes; h++)
        if (s->hex_vtx[h] < 0 || s->hex_vtx[h] >= s->n_points)
            return hbli_fail(d, HBL_ERR_USAGE, "bad-soup", 0, h / 8 + 1,
                             "hexahedron %lld to write uses point %d of %lld",
                             (long long)(h / 8 + 1), s->hex_vtx[h], (long long)s->n_points);
    return HBL_OK;
}
