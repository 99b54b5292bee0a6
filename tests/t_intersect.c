/* t_intersect.c -- the self-intersection test of a surface (intersect.c, issue 15.3): two
 * cubes as one surface, moved against each other from apart through touching to crossing;
 * a vertex poking through the opposite face of a box; the diag names the faces. */
#include "test.h"

#include "hbl_internal.h"
#include "hexbl.h"
#include "testmesh.h"

/* The arrays as a soup (faces off[0..nf], corners vtx), built into a surface and checked
 * for self-intersections; the status, and the diag in *d. */
static hbl_status build_and_check(int64_t np, double *xyz, int64_t nf, int64_t *off,
                                  int32_t *vtx, const char *name, hbl_diag *d)
{
    hbl_soup soup;
    memset(&soup, 0, sizeof soup);
    soup.n_points = np;
    soup.xyz = xyz;
    soup.n_faces = nf;
    soup.face_off = off;
    soup.face_vtx = vtx;
    memset(d, 0, sizeof *d);
    hbl_surface s;
    hbl_status st = hbl_surface_build(&soup, name, &s, d);
    if (st == HBL_OK) st = hbl_surface_check_self_intersections(&s, name, d);
    hbl_surface_free(&s);
    return st;
}

/* Two axis-aligned cubes [0,1]^3 and [dx, dx+1] x [0.3, 1.3] x [0.2, 1.2] (6 quads each,
 * outward), built and checked; the status, and the diag in *d. */
static hbl_status two_cubes(double dx, hbl_diag *d)
{
    static const int32_t quads[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4},
                                        {1, 2, 6, 5}, {2, 3, 7, 6}, {3, 0, 4, 7}};
    double xyz[48];
    int32_t vtx[48];
    int64_t off[13];
    for (int c = 0; c < 2; c++) {
        double o[3] = {c ? dx : 0, c ? 0.3 : 0, c ? 0.2 : 0};
        for (int v = 0; v < 8; v++) {
            xyz[3 * (8 * c + v) + 0] = o[0] + ((v == 1 || v == 2 || v == 5 || v == 6) ? 1 : 0);
            xyz[3 * (8 * c + v) + 1] = o[1] + ((v == 2 || v == 3 || v == 6 || v == 7) ? 1 : 0);
            xyz[3 * (8 * c + v) + 2] = o[2] + (v >= 4 ? 1 : 0);
        }
        for (int f = 0; f < 6; f++)
            for (int k = 0; k < 4; k++) vtx[4 * (6 * c + f) + k] = 8 * c + quads[f][k];
    }
    for (int f = 0; f <= 12; f++) off[f] = 4 * f;
    return build_and_check(16, xyz, 12, off, vtx, "cubes", d);
}

TEST(cubes_apart_touching_crossing)
{
    hbl_diag d;
    CHECK(two_cubes(2.0, &d) == HBL_OK);
    CHECK(two_cubes(1.0 + 1e-12, &d) == HBL_OK); /* nearly touching */
    CHECK(two_cubes(1.0, &d) == HBL_OK);         /* touching is not crossing */
    CHECK(two_cubes(0.5, &d) == HBL_ERR_INPUT);
    CHECKF(!strcmp(d.kind, "self-intersection"), "kind %s", d.kind);
    CHECKF(strstr(d.message, "cubes: faces ") && strstr(d.message, " cross at ("), "%s",
           d.message);
    CHECK(d.element >= 1 && d.element <= 12);
    CHECK(two_cubes(1.0 - 1e-12, &d) == HBL_ERR_INPUT); /* barely crossing */
    CHECK(two_cubes(0.0, &d) == HBL_ERR_INPUT);
}

TEST(single_cube_and_bad_argument)
{
    hbl_diag d;
    memset(&d, 0, sizeof d);
    CHECK(hbl_surface_check_self_intersections(NULL, NULL, &d) == HBL_ERR_USAGE);
    hbl_surface empty;
    memset(&empty, 0, sizeof empty);
    memset(&d, 0, sizeof d);
    CHECK(hbl_surface_check_self_intersections(&empty, NULL, &d) == HBL_OK);
}

