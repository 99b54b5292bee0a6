/*
 * quality.c -- element quality: corner Jacobian determinants, scaled Jacobian and SICN of
 * linear hexahedra and quadrangles (paper section 5.1 reports SICN; CONVENTIONS.md B.8 has
 * the definitions and the Gmsh values these functions reproduce).
 *
 * Everything is sampled at the element corners, which is what Gmsh's mesh statistics do
 * for linear elements (and what the untangler of untangle.c makes positive): a corner
 * matrix is the three edges leaving the corner in the right-handed order of B.8.
 *
 * A hex is inverted when some corner determinant is <= 0. The sign of every corner
 * determinant is exact (hbli_orient3d on the corner and its three neighbours, predicates.c):
 * a corner whose four points are exactly coplanar has det 0, even where the rounded
 * double evaluation gives +1e-20; where rounding gave the wrong sign the value is replaced
 * by +-DBL_MIN (and 0 by 0), so det, min_det, the scaled Jacobian and SICN all agree with
 * the exact sign, and every count (n_inverted, --strict, the driver's thinning) with them.
 */
#include "hbl_internal.h"

#include <float.h>
#include <math.h>

/* Corner c of a hex: (c; n1, n2, n3) with e_k = P[n_k] - P[c] right-handed (B.8). */
const int8_t hbli_hex_corner[8][4] = {
    {0, 1, 3, 4}, {1, 2, 0, 5}, {2, 3, 1, 6}, {3, 0, 2, 7},
    {4, 7, 5, 0}, {5, 4, 6, 1}, {6, 5, 7, 2}, {7, 6, 4, 3},
};

static void corner_edges(const double p[8][3], int c, double e[3][3])
{
    for (int k = 0; k < 3; k++) hbli_sub3(p[hbli_hex_corner[c][k + 1]], p[c], e[k]);
}

static double det_of_edges(double e[3][3])
{
    double n[3];
    hbli_cross3(e[0], e[1], n);
    return hbli_dot3(n, e[2]);
}

/* Corner c's determinant in doubles, with the exact sign (see the header). */
static double corner_det(const double p[8][3], int c, double e[3][3])
{
    double det = det_of_edges(e);
    const int8_t *k = hbli_hex_corner[c];
    int s = hbli_orient3d(p[k[0]], p[k[1]], p[k[2]], p[k[3]]);
    if (s == 0) return 0.0;
    if (s > 0 && !(det > 0)) return DBL_MIN;
    if (s < 0 && !(det < 0)) return -DBL_MIN;
    return det;
}

void hbl_hex_corner_dets(const double p[8][3], double det[8])
{
    for (int c = 0; c < 8; c++) {
        double e[3][3];
        corner_edges(p, c, e);
        det[c] = corner_det(p, c, e);
    }
}

/* Scaled Jacobian of one corner; a zero-length edge makes the corner degenerate, and a
 * degenerate corner must look bad (-1) in a min-reduction, not perfect as Verdict's
 * DBL_MAX would. */
static double corner_sj(double e[3][3], double det)
{
    double l = sqrt(hbli_dot3(e[0], e[0])) * sqrt(hbli_dot3(e[1], e[1])) * sqrt(hbli_dot3(e[2], e[2]));
    if (!(l > 0) || !isfinite(l)) return -1.0;
    double q = det / l;
    if (!isfinite(q)) return -1.0;
    /* a positive det over a huge l may underflow to 0: keep the sign */
    if (q == 0 && det != 0) q = det > 0 ? DBL_MIN : -DBL_MIN;
    return q > 1 ? 1 : (q < -1 ? -1 : q); /* rounding only */
}

double hbl_hex_scaled_jacobian(const double p[8][3])
{
    double q = 1.0;
    for (int c = 0; c < 8; c++) {
        double e[3][3];
        corner_edges(p, c, e);
        double s = corner_sj(e, corner_det(p, c, e));
        if (s < q) q = s;
    }
    return q;
}

/* 3 det(J) / (|J|_F |adj J|_F) (Gmsh CondNumBasis); the rows of adj J are the cross
 * products of the columns, so the edges serve directly as J's columns. A singular corner
 * gives 0, as in Gmsh. */
static double corner_sicn(double e[3][3], double det)
{
    double a[3][3];
    hbli_cross3(e[1], e[2], a[0]);
    hbli_cross3(e[2], e[0], a[1]);
    hbli_cross3(e[0], e[1], a[2]);
    if (det == 0) return 0.0;
    double nj = hbli_dot3(e[0], e[0]) + hbli_dot3(e[1], e[1]) + hbli_dot3(e[2], e[2]);
    double na = hbli_dot3(a[0], a[0]) + hbli_dot3(a[1], a[1]) + hbli_dot3(a[2], a[2]);
    double q = 3.0 * det / sqrt(nj * na);
    if (!isfinite(q)) return -1.0;
    if (q == 0) q = det > 0 ? DBL_MIN : -DBL_MIN; /* underflow: keep the sign */
    return q > 1 ? 1 : (q < -1 ? -1 : q);
}

