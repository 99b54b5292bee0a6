/*
 * lbfgs.c -- a generic limited-memory BFGS minimiser on flat arrays, with the More-Thuente
 * line search (strong Wolfe conditions; More & Thuente, "Line search algorithms with
 * guaranteed sufficient decrease", ACM TOMS 20(3), 1994, the MINPACK-2 dcsrch/dcstep
 * scheme). Used by untangle.c (paper section 4.5; UNTANGLE.md section 4).
 *
 * The caller owns every buffer: one workspace of (2m + 4) n doubles is allocated up front
 * and nothing is allocated per iteration. A non-finite function value is treated as +inf
 * by the line search (the step is shortened), never as a result.
 */
#include "hbl_internal.h"

#include <float.h>
#include <math.h>

void hbli_lbfgs_defaults(hbli_lbfgs_params *p)
{
    p->m = 8;
    p->max_iter = 500;
    p->gtol = 0;
    p->ftol = 1e-12;
    p->c1 = 1e-4;
    p->c2 = 0.9;
    p->max_ls = 20;
    p->deadline = 0;
    p->max_evals = 0;
    p->precond_apply = NULL;
    p->precond_metric = NULL;
    p->precond_user = NULL;
    p->stop = NULL;
}

size_t hbli_lbfgs_work_size(int64_t n, int m) { return (size_t)(2 * m + 4) * (size_t)n; }

static double dotv(int64_t n, const double *a, const double *b)
{
    double s = 0;
    for (int64_t i = 0; i < n; i++) s += a[i] * b[i];
    return s;
}

static double norm_inf(int64_t n, const double *a)
{
    double s = 0;
    for (int64_t i = 0; i < n; i++) {
        double v = fabs(a[i]);
        if (v > s) s = v;
    }
    return s;
}

static double max3(double a, double b, double c)
{
    double m = a > b ? a : b;
    return m > c ? m : c;
}

/* The bracketing interval of the line search: best step x (stx, fx, dx), other end y. */
typedef struct ls_interval {
    double stx, fx, dx;
    double sty, fy, dy;
    int brackt;
} ls_interval;

/* One safeguarded step of More-Thuente (dcstep): a new trial step from cubic and quadratic
 * interpolants of the two interval ends and the trial (stp, fp, dp), and the updated
 * interval. The four cases are those of the paper, section 4. */
