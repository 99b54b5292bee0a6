/*
 * io_msh.c -- Gmsh MSH reader (4.1 and 2.x, ASCII and binary, one entry point that reads
 * the version from $MeshFormat) and writers (4.1 ASCII/binary, 2.2 ASCII).
 *
 * The surface mesh is the input of the whole method (paper section 2: a closed quad
 * surface); hexahedra are read too because the untangler (section 4.5) starts from a
 * tangled hex mesh. Layout and rules followed: CONVENTIONS.md B.2 (Gmsh's "MSH file
 * format" chapter). What the reader keeps:
 *  - nodes (sparse, unordered tags mapped to 0-based indices; 4.1: point_tag = the entity
 *    tag of the node block, point_fixed = node block on an entity of a physical group
 *    named "fixed");
 *  - triangles (2), quads (3) and hexahedra (5) with their elementary entity tag (4.1: the
 *    block's entityTag, 2.x: the 2nd tag); every other type is skipped and counted;
 *  - groups: (dim, entity tag, physical name) from $PhysicalNames + $Entities (4.1) or the
 *    element tags (2.x).
 * A header count is never trusted: it must fit into the bytes that remain before memory
 * is reserved for it, and the blocks must add up to it.
 */
#include "hbl_internal.h"

#include <math.h>
#include <stdint.h>

/* ---- element types ---------------------------------------------------------------- */

/* Nodes per Gmsh element type (0: unknown). Types 1..31 and the two high-order hexes the
 * Gmsh manual lists; enough to skip whatever a mesher puts next to the surface. */
static int type_nodes(int64_t type)
{
    static const unsigned char n[32] = {0,  2,  3,  4,  4,  8,  6,  5,  3,  6,  9,
                                        10, 27, 18, 14, 1,  8,  20, 15, 13, 9,  10,
                                        12, 15, 15, 21, 4,  5,  6,  20, 35, 56};
    if (type >= 1 && type < 32) return n[type];
    if (type == 92) return 64;
    if (type == 93) return 125;
    return 0;
}

enum { N_SKIP_SLOTS = 128 };

/* ---- reader state ---------------------------------------------------------------- */

typedef struct msh_physname {
    int32_t dim, tag;
    char name[64];
    size_t len;
} msh_physname;

typedef struct msh_entity {
    int32_t dim, tag;
    int64_t phys_first; /* into phys[] */
    int64_t n_phys;
    int64_t bnd_first;  /* into bnd[]: tags of the entities of dim-1 that bound it */
    int64_t n_bnd;
    int fixed;          /* in a physical group "fixed", or on the boundary of one */
} msh_entity;

typedef struct msh_nodeblock {
    int32_t dim, tag;
    int64_t first, count;
} msh_nodeblock;

typedef struct msh_reader {
    hbli_scan sc;
    const char *data;
    hbl_diag *d;
    int version; /* 41 or 22 */
    int binary;
    hbli_builder b;

    msh_physname *pn;
    int64_t n_pn, cap_pn;
    msh_entity *ent;
    int64_t n_ent, cap_ent;
    int32_t *phys;
    int64_t n_phys, cap_phys;
    int32_t *bnd;
    int64_t n_bnd, cap_bnd;
    msh_nodeblock *nb;
    int64_t n_nb, cap_nb;

    int64_t *node_tag; /* file tag of each point, while reading */
    int64_t cap_node_tag;
    int64_t *node_line; /* file line of each node tag (ASCII), for duplicate messages */
    int64_t cap_node_line;
    int32_t *dense;    /* tag - dense_min -> index, or -1 */
    int64_t dense_min, dense_n;
    int64_t *pairs;    /* sorted (tag, index) pairs when tags are too sparse */

    int have_format, have_nodes, have_elements;
    int last_group_valid;   /* 2.x: (dim, physical, elementary) of the last element */
    int64_t last_group[3];
    int64_t skipped[N_SKIP_SLOTS + 1];
} msh_reader;

static void reader_free(msh_reader *r)
{
    free(r->pn);
    free(r->ent);
    free(r->phys);
    free(r->bnd);
    free(r->nb);
    free(r->node_line);
    free(r->node_tag);
    free(r->dense);
    free(r->pairs);
}

static size_t remaining(const msh_reader *r) { return (size_t)(r->sc.end - r->sc.p); }

static hbl_status fail_at(msh_reader *r, const char *kind, int64_t elem, const char *fmt,
                          const char *what)
{
    return hbli_fail(r->d, HBL_ERR_FORMAT, kind, r->binary ? 0 : r->sc.line, elem, fmt,
                     r->sc.name, (long long)r->sc.line, what);
}

static hbl_status bad_count(msh_reader *r, const char *what, int64_t n)
{
    return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-count", r->sc.line, 0,
                     "%s:%lld: %s %lld is impossible (negative, or more than the %zu bytes "
                     "left in the file can hold; truncated?)",
                     r->sc.name, (long long)r->sc.line, what, (long long)n, remaining(r));
}

static hbl_status truncated_binary(msh_reader *r, const char *what)
{
    return fail_at(r, "truncated", 0, "%s:%lld: file ends inside binary %s", what);
}

/* ---- field readers: one call reads an ASCII token or a binary value ---------------- */

static hbl_status rd_int(msh_reader *r, int64_t *v, const char *what)
{
    if (r->binary) {
        int32_t x;
        if (remaining(r) < 4) return truncated_binary(r, what);
        memcpy(&x, r->sc.p, 4);
        r->sc.p += 4;
        *v = x;
        return HBL_OK;
    }
    int rc = hbli_scan_int(&r->sc, v);
    if (rc != HBLI_TOK_OK) return hbli_scan_fail(&r->sc, rc, "bad-number", 0, "%s", what);
    return HBL_OK;
}

/* size_t in 4.1 binary (data-size 8), an int in ASCII; must be >= 0 either way. */
static hbl_status rd_size(msh_reader *r, int64_t *v, const char *what)
{
    if (r->binary && r->version == 41) {
        uint64_t x;
        if (remaining(r) < 8) return truncated_binary(r, what);
        memcpy(&x, r->sc.p, 8);
        r->sc.p += 8;
        if (x > (uint64_t)INT64_MAX) return bad_count(r, what, -1);
        *v = (int64_t)x;
        return HBL_OK;
    }
    hbl_status st = rd_int(r, v, what);
    if (st == HBL_OK && *v < 0) return bad_count(r, what, *v);
    return st;
}

static hbl_status rd_real(msh_reader *r, double *v, const char *what)
{
    if (r->binary) {
        if (remaining(r) < 8) return truncated_binary(r, what);
        memcpy(v, r->sc.p, 8);
        r->sc.p += 8;
        return HBL_OK;
    }
    int rc = hbli_scan_real(&r->sc, v);
    if (rc != HBLI_TOK_OK) return hbli_scan_fail(&r->sc, rc, "bad-number", 0, "%s", what);
    return HBL_OK;
}

/* An int that must fit into int32 (tags, dims, types). */
static hbl_status rd_int32(msh_reader *r, int32_t *v, const char *what)
{
    int64_t x;
    hbl_status st = rd_int(r, &x, what);
    if (st != HBL_OK) return st;
    if (x < INT32_MIN || x > INT32_MAX)
        return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-number", r->sc.line, 0,
                         "%s:%lld: %s %lld does not fit in 32 bits", r->sc.name,
                         (long long)r->sc.line, what, (long long)x);
    *v = (int32_t)x;
    return HBL_OK;
}

/* ---- sections ---------------------------------------------------------------------- */

static hbl_status expect_end(msh_reader *r, const char *section)
{
    const char *w = NULL;
    size_t n = hbli_scan_word(&r->sc, &w);
    char want[40];
    snprintf(want, sizeof want, "$End%s", section);
    if (n && hbli_word_is(w, n, want)) return HBL_OK;
    if (!n)
        return hbli_fail(r->d, HBL_ERR_FORMAT, "truncated", r->sc.line, 0,
                         "%s:%lld: file ends before %s", r->sc.name, (long long)r->sc.line,
                         want);
    r->sc.p = w;
    return hbli_scan_fail(&r->sc, HBLI_TOK_BAD, "bad-count", 0,
                          "data where %s was expected (a count too small?):", want);
}

/* Unknown sections are skipped, as the MSH specification asks: find "$End<name>" at the
 * start of a line and count the lines in between. */
