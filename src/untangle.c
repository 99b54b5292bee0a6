/*
 * untangle.c -- foldover-free untangling and smoothing of hex meshes (paper section 4.5:
 * "minimization of the Winslow functional with a special regularization for inverted
 * elements [Garanzha et al. 2021]", "small cavities are iteratively built around low
 * quality elements"). The method is the one of /work/shared/UNTANGLE.md:
 *
 *  - every hex gives its 8 corner tets; corner c has J = E S^-1 with E the three edges
 *    leaving c (the order of quality.c) and S the target edges of that corner;
 *  - energy sum_t w_t [(1-theta) |J|^2 / chi(D,eps)^(2/3) + theta (1+D^2) / chi(D,eps)],
 *    D = det J, chi(D,eps) = (D + sqrt(eps^2 + D^2)) / 2 (UNTANGLE.md 2);
 *  - eps decreased by the rule of the paper (UNTANGLE.md 3, rule A) capped by rule B
 *    (eps <= ~|D-|/5, the hybrid rule C), each fixed-eps problem minimised by L-BFGS
 *    (lbfgs.c) whose initial inverse Hessian is a weighted-Laplacian model of the
 *    energy's Hessian (corner-tet stiffness with chi frozen plus a part of the barrier's
 *    Gauss-Newton blocks), applied by a few block-Jacobi CG iterations;
 *  - problems are cavities: the bad hexes grown by k layers, one connected component at
 *    a time, everything outside locked; a cavity is given up only once its worst corner
 *    stops improving with eps near |D-|, then k grows, and the last resort is the whole
 *    mesh; a cavity whose harmonic positions (below) still leave a corner below -1/2 of
 *    its target is too small for its tangle and grows at once, unsolved (CAVITY_TOO_SMALL:
 *    on the twisted grid that wall cavity cost 17,111 L-BFGS iterations at n = 46);
 *  - a corner is inverted when its determinant is <= 0 (zero volume counts, as in
 *    quality.c): in the counts, the seeds and every validity test of the loop (D- > 0);
 *  - optionally a free vertex is held within a radius of an anchor (a penalty beyond the
 *    radius and a final projection, problem_bounds), e.g. to keep a thin layer thin;
 *  - a tangled problem may start from the harmonic positions of its free vertices (graph
 *    Laplacian of the hex edges solved by CG, the locked vertices as boundary values; the
 *    paper's placement uses Laplacian smoothing the same way), kept only when its energy
 *    is lower than that of the input positions.
 *
 * A problem owns all its arrays (no shared mutable state), so independent cavities could
 * be solved by different threads; here they run one after the other, in hex order, which
 * keeps the result deterministic.
 */
#include "hbl_internal.h"

#include <float.h>
#include <math.h>

void hbl_untangle_default_options(hbl_untangle_options *o)
{
    o->theta = 0.5;
    o->sj_threshold = 0.5;
    o->cavity_layers = 2;
    o->max_rounds = 8;
    o->max_outer = 100;
    o->cavity_outer = 40;
    o->eps0 = 1.0;
    o->whole_fraction = 0.5;
    o->harmonic_start = 1;
    o->max_inner = 1000;
    o->lbfgs_m = 5;
    o->inner_gtol = 1e-6;
    o->inner_ftol = 1e-7;
    o->outer_ftol = 1e-5;
    o->time_limit = 0;
    o->max_work = 0;
    o->precondition = 1;
    o->no_grow_unsolved = 0;
    o->anchor = NULL;
    o->radius = NULL;
    memset(&o->parallel, 0, sizeof o->parallel);
    o->fan_hexes = NULL;
    o->ref_diagonal = 0;
    o->target = NULL;
    o->target_user = NULL;
    /* 1e-6: ten times finer than the outer test (outer_ftol); at inner_ftol's 1e-7 the
     * last 11 of 27 L-BFGS iterations on the 262k-hex twisted grid (valid from the
     * harmonic start) gained 5e-6 of E and no min SJ */
    o->polish_ftol = 1e-6;
}

/* ---- the regularised determinant ---------------------------------------------------- */

/* chi(D, eps) = (D + sqrt(eps^2 + D^2)) / 2, for D <= 0 in the form without cancellation
 * eps^2 / (2 (sqrt(eps^2 + D^2) - D)). */
double hbli_chi(double D, double eps)
{
    double r = sqrt(eps * eps + D * D);
    return D > 0 ? 0.5 * (D + r) : eps * eps / (2.0 * (r - D));
}

/* d chi / dD = 1/2 + D / (2 sqrt(eps^2 + D^2)) = chi / sqrt(eps^2 + D^2). */
double hbli_chi_deriv(double D, double eps)
{
    return hbli_chi(D, eps) / sqrt(eps * eps + D * D);
}

/* ---- one problem: free vertices, the hexes around them, their targets --------------- */

typedef struct problem {
    const double *xyz;   /* global coordinates, read for the locked vertices */
    int64_t nf;          /* free vertices */
    int32_t *free_vtx;   /* [nf] global ids */
    int64_t nh;          /* hexes touching a free vertex */
    int32_t *hex;        /* [nh] global hex ids */
    int32_t *hv;         /* [8 nh] local free id >= 0, or ~global id of a locked vertex */
    uint8_t *active;     /* [nh] bit c: corner tet c has a free vertex */
    double *sinv;        /* [72 nh] S^-1 per corner (row-major), or NULL: */
    double *sdiag;       /* [24 nh] its diagonal when every other entry is +0 (diagonal
                            targets: a third of the memory, the same arithmetic through
                            corner_sinv), or NULL: sinv_scalar I when sinv is NULL too */
    double *w;           /* [8 nh] weights, or NULL: 1 */
    double sinv_scalar;
    double h;            /* length scale of the targets */
    double eps, theta;
    double dmin;         /* min det J over active corners at the last evaluation */
    int64_t nb;          /* free vertices with a bound (hbl_untangle_options anchor/radius) */
    int32_t *bvtx;       /* [nb] their local ids */
    double *bnd;         /* [5 nb] anchor x y z, radius r, stiffness k: k (d - r)^2 */
    /* the evaluation in pieces (eval_setup), for large problems when the run has threads */
    const hbl_parallel *par; /* NULL: the plain loop */
    double *hex_e;       /* [nh] each hex's energy at the evaluation */
    double *hex_g;       /* [24 nh] its gradient, by corner vertex */
    double *piece_dmin;  /* [pieces] */
    int64_t *fv_off;     /* [nf + 1] */
    int64_t *fv_ref;     /* offsets into hex_g of each free vertex's terms, by increasing hex */
} problem;

static void problem_free(problem *P)
{
    free(P->free_vtx);
    free(P->hex);
    free(P->hv);
    free(P->active);
    free(P->sinv);
    free(P->sdiag);
    free(P->w);
    free(P->bvtx);
    free(P->bnd);
    free(P->hex_e);
    free(P->hex_g);
    free(P->piece_dmin);
    free(P->fv_off);
    free(P->fv_ref);
    memset(P, 0, sizeof *P);
}

/* x^(-1/3) for x > 0: an exponent-thirds first guess from the bit pattern (relative
 * error < 3.5%) and four Newton steps y <- y (4 - x y^3) / 3 (error < 1e-15, measured
 * over 1e-30..1e30); libm's cbrt was a third of the energy's time. Outside the normal
 * range, cbrt. */
static inline double inv_cbrt(double x)
{
    if (!(x >= DBL_MIN && x <= DBL_MAX)) return 1.0 / cbrt(x);
    uint64_t i;
    double y;
    memcpy(&i, &x, sizeof i);
    i = UINT64_C(0x553EF0FF289DD796) - i / 3;
    memcpy(&y, &i, sizeof y);
    /* unrolled: the loop's counter was a fifth of this function's instructions */
    y = y * (4.0 - x * y * y * y) * (1.0 / 3.0);
    y = y * (4.0 - x * y * y * y) * (1.0 / 3.0);
    y = y * (4.0 - x * y * y * y) * (1.0 / 3.0);
    y = y * (4.0 - x * y * y * y) * (1.0 / 3.0);
    return y;
}

/* The corner terms of one hex in three passes, so that the long dependent chain of each
 * corner (determinant, root, division, cube root) overlaps with the seven others instead
 * of running one corner at a time (the energy was latency-bound): J, K = cof J, D, |J|^2
 * per corner; then chi, 1/chi, chi', chi^(-2/3) for all eight; then the gradients. */
typedef struct hex_terms {
    double J[8][3][3], K[8][3][3], D[8], fro[8];
} hex_terms;

static inline void corner_cofactors(hex_terms *T, int c)
{
    double(*J)[3] = T->J[c];
    double(*K)[3] = T->K[c];
    K[0][0] = J[1][1] * J[2][2] - J[1][2] * J[2][1];
    K[0][1] = J[1][2] * J[2][0] - J[1][0] * J[2][2];
    K[0][2] = J[1][0] * J[2][1] - J[1][1] * J[2][0];
    K[1][0] = J[2][1] * J[0][2] - J[2][2] * J[0][1];
    K[1][1] = J[2][2] * J[0][0] - J[2][0] * J[0][2];
    K[1][2] = J[2][0] * J[0][1] - J[2][1] * J[0][0];
    K[2][0] = J[0][1] * J[1][2] - J[0][2] * J[1][1];
    K[2][1] = J[0][2] * J[1][0] - J[0][0] * J[1][2];
    K[2][2] = J[0][0] * J[1][1] - J[0][1] * J[1][0];
    T->D[c] = J[0][0] * K[0][0] + J[0][1] * K[0][1] + J[0][2] * K[0][2];
    double fro = 0;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) fro += J[i][j] * J[i][j];
    T->fro[c] = fro;
}

/* E/dJ of the eight corners (rows d) into G, weights w; returns their energy. With cube
 * targets T holds the raw edges (J = sc T->J): D and |J|^2 arrive scaled (sc^3, sc^2),
 * and G is dE/d(edges) = sc dE/dJ = (a sc^2) T->J + (b sc^3) T->K, so no corner needs its
 * J scaled and unscaled again; with general targets gs = ks = 1 and G = dE/dJ. Corners
 * not in act get no G. */
static double hex_corner_energy(hex_terms *T, unsigned act, double eps, double theta,
                                const double *w, double gs, double ks, double G[8][3][3],
                                double *dmin)
{
    const double e2 = eps * eps, ie2 = 1.0 / e2;
    double ic2[8], ichi[8], chip[8];
    for (int c = 0; c < 8; c++) {
        double D = T->D[c];
        double r = sqrt(e2 + D * D);
        /* chi = (D + r)/2 for D > 0, else via 1/chi = 2 (r - D) / eps^2 (no cancellation);
         * 1/a and 1/r from the one division 1/(a r) (a r >= eps^2 / 2 > 0: eps >= 1e-10) */
        double a = D > 0 ? 0.5 * (D + r) : 2.0 * (r - D) * ie2;
        double q = 1.0 / (a * r);
        double b = r * q;
        double chi = D > 0 ? a : b;
        ichi[c] = D > 0 ? b : a;
        chip[c] = chi * (a * q);
        double y = inv_cbrt(chi);
        ic2[c] = y * y; /* chi^(-2/3) */
    }
    double E = 0, dm = *dmin;
    for (int c = 0; c < 8; c++) {
        if (!(act & (1u << c))) continue;
        double D = T->D[c], wc = w ? w[c] : 1.0;
        double f = T->fro[c] * ic2[c], g = (1.0 + D * D) * ichi[c];
        double a = gs * wc * (1 - theta) * 2.0 * ic2[c];
        double b = ks * wc * ichi[c] *
                   ((1 - theta) * (-2.0 / 3.0) * f * chip[c] + theta * (2.0 * D - g * chip[c]));
        const double *Jc = &T->J[c][0][0], *Kc = &T->K[c][0][0];
        double *Gc = &G[c][0][0];
        for (int i = 0; i < 9; i++) Gc[i] = a * Jc[i] + b * Kc[i];
        E += wc * ((1 - theta) * f + theta * g);
        if (D < dm) dm = D;
    }
    *dmin = dm;
    return E;
}

/* The corners of hbli_hex_corner (quality.c) as literal indices, so that after inlining
 * every access below is a fixed offset (through the table, the index loads and loop
 * counters were most of the energy's instructions). */
#define HEX_CORNERS(X)                                                                   \
    X(0, 1, 3, 4) X(1, 2, 0, 5) X(2, 3, 1, 6) X(3, 0, 2, 7) X(4, 7, 5, 0) X(5, 4, 6, 1)    \
        X(6, 5, 7, 2) X(7, 6, 4, 3)

/* Em[i][k] = coordinate i of the edge from corner c to its k-th neighbour (a, b, d). */
static inline void corner_edges3(const double p[8][3], int c, int a, int b, int d,
                                 double Em[3][3])
{
    for (int i = 0; i < 3; i++) {
        Em[i][0] = p[a][i] - p[c][i];
        Em[i][1] = p[b][i] - p[c][i];
        Em[i][2] = p[d][i] - p[c][i];
    }
}

/* dE/dEm (Gd[i][k]) to the corner's vertices: edge k's to its far end, minus the sum to c. */
static inline void corner_scatter(double gl[8][3], int c, int a, int b, int d,
                                  const double Gd[3][3])
{
    for (int i = 0; i < 3; i++) {
        gl[a][i] += Gd[i][0];
        gl[b][i] += Gd[i][1];
        gl[d][i] += Gd[i][2];
        gl[c][i] -= Gd[i][0] + Gd[i][1] + Gd[i][2];
    }
}

/* The bound of hbl_untangle_options (anchor, radius): k (d - r)^2 for a free vertex at
 * distance d > r from its anchor, 0 inside the ball, added to E and its gradient. */
static double bound_energy(const problem *P, const double *x, double *grad)
{
    double E = 0;
    for (int64_t b = 0; b < P->nb; b++) {
        const double *B = P->bnd + 5 * b;
        const double *p = x + 3 * (int64_t)P->bvtx[b];
        double u[3] = {p[0] - B[0], p[1] - B[1], p[2] - B[2]};
        double dist = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
        if (!(dist > B[3])) continue;
        double t = dist - B[3], a = 2.0 * B[4] * t / dist;
        E += B[4] * t * t;
        double *g = grad + 3 * (int64_t)P->bvtx[b];
        g[0] += a * u[0];
        g[1] += a * u[1];
        g[2] += a * u[2];
    }
    return E;
}

