/*
 * io_off.c -- OFF reader and writer (ASCII; CONVENTIONS.md B.1).
 *
 * Read: the header keyword (OFF, or COFF/NOFF/CNOFF/STOFF whose extra per-vertex values
 * are ignored), "nv nf ne", nv vertex lines (x y z, rest of the line ignored), nf face lines
 * "k i_1 .. i_k" with 0-based indices (rest of the line, e.g. a colour, ignored); '#'
 * comments. No groups in OFF: face_tag = 0. Write: OFF with polygons, no hexahedra.
 */
#include "hbl_internal.h"

#include <math.h>
#include <stdint.h>

typedef struct off_reader {
    hbli_scan sc;
    hbli_builder b;
    hbl_diag *d;
    int32_t *corner;
    int64_t cap_corner;
} off_reader;

/* Skip blanks, newlines and '#' comments; 1 if a token follows. */
static int skip_comments(hbli_scan *s)
{
    while (hbli_scan_skip(s)) {
        if (*s->p != '#') return 1;
        hbli_scan_next_line(s);
    }
    return 0;
}

/* Drop what follows the values we need on this line (colours, normals). */
static void rest_of_line(hbli_scan *s)
{
    if (hbli_scan_skip_inline(s) || (s->p < s->end && *s->p == '\n')) hbli_scan_next_line(s);
}

static hbl_status rd_int(off_reader *r, int64_t *v, int64_t elem, const char *what)
{
    int rc = skip_comments(&r->sc) ? hbli_scan_int(&r->sc, v) : HBLI_TOK_END;
    if (rc != HBLI_TOK_OK) return hbli_scan_fail(&r->sc, rc, "bad-number", elem, "%s", what);
    return HBL_OK;
}

static hbl_status read_header(off_reader *r, int64_t *nv, int64_t *nf)
{
    const char *w = NULL;
    size_t n = skip_comments(&r->sc) ? hbli_scan_word(&r->sc, &w) : 0;
    int ok = n >= 3 && !memcmp(w + n - 3, "OFF", 3);
    for (size_t i = 0; ok && i + 3 < n; i++) ok = w[i] == 'C' || w[i] == 'N' || w[i] == 'S' || w[i] == 'T';
    if (!ok) {
        if (n) r->sc.p = w;
        return hbli_scan_fail(&r->sc, n ? HBLI_TOK_BAD : HBLI_TOK_END, "bad-header", 0,
                              "OFF header (expected OFF)");
    }
    if (hbli_scan_skip_inline(&r->sc) && r->sc.end - r->sc.p >= 6 &&
        !memcmp(r->sc.p, "BINARY", 6))
        return hbli_fail(r->d, HBL_ERR_FORMAT, "unsupported", r->sc.line, 0,
                         "%s:%lld: binary OFF is not supported", r->sc.name,
                         (long long)r->sc.line);
    int64_t ne;
    hbl_status st;
    if ((st = rd_int(r, nv, 0, "number of vertices")) != HBL_OK) return st;
    if ((st = rd_int(r, nf, 0, "number of faces")) != HBL_OK) return st;
    if ((st = rd_int(r, &ne, 0, "number of edges")) != HBL_OK) return st;
    size_t left = (size_t)(r->sc.end - r->sc.p);
    if (!hbli_count_fits(*nv, 6, left) || !hbli_count_fits(*nf, 8, left) ||
        !hbli_count_fits(*nv * 6 + *nf * 8, 1, left) || *nv > INT32_MAX)
        return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-count", r->sc.line, 0,
                         "%s:%lld: %lld vertices and %lld faces are impossible (negative, or "
                         "more than the %zu bytes left in the file can hold; truncated?)",
                         r->sc.name, (long long)r->sc.line, (long long)*nv, (long long)*nf, left);
    rest_of_line(&r->sc);
    return HBL_OK;
}

