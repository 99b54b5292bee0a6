/*
 * t_constraints.c -- user constraints on CAD feature curves (constraints.c) and the
 * infeasibility report of the valence solver (solve.c), paper 4.2 and Fig. 5.a.
 *
 * Surfaces are built in code with one entity tag per geometric side (tm_tag_faces), so
 * every expected edge set is computed here from the geometry and the tags: a curve rule
 * must select exactly the edges whose two faces carry its two tags, "one valence per
 * curve" one group per connected chain, and a solve must honour the values and leave
 * every vertex realizable. The infeasible case is the pyramid apex whose four ridges are
 * fixed to 1 (1,1,1,1 has no disk triangulation): the error must name the apex, found
 * here as the highest point of the input.
 */
#include "test.h"

#include "hexbl.h"
#include "testmesh.h"

#include <stdint.h>
#include <time.h>

/* ---- surfaces ------------------------------------------------------------------------ */

static int surface_of(hbl_soup *soup, hbl_surface *s)
{
    hbl_diag d = {0};
    int rc = hbl_surface_build(soup, "test", s, &d) == HBL_OK ? 0 : -1;
    if (rc) printf("  surface: %s\n", d.message);
    return rc;
}

/* Pyramid sides by centroid: base 1; sides -y 2, +x 3, +y 4, -x 5 (in that order around
 * the apex, so the ridges are 2-3, 3-4, 4-5, 5-2). On a side |x| < |y| or the reverse
 * strictly inside, so centroids never sit on a ridge. */
static int32_t pyramid_side(const double c[3], void *user)
{
    (void)user;
    if (c[2] < 1e-12) return 1;
    if (fabs(c[1]) > fabs(c[0])) return c[1] < 0 ? 2 : 4;
    return c[0] > 0 ? 3 : 5;
}

/* Cube with both z sides tagged 5: pair {t, 5} then meets in two separate chains. */
static int32_t cube_z_merged(const double c[3], void *user)
{
    (void)user;
    if (c[2] < 1e-12 || c[2] > 1 - 1e-12) return 5;
    if (c[0] < 1e-12) return 1;
    if (c[0] > 1 - 1e-12) return 2;
    return c[1] < 1e-12 ? 3 : 4;
}

static void edge_tags(const hbl_surface *s, int32_t e, int32_t *lo, int32_t *hi)
{
    int32_t a = s->f_tag[s->e_face[2 * e]], b = s->f_tag[s->e_face[2 * e + 1]];
    *lo = a < b ? a : b;
    *hi = a < b ? b : a;
}

static int is_curve_edge(const hbl_surface *s, int32_t e, int32_t ta, int32_t tb)
{
    int32_t lo, hi;
    edge_tags(s, e, &lo, &hi);
    return lo == (ta < tb ? ta : tb) && hi == (ta < tb ? tb : ta) && lo != hi;
}

static int64_t count_curve_edges(const hbl_surface *s, int32_t ta, int32_t tb)
{
    int64_t n = 0;
    for (int32_t e = 0; e < s->ne; e++) n += is_curve_edge(s, e, ta, tb);
    return n;
}


/* Node budgets, not time: the outcome cannot depend on the machine's load. */
static hbl_valence_options det_options(void)
{
    hbl_valence_options o;
    memset(&o, 0, sizeof o);
    o.cp.time_init = o.cp.time_improve = -1;
    o.cp.max_nodes = 20000;
    return o;
}

/* Are the edges of a group connected through shared vertices? (Small groups: O(n^2).) */
static int group_connected(const hbl_surface *s, const int32_t *g, int64_t n)
{
    if (n <= 1) return 1;
    unsigned char *in = calloc((size_t)n, 1);
    in[0] = 1;
    int64_t reached = 1;
    for (int grew = 1; grew;) {
        grew = 0;
        for (int64_t i = 0; i < n; i++) {
            if (in[i]) continue;
            for (int64_t j = 0; j < n && !in[i]; j++) {
                if (!in[j]) continue;
                const int32_t *a = s->e_vtx + 2 * g[i], *b = s->e_vtx + 2 * g[j];
                if (a[0] == b[0] || a[0] == b[1] || a[1] == b[0] || a[1] == b[1]) {
                    in[i] = 1;
                    reached++;
                    grew = 1;
                }
            }
        }
    }
    free(in);
    return reached == n;
}

