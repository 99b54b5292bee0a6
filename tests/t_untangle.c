/* t_untangle.c -- the regularised determinant, the energy gradient against finite
 * differences, L-BFGS on a known minimum, and untangling of generated tangled grids
 * (0 inverted after, fixed vertices bit for bit, honest failure reports). */
#include "test.h"

#include "hbl_internal.h"

#include <float.h>
#include <stdint.h>

static uint64_t rng_next(uint64_t *s)
{
    *s ^= *s << 13;
    *s ^= *s >> 7;
    *s ^= *s << 17;
    return *s;
}

static double rng_uniform(uint64_t *s) /* in [-1, 1) */
{
    return (double)(rng_next(s) >> 11) / 4503599627370496.0 - 1.0;
}

/* ---- chi ------------------------------------------------------------------------------ */

TEST(chi_closed_forms)
{
    /* D = 0: chi = eps/2, chi' = 1/2, for any eps */
    const double eps_list[] = {1e-12, 1e-6, 1.0, 1e3};
    for (int i = 0; i < 4; i++) {
        double e = eps_list[i];
        CHECK_NEAR(hbli_chi(0, e), e / 2, e * 1e-16);
        CHECK_NEAR(hbli_chi_deriv(0, e), 0.5, 1e-16);
    }
    /* D > 0: the plain formula has no cancellation; long double as reference */
    const double Dp[] = {1e-8, 0.3, 1.0, 7.5, 1e6};
    for (int i = 0; i < 5; i++)
        for (int j = 0; j < 4; j++) {
            long double D = Dp[i], e = eps_list[j];
            long double r = sqrtl(e * e + D * D);
            double chi = (double)((D + r) / 2), der = (double)(0.5L + D / (2 * r));
            CHECK_NEAR(hbli_chi(Dp[i], eps_list[j]), chi, 4e-16 * chi);
            CHECK_NEAR(hbli_chi_deriv(Dp[i], eps_list[j]), der, 4e-16 * der);
        }
    /* D < 0 and tiny eps: the plain formula cancels to 0; the asymptotic closed form is
     * chi = eps^2 / (4|D|) (1 - eps^2/(4 D^2) + ...), chi' = eps^2 / (4 D^2) (...) */
    const double Dn[] = {-1e-3, -1.0, -50.0};
    for (int i = 0; i < 3; i++) {
        double D = Dn[i], e = 1e-12;
        double chi = e * e / (4 * fabs(D)), der = e * e / (4 * D * D);
        CHECK(hbli_chi(D, e) > 0);
        CHECK_NEAR(hbli_chi(D, e), chi, 1e-14 * chi);
        CHECK_NEAR(hbli_chi_deriv(D, e), der, 1e-14 * der);
        CHECK(0.5 * (D + sqrt(e * e + D * D)) == 0.0); /* why the rewritten form exists */
    }
    /* D < 0 and large eps: no cancellation either way, compare in long double */
    for (int i = 0; i < 3; i++) {
        long double D = Dn[i], e = 1e3L;
        long double r = sqrtl(e * e + D * D);
        double chi = (double)((D + r) / 2), der = (double)(0.5L + D / (2 * r));
        CHECK_NEAR(hbli_chi(Dn[i], 1e3), chi, 1e-15 * chi);
        CHECK_NEAR(hbli_chi_deriv(Dn[i], 1e3), der, 1e-15 * der);
    }
    /* the derivative is the derivative: central differences of chi */
    const double Dm[] = {-2.0, -0.01, 0.0, 0.02, 3.0};
    for (int i = 0; i < 5; i++) {
        double e = 0.05, hh = 1e-6;
        double fd = (hbli_chi(Dm[i] + hh, e) - hbli_chi(Dm[i] - hh, e)) / (2 * hh);
        CHECK_NEAR(hbli_chi_deriv(Dm[i], e), fd, 1e-7);
    }
}

/* ---- generated grids ------------------------------------------------------------------- */

typedef struct grid {
    int n;
    int64_t np, nh;
    double *xyz;
    uint8_t *fixed;
    int32_t *hv;
} grid;

static int32_t gid(int n, int i, int j, int k) { return i + (n + 1) * (j + (n + 1) * k); }

/* n^3 cells on the unit cube, boundary fixed. */
static void grid_make(grid *g, int n)
{
    g->n = n;
    g->np = (int64_t)(n + 1) * (n + 1) * (n + 1);
    g->nh = (int64_t)n * n * n;
    g->xyz = malloc(sizeof(double) * 3 * (size_t)g->np);
    g->fixed = malloc((size_t)g->np);
    g->hv = malloc(sizeof(int32_t) * 8 * (size_t)g->nh);
    for (int k = 0; k <= n; k++)
        for (int j = 0; j <= n; j++)
            for (int i = 0; i <= n; i++) {
                int32_t v = gid(n, i, j, k);
                g->xyz[3 * v] = (double)i / n;
                g->xyz[3 * v + 1] = (double)j / n;
                g->xyz[3 * v + 2] = (double)k / n;
                g->fixed[v] = (uint8_t)(i == 0 || j == 0 || k == 0 || i == n || j == n || k == n);
            }
    int64_t h = 0;
    for (int k = 0; k < n; k++)
        for (int j = 0; j < n; j++)
            for (int i = 0; i < n; i++) {
                int32_t *v = g->hv + 8 * h++;
                v[0] = gid(n, i, j, k);
                v[1] = gid(n, i + 1, j, k);
                v[2] = gid(n, i + 1, j + 1, k);
                v[3] = gid(n, i, j + 1, k);
                for (int c = 0; c < 4; c++) v[4 + c] = v[c] + (n + 1) * (n + 1);
            }
}

static void grid_free(grid *g)
{
    free(g->xyz);
    free(g->fixed);
    free(g->hv);
}

/* Interior vertices moved by up to a * cell size along each axis. */
static void grid_perturb(grid *g, double a, uint64_t seed)
{
    for (int64_t v = 0; v < g->np; v++)
        if (!g->fixed[v])
            for (int c = 0; c < 3; c++) g->xyz[3 * v + c] += a / g->n * rng_uniform(&seed);
}

/* Boundary twisted about the z axis through the centre by angle*z, interior straight:
 * the tangled hexes sit along the boundary, as in the shared twist case. */
static void grid_twist_boundary(grid *g, double angle)
{
    for (int64_t v = 0; v < g->np; v++) {
        if (!g->fixed[v]) continue;
        double *p = g->xyz + 3 * v, t = angle * p[2];
        double x = p[0] - 0.5, y = p[1] - 0.5;
        p[0] = 0.5 + cos(t) * x - sin(t) * y;
        p[1] = 0.5 + sin(t) * x + cos(t) * y;
    }
}

/* The twisted grid of ../shared/untangle/README.md at any n: the boundary rotated about
 * the vertical axis through the centre by 120 degrees times (z - 1/2), the interior left
 * straight (bench_untangle's twist:N, with the vertex numbering of this file). */
static void grid_twist_shared(grid *g, int n)
{
    grid_make(g, n);
    for (int64_t v = 0; v < g->np; v++) {
        if (!g->fixed[v]) continue;
        double *p = g->xyz + 3 * v, t = 2.0943951023931955 * (p[2] - 0.5);
        double x = p[0] - 0.5, y = p[1] - 0.5;
        p[0] = 0.5 + cos(t) * x - sin(t) * y;
        p[1] = 0.5 + sin(t) * x + cos(t) * y;
    }
}