/* A bipyramid with m triangles at each apex (0, 0, +-1) over the unit circle, and, if
 * cube, a small cube (half size h) centred at c as a second component. */
static hbl_status fan(int m, int cube, const double c[3], double h, hbl_diag *d)
{
    int np = m + 2 + (cube ? 8 : 0), nf = 2 * m + (cube ? 6 : 0);
    double *xyz = malloc((size_t)np * 3 * sizeof(double));
    int64_t *off = malloc(((size_t)nf + 1) * sizeof(int64_t));
    int32_t *vtx = malloc((size_t)nf * 4 * sizeof(int32_t));
    for (int k = 0; k < m; k++) {
        double a = 2 * 3.14159265358979323846 * k / m;
        xyz[3 * k] = cos(a);
        xyz[3 * k + 1] = sin(a);
        xyz[3 * k + 2] = 0;
    }
    double apex[6] = {0, 0, 1, 0, 0, -1};
    memcpy(xyz + 3 * m, apex, sizeof apex);
    int64_t o = 0;
    int f = 0;
    for (int k = 0; k < m; k++) {
        int j = (k + 1) % m;
        off[f++] = o;
        vtx[o++] = k;
        vtx[o++] = j;
        vtx[o++] = m;
        off[f++] = o;
        vtx[o++] = j;
        vtx[o++] = k;
        vtx[o++] = m + 1;
    }
    if (cube) {
        static const int32_t quads[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4},
                                            {1, 2, 6, 5}, {2, 3, 7, 6}, {3, 0, 4, 7}};
        int b = m + 2;
        for (int v = 0; v < 8; v++) {
            xyz[3 * (b + v)] = c[0] + ((v == 1 || v == 2 || v == 5 || v == 6) ? h : -h);
            xyz[3 * (b + v) + 1] = c[1] + ((v == 2 || v == 3 || v == 6 || v == 7) ? h : -h);
            xyz[3 * (b + v) + 2] = c[2] + (v >= 4 ? h : -h);
        }
        for (int q = 0; q < 6; q++) {
            off[f++] = o;
            for (int k = 0; k < 4; k++) vtx[o++] = b + quads[q][k];
        }
    }
    off[f] = o;
    hbl_status st = build_and_check(np, xyz, nf, off, vtx, "fan", d);
    free(xyz);
    free(off);
    free(vtx);
    return st;
}

TEST(fans)
{
    hbl_diag d;
    double near_apex[3] = {0.05, 0, 0.95}, inside[3] = {0.2, 0, 0.2};
    CHECK(fan(400, 0, NULL, 0, &d) == HBL_OK);
    /* a small cube through the cone near the apex, where the boxes of the fan's faces are
     * cut around the apex: still found */
    CHECK(fan(400, 1, near_apex, 0.04, &d) == HBL_ERR_INPUT);
    CHECKF(strstr(d.message, "cross at"), "%s", d.message);
    CHECK(fan(400, 1, inside, 0.05, &d) == HBL_OK); /* a cavity: no crossing */
}

/* A local defect: the centre vertex of a cube's top face (4 x 4 quads) pushed out past the
 * side x = 1 and a little down, so its quads cross the side's quads next to them. The test
 * tolerates it (a warning, no refusal) and marks the crossing faces, and the pipeline
 * returns the same marks. Hexes left inverted at those faces would be blamed on the input
 * ("wall-crossing"); on this shape the layer has none, so that part is checked on the
 * corpus runs (mambo_S24: its 8 places left inverted all sit at its 14 local crossings). */