/* ---- curve rules --------------------------------------------------------------------- */

TEST(rule_selects_the_curve_edges)
{
    hbl_soup soup;
    hbl_surface s;
    tm_cube(&soup, 4); /* sides tagged -x 1, +x 2, -y 3, +y 4, -z 5, +z 6 */
    if (surface_of(&soup, &s)) {
        CHECK(0);
        hbl_soup_free(&soup);
        return;
    }
    /* the curve between -x and -y is the cube edge x = y = 0: 4 surface edges */
    CHECK(count_curve_edges(&s, 1, 3) == 4);
    hbl_curve_rule r[1] = {{3, 1, 1}}; /* tags in either order */
    hbl_constraints c;
    hbl_diag d = {0};
    hbl_status st = hbl_constraints_from_curves(&s, 1, r, 0, &c, &d);
    CHECKF(st == HBL_OK, "%s", d.message);
    if (st == HBL_OK) {
        CHECK(c.n_fixed == 4);
        CHECK(c.n_groups == 0);
        for (int64_t i = 0; i < c.n_fixed; i++) {
            int32_t e = c.fixed_edge[i];
            CHECK(is_curve_edge(&s, e, 1, 3));
            CHECK(c.fixed_value[i] == 1);
            for (int j = 0; j < 2; j++) {
                const double *x = s.xyz + 3 * s.e_vtx[2 * e + j];
                CHECK(fabs(x[0]) < 1e-12 && fabs(x[1]) < 1e-12);
            }
            if (i) CHECK(c.fixed_edge[i] > c.fixed_edge[i - 1]); /* sorted, no duplicate */
        }
        hbl_valence_options o;
        memset(&o, 0, sizeof o);
        hbl_constraints_apply(&c, &o);
        CHECK(o.n_fixed == 4 && o.fixed_edge == c.fixed_edge && o.fixed_value == c.fixed_value);
        CHECK(o.n_groups == 0);
        hbl_constraints_free(&c);
        CHECK(c.fixed_edge == NULL && c.n_fixed == 0);
    }
    /* the same rule twice is one rule; two values for one curve conflict */
    hbl_curve_rule twice[2] = {{1, 3, 2}, {3, 1, 2}};
    st = hbl_constraints_from_curves(&s, 2, twice, 0, &c, &d);
    CHECKF(st == HBL_OK && c.n_fixed == 4, "%s", d.message);
    hbl_constraints_free(&c);
    hbl_curve_rule clash[2] = {{1, 3, 2}, {3, 1, 1}};
    hbl_diag d2 = {0};
    st = hbl_constraints_from_curves(&s, 2, clash, 0, &c, &d2);
    CHECK(st == HBL_ERR_INFEASIBLE);
    CHECK(!strcmp(d2.kind, "conflicting-constraints"));
    /* two rules on two curves: the union, each edge with its own rule's value */
    hbl_curve_rule two[2] = {{1, 3, 1}, {2, 6, 2}};
    hbl_diag d3 = {0};
    st = hbl_constraints_from_curves(&s, 2, two, 0, &c, &d3);
    CHECKF(st == HBL_OK, "%s", d3.message);
    if (st == HBL_OK) {
        CHECK(c.n_fixed == 8);
        for (int64_t i = 0; i < c.n_fixed; i++) {
            int32_t e = c.fixed_edge[i];
            int on13 = is_curve_edge(&s, e, 1, 3), on26 = is_curve_edge(&s, e, 2, 6);
            CHECK(on13 != on26);
            CHECK(c.fixed_value[i] == (on13 ? 1 : 2));
        }
        hbl_constraints_free(&c);
    }
    hbl_surface_free(&s);
    hbl_soup_free(&soup);
}

