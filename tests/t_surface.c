/* t_surface.c -- validated topology (surface.c) and ideal valences (ideal.c). */
#include "test.h"

#include "hexbl.h"
#include "testmesh.h"

#include <math.h>

#define PI 3.14159265358979323846

/* ---- invariants every valid surface must satisfy ------------------------------------- */

/* Checks the documented invariants of hbl_surface: edges a<b with e_face[2e] traversing
 * a->b, every face corner's edge joins its corner to the next one, stars are cycles
 * e_1 f_1 e_2 ... with f_k containing e_k and e_{k+1} in the stated orientation. */
static int surface_invariants_hold(const hbl_surface *s)
{
    int ok = 1;
    for (int32_t e = 0; e < s->ne; e++) {
        int32_t a = s->e_vtx[2 * e], b = s->e_vtx[2 * e + 1];
        ok &= a < b;
        for (int k = 0; k < 2; k++) {
            int32_t f = s->e_face[2 * e + k];
            int found = 0;
            for (int64_t c = s->f_off[f]; c < s->f_off[f + 1]; c++) {
                int64_t nx = c + 1 < s->f_off[f + 1] ? c + 1 : s->f_off[f];
                if (s->f_edge[c] == e) {
                    found = 1;
                    /* k == 0: traverses a->b; k == 1: b->a */
                    ok &= k == 0 ? (s->f_vtx[c] == a && s->f_vtx[nx] == b)
                                 : (s->f_vtx[c] == b && s->f_vtx[nx] == a);
                }
            }
            ok &= found;
        }
    }
    for (int32_t v = 0; v < s->nv; v++) {
        int64_t o = s->star_off[v], m = s->star_off[v + 1] - o;
        ok &= m >= 3; /* every vertex of these closed test surfaces has >= 3 faces */
        for (int64_t k = 0; k < m; k++) {
            int32_t ek = s->star_edge[o + k], ek1 = s->star_edge[o + (k + 1) % m];
            int32_t f = s->star_face[o + k];
            /* f has corners (.., p, v, q, ..): e_k = (v,q) leaves v, e_{k+1} = (p,v) enters */
            int64_t c = -1;
            for (int64_t i = s->f_off[f]; i < s->f_off[f + 1]; i++)
                if (s->f_vtx[i] == v) c = i;
            if (c < 0) return 0;
            int64_t pc = c > s->f_off[f] ? c - 1 : s->f_off[f + 1] - 1;
            ok &= s->f_edge[c] == ek && s->f_edge[pc] == ek1;
        }
    }
    return ok;
}

static double signed_volume(const hbl_surface *s)
{
    double v6 = 0;
    for (int32_t f = 0; f < s->nf; f++) {
        int64_t o = s->f_off[f], n = s->f_off[f + 1] - o;
        const double *p0 = s->xyz + 3 * (int64_t)s->f_vtx[o];
        for (int64_t i = 1; i + 1 < n; i++) {
            const double *p1 = s->xyz + 3 * (int64_t)s->f_vtx[o + i];
            const double *p2 = s->xyz + 3 * (int64_t)s->f_vtx[o + i + 1];
            v6 += p0[0] * (p1[1] * p2[2] - p1[2] * p2[1]) - p0[1] * (p1[0] * p2[2] - p1[2] * p2[0]) +
                  p0[2] * (p1[0] * p2[1] - p1[1] * p2[0]);
        }
    }
    return v6 / 6;
}

static hbl_status build(hbl_soup *soup, hbl_surface *s, hbl_diag *d)
{
    memset(d, 0, sizeof *d);
    return hbl_surface_build(soup, "test.msh", s, d);
}

/* ---- valid surfaces -------------------------------------------------------------------- */

TEST(cube_topology)
{
    hbl_soup soup;
    tm_cube(&soup, 3);
    hbl_surface s;
    hbl_diag d;
    CHECK(build(&soup, &s, &d) == HBL_OK);
    /* 6 faces of 3x3: V = 6*9 - ... Euler: V - E + F = 2, F = 54, E = 108, V = 56 */
    CHECK(s.nf == 54 && s.ne == 108 && s.nv == 56);
    CHECK(s.n_comp == 1 && s.n_flipped == 0);
    CHECK(s.n_merged == 4 * 54 - 56);
    CHECK(surface_invariants_hold(&s));
    CHECK_NEAR(signed_volume(&s), 1.0, 1e-12);
    hbl_surface_free(&s);
    hbl_soup_free(&soup);
}