TEST(local_defect_marked_and_blamed)
{
    hbl_soup soup;
    tm_cube(&soup, 4);
    hbl_surface s;
    hbl_diag d = {0};
    CHECK(hbl_surface_build(&soup, "cube", &s, &d) == HBL_OK);
    hbl_soup_free(&soup);
    int32_t v = -1;
    for (int32_t i = 0; i < s.nv; i++) {
        const double *p = s.xyz + 3 * (int64_t)i;
        if (fabs(p[0] - 0.5) < 1e-12 && fabs(p[1] - 0.5) < 1e-12 && fabs(p[2] - 1) < 1e-12) v = i;
    }
    CHECK(v >= 0);
    if (v < 0) return;
    s.xyz[3 * v] = 1.1;
    s.xyz[3 * v + 2] = 0.95;
    uint8_t *m = calloc((size_t)s.nf, 1);
    hbl_diag e = {0};
    CHECK(hbli_surface_self_intersections(&s, "pushed", m, NULL, &e) == HBL_OK);
    int32_t marked = 0, at_v = 0;
    for (int32_t f = 0; f < s.nf; f++) {
        marked += m[f];
        for (int64_t k = s.f_off[f]; k < s.f_off[f + 1]; k++) at_v += m[f] && s.f_vtx[k] == v;
    }
    CHECKF(marked > 0 && at_v > 0 && e.n_warnings == 1, "%d faces marked, %d at the vertex, %lld "
           "warnings", marked, at_v, (long long)e.n_warnings);
    /* the same through the pipeline */
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    hbl_mesh_result r;
    hbl_diag dp = {0};
    hbl_status st = hbl_mesh_arrays(s.nv, s.xyz, s.nf, s.f_off, s.f_vtx, NULL, &o, &r, &dp);
    CHECKF(st == HBL_OK, "pipeline: %s", dp.message);
    int same = st == HBL_OK && r.crossing_face && r.surface.nf == s.nf;
    for (int32_t f = 0; same && f < s.nf; f++) same = (r.crossing_face[f] != 0) == (m[f] != 0);
    CHECK(same);
    int blamed = 0, other = 0;
    for (int64_t i = 0; st == HBL_OK && i < r.report.n_stuck; i++) {
        const hbl_stuck_vertex *x = &r.report.stuck[i];
        int on = 0;
        for (int64_t k = r.surface.star_off[x->vertex]; k < r.surface.star_off[x->vertex + 1]; k++)
            on |= r.crossing_face[r.surface.star_face[k]] != 0;
        if (on) blamed += !strcmp(x->reason, "wall-crossing") || !strcmp(x->reason, "wall-quad");
        else other++;
    }
    CHECKF(st != HBL_OK || r.report.quality.n_inverted == 0 || blamed > 0,
           "%lld inverted hexes, none blamed on the crossing", (long long)r.report.quality.n_inverted);
    if (st == HBL_OK && getenv("HBL_TEST_VERBOSE"))
        printf("local defect: %lld inverted, %d places blamed on the crossing, %d elsewhere\n",
               (long long)r.report.quality.n_inverted, blamed, other);
    hbl_mesh_result_free(&r);
    free(m);
    hbl_surface_free(&s);
}

/* The loft of tests' pinched ridge (after ../shared/corpus/pinched_ridge.geo): at station x
 * in [0, 4] a ridge apex (x, 0, 0), two sides of length 1 at opening angle 30 + 150 x / 4
 * degrees down to p1, p2, closed by an arc from p1 to p2 around a centre 0.8 below (down)
 * or above (up) them. down: the arc bulges up into the sides; from x = 1.76 it passes
 * through them (figure-eight sections, the crossing faces at most about 25 degrees from
 * lying on each other, far apart on the surface) and beyond x = 2.7 the sections are
 * turned inside out. up: a plain solid. Sides of k segments, arc of m, ns stations. */