static double mt_step(ls_interval *I, double stp, double fp, double dp, double stpmin,
                      double stpmax)
{
    double stx = I->stx, fx = I->fx, dx = I->dx;
    double sty = I->sty, fy = I->fy, dy = I->dy;
    double sgnd = dp * (dx / fabs(dx));
    double stpf, theta, s, gamma, p, q, r, stpc, stpq;

    if (fp > fx) {
        /* higher function value: the minimum is bracketed between stx and stp */
        theta = 3 * (fx - fp) / (stp - stx) + dx + dp;
        s = max3(fabs(theta), fabs(dx), fabs(dp));
        double disc = (theta / s) * (theta / s) - (dx / s) * (dp / s);
        gamma = s * sqrt(disc > 0 ? disc : 0);
        if (stp < stx) gamma = -gamma;
        p = (gamma - dx) + theta;
        q = ((gamma - dx) + gamma) + dp;
        r = p / q;
        stpc = stx + r * (stp - stx);
        stpq = stx + ((dx / ((fx - fp) / (stp - stx) + dx)) / 2) * (stp - stx);
        if (fabs(stpc - stx) < fabs(stpq - stx)) stpf = stpc;
        else stpf = stpc + (stpq - stpc) / 2;
        I->brackt = 1;
    } else if (sgnd < 0) {
        /* derivatives of opposite sign: bracketed between stx and stp */
        theta = 3 * (fx - fp) / (stp - stx) + dx + dp;
        s = max3(fabs(theta), fabs(dx), fabs(dp));
        double disc = (theta / s) * (theta / s) - (dx / s) * (dp / s);
        gamma = s * sqrt(disc > 0 ? disc : 0);
        if (stp > stx) gamma = -gamma;
        p = (gamma - dp) + theta;
        q = ((gamma - dp) + gamma) + dx;
        r = p / q;
        stpc = stp + r * (stx - stp);
        stpq = stp + (dp / (dp - dx)) * (stx - stp);
        stpf = fabs(stpc - stp) > fabs(stpq - stp) ? stpc : stpq;
        I->brackt = 1;
    } else if (fabs(dp) < fabs(dx)) {
        /* same sign, derivative magnitude decreases: the cubic may not have a minimiser
         * in the direction of the step */
        theta = 3 * (fx - fp) / (stp - stx) + dx + dp;
        s = max3(fabs(theta), fabs(dx), fabs(dp));
        double disc = (theta / s) * (theta / s) - (dx / s) * (dp / s);
        gamma = s * sqrt(disc > 0 ? disc : 0);
        if (stp > stx) gamma = -gamma;
        p = (gamma - dp) + theta;
        q = (gamma + (dx - dp)) + gamma;
        r = p / q;
        if (r < 0 && gamma != 0) stpc = stp + r * (stx - stp);
        else if (stp > stx) stpc = stpmax;
        else stpc = stpmin;
        stpq = stp + (dp / (dp - dx)) * (stx - stp);
        if (I->brackt) {
            stpf = fabs(stpc - stp) < fabs(stpq - stp) ? stpc : stpq;
            double lim = stp + 0.66 * (sty - stp);
            if (stp > stx) stpf = stpf < lim ? stpf : lim;
            else stpf = stpf > lim ? stpf : lim;
        } else {
            stpf = fabs(stpc - stp) > fabs(stpq - stp) ? stpc : stpq;
            if (stpf > stpmax) stpf = stpmax;
            if (stpf < stpmin) stpf = stpmin;
        }
    } else {
        /* same sign, derivative does not decrease */
        if (I->brackt) {
            theta = 3 * (fp - fy) / (sty - stp) + dy + dp;
            s = max3(fabs(theta), fabs(dy), fabs(dp));
            double disc = (theta / s) * (theta / s) - (dy / s) * (dp / s);
            gamma = s * sqrt(disc > 0 ? disc : 0);
            if (stp > sty) gamma = -gamma;
            p = (gamma - dp) + theta;
            q = ((gamma - dp) + gamma) + dy;
            r = p / q;
            stpf = stp + r * (sty - stp);
        } else stpf = stp > stx ? stpmax : stpmin;
    }

    if (fp > fx) {
        I->sty = stp;
        I->fy = fp;
        I->dy = dp;
    } else {
        if (sgnd < 0) {
            I->sty = stx;
            I->fy = fx;
            I->dy = dx;
        }
        I->stx = stp;
        I->fx = fp;
        I->dx = dp;
    }
    if (!isfinite(stpf)) stpf = I->brackt ? 0.5 * (I->stx + I->sty) : stpmax;
    return stpf;
}

/* Results of one line search. */
enum { LS_OK = 0, LS_NO_DECREASE = 1, LS_PARTIAL = 2 };

/* Line search along d from (x0, f0, g0) with initial step *stp: on return x, *f, g hold
 * the accepted point. LS_OK: strong Wolfe satisfied; LS_PARTIAL: stopped early but with a
 * sufficient-decrease point; LS_NO_DECREASE: back at x0. */