/* The problem has targets (S^-1 per corner, full or diagonal), not the scaled identity. */
static int has_targets(const problem *P)
{
    return P->sinv != NULL || P->sdiag != NULL;
}

/* S^-1 of hex h's corner c (has_targets): the full matrix, or the diagonal one written out
 * into buf with the +0 entries its full inverse has, so that every product and sum is the
 * one of the full storage, bit for bit. */
static inline const double *corner_sinv(const problem *P, int64_t h, int c, double buf[9])
{
    if (P->sinv) return P->sinv + 72 * h + 9 * c;
    const double *g = P->sdiag + 24 * h + 3 * c;
    buf[0] = g[0], buf[1] = 0, buf[2] = 0;
    buf[3] = 0, buf[4] = g[1], buf[5] = 0;
    buf[6] = 0, buf[7] = 0, buf[8] = g[2];
    return buf;
}

/* One hex's energy at x and its gradient gl by corner; *dmin lowered to its smallest
 * active corner determinant. */
static inline double hex_energy(const problem *P, const double *x, int64_t h, double gl[8][3],
                                double *dmin)
{
    /* locals: the gradient stores could otherwise alias them */
    const double eps = P->eps, theta = P->theta, sc = P->sinv_scalar;
    const double *wt = P->w, *xyz = P->xyz;
    const int general = has_targets(P);
    const double gs = general ? 1.0 : sc * sc, ks = general ? 1.0 : sc * sc * sc;
    const int32_t *v = P->hv + 8 * h;
    hex_terms T;
    double G[8][3][3], p[8][3];
    for (int i = 0; i < 8; i++) {
        const double *s = v[i] >= 0 ? x + 3 * (int64_t)v[i] : xyz + 3 * (int64_t)~v[i];
        p[i][0] = s[0];
        p[i][1] = s[1];
        p[i][2] = s[2];
        gl[i][0] = gl[i][1] = gl[i][2] = 0;
    }
    unsigned act = P->active[h];
#define EDGES(c, a, b, d) corner_edges3((const double(*)[3])p, c, a, b, d, T.J[c]);
    HEX_CORNERS(EDGES)
#undef EDGES
    double buf[9];
    if (general) {
        /* J = Em S^-1 */
        for (int c = 0; c < 8; c++) {
            const double *Si = corner_sinv(P, h, c, buf);
            double Em[3][3];
            memcpy(Em, T.J[c], sizeof Em);
            for (int i = 0; i < 3; i++)
                for (int j = 0; j < 3; j++)
                    T.J[c][i][j] = Em[i][0] * Si[j] + Em[i][1] * Si[3 + j] + Em[i][2] * Si[6 + j];
        }
    }
    for (int c = 0; c < 8; c++) corner_cofactors(&T, c);
    if (!general) {
        const double s2 = sc * sc, s3 = s2 * sc;
        for (int c = 0; c < 8; c++) {
            T.D[c] *= s3;
            T.fro[c] *= s2;
        }
    }
    double e = hex_corner_energy(&T, act, eps, theta, wt ? wt + 8 * h : NULL, gs, ks, G, dmin);
    if (general) {
        /* dE/dEm = G S^-T, in place */
        for (int c = 0; c < 8; c++) {
            if (!(act & (1u << c))) continue;
            const double *Si = corner_sinv(P, h, c, buf);
            double Gc[3][3];
            memcpy(Gc, G[c], sizeof Gc);
            for (int k = 0; k < 3; k++)
                for (int i = 0; i < 3; i++)
                    G[c][i][k] = Gc[i][0] * Si[3 * k] + Gc[i][1] * Si[3 * k + 1] +
                                 Gc[i][2] * Si[3 * k + 2];
        }
    }
#define SCATTER(c, a, b, d) \
    if (act & (1u << c)) corner_scatter(gl, c, a, b, d, (const double(*)[3])G[c]);
    HEX_CORNERS(SCATTER)
#undef SCATTER
    return e;
}

/* Problems with at least EVAL_PAR_HEXES hexes evaluate in pieces of EVAL_PIECE hexes on
 * the run's threads when it has some: one cavity of gmshbench_crankshaft's first pass
 * (5689 of its 17789 hexes) took 3.7 of its 4.3 s round alone. Each piece writes its
 * hexes' energies and gradients apart; the sums are then made in hex order, the very
 * additions of the plain loop, so E and its gradient are the same bits for any thread
 * count. From 512 hexes (a thread start per evaluation is then under a tenth of it):
 * mambo_S24's rounds often hold a single cavity of 600 to 1200 hexes (2 threads: 37.1 ->
 * 34.9 s against 2048). */
#define EVAL_PAR_HEXES 512
#define EVAL_PIECE 256

typedef struct eval_job {
    problem *P;
    const double *x;
} eval_job;

static void eval_piece(void *user, int64_t k)
{
    eval_job *J = user;
    problem *P = J->P;
    int64_t a = k * EVAL_PIECE, b = a + EVAL_PIECE < P->nh ? a + EVAL_PIECE : P->nh;
    double dmin = DBL_MAX;
    for (int64_t h = a; h < b; h++)
        P->hex_e[h] = hex_energy(P, J->x, h, (double(*)[3])(P->hex_g + 24 * h), &dmin);
    P->piece_dmin[k] = dmin;
}

/* The pieces' arrays and each free vertex's terms (by increasing hex, as the plain loop
 * adds them); P->par stays NULL (the plain loop) when small, single-threaded or out of
 * memory. */
static void eval_setup(problem *P, const hbl_parallel *par)
{
    if (!hbli_parallel_active(par) || P->nh < EVAL_PAR_HEXES) return;
    int64_t np = (P->nh + EVAL_PIECE - 1) / EVAL_PIECE;
    P->hex_e = hbli_malloc((size_t)P->nh, sizeof(double));
    P->hex_g = hbli_malloc((size_t)P->nh * 24, sizeof(double));
    P->piece_dmin = hbli_malloc((size_t)np, sizeof(double));
    P->fv_off = hbli_calloc((size_t)P->nf + 1, sizeof(int64_t));
    if (!P->hex_e || !P->hex_g || !P->piece_dmin || !P->fv_off) return;
    for (int64_t j = 0; j < 8 * P->nh; j++)
        if (P->hv[j] >= 0) P->fv_off[P->hv[j] + 1]++;
    for (int64_t i = 0; i < P->nf; i++) P->fv_off[i + 1] += P->fv_off[i];
    P->fv_ref = hbli_malloc((size_t)P->fv_off[P->nf] + 1, sizeof(int64_t));
    int64_t *at = hbli_malloc((size_t)P->nf + 1, sizeof(int64_t));
    if (P->fv_ref && at) {
        memcpy(at, P->fv_off, sizeof(int64_t) * (size_t)P->nf);
        for (int64_t j = 0; j < 8 * P->nh; j++)
            if (P->hv[j] >= 0) P->fv_ref[at[P->hv[j]]++] = 3 * j;
        P->par = par;
    }
    free(at);
}

/* E(x) and its gradient over the free coordinates x [3 nf] (hbli_fg_fn). */
static double problem_energy(void *user, const double *x, double *grad)
{
    problem *P = user;
    double E = 0, dmin = DBL_MAX;
    if (P->par) {
        eval_job J = {P, x};
        int64_t np = (P->nh + EVAL_PIECE - 1) / EVAL_PIECE;
        hbli_parallel_for(P->par, np, eval_piece, &J);
        for (int64_t h = 0; h < P->nh; h++) E += P->hex_e[h];
        for (int64_t k = 0; k < np; k++)
            if (P->piece_dmin[k] < dmin) dmin = P->piece_dmin[k];
        const double *hg = P->hex_g;
        for (int64_t i = 0; i < P->nf; i++) {
            double g0 = 0, g1 = 0, g2 = 0;
            for (int64_t r = P->fv_off[i]; r < P->fv_off[i + 1]; r++) {
                const double *t = hg + P->fv_ref[r];
                g0 += t[0];
                g1 += t[1];
                g2 += t[2];
            }
            grad[3 * i] = g0;
            grad[3 * i + 1] = g1;
            grad[3 * i + 2] = g2;
        }
    } else {
        memset(grad, 0, sizeof(double) * 3 * (size_t)P->nf);
        const int32_t *hv = P->hv;
        for (int64_t h = 0; h < P->nh; h++) {
            const int32_t *v = hv + 8 * h;
            double gl[8][3];
            E += hex_energy(P, x, h, gl, &dmin);
            for (int i = 0; i < 8; i++)
                if (v[i] >= 0) {
                    double *gd = grad + 3 * (int64_t)v[i];
                    gd[0] += gl[i][0];
                    gd[1] += gl[i][1];
                    gd[2] += gl[i][2];
                }
        }
    }
    P->dmin = dmin;
    return E + bound_energy(P, x, grad);
}

/* Signed volume of a hex with bilinear faces by the divergence theorem from origin o,
 * each face split both ways and averaged so that a face shared by two hexes contributes
 * exactly opposite amounts: the total over a set of hexes depends only on its boundary. */
static double hex_volume(const double p[8][3], const double o[3])
{
    static const int8_t F[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4},
                                   {1, 2, 6, 5}, {2, 3, 7, 6}, {3, 0, 4, 7}};
    double v = 0;
    for (int f = 0; f < 6; f++) {
        double q[4][3];
        for (int i = 0; i < 4; i++)
            for (int k = 0; k < 3; k++) q[i][k] = p[F[f][i]][k] - o[k];
        for (int t = 0; t < 4; t++) { /* triangles (t, t+1, t+2) of both splits */
            const double *a = q[t], *b = q[(t + 1) & 3], *c = q[(t + 2) & 3];
            v += a[0] * (b[1] * c[2] - b[2] * c[1]) + a[1] * (b[2] * c[0] - b[0] * c[2]) +
                 a[2] * (b[0] * c[1] - b[1] * c[0]);
        }
    }
    return v / 12.0; /* 1/6 per tet, 1/2 for the two splits */
}

/* Target: inverse of the corner's target edge matrix and its volume. */
/* Every off-diagonal entry of Si is +0 (a positive diagonal target's inverse has them). */
static int plain_diagonal(const double Si[9])
{
    for (int k = 0; k < 9; k++)
        if (k % 4 && (Si[k] != 0 || signbit(Si[k]))) return 0;
    return 1;
}

/* From diagonal to full storage, the first n corners (by 8 hex + corner) written. 0, or
 * -1 out of memory. */
static int widen_targets(problem *P, int64_t n)
{
    P->sinv = hbli_malloc((size_t)(72 * P->nh), sizeof(double));
    if (!P->sinv) return -1;
    for (int64_t i = 0; i < n; i++) {
        double *S = P->sinv + 9 * i;
        const double *g = P->sdiag + 3 * i;
        for (int k = 0; k < 9; k++) S[k] = k % 4 ? 0 : g[k / 4];
    }
    free(P->sdiag);
    P->sdiag = NULL;
    return 0;
}

static int target_inverse(const double *t, double Si[9], double *det)
{
    /* S[i][k] = t[3k + i]: columns are the target edges */
    double S[3][3];
    for (int k = 0; k < 3; k++)
        for (int i = 0; i < 3; i++) S[i][k] = t[3 * k + i];
    double c00 = S[1][1] * S[2][2] - S[1][2] * S[2][1];
    double c01 = S[1][2] * S[2][0] - S[1][0] * S[2][2];
    double c02 = S[1][0] * S[2][1] - S[1][1] * S[2][0];
    double dt = S[0][0] * c00 + S[0][1] * c01 + S[0][2] * c02;
    if (!(dt > 0) || !isfinite(dt)) return -1;
    Si[0] = c00 / dt;
    Si[3] = c01 / dt;
    Si[6] = c02 / dt;
    Si[1] = (S[0][2] * S[2][1] - S[0][1] * S[2][2]) / dt;
    Si[4] = (S[0][0] * S[2][2] - S[0][2] * S[2][0]) / dt;
    Si[7] = (S[0][1] * S[2][0] - S[0][0] * S[2][1]) / dt;
    Si[2] = (S[0][1] * S[1][2] - S[0][2] * S[1][1]) / dt;
    Si[5] = (S[0][2] * S[1][0] - S[0][0] * S[1][2]) / dt;
    Si[8] = (S[0][0] * S[1][1] - S[0][1] * S[1][0]) / dt;
    *det = dt;
    return 0;
}

/* ---- the mesh: vertex-to-hex adjacency and per-hex state ----------------------------- */

typedef struct mesh {
    int64_t np, nh;
    double *xyz;
    const uint8_t *fixed;
    const int32_t *hv;
    const double *ref;
    int64_t *vh_off; /* [np+1] */
    int32_t *vh;     /* [8 nh] hexes around each vertex */
    const double *anchor, *radius; /* the bound of hbl_untangle_options, or NULL */
    const uint8_t *fan;            /* hbl_untangle_options.fan_hexes, or NULL */
    int ref_diag;                  /* hbl_untangle_options.ref_diagonal */
    const hbl_parallel *par;       /* the per-hex sweeps' runner (sweep), or NULL */
    void (*target)(void *user, int64_t hex, double diag[24]); /* the options' on demand */
    void *target_user;
} mesh;

static int is_fixed(const mesh *M, int32_t v) { return M->fixed && M->fixed[v]; }