static hbl_status loft(int up, hbl_diag *d)
{
    enum { ns = 41, k = 6, m = 16, n = 2 * k + m }; /* n points per section */
    const double pi = 3.14159265358979323846;
    double *xyz = malloc((size_t)ns * n * 3 * sizeof(double));
    int64_t *off = malloc(((size_t)(ns - 1) * n + 3) * sizeof(int64_t));
    int32_t *vtx = malloc(((size_t)(ns - 1) * n * 4 + 2 * n) * sizeof(int32_t));
    for (int i = 0; i < ns; i++) {
        double x = 4.0 * i / (ns - 1), a = (30 + 150 * x / 4) * pi / 360;
        double yb = sin(a), zb = -cos(a), cz = zb + (up ? 0.8 : -0.8);
        double r = sqrt(yb * yb + 0.64), f1 = atan2(zb - cz, -yb), f2 = atan2(zb - cz, yb);
        if (up && f2 > 0) f2 -= 2 * pi; /* the short way below, from -yb to +yb */
        double *p = xyz + (size_t)i * n * 3;
        for (int j = 0; j < n; j++, p += 3) {
            p[0] = x;
            if (j <= k) { /* apex to p1 */
                p[1] = -yb * j / k;
                p[2] = zb * j / k;
            } else if (j < k + m) { /* the arc, p1 excluded, p2 excluded */
                double f = f1 + (f2 - f1) * (j - k) / m;
                p[1] = r * cos(f);
                p[2] = cz + r * sin(f);
            } else { /* p2 to the apex */
                p[1] = yb * (n - j) / k;
                p[2] = zb * (n - j) / k;
            }
        }
    }
    int64_t o = 0;
    int f = 0;
    for (int i = 0; i + 1 < ns; i++)
        for (int j = 0; j < n; j++) {
            off[f++] = o;
            vtx[o++] = i * n + j;
            vtx[o++] = i * n + (j + 1) % n;
            vtx[o++] = (i + 1) * n + (j + 1) % n;
            vtx[o++] = (i + 1) * n + j;
        }
    off[f++] = o;
    for (int j = n - 1; j >= 0; j--) vtx[o++] = j;
    off[f++] = o;
    for (int j = 0; j < n; j++) vtx[o++] = (ns - 1) * n + j;
    off[f] = o;
    hbl_status st = build_and_check(ns * n, xyz, f, off, vtx, "loft", d);
    free(xyz);
    free(off);
    free(vtx);
    return st;
}

/* A surface that crosses itself at a shallow angle along a long curve is refused, like
 * one crossing steeply: only crossings of neighbouring faces are local defects (the
 * former rule let shallow crossings pass at any distance, and own_pinched_ridge was
 * meshed with more than half of its inner nodes outside). The crossing point lies where
 * the arc meets the sides, x in (1.76, 2.7). */
TEST(shallow_crossing_far_apart)
{
    hbl_diag d;
    CHECKF(loft(1, &d) == HBL_OK, "%s", d.message);
    CHECK(d.n_warnings == 0);
    CHECK(loft(0, &d) == HBL_ERR_INPUT);
    CHECKF(!strcmp(d.kind, "self-intersection"), "kind %s: %s", d.kind, d.message);
    const char *at = strstr(d.message, "cross at (");
    double x = at ? strtod(at + strlen("cross at ("), NULL) : -1;
    CHECKF(x > 1.6 && x < 2.8, "%s", d.message);
}

static void backwards(void *host, int64_t n, hbl_task_fn task, void *user)
{
    int *calls = host;
    (*calls)++;
    for (int64_t i = n - 1; i >= 0; i--) task(user, i);
}

static void keep_log(void *user, int level, const char *line)
{
    (void)level;
    char *buf = user;
    size_t n = strlen(buf);
    if (strstr(line, "self-intersection test:")) return; /* has the time */
    snprintf(buf + n, 4096 - n, "%s\n", line);
}

/* The pair walk in pieces (a parallel-for of 2 and 4 threads, a host runner running the
 * pieces backwards) gives the walk on one thread: on a 24 x 24 cube with three pushed
 * vertices (local defects: the same faces marked, the same warning) and with a vertex
 * pushed through the opposite face (the same refusal, naming the same faces and point). */