TEST(orientation_repaired_after_random_flips)
{
    hbl_soup soup;
    tm_lblock(&soup, 2);
    uint64_t r = 12345;
    int64_t nflip = 0;
    for (int64_t f = 0; f < soup.n_faces; f++) {
        r = r * 6364136223846793005ULL + 1442695040888963407ULL;
        if ((r >> 33) & 1) {
            tm_flip(&soup, f);
            nflip++;
        }
    }
    hbl_surface s;
    hbl_diag d;
    CHECK(build(&soup, &s, &d) == HBL_OK);
    CHECK(s.n_flipped == nflip);
    CHECK(surface_invariants_hold(&s));
    CHECK_NEAR(signed_volume(&s), 3.0, 1e-12);
    hbl_surface_free(&s);
    /* everything reversed: all faces flipped back, volume positive */
    for (int64_t f = 0; f < soup.n_faces; f++) tm_flip(&soup, f);
    CHECK(build(&soup, &s, &d) == HBL_OK);
    CHECK(s.n_flipped == soup.n_faces - nflip);
    CHECK_NEAR(signed_volume(&s), 3.0, 1e-12);
    hbl_surface_free(&s);
    hbl_soup_free(&soup);
}

TEST(box_with_cavity_faces_into_cavity)
{
    /* 3x3x3 voxels minus the centre: outer shell and a cavity shell (nested) */
    unsigned char f[27];
    for (int i = 0; i < 27; i++) f[i] = 1;
    f[13] = 0;
    hbl_soup soup;
    voxel_soup(&soup, 3, 3, 3, f, 1);
    /* flip every face of the cavity (the voxel generator orients it correctly already:
     * make the test meaningful by flipping the whole soup) */
    for (int64_t i = 0; i < soup.n_faces; i++) tm_flip(&soup, i);
    hbl_surface s;
    hbl_diag d;
    CHECK(build(&soup, &s, &d) == HBL_OK);
    CHECK(s.n_comp == 2);
    CHECK(surface_invariants_hold(&s));
    /* outer volume 27 minus cavity 1 */
    CHECK_NEAR(signed_volume(&s), 26.0, 1e-12);
    /* each component: the outer one positive, the cavity one negative */
    double vol[2] = {0, 0};
    for (int32_t fi = 0; fi < s.nf; fi++) {
        int64_t o = s.f_off[fi];
        const double *p0 = s.xyz + 3 * (int64_t)s.f_vtx[o];
        for (int64_t i = 1; i + 1 < s.f_off[fi + 1] - o; i++) {
            const double *p1 = s.xyz + 3 * (int64_t)s.f_vtx[o + i];
            const double *p2 = s.xyz + 3 * (int64_t)s.f_vtx[o + i + 1];
            vol[s.f_comp[fi]] += (p0[0] * (p1[1] * p2[2] - p1[2] * p2[1]) -
                                  p0[1] * (p1[0] * p2[2] - p1[2] * p2[0]) +
                                  p0[2] * (p1[0] * p2[1] - p1[1] * p2[0])) / 6;
        }
    }
    CHECK((vol[0] > 0) != (vol[1] > 0));
    CHECK_NEAR(fabs(vol[0]) + fabs(vol[1]), 28.0, 1e-12);
    hbl_surface_free(&s);
    hbl_soup_free(&soup);
}

TEST(torus_has_genus_one)
{
    /* ring of 8 voxels around a hole */
    unsigned char f[9] = {1, 1, 1, 1, 0, 1, 1, 1, 1};
    hbl_soup soup;
    voxel_soup(&soup, 3, 3, 1, f, 2);
    hbl_surface s;
    hbl_diag d;
    CHECK(build(&soup, &s, &d) == HBL_OK);
    CHECK(s.nv - s.ne + s.nf == 0); /* chi = 2 - 2g, g = 1 */
    CHECK(surface_invariants_hold(&s));
    hbl_surface_free(&s);
    hbl_soup_free(&soup);
}

/* ---- refusals: each names its kind -------------------------------------------------- */