static hbl_status build_adjacency(mesh *M, hbl_diag *d)
{
    M->vh_off = hbli_calloc((size_t)M->np + 1, sizeof(int64_t));
    M->vh = hbli_malloc((size_t)(8 * M->nh), sizeof(int32_t));
    if (!M->vh_off || !M->vh) return hbli_nomem(d, "vertex-to-hex adjacency");
    for (int64_t i = 0; i < 8 * M->nh; i++) M->vh_off[M->hv[i] + 1]++;
    for (int64_t v = 0; v < M->np; v++) M->vh_off[v + 1] += M->vh_off[v];
    int64_t *pos = hbli_malloc((size_t)M->np + 1, sizeof(int64_t));
    if (!pos) return hbli_nomem(d, "vertex-to-hex adjacency");
    memcpy(pos, M->vh_off, sizeof(int64_t) * ((size_t)M->np + 1));
    for (int64_t h = 0; h < M->nh; h++)
        for (int i = 0; i < 8; i++) {
            int32_t v = M->hv[8 * h + i];
            /* a vertex repeated in one hex is listed once */
            int dup = 0;
            for (int j = 0; j < i; j++) dup |= M->hv[8 * h + j] == v;
            if (!dup) M->vh[pos[v]++] = (int32_t)h;
        }
    /* close the gaps left by repeated vertices: keep offsets exact */
    int64_t w = 0;
    for (int64_t v = 0; v < M->np; v++) {
        int64_t b = M->vh_off[v], e = pos[v];
        M->vh_off[v] = w;
        for (int64_t k = b; k < e; k++) M->vh[w++] = M->vh[k];
    }
    M->vh_off[M->np] = w;
    free(pos);
    return HBL_OK;
}

static void hex_points(const mesh *M, int64_t h, double p[8][3])
{
    hbli_hex_gather(M->xyz, M->hv + 8 * h, p);
}

/* Bit c set: corner c has det <= 0. Bit 8 + c: and that corner's 4 vertices are fixed. */
static unsigned hex_inversion(const mesh *M, int64_t h)
{
    double p[8][3], det[8];
    hex_points(M, h, p);
    hbl_hex_corner_dets((const double(*)[3])p, det);
    unsigned bits = 0;
    const int32_t *v = M->hv + 8 * h;
    for (int c = 0; c < 8; c++) {
        if (det[c] > 0) continue;
        bits |= 1u << c;
        const int8_t *cn = hbli_hex_corner[c];
        if (is_fixed(M, v[cn[0]]) && is_fixed(M, v[cn[1]]) && is_fixed(M, v[cn[2]]) &&
            is_fixed(M, v[cn[3]]))
            bits |= 1u << (8 + c);
    }
    return bits;
}

/* An inverted hex some motion could repair: one of its inverted corners has a free vertex. */
static int repairable(unsigned bits) { return (bits & 0xFFu & ~(bits >> 8)) != 0; }

static double hex_sj(const mesh *M, int64_t h)
{
    double p[8][3];
    hex_points(M, h, p);
    return hbl_hex_scaled_jacobian((const double(*)[3])p);
}

/* Below this bound on its scaled Jacobian a poor hex of a fan (fan_hexes) is not worth
 * smoothing: a sliver of a fan of 2000 faces (wall corners of 0.2 degrees) stays below it
 * whatever the free nodes do, and smoothing 8000 of them took the whole geometry budget
 * (no progress). Elsewhere such hexes still seed cavities: on mambo_S9 their smoothing
 * helps the hexes around them. */
#define FIXED_SJ_HOPELESS 0.01

/* The least sine of the angle between two edges from a fixed corner to fixed nodes: the
 * scaled Jacobian of that corner (det / product of the edge lengths) is at most it, so the
 * hex's is too, wherever its free nodes go. 1 when no corner has two fixed edges. */
static double fixed_angle_bound(const mesh *M, int64_t h, const double p[8][3])
{
    const int32_t *v = M->hv + 8 * h;
    double bound = 1;
    for (int c = 0; c < 8; c++) {
        if (!is_fixed(M, v[c])) continue;
        const int8_t *cn = hbli_hex_corner[c];
        for (int i = 1; i < 4; i++)
            for (int j = i + 1; j < 4; j++) {
                if (!is_fixed(M, v[cn[i]]) || !is_fixed(M, v[cn[j]])) continue;
                double a[3], b[3], x[3];
                hbli_sub3(p[cn[i]], p[c], a);
                hbli_sub3(p[cn[j]], p[c], b);
                hbli_cross3(a, b, x);
                double la = sqrt(hbli_dot3(a, a)), lb = sqrt(hbli_dot3(b, b));
                double sn = la > 0 && lb > 0 ? sqrt(hbli_dot3(x, x)) / (la * lb) : 0;
                bound = sn < bound ? sn : bound;
            }
    }
    return bound;
}

/* A hex worth a cavity: inverted with a repairable corner, or below the quality
 * threshold with a free vertex at its worst corner (else no motion can improve it). */
static int needs_work(const mesh *M, int64_t h, double sj_threshold)
{
    unsigned b = hex_inversion(M, h);
    if (b) return repairable(b);
    double p[8][3], det[8];
    hex_points(M, h, p);
    if (hbl_hex_scaled_jacobian((const double(*)[3])p) >= sj_threshold) return 0;
    hbl_hex_corner_dets((const double(*)[3])p, det);
    int worst = 0;
    double q = DBL_MAX;
    for (int c = 0; c < 8; c++) {
        const int8_t *cn = hbli_hex_corner[c];
        double l = 1;
        for (int k = 1; k < 4; k++) {
            const double *a = p[c], *e = p[cn[k]];
            l *= sqrt((a[0] - e[0]) * (a[0] - e[0]) + (a[1] - e[1]) * (a[1] - e[1]) +
                      (a[2] - e[2]) * (a[2] - e[2]));
        }
        double sj = l > 0 ? det[c] / l : -1;
        if (sj < q) {
            q = sj;
            worst = c;
        }
    }
    const int32_t *v = M->hv + 8 * h;
    if (M->fan && M->fan[h] && fixed_angle_bound(M, h, (const double(*)[3])p) < FIXED_SJ_HOPELESS)
        return 0;
    const int8_t *cn = hbli_hex_corner[worst];
    for (int k = 0; k < 4; k++)
        if (!is_fixed(M, v[cn[k]])) return 1;
    return 0;
}

/* ---- sweeps over every hex, in pieces through M->par (issue 13) ------------------------
 * Fixed pieces of SWEEP_CHUNK hexes (a split of the input only); each piece writes its
 * hexes' marks and its own partial counts and minimum, which are then combined in piece
 * order: integer sums do not depend on the order, and the first strict minimum of the
 * pieces' first strict minima is the first strict minimum of the whole sweep, so every
 * figure is the plain loop's bit for bit whatever the runner or the thread count. */

#define SWEEP_CHUNK 4096
#define SWEEP_BATCH 16 /* pieces per step of the search for any work (stops early) */

enum { SWEEP_SEEDS, SWEEP_MEASURE, SWEEP_INVERTED, SWEEP_ANY };

typedef struct sweep {
    const mesh *M;
    int kind;
    double sj_threshold;
    uint8_t *mark;                /* SWEEP_SEEDS: [nh] */
    int64_t first;                /* first piece of this step (SWEEP_ANY) */
    int64_t *count, *locked;      /* [pieces] */
    double *min_sj;               /* [pieces] */
} sweep;

static void sweep_piece(void *user, int64_t i)
{
    sweep *S = user;
    const mesh *M = S->M;
    int64_t k = S->first + i, h0 = k * SWEEP_CHUNK;
    int64_t h1 = h0 + SWEEP_CHUNK < M->nh ? h0 + SWEEP_CHUNK : M->nh;
    int64_t n = 0, nl = 0;
    double mn = 1.0;
    for (int64_t h = h0; h < h1; h++) {
        if (S->kind == SWEEP_SEEDS) {
            S->mark[h] = (uint8_t)needs_work(M, h, S->sj_threshold);
            n += S->mark[h];
        } else if (S->kind == SWEEP_ANY) {
            if (needs_work(M, h, S->sj_threshold)) {
                n = 1;
                break;
            }
        } else {
            unsigned b = hex_inversion(M, h);
            n += b != 0;
            if (S->kind == SWEEP_INVERTED) continue;
            nl += b && !repairable(b);
            double q = hex_sj(M, h);
            if (q < mn) mn = q;
        }
    }
    S->count[k] = n;
    S->locked[k] = nl;
    S->min_sj[k] = mn;
}

/* One sweep of kind over M's hexes; its count (inverted, seeds, 1 when some hex needs
 * work); *locked, *min_sj for SWEEP_MEASURE. -1 out of memory (then the caller's plain
 * loop runs). */
static int64_t sweep_run(const mesh *M, int kind, double sj_threshold, uint8_t *mark,
                         int64_t *locked, double *min_sj)
{
    int64_t np = (M->nh + SWEEP_CHUNK - 1) / SWEEP_CHUNK;
    if (!hbli_parallel_active(M->par) || np < 2) return -1;
    sweep S = {M, kind, sj_threshold, mark, 0, NULL, NULL, NULL};
    S.count = hbli_malloc((size_t)np, sizeof(int64_t));
    S.locked = hbli_malloc((size_t)np, sizeof(int64_t));
    S.min_sj = hbli_malloc((size_t)np, sizeof(double));
    int64_t n = -1;
    if (S.count && S.locked && S.min_sj) {
        n = 0;
        if (kind == SWEEP_ANY) {
            for (S.first = 0; S.first < np && !n; S.first += SWEEP_BATCH) {
                int64_t m = np - S.first < SWEEP_BATCH ? np - S.first : SWEEP_BATCH;
                hbli_parallel_for(M->par, m, sweep_piece, &S);
                for (int64_t k = S.first; k < S.first + m; k++) n |= S.count[k];
            }
        } else {
            hbli_parallel_for(M->par, np, sweep_piece, &S);
            int64_t nl = 0;
            double mn = 1.0;
            for (int64_t k = 0; k < np; k++) {
                n += S.count[k];
                nl += S.locked[k];
                if (S.min_sj[k] < mn) mn = S.min_sj[k];
            }
            if (locked) *locked = nl;
            if (min_sj) *min_sj = mn;
        }
    }
    free(S.count);
    free(S.locked);
    free(S.min_sj);
    return n;
}

/* Some hex of hv[8 nh] needs work (the seeds of hbl_untangle with these options, at the
 * given positions): without any, hbl_untangle moves nothing and never reads its targets. */
int hbli_untangle_has_work(int64_t n_points, const double *xyz, const uint8_t *fixed,
                           int64_t n_hexes, const int32_t *hex_vtx, const uint8_t *fan,
                           double sj_threshold, const hbl_parallel *par)
{
    mesh M = {n_points, n_hexes, (double *)(uintptr_t)xyz, fixed, hex_vtx, NULL, NULL, NULL,
              NULL, NULL, fan, 0, par, NULL, NULL};
    int64_t any = sweep_run(&M, SWEEP_ANY, sj_threshold, NULL, NULL, NULL);
    if (any >= 0) return any > 0;
    for (int64_t h = 0; h < n_hexes; h++)
        if (needs_work(&M, h, sj_threshold)) return 1;
    return 0;
}

/* Mark the hexes that need work; returns how many. */
static int64_t mark_seeds(const mesh *M, uint8_t *mark, double sj_threshold)
{
    int64_t n = sweep_run(M, SWEEP_SEEDS, sj_threshold, mark, NULL, NULL);
    if (n >= 0) return n;
    n = 0;
    for (int64_t h = 0; h < M->nh; h++) {
        mark[h] = (uint8_t)needs_work(M, h, sj_threshold);
        n += mark[h];
    }
    return n;
}

/* ---- building one problem from a set of hexes ---------------------------------------- */

/* Work arrays shared by the problems of one call, sized once. */
typedef struct scratch {
    int32_t *local;  /* [np] local free id or -1 */
    int32_t *comp;   /* [nh] component id of a marked hex, -1 */
    int32_t *queue;  /* [nh] */
    int32_t *list;   /* [nh] hexes of the current component */
    uint8_t *mark;   /* [nh] */
} scratch;

/* Free vertices: not fixed and every hex around them in component c. Problem hexes: the
 * component's hexes with a free vertex. */
static hbl_status problem_build(const mesh *M, scratch *W, const int32_t *hexes, int64_t n,
                                int32_t c, problem *P, hbl_diag *d)
{
    memset(P, 0, sizeof *P);
    P->xyz = M->xyz;
    int64_t nf = 0, nh = 0;
    for (int64_t t = 0; t < n; t++) {
        const int32_t *v = M->hv + 8 * (int64_t)hexes[t];
        for (int i = 0; i < 8; i++) {
            int32_t u = v[i];
            if (W->local[u] != -1 || is_fixed(M, u)) continue;
            int inside = 1;
            for (int64_t k = M->vh_off[u]; k < M->vh_off[u + 1] && inside; k++)
                inside = W->comp[M->vh[k]] == c;
            W->local[u] = inside ? (int32_t)nf++ : -2; /* -2: seen, locked */
        }
    }
    P->nf = nf;
    P->free_vtx = hbli_malloc((size_t)nf, sizeof(int32_t));
    P->hex = hbli_malloc((size_t)n, sizeof(int32_t));
    P->hv = hbli_malloc((size_t)(8 * n), sizeof(int32_t));
    P->active = hbli_malloc((size_t)n, 1);
    if (!P->free_vtx || !P->hex || !P->hv || !P->active) goto nomem;
    for (int64_t t = 0; t < n; t++) {
        const int32_t *v = M->hv + 8 * (int64_t)hexes[t];
        int32_t *pv = P->hv + 8 * nh;
        unsigned act = 0;
        for (int i = 0; i < 8; i++) {
            int32_t l = W->local[v[i]];
            pv[i] = l >= 0 ? l : ~v[i];
            if (l >= 0) P->free_vtx[l] = v[i];
        }
        for (int cc = 0; cc < 8; cc++) {
            const int8_t *cn = hbli_hex_corner[cc];
            if (pv[cn[0]] >= 0 || pv[cn[1]] >= 0 || pv[cn[2]] >= 0 || pv[cn[3]] >= 0)
                act |= 1u << cc;
        }
        if (!act) continue;
        P->active[nh] = (uint8_t)act;
        P->hex[nh++] = hexes[t];
    }
    P->nh = nh;
    for (int64_t t = 0; t < n; t++) /* reset the shared map for the next problem */
        for (int i = 0; i < 8; i++) W->local[M->hv[8 * (int64_t)hexes[t] + i]] = -1;
    return HBL_OK;
nomem:
    for (int64_t t = 0; t < n; t++)
        for (int i = 0; i < 8; i++) W->local[M->hv[8 * (int64_t)hexes[t] + i]] = -1;
    problem_free(P);
    return hbli_nomem(d, "an untangling problem");
}