static int64_t count_inverted(const grid *g)
{
    hbl_mesh_quality q;
    hbl_mesh_hex_quality(g->xyz, g->nh, g->hv, &q);
    return q.n_inverted;
}

static double min_sj(const grid *g)
{
    hbl_mesh_quality q;
    hbl_mesh_hex_quality(g->xyz, g->nh, g->hv, &q);
    return q.min_sj;
}

/* ---- gradient against finite differences ------------------------------------------------ */

static void check_gradient(grid *g, const double *ref, double eps, double theta)
{
    double *grad = malloc(sizeof(double) * 3 * (size_t)g->np);
    double *dummy = malloc(sizeof(double) * 3 * (size_t)g->np);
    double E = hbli_untangle_energy(g->np, g->xyz, g->fixed, g->nh, g->hv, ref, eps, theta,
                                    grad);
    CHECK(isfinite(E));
    double worst = 0, gmax = 0;
    for (int64_t i = 0; i < 3 * g->np; i++) {
        if (g->fixed[i / 3]) {
            CHECK(grad[i] == 0.0);
            continue;
        }
        double x0 = g->xyz[i], hh = 1e-6 / g->n;
        g->xyz[i] = x0 + hh;
        double Ep = hbli_untangle_energy(g->np, g->xyz, g->fixed, g->nh, g->hv, ref, eps,
                                         theta, dummy);
        g->xyz[i] = x0 - hh;
        double Em = hbli_untangle_energy(g->np, g->xyz, g->fixed, g->nh, g->hv, ref, eps,
                                         theta, dummy);
        g->xyz[i] = x0;
        double fd = (Ep - Em) / (2 * hh);
        double err = fabs(fd - grad[i]) / (1.0 + fabs(grad[i]));
        if (err > worst) worst = err;
        if (fabs(grad[i]) > gmax) gmax = fabs(grad[i]);
    }
    CHECKF(worst < 1e-5, "worst relative gradient error %g (eps %g theta %g)", worst, eps,
           theta);
    CHECK(gmax > 1.0); /* the test point is far from a minimum: the check is not vacuous */
    free(grad);
    free(dummy);
}

TEST(gradient_matches_finite_differences)
{
    grid g;
    grid_make(&g, 3);
    grid_perturb(&g, 0.9, 12345);
    CHECK(count_inverted(&g) > 0); /* so the D < 0 branch of chi is exercised */
    const double eps_list[] = {1e-3, 0.1, 1.0};
    const double theta_list[] = {0.0, 0.5, 1.0};
    for (int i = 0; i < 3; i++) check_gradient(&g, NULL, eps_list[i], theta_list[i]);

    /* explicit targets: random positively oriented corner frames, thin in z */
    double *ref = malloc(sizeof(double) * 72 * (size_t)g.nh);
    uint64_t s = 99;
    for (int64_t h = 0; h < g.nh; h++)
        for (int c = 0; c < 8; c++) {
            double *t = ref + 72 * h + 9 * c;
            double a[9] = {1, 0, 0, 0, 1, 0, 0, 0, 0.2};
            for (int k = 0; k < 9; k++) t[k] = (a[k] + 0.2 * rng_uniform(&s)) / g.n;
            double det = t[0] * (t[4] * t[8] - t[5] * t[7]) - t[1] * (t[3] * t[8] - t[5] * t[6]) +
                         t[2] * (t[3] * t[7] - t[4] * t[6]);
            if (det < 0)
                for (int k = 6; k < 9; k++) t[k] = -t[k];
        }
    check_gradient(&g, ref, 0.05, 0.3);
    free(ref);
    grid_free(&g);
}

/* ---- L-BFGS on a function with a known minimum ------------------------------------------ */

typedef struct rosen {
    int calls;
} rosen;

/* Extended Rosenbrock: minimum 0 at (1, ..., 1). */
static double rosen_fg(void *user, const double *x, double *g)
{
    ((rosen *)user)->calls++;
    double f = 0;
    for (int i = 0; i < 10; i++) g[i] = 0;
    for (int i = 0; i < 10; i += 2) {
        double a = x[i + 1] - x[i] * x[i], b = 1 - x[i];
        f += 100 * a * a + b * b;
        g[i] += -400 * a * x[i] - 2 * b;
        g[i + 1] += 200 * a;
    }
    return f;
}

TEST(lbfgs_finds_rosenbrock_minimum)
{
    double x[10], f = 0;
    for (int i = 0; i < 10; i++) x[i] = i % 2 ? 1.0 : -1.2;
    hbli_lbfgs_params p;
    hbli_lbfgs_defaults(&p);
    p.max_iter = 1000;
    p.gtol = 1e-10;
    p.ftol = 0;
    double *work = malloc(sizeof(double) * hbli_lbfgs_work_size(10, p.m));
    double hist[64];
    rosen R = {0};
    hbli_lbfgs_stats st;
    int why = hbli_lbfgs_minimize(10, x, &f, work, hist, &p, rosen_fg, &R, &st);
    CHECK(why == HBLI_LBFGS_CONVERGED || why == HBLI_LBFGS_LINESEARCH);
    for (int i = 0; i < 10; i++) CHECK_NEAR(x[i], 1.0, 1e-6);
    CHECK(f < 1e-12);
    CHECK(st.evaluations == R.calls);
    CHECK(st.iterations < 200); /* quasi-Newton, not steepest descent */
    free(work);
}

/* An ill-conditioned quadratic f = sum a_i x_i^2 / 2 - x_i (a_i from 1 to 1e6): with its
 * exact Hessian as the preconditioner model the first step (length 1) is the Newton step,
 * so L-BFGS stops at once; with the scaled identity it needs many iterations. */
typedef struct quad {
    double a[50];
    int applies, metrics;
} quad;

static double quad_fg(void *user, const double *x, double *g)
{
    const quad *Q = user;
    double f = 0;
    for (int i = 0; i < 50; i++) {
        f += 0.5 * Q->a[i] * x[i] * x[i] - x[i];
        g[i] = Q->a[i] * x[i] - 1.0;
    }
    return f;
}

static void quad_apply(void *user, const double *x, const double *q, double *r)
{
    quad *Q = user;
    (void)x;
    Q->applies++;
    for (int i = 0; i < 50; i++) r[i] = q[i] / Q->a[i];
}

static double quad_metric(void *user, const double *s)
{
    quad *Q = user;
    Q->metrics++;
    double m = 0;
    for (int i = 0; i < 50; i++) m += Q->a[i] * s[i] * s[i];
    return m;
}

TEST(lbfgs_preconditioner_is_used)
{
    quad Q = {{0}, 0, 0};
    for (int i = 0; i < 50; i++) Q.a[i] = pow(10.0, 6.0 * i / 49.0);
    hbli_lbfgs_params p;
    hbli_lbfgs_defaults(&p);
    p.max_iter = 2000;
    p.gtol = 1e-9;
    p.ftol = 0;
    double *work = malloc(sizeof(double) * hbli_lbfgs_work_size(50, p.m));
    double hist[64], x[50], f;
    hbli_lbfgs_stats plain, pre;
    for (int i = 0; i < 50; i++) x[i] = 0;
    hbli_lbfgs_minimize(50, x, &f, work, hist, &p, quad_fg, &Q, &plain);
    for (int i = 0; i < 50; i++) x[i] = 0;
    p.precond_apply = quad_apply;
    p.precond_metric = quad_metric;
    p.precond_user = &Q;
    int why = hbli_lbfgs_minimize(50, x, &f, work, hist, &p, quad_fg, &Q, &pre);
    CHECK(why == HBLI_LBFGS_CONVERGED);
    for (int i = 0; i < 50; i++) CHECK_NEAR(x[i], 1.0 / Q.a[i], 1e-9 / Q.a[i] + 1e-15);
    CHECK(Q.applies >= 1);
    CHECKF(pre.iterations <= 2, "%lld iterations with the exact model",
           (long long)pre.iterations);
    CHECKF(plain.iterations > 10 * pre.iterations, "plain %lld, preconditioned %lld",
           (long long)plain.iterations, (long long)pre.iterations);
    free(work);
}

