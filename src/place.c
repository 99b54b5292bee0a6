/*
 * place.c -- the layer's geometry (paper 4.5 "initial positions", 5.1 quality, 5.4
 * overlaps): placement of the inner nodes, target shapes for the untangler, and the driver
 * hbl_layer_geometry (place, untangle with the wall fixed, detect overlaps, thin the layer
 * around them, again).
 *
 * Placement follows the construction of layer.c: hex t of vertex v is dual to triangle t
 * of D_v, and each of its corners is v plus a sum over a set S of dual vertices of D_v
 * (corner 0: none, 1: d1, 2: d1 d2, 3: d2, 4: d3, 5: d3 d1, 6: d1 d2 d3, 7: d2 d3). The
 * wall nodes are the sets that name a surface node: {} = v, {k} = mid(e_k), {k, k+1} =
 * ctr(f_k) for boundary dual vertices k. For an inner node, a member r of S is an inward
 * step when S \ {r} is a wall node, else a tangential one. Tangential boundary steps add
 * the full offset mid(e_k) - v (so the node is the copy of a surface node); interior dual
 * vertices add H_v times an inward direction: at an extrusion vertex (D_v the fan) v's
 * offset direction d_v, the least-squares solution of n_f . d = 1 over its star faces (the
 * inward normal on a flat region, the offset corner n0 + n1 on a right-angled ridge, so
 * the layer keeps its thickness H from every face); on a ridge fan (the paper's
 * (2, c, 2, c), c >= 3, see ridge_fan) the inner edges from v go at the regular angles
 * k alpha / c in the plane across the curve and the nodes across the ridge are sums of
 * these spokes (ridge_spokes); at the other irregular configurations the inner edges
 * spread over the inward hemisphere as a harmonic layout of D_v says
 * (harmonic_directions) and a node with several of them is v plus their sum (the far
 * corner of the parallelepiped, not squashed onto a sphere of radius H); elsewhere
 * (ideal features that are neither) the interior dual vertices lean from the inward
 * normal towards the faces of their boundary neighbours. In every configuration the copy
 * of ctr(f) goes along f's normal and the copy of mid(e) with n_e = 2 along the offset of
 * e's two faces; inward
 * boundary steps (only when S has no interior dual vertex: convex ridges and corners,
 * n_e = 1) go along the in-face directions u_k with the lengths that put the node at
 * distance H_v from each face plane (the offset corner). The paper's Laplacian averaging
 * of the nodes that only irregular configurations place, with all others fixed, is an
 * option (smooth_irregular): measured on tests/data and the corpus with solved valences
 * it lowers the minimum SICN after untangling against the harmonic directions, so it is
 * off by default. A node shared by several vertices takes the mean of their proposals,
 * each with the smallest thickness of the vertices that place it.
 *
 * Spherical layout (option sphere_layout, off by default; improve_layout): the corner at
 * v of the hex of triangle (d1, d2, d3) of D_v has its three edges along the directions
 * of d1, d2, d3, so its scaled Jacobian is the determinant of those unit directions. At a configuration
 * that is neither the fan nor a ridge fan, when the rule above leaves a corner below 0.2,
 * Gauss-Seidel sweeps move each interior dual vertex to the maximin direction of its
 * triangles (maximin_direction: the centre of the smallest spherical cap of a few unit
 * normals, exact by enumeration), which raises the smallest corner at v; kept only when
 * it reaches 0.1 everywhere, and not at vertices with a star quad of SICN < 0.1.
 * Measured with solved valences (12/2026, 38 corpus and built meshes + 2 mambo ones):
 * min SICN after untangling up on 9 (hexme_s10 0.24 -> 0.46, mambo_S8 0.18 -> 0.27,
 * hexme_n07 0.20 -> 0.31, own_corner_notch 0.24 -> 0.29, own_box_minus_pyramid
 * 0.21 -> 0.26, hexme_n01 0.30 -> 0.35, hexme_n12 0.34 -> 0.37, mambo_S1 0.0009 ->
 * 0.002), down by < 0.01 on 3 (own_pyramid, hexme_n08, mambo_qtorus_cyl), the rest equal;
 * gmshbench_crankshaft 23 inverted hexes instead of 27 (min SICN -0.55 -> -0.001), mambo_S9,
 * M5, S26, S27 the same counts; but mambo_S24: 27 hexes left inverted instead of 24, all near-degenerate (SICN >
 * -0.002, wall quads of SICN 0.04-0.05) in its pinch, where the layout changed no vertex
 * (the untangling rounds there flip such hexes either way); hence off by default.
 *
 * hbl_inward_directions tells, per surface vertex, the maximin direction of its face
 * corners' inward normals and whether any direction is inward for all of them (a fan,
 * i.e. the extrusion, at a vertex without one cannot be placed without an inverted
 * corner there): for callers that choose simpler or other configurations.
 *
 * Driver rounds (5.4): overlaps (overlap.c) and inverted hexes of the placement halve the
 * thickness at their vertices and neighbours before any untangling, as long as that
 * lowers their number (else the previous thicknesses are restored); then the untangler
 * runs with the wall fixed (inverted hexes first, then a bounded pass over poor ones), and
 * what is left (overlaps, inverted hexes) thins the layer for the next round. The rounds
 * have a wall-time budget (time_geometry; the untangler gets what is left at each call)
 * and the stage returns the best state it saw: fewest defects (inverted hexes, overlapping
 * quad pairs and outside nodes together), then fewest inverted hexes, then highest min
 * SICN. What stays inverted is degrade.c's business.
 *
 * Targets: each hex corner's target is an orthogonal corner with the lengths of the
 * placed edges (the tangential size of the surface face and the thickness H), so the
 * optimiser does not inflate a thin layer into cubes. The energy is invariant under
 * rotations of a target, so the target axes are the coordinate axes.
 */
#include "hbl_internal.h"

#include <math.h>

static double norm3(const double *a) { return sqrt(hbli_dot3(a, a)); }

static void normalize3(double *a)
{
    double n = norm3(a);
    if (n > 0)
        for (int c = 0; c < 3; c++) a[c] /= n;
}

/* The other end of edge e from v. */
static int32_t other_end(const hbl_surface *s, int32_t e, int32_t v)
{
    return s->e_vtx[2 * e] == v ? s->e_vtx[2 * e + 1] : s->e_vtx[2 * e];
}


/* Asked thickness at every vertex: absolute, or ratio x mean Q_s edge length (v, mid e). */
void hbli_asked_thickness(const hbl_surface *s, double H, double ratio, double *h)
{
    for (int32_t v = 0; v < s->nv; v++) {
        if (H > 0) {
            h[v] = H;
            continue;
        }
        double len = 0;
        int64_t o = s->star_off[v], m = s->star_off[v + 1] - o;
        for (int64_t k = 0; k < m; k++) {
            double a[3];
            hbli_sub3(s->xyz + 3 * (int64_t)other_end(s, s->star_edge[o + k], v),
                 s->xyz + 3 * (int64_t)v, a);
            len += 0.5 * norm3(a);
        }
        h[v] = m ? ratio * len / (double)m : 0;
    }
}

/* Distance from point p to the line through a and b. */
static double line_distance(const double *p, const double *a, const double *b)
{
    double u[3], w[3], c[3];
    hbli_sub3(b, a, u);
    hbli_sub3(p, a, w);
    hbli_cross3(u, w, c);
    double lu = norm3(u);
    return lu > 0 ? norm3(c) / lu : norm3(w);
}

/* Thickness caps in acute convex wedges (interior dihedral alpha < 90 degrees), so the
 * placement does not start folded and the thinning rounds and the untangler have less to
 * undo:
 *  - a node copied at distance H from one side, at distance d from the ridge, is still
 *    inside the wedge only if H < d tan(alpha): every vertex of the two faces gets
 *    h <= 0.7 d tan(alpha);
 *  - the ridge's own vertices get h <= 0.35 d tan(alpha), d the smallest distance of the
 *    two faces' other corners from the ridge (the distance of their mid-edge copies).
 * Right-angled, flat and concave edges are left alone. Measured: a ridge rule from the
 * reach of the offset corner along the faces, h <= 0.7 d tan(alpha / 2), the same for
 * small angles, made mambo_S24's and M5's placements more inverted (159 and 371 hexes
 * against 132 and 351); extended to right angles (h <= 0.7 d) it thinned 17 % of
 * mambo_S7's vertices and made 5 times more hexes inverted (a convex ridge of valence 1
 * needs its hex as thick as a fair part of its quads: a lower bound, not an upper one).
 * fn: inward unit face normals. */
static void cap_acute_wedges(const hbl_surface *s, const double *fn, double *h)
{
    for (int32_t e = 0; e < s->ne; e++) {
        int32_t f0 = s->e_face[2 * e], f1 = s->e_face[2 * e + 1];
        int32_t a = s->e_vtx[2 * e], b = s->e_vtx[2 * e + 1];
        const double *n0 = fn + 3 * (int64_t)f0, *n1 = fn + 3 * (int64_t)f1;
        double cosa = -hbli_dot3(n0, n1);
        if (!(cosa > 1e-3)) continue; /* alpha >= 90 degrees, or concave with alpha > 270 */
        /* convex: f1's other corners lie on the inward side of f0's plane */
        double side = 0;
        const double *xa = s->xyz + 3 * (int64_t)a, *xb = s->xyz + 3 * (int64_t)b;
        for (int64_t k = s->f_off[f1]; k < s->f_off[f1 + 1]; k++) {
            double w[3];
            hbli_sub3(s->xyz + 3 * (int64_t)s->f_vtx[k], xa, w);
            side += hbli_dot3(w, n0);
        }
        if (!(side > 0)) continue;
        double sina = sqrt(fmax(0.0, 1 - cosa * cosa));
        double tana = sina / cosa;
        double dmin = HUGE_VAL;
        for (int j = 0; j < 2; j++) {
            int32_t f = j ? f1 : f0;
            for (int64_t k = s->f_off[f]; k < s->f_off[f + 1]; k++) {
                int32_t w = s->f_vtx[k];
                if (w == a || w == b) continue;
                double dw = line_distance(s->xyz + 3 * (int64_t)w, xa, xb);
                if (dw < dmin) dmin = dw;
                if (0.7 * dw * tana < h[w]) h[w] = 0.7 * dw * tana;
            }
        }
        if (dmin < HUGE_VAL)
            for (int k = 0; k < 2; k++) {
                int32_t w = k ? b : a;
                if (0.35 * dmin * tana < h[w]) h[w] = 0.35 * dmin * tana;
            }
    }
}

static void face_normals(const hbl_surface *s, double *fn);

/* Base thickness before placement: the asked one, capped by the distance to the opposite
 * wall and graded over the surface edges (thickness.c), then capped in acute wedges. */
static hbl_status base_thickness(const hbl_surface *s, const hbl_geometry_options *o, double H,
                                 double ratio, double *h, hbl_geometry_result *r, hbl_diag *d)
{
    hbli_asked_thickness(s, H, ratio, h);
    double *fn = hbli_malloc((size_t)s->nf * 3, sizeof(double));
    double *asked = hbli_malloc((size_t)s->nv, sizeof(double));
    if (!fn || !asked) {
        free(fn);
        free(asked);
        return hbli_nomem(d, "layer geometry");
    }
    face_normals(s, fn);
    memcpy(asked, h, (size_t)s->nv * sizeof(double));
    hbli_thickness_params tp = {0.4, 0.25, asked, o ? &o->parallel : NULL};
    if (o && o->proximity_fraction > 0) tp.fraction = o->proximity_fraction;
    if (o && o->no_proximity) tp.fraction = 0;
    if (o && o->thickness_gradation != 0) tp.gradation = o->thickness_gradation;
    hbli_thickness_stats ts;
    hbl_status st = hbli_thickness_field(s, fn, &tp, h, &ts, d);
    /* after the gradation: graded, the wedge caps spread over their neighbourhood and
     * made mambo_S24's placement 3.5 times more inverted (449 hexes against 127) */
    if (st == HBL_OK && !(o && o->no_wedge_caps)) cap_acute_wedges(s, fn, h);
    r->t_thickness = ts.seconds;
    r->n_proximity = ts.n_proximity;
    free(fn);
    free(asked);
    return st;
}

/* Share of the vertices whose final thickness base x scale is >= 0.9 x the asked one. */
static double full_fraction(int32_t nv, const double *asked, const double *base,
                            const double *scale)
{
    int64_t n = 0;
    for (int32_t v = 0; v < nv; v++) n += base[v] * scale[v] >= 0.9 * asked[v];
    return nv ? (double)n / (double)nv : 1.0;
}

/* ---- placement ------------------------------------------------------------------------ */

/* Per-vertex scratch: tangential offsets and unit directions of the boundary dual
 * vertices, inward directions of the interior ones. */
typedef struct pscratch {
    int32_t cap;
    double *off, *dir;
    int32_t *bval;           /* triangles at each boundary dual vertex (= n_e) */
    const double *fn;        /* [3 nf] inward unit face normals */
    double vdir[3];          /* offset direction of v from its star faces */
    int fan;                 /* D_v is the fan (extrusion at v) */
    int ridge;               /* D_v is a ridge fan (2, c, 2, c), c >= 3: see ridge_fan */
    int32_t r0, r1;          /* its two ridge edges (boundary dual vertices) */
    int32_t *chain;          /* its interior dual vertices a_1 .. a_{c-1} from side A */
    int spread;              /* irregular: interior directions by harmonic_directions */
    double *hp;              /* [3 nvd] their tangent-plane positions */
    const int32_t *star_face; /* v's star faces */
    int layout;              /* hbl_geometry_options.sphere_layout */
} pscratch;