/* Targets of the problem's hexes: the given ones, or a cube of the problem's mean hex
 * size (cube root of its volume per hex; mean edge length if that volume is not
 * positive). Weights: target volume over its mean, so E is about 3 per corner. */
static hbl_status problem_targets(const mesh *M, problem *P, hbl_diag *d)
{
    if (P->nh == 0) return HBL_OK;
    if (!M->ref && !M->target) {
        double o[3] = {0, 0, 0}, vol = 0, len = 0;
        if (P->nh > 0) memcpy(o, M->xyz + 3 * (int64_t)M->hv[8 * (int64_t)P->hex[0]], sizeof o);
        for (int64_t t = 0; t < P->nh; t++) {
            double p[8][3];
            hex_points(M, P->hex[t], p);
            vol += hex_volume((const double(*)[3])p, o);
            for (int c = 0; c < 8; c++)
                for (int k = 1; k < 4; k++) {
                    const double *a = p[c], *b = p[hbli_hex_corner[c][k]];
                    len += sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                                (a[2] - b[2]) * (a[2] - b[2]));
                }
        }
        double h = vol > 0 ? cbrt(vol / (double)P->nh) : len / (24.0 * (double)P->nh);
        if (!(h > 0) || !isfinite(h))
            return hbli_fail(d, HBL_ERR_INPUT, "degenerate-mesh", 0, P->hex[0] + 1,
                             "hexes around hex %d have no size: cannot untangle",
                             P->hex[0] + 1);
        P->h = h;
        P->sinv_scalar = 1.0 / h;
        return HBL_OK;
    }
    int diag = M->target || M->ref_diag; /* diagonal storage unless an inverse is not */
    if (diag) P->sdiag = hbli_malloc((size_t)(24 * P->nh), sizeof(double));
    else P->sinv = hbli_malloc((size_t)(72 * P->nh), sizeof(double));
    P->w = hbli_malloc((size_t)(8 * P->nh), sizeof(double));
    if (!has_targets(P) || !P->w) return hbli_nomem(d, "untangling targets");
    double vsum = 0;
    int64_t na = 0;
    for (int64_t t = 0; t < P->nh; t++) {
        double dg24[24];
        if (M->target) M->target(M->target_user, P->hex[t], dg24);
        for (int c = 0; c < 8; c++) {
            double det, full[9], Si[9];
            const double *rt = full;
            if (M->target || M->ref_diag) { /* the same matrix, zeros off the diagonal */
                const double *dg =
                    M->target ? dg24 + 3 * c : M->ref + 24 * (int64_t)P->hex[t] + 3 * c;
                memset(full, 0, sizeof full);
                for (int k = 0; k < 3; k++) full[4 * k] = dg[k];
            } else {
                rt = M->ref + 72 * (int64_t)P->hex[t] + 9 * c;
            }
            if (target_inverse(rt, Si, &det) != 0)
                return hbli_fail(d, HBL_ERR_USAGE, "bad-target", 0, P->hex[t] + 1,
                                 "target of hex %d corner %d is not positively oriented",
                                 P->hex[t] + 1, c);
            if (P->sdiag && !plain_diagonal(Si) && widen_targets(P, 8 * t + c))
                return hbli_nomem(d, "untangling targets");
            if (P->sdiag) {
                for (int k = 0; k < 3; k++) P->sdiag[24 * t + 3 * c + k] = Si[4 * k];
            } else {
                memcpy(P->sinv + 72 * t + 9 * c, Si, sizeof Si);
            }
            P->w[8 * t + c] = det;
            if (P->active[t] & (1u << c)) {
                vsum += det;
                na++;
            }
        }
    }
    double mean = na ? vsum / (double)na : 1.0;
    for (int64_t i = 0; i < 8 * P->nh; i++) P->w[i] /= mean;
    P->h = cbrt(mean);
    return HBL_OK;
}

/* The bound of a free vertex v with radius r > 0: the penalty k (d - r)^2 beyond r, with
 * k = BOUND_WEIGHT n_v / s^2, n_v the active corners around v (so that the penalty grows
 * with the Winslow terms that can pull v out) and s = min(r, h) (h the target size), at
 * least 1e-6 h. Why this form: a quadratic is C1 at the sphere (L-BFGS needs no more),
 * zero inside, so it leaves the untangling alone wherever the bound holds; outside, a
 * Winslow pull F ~ n_v c / h (c the corner terms' O(1) sensitivity) meets the restoring
 * force 2 k (d - r), so the overshoot is d - r ~ c s^2 / (2 BOUND_WEIGHT h), about s / 200
 * for weight 100 and c ~ 1 (measured before the projection: 0.13% of the radius with
 * anchors half a cell off a grid, 3.6% on a layer 100 times thinner than its targets,
 * where the pull is far above 1; tests/t_untangle.c). Steeper weights only stiffen the
 * problem (the preconditioner carries the penalty's Hessian, precond_assemble); the
 * final projection (project_into_balls) removes what overshoot is left. */
#define BOUND_WEIGHT 100.0

static hbl_status problem_bounds(const mesh *M, problem *P, hbl_diag *d)
{
    if (!M->anchor || !M->radius || P->nf == 0) return HBL_OK;
    int64_t nb = 0;
    for (int64_t i = 0; i < P->nf; i++) nb += M->radius[P->free_vtx[i]] > 0;
    if (nb == 0) return HBL_OK;
    P->bvtx = hbli_malloc((size_t)nb, sizeof *P->bvtx);
    P->bnd = hbli_malloc(5 * (size_t)nb, sizeof *P->bnd);
    int32_t *slot = hbli_malloc((size_t)P->nf, sizeof *slot);
    if (!P->bvtx || !P->bnd || !slot) {
        free(slot);
        return hbli_nomem(d, "untangling bounds");
    }
    for (int64_t i = 0, b = 0; i < P->nf; i++) {
        slot[i] = -1;
        int32_t v = P->free_vtx[i];
        if (!(M->radius[v] > 0)) continue;
        slot[i] = (int32_t)b;
        P->bvtx[b] = (int32_t)i;
        double *B = P->bnd + 5 * b++;
        memcpy(B, M->anchor + 3 * (int64_t)v, 3 * sizeof(double));
        B[3] = M->radius[v];
        B[4] = 0; /* the corner count, for now */
    }
    for (int64_t t = 0; t < P->nh; t++) {
        const int32_t *v = P->hv + 8 * t;
        for (int c = 0; c < 8; c++) {
            if (!(P->active[t] & (1u << c))) continue;
            for (int k = 0; k < 4; k++) {
                int32_t l = v[hbli_hex_corner[c][k]];
                if (l >= 0 && slot[l] >= 0) P->bnd[5 * (int64_t)slot[l] + 4] += 1.0;
            }
        }
    }
    for (int64_t b = 0; b < nb; b++) {
        double *B = P->bnd + 5 * b;
        double sc = B[3] < P->h ? B[3] : P->h;
        if (sc < 1e-6 * P->h) sc = 1e-6 * P->h;
        B[4] *= BOUND_WEIGHT / (sc * sc);
    }
    P->nb = nb;
    free(slot);
    return HBL_OK;
}

/* After a solve: every bounded free vertex still outside its ball is moved onto the
 * sphere (towards its anchor) unless that makes a valid hex around it invalid (a corner
 * det <= 0), vertex by vertex in order (deterministic). On the mesh's xyz. */
static void project_into_balls(mesh *M, const problem *P)
{
    for (int64_t b = 0; b < P->nb; b++) {
        const double *B = P->bnd + 5 * b;
        int32_t v = P->free_vtx[P->bvtx[b]];
        double *p = M->xyz + 3 * (int64_t)v, old[3] = {p[0], p[1], p[2]};
        double u[3] = {p[0] - B[0], p[1] - B[1], p[2] - B[2]};
        double dist = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
        if (!(dist > B[3])) continue;
        uint64_t valid = 0; /* bit j: hex j around v was valid before the move */
        int64_t a0 = M->vh_off[v], a1 = M->vh_off[v + 1];
        if (a1 - a0 > 64) continue; /* (not in a hex mesh of sane valences) */
        for (int64_t a = a0; a < a1; a++)
            if (!hex_inversion(M, M->vh[a])) valid |= UINT64_C(1) << (a - a0);
        double f = B[3] / dist;
        for (int i = 0; i < 3; i++) p[i] = B[i] + f * u[i];
        int ok = 1;
        for (int64_t a = a0; a < a1 && ok; a++)
            if ((valid >> (a - a0) & 1) && hex_inversion(M, M->vh[a])) ok = 0;
        if (!ok) memcpy(p, old, sizeof old);
    }
}

/* ---- solving one problem --------------------------------------------------------------- */

typedef struct solve_stats {
    int64_t outer, inner, evals, cg;
    int64_t cg_harmonic; /* iterations of the harmonic start */
    int64_t work;        /* hbl_untangle_options.max_work's units */
    int budget_hit;
    int too_small; /* the cavity was given up unsolved: its rim is in the way */
} solve_stats;

static int64_t count_inverted(const mesh *M, const problem *P)
{
    int64_t n = 0;
    for (int64_t t = 0; t < P->nh; t++) n += hex_inversion(M, P->hex[t]) != 0;
    return n;
}

static void scatter(const problem *P, const double *x, double *xyz)
{
    for (int64_t i = 0; i < P->nf; i++)
        memcpy(xyz + 3 * (int64_t)P->free_vtx[i], x + 3 * i, 3 * sizeof(double));
}

/* ---- harmonic start ---------------------------------------------------------------- */

/* The vertex pairs of corner c that carry an entry: the three edges (c, n_k) always;
 * the face diagonals (n_k, n_l) only with general targets (g_nk . g_nl = 0 for cubes). */
static int corner_pairs(int general, int8_t pr[6][2])
{
    int n = 0;
    for (int k = 1; k < 4; k++) {
        pr[n][0] = 0;
        pr[n++][1] = (int8_t)k;
    }
    if (general)
        for (int k = 1; k < 4; k++)
            for (int l = k + 1; l < 4; l++) {
                pr[n][0] = (int8_t)k;
                pr[n++][1] = (int8_t)l;
            }
    return n;
}

/* Sorted insertion of u into the unique list l[0..n): returns the new length. */
static int64_t insert_unique(int32_t *l, int64_t n, int32_t u)
{
    int64_t k = n;
    while (k > 0 && l[k - 1] > u) k--;
    if (k > 0 && l[k - 1] == u) return n;
    memmove(l + k + 1, l + k, sizeof *l * (size_t)(n - k));
    l[k] = u;
    return n + 1;
}

/* Neighbours of every free vertex in CSR (off [nf+1], returned array), each listed once,
 * sorted: the vertices joined to it by a pair of corner_pairs(general) in an active
 * corner (the hex edges; with general targets the corners' face diagonals too).
 * with_locked: locked neighbours too (as ~global id, as in P->hv), else free ones only.
 * *mixed (if not NULL): set when some pair joins a free and a locked vertex. Built vertex
 * by vertex from a vertex-to-hex incidence in two passes (count, fill), so that no array
 * holds the pairs with their repeats (each hex edge comes 8 times; that array was the
 * peak of the memory on large problems). NULL if out of memory. */
static int32_t *vertex_neighbours(const problem *P, int general, int with_locked,
                                  int64_t *off, int *mixed)
{
    int64_t nf = P->nf;
    int8_t pr[6][2];
    int npair = corner_pairs(general, pr);
    /* per hex position q: the partner positions r of its pairs and the corner c whose
     * activity carries the pair (at most 3 + 3 edges and 6 face diagonals) */
    int8_t tab[8][12][2];
    int ntab[8] = {0};
    for (int c = 0; c < 8; c++)
        for (int k = 0; k < npair; k++) {
            int a = hbli_hex_corner[c][pr[k][0]], b = hbli_hex_corner[c][pr[k][1]];
            tab[a][ntab[a]][0] = (int8_t)b;
            tab[a][ntab[a]++][1] = (int8_t)c;
            tab[b][ntab[b]][0] = (int8_t)a;
            tab[b][ntab[b]++][1] = (int8_t)c;
        }
    int64_t *io = hbli_calloc((size_t)nf + 1, sizeof *io);
    int32_t *inc = NULL, *buf = NULL, *nb = NULL;
    if (!io) goto out;
    for (int64_t t = 0; t < P->nh; t++)
        for (int i = 0; i < 8; i++) {
            int32_t a = P->hv[8 * t + i];
            int dup = 0;
            for (int j = 0; j < i; j++) dup |= P->hv[8 * t + j] == a;
            if (a >= 0 && !dup) io[a + 1]++;
        }
    int64_t kmax = 0;
    for (int64_t i = 0; i < nf; i++) {
        if (io[i + 1] > kmax) kmax = io[i + 1];
        io[i + 1] += io[i];
    }
    inc = hbli_malloc((size_t)io[nf], sizeof *inc);
    buf = hbli_malloc((size_t)(kmax * 8 * 12), sizeof *buf);
    if (!inc || !buf) goto out;
    for (int64_t t = 0; t < P->nh; t++)
        for (int i = 0; i < 8; i++) {
            int32_t a = P->hv[8 * t + i];
            int dup = 0;
            for (int j = 0; j < i; j++) dup |= P->hv[8 * t + j] == a;
            if (a >= 0 && !dup) inc[io[a]++] = (int32_t)t;
        }
    for (int64_t i = nf; i > 0; i--) io[i] = io[i - 1]; /* back to the starts */
    io[0] = 0;
    if (mixed) *mixed = 0;
    for (int pass = 0; pass < 2; pass++) {
        int64_t w = 0;
        for (int64_t i = 0; i < nf; i++) {
            int64_t n = 0;
            for (int64_t q = io[i]; q < io[i + 1]; q++) {
                int64_t t = inc[q];
                const int32_t *v = P->hv + 8 * t;
                for (int a = 0; a < 8; a++) {
                    if (v[a] != (int32_t)i) continue;
                    for (int k = 0; k < ntab[a]; k++) {
                        int32_t u = v[tab[a][k][0]];
                        if (u == (int32_t)i || !(P->active[t] & (1u << tab[a][k][1]))) continue;
                        if (mixed && u < 0) *mixed = 1;
                        if (u >= 0 || with_locked) n = insert_unique(buf, n, u);
                    }
                }
            }
            if (pass == 0) off[i + 1] = n;
            else memcpy(nb + w, buf, sizeof *nb * (size_t)n);
            w += n;
        }
        if (pass == 0) {
            off[0] = 0;
            for (int64_t i = 0; i < nf; i++) off[i + 1] += off[i];
            nb = hbli_malloc((size_t)off[nf], sizeof *nb);
            if (!nb) goto out;
        }
    }
out:
    free(io);
    free(inc);
    free(buf);
    return nb;
}