/* ---- untangling --------------------------------------------------------------------------- */

static int fixed_unchanged(const grid *a, const double *before)
{
    for (int64_t v = 0; v < a->np; v++)
        if (a->fixed[v] && memcmp(a->xyz + 3 * v, before + 3 * v, 3 * sizeof(double)))
            return 0;
    return 1;
}

static hbl_untangle_result untangle_case_pc(grid *g, int cavity_layers, int harmonic,
                                            int precondition, double min_sj_wanted)
{
    double *before = malloc(sizeof(double) * 3 * (size_t)g->np);
    memcpy(before, g->xyz, sizeof(double) * 3 * (size_t)g->np);
    int64_t inv0 = count_inverted(g);
    CHECK(inv0 > 0);
    hbl_untangle_options o;
    hbl_untangle_default_options(&o);
    o.cavity_layers = cavity_layers;
    o.harmonic_start = harmonic;
    o.precondition = precondition;
    hbl_untangle_result r;
    hbl_diag d = {0};
    hbl_status st = hbl_untangle(g->np, g->xyz, g->fixed, g->nh, g->hv, NULL, &o, &r, &d);
    CHECKF(st == HBL_OK, "%s", d.message);
    CHECK(r.inverted_before == inv0);
    CHECK(count_inverted(g) == 0);
    CHECK(r.inverted_after == 0);
    CHECK(fixed_unchanged(g, before));
    CHECKF(min_sj(g) >= min_sj_wanted, "min SJ %g", min_sj(g));
    CHECK_NEAR(r.min_sj_after, min_sj(g), 0);
    free(before);
    return r;
}

static void untangle_case(grid *g, int cavity_layers, int harmonic, double min_sj_wanted)
{
    untangle_case_pc(g, cavity_layers, harmonic, 1, min_sj_wanted);
}

/* The preconditioned optimiser and the plain one (scaled identity), both without the
 * Laplace start, from the same tangled grid: the same result class (nothing inverted,
 * fixed vertices bit for bit, min SJ within 0.01), and the preconditioned one in fewer
 * L-BFGS iterations, which is what it is for. */
static void compare_preconditioning(void (*make)(grid *), int layers, double min_sj_wanted)
{
    grid a, b;
    make(&a);
    make(&b);
    hbl_untangle_result ra = untangle_case_pc(&a, layers, 0, 1, min_sj_wanted);
    hbl_untangle_result rb = untangle_case_pc(&b, layers, 0, 0, min_sj_wanted);
    CHECKF(fabs(min_sj(&a) - min_sj(&b)) <= 0.01, "min SJ %.4f preconditioned, %.4f plain",
           min_sj(&a), min_sj(&b));
    CHECKF(ra.inner_iterations < rb.inner_iterations, "L-BFGS iterations %lld vs %lld plain",
           (long long)ra.inner_iterations, (long long)rb.inner_iterations);
    grid_free(&a);
    grid_free(&b);
}

static void make_perturbed(grid *g)
{
    grid_make(g, 8);
    grid_perturb(g, 1.0, 17);
}

static void make_twisted(grid *g)
{
    grid_make(g, 8);
    grid_twist_boundary(g, 2.0944);
}

/* Interior squeezed to a tenth around the centre (an affine squeeze inverts nothing),
 * then shaken by half a cell of the unsqueezed grid: tangled throughout. */
static void make_collapsed(grid *g)
{
    grid_make(g, 8);
    for (int64_t v = 0; v < g->np; v++)
        if (!g->fixed[v])
            for (int k = 0; k < 3; k++)
                g->xyz[3 * v + k] = 0.5 + 0.1 * (g->xyz[3 * v + k] - 0.5);
    grid_perturb(g, 0.5, 5);
}

TEST(preconditioned_matches_plain)
{
    compare_preconditioning(make_perturbed, 2, 0.95);
    compare_preconditioning(make_twisted, 2, 0.2);
    compare_preconditioning(make_collapsed, 0, 0.95);
}

TEST(untangles_perturbed_grid)
{
    grid g;
    grid_make(&g, 6);
    grid_perturb(&g, 1.0, 7);
    /* without the Laplace start, so that the optimiser does all the work */
    untangle_case(&g, 2, 0, 0.95); /* the rest shape is the uniform grid: SJ -> 1 */
    grid_free(&g);
}

TEST(untangles_perturbed_grid_whole_mesh)
{
    grid g;
    grid_make(&g, 6);
    grid_perturb(&g, 1.0, 8);
    untangle_case(&g, 0, 1, 0.95);
    grid_free(&g);
}

TEST(untangles_twisted_boundary)
{
    grid g;
    grid_make(&g, 8);
    grid_twist_boundary(&g, 2.0944); /* 120 degrees over the height */
    untangle_case(&g, 2, 1, 0.2);
    grid_free(&g);
    grid_make(&g, 8);
    grid_twist_boundary(&g, 2.0944);
    untangle_case(&g, 2, 0, 0.2);
    grid_free(&g);
}

TEST(small_cavity_leaves_the_rest_alone)
{
    grid g;
    grid_make(&g, 8);
    /* one interior vertex pushed through its neighbours: a local tangle */
    int32_t v = gid(8, 4, 4, 4);
    g.xyz[3 * v] += 1.6 / 8;
    double *before = malloc(sizeof(double) * 3 * (size_t)g.np);
    memcpy(before, g.xyz, sizeof(double) * 3 * (size_t)g.np);
    hbl_untangle_result r;
    hbl_diag d = {0};
    CHECK(count_inverted(&g) > 0);
    hbl_untangle_options o;
    hbl_untangle_default_options(&o);
    o.harmonic_start = 0; /* the optimiser, not the Laplace start, repairs it */
    CHECK(hbl_untangle(g.np, g.xyz, g.fixed, g.nh, g.hv, NULL, &o, &r, &d) == HBL_OK);
    CHECK(count_inverted(&g) == 0);
    CHECK(!r.whole_mesh);
    CHECK(r.max_free < g.np / 4);
    /* a vertex far from the tangle has not moved */
    int32_t far = gid(8, 1, 1, 1);
    CHECK(!memcmp(g.xyz + 3 * far, before + 3 * far, 3 * sizeof(double)));
    CHECKF(min_sj(&g) > 0.9, "min SJ %g", min_sj(&g));
    free(before);
    grid_free(&g);
}

TEST(deterministic)
{
    grid a, b;
    grid_make(&a, 5);
    grid_make(&b, 5);
    grid_perturb(&a, 1.0, 3);
    grid_perturb(&b, 1.0, 3);
    CHECK(hbl_untangle(a.np, a.xyz, a.fixed, a.nh, a.hv, NULL, NULL, NULL, NULL) == HBL_OK);
    CHECK(hbl_untangle(b.np, b.xyz, b.fixed, b.nh, b.hv, NULL, NULL, NULL, NULL) == HBL_OK);
    CHECK(!memcmp(a.xyz, b.xyz, sizeof(double) * 3 * (size_t)a.np));
    grid_free(&a);
    grid_free(&b);
}