static int line_search(int64_t n, double *x, double *f, double *g, const double *x0,
                       double f0, const double *g0, const double *d, double *stp,
                       const hbli_lbfgs_params *P, hbli_fg_fn fg, void *user,
                       int64_t *n_eval)
{
    const double xtol = 1e-14, stpmin = 1e-20, stpmax = 1e20;
    const double ginit = dotv(n, g0, d), gtest = P->c1 * ginit;
    if (!(ginit < 0)) return LS_NO_DECREASE;
    ls_interval I = {0, f0, ginit, 0, f0, ginit, 0};
    int stage = 1;
    double width = stpmax - stpmin, width1 = 2 * width;
    double stmin = 0, stmax = *stp + 4 * *stp;
    double s = *stp;
    for (int k = 0; k < P->max_ls; k++) {
        for (int64_t i = 0; i < n; i++) x[i] = x0[i] + s * d[i];
        double fv = fg(user, x, g);
        (*n_eval)++;
        if (!isfinite(fv)) {
            /* overflow: treat as +inf, i.e. an upper end of the bracket */
            I.brackt = 1;
            I.sty = s;
            I.fy = DBL_MAX;
            I.dy = 0;
            s = I.stx + 0.5 * (s - I.stx);
            stmin = I.stx < s ? I.stx : s;
            stmax = I.stx < s ? s : I.stx;
            continue;
        }
        double gd = dotv(n, g, d);
        double ftest = f0 + s * gtest;
        *f = fv;
        if (stage == 1 && fv <= ftest && gd >= 0) stage = 2;
        if (fv <= ftest && fabs(gd) <= P->c2 * (-ginit)) {
            *stp = s;
            return LS_OK;
        }
        if ((I.brackt && (s <= stmin || s >= stmax)) ||
            (I.brackt && stmax - stmin <= xtol * stmax) || s >= stpmax || s <= stpmin)
            break;
        double ns;
        if (stage == 1 && fv <= I.fx && fv > ftest) {
            /* modified function psi(s) = f(s) - f0 - s gtest until sufficient decrease */
            ls_interval M = {I.stx, I.fx - I.stx * gtest, I.dx - gtest,
                             I.sty, I.fy - I.sty * gtest, I.dy - gtest, I.brackt};
            ns = mt_step(&M, s, fv - s * gtest, gd - gtest, stmin, stmax);
            I.stx = M.stx;
            I.sty = M.sty;
            I.fx = M.fx + M.stx * gtest;
            I.fy = M.fy + M.sty * gtest;
            I.dx = M.dx + gtest;
            I.dy = M.dy + gtest;
            I.brackt = M.brackt;
        } else ns = mt_step(&I, s, fv, gd, stmin, stmax);
        if (I.brackt) {
            if (fabs(I.sty - I.stx) >= 0.66 * width1) ns = I.stx + 0.5 * (I.sty - I.stx);
            width1 = width;
            width = fabs(I.sty - I.stx);
            stmin = I.stx < I.sty ? I.stx : I.sty;
            stmax = I.stx < I.sty ? I.sty : I.stx;
        } else {
            stmin = ns + 1.1 * (ns - I.stx);
            stmax = ns + 4.0 * (ns - I.stx);
        }
        if (ns < stpmin) ns = stpmin;
        if (ns > stpmax) ns = stpmax;
        if ((I.brackt && (ns <= stmin || ns >= stmax)) ||
            (I.brackt && stmax - stmin <= xtol * stmax))
            ns = I.stx;
        s = ns;
    }
    /* not converged: fall back to the best step seen (stx), which never increased f */
    if (I.stx > 0 && I.fx < f0) {
        if (s != I.stx || !(*f == I.fx)) {
            for (int64_t i = 0; i < n; i++) x[i] = x0[i] + I.stx * d[i];
            *f = fg(user, x, g);
            (*n_eval)++;
        }
        *stp = I.stx;
        if (isfinite(*f) && *f < f0) return LS_PARTIAL;
    }
    for (int64_t i = 0; i < n; i++) x[i] = x0[i];
    *f = f0;
    for (int64_t i = 0; i < n; i++) g[i] = g0[i];
    return LS_NO_DECREASE;
}

/* d = -H0 g: the preconditioner's -M^-1 g at length 1, else -g (the caller scales the
 * first step to 1/|g|). tmp: n doubles of scratch. */
static void start_direction(int64_t n, const hbli_lbfgs_params *P, const double *x,
                            const double *g, double *d, double *tmp)
{
    if (P->precond_apply) {
        for (int64_t i = 0; i < n; i++) tmp[i] = -g[i];
        P->precond_apply(P->precond_user, x, tmp, d);
    } else
        for (int64_t i = 0; i < n; i++) d[i] = -g[i];
}

/* d = -H g by the two-loop recursion over the k stored pairs (newest at index newest),
 * with gamma H0 as initial inverse Hessian: gamma = s'y / y'y with H0 = I, gamma = s'Ms /
 * s'y with the preconditioner's M^-1 (tmp: n doubles of scratch then). */
static void two_loop(int64_t n, int m, int k, int newest, const double *S, const double *Y,
                     const double *rho, double *alpha, const double *x, const double *g,
                     double *d, double *tmp, const hbli_lbfgs_params *P)
{
    for (int64_t i = 0; i < n; i++) d[i] = -g[i];
    int j = newest;
    for (int t = 0; t < k; t++) {
        const double *s = S + (size_t)j * (size_t)n, *y = Y + (size_t)j * (size_t)n;
        alpha[j] = rho[j] * dotv(n, s, d);
        for (int64_t i = 0; i < n; i++) d[i] -= alpha[j] * y[i];
        j = (j + m - 1) % m;
    }
    if (P->precond_apply) {
        for (int64_t i = 0; i < n; i++) tmp[i] = d[i];
        P->precond_apply(P->precond_user, x, tmp, d);
        if (k > 0) {
            const double *s = S + (size_t)newest * (size_t)n;
            double gamma = P->precond_metric(P->precond_user, s) * rho[newest];
            if (gamma > 0 && isfinite(gamma))
                for (int64_t i = 0; i < n; i++) d[i] *= gamma;
        }
    } else if (k > 0) {
        const double *s = S + (size_t)newest * (size_t)n, *y = Y + (size_t)newest * (size_t)n;
        double gamma = dotv(n, s, y) / dotv(n, y, y);
        for (int64_t i = 0; i < n; i++) d[i] *= gamma;
    }
    j = (newest + m - k + 1) % m;
    for (int t = 0; t < k; t++) {
        const double *s = S + (size_t)j * (size_t)n, *y = Y + (size_t)j * (size_t)n;
        double beta = rho[j] * dotv(n, y, d);
        for (int64_t i = 0; i < n; i++) d[i] += (alpha[j] - beta) * s[i];
        j = (j + 1) % m;
    }
}

