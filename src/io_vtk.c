/*
 * io_vtk.c -- VTK legacy ASCII unstructured grid: reader (both the <= 4.2 CELLS layout
 * and the 5.x OFFSETS/CONNECTIVITY layout) and writer (version 2.0 layout, which HexaLab
 * and VTK-8 readers accept; CONVENTIONS.md B.4).
 *
 * Read: POINTS, CELLS, CELL_TYPES; triangles (5), quads (9), polygons (7) become faces,
 * hexahedra (12) hexes, other cell types are skipped and counted. Tags: the first
 * one-component CELL_DATA array with integer values, or the one named "class" (the
 * writer's default name) if there is one. POINT_DATA and other attributes are skipped.
 * Write: faces then hexes as cells, tags as CELL_DATA "SCALARS <name> int 1".
 */
#include "hbl_internal.h"

#include <math.h>
#include <stdint.h>

typedef struct vtk_reader {
    hbli_scan sc;
    hbli_builder b;
    hbl_diag *d;
    int have_cells, have_types;
    int64_t n_cells;
    int64_t *off;   /* [n_cells+1] */
    int32_t *conn;  /* point ids, checked at the end */
    int64_t *cline; /* file line of each cell */
    int32_t *type;  /* [n_cells] */
    int32_t *tag;   /* [n_cells] or NULL */
    int tag_named;  /* tag came from an array named "class" */
    int64_t attr_n; /* count of the current CELL_DATA / POINT_DATA block */
    int attr_cells; /* 1 CELL_DATA, 0 POINT_DATA, -1 none yet */
} vtk_reader;

static size_t left(const vtk_reader *r) { return (size_t)(r->sc.end - r->sc.p); }

static hbl_status rd_int(vtk_reader *r, int64_t *v, const char *what)
{
    int rc = hbli_scan_int(&r->sc, v);
    if (rc != HBLI_TOK_OK) return hbli_scan_fail(&r->sc, rc, "bad-number", 0, "%s", what);
    return HBL_OK;
}

static hbl_status bad_count(vtk_reader *r, const char *what, int64_t n)
{
    return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-count", r->sc.line, 0,
                     "%s:%lld: %s %lld is impossible (negative, or more than the %zu bytes "
                     "left in the file can hold; truncated?)",
                     r->sc.name, (long long)r->sc.line, what, (long long)n, left(r));
}

static hbl_status rd_count(vtk_reader *r, int64_t *n, const char *what, int64_t min_bytes)
{
    hbl_status st = rd_int(r, n, what);
    if (st == HBL_OK && !hbli_count_fits(*n, min_bytes, left(r))) return bad_count(r, what, *n);
    return st;
}

static hbl_status expect_word(vtk_reader *r, const char *want, const char *context)
{
    const char *w = NULL;
    size_t n = hbli_scan_word(&r->sc, &w);
    if (n && hbli_word_is(w, n, want)) return HBL_OK;
    if (n) r->sc.p = w;
    return hbli_scan_fail(&r->sc, n ? HBLI_TOK_BAD : HBLI_TOK_END, "bad-header", 0,
                          "%s (expected %s)", context, want);
}

static hbl_status read_header(vtk_reader *r)
{
    static const char magic[] = "# vtk DataFile Version";
    if (left(r) < sizeof magic - 1 || memcmp(r->sc.p, magic, sizeof magic - 1) != 0)
        return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-header", 1, 0,
                         "%s:1: not a legacy VTK file (no '%s' line)", r->sc.name, magic);
    hbli_scan_next_line(&r->sc); /* version: both layouts are told apart by OFFSETS */
    hbli_scan_next_line(&r->sc); /* title */
    const char *w = NULL;
    size_t n = hbli_scan_word(&r->sc, &w);
    if (n && hbli_word_is(w, n, "BINARY"))
        return hbli_fail(r->d, HBL_ERR_FORMAT, "unsupported", r->sc.line, 0,
                         "%s:%lld: binary VTK is not supported (write ASCII)", r->sc.name,
                         (long long)r->sc.line);
    if (!n || !hbli_word_is(w, n, "ASCII")) {
        if (n) r->sc.p = w;
        return hbli_scan_fail(&r->sc, n ? HBLI_TOK_BAD : HBLI_TOK_END, "bad-header", 0,
                              "third line of a VTK file (expected ASCII)");
    }
    return HBL_OK;
}

