/*
 * t_pipeline.c -- the whole pipeline as one library call (pipeline.c) and its report
 * (report.c).
 *
 * Properties asserted, on a cube built from raw arrays here (hbl_mesh_arrays, the drop-in
 * use), the pyramid of the paper's Fig. 10 (tests/data), an L-block built in code, and the
 * corpus cylinder when ../shared is there:
 *  - status OK; the validator passes when called here; the wall is exactly the midpoint
 *    subdivision Q_s of the input faces (computed here from the input arrays);
 *  - Eq. 4 energy recomputed here from the ideal valences: the solution's is not above the
 *    extrusion's, and the report's reduction is 100 (Ee - E) / Ee;
 *  - no hex inverted (corner determinants recomputed here);
 *  - report fields agree with the objects: sizes, hexes, classes, irregular vertices,
 *    inverted count, sub-problem counts and unknowns order;
 *  - the JSON starts with the "summary" object holding the keys the corpus script greps,
 *    one per line, and has no nan / inf; the summary text names the input;
 *  - the inner surface Q_I soup is closed, each edge used once each way, and encloses a
 *    positive volume smaller than the input's (it points out of the free volume);
 *  - the on_subproblem hook sees the report's sub-problems; budgets and d_t are reported;
 *    without geometry the extrusion fields are null in the JSON;
 *  - --extrude: every n_e = 2, E = Ee, no sub-problem; arrays and soup give the same
 *    layer bytes; an open surface through the arrays fails with HBL_ERR_INPUT.
 */
#include "test.h"

#include "hexbl.h"
#include "testmesh.h"

#include <math.h>
#include <pthread.h>
#include <stdatomic.h>

/* ---- independent computations -------------------------------------------------------- */


static double energy4(int32_t ne, const double *x, const int8_t *n, int all2)
{
    double E = 0;
    for (int32_t e = 0; e < ne; e++) {
        double xs = fabs(x[e] - 2) < 0.5 ? 2.0 : x[e];
        double v = all2 ? 2.0 : (double)n[e];
        E += (v - xs) * (v - xs);
    }
    return E;
}

/* A quad as 12 doubles: corner positions. */
typedef struct quad12 {
    double p[12];
} quad12;

/* Order by corners 0, 1, 3 (vertex and edge midpoints: bit-exact in both computations);
 * corner 2, the face centroid, is compared with a tolerance afterwards. */
static int quad_cmp(const void *pa, const void *pb)
{
    const quad12 *a = pa, *b = pb;
    static const int idx[9] = {0, 1, 2, 3, 4, 5, 9, 10, 11};
    for (int k = 0; k < 9; k++)
        if (a->p[idx[k]] != b->p[idx[k]]) return a->p[idx[k]] < b->p[idx[k]] ? -1 : 1;
    return 0;
}

/* Q_s from the input faces: (corner, mid(corner, next), centroid, mid(prev, corner)). */
static int wall_is_qs(const hbl_soup *in, const hbl_layer *l)
{
    int64_t n = in->face_off[in->n_faces];
    if (l->n_wall != n) return 0;
    quad12 *want = malloc((size_t)n * sizeof *want), *got = malloc((size_t)n * sizeof *got);
    int ok = want && got;
    int64_t w = 0;
    for (int64_t f = 0; ok && f < in->n_faces; f++) {
        int64_t o = in->face_off[f], k = in->face_off[f + 1] - o;
        double ctr[3] = {0, 0, 0};
        for (int64_t i = 0; i < k; i++)
            for (int c = 0; c < 3; c++) ctr[c] += in->xyz[3 * (int64_t)in->face_vtx[o + i] + c];
        for (int c = 0; c < 3; c++) ctr[c] /= (double)k;
        for (int64_t i = 0; i < k; i++, w++) {
            const double *P = in->xyz + 3 * (int64_t)in->face_vtx[o + i];
            const double *Q = in->xyz + 3 * (int64_t)in->face_vtx[o + (i + 1) % k];
            const double *R = in->xyz + 3 * (int64_t)in->face_vtx[o + (i + k - 1) % k];
            for (int c = 0; c < 3; c++) {
                want[w].p[c] = P[c];
                want[w].p[3 + c] = 0.5 * (P[c] + Q[c]);
                want[w].p[6 + c] = ctr[c];
                want[w].p[9 + c] = 0.5 * (R[c] + P[c]);
            }
        }
    }
    for (int64_t q = 0; ok && q < n; q++)
        for (int k = 0; k < 4; k++)
            for (int c = 0; c < 3; c++)
                got[q].p[3 * k + c] = l->xyz[3 * (int64_t)l->wall_vtx[4 * q + k] + c];
    if (ok) {
        qsort(want, (size_t)n, sizeof *want, quad_cmp);
        qsort(got, (size_t)n, sizeof *got, quad_cmp);
        for (int64_t q = 0; ok && q < n; q++) {
            if (quad_cmp(&want[q], &got[q]) != 0) ok = 0;
            for (int c = 6; c < 9; c++)
                if (fabs(want[q].p[c] - got[q].p[c]) > 1e-12 * (1 + fabs(want[q].p[c]))) ok = 0;
        }
    }
    free(want);
    free(got);
    return ok;
}

/* Signed volume of a closed polygonal soup (fan triangles). */
static double soup_volume(const hbl_soup *s)
{
    double v = 0;
    for (int64_t f = 0; f < s->n_faces; f++) {
        int64_t o = s->face_off[f], k = s->face_off[f + 1] - o;
        const double *a = s->xyz + 3 * (int64_t)s->face_vtx[o];
        for (int64_t i = 1; i + 1 < k; i++) {
            const double *b = s->xyz + 3 * (int64_t)s->face_vtx[o + i];
            const double *c = s->xyz + 3 * (int64_t)s->face_vtx[o + i + 1];
            v += (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
                  a[2] * (b[0] * c[1] - b[1] * c[0])) / 6;
        }
    }
    return v;
}

/* Every directed edge of a quad soup has its reverse exactly once. */
static int soup_closed_oriented(const hbl_soup *s)
{
    int64_t n = s->face_off[s->n_faces];
    int64_t *key = malloc((size_t)(n > 0 ? n : 1) * sizeof(int64_t));
    if (!key) return 0;
    int64_t m = 0;
    for (int64_t f = 0; f < s->n_faces; f++) {
        int64_t o = s->face_off[f], k = s->face_off[f + 1] - o;
        for (int64_t i = 0; i < k; i++)
            key[m++] = (int64_t)s->face_vtx[o + i] * s->n_points + s->face_vtx[o + (i + 1) % k];
    }
    int ok = 1;
    for (int64_t i = 0; i < m && ok; i++) {
        int64_t a = key[i] / s->n_points, b = key[i] % s->n_points, rev = b * s->n_points + a,
                same = 0, back = 0;
        for (int64_t j = 0; j < m; j++) {
            same += key[j] == key[i];
            back += key[j] == rev;
        }
        ok = same == 1 && back == 1;
    }
    free(key);
    return ok;
}

static void count_log(void *user, int level, const char *line)
{
    (void)line;
    if (level == 1) (*(int *)user)++;
}

/* ---- the checks on one mesh ---------------------------------------------------------- */

static const char *summary_keys[] = {
    "input", "valid", "extrude", "surface_vertices", "surface_faces", "hexes", "energy",
    "energy_extrusion", "energy_reduction_pct", "min_sicn", "mean_sicn", "min_sj", "inverted",
    "overlaps", "extrusion_min_sicn", "extrusion_mean_sicn", "extrusion_inverted", "subproblems",
    "subproblems_proved", "time_solve", "time_geometry", "time_total",
    "time_geometry_per_10k_hexes", "time_total_per_10k_hexes", "wall_min_sicn", "poor_hexes",
    "extrusion_poor_hexes", "geometry_budget_hit", "thinned_vertices", "full_thickness_fraction",
    "simplified_vertices", "degrade_energy", "stuck_vertices"};

static void check_json(const char *name, const hbl_report *r)
{
    char *js = NULL;
    CHECK(hbl_report_json(r, &js, NULL) == HBL_OK && js);
    if (!js) return;
    CHECKF(!strncmp(js, "{\n  \"summary\": {\n", 17), "%s: JSON does not start with summary", name);
    const char *end = strstr(js, "\n  }");
    CHECK(end != NULL);
    /* the keys in order, each on its own line, all inside the summary object */
    const char *p = js;
    for (size_t k = 0; k < sizeof summary_keys / sizeof summary_keys[0]; k++) {
        char pat[80];
        snprintf(pat, sizeof pat, "\n    \"%s\": ", summary_keys[k]);
        const char *q = strstr(p, pat);
        CHECKF(q && (!end || q < end), "%s: summary key %s", name, summary_keys[k]);
        if (q) p = q + 1;
    }
    CHECKF(!strstr(js, "nan") && !strstr(js, "inf"), "%s: non-finite number in the JSON", name);
    CHECK(strstr(js, "\"valid\": true") != NULL);
    free(js);
    char *txt = NULL;
    CHECK(hbl_report_summary(r, &txt, NULL) == HBL_OK && txt && strstr(txt, r->input));
    free(txt);
}

