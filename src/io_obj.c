/*
 * io_obj.c -- Wavefront OBJ reader and writer (surfaces only; CONVENTIONS.md B.1).
 *
 * Read: `v x y z [w]`, `f` with corners `a`, `a/b`, `a//c`, `a/b/c` (texture and normal
 * indices are dropped), negative indices relative to the vertices read so far, polygons
 * of any size; `g` / `o` start a group: face_tag = 1-based index of the group name in
 * order of first appearance (0 before any group) and the soup gets group (2, index,
 * name). `l` and `p` elements are skipped and counted, every other record is ignored.
 * Positive indices may point forward (the spec allows it): they are checked once the
 * whole file is read. Write: `v` lines, a `g` line whenever the face tag changes, `f`
 * lines (1-based); hexahedra cannot be stored (warning).
 */
#include "hbl_internal.h"

#include <math.h>
#include <stdint.h>

typedef struct obj_reader {
    hbli_scan sc;
    hbli_builder b;
    hbl_diag *d;
    int32_t *corner;  /* corners of the face being read */
    int64_t cap_corner;
    int32_t group;    /* current face tag */
    int64_t skipped_lines;
} obj_reader;

static int is_blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

static hbl_status read_vertex(obj_reader *r)
{
    double x[3];
    for (int k = 0; k < 3; k++) {
        if (!hbli_scan_skip_inline(&r->sc))
            return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-number", r->sc.line,
                             r->b.s->n_points + 1, "%s:%lld: vertex %lld has fewer than 3 "
                             "coordinates",
                             r->sc.name, (long long)r->sc.line,
                             (long long)(r->b.s->n_points + 1));
        int rc = hbli_scan_real(&r->sc, &x[k]);
        if (rc != HBLI_TOK_OK)
            return hbli_scan_fail(&r->sc, rc, "bad-number", r->b.s->n_points + 1,
                                  "coordinate of vertex %lld", (long long)(r->b.s->n_points + 1));
    }
    if (!isfinite(x[0]) || !isfinite(x[1]) || !isfinite(x[2]))
        return hbli_fail(r->d, HBL_ERR_FORMAT, "nan-coordinate", r->sc.line,
                         r->b.s->n_points + 1,
                         "%s:%lld: vertex %lld has a coordinate that is not a finite number",
                         r->sc.name, (long long)r->sc.line, (long long)(r->b.s->n_points + 1));
    return hbli_add_point(&r->b, x[0], x[1], x[2], 0, r->d);
}

/* One corner "a", "a/b", "a//c" or "a/b/c": the vertex index a, made 0-based. */
static hbl_status read_corner(obj_reader *r, int32_t *out)
{
    const char *p = r->sc.p, *e = r->sc.end;
    int neg = 0;
    if (p < e && (*p == '-' || *p == '+')) neg = *p++ == '-';
    const char *digits = p;
    int64_t v = 0;
    while (p < e && *p >= '0' && *p <= '9' && p - digits < 12) v = v * 10 + (*p++ - '0');
    if (p == digits || (p < e && !is_blank(*p) && *p != '\n' && *p != '/'))
        return hbli_scan_fail(&r->sc, HBLI_TOK_BAD, "bad-number", r->b.s->n_faces + 1,
                              "vertex index of face %lld", (long long)(r->b.s->n_faces + 1));
    while (p < e && *p == '/') { /* texture / normal indices: digits, signs or nothing */
        p++;
        while (p < e && ((*p >= '0' && *p <= '9') || *p == '-' || *p == '+')) p++;
    }
    if (p < e && !is_blank(*p) && *p != '\n')
        return hbli_scan_fail(&r->sc, HBLI_TOK_BAD, "bad-number", r->b.s->n_faces + 1,
                              "corner of face %lld", (long long)(r->b.s->n_faces + 1));
    int64_t n = r->b.s->n_points;
    int64_t idx = neg ? n - v : v - 1;
    if (v == 0 || idx < 0 || idx > INT32_MAX)
        return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-index", r->sc.line, r->b.s->n_faces + 1,
                         "%s:%lld: face %lld uses vertex index %s%lld (%lld vertices so far)",
                         r->sc.name, (long long)r->sc.line, (long long)(r->b.s->n_faces + 1),
                         neg ? "-" : "", (long long)v, (long long)n);
    *out = (int32_t)idx;
    r->sc.p = p;
    return HBL_OK;
}

static hbl_status read_face(obj_reader *r)
{
    int64_t n = 0, line = r->sc.line;
    while (hbli_scan_skip_inline(&r->sc)) {
        if (*r->sc.p == '#') break;
        if (*r->sc.p == '\\') { /* line continuation */
            r->sc.p++;
            hbli_scan_skip_inline(&r->sc);
            if (r->sc.p < r->sc.end && *r->sc.p == '\n') {
                r->sc.p++;
                r->sc.line++;
            }
            continue;
        }
        if (n >= INT32_MAX / 2 ||
            hbli_grow((void **)&r->corner, &r->cap_corner, n + 1, sizeof(int32_t)) != 0)
            return hbli_nomem(r->d, "face corners");
        hbl_status st = read_corner(r, &r->corner[n]);
        if (st != HBL_OK) return st;
        n++;
    }
    if (n < 3)
        return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-face", line, r->b.s->n_faces + 1,
                         "%s:%lld: face %lld has %lld corners (at least 3 needed)", r->sc.name,
                         (long long)line, (long long)(r->b.s->n_faces + 1), (long long)n);
    return hbli_add_face(&r->b, r->corner, (int)n, r->group, line, r->d);
}