/* Targets drive the shape: two layers between fixed planes z = 0 and z = 1 (the rim of
 * the middle plane fixed at z = 0.2), targets of thickness 0.2 below and 0.8 above, the
 * inner middle vertices free and tangled around z = 0.5: the only exact fit, the global
 * minimum, puts them back on the grid at z = 0.2. */
TEST(targets_set_the_layer_thickness)
{
    const int nx = 3;
    int64_t np = (nx + 1) * (nx + 1) * 3, nh = nx * nx * 2;
    double *xyz = malloc(sizeof(double) * 3 * (size_t)np);
    uint8_t *fixed = malloc((size_t)np);
    int32_t *hv = malloc(sizeof(int32_t) * 8 * (size_t)nh);
    double *ref = malloc(sizeof(double) * 72 * (size_t)nh);
    const double zs[3] = {0.0, 0.2, 1.0}; /* the fixed rim of the middle layer fits */
    for (int k = 0; k < 3; k++)
        for (int j = 0; j <= nx; j++)
            for (int i = 0; i <= nx; i++) {
                int64_t v = i + (nx + 1) * (j + (nx + 1) * k);
                xyz[3 * v] = i;
                xyz[3 * v + 1] = j;
                xyz[3 * v + 2] = zs[k];
                fixed[v] = (uint8_t)(k != 1 || i == 0 || j == 0 || i == nx || j == nx);
            }
    uint64_t s = 5;
    for (int64_t v = 0; v < np; v++)
        if (!fixed[v]) {
            xyz[3 * v] += 0.9 * rng_uniform(&s);
            xyz[3 * v + 1] += 0.9 * rng_uniform(&s);
            xyz[3 * v + 2] = 0.5 + 0.45 * rng_uniform(&s);
        }
    int64_t h = 0;
    for (int k = 0; k < 2; k++)
        for (int j = 0; j < nx; j++)
            for (int i = 0; i < nx; i++, h++) {
                int32_t *v = hv + 8 * h;
                v[0] = (int32_t)(i + (nx + 1) * (j + (nx + 1) * k));
                v[1] = v[0] + 1;
                v[2] = v[0] + 1 + (nx + 1);
                v[3] = v[0] + (nx + 1);
                for (int c = 0; c < 4; c++) v[4 + c] = v[c] + (nx + 1) * (nx + 1);
                /* corner frames of an axis-aligned box 1 x 1 x t: the corner edges of
                 * hbl_hex_corner_dets on that box */
                double t = k == 0 ? 0.2 : 0.8;
                double box[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                                    {0, 0, t}, {1, 0, t}, {1, 1, t}, {0, 1, t}};
                for (int c = 0; c < 8; c++)
                    for (int e = 0; e < 3; e++)
                        for (int q = 0; q < 3; q++)
                            ref[72 * h + 9 * c + 3 * e + q] =
                                box[hbli_hex_corner[c][e + 1]][q] - box[c][q];
            }
    hbl_diag d = {0};
    hbl_untangle_result r;
    hbl_untangle_options o;
    hbl_untangle_default_options(&o);
    o.sj_threshold = 1.01; /* every hex is a seed, valid or not */
    CHECKF(hbl_untangle(np, xyz, fixed, nh, hv, ref, &o, &r, &d) == HBL_OK, "%s", d.message);
    double worst = 0;
    for (int64_t v = 0; v < np; v++)
        if (!fixed[v]) {
            int i = (int)(v % (nx + 1)), j = (int)(v / (nx + 1) % (nx + 1));
            double e = fabs(xyz[3 * v + 2] - 0.2) + fabs(xyz[3 * v] - i) + fabs(xyz[3 * v + 1] - j);
            if (e > worst) worst = e;
        }
    CHECKF(worst < 1e-3, "middle layer off its target by %g (outer %lld inner %lld evals %lld problems %lld)", worst, (long long)r.outer_iterations, (long long)r.inner_iterations, (long long)r.evaluations, (long long)r.n_problems);
    free(xyz);
    free(fixed);
    free(hv);
    free(ref);
}

/* Nothing fixed (fixed = NULL): every vertex may move; still untangled, and the harmonic
 * start, which needs boundary values, is skipped rather than solved singular. */
TEST(untangles_with_nothing_fixed)
{
    grid g;
    grid_make(&g, 4);
    grid_perturb(&g, 1.0, 21);
    CHECK(count_inverted(&g) > 0);
    hbl_diag d = {0};
    hbl_untangle_result r;
    CHECKF(hbl_untangle(g.np, g.xyz, NULL, g.nh, g.hv, NULL, NULL, &r, &d) == HBL_OK, "%s",
           d.message);
    CHECK(count_inverted(&g) == 0 && r.inverted_after == 0);
    grid_free(&g);
}

/* A hex whose vertices are all fixed cannot be repaired: reported, never claimed fixed. */
TEST(reports_unrepairable_hex)
{
    grid g;
    grid_make(&g, 2);
    for (int64_t v = 0; v < g.np; v++) g.fixed[v] = 1;
    int32_t v = gid(2, 1, 1, 1);
    g.xyz[3 * v] += 0.9; /* the centre, now fixed, pushed out */
    hbl_untangle_result r;
    hbl_diag d = {0};
    hbl_status st = hbl_untangle(g.np, g.xyz, g.fixed, g.nh, g.hv, NULL, NULL, &r, &d);
    CHECK(st == HBL_ERR_INFEASIBLE);
    CHECK(r.inverted_after > 0 && r.inverted_after == count_inverted(&g));
    CHECK(r.inverted_locked == r.inverted_after);
    CHECK(strstr(d.message, "still inverted") != NULL);
    grid_free(&g);
}

TEST(budget_is_reported)
{
    grid g;
    grid_make(&g, 8);
    grid_perturb(&g, 1.0, 11);
    hbl_untangle_options o;
    hbl_untangle_default_options(&o);
    o.time_limit = 1e-9;
    o.harmonic_start = 0; /* the Laplace start alone would untangle this grid */
    hbl_untangle_result r;
    hbl_diag d = {0};
    hbl_status st = hbl_untangle(g.np, g.xyz, g.fixed, g.nh, g.hv, NULL, &o, &r, &d);
    CHECK(st == HBL_ERR_BUDGET);
    CHECK(r.budget_hit);
    CHECK(r.inverted_after > 0 && r.inverted_after == count_inverted(&g));
    grid_free(&g);
}

/* A corner of zero volume is inverted (det <= 0, not < 0): the centre of a 2x2x2 grid
 * moved exactly onto the fixed centre of the bottom face gives its four lower hexes two
 * corners of det exactly 0 each (a zero edge) and none negative; they are counted, seeded
 * and repaired. */