TEST(rule_errors)
{
    hbl_soup soup;
    hbl_surface s;
    tm_cube(&soup, 2);
    if (surface_of(&soup, &s)) {
        CHECK(0);
        hbl_soup_free(&soup);
        return;
    }
    hbl_constraints c;
    /* -x and +x are opposite sides: no common edge */
    CHECK(count_curve_edges(&s, 1, 2) == 0);
    hbl_curve_rule none[1] = {{1, 2, 1}};
    hbl_diag d = {0};
    CHECK(hbl_constraints_from_curves(&s, 1, none, 0, &c, &d) == HBL_ERR_USAGE);
    CHECK(!strcmp(d.kind, "no-such-curve"));
    CHECKF(strstr(d.message, "tags 1 and 2") != NULL, "%s", d.message);
    CHECK(c.n_fixed == 0 && c.fixed_edge == NULL);
    /* a tag that does not exist at all */
    hbl_curve_rule ghost[1] = {{1, 99, 0}};
    hbl_diag d1 = {0};
    CHECK(hbl_constraints_from_curves(&s, 1, ghost, 0, &c, &d1) == HBL_ERR_USAGE);
    CHECK(!strcmp(d1.kind, "no-such-curve"));
    const int8_t bad_values[3] = {5, -1, 100};
    for (int i = 0; i < 3; i++) {
        hbl_curve_rule r[1] = {{1, 3, bad_values[i]}};
        hbl_diag d2 = {0};
        CHECK(hbl_constraints_from_curves(&s, 1, r, 0, &c, &d2) == HBL_ERR_USAGE);
        CHECK(strcmp(d2.kind, "no-such-curve") != 0);
    }
    hbl_curve_rule same[1] = {{3, 3, 1}};
    hbl_diag d3 = {0};
    CHECK(hbl_constraints_from_curves(&s, 1, same, 0, &c, &d3) == HBL_ERR_USAGE);
    hbl_diag d4 = {0};
    CHECK(hbl_constraints_from_curves(NULL, 0, NULL, 1, &c, &d4) == HBL_ERR_USAGE);
    /* an untagged surface has no curve: no group, and every rule names no curve */
    for (int64_t f = 0; f < soup.n_faces; f++) soup.face_tag[f] = 0;
    hbl_surface u;
    if (surface_of(&soup, &u) == 0) {
        hbl_diag d5 = {0};
        CHECK(hbl_constraints_from_curves(&u, 0, NULL, 1, &c, &d5) == HBL_OK);
        CHECK(c.n_groups == 0 && c.n_fixed == 0);
        hbl_constraints_free(&c);
        hbl_curve_rule r[1] = {{0, 1, 1}};
        hbl_diag d6 = {0};
        CHECK(hbl_constraints_from_curves(&u, 1, r, 0, &c, &d6) == HBL_ERR_USAGE);
        CHECK(!strcmp(d6.kind, "no-such-curve"));
        hbl_surface_free(&u);
    }
    hbl_surface_free(&s);
    hbl_soup_free(&soup);
}

/* Check a set of groups against the curves: each group one tag pair and connected, groups
 * of one pair pairwise disconnected, every curve edge in exactly one group (complete) or
 * at most one. */
static void check_curve_groups(const hbl_surface *s, const hbl_constraints *c, int complete)
{
    int32_t *in = calloc((size_t)s->ne, sizeof *in);
    for (int32_t k = 0; k < c->n_groups; k++) {
        const int32_t *g = c->group_edge + c->group_off[k];
        int64_t n = c->group_off[k + 1] - c->group_off[k];
        CHECK(n >= 1);
        int32_t lo0, hi0;
        edge_tags(s, g[0], &lo0, &hi0);
        CHECK(lo0 != hi0);
        for (int64_t i = 0; i < n; i++) {
            int32_t lo, hi;
            edge_tags(s, g[i], &lo, &hi);
            CHECK(lo == lo0 && hi == hi0);
            in[g[i]]++;
            if (i) CHECK(g[i] > g[i - 1]);
        }
        CHECKF(group_connected(s, g, n), "group %d is not one chain", k);
    }
    for (int32_t e = 0; e < s->ne; e++) {
        int32_t lo, hi;
        edge_tags(s, e, &lo, &hi);
        if (complete) CHECKF(in[e] == (lo != hi), "edge %d in %d groups", e, in[e]);
        else CHECKF(in[e] <= 1 && (in[e] == 0 || lo != hi), "edge %d in %d groups", e, in[e]);
    }
    /* two groups of one pair never touch (else they would be one chain) */
    for (int32_t a = 0; a < c->n_groups; a++)
        for (int32_t b = a + 1; b < c->n_groups; b++) {
            int32_t la, ha, lb, hb;
            edge_tags(s, c->group_edge[c->group_off[a]], &la, &ha);
            edge_tags(s, c->group_edge[c->group_off[b]], &lb, &hb);
            if (la != lb || ha != hb) continue;
            for (int64_t i = c->group_off[a]; i < c->group_off[a + 1]; i++)
                for (int64_t j = c->group_off[b]; j < c->group_off[b + 1]; j++) {
                    const int32_t *p = s->e_vtx + 2 * c->group_edge[i], *q = s->e_vtx + 2 * c->group_edge[j];
                    CHECK(p[0] != q[0] && p[0] != q[1] && p[1] != q[0] && p[1] != q[1]);
                }
        }
    free(in);
}

