/* t_quality.c -- corner determinants, scaled Jacobian and SICN on hand-checked elements
 * (values derived by hand below, and the Gmsh figure of CONVENTIONS.md B.8). */
#include "test.h"

#include "hexbl.h"
#include "hbl_internal.h"

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

typedef double hexp[8][3];

static const hexp unit_cube = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                               {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};

static void box(double a, double b, double c, hexp p)
{
    for (int i = 0; i < 8; i++) {
        p[i][0] = unit_cube[i][0] * a;
        p[i][1] = unit_cube[i][1] * b;
        p[i][2] = unit_cube[i][2] * c;
    }
}

#define CP(p) ((const double(*)[3])(p))

TEST(unit_cube_is_perfect)
{
    double det[8];
    hbl_hex_corner_dets(unit_cube, det);
    for (int c = 0; c < 8; c++) CHECK_NEAR(det[c], 1.0, 1e-15);
    CHECK_NEAR(hbl_hex_scaled_jacobian(unit_cube), 1.0, 1e-15);
    CHECK_NEAR(hbl_hex_sicn(unit_cube), 1.0, 1e-15);
}

/* Top face shifted by s along x: every corner matrix is [[1,0,s],[0,1,0],[0,0,1]] up to
 * signs and column order, so det = 1, SJ = 1/sqrt(1+s^2) and, with inverse
 * [[1,0,-s],[0,1,0],[0,0,1]], SICN = 3 / (3 + s^2). */
TEST(sheared_cube)
{
    const double s = 1.0;
    hexp p;
    box(1, 1, 1, p);
    for (int i = 4; i < 8; i++) p[i][0] += s;
    double det[8];
    hbl_hex_corner_dets(CP(p), det);
    for (int c = 0; c < 8; c++) CHECK_NEAR(det[c], 1.0, 1e-15);
    CHECK_NEAR(hbl_hex_scaled_jacobian(CP(p)), 1.0 / sqrt(1 + s * s), 1e-15);
    CHECK_NEAR(hbl_hex_sicn(CP(p)), 3.0 / (3.0 + s * s), 1e-15);
}

/* 1 x 1 x 0.2 box: SJ 1 (a box), SICN 3/sqrt((1+1+0.04)(1+1+25)) = 0.404226 (Gmsh). */
TEST(flattened_box)
{
    hexp p;
    box(1, 1, 0.2, p);
    double det[8];
    hbl_hex_corner_dets(CP(p), det);
    for (int c = 0; c < 8; c++) CHECK_NEAR(det[c], 0.2, 1e-15);
    CHECK_NEAR(hbl_hex_scaled_jacobian(CP(p)), 1.0, 1e-15);
    CHECK_NEAR(hbl_hex_sicn(CP(p)), 3.0 / sqrt(2.04 * 27.0), 1e-15);
    CHECK_NEAR(hbl_hex_sicn(CP(p)), 0.404226, 5e-7);
    /* the BL caveat of B.8: a box a x b x c gives 3/sqrt((a2+b2+c2)(1/a2+1/b2+1/c2)) */
    box(2, 0.5, 0.1, p);
    CHECK_NEAR(hbl_hex_sicn(CP(p)),
               3.0 / sqrt((4 + 0.25 + 0.01) * (0.25 + 4 + 100)), 1e-14);
}

/* Top and bottom swapped: the mirror image, every corner det -1, SJ and SICN -1. */
TEST(inverted_hex)
{
    hexp p;
    for (int i = 0; i < 8; i++)
        for (int k = 0; k < 3; k++) p[i][k] = unit_cube[(i + 4) % 8][k];
    double det[8];
    hbl_hex_corner_dets(CP(p), det);
    for (int c = 0; c < 8; c++) CHECK_NEAR(det[c], -1.0, 1e-15);
    CHECK_NEAR(hbl_hex_scaled_jacobian(CP(p)), -1.0, 1e-15);
    CHECK_NEAR(hbl_hex_sicn(CP(p)), -1.0, 1e-15);
    /* one vertex pushed through the opposite face inverts only its own corner region */
    box(1, 1, 1, p);
    p[6][0] = p[6][1] = p[6][2] = -0.5;
    hbl_hex_corner_dets(CP(p), det);
    CHECK(det[6] < 0);
    CHECK(det[0] > 0);
    CHECK(hbl_hex_scaled_jacobian(CP(p)) < 0);
    CHECK(hbl_hex_sicn(CP(p)) < 0);
}