static int scratch_fit(pscratch *p, int32_t nvd)
{
    if (nvd <= p->cap) return 0;
    double *a = realloc(p->off, (size_t)nvd * 3 * sizeof(double));
    if (!a) return -1;
    p->off = a;
    double *b = realloc(p->dir, (size_t)nvd * 3 * sizeof(double));
    if (!b) return -1;
    p->dir = b;
    int32_t *c = realloc(p->bval, (size_t)nvd * sizeof(int32_t));
    if (!c) return -1;
    p->bval = c;
    int32_t *e = realloc(p->chain, (size_t)nvd * sizeof(int32_t));
    if (!e) return -1;
    p->chain = e;
    double *f = realloc(p->hp, (size_t)nvd * 3 * sizeof(double));
    if (!f) return -1;
    p->hp = f;
    p->cap = nvd;
    return 0;
}

/* Inward unit normal of every face (Newell's sum, so non-planar quads get their mean). */
static void face_normals(const hbl_surface *s, double *fn)
{
    for (int32_t f = 0; f < s->nf; f++) {
        double *n = fn + 3 * (int64_t)f;
        n[0] = n[1] = n[2] = 0;
        int64_t o = s->f_off[f], k = s->f_off[f + 1] - o;
        for (int64_t i = 0; i < k; i++) {
            const double *a = s->xyz + 3 * (int64_t)s->f_vtx[o + i];
            const double *b = s->xyz + 3 * (int64_t)s->f_vtx[o + (i + 1) % k];
            n[0] -= (a[1] - b[1]) * (a[2] + b[2]);
            n[1] -= (a[2] - b[2]) * (a[0] + b[0]);
            n[2] -= (a[0] - b[0]) * (a[1] + b[1]);
        }
        normalize3(n);
    }
}

/* The offset direction d of a node whose surface node touches the faces of normals
 * n[0..cnt-1] (inward, unit): n_f . d = 1 for every face in the least-squares sense
 * (slightly regularised), so that H d is at distance H from each face plane: H n on a
 * flat region, the offset corner H (n0 + n1) on a right-angled ridge with n_e = 2. Its
 * length is capped at 2.5 (very sharp ridges, where the layer could not be that thick). */
static void offset_vector(const double *const *n, int cnt, double *d)
{
    double A[3][3] = {{0}}, b[3] = {0, 0, 0};
    for (int f = 0; f < cnt; f++)
        for (int i = 0; i < 3; i++) {
            b[i] += n[f][i];
            for (int j = 0; j < 3; j++) A[i][j] += n[f][i] * n[f][j];
        }
    for (int i = 0; i < 3; i++) A[i][i] += 1e-3 * cnt;
    double c0[3], c1[3], c2[3];
    hbli_cross3(A[1], A[2], c0);
    hbli_cross3(A[2], A[0], c1);
    hbli_cross3(A[0], A[1], c2);
    double det = hbli_dot3(A[0], c0);
    if (!(fabs(det) > 0)) {
        memcpy(d, b, 3 * sizeof(double));
        normalize3(d);
        return;
    }
    /* A is symmetric: A^-1 = [c0 c1 c2] / det */
    for (int i = 0; i < 3; i++) d[i] = (c0[i] * b[0] + c1[i] * b[1] + c2[i] * b[2]) / det;
    double len = norm3(d);
    if (len > 2.5)
        for (int i = 0; i < 3; i++) d[i] *= 2.5 / len;
}

/* min over the unit normals n[0..cnt-1] of n_f . d */
static double min_dot(const double *const *n, int cnt, const double *d)
{
    double mn = HUGE_VAL;
    for (int f = 0; f < cnt; f++) {
        double t = hbli_dot3(n[f], d);
        if (t < mn) mn = t;
    }
    return mn;
}

/* A candidate unit direction u of maximin_direction: kept in d when its margin beats *best
 * (strictly: ties keep the earlier candidate). */
static void try_direction(const double *const *n, int cnt, const double *u, double *best,
                          double *d)
{
    double mu = min_dot(n, cnt, u);
    if (mu > *best) {
        *best = mu;
        memcpy(d, u, 3 * sizeof(double));
    }
}

/* u, then -u. */
static void try_both_ways(const double *const *n, int cnt, const double *u, double *best,
                          double *d)
{
    double m[3] = {-u[0], -u[1], -u[2]};
    try_direction(n, cnt, u, best, d);
    try_direction(n, cnt, m, best, d);
}

/* The unit direction d that maximises mu = min_f n_f . d over the unit normals
 * n[0..cnt-1]: the centre of the smallest spherical cap that holds them, mu the cosine of
 * its radius. mu > 0: d is inward for every face (n_f . d >= mu); mu <= 0: no direction
 * is, d is the best compromise. Exact: at the optimum 1, 2 or 3 normals are active and d
 * is equidistant from them (n_i; the midpoint of n_i, n_j or, when mu < 0, its antipode;
 * the two poles of the circle through n_i, n_j, n_k), so every such candidate is tried, in a fixed order (ties keep
 * the first). The star of a vertex has few faces; beyond 24 only the first 24 are
 * candidates (every normal is still in the minimum). cnt = 0: d = 0, mu = 0. */
static double maximin_direction(const double *const *n, int cnt, double *d)
{
    double best = -HUGE_VAL;
    d[0] = d[1] = d[2] = 0;
    if (cnt <= 0) return 0;
    int cc = cnt < 24 ? cnt : 24;
    for (int i = 0; i < cc; i++) try_direction(n, cnt, n[i], &best, d);
    for (int i = 0; i < cc; i++)
        for (int j = i + 1; j < cc; j++) {
            double c[3] = {n[i][0] + n[j][0], n[i][1] + n[j][1], n[i][2] + n[j][2]};
            if (!(norm3(c) > 1e-12)) {
                /* antipodal pair: the best lies on the great circle between them, at a
                 * projection of another normal or (all on one line) anywhere */
                int ax = fabs(n[i][0]) <= fabs(n[i][1]) && fabs(n[i][0]) <= fabs(n[i][2]) ? 0
                         : fabs(n[i][1]) <= fabs(n[i][2])                                 ? 1
                                                                                          : 2;
                double e[3] = {0, 0, 0}, q[3];
                e[ax] = 1;
                for (int k = -1; k < cc; k++) {
                    const double *src = k < 0 ? e : n[k];
                    double t = hbli_dot3(src, n[i]);
                    for (int r = 0; r < 3; r++) q[r] = src[r] - t * n[i][r];
                    if (!(norm3(q) > 1e-12)) continue;
                    normalize3(q);
                    try_direction(n, cnt, q, &best, d);
                }
                continue;
            }
            normalize3(c);
            try_both_ways(n, cnt, c, &best, d);
        }
    for (int i = 0; i < cc; i++)
        for (int j = i + 1; j < cc; j++)
            for (int k = j + 1; k < cc; k++) {
                double a[3], b[3], c[3];
                hbli_sub3(n[j], n[i], a);
                hbli_sub3(n[k], n[i], b);
                hbli_cross3(a, b, c);
                if (!(norm3(c) > 1e-12)) continue;
                normalize3(c);
                try_both_ways(n, cnt, c, &best, d);
            }
    return best;
}

/* Unit inward corner normals of v's star: for face f_k between star edges e_k and e_k+1,
 * minus (x_k - v) x (x_k+1 - v) normalised (x_k the other end of e_k), the direction in
 * which the layer edge from v must leave for the hex corner at v on that face (edges to
 * mid(e_k), mid(e_k+1) and the inner node) to be positive. Degenerate corners (parallel
 * edges) are left out. Returns their count (at most cap). */
static int corner_normals(const hbl_surface *s, int32_t v, double (*cn)[3], int cap)
{
    const double *x = s->xyz + 3 * (int64_t)v;
    int64_t o = s->star_off[v], m = s->star_off[v + 1] - o;
    int cnt = 0;
    /* (beyond cap corners, cap of them spread evenly around the star, not the first cap
     * of a long fan, which lean to one side of it) */
    int64_t ns = m <= cap ? m : cap;
    for (int64_t j = 0; j < ns; j++) {
        int64_t k = m <= cap ? j : j * m / cap;
        double a[3], b[3], c[3];
        hbli_sub3(s->xyz + 3 * (int64_t)other_end(s, s->star_edge[o + k], v), x, a);
        hbli_sub3(s->xyz + 3 * (int64_t)other_end(s, s->star_edge[o + (k + 1) % m], v), x, b);
        hbli_cross3(b, a, c);
        double lc = norm3(c), la = norm3(a), lb = norm3(b);
        if (!(lc > 1e-12 * la * lb)) continue;
        for (int i = 0; i < 3; i++) cn[cnt][i] = c[i] / lc;
        cnt++;
    }
    return cnt;
}

int32_t hbl_inward_directions(const hbl_surface *s, double *dir, double *margin, uint8_t *none)
{
    int32_t n_none = 0;
    if (!s) return 0;
    for (int32_t v = 0; v < s->nv; v++) {
        double cn[64][3], d[3];
        const double *np[64];
        int cnt = corner_normals(s, v, cn, 64);
        for (int k = 0; k < cnt; k++) np[k] = cn[k];
        double mu = maximin_direction(np, cnt, d);
        if (dir) memcpy(dir + 3 * (int64_t)v, d, sizeof d);
        if (margin) margin[v] = mu;
        if (none) none[v] = !(mu > 0);
        n_none += !(mu > 0);
    }
    return n_none;
}

/* Is the set {a, b} (dual vertices, -1 = absent) a wall node of D_v with m boundary
 * vertices: empty, one boundary vertex, or a boundary edge (k, k+1)? */
static int names_wall_node(int32_t a, int32_t b, int32_t m)
{
    if (a < 0 && b < 0) return 1;
    if (a < 0 || b < 0) return (a < 0 ? b : a) < m;
    if (a >= m || b >= m) return 0;
    return (a + 1) % m == b || (b + 1) % m == a;
}

/* The third vertex of a triangle of tri[0..nt-1] with vertices x and y, other than
 * `not` (-1: any); -1 when there is none. */
static int32_t third_vertex(const int32_t *tri, int64_t nt, int32_t x, int32_t y, int32_t not)
{
    for (int64_t t = 0; t < nt; t++) {
        const int32_t *r = tri + 3 * t;
        int hx = r[0] == x || r[1] == x || r[2] == x, hy = r[0] == y || r[1] == y || r[2] == y;
        if (!hx || !hy) continue;
        int32_t z = r[0] != x && r[0] != y ? r[0] : r[1] != x && r[1] != y ? r[1] : r[2];
        if (z != not) return z;
    }
    return -1;
}

/* Does the boundary run from r to r' (exclusive, forward in the star) fan around the
 * interior dual vertex a: triangles (b, b+1, a) for each consecutive pair of r .. r'? */
static int side_fans_around(const int32_t *tri, int64_t nt, int32_t m, int32_t r,
                            int32_t r_end, int32_t a)
{
    for (int32_t b = r; b != r_end; b = (b + 1) % m)
        if (third_vertex(tri, nt, b, (b + 1) % m, -1) != a) return 0;
    return 1;
}

/* Is D_v the fan-like configuration of a vertex inside a feature curve of valence c >= 3,
 * the paper's (2, c, 2, c) pattern: two ridge edges r0, r1 (n = c) and on each side of
 * them edges with n = 2, interior dual vertices a_1 .. a_{c-1} (the inner edges from v
 * across the ridge) with side A (r0 + 1 .. r1 - 1) fanned around a_1, side B around
 * a_{c-1}, and the strip (r0, a_k, a_k+1), (r1, a_k, a_k+1) between them. Every triangle
 * of D_v is one of these (their count is that of D_v). Fills p->r0, r1, chain. */
static int ridge_fan(const int32_t *tri, int64_t nt, int32_t m, int32_t nvd, pscratch *p)
{
    int32_t c = nvd - m + 1, r[2] = {-1, -1}, nr = 0;
    if (c < 3 || m < 4) return 0;
    for (int32_t k = 0; k < m; k++) {
        if (p->bval[k] == 2) continue;
        if (p->bval[k] != c || nr == 2) return 0;
        r[nr++] = k;
    }
    if (nr != 2) return 0;
    int32_t r0 = r[0], r1 = r[1], side_a = r1 - r0 - 1, side_b = m - 2 - side_a;
    if (side_a < 1 || side_b < 1) return 0;
    int32_t prev = (r0 + 1) % m, a = third_vertex(tri, nt, r0, prev, -1);
    for (int32_t k = 0; k < c - 1; k++) {
        if (a < m) return 0;
        for (int32_t j = 0; j < k; j++)
            if (p->chain[j] == a) return 0;
        p->chain[k] = a;
        int32_t next = third_vertex(tri, nt, r0, a, prev);
        prev = a;
        a = next;
    }
    /* after a_{c-1} the walk around r0 reaches side B's last edge */
    if (a != (r0 + m - 1) % m) return 0;
    if (!side_fans_around(tri, nt, m, r0, r1, p->chain[0]) ||
        !side_fans_around(tri, nt, m, r1, r0, p->chain[c - 2]))
        return 0;
    for (int32_t k = 0; k + 1 < c - 1; k++)
        if (third_vertex(tri, nt, p->chain[k], p->chain[k + 1], r0) != r1) return 0;
    if (nt != (int64_t)side_a + 1 + side_b + 1 + 2 * (c - 2)) return 0;
    p->r0 = r0;
    p->r1 = r1;
    return 1;
}

/* The in-plane direction of a side of the ridge: orthogonal to the curve tangent t and to
 * the side's normal n (already orthogonal to t), towards the side's edges (sum w). */
static void side_direction(const double *t, const double *n, const double *w, double *u)
{
    hbli_cross3(t, n, u);
    normalize3(u);
    if (hbli_dot3(u, w) < 0)
        for (int c = 0; c < 3; c++) u[c] = -u[c];
}

/* The paper's rule on a ridge fan (4.5): the inner edges a_1 .. a_{c-1} from v go at the
 * regular angles k alpha / c, k = 1 .. c-1, in the plane orthogonal to the curve, from
 * side A towards side B through the volume, alpha the dihedral angle between the sides'
 * mean normals in that plane. Their unit directions replace p->dir of the a_k. */