TEST(same_valence_per_curve_groups)
{
    hbl_soup soup;
    hbl_surface s;
    tm_cube(&soup, 3);
    if (surface_of(&soup, &s)) {
        CHECK(0);
        hbl_soup_free(&soup);
        return;
    }
    hbl_constraints c, c2;
    hbl_diag d = {0};
    hbl_status st = hbl_constraints_from_curves(&s, 0, NULL, 1, &c, &d);
    CHECKF(st == HBL_OK, "%s", d.message);
    if (st == HBL_OK) {
        CHECK(c.n_groups == 12); /* the 12 cube edges */
        CHECK(c.n_fixed == 0);
        CHECK(c.group_off[c.n_groups] == 12 * 3);
        for (int32_t k = 0; k < c.n_groups; k++) CHECK(c.group_off[k + 1] - c.group_off[k] == 3);
        check_curve_groups(&s, &c, 1);
        /* deterministic */
        CHECK(hbl_constraints_from_curves(&s, 0, NULL, 1, &c2, &d) == HBL_OK);
        CHECK(c2.n_groups == c.n_groups);
        CHECK(!memcmp(c.group_edge, c2.group_edge, (size_t)c.group_off[c.n_groups] * sizeof(int32_t)));
        hbl_constraints_free(&c2);
        hbl_constraints_free(&c);
    }
    /* a fixed rule and the groups: the rule's edges fixed, groups unchanged */
    hbl_curve_rule r[1] = {{4, 6, 2}};
    st = hbl_constraints_from_curves(&s, 1, r, 1, &c, &d);
    CHECKF(st == HBL_OK, "%s", d.message);
    if (st == HBL_OK) {
        CHECK(c.n_groups == 12 && c.n_fixed == 3);
        for (int64_t i = 0; i < c.n_fixed; i++) CHECK(is_curve_edge(&s, c.fixed_edge[i], 4, 6));
        hbl_constraints_free(&c);
    }
    hbl_surface_free(&s);
    hbl_soup_free(&soup);
}

TEST(disconnected_chains_are_separate_curves)
{
    hbl_soup soup;
    hbl_surface s;
    tm_cube(&soup, 2);
    tm_tag_faces(&soup, cube_z_merged, NULL); /* top and bottom both tag 5 */
    if (surface_of(&soup, &s)) {
        CHECK(0);
        hbl_soup_free(&soup);
        return;
    }
    /* pair {1, 5}: the bottom and top edges of the -x side, 2 + 2 edges, apart */
    CHECK(count_curve_edges(&s, 1, 5) == 4);
    hbl_constraints c;
    hbl_diag d = {0};
    hbl_curve_rule same[1] = {{5, 1, 0}};
    hbl_status st = hbl_constraints_from_curves(&s, 1, same, 0, &c, &d);
    CHECKF(st == HBL_OK, "%s", d.message);
    if (st == HBL_OK) {
        CHECK(c.n_groups == 2 && c.n_fixed == 0);
        CHECK(c.group_off[2] == 4);
        check_curve_groups(&s, &c, 0);
        for (int64_t i = 0; i < c.group_off[2]; i++) CHECK(is_curve_edge(&s, c.group_edge[i], 1, 5));
        hbl_constraints_free(&c);
    }
    /* still 12 curves over the whole surface (8 tag pairs) */
    st = hbl_constraints_from_curves(&s, 0, NULL, 1, &c, &d);
    CHECKF(st == HBL_OK, "%s", d.message);
    if (st == HBL_OK) {
        CHECK(c.n_groups == 12);
        check_curve_groups(&s, &c, 1);
        hbl_constraints_free(&c);
    }
    /* a value applies to every chain of the pair */
    hbl_curve_rule one[1] = {{1, 5, 1}};
    st = hbl_constraints_from_curves(&s, 1, one, 0, &c, &d);
    CHECK(st == HBL_OK && c.n_fixed == 4);
    hbl_constraints_free(&c);
    hbl_surface_free(&s);
    hbl_soup_free(&soup);
}