static hbl_status skip_section(msh_reader *r, const char *w, size_t n)
{
    char want[72];
    if (n > 60) n = 60;
    snprintf(want, sizeof want, "$End%.*s", (int)n, w);
    size_t wl = strlen(want);
    const char *p = r->sc.p, *e = r->sc.end;
    while (p < e) {
        const char *q = memchr(p, '$', (size_t)(e - p));
        if (!q) break;
        if ((q == r->data || q[-1] == '\n' || q[-1] == '\r') && (size_t)(e - q) >= wl &&
            memcmp(q, want, wl) == 0) {
            for (const char *t = r->sc.p; t < q; t++) {
                t = memchr(t, '\n', (size_t)(q - t));
                if (!t) break;
                r->sc.line++;
            }
            r->sc.p = q + wl;
            return HBL_OK;
        }
        p = q + 1;
    }
    return hbli_fail(r->d, HBL_ERR_FORMAT, "truncated", r->sc.line, 0,
                     "%s:%lld: section $%.*s has no %s", r->sc.name, (long long)r->sc.line,
                     (int)n, w, want);
}

/* The binary data of a section starts after the newline that ends its last ASCII line. */
static hbl_status binary_start(msh_reader *r)
{
    hbli_scan_skip_inline(&r->sc);
    if (r->sc.p < r->sc.end && *r->sc.p == '\n') {
        r->sc.p++;
        r->sc.line++;
        return HBL_OK;
    }
    return fail_at(r, "bad-header", 0, "%s:%lld: %s", "expected a newline before binary data");
}

static hbl_status read_format(msh_reader *r)
{
    double version;
    int64_t type, dsize;
    hbl_status st;
    if ((st = rd_real(r, &version, "MSH version")) != HBL_OK) return st;
    if ((st = rd_int(r, &type, "MSH file type")) != HBL_OK) return st;
    if ((st = rd_int(r, &dsize, "MSH data size")) != HBL_OK) return st;
    if (version == 4.1) r->version = 41;
    else if (version >= 2.0 && version < 3.0) r->version = 22;
    else
        return hbli_fail(r->d, HBL_ERR_FORMAT, "unsupported-version", r->sc.line, 0,
                         "%s:%lld: MSH version %g is not supported (only 4.1 and 2.x; "
                         "convert with gmsh -format msh41)",
                         r->sc.name, (long long)r->sc.line, version);
    if (type != 0 && type != 1)
        return fail_at(r, "bad-header", 0, "%s:%lld: %s", "file type must be 0 or 1");
    if (type == 1) {
        if (dsize != 8)
            return fail_at(r, "bad-header", 0, "%s:%lld: %s",
                           "binary MSH with a data size other than 8 is not supported");
        if ((st = binary_start(r)) != HBL_OK) return st;
        int32_t one;
        if (remaining(r) < 4) return truncated_binary(r, "$MeshFormat");
        memcpy(&one, r->sc.p, 4);
        r->sc.p += 4;
        if (one != 1)
            return fail_at(r, "bad-header", 0, "%s:%lld: %s",
                           one == 0x01000000 ? "binary MSH of the other byte order is not "
                                               "supported"
                                             : "bad endianness check value in $MeshFormat");
        r->binary = 1;
    }
    r->have_format = 1;
    return expect_end(r, "MeshFormat");
}

static hbl_status read_physical_names(msh_reader *r)
{
    int64_t n;
    int was_binary = r->binary;
    r->binary = 0; /* this section is ASCII in binary files too */
    hbl_status st = rd_size(r, &n, "number of physical names");
    if (st != HBL_OK) {
        r->binary = was_binary;
        return st;
    }
    if (!hbli_count_fits(n, 6, remaining(r))) {
        r->binary = was_binary;
        return bad_count(r, "number of physical names", n);
    }
    for (int64_t i = 0; i < n && st == HBL_OK; i++) {
        int32_t dim = 0, tag = 0; /* (set by rd_int32 on success; -O3 cannot see it) */
        if ((st = rd_int32(r, &dim, "physical dimension")) != HBL_OK) break;
        if ((st = rd_int32(r, &tag, "physical tag")) != HBL_OK) break;
        if (!hbli_scan_skip_inline(&r->sc) || *r->sc.p != '"') {
            st = hbli_scan_fail(&r->sc, r->sc.p < r->sc.end ? HBLI_TOK_BAD : HBLI_TOK_END,
                                "bad-header", 0, "physical name (expected \"name\")");
            break;
        }
        const char *s0 = r->sc.p + 1, *q = s0;
        while (q < r->sc.end && *q != '"' && *q != '\n') q++;
        if (q >= r->sc.end || *q != '"') {
            st = hbli_scan_fail(&r->sc, HBLI_TOK_BAD, "bad-header", 0,
                                "physical name (no closing quote)");
            break;
        }
        if (hbli_grow((void **)&r->pn, &r->cap_pn, r->n_pn + 1, sizeof *r->pn) != 0) {
            st = hbli_nomem(r->d, "physical names");
            break;
        }
        msh_physname *p = &r->pn[r->n_pn++];
        p->dim = dim;
        p->tag = tag;
        p->len = (size_t)(q - s0) < sizeof p->name - 1 ? (size_t)(q - s0) : sizeof p->name - 1;
        memcpy(p->name, s0, p->len);
        p->name[p->len] = '\0';
        r->sc.p = q + 1;
    }
    r->binary = was_binary;
    if (st != HBL_OK) return st;
    return expect_end(r, "PhysicalNames");
}

static hbl_status read_entities(msh_reader *r)
{
    if (r->version != 41) return skip_section(r, "Entities", 8);
    int64_t cnt[4];
    hbl_status st;
    if (r->binary && (st = binary_start(r)) != HBL_OK) return st;
    for (int k = 0; k < 4; k++) {
        if ((st = rd_size(r, &cnt[k], "number of entities")) != HBL_OK) return st;
        if (!hbli_count_fits(cnt[k], r->binary ? 20 : 10, remaining(r)))
            return bad_count(r, "number of entities", cnt[k]);
    }
    for (int32_t dim = 0; dim < 4; dim++) {
        for (int64_t i = 0; i < cnt[dim]; i++) {
            int32_t tag;
            double bb;
            int64_t np, nbnd;
            if ((st = rd_int32(r, &tag, "entity tag")) != HBL_OK) return st;
            for (int k = 0; k < (dim == 0 ? 3 : 6); k++)
                if ((st = rd_real(r, &bb, "entity bounding box")) != HBL_OK) return st;
            if ((st = rd_size(r, &np, "number of physical tags")) != HBL_OK) return st;
            if (!hbli_count_fits(np, r->binary ? 4 : 2, remaining(r)))
                return bad_count(r, "number of physical tags", np);
            if (hbli_grow((void **)&r->ent, &r->cap_ent, r->n_ent + 1, sizeof *r->ent) != 0 ||
                hbli_grow((void **)&r->phys, &r->cap_phys, r->n_phys + np, sizeof *r->phys) != 0)
                return hbli_nomem(r->d, "entities");
            msh_entity *e = &r->ent[r->n_ent++];
            e->dim = dim;
            e->tag = tag;
            e->phys_first = r->n_phys;
            e->n_phys = np;
            e->bnd_first = r->n_bnd;
            e->n_bnd = 0;
            e->fixed = 0;
            for (int64_t k = 0; k < np; k++) {
                int32_t ph = 0;
                if ((st = rd_int32(r, &ph, "physical tag")) != HBL_OK) return st;
                r->phys[r->n_phys++] = ph < 0 && ph != INT32_MIN ? -ph : ph; /* sign = orientation */
            }
            if (dim == 0) continue;
            if ((st = rd_size(r, &nbnd, "number of bounding entities")) != HBL_OK) return st;
            if (!hbli_count_fits(nbnd, r->binary ? 4 : 2, remaining(r)))
                return bad_count(r, "number of bounding entities", nbnd);
            if (hbli_grow((void **)&r->bnd, &r->cap_bnd, r->n_bnd + nbnd, sizeof *r->bnd) != 0)
                return hbli_nomem(r->d, "entities");
            for (int64_t k = 0; k < nbnd; k++) {
                int32_t bt;
                if ((st = rd_int32(r, &bt, "bounding entity tag")) != HBL_OK) return st;
                r->bnd[r->n_bnd++] = bt < 0 && bt != INT32_MIN ? -bt : bt; /* sign = orientation */
            }
            r->ent[r->n_ent - 1].n_bnd = nbnd;
        }
    }
    return expect_end(r, "Entities");
}