static void ridge_spokes(int32_t m, int32_t nvd, pscratch *p)
{
    int32_t r0 = p->r0, r1 = p->r1, c = nvd - m + 1;
    double t[3], na[3] = {0, 0, 0}, nb[3] = {0, 0, 0}, wa[3] = {0, 0, 0}, wb[3] = {0, 0, 0};
    hbli_sub3(p->dir + 3 * r0, p->dir + 3 * r1, t);
    normalize3(t);
    /* face k lies between star edges k and k + 1: side A holds faces r0 .. r1 - 1 */
    for (int32_t k = r0; k != r1; k = (k + 1) % m) {
        const double *fk = p->fn + 3 * (int64_t)p->star_face[k];
        for (int j = 0; j < 3; j++) na[j] += fk[j];
        if (k != r0)
            for (int j = 0; j < 3; j++) wa[j] += p->dir[3 * k + j];
    }
    for (int32_t k = r1; k != r0; k = (k + 1) % m) {
        const double *fk = p->fn + 3 * (int64_t)p->star_face[k];
        for (int j = 0; j < 3; j++) nb[j] += fk[j];
        if (k != r1)
            for (int j = 0; j < 3; j++) wb[j] += p->dir[3 * k + j];
    }
    double ta = hbli_dot3(na, t), tb = hbli_dot3(nb, t);
    for (int j = 0; j < 3; j++) {
        na[j] -= ta * t[j];
        nb[j] -= tb * t[j];
    }
    normalize3(na);
    normalize3(nb);
    double ua[3], ub[3];
    side_direction(t, na, wa, ua);
    side_direction(t, nb, wb, ub);
    /* angle from side A to side B, turning first into the volume (towards na) */
    double alpha = atan2(hbli_dot3(ub, na), hbli_dot3(ub, ua));
    if (alpha <= 0) alpha += 2 * 3.14159265358979323846;
    for (int32_t k = 1; k < c; k++) {
        double phi = alpha * (double)k / (double)c, cs = cos(phi), sn = sin(phi);
        double *w = p->dir + 3 * p->chain[k - 1];
        for (int j = 0; j < 3; j++) w[j] = cs * ua[j] + sn * na[j];
    }
}

/* Directions of the interior dual vertices of an irregular configuration: the disk D_v
 * laid out by harmonic (Tutte) averaging in the tangent plane of v, the boundary vertices
 * on the unit circle at their edges' directions, then lifted onto the inward unit
 * hemisphere. The fan gets the normal; other disks spread their inner edges over the
 * volume side as the triangulation says, instead of all near the normal. */
static void harmonic_directions(const int32_t *tri, int64_t nt, int32_t m, int32_t nvd,
                                const double *n, pscratch *p)
{
    double *P = p->hp;
    for (int32_t k = 0; k < nvd; k++) {
        double *q = P + 3 * k;
        q[0] = q[1] = q[2] = 0;
        if (k >= m) continue;
        double dn = hbli_dot3(p->dir + 3 * k, n);
        for (int c = 0; c < 3; c++) q[c] = p->dir[3 * k + c] - dn * n[c];
        normalize3(q);
    }
    for (int it = 0; it < 40; it++)
        for (int32_t a = m; a < nvd; a++) {
            double sum[3] = {0, 0, 0};
            int cnt = 0;
            for (int64_t t = 0; t < nt; t++) {
                const int32_t *r = tri + 3 * t;
                if (r[0] != a && r[1] != a && r[2] != a) continue;
                for (int j = 0; j < 3; j++)
                    if (r[j] != a) {
                        for (int c = 0; c < 3; c++) sum[c] += P[3 * r[j] + c];
                        cnt++;
                    }
            }
            if (cnt)
                for (int c = 0; c < 3; c++) P[3 * a + c] = sum[c] / cnt;
        }
    for (int32_t a = m; a < nvd; a++) {
        double *q = P + 3 * a, *w = p->dir + 3 * a, r2 = hbli_dot3(q, q);
        double up = r2 < 1 ? sqrt(1 - r2) : 0;
        for (int c = 0; c < 3; c++) w[c] = q[c] + up * n[c];
        normalize3(w);
    }
}

/* The corner at v of the hex of triangle t = (d1, d2, d3) (d1 = tri[1], d2 = tri[0],
 * d3 = tri[2], as place_nodes reads them) has its edges along the directions u of its
 * three dual vertices, so its scaled Jacobian is det(u_d1, u_d2, u_d3): the layout of
 * D_v on the unit sphere is good when every triangle is positive and far from flat. For
 * an interior dual vertex a the determinants of its triangles are linear in u_a,
 * c_t . u_a (c_t the cross product of the other two in cyclic order), so sweeps of
 * "u_a := the maximin direction of its triangles' normalised c_t" (Gauss-Seidel, fixed
 * order) raise the smallest corner of v's hexes; boundary directions stay. */
/* Smallest corner det(u_d1, u_d2, u_d3) over the triangles of D_v (unit directions). */
static double layout_min_det(const int32_t *tri, int64_t nt, const pscratch *p)
{
    double mn = HUGE_VAL;
    for (int64_t t = 0; t < nt; t++) {
        const int32_t *r = tri + 3 * t;
        double c[3], u[3][3];
        for (int j = 0; j < 3; j++) {
            memcpy(u[j], p->dir + 3 * r[j], sizeof u[j]);
            normalize3(u[j]);
        }
        hbli_cross3(u[0], u[2], c); /* det(u_d1, u_d2, u_d3) = u[1] . (u[0] x u[2]) */
        double dt = hbli_dot3(u[1], c);
        if (dt < mn) mn = dt;
    }
    return mn;
}

static void sphere_layout(const int32_t *tri, int64_t nt, int32_t m, int32_t nvd, pscratch *p,
                          int sweeps)
{
    for (int sw = 0; sw < sweeps; sw++)
        for (int32_t a = m; a < nvd; a++) {
            double cn[64][3];
            const double *cs[64];
            int cnt = 0;
            for (int64_t t = 0; t < nt && cnt < 64; t++) {
                const int32_t *r = tri + 3 * t;
                int32_t d[3] = {r[1], r[0], r[2]};
                int j = d[0] == a ? 0 : d[1] == a ? 1 : d[2] == a ? 2 : -1;
                if (j < 0) continue;
                hbli_cross3(p->dir + 3 * d[(j + 1) % 3], p->dir + 3 * d[(j + 2) % 3], cn[cnt]);
                if (!(norm3(cn[cnt]) > 1e-12)) continue;
                normalize3(cn[cnt]);
                cs[cnt] = cn[cnt];
                cnt++;
            }
            if (cnt < 2) continue;
            double w[3], cur = min_dot(cs, cnt, p->dir + 3 * a);
            if (maximin_direction(cs, cnt, w) > cur) memcpy(p->dir + 3 * a, w, sizeof w);
        }
}

/* Gates of the spherical layout (measured on the corpus with solved valences, see the
 * file header): it replaces the rule's directions only where their smallest corner is
 * poor, where every star quad is fair (at distorted wall quads the untangler's margin is
 * tiny and it does better from the rule's start), and only when it reaches a fair corner
 * everywhere (else the configuration is hard and the rule's start is kept). */
#define LAYOUT_POOR 0.2   /* apply when the rule's min det(u_d1, u_d2, u_d3) is below */
#define LAYOUT_QUAD 0.1   /* skip when a star quad has SICN below */
#define LAYOUT_FAIR 0.1   /* keep only when the layout's min det reaches */

/* The spherical layout at a configuration that is neither the fan nor a ridge fan, behind
 * the gates above. */
static void improve_layout(const hbl_surface *s, const int32_t *tri, int64_t nt, int32_t m,
                           int32_t nvd, pscratch *p)
{
    if (nvd - m > 64 || nvd <= m || !(layout_min_det(tri, nt, p) < LAYOUT_POOR)) return;
    for (int32_t k = 0; k < m; k++) {
        int32_t f = p->star_face[k];
        int64_t fo = s->f_off[f];
        if (s->f_off[f + 1] - fo != 4) continue;
        double q4[4][3];
        for (int c = 0; c < 4; c++)
            memcpy(q4[c], s->xyz + 3 * (int64_t)s->f_vtx[fo + c], sizeof q4[c]);
        if (!(hbl_quad_sicn((const double(*)[3])q4, NULL) >= LAYOUT_QUAD)) return;
    }
    double keep[3 * 64];
    size_t bytes = (size_t)(3 * (nvd - m)) * sizeof(double);
    memcpy(keep, p->dir + 3 * m, bytes);
    sphere_layout(tri, nt, m, nvd, p, 10);
    if (!(layout_min_det(tri, nt, p) >= LAYOUT_FAIR)) memcpy(p->dir + 3 * m, keep, bytes);
}

/* Offsets and directions of the dual vertices of D_v. */
static void vertex_directions(const hbl_surface *s, const hbl_layer *l, int32_t v,
                              pscratch *p)
{
    int64_t so = s->star_off[v];
    int32_t m = (int32_t)(s->star_off[v + 1] - so), nvd = l->disk_nv[v];
    const double *x = s->xyz + 3 * (int64_t)v;
    const int32_t *tri = l->disk_tri + 3 * l->disk_off[v];
    int64_t nt = l->disk_off[v + 1] - l->disk_off[v];
    p->star_face = s->star_face + so;
    for (int32_t k = 0; k < m; k++) p->bval[k] = 0;
    for (int64_t i = 0; i < 3 * nt; i++)
        if (tri[i] < m) p->bval[tri[i]]++;
    for (int32_t k = 0; k < m; k++) {
        hbli_sub3(l->xyz + 3 * ((int64_t)s->nv + s->star_edge[so + k]), x, p->off + 3 * k);
        memcpy(p->dir + 3 * k, p->off + 3 * k, 3 * sizeof(double));
        normalize3(p->dir + 3 * k);
    }
    double n[3];
    hbli_vertex_inward_normal(s, v, n);
    int fan = nvd == m + 1 && nt == m;
    p->fan = fan;
    {
        /* (the maximin direction of the star faces instead, wherever this one has less
         * than half its margin, measured worse after untangling: extrusions of mambo_S24
         * 18 -> 20, mambo_S9 27 -> 33, own_pinched_ridge 5 -> 6 inverted hexes) */
        const double *fnv[64];
        int cnt = 0;
        /* (beyond 64 faces, 64 spread evenly around the star: the first 64 of a fan of
         * 2000 slivers span 12 degrees of it and tilted the cone apex's layer edge by 45
         * degrees, inverting most of its hexes) */
        for (int32_t j = 0; j < m && j < 64; j++) {
            int32_t k = m <= 64 ? j : (int32_t)((int64_t)j * m / 64);
            fnv[cnt++] = p->fn + 3 * (int64_t)p->star_face[k];
        }
        offset_vector(fnv, cnt, p->vdir);
        if (!(hbli_dot3(p->vdir, n) > 0.2)) memcpy(p->vdir, n, sizeof n);
    }
    for (int32_t dv = m; dv < nvd; dv++) {
        double *w = p->dir + 3 * dv;
        w[0] = w[1] = w[2] = 0;
        p->off[3 * dv] = 0; /* neighbour count */
    }
    if (!fan) /* at features, lean towards the faces of the boundary neighbours */
        for (int64_t t = 0; t < nt; t++)
            for (int j = 0; j < 3; j++) {
                int32_t a = tri[3 * t + j], b = tri[3 * t + (j + 1) % 3];
                if (a >= m && b < m) {
                    for (int c = 0; c < 3; c++) p->dir[3 * a + c] += p->dir[3 * b + c];
                    p->off[3 * a] += 1;
                }
            }
    for (int32_t dv = m; dv < nvd; dv++) {
        double *w = p->dir + 3 * dv, cnt = p->off[3 * dv];
        for (int c = 0; c < 3; c++) w[c] = n[c] + (cnt > 0 ? 0.5 * w[c] / cnt : 0);
        normalize3(w);
    }
    p->ridge = !fan && ridge_fan(tri, nt, m, nvd, p);
    if (p->ridge) ridge_spokes(m, nvd, p);
    /* (the ideal features too measured the same on the corpus: their rule is kept) */
    p->spread = !fan && !p->ridge && l->v_class[v] == HBL_CLASS_IRREGULAR;
    if (p->spread) harmonic_directions(tri, nt, m, nvd, n, p);
    if (p->layout && !fan && !p->ridge) improve_layout(s, tri, nt, m, nvd, p);
}

/* Lengths along the inward in-face directions u[0..k-1] (k = 2 or 3) that put the point
 * at distance H from each face plane (the plane through v spanned by the other ones). */
static void offset_corner(const double (*u)[3], int k, double H, double *out)
{
    double p[3] = {0, 0, 0};
    if (k == 3) {
        double c01[3], c12[3], c20[3];
        hbli_cross3(u[0], u[1], c01);
        hbli_cross3(u[1], u[2], c12);
        hbli_cross3(u[2], u[0], c20);
        double det = fabs(hbli_dot3(u[0], c12));
        double lim = 0.2 * norm3(c12) * norm3(u[0]);
        if (det < lim) det = lim;
        const double *cr[3] = {c12, c20, c01};
        for (int i = 0; i < 3; i++) {
            double a = det > 0 ? H * norm3(cr[i]) / det : H;
            for (int c = 0; c < 3; c++) p[c] += a * u[i][c];
        }
    } else {
        double c01[3];
        hbli_cross3(u[0], u[1], c01);
        double sn = norm3(c01);
        double a = H / (sn > 0.3 ? sn : 0.3);
        for (int i = 0; i < k; i++)
            for (int c = 0; c < 3; c++) p[c] += a * u[i][c];
    }
    memcpy(out, p, sizeof p);
}