static hbl_status read_points(vtk_reader *r)
{
    int64_t n;
    hbl_status st = rd_count(r, &n, "number of points", 6);
    const char *w;
    if (st == HBL_OK && !hbli_scan_word(&r->sc, &w))
        st = hbli_scan_fail(&r->sc, HBLI_TOK_END, "truncated", 0, "POINTS data type");
    if (st == HBL_OK) st = hbli_builder_reserve(&r->b, n, 0, 0, 0, r->d);
    for (int64_t i = 0; i < n && st == HBL_OK; i++) {
        double x[3];
        for (int k = 0; k < 3; k++) {
            int rc = hbli_scan_real(&r->sc, &x[k]);
            if (rc != HBLI_TOK_OK)
                return hbli_scan_fail(&r->sc, rc, "bad-number", i + 1, "coordinate of point %lld",
                                      (long long)i);
        }
        if (!isfinite(x[0]) || !isfinite(x[1]) || !isfinite(x[2]))
            return hbli_fail(r->d, HBL_ERR_FORMAT, "nan-coordinate", r->sc.line, i + 1,
                             "%s:%lld: point %lld has a coordinate that is not a finite number",
                             r->sc.name, (long long)r->sc.line, (long long)i);
        st = hbli_add_point(&r->b, x[0], x[1], x[2], 0, r->d);
    }
    return st;
}

static hbl_status alloc_cells(vtk_reader *r, int64_t ncells, int64_t nconn)
{
    r->n_cells = ncells;
    r->off = hbli_malloc((size_t)ncells + 1, sizeof(int64_t));
    r->cline = hbli_calloc((size_t)ncells + 1, sizeof(int64_t));
    r->conn = hbli_malloc((size_t)nconn, sizeof(int32_t));
    if (!r->off || !r->cline || !r->conn) return hbli_nomem(r->d, "cells");
    r->off[0] = 0;
    return HBL_OK;
}

static hbl_status rd_id(vtk_reader *r, int32_t *out, int64_t cell)
{
    int64_t v;
    int rc = hbli_scan_int(&r->sc, &v);
    if (rc != HBLI_TOK_OK)
        return hbli_scan_fail(&r->sc, rc, "bad-number", cell + 1, "point id of cell %lld",
                              (long long)cell);
    if (v < 0 || v > INT32_MAX)
        return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-index", r->sc.line, cell + 1,
                         "%s:%lld: cell %lld uses point %lld", r->sc.name, (long long)r->sc.line,
                         (long long)cell, (long long)v);
    *out = (int32_t)v;
    return HBL_OK;
}

/* VTK <= 4.2: CELLS n size, then per cell "k id_1 .. id_k". */
static hbl_status read_cells_legacy(vtk_reader *r, int64_t n, int64_t size)
{
    if (!hbli_count_fits(n, 2, left(r))) return bad_count(r, "number of cells", n);
    if (!hbli_count_fits(size, 2, left(r)) || size < n) return bad_count(r, "CELLS size", size);
    hbl_status st = alloc_cells(r, n, size - n);
    int64_t used = 0;
    for (int64_t c = 0; c < n && st == HBL_OK; c++) {
        int64_t k;
        if ((st = rd_int(r, &k, "cell size")) != HBL_OK) return st;
        r->cline[c] = r->sc.line;
        if (k < 0 || k > size - n - used)
            return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-count", r->sc.line, c + 1,
                             "%s:%lld: cell %lld has %lld points, more than CELLS %lld %lld "
                             "leaves room for",
                             r->sc.name, (long long)r->sc.line, (long long)c, (long long)k,
                             (long long)n, (long long)size);
        for (int64_t j = 0; j < k && st == HBL_OK; j++) st = rd_id(r, &r->conn[used + j], c);
        used += k;
        r->off[c + 1] = used;
    }
    if (st == HBL_OK && used != size - n)
        return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-count", r->sc.line, 0,
                         "%s:%lld: CELLS announces %lld values, the cells hold %lld",
                         r->sc.name, (long long)r->sc.line, (long long)size,
                         (long long)(used + n));
    return st;
}