static void check_run(const char *name, const hbl_soup *in, int use_arrays, double volume)
{
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.compare_extrusion = 1;
    int lines = 0;
    hbl_diag d = {0};
    d.log = count_log;
    d.log_user = &lines;
    hbl_mesh_result res;
    hbl_status st = use_arrays
                        ? hbl_mesh_arrays(in->n_points, in->xyz, in->n_faces, in->face_off,
                                          in->face_vtx, in->face_tag, &o, &res, &d)
                        : hbl_mesh_soup(in, name, &o, &res, &d);
    CHECKF(st == HBL_OK, "%s: %s", name, d.message);
    if (st != HBL_OK) {
        hbl_mesh_result_free(&res);
        return;
    }
    const hbl_report *r = &res.report;
    const hbl_layer *l = &res.layer;
    hbl_diag dv = {0};
    CHECKF(hbl_layer_validate(&res.surface, res.valences.n, l, &dv) == HBL_OK, "%s: %s", name,
           dv.message);
    CHECKF(wall_is_qs(in, l), "%s: the wall is not Q_s", name);
    int64_t inverted = 0;
    for (int64_t h = 0; h < l->n_hexes; h++) inverted += tm_hex_inverted(l->xyz, l->hex_vtx + 8 * h);
    CHECKF(inverted == 0, "%s: %lld inverted hexes", name, (long long)inverted);
    CHECK(r->quality.n_inverted == inverted);

    double E = energy4(res.surface.ne, res.ideal.x, res.valences.n, 0);
    double Ee = energy4(res.surface.ne, res.ideal.x, NULL, 1);
    CHECKF(E <= Ee + 1e-9, "%s: energy %g above the extrusion's %g", name, E, Ee);
    CHECK_NEAR(r->energy, E, 1e-9 * (1 + E));
    CHECK_NEAR(r->energy_extrusion, Ee, 1e-9 * (1 + Ee));
    CHECK_NEAR(r->energy_reduction_pct, Ee > 0 ? 100 * (Ee - E) / Ee : 0, 1e-9);

    CHECK(r->hexes == l->n_hexes && r->nodes == l->n_nodes);
    CHECK(r->wall_quads == l->n_wall && r->inner_quads == l->n_inner);
    CHECK(r->surface_vertices == res.surface.nv && r->surface_faces == res.surface.nf &&
          r->surface_edges == res.surface.ne);
    CHECK(r->n_class[1] + r->n_class[2] + r->n_class[3] == r->hexes);
    int32_t irr = 0;
    for (int32_t v = 0; v < l->nv; v++) irr += l->v_class[v] == HBL_CLASS_IRREGULAR;
    CHECK(r->irregular_vertices == irr);
    CHECK(r->n_sub == res.valences.n_sub && r->seeds == res.valences.n_seeds);
    if (r->n_sub > 0)
        CHECK(r->unknowns_min <= r->unknowns_median && r->unknowns_median <= r->unknowns_max);
    CHECK(r->valid == 1 && r->compared == 1 && r->geometry == 1);
    CHECK(r->extrusion_quality.n_hexes == r->extrusion_hexes && r->extrusion_hexes > 0);
    CHECK(r->t_total >= r->t_solve && r->t_total >= r->t_geometry);
    CHECK(r->cpu_total >= 0 && r->cpu_total >= r->cpu_geometry && r->cpu_geometry >= 0);
    CHECKF(lines >= 6, "%s: %d progress lines", name, lines);
    check_json(name, r);

    hbl_soup inner;
    CHECK(hbl_layer_inner_soup(l, &inner, NULL) == HBL_OK);
    CHECK(inner.n_faces == l->n_inner);
    if (inner.n_faces < 4000) CHECKF(soup_closed_oriented(&inner), "%s: Q_I not closed", name);
    double vi = soup_volume(&inner);
    CHECKF(vi > 0 && vi < volume, "%s: Q_I volume %g, input %g", name, vi, volume);
    hbl_soup_free(&inner);
    hbl_mesh_result_free(&res);
}

/* ---- the meshes -------------------------------------------------------------------------- */

/* A cube [0,L]^3 with s x s quads per side, from a full (s+1)^3 lattice of points (the
 * interior ones unused, as a host code's array may have them), outward corners. */
static void cube_arrays(int s, double L, hbl_soup *out)
{
    memset(out, 0, sizeof *out);
    int n1 = s + 1;
    out->n_points = (int64_t)n1 * n1 * n1;
    out->xyz = malloc((size_t)out->n_points * 3 * sizeof(double));
    out->n_faces = 6 * (int64_t)s * s;
    out->face_off = malloc((size_t)(out->n_faces + 1) * sizeof(int64_t));
    out->face_vtx = malloc((size_t)out->n_faces * 4 * sizeof(int32_t));
    out->face_tag = malloc((size_t)out->n_faces * sizeof(int32_t));
    for (int k = 0; k < n1; k++)
        for (int j = 0; j < n1; j++)
            for (int i = 0; i < n1; i++) {
                double *p = out->xyz + 3 * (i + n1 * (j + n1 * k));
                p[0] = L * i / s;
                p[1] = L * j / s;
                p[2] = L * k / s;
            }
    int64_t f = 0;
    for (int axis = 0; axis < 3; axis++)
        for (int side = 0; side < 2; side++)
            for (int a = 0; a < s; a++)
                for (int b = 0; b < s; b++) {
                    int ijk[4][3];
                    const int da[4] = {0, 1, 1, 0}, db[4] = {0, 0, 1, 1};
                    int u = (axis + 1) % 3, w = (axis + 2) % 3;
                    for (int c = 0; c < 4; c++) {
                        ijk[c][axis] = side * s;
                        ijk[c][u] = a + da[c];
                        ijk[c][w] = b + db[c];
                    }
                    /* corners run counter-clockwise about u x w = +axis: reverse on side 0 */
                    for (int c = 0; c < 4; c++) {
                        int cc = side ? c : 3 - c;
                        out->face_vtx[4 * f + c] =
                            ijk[cc][0] + n1 * (ijk[cc][1] + n1 * ijk[cc][2]);
                    }
                    out->face_off[f] = 4 * f;
                    out->face_tag[f] = 1 + 2 * axis + side;
                    f++;
                }
    out->face_off[f] = 4 * f;
}

TEST(cube_from_arrays)
{
    hbl_soup c;
    cube_arrays(3, 2.0, &c);
    check_run("cube arrays", &c, 1, 8.0);
    hbl_soup_free(&c);
}

static int read_data(const char *path, hbl_soup *s)
{
    hbl_diag d = {0};
    return hbl_read(path, HBL_FMT_AUTO, s, &d) == HBL_OK ? 0 : -1;
}

TEST(pyramid_fig10)
{
    hbl_soup s;
    const char *path = "tests/data/tiny_schneiders_pyramid_64q.msh";
    CHECK(read_data(path, &s) == 0);
    if (s.n_faces == 0) return;
    double vol = soup_volume(&s);
    CHECK(vol > 0);
    check_run(path, &s, 0, vol);
    hbl_soup_free(&s);
}

TEST(lblock)
{
    hbl_soup s;
    tm_lblock(&s, 2);
    check_run("lblock", &s, 0, 3.0);
    hbl_soup_free(&s);
}

TEST(corpus_cylinder)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/corpus/own_cylinder.msh", test_shared_dir());
    if (!test_file_exists(path)) SKIP("../shared/corpus/own_cylinder.msh not found");
    hbl_soup s;
    CHECK(read_data(path, &s) == 0);
    if (s.n_faces == 0) return;
    double vol = soup_volume(&s);
    check_run("own_cylinder", &s, 0, vol);
    hbl_soup_free(&s);
}

/* hbl_mesh_soup_take gives the layer and figures of hbl_mesh_soup and frees the soup
 * (every field NULL after: the sanitizer build reports a leak or a double free), also
 * when the options are refused before the surface is built. */
TEST(soup_take_same_layer)
{
    hbl_soup s, t;
    tm_lblock(&s, 2);
    tm_lblock(&t, 2);
    hbl_mesh_result a, b;
    hbl_diag d;
    memset(&d, 0, sizeof d);
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.compare_extrusion = 1;
    CHECKF(hbl_mesh_soup(&s, "lblock", &o, &a, &d) == HBL_OK, "%s", d.message);
    CHECKF(hbl_mesh_soup_take(&t, "lblock", &o, &b, &d) == HBL_OK, "%s", d.message);
    CHECK(!t.xyz && !t.face_off && !t.face_vtx && !t.face_tag && t.n_points == 0);
    CHECK(a.layer.n_nodes == b.layer.n_nodes && a.layer.n_hexes == b.layer.n_hexes);
    CHECK(!memcmp(a.layer.xyz, b.layer.xyz, (size_t)a.layer.n_nodes * 3 * sizeof(double)));
    CHECK(!memcmp(a.layer.hex_vtx, b.layer.hex_vtx, (size_t)a.layer.n_hexes * 8 * sizeof(int32_t)));
    CHECK(a.report.energy == b.report.energy && a.report.compared && b.report.compared &&
          a.report.extrusion_quality.min_sicn == b.report.extrusion_quality.min_sicn);
    hbl_mesh_result_free(&a);
    hbl_mesh_result_free(&b);
    o.layers = -1; /* refused before the surface */
    CHECK(hbl_mesh_soup_take(&s, "lblock", &o, &b, NULL) == HBL_ERR_USAGE);
    CHECK(!s.xyz && !s.face_off);
    hbl_mesh_result_free(&b);
}

/* A cone whose apex has valence n (tests/gen_cone.sh poly in C): rim on the unit circle,
 * n side triangles, one n-gon base. */
static void cone_soup(int n, hbl_soup *c)
{
    memset(c, 0, sizeof *c);
    c->n_points = n + 1;
    c->xyz = calloc(3 * (size_t)(n + 1), sizeof(double));
    c->n_faces = n + 1;
    c->face_off = malloc((size_t)(n + 2) * sizeof(int64_t));
    c->face_vtx = malloc((size_t)(4 * n) * sizeof(int32_t));
    c->face_tag = calloc((size_t)(n + 1), sizeof(int32_t));
    c->xyz[2] = 1;
    for (int i = 0; i < n; i++) {
        c->xyz[3 * (1 + i)] = cos(2 * 3.14159265358979323846 * i / n);
        c->xyz[3 * (1 + i) + 1] = sin(2 * 3.14159265358979323846 * i / n);
    }
    int64_t k = 0;
    for (int i = 0; i < n; i++) {
        c->face_off[i] = k;
        c->face_vtx[k++] = 0;
        c->face_vtx[k++] = 1 + i;
        c->face_vtx[k++] = 1 + (i + 1) % n;
    }
    c->face_off[n] = k;
    for (int i = n - 1; i >= 0; i--) c->face_vtx[k++] = 1 + i;
    c->face_off[n + 1] = k;
}