/* y = A x for the graph Laplacian of the free vertices (unit edge weights), locked
 * neighbours (nb < 0, ~global id) dropped: they are in the right-hand side. */
static void laplacian_apply(int64_t nf, const int64_t *off, const int32_t *nb,
                            const double *x, double *y)
{
    for (int64_t i = 0; i < nf; i++) {
        double d = (double)(off[i + 1] - off[i]);
        double s0 = d * x[3 * i], s1 = d * x[3 * i + 1], s2 = d * x[3 * i + 2];
        for (int64_t k = off[i]; k < off[i + 1]; k++) {
            int32_t j = nb[k];
            if (j < 0) continue;
            s0 -= x[3 * (int64_t)j];
            s1 -= x[3 * (int64_t)j + 1];
            s2 -= x[3 * (int64_t)j + 2];
        }
        y[3 * i] = s0;
        y[3 * i + 1] = s1;
        y[3 * i + 2] = s2;
    }
}


/* Free vertices at the discrete harmonic positions given the locked ones (each vertex the
 * average of its hex-edge neighbours), by conjugate gradients from x. The structured
 * answer of a Laplace problem undoes smooth, large displacements (a collapse, a twist)
 * that a first-order optimiser of the Winslow energy needs hundreds of steps for; the
 * caller keeps it only if its energy is lower. Returns 0 if it converged. */
static int harmonic_start(const mesh *M, const problem *P, double *x, double *work,
                          double deadline, int64_t max_it, int64_t *iterations)
{
    int64_t nf = P->nf, n = 3 * nf;
    int64_t *off = hbli_malloc((size_t)nf + 1, sizeof *off);
    int32_t *nb = off ? vertex_neighbours(P, 0, 1, off, NULL) : NULL;
    int rc = -1;
    if (!nb) goto out;
    int64_t locked_edges = 0;
    for (int64_t k = 0; k < off[nf]; k++) locked_edges += nb[k] < 0;
    if (locked_edges == 0) goto out; /* no boundary values: the Laplacian is singular */
    double *b = work, *r = b + n, *p = r + n, *q = p + n;
    for (int64_t i = 0; i < n; i++) b[i] = 0;
    for (int64_t i = 0; i < nf; i++)
        for (int64_t k = off[i]; k < off[i + 1]; k++)
            if (nb[k] < 0) {
                const double *X = M->xyz + 3 * (int64_t)~nb[k];
                b[3 * i] += X[0];
                b[3 * i + 1] += X[1];
                b[3 * i + 2] += X[2];
            }
    laplacian_apply(nf, off, nb, x, q);
    double rr = 0, bb = 0;
    for (int64_t i = 0; i < n; i++) {
        r[i] = b[i] - q[i];
        p[i] = r[i];
        rr += r[i] * r[i];
        bb += b[i] * b[i];
    }
    double tol = 1e-20 * (bb > 0 ? bb : 1); /* relative residual 1e-10 */
    int64_t its = 10 * (nf < 100 ? 100 : (nf < 100000 ? nf : 100000));
    if (max_it >= 0 && max_it < its) its = max_it;
    for (int64_t it = 0; it < its; it++) {
        if (rr <= tol) {
            rc = 0;
            break;
        }
        ++*iterations;
        /* past the deadline: not converged, so unused (the caller's L-BFGS then stops at
         * once); checked every 16 iterations, a clock read costing about one */
        if (deadline > 0 && (it & 15) == 15 && hbli_now() > deadline) break;
        laplacian_apply(nf, off, nb, p, q);
        double pq = 0;
        for (int64_t i = 0; i < n; i++) pq += p[i] * q[i];
        if (!(pq > 0)) break;
        double alpha = rr / pq, rr1 = 0;
        for (int64_t i = 0; i < n; i++) {
            x[i] += alpha * p[i];
            r[i] -= alpha * q[i];
            rr1 += r[i] * r[i];
        }
        double beta = rr1 / rr;
        rr = rr1;
        for (int64_t i = 0; i < n; i++) p[i] = r[i] + beta * p[i];
    }
out:
    free(nb);
    free(off);
    return rc;
}

/* ---- the preconditioner: a Laplacian-type model of the Hessian --------------------- */

/* H0 of the L-BFGS: a model M of the energy's Hessian. Its Laplacian part is the Hessian
 * of the shape term's numerator with chi frozen, per corner tet 2 w chi^(-2/3) |J|^2,
 * i.e. a weighted graph Laplacian of the tet's four vertices (entries 2 w chi^(-2/3)
 * g_i.g_j, g_i the gradients of the tet's linear basis), the same for x, y and z, locked
 * vertices as Dirichlet values; the diagonal 3x3 blocks also get part of the barrier's
 * Gauss-Newton term (precond_assemble). First-order methods need O(cells per side)
 * iterations for the smooth, large motions of a collapse or a twist; this model carries
 * the mesh's connectivity and the local element sizes (the chi weights), which the
 * scaled identity lacks (as in the Laplacian preconditioner of blended quasi-Newton
 * distortion solvers). M^-1 is applied by at most 30 block-Jacobi CG iterations to a
 * relative residual of 1e-2; the weights follow x every 8 applications. Measured on the
 * n22 grids of ../shared/untangle without the Laplace start: 588 -> 31 L-BFGS
 * iterations on the collapse, 173 -> 38 on the twist. */
typedef struct precond {
    const problem *P;
    int64_t *off;   /* [nf+1] CSR over the free neighbours of each free vertex */
    int32_t *col;
    double *val;    /* off-diagonal entries (times I3) */
    double *diag;   /* [9 nf] diagonal 3x3 blocks */
    double *dinv;   /* [9 nf] their inverses (block-Jacobi of the CG) */
    double *cg;     /* 3 x 3 nf: residual, direction, A p (or the preconditioned residual) */
    int calls, refresh_every, max_cg;
    int dirichlet;  /* some free vertex shares a corner with a locked one */
    double rtol;
    int64_t cg_iterations;
} precond;

static void precond_free(precond *C)
{
    free(C->off);
    free(C->col);
    free(C->val);
    free(C->diag);
    free(C->dinv);
    free(C->cg);
    memset(C, 0, sizeof *C);
}


static int precond_build(precond *C, const problem *P)
{
    memset(C, 0, sizeof *C);
    C->P = P;
    int64_t nf = P->nf;
    C->off = hbli_calloc((size_t)nf + 1, sizeof *C->off);
    C->diag = hbli_malloc(9 * (size_t)nf, sizeof *C->diag);
    C->dinv = hbli_malloc(9 * (size_t)nf, sizeof *C->dinv);
    C->cg = hbli_malloc(9 * (size_t)nf, sizeof *C->cg);
    if (!C->off || !C->diag || !C->dinv || !C->cg) goto nomem;
    C->col = vertex_neighbours(P, has_targets(P), 0, C->off, &C->dirichlet);
    if (!C->col) goto nomem;
    int64_t w = C->off[nf];
    if (!C->dirichlet) {
        /* nothing locked: M is singular along translations, and with eps large a good
         * model only finds sooner the degenerate minimum of E_eps of a mesh free to
         * shrink (every corner at D = 0, f = 0); the scaled identity is used instead */
        precond_free(C);
        return -1;
    }
    C->val = hbli_malloc((size_t)w + 1, sizeof *C->val);
    if (!C->val) goto nomem;
    C->refresh_every = 8;
    C->max_cg = 30;
    C->rtol = 1e-2;
    return 0;
nomem:
    precond_free(C);
    return -1;
}

static int64_t precond_slot(const precond *C, int32_t i, int32_t j)
{
    int64_t lo = C->off[i], hi = C->off[i + 1] - 1;
    while (lo < hi) {
        int64_t mid = lo + (hi - lo) / 2;
        if (C->col[mid] < j) lo = mid + 1;
        else hi = mid;
    }
    return lo;
}

/* Inverse of a symmetric positive definite 3x3 block (row-major); the identity scaled
 * by the trace if it is not positive definite (cannot happen in exact arithmetic). */
static void block_inverse(const double *a, double *b)
{
    double c0 = a[4] * a[8] - a[5] * a[7], c1 = a[5] * a[6] - a[3] * a[8],
           c2 = a[3] * a[7] - a[4] * a[6];
    double det = a[0] * c0 + a[1] * c1 + a[2] * c2;
    if (!(det > 0) || !(a[0] > 0)) {
        double tr = a[0] + a[4] + a[8];
        for (int i = 0; i < 9; i++) b[i] = 0;
        b[0] = b[4] = b[8] = tr > 0 ? 3.0 / tr : 1.0;
        return;
    }
    double id = 1.0 / det;
    b[0] = c0 * id;
    b[1] = (a[2] * a[7] - a[1] * a[8]) * id;
    b[2] = (a[1] * a[5] - a[2] * a[4]) * id;
    b[3] = c1 * id;
    b[4] = (a[0] * a[8] - a[2] * a[6]) * id;
    b[5] = (a[2] * a[3] - a[0] * a[5]) * id;
    b[6] = c2 * id;
    b[7] = (a[1] * a[6] - a[0] * a[7]) * id;
    b[8] = (a[0] * a[4] - a[1] * a[3]) * id;
}

/* The model at x. Per active corner: the Laplacian part 2 w chi^(-2/3) g_i.g_j (I3), and
 * on the diagonal blocks the Gauss-Newton part of the determinant's barrier, h u_i u_i'
 * with u_i = dD/dx_i = K g_i and h the positive part of d2E/dD2: (10/9) |J|^2
 * chi^(-8/3) chi'^2 for the shape term, 2 (1 + D^2) chi'^2 / chi^3 for the volume term.
 * It is what keeps the steps short next to inverted and crushed corners. */
/* Weight of the barrier part: the full Gauss-Newton term over-estimates the curvature of
 * the regularised energy at inverted corners and shortens every step; a tenth of it was
 * the best of 0.02..1 on the grids of ../shared/untangle (iterations and evaluations). */
#define PRECOND_BARRIER 0.1

/* The bound penalty's Hessian on the diagonal blocks: 2k (u u' + (t / d) (I - u u')) for
 * a vertex at distance d = r + t > r from its anchor, u the unit direction from it. */
static void bound_hessian(const problem *P, const double *x, double *diag)
{
    for (int64_t b = 0; b < P->nb; b++) {
        const double *B = P->bnd + 5 * b;
        const double *p = x + 3 * (int64_t)P->bvtx[b];
        double u[3] = {p[0] - B[0], p[1] - B[1], p[2] - B[2]};
        double dist = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
        if (!(dist > B[3])) continue;
        double q = (dist - B[3]) / dist, k2 = 2.0 * B[4];
        double *D = diag + 9 * (int64_t)P->bvtx[b];
        for (int i = 0; i < 3; i++) {
            u[i] /= dist;
            D[4 * i] += k2 * q;
        }
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) D[3 * i + j] += k2 * (1.0 - q) * u[i] * u[j];
    }
}

/* The barrier weight of precond_assemble for a corner with det J = D and |J|^2 = fro
 * (weight w), and its Laplacian weight 2 w chi^(-2/3) in *lap. */
static double precond_barrier(double D, double fro, double eps, double th, double w,
                              double *lap)
{
    double chi = hbli_chi(D, eps), chip = chi / sqrt(eps * eps + D * D);
    double y = inv_cbrt(chi), ic2 = y * y;
    *lap = 2.0 * w * ic2;
    return PRECOND_BARRIER * w * chip * chip / chi *
           ((1 - th) * (10.0 / 9.0) * fro * ic2 / chi + th * 2.0 * (1 + D * D) / chi);
}

/* precond_assemble with cube targets (g_k = sc e_k, g_0 = -sc (1,1,1), weights 1): per
 * corner, the Laplacian weight goes to its three hex edges (g_0.g_k = -sc^2), the
 * barrier's u_i = K g_i are columns of the cofactors, and the edge weights of both
 * corners of a hex edge are summed before the one slot search per direction. */