TEST(zero_volume_corner_is_inverted)
{
    grid g;
    grid_make(&g, 2);
    int32_t c = gid(2, 1, 1, 1);
    g.xyz[3 * c + 2] = 0.0; /* onto (1/2, 1/2, 0), a fixed vertex */
    int64_t zero = 0, negative = 0;
    for (int64_t h = 0; h < g.nh; h++) {
        double p[8][3], det[8];
        hbli_hex_gather(g.xyz, g.hv + 8 * h, p);
        hbl_hex_corner_dets((const double(*)[3])p, det);
        for (int k = 0; k < 8; k++) {
            zero += det[k] == 0.0;
            negative += det[k] < 0.0;
        }
    }
    CHECKF(zero == 8 && negative == 0, "%lld zero, %lld negative corners", (long long)zero,
           (long long)negative);
    CHECK(count_inverted(&g) == 4);
    hbl_untangle_options o;
    hbl_untangle_default_options(&o);
    o.harmonic_start = 0; /* the optimiser, not the Laplace start, repairs it */
    hbl_untangle_result r;
    hbl_diag d = {0};
    CHECKF(hbl_untangle(g.np, g.xyz, g.fixed, g.nh, g.hv, NULL, &o, &r, &d) == HBL_OK, "%s",
           d.message);
    CHECK(r.inverted_before == 4);
    CHECK(r.inverted_after == 0 && count_inverted(&g) == 0);
    CHECKF(min_sj(&g) > 0.9, "min SJ %g", min_sj(&g));
    grid_free(&g);
}

/* Distance of every bounded free vertex from its anchor over its radius (max), and how
 * many sit at their sphere (ratio above 0.99): the bound is respected and active. */
static double bound_ratio(const grid *g, const double *anchor, const double *radius,
                          int64_t *at_sphere)
{
    double worst = 0;
    *at_sphere = 0;
    for (int64_t v = 0; v < g->np; v++) {
        if (g->fixed[v] || !(radius[v] > 0)) continue;
        double dd = 0;
        for (int k = 0; k < 3; k++)
            dd += (g->xyz[3 * v + k] - anchor[3 * v + k]) * (g->xyz[3 * v + k] - anchor[3 * v + k]);
        double q = sqrt(dd) / radius[v];
        if (q > worst) worst = q;
        *at_sphere += q > 0.99;
    }
    return worst;
}

/* Bound active and respected: anchors half a cell off the grid in random directions,
 * radius 0.3 cell, so the untangled optimum (the grid) lies outside every ball; from a
 * tangled start the result is untangled, every free vertex within its radius, most of
 * them on their sphere (the bound is what holds them), and without the bound the same
 * start goes back to the grid, outside the balls. */
TEST(bound_is_respected)
{
    const int n = 6;
    const double hc = 1.0 / n;
    grid g, free_run;
    grid_make(&g, n);
    double *anchor = malloc(sizeof(double) * 3 * (size_t)g.np);
    double *radius = malloc(sizeof(double) * (size_t)g.np);
    uint64_t s = 77;
    for (int64_t v = 0; v < g.np; v++) {
        double u[3], l = 0;
        do {
            l = 0;
            for (int k = 0; k < 3; k++) {
                u[k] = rng_uniform(&s);
                l += u[k] * u[k];
            }
        } while (l < 0.01 || l > 1);
        for (int k = 0; k < 3; k++) anchor[3 * v + k] = g.xyz[3 * v + k] + 0.5 * hc * u[k] / sqrt(l);
        radius[v] = g.fixed[v] ? 0.0 : 0.3 * hc;
    }
    grid_perturb(&g, 1.0, 31);
    CHECK(count_inverted(&g) > 0);
    grid_make(&free_run, n);
    memcpy(free_run.xyz, g.xyz, sizeof(double) * 3 * (size_t)g.np);
    hbl_untangle_options o;
    hbl_untangle_default_options(&o);
    o.anchor = anchor;
    o.radius = radius;
    o.sj_threshold = 1.01; /* every hex is a seed: every free vertex is bounded and moved */
    hbl_untangle_result r;
    hbl_diag d = {0};
    CHECKF(hbl_untangle(g.np, g.xyz, g.fixed, g.nh, g.hv, NULL, &o, &r, &d) == HBL_OK, "%s",
           d.message);
    CHECK(count_inverted(&g) == 0 && r.inverted_after == 0);
    int64_t at = 0, n_free = 0;
    for (int64_t v = 0; v < g.np; v++) n_free += !g.fixed[v];
    double worst = bound_ratio(&g, anchor, radius, &at);
    CHECKF(worst <= 1.0 + 1e-12, "a vertex at %.6f radii from its anchor", worst);
    CHECKF(at >= n_free / 2, "%lld of %lld free vertices on their sphere", (long long)at,
           (long long)n_free);
    CHECKF(min_sj(&g) > 0.3, "min SJ %g", min_sj(&g));
    o.anchor = o.radius = NULL;
    CHECK(hbl_untangle(free_run.np, free_run.xyz, free_run.fixed, free_run.nh, free_run.hv,
                       NULL, &o, &r, &d) == HBL_OK);
    double worst_free = bound_ratio(&free_run, anchor, radius, &at);
    CHECKF(worst_free > 1.2, "unbounded run at most %.3f radii from the anchors", worst_free);
    free(anchor);
    free(radius);
    grid_free(&g);
    grid_free(&free_run);
}

/* A thin layer kept thin: one layer of hexes on a fixed wall z = 0, the inner nodes free
 * and tangled, targets 100 times thicker than the layer (the Winslow energy pulls the
 * inner nodes out by about 0.1), anchors at the wanted thickness 1e-3 with radius 5e-4:
 * the inner nodes end within their balls and the layer is untangled. */
TEST(bound_keeps_a_thin_layer_thin)
{
    const int nx = 5;
    const double th = 1e-3, target = 0.1, rad = 5e-4;
    int64_t np = (nx + 1) * (nx + 1) * 2, nh = nx * nx;
    double *xyz = malloc(sizeof(double) * 3 * (size_t)np);
    double *anchor = malloc(sizeof(double) * 3 * (size_t)np);
    double *radius = malloc(sizeof(double) * (size_t)np);
    uint8_t *fixed = malloc((size_t)np);
    int32_t *hv = malloc(sizeof(int32_t) * 8 * (size_t)nh);
    double *ref = malloc(sizeof(double) * 72 * (size_t)nh);
    uint64_t s = 3;
    const double hc = 1.0 / nx;
    for (int k = 0; k < 2; k++)
        for (int j = 0; j <= nx; j++)
            for (int i = 0; i <= nx; i++) {
                int64_t v = i + (nx + 1) * (j + (nx + 1) * k);
                double p[3] = {i * hc, j * hc, k * th};
                memcpy(anchor + 3 * v, p, sizeof p);
                fixed[v] = (uint8_t)(k == 0);
                radius[v] = k == 0 ? 0.0 : rad;
                if (k == 1) { /* tangled: pushed sideways by up to 0.4 cell, through the wall */
                    p[0] += 0.4 * hc * rng_uniform(&s);
                    p[1] += 0.4 * hc * rng_uniform(&s);
                    p[2] = th * (0.5 + 1.5 * rng_uniform(&s));
                }
                memcpy(xyz + 3 * v, p, sizeof p);
            }
    for (int j = 0, h = 0; j < nx; j++)
        for (int i = 0; i < nx; i++, h++) {
            int32_t *v = hv + 8 * h;
            v[0] = (int32_t)(i + (nx + 1) * j);
            v[1] = v[0] + 1;
            v[2] = v[0] + 1 + (nx + 1);
            v[3] = v[0] + (nx + 1);
            for (int c = 0; c < 4; c++) v[4 + c] = v[c] + (nx + 1) * (nx + 1);
            double box[8][3] = {{0, 0, 0},  {hc, 0, 0},      {hc, hc, 0},      {0, hc, 0},
                                {0, 0, target}, {hc, 0, target}, {hc, hc, target}, {0, hc, target}};
            for (int c = 0; c < 8; c++)
                for (int e = 0; e < 3; e++)
                    for (int q = 0; q < 3; q++)
                        ref[72 * h + 9 * c + 3 * e + q] = box[hbli_hex_corner[c][e + 1]][q] - box[c][q];
        }
    hbl_mesh_quality q0;
    hbl_mesh_hex_quality(xyz, nh, hv, &q0);
    CHECK(q0.n_inverted > 0);
    hbl_untangle_options o;
    hbl_untangle_default_options(&o);
    o.anchor = anchor;
    o.radius = radius;
    o.sj_threshold = 1.01;
    hbl_untangle_result r;
    hbl_diag d = {0};
    CHECKF(hbl_untangle(np, xyz, fixed, nh, hv, ref, &o, &r, &d) == HBL_OK, "%s", d.message);
    hbl_mesh_quality q1;
    hbl_mesh_hex_quality(xyz, nh, hv, &q1);
    CHECK(q1.n_inverted == 0 && r.inverted_after == 0);
    double worst = 0, zmax = 0;
    for (int64_t v = (nx + 1) * (nx + 1); v < np; v++) {
        double dd = 0;
        for (int k = 0; k < 3; k++) dd += (xyz[3 * v + k] - anchor[3 * v + k]) * (xyz[3 * v + k] - anchor[3 * v + k]);
        if (sqrt(dd) / rad > worst) worst = sqrt(dd) / rad;
        if (xyz[3 * v + 2] > zmax) zmax = xyz[3 * v + 2];
    }
    CHECKF(worst <= 1.0 + 1e-12, "an inner node at %.4f radii from its anchor (max z %g)", worst, zmax);
    free(xyz);
    free(anchor);
    free(radius);
    free(fixed);
    free(hv);
    free(ref);
}

