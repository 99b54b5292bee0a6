/*
 * predicates.c -- exact signs of orientation determinants (orient3d, projected orient2d).
 *
 * Written for hexbl after the method of Shewchuk ("Adaptive precision floating-point
 * arithmetic and fast robust geometric predicates", 1997): the determinant is first
 * evaluated in doubles together with a bound on its rounding error; when the value is
 * farther from 0 than the bound its sign is the exact sign, otherwise the determinant is
 * evaluated exactly as a floating-point expansion (a sum of non-overlapping doubles of
 * increasing magnitude, whose sign is the sign of its largest component).
 *
 * The exact stage runs only for nearly or exactly degenerate inputs (exactly coplanar
 * points are common in a layer: a node at the mean of two others, flat faces), so it is
 * kept short: coordinate differences are two-term expansions (Two-Diff), the determinant is
 * expanded into products of three doubles, each written exactly as four doubles with
 * Two-Product (Dekker's split), and the sign of their sum is found by error-free Two-Sum
 * passes (sum_sign), with Grow-Expansion as the proved fallback.
 *
 * Assumptions: IEEE 754 doubles, round to nearest, no extended precision and no
 * contraction into fused multiply-adds (the Makefile builds with -ffp-contract=off; the
 * pragma below asks the same of compilers that honour it). Exact as long as no product
 * of two (orient2d) or three (orient3d) coordinate differences underflows and none
 * overflows: differences between 1e-90 and 1e90 in magnitude (or exactly 0), which any
 * mesh in floating point meets; beyond that the exact stage's products may underflow or
 * the split may overflow.
 */
#include "hbl_internal.h"

#include <math.h>

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

/* ---- error-free transformations ------------------------------------------------------ */

/* a + b = x + y exactly, x = fl(a + b). */
static void two_sum(double a, double b, double *x, double *y)
{
    double s = a + b;
    double bv = s - a;
    double av = s - bv;
    double br = b - bv;
    double ar = a - av;
    *x = s;
    *y = ar + br;
}

/* a - b = x + y exactly, x = fl(a - b). */
static void two_diff(double a, double b, double *x, double *y)
{
    double s = a - b;
    double bv = a - s;
    double av = s + bv;
    double br = bv - b;
    double ar = a - av;
    *x = s;
    *y = ar + br;
}

/* a = hi + lo with hi and lo of at most 26 significant bits each. */
static void split(double a, double *hi, double *lo)
{
    double c = 134217729.0 * a; /* 2^27 + 1 */
    double big = c - a;
    *hi = c - big;
    *lo = a - *hi;
}

/* a * b = x + y exactly, x = fl(a * b). */
static void two_product(double a, double b, double *x, double *y)
{
    double p = a * b, ah, al, bh, bl;
    split(a, &ah, &al);
    split(b, &bh, &bl);
    double e1 = p - ah * bh;
    double e2 = e1 - al * bh;
    double e3 = e2 - ah * bl;
    *x = p;
    *y = al * bl - e3;
}

/* ---- expansions ------------------------------------------------------------------------ */

/* h = e + b (h may be e). Components of value 0 are dropped; returns the new length.
 * The result has at most n + 1 components. */
static int grow(int n, const double *e, double b, double *h)
{
    double q = b;
    int k = 0;
    for (int i = 0; i < n; i++) {
        double s, t;
        two_sum(q, e[i], &s, &t);
        if (t != 0) h[k++] = t;
        q = s;
    }
    if (q != 0 || k == 0) h[k++] = q;
    return k;
}

static int expansion_sign(int n, const double *e)
{
    double top = e[n - 1]; /* the largest component; its magnitude exceeds all the others' */
    return (top > 0) - (top < 0);
}

/*
 * Exact sign of t[0] + ... + t[m-1] (t is overwritten; m <= 256). Passes of Two-Sum along
 * the vector (each an error-free transformation: the exact sum never changes) push the
 * sum into the last entry and leave the rounding errors behind it, zeros dropped; as soon
 * as the last entry outweighs all the others together, its sign is the sign of the sum.
 * That takes one to three passes in practice. After 16 passes without that, the terms are
 * accumulated one by one with Grow-Expansion, whose largest component has the sign of the
 * sum (a proved, slower bound on the work).
 */
static int sum_sign(int m, double *t)
{
    for (int pass = 0; pass < 16; pass++) {
        int k = 0;
        double q = 0;
        for (int i = 0; i < m; i++) {
            double s, e;
            two_sum(q, t[i], &s, &e);
            if (e != 0) t[k++] = e;
            q = s;
        }
        if (k == 0) return (q > 0) - (q < 0);
        double rest = 0;
        for (int i = 0; i < k; i++) rest += fabs(t[i]);
        /* rest is within (1 + k eps) of the exact sum of magnitudes */
        if (fabs(q) > rest * (1 + 1e-12)) return (q > 0) - (q < 0);
        t[k++] = q;
        m = k;
    }
    double h[260];
    int n = 0;
    for (int i = 0; i < m; i++) n = grow(n, h, t[i], h);
    return expansion_sign(n, h);
}