static void precond_assemble_cube(precond *C, const double *x)
{
    static const int8_t edge[12][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 0}, {4, 5}, {5, 6},
                                       {6, 7}, {7, 4}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
    int8_t eid[8][3]; /* hex edge of corner c's edge k */
    for (int c = 0; c < 8; c++)
        for (int k = 0; k < 3; k++) {
            int a = c, b = hbli_hex_corner[c][k + 1];
            for (int e = 0; e < 12; e++)
                if ((edge[e][0] == a && edge[e][1] == b) || (edge[e][0] == b && edge[e][1] == a))
                    eid[c][k] = (int8_t)e;
        }
    const problem *P = C->P;
    const double sc = P->sinv_scalar, s2 = sc * sc, s3 = s2 * sc, th = P->theta, eps = P->eps;
    hex_terms T;
    for (int64_t t = 0; t < P->nh; t++) {
        const int32_t *v = P->hv + 8 * t;
        unsigned act = P->active[t];
        double p[8][3], ew[12] = {0};
        for (int i = 0; i < 8; i++) {
            const double *q = v[i] >= 0 ? x + 3 * (int64_t)v[i] : P->xyz + 3 * (int64_t)~v[i];
            p[i][0] = q[0], p[i][1] = q[1], p[i][2] = q[2];
        }
#define EDGES(c, a, b, d) corner_edges3((const double(*)[3])p, c, a, b, d, T.J[c]);
        HEX_CORNERS(EDGES)
#undef EDGES
        for (int c = 0; c < 8; c++) {
            if (!(act & (1u << c))) continue;
            corner_cofactors(&T, c);
            double lap, hb = precond_barrier(s3 * T.D[c], s2 * T.fro[c], eps, th, 1.0, &lap);
            hb *= s3 * s3; /* u = sc^3 (columns of the raw cofactors) */
            const int8_t *cn = hbli_hex_corner[c];
            const double(*K)[3] = (const double(*)[3])T.K[c];
            for (int i = 0; i < 4; i++) {
                int32_t A = v[cn[i]];
                if (A < 0) continue;
                double u[3], l = lap * s2 * (i == 0 ? 3.0 : 1.0);
                for (int d = 0; d < 3; d++)
                    u[d] = i == 0 ? -(K[d][0] + K[d][1] + K[d][2]) : K[d][i - 1];
                double *B = C->diag + 9 * (int64_t)A;
                for (int d = 0; d < 3; d++) {
                    B[4 * d] += l;
                    for (int e = 0; e < 3; e++) B[3 * d + e] += hb * u[d] * u[e];
                }
            }
            for (int k = 0; k < 3; k++) ew[eid[c][k]] -= lap * s2;
        }
        for (int e = 0; e < 12; e++) {
            int32_t A = v[edge[e][0]], B = v[edge[e][1]];
            if (A < 0 || B < 0 || A == B || ew[e] == 0) continue;
            C->val[precond_slot(C, A, B)] += ew[e];
            C->val[precond_slot(C, B, A)] += ew[e];
        }
    }
}

static void precond_assemble(precond *C, const double *x)
{
    const problem *P = C->P;
    int general = has_targets(P);
    int8_t pr[6][2];
    int npair = corner_pairs(general, pr);
    memset(C->val, 0, sizeof *C->val * (size_t)C->off[P->nf]);
    memset(C->diag, 0, sizeof *C->diag * 9 * (size_t)P->nf);
    if (!general) {
        precond_assemble_cube(C, x);
        bound_hessian(P, x, C->diag);
        for (int64_t i = 0; i < P->nf; i++) block_inverse(C->diag + 9 * i, C->dinv + 9 * i);
        return;
    }
    const double sc = P->sinv_scalar, th = P->theta, eps = P->eps;
    for (int64_t t = 0; t < P->nh; t++) {
        const int32_t *v = P->hv + 8 * t;
        double p[8][3];
        for (int i = 0; i < 8; i++) {
            const double *s = v[i] >= 0 ? x + 3 * (int64_t)v[i] : P->xyz + 3 * (int64_t)~v[i];
            p[i][0] = s[0], p[i][1] = s[1], p[i][2] = s[2];
        }
        for (int c = 0; c < 8; c++) {
            if (!(P->active[t] & (1u << c))) continue;
            const int8_t *cn = hbli_hex_corner[c];
            double g[4][3], J[3][3], wt = 1.0;
            if (general) {
                double buf[9];
                const double *Si = corner_sinv(P, t, c, buf);
                for (int k = 0; k < 3; k++)
                    for (int j = 0; j < 3; j++) g[k + 1][j] = Si[3 * k + j];
                wt = P->w[8 * t + c];
            } else
                for (int k = 0; k < 3; k++)
                    for (int j = 0; j < 3; j++) g[k + 1][j] = k == j ? sc : 0;
            for (int j = 0; j < 3; j++) g[0][j] = -(g[1][j] + g[2][j] + g[3][j]);
            /* J = sum_i x_i g_i' */
            for (int d = 0; d < 3; d++)
                for (int j = 0; j < 3; j++) {
                    double a = 0;
                    for (int i = 0; i < 4; i++) a += p[cn[i]][d] * g[i][j];
                    J[d][j] = a;
                }
            double K[3][3];
            K[0][0] = J[1][1] * J[2][2] - J[1][2] * J[2][1];
            K[0][1] = J[1][2] * J[2][0] - J[1][0] * J[2][2];
            K[0][2] = J[1][0] * J[2][1] - J[1][1] * J[2][0];
            K[1][0] = J[2][1] * J[0][2] - J[2][2] * J[0][1];
            K[1][1] = J[2][2] * J[0][0] - J[2][0] * J[0][2];
            K[1][2] = J[2][0] * J[0][1] - J[2][1] * J[0][0];
            K[2][0] = J[0][1] * J[1][2] - J[0][2] * J[1][1];
            K[2][1] = J[0][2] * J[1][0] - J[0][0] * J[1][2];
            K[2][2] = J[0][0] * J[1][1] - J[0][1] * J[1][0];
            double D = J[0][0] * K[0][0] + J[0][1] * K[0][1] + J[0][2] * K[0][2];
            double fro = 0;
            for (int d = 0; d < 3; d++)
                for (int j = 0; j < 3; j++) fro += J[d][j] * J[d][j];
            double chi = hbli_chi(D, eps), chip = chi / sqrt(eps * eps + D * D);
            double y = inv_cbrt(chi), ic2 = y * y;
            double a = 2.0 * wt * ic2;
            double hb = PRECOND_BARRIER * wt * chip * chip / chi *
                        ((1 - th) * (10.0 / 9.0) * fro * ic2 / chi + th * 2.0 * (1 + D * D) / chi);
            for (int i = 0; i < 4; i++) {
                int32_t A = v[cn[i]];
                if (A < 0) continue;
                double *B = C->diag + 9 * (int64_t)A, u[3];
                double l = a * (g[i][0] * g[i][0] + g[i][1] * g[i][1] + g[i][2] * g[i][2]);
                for (int d = 0; d < 3; d++)
                    u[d] = K[d][0] * g[i][0] + K[d][1] * g[i][1] + K[d][2] * g[i][2];
                for (int d = 0; d < 3; d++) {
                    B[4 * d] += l;
                    for (int e = 0; e < 3; e++) B[3 * d + e] += hb * u[d] * u[e];
                }
            }
            for (int q = 0; q < npair; q++) {
                int i = pr[q][0], j = pr[q][1];
                int32_t A = v[cn[i]], B = v[cn[j]];
                if (A < 0 || B < 0 || A == B) continue;
                double e = a * (g[i][0] * g[j][0] + g[i][1] * g[j][1] + g[i][2] * g[j][2]);
                C->val[precond_slot(C, A, B)] += e;
                C->val[precond_slot(C, B, A)] += e;
            }
        }
    }
    bound_hessian(P, x, C->diag);
    for (int64_t i = 0; i < P->nf; i++) block_inverse(C->diag + 9 * i, C->dinv + 9 * i);
}

static void block_mul(const double *B, const double *x, double *y)
{
    y[0] = B[0] * x[0] + B[1] * x[1] + B[2] * x[2];
    y[1] = B[3] * x[0] + B[4] * x[1] + B[5] * x[2];
    y[2] = B[6] * x[0] + B[7] * x[1] + B[8] * x[2];
}

/* y = (A (x) I3) x */
static void precond_mul(const precond *C, const double *x, double *y)
{
    int64_t nf = C->P->nf;
    for (int64_t i = 0; i < nf; i++) {
        double b[3];
        block_mul(C->diag + 9 * i, x + 3 * i, b);
        double s0 = b[0], s1 = b[1], s2 = b[2];
        for (int64_t k = C->off[i]; k < C->off[i + 1]; k++) {
            const double *xj = x + 3 * (int64_t)C->col[k];
            double a = C->val[k];
            s0 += a * xj[0];
            s1 += a * xj[1];
            s2 += a * xj[2];
        }
        y[3 * i] = s0;
        y[3 * i + 1] = s1;
        y[3 * i + 2] = s2;
    }
}

/* r = A^-1 q by Jacobi-preconditioned CG from 0, to relative residual rtol. */
static void precond_apply(void *user, const double *x, const double *q, double *r)
{
    precond *C = user;
    if (C->calls++ % C->refresh_every == 0) precond_assemble(C, x);
    int64_t n = 3 * C->P->nf;
    /* z (the preconditioned residual) shares Ap's vector: Ap is dead once res is updated */
    double *res = C->cg, *p = res + n, *Ap = p + n, *z = Ap;
    double rz = 0, qq = 0;
    for (int64_t i = 0; i < n; i += 3) block_mul(C->dinv + 3 * i, q + i, p + i);
    for (int64_t i = 0; i < n; i++) {
        r[i] = 0;
        res[i] = q[i];
        rz += res[i] * p[i];
        qq += q[i] * q[i];
    }
    double tol = C->rtol * C->rtol * qq;
    int it = 0;
    for (; it < C->max_cg; it++) {
        precond_mul(C, p, Ap);
        double pAp = 0;
        for (int64_t i = 0; i < n; i++) pAp += p[i] * Ap[i];
        if (!(pAp > 0)) break;
        double alpha = rz / pAp, rr = 0, rz1 = 0;
        for (int64_t i = 0; i < n; i++) {
            r[i] += alpha * p[i];
            res[i] -= alpha * Ap[i];
            rr += res[i] * res[i];
        }
        C->cg_iterations++;
        if (rr <= tol) {
            it++;
            break;
        }
        for (int64_t i = 0; i < n; i += 3) block_mul(C->dinv + 3 * i, res + i, z + i);
        for (int64_t i = 0; i < n; i++) rz1 += res[i] * z[i];
        double beta = rz1 / rz;
        rz = rz1;
        for (int64_t i = 0; i < n; i++) p[i] = z[i] + beta * p[i];
    }
    if (it == 0 || !isfinite(r[0])) /* no progress: the Jacobi step */
        for (int64_t i = 0; i < n; i += 3) block_mul(C->dinv + 3 * i, q + i, r + i);
}

static double precond_metric(void *user, const double *s)
{
    precond *C = user;
    int64_t n = 3 * C->P->nf;
    double *As = C->cg + 2 * n, m = 0; /* Ap's vector, free between applications */
    precond_mul(C, s, As);
    for (int64_t i = 0; i < n; i++) m += s[i] * As[i];
    return m;
}

/* While eps still regularises (eps > 1e-9), minimising E_eps to the end is wasted once
 * the mesh is valid: the next outer iteration drops eps to 1e-10 (D- >= mu) or lowers it
 * and polishes again. So such a run stops as soon as every corner is positive and an
 * iteration gains less than 1e-4 of E (the last evaluation is the accepted point). */
static int valid_and_slow(void *user, double f_prev, double f)
{
    const problem *P = user;
    return P->eps > 1e-9 && P->dmin > 0 && f_prev - f <= 1e-4 * fabs(f);
}

/* A cavity too small for its tangle: the smooth (harmonic) interpolation of its locked
 * rim still has a corner inverted by more than half a target volume (D < -0.5; a good
 * corner has D ~ 1). The tangle then is not local but a large motion that the locked
 * rim holds back, as along the walls of the twisted grid, where the first cavity (the
 * wall hexes grown by 2 layers, the interior locked straight) has harmonic D- = -7.9 at
 * n = 34 while the whole mesh has +0.74: L-BFGS spent 6,483 iterations (188 s) in that
 * cavity, 40 outer iterations, before it was grown, and 16 on the whole mesh. Such a
 * cavity is grown at once, unsolved (the test costs one Laplace solve). On the layer
 * cavities of the corpus the harmonic D- is above -0.09 (the start D- above -0.64). */
#define CAVITY_TOO_SMALL 0.5

/* Rule A of UNTANGLE.md 3 around L-BFGS. Keeps the result only if it has no more
 * inverted hexes than the start (the mesh never gets worse by our hand). */
/* A problem's setup (targets, bounds, preconditioner) in evaluations of its hexes. */
#define SETUP_EVALUATIONS 8

/* What a problem's evaluations and CG iterations cost in max_work's units. */
static int64_t problem_work(const problem *P, const solve_stats *st)
{
    return (st->evals + SETUP_EVALUATIONS) * (P->nh > 0 ? P->nh : 1) +
           (st->cg_harmonic + st->cg) * (P->nf / 8 + 1);
}

