/*
 * io_medit.c -- MEDIT ASCII .mesh reader and writer (CONVENTIONS.md B.5).
 *
 * Read: Dimension (2 or 3; z = 0 in 2D), Vertices (ref -> point_tag), Triangles and
 * Quadrilaterals (ref -> face_tag), Hexahedra (ref -> hex_tag, input of the untangler,
 * paper section 4.5), RequiredVertices (-> point_fixed); every other keyword is skipped
 * (element sections are counted in skipped_elements). Indices are 1-based in the file.
 * Write: the same keywords, faces grouped as Triangles then Quadrilaterals (MEDIT keeps
 * one section per element kind, so a soup that mixes them is reordered), RequiredVertices
 * only when some point is fixed (HexaLab rejects keywords it does not know).
 */
#include "hbl_internal.h"

#include <math.h>
#include <stdint.h>

typedef struct medit_reader {
    hbli_scan sc;
    hbli_builder b;
    hbl_diag *d;
    int dim;
    int64_t skipped_kinds; /* element sections of other kinds seen */
    int32_t *required;     /* RequiredVertices, 0-based */
    int64_t n_required, cap_required;
    int has_required;
} medit_reader;

static hbl_status apply_required(medit_reader *r)
{
    hbl_soup *s = r->b.s;
    if (!r->has_required) return HBL_OK;
    s->point_fixed = hbli_calloc((size_t)s->n_points, 1);
    if (!s->point_fixed) return hbli_nomem(r->d, "fixed vertices");
    for (int64_t i = 0; i < r->n_required; i++) s->point_fixed[r->required[i]] = 1;
    return HBL_OK;
}

static int ieq(const char *w, size_t n, const char *lit)
{
    size_t m = strlen(lit);
    if (n != m) return 0;
    for (size_t i = 0; i < n; i++) {
        char a = w[i], b = lit[i];
        if (a >= 'A' && a <= 'Z') a = (char)(a - 'A' + 'a');
        if (b >= 'A' && b <= 'Z') b = (char)(b - 'A' + 'a');
        if (a != b) return 0;
    }
    return 1;
}

static size_t left(const medit_reader *r) { return (size_t)(r->sc.end - r->sc.p); }

static hbl_status rd_int(medit_reader *r, int64_t *v, const char *what, int64_t elem)
{
    int rc = hbli_scan_int(&r->sc, v);
    if (rc != HBLI_TOK_OK) return hbli_scan_fail(&r->sc, rc, "bad-number", elem, "%s", what);
    return HBL_OK;
}

static hbl_status rd_count(medit_reader *r, int64_t *n, const char *section, int64_t min_bytes)
{
    hbl_status st = rd_int(r, n, "entity count", 0);
    if (st != HBL_OK) return st;
    if (!hbli_count_fits(*n, min_bytes, left(r)))
        return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-count", r->sc.line, 0,
                         "%s:%lld: %s count %lld is impossible (negative, or more than the "
                         "%zu bytes left in the file can hold; truncated?)",
                         r->sc.name, (long long)r->sc.line, section, (long long)*n, left(r));
    return HBL_OK;
}

static hbl_status rd_ref(medit_reader *r, int32_t *ref, int64_t elem)
{
    int64_t v;
    hbl_status st = rd_int(r, &v, "reference", elem);
    if (st != HBL_OK) return st;
    if (v < INT32_MIN || v > INT32_MAX)
        return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-number", r->sc.line, elem,
                         "%s:%lld: reference %lld does not fit in 32 bits", r->sc.name,
                         (long long)r->sc.line, (long long)v);
    *ref = (int32_t)v;
    return HBL_OK;
}