/* ---- nodes ------------------------------------------------------------------------- */

/* Remember the line of node idx's tag (ASCII only) for duplicate-tag messages. */
static hbl_status set_node_line(msh_reader *r, int64_t idx, int64_t line)
{
    if (r->binary) return HBL_OK;
    if (hbli_grow((void **)&r->node_line, &r->cap_node_line, idx + 1, sizeof(int64_t)))
        return hbli_nomem(r->d, "node lines");
    r->node_line[idx] = line;
    return HBL_OK;
}

static hbl_status add_node(msh_reader *r, int64_t tag, const double x[3], int32_t etag,
                           int64_t line)
{
    if (!isfinite(x[0]) || !isfinite(x[1]) || !isfinite(x[2]))
        return hbli_fail(r->d, HBL_ERR_FORMAT, "nan-coordinate", line, tag,
                         "%s:%lld: node %lld has a coordinate that is not a finite number",
                         r->sc.name, (long long)line, (long long)tag);
    if (tag <= 0)
        return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-index", line, tag,
                         "%s:%lld: node tag %lld is not positive", r->sc.name, (long long)line,
                         (long long)tag);
    hbl_soup *s = r->b.s;
    if (hbli_grow((void **)&r->node_tag, &r->cap_node_tag, s->n_points + 1, sizeof(int64_t)))
        return hbli_nomem(r->d, "node tags");
    r->node_tag[s->n_points] = tag;
    return hbli_add_point(&r->b, x[0], x[1], x[2], etag, r->d);
}

/* Read the coordinates (and parametric values, dropped) of one node. */
static hbl_status read_xyz(msh_reader *r, double x[3], int nparam, int64_t tag)
{
    hbl_status st;
    for (int k = 0; k < 3; k++)
        if ((st = rd_real(r, &x[k], "node coordinate")) != HBL_OK) {
            if (r->d) r->d->element = tag;
            return st;
        }
    for (int k = 0; k < nparam; k++) {
        double u;
        if ((st = rd_real(r, &u, "node parametric coordinate")) != HBL_OK) return st;
    }
    return HBL_OK;
}

static hbl_status read_nodes41_block(msh_reader *r)
{
    int32_t dim = 0, etag = 0, param = 0; /* set by the reads; gcc -O3 cannot tell */
    int64_t n;
    hbl_status st;
    if ((st = rd_int32(r, &dim, "node block dimension")) != HBL_OK) return st;
    if ((st = rd_int32(r, &etag, "node block entity tag")) != HBL_OK) return st;
    if ((st = rd_int32(r, &param, "node block parametric flag")) != HBL_OK) return st;
    if ((st = rd_size(r, &n, "number of nodes in block")) != HBL_OK) return st;
    int nparam = param ? (dim < 0 ? 0 : dim > 3 ? 3 : dim) : 0;
    if (!hbli_count_fits(n, r->binary ? 32 + 8 * nparam : 8 + 2 * nparam, remaining(r)))
        return bad_count(r, "number of nodes in block", n);
    hbl_soup *s = r->b.s;
    int64_t first = s->n_points;
    if (hbli_grow((void **)&r->nb, &r->cap_nb, r->n_nb + 1, sizeof *r->nb) != 0)
        return hbli_nomem(r->d, "node blocks");
    r->nb[r->n_nb++] = (msh_nodeblock){dim, etag, first, n};
    if (n == 0) return HBL_OK;
    if ((st = hbli_builder_reserve(&r->b, n, 0, 0, 0, r->d)) != HBL_OK) return st;
    /* the block lists all its tags first, then all coordinates: keep the tags in the
     * node_tag slots the points will use */
    if (hbli_grow((void **)&r->node_tag, &r->cap_node_tag, first + n, sizeof(int64_t)))
        return hbli_nomem(r->d, "node tags");
    int64_t *tags = r->node_tag + first;
    for (int64_t i = 0; i < n; i++) {
        if ((st = rd_size(r, &tags[i], "node tag")) != HBL_OK) return st;
        if ((st = set_node_line(r, first + i, r->sc.line)) != HBL_OK) return st;
    }
    for (int64_t i = 0; i < n; i++) {
        double x[3];
        int64_t tag = r->node_tag[first + i];
        if ((st = read_xyz(r, x, nparam, tag)) != HBL_OK) return st;
        if ((st = add_node(r, tag, x, etag, r->binary ? 0 : r->sc.line)) != HBL_OK) return st;
    }
    return HBL_OK;
}

static hbl_status read_nodes41(msh_reader *r)
{
    int64_t nblocks, nnodes, tmin, tmax;
    hbl_status st;
    if (r->binary && (st = binary_start(r)) != HBL_OK) return st;
    if ((st = rd_size(r, &nblocks, "number of node blocks")) != HBL_OK) return st;
    if ((st = rd_size(r, &nnodes, "number of nodes")) != HBL_OK) return st;
    if ((st = rd_size(r, &tmin, "minimum node tag")) != HBL_OK) return st;
    if ((st = rd_size(r, &tmax, "maximum node tag")) != HBL_OK) return st;
    if (!hbli_count_fits(nblocks, r->binary ? 20 : 8, remaining(r)))
        return bad_count(r, "number of node blocks", nblocks);
    if (!hbli_count_fits(nnodes, r->binary ? 32 : 8, remaining(r)))
        return bad_count(r, "number of nodes", nnodes);
    if ((st = hbli_builder_reserve(&r->b, nnodes, 0, 0, 0, r->d)) != HBL_OK) return st;
    for (int64_t i = 0; i < nblocks; i++)
        if ((st = read_nodes41_block(r)) != HBL_OK) return st;
    if (r->b.s->n_points != nnodes)
        return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-count", r->sc.line, 0,
                         "%s:%lld: $Nodes header announces %lld nodes, its blocks hold %lld",
                         r->sc.name, (long long)r->sc.line, (long long)nnodes,
                         (long long)r->b.s->n_points);
    return HBL_OK;
}

static hbl_status read_nodes22(msh_reader *r)
{
    int64_t n;
    hbl_status st;
    int was_binary = r->binary;
    r->binary = 0; /* the count is ASCII */
    st = rd_size(r, &n, "number of nodes");
    r->binary = was_binary;
    if (st != HBL_OK) return st;
    if (r->binary && (st = binary_start(r)) != HBL_OK) return st;
    if (!hbli_count_fits(n, r->binary ? 28 : 8, remaining(r)))
        return bad_count(r, "number of nodes", n);
    if ((st = hbli_builder_reserve(&r->b, n, 0, 0, 0, r->d)) != HBL_OK) return st;
    for (int64_t i = 0; i < n; i++) {
        int64_t tag;
        double x[3];
        if ((st = rd_int(r, &tag, "node tag")) != HBL_OK) return st;
        if ((st = set_node_line(r, r->b.s->n_points, r->sc.line)) != HBL_OK) return st;
        if ((st = read_xyz(r, x, 0, tag)) != HBL_OK) return st;
        if ((st = add_node(r, tag, x, 0, r->binary ? 0 : r->sc.line)) != HBL_OK) return st;
    }
    return HBL_OK;
}

/* (tag, index) pairs: a total order, so that the result never depends on qsort. */
static int cmp_pair(const void *a, const void *b)
{
    const int64_t *x = a, *y = b;
    if (x[0] != y[0]) return (x[0] > y[0]) - (x[0] < y[0]);
    return (x[1] > y[1]) - (x[1] < y[1]);
}

/* Node `second` (0-based, in file order) repeats the tag of node `first`. */
static hbl_status duplicate_node(const msh_reader *r, int64_t first, int64_t second)
{
    int64_t l1 = r->node_line ? r->node_line[first] : 0;
    int64_t l2 = r->node_line ? r->node_line[second] : 0;
    return hbli_fail(r->d, HBL_ERR_FORMAT, "duplicate-node", l2, r->node_tag[second],
                     "%s:%lld: node tag %lld appears twice (nodes %lld and %lld of $Nodes, "
                     "the first on line %lld)",
                     r->sc.name, (long long)l2, (long long)r->node_tag[second],
                     (long long)(first + 1), (long long)(second + 1), (long long)l1);
}