/* VTK 5.x: CELLS n_offsets n_conn, OFFSETS <type> offsets, CONNECTIVITY <type> ids. */
static hbl_status read_cells_offsets(vtk_reader *r, int64_t noff, int64_t nconn)
{
    const char *w;
    if (noff < 1 || !hbli_count_fits(noff, 2, left(r))) return bad_count(r, "number of offsets", noff);
    if (!hbli_count_fits(nconn, 2, left(r))) return bad_count(r, "connectivity size", nconn);
    hbl_status st = alloc_cells(r, noff - 1, nconn);
    if (st == HBL_OK && !hbli_scan_word(&r->sc, &w)) /* the OFFSETS data type */
        st = hbli_scan_fail(&r->sc, HBLI_TOK_END, "truncated", 0, "OFFSETS data type");
    for (int64_t i = 0; i < noff && st == HBL_OK; i++) {
        int64_t v;
        if ((st = rd_int(r, &v, "cell offset")) != HBL_OK) return st;
        if ((i == 0 && v != 0) || (i > 0 && v < r->off[i - 1]) || v > nconn)
            return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-count", r->sc.line, i,
                             "%s:%lld: offset %lld of cell %lld is out of order or past the "
                             "%lld connectivity entries",
                             r->sc.name, (long long)r->sc.line, (long long)v, (long long)i,
                             (long long)nconn);
        r->off[i] = v;
    }
    if (st == HBL_OK && r->off[noff - 1] != nconn)
        return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-count", r->sc.line, 0,
                         "%s:%lld: last offset %lld differs from the connectivity size %lld",
                         r->sc.name, (long long)r->sc.line, (long long)r->off[noff - 1],
                         (long long)nconn);
    if (st == HBL_OK) st = expect_word(r, "CONNECTIVITY", "after the cell offsets");
    if (st == HBL_OK && !hbli_scan_word(&r->sc, &w))
        st = hbli_scan_fail(&r->sc, HBLI_TOK_END, "truncated", 0, "CONNECTIVITY data type");
    int64_t c = 0;
    for (int64_t i = 0; i < nconn && st == HBL_OK; i++) {
        while (c < r->n_cells && r->off[c + 1] <= i) c++;
        if (i == r->off[c]) {
            hbli_scan_skip(&r->sc);
            r->cline[c] = r->sc.line;
        }
        st = rd_id(r, &r->conn[i], c);
    }
    for (; c < r->n_cells && st == HBL_OK; c++)
        if (r->off[c] == nconn) r->cline[c] = r->sc.line;
    return st;
}

static hbl_status read_cells(vtk_reader *r)
{
    if (r->have_cells)
        return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-header", r->sc.line, 0,
                         "%s:%lld: second CELLS section", r->sc.name, (long long)r->sc.line);
    r->have_cells = 1;
    int64_t a, b;
    hbl_status st;
    if ((st = rd_int(r, &a, "number of cells")) != HBL_OK) return st;
    if ((st = rd_int(r, &b, "CELLS size")) != HBL_OK) return st;
    const char *save = r->sc.p, *w = NULL;
    int64_t line = r->sc.line;
    size_t n = hbli_scan_word(&r->sc, &w);
    if (n && hbli_word_is(w, n, "OFFSETS")) return read_cells_offsets(r, a, b);
    r->sc.p = save;
    r->sc.line = line;
    return read_cells_legacy(r, a, b);
}

static hbl_status read_types(vtk_reader *r)
{
    int64_t n;
    hbl_status st = rd_count(r, &n, "number of cell types", 2);
    if (st != HBL_OK) return st;
    if (r->have_types)
        return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-header", r->sc.line, 0,
                         "%s:%lld: second CELL_TYPES section", r->sc.name,
                         (long long)r->sc.line);
    if (!r->have_cells || n != r->n_cells)
        return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-count", r->sc.line, 0,
                         "%s:%lld: CELL_TYPES %lld does not match the %lld cells of CELLS",
                         r->sc.name, (long long)r->sc.line, (long long)n,
                         (long long)r->n_cells);
    r->have_types = 1;
    r->type = hbli_malloc((size_t)n, sizeof(int32_t));
    if (!r->type) return hbli_nomem(r->d, "cell types");
    for (int64_t i = 0; i < n; i++) {
        int64_t t;
        if ((st = rd_int(r, &t, "cell type")) != HBL_OK) return st;
        r->type[i] = t < 0 || t > 255 ? 255 : (int32_t)t;
    }
    return HBL_OK;
}

