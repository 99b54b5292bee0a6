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
 * The exact stage is deliberately simple rather than fast (it runs only for nearly or
 * exactly degenerate inputs): coordinate differences are two-term expansions (Two-Diff),
 * products are formed term by term with Two-Product (Dekker's split) and every partial
 * result is accumulated with Grow-Expansion, which is exact and keeps the expansion
 * non-overlapping under round-to-nearest.
 *
 * Assumptions: IEEE 754 doubles, round to nearest, no extended precision and no
 * contraction into fused multiply-adds (the Makefile builds with -ffp-contract=off; the
 * pragma below asks the same of compilers that honour it). Exact for coordinates whose
 * magnitudes lie between about 1e-140 and 1e140 (or are 0): beyond that the products of
 * the exact stage may underflow or the split may overflow.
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

/* acc += e * f for expansions e, f; acc holds *n components and room for *n + 2 m k more
 * (m, k the lengths of e and f). */
static void add_product(int *n, double *acc, int m, const double *e, int k, const double *f)
{
    for (int i = 0; i < m; i++)
        for (int j = 0; j < k; j++) {
            double x, y;
            two_product(e[i], f[j], &x, &y);
            *n = grow(*n, acc, y, acc);
            *n = grow(*n, acc, x, acc);
        }
}

/* acc -= e * f (as add_product with -e, which is exact). */
static void sub_product(int *n, double *acc, int m, const double *e, int k, const double *f)
{
    double ne[64];
    for (int i = 0; i < m; i++) ne[i] = -e[i];
    add_product(n, acc, m, ne, k, f);
}

static int expansion_sign(int n, const double *e)
{
    double top = e[n - 1]; /* the largest component; its magnitude exceeds all the others' */
    return (top > 0) - (top < 0);
}

/* The difference a - b as an expansion of 1 or 2 components in d; returns its length. */
static int diff2(double a, double b, double *d)
{
    double x, y;
    two_diff(a, b, &x, &y);
    if (y == 0) {
        d[0] = x;
        return 1;
    }
    d[0] = y;
    d[1] = x;
    return 2;
}

/* ---- orient2d -------------------------------------------------------------------------- */

/* Components 0 and 1 of the projection dropping axis k: (k+1, k+2) mod 3, so that the
 * projected orientation has the sign of component k of (b - a) x (c - a). */
static int orient2d_exact(const double *a, const double *b, const double *c, int i, int j)
{
    double bx[2], by[2], cx[2], cy[2], acc[40];
    int nbx = diff2(b[i], a[i], bx), nby = diff2(b[j], a[j], by);
    int ncx = diff2(c[i], a[i], cx), ncy = diff2(c[j], a[j], cy);
    int n = 0;
    add_product(&n, acc, nbx, bx, ncy, cy);
    sub_product(&n, acc, nby, by, ncx, cx);
    if (n == 0) return 0;
    return expansion_sign(n, acc);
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
    double bound = 5.5e-16 * (fabs(l) + fabs(r)) + 1e-300;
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
    /* det[u v w] = sum over k of u_k (v_{k+1} w_{k+2} - v_{k+2} w_{k+1}) */
    double acc[200];
    int n = 0;
    for (int k = 0; k < 3; k++) {
        int i = (k + 1) % 3, j = (k + 2) % 3;
        double minor[20];
        int nm = 0;
        add_product(&nm, minor, nv[i], v[i], nw[j], w[j]);
        sub_product(&nm, minor, nv[j], v[j], nw[i], w[i]);
        if (nm == 1 && minor[0] == 0) continue;
        add_product(&n, acc, nu[k], u[k], nm, minor);
    }
    if (n == 0) return 0;
    return expansion_sign(n, acc);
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
    double bound = 1e-15 * perm + 1e-300;
    if (det > bound) return 1;
    if (det < -bound) return -1;
    return orient3d_exact(a, b, c, d);
}