/* Map node tags to indices: a dense table when the tags are compact (the usual case,
 * Gmsh writes 1..N), sorted pairs and binary search otherwise. */
static hbl_status build_node_map(msh_reader *r)
{
    int64_t n = r->b.s->n_points;
    if (n == 0) return HBL_OK;
    int64_t tmin = INT64_MAX, tmax = 0;
    for (int64_t i = 0; i < n; i++) {
        if (r->node_tag[i] < tmin) tmin = r->node_tag[i];
        if (r->node_tag[i] > tmax) tmax = r->node_tag[i];
    }
    if (tmax - tmin < 2 * n + 1024) {
        r->dense_min = tmin;
        r->dense_n = tmax - tmin + 1;
        r->dense = hbli_malloc((size_t)r->dense_n, sizeof(int32_t));
        if (!r->dense) return hbli_nomem(r->d, "node map");
        memset(r->dense, 0xff, (size_t)r->dense_n * sizeof(int32_t));
        for (int64_t i = 0; i < n; i++) {
            int32_t *slot = &r->dense[r->node_tag[i] - tmin];
            if (*slot >= 0) return duplicate_node(r, *slot, i);
            *slot = (int32_t)i;
        }
        return HBL_OK;
    }
    r->pairs = hbli_malloc((size_t)n, 2 * sizeof(int64_t));
    if (!r->pairs) return hbli_nomem(r->d, "node map");
    for (int64_t i = 0; i < n; i++) {
        r->pairs[2 * i] = r->node_tag[i];
        r->pairs[2 * i + 1] = i;
    }
    qsort(r->pairs, (size_t)n, 2 * sizeof(int64_t), cmp_pair);
    for (int64_t i = 1; i < n; i++)
        if (r->pairs[2 * i] == r->pairs[2 * i - 2])
            return duplicate_node(r, r->pairs[2 * i - 1], r->pairs[2 * i + 1]);
    return HBL_OK;
}

static int32_t node_index(const msh_reader *r, int64_t tag)
{
    if (r->dense) {
        int64_t k = tag - r->dense_min;
        return k >= 0 && k < r->dense_n ? r->dense[k] : -1;
    }
    if (!r->pairs) return -1;
    int64_t lo = 0, hi = r->b.s->n_points - 1;
    while (lo <= hi) {
        int64_t mid = lo + (hi - lo) / 2, t = r->pairs[2 * mid];
        if (t == tag) return (int32_t)r->pairs[2 * mid + 1];
        if (t < tag) lo = mid + 1;
        else hi = mid - 1;
    }
    return -1;
}

static hbl_status read_nodes(msh_reader *r)
{
    if (r->have_nodes)
        return fail_at(r, "bad-header", 0, "%s:%lld: %s", "second $Nodes section");
    r->have_nodes = 1;
    hbl_status st = r->version == 41 ? read_nodes41(r) : read_nodes22(r);
    if (st != HBL_OK) return st;
    if ((st = build_node_map(r)) != HBL_OK) return st;
    free(r->node_line); /* tags and lines are only needed to build the map */
    r->node_line = NULL;
    r->cap_node_line = 0;
    free(r->node_tag);
    r->node_tag = NULL;
    r->cap_node_tag = 0;
    return expect_end(r, "Nodes");
}

/* ---- elements ---------------------------------------------------------------------- */

/* One element of a kept type: look its nodes up and store it. */
static hbl_status keep_element(msh_reader *r, int64_t type, int64_t etag, const int64_t *ntags,
                               int32_t tag, int64_t line)
{
    int32_t v[8];
    int k = type_nodes(type);
    for (int i = 0; i < k; i++) {
        v[i] = node_index(r, ntags[i]);
        if (v[i] < 0)
            return hbli_fail(r->d, HBL_ERR_FORMAT, "unknown-node", line, etag,
                             "%s:%lld: element %lld refers to node %lld, which $Nodes does "
                             "not define",
                             r->sc.name, (long long)line, (long long)etag, (long long)ntags[i]);
    }
    if (type == 5) return hbli_add_hex(&r->b, v, tag, r->d);
    return hbli_add_face(&r->b, v, k, tag, line, r->d);
}

static void count_skipped(msh_reader *r, int64_t type, int64_t n)
{
    r->skipped[type >= 0 && type < N_SKIP_SLOTS ? type : N_SKIP_SLOTS] += n;
    r->b.s->skipped_elements += n;
}

static hbl_status unknown_type(msh_reader *r, int64_t type)
{
    return hbli_fail(r->d, HBL_ERR_FORMAT, "unknown-element-type", r->sc.line, 0,
                     "%s:%lld: element type %lld is unknown to this reader", r->sc.name,
                     (long long)r->sc.line, (long long)type);
}

static hbl_status read_elements41(msh_reader *r)
{
    int64_t nblocks, nelem, tmin, tmax, total = 0;
    hbl_status st;
    if (r->binary && (st = binary_start(r)) != HBL_OK) return st;
    if ((st = rd_size(r, &nblocks, "number of element blocks")) != HBL_OK) return st;
    if ((st = rd_size(r, &nelem, "number of elements")) != HBL_OK) return st;
    if ((st = rd_size(r, &tmin, "minimum element tag")) != HBL_OK) return st;
    if ((st = rd_size(r, &tmax, "maximum element tag")) != HBL_OK) return st;
    if (!hbli_count_fits(nblocks, r->binary ? 20 : 8, remaining(r)))
        return bad_count(r, "number of element blocks", nblocks);
    if (!hbli_count_fits(nelem, r->binary ? 16 : 4, remaining(r)))
        return bad_count(r, "number of elements", nelem);
    for (int64_t b = 0; b < nblocks; b++) {
        int32_t edim, etag, type;
        int64_t n;
        if ((st = rd_int32(r, &edim, "element block dimension")) != HBL_OK) return st;
        if ((st = rd_int32(r, &etag, "element block entity tag")) != HBL_OK) return st;
        if ((st = rd_int32(r, &type, "element type")) != HBL_OK) return st;
        if ((st = rd_size(r, &n, "number of elements in block")) != HBL_OK) return st;
        int k = type_nodes(type);
        if (k == 0) return unknown_type(r, type);
        if (!hbli_count_fits(n, (int64_t)(k + 1) * (r->binary ? 8 : 2), remaining(r)))
            return bad_count(r, "number of elements in block", n);
        int keep = type == 2 || type == 3 || type == 5;
        if (keep && (st = hbli_builder_reserve(&r->b, 0, type == 5 ? 0 : n,
                                               type == 5 ? 0 : n * k, type == 5 ? n : 0,
                                               r->d)) != HBL_OK)
            return st;
        if (!keep) count_skipped(r, type, n);
        for (int64_t i = 0; i < n; i++) {
            int64_t line = r->binary ? 0 : r->sc.line, tag, ntags[8];
            if ((st = rd_size(r, &tag, "element tag")) != HBL_OK) return st;
            if (!r->binary) line = r->sc.line;
            if (!keep) {
                if (r->binary) {
                    r->sc.p += 8 * (size_t)k; /* size checked by hbli_count_fits above */
                    continue;
                }
                for (int j = 0; j < k; j++)
                    if ((st = rd_size(r, &ntags[0], "element node tag")) != HBL_OK) return st;
                continue;
            }
            for (int j = 0; j < k; j++)
                if ((st = rd_size(r, &ntags[j], "element node tag")) != HBL_OK) {
                    if (r->d) r->d->element = tag;
                    return st;
                }
            if ((st = keep_element(r, type, tag, ntags, etag, line)) != HBL_OK) return st;
        }
        total += n;
    }
    if (total != nelem)
        return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-count", r->sc.line, 0,
                         "%s:%lld: $Elements header announces %lld elements, its blocks hold "
                         "%lld",
                         r->sc.name, (long long)r->sc.line, (long long)nelem, (long long)total);
    return HBL_OK;
}

static const char *phys_name(const msh_reader *r, int32_t dim, int32_t tag, size_t *len)
{
    for (int64_t i = 0; i < r->n_pn; i++)
        if (r->pn[i].dim == dim && r->pn[i].tag == tag) {
            *len = r->pn[i].len;
            return r->pn[i].name;
        }
    return NULL;
}

/* 2.x: physical tag first, elementary second; name the elementary entity after its
 * physical group so that writers can carry the name over. */