TEST(zero_length_edge_is_worst)
{
    hexp p;
    box(1, 1, 1, p);
    p[1][0] = 0; /* P1 = P0 */
    CHECK(hbl_hex_scaled_jacobian(CP(p)) == -1.0);
    CHECK(hbl_hex_sicn(CP(p)) <= 0.0);
    hbl_hex_quality_info q;
    hbl_hex_quality(CP(p), &q);
    CHECK(q.min_sj == -1.0 && q.min_det <= 0.0);
}

/* Affine images: det scales by det(A) at every corner, SJ and SICN are invariant under
 * rotation and uniform scaling. */
TEST(affine_invariance)
{
    double c = cos(0.7), s = sin(0.7), k = 3.5;
    double A[3][3] = {{k * c, -k * s, 0}, {k * s, k * c, 0}, {0, 0, k}};
    hexp p, q;
    box(1, 0.5, 0.3, p);
    p[6][0] += 0.2; /* a non-box so that SJ < 1 */
    p[5][2] -= 0.1;
    for (int i = 0; i < 8; i++)
        for (int r = 0; r < 3; r++)
            q[i][r] = A[r][0] * p[i][0] + A[r][1] * p[i][1] + A[r][2] * p[i][2] + 7.0;
    double dp[8], dq[8];
    hbl_hex_corner_dets(CP(p), dp);
    hbl_hex_corner_dets(CP(q), dq);
    for (int i = 0; i < 8; i++) CHECK_NEAR(dq[i], k * k * k * dp[i], 1e-12);
    CHECK(hbl_hex_scaled_jacobian(CP(p)) < 0.999);
    CHECK_NEAR(hbl_hex_scaled_jacobian(CP(q)), hbl_hex_scaled_jacobian(CP(p)), 1e-13);
    CHECK_NEAR(hbl_hex_sicn(CP(q)), hbl_hex_sicn(CP(p)), 1e-13);
}

TEST(mesh_statistics_count_inverted)
{
    /* two hexes side by side, the second mirrored */
    double xyz[12 * 3];
    for (int j = 0; j < 3; j++)
        for (int i = 0; i < 2; i++)
            for (int kz = 0; kz < 2; kz++) {
                int v = j + 3 * i + 6 * kz; /* x index j, y index i, z index kz */
                xyz[3 * v] = j;
                xyz[3 * v + 1] = i;
                xyz[3 * v + 2] = kz;
            }
    int32_t hex[16] = {0, 1, 4, 3, 6, 7, 10, 9, /* valid */
                       7, 8, 11, 10, 1, 2, 5, 4 /* top and bottom swapped */};
    hbl_mesh_quality mq;
    hbl_mesh_hex_quality(xyz, 2, hex, &mq);
    CHECK(mq.n_hexes == 2 && mq.n_inverted == 1);
    CHECK_NEAR(mq.min_sj, -1.0, 1e-15);
    CHECK_NEAR(mq.mean_sj, 0.0, 1e-15);
}

/* A host runner that runs the tasks backwards on its one thread: the order must not matter. */
static void backwards(void *host, int64_t n, hbl_task_fn task, void *user)
{
    int *calls = host;
    (*calls)++;
    for (int64_t i = n - 1; i >= 0; i--) task(user, i);
}

/* hbl_mesh_hex_quality_parallel gives hbl_mesh_hex_quality's figures bit for bit, and
 * hbli_count_inverted its count of inverted hexes, with 1 and 3 threads and the backwards
 * runner: a 30 x 30 x 30 grid (27000 hexes, several
 * pieces) with jittered nodes (many inverted hexes, sums of values of every sign),
 * some hexes flat (zero determinants) and one node sent far off. */