/* Values of one attribute array (ncomp per item, attr_n items); kept as tags when it is
 * a one-component cell array with integer values, and no better one was found before. */
static hbl_status read_array(vtk_reader *r, const char *name, size_t name_len, int64_t ncomp,
                             int64_t nitems)
{
    if (ncomp < 1 || ncomp > 16 || !hbli_count_fits(nitems, 2 * ncomp, left(r)))
        return bad_count(r, "attribute size", nitems);
    int named = hbli_word_is(name, name_len, "class");
    int want = r->attr_cells == 1 && ncomp == 1 && nitems == r->n_cells && r->have_cells &&
               (!r->tag || (named && !r->tag_named));
    int32_t *t = want ? hbli_malloc((size_t)nitems, sizeof(int32_t)) : NULL;
    if (want && !t) return hbli_nomem(r->d, "cell data");
    int integral = 1;
    for (int64_t i = 0; i < nitems * ncomp; i++) {
        double v;
        int rc = hbli_scan_real(&r->sc, &v);
        if (rc != HBLI_TOK_OK) {
            free(t);
            return hbli_scan_fail(&r->sc, rc, "bad-number", i, "value of array '%.*s'",
                                  (int)(name_len < 40 ? name_len : 40), name);
        }
        if (t) {
            if (v != floor(v) || v < INT32_MIN || v > INT32_MAX) integral = 0;
            else t[i] = (int32_t)v;
        }
    }
    if (t && integral) {
        free(r->tag);
        r->tag = t;
        r->tag_named = named;
    } else {
        free(t);
    }
    return HBL_OK;
}

static hbl_status read_scalars(vtk_reader *r)
{
    const char *name = NULL, *w = NULL;
    size_t nl = hbli_scan_word(&r->sc, &name);
    if (!nl || !hbli_scan_word(&r->sc, &w))
        return hbli_scan_fail(&r->sc, HBLI_TOK_END, "truncated", 0, "SCALARS line");
    int64_t ncomp = 1;
    hbl_status st;
    if (hbli_scan_skip_inline(&r->sc) && (st = rd_int(r, &ncomp, "SCALARS components")) != HBL_OK)
        return st;
    const char *save = r->sc.p;
    int64_t line = r->sc.line;
    size_t n = hbli_scan_word(&r->sc, &w);
    if (n && hbli_word_is(w, n, "LOOKUP_TABLE")) {
        hbli_scan_word(&r->sc, &w);
    } else {
        r->sc.p = save;
        r->sc.line = line;
    }
    return read_array(r, name, nl, ncomp, r->attr_n);
}

static hbl_status read_field(vtk_reader *r)
{
    const char *w = NULL;
    int64_t narr;
    hbl_status st;
    if (!hbli_scan_word(&r->sc, &w))
        return hbli_scan_fail(&r->sc, HBLI_TOK_END, "truncated", 0, "FIELD line");
    if ((st = rd_count(r, &narr, "number of FIELD arrays", 8)) != HBL_OK) return st;
    for (int64_t i = 0; i < narr; i++) {
        const char *name = NULL;
        size_t nl = hbli_scan_word(&r->sc, &name);
        int64_t ncomp, ntup;
        if (!nl) return hbli_scan_fail(&r->sc, HBLI_TOK_END, "truncated", 0, "FIELD array");
        if ((st = rd_int(r, &ncomp, "FIELD array components")) != HBL_OK) return st;
        if ((st = rd_int(r, &ntup, "FIELD array tuples")) != HBL_OK) return st;
        if (!hbli_scan_word(&r->sc, &w))
            return hbli_scan_fail(&r->sc, HBLI_TOK_END, "truncated", 0, "FIELD array type");
        int64_t saved = r->attr_n;
        r->attr_n = ntup;
        st = read_array(r, name, nl, ncomp, ntup);
        r->attr_n = saved;
        if (st != HBL_OK) return st;
    }
    return HBL_OK;
}