/* Is the node S of a ridge fan across the ridge: its boundary members (if any) only the
 * ridge edges, so that it is v or a mid-edge along the curve plus spokes? */
static int ridge_node(const int32_t *S, int ns, int32_t m, const pscratch *p)
{
    for (int i = 0; i < ns; i++)
        if (S[i] < m && S[i] != p->r0 && S[i] != p->r1) return 0;
    return 1;
}

/* Proposal of vertex v for the node with dual-vertex set S (ns members, 1..3). */
static void propose(const double *x, const int32_t *S, int ns, int32_t m, double H,
                    const pscratch *p, double *q)
{
    double tang[3] = {0, 0, 0}, inward[3] = {0, 0, 0}, u[3][3];
    int n_in = 0, n_bin = 0;
    for (int i = 0; i < ns; i++) {
        int32_t r = S[i];
        if (r >= m) {
            for (int c = 0; c < 3; c++) inward[c] += p->dir[3 * r + c];
            n_in++;
            continue;
        }
        int32_t a = ns > 1 ? S[(i + 1) % ns] : -1, b = ns > 2 ? S[(i + 2) % ns] : -1;
        if (names_wall_node(a, b, m)) memcpy(u[n_bin++], p->dir + 3 * r, 3 * sizeof(double));
        else
            for (int c = 0; c < 3; c++) tang[c] += p->off[3 * r + c];
    }
    double step[3] = {0, 0, 0};
    if (n_in > 0 && p->ridge && ridge_node(S, ns, m, p)) {
        /* across the ridge: v or the mid-edge along the curve plus the regular spokes
         * (the sum of two: the far corner of the sector between them) */
        for (int c = 0; c < 3; c++) q[c] = x[c] + tang[c] + H * inward[c];
        return;
    }
    if (n_in == 1 && p->fan) { /* extrusion at v: every copy moves by v's offset */
        for (int c = 0; c < 3; c++) q[c] = x[c] + tang[c] + H * p->vdir[c];
        return;
    }
    if (n_in == 1 && ns > 1) {
        /* the copy of a surface node goes along that node's own normal: ctr(f_k) along
         * f_k's, mid(e_k) with n_e = 2 along the mean of its two faces' (with n_e = 3 or 4
         * the copies of mid(e_k) fan out around the edge: the tilted direction stays) */
        int32_t b0 = -1, b1 = -1;
        for (int i = 0; i < ns; i++)
            if (S[i] < m) {
                if (b0 < 0) b0 = S[i];
                else b1 = S[i];
            }
        const double *f0 = NULL, *f1 = NULL;
        if (b1 < 0 && p->bval[b0] == 2) {
            f0 = p->fn + 3 * (int64_t)p->star_face[b0];
            f1 = p->fn + 3 * (int64_t)p->star_face[(b0 + m - 1) % m];
        } else if (b1 >= 0 && (b0 + 1) % m == b1) {
            f0 = f1 = p->fn + 3 * (int64_t)p->star_face[b0];
        } else if (b1 >= 0 && (b1 + 1) % m == b0) {
            f0 = f1 = p->fn + 3 * (int64_t)p->star_face[b1];
        }
        if (f0) {
            const double *fs[2] = {f0, f1};
            double od[3];
            offset_vector(fs, 2, od);
            if (hbli_dot3(od, inward) > 0.2) {
                for (int c = 0; c < 3; c++) q[c] = x[c] + tang[c] + H * od[c];
                return;
            }
        }
    }
    if (n_in) {
        if (!p->spread || n_in < 2) normalize3(inward);
        for (int c = 0; c < 3; c++) step[c] = H * inward[c];
        /* an inward boundary step beside an interior one cannot occur: S minus the
         * interior vertex is never a wall node then (its set would hold it) */
        for (int i = 0; i < n_bin; i++)
            for (int c = 0; c < 3; c++) step[c] += H * u[i][c];
    } else if (n_bin >= 2) {
        offset_corner((const double(*)[3])u, n_bin, H, step);
    } else if (n_bin == 1) {
        for (int c = 0; c < 3; c++) step[c] = H * u[0][c];
    }
    for (int c = 0; c < 3; c++) q[c] = x[c] + tang[c] + step[c];
}

/* The vertices' proposals (issue 13): batches of PLACE_BATCH vertices, each batch's
 * vertices in chunks of PLACE_CHUNK through the parallel-for, every proposal into its own
 * slot (hex t, corner c), then added to the node sums in vertex, hex, corner order, the
 * order of the plain loop: the same sums bit for bit. */
#define PLACE_BATCH 8192
#define PLACE_CHUNK 256

static const int8_t place_role[8][3] = {{-1, -1, -1}, {0, -1, -1}, {0, 1, -1}, {1, -1, -1},
                                        {2, -1, -1},  {2, 0, -1},  {0, 1, 2},  {1, 2, -1}};

typedef struct place_task {
    const hbl_surface *s;
    const hbl_layer *l;
    const double *fn, *hn;
    int layout;
    uint8_t *ruled;
    int32_t v0;      /* the batch's first vertex */
    int64_t t0;      /* its first hex */
    double *q;       /* [24 (hexes of the batch)]: proposal of corner c of hex t */
    uint8_t *failed; /* [chunks of the batch] */
} place_task;

static void place_piece(void *user, int64_t i)
{
    place_task *T = user;
    const hbl_surface *s = T->s;
    const hbl_layer *l = T->l;
    int64_t ns = (int64_t)s->nv + s->ne + s->nf;
    int32_t v0 = T->v0 + (int32_t)(i * PLACE_CHUNK);
    int32_t v1 = v0 + PLACE_CHUNK < s->nv ? v0 + PLACE_CHUNK : s->nv;
    if (v1 > T->v0 + PLACE_BATCH) v1 = T->v0 + PLACE_BATCH;
    pscratch p = {.fn = T->fn, .layout = T->layout};
    for (int32_t v = v0; v < v1; v++) {
        if (scratch_fit(&p, l->disk_nv[v])) {
            T->failed[i] = 1;
            break;
        }
        vertex_directions(s, l, v, &p);
        /* the paper's rules cover the extrusion, the ridge fans and the ideal features */
        if (T->ruled) T->ruled[v] = p.fan || p.ridge || l->v_class[v] != HBL_CLASS_IRREGULAR;
        int32_t m = (int32_t)(s->star_off[v + 1] - s->star_off[v]);
        const double *x = s->xyz + 3 * (int64_t)v;
        for (int64_t t = l->disk_off[v]; t < l->disk_off[v + 1]; t++) {
            const int32_t *tr = l->disk_tri + 3 * t, *hx = l->hex_vtx + 8 * t;
            int32_t dd[3] = {tr[1], tr[0], tr[2]}; /* (d1, d2, d3) as layer.c builds them */
            for (int c = 1; c < 8; c++) {
                if (hx[c] < ns) continue;
                int32_t S[3];
                int k = 0;
                for (int r = 0; r < 3 && place_role[c][r] >= 0; r++) S[k++] = dd[place_role[c][r]];
                propose(x, S, k, m, T->hn[hx[c] - ns], &p, T->q + 24 * (t - T->t0) + 3 * c);
            }
        }
    }
    free(p.off);
    free(p.dir);
    free(p.bval);
    free(p.chain);
    free(p.hp);
}

/* Inner node positions for thickness h[v] at every vertex (the proposals through par). */
static hbl_status place_nodes(const hbl_surface *s, hbl_layer *l, const double *h,
                              int layout, uint8_t *ruled, const hbl_parallel *par,
                              hbl_diag *d)
{
    int64_t ns = (int64_t)s->nv + s->ne + s->nf;
    int64_t ni = l->n_nodes - ns;
    double *sum = hbli_calloc((size_t)(ni > 0 ? ni : 1) * 3, sizeof(double));
    int32_t *cnt = hbli_calloc((size_t)(ni > 0 ? ni : 1), sizeof(int32_t));
    double *fn = hbli_malloc((size_t)s->nf * 3, sizeof(double));
    uint8_t *failed = hbli_malloc(PLACE_BATCH / PLACE_CHUNK, 1);
    double *q = NULL;
    int64_t qcap = 0;
    hbl_status st = HBL_OK;
    if (!sum || !cnt || !fn || !failed) st = hbli_nomem(d, "placement");
    else face_normals(s, fn);
    /* a node takes the smallest thickness of the vertices that place it, so that a small
     * element next to a large one is not overrun by its neighbour's thicker layer */
    double *hn = hbli_malloc((size_t)(ni > 0 ? ni : 1), sizeof(double));
    if (!hn && st == HBL_OK) st = hbli_nomem(d, "placement");
    for (int64_t i = 0; i < ni && st == HBL_OK; i++) hn[i] = HUGE_VAL;
    for (int32_t v = 0; v < s->nv && st == HBL_OK; v++)
        for (int64_t t = 8 * l->disk_off[v]; t < 8 * l->disk_off[v + 1]; t++)
            if (l->hex_vtx[t] >= ns && h[v] < hn[l->hex_vtx[t] - ns]) hn[l->hex_vtx[t] - ns] = h[v];
    place_task T = {s, l, fn, hn, layout, ruled, 0, 0, NULL, failed};
    for (int32_t v0 = 0; v0 < s->nv && st == HBL_OK; v0 += PLACE_BATCH) {
        int32_t v1 = s->nv - v0 > PLACE_BATCH ? v0 + PLACE_BATCH : s->nv;
        int64_t t0 = l->disk_off[v0], nt = l->disk_off[v1] - t0;
        if (hbli_grow((void **)&q, &qcap, 24 * (nt > 0 ? nt : 1), sizeof(double))) {
            st = hbli_nomem(d, "placement");
            break;
        }
        int64_t nch = (v1 - v0 + PLACE_CHUNK - 1) / PLACE_CHUNK;
        memset(failed, 0, (size_t)nch);
        T.v0 = v0;
        T.t0 = t0;
        T.q = q;
        hbli_parallel_for(par, nch, place_piece, &T);
        for (int64_t k = 0; k < nch; k++)
            if (failed[k]) st = hbli_nomem(d, "placement scratch");
        if (st != HBL_OK) break;
        for (int64_t t = t0; t < t0 + nt; t++) {
            const int32_t *hx = l->hex_vtx + 8 * t;
            for (int c = 1; c < 8; c++) {
                if (hx[c] < ns) continue;
                int64_t i = hx[c] - ns;
                for (int j = 0; j < 3; j++) sum[3 * i + j] += q[24 * (t - t0) + 3 * c + j];
                cnt[i]++;
            }
        }
    }
    for (int64_t i = 0; i < ni && st == HBL_OK; i++)
        for (int j = 0; j < 3; j++)
            l->xyz[3 * (ns + i) + j] = cnt[i] ? sum[3 * i + j] / cnt[i] : l->xyz[3 * (ns + i) + j];
    free(sum);
    free(cnt);
    free(hn);
    free(fn);
    free(failed);
    free(q);
    return st;
}

/* The paper's rule for the rest (4.5): the inner nodes that only irregular configurations
 * place (no extrusion, ridge fan or ideal feature vertex shares them) go by Laplacian
 * averaging over their distinct hex-edge neighbours, every other node fixed, in
 * Gauss-Seidel sweeps in node order (deterministic). The placement is the start. */
static hbl_status smooth_irregular(const hbl_surface *s, hbl_layer *l, const uint8_t *ruled,
                                   hbl_diag *d)
{
    static const int8_t edge[12][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 0}, {4, 5}, {5, 6},
                                       {6, 7}, {7, 4}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
    int64_t ns = (int64_t)s->nv + s->ne + s->nf, nn = l->n_nodes;
    uint8_t *fixed = hbli_malloc((size_t)nn, 1);
    int64_t *off = hbli_calloc((size_t)nn + 1, sizeof(int64_t));
    int32_t *adj = NULL;
    if (!fixed || !off) goto nomem;
    for (int64_t i = 0; i < nn; i++) fixed[i] = i < ns;
    for (int32_t v = 0; v < s->nv; v++)
        if (ruled[v])
            for (int64_t t = 8 * l->disk_off[v]; t < 8 * l->disk_off[v + 1]; t++)
                fixed[l->hex_vtx[t]] = 1;
    /* neighbour lists of the free nodes, each edge of every hex of an irregular vertex */
    for (int pass = 0; pass < 2; pass++) {
        for (int32_t v = 0; v < s->nv; v++) {
            if (ruled[v]) continue;
            for (int64_t h = l->disk_off[v]; h < l->disk_off[v + 1]; h++)
                for (int e = 0; e < 12; e++)
                    for (int k = 0; k < 2; k++) {
                        int32_t a = l->hex_vtx[8 * h + edge[e][k]];
                        int32_t b = l->hex_vtx[8 * h + edge[e][1 - k]];
                        if (fixed[a]) continue;
                        if (pass == 0) off[a + 1]++;
                        else adj[off[a]++] = b;
                    }
        }
        if (pass == 0) {
            for (int64_t i = 0; i < nn; i++) off[i + 1] += off[i];
            adj = hbli_malloc((size_t)(off[nn] > 0 ? off[nn] : 1), sizeof(int32_t));
            if (!adj) goto nomem;
        } else {
            for (int64_t i = nn; i > 0; i--) off[i] = off[i - 1];
            off[0] = 0;
        }
    }
    for (int sweep = 0; sweep < 20; sweep++)
        for (int64_t i = 0; i < nn; i++) {
            if (fixed[i] || off[i + 1] == off[i]) continue;
            double sum[3] = {0, 0, 0};
            int64_t cnt = 0;
            for (int64_t k = off[i]; k < off[i + 1]; k++) {
                int32_t b = adj[k];
                int dup = 0; /* an edge shared by several hexes counts once */
                for (int64_t j = off[i]; j < k && !dup; j++) dup = adj[j] == b;
                if (dup) continue;
                for (int c = 0; c < 3; c++) sum[c] += l->xyz[3 * (int64_t)b + c];
                cnt++;
            }
            for (int c = 0; c < 3; c++) l->xyz[3 * i + c] = sum[c] / (double)cnt;
        }
    free(fixed);
    free(off);
    free(adj);
    return HBL_OK;
nomem:
    free(fixed);
    free(off);
    free(adj);
    return hbli_nomem(d, "irregular smoothing");
}