static void expect_refusal(hbl_soup *soup, const char *kind)
{
    hbl_surface s;
    hbl_diag d;
    hbl_status st = build(soup, &s, &d);
    CHECKF(st == HBL_ERR_INPUT, "expected %s, got status %d", kind, (int)st);
    CHECKF(!strcmp(d.kind, kind), "kind '%s' (message: %s), expected '%s'", d.kind, d.message, kind);
    CHECKF(strstr(d.message, "test.msh") != NULL, "message names the file: %s", d.message);
    CHECK(s.xyz == NULL && s.f_off == NULL); /* nothing left allocated */
}

TEST(refuses_open_surface)
{
    hbl_soup soup;
    tm_cube(&soup, 2);
    soup.n_faces--; /* drop the last quad */
    expect_refusal(&soup, "open-edge");
    soup.n_faces++;
    hbl_soup_free(&soup);
}

TEST(refuses_non_manifold_edge)
{
    /* two cubes sharing an edge: voxels (0,0,0) and (1,1,0) */
    unsigned char f[4] = {1, 0, 0, 1};
    hbl_soup soup;
    voxel_soup(&soup, 2, 2, 1, f, 1);
    expect_refusal(&soup, "non-manifold-edge");
    hbl_soup_free(&soup);
}

TEST(refuses_non_manifold_vertex)
{
    /* two cubes sharing a vertex: voxels (0,0,0) and (1,1,1) */
    unsigned char f[8] = {1, 0, 0, 0, 0, 0, 0, 1};
    hbl_soup soup;
    voxel_soup(&soup, 2, 2, 2, f, 1);
    expect_refusal(&soup, "non-manifold-vertex");
    hbl_soup_free(&soup);
}

TEST(refuses_degenerate_and_zero_area_faces)
{
    hbl_soup soup;
    tm_cube(&soup, 1);
    soup.face_vtx[2] = soup.face_vtx[1]; /* a quad with a repeated vertex ... */
    soup.face_vtx[3] = soup.face_vtx[0]; /* ... two distinct only */
    expect_refusal(&soup, "degenerate-face");
    hbl_soup_free(&soup);

    tm_cube(&soup, 1);
    /* collapse face 0 onto a line: move its corner 2 and 3 onto corners 1 and 0's line */
    for (int c = 0; c < 3; c++) {
        soup.xyz[3 * soup.face_vtx[2] + c] = 2 * soup.xyz[3 * soup.face_vtx[1] + c] - soup.xyz[3 * soup.face_vtx[0] + c];
        soup.xyz[3 * soup.face_vtx[3] + c] = 3 * soup.xyz[3 * soup.face_vtx[1] + c] - 2 * soup.xyz[3 * soup.face_vtx[0] + c];
    }
    expect_refusal(&soup, "zero-area-face");
    hbl_soup_free(&soup);
}

TEST(refuses_nan_and_bad_index_and_duplicates)
{
    hbl_soup soup;
    tm_cube(&soup, 1);
    soup.xyz[4] = NAN;
    expect_refusal(&soup, "nan-coordinate");
    soup.xyz[4] = INFINITY;
    expect_refusal(&soup, "nan-coordinate");
    hbl_soup_free(&soup);

    tm_cube(&soup, 1);
    soup.face_vtx[5] = (int32_t)soup.n_points;
    expect_refusal(&soup, "bad-index");
    hbl_soup_free(&soup);

    /* a duplicate face: append a copy of face 0 */
    tm_cube(&soup, 2);
    tm_builder b = {&soup, 3 * soup.n_points, soup.n_faces + 1, soup.face_off[soup.n_faces], soup.n_faces};
    int32_t v[4] = {soup.face_vtx[0], soup.face_vtx[1], soup.face_vtx[2], soup.face_vtx[3]};
    tm_face(&b, 4, v, 9);
    expect_refusal(&soup, "duplicate-face");
    hbl_soup_free(&soup);

    /* two copies of one quad glued along all four edges: every edge has two faces, so
     * only the component check can see it */
    memset(&soup, 0, sizeof soup);
    tm_builder pb = {&soup, 0, 0, 0, 0};
    int32_t q[4] = {tm_point(&pb, 0, 0, 0), tm_point(&pb, 1, 0, 0), tm_point(&pb, 1, 1, 0),
                    tm_point(&pb, 0, 1, 0)};
    tm_face(&pb, 4, q, 1);
    tm_face(&pb, 4, q, 1);
    expect_refusal(&soup, "duplicate-face");
    hbl_soup_free(&soup);
}