double hbli_hex_corner_sicn(const double p[8][3], int c)
{
    double e[3][3];
    corner_edges(p, c, e);
    return corner_sicn(e, corner_det(p, c, e));
}

double hbl_hex_sicn(const double p[8][3])
{
    double q = 1.0;
    for (int c = 0; c < 8; c++) {
        double e[3][3];
        corner_edges(p, c, e);
        double s = corner_sicn(e, corner_det(p, c, e));
        if (s < q) q = s;
    }
    return q;
}

/* Quad corner k: J = [P(k+1)-P(k), P(k-1)-P(k)] in the tangent plane. Gmsh's 2D inverse
 * condition number is 2 sigma1 sigma2 / (sigma1^2 + sigma2^2) = 2 |e1 x e2| / |J|_F^2,
 * signed by the local normal e1 x e2 against the reference normal. */
double hbl_quad_sicn(const double p[4][3], const double *n)
{
    double nn[3];
    if (n) {
        nn[0] = n[0];
        nn[1] = n[1];
        nn[2] = n[2];
    } else {
        double d0[3], d1[3];
        hbli_sub3(p[2], p[0], d0);
        hbli_sub3(p[3], p[1], d1);
        hbli_cross3(d0, d1, nn); /* twice the vector area of the quad */
    }
    double q = 1.0;
    for (int k = 0; k < 4; k++) {
        double e1[3], e2[3], ln[3];
        hbli_sub3(p[(k + 1) & 3], p[k], e1);
        hbli_sub3(p[(k + 3) & 3], p[k], e2);
        hbli_cross3(e1, e2, ln);
        double nf = hbli_dot3(e1, e1) + hbli_dot3(e2, e2);
        double s;
        if (!(nf > 0)) s = 0.0; /* collapsed corner */
        else {
            s = 2.0 * sqrt(hbli_dot3(ln, ln)) / nf;
            if (hbli_dot3(ln, nn) < 0) s = -s;
            if (!isfinite(s)) s = -1.0;
        }
        if (s < q) q = s;
    }
    return q;
}

void hbl_hex_quality(const double p[8][3], hbl_hex_quality_info *out)
{
    out->min_det = INFINITY;
    out->min_sj = 1.0;
    out->min_sicn = 1.0;
    for (int c = 0; c < 8; c++) {
        double e[3][3];
        corner_edges(p, c, e);
        double det = corner_det(p, c, e), sj = corner_sj(e, det), si = corner_sicn(e, det);
        out->det[c] = det;
        if (det < out->min_det) out->min_det = det;
        if (sj < out->min_sj) out->min_sj = sj;
        if (si < out->min_sicn) out->min_sicn = si;
    }
}

void hbli_hex_gather(const double *xyz, const int32_t *v8, double p[8][3])
{
    for (int i = 0; i < 8; i++) {
        const double *s = xyz + 3 * (int64_t)v8[i];
        p[i][0] = s[0];
        p[i][1] = s[1];
        p[i][2] = s[2];
    }
}

int hbli_hex_inverted(const double *xyz, const int32_t *v8)
{
    double p[8][3], det[8];
    hbli_hex_gather(xyz, v8, p);
    hbl_hex_corner_dets((const double(*)[3])p, det);
    for (int c = 0; c < 8; c++)
        if (!(det[c] > 0)) return 1;
    return 0;
}

void hbl_mesh_hex_quality(const double *xyz, int64_t n_hexes, const int32_t *hex_vtx,
                          hbl_mesh_quality *out)
{
    out->n_hexes = n_hexes;
    out->n_inverted = 0;
    out->min_sj = 1.0;
    out->min_sicn = 1.0;
    out->mean_sj = 0.0;
    out->mean_sicn = 0.0;
    double ssj = 0, ssi = 0;
    for (int64_t h = 0; h < n_hexes; h++) {
        double p[8][3];
        hbl_hex_quality_info q;
        hbli_hex_gather(xyz, hex_vtx + 8 * h, p);
        hbl_hex_quality((const double(*)[3])p, &q);
        if (!(q.min_det > 0)) out->n_inverted++;
        if (q.min_sj < out->min_sj) out->min_sj = q.min_sj;
        if (q.min_sicn < out->min_sicn) out->min_sicn = q.min_sicn;
        ssj += q.min_sj;
        ssi += q.min_sicn;
    }
    if (n_hexes > 0) {
        out->mean_sj = ssj / (double)n_hexes;
        out->mean_sicn = ssi / (double)n_hexes;
    }
}