/* ---- targets ---------------------------------------------------------------------------- */

/* Longest edge of hex h's corners as placed (0 if the hex is collapsed to a point). */
static double hex_longest_edge(const double p[8][3])
{
    double mx = 0;
    for (int c = 0; c < 8; c++)
        for (int k = 0; k < 3; k++) {
            double e[3];
            hbli_sub3(p[hbli_hex_corner[c][k + 1]], p[c], e);
            double n = norm3(e);
            if (n > mx) mx = n;
        }
    return mx;
}

/* Is the hex edge a-b one of the four across the layer (0-4, 1-5, 2-6, 3-7)? */
static int edge_across(int a, int b) { return a - b == 4 || b - a == 4; }

/* Orthogonal target corners with the placed edge lengths, no edge shorter than a tenth of
 * the corner's longest (so a collapsed edge does not ask for a flat corner), except across
 * the layer (the family of edges 0-4, 1-5, 2-6, 3-7, from the wall into the volume): there
 * the floor is only as thick as the layer is asked to be, half the thickness h of the
 * hex's vertex, or a tenth of the longest edge of that family if more. The corner's floor
 * alone made the targets of a layer of thickness 1e-4 on faces of size 0.1 a hundred times
 * too thick, and the untangler inflated it to match; the family's floor alone, whatever
 * h, lowered mambo_S8's minimum SICN after untangling from 0.18 to 0.08 (corners thin by
 * accident, not by request, kept thin). A corner whose three edges all collapsed takes a
 * tenth of its hex's longest edge, and a hex collapsed to a point the layer's mean edge: a
 * target must be a positive box. h: thickness per surface vertex (NULL: the corner's floor
 * everywhere). Measured and not kept (12/2026): wall-shaped targets on the hexes of a Q_s
 * quad (the in-face edges along the wall quad's corner, the across edge along its normal:
 * the prism on the quad, so a 2-degree wall corner is not asked to open to 90), with
 * solved valences: min SICN up on hexme_s07 (0.23 -> 0.28), hexme_n11 (0.16 -> 0.19),
 * gmshbench_submarine (0.014 -> 0.028), down on mambo_S1 (0.022 -> 0.004), S7 (0.018 ->
 * 0.012), S22 (0.032 -> 0.002), more hexes below 0.2 on S1, S7, M6; only at wall corners
 * with sin < 0.5, S1 stayed at 0.004. */
#define TARGET_CHUNK 4096 /* hexes per task of target_mean (a split of the input only) */

typedef struct edge_task {
    const hbl_layer *l;
    double *longest; /* [n_hexes] */
} edge_task;

static void longest_edges(void *user, int64_t i)
{
    edge_task *T = user;
    int64_t h1 = (i + 1) * TARGET_CHUNK < T->l->n_hexes ? (i + 1) * TARGET_CHUNK : T->l->n_hexes;
    for (int64_t h = i * TARGET_CHUNK; h < h1; h++) {
        double p[8][3];
        hbli_hex_gather(T->l->xyz, T->l->hex_vtx + 8 * h, p);
        T->longest[h] = hex_longest_edge((const double(*)[3])p);
    }
}

/* The mean longest edge of the hexes at the layer's positions (the size of a collapsed
 * hex's target), summed in hex order whatever the runner; -1 when out of memory. */
static double target_mean(const hbl_layer *l, const hbl_parallel *par)
{
    double *longest = hbli_malloc((size_t)(l->n_hexes > 0 ? l->n_hexes : 1), sizeof(double));
    if (!longest) return -1;
    edge_task T = {l, longest};
    hbli_parallel_for(par, (l->n_hexes + TARGET_CHUNK - 1) / TARGET_CHUNK, longest_edges, &T);
    double mean = 0;
    int64_t cnt = 0;
    for (int64_t h = 0; h < l->n_hexes; h++)
        if (longest[h] > 0 && isfinite(longest[h])) {
            mean += longest[h];
            cnt++;
        }
    free(longest);
    return cnt ? mean / (double)cnt : 1.0;
}

/* Where the untangler's targets come from (hbl_untangle_options.target): the positions
 * when the round's placement ended, kept aside because the untangler moves l->xyz.
 * Computed for each hex a cavity takes in rather than held for all (192 bytes per hex,
 * the largest array of the stage's peak; big_mambo_M8_200k: 190 MB). */
typedef struct target_src {
    const hbl_layer *l;
    const double *xyz;     /* placed positions [3 n_nodes] */
    const double *h_v;     /* thickness per surface vertex, or NULL */
    double mean;           /* target_mean at those positions */
    const int64_t *hex_of; /* the untangler's hex k is the layer's hex_of[k]; NULL: k */
} target_src;

static void hex_target(void *user, int64_t k, double diag[24])
{
    const target_src *T = user;
    const hbl_layer *l = T->l;
    const double *h_v = T->h_v;
    int64_t h = T->hex_of ? T->hex_of[k] : k;
    double p[8][3];
    hbli_hex_gather(T->xyz, l->hex_vtx + 8 * h, p);
    double hmx = hex_longest_edge((const double(*)[3])p);
    if (!(hmx > 0) || !isfinite(hmx)) hmx = T->mean;
    double across = 0; /* longest edge across the layer */
    for (int c = 0; c < 4; c++) {
        double e[3];
        hbli_sub3(p[c + 4], p[c], e);
        double n = norm3(e);
        if (n > across && isfinite(n)) across = n;
    }
    for (int c = 0; c < 8; c++) {
        double len[3], mx = 0;
        for (int k2 = 0; k2 < 3; k2++) {
            double e[3];
            hbli_sub3(p[hbli_hex_corner[c][k2 + 1]], p[c], e);
            len[k2] = norm3(e);
            if (len[k2] > mx) mx = len[k2];
        }
        if (!(mx > 0) || !isfinite(mx)) mx = hmx;
        double *r = diag + 3 * c;
        for (int k2 = 0; k2 < 3; k2++) {
            double floor = 0.1 * mx;
            if (h_v && edge_across(c, hbli_hex_corner[c][k2 + 1])) {
                /* (0 at a fold, where a wedge cap gives h = 0: the corner's floor) */
                double thin = fmax(0.1 * across, 0.5 * h_v[l->hex_vtx[8 * h]]);
                if (thin > 0 && thin < floor) floor = thin;
            }
            r[k2] = len[k2] > floor ? len[k2] : floor;
        }
    }
}

/* Untangler bounds (issue 11: untangling and smoothing keep every inner node within the
 * thickness asked of it, so a thinned layer stays thin): each inner node is anchored at its
 * placed position with radius f x h_v, the smallest over the vertices that place it
 * (f = o->node_bound, default 1), where v's thickness h_v was capped below the asked one
 * (proximity, gradation, wedge caps, thinning rounds): such a node ends at most about
 * (1 + f) H from the wall and never crosses the thin part it was kept from. Where nothing
 * capped v the radius is f_free (o->node_bound_free) times larger: with 3, the layer cannot
 * re-inflate there either (the 1e-4 layer in a slab 10 times as thick), but the untangler
 * may move nodes sideways far enough to undo a sheared placement. Measured with 3 against
 * 1 (12/2026): the min SICN of the corpus models that lost it when the bound came back
 * up (gmshbench_component4 0.012 -> 0.10, mambo_S40 0.020 -> 0.08, mambo_M9 0.027 ->
 * 0.08, M6 0.013 -> 0.024, gmshbench_submarine 0.014 -> 0.08), mambo_S1 keeps the 0
 * overlaps the bound gives it (29 without any), but hexme_s05 0.40 -> 0.27 and hexme_n08
 * 0.25 -> 0.15: the untangler's energy, given room, trades the worst corner for the rest.
 * Hence hbl_mesh's second pass with 3 only where the first one is poor, keeping the
 * better state. */
static void node_bounds(const hbl_surface *s, const hbl_layer *l, const double *h,
                        const double *asked, double f, double f_free, double *radius)
{
    int64_t ns = (int64_t)s->nv + s->ne + s->nf;
    for (int64_t i = 0; i < l->n_nodes; i++) radius[i] = i < ns ? 0 : HUGE_VAL;
    for (int32_t v = 0; v < s->nv; v++) {
        double rv = f * h[v] * (h[v] < 0.999 * asked[v] ? 1 : f_free);
        for (int64_t t = 8 * l->disk_off[v]; t < 8 * l->disk_off[v + 1]; t++) {
            int32_t node = l->hex_vtx[t];
            if (node >= ns && rv < radius[node]) radius[node] = rv;
        }
    }
}

/* ---- overlaps: thinning ---------------------------------------------------------------- */

/* Surface vertex whose configuration holds quad q (Q_s id, or n_wall + Q_I id). */
static int32_t quad_vertex(const hbl_layer *l, const int64_t *inner_hex, int32_t q)
{
    if (q < l->n_wall) return l->wall_vtx[4 * (int64_t)q];
    return l->hex_vtx[8 * inner_hex[q - l->n_wall]];
}

/* The hex of every Q_I quad, in the order of layer.c's inner_quads (hexes in order, faces
 * at d1, d2, d3, i.e. at corners 1, 3, 4, when that corner is not a wall node). */
hbl_status hbli_inner_quad_hexes(const hbl_layer *l, int64_t *inner_hex, hbl_diag *d)
{
    int64_t ns = (int64_t)l->nv + l->ne + l->nf, q = 0;
    static const int corner[3] = {1, 3, 4};
    for (int64_t h = 0; h < l->n_hexes; h++)
        for (int j = 0; j < 3; j++)
            if (l->hex_vtx[8 * h + corner[j]] >= ns) {
                if (q >= l->n_inner) break;
                inner_hex[q++] = h;
            }
    if (q != l->n_inner)
        return hbli_fail(d, HBL_ERR_INTERNAL, "layer-count", 0, 0,
                         "%lld inner faces of hexes, the layer lists %lld Q_I quads",
                         (long long)q, (long long)l->n_inner);
    return HBL_OK;
}

/* Halve the thickness at the vertices of overlapping quads (and, with `inverted`, of the
 * hexes left inverted: the untangler could not fit the layer there) and their neighbours. */
static int64_t thin_around(const hbl_surface *s, const hbl_layer *l, const int64_t *inner_hex,
                           int64_t n_pairs, const int32_t *pairs, int64_t n_out,
                           const int32_t *out, uint8_t *node_mark, int inverted, double *scale,
                           uint8_t *mark)
{
    memset(mark, 0, (size_t)s->nv);
    for (int64_t i = 0; i < 2 * n_pairs; i++) mark[quad_vertex(l, inner_hex, pairs[i])] = 1;
    /* a node outside the volume: its hexes stick out of the wall even where no quad pair
     * overlaps (a layer thicker than a slab folds through it); thin at their vertex */
    if (n_out > 0) {
        memset(node_mark, 0, (size_t)l->n_nodes);
        for (int64_t i = 0; i < n_out; i++) node_mark[out[i]] = 1;
        for (int64_t h = 0; h < l->n_hexes; h++)
            for (int c = 1; c < 8; c++)
                if (node_mark[l->hex_vtx[8 * h + c]]) {
                    mark[l->hex_vtx[8 * h]] = 1;
                    break;
                }
    }
    for (int64_t h = 0; inverted && h < l->n_hexes; h++) {
        double p[8][3];
        hbli_hex_gather(l->xyz, l->hex_vtx + 8 * h, p);
        hbl_hex_quality_info qi;
        hbl_hex_quality((const double(*)[3])p, &qi);
        if (!(qi.min_det > 0)) mark[l->hex_vtx[8 * h]] = 1;
    }
    for (int32_t v = 0; v < s->nv; v++)
        if (mark[v] == 1)
            for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++) {
                int32_t w = other_end(s, s->star_edge[k], v);
                if (!mark[w]) mark[w] = 2;
            }
    int64_t n = 0;
    for (int32_t v = 0; v < s->nv; v++)
        if (mark[v]) {
            scale[v] *= 0.5;
            n++;
        }
    return n;
}

/* ---- driver ------------------------------------------------------------------------------ */

void hbl_geometry_result_free(hbl_geometry_result *r)
{
    if (!r) return;
    free(r->overlap);
    free(r->outside);
    free(r->scale);
    memset(r, 0, sizeof *r);
}

/* Overlapping quad pairs and inner nodes outside the volume, into r (both exact, overlap.c). */
/* Work units (hbl_geometry_options.max_work) of a placement round and of a contact check
 * (overlaps and outside nodes) per hex of the layer: their measured time per hex over the
 * untangler's time per hex evaluation (docs/SCALING.md, calibration). */
#define PLACE_WORK_PER_HEX 1
#define CONTACT_WORK_PER_HEX 5
#define CONTACT_SCAN_PER_UNIT 4 /* quads whose boxes a local check scans per work unit */

hbl_status hbli_layer_contacts(const hbl_layer *l, const hbl_parallel *par, int64_t *n_ov,
                               int32_t **ov, int64_t *n_out, int32_t **out, hbli_budget *b,
                               hbl_diag *d)
{
    b->work += CONTACT_WORK_PER_HEX * l->n_hexes;
    *ov = *out = NULL;
    *n_ov = *n_out = 0;
    hbl_status st = hbl_layer_overlaps_parallel(l, par, n_ov, ov, d);
    if (st == HBL_OK) st = hbl_layer_outside_nodes_parallel(l, par, n_out, out, d);
    return st;
}