/* Length of the first trial step along a (re)start direction. */
static double start_step(int64_t n, const hbli_lbfgs_params *P, const double *g)
{
    return P->precond_apply ? 1.0 : 1.0 / sqrt(dotv(n, g, g));
}

int hbli_lbfgs_minimize(int64_t n, double *x, double *f, double *work, double *hist,
                        const hbli_lbfgs_params *P, hbli_fg_fn fg, void *user,
                        hbli_lbfgs_stats *st)
{
    const int m = P->m;
    double *S = work, *Y = S + (size_t)m * (size_t)n, *g = Y + (size_t)m * (size_t)n;
    double *d = g + n, *x0 = d + n, *g0 = x0 + n;
    double *rho = hist, *alpha = hist + m;
    int k = 0, newest = m - 1, reason = HBLI_LBFGS_MAXITER;
    st->iterations = 0;
    st->evaluations = 0;

    *f = fg(user, x, g);
    st->evaluations++;
    st->f_start = *f;
    st->last_at_x = 1;
    if (!isfinite(*f)) return HBLI_LBFGS_BAD_VALUE;
    if (n == 0 || norm_inf(n, g) <= P->gtol) return HBLI_LBFGS_CONVERGED;
    start_direction(n, P, x, g, d, g0);
    double stp = start_step(n, P, g);

    for (int it = 0; it < P->max_iter; it++) {
        if ((P->deadline > 0 && hbli_now() > P->deadline) ||
            (P->max_evals > 0 && st->evaluations >= P->max_evals)) {
            reason = HBLI_LBFGS_DEADLINE;
            break;
        }
        double f0 = *f;
        for (int64_t i = 0; i < n; i++) {
            x0[i] = x[i];
            g0[i] = g[i];
        }
        int ls = line_search(n, x, f, g, x0, f0, g0, d, &stp, P, fg, user, &st->evaluations);
        st->iterations++;
        st->last_at_x = ls != LS_NO_DECREASE; /* x0 restored without an evaluation */
        if (ls == LS_NO_DECREASE) {
            if (k == 0) {
                reason = HBLI_LBFGS_LINESEARCH;
                break;
            }
            /* the curvature model misled the search: forget it, restart downhill */
            k = 0;
            start_direction(n, P, x, g, d, g0);
            stp = start_step(n, P, g);
            continue;
        }
        if (norm_inf(n, g) <= P->gtol) {
            reason = HBLI_LBFGS_CONVERGED;
            break;
        }
        double scale = fabs(f0) > fabs(*f) ? fabs(f0) : fabs(*f);
        if (f0 - *f <= P->ftol * (scale > 1 ? scale : 1)) {
            reason = HBLI_LBFGS_CONVERGED;
            break;
        }
        if (P->stop && P->stop(user, f0, *f)) {
            reason = HBLI_LBFGS_CONVERGED;
            break;
        }
        int slot = (newest + 1) % m;
        double *s = S + (size_t)slot * (size_t)n, *y = Y + (size_t)slot * (size_t)n;
        for (int64_t i = 0; i < n; i++) {
            s[i] = x[i] - x0[i];
            y[i] = g[i] - g0[i];
        }
        double sy = dotv(n, s, y), yy = dotv(n, y, y);
        if (sy > DBL_EPSILON * yy && yy > 0) { /* keep the model positive definite */
            rho[slot] = 1.0 / sy;
            newest = slot;
            if (k < m) k++;
        } else if (k == m) k = m - 1; /* the slot written held the oldest pair */
        /* g0 (the previous gradient) is no longer needed: scratch for H0 */
        two_loop(n, m, k, newest, S, Y, rho, alpha, x, g, d, g0, P);
        if (!(dotv(n, d, g) < 0)) { /* not a descent direction (rounding): restart */
            k = 0;
            start_direction(n, P, x, g, d, g0);
            stp = start_step(n, P, g);
            if (!(dotv(n, d, g) < 0)) { /* the preconditioner too: steepest descent */
                for (int64_t i = 0; i < n; i++) d[i] = -g[i];
                stp = 1.0 / sqrt(dotv(n, g, g));
            }
        } else stp = 1.0;
    }
    return reason;
}