static hbl_status read_vertices(off_reader *r, int64_t nv)
{
    hbl_status st = hbli_builder_reserve(&r->b, nv, 0, 0, 0, r->d);
    for (int64_t i = 0; i < nv && st == HBL_OK; i++) {
        double x[3];
        for (int k = 0; k < 3; k++) {
            int rc = skip_comments(&r->sc) ? hbli_scan_real(&r->sc, &x[k]) : HBLI_TOK_END;
            if (rc != HBLI_TOK_OK)
                return hbli_scan_fail(&r->sc, rc, "bad-number", i + 1,
                                      "coordinate of vertex %lld (0-based)", (long long)i);
        }
        if (!isfinite(x[0]) || !isfinite(x[1]) || !isfinite(x[2]))
            return hbli_fail(r->d, HBL_ERR_FORMAT, "nan-coordinate", r->sc.line, i + 1,
                             "%s:%lld: vertex %lld (0-based) has a coordinate that is not a "
                             "finite number",
                             r->sc.name, (long long)r->sc.line, (long long)i);
        rest_of_line(&r->sc);
        st = hbli_add_point(&r->b, x[0], x[1], x[2], 0, r->d);
    }
    return st;
}

static hbl_status read_faces(off_reader *r, int64_t nf)
{
    hbl_status st = hbli_builder_reserve(&r->b, 0, nf, 4 * nf, 0, r->d);
    int64_t nv = r->b.s->n_points;
    for (int64_t i = 0; i < nf && st == HBL_OK; i++) {
        int64_t k;
        if ((st = rd_int(r, &k, i + 1, "corner count of a face")) != HBL_OK) return st;
        int64_t line = r->sc.line;
        if (k < 3 || !hbli_count_fits(k, 2, (size_t)(r->sc.end - r->sc.p)))
            return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-face", line, i + 1,
                             "%s:%lld: face %lld has %lld corners (at least 3, and no more "
                             "than the file can hold)",
                             r->sc.name, (long long)line, (long long)(i + 1), (long long)k);
        if (hbli_grow((void **)&r->corner, &r->cap_corner, k, sizeof(int32_t)) != 0)
            return hbli_nomem(r->d, "face corners");
        for (int64_t j = 0; j < k; j++) {
            int64_t v;
            if ((st = rd_int(r, &v, i + 1, "vertex index")) != HBL_OK) return st;
            if (v < 0 || v >= nv)
                return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-index", r->sc.line, i + 1,
                                 "%s:%lld: face %lld uses vertex %lld, but there are %lld "
                                 "vertices (0-based)",
                                 r->sc.name, (long long)r->sc.line, (long long)(i + 1), (long long)v,
                                 (long long)nv);
            r->corner[j] = (int32_t)v;
        }
        rest_of_line(&r->sc);
        st = hbli_add_face(&r->b, r->corner, (int)k, 0, line, r->d);
    }
    return st;
}

hbl_status hbli_read_off(const char *data, size_t size, const char *name, hbl_soup *out,
                         hbl_diag *d)
{
    off_reader r;
    memset(&r, 0, sizeof r);
    hbli_scan_init(&r.sc, data, size, name, d);
    r.d = d;
    hbli_builder_init(&r.b, out);
    int64_t nv = 0, nf = 0;
    hbl_status st = read_header(&r, &nv, &nf);
    if (st == HBL_OK) st = read_vertices(&r, nv);
    if (st == HBL_OK) st = read_faces(&r, nf);
    if (st == HBL_OK) st = hbli_builder_finish(&r.b, d);
    free(r.corner);
    return st;
}

hbl_status hbli_write_off(FILE *f, const hbl_soup *s, const hbl_write_options *o,
                          hbl_diag *d)
{
    (void)o;
    hbl_status st = hbli_check_soup(s, d);
    if (st != HBL_OK) return st;
    if (s->n_hexes)
        hbli_warn(d, "OFF stores surfaces only: %lld hexahedra not written",
                  (long long)s->n_hexes);
    fprintf(f, "OFF\n%lld %lld 0\n", (long long)s->n_points, (long long)s->n_faces);
    for (int64_t i = 0; i < s->n_points; i++)
        fprintf(f, "%.17g %.17g %.17g\n", s->xyz[3 * i], s->xyz[3 * i + 1], s->xyz[3 * i + 2]);
    for (int64_t i = 0; i < s->n_faces; i++) {
        fprintf(f, "%lld", (long long)(s->face_off[i + 1] - s->face_off[i]));
        for (int64_t j = s->face_off[i]; j < s->face_off[i + 1]; j++)
            fprintf(f, " %d", s->face_vtx[j]);
        fputc('\n', f);
    }
    return HBL_OK;
}