static hbl_status element22(msh_reader *r, int64_t type, int64_t tag, const int64_t *tags,
                            int64_t ntag, const int64_t *nodes, int64_t line)
{
    int64_t phys = ntag >= 1 ? tags[0] : 0, elem = ntag >= 2 ? tags[1] : 0;
    if (elem < INT32_MIN || elem > INT32_MAX || phys < INT32_MIN || phys > INT32_MAX)
        return hbli_fail(r->d, HBL_ERR_FORMAT, "bad-number", line, tag,
                         "%s:%lld: element %lld has a tag that does not fit in 32 bits",
                         r->sc.name, (long long)line, (long long)tag);
    hbl_status st = keep_element(r, type, tag, nodes, (int32_t)elem, line);
    if (st != HBL_OK || ntag < 2) return st;
    size_t len = 0;
    int dim = type == 5 ? 3 : 2;
    /* elements come in runs of one entity: look the name up once per run */
    if (r->last_group_valid && r->last_group[0] == dim && r->last_group[1] == phys &&
        r->last_group[2] == elem)
        return HBL_OK;
    r->last_group_valid = 1;
    r->last_group[0] = dim;
    r->last_group[1] = phys;
    r->last_group[2] = elem;
    const char *nm = phys_name(r, dim, (int32_t)phys, &len);
    return nm ? hbli_add_group(&r->b, dim, (int32_t)elem, nm, len, r->d) : HBL_OK;
}

static hbl_status read_elements22(msh_reader *r)
{
    int64_t n, done = 0;
    hbl_status st;
    int was_binary = r->binary;
    r->binary = 0;
    st = rd_size(r, &n, "number of elements");
    r->binary = was_binary;
    if (st != HBL_OK) return st;
    if (r->binary && (st = binary_start(r)) != HBL_OK) return st;
    if (!hbli_count_fits(n, r->binary ? 16 : 8, remaining(r)))
        return bad_count(r, "number of elements", n);
    int64_t tags[64], nodes[128];
    while (done < n) {
        int64_t type = 0, ntag = 0, follow = 1, line = 0;
        int k = 0;
        if (r->binary) { /* block header: type, count, number of tags */
            if ((st = rd_int(r, &type, "element type")) != HBL_OK) return st;
            if ((st = rd_int(r, &follow, "elements in block")) != HBL_OK) return st;
            if ((st = rd_int(r, &ntag, "number of element tags")) != HBL_OK) return st;
            if ((k = type_nodes(type)) == 0) return unknown_type(r, type);
            if (ntag < 0 || ntag > 64) return bad_count(r, "number of element tags", ntag);
            if (follow <= 0 || follow > n - done ||
                !hbli_count_fits(follow, 4 * (1 + ntag + k), remaining(r)))
                return bad_count(r, "elements in block", follow);
        }
        for (int64_t i = 0; i < follow; i++) {
            int64_t tag;
            if ((st = rd_int(r, &tag, "element tag")) != HBL_OK) return st;
            if (!r->binary) {
                line = r->sc.line;
                if ((st = rd_int(r, &type, "element type")) != HBL_OK) return st;
                if ((st = rd_int(r, &ntag, "number of element tags")) != HBL_OK) return st;
                if ((k = type_nodes(type)) == 0) return unknown_type(r, type);
                if (ntag < 0 || ntag > 64) return bad_count(r, "number of element tags", ntag);
            }
            for (int64_t j = 0; j < ntag; j++)
                if ((st = rd_int(r, &tags[j], "element tag value")) != HBL_OK) return st;
            for (int j = 0; j < k; j++)
                if ((st = rd_int(r, &nodes[j], "element node tag")) != HBL_OK) {
                    if (r->d) r->d->element = tag;
                    return st;
                }
            if (type == 2 || type == 3 || type == 5) {
                if ((st = element22(r, type, tag, tags, ntag, nodes, line)) != HBL_OK) return st;
            } else {
                count_skipped(r, type, 1);
            }
        }
        done += follow;
    }
    return HBL_OK;
}

static hbl_status read_elements(msh_reader *r)
{
    if (!r->have_nodes)
        return fail_at(r, "bad-header", 0, "%s:%lld: %s", "$Elements before $Nodes");
    if (r->have_elements)
        return fail_at(r, "bad-header", 0, "%s:%lld: %s", "second $Elements section");
    r->have_elements = 1;
    hbl_status st = r->version == 41 ? read_elements41(r) : read_elements22(r);
    if (st != HBL_OK) return st;
    return expect_end(r, "Elements");
}

/* ---- after the sections: groups, fixed points, skipped-element warning -------------- */

static int entity_has_phys_named(const msh_reader *r, const msh_entity *e, const char *nm,
                                 const char **name, size_t *len)
{
    for (int64_t k = 0; k < e->n_phys; k++) {
        size_t l = 0;
        const char *p = phys_name(r, e->dim, r->phys[e->phys_first + k], &l);
        if (!p) continue;
        if (!nm) {
            *name = p;
            *len = l;
            return 1;
        }
        if (l == strlen(nm) && !memcmp(p, nm, l)) return 1;
    }
    return 0;
}

static msh_entity *find_entity(msh_reader *r, int32_t dim, int32_t tag)
{
    for (int64_t i = 0; i < r->n_ent; i++)
        if (r->ent[i].dim == dim && r->ent[i].tag == tag) return &r->ent[i];
    return NULL;
}

/* Fixed entities: those of a physical group named "fixed" and, since Gmsh puts each node
 * on the lowest-dimensional entity that holds it, everything on their boundary (the
 * curves and points of a fixed surface), from volumes down to points. */
static void mark_fixed_closure(msh_reader *r)
{
    int any = 0; /* the usual file has no such group: skip the quadratic walk */
    for (int64_t i = 0; i < r->n_pn && !any; i++)
        any = r->pn[i].len == 5 && !memcmp(r->pn[i].name, "fixed", 5);
    if (!any) return;
    for (int64_t i = 0; i < r->n_ent; i++)
        r->ent[i].fixed = entity_has_phys_named(r, &r->ent[i], "fixed", NULL, NULL);
    for (int32_t dim = 3; dim >= 1; dim--)
        for (int64_t i = 0; i < r->n_ent; i++) {
            const msh_entity *e = &r->ent[i];
            if (e->dim != dim || !e->fixed) continue;
            for (int64_t k = 0; k < e->n_bnd; k++) {
                msh_entity *b = find_entity(r, dim - 1, r->bnd[e->bnd_first + k]);
                if (b) b->fixed = 1;
            }
        }
}

static hbl_status finish_entities(msh_reader *r)
{
    hbl_soup *s = r->b.s;
    hbl_status st;
    for (int64_t i = 0; i < r->n_ent; i++) {
        const msh_entity *e = &r->ent[i];
        const char *nm = NULL;
        size_t len = 0;
        if (e->dim >= 2 && entity_has_phys_named(r, e, NULL, &nm, &len) &&
            (st = hbli_add_group(&r->b, e->dim, e->tag, nm, len, r->d)) != HBL_OK)
            return st;
    }
    mark_fixed_closure(r);
    for (int64_t b = 0; b < r->n_nb; b++) {
        const msh_nodeblock *nb = &r->nb[b];
        const msh_entity *e = find_entity(r, nb->dim, nb->tag);
        if (!e || !e->fixed) continue;
        if (!s->point_fixed) {
            s->point_fixed = hbli_calloc((size_t)s->n_points, 1);
            if (!s->point_fixed) return hbli_nomem(r->d, "fixed points");
        }
        memset(s->point_fixed + nb->first, 1, (size_t)nb->count);
    }
    return HBL_OK;
}

static void warn_skipped(msh_reader *r)
{
    if (!r->b.s->skipped_elements) return;
    char buf[512];
    size_t n = 0;
    for (int t = 0; t <= N_SKIP_SLOTS && n < sizeof buf - 64; t++) {
        if (!r->skipped[t]) continue;
        int w = snprintf(buf + n, sizeof buf - n, "%s%lld of type %s%d", n ? ", " : "",
                         (long long)r->skipped[t], t == N_SKIP_SLOTS ? ">=" : "", t);
        if (w > 0) n += (size_t)w;
    }
    hbli_warn(r->d, "%s: skipped %lld elements that are not triangles, quads or hexahedra "
                    "(%s)",
              r->sc.name, (long long)r->b.s->skipped_elements, buf);
}