#ifdef HBL_CHECK_LOCAL_CONTACTS
#include <stdio.h>
static void check_local_contacts(const hbl_layer *l, const hbl_parallel *par, int64_t n_ov,
                                 const int32_t *ov, int64_t n_out, const int32_t *out)
{
    int64_t m_ov = 0, m_out = 0;
    int32_t *fov = NULL, *fout = NULL;
    hbli_budget b = {0};
    if (hbli_layer_contacts(l, par, &m_ov, &fov, &m_out, &fout, &b, NULL) != HBL_OK) abort();
    if (m_ov != n_ov || m_out != n_out ||
        (n_ov && memcmp(ov, fov, (size_t)n_ov * 2 * sizeof(int32_t))) ||
        (n_out && memcmp(out, fout, (size_t)n_out * sizeof(int32_t)))) {
        fprintf(stderr, "local contacts differ: %lld/%lld pairs, %lld/%lld outside\n",
                (long long)n_ov, (long long)m_ov, (long long)n_out, (long long)m_out);
        abort();
    }
    fprintf(stderr, "local contacts checked: %lld pairs, %lld outside\n", (long long)n_ov,
            (long long)n_out);
    free(fov);
    free(fout);
}
#endif

/* The stage's last contact check: the inner nodes' positions then and its lists. The
 * next check tests only the quads and nodes that moved since (hbli_layer_contacts_moved);
 * the pairs and nodes of the last lists that did not move keep their answer. At the start
 * of a call that keeps a caller's clean state (keep_clean) the reference is that state:
 * the kept positions, no contact, and every node placed anew counted as moved. */
typedef struct contact_ref {
    double *xyz;         /* [3 (n_nodes - ns)], NULL: none (the full check runs) */
    const uint8_t *keep; /* while the reference is the caller's state: its keep map */
    int owned;           /* xyz is ours, in block (else the caller's kept positions) */
    double *block;       /* the allocation xyz lies in */
    hbli_contacts last;  /* the last lists (owned) */
} contact_ref;

static void contact_ref_free(contact_ref *c)
{
    if (c->owned) free(c->block);
    free(c->last.ov);
    free(c->last.out);
    memset(c, 0, sizeof *c);
}

hbl_status hbli_layer_contacts_since(const hbl_layer *l, const hbl_parallel *par,
                                     const uint8_t *moved, const hbli_contacts *before,
                                     int64_t *n_ov, int32_t **ov, int64_t *n_out, int32_t **out,
                                     int *full, hbli_budget *b, hbl_diag *d)
{
    int done = 0;
    int64_t tested = 0;
    hbl_status st = hbli_layer_contacts_moved(l, par, moved, before, n_ov, ov, n_out, out,
                                              &tested, &done, d);
    *full = !done;
    if (st != HBL_OK) return st;
    if (!done) return hbli_layer_contacts(l, par, n_ov, ov, n_out, out, b, d);
    b->work += (l->n_inner + l->n_wall) / CONTACT_SCAN_PER_UNIT + CONTACT_WORK_PER_HEX * tested;
#ifdef HBL_CHECK_LOCAL_CONTACTS
    check_local_contacts(l, par, *n_ov, *ov, *n_out, *out);
#endif
    return HBL_OK;
}

/* The reference becomes the state just checked (r's lists); -1 out of memory, which only
 * drops the reference. */
static void contact_ref_set(contact_ref *c, const hbl_layer *l, const hbl_geometry_result *r)
{
    int64_t ns = (int64_t)l->nv + l->ne + l->nf, m = l->n_nodes - ns;
    if (!c->owned) c->xyz = NULL;
    c->keep = NULL;
    if (!c->xyz) {
        c->xyz = c->block = hbli_malloc((size_t)(m > 0 ? m : 1) * 3, sizeof(double));
        c->owned = 1;
    }
    free(c->last.ov);
    free(c->last.out);
    hbli_contacts *t = &c->last;
    t->ov = r->n_overlaps ? hbli_malloc((size_t)r->n_overlaps * 2, sizeof(int32_t)) : NULL;
    t->out = r->n_outside ? hbli_malloc((size_t)r->n_outside, sizeof(int32_t)) : NULL;
    if (!c->xyz || (r->n_overlaps && !t->ov) || (r->n_outside && !t->out)) {
        contact_ref_free(c);
        return;
    }
    memcpy(c->xyz, l->xyz + 3 * ns, (size_t)m * 3 * sizeof(double));
    if (t->ov) memcpy(t->ov, r->overlap, (size_t)r->n_overlaps * 2 * sizeof(int32_t));
    if (t->out) memcpy(t->out, r->outside, (size_t)r->n_outside * sizeof(int32_t));
    t->n_ov = r->n_overlaps;
    t->n_out = r->n_outside;
}

/* The stage's contact check: of what moved since the reference when there is one, else
 * the full check; the reference is then this state. */
static hbl_status layer_contacts(const hbl_layer *l, const hbl_parallel *par,
                                 hbl_geometry_result *r, hbli_budget *b, contact_ref *c,
                                 hbl_diag *d)
{
    free(r->overlap);
    free(r->outside);
    r->overlap = NULL;
    r->outside = NULL;
    r->n_overlaps = r->n_outside = 0;
    int64_t ns = (int64_t)l->nv + l->ne + l->nf;
    hbl_status st;
    uint8_t *moved = c->xyz ? hbli_calloc((size_t)l->n_nodes + 1, 1) : NULL;
    if (moved) {
        int64_t nm = 0;
        for (int64_t i = ns; i < l->n_nodes; i++) {
            moved[i] = (c->keep && !c->keep[i]) ||
                       memcmp(l->xyz + 3 * i, c->xyz + 3 * (i - ns), 3 * sizeof(double)) != 0;
            nm += moved[i];
        }
        /* the positions are not needed past the mask: not held through the check (its
         * peak is the stage's on big layers), a new copy is made after it */
        if (c->owned) free(c->block);
        c->xyz = c->block = NULL;
        c->owned = 0;
        int full = 0;
        st = hbli_layer_contacts_since(l, par, moved, &c->last, &r->n_overlaps, &r->overlap,
                                       &r->n_outside, &r->outside, &full, b, d);
        free(moved);
        hbli_info(d, 3, "contact check: %lld of %lld inner nodes moved since the last one: %s",
                  (long long)nm, (long long)(l->n_nodes - ns), full ? "full" : "what moved");
    } else {
        st = hbli_layer_contacts(l, par, &r->n_overlaps, &r->overlap, &r->n_outside,
                                 &r->outside, b, d);
    }
    if (st == HBL_OK) contact_ref_set(c, l, r);
    return st;
}

static int64_t count_inverted(const hbl_layer *l, const hbl_parallel *par)
{
    return hbli_count_inverted(l->xyz, l->n_hexes, l->hex_vtx, par);
}

/* The untangler's own limits capped by what is left of the stage's budget (NULL: none):
 * its time and its work. Returns 0 when nothing is left. */
static int budget_limit(hbl_untangle_options *u, hbli_budget *b)
{
    if (!b) return 1;
    if (hbli_budget_over(b)) return 0;
    double left = hbli_budget_time_left(b);
    if (left != HUGE_VAL && (!(u->time_limit > 0) || u->time_limit > left)) u->time_limit = left;
    int64_t w = hbli_budget_work_left(b);
    if (w > 0 && (u->max_work <= 0 || u->max_work > w)) u->max_work = w;
    return 1;
}

#define EXTRA_ROUNDS_MAX 8    /* thinning rounds beyond the default retries ... */
#define EXTRA_ROUND_GAIN 0.25 /* ... while each cuts the defects by this fraction */

/* Untangle with the wall fixed. Two phases by default: the inverted hexes alone (cavities
 * grown up to the whole layer if need be), then one bounded pass over the poor ones (two
 * cavity rounds, never the whole layer: a poor hex at a corner that cannot be better
 * would otherwise grow its cavity to everything). Each call gets what is left of the
 * budget b (NULL: none; each call's work is charged to it); the second phase is skipped
 * when nothing is left. */
uint8_t *hbli_flat_fold_vertices(const hbl_surface *s, const double *alpha, int *oom)
{
    *oom = 0;
    if (!alpha) return NULL;
    uint8_t *m = NULL;
    for (int32_t e = 0; e < s->ne; e++) {
        if (!(alpha[e] < HBLI_FOLD_FLAT)) continue;
        if (!m && !(m = hbli_calloc((size_t)s->nv, 1))) {
            *oom = 1;
            return NULL;
        }
        m[s->e_vtx[2 * e]] = m[s->e_vtx[2 * e + 1]] = 2;
    }
    if (!m) return m;
    for (int32_t v = 0; v < s->nv; v++)
        if (m[v] == 2)
            for (int64_t k = s->star_off[v]; k < s->star_off[v + 1]; k++) {
                int32_t w = other_end(s, s->star_edge[k], v);
                if (!m[w]) m[w] = 1;
            }
    return m;
}

/* The layer without the hexes of the vertices in skip (their corner 0), for the untangler:
 * hex corners, layer hex ids and fan marks (fan: NULL or [n_hexes]) copied into *hv, *of
 * and *fm (owned); 0 when none is skipped (the layer's own arrays are used), -1 when out
 * of memory. */
static int64_t hexes_without(const hbl_layer *l, const uint8_t *skip, const uint8_t *fan,
                             int32_t **hv, int64_t **of, uint8_t **fm)
{
    *hv = NULL;
    *of = NULL;
    *fm = NULL;
    if (!skip) return 0;
    int64_t n = 0;
    for (int64_t h = 0; h < l->n_hexes; h++) n += !skip[l->hex_vtx[8 * h]];
    if (n == l->n_hexes) return 0;
    *hv = hbli_malloc((size_t)(n > 0 ? n : 1) * 8, sizeof(int32_t));
    *of = hbli_malloc((size_t)(n > 0 ? n : 1), sizeof(int64_t));
    *fm = fan ? hbli_malloc((size_t)(n > 0 ? n : 1), 1) : NULL;
    if (!*hv || !*of || (fan && !*fm)) {
        free(*hv);
        free(*of);
        free(*fm);
        *hv = NULL;
        *of = NULL;
        *fm = NULL;
        return -1;
    }
    int64_t k = 0;
    for (int64_t h = 0; h < l->n_hexes; h++) {
        if (skip[l->hex_vtx[8 * h]]) continue;
        memcpy(*hv + 8 * k, l->hex_vtx + 8 * h, 8 * sizeof(int32_t));
        (*of)[k] = h;
        if (fan) (*fm)[k] = fan[h];
        k++;
    }
    return n;
}

/* Hexes of fans (NULL when there are none; *oom on failure): those whose wall quad is a
 * corner of a face with more than HBLI_P1_MAX_M sides or with a corner of more than
 * HBLI_P1_MAX_M edges (the vertices that keep the extrusion, decompose.c), marked for
 * the untangler's fan_hexes. */
static uint8_t *fan_hexes(const hbl_surface *s, const hbl_layer *l, int *oom)
{
    *oom = 0;
    uint8_t *ff = NULL;
    for (int32_t f = 0; f < s->nf; f++) {
        int fan = s->f_off[f + 1] - s->f_off[f] > HBLI_P1_MAX_M;
        for (int64_t k = s->f_off[f]; k < s->f_off[f + 1] && !fan; k++) {
            int32_t v = s->f_vtx[k];
            fan = s->star_off[v + 1] - s->star_off[v] > HBLI_P1_MAX_M;
        }
        if (!fan) continue;
        if (!ff && !(ff = hbli_calloc((size_t)s->nf, 1))) {
            *oom = 1;
            return NULL;
        }
        ff[f] = 1;
    }
    if (!ff) return NULL;
    uint8_t *m = hbli_calloc((size_t)(l->n_hexes > 0 ? l->n_hexes : 1), 1);
    if (!m) {
        free(ff);
        *oom = 1;
        return NULL;
    }
    int64_t f0 = (int64_t)s->nv + s->ne, f1 = f0 + s->nf;
    for (int64_t h = 0; h < l->n_hexes; h++)
        for (int c = 0; c < 8; c++) {
            int64_t v = l->hex_vtx[8 * h + c];
            if (v >= f0 && v < f1 && ff[v - f0]) m[h] = 1;
        }
    free(ff);
    return m;
}

static hbl_status untangle_hexes(hbl_layer *l, const uint8_t *fixed, int64_t nh,
                                 const int32_t *hv, const hbl_untangle_options *uo,
                                 int two_phase, hbli_budget *b, hbl_untangle_result *r,
                                 hbl_diag *d);

/* The untangler on the layer, without the hexes of the vertices in skip (NULL: all);
 * uo's targets, if any, are a target_src over the layer's hexes. */
static hbl_status untangle_layer(hbl_layer *l, const uint8_t *fixed, const uint8_t *skip,
                                 const hbl_untangle_options *uo, int two_phase,
                                 hbli_budget *b, hbl_untangle_result *r, hbl_diag *d)
{
    int32_t *hv;
    int64_t *of;
    uint8_t *fm;
    int64_t n = hexes_without(l, skip, uo->fan_hexes, &hv, &of, &fm);
    if (n < 0) return hbli_nomem(d, "layer geometry");
    hbl_untangle_options o = *uo;
    target_src sub;
    if (fm) o.fan_hexes = fm;
    if (of && o.target) {
        sub = *(const target_src *)o.target_user;
        sub.hex_of = of;
        o.target_user = &sub;
    }
    hbl_status st = n == 0 && !hv
                        ? untangle_hexes(l, fixed, l->n_hexes, l->hex_vtx, &o, two_phase, b, r, d)
                        : untangle_hexes(l, fixed, n, hv, &o, two_phase, b, r, d);
    free(hv);
    free(of);
    free(fm);
    return st;
}