/* The second geometry pass with looser node bounds is skipped when the untangler had
 * nothing to do in any round of the first (hbl_geometry_result.untangled_rounds), because
 * it would repeat the first one: on a cone of apex valence 2000 (issue 15's), whose poor
 * hexes are fan hexes no motion improves, hbl_layer_geometry gives the same positions bit for bit with
 * the default bounds and with the pass's looser ones, and the pipeline's layer is that
 * first pass's. */
TEST(loose_pass_skipped_when_nothing_untangled)
{
    hbl_soup c;
    cone_soup(2000, &c);
    hbl_mesh_result a;
    hbl_diag d;
    memset(&d, 0, sizeof d);
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.no_polish = 1; /* the positions compared are the geometry passes' own */
    CHECKF(hbl_mesh_soup(&c, "cone", &o, &a, &d) == HBL_OK, "%s", d.message);
    CHECKF(a.geometry.quality.min_sicn < 0.1, "min SICN %g: the pass would not be tried",
           a.geometry.quality.min_sicn);
    CHECK(a.geometry.untangled_rounds == 0);
    CHECK(a.geometry.quality.n_inverted == 0 && a.geometry.n_overlaps == 0);
    hbl_layer l[2];
    for (int k = 0; k < 2; k++) {
        CHECKF(hbl_layer_build(&a.surface, a.valences.n, &a.ideal, NULL, &l[k], &d) == HBL_OK,
               "%s", d.message);
        hbl_geometry_options go;
        memset(&go, 0, sizeof go);
        go.edge_alpha = a.ideal.alpha;
        go.node_bound_free = k ? 3 : 0;
        hbl_geometry_result g;
        CHECKF(hbl_layer_geometry(&a.surface, &l[k], &go, &g, &d) == HBL_OK, "%s", d.message);
        CHECK(g.untangled_rounds == 0);
        hbl_geometry_result_free(&g);
    }
    size_t bytes = (size_t)a.layer.n_nodes * 3 * sizeof(double);
    CHECK(l[0].n_nodes == a.layer.n_nodes && l[1].n_nodes == a.layer.n_nodes);
    CHECK(!memcmp(l[0].xyz, l[1].xyz, bytes));
    CHECK(!memcmp(l[0].xyz, a.layer.xyz, bytes));
    hbl_layer_free(&l[0]);
    hbl_layer_free(&l[1]);
    hbl_mesh_result_free(&a);
    hbl_soup_free(&c);
}

TEST(extrude_and_determinism)
{
    hbl_soup c;
    cube_arrays(2, 1.0, &c);
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.extrude = 1;
    hbl_mesh_result a, b;
    CHECK(hbl_mesh_arrays(c.n_points, c.xyz, c.n_faces, c.face_off, c.face_vtx, NULL, &o, &a,
                          NULL) == HBL_OK);
    CHECK(hbl_mesh_soup(&c, "cube", &o, &b, NULL) == HBL_OK);
    int all2 = 1;
    for (int32_t e = 0; e < a.surface.ne; e++) all2 &= a.valences.n[e] == 2;
    CHECK(all2);
    CHECK(a.report.extrude == 1 && a.report.n_sub == 0);
    CHECK(a.report.energy == a.report.energy_extrusion && a.report.energy_reduction_pct == 0);
    CHECK(a.report.energy == energy4(a.surface.ne, a.ideal.x, NULL, 1));
    /* the extrusion: a fan of deg(v) triangles at every vertex, one hex per face corner */
    CHECK(a.layer.n_hexes == 2 * (int64_t)a.surface.ne && a.layer.n_hexes == 24 * 4);
    CHECK(a.layer.n_nodes == b.layer.n_nodes && a.layer.n_hexes == b.layer.n_hexes);
    CHECK(!memcmp(a.layer.xyz, b.layer.xyz, (size_t)a.layer.n_nodes * 3 * sizeof(double)));
    CHECK(!memcmp(a.layer.hex_vtx, b.layer.hex_vtx, (size_t)a.layer.n_hexes * 8 * sizeof(int32_t)));
    hbl_mesh_result_free(&a);
    hbl_mesh_result_free(&b);
    hbl_soup_free(&c);
}

/* The soups of testmesh.h: a cube with one face flipped comes out as the unflipped one
 * (the surface stage repairs the orientation), and the 5-face pyramid runs. */
TEST(repaired_and_small_inputs)
{
    hbl_soup a, b, p;
    tm_cube(&a, 2);
    tm_cube(&b, 2);
    tm_flip(&b, 3);
    tm_pyramid(&p, 2.0, 1.0);
    hbl_mesh_result ra, rb, rp;
    hbl_diag d = {0};
    CHECK(hbl_mesh_soup(&a, "cube", NULL, &ra, &d) == HBL_OK);
    CHECK(hbl_mesh_soup(&b, "cube flipped", NULL, &rb, &d) == HBL_OK);
    CHECKF(hbl_mesh_soup(&p, "pyramid", NULL, &rp, &d) == HBL_OK, "%s", d.message);
    CHECK(rb.surface.n_flipped == 1 && ra.surface.n_flipped == 0);
    CHECK(ra.report.hexes == rb.report.hexes && ra.report.energy == rb.report.energy);
    CHECK(rb.report.valid && rp.report.valid);
    CHECK(rp.report.surface_faces == 5 && rp.report.hexes > 0);
    hbl_mesh_result_free(&ra);
    hbl_mesh_result_free(&rb);
    hbl_mesh_result_free(&rp);
    hbl_soup_free(&a);
    hbl_soup_free(&b);
    hbl_soup_free(&p);
}

/* The on_subproblem hook sees every sub-problem the report lists (attempts included), each
 * with at least its unknowns as variables. */
typedef struct hook_count {
    int calls;
    int32_t max_index;
    int bad;
} hook_count;

static void count_sub(void *user, int32_t index, int32_t attempt, int32_t radius,
                      const hbl_problem *p, const int32_t *var_edge)
{
    (void)attempt;
    (void)var_edge;
    hook_count *h = user;
    h->calls++;
    if (index > h->max_index) h->max_index = index;
    if (p->n_vars <= 0 || radius < 1) h->bad++;
}

TEST(subproblem_hook_and_budgets)
{
    hbl_soup s;
    CHECK(read_data("tests/data/tiny_schneiders_pyramid_64q.msh", &s) == 0);
    if (s.n_faces == 0) return;
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    hook_count h = {0, -1, 0};
    o.valences.on_subproblem = count_sub;
    o.valences.user = &h;
    o.valences.dt = 3;
    o.valences.cp.time_improve = 0.5;
    o.no_geometry = 1;
    hbl_mesh_result r;
    CHECK(hbl_mesh_soup(&s, "pyramid", &o, &r, NULL) == HBL_OK);
    CHECK(r.report.n_sub > 0 && h.calls >= r.report.n_sub && h.bad == 0);
    CHECK(h.max_index + 1 >= r.report.n_sub);
    CHECK(r.report.dt == 3 && r.report.time_improve == 0.5 && r.report.time_init == 30);
    CHECK(r.report.geometry == 0 && r.report.compared == 0 && r.report.valid == 1);
    /* without the geometry stage the quality is still that of the positions returned */
    hbl_mesh_quality q;
    hbl_mesh_hex_quality(r.layer.xyz, r.layer.n_hexes, r.layer.hex_vtx, &q);
    CHECK(q.n_inverted == r.report.quality.n_inverted && q.min_sicn == r.report.quality.min_sicn);
    char *js = NULL;
    CHECK(hbl_report_json(&r.report, &js, NULL) == HBL_OK && js);
    if (js) CHECK(strstr(js, "\"extrusion_inverted\": null") && strstr(js, "\"extrusion_min_sicn\": null"));
    free(js);
    hbl_mesh_result_free(&r);
    hbl_soup_free(&s);
}

/* ---- geometry budget and degradation --------------------------------------------------- */

typedef struct warn_log {
    int warnings, budget_warnings;
} warn_log;

static void warn_count(void *user, int level, const char *line)
{
    warn_log *w = user;
    if (level != 0) return;
    w->warnings++;
    if (strstr(line, "budget")) w->budget_warnings++;
}

/* A 0.01 s budget on a mesh whose placement leaves inverted hexes (so the untangler has
 * work): the stage returns within twice the budget plus its fixed part (the first
 * placement and its overlap check, timed by the stage itself), says so in a warning and in
 * the report, and the layer is still valid and can be written and read back. */