/* ---- solving with curve constraints ------------------------------------------------- */

static hbl_status solve_with(const hbl_surface *s, int32_t n_rules, const hbl_curve_rule *rules,
                             int same, hbl_constraints *c, hbl_valences *v, hbl_diag *d)
{
    hbl_ideal id;
    hbl_status st = hbl_ideal_compute(s, &id, d);
    if (st != HBL_OK) return st;
    st = hbl_constraints_from_curves(s, n_rules, rules, same, c, d);
    if (st == HBL_OK) {
        hbl_valence_options o = det_options();
        hbl_constraints_apply(c, &o);
        st = hbl_valences_compute(s, &id, &o, v, d);
    }
    hbl_ideal_free(&id);
    return st;
}

TEST(solve_fixed_curve)
{
    hbl_soup soup;
    hbl_surface s;
    tm_cube(&soup, 3);
    if (surface_of(&soup, &s)) {
        CHECK(0);
        hbl_soup_free(&soup);
        return;
    }
    /* a convex cube edge prescribed 2 (its ideal is 1) and another one 1 */
    for (int8_t val = 1; val <= 2; val++) {
        hbl_curve_rule r[2] = {{1, 3, val}, {2, 6, 2}};
        hbl_constraints c;
        hbl_valences v;
        hbl_diag d = {0};
        hbl_status st = solve_with(&s, 2, r, 0, &c, &v, &d);
        CHECKF(st == HBL_OK, "value %d: %s", val, d.message);
        if (st != HBL_OK) {
            hbl_constraints_free(&c);
            continue;
        }
        int64_t n13 = 0, n26 = 0;
        for (int32_t e = 0; e < s.ne; e++) {
            if (is_curve_edge(&s, e, 1, 3)) {
                n13++;
                CHECK(v.n[e] == val);
            }
            if (is_curve_edge(&s, e, 2, 6)) {
                n26++;
                CHECK(v.n[e] == 2);
            }
        }
        CHECK(n13 == 3 && n26 == 3);
        CHECK(tm_all_vertices_realizable(&s, v.n));
        hbl_valences_free(&v);
        hbl_constraints_free(&c);
    }
    hbl_surface_free(&s);
    hbl_soup_free(&soup);
}

TEST(solve_same_valence_per_curve)
{
    hbl_soup soup;
    hbl_surface s;
    for (int mesh = 0; mesh < 3; mesh++) {
        if (mesh == 0) tm_cube(&soup, 3);
        else if (mesh == 1) tm_lblock(&soup, 2); /* a concave curve (ideal 3) too */
        else {
            tm_pyramid_split(&soup, 2.0, 1.5);
            tm_tag_faces(&soup, pyramid_side, NULL);
        }
        if (surface_of(&soup, &s)) {
            CHECK(0);
            hbl_soup_free(&soup);
            continue;
        }
        hbl_constraints c;
        hbl_valences v;
        hbl_diag d = {0};
        hbl_status st = solve_with(&s, 0, NULL, 1, &c, &v, &d);
        CHECKF(st == HBL_OK, "mesh %d: %s", mesh, d.message);
        if (st == HBL_OK) {
            CHECK(c.n_groups > 0);
            for (int32_t k = 0; k < c.n_groups; k++)
                for (int64_t i = c.group_off[k]; i < c.group_off[k + 1]; i++)
                    CHECKF(v.n[c.group_edge[i]] == v.n[c.group_edge[c.group_off[k]]],
                           "mesh %d group %d", mesh, k);
            CHECK(tm_all_vertices_realizable(&s, v.n));
            hbl_valences_free(&v);
        }
        hbl_constraints_free(&c);
        hbl_surface_free(&s);
        hbl_soup_free(&soup);
    }
}