static hbl_status untangle_hexes(hbl_layer *l, const uint8_t *fixed, int64_t nh,
                                 const int32_t *hv, const hbl_untangle_options *uo,
                                 int two_phase, hbli_budget *bg, hbl_untangle_result *r,
                                 hbl_diag *d)
{
    memset(r, 0, sizeof *r);
    hbl_untangle_options a = *uo, b = *uo;
    a.no_grow_unsolved = b.no_grow_unsolved = 1; /* see hbl_untangle_options */
    if (!budget_limit(&a, bg)) {
        r->budget_hit = 1;
        r->inverted_before = r->inverted_after = count_inverted(l, &uo->parallel);
        return HBL_ERR_BUDGET;
    }
    if (!two_phase) {
        hbl_status s1 = hbl_untangle(l->n_nodes, l->xyz, fixed, nh, hv, NULL, &a, r, d);
        if (bg) bg->work += r->work;
        return s1;
    }
    a.sj_threshold = 0;
    b.max_rounds = 2;
    b.whole_fraction = 1;
    hbl_status st = hbl_untangle(l->n_nodes, l->xyz, fixed, nh, hv, NULL, &a, r, d);
    if (bg) bg->work += r->work;
    if (st != HBL_OK) return st;
    if (!budget_limit(&b, bg)) {
        r->budget_hit = 1;
        return HBL_OK; /* nothing inverted is left: only the smoothing pass is skipped */
    }
    hbl_untangle_result rb;
    st = hbl_untangle(l->n_nodes, l->xyz, fixed, nh, hv, NULL, &b, &rb, d);
    if (bg) bg->work += rb.work;
    r->work += rb.work;
    r->inverted_after = rb.inverted_after;
    r->inverted_locked = rb.inverted_locked;
    r->min_sj_after = rb.min_sj_after;
    r->n_problems += rb.n_problems;
    if (rb.max_free > r->max_free) r->max_free = rb.max_free;
    r->rounds += rb.rounds;
    r->whole_mesh |= rb.whole_mesh;
    r->budget_hit |= rb.budget_hit;
    r->outer_iterations += rb.outer_iterations;
    r->inner_iterations += rb.inner_iterations;
    r->evaluations += rb.evaluations;
    r->seconds += rb.seconds;
    return st;
}

/* Some hex the untangler would work on (1), none (0), -1 out of memory: the seeds of
 * both phases (the second's threshold is the larger; without two phases it is the one
 * threshold) over the hexes untangle_layer passes (those of folded vertices left out). */
static int untangle_work(const hbl_layer *l, const uint8_t *fixed, const uint8_t *skip,
                         const hbl_untangle_options *uo)
{
    int32_t *hv;
    int64_t *of;
    uint8_t *fm;
    int64_t n = hexes_without(l, skip, uo->fan_hexes, &hv, &of, &fm);
    if (n < 0) return -1;
    /* (phase one's threshold is 0: its seeds are among those of the threshold) */
    double thr = uo->sj_threshold;
    int w = n == 0 && !hv ? hbli_untangle_has_work(l->n_nodes, l->xyz, fixed, l->n_hexes,
                                                    l->hex_vtx, uo->fan_hexes, thr,
                                                    &uo->parallel)
                          : hbli_untangle_has_work(l->n_nodes, l->xyz, fixed, n, hv, fm, thr,
                                                   &uo->parallel);
    free(hv);
    free(of);
    free(fm);
    return w;
}

/* The best positions seen over the rounds, by a fixed rule: fewest defects (inverted
 * hexes + overlapping quad pairs + nodes outside the volume: each makes the layer
 * unusable), then fewest inverted hexes, then the highest minimum SICN (the first state
 * wins ties). Kept with the thickness scale and the overlaps they had. Inverted hexes
 * first (the rule before 12/2026) kept hexme_n13's round with 0 inverted and 58
 * overlapping pairs over the next one with 14 inverted and none, which the degradation
 * then repaired to 0 and 0; mambo_S26 likewise ends with 0 and 0 instead of 0 and 2. */
typedef struct best_state {
    int round;            /* 0: none yet */
    int64_t inverted, n_overlaps, n_outside;
    double min_sicn;
    double *xyz;          /* inner nodes only */
    double *scale;
    int32_t *overlap;
    int32_t *outside;     /* the nodes outside the volume at these positions */
    int outside_known;    /* 0: not listed (a caller without the checks) */
    hbl_untangle_result untangle;
    const hbl_parallel *par; /* the quality figures' runner */
} best_state;

static int best_consider(best_state *b, const hbl_layer *l, int64_t ns, const double *scale,
                         int32_t nv, int64_t n_overlaps, const int32_t *overlap,
                         int64_t n_outside, const int32_t *outside,
                         const hbl_untangle_result *ur, int round)
{
    hbl_mesh_quality q;
    hbl_mesh_hex_quality_parallel(l->xyz, l->n_hexes, l->hex_vtx, b->par, &q);
    double ms = isfinite(q.min_sicn) ? q.min_sicn : -HUGE_VAL;
    if (b->round) {
        int64_t da = q.n_inverted + n_overlaps + n_outside;
        int64_t db = b->inverted + b->n_overlaps + b->n_outside;
        if (da != db) {
            if (da > db) return 0;
        } else if (q.n_inverted != b->inverted) {
            if (q.n_inverted > b->inverted) return 0;
        } else if (!(ms > b->min_sicn)) {
            return 0;
        }
    }
    int32_t *ov = NULL;
    if (n_overlaps > 0) {
        ov = hbli_malloc((size_t)n_overlaps * 2, sizeof(int32_t));
        if (!ov) return -1;
        memcpy(ov, overlap, (size_t)n_overlaps * 2 * sizeof(int32_t));
    }
    int32_t *out = NULL;
    if (outside && n_outside > 0) {
        out = hbli_malloc((size_t)n_outside, sizeof(int32_t));
        if (!out) {
            free(ov);
            return -1;
        }
        memcpy(out, outside, (size_t)n_outside * sizeof(int32_t));
    }
    free(b->overlap);
    b->overlap = ov;
    free(b->outside);
    b->outside = out;
    b->outside_known = outside != NULL || n_outside == 0;
    b->round = round;
    b->inverted = q.n_inverted;
    b->n_overlaps = n_overlaps;
    b->n_outside = n_outside;
    b->min_sicn = ms;
    memcpy(b->xyz, l->xyz + 3 * ns, (size_t)(l->n_nodes - ns) * 3 * sizeof(double));
    memcpy(b->scale, scale, (size_t)nv * sizeof(double));
    if (ur) b->untangle = *ur;
    else memset(&b->untangle, 0, sizeof b->untangle);
    return 1;
}

double hbli_geometry_budget(const hbl_geometry_options *o, double t_start, hbli_budget *b)
{
    double tg = o ? o->time_geometry : 0;
    int64_t mw = o ? o->max_work : 0;
    double budget = tg == 0 ? HBL_GEOMETRY_WALL_CAP : tg < 0 || !isfinite(tg) ? HUGE_VAL : tg;
    memset(b, 0, sizeof *b);
    b->deadline = isfinite(budget) ? t_start + budget : 0;
    b->work_end = mw > 0 ? mw : mw < 0 || tg != 0 ? 0 : HBL_GEOMETRY_DEFAULT_WORK;
    return budget;
}

int hbli_geometry_give(hbl_geometry_options *go, hbli_budget *b)
{
    if (hbli_budget_over(b)) return 0;
    double left = hbli_budget_time_left(b);
    int64_t w = hbli_budget_work_left(b);
    go->time_geometry = left == HUGE_VAL ? -1 : left > 1e-6 ? left : 1e-6;
    go->max_work = w < 0 ? -1 : w > 0 ? w : 1;
    return 1;
}

void hbli_geometry_charge(hbli_budget *b, const hbl_geometry_result *g)
{
    b->work += g->work;
    b->wall_hit |= g->wall_cap_hit;
}