static hbl_status problem_solve(mesh *M, problem *P, const hbl_untangle_options *o,
                                int last_resort, int threaded_eval, double deadline,
                                int64_t work_left, solve_stats *st, hbl_diag *d)
{
    if (P->nf == 0) return HBL_OK;
    if (threaded_eval) eval_setup(P, M->par);
    /* work_left (< 0: none) as evaluations of this problem, and its harmonic start's share */
    int64_t per_eval = P->nh > 0 ? P->nh : 1;
    int64_t max_evals = work_left < 0 ? 0 : work_left / per_eval + 1;
    int64_t max_cg = work_left < 0 ? -1 : work_left / (P->nf / 8 + 1) / 4;
    int m = o->lbfgs_m > 0 ? o->lbfgs_m : 5;
    int64_t n = 3 * P->nf;
    double *x = hbli_malloc((size_t)n, sizeof(double));
    double *x_start = hbli_malloc((size_t)n, sizeof(double));
    /* the harmonic positions need 5 n doubles of the L-BFGS workspace (CG vectors) */
    size_t nwork = hbli_lbfgs_work_size(n, m);
    if (nwork < 5 * (size_t)n) nwork = 5 * (size_t)n;
    double *work = hbli_malloc(nwork, sizeof(double));
    double *hist = hbli_malloc((size_t)(2 * m), sizeof(double));
    if (!x || !x_start || !work || !hist) {
        free(x), free(x_start), free(work), free(hist);
        return hbli_nomem(d, "untangling workspace");
    }
    for (int64_t i = 0; i < P->nf; i++)
        memcpy(x + 3 * i, M->xyz + 3 * (int64_t)P->free_vtx[i], 3 * sizeof(double));
    memcpy(x_start, x, sizeof(double) * (size_t)n);
    int64_t inv_before = count_inverted(M, P);
    double *g = work + 2 * (size_t)m * (size_t)n; /* lbfgs's gradient slot, free here */

    P->theta = o->theta;
    P->eps = o->eps0 > 0 ? o->eps0 : 1.0;
    if (inv_before > 0 && (o->harmonic_start || !last_resort)) {
        /* work's first 4 n doubles serve as CG scratch, its last n hold the result: apart
         * from the gradient g (written only after the CG) for every m */
        double *xh = work + nwork - (size_t)n;
        memcpy(xh, x, sizeof(double) * (size_t)n);
        if (harmonic_start(M, P, xh, work, deadline, max_cg, &st->cg_harmonic) == 0) {
            double e_in = problem_energy(P, x, g), d_in = P->dmin;
            double e_h = problem_energy(P, xh, g), d_h = P->dmin;
            st->evals += 2;
            hbli_info(d, 2, "untangle: %lld free, %lld hexes, start E %.6g D- %.4g, "
                      "harmonic E %.6g D- %.4g", (long long)P->nf, (long long)P->nh, e_in,
                      d_in, e_h, d_h);
            if (!last_resort && !o->no_grow_unsolved && d_h < -CAVITY_TOO_SMALL) {
                st->too_small = 1;
                st->work = problem_work(P, st);
                free(x), free(x_start), free(work), free(hist);
                return HBL_OK;
            }
            if (o->harmonic_start && e_h < e_in) memcpy(x, xh, sizeof(double) * (size_t)n);
        }
    }

    if (deadline > 0 && hbli_now() > deadline) {
        /* the deadline passed during the harmonic start: the input stays as it was */
        st->budget_hit = 1;
        st->work = problem_work(P, st);
        free(x), free(x_start), free(work), free(hist);
        return HBL_OK;
    }
    hbli_lbfgs_params lp;
    hbli_lbfgs_defaults(&lp);
    lp.m = m;
    lp.max_iter = o->max_inner;
    lp.gtol = o->inner_gtol / P->h;
    lp.ftol = o->inner_ftol;
    lp.deadline = deadline;
    lp.stop = valid_and_slow;
    precond C;
    int use_pc = o->precondition && precond_build(&C, P) == 0;
    if (use_pc) {
        lp.precond_apply = precond_apply;
        lp.precond_metric = precond_metric;
        lp.precond_user = &C;
    }
    if (o->eps0 > 0) {
        P->eps = o->eps0; /* IM starts at 1, D being about 1 when good */
        problem_energy(P, x, g);
        st->evals++;
        /* a valid start needs no regularisation: rule A would only walk eps down from
         * eps0 over several outer iterations to the value it reaches at once here */
        if (P->dmin > 0) P->eps = 1e-10;
    } else {
        /* HS's start: eps 1e-3 and one update with sigma = 1/2 from the actual D- */
        P->eps = 1e-3;
        problem_energy(P, x, g);
        st->evals++;
        double mu = 0.5 * hbli_chi(P->dmin, P->eps);
        P->eps = P->dmin < mu ? 2.0 * sqrt(mu * (mu - P->dmin)) : 1e-10;
    }
    double best_dmin = -DBL_MAX;
    int stall = 0, flat = 0;
    for (int k = 0; k < o->max_outer; k++) {
        double E1;
        hbli_lbfgs_stats ls;
        if (use_pc) C.calls = 0; /* weights at the new eps */
        /* the polishing of a valid mesh (eps at its floor) stops at the looser polish_ftol;
         * while tangled, inner_ftol (the eps schedule reads the energy's decrease) */
        lp.ftol = P->eps <= 1e-9 && o->polish_ftol > o->inner_ftol ? o->polish_ftol
                                                                    : o->inner_ftol;
        if (max_evals > 0) {
            if (st->evals >= max_evals) {
                st->budget_hit = 1;
                break;
            }
            lp.max_evals = max_evals - st->evals;
        }
        int why = hbli_lbfgs_minimize(n, x, &E1, work, hist, &lp, problem_energy, P, &ls);
        st->outer++;
        st->inner += ls.iterations;
        st->evals += ls.evaluations;
        /* E at the start of this eps is L-BFGS's first evaluation; E1 and D- at the end
         * are its last one unless it ended back at a point it had left */
        double Eprev = ls.f_start;
        if (why == HBLI_LBFGS_DEADLINE) { /* x is kept as it is: no more evaluations */
            st->budget_hit = 1;
            break;
        }
        if (!ls.last_at_x) {
            E1 = problem_energy(P, x, g); /* also sets dmin at x */
            st->evals++;
        }
        double dmin = P->dmin;
        hbli_info(d, 2, "untangle: %lld free, outer %d: eps %.3g, L-BFGS %lld it (stop %d), "
                  "E %.10g, min det J %.4g", (long long)P->nf, k, P->eps,
                  (long long)ls.iterations, why, E1, dmin);
        double sigma = 1.0 - E1 / Eprev;
        if (!(sigma > 0.1)) sigma = 0.1;
        double mu = (1.0 - sigma) * hbli_chi(dmin, P->eps);
        P->eps = dmin < mu ? 2.0 * sqrt(mu * (mu - dmin)) : 1e-10;
        /* capped by rule B (eps ~ |D-|/5; the hybrid rule C of UNTANGLE.md 3): with
         * sigma at its floor rule A shrinks chi(D-) by 10% and so eps by only ~5% per
         * outer iteration, and while eps >> |D-| the inverted corners barely count; on
         * layer cavities that took 60 outer iterations (and whole-layer fallbacks) where
         * the cap needs a handful. No effect where the first outer iteration untangles. */
        if (!(dmin > 0)) {
            double eb = sqrt(1e-6 + 0.04 * dmin * dmin);
            if (eb < P->eps) P->eps = eb;
        }
        /* (Jumping to eps = 1e-10 as soon as the mesh is valid was tried: fewer outer
         * iterations, but the barrier then froze nearly flat corners, and on the corpus
         * layers that left overlaps and thinning where rule A's walk had none.) */
        if (dmin > 0 && fabs(Eprev - E1) / E1 < o->outer_ftol) break;
        /* An inverted corner that cannot be repaired (its free vertices have no position
         * making it and its neighbours positive, e.g. pinned between fixed wall nodes)
         * shows as D- -> 0- in step with eps, the energy growing like 1/eps: once D- is
         * a thousandth of a good corner's and eps below 1e-2, three such iterations (ten
         * for the whole mesh) end the problem instead of up to max_outer more. */
        if (!(dmin > 0) && dmin > -1e-3 && P->eps < 1e-2) flat++;
        else flat = 0;
        if (flat >= (last_resort ? 10 : 3)) break;
        /* A cavity that stays tangled may be too small to absorb the motion (its locked
         * rim is in the way): the caller then grows it. But while eps is large against
         * |D-| the regularised energy barely sees the inverted corners, and D- often gets
         * worse for several outer iterations before it improves (eps shrinks by ~10% per
         * iteration); giving up then sent cavities that were large enough on to ever
         * larger ones, up to the whole layer. So stagnation counts only once eps is
         * within 4 |D-|: no gain of 5% of |D-| over the best for 5 such iterations. */
        if (dmin > best_dmin + 0.05 * fabs(best_dmin)) {
            best_dmin = dmin;
            stall = 0;
        } else if (P->eps <= 4.0 * fabs(dmin))
            stall++;
        if (!last_resort && !(dmin > 0) && (k + 1 >= o->cavity_outer || stall >= 5)) break;
        if (k + 1 == o->max_outer && !(dmin > 0)) st->budget_hit = 1;
        if (deadline > 0 && hbli_now() > deadline) {
            st->budget_hit = 1;
            break;
        }
    }
    /* accept the result unless it inverted more hexes than it started with */
    scatter(P, x, M->xyz);
    project_into_balls(M, P);
    if (count_inverted(M, P) > inv_before) scatter(P, x_start, M->xyz);
    if (use_pc) {
        st->cg += C.cg_iterations;
        precond_free(&C);
    }
    st->work = problem_work(P, st);
    free(x), free(x_start), free(work), free(hist);
    return HBL_OK;
}

/* ---- cavities -------------------------------------------------------------------------- */

/* Grow the marked set by k layers of hexes sharing a vertex. */
static void grow(const mesh *M, scratch *W, int k)
{
    int64_t nq = 0;
    for (int64_t h = 0; h < M->nh; h++)
        if (W->mark[h]) W->queue[nq++] = (int32_t)h;
    int64_t b = 0;
    for (int layer = 0; layer < k; layer++) {
        int64_t e = nq;
        for (int64_t q = b; q < e; q++) {
            const int32_t *v = M->hv + 8 * (int64_t)W->queue[q];
            for (int i = 0; i < 8; i++)
                for (int64_t a = M->vh_off[v[i]]; a < M->vh_off[v[i] + 1]; a++) {
                    int32_t n = M->vh[a];
                    if (!W->mark[n]) {
                        W->mark[n] = 1;
                        W->queue[nq++] = n;
                    }
                }
        }
        b = e;
        if (b == nq) break;
    }
}

/* One untangling problem per connected component (hexes sharing a vertex) of the marked
 * set. Components share no vertex: each problem reads and writes only the positions of
 * its own hexes' vertices (and its own entries of W->local), so they run through the
 * parallel-for in any order with the same result as one after the other. */
typedef struct comp_job {
    mesh *M;
    scratch *W;
    const hbl_untangle_options *o;
    int last_resort;
    double deadline;
    int64_t work_left;  /* of the call when the round began (< 0: no work budget): each
                           problem gets its share by its hexes (the same evaluations per
                           hex for all), whatever the others spend, so that the outcome
                           does not depend on the order they run in. (A share of all of it
                           each let gmshbench_laufrad's 74 cavities spend 1.7 times the
                           first pass's budget in one round.) */
    int64_t total_hexes; /* of the round's problems */
    const int64_t *off; /* [nc + 1]: component c is W->list[off[c] .. off[c + 1]) */
    solve_stats *ss;    /* [nc] */
    hbl_status *st;     /* [nc] */
    int64_t *nf;        /* [nc] free vertices of each problem */
    uint8_t *ran;       /* [nc] 0: skipped, the deadline had passed */
    hbl_diag *d;        /* [nc] one per problem, or NULL: the caller's (one at a time) */
    hbl_diag *parent;
    const int64_t *order; /* [nc] or NULL: the problems by decreasing size, so that threads
                             start the largest first (a round lasts at least as long as its
                             largest problem; taken last it was often alone at the end) */
} comp_job;

static void solve_one(void *user, int64_t i)
{
    comp_job *J = user;
    mesh *M = J->M;
    int64_t c = J->order ? J->order[i] : i;
    /* the first always runs, as the rounds did one after the other */
    if (i > 0 && J->deadline > 0 && hbli_now() > J->deadline) return;
    J->ran[c] = 1;
    hbl_diag *d = J->d ? J->d + c : J->parent;
    int64_t a = J->off[c], n = J->off[c + 1] - a;
    problem P;
    hbl_status st = problem_build(M, J->W, J->W->list + a, n, (int32_t)c, &P, d);
    if (st == HBL_OK) st = problem_targets(M, &P, d);
    if (st == HBL_OK) st = problem_bounds(M, &P, d);
    if (st == HBL_OK)
        /* only the round's largest problem evaluates on threads of its own: the others
         * share the round's threads (nested threads for all slowed big_mambo_M8_200k's
         * geometry from 15.0 to 16.7 s) */
        st = problem_solve(M, &P, J->o, J->last_resort || n == M->nh, i == 0, J->deadline,
                           J->work_left < 0 ? -1 : J->work_left / J->total_hexes * n +
                                                       J->work_left % J->total_hexes * n / J->total_hexes,
                           J->ss + c, d);
    J->nf[c] = P.nf;
    J->st[c] = st;
    problem_free(&P);
}

/* The marked hexes' components into W->list (in order of their first hex, each in BFS
 * order) and W->comp; their offsets into *off ([nc + 1], owned). Returns nc, -1 if out of
 * memory. */
static int64_t find_components(const mesh *M, scratch *W, int64_t **off)
{
    for (int64_t h = 0; h < M->nh; h++) W->comp[h] = -1;
    int64_t cap = 64, nc = 0, n = 0;
    int64_t *o = hbli_malloc((size_t)cap + 1, sizeof(int64_t));
    if (!o) return -1;
    o[0] = 0;
    for (int64_t s = 0; s < M->nh; s++) {
        if (!W->mark[s] || W->comp[s] != -1) continue;
        if (nc == cap) {
            int64_t *g = realloc(o, sizeof(int64_t) * (size_t)(2 * cap + 1));
            if (!g) {
                free(o);
                return -1;
            }
            o = g;
            cap *= 2;
        }
        W->comp[s] = (int32_t)nc;
        int64_t b = n;
        W->list[n++] = (int32_t)s;
        for (int64_t q = b; q < n; q++) {
            const int32_t *v = M->hv + 8 * (int64_t)W->list[q];
            for (int i = 0; i < 8; i++)
                for (int64_t a = M->vh_off[v[i]]; a < M->vh_off[v[i] + 1]; a++) {
                    int32_t u = M->vh[a];
                    if (W->mark[u] && W->comp[u] == -1) {
                        W->comp[u] = (int32_t)nc;
                        W->list[n++] = u;
                    }
                }
        }
        o[++nc] = n;
    }
    *off = o;
    return nc;
}

/* The components 0..nc-1 by decreasing size (off[c + 1] - off[c]), ties by index; NULL
 * if out of memory (then they run in index order: the same results, a little later).
 * A bottom-up merge sort: qsort would need the sizes in a global. */
static int64_t *largest_first(const int64_t *off, int64_t nc)
{
    int64_t *a = hbli_malloc((size_t)nc, sizeof(int64_t));
    int64_t *b = hbli_malloc((size_t)nc, sizeof(int64_t));
    if (!a || !b) {
        free(a);
        free(b);
        return NULL;
    }
    for (int64_t c = 0; c < nc; c++) a[c] = c;
    for (int64_t w = 1; w < nc; w *= 2) {
        for (int64_t lo = 0; lo < nc; lo += 2 * w) {
            int64_t mid = lo + w < nc ? lo + w : nc, hi = lo + 2 * w < nc ? lo + 2 * w : nc;
            int64_t i = lo, j = mid, k = lo;
            while (i < mid || j < hi) {
                int take_i = j >= hi;
                if (!take_i && i < mid) {
                    int64_t si = off[a[i] + 1] - off[a[i]], sj = off[a[j] + 1] - off[a[j]];
                    take_i = si > sj || (si == sj && a[i] < a[j]);
                }
                b[k++] = take_i ? a[i++] : a[j++];
            }
        }
        int64_t *t = a;
        a = b;
        b = t;
    }
    free(b);
    return a;
}