TEST(refuses_non_orientable)
{
    /* a Klein bottle: a 4x4 grid on the torus with one pair of sides identified with a
     * reversal; generic coordinates so that no face has zero area */
    hbl_soup soup;
    memset(&soup, 0, sizeof soup);
    tm_builder b = {&soup, 0, 0, 0, 0};
    const int n = 4;
    uint64_t r = 99;
    for (int i = 0; i < n * n; i++) {
        double c[3];
        for (int k = 0; k < 3; k++) {
            r = r * 6364136223846793005ULL + 1442695040888963407ULL;
            c[k] = (double)(r >> 11) / 9007199254740992.0;
        }
        tm_point(&b, c[0], c[1], c[2]);
    }
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            /* (i,j) -> id; wrapping in j with i reversed gives the Klein identification */
#define KID(I, J) ((J) < n ? (I) * n + (J) : (n - 1 - (I)) * n + ((J) - n))
            int i1 = (i + 1) % n;
            int32_t v[4] = {KID(i, j), KID(i1, j), KID(i1, j + 1), KID(i, j + 1)};
#undef KID
            tm_face(&b, 4, v, 1);
        }
    expect_refusal(&soup, "non-orientable");
    hbl_soup_free(&soup);
}

/* ---- ideal valences ------------------------------------------------------------------ */

TEST(cube_angles_exact)
{
    hbl_soup soup;
    tm_cube(&soup, 4);
    hbl_surface s;
    hbl_diag d;
    CHECK(build(&soup, &s, &d) == HBL_OK);
    hbl_ideal id;
    CHECK(hbl_ideal_compute(&s, &id, &d) == HBL_OK);
    int n90 = 0, n180 = 0, other = 0;
    for (int32_t e = 0; e < s.ne; e++) {
        if (fabs(id.alpha[e] - PI / 2) < 1e-12) {
            n90++;
            CHECK(id.lo[e] == 1 && id.hi[e] == 2 && id.nstar[e] == 1);
            CHECK_NEAR(id.x[e], 1.0, 1e-12);
        } else if (fabs(id.alpha[e] - PI) < 1e-12) {
            n180++;
            CHECK(id.lo[e] == 2 && id.hi[e] == 3 && id.nstar[e] == 2);
        } else
            other++;
    }
    CHECK(n90 == 12 * 4 && other == 0 && n180 == s.ne - 48);
    int corners = 0, ridge = 0, flat = 0;
    for (int32_t v = 0; v < s.nv; v++) {
        double w = id.omega[v];
        if (fabs(w - PI / 2) < 1e-12) {
            corners++;
            CHECK_NEAR(id.w[v], 1.0, 1e-12);
        } else if (fabs(w - PI) < 1e-12) ridge++;
        else if (fabs(w - 2 * PI) < 1e-12) flat++;
    }
    CHECK(corners == 8 && ridge == 12 * 3 && flat == s.nv - 8 - 36);
    hbl_ideal_free(&id);
    hbl_surface_free(&s);
    hbl_soup_free(&soup);
}

TEST(lblock_concave_edge_and_corner)
{
    hbl_soup soup;
    tm_lblock(&soup, 2);
    hbl_surface s;
    hbl_diag d;
    CHECK(build(&soup, &s, &d) == HBL_OK);
    hbl_ideal id;
    CHECK(hbl_ideal_compute(&s, &id, &d) == HBL_OK);
    int concave = 0;
    for (int32_t e = 0; e < s.ne; e++) {
        const double *a = s.xyz + 3 * (int64_t)s.e_vtx[2 * e], *b = s.xyz + 3 * (int64_t)s.e_vtx[2 * e + 1];
        int on_inner = a[0] == 1 && a[1] == 1 && b[0] == 1 && b[1] == 1;
        if (on_inner) {
            CHECK_NEAR(id.alpha[e], 1.5 * PI, 1e-12);
            CHECK(id.lo[e] == 2 && id.hi[e] == 4 && id.nstar[e] == 3);
            concave++;
        } else
            CHECK(fabs(id.alpha[e] - 1.5 * PI) > 1e-6);
    }
    CHECK(concave == 2); /* the inner vertical edge, subdivided in two */
    int concave_corners = 0;
    for (int32_t v = 0; v < s.nv; v++) {
        const double *x = s.xyz + 3 * (int64_t)v;
        if (x[0] == 1 && x[1] == 1 && (x[2] == 0 || x[2] == 1)) {
            CHECK_NEAR(id.omega[v], 1.5 * PI, 1e-12);
            concave_corners++;
        }
    }
    CHECK(concave_corners == 2);
    hbl_ideal_free(&id);
    hbl_surface_free(&s);
    hbl_soup_free(&soup);
}