static hbl_status read_vertices(medit_reader *r)
{
    int64_t n;
    hbl_status st = rd_count(r, &n, "Vertices", 2 * (r->dim + 1));
    if (st != HBL_OK) return st;
    if ((st = hbli_builder_reserve(&r->b, n, 0, 0, 0, r->d)) != HBL_OK) return st;
    int64_t base = r->b.s->n_points;
    for (int64_t i = 0; i < n; i++) {
        double x[3] = {0, 0, 0};
        int32_t ref = 0; /* rd_ref sets it; gcc -O3 cannot tell (amalgamation) */
        for (int k = 0; k < r->dim; k++) {
            int rc = hbli_scan_real(&r->sc, &x[k]);
            if (rc != HBLI_TOK_OK)
                return hbli_scan_fail(&r->sc, rc, "bad-number", base + i + 1,
                                      "coordinate of vertex %lld", (long long)(base + i + 1));
        }
        if (!isfinite(x[0]) || !isfinite(x[1]) || !isfinite(x[2]))
            return hbli_fail(r->d, HBL_ERR_FORMAT, "nan-coordinate", r->sc.line, base + i + 1,
                             "%s:%lld: vertex %lld has a coordinate that is not a finite "
                             "number",
                             r->sc.name, (long long)r->sc.line, (long long)(base + i + 1));
        if ((st = rd_ref(r, &ref, base + i + 1)) != HBL_OK) return st;
        if ((st = hbli_add_point(&r->b, x[0], x[1], x[2], ref, r->d)) != HBL_OK) return st;
    }
    return HBL_OK;
}

/* Read k 1-based vertex indices, checked against the vertices read so far. */
static hbl_status rd_vertices_of(medit_reader *r, int32_t *v, int k, const char *kind,
                                 int64_t elem)
{
    for (int j = 0; j < k; j++) {
        int64_t x;
        hbl_status st = rd_int(r, &x, "vertex index", elem);
        if (st != HBL_OK) return st;
        if (x < 1 || x > r->b.s->n_points)
            return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-index", r->sc.line, elem,
                             "%s:%lld: %s %lld uses vertex %lld, but there are %lld vertices",
                             r->sc.name, (long long)r->sc.line, kind, (long long)elem,
                             (long long)x, (long long)r->b.s->n_points);
        v[j] = (int32_t)(x - 1);
    }
    return HBL_OK;
}

static hbl_status read_cells(medit_reader *r, int k, const char *kind)
{
    int64_t n;
    hbl_status st = rd_count(r, &n, kind, 2 * (k + 1));
    if (st != HBL_OK) return st;
    int hex = k == 8;
    if ((st = hbli_builder_reserve(&r->b, 0, hex ? 0 : n, hex ? 0 : n * k, hex ? n : 0,
                                   r->d)) != HBL_OK)
        return st;
    for (int64_t i = 0; i < n; i++) {
        int32_t v[8], ref = 0; /* as in read_vertices */
        hbli_scan_skip(&r->sc);
        int64_t line = r->sc.line;
        if ((st = rd_vertices_of(r, v, k, kind, i + 1)) != HBL_OK) return st;
        if ((st = rd_ref(r, &ref, i + 1)) != HBL_OK) return st;
        st = hex ? hbli_add_hex(&r->b, v, ref, r->d) : hbli_add_face(&r->b, v, k, ref, line, r->d);
        if (st != HBL_OK) return st;
    }
    return HBL_OK;
}

static hbl_status read_required(medit_reader *r)
{
    int64_t n;
    hbl_status st = rd_count(r, &n, "RequiredVertices", 2);
    if (st != HBL_OK) return st;
    /* kept aside until the end: a later Vertices section may still add points */
    if (hbli_grow((void **)&r->required, &r->cap_required, r->n_required + n, sizeof(int32_t)))
        return hbli_nomem(r->d, "required vertices");
    r->has_required = 1;
    for (int64_t i = 0; i < n; i++) {
        int32_t v = 0; /* as in read_vertices */
        if ((st = rd_vertices_of(r, &v, 1, "required vertex", i + 1)) != HBL_OK) return st;
        r->required[r->n_required++] = v;
    }
    return HBL_OK;
}