/* Attributes we do not keep: name, type, then ncomp values per item. */
static hbl_status skip_attribute(vtk_reader *r, int64_t ncomp, int has_type)
{
    const char *w;
    if (!hbli_scan_word(&r->sc, &w) || (has_type && !hbli_scan_word(&r->sc, &w)))
        return hbli_scan_fail(&r->sc, HBLI_TOK_END, "truncated", 0, "attribute line");
    return read_array(r, "", 0, ncomp, r->attr_n);
}

static hbl_status read_keywords(vtk_reader *r)
{
    hbl_status st = HBL_OK;
    const char *w = NULL;
    size_t n;
    while (st == HBL_OK && (n = hbli_scan_word(&r->sc, &w)) > 0) {
        if (hbli_word_is(w, n, "DATASET")) {
            st = expect_word(r, "UNSTRUCTURED_GRID", "DATASET");
        } else if (hbli_word_is(w, n, "POINTS")) {
            st = read_points(r);
        } else if (hbli_word_is(w, n, "CELLS")) {
            st = read_cells(r);
        } else if (hbli_word_is(w, n, "CELL_TYPES")) {
            st = read_types(r);
        } else if (hbli_word_is(w, n, "CELL_DATA") || hbli_word_is(w, n, "POINT_DATA")) {
            r->attr_cells = hbli_word_is(w, n, "CELL_DATA");
            st = rd_count(r, &r->attr_n, "attribute count", 2);
        } else if (hbli_word_is(w, n, "SCALARS")) {
            st = read_scalars(r);
        } else if (hbli_word_is(w, n, "FIELD")) {
            st = read_field(r);
        } else if (hbli_word_is(w, n, "VECTORS") || hbli_word_is(w, n, "NORMALS")) {
            st = skip_attribute(r, 3, 1);
        } else if (hbli_word_is(w, n, "TENSORS")) {
            st = skip_attribute(r, 9, 1);
        }
        /* anything else (METADATA, INFORMATION, ...) is skipped word by word */
    }
    return st;
}

/* Cells -> faces and hexes, with the ids checked against the points. */
static hbl_status build(vtk_reader *r)
{
    if (r->have_cells && !r->have_types)
        return hbli_fail(r->d, HBL_ERR_FORMAT, "truncated", r->sc.line, 0,
                         "%s:%lld: CELLS without CELL_TYPES", r->sc.name, (long long)r->sc.line);
    hbl_soup *s = r->b.s;
    int64_t skipped = 0;
    hbl_status st = HBL_OK;
    for (int64_t c = 0; c < r->n_cells && st == HBL_OK; c++) {
        int64_t k = r->off[c + 1] - r->off[c];
        const int32_t *v = r->conn + r->off[c];
        for (int64_t j = 0; j < k; j++)
            if (v[j] >= s->n_points)
                return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-index", r->cline[c], c + 1,
                                 "%s:%lld: cell %lld (0-based) uses point %d, but there are "
                                 "%lld points",
                                 r->sc.name, (long long)r->cline[c], (long long)c, v[j],
                                 (long long)s->n_points);
        int32_t t = r->type[c], tag = r->tag ? r->tag[c] : 0;
        int want = t == 5 ? 3 : t == 9 ? 4 : t == 12 ? 8 : t == 7 ? -1 : 0;
        if (want == 0) {
            skipped++;
            continue;
        }
        if ((want > 0 && k != want) || (want < 0 && (k < 3 || k > INT32_MAX / 2)))
            return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-cell", r->cline[c], c + 1,
                             "%s:%lld: cell %lld of type %d has %lld points", r->sc.name,
                             (long long)r->cline[c], (long long)c, t, (long long)k);
        st = t == 12 ? hbli_add_hex(&r->b, v, tag, r->d)
                     : hbli_add_face(&r->b, v, (int)k, tag, r->cline[c], r->d);
    }
    s->skipped_elements = skipped;
    return st;
}