/* The difference a - b exactly as d[0] + d[1]; returns 1 when d[1] == 0 (exact in one). */
static int diff2(double a, double b, double *d)
{
    two_diff(a, b, &d[0], &d[1]);
    return d[1] == 0 ? 1 : 2;
}

/* Append the exact product x y z as four doubles; returns the new count. */
static int put_product3(double *t, int m, double x, double y, double z)
{
    double p, e;
    two_product(x, y, &p, &e);
    two_product(p, z, &t[m], &t[m + 1]);
    two_product(e, z, &t[m + 2], &t[m + 3]);
    return m + 4;
}

/* ---- orient2d -------------------------------------------------------------------------- */

/* Components 0 and 1 of the projection dropping axis k: (k+1, k+2) mod 3, so that the
 * projected orientation has the sign of component k of (b - a) x (c - a). */
static int orient2d_exact(const double *a, const double *b, const double *c, int i, int j)
{
    double bx[2], by[2], cx[2], cy[2], t[16];
    int nbx = diff2(b[i], a[i], bx), nby = diff2(b[j], a[j], by);
    int ncx = diff2(c[i], a[i], cx), ncy = diff2(c[j], a[j], cy);
    int m = 0;
    for (int p = 0; p < nbx; p++)
        for (int q = 0; q < ncy; q++) {
            two_product(bx[p], cy[q], &t[m], &t[m + 1]);
            m += 2;
        }
    for (int p = 0; p < nby; p++)
        for (int q = 0; q < ncx; q++) {
            two_product(-by[p], cx[q], &t[m], &t[m + 1]);
            m += 2;
        }
    return sum_sign(m, t);
}

int hbli_orient2d_axis(const double *a, const double *b, const double *c, int k)
{
    int i = (k + 1) % 3, j = (k + 2) % 3;
    double bx = b[i] - a[i], by = b[j] - a[j], cx = c[i] - a[i], cy = c[j] - a[j];
    double l = bx * cy, r = by * cx, det = l - r;
    /* each of the two products carries at most 3 roundings relative to its exact value
     * (two differences, one product), the difference one more: |error| <= 4.5 eps
     * (|l| + |r|) with eps = 2^-53, bounded here by 5.5e-16 (|l| + |r|); the absolute
     * term covers underflow */
    double perm = fabs(l) + fabs(r);
    if (perm == 0) return 0; /* both products have a zero factor (no underflow, see top) */
    double bound = 5.5e-16 * perm + 1e-300;
    if (det > bound) return 1;
    if (det < -bound) return -1;
    return orient2d_exact(a, b, c, i, j);
}

/* ---- orient3d -------------------------------------------------------------------------- */

static int orient3d_exact(const double *a, const double *b, const double *c, const double *d)
{
    double u[3][2], v[3][2], w[3][2];
    int nu[3], nv[3], nw[3];
    for (int k = 0; k < 3; k++) {
        nu[k] = diff2(b[k], a[k], u[k]);
        nv[k] = diff2(c[k], a[k], v[k]);
        nw[k] = diff2(d[k], a[k], w[k]);
    }
    /* det[u v w] = sum over k of u_k (v_i w_j - v_j w_i), (i, j) = (k+1, k+2) mod 3: each
     * product of three two-term differences is up to 8 products of doubles, each 4
     * doubles exactly: at most 192 terms, 24 when every difference is exact */
    double t[192];
    int m = 0;
    for (int k = 0; k < 3; k++) {
        int i = (k + 1) % 3, j = (k + 2) % 3;
        for (int p = 0; p < nu[k]; p++)
            for (int q = 0; q < nv[i]; q++)
                for (int r = 0; r < nw[j]; r++) m = put_product3(t, m, u[k][p], v[i][q], w[j][r]);
        for (int p = 0; p < nu[k]; p++)
            for (int q = 0; q < nv[j]; q++)
                for (int r = 0; r < nw[i]; r++) m = put_product3(t, m, -u[k][p], v[j][q], w[i][r]);
    }
    return sum_sign(m, t);
}

int hbli_orient3d(const double *a, const double *b, const double *c, const double *d)
{
    double ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
    double vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
    double wx = d[0] - a[0], wy = d[1] - a[1], wz = d[2] - a[2];
    double m1 = vy * wz, m2 = vz * wy, m3 = vz * wx, m4 = vx * wz, m5 = vx * wy, m6 = vy * wx;
    double det = ux * (m1 - m2) + uy * (m3 - m4) + uz * (m5 - m6);
    double perm = fabs(ux) * (fabs(m1) + fabs(m2)) + fabs(uy) * (fabs(m3) + fabs(m4)) +
                  fabs(uz) * (fabs(m5) + fabs(m6));
    /* every term u_k v_i w_j of the expansion of the determinant carries at most 8
     * roundings (three differences, two products, the minor's difference, and two
     * additions): |error| <= 8.1 eps perm for eps = 2^-53, i.e. below 9.0e-16 perm; the
     * computed perm is within a few eps of its exact value, hence the margin to 1e-15 */
    if (perm == 0) return 0; /* every term has a zero factor (no underflow, see top) */
    double bound = 1e-15 * perm + 1e-300;
    if (det > bound) return 1;
    if (det < -bound) return -1;
    return orient3d_exact(a, b, c, d);
}