static hbl_status read_sections(msh_reader *r)
{
    hbl_status st = HBL_OK;
    while (st == HBL_OK && hbli_scan_skip(&r->sc)) {
        const char *w = NULL;
        size_t n = hbli_scan_word(&r->sc, &w);
        if (n < 2 || w[0] != '$') {
            r->sc.p = w;
            return hbli_scan_fail(&r->sc, HBLI_TOK_BAD, "bad-header", 0,
                                  "line (expected a section such as $MeshFormat)");
        }
        if (hbli_word_is(w, n, "$MeshFormat")) {
            if (r->have_format)
                return fail_at(r, "bad-header", 0, "%s:%lld: %s", "second $MeshFormat");
            st = read_format(r);
        } else if (!r->have_format) {
            return fail_at(r, "bad-header", 0, "%s:%lld: %s",
                           "not an MSH file: it does not start with $MeshFormat");
        } else if (hbli_word_is(w, n, "$PhysicalNames")) {
            st = read_physical_names(r);
        } else if (hbli_word_is(w, n, "$Entities")) {
            st = read_entities(r);
        } else if (hbli_word_is(w, n, "$Nodes")) {
            st = read_nodes(r);
        } else if (hbli_word_is(w, n, "$Elements")) {
            st = read_elements(r);
        } else {
            st = skip_section(r, w + 1, n - 1);
        }
    }
    if (st != HBL_OK) return st;
    if (!r->have_format)
        return fail_at(r, "bad-header", 0, "%s:%lld: %s", "empty file: no $MeshFormat");
    if (!r->have_nodes || !r->have_elements)
        return fail_at(r, "truncated", 0, "%s:%lld: %s",
                       !r->have_nodes ? "no $Nodes section" : "no $Elements section");
    return HBL_OK;
}

hbl_status hbli_read_msh(const char *data, size_t size, const char *name, hbl_soup *out,
                         hbl_diag *d)
{
    msh_reader r;
    memset(&r, 0, sizeof r);
    hbli_scan_init(&r.sc, data, size, name, d);
    r.data = data;
    r.d = d;
    hbli_builder_init(&r.b, out);
    r.b.with_point_tag = 1;
    hbl_status st = read_sections(&r);
    if (st == HBL_OK && r.version != 41) { /* 2.x nodes carry no entity */
        free(out->point_tag);
        out->point_tag = NULL;
        r.b.with_point_tag = 0;
    }
    if (st == HBL_OK) st = finish_entities(&r);
    if (st == HBL_OK) st = hbli_builder_finish(&r.b, d);
    if (st == HBL_OK && r.binary)
        for (int64_t f = 0; f < out->n_faces; f++) out->face_line[f] = 0;
    if (st == HBL_OK) warn_skipped(&r);
    reader_free(&r);
    return st;
}

/* ======================================================================================
 * Writers
 * ====================================================================================== */

/* Entity tags must be positive in MSH: a tag t <= 0 (OFF input, faces before the first
 * OBJ group) is written as max_positive_tag + 1 - t. */
typedef struct msh_tagmap {
    int32_t face_shift, hex_shift; /* max positive tag + 1 */
    /* soups with hex_layer (N graded layers): the volume entity of hex h is
     * (layer - 1) * layer_mul + its class tag, with two physical groups, its class tag and
     * layer_mul + layer ("layer_<layer>"); 0 without hex_layer */
    int32_t layer_mul;
} msh_tagmap;

static int32_t max_tag(const int32_t *t, int64_t n)
{
    int32_t m = 0;
    for (int64_t i = 0; i < n; i++)
        if (t && t[i] > m) m = t[i];
    return m;
}

static int32_t out_tag(int32_t t, int32_t shift) { return t > 0 ? t : shift - t; }

static int32_t face_tag_out(const hbl_soup *s, const msh_tagmap *m, int64_t f)
{
    return out_tag(s->face_tag ? s->face_tag[f] : 0, m->face_shift);
}

static int32_t hex_class_out(const hbl_soup *s, const msh_tagmap *m, int64_t h)
{
    return out_tag(s->hex_tag ? s->hex_tag[h] : 0, m->hex_shift);
}

static int32_t hex_tag_out(const hbl_soup *s, const msh_tagmap *m, int64_t h)
{
    int32_t c = hex_class_out(s, m, h);
    return m->layer_mul ? (s->hex_layer[h] - 1) * m->layer_mul + c : c;
}

/* Physical groups of a volume entity (one, or class and layer with hex_layer). */
static int entity_physicals(const msh_tagmap *m, int32_t ent, int32_t phys[2])
{
    if (!m->layer_mul) {
        phys[0] = ent;
        return 1;
    }
    phys[0] = (ent - 1) % m->layer_mul + 1;
    phys[1] = m->layer_mul + (ent - 1) / m->layer_mul + 1;
    return 2;
}

static hbl_status check_shift(const hbl_soup *s, msh_tagmap *m, hbl_diag *d)
{
    int32_t a = max_tag(s->face_tag, s->n_faces), b = max_tag(s->hex_tag, s->n_hexes);
    int32_t mn = 0;
    for (int64_t i = 0; s->face_tag && i < s->n_faces; i++) mn = s->face_tag[i] < mn ? s->face_tag[i] : mn;
    for (int64_t i = 0; s->hex_tag && i < s->n_hexes; i++) mn = s->hex_tag[i] < mn ? s->hex_tag[i] : mn;
    if ((a == INT32_MAX || b == INT32_MAX) && mn <= 0)
        return hbli_fail(d, HBL_ERR_USAGE, "bad-tag", 0, 0,
                         "cannot map non-positive tags next to tag %d", INT32_MAX);
    if ((int64_t)(a > b ? a : b) + 1 - mn > INT32_MAX)
        return hbli_fail(d, HBL_ERR_USAGE, "bad-tag", 0, 0, "tags span more than 32 bits");
    m->face_shift = a + 1;
    m->hex_shift = b + 1;
    m->layer_mul = 0;
    if (s->hex_layer && s->n_hexes > 0) {
        int32_t mx = 1, lmax = 1;
        for (int64_t h = 0; h < s->n_hexes; h++) {
            int32_t c = hex_class_out(s, m, h);
            if (s->hex_layer[h] < 1)
                return hbli_fail(d, HBL_ERR_USAGE, "bad-tag", 0, h + 1,
                                 "hex %lld has layer %d (layers start at 1)", (long long)h + 1,
                                 s->hex_layer[h]);
            mx = c > mx ? c : mx;
            lmax = s->hex_layer[h] > lmax ? s->hex_layer[h] : lmax;
        }
        if ((int64_t)mx * lmax + lmax > INT32_MAX)
            return hbli_fail(d, HBL_ERR_USAGE, "bad-tag", 0, 0, "class and layer tags span more than 32 bits");
        m->layer_mul = mx;
    }
    return HBL_OK;
}

/* Distinct output tags in order of first appearance (small: one per CAD surface). */
typedef struct tag_list {
    int32_t *tag;
    int64_t n, cap;
} tag_list;

static int list_add(tag_list *l, int32_t t)
{
    for (int64_t i = l->n - 1; i >= 0; i--)
        if (l->tag[i] == t) return 0;
    if (hbli_grow((void **)&l->tag, &l->cap, l->n + 1, sizeof(int32_t)) != 0) return -1;
    l->tag[l->n++] = t;
    return 0;
}

/* The soup's name for an output tag: a group of the soup tag the output tag came from. */
static const char *out_group_name(const hbl_soup *s, int dim, int32_t out, int32_t shift)
{
    int32_t orig = out >= shift ? shift - out : out;
    return hbli_group_name(s, dim, orig);
}

static int write_name(FILE *f, const char *nm)
{
    /* Gmsh names are quoted strings: drop quotes and newlines rather than break the file */
    fputc('"', f);
    for (const char *p = nm; *p; p++)
        if (*p != '"' && *p != '\n' && *p != '\r') fputc(*p, f);
    return fputs("\"\n", f);
}