/* `g name` / `o name`: the group index of that name (new names get the next index). */
static hbl_status read_group(obj_reader *r)
{
    hbli_scan_skip_inline(&r->sc);
    const char *a = r->sc.p, *e = a;
    while (e < r->sc.end && *e != '\n' && *e != '#') e++;
    while (e > a && is_blank(e[-1])) e--;
    if (e == a) a = "default", e = a + 7;
    size_t len = (size_t)(e - a);
    if (len > sizeof r->b.s->groups[0].name - 1) len = sizeof r->b.s->groups[0].name - 1;
    hbl_soup *s = r->b.s;
    for (int32_t i = 0; i < s->n_groups; i++)
        if (strlen(s->groups[i].name) == len && !memcmp(s->groups[i].name, a, len)) {
            r->group = s->groups[i].tag;
            return HBL_OK;
        }
    if (s->n_groups >= INT32_MAX - 1) return hbli_nomem(r->d, "groups");
    r->group = s->n_groups + 1;
    return hbli_add_group(&r->b, 2, r->group, a, len, r->d);
}

static hbl_status read_lines(obj_reader *r)
{
    hbl_status st = HBL_OK;
    while (st == HBL_OK && r->sc.p < r->sc.end) {
        if (!hbli_scan_skip_inline(&r->sc) || *r->sc.p == '#') {
            hbli_scan_next_line(&r->sc);
            continue;
        }
        const char *w = r->sc.p;
        while (r->sc.p < r->sc.end && !is_blank(*r->sc.p) && *r->sc.p != '\n') r->sc.p++;
        size_t n = (size_t)(r->sc.p - w);
        if (hbli_word_is(w, n, "v")) st = read_vertex(r);
        else if (hbli_word_is(w, n, "f")) st = read_face(r);
        else if (hbli_word_is(w, n, "g") || hbli_word_is(w, n, "o")) st = read_group(r);
        else if (hbli_word_is(w, n, "l") || hbli_word_is(w, n, "p")) r->b.s->skipped_elements++;
        if (st == HBL_OK) hbli_scan_next_line(&r->sc);
    }
    return st;
}

/* Positive indices may refer to vertices defined later: check them all at the end. */
static hbl_status check_indices(obj_reader *r)
{
    const hbl_soup *s = r->b.s;
    for (int64_t f = 0; f < s->n_faces; f++)
        for (int64_t k = s->face_off[f]; k < s->face_off[f + 1]; k++)
            if (s->face_vtx[k] >= s->n_points)
                return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-index", s->face_line[f], f + 1,
                                 "%s:%lld: face %lld uses vertex %d, but the file has %lld "
                                 "vertices",
                                 r->sc.name, (long long)s->face_line[f], (long long)(f + 1),
                                 s->face_vtx[k] + 1, (long long)s->n_points);
    return HBL_OK;
}

hbl_status hbli_read_obj(const char *data, size_t size, const char *name, hbl_soup *out,
                         hbl_diag *d)
{
    obj_reader r;
    memset(&r, 0, sizeof r);
    hbli_scan_init(&r.sc, data, size, name, d);
    r.d = d;
    hbli_builder_init(&r.b, out);
    hbl_status st = read_lines(&r);
    if (st == HBL_OK) st = hbli_builder_finish(&r.b, d);
    if (st == HBL_OK) st = check_indices(&r);
    if (st == HBL_OK && out->skipped_elements)
        hbli_warn(d, "%s: skipped %lld line and point elements (l, p)", name,
                  (long long)out->skipped_elements);
    free(r.corner);
    return st;
}

hbl_status hbli_write_obj(FILE *f, const hbl_soup *s, const hbl_write_options *o,
                          hbl_diag *d)
{
    (void)o;
    hbl_status st = hbli_check_soup(s, d);
    if (st != HBL_OK) return st;
    if (s->n_hexes)
        hbli_warn(d, "OBJ stores surfaces only: %lld hexahedra not written",
                  (long long)s->n_hexes);
    fputs("# written by hexbl " HBL_VERSION_STRING "\n", f);
    for (int64_t i = 0; i < s->n_points; i++)
        fprintf(f, "v %.17g %.17g %.17g\n", s->xyz[3 * i], s->xyz[3 * i + 1], s->xyz[3 * i + 2]);
    int32_t cur = 0;
    for (int64_t i = 0; i < s->n_faces; i++) {
        int32_t t = s->face_tag ? s->face_tag[i] : 0;
        if (t != cur) {
            const char *nm = hbli_group_name(s, 2, t);
            if (nm) fprintf(f, "g %s\n", nm);
            else fprintf(f, "g surface_%d\n", t);
            cur = t;
        }
        fputc('f', f);
        for (int64_t j = s->face_off[i]; j < s->face_off[i + 1]; j++)
            fprintf(f, " %d", s->face_vtx[j] + 1);
        fputc('\n', f);
    }
    return HBL_OK;
}