/* time_limit: a problem that needs seconds, given a fraction of that, returns within
 * about 10% of the budget plus one iteration, says budget_hit / HBL_ERR_BUDGET, keeps
 * the fixed vertices and leaves no more inverted hexes than it was given. */
TEST(time_limit_returns_promptly)
{
    grid g;
    grid_make(&g, 14);
    grid_perturb(&g, 1.0, 13);
    double *before = malloc(sizeof(double) * 3 * (size_t)g.np);
    memcpy(before, g.xyz, sizeof(double) * 3 * (size_t)g.np);
    int64_t inv0 = count_inverted(&g);
    hbl_untangle_options o;
    hbl_untangle_default_options(&o);
    o.harmonic_start = 0; /* the slow way: the plain optimiser on the whole mesh */
    o.precondition = 0;
    o.cavity_layers = 0;
    o.time_limit = 0.3;
    hbl_untangle_result r;
    hbl_diag d = {0};
    double t0 = hbli_now();
    hbl_status st = hbl_untangle(g.np, g.xyz, g.fixed, g.nh, g.hv, NULL, &o, &r, &d);
    double t = hbli_now() - t0;
    /* one iteration: its evaluations at the measured cost of one, generously */
    double per_eval = r.evaluations > 0 ? r.seconds / (double)r.evaluations : 0;
    double slack = 0.1 * o.time_limit + 25 * per_eval + 0.05;
    if (st == HBL_OK) {
        CHECKF(t <= o.time_limit + slack, "finished in %.3f s", t); /* a fast machine */
    } else {
        CHECK(st == HBL_ERR_BUDGET);
        CHECK(r.budget_hit);
        CHECKF(t <= o.time_limit + slack, "%.3f s for a %.3f s budget (slack %.3f s)", t,
               o.time_limit, slack);
        CHECK(r.inverted_after <= inv0 && r.inverted_after == count_inverted(&g));
    }
    CHECK(fixed_unchanged(&g, before));
    free(before);
    grid_free(&g);
}

/* The twisted grid: its first cavity (the wall hexes grown by 2 layers, the interior
 * locked straight) can never absorb the twist; it is found too small from its harmonic
 * positions and grown, unsolved, instead of costing thousands of L-BFGS iterations. At
 * n = 16 the first cavity is 76% of the mesh, so whole_fraction 0.9 keeps it a cavity. */
static void twist_case(int n, double whole_fraction, int64_t max_inner)
{
    grid g;
    grid_twist_shared(&g, n);
    double *before = malloc(sizeof(double) * 3 * (size_t)g.np);
    memcpy(before, g.xyz, sizeof(double) * 3 * (size_t)g.np);
    CHECK(count_inverted(&g) > 0);
    hbl_untangle_options o;
    hbl_untangle_default_options(&o);
    o.whole_fraction = whole_fraction;
    hbl_untangle_result r;
    hbl_diag d = {0};
    CHECKF(hbl_untangle(g.np, g.xyz, g.fixed, g.nh, g.hv, NULL, &o, &r, &d) == HBL_OK,
           "n %d: %s", n, d.message);
    CHECK(count_inverted(&g) == 0 && r.inverted_after == 0);
    CHECK(fixed_unchanged(&g, before));
    CHECKF(min_sj(&g) >= 0.55, "n %d: min SJ %.4f (the fixed corners allow 0.56)", n, min_sj(&g));
    CHECKF(r.cavities_grown >= 1, "n %d: no cavity found too small", n);
    CHECKF(r.inner_iterations <= max_inner, "n %d: %lld L-BFGS iterations", n,
           (long long)r.inner_iterations);
    free(before);
    grid_free(&g);
}

TEST(twisted_grid_cavity_grows)
{
    twist_case(16, 0.9, 60);
}

TEST(twisted_grid_n34_n46)
{
    if (!getenv("HBL_LONG")) SKIP("n = 34, 46 twisted grids run in make check-long");
    /* before the cavity test: 6,483 L-BFGS iterations at n = 34, 17,111 at n = 46 */
    twist_case(34, 0.5, 100);
    twist_case(46, 0.5, 100);
}

TEST(rejects_bad_arguments)
{
    grid g;
    grid_make(&g, 2);
    hbl_diag d = {0};
    g.hv[5] = (int32_t)g.np;
    CHECK(hbl_untangle(g.np, g.xyz, g.fixed, g.nh, g.hv, NULL, NULL, NULL, &d) ==
          HBL_ERR_INPUT);
    CHECK(d.element == 1);
    g.hv[5] = 0;
    hbl_untangle_options o;
    hbl_untangle_default_options(&o);
    o.theta = 2;
    hbl_diag d2 = {0};
    CHECK(hbl_untangle(g.np, g.xyz, g.fixed, g.nh, g.hv, NULL, &o, NULL, &d2) ==
          HBL_ERR_USAGE);
    grid_free(&g);
}

/* ---- the shared grids ----------------------------------------------------------------- */

/* Untangle ../shared/untangle/NAME (gzip) read with hbl_read: 0 inverted after, fixed
 * vertices bit for bit, min SJ within 0.01 of the best anchor of its README. */