TEST(geometry_budget)
{
    hbl_soup s;
    CHECK(read_data("tests/data/own_skijump.msh", &s) == 0);
    if (s.n_faces == 0) return;
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.geometry.time_geometry = 0.01;
    warn_log w = {0, 0};
    hbl_diag d = {0};
    d.log = warn_count;
    d.log_user = &w;
    hbl_mesh_result r;
    CHECKF(hbl_mesh_soup(&s, "skijump", &o, &r, &d) == HBL_OK, "%s", d.message);
    const hbl_report *rp = &r.report;
    CHECKF(rp->inverted_placed > 0, "the placement has %lld inverted hexes: no work to cut",
           (long long)rp->inverted_placed);
    CHECK(rp->geometry_budget_hit == 1 && r.geometry.budget_hit == 1);
    CHECK(rp->time_geometry_budget == 0.01);
    double fixed = r.geometry.t_place + r.geometry.t_overlap;
    /* 0.25 s for the unbudgeted rest of the stage (thickness field, quality figures),
     * ten times that under ThreadSanitizer, which slows everything about tenfold */
    double rest = 0.25;
#if defined(__SANITIZE_THREAD__)
    rest *= 10;
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
    rest *= 10;
#endif
#endif
    CHECKF(rp->t_geometry <= 2 * 0.01 + fixed + rest,
           "geometry %.3f s with a 0.01 s budget (placement + overlaps %.3f s)", rp->t_geometry,
           fixed);
    CHECK(w.budget_warnings >= 1);
    hbl_diag dv = {0};
    CHECKF(hbl_layer_validate(&r.surface, r.valences.n, &r.layer, &dv) == HBL_OK, "%s",
           dv.message);
    /* the reported quality is that of the positions returned */
    hbl_mesh_quality q;
    hbl_mesh_hex_quality(r.layer.xyz, r.layer.n_hexes, r.layer.hex_vtx, &q);
    CHECK(q.n_inverted == rp->quality.n_inverted && q.min_sicn == rp->quality.min_sicn);
    /* whatever is left inverted is listed, each place once, with its hexes */
    int64_t listed = 0;
    for (int64_t i = 0; i < rp->n_stuck; i++) {
        listed += rp->stuck[i].hexes;
        CHECK(rp->stuck[i].vertex >= 0 && rp->stuck[i].vertex < r.surface.nv);
        CHECK(rp->stuck[i].reason[0] != 0);
    }
    CHECK(listed == rp->quality.n_inverted);
    char *js = NULL;
    CHECK(hbl_report_json(rp, &js, NULL) == HBL_OK && js);
    if (js) CHECK(strstr(js, "\"geometry_budget_hit\": true") != NULL);
    free(js);
    char *tmp = test_tmpdir();
    CHECK(tmp != NULL);
    if (tmp) {
        char path[4096];
        snprintf(path, sizeof path, "%s/budget.msh", tmp);
        hbl_soup out, back;
        CHECK(hbl_layer_to_soup(&r.layer, &out, NULL) == HBL_OK);
        CHECK(hbl_write(path, HBL_FMT_AUTO, &out, NULL, NULL) == HBL_OK);
        CHECK(hbl_read(path, HBL_FMT_AUTO, &back, NULL) == HBL_OK);
        CHECK(back.n_hexes == r.layer.n_hexes);
        hbl_soup_free(&out);
        hbl_soup_free(&back);
        test_rmdir_rf(tmp);
    }
    hbl_mesh_result_free(&r);
    hbl_soup_free(&s);
}

static int star_deviation(const hbl_surface *s, const int8_t *n, int32_t v)
{
    int dev = 0;
    for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++)
        dev += abs(n[s->star_edge[k]] - 2);
    return dev;
}

/* The fallback path, forced (hbl_mesh_options.force_simplify) at the irregular vertex of
 * the paper's Fig. 10 pyramid with the most non-2 valences: its configuration gets simpler (its valences closer to 2),
 * every vertex stays realizable, the rebuilt layer passes the validator and has no
 * inverted hex, and the report's degradation figures agree with the valences. */
/* A layer whose configuration the degradation changed: every vertex sequence realizable,
 * the layer valid for its valences, no hex inverted (the test's own determinants). */
static void check_changed_layer(const char *name, const hbl_mesh_result *b)
{
    CHECKF(tm_all_vertices_realizable(&b->surface, b->valences.n), "%s: unrealizable", name);
    hbl_diag dv = {0};
    CHECKF(hbl_layer_validate(&b->surface, b->valences.n, &b->layer, &dv) == HBL_OK, "%s: %s",
           name, dv.message);
    int64_t inverted = 0;
    for (int64_t h = 0; h < b->layer.n_hexes; h++)
        inverted += tm_hex_inverted(b->layer.xyz, b->layer.hex_vtx + 8 * h);
    CHECKF(inverted == 0, "%s: %lld inverted hexes", name, (long long)inverted);
}

TEST(forced_simplification)
{
    hbl_soup s;
    CHECK(read_data("tests/data/tiny_schneiders_pyramid_64q.msh", &s) == 0);
    if (s.n_faces == 0) return;
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    hbl_mesh_result a, b;
    CHECK(hbl_mesh_soup(&s, "pyramid", &o, &a, NULL) == HBL_OK);
    int32_t v = -1; /* the irregular vertex farthest from the extrusion */
    for (int32_t i = 0; i < a.surface.nv; i++)
        if (a.layer.v_class[i] == HBL_CLASS_IRREGULAR &&
            (v < 0 || star_deviation(&a.surface, a.valences.n, i) >
                          star_deviation(&a.surface, a.valences.n, v)))
            v = i;
    CHECK(v >= 0);
    CHECK(a.report.simplified_vertices == 0 && a.report.degrade_rounds == 0);
    if (v < 0) goto out;
    o.force_simplify = &v;
    o.n_force_simplify = 1;
    hbl_diag d = {0};
    CHECKF(hbl_mesh_soup(&s, "pyramid forced", &o, &b, &d) == HBL_OK, "%s", d.message);
    CHECK(b.report.degrade_rounds >= 1 && b.report.simplified_vertices >= 1);
    CHECKF(star_deviation(&b.surface, b.valences.n, v) <
               star_deviation(&a.surface, a.valences.n, v),
           "vertex %d: deviation from 2 %d, was %d", v,
           star_deviation(&b.surface, b.valences.n, v),
           star_deviation(&a.surface, a.valences.n, v));
    check_changed_layer("pyramid forced", &b);
    CHECK(b.report.quality.n_inverted == 0 && b.report.n_stuck == 0);
    /* simplified_vertices counts the vertices whose star valences changed */
    int32_t changed = 0;
    for (int32_t i = 0; i < b.surface.nv; i++) {
        int diff = 0;
        for (int64_t k = b.surface.star_off[i]; k < b.surface.star_off[i + 1]; k++)
            diff |= a.valences.n[b.surface.star_edge[k]] != b.valences.n[b.surface.star_edge[k]];
        changed += diff;
    }
    CHECK(changed >= 1 && changed == b.report.simplified_vertices);
    double E = energy4(b.surface.ne, b.ideal.x, b.valences.n, 0);
    CHECK_NEAR(b.report.energy, E, 1e-9 * (1 + E));
    CHECK_NEAR(b.report.energy_solved, a.report.energy, 1e-9 * (1 + E));
    CHECK_NEAR(b.report.degrade_energy, b.report.energy - b.report.energy_solved, 1e-9 * (1 + E));
    check_json("pyramid forced", &b.report);
    hbl_mesh_result_free(&b);
out:
    hbl_mesh_result_free(&a);
    hbl_soup_free(&s);
}

/* Quality rounds: on own_lblock_tri (triangles split into quads, so Q_s has poor corners)
 * the worst hexes of the solved layer sit at irregular vertices; rounds that simplify
 * their configurations must leave a valid, realizable layer whose minimum SICN is not
 * lower (the keep rule) and here higher, at a higher Eq. 4 energy, nothing inverted. */
TEST(quality_rounds)
{
    hbl_soup s;
    CHECK(read_data("tests/data/own_lblock_tri.msh", &s) == 0);
    if (s.n_faces == 0) return;
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    /* (its one sub-problem is not proved: pinned to the default's node budget of 12/2026,
     * under which the solved layer has the poor corners this test needs) */
    o.valences.cp.max_nodes = 150000;
    hbl_mesh_result a, b;
    o.quality_rounds = -1; /* none */
    CHECK(hbl_mesh_soup(&s, "lblock_tri", &o, &a, NULL) == HBL_OK);
    o.quality_rounds = 6;
    hbl_diag d = {0};
    CHECKF(hbl_mesh_soup(&s, "lblock_tri quality", &o, &b, &d) == HBL_OK, "%s", d.message);
    CHECK(a.report.quality.n_inverted == 0 && b.report.quality.n_inverted == 0);
    CHECKF(b.report.quality.min_sicn > a.report.quality.min_sicn + 0.01,
           "min SICN %.4f with quality rounds, %.4f without", b.report.quality.min_sicn,
           a.report.quality.min_sicn);
    CHECK(b.report.simplified_vertices >= 1);
    CHECK(b.report.energy >= a.report.energy - 1e-9);
    check_changed_layer("lblock_tri quality", &b);
    hbl_mesh_result_free(&b);
    hbl_mesh_result_free(&a);
    hbl_soup_free(&s);
}

/* The quality rounds by default (hbl_mesh_options.quality_rounds 0): on own_lblock_tri they
 * must give a valid layer, conformal and realizable, whose minimum SICN is not below the
 * one without them (each candidate state is polished, and replaces the best only with a
 * higher minimum), here higher by more than the gain they ask of a round; the state given
 * back was polished by the rounds, and the report's polish figures are those of that
 * state (min SICN after it = the layer's). */
TEST(quality_rounds_default)
{
    hbl_soup s;
    CHECK(read_data("tests/data/own_lblock_tri.msh", &s) == 0);
    if (s.n_faces == 0) return;
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.valences.cp.max_nodes = 150000; /* as in quality_rounds */
    hbl_mesh_result none, def;
    o.quality_rounds = -1;
    CHECK(hbl_mesh_soup(&s, "lblock_tri no rounds", &o, &none, NULL) == HBL_OK);
    o.quality_rounds = 0;
    hbl_diag d = {0};
    CHECKF(hbl_mesh_soup(&s, "lblock_tri default", &o, &def, &d) == HBL_OK, "%s", d.message);
    CHECK(none.report.simplified_vertices == 0);
    CHECK(def.report.quality.n_inverted == 0 && def.report.overlaps == 0 &&
          def.report.outside_nodes == 0);
    CHECKF(def.report.quality.min_sicn > none.report.quality.min_sicn + 0.005,
           "min SICN %.4f by default, %.4f without rounds", def.report.quality.min_sicn,
           none.report.quality.min_sicn);
    CHECK(def.report.simplified_vertices >= 1);
    CHECK(def.report.energy >= none.report.energy - 1e-9);
    CHECK(def.report.polish_min_sicn_before <= def.report.quality.min_sicn);
    check_changed_layer("lblock_tri default rounds", &def);
    hbl_mesh_result_free(&def);
    hbl_mesh_result_free(&none);
    hbl_soup_free(&s);
}