static hbl_status solve_components(mesh *M, scratch *W, const hbl_untangle_options *o,
                                   int last_resort, double deadline, int64_t work_left,
                                   hbl_untangle_result *r, hbl_diag *d)
{
    int64_t *off = NULL;
    int64_t nc = find_components(M, W, &off);
    if (nc < 0) return hbli_nomem(d, "untangling components");
    if (nc == 0) {
        free(off);
        return HBL_OK;
    }
    int par = nc > 1 && (o->parallel.run || o->parallel.threads > 1);
    comp_job J;
    memset(&J, 0, sizeof J);
    J.M = M;
    J.W = W;
    J.o = o;
    J.last_resort = last_resort;
    J.deadline = deadline;
    J.work_left = work_left;
    J.total_hexes = off[nc] > 0 ? off[nc] : 1;
    J.off = off;
    J.parent = d;
    J.ss = hbli_calloc((size_t)nc, sizeof *J.ss);
    J.st = hbli_calloc((size_t)nc, sizeof *J.st);
    J.nf = hbli_calloc((size_t)nc, sizeof *J.nf);
    J.ran = hbli_calloc((size_t)nc, 1);
    hbli_diag_share *sh = par ? hbli_diag_share_new(d) : NULL;
    if (par) J.d = hbli_calloc((size_t)nc, sizeof *J.d);
    hbl_status st = HBL_OK;
    if (!J.ss || !J.st || !J.nf || !J.ran || (par && (!sh || !J.d))) {
        st = hbli_nomem(d, "untangling components");
    } else {
        for (int64_t c = 0; par && c < nc; c++) hbli_diag_share_child(sh, J.d + c);
        int64_t *order = par ? largest_first(off, nc) : NULL;
        J.order = order;
        hbli_parallel_for(par ? &o->parallel : NULL, nc, solve_one, &J);
        free(order);
        /* in component order: the first error, and the figures of the problems that ran */
        for (int64_t c = 0; c < nc; c++) {
            if (!J.ran[c]) {
                r->budget_hit = 1;
                continue;
            }
            if (J.d && d) d->n_warnings += J.d[c].n_warnings;
            if (J.st[c] != HBL_OK) {
                if (st == HBL_OK) {
                    st = J.st[c];
                    if (J.d && d && d->status == HBL_OK) {
                        hbl_log_fn lf = d->log;
                        void *lu = d->log_user;
                        int64_t nw = d->n_warnings;
                        *d = J.d[c];
                        d->log = lf;
                        d->log_user = lu;
                        d->n_warnings = nw;
                    }
                }
                continue;
            }
            const solve_stats *ss = J.ss + c;
            r->n_problems += !ss->too_small;
            if (!ss->too_small && J.nf[c] > r->max_free) r->max_free = J.nf[c];
            r->outer_iterations += ss->outer;
            r->inner_iterations += ss->inner;
            r->evaluations += ss->evals;
            r->work += ss->work;
            r->budget_hit |= ss->budget_hit;
            r->cavities_grown += ss->too_small;
        }
    }
    hbli_diag_share_free(sh);
    free(J.d);
    free(J.ss);
    free(J.st);
    free(J.nf);
    free(J.ran);
    free(off);
    return st;
}

static void measure(const mesh *M, int64_t *inverted, int64_t *locked, double *min_sj)
{
    *inverted = sweep_run(M, SWEEP_MEASURE, 0, NULL, locked, min_sj);
    if (*inverted >= 0) return;
    *inverted = 0;
    *locked = 0;
    *min_sj = 1.0;
    for (int64_t h = 0; h < M->nh; h++) {
        unsigned b = hex_inversion(M, h);
        if (b) {
            (*inverted)++;
            if (!repairable(b)) (*locked)++;
        }
        double s = hex_sj(M, h);
        if (s < *min_sj) *min_sj = s;
    }
}

static int64_t count_all_inverted(const mesh *M)
{
    int64_t n = sweep_run(M, SWEEP_INVERTED, 0, NULL, NULL, NULL);
    if (n >= 0) return n;
    n = 0;
    for (int64_t h = 0; h < M->nh; h++) n += hex_inversion(M, h) != 0;
    return n;
}

static hbl_status check_input(int64_t np, const double *xyz, int64_t nh, const int32_t *hv,
                              const hbl_untangle_options *o, hbl_diag *d)
{
    if (np < 0 || nh < 0 || (np > 0 && !xyz) || (nh > 0 && !hv) || np > INT32_MAX ||
        nh > INT32_MAX / 8)
        return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0,
                         "hbl_untangle: bad counts or NULL arrays");
    if (!(o->theta >= 0 && o->theta <= 1) || o->max_outer < 1 || o->max_inner < 1 || o->cavity_outer < 1 ||
        o->cavity_layers < 0 || o->max_rounds < 1)
        return hbli_fail(d, HBL_ERR_USAGE, "bad-option", 0, 0,
                         "hbl_untangle: theta must be in [0,1], iteration counts >= 1, "
                         "cavity_layers >= 0");
    for (int64_t i = 0; i < 8 * nh; i++)
        if (hv[i] < 0 || hv[i] >= np)
            return hbli_fail(d, HBL_ERR_INPUT, "bad-vertex-index", 0, i / 8 + 1,
                             "hex %lld refers to vertex %lld of %lld", (long long)(i / 8 + 1),
                             (long long)hv[i] + 1, (long long)np);
    for (int64_t i = 0; i < 3 * np; i++)
        if (!isfinite(xyz[i]))
            return hbli_fail(d, HBL_ERR_INPUT, "bad-coordinate", 0, i / 3 + 1,
                             "vertex %lld has a non-finite coordinate", (long long)(i / 3 + 1));
    return HBL_OK;
}

hbl_status hbl_untangle(int64_t n_points, double *xyz, const uint8_t *fixed, int64_t n_hexes,
                        const int32_t *hex_vtx, const double *ref,
                        const hbl_untangle_options *opts, hbl_untangle_result *r,
                        hbl_diag *d)
{
    double t0 = hbli_now();
    hbl_untangle_options o;
    if (opts) o = *opts;
    else hbl_untangle_default_options(&o);
    hbl_untangle_result dummy;
    if (!r) r = &dummy;
    memset(r, 0, sizeof *r);
    hbl_status st = check_input(n_points, xyz, n_hexes, hex_vtx, &o, d);
    if (st != HBL_OK) return st;

    mesh M = {n_points, n_hexes, xyz, fixed, hex_vtx, ref, NULL, NULL, o.anchor, o.radius,
              o.fan_hexes, o.ref_diagonal, &o.parallel, ref ? NULL : o.target, o.target_user};
    scratch W = {0};
    double deadline = o.time_limit > 0 ? t0 + o.time_limit : 0;
    W.mark = hbli_calloc((size_t)n_hexes, 1);
    if (!W.mark) {
        st = hbli_nomem(d, "untangling scratch");
        goto done;
    }
    measure(&M, &r->inverted_before, &r->inverted_after, &r->min_sj_before);
    int64_t n_seed = mark_seeds(&M, W.mark, o.sj_threshold);
    /* the adjacency and the cavity scratch only when there is work (a layer with none
     * keeps the memory for the checks after) */
    if (n_seed > 0) {
        st = build_adjacency(&M, d);
        if (st != HBL_OK) goto done;
        W.local = hbli_malloc((size_t)n_points, sizeof(int32_t));
        W.comp = hbli_malloc((size_t)n_hexes, sizeof(int32_t));
        W.queue = hbli_malloc((size_t)n_hexes, sizeof(int32_t));
        W.list = hbli_malloc((size_t)n_hexes, sizeof(int32_t));
        if (!W.local || !W.comp || !W.queue || !W.list) {
            st = hbli_nomem(d, "untangling scratch");
            goto done;
        }
        for (int64_t v = 0; v < n_points; v++) W.local[v] = -1;
    }
    int k = o.cavity_layers, no_gain = 0;
    int64_t inv_prev = r->inverted_before;
    if (k == 0 && n_seed > 0) memset(W.mark, 1, (size_t)n_hexes);
    while (n_seed > 0 && r->rounds < o.max_rounds) {
        if (k > 0) grow(&M, &W, k);
        int64_t nm = 0;
        for (int64_t h = 0; h < n_hexes; h++) nm += W.mark[h];
        if ((double)nm > o.whole_fraction * (double)n_hexes && nm < n_hexes) {
            /* cavities this large save little and their rims get in the way */
            memset(W.mark, 1, (size_t)n_hexes);
            nm = n_hexes;
        }
        r->whole_mesh |= nm == n_hexes;
        double tr = hbli_now();
        int64_t np0 = r->n_problems, grown0 = r->cavities_grown;
        int64_t work_left = o.max_work > 0 ? (o.max_work > r->work ? o.max_work - r->work : 0) : -1;
        st = solve_components(&M, &W, &o, r->rounds + 1 == o.max_rounds, deadline, work_left, r, d);
        hbli_info(d, 2, "untangle round %d: %lld seeds, k %d, %lld hexes in %lld cavities "
                  "(%lld more too small), %.3f s", r->rounds + 1, (long long)n_seed, k,
                  (long long)nm, (long long)(r->n_problems - np0),
                  (long long)(r->cavities_grown - grown0), hbli_now() - tr);
        r->rounds++;
        if (st != HBL_OK) goto done;
        if ((deadline > 0 && hbli_now() > deadline) || (o.max_work > 0 && r->work >= o.max_work)) {
            r->budget_hit = 1;
            break;
        }
        /* next round: the hexes still inverted or poor (a cavity's locked rim can leave
         * poor hexes just inside it), with a larger neighbourhood */
        n_seed = mark_seeds(&M, W.mark, o.sj_threshold);
        if (n_seed == 0 || nm == n_hexes) break;
        /* two larger cavities in a row that repaired nothing: what is left is not in
         * the cavities' way but pinned (the geometry stage then thins the layer there),
         * and growing on to the whole mesh would cost minutes for nothing. A round
         * whose cavities were found too small and grown unsolved tried nothing there. */
        int64_t inv = count_all_inverted(&M);
        no_gain = inv >= inv_prev && r->cavities_grown == grown0 ? no_gain + 1 : 0;
        inv_prev = inv;
        if (no_gain >= 2 && inv > 0) break;
        k = k > 0 ? 2 * k : 1;
    }
    measure(&M, &r->inverted_after, &r->inverted_locked, &r->min_sj_after);
    r->seconds = hbli_now() - t0;
    if (r->inverted_after > 0) {
        int64_t first = 0;
        while (first < n_hexes && !hex_inversion(&M, first)) first++;
        st = hbli_fail(d, r->budget_hit ? HBL_ERR_BUDGET : HBL_ERR_INFEASIBLE,
                       r->budget_hit ? "untangle-budget" : "still-tangled", 0, first + 1,
                       "%lld hexes still inverted after untangling (first: hex %lld; %lld "
                       "with an inverted corner of fixed vertices only)%s",
                       (long long)r->inverted_after, (long long)(first + 1),
                       (long long)r->inverted_locked,
                       r->budget_hit ? "; the time or iteration budget ended the work" : "");
    }
done:
    r->seconds = hbli_now() - t0;
    free(M.vh_off);
    free(M.vh);
    free(W.local);
    free(W.comp);
    free(W.queue);
    free(W.list);
    free(W.mark);
    return st;
}

/* Energy and gradient of the whole mesh with every non-fixed vertex free and targets as in
 * hbl_untangle (tests compare it with finite differences). grad: [3 n_points], zero at
 * fixed vertices. Returns NAN on failure. */
double hbli_untangle_energy(int64_t n_points, const double *xyz, const uint8_t *fixed,
                            int64_t n_hexes, const int32_t *hex_vtx, const double *ref,
                            double eps, double theta, double *grad)
{
    mesh M = {n_points, n_hexes, (double *)(uintptr_t)xyz, fixed, hex_vtx, ref, NULL, NULL,
              NULL, NULL, NULL, 0, NULL, NULL, NULL};
    scratch W = {0};
    problem P;
    double E = NAN;
    memset(&P, 0, sizeof P);
    if (build_adjacency(&M, NULL) != HBL_OK) goto out;
    W.local = hbli_malloc((size_t)n_points, sizeof(int32_t));
    W.comp = hbli_calloc((size_t)n_hexes, sizeof(int32_t)); /* everything component 0 */
    W.list = hbli_malloc((size_t)n_hexes, sizeof(int32_t));
    if (!W.local || !W.comp || !W.list) goto out;
    for (int64_t v = 0; v < n_points; v++) W.local[v] = -1;
    for (int64_t h = 0; h < n_hexes; h++) W.list[h] = (int32_t)h;
    if (problem_build(&M, &W, W.list, n_hexes, 0, &P, NULL) != HBL_OK) goto out;
    if (problem_targets(&M, &P, NULL) != HBL_OK) goto out;
    P.eps = eps;
    P.theta = theta;
    double *x = hbli_malloc((size_t)(3 * P.nf), sizeof(double));
    double *g = hbli_malloc((size_t)(3 * P.nf), sizeof(double));
    if (x && g) {
        for (int64_t i = 0; i < P.nf; i++)
            memcpy(x + 3 * i, xyz + 3 * (int64_t)P.free_vtx[i], 3 * sizeof(double));
        E = problem_energy(&P, x, g);
        memset(grad, 0, sizeof(double) * 3 * (size_t)n_points);
        for (int64_t i = 0; i < P.nf; i++)
            memcpy(grad + 3 * (int64_t)P.free_vtx[i], g + 3 * i, 3 * sizeof(double));
    }
    free(x);
    free(g);
out:
    problem_free(&P);
    free(M.vh_off);
    free(M.vh);
    free(W.local);
    free(W.comp);
    free(W.list);
    return E;
}