hbl_status hbl_layer_geometry(const hbl_surface *s, hbl_layer *l,
                              const hbl_geometry_options *o, hbl_geometry_result *r,
                              hbl_diag *d)
{
    if (r) memset(r, 0, sizeof *r);
    if (!s || !l || !r || !l->xyz || l->nv != s->nv || l->ne != s->ne || l->nf != s->nf)
        return hbli_fail(d, HBL_ERR_USAGE, "bad-argument", 0, 0,
                         "hbl_layer_geometry: missing argument or layer of another surface");
    double t_start = hbli_now();
    double H = o && o->thickness > 0 ? o->thickness : 0;
    double ratio = o && o->thickness_ratio > 0 ? o->thickness_ratio : 0.5;
    int retries = !o || o->max_retries == 0 ? 4 : o->max_retries < 0 ? 0 : o->max_retries;
    int do_untangle = !o || !o->no_untangle, do_overlaps = !o || !o->no_overlaps;
    int thin_overlaps = !o || !o->no_overlap_thinning;
    /* by default a budget in work (the same layer on any machine, load and thread count)
     * under a wall-clock safety cap; a time_geometry of the caller's is a wall budget */
    hbli_budget bud;
    double budget = hbli_geometry_budget(o, t_start, &bud);
    r->time_budget = budget;
    r->work_budget = bud.work_end;
    hbl_untangle_options uo;
    if (o && o->untangle) uo = *o->untangle;
    else hbl_untangle_default_options(&uo);
    if (o && !uo.parallel.run && uo.parallel.threads <= 1) uo.parallel = o->parallel;
    int two_phase = !(o && o->untangle);

    int64_t ns = (int64_t)s->nv + s->ne + s->nf;
    size_t nvs = (size_t)(s->nv > 0 ? s->nv : 1), nin = (size_t)(l->n_nodes - ns + 1);
    double *base = hbli_malloc(nvs, sizeof(double));
    double *asked = hbli_malloc(nvs, sizeof(double));
    double *scale = hbli_malloc(nvs, sizeof(double));
    double *prev_scale = hbli_malloc(nvs, sizeof(double));
    double *h = hbli_malloc(nvs, sizeof(double));
    uint8_t *mark = hbli_malloc(nvs, 1);
    uint8_t *node_mark = hbli_malloc((size_t)l->n_nodes, 1);
    uint8_t *ruled = hbli_malloc(nvs, 1);
    uint8_t *fixed = hbli_malloc((size_t)l->n_nodes, 1);
    int64_t *inner_hex = hbli_malloc((size_t)l->n_inner, sizeof(int64_t));
    best_state best;
    memset(&best, 0, sizeof best);
    /* the stage's own loops (contacts, quality figures) through the options' runner */
    const hbl_parallel *gp = o ? &o->parallel : NULL;
    best.par = gp;
    best.xyz = hbli_malloc(nin * 3, sizeof(double));
    best.scale = hbli_malloc(nvs, sizeof(double));
    const uint8_t *keep = o ? o->keep_nodes : NULL;
    double *kept = keep ? hbli_malloc(nin * 3, sizeof(double)) : NULL;
    hbl_status st = HBL_OK;
    if (!base || !asked || !scale || !prev_scale || !h || !mark || !node_mark || !ruled ||
        !fixed ||
        !inner_hex || !best.xyz || !best.scale || (keep && !kept))
        st = hbli_nomem(d, "layer geometry");
    double bound_f = !o || o->node_bound == 0 ? 1.0 : o->node_bound;
    /* Without the caller's angles, compute them: a direct caller (a bench, a host code
     * that placed its own valences) must not spend the whole budget untangling flat folds. */
    hbl_ideal own_angles;
    memset(&own_angles, 0, sizeof own_angles);
    const double *edge_alpha = o ? o->edge_alpha : NULL;
    if (!edge_alpha && st == HBL_OK) {
        st = hbl_ideal_compute(s, &own_angles, d);
        edge_alpha = own_angles.alpha;
    }
    int oom = 0;
    uint8_t *folded = st == HBL_OK ? hbli_flat_fold_vertices(s, edge_alpha, &oom) : NULL;
    hbl_ideal_free(&own_angles);
    if (oom && st == HBL_OK) st = hbli_nomem(d, "layer geometry");
    /* the caller's own untangle options keep their fan marks (or none) */
    uint8_t *fans = st == HBL_OK && !(o && o->untangle) ? fan_hexes(s, l, &oom) : NULL;
    if (oom && st == HBL_OK) st = hbli_nomem(d, "layer geometry");
    if (fans) uo.fan_hexes = fans;
    uo.ref_diagonal = 1;
    if (st == HBL_OK && kept)
        memcpy(kept, l->xyz + 3 * ns, (size_t)(l->n_nodes - ns) * 3 * sizeof(double));
    contact_ref cref;
    memset(&cref, 0, sizeof cref);
    if (kept && o->keep_clean) { /* the caller's clean state: no contact, kept positions */
        cref.xyz = kept;
        cref.keep = keep;
    }
    if (st == HBL_OK) st = hbli_inner_quad_hexes(l, inner_hex, d);
    if (st == HBL_OK) st = base_thickness(s, o, H, ratio, base, r, d);
    if (st == HBL_OK) {
        hbli_asked_thickness(s, H, ratio, asked);
        for (int32_t v = 0; v < s->nv; v++) {
            double f = o && o->thickness_scale ? o->thickness_scale[v] : 1;
            scale[v] = f > 0 && f <= 1 ? f : 1;
        }
        for (int64_t i = 0; i < l->n_nodes; i++) fixed[i] = i < ns;
    }
    int pre_thinning = 1;
    int64_t w_untangle = 0; /* of bud.work (for the log) */
    int64_t last_placed_bad = INT64_MAX, prev_defects = -1, untangled_defects = -1;
    int extra_rounds = 0;
    for (int round = 0; st == HBL_OK && round <= retries; round++) {
        if (round > 0 && hbli_budget_over(&bud)) {
            r->budget_hit = 1;
            break;
        }
        double t0 = hbli_now();
        for (int32_t v = 0; v < s->nv; v++) h[v] = base[v] * scale[v];
        st = place_nodes(s, l, h, o && o->sphere_layout, ruled, gp, d);
        bud.work += PLACE_WORK_PER_HEX * l->n_hexes;
        if (st == HBL_OK && o && o->laplace_irregular) st = smooth_irregular(s, l, ruled, d);
        if (st != HBL_OK) break;
        if (kept) /* the caller's positions of the nodes it keeps */
            for (int64_t i = ns; i < l->n_nodes; i++)
                if (keep[i]) memcpy(l->xyz + 3 * i, kept + 3 * (i - ns), 3 * sizeof(double));
        if (round == 0) {
            r->inverted_placed = count_inverted(l, gp);
            if (o && o->short_fraction > 0 && o->short_share > 0 && o->short_share < 1 &&
                (double)r->inverted_placed >= o->short_fraction * (double)l->n_hexes &&
                (bud.deadline > 0 || bud.work_end > 0)) {
                /* the share of a work budget, or of a wall budget; a safety cap stays */
                if (bud.work_end > 0) {
                    bud.work_end = (int64_t)(o->short_share * (double)bud.work_end) + 1;
                    r->work_budget = bud.work_end;
                } else {
                    bud.deadline = t_start + o->short_share * budget;
                    r->time_budget = o->short_share * budget;
                }
                r->shortened = 1;
            }
        }
        double t1 = hbli_now();
        r->t_place += t1 - t0;
        r->rounds = round + 1;
        free(r->overlap);
        r->overlap = NULL;
        r->n_overlaps = 0;
        if (round < retries && pre_thinning) {
            /* overlaps and inverted hexes of the placement are thinned before any
             * untangling: an untangler asked to fit a layer that is too thick works hard
             * and may fail (inverted hexes are counted as pairs, so they weigh like them) */
            if (do_overlaps) st = layer_contacts(l, gp, r, &bud, &cref, d);
            r->t_overlap += hbli_now() - t1;
            if (st != HBL_OK) break;
            int64_t bad =
                (thin_overlaps ? r->n_overlaps + r->n_outside : 0) + count_inverted(l, gp);
            if (best_consider(&best, l, ns, scale, s->nv, r->n_overlaps, r->overlap,
                              r->n_outside, do_overlaps ? r->outside : NULL, NULL,
                              round + 1) < 0) {
                st = hbli_nomem(d, "layer geometry");
                break;
            }
            /* thinning that did not reduce them will not: they come from the configuration
             * (e.g. irregular valences), the untangler is tried instead */
            if (bad && bad >= last_placed_bad) {
                /* back to the previous thicknesses, placed again, then untangled */
                memcpy(scale, prev_scale, (size_t)s->nv * sizeof(double));
                pre_thinning = 0;
                continue;
            }
            last_placed_bad = bad;
            prev_defects = bad;
            if (bad) {
                memcpy(prev_scale, scale, (size_t)s->nv * sizeof(double));
                int64_t thinned = thin_around(s, l, inner_hex, thin_overlaps ? r->n_overlaps : 0,
                                              r->overlap, thin_overlaps ? r->n_outside : 0,
                                              r->outside, node_mark, 1, scale, mark);
                hbli_info(d, 1, "geometry round %d: placement has %lld overlapping quad pairs, "
                          "%lld nodes outside the volume and %lld inverted hexes, thickness "
                          "halved at %lld vertices",
                          round + 1, (long long)r->n_overlaps, (long long)r->n_outside,
                          (long long)count_inverted(l, gp), (long long)thinned);
                continue;
            }
        }
        double t2 = hbli_now();
        int64_t inverted = 0;
        int cut = 0;
        if (do_untangle) {
            /* targets and bounds live only while the untangler runs: the contact checks
             * after it need the memory more (the peak of the stage on big layers) */
            /* (none at all when no hex needs work: the untangler then reads neither) */
            int work = untangle_work(l, fixed, folded, &uo);
            if (work < 0) {
                st = hbli_nomem(d, "layer geometry");
                break;
            }
            /* a placement the last check did not see (back to the previous thicknesses)
             * is checked first, for what moved: the reference is then these positions, so
             * the placed copy below can stand for it through the untangler */
            if (work && do_overlaps && cref.owned && cref.xyz &&
                memcmp(l->xyz + 3 * ns, cref.xyz,
                       (size_t)(l->n_nodes - ns) * 3 * sizeof(double)) != 0) {
                double tc = hbli_now();
                st = layer_contacts(l, gp, r, &bud, &cref, d);
                r->t_overlap += hbli_now() - tc;
                if (st != HBL_OK) break;
            }
            r->untangled_rounds += work;
            /* the targets from the placed positions, computed per hex when a cavity
             * takes it in; the same positions anchor the bounds */
            double *placed =
                work ? hbli_malloc((size_t)l->n_nodes * 3, sizeof(double)) : NULL;
            double *bound_radius =
                work && bound_f > 0 ? hbli_malloc((size_t)l->n_nodes, sizeof(double)) : NULL;
            double mean = work ? target_mean(l, gp) : 0;
            if (work && (!placed || mean < 0 || (bound_f > 0 && !bound_radius))) {
                free(placed);
                free(bound_radius);
                st = hbli_nomem(d, "layer geometry");
                break;
            }
            target_src ts = {l, placed, h, mean, NULL};
            int adopted = 0;
            if (work) {
                memcpy(placed, l->xyz, (size_t)l->n_nodes * 3 * sizeof(double));
                uo.target = hex_target;
                uo.target_user = &ts;
                /* the contact reference is not held beside the untangler either: it is
                 * these very positions (the check above), so the placed copy serves as
                 * the reference afterwards */
                if (cref.owned && cref.xyz) {
                    free(cref.block);
                    cref.xyz = cref.block = NULL;
                    adopted = 1;
                }
            }
            if (work && bound_f > 0) {
                node_bounds(s, l, h, asked, bound_f,
                            o && o->node_bound_free > 0 ? o->node_bound_free : 1,
                            bound_radius);
                uo.anchor = placed;
                uo.radius = bound_radius;
            }
            hbl_diag ud = {0};
            ud.log = d ? d->log : NULL;
            ud.log_user = d ? d->log_user : NULL;
            int64_t w0 = bud.work;
            hbl_status us = untangle_layer(l, fixed, folded, &uo, two_phase, &bud,
                                           &r->untangle, &ud);
            w_untangle += bud.work - w0;
            if (adopted) {
                cref.block = placed;
                cref.xyz = placed + 3 * ns;
            } else {
                free(placed);
            }
            free(bound_radius);
            uo.target = NULL;
            uo.target_user = NULL;
            if (bound_f > 0) uo.anchor = uo.radius = NULL; /* (freed) */
            if (us == HBL_ERR_NOMEM || us == HBL_ERR_USAGE || us == HBL_ERR_INPUT) {
                if (d && d->status == HBL_OK) *d = ud;
                st = us;
                break;
            }
            inverted = r->untangle.inverted_after;
            /* the untangler's own time_limit is not the stage's budget */
            cut = r->untangle.budget_hit &&
                  (hbli_budget_over(&bud) || (bud.deadline > 0 && hbli_now() >= bud.deadline - 1e-3));
            if (us != HBL_OK)
                hbli_info(d, 1, "geometry round %d: %lld hexes left inverted (%s)", round + 1,
                          (long long)inverted, ud.message);
        } else {
            inverted = count_inverted(l, gp);
        }
        double t3 = hbli_now();
        r->t_untangle += t3 - t2;
        if (do_overlaps) {
            st = layer_contacts(l, gp, r, &bud, &cref, d);
            r->t_overlap += hbli_now() - t3;
            if (st != HBL_OK) break;
        }
        if (best_consider(&best, l, ns, scale, s->nv, r->n_overlaps, r->overlap, r->n_outside,
                          do_overlaps ? r->outside : NULL, do_untangle ? &r->untangle : NULL,
                          round + 1) < 0) {
            st = hbli_nomem(d, "layer geometry");
            break;
        }
        if (cut) {
            r->budget_hit = 1;
            break;
        }
        /* rounds beyond the default retries while each still cuts the defects by a
         * quarter: a layer that was thinning its way out of them is not left halfway
         * (gmshbench_laufrad's chord-free pass: 3529 overlapping pairs after placement, 31
         * left when the 5 rounds ended, each round still removing about half) */
        int64_t defects = (thin_overlaps ? r->n_overlaps + r->n_outside : 0) + inverted;
        if (round == retries && extra_rounds < EXTRA_ROUNDS_MAX && (!o || o->max_retries == 0) &&
            defects > 0 && prev_defects > 0 &&
            (double)defects <= (1 - EXTRA_ROUND_GAIN) * (double)prev_defects) {
            retries++;
            extra_rounds++;
        }
        prev_defects = defects;
        /* two untangled rounds in a row, the second after thinning, with no fewer defects:
         * more thinning does not help there, the configuration is at fault (the
         * degradation's work). hexme_n13's passes repeated the same 6 inverted hexes
         * through 5 rounds, each of them degradation rounds too. */
        int stalled = do_untangle && defects > 0 && untangled_defects >= 0 &&
                      defects >= untangled_defects;
        untangled_defects = defects;
        if (((r->n_overlaps + r->n_outside == 0 || !thin_overlaps) && inverted == 0) ||
            round == retries || !do_untangle || (inverted > 0 && o && o->trial) || stalled)
            break;
        int64_t thinned = thin_around(s, l, inner_hex, thin_overlaps ? r->n_overlaps : 0,
                                      r->overlap, thin_overlaps ? r->n_outside : 0, r->outside,
                                      node_mark, 1, scale, mark);
        hbli_info(d, 1, "geometry round %d: %lld overlapping quad pairs, %lld nodes outside the "
                  "volume, %lld inverted hexes, thickness halved at %lld vertices", round + 1,
                  (long long)r->n_overlaps, (long long)r->n_outside, (long long)inverted,
                  (long long)thinned);
    }
    if (st == HBL_OK && best.round) {
        /* the best state seen, which is the last one unless a later round did worse */
        memcpy(l->xyz + 3 * ns, best.xyz, (size_t)(l->n_nodes - ns) * 3 * sizeof(double));
        free(r->overlap);
        r->overlap = best.overlap;
        best.overlap = NULL;
        r->n_overlaps = best.n_overlaps;
        free(r->outside); /* the list kept with the state (the same positions) */
        r->outside = NULL;
        r->n_outside = 0;
        if (do_overlaps && best.outside_known) {
            r->outside = best.outside;
            r->n_outside = best.outside ? best.n_outside : 0;
            best.outside = NULL;
        } else if (do_overlaps) {
            st = hbl_layer_outside_nodes_parallel(l, gp, &r->n_outside, &r->outside, d);
        }
        if (best.untangle.seconds > 0 || best.untangle.n_problems > 0) r->untangle = best.untangle;
        r->best_round = best.round;
        r->scale = best.scale;
        best.scale = NULL;
    } else if (st == HBL_OK) {
        r->scale = scale; /* no state evaluated: the positions are the last placement's */
        scale = NULL;
    }
    if (st == HBL_OK) {
        for (int32_t v = 0; v < s->nv; v++) r->n_thinned += r->scale[v] < 1;
        r->frac_full_thickness = full_fraction(s->nv, asked, base, r->scale);
        hbl_mesh_hex_quality_parallel(l->xyz, l->n_hexes, l->hex_vtx, gp, &r->quality);
        if (r->budget_hit && bud.wall_hit)
            hbli_warn(d, "layer geometry: the wall-clock safety cap of %.3g s ended the stage "
                      "after %d round%s, before its work budget: this layer depends on the "
                      "machine's speed and load; the best state seen is kept (round %d: %lld "
                      "inverted hexes, %lld overlapping quad pairs)",
                      budget, r->rounds, r->rounds == 1 ? "" : "s", r->best_round,
                      (long long)r->quality.n_inverted, (long long)r->n_overlaps);
        else if (r->budget_hit && bud.work_end > 0)
            hbli_warn(d, "layer geometry: the work budget of %lld units ended the stage after "
                      "%d round%s; the best state seen is kept (round %d: %lld inverted hexes, "
                      "%lld overlapping quad pairs)",
                      (long long)bud.work_end, r->rounds, r->rounds == 1 ? "" : "s",
                      r->best_round, (long long)r->quality.n_inverted, (long long)r->n_overlaps);
        else if (r->budget_hit)
            hbli_warn(d, "layer geometry: the time budget of %.3g s ended the stage after %d "
                      "round%s; the best state seen is kept (round %d: %lld inverted hexes, "
                      "%lld overlapping quad pairs)",
                      budget, r->rounds, r->rounds == 1 ? "" : "s", r->best_round,
                      (long long)r->quality.n_inverted, (long long)r->n_overlaps);
        if (r->n_overlaps)
            hbli_warn(d, "layer geometry: %lld overlapping quad pairs remain after %d rounds",
                      (long long)r->n_overlaps, r->rounds);
        if (r->quality.n_inverted)
            hbli_warn(d, "layer geometry: %lld hexes remain inverted",
                      (long long)r->quality.n_inverted);
    }
    r->work = bud.work;
    r->wall_cap_hit = bud.wall_hit;
    hbli_info(d, 2, "layer geometry: %lld work units (of %lld; 0: no work budget) in %.3f s, "
              "%lld of them untangling (%.3f s); placement %.3f s, contact checks %.3f s, %d "
              "rounds, %lld hexes",
              (long long)bud.work, (long long)bud.work_end, hbli_now() - t_start,
              (long long)w_untangle, r->t_untangle, r->t_place, r->t_overlap, r->rounds,
              (long long)l->n_hexes);
    r->seconds = hbli_now() - t_start;
    free(base);
    free(asked);
    free(scale);
    free(prev_scale);
    free(h);
    free(mark);
    free(node_mark);
    free(ruled);
    free(fixed);
    contact_ref_free(&cref);
    free(inner_hex);
    free(folded);
    free(fans);
    free(best.xyz);
    free(best.scale);
    free(best.overlap);
    free(best.outside);
    free(kept);
    return st;
}