hbl_status hbli_read_vtk(const char *data, size_t size, const char *name, hbl_soup *out,
                         hbl_diag *d)
{
    vtk_reader r;
    memset(&r, 0, sizeof r);
    hbli_scan_init(&r.sc, data, size, name, d);
    r.d = d;
    r.attr_cells = -1;
    hbli_builder_init(&r.b, out);
    hbl_status st = read_header(&r);
    if (st == HBL_OK) st = read_keywords(&r);
    if (st == HBL_OK) st = build(&r);
    if (st == HBL_OK) st = hbli_builder_finish(&r.b, d);
    if (st == HBL_OK && out->skipped_elements)
        hbli_warn(d, "%s: skipped %lld cells that are not triangles, quads, polygons or "
                     "hexahedra",
                  name, (long long)out->skipped_elements);
    free(r.off);
    free(r.conn);
    free(r.cline);
    free(r.type);
    free(r.tag);
    return st;
}

/* ---- writer ----------------------------------------------------------------------- */

hbl_status hbli_write_vtk(FILE *f, const hbl_soup *s, const hbl_write_options *o,
                          hbl_diag *d)
{
    hbl_status st = hbli_check_soup(s, d);
    if (st != HBL_OK) return st;
    const char *name = o && o->cell_data_name && o->cell_data_name[0] ? o->cell_data_name
                                                                       : "class";
    for (const char *p = name; *p; p++)
        if (*p <= ' ' || *p >= 127)
            return hbli_fail(d, HBL_ERR_USAGE, "bad-name", 0, 0,
                             "VTK array name '%s' must be printable without blanks", name);
    int64_t nc = s->n_faces + s->n_hexes;
    int64_t size = nc + (s->n_faces ? s->face_off[s->n_faces] : 0) + 8 * s->n_hexes;
    fprintf(f, "# vtk DataFile Version 2.0\nhexbl %s\nASCII\nDATASET UNSTRUCTURED_GRID\n"
               "POINTS %lld double\n",
            HBL_VERSION_STRING, (long long)s->n_points);
    for (int64_t i = 0; i < s->n_points; i++)
        fprintf(f, "%.17g %.17g %.17g\n", s->xyz[3 * i], s->xyz[3 * i + 1], s->xyz[3 * i + 2]);
    fprintf(f, "CELLS %lld %lld\n", (long long)nc, (long long)size);
    for (int64_t i = 0; i < s->n_faces; i++) {
        fprintf(f, "%lld", (long long)(s->face_off[i + 1] - s->face_off[i]));
        for (int64_t j = s->face_off[i]; j < s->face_off[i + 1]; j++)
            fprintf(f, " %d", s->face_vtx[j]);
        fputc('\n', f);
    }
    for (int64_t h = 0; h < s->n_hexes; h++) {
        fputc('8', f);
        for (int j = 0; j < 8; j++) fprintf(f, " %d", s->hex_vtx[8 * h + j]);
        fputc('\n', f);
    }
    fprintf(f, "CELL_TYPES %lld\n", (long long)nc);
    for (int64_t i = 0; i < s->n_faces; i++) {
        int64_t k = s->face_off[i + 1] - s->face_off[i];
        fprintf(f, "%d\n", k == 3 ? 5 : k == 4 ? 9 : 7);
    }
    for (int64_t h = 0; h < s->n_hexes; h++) fputs("12\n", f);
    fprintf(f, "CELL_DATA %lld\nSCALARS %s int 1\nLOOKUP_TABLE default\n", (long long)nc, name);
    for (int64_t i = 0; i < s->n_faces; i++) fprintf(f, "%d\n", s->face_tag ? s->face_tag[i] : 0);
    for (int64_t h = 0; h < s->n_hexes; h++) fprintf(f, "%d\n", s->hex_tag ? s->hex_tag[h] : 0);
    if (s->hex_layer) { /* N graded layers: the layer of every hex (0 on faces) */
        fputs("SCALARS layer int 1\nLOOKUP_TABLE default\n", f);
        for (int64_t i = 0; i < s->n_faces; i++) fputs("0\n", f);
        for (int64_t h = 0; h < s->n_hexes; h++) fprintf(f, "%d\n", s->hex_layer[h]);
    }
    return HBL_OK;
}