/* Volume physical groups with names: the class tags, then (hex_layer) the layers. */
static int64_t volume_names(const hbl_soup *s, const tag_list *ht, const msh_tagmap *m,
                            FILE *f)
{
    int64_t n = 0;
    if (!m->layer_mul) {
        for (int64_t i = 0; i < ht->n; i++) {
            const char *nm = out_group_name(s, 3, ht->tag[i], m->hex_shift);
            if (!nm) continue;
            n++;
            if (f) fprintf(f, "3 %d ", ht->tag[i]), write_name(f, nm);
        }
        return n;
    }
    /* classes in order of first appearance, then layers 1, 2, ... */
    for (int64_t i = 0; i < ht->n; i++) {
        int32_t c = (ht->tag[i] - 1) % m->layer_mul + 1, seen = 0;
        for (int64_t j = 0; j < i && !seen; j++) seen = (ht->tag[j] - 1) % m->layer_mul + 1 == c;
        const char *nm = seen ? NULL : out_group_name(s, 3, c, m->hex_shift);
        if (!nm) continue;
        n++;
        if (f) fprintf(f, "3 %d ", c), write_name(f, nm);
    }
    int32_t lmax = 0;
    for (int64_t i = 0; i < ht->n; i++) {
        int32_t l = (ht->tag[i] - 1) / m->layer_mul + 1;
        lmax = l > lmax ? l : lmax;
    }
    for (int32_t l = 1; l <= lmax; l++) {
        n++;
        if (f) fprintf(f, "3 %d \"layer_%d\"\n", m->layer_mul + l, l);
    }
    return n;
}

static void write_physical_names(FILE *f, const hbl_soup *s, const tag_list *ft,
                                 const tag_list *ht, const msh_tagmap *m)
{
    int64_t n = 0;
    for (int64_t i = 0; i < ft->n; i++) n += out_group_name(s, 2, ft->tag[i], m->face_shift) != NULL;
    n += volume_names(s, ht, m, NULL);
    if (!n) return;
    fprintf(f, "$PhysicalNames\n%lld\n", (long long)n);
    for (int64_t i = 0; i < ft->n; i++) {
        const char *nm = out_group_name(s, 2, ft->tag[i], m->face_shift);
        if (nm) fprintf(f, "2 %d ", ft->tag[i]), write_name(f, nm);
    }
    volume_names(s, ht, m, f);
    fputs("$EndPhysicalNames\n", f);
}

static hbl_status collect_tags(const hbl_soup *s, const msh_tagmap *m, tag_list *ft,
                               tag_list *ht, hbl_diag *d)
{
    for (int64_t i = 0; i < s->n_faces; i++)
        if (list_add(ft, face_tag_out(s, m, i)) != 0) return hbli_nomem(d, "tags");
    for (int64_t i = 0; i < s->n_hexes; i++)
        if (list_add(ht, hex_tag_out(s, m, i)) != 0) return hbli_nomem(d, "tags");
    if (ft->n == 0 && ht->n == 0 && list_add(ft, 1) != 0) return hbli_nomem(d, "tags");
    return HBL_OK;
}

/* ---- MSH 4.1 ----------------------------------------------------------------------- */

typedef struct msh_out {
    FILE *f;
    int binary;
    const hbl_parallel *par; /* ASCII coordinates in pieces on these threads, or NULL */
} msh_out;

/* The ASCII node coordinates ("%.17g %.17g %.17g\n" per node) formatted in pieces of
 * COORD_PIECE nodes on the threads, COORD_BATCH pieces at a time, and written in order: the
 * bytes of the one-thread loop. %.17g was most of the 4 s that writing big_mambo_M8_200k's
 * layer took. */
enum { COORD_PIECE = 4096, COORD_BATCH = 16, COORD_BYTES = 3 * 26 };

typedef struct coord_job {
    const double *xyz;
    uint64_t n, first; /* nodes, first piece of the batch */
    char *buf[COORD_BATCH];
    size_t len[COORD_BATCH];
} coord_job;

static void coord_piece(void *user, int64_t k)
{
    coord_job *J = user;
    uint64_t a = (J->first + (uint64_t)k) * COORD_PIECE, b = a + COORD_PIECE;
    if (b > J->n) b = J->n;
    char *p = J->buf[k];
    size_t len = 0;
    for (uint64_t i = a; i < b; i++) {
        int w = snprintf(p + len, COORD_BYTES + 1, "%.17g %.17g %.17g\n", J->xyz[3 * i],
                         J->xyz[3 * i + 1], J->xyz[3 * i + 2]);
        len += w > 0 ? (size_t)w : 0;
    }
    J->len[k] = len;
}

/* 0, or -1 out of memory before anything was written (the caller's loop then runs). */
static int write_coords_pieces(FILE *f, const hbl_soup *s, const hbl_parallel *par)
{
    coord_job J;
    memset(&J, 0, sizeof J);
    J.xyz = s->xyz;
    J.n = (uint64_t)s->n_points;
    uint64_t np = (J.n + COORD_PIECE - 1) / COORD_PIECE;
    int ok = 1;
    for (int k = 0; k < COORD_BATCH && ok; k++)
        ok = (J.buf[k] = hbli_malloc((size_t)COORD_PIECE * COORD_BYTES + 1, 1)) != NULL;
    if (ok)
        for (J.first = 0; J.first < np; J.first += COORD_BATCH) {
            uint64_t m = np - J.first < COORD_BATCH ? np - J.first : COORD_BATCH;
            hbli_parallel_for(par, (int64_t)m, coord_piece, &J);
            for (uint64_t k = 0; k < m; k++) fwrite(J.buf[k], 1, J.len[k], f);
        }
    for (int k = 0; k < COORD_BATCH; k++) free(J.buf[k]);
    return ok ? 0 : -1;
}

static void put_size(msh_out *o, uint64_t v, char sep)
{
    if (o->binary) fwrite(&v, 8, 1, o->f);
    else fprintf(o->f, "%llu%c", (unsigned long long)v, sep);
}

static void put_int(msh_out *o, int32_t v, char sep)
{
    if (o->binary) fwrite(&v, 4, 1, o->f);
    else fprintf(o->f, "%d%c", v, sep);
}

static void put_real(msh_out *o, double v, char sep)
{
    if (o->binary) fwrite(&v, 8, 1, o->f);
    else fprintf(o->f, "%.17g%c", v, sep);
}

static void bbox_of(const hbl_soup *s, int dim, int32_t tag, const msh_tagmap *m,
                    double bb[6])
{
    for (int k = 0; k < 3; k++) bb[k] = HUGE_VAL, bb[k + 3] = -HUGE_VAL;
    int64_t n = dim == 2 ? s->n_faces : s->n_hexes;
    for (int64_t e = 0; e < n; e++) {
        if ((dim == 2 ? face_tag_out(s, m, e) : hex_tag_out(s, m, e)) != tag) continue;
        int64_t a = dim == 2 ? s->face_off[e] : 8 * e, b = dim == 2 ? s->face_off[e + 1] : 8 * e + 8;
        for (int64_t k = a; k < b; k++) {
            const double *p = s->xyz + 3 * (dim == 2 ? s->face_vtx[k] : s->hex_vtx[k]);
            for (int c = 0; c < 3; c++) {
                if (p[c] < bb[c]) bb[c] = p[c];
                if (p[c] > bb[c + 3]) bb[c + 3] = p[c];
            }
        }
    }
    if (bb[0] > bb[3])
        for (int k = 0; k < 6; k++) bb[k] = 0;
}

static void write_entities41(msh_out *o, const hbl_soup *s, const tag_list *ft,
                             const tag_list *ht, const msh_tagmap *m)
{
    FILE *f = o->f;
    fputs("$Entities\n", f);
    put_size(o, 0, ' ');
    put_size(o, 0, ' ');
    put_size(o, (uint64_t)ft->n, ' ');
    put_size(o, (uint64_t)ht->n, '\n');
    for (int dim = 2; dim <= 3; dim++) {
        const tag_list *l = dim == 2 ? ft : ht;
        for (int64_t i = 0; i < l->n; i++) {
            double bb[6];
            bbox_of(s, dim, l->tag[i], m, bb);
            put_int(o, l->tag[i], ' ');
            for (int k = 0; k < 6; k++) put_real(o, bb[k], ' ');
            if (dim == 2) { /* every surface entity is its own physical group */
                put_size(o, 1, ' ');
                put_int(o, l->tag[i], ' ');
            } else {
                int32_t phys[2];
                int np = entity_physicals(m, l->tag[i], phys);
                put_size(o, (uint64_t)np, ' ');
                for (int k = 0; k < np; k++) put_int(o, phys[k], ' ');
            }
            if (dim == 2) {
                put_size(o, 0, '\n');
            } else { /* a volume is bounded by every surface: Gmsh wants the list */
                put_size(o, (uint64_t)ft->n, ft->n ? ' ' : '\n');
                for (int64_t k = 0; k < ft->n; k++) put_int(o, ft->tag[k], k + 1 < ft->n ? ' ' : '\n');
            }
        }
    }
    if (o->binary) fputc('\n', f);
    fputs("$EndEntities\n", f);
}