static void shared_case_opts(const char *name, double anchor_sj, const hbl_untangle_options *o)
{
    char path[1400], updir[1024], gz[300];
    snprintf(updir, sizeof updir, "%s/untangle", test_shared_dir());
    snprintf(gz, sizeof gz, "%s.gz", name);
    snprintf(path, sizeof path, "%s/%s", updir, gz);
    if (!test_file_exists(path)) SKIP("../shared/untangle not found");
    char *dir = test_tmpdir();
    CHECK(dir != NULL);
    if (!dir) return;
    char out[1400];
    CHECK(test_readable_copy(updir, gz, dir, out, sizeof out) == 0);
    hbl_soup s = {0};
    hbl_diag d = {0};
    CHECKF(hbl_read(out, HBL_FMT_AUTO, &s, &d) == HBL_OK, "%s", d.message);
    CHECK(s.n_hexes > 0 && s.point_fixed != NULL);
    if (s.n_hexes > 0 && s.point_fixed) {
        double *before = malloc(sizeof(double) * 3 * (size_t)s.n_points);
        memcpy(before, s.xyz, sizeof(double) * 3 * (size_t)s.n_points);
        hbl_mesh_quality q0, q1;
        hbl_mesh_hex_quality(s.xyz, s.n_hexes, s.hex_vtx, &q0);
        CHECK(q0.n_inverted > 0);
        hbl_untangle_result r;
        hbl_diag du = {0};
        hbl_status st = hbl_untangle(s.n_points, s.xyz, s.point_fixed, s.n_hexes, s.hex_vtx,
                                     NULL, o, &r, &du);
        CHECKF(st == HBL_OK, "%s: %s", name, du.message);
        hbl_mesh_hex_quality(s.xyz, s.n_hexes, s.hex_vtx, &q1);
        CHECKF(q1.n_inverted == 0, "%s: %lld inverted after", name, (long long)q1.n_inverted);
        CHECK(r.inverted_before == q0.n_inverted && r.inverted_after == q1.n_inverted);
        int64_t moved = 0;
        for (int64_t v = 0; v < s.n_points; v++)
            if (s.point_fixed[v] && memcmp(s.xyz + 3 * v, before + 3 * v, 3 * sizeof(double)))
                moved++;
        CHECKF(moved == 0, "%s: %lld fixed vertices moved", name, (long long)moved);
        CHECKF(q1.min_sj >= anchor_sj - 0.01, "%s: min SJ %.4f, best anchor %.3f", name,
               q1.min_sj, anchor_sj);
        free(before);
    }
    hbl_soup_free(&s);
    test_rmdir_rf(dir);
}

static void shared_case(const char *name, double anchor_sj)
{
    shared_case_opts(name, anchor_sj, NULL);
}

/* The optimiser alone (no Laplace start), preconditioned and plain. */
static void shared_case_optimiser(const char *name, double anchor_sj)
{
    hbl_untangle_options o;
    hbl_untangle_default_options(&o);
    o.harmonic_start = 0;
    shared_case_opts(name, anchor_sj, &o);
    o.precondition = 0;
    shared_case_opts(name, anchor_sj, &o);
}

static int long_tests(void) { return getenv("HBL_LONG") != NULL; }

TEST(shared_n10_perturb) { shared_case("hex_n10_perturb_init.mesh", 1.000); }
TEST(shared_n10_twist120) { shared_case("hex_n10_twist120_init.mesh", 0.560); }
TEST(shared_n10_twist120_msh) { shared_case("hex_n10_twist120_init.msh", 0.560); }
TEST(shared_n10_optimiser_alone)
{
    shared_case_optimiser("hex_n10_perturb_init.mesh", 1.000);
    shared_case_optimiser("hex_n10_twist120_init.mesh", 0.560);
}
TEST(shared_n22_perturb)
{
    if (!long_tests()) SKIP("n22 grids run in make check-long");
    shared_case("hex_n22_perturb_init.mesh", 1.000);
}
TEST(shared_n22_collapse)
{
    if (!long_tests()) SKIP("n22 grids run in make check-long");
    shared_case("hex_n22_collapse_init.mesh", 1.000);
}
TEST(shared_n22_twist120)
{
    if (!long_tests()) SKIP("n22 grids run in make check-long");
    shared_case("hex_n22_twist120_init.mesh", 0.560);
}

/* ---- threads (hbl_parallel) ------------------------------------------------------------- */

/* A host runner that runs the tasks backwards, on its one thread: the order must not
 * matter. */
static void backwards_runner(void *host, int64_t n, hbl_task_fn task, void *user)
{
    int *calls = host;
    (*calls)++;
    for (int64_t i = n - 1; i >= 0; i--) task(user, i);
}

/* A 16^3 grid with eight interior vertices, far apart, each pushed two cells across its
 * neighbours: eight separate tangles, so the first round has several cavities. Untangled
 * with 1, 2 and 3 of hexbl's threads and with the host runner above: every result has
 * nothing inverted, every position is the same bit for bit, and the runner was called. */
TEST(threads_same_result)
{
    double *ref = NULL;
    int calls = 0;
    for (int run = 0; run < 4; run++) {
        grid g;
        grid_make(&g, 16);
        for (int a = 0; a < 8; a++) {
            int i = 4 + 8 * (a & 1), j = 4 + 8 * (a >> 1 & 1), k = 4 + 8 * (a >> 2 & 1);
            double *p = g.xyz + 3 * gid(16, i, j, k);
            p[0] += 2.0 / 16;
            p[1] -= 1.5 / 16;
            p[2] += 1.0 / 16;
        }
        CHECK(count_inverted(&g) > 0);
        hbl_untangle_options o;
        hbl_untangle_default_options(&o);
        if (run < 3) o.parallel.threads = run + 1;
        else {
            o.parallel.run = backwards_runner;
            o.parallel.host = &calls;
        }
        hbl_untangle_result r;
        hbl_diag d = {0};
        CHECKF(hbl_untangle(g.np, g.xyz, g.fixed, g.nh, g.hv, NULL, &o, &r, &d) == HBL_OK, "%s",
               d.message);
        CHECK(count_inverted(&g) == 0);
        CHECKF(r.n_problems >= 8, "%lld problems: the cavities are not separate",
               (long long)r.n_problems);
        if (!ref) {
            ref = malloc(sizeof(double) * 3 * (size_t)g.np);
            memcpy(ref, g.xyz, sizeof(double) * 3 * (size_t)g.np);
        } else {
            CHECKF(memcmp(ref, g.xyz, sizeof(double) * 3 * (size_t)g.np) == 0,
                   "run %d (%s) moved the vertices differently", run,
                   run < 3 ? "threads" : "host runner");
        }
        grid_free(&g);
    }
    CHECK(calls >= 1);
    free(ref);
}

/* Targets on demand (hbl_untangle_options.target, what hbl_layer_geometry uses so that no
 * [24 n_hexes] array is held) give the positions and figures of the same diagonal targets
 * given as ref with ref_diagonal, bit for bit, with 1 and 2 threads (the callback is then
 * called from the cavities' threads); each hex's targets are asked for at least once per
 * problem that holds it, never for a hex out of range. */
typedef struct diag_src {
    const double *diag; /* [24 n_hexes] */
    int64_t nh;
    int bad;            /* a hex id out of range was asked for */
} diag_src;

static void diag_target(void *user, int64_t h, double out[24])
{
    diag_src *S = user;
    if (h < 0 || h >= S->nh) {
        S->bad = 1; /* (a data race on a flag that must stay 0) */
        memset(out, 0, 24 * sizeof(double));
        return;
    }
    memcpy(out, S->diag + 24 * h, 24 * sizeof(double));
}