/* ---- infeasible constraints --------------------------------------------------------- */

/* Input index of the highest point (the apex). */
static int64_t highest_point(const hbl_soup *soup)
{
    int64_t best = 0;
    for (int64_t i = 1; i < soup->n_points; i++)
        if (soup->xyz[3 * i + 2] > soup->xyz[3 * best + 2]) best = i;
    return best;
}

TEST(infeasible_apex_named)
{
    hbl_soup soup;
    hbl_surface s;
    tm_pyramid_split(&soup, 2.0, 1.5);
    tm_tag_faces(&soup, pyramid_side, NULL);
    int64_t apex = highest_point(&soup);
    CHECK(fabs(soup.xyz[3 * apex + 2] - 1.5) < 1e-12);
    if (surface_of(&soup, &s)) {
        CHECK(0);
        hbl_soup_free(&soup);
        return;
    }
    /* the four ridges, each a curve through the apex */
    const int32_t ridge[4][2] = {{2, 3}, {3, 4}, {4, 5}, {5, 2}};
    hbl_curve_rule r[4];
    for (int k = 0; k < 4; k++) {
        CHECK(count_curve_edges(&s, ridge[k][0], ridge[k][1]) == 2);
        r[k].tag_a = ridge[k][0];
        r[k].tag_b = ridge[k][1];
        r[k].value = 1;
    }
    hbl_constraints c;
    hbl_valences v;
    hbl_diag d = {0};
    double t0 = (double)clock() / CLOCKS_PER_SEC;
    hbl_status st = solve_with(&s, 4, r, 0, &c, &v, &d);
    double dt = (double)clock() / CLOCKS_PER_SEC - t0;
    CHECKF(st == HBL_ERR_INFEASIBLE, "status %d: %s", st, d.message);
    if (st == HBL_OK) hbl_valences_free(&v);
    CHECKF(!strcmp(d.kind, "infeasible-constraints"), "%s", d.kind);
    CHECKF(d.element == apex + 1, "element %lld, apex %lld", (long long)d.element, (long long)apex + 1);
    char want[64];
    snprintf(want, sizeof want, "vertex %lld at (0, 0, 1.5)", (long long)apex + 1);
    CHECKF(strstr(d.message, want) != NULL, "%s", d.message);
    CHECKF(strstr(d.message, "(1,1,1,1)") != NULL, "%s", d.message);
    CHECKF(dt < 1.0, "%.2f s", dt); /* found before any search */
    hbl_constraints_free(&c);

    /* three ridges 1, the fourth free in {1,2} (convex): the apex alone has no choice,
     * since (1,1,1,1) and (1,1,1,2) have no disk triangulation */
    const int n1111[4] = {1, 1, 1, 1}, n1112[4] = {1, 1, 1, 2};
    CHECK(!hbl_disk_realizable(4, n1111) && !hbl_disk_realizable(4, n1112));
    hbl_diag d2 = {0};
    st = solve_with(&s, 3, r, 0, &c, &v, &d2);
    CHECKF(st == HBL_ERR_INFEASIBLE, "status %d: %s", st, d2.message);
    if (st == HBL_OK) hbl_valences_free(&v);
    CHECKF(d2.element == apex + 1, "element %lld: %s", (long long)d2.element, d2.message);
    snprintf(want, sizeof want, "vertex %lld at (0, 0, 1.5)", (long long)apex + 1);
    CHECKF(strstr(d2.message, want) != NULL, "%s", d2.message);
    CHECKF(strstr(d2.message, "{1,2}") != NULL, "%s", d2.message); /* the free ridge */
    hbl_constraints_free(&c);
    hbl_surface_free(&s);
    hbl_soup_free(&soup);
}

/* The coarse pyramid (one triangle per side): one ridge fixed to 1 is already infeasible,
 * but no vertex is stuck on its own: a base corner has three edges and a triangle needs
 * none or all three of them at 1, so the ridge's 1 spreads along the base to every ridge
 * and the apex ends up with (1,1,1,1). Only propagation over the neighbours finds it. */