/* ---- the same figures through a parallel-for ---------------------------------------------- */

#define QUALITY_CHUNK 4096 /* hexes per task: a split of the input only */

typedef struct quality_task {
    const double *xyz;
    const int32_t *hex_vtx;
    int64_t n;
    double *sj, *sicn; /* [n] per-hex minima */
    uint8_t *inverted; /* [n] */
} quality_task;

static void quality_piece(void *user, int64_t i)
{
    quality_task *T = user;
    int64_t h1 = (i + 1) * QUALITY_CHUNK < T->n ? (i + 1) * QUALITY_CHUNK : T->n;
    for (int64_t h = i * QUALITY_CHUNK; h < h1; h++) {
        double p[8][3];
        hbl_hex_quality_info q;
        hbli_hex_gather(T->xyz, T->hex_vtx + 8 * h, p);
        hbl_hex_quality((const double(*)[3])p, &q);
        T->inverted[h] = !(q.min_det > 0);
        T->sj[h] = q.min_sj;
        T->sicn[h] = q.min_sicn;
    }
}

void hbl_mesh_hex_quality_parallel(const double *xyz, int64_t n_hexes, const int32_t *hex_vtx,
                                   const hbl_parallel *par, hbl_mesh_quality *out)
{
    quality_task T = {xyz, hex_vtx, n_hexes, NULL, NULL, NULL};
    if (hbli_parallel_active(par) && n_hexes > QUALITY_CHUNK) {
        T.sj = hbli_malloc((size_t)n_hexes, sizeof(double));
        T.sicn = hbli_malloc((size_t)n_hexes, sizeof(double));
        T.inverted = hbli_malloc((size_t)n_hexes, 1);
    }
    if (!T.sj || !T.sicn || !T.inverted) { /* one thread, or no memory: the plain loop */
        free(T.sj);
        free(T.sicn);
        free(T.inverted);
        hbl_mesh_hex_quality(xyz, n_hexes, hex_vtx, out);
        return;
    }
    hbli_parallel_for(par, (n_hexes + QUALITY_CHUNK - 1) / QUALITY_CHUNK, quality_piece, &T);
    /* the reductions of hbl_mesh_hex_quality, in hex order */
    out->n_hexes = n_hexes;
    out->n_inverted = 0;
    out->min_sj = 1.0;
    out->min_sicn = 1.0;
    double ssj = 0, ssi = 0;
    for (int64_t h = 0; h < n_hexes; h++) {
        out->n_inverted += T.inverted[h];
        if (T.sj[h] < out->min_sj) out->min_sj = T.sj[h];
        if (T.sicn[h] < out->min_sicn) out->min_sicn = T.sicn[h];
        ssj += T.sj[h];
        ssi += T.sicn[h];
    }
    out->mean_sj = ssj / (double)n_hexes;
    out->mean_sicn = ssi / (double)n_hexes;
    free(T.sj);
    free(T.sicn);
    free(T.inverted);
}

/* ---- inverted hexes alone ------------------------------------------------------------------ */

typedef struct inverted_task {
    const double *xyz;
    const int32_t *hex_vtx;
    int64_t n;
    int64_t *count; /* [pieces] */
} inverted_task;

static void inverted_piece(void *user, int64_t i)
{
    inverted_task *T = user;
    int64_t h1 = (i + 1) * QUALITY_CHUNK < T->n ? (i + 1) * QUALITY_CHUNK : T->n, c = 0;
    for (int64_t h = i * QUALITY_CHUNK; h < h1; h++) c += hbli_hex_inverted(T->xyz, T->hex_vtx + 8 * h);
    T->count[i] = c;
}

int64_t hbli_count_inverted(const double *xyz, int64_t n_hexes, const int32_t *hex_vtx,
                            const hbl_parallel *par)
{
    int64_t np = (n_hexes + QUALITY_CHUNK - 1) / QUALITY_CHUNK, total = 0;
    inverted_task T = {xyz, hex_vtx, n_hexes, hbli_calloc((size_t)(np > 0 ? np : 1), sizeof(int64_t))};
    if (!T.count) { /* no memory for the counts: one piece at a time here */
        for (int64_t h = 0; h < n_hexes; h++) total += hbli_hex_inverted(xyz, hex_vtx + 8 * h);
        return total;
    }
    hbli_parallel_for(par, np, inverted_piece, &T);
    for (int64_t i = 0; i < np; i++) total += T.count[i];
    free(T.count);
    return total;
}