/* A model outside the corpus (tests/data/README.md, cad/elbow.obj): without the quality
 * rounds the worst hexes, at the irregular vertices of the end caps' rims, are far below
 * the extrusion's (the case is real: checked first); with the default rounds the minimum
 * SICN is within 0.01 of the extrusion's or above, the layer has no more hexes below 0.2
 * than the extrusion, nothing is inverted, nothing overlaps, and the layer is conformal. */
TEST(quality_rounds_end_cap_rims)
{
    hbl_soup s;
    CHECK(read_data("tests/data/cad/elbow.obj", &s) == 0);
    if (s.n_faces == 0) return;
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.compare_extrusion = 1;
    hbl_mesh_result none, def;
    o.quality_rounds = -1;
    CHECK(hbl_mesh_soup(&s, "elbow no rounds", &o, &none, NULL) == HBL_OK);
    o.quality_rounds = 0;
    hbl_diag d = {0};
    CHECKF(hbl_mesh_soup(&s, "elbow", &o, &def, &d) == HBL_OK, "%s", d.message);
    const hbl_report *a = &none.report, *b = &def.report;
    CHECK(a->compared && b->compared);
    CHECKF(a->quality.min_sicn < a->extrusion_quality.min_sicn - 0.1,
           "without rounds min SICN %.4f, extrusion %.4f: the case is gone",
           a->quality.min_sicn, a->extrusion_quality.min_sicn);
    CHECKF(b->quality.min_sicn >= b->extrusion_quality.min_sicn - 0.01,
           "min SICN %.4f, extrusion %.4f", b->quality.min_sicn, b->extrusion_quality.min_sicn);
    CHECK(b->poor_hexes <= b->extrusion_poor_hexes);
    CHECK(b->quality.n_inverted == 0 && b->overlaps == 0 && b->outside_nodes == 0);
    check_changed_layer("elbow", &def);
    hbl_mesh_result_free(&def);
    hbl_mesh_result_free(&none);
    hbl_soup_free(&s);
}

/* The looser-bound pass: on own_skijump the first geometry pass leaves the min SICN below
 * 0.1, so hbl_mesh runs a second one with node_bound_free 3 and keeps the better state by
 * the stage's rule (fewest inverted + overlaps + outside nodes, then fewest inverted, then
 * the higher min SICN). A run pinned to 1 (one pass) and one pinned to 3 (one pass) give
 * the two candidates; the default's positions must be exactly those of the better one. */
static int geometry_better(const hbl_geometry_result *a, const hbl_geometry_result *b)
{
    int64_t da = a->quality.n_inverted + a->n_overlaps + a->n_outside;
    int64_t db = b->quality.n_inverted + b->n_overlaps + b->n_outside;
    if (da != db) return da < db;
    if (a->quality.n_inverted != b->quality.n_inverted)
        return a->quality.n_inverted < b->quality.n_inverted;
    return a->quality.min_sicn > b->quality.min_sicn;
}

TEST(looser_bound_pass)
{
    hbl_soup s;
    CHECK(read_data("tests/data/own_skijump.msh", &s) == 0);
    if (s.n_faces == 0) return;
    int kept = 0, not_kept = 0;
    /* node_bound 1 (the default) and 0.1 (a tight bound that the looser pass relaxes to
     * 0.3): together they exercise both outcomes of the comparison */
    const double bounds[2] = {0, 0.1};
    for (int b = 0; b < 2; b++) {
        hbl_mesh_options o;
        memset(&o, 0, sizeof o);
        o.no_polish = 1; /* the states compared are the geometry passes' own */
        o.quality_rounds = -1;
        o.geometry.node_bound = bounds[b];
        hbl_mesh_result tight, loose, def;
        o.geometry.node_bound_free = 1;
        CHECK(hbl_mesh_soup(&s, "skijump tight", &o, &tight, NULL) == HBL_OK);
        o.geometry.node_bound_free = 3;
        CHECK(hbl_mesh_soup(&s, "skijump loose", &o, &loose, NULL) == HBL_OK);
        o.geometry.node_bound_free = 0;
        CHECK(hbl_mesh_soup(&s, "skijump", &o, &def, NULL) == HBL_OK);
        CHECKF(tight.geometry.quality.min_sicn < 0.1, "first pass min SICN %.4f: no second pass",
               tight.geometry.quality.min_sicn);
        int loose_wins = geometry_better(&loose.geometry, &tight.geometry);
        kept += loose_wins;
        not_kept += !loose_wins;
        const hbl_mesh_result *want = loose_wins ? &loose : &tight;
        CHECK(def.layer.n_nodes == want->layer.n_nodes);
        if (def.layer.n_nodes == want->layer.n_nodes)
            CHECKF(memcmp(def.layer.xyz, want->layer.xyz,
                          (size_t)def.layer.n_nodes * 3 * sizeof(double)) == 0,
                   "node bound %g: the default's positions are not those of the %s pass",
                   bounds[b], loose_wins ? "looser" : "first");
        CHECK(!geometry_better(&tight.geometry, &def.geometry));
        CHECK(def.report.quality.n_inverted == 0);
        hbl_mesh_result_free(&def);
        hbl_mesh_result_free(&loose);
        hbl_mesh_result_free(&tight);
    }
    CHECKF(kept >= 1 && not_kept >= 1, "the looser pass won %d times, lost %d: one outcome "
           "is not exercised", kept, not_kept);
    hbl_soup_free(&s);
}

/* A host runner that runs the tasks backwards on the caller's thread. */
static void backwards(void *host, int64_t n, hbl_task_fn task, void *user)
{
    int *calls = host;
    (*calls)++;
    for (int64_t i = n - 1; i >= 0; i--) task(user, i);
}

/* The whole job with 1 and 3 of hexbl's threads and with a host runner (hbl_parallel): the
 * same valences, the same node positions bit for bit and the same quality figures; the
 * untangler had more than one cavity at a time, so the runner was used. */
TEST(threads_same_layer)
{
    hbl_soup s;
    CHECK(read_data("tests/data/own_skijump.msh", &s) == 0);
    if (s.n_faces == 0) return;
    hbl_mesh_result ref;
    int calls = 0, have_ref = 0;
    for (int run = 0; run < 3; run++) {
        hbl_mesh_options o;
        memset(&o, 0, sizeof o);
        if (run < 2) o.parallel.threads = run == 0 ? 1 : 3;
        else {
            o.parallel.run = backwards;
            o.parallel.host = &calls;
        }
        hbl_mesh_result r;
        hbl_diag d = {0};
        CHECKF(hbl_mesh_soup(&s, "skijump", &o, &r, &d) == HBL_OK, "%s", d.message);
        CHECK(!r.geometry.budget_hit);
        if (!have_ref) {
            ref = r;
            have_ref = 1;
            continue;
        }
        CHECK(r.layer.n_nodes == ref.layer.n_nodes && r.surface.ne == ref.surface.ne);
        if (r.layer.n_nodes == ref.layer.n_nodes && r.surface.ne == ref.surface.ne) {
            CHECK(memcmp(r.valences.n, ref.valences.n, (size_t)r.surface.ne) == 0);
            CHECKF(memcmp(r.layer.xyz, ref.layer.xyz,
                          (size_t)r.layer.n_nodes * 3 * sizeof(double)) == 0,
                   "run %d: positions differ from the single thread's", run);
        }
        CHECK(r.report.quality.min_sicn == ref.report.quality.min_sicn);
        CHECK(r.report.quality.n_inverted == ref.report.quality.n_inverted);
        CHECK(r.report.overlaps == ref.report.overlaps);
        CHECK(r.report.energy == ref.report.energy);
        hbl_mesh_result_free(&r);
    }
    CHECKF(calls >= 1, "the host runner was never called: no round had two cavities");
    if (have_ref) hbl_mesh_result_free(&ref);
    hbl_soup_free(&s);
}

/* The shorter budget of a bad start (hbl_geometry_options short_fraction, short_share),
 * which the chord-free fallback uses: skijump's placement leaves inverted hexes, so a
 * threshold below their fraction cuts the default work budget to its share (1e-9 of it:
 * one unit, so the stage ends after its first untangling call), and a threshold of every
 * hex leaves the default budget, under which the stage ends on its own. */
TEST(short_budget)
{
    hbl_soup s;
    CHECK(read_data("tests/data/own_skijump.msh", &s) == 0);
    if (s.n_faces == 0) return;
    for (int k = 0; k < 2; k++) {
        hbl_mesh_options o;
        memset(&o, 0, sizeof o);
        o.no_chord_free_fallback = 1; /* the user's fields are used as given */
        o.geometry.short_fraction = k == 0 ? 1e-9 : 1.0;
        o.geometry.short_share = 1e-9;
        hbl_mesh_result r;
        hbl_diag d = {0};
        CHECKF(hbl_mesh_soup(&s, "skijump", &o, &r, &d) == HBL_OK, "%s", d.message);
        CHECK(r.geometry.inverted_placed > 0 && r.geometry.inverted_placed < r.layer.n_hexes);
        CHECK(r.geometry.shortened == (k == 0));
        CHECK(r.geometry.budget_hit == (k == 0));
        CHECKF(k == 0 ? r.geometry.work_budget == 1
                      : r.geometry.work_budget == HBL_GEOMETRY_DEFAULT_WORK,
               "work budget %lld", (long long)r.geometry.work_budget);
        CHECK(r.geometry.time_budget == HBL_GEOMETRY_WALL_CAP && !r.geometry.wall_cap_hit);
        CHECK(k == 0 ? r.geometry.rounds == 1 : r.geometry.work < r.geometry.work_budget);
        CHECK(!r.report.chord_free_ran);
        hbl_mesh_result_free(&r);
    }
    hbl_soup_free(&s);
}