TEST(infeasible_by_propagation)
{
    hbl_soup soup;
    hbl_surface s;
    tm_pyramid(&soup, 2.0, 1.2);
    tm_tag_faces(&soup, pyramid_side, NULL);
    if (surface_of(&soup, &s)) {
        CHECK(0);
        hbl_soup_free(&soup);
        return;
    }
    hbl_curve_rule r[1] = {{2, 3, 1}};
    hbl_constraints c;
    hbl_valences v;
    hbl_diag d = {0};
    hbl_status st = solve_with(&s, 1, r, 0, &c, &v, &d);
    CHECKF(st == HBL_ERR_INFEASIBLE, "status %d: %s", st, d.message);
    if (st == HBL_OK) hbl_valences_free(&v);
    CHECKF(!strcmp(d.kind, "infeasible-constraints"), "%s", d.kind);
    CHECK(d.element >= 1 && d.element <= soup.n_points);
    char want[64];
    snprintf(want, sizeof want, "vertex %lld at", (long long)d.element);
    CHECKF(strstr(d.message, want) != NULL, "%s", d.message);
    CHECKF(strstr(d.message, "propagat") != NULL, "%s", d.message);
    hbl_constraints_free(&c);
    /* the input's face orientation does not matter: a face given inside out is repaired
     * and the curves, hence the verdict, stay the same */
    tm_flip(&soup, 2);
    hbl_surface s2;
    if (surface_of(&soup, &s2) == 0) {
        hbl_diag d2 = {0};
        st = solve_with(&s2, 1, r, 0, &c, &v, &d2);
        CHECK(st == HBL_ERR_INFEASIBLE);
        if (st == HBL_OK) hbl_valences_free(&v);
        CHECK(d2.element == d.element);
        hbl_constraints_free(&c);
        hbl_surface_free(&s2);
    } else CHECK(0);
    hbl_surface_free(&s);
    hbl_soup_free(&soup);
}

/* One valence along each ridge with the ridges equal is fine (all 2); the same through
 * groups with one ridge fixed to 1 reaches the apex through the groups' fixed value. */
TEST(infeasible_through_groups)
{
    hbl_soup soup;
    hbl_surface s;
    tm_pyramid_split(&soup, 2.0, 1.5);
    tm_tag_faces(&soup, pyramid_side, NULL);
    int64_t apex = highest_point(&soup);
    if (surface_of(&soup, &s)) {
        CHECK(0);
        hbl_soup_free(&soup);
        return;
    }
    /* the same apex, fixed through explicit groups: each ridge one group, its edge at the
     * apex fixed to 1; the other ridge edge takes the value through its group */
    hbl_ideal id;
    hbl_diag d = {0};
    CHECK(hbl_ideal_compute(&s, &id, &d) == HBL_OK);
    int32_t ap = -1;
    for (int32_t v = 0; v < s.nv; v++)
        if (s.v_input[v] == apex) ap = v;
    CHECK(ap >= 0);
    int32_t gedge[8], fedge[4];
    int8_t fval[4] = {1, 1, 1, 1};
    int64_t goff[5] = {0, 2, 4, 6, 8};
    const int32_t ridge[4][2] = {{2, 3}, {3, 4}, {4, 5}, {5, 2}};
    int ok = 1;
    for (int k = 0; k < 4; k++) {
        int n = 0;
        fedge[k] = -1;
        for (int32_t e = 0; e < s.ne && n < 2; e++)
            if (is_curve_edge(&s, e, ridge[k][0], ridge[k][1])) {
                gedge[2 * k + n++] = e;
                /* fix the edge away from the apex: the apex edge is forced by the group */
                if (s.e_vtx[2 * e] != ap && s.e_vtx[2 * e + 1] != ap) fedge[k] = e;
            }
        ok &= n == 2 && fedge[k] >= 0;
    }
    CHECK(ok);
    if (ok) {
        hbl_valence_options o = det_options();
        o.n_fixed = 4;
        o.fixed_edge = fedge;
        o.fixed_value = fval;
        o.n_groups = 4;
        o.group_off = goff;
        o.group_edge = gedge;
        hbl_valences v;
        hbl_diag d2 = {0};
        hbl_status st = hbl_valences_compute(&s, &id, &o, &v, &d2);
        CHECKF(st == HBL_ERR_INFEASIBLE, "status %d: %s", st, d2.message);
        if (st == HBL_OK) hbl_valences_free(&v);
        /* the base corners (1 on the ridge, base edges free) are fine on their own; the
         * apex is the one whose whole star is forced */
        CHECKF(d2.element == apex + 1, "element %lld: %s", (long long)d2.element, d2.message);
    }
    hbl_ideal_free(&id);
    hbl_surface_free(&s);
    hbl_soup_free(&soup);
}