TEST(target_callback_same_as_array)
{
    for (int threads = 1; threads <= 2; threads++) {
        grid a, b;
        grid_make(&a, 12);
        grid_make(&b, 12);
        grid_perturb(&a, 0.45, 7);
        grid_perturb(&b, 0.45, 7);
        CHECK(count_inverted(&a) > 0);
        double *diag = malloc(sizeof(double) * 24 * (size_t)a.nh);
        uint64_t seed = 11;
        for (int64_t i = 0; i < 24 * a.nh; i++) diag[i] = (1 + 0.3 * rng_uniform(&seed)) / 12;
        hbl_untangle_options o;
        hbl_untangle_default_options(&o);
        o.parallel.threads = threads;
        o.ref_diagonal = 1;
        hbl_untangle_result ra, rb;
        hbl_diag d = {0};
        CHECKF(hbl_untangle(a.np, a.xyz, a.fixed, a.nh, a.hv, diag, &o, &ra, &d) == HBL_OK, "%s",
               d.message);
        diag_src S = {diag, b.nh, 0};
        o.ref_diagonal = 0;
        o.target = diag_target;
        o.target_user = &S;
        CHECKF(hbl_untangle(b.np, b.xyz, b.fixed, b.nh, b.hv, NULL, &o, &rb, &d) == HBL_OK, "%s",
               d.message);
        CHECK(!S.bad);
        CHECKF(memcmp(a.xyz, b.xyz, sizeof(double) * 3 * (size_t)a.np) == 0,
               "threads %d: the callback's targets moved the vertices differently", threads);
        CHECK(ra.n_problems == rb.n_problems && ra.evaluations == rb.evaluations &&
              ra.min_sj_after == rb.min_sj_after && ra.inverted_after == 0);
        free(diag);
        grid_free(&a);
        grid_free(&b);
    }
}

/* The sweeps over every hex (seeds, inverted counts, minima, hbli_untangle_has_work) in
 * pieces: on a 24^3 grid (13824 hexes, four pieces) with eight tangles and the low-quality
 * threshold of the smoothing, 1 and 3 threads and the backwards runner give the same
 * figures and the same positions bit for bit. */
TEST(threads_same_sweeps)
{
    double *ref = NULL;
    hbl_untangle_result r0;
    int calls = 0;
    memset(&r0, 0, sizeof r0);
    for (int run = 0; run < 3; run++) {
        grid g;
        grid_make(&g, 24);
        for (int a = 0; a < 8; a++) {
            int i = 6 + 12 * (a & 1), j = 6 + 12 * (a >> 1 & 1), k = 6 + 12 * (a >> 2 & 1);
            double *p = g.xyz + 3 * gid(24, i, j, k);
            p[0] += 2.0 / 24;
            p[1] -= 1.5 / 24;
            p[2] += 1.0 / 24;
        }
        hbl_untangle_options o;
        hbl_untangle_default_options(&o);
        o.sj_threshold = 0.5;
        if (run < 2) o.parallel.threads = run == 0 ? 1 : 3;
        else {
            o.parallel.run = backwards_runner;
            o.parallel.host = &calls;
        }
        CHECK(hbli_untangle_has_work(g.np, g.xyz, g.fixed, g.nh, g.hv, NULL, 0.5, &o.parallel));
        hbl_untangle_result r;
        hbl_diag d = {0};
        CHECKF(hbl_untangle(g.np, g.xyz, g.fixed, g.nh, g.hv, NULL, &o, &r, &d) == HBL_OK, "%s",
               d.message);
        CHECK(r.inverted_before > 0 && r.inverted_after == 0);
        /* nothing below 0 is left: no work at threshold 0 (the whole sweep, every piece) */
        CHECK(!hbli_untangle_has_work(g.np, g.xyz, g.fixed, g.nh, g.hv, NULL, 0, &o.parallel));
        if (!ref) {
            ref = malloc(sizeof(double) * 3 * (size_t)g.np);
            memcpy(ref, g.xyz, sizeof(double) * 3 * (size_t)g.np);
            r0 = r;
        } else {
            CHECKF(memcmp(ref, g.xyz, sizeof(double) * 3 * (size_t)g.np) == 0,
                   "run %d moved the vertices differently", run);
            CHECK(r.inverted_before == r0.inverted_before && r.inverted_after == r0.inverted_after);
            CHECK(r.inverted_locked == r0.inverted_locked && r.rounds == r0.rounds);
            CHECK(!memcmp(&r.min_sj_before, &r0.min_sj_before, sizeof(double)));
            CHECK(!memcmp(&r.min_sj_after, &r0.min_sj_after, sizeof(double)));
            CHECK(r.n_problems == r0.n_problems && r.evaluations == r0.evaluations);
        }
        grid_free(&g);
    }
    CHECK(calls >= 3);
    free(ref);
}

/* One problem large enough (the twisted 16^3 grid: its cavities hold 76 % of its 4096
 * hexes, above the 512 from which a problem's energy is evaluated in pieces on the
 * run's threads) untangled with 1 and 3 threads and with the backwards host runner: the
 * positions are the same bit for bit (the pieces' sums are made in hex order), and the
 * runner was called for the evaluations, not only for the sweeps. */
TEST(threads_same_large_problem)
{
    double *ref = NULL;
    for (int run = 0; run < 3; run++) {
        grid g;
        grid_twist_shared(&g, 16);
        hbl_untangle_options o;
        hbl_untangle_default_options(&o);
        o.whole_fraction = 0.9;
        int calls = 0;
        if (run == 1) o.parallel.threads = 3;
        if (run == 2) {
            o.parallel.run = backwards_runner;
            o.parallel.host = &calls;
        }
        hbl_untangle_result r;
        hbl_diag d = {0};
        CHECKF(hbl_untangle(g.np, g.xyz, g.fixed, g.nh, g.hv, NULL, &o, &r, &d) == HBL_OK, "%s",
               d.message);
        CHECK(r.inverted_after == 0);
        if (run == 2)
            CHECKF(calls > r.evaluations / 2, "%d runner calls for %lld evaluations: the large "
                   "problem was not evaluated in pieces", calls, (long long)r.evaluations);
        if (!ref) {
            ref = malloc(sizeof(double) * 3 * (size_t)g.np);
            memcpy(ref, g.xyz, sizeof(double) * 3 * (size_t)g.np);
        } else {
            CHECKF(memcmp(ref, g.xyz, sizeof(double) * 3 * (size_t)g.np) == 0,
                   "run %d moved the vertices differently", run);
        }
        grid_free(&g);
    }
    free(ref);
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    RUN(chi_closed_forms);
    RUN(gradient_matches_finite_differences);
    RUN(lbfgs_finds_rosenbrock_minimum);
    RUN(lbfgs_preconditioner_is_used);
    RUN(untangles_perturbed_grid);
    RUN(untangles_perturbed_grid_whole_mesh);
    RUN(untangles_twisted_boundary);
    RUN(preconditioned_matches_plain);
    RUN(small_cavity_leaves_the_rest_alone);
    RUN(deterministic);
    RUN(targets_set_the_layer_thickness);
    RUN(untangles_with_nothing_fixed);
    RUN(reports_unrepairable_hex);
    RUN(budget_is_reported);
    RUN(rejects_bad_arguments);
    RUN(zero_volume_corner_is_inverted);
    RUN(bound_is_respected);
    RUN(bound_keeps_a_thin_layer_thin);
    RUN(time_limit_returns_promptly);
    RUN(twisted_grid_cavity_grows);
    RUN(twisted_grid_n34_n46);
    RUN(shared_n10_perturb);
    RUN(shared_n10_twist120);
    RUN(shared_n10_twist120_msh);
    RUN(shared_n10_optimiser_alone);
    RUN(shared_n22_perturb);
    RUN(shared_n22_collapse);
    RUN(shared_n22_twist120);
    RUN(threads_same_result);
    RUN(target_callback_same_as_array);
    RUN(threads_same_sweeps);
    RUN(threads_same_large_problem);
    TEST_MAIN_END();
}