TEST(parallel_figures_same)
{
    enum { N = 30, NP = (N + 1) * (N + 1) * (N + 1), NH = N * N * N };
    double *xyz = malloc(sizeof(double) * 3 * NP);
    int32_t *hv = malloc(sizeof(int32_t) * 8 * NH);
    uint64_t s = 12345;
    for (int k = 0; k <= N; k++)
        for (int j = 0; j <= N; j++)
            for (int i = 0; i <= N; i++) {
                int v = i + (N + 1) * (j + (N + 1) * k);
                int idx[3] = {i, j, k};
                for (int c = 0; c < 3; c++) {
                    s = s * 6364136223846793005ULL + 1442695040888963407ULL;
                    double r = (double)(s >> 11) / 9007199254740992.0 - 0.5;
                    xyz[3 * v + c] = idx[c] + 0.9 * r;
                }
                if (k == 7) xyz[3 * v + 2] = 7; /* a flat plane of nodes */
            }
    xyz[3 * 1000] = 1e6;
    static const int cube[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                                   {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
    for (int k = 0; k < N; k++)
        for (int j = 0; j < N; j++)
            for (int i = 0; i < N; i++) {
                int h = i + N * (j + N * k);
                for (int c = 0; c < 8; c++)
                    hv[8 * h + c] = (i + cube[c][0]) + (N + 1) * ((j + cube[c][1]) + (N + 1) * (k + cube[c][2]));
            }
    /* hexes of the flat plane, collapsed onto it: every corner determinant 0 */
    for (int h = 0; h < N * N; h++)
        for (int c = 4; c < 8; c++) hv[8 * (6 * N * N + h) + c] = hv[8 * (6 * N * N + h) + c - 4];
    hbl_mesh_quality q0;
    hbl_mesh_hex_quality(xyz, NH, hv, &q0);
    CHECK(q0.n_inverted > NH / 10 && q0.n_inverted < NH);
    int calls = 0;
    for (int run = 0; run < 3; run++) {
        hbl_parallel par = {run == 0 ? 1 : 3, NULL, NULL};
        if (run == 2) {
            par.threads = 0;
            par.run = backwards;
            par.host = &calls;
        }
        hbl_mesh_quality q;
        memset(&q, 0xab, sizeof q);
        hbl_mesh_hex_quality_parallel(xyz, NH, hv, &par, &q);
        CHECKF(!memcmp(&q, &q0, sizeof q), "run %d: inverted %lld / %lld, mean SICN %.17g / "
               "%.17g, min SJ %.17g / %.17g", run, (long long)q.n_inverted,
               (long long)q0.n_inverted, q.mean_sicn, q0.mean_sicn, q.min_sj, q0.min_sj);
        /* the count of inverted hexes alone is the same count */
        int64_t ni = hbli_count_inverted(xyz, NH, hv, &par);
        CHECKF(ni == q0.n_inverted, "run %d: hbli_count_inverted %lld, n_inverted %lld", run,
               (long long)ni, (long long)q0.n_inverted);
    }
    CHECK(calls == 2);
    free(xyz);
    free(hv);
}

/* Quads: square 1, rectangle 1 x 0.2 gives 2*0.2/(1+0.04) at every corner, a 60 degree
 * rhombus 2 sin 60 / 2, a quad against the given normal is negative. */
TEST(quad_sicn)
{
    double sq[4][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
    CHECK_NEAR(hbl_quad_sicn(CP(sq), NULL), 1.0, 1e-15);
    double up[3] = {0, 0, 1}, down[3] = {0, 0, -1};
    CHECK_NEAR(hbl_quad_sicn(CP(sq), up), 1.0, 1e-15);
    CHECK_NEAR(hbl_quad_sicn(CP(sq), down), -1.0, 1e-15);
    double re[4][3] = {{0, 0, 0}, {1, 0, 0}, {1, 0.2, 0}, {0, 0.2, 0}};
    CHECK_NEAR(hbl_quad_sicn(CP(re), NULL), 0.4 / 1.04, 1e-15);
    double h = sqrt(3.0) / 2;
    double rh[4][3] = {{0, 0, 0}, {1, 0, 0}, {1.5, h, 0}, {0.5, h, 0}};
    CHECK_NEAR(hbl_quad_sicn(CP(rh), NULL), h, 1e-15);
    /* a bow-tie (2 and 3 swapped) is folded: some corner is negative */
    double bt[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};
    CHECK(hbl_quad_sicn(CP(bt), up) < 0);
    /* a collapsed corner is not good */
    double co[4][3] = {{0, 0, 0}, {0, 0, 0}, {1, 1, 0}, {0, 1, 0}};
    CHECK(hbl_quad_sicn(CP(co), up) <= 0);
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    RUN(unit_cube_is_perfect);
    RUN(sheared_cube);
    RUN(flattened_box);
    RUN(inverted_hex);
    RUN(zero_length_edge_is_worst);
    RUN(affine_invariance);
    RUN(mesh_statistics_count_inverted);
    RUN(parallel_figures_same);
    RUN(quad_sicn);
    TEST_MAIN_END();
}