TEST(pyramid_apex_solid_angle)
{
    /* a right square pyramid of base a and height h: apex solid angle
     * 4 arcsin(a^2 / (a^2 + 4 h^2)) */
    const double cases[][2] = {{2, 1}, {1, 1}, {1, 3}, {3, 0.5}};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        double a = cases[i][0], h = cases[i][1];
        hbl_soup soup;
        tm_pyramid(&soup, a, h);
        hbl_surface s;
        hbl_diag d;
        CHECK(build(&soup, &s, &d) == HBL_OK);
        hbl_ideal id;
        CHECK(hbl_ideal_compute(&s, &id, &d) == HBL_OK);
        int32_t apex = -1;
        for (int32_t v = 0; v < s.nv; v++)
            if (s.xyz[3 * v + 2] == h) apex = v;
        CHECK(apex >= 0);
        if (apex >= 0) CHECK_NEAR(id.omega[apex], 4 * asin(a * a / (a * a + 4 * h * h)), 1e-12);
        hbl_ideal_free(&id);
        hbl_surface_free(&s);
        hbl_soup_free(&soup);
    }
}

TEST(sphere_edges_all_flat)
{
    hbl_soup soup;
    tm_cube(&soup, 12);
    for (int64_t i = 0; i < soup.n_points; i++) {
        double *x = soup.xyz + 3 * i;
        double c[3] = {x[0] - 0.5, x[1] - 0.5, x[2] - 0.5};
        double l = sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
        for (int k = 0; k < 3; k++) x[k] = c[k] / l;
    }
    hbl_surface s;
    hbl_diag d;
    CHECK(build(&soup, &s, &d) == HBL_OK);
    hbl_ideal id;
    CHECK(hbl_ideal_compute(&s, &id, &d) == HBL_OK);
    double worst = 0, worst_v = 0;
    for (int32_t e = 0; e < s.ne; e++) {
        double dev = fabs(id.alpha[e] - PI);
        if (dev > worst) worst = dev;
        CHECK(id.lo[e] == 2 && id.nstar[e] == 2);
        CHECK(id.alpha[e] < PI); /* convex everywhere */
    }
    CHECKF(worst < 0.2, "largest deviation from flat %g rad", worst);
    for (int32_t v = 0; v < s.nv; v++) {
        double dev = 2 * PI - id.omega[v];
        CHECK(dev > 0); /* convex: a little less than a half-space */
        if (dev > worst_v) worst_v = dev;
    }
    /* a cone of small angle defect delta lacks about 2 sqrt(pi delta) of a half-space, so
     * the deficit is larger than the edge deviations; all still round to w = 4 (flat) */
    CHECKF(worst_v < 0.8, "largest solid-angle deficit %g sr", worst_v);
    for (int32_t v = 0; v < s.nv; v++) CHECK(floor(id.w[v] + 0.5) == 4);
    hbl_ideal_free(&id);
    hbl_surface_free(&s);
    hbl_soup_free(&soup);
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    RUN(cube_topology);
    RUN(orientation_repaired_after_random_flips);
    RUN(box_with_cavity_faces_into_cavity);
    RUN(torus_has_genus_one);
    RUN(refuses_open_surface);
    RUN(refuses_non_manifold_edge);
    RUN(refuses_non_manifold_vertex);
    RUN(refuses_degenerate_and_zero_area_faces);
    RUN(refuses_nan_and_bad_index_and_duplicates);
    RUN(refuses_non_orientable);
    RUN(cube_angles_exact);
    RUN(lblock_concave_edge_and_corner);
    RUN(pyramid_apex_solid_angle);
    RUN(sphere_edges_all_flat);
    TEST_MAIN_END();
}