/* A budget that stops the whole-component search before any solution is a budget
 * failure, not a proof of infeasibility. */
TEST(budget_is_not_infeasible)
{
    hbl_soup soup;
    hbl_surface s;
    tm_pyramid_split(&soup, 2.0, 1.5);
    tm_tag_faces(&soup, pyramid_side, NULL);
    if (surface_of(&soup, &s)) {
        CHECK(0);
        hbl_soup_free(&soup);
        return;
    }
    hbl_ideal id;
    hbl_diag d = {0};
    CHECK(hbl_ideal_compute(&s, &id, &d) == HBL_OK);
    hbl_constraints c;
    /* one ridge prescribed 1: feasible, but all-2 no longer is a solution and the whole
     * component needs a real search */
    hbl_curve_rule r[1] = {{2, 3, 1}};
    CHECK(hbl_constraints_from_curves(&s, 1, r, 0, &c, &d) == HBL_OK);
    hbl_valence_options o = det_options();
    hbl_constraints_apply(&c, &o);
    hbl_valences v;
    hbl_status st = hbl_valences_compute(&s, &id, &o, &v, &d);
    CHECKF(st == HBL_OK, "%s", d.message);
    if (st == HBL_OK) {
        for (int64_t i = 0; i < c.n_fixed; i++) CHECK(v.n[c.fixed_edge[i]] == 1);
        CHECK(tm_all_vertices_realizable(&s, v.n));
        hbl_valences_free(&v);
    }
    /* the exact method needs no search: a one-node budget does not stop it */
    o.cp.max_nodes = 1;
    st = hbl_valences_compute(&s, &id, &o, &v, &d);
    CHECKF(st == HBL_OK, "%s", d.message);
    if (st == HBL_OK) {
        for (int64_t i = 0; i < c.n_fixed; i++) CHECK(v.n[c.fixed_edge[i]] == 1);
        CHECK(v.n_sub > 0 && v.sub[0].exact && v.sub[0].proved);
        hbl_valences_free(&v);
    }
    /* the search alone (as on a problem too wide for the exact method): a one-node
     * budget cannot reach a solution that needs a search */
    o.no_exact = 1;
    hbl_diag d2 = {0};
    st = hbl_valences_compute(&s, &id, &o, &v, &d2);
    CHECKF(st == HBL_ERR_BUDGET, "status %d: %s", st, d2.message);
    if (st == HBL_OK) hbl_valences_free(&v);
    CHECKF(!strcmp(d2.kind, "solver-budget"), "%s: %s", d2.kind, d2.message);
    CHECKF(strstr(d2.message, "budget") != NULL && strstr(d2.message, "leave no solution") == NULL,
           "%s", d2.message);
    hbl_constraints_free(&c);
    hbl_ideal_free(&id);
    hbl_surface_free(&s);
    hbl_soup_free(&soup);
}

int main(int argc, char **argv)
{
    TEST_MAIN_BEGIN(argc, argv);
    RUN(rule_selects_the_curve_edges);
    RUN(rule_errors);
    RUN(same_valence_per_curve_groups);
    RUN(disconnected_chains_are_separate_curves);
    RUN(solve_fixed_curve);
    RUN(solve_same_valence_per_curve);
    RUN(infeasible_apex_named);
    RUN(infeasible_by_propagation);
    RUN(infeasible_through_groups);
    RUN(budget_is_not_infeasible);
    TEST_MAIN_END();
}