/* Known sections we do not keep: items and numbers per item. */
static int skip_shape(const char *w, size_t n, int *per_item, int *is_element)
{
    static const struct { const char *kw; int per; int elem; } kinds[] = {
        {"Edges", 3, 1},          {"Tetrahedra", 5, 1},       {"Prisms", 7, 1},
        {"Pyramids", 6, 1},       {"Corners", 1, 0},          {"Ridges", 1, 0},
        {"RequiredEdges", 1, 0},  {"RequiredTriangles", 1, 0}, {"RequiredQuadrilaterals", 1, 0},
        {"Normals", 3, 0},        {"NormalAtVertices", 2, 0}, {"Tangents", 3, 0},
        {"TangentAtVertices", 2, 0}, {"TangentAtEdges", 3, 0}, {"Identifier", 0, 0},
    };
    for (size_t i = 0; i < sizeof kinds / sizeof kinds[0]; i++)
        if (ieq(w, n, kinds[i].kw)) {
            *per_item = kinds[i].per;
            *is_element = kinds[i].elem;
            return 1;
        }
    return 0;
}

static hbl_status skip_known(medit_reader *r, const char *w, size_t wn, int per, int elem)
{
    int64_t n;
    hbl_status st = rd_count(r, &n, "section", 2 * (per ? per : 1));
    if (st != HBL_OK) return st;
    for (int64_t i = 0; i < n * per; i++) {
        const char *t;
        if (!hbli_scan_word(&r->sc, &t))
            return hbli_scan_fail(&r->sc, HBLI_TOK_END, "truncated", 0, "%.*s", (int)wn, w);
    }
    if (elem) {
        r->b.s->skipped_elements += n;
        if (n) r->skipped_kinds++;
    }
    return HBL_OK;
}