/* ---- budgets in work: the same result under load (issue 13) ------------------------------ */

/* CPU-bound threads beside a run: the machine's load, which a wall budget would feel.
 * The stop flag and the sink are atomics (make check TSAN=1 reported the plain volatile
 * ones as races, which they were). */
typedef struct burner {
    atomic_int stop;
    _Atomic double sink;
} burner;

static void *burn(void *arg)
{
    burner *b = arg;
    double x = 1;
    while (!atomic_load_explicit(&b->stop, memory_order_relaxed))
        for (int i = 0; i < 100000; i++) x = x * 1.0000001 + 1e-9;
    atomic_store(&b->sink, x);
    return NULL;
}

static int burners_start(burner *b, pthread_t *th, int n)
{
    atomic_store(&b->stop, 0);
    int k = 0;
    while (k < n && pthread_create(&th[k], NULL, burn, b) == 0) k++;
    return k;
}

static void burners_stop(burner *b, pthread_t *th, int k)
{
    atomic_store(&b->stop, 1);
    for (int i = 0; i < k; i++) pthread_join(th[i], NULL);
}

/* A work budget that cuts the geometry stage part way (a third of what skijump's stage
 * spends unlimited) ends it at the same point of the work whatever the threads and the
 * load: positions bit for bit, the work spent and the report's figures equal over one
 * thread, three threads, and one thread beside three CPU-bound threads; the cut is real
 * (budget_hit, work past the budget) and the run is reported reproducible. */
TEST(work_budget_same_under_load)
{
    hbl_soup s;
    CHECK(read_data("tests/data/own_skijump.msh", &s) == 0);
    if (s.n_faces == 0) return;
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.no_chord_free_fallback = 1;
    o.no_degrade = 1;
    hbl_mesh_result full;
    hbl_diag d0 = {0};
    CHECKF(hbl_mesh_soup(&s, "skijump", &o, &full, &d0) == HBL_OK, "%s", d0.message);
    CHECK(!full.geometry.budget_hit && full.report.reproducible == 1);
    int64_t budget = full.geometry.work / 3;
    CHECKF(budget > 0, "unlimited stage spent %lld units", (long long)full.geometry.work);
    hbl_mesh_result ref;
    int have_ref = 0;
    for (int run = 0; run < 3; run++) {
        hbl_mesh_options ob = o;
        ob.geometry.max_work = budget;
        ob.parallel.threads = run == 1 ? 3 : 1;
        burner b;
        pthread_t th[3];
        int nb = run == 2 ? burners_start(&b, th, 3) : 0;
        hbl_mesh_result r;
        hbl_diag d = {0};
        hbl_status st = hbl_mesh_soup(&s, "skijump", &ob, &r, &d);
        if (run == 2) burners_stop(&b, th, nb);
        CHECKF(st == HBL_OK, "%s", d.message);
        if (st != HBL_OK) continue;
        CHECK(r.geometry.budget_hit && !r.geometry.wall_cap_hit && r.report.reproducible == 1);
        CHECKF(r.geometry.work >= budget && r.geometry.work < full.geometry.work,
               "work %lld, budget %lld, unlimited %lld", (long long)r.geometry.work,
               (long long)budget, (long long)full.geometry.work);
        if (!have_ref) {
            ref = r;
            have_ref = 1;
            continue;
        }
        CHECK(r.layer.n_nodes == ref.layer.n_nodes);
        if (r.layer.n_nodes == ref.layer.n_nodes)
            CHECKF(memcmp(r.layer.xyz, ref.layer.xyz,
                          (size_t)r.layer.n_nodes * 3 * sizeof(double)) == 0,
                   "run %d: positions differ from the first run's", run);
        CHECK(r.geometry.work == ref.geometry.work && r.geometry.rounds == ref.geometry.rounds);
        CHECK(r.report.quality.min_sicn == ref.report.quality.min_sicn);
        CHECK(r.report.quality.n_inverted == ref.report.quality.n_inverted);
        CHECK(r.report.overlaps == ref.report.overlaps);
        hbl_mesh_result_free(&r);
    }
    if (have_ref) {
        /* the cut changed the outcome: the positions are not the unlimited run's */
        CHECK(memcmp(ref.layer.xyz, full.layer.xyz,
                     (size_t)ref.layer.n_nodes * 3 * sizeof(double)) != 0);
        hbl_mesh_result_free(&ref);
    }
    hbl_mesh_result_free(&full);
    hbl_soup_free(&s);
}

/* A node budget small enough to stop the searches (the branch and bound and its
 * neighbourhood search alone, no exact method) gives the same valences with and without
 * three CPU-bound threads beside it: the budget stopped some search ("nodes"), no clock
 * did (time_stops 0), and the report says reproducible. */
TEST(node_budget_same_under_load)
{
    hbl_soup s;
    CHECK(read_data("tests/data/own_skijump.msh", &s) == 0);
    if (s.n_faces == 0) return;
    hbl_mesh_result ref;
    int have_ref = 0;
    for (int run = 0; run < 2; run++) {
        hbl_mesh_options o;
        memset(&o, 0, sizeof o);
        o.no_geometry = 1;
        o.valences.no_exact = 1;
        o.valences.cp.max_nodes = 60;
        burner b;
        pthread_t th[3];
        int nb = run == 1 ? burners_start(&b, th, 3) : 0;
        hbl_mesh_result r;
        hbl_diag d = {0};
        hbl_status st = hbl_mesh_soup(&s, "skijump", &o, &r, &d);
        if (run == 1) burners_stop(&b, th, nb);
        CHECKF(st == HBL_OK, "%s", d.message);
        if (st != HBL_OK) continue;
        int by_nodes = 0;
        for (int32_t i = 0; i < r.valences.n_sub; i++)
            by_nodes += r.valences.sub[i].stopped == HBL_STOP_NODES;
        CHECKF(by_nodes > 0, "no search ended on its node budget (%d sub-problems)",
               r.valences.n_sub);
        CHECK(r.valences.n_time_stops == 0 && r.report.reproducible == 1);
        CHECK(r.report.solver_max_nodes == 60);
        if (!have_ref) {
            ref = r;
            have_ref = 1;
            continue;
        }
        CHECK(r.surface.ne == ref.surface.ne);
        if (r.surface.ne == ref.surface.ne)
            CHECK(memcmp(r.valences.n, ref.valences.n, (size_t)r.surface.ne) == 0);
        CHECK(r.valences.energy == ref.valences.energy);
        hbl_mesh_result_free(&r);
    }
    if (have_ref) hbl_mesh_result_free(&ref);
    hbl_soup_free(&s);
}

/* The chord-free fallback, forced by its hook after the first pass: the state kept is the
 * better one, by the geometry stage's rule, of the first pass (the run with the fallback
 * off) and the chord-free state built here from library calls (domains raised to n_e >= 2,
 * solve, build, validate, place and untangle), position for position; a kept state has no
 * edge below 2, validates, and its report's energy is Eq. 4 of its valences. Both outcomes
 * are exercised over two models. */
TEST(chord_free_fallback)
{
    const char *files[2] = {"tests/data/own_skijump.msh", "tests/data/structured_cube_864q.msh"};
    int kept = 0, not_kept = 0;
    for (int m = 0; m < 2; m++) {
        hbl_soup s;
        CHECK(read_data(files[m], &s) == 0);
        if (s.n_faces == 0) continue;
        hbl_mesh_options o;
        memset(&o, 0, sizeof o);
        o.no_polish = 1; /* the states compared are the geometry passes' own */
        hbl_mesh_result off, fb;
        o.no_chord_free_fallback = 1;
        CHECK(hbl_mesh_soup(&s, "fallback off", &o, &off, NULL) == HBL_OK);
        o.no_chord_free_fallback = -1;
        CHECK(hbl_mesh_soup(&s, "fallback forced", &o, &fb, NULL) == HBL_OK);
        hbl_soup_free(&s);
        int ears = 0;
        for (int32_t e = 0; e < off.surface.ne; e++) ears += off.valences.n[e] < 2;
        CHECKF(ears > 0, "%s: no valence-1 edge, the fallback cannot run", files[m]);
        CHECKF(off.report.quality.n_inverted == 0, "%s: %lld inverted: the degradation would "
               "follow the first pass", files[m], (long long)off.report.quality.n_inverted);
        CHECK(!off.report.chord_free_ran);
        CHECK(fb.report.chord_free_ran);
        /* the chord-free state, independently */
        const hbl_surface *su = &off.surface;
        hbl_ideal id;
        CHECK(hbl_ideal_compute(su, &id, NULL) == HBL_OK);
        for (int32_t e = 0; e < su->ne; e++) {
            if (id.lo[e] < 2) id.lo[e] = 2;
            if (id.hi[e] < 2) id.hi[e] = 2;
            if (id.nstar[e] < 2) id.nstar[e] = 2;
        }
        hbl_valence_options vo;
        memset(&vo, 0, sizeof vo);
        hbl_valences v;
        CHECK(hbl_valences_compute(su, &id, &vo, &v, NULL) == HBL_OK);
        hbl_layer l;
        CHECK(hbl_layer_build(su, v.n, &id, NULL, &l, NULL) == HBL_OK);
        CHECK(hbl_layer_validate(su, v.n, &l, NULL) == HBL_OK);
        hbl_geometry_options go;
        memset(&go, 0, sizeof go);
        go.edge_alpha = id.alpha;
        hbl_geometry_result g;
        CHECK(hbl_layer_geometry(su, &l, &go, &g, NULL) == HBL_OK);
        int better = geometry_better(&g, &off.geometry);
        CHECKF(fb.report.chord_free_kept == better, "%s: kept %d, but the rule says %d",
               files[m], fb.report.chord_free_kept, better);
        kept += better;
        not_kept += !better;
        const hbl_layer *want = better ? &l : &off.layer;
        CHECK(fb.layer.n_nodes == want->n_nodes);
        if (fb.layer.n_nodes == want->n_nodes)
            CHECKF(memcmp(fb.layer.xyz, want->xyz, (size_t)want->n_nodes * 3 * sizeof(double)) ==
                       0, "%s: the positions are not those of the %s state", files[m],
                   better ? "chord-free" : "first");
        if (better) {
            int below = 0;
            for (int32_t e = 0; e < su->ne; e++) below += fb.valences.n[e] < 2;
            CHECK(below == 0);
            CHECK(hbl_layer_validate(&fb.surface, fb.valences.n, &fb.layer, NULL) == HBL_OK);
            hbl_ideal id0;
            CHECK(hbl_ideal_compute(su, &id0, NULL) == HBL_OK);
            double E = energy4(su->ne, id0.x, fb.valences.n, 0);
            CHECKF(fabs(E - fb.report.energy) <= 1e-9 * (1 + E), "energy %.9g, report %.9g", E,
                   fb.report.energy);
            hbl_ideal_free(&id0);
        }
        hbl_geometry_result_free(&g);
        hbl_layer_free(&l);
        hbl_valences_free(&v);
        hbl_ideal_free(&id);
        hbl_mesh_result_free(&fb);
        hbl_mesh_result_free(&off);
    }
    CHECKF(kept >= 1 && not_kept >= 1, "the chord-free state won %d times, lost %d: one "
           "outcome is not exercised", kept, not_kept);
}

