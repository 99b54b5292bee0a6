/* t_quality.c -- corner determinants, scaled Jacobian and SICN on hand-checked elements
 * (values derived by hand below, and the Gmsh figure of CONVENTIONS.md B.8). */
#include "test.h"

#include "hexbl.h"

#include <stdint.h>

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
    RUN(quad_sicn);
    TEST_MAIN_END();
}