/* An unknown keyword: skip its numbers, up to the next word that starts with a letter. */
static void skip_unknown(medit_reader *r)
{
    for (;;) {
        if (!hbli_scan_skip(&r->sc)) return;
        char c = *r->sc.p;
        if ((c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z')) return;
        const char *t;
        hbli_scan_word(&r->sc, &t);
    }
}

static hbl_status read_keywords(medit_reader *r)
{
    hbl_status st = HBL_OK;
    int seen_any = 0;
    while (st == HBL_OK && hbli_scan_skip(&r->sc)) {
        if (*r->sc.p == '#') {
            hbli_scan_next_line(&r->sc);
            continue;
        }
        const char *w = NULL;
        size_t n = hbli_scan_word(&r->sc, &w);
        int per = 0, elem = 0;
        if (!seen_any && !ieq(w, n, "MeshVersionFormatted")) {
            r->sc.p = w;
            return hbli_scan_fail(&r->sc, HBLI_TOK_BAD, "bad-header", 0,
                                  "start of a MEDIT file (expected MeshVersionFormatted)");
        }
        seen_any = 1;
        if (ieq(w, n, "MeshVersionFormatted")) {
            int64_t v;
            st = rd_int(r, &v, "MeshVersionFormatted value", 0);
        } else if (ieq(w, n, "Dimension")) {
            int64_t v = 0;
            st = rd_int(r, &v, "dimension", 0);
            if (st == HBL_OK && v != 2 && v != 3)
                st = hbli_fail(r->d, HBL_ERR_FORMAT, "bad-header", r->sc.line, 0,
                               "%s:%lld: Dimension %lld (only 2 and 3 exist)", r->sc.name,
                               (long long)r->sc.line, (long long)v);
            r->dim = (int)v;
        } else if (ieq(w, n, "Vertices")) {
            st = read_vertices(r);
        } else if (ieq(w, n, "Triangles")) {
            st = read_cells(r, 3, "triangle");
        } else if (ieq(w, n, "Quadrilaterals") || ieq(w, n, "Quads")) {
            st = read_cells(r, 4, "quadrilateral");
        } else if (ieq(w, n, "Hexahedra")) {
            st = read_cells(r, 8, "hexahedron");
        } else if (ieq(w, n, "RequiredVertices")) {
            st = read_required(r);
        } else if (ieq(w, n, "End")) {
            return HBL_OK;
        } else if (skip_shape(w, n, &per, &elem)) {
            st = skip_known(r, w, n, per, elem);
        } else {
            skip_unknown(r);
        }
    }
    if (st == HBL_OK && !seen_any)
        st = hbli_fail(r->d, HBL_ERR_FORMAT, "bad-header", 0, 0,
                       "%s: empty file (no MeshVersionFormatted)", r->sc.name);
    return st;
}

hbl_status hbli_read_medit(const char *data, size_t size, const char *name, hbl_soup *out,
                           hbl_diag *d)
{
    medit_reader r;
    memset(&r, 0, sizeof r);
    hbli_scan_init(&r.sc, data, size, name, d);
    r.d = d;
    r.dim = 3;
    hbli_builder_init(&r.b, out);
    r.b.with_point_tag = 1;
    hbl_status st = read_keywords(&r);
    if (st == HBL_OK) st = hbli_builder_finish(&r.b, d);
    if (st == HBL_OK) st = apply_required(&r);
    free(r.required);
    if (st == HBL_OK && out->skipped_elements)
        hbli_warn(d, "%s: skipped %lld elements that are not triangles, quadrilaterals or "
                     "hexahedra (%lld sections)",
                  name, (long long)out->skipped_elements, (long long)r.skipped_kinds);
    return st;
}

/* ---- writer ----------------------------------------------------------------------- */

static void write_faces(FILE *f, const hbl_soup *s, int k, const char *kw)
{
    int64_t n = 0;
    for (int64_t i = 0; i < s->n_faces; i++) n += s->face_off[i + 1] - s->face_off[i] == k;
    if (!n) return;
    fprintf(f, "\n%s\n%lld\n", kw, (long long)n);
    for (int64_t i = 0; i < s->n_faces; i++) {
        if (s->face_off[i + 1] - s->face_off[i] != k) continue;
        for (int64_t j = s->face_off[i]; j < s->face_off[i + 1]; j++)
            fprintf(f, "%d ", s->face_vtx[j] + 1);
        fprintf(f, "%d\n", s->face_tag ? s->face_tag[i] : 0);
    }
}

hbl_status hbli_write_medit(FILE *f, const hbl_soup *s, const hbl_write_options *o,
                            hbl_diag *d)
{
    (void)o;
    hbl_status st = hbli_check_soup(s, d);
    if (st == HBL_OK) st = hbli_check_tri_quad(s, "MEDIT", d);
    if (st != HBL_OK) return st;
    fprintf(f, "MeshVersionFormatted 2\n\nDimension 3\n\nVertices\n%lld\n",
            (long long)s->n_points);
    for (int64_t i = 0; i < s->n_points; i++)
        fprintf(f, "%.17g %.17g %.17g %d\n", s->xyz[3 * i], s->xyz[3 * i + 1],
                s->xyz[3 * i + 2], s->point_tag ? s->point_tag[i] : 0);
    write_faces(f, s, 3, "Triangles");
    write_faces(f, s, 4, "Quadrilaterals");
    if (s->n_hexes) {
        fprintf(f, "\nHexahedra\n%lld\n", (long long)s->n_hexes);
        for (int64_t h = 0; h < s->n_hexes; h++) {
            for (int j = 0; j < 8; j++) fprintf(f, "%d ", s->hex_vtx[8 * h + j] + 1);
            fprintf(f, "%d\n", s->hex_tag ? s->hex_tag[h] : 0);
        }
    }
    int64_t nfix = 0;
    for (int64_t i = 0; s->point_fixed && i < s->n_points; i++) nfix += s->point_fixed[i] != 0;
    if (nfix) {
        fprintf(f, "\nRequiredVertices\n%lld\n", (long long)nfix);
        for (int64_t i = 0; i < s->n_points; i++)
            if (s->point_fixed[i]) fprintf(f, "%lld\n", (long long)(i + 1));
    }
    fputs("\nEnd\n", f);
    return HBL_OK;
}