static void write_nodes41(msh_out *o, const hbl_soup *s, const tag_list *ft, const tag_list *ht)
{
    FILE *f = o->f;
    /* one block, on the volume if there is one (its nodes are interior too), else on the
     * first surface */
    int dim = ht->n ? 3 : 2;
    int32_t etag = ht->n ? ht->tag[0] : ft->tag[0];
    uint64_t n = (uint64_t)s->n_points;
    fputs("$Nodes\n", f);
    put_size(o, 1, ' ');
    put_size(o, n, ' ');
    put_size(o, n ? 1 : 0, ' ');
    put_size(o, n, '\n');
    put_int(o, dim, ' ');
    put_int(o, etag, ' ');
    put_int(o, 0, ' ');
    put_size(o, n, '\n');
    for (uint64_t i = 0; i < n; i++) put_size(o, i + 1, '\n');
    if (o->binary || !hbli_parallel_active(o->par) || write_coords_pieces(f, s, o->par) != 0)
        for (uint64_t i = 0; i < n; i++) {
            put_real(o, s->xyz[3 * i], ' ');
            put_real(o, s->xyz[3 * i + 1], ' ');
            put_real(o, s->xyz[3 * i + 2], '\n');
        }
    if (o->binary) fputc('\n', f);
    fputs("$EndNodes\n", f);
}

/* Element blocks are maximal runs of faces with the same tag and type, so the faces keep
 * their order (one block per entity when the soup is grouped, as Gmsh writes it). */
static int64_t face_run_end(const hbl_soup *s, const msh_tagmap *m, int64_t f)
{
    int32_t t = face_tag_out(s, m, f);
    int64_t k = s->face_off[f + 1] - s->face_off[f], g = f + 1;
    while (g < s->n_faces && face_tag_out(s, m, g) == t &&
           s->face_off[g + 1] - s->face_off[g] == k)
        g++;
    return g;
}

static int64_t hex_run_end(const hbl_soup *s, const msh_tagmap *m, int64_t h)
{
    int32_t t = hex_tag_out(s, m, h);
    int64_t g = h + 1;
    while (g < s->n_hexes && hex_tag_out(s, m, g) == t) g++;
    return g;
}

static void write_elements41(msh_out *o, const hbl_soup *s, const msh_tagmap *m)
{
    int64_t nblocks = 0, ne = s->n_faces + s->n_hexes;
    for (int64_t f = 0; f < s->n_faces; f = face_run_end(s, m, f)) nblocks++;
    for (int64_t h = 0; h < s->n_hexes; h = hex_run_end(s, m, h)) nblocks++;
    fputs("$Elements\n", o->f);
    put_size(o, (uint64_t)nblocks, ' ');
    put_size(o, (uint64_t)ne, ' ');
    put_size(o, ne ? 1 : 0, ' ');
    put_size(o, (uint64_t)ne, '\n');
    uint64_t tag = 1;
    for (int64_t f = 0; f < s->n_faces;) {
        int64_t g = face_run_end(s, m, f), k = s->face_off[f + 1] - s->face_off[f];
        put_int(o, 2, ' ');
        put_int(o, face_tag_out(s, m, f), ' ');
        put_int(o, k == 3 ? 2 : 3, ' ');
        put_size(o, (uint64_t)(g - f), '\n');
        for (; f < g; f++) {
            put_size(o, tag++, ' ');
            for (int64_t j = s->face_off[f]; j < s->face_off[f + 1]; j++)
                put_size(o, (uint64_t)s->face_vtx[j] + 1, j + 1 < s->face_off[f + 1] ? ' ' : '\n');
        }
    }
    for (int64_t h = 0; h < s->n_hexes;) {
        int64_t g = hex_run_end(s, m, h);
        put_int(o, 3, ' ');
        put_int(o, hex_tag_out(s, m, h), ' ');
        put_int(o, 5, ' ');
        put_size(o, (uint64_t)(g - h), '\n');
        for (; h < g; h++) {
            put_size(o, tag++, ' ');
            for (int j = 0; j < 8; j++) put_size(o, (uint64_t)s->hex_vtx[8 * h + j] + 1, j < 7 ? ' ' : '\n');
        }
    }
    if (o->binary) fputc('\n', o->f);
    fputs("$EndElements\n", o->f);
}

static hbl_status prepare(const hbl_soup *s, msh_tagmap *m, tag_list *ft, tag_list *ht,
                          hbl_diag *d)
{
    hbl_status st = hbli_check_soup(s, d);
    if (st == HBL_OK) st = hbli_check_tri_quad(s, "MSH", d);
    if (st == HBL_OK) st = check_shift(s, m, d);
    if (st == HBL_OK) st = collect_tags(s, m, ft, ht, d);
    return st;
}

hbl_status hbli_write_msh41(FILE *f, const hbl_soup *s, const hbl_write_options *opt,
                            hbl_diag *d)
{
    msh_tagmap m;
    tag_list ft = {0}, ht = {0};
    hbl_status st = prepare(s, &m, &ft, &ht, d);
    if (st == HBL_OK) {
        msh_out o = {f, opt && opt->binary, opt ? &opt->parallel : NULL};
        fprintf(f, "$MeshFormat\n4.1 %d 8\n", o.binary);
        if (o.binary) {
            int32_t one = 1;
            fwrite(&one, 4, 1, f);
            fputc('\n', f);
        }
        fputs("$EndMeshFormat\n", f);
        write_physical_names(f, s, &ft, &ht, &m);
        write_entities41(&o, s, &ft, &ht, &m);
        write_nodes41(&o, s, &ft, &ht);
        write_elements41(&o, s, &m);
    }
    free(ft.tag);
    free(ht.tag);
    return st;
}

/* ---- MSH 2.2 ASCII ---------------------------------------------------------------- */

hbl_status hbli_write_msh22(FILE *f, const hbl_soup *s, const hbl_write_options *opt,
                            hbl_diag *d)
{
    (void)opt;
    msh_tagmap m;
    tag_list ft = {0}, ht = {0};
    hbl_status st = prepare(s, &m, &ft, &ht, d);
    if (st == HBL_OK) {
        fputs("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n", f);
        write_physical_names(f, s, &ft, &ht, &m);
        fprintf(f, "$Nodes\n%lld\n", (long long)s->n_points);
        for (int64_t i = 0; i < s->n_points; i++)
            fprintf(f, "%lld %.17g %.17g %.17g\n", (long long)(i + 1), s->xyz[3 * i],
                    s->xyz[3 * i + 1], s->xyz[3 * i + 2]);
        fprintf(f, "$EndNodes\n$Elements\n%lld\n", (long long)(s->n_faces + s->n_hexes));
        int64_t tag = 1;
        /* physical = elementary tag: Gmsh 2.2 keeps only elements in physical groups */
        for (int64_t i = 0; i < s->n_faces; i++) {
            int64_t k = s->face_off[i + 1] - s->face_off[i];
            int32_t t = face_tag_out(s, &m, i);
            fprintf(f, "%lld %d 2 %d %d", (long long)tag++, k == 3 ? 2 : 3, t, t);
            for (int64_t j = s->face_off[i]; j < s->face_off[i + 1]; j++)
                fprintf(f, " %d", s->face_vtx[j] + 1);
            fputc('\n', f);
        }
        for (int64_t h = 0; h < s->n_hexes; h++) {
            /* one physical group per element in 2.2: the layer's when there are layers */
            int32_t t = hex_tag_out(s, &m, h), phys[2];
            int np = entity_physicals(&m, t, phys);
            fprintf(f, "%lld 5 2 %d %d", (long long)tag++, phys[np - 1], t);
            for (int j = 0; j < 8; j++) fprintf(f, " %d", s->hex_vtx[8 * h + j] + 1);
            fputc('\n', f);
        }
        fputs("$EndElements\n", f);
    }
    free(ft.tag);
    free(ht.tag);
    return st;
}