TEST(pieces_same_walk)
{
    for (int shape = 0; shape < 2; shape++) {
        hbl_soup soup;
        tm_cube(&soup, 24);
        hbl_surface s;
        hbl_diag d = {0};
        CHECK(hbl_surface_build(&soup, "cube", &s, &d) == HBL_OK);
        hbl_soup_free(&soup);
        /* shape 0: two vertices of the top face two rings from a side, pushed past it and
         * a little down (local_defect_marked_and_blamed's defect, twice); shape 1: a vertex
         * of the top face pushed down through the bottom (off the grid lines) */
        const double h = 1.0 / 24;
        int pushed = 0;
        for (int32_t i = 0; i < s.nv; i++) {
            double *p = s.xyz + 3 * (int64_t)i;
            if (p[2] != 1) continue;
            if (shape == 0 && fabs(p[0] - (1 - 2 * h)) < 1e-12 && fabs(p[1] - 0.5) < 1e-12) {
                p[0] = 1 + 0.4 * h;
                p[2] = 1 - 0.2 * h;
                pushed++;
            } else if (shape == 0 && fabs(p[0] - 0.25) < 1e-12 && fabs(p[1] - 2 * h) < 1e-12) {
                p[1] = -0.4 * h;
                p[2] = 1 - 0.2 * h;
                pushed++;
            } else if (shape == 1 && fabs(p[0] - 0.5) < 1e-12 && fabs(p[1] - 0.5) < 1e-12) {
                p[0] = 0.5 + 0.3 * h;
                p[1] = 0.5 + 0.4 * h;
                p[2] = -0.5;
                pushed++;
            }
        }
        CHECK(pushed == (shape == 0 ? 2 : 1));
        uint8_t *m0 = calloc((size_t)s.nf, 1), *m = calloc((size_t)s.nf, 1);
        char log0[4096] = "", log[4096];
        hbl_diag e0 = {0};
        e0.log = keep_log;
        e0.log_user = log0;
        hbl_status st0 = hbli_surface_self_intersections(&s, "pushed", m0, NULL, &e0);
        CHECKF(shape == 0 ? st0 == HBL_OK && e0.n_warnings == 1 : st0 == HBL_ERR_INPUT,
               "shape %d: status %d, %lld warnings", shape, (int)st0, (long long)e0.n_warnings);
        int marked = 0;
        for (int32_t f = 0; f < s.nf; f++) marked += m0[f];
        CHECKF(shape == 1 || marked > 0, "shape %d: no face marked", shape);
        int calls = 0;
        for (int run = 0; run < 3; run++) {
            hbl_parallel par = {run == 0 ? 2 : 4, NULL, NULL};
            if (run == 2) {
                par.threads = 0;
                par.run = backwards;
                par.host = &calls;
            }
            memset(m, 0, (size_t)s.nf);
            log[0] = 0;
            hbl_diag e = {0};
            e.log = keep_log;
            e.log_user = log;
            hbl_status st = hbli_surface_self_intersections(&s, "pushed", m, &par, &e);
            CHECKF(st == st0 && !strcmp(e.message, e0.message) &&
                       e.n_warnings == e0.n_warnings && !memcmp(m, m0, (size_t)s.nf),
                   "shape %d run %d: %s against %s", shape, run, e.message, e0.message);
            CHECKF(!strcmp(log, log0), "shape %d run %d: log %s against %s", shape, run, log,
                   log0);
        }
        CHECKF(calls == 2, "host runner called %d times (the face boxes, the walk)", calls);
        free(m0);
        free(m);
        hbl_surface_free(&s);
    }
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    RUN(cubes_apart_touching_crossing);
    RUN(single_cube_and_bad_argument);
    RUN(fans);
    RUN(local_defect_marked_and_blamed);
    RUN(shallow_crossing_far_apart);
    RUN(pieces_same_walk);
    TEST_MAIN_END();
}