/* A vertex with more edges than the solver's polygons take (64): a cone whose apex has
 * 100 edges over a base that is one 100-gon. Its rim vertices (two 45-degree edges and one
 * flat one) are seeds, so the apex's star is in a sub-problem; that used to be refused
 * with the solver's usage error. The apex keeps the extrusion (all its edges at 2), and the
 * layer is valid for the valences, every vertex realizable. */
TEST(high_valence_vertex)
{
    enum { N = 100 };
    double xyz[3 * (N + 1)];
    int64_t off[N + 2];
    int32_t fv[3 * N + N];
    xyz[0] = xyz[1] = 0;
    xyz[2] = 1;
    for (int i = 0; i < N; i++) {
        double a = 2 * 3.14159265358979323846 * i / N;
        xyz[3 * (i + 1)] = cos(a);
        xyz[3 * (i + 1) + 1] = sin(a);
        xyz[3 * (i + 1) + 2] = 0;
    }
    int64_t k = 0;
    for (int i = 0; i < N; i++) {
        off[i] = k;
        fv[k++] = 0;
        fv[k++] = 1 + i;
        fv[k++] = 1 + (i + 1) % N;
    }
    off[N] = k;
    for (int i = N - 1; i >= 0; i--) fv[k++] = 1 + i;
    off[N + 1] = k;
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.geometry.time_geometry = 20;
    hbl_mesh_result r;
    hbl_diag d = {0};
    CHECKF(hbl_mesh_arrays(N + 1, xyz, N + 1, off, fv, NULL, &o, &r, &d) == HBL_OK, "%s",
           d.message);
    if (d.status != HBL_OK) return;
    int32_t apex = -1;
    for (int32_t v = 0; v < r.surface.nv; v++)
        if (r.surface.star_off[v + 1] - r.surface.star_off[v] == N) apex = v;
    CHECK(apex >= 0);
    int bad = 0;
    for (int64_t j = apex >= 0 ? r.surface.star_off[apex] : 0;
         apex >= 0 && j < r.surface.star_off[apex + 1]; j++)
        bad += r.valences.n[r.surface.star_edge[j]] != 2;
    CHECKF(bad == 0, "%d apex edges not at 2", bad);
    CHECK(r.report.n_sub >= 1);
    CHECKF(tm_all_vertices_realizable(&r.surface, r.valences.n), "unrealizable vertex");
    hbl_diag dv = {0};
    CHECKF(hbl_layer_validate(&r.surface, r.valences.n, &r.layer, &dv) == HBL_OK, "%s",
           dv.message);
    hbl_mesh_result_free(&r);
}

/* Graded layers over near-degenerate hexes: on own_pinched_ridge (single-layer min SICN
 * 1e-5, no hex inverted) the split into 8 layers inverts sub-hexes whose single hexes are
 * positive at their 8 corners (53 before the repair). The repair untangles only new
 * sub-nodes: every node of the single layer keeps its position bit for bit, the refined
 * layer still passes its validator, and fewer sub-hexes are inverted than the split left. */
TEST(refined_repair)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/corpus/own_pinched_ridge.msh", test_shared_dir());
    if (!test_file_exists(path)) SKIP("../shared/corpus/own_pinched_ridge.msh not found");
    hbl_soup s;
    CHECK(read_data(path, &s) == 0);
    if (s.n_faces == 0) return;
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.layers = 8;
    o.allow_self_intersections = 1;
    /* the solved configuration as placed: the ladder's rounds for overlapping inner quads
     * (its crossing input keeps about 730 pairs) simplify it until the split inverts
     * nothing, and the repair would not be exercised */
    o.no_degrade = 1;
    hbl_mesh_result r;
    hbl_diag d = {0};
    CHECKF(hbl_mesh_soup(&s, "pinched_ridge x8", &o, &r, &d) == HBL_OK, "%s", d.message);
    hbl_soup_free(&s);
    if (d.status != HBL_OK) return;
    const hbl_layer *l = &r.layer, *f = &r.refined;
    CHECKF(r.report.refined_inverted_split > 0, "the split inverted nothing (%lld): the repair "
           "is not exercised", (long long)r.report.refined_inverted_split);
    int64_t inv = 0;
    for (int64_t h = 0; h < f->n_hexes; h++) inv += tm_hex_inverted(f->xyz, f->hex_vtx + 8 * h);
    CHECKF(inv < r.report.refined_inverted_split, "%lld inverted after the repair, %lld before",
           (long long)inv, (long long)r.report.refined_inverted_split);
    CHECK(inv == r.report.quality.n_inverted);
    CHECK(f->n_nodes > l->n_nodes);
    if (f->n_nodes > l->n_nodes)
        CHECK(memcmp(f->xyz, l->xyz, (size_t)l->n_nodes * 3 * sizeof(double)) == 0);
    hbl_refine_check rc;
    hbl_diag dv = {0};
    CHECKF(hbl_layer_validate_refined(&r.surface, l, f, &rc, &dv) == HBL_OK, "%s", dv.message);
    CHECK(rc.coverage == 1);
    hbl_mesh_result_free(&r);
}

/* A surface that is already bad: one face of a cube made a dart (a reflex corner, its
 * corner quad in Q_s inverted). No configuration can fix the hex on that quad: it stays,
 * named in the report with its input vertex, its position and the reason "wall-quad". */
TEST(wall_quad_blamed)
{
    hbl_soup c;
    cube_arrays(3, 3.0, &c);
    /* the face x = 3: its quad with corners (3, 1..2, 1..2); move (3, 2, 2) to (3, 1.2, 1.2),
     * past the quad's diagonal, so the quad is a dart with a reflex corner there */
    int64_t moved = -1;
    for (int64_t i = 0; i < c.n_points; i++) {
        double *p = c.xyz + 3 * i;
        if (p[0] == 3 && p[1] == 2 && p[2] == 2) {
            p[1] = 1.2;
            p[2] = 1.2;
            moved = i;
        }
    }
    CHECK(moved >= 0);
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    hbl_mesh_result r;
    hbl_diag d = {0};
    CHECKF(hbl_mesh_arrays(c.n_points, c.xyz, c.n_faces, c.face_off, c.face_vtx, NULL, &o, &r,
                           &d) == HBL_OK,
           "%s", d.message);
    CHECK(r.report.wall_min_sicn <= 0);
    CHECK(r.report.quality.n_inverted > 0);
    int found = 0;
    for (int64_t i = 0; i < r.report.n_stuck; i++) {
        const hbl_stuck_vertex *x = &r.report.stuck[i];
        if (x->input_id == moved + 1) {
            found = 1;
            CHECKF(!strcmp(x->reason, "wall-quad"), "reason %s", x->reason);
            CHECK(x->xyz[0] == 3 && x->xyz[1] == 1.2 && x->xyz[2] == 1.2);
            CHECKF(x->wall_sicn <= 0, "its wall quads' SICN %g", x->wall_sicn);
        }
        /* every place listed has an inverted hex, so its lowest SICN is <= 0 */
        CHECKF(x->min_sicn <= 0 && x->hexes > 0, "vertex %lld: %lld inverted, SICN down to %g",
               (long long)x->input_id, (long long)x->hexes, x->min_sicn);
    }
    CHECKF(found, "the reflex corner (input point %lld) is not among the %lld places listed",
           (long long)moved + 1, (long long)r.report.n_stuck);
    hbl_diag dv = {0};
    CHECK(hbl_layer_validate(&r.surface, r.valences.n, &r.layer, &dv) == HBL_OK);
    char *js = NULL;
    CHECK(hbl_report_json(&r.report, &js, NULL) == HBL_OK && js);
    if (js) CHECK(strstr(js, "\"reason\": \"wall-quad\"") != NULL);
    if (js) CHECK(strstr(js, "\"its_wall_quads_sicn\": ") != NULL);
    free(js);
    hbl_mesh_result_free(&r);
    hbl_soup_free(&c);
}

TEST(open_surface_refused)
{
    hbl_soup c;
    cube_arrays(2, 1.0, &c);
    hbl_diag d = {0};
    hbl_mesh_result r;
    CHECK(hbl_mesh_arrays(c.n_points, c.xyz, c.n_faces - 1, c.face_off, c.face_vtx, c.face_tag,
                          NULL, &r, &d) == HBL_ERR_INPUT);
    CHECK(d.status == HBL_ERR_INPUT && d.message[0]);
    CHECK(r.layer.n_hexes == 0);
    hbl_mesh_result_free(&r);
    hbl_mesh_result_free(&r); /* freeing twice is harmless: the first zeroes it */
    hbl_soup_free(&c);
}

/* The places of the overlaps and outside nodes a run leaves: a 1 x 1 x 0.05 slab with a
 * layer of 0.3 and no thinning at all (no proximity cap, no rounds) must overlap; the
 * report lists the first pairs in the stage's order, each quad's kind and id as the pair
 * names it, its centroid as the mean of its four nodes, and the JSON carries them. */
TEST(overlap_places_listed)
{
    hbl_soup s;
    const int n[3] = {8, 8, 2};
    tm_box(&s, 1, 1, 0.05, n);
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.geometry.thickness = 0.3;
    o.geometry.max_retries = -1;
    o.geometry.no_proximity = 1;
    o.no_degrade = 1;
    hbl_mesh_result r;
    hbl_diag d = {0};
    CHECKF(hbl_mesh_soup(&s, "slab", &o, &r, &d) == HBL_OK, "%s", d.message);
    const hbl_report *rp = &r.report;
    const hbl_layer *l = &r.layer;
    CHECKF(rp->overlaps > 0, "the slab's layer does not overlap (%lld)", (long long)rp->overlaps);
    int64_t want = rp->overlaps < HBL_PLACES_LISTED ? rp->overlaps : HBL_PLACES_LISTED;
    CHECK(rp->n_overlap_places == want);
    for (int32_t i = 0; i < rp->n_overlap_places && r.geometry.overlap; i++)
        for (int k = 0; k < 2; k++) {
            int64_t id = r.geometry.overlap[2 * i + k];
            int inner = id >= l->n_wall;
            int64_t q = inner ? id - l->n_wall : id;
            CHECK(rp->overlap_places[i].kind[k] == inner && rp->overlap_places[i].quad[k] == q);
            const int32_t *v = inner ? l->inner_vtx + 4 * q : l->wall_vtx + 4 * q;
            for (int c = 0; c < 3; c++) {
                double m = (l->xyz[3 * v[0] + c] + l->xyz[3 * v[1] + c] + l->xyz[3 * v[2] + c] +
                            l->xyz[3 * v[3] + c]) / 4;
                CHECK(fabs(m - rp->overlap_places[i].centroid[k][c]) < 1e-12);
            }
        }
    int64_t wo = rp->outside_nodes < HBL_PLACES_LISTED ? rp->outside_nodes : HBL_PLACES_LISTED;
    CHECK(rp->n_outside_places == wo);
    for (int32_t i = 0; i < rp->n_outside_places && r.geometry.outside; i++) {
        int64_t v = r.geometry.outside[i];
        CHECK(rp->outside_places[i].node == v);
        CHECK(memcmp(rp->outside_places[i].xyz, l->xyz + 3 * v, 3 * sizeof(double)) == 0);
    }
    char *js = NULL;
    CHECK(hbl_report_json(rp, &js, NULL) == HBL_OK && js);
    if (js) {
        char key[64];
        snprintf(key, sizeof key, "\"a_quad\": %lld", (long long)rp->overlap_places[0].quad[0]);
        CHECK(strstr(js, "\"overlap_places\": [") != NULL);
        CHECKF(strstr(js, key) != NULL, "no %s in the JSON", key);
        free(js);
    }
    hbl_mesh_result_free(&r);
    hbl_soup_free(&s);
}

/* Degrade, never fail, last step: on a rough surface where the ladder leaves hexes
 * inverted and the extrusion comparison has none, the output must be a layer without
 * inverted hexes (corner determinants recomputed here); when it is the adopted extrusion,
 * every valence is 2, nothing is listed as stuck, the energy is the extrusion's and the
 * validator passes on it. Without the comparison the extrusion is tried all the same and
 * gives the same positions (the stage's budget, not the comparison's, pays for it). */
TEST(extrusion_adopted_where_the_ladder_fails)
{
    hbl_soup s;
    CHECK(read_data("tests/data/rough/skijump_anti_rough.obj", &s) == 0);
    if (s.n_faces == 0) return;
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    o.compare_extrusion = 1;
    hbl_mesh_result r;
    hbl_diag d = {0};
    CHECKF(hbl_mesh_soup(&s, "rough skijump", &o, &r, &d) == HBL_OK, "%s", d.message);
    int64_t inv = 0;
    for (int64_t h = 0; h < r.layer.n_hexes; h++)
        inv += tm_hex_inverted(r.layer.xyz, r.layer.hex_vtx + 8 * h);
    CHECKF(inv == 0 && r.report.quality.n_inverted == 0, "%lld inverted hexes", (long long)inv);
    CHECK(r.report.compared && r.report.extrusion_quality.n_inverted == 0);
    CHECKF(r.report.extrusion_adopted, "the ladder alone fixed it: this input no longer "
           "exercises the adoption");
    if (r.report.extrusion_adopted) {
        int all2 = 1;
        for (int32_t e = 0; e < r.surface.ne; e++) all2 &= r.valences.n[e] == 2;
        CHECK(all2);
        CHECK(r.report.n_stuck == 0);
        CHECK(fabs(r.report.energy - r.report.energy_extrusion) < 1e-9);
        CHECK(hbl_layer_validate(&r.surface, r.valences.n, &r.layer, NULL) == HBL_OK);
    }
    /* without the comparison the all-2 layer is tried all the same: the same output */
    hbl_mesh_result r2;
    o.compare_extrusion = 0;
    CHECK(hbl_mesh_soup(&s, "rough skijump, no comparison", &o, &r2, &d) == HBL_OK);
    CHECK(r2.report.extrusion_adopted && r2.report.quality.n_inverted == 0);
    CHECK(r2.layer.n_nodes == r.layer.n_nodes &&
          memcmp(r2.layer.xyz, r.layer.xyz, (size_t)r.layer.n_nodes * 3 * sizeof(double)) == 0);
    hbl_mesh_result_free(&r2);
    hbl_mesh_result_free(&r);
    hbl_soup_free(&s);
}

/* The ladder for overlaps: on a rough acute line (hexme_n13 with its vertices moved by 5 %
 * of their shortest edge) the first pass and the ladder's first round leave nothing
 * inverted but inner quads folded over each other near the line's tip, which the thinning
 * rounds do not separate. With its later rounds simplifying the vertices under those quads
 * the layer has no overlap and nothing inverted (corner determinants recomputed here);
 * stopped after that first round it keeps them, so the rounds for overlaps did it. */
TEST(overlaps_degraded_away)
{
    hbl_soup s;
    CHECK(read_data("tests/data/rough/acute_line_rough.obj", &s) == 0);
    if (s.n_faces == 0) return;
    hbl_mesh_options o;
    memset(&o, 0, sizeof o);
    hbl_mesh_result r;
    hbl_diag d = {0};
    CHECKF(hbl_mesh_soup(&s, "rough acute line", &o, &r, &d) == HBL_OK, "%s", d.message);
    int64_t inv = 0;
    for (int64_t h = 0; h < r.layer.n_hexes; h++)
        inv += tm_hex_inverted(r.layer.xyz, r.layer.hex_vtx + 8 * h);
    CHECKF(inv == 0 && r.report.overlaps == 0 && r.report.outside_nodes == 0,
           "%lld inverted, %lld overlapping pairs, %lld outside", (long long)inv,
           (long long)r.report.overlaps, (long long)r.report.outside_nodes);
    CHECK(r.report.degrade_rounds >= 2 && !r.report.extrusion_adopted);
    CHECK(tm_all_vertices_realizable(&r.surface, r.valences.n));
    hbl_mesh_result_free(&r);
    o.max_degrade_rounds = 1;
    CHECK(hbl_mesh_soup(&s, "rough acute line, one round", &o, &r, &d) == HBL_OK);
    CHECKF(r.report.quality.n_inverted == 0 && r.report.overlaps > 0,
           "one round: %lld inverted, %lld overlapping pairs: the input no longer needs the "
           "rounds for overlaps", (long long)r.report.quality.n_inverted,
           (long long)r.report.overlaps);
    hbl_mesh_result_free(&r);
    hbl_soup_free(&s);
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    RUN(cube_from_arrays);
    RUN(pyramid_fig10);
    RUN(lblock);
    RUN(corpus_cylinder);
    RUN(soup_take_same_layer);
    RUN(loose_pass_skipped_when_nothing_untangled);
    RUN(extrude_and_determinism);
    RUN(repaired_and_small_inputs);
    RUN(subproblem_hook_and_budgets);
    RUN(geometry_budget);
    RUN(forced_simplification);
    RUN(quality_rounds);
    RUN(quality_rounds_default);
    RUN(quality_rounds_end_cap_rims);
    RUN(looser_bound_pass);
    RUN(high_valence_vertex);
    RUN(threads_same_layer);
    RUN(short_budget);
    RUN(work_budget_same_under_load);
    RUN(node_budget_same_under_load);
    RUN(chord_free_fallback);
    RUN(refined_repair);
    RUN(wall_quad_blamed);
    RUN(open_surface_refused);
    RUN(overlap_places_listed);
    RUN(extrusion_adopted_where_the_ladder_fails);
    RUN(overlaps_degraded_away);
    TEST_MAIN_END();
}
