/*
 * hbl_internal.h -- declarations shared between the library's own files. Never installed.
 * Cross-file internal names start with hbli_; everything else in a .c file is static.
 */
#ifndef HBL_INTERNAL_H
#define HBL_INTERNAL_H

#include "hexbl.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if defined(__GNUC__) || defined(__clang__)
#define HBLI_PRINTF(a, b) __attribute__((format(printf, a, b)))
#else
#define HBLI_PRINTF(a, b)
#endif

#define HBL_PI 3.14159265358979323846

/* ---- diagnostics (core.c) ----------------------------------------------------------- */

/* Record an error (only the first one is kept) and return its status, so that a caller
 * can write `return hbli_fail(d, HBL_ERR_INPUT, "open-edge", line, elem, "...", ...)`.
 * d may be NULL. line/element: 0 when unknown. */
hbl_status hbli_fail(hbl_diag *d, hbl_status st, const char *kind, int64_t line,
                     int64_t element, const char *fmt, ...) HBLI_PRINTF(6, 7);

/* Send one warning line to the log callback (if any) and count it. */
void hbli_warn(hbl_diag *d, const char *fmt, ...) HBLI_PRINTF(2, 3);
/* Info (level 1) or progress (level 2) line to the log callback, not counted. */
void hbli_info(hbl_diag *d, int level, const char *fmt, ...) HBLI_PRINTF(3, 4);

/* Shorthand for allocation failures. */
hbl_status hbli_nomem(hbl_diag *d, const char *what);

/* parallel.c: fn(user, i) for i in [0, n) through p's runner (NULL or 1 thread: in order,
 * on the caller's thread). hbli_diag_share: a diag for tasks that forwards their log lines
 * to parent's log one at a time (a lock), or NULL when out of memory; freed by
 * hbli_diag_share_free. */
void hbli_parallel_for(const hbl_parallel *p, int64_t n, hbl_task_fn fn, void *user);
/* p would run tasks concurrently: a host runner, or more than one thread. */
int hbli_parallel_active(const hbl_parallel *p);
typedef struct hbli_diag_share hbli_diag_share;
hbli_diag_share *hbli_diag_share_new(hbl_diag *parent);
void hbli_diag_share_child(hbli_diag_share *sh, hbl_diag *child);
void hbli_diag_share_free(hbli_diag_share *sh);
/* io.c: a new temporary file "<folder of path>/.hbl<pid>_<n>.tmp" open for writing in *f
 * (its name in *tmp, to free). */
hbl_status hbli_tmp_create(const char *path, FILE **f, char **tmp, hbl_diag *d);
/* io.c: the whole regular file path in *data (NUL-terminated, *size bytes, to free);
 * anything but a regular file is refused ("not-a-file"), at most its size is read. */
hbl_status hbli_load_file(const char *path, char **data, size_t *size, hbl_diag *d);

/* Overflow-checked allocation helpers: NULL on overflow or failure. n may be 0 (then a
 * non-NULL 1-byte block is returned so that callers can treat NULL as failure). */
void *hbli_malloc(size_t n, size_t size);
void *hbli_calloc(size_t n, size_t size);
void *hbli_realloc(void *p, size_t n, size_t size);

/* Monotonic wall clock in seconds. */
double hbli_now(void);

/* A stage's budget (issue 13): a count of work units and / or a wall-clock deadline. A
 * work budget ends at the same point of the work on any machine, load and thread count;
 * a wall deadline beside it is only its safety cap (when that fires the outcome depends
 * on the machine: wall_hit says so). */
typedef struct hbli_budget {
    int64_t work;      /* units counted so far */
    int64_t work_end;  /* the budget ends when work reaches it; 0: no work limit */
    double deadline;   /* hbli_now() time it ends at; 0: none */
    int wall_hit;      /* the deadline ended it while a work limit was set */
} hbli_budget;
/* 1 when the budget has ended (and wall_hit set if the deadline ended a work budget). */
int hbli_budget_over(hbli_budget *b);
/* Work left: -1 with no work limit, else >= 0. */
int64_t hbli_budget_work_left(const hbli_budget *b);
/* Seconds left before the deadline: HUGE_VAL with none (may be <= 0). */
double hbli_budget_time_left(const hbli_budget *b);

/* ---- small vector algebra on double[3] (inline: used in every geometric loop) ---------- */

static inline void hbli_sub3(const double *a, const double *b, double *r)
{
    r[0] = a[0] - b[0];
    r[1] = a[1] - b[1];
    r[2] = a[2] - b[2];
}

static inline void hbli_cross3(const double *a, const double *b, double *r)
{
    r[0] = a[1] * b[2] - a[2] * b[1];
    r[1] = a[2] * b[0] - a[0] * b[2];
    r[2] = a[0] * b[1] - a[1] * b[0];
}

static inline double hbli_dot3(const double *a, const double *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* Four node ids in increasing order (insertion sort): the key of a hex face. */
static inline void hbli_sort4(int32_t *a)
{
    for (int i = 1; i < 4; i++)
        for (int j = i; j > 0 && a[j - 1] > a[j]; j--) {
            int32_t t = a[j];
            a[j] = a[j - 1];
            a[j - 1] = t;
        }
}

/* ---- growable arrays ---------------------------------------------------------------- */

/* Grow *p (of element size `size`, current capacity *cap) to hold at least `need`
 * elements, doubling. Returns 0 on success, -1 on failure (then *p is unchanged). */
int hbli_grow(void **p, int64_t *cap, int64_t need, size_t size);

/* ---- number parsing (locale-independent, core.c) ------------------------------------ */

/* Parse a double from [s, end) as C's strtod would in the "C" locale, without depending
 * on LC_NUMERIC. Returns the number of characters consumed, 0 if none. */
size_t hbli_parse_double(const char *s, const char *end, double *out);

/* ---- readers and writers (io_*.c), dispatched by io.c ------------------------------- */

/* Readers parse the whole buffer data[0..size) (data[size] is a NUL) into an empty soup.
 * name is the file name used in messages. On failure the soup may hold partial data;
 * io.c frees it. Every count in a header is checked against the bytes that remain before
 * anything is allocated for it. */
hbl_status hbli_read_msh(const char *data, size_t size, const char *name, hbl_soup *out,
                         hbl_diag *d);
hbl_status hbli_read_obj(const char *data, size_t size, const char *name, hbl_soup *out,
                         hbl_diag *d);
hbl_status hbli_read_off(const char *data, size_t size, const char *name, hbl_soup *out,
                         hbl_diag *d);
hbl_status hbli_read_medit(const char *data, size_t size, const char *name, hbl_soup *out,
                           hbl_diag *d);
hbl_status hbli_read_vtk(const char *data, size_t size, const char *name, hbl_soup *out,
                         hbl_diag *d);

/* Shared scanning and soup-building helpers of the readers (io_common.c).
 *
 * hbli_scan walks a NUL-terminated buffer in place (no line copies, no per-token
 * allocation) and tracks the 1-based line of its position. Token functions return
 * HBLI_TOK_OK, HBLI_TOK_END (no token before the end of the data) or HBLI_TOK_BAD (the
 * token at s->p is not what was asked for; p is left on it so the message can quote it). */
enum { HBLI_TOK_OK = 0, HBLI_TOK_END = -1, HBLI_TOK_BAD = -2 };

typedef struct hbli_scan {
    const char *p, *end; /* current position and end of data */
    const char *name;    /* file name for messages */
    int64_t line;        /* 1-based line of p */
    hbl_diag *d;
} hbli_scan;

void hbli_scan_init(hbli_scan *s, const char *data, size_t size, const char *name,
                    hbl_diag *d);
/* Skip blanks and newlines; 1 if a token follows, 0 at the end of the data. */
int hbli_scan_skip(hbli_scan *s);
/* Skip blanks on the current line only; 1 if a token follows on this line. */
int hbli_scan_skip_inline(hbli_scan *s);
/* Move past the next newline (or to the end). */
void hbli_scan_next_line(hbli_scan *s);
/* Next whitespace-delimited token (skipping newlines): its start in *w, its length
 * returned, 0 at the end of the data. */
size_t hbli_scan_word(hbli_scan *s, const char **w);
/* Is the token at *w (length n) exactly the NUL-terminated string lit? */
int hbli_word_is(const char *w, size_t n, const char *lit);
/* Strict decimal integer (optional sign, at most 18 digits, whitespace after it). */
int hbli_scan_int(hbli_scan *s, int64_t *v);
/* Real number (as strtod in the C locale, whitespace after it). */
int hbli_scan_real(hbli_scan *s, double *v);
/* Turn a failed token read into an error: HBLI_TOK_END -> "truncated", HBLI_TOK_BAD ->
 * bad_kind, quoting the token. `what` names the thing being read ("node 12 x"). */
hbl_status hbli_scan_fail(hbli_scan *s, int rc, const char *bad_kind, int64_t element,
                          const char *fmt, ...) HBLI_PRINTF(5, 6);
/* Lower bound of the bytes n items of at least `min_bytes` each need: a header count is
 * accepted only if it fits into the bytes that remain. */
int hbli_count_fits(int64_t n, int64_t min_bytes, size_t remaining);

/* Soup under construction: capacities of the growable arrays of an hbl_soup. */
typedef struct hbli_builder {
    hbl_soup *s;
    int64_t cap_points, cap_faces, cap_fvtx, cap_hexes, cap_groups;
    int with_point_tag;   /* keep point_tag */
} hbli_builder;

void hbli_builder_init(hbli_builder *b, hbl_soup *s);
/* Make room for that many more items (counts already checked against the file size). */
hbl_status hbli_builder_reserve(hbli_builder *b, int64_t points, int64_t faces,
                                int64_t fvtx, int64_t hexes, hbl_diag *d);
hbl_status hbli_add_point(hbli_builder *b, double x, double y, double z, int32_t tag,
                          hbl_diag *d);
hbl_status hbli_add_face(hbli_builder *b, const int32_t *v, int n, int32_t tag,
                         int64_t line, hbl_diag *d);
hbl_status hbli_add_hex(hbli_builder *b, const int32_t *v, int32_t tag, hbl_diag *d);
/* Add group (dim, tag, name) unless that (dim, tag) already has one. */
hbl_status hbli_add_group(hbli_builder *b, int32_t dim, int32_t tag, const char *name,
                          size_t name_len, hbl_diag *d);
/* Close the arrays (face_off always non-NULL) and give back unused capacity. */
hbl_status hbli_builder_finish(hbli_builder *b, hbl_diag *d);

/* Shared writer helpers (io_common.c). */
/* Name of group (dim, tag) in the soup, NULL if none. */
const char *hbli_group_name(const hbl_soup *s, int32_t dim, int32_t tag);
/* Check that every face has 3 or 4 corners (formats without polygons). */
hbl_status hbli_check_tri_quad(const hbl_soup *s, const char *format, hbl_diag *d);
/* Check the soup's arrays before writing (indices in range, offsets increasing). */
hbl_status hbli_check_soup(const hbl_soup *s, hbl_diag *d);

/* Writers write the whole soup to an open stream (io.c handles the temporary file). */
hbl_status hbli_write_msh41(FILE *f, const hbl_soup *s, const hbl_write_options *o,
                            hbl_diag *d);
hbl_status hbli_write_msh22(FILE *f, const hbl_soup *s, const hbl_write_options *o,
                            hbl_diag *d);
hbl_status hbli_write_medit(FILE *f, const hbl_soup *s, const hbl_write_options *o,
                            hbl_diag *d);
hbl_status hbli_write_vtk(FILE *f, const hbl_soup *s, const hbl_write_options *o,
                          hbl_diag *d);
hbl_status hbli_write_obj(FILE *f, const hbl_soup *s, const hbl_write_options *o,
                          hbl_diag *d);
hbl_status hbli_write_off(FILE *f, const hbl_soup *s, const hbl_write_options *o,
                          hbl_diag *d);

/* ---- disk triangulations (disk.c, prop1.c) ------------------------------------------ */

/* The on-the-fly construction of disk.c (ear ablation + strip around a ring or a one-edge
 * tree), used beyond the tables; exposed so that tests can check it inside the table range
 * too. Any m >= 3 and valences; out is zeroed and *realizable set as in hbl_disk_lookup. */
hbl_status hbli_disk_construct(int m, const int n[], hbl_disk *out, int *realizable,
                               hbl_diag *d);
/* The decision of that construction alone (no allocation of a triangulation). */
int hbli_disk_construct_realizable(int m, const int n[]);

/* Largest polygon (vertex valence) for which the solver builds Proposition 1 reductions. */
#define HBLI_P1_MAX_M 64

/*
 * The reduced polygons of Appendix A for one polygon of m positions whose values lie in
 * [lo[i], hi[i]]. Entry 0 is the polygon itself (no guard). Entry e stands for the
 * guarded constraint
 *     AND_j ( n[g_pos[j]] == g_val[j] )  =>  body(reduced polygon e)
 * with j over g_off[e] .. g_off[e+1]-1 (positions ablated, sorted by position, and the
 * original value that made each one equal to 1 when it was cut), and the reduced polygon
 * made of the k[e] positions r_pos[r_off[e] ..] in cyclic order, each shifted by
 * r_shift[..] (<= 0): its shifted values s_i = n[r_pos] + r_shift. The body is
 * Proposition 1's counting part: every s_i >= 1, #(s_i == 2) != k-1, and for k == 3
 * #(s_i == 1) is 0 or 3. Duplicates (commuting ablation orders) are listed once.
 */
typedef struct hbli_p1_reductions {
    int32_t m;
    int64_t count;
    int32_t *k;
    int32_t *n_guard;
    int64_t *g_off; /* [count+1] */
    int32_t *g_pos, *g_val;
    int64_t *r_off; /* [count+1] */
    int32_t *r_pos, *r_shift;
} hbli_p1_reductions;

/* Build the reductions. Returns 0, or -1 on allocation failure or m outside
 * 3..HBLI_P1_MAX_M (then *out is empty). Free with hbli_p1_reductions_free. */
int hbli_p1_reduce(int m, const int lo[], const int hi[], hbli_p1_reductions *out);
void hbli_p1_reductions_free(hbli_p1_reductions *r);

/* ---- solver (cp.c, decompose.c, solve.c) -------------------------------------------- */

/* Disk-triangulation existence used by the solver, the decomposition and its final
 * check; m == 2 (a digon) is accepted: n[0] == n[1] >= 2. */
int hbli_realizable(int m, const int *n);
/* Vertex v's star sequence of n[] (edge valences) realizable? */
int hbli_vertex_realizable(const hbl_surface *s, const int8_t *n, int32_t v);
/* Vertices whose sequence is not realizable, into seeds[] (room for nv); their count. */
int32_t hbli_find_seeds(const hbl_surface *s, const int8_t *n, int32_t *seeds);
/* Edge distance to the nearest seed's star edges (-1: unreachable). 0 or -1 (memory). */
int hbli_edge_distances(const hbl_surface *s, const int32_t *seeds, int32_t ns, int32_t *dist);
/* Sub-domains for per-seed radii: e_comp[e] = component (numbered by smallest edge) or
 * -1 outside. Returns the number of components, -1 on allocation failure. */
int32_t hbli_subdomains(const hbl_surface *s, const int32_t *seeds, int32_t ns,
                        const int32_t *radius, int32_t *e_comp);

/* choose.c: in every connected part of the edges with n != 2 (edges sharing a vertex are
 * connected) whose energy (Eq. 4) is above the extrusion's, set n back to 2 (always
 * feasible, see the file). Parts with a locked edge (locked may be NULL) are kept. Returns
 * the number of parts set back, -1 on allocation failure. */
int32_t hbli_extrude_costly_parts(const hbl_surface *s, const double *x, const uint8_t *locked,
                                  int8_t *n);

/* One sub-problem: the integer problem and the surface edge of each variable. */
typedef struct hbli_subproblem {
    hbl_problem p;
    int32_t *var_edge;
    int32_t n_unknowns;
} hbli_subproblem;

/* Build the sub-problem of a sub-domain (edges sorted); see decompose.c. 0 or -1. */
int hbli_build_subproblem(const hbl_surface *s, const hbl_ideal *id, const int8_t *n_out,
                          const int32_t *edges, int32_t n_edges, const int32_t *group,
                          const int8_t *fixed, const int32_t *dist, hbli_subproblem *sp);
void hbli_subproblem_free(hbli_subproblem *sp);

/* Root propagation of P (cp.c), to name the cause of an infeasible problem: 1 if some
 * polygon has no allowed tuple within its initial domains (*poly: the first one), 2 if
 * the propagation of all polygons (extensional, no bound) empties a domain (*poly: the
 * polygon whose propagation did it); 0 if propagation alone finds no conflict (or P is
 * malformed); -1 on allocation failure. */
int hbli_problem_root_conflict(const hbl_problem *P, int32_t *poly);
/* cp.c: HBL_OK if P is well formed (ranges, polygon sizes 2..HBLI_P1_MAX_M, indices). */
hbl_status hbli_problem_check(const hbl_problem *P, hbl_diag *d);
/* lns.c: large neighbourhood search after the branch and bound of one sub-problem. The
 * branch and bound gets a third of the improvement budget (time_improve, and max_nodes if
 * set), then neighbourhoods of the incumbent (K free variables, the rest fixed) are
 * re-solved with hbl_problem_solve under node budgets until the budget is spent. Same
 * options and result as hbl_problem_solve; proved only if the whole problem's search
 * completed. Deterministic except for where time_improve stops it (reproducible with
 * max_nodes and time_improve < 0). Problems of few free variables, all_solutions, and
 * unlimited budgets go to hbl_problem_solve unchanged. st may be NULL. */
typedef struct hbli_lns_stats {
    double cost_bb;          /* cost after the branch and bound phase */
    int64_t neighbourhoods;  /* small problems solved */
    int64_t improvements;    /* of them, those that lowered the cost */
    int32_t k_final;         /* neighbourhood size at the end */
} hbli_lns_stats;
/* The budgets hbl_cp_options's zeros stand for (cp.c), made explicit in *o: with neither
 * time_init nor time_improve set, max_nodes (0: HBL_CP_DEFAULT_NODES, < 0: none) under the
 * safety caps HBL_CP_CAP_INIT / HBL_CP_CAP_IMPROVE, and 1 is returned; otherwise the wall
 * budgets (0: 30 s, 3 s), max_nodes < 0 as 0 (none), and 0. */
int hbli_cp_budgets(hbl_cp_options *o);
/* Options in the default (node) mode get share x their node budget; others unchanged. */
void hbli_cp_work_budgets(hbl_cp_options *o, double share);

/* Tuning of the search; params NULL in hbli_lns_solve: these defaults. */
typedef struct hbli_lns_params {
    double bb_share;   /* share of the budget for the first branch and bound (1/3); 0
                          with an incumbent in the options: no branch and bound, the
                          search starts from that incumbent (if it is feasible) */
    int32_t k0;        /* first neighbourhood size in free variables (24) */
    int64_t nodes;     /* node budget of one neighbourhood's search (2000) */
    int32_t min_free;  /* problems with at most this many free variables: B&B alone (24) */
    int exact;         /* 1: each neighbourhood goes to the exact method first (exact.c),
                          to the branch and bound only if too wide for it (0) */
} hbli_lns_params;
void hbli_lns_defaults(hbli_lns_params *prm);
hbl_status hbli_lns_solve(const hbl_problem *p, const hbl_cp_options *opt,
                          const hbli_lns_params *params, hbl_cp_result *res, hbli_lns_stats *st,
                          hbl_diag *d);

/* ---- layer (layer.c) ---------------------------------------------------------------- */

/* ---- geometry (quality.c, place.c, untangle.c) -------------------------------------- */

/* Corner c of a hex as (c, n1, n2, n3): edges e_k = P[n_k] - P[c], right-handed (B.8). */
extern const int8_t hbli_hex_corner[8][4];
/* SICN of corner c of hex p (hbl_hex_sicn is the minimum over c; the sign is exact). */
double hbli_hex_corner_sicn(const double p[8][3], int c);
/* Copy the 8 points of hex v8 (0-based indices into xyz) into p. */
void hbli_hex_gather(const double *xyz, const int32_t *v8, double p[8][3]);
/* Corner k of v's star (between star edges k and k + 1): (a - v) x (b - v), a and b the
 * other ends of the two edges; it points out of the volume (surface.c). */
void hbli_star_corner_cross(const hbl_surface *s, int32_t v, int64_t k, double *c);
/* Inward unit normal at v: minus the sum of its corner cross products (each face's normal
 * weighted by its corner's area); 0 where they cancel. */
void hbli_vertex_inward_normal(const hbl_surface *s, int32_t v, double *n);
/* Does the hex v8 (indices into xyz) have a corner determinant <= 0 (quality.c)? */
int hbli_hex_inverted(const double *xyz, const int32_t *v8);
/* quality.c: the hexes hbli_hex_inverted finds inverted: the n_inverted of
 * hbl_mesh_hex_quality_parallel without the other figures (through par, in fixed pieces). */
int64_t hbli_count_inverted(const double *xyz, int64_t n_hexes, const int32_t *hex_vtx,
                            const hbl_parallel *par);

/* L-BFGS with a More-Thuente line search (lbfgs.c). fg returns f(x) and writes the
 * gradient into g; a non-finite value counts as +inf. */
typedef double (*hbli_fg_fn)(void *user, const double *x, double *g);
typedef struct hbli_lbfgs_params {
    int m;           /* stored pairs (default 8) */
    int max_iter;    /* iterations (line searches) */
    double gtol;     /* stop when max |g_i| <= gtol (absolute) */
    double ftol;     /* stop when f_prev - f <= ftol max(|f|, 1) */
    double c1, c2;   /* Wolfe constants (1e-4, 0.9) */
    int max_ls;      /* evaluations per line search (20) */
    double deadline; /* hbli_now() time to stop at, 0 = none */
    int64_t max_evals; /* evaluations to stop at (checked before each line search, so a
                          run may pass it by one line search), 0 = none: a budget in work,
                          unlike the deadline the same on any machine */
    /* Optional initial inverse Hessian H0 = gamma M^-1 for an SPD model M of the Hessian:
     * apply writes r ~ M^-1 q (x: the current point, for a model refreshed along the
     * way; r != q), metric returns s' M s for the scaling gamma = s'Ms / s'y. NULL:
     * H0 = (s'y / y'y) I. The first step of a (re)start is then -M^-1 g at length 1, so
     * M should carry the scale of the Hessian. */
    void (*precond_apply)(void *user, const double *x, const double *q, double *r);
    double (*precond_metric)(void *user, const double *s);
    void *precond_user;
    /* Optional: called after every accepted step with the previous and the new f; a
     * nonzero return ends the run as converged (the caller's own, looser test). */
    int (*stop)(void *user, double f_prev, double f);
} hbli_lbfgs_params;
typedef struct hbli_lbfgs_stats {
    int64_t iterations, evaluations;
    double f_start;  /* f at the starting point */
    int last_at_x;   /* 1: the last evaluation of fg was at the returned x (so the
                        caller's side results of fg describe it) */
} hbli_lbfgs_stats;
enum {
    HBLI_LBFGS_CONVERGED = 0, /* gtol or ftol met */
    HBLI_LBFGS_MAXITER = 1,
    HBLI_LBFGS_DEADLINE = 2,
    HBLI_LBFGS_LINESEARCH = 3, /* no decrease along steepest descent: at a (numerical) min */
    HBLI_LBFGS_BAD_VALUE = 4   /* f(x) at the start is not finite */
};
void hbli_lbfgs_defaults(hbli_lbfgs_params *p);
/* Doubles of workspace for n unknowns and m pairs. */
size_t hbli_lbfgs_work_size(int64_t n, int m);
/* Minimise from x (in/out); *f receives f(x). work: hbli_lbfgs_work_size(n, m) doubles,
 * hist: 2 m doubles. Returns an HBLI_LBFGS_* reason. */
int hbli_lbfgs_minimize(int64_t n, double *x, double *f, double *work, double *hist,
                        const hbli_lbfgs_params *p, hbli_fg_fn fg, void *user,
                        hbli_lbfgs_stats *st);

/* The regularised determinant of UNTANGLE.md 2 and its derivative (untangle.c). */
double hbli_chi(double D, double eps);
double hbli_chi_deriv(double D, double eps);
/* Untangling energy of the whole mesh (every non-fixed vertex free, targets as in
 * hbl_untangle) at fixed eps and theta, gradient into grad [3 n_points] (0 at fixed
 * vertices). NAN on failure. For tests. */
double hbli_untangle_energy(int64_t n_points, const double *xyz, const uint8_t *fixed,
                            int64_t n_hexes, const int32_t *hex_vtx, const double *ref,
                            double eps, double theta, double *grad);

/* ---- exact geometric predicates (predicates.c) ----------------------------------------
 * Signs (+1, 0, -1) computed exactly for double inputs (an error-bound filter, then an
 * exact expansion; see predicates.c for the range of coordinates this holds for). */
/* Sign of det[b - a, c - a, d - a] = ((b - a) x (c - a)) . (d - a): +1 when d lies on the
 * side of the plane (a, b, c) that (b - a) x (c - a) points to. A hex corner's Jacobian
 * determinant (hbl_hex_corner_dets) has the sign of hbli_orient3d(P[c], P[n1], P[n2], P[n3]). */
int hbli_orient3d(const double *a, const double *b, const double *c, const double *d);
/* Sign of component k (0, 1, 2) of (b - a) x (c - a): the orientation of the triangle
 * projected along axis k onto the coordinates (k + 1, k + 2) mod 3. */
int hbli_orient2d_axis(const double *a, const double *b, const double *c, int k);

/* overlap.c: the triangle-pair predicate of hbl_layer_overlaps (see overlap.c's header),
 * on corner ids t, u (ids equal = the same node) and their points; for the tests. */
/* One triangle abc against the ray from p along (1, e, e^2) (e a symbolic infinitesimal,
 * so the ray meets no edge or vertex it does not cross): adds 1 to *crossings when it
 * crosses the triangle, sets *on_wall when p lies on it. Exact. The parity of the
 * crossings of a closed surface's triangles tells inside (odd) from outside (even). */
/* untangle.c: some hex needs work for hbl_untangle (inverted and repairable, or below
 * sj_threshold with a free vertex at its worst corner; fan: hbl_untangle_options.fan_hexes);
 * the hexes in pieces through par (NULL: this thread), the same answer either way */
int hbli_untangle_has_work(int64_t n_points, const double *xyz, const uint8_t *fixed,
                           int64_t n_hexes, const int32_t *hex_vtx, const uint8_t *fan,
                           double sj_threshold, const hbl_parallel *par);
void hbli_ray_triangle(const double *p, const double *a, const double *b, const double *c,
                       int *crossings, int *on_wall);
int hbli_triangles_overlap(const int32_t t[3], const double *const pt[3], const int32_t u[3],
                           const double *const pu[3]);
/* overlap.c: hbl_layer_overlaps by testing every pair of intersecting quad boxes (the
 * candidates before the star rules); the same result, quadratic at high-valence nodes.
 * For the tests. */
hbl_status hbli_layer_overlaps_reference(const hbl_layer *l, int64_t *n, int32_t **pairs,
                                         hbl_diag *d);
/* Contact lists of a layer state: overlapping quad pairs (sorted) and nodes outside
 * (ascending), as hbli_layer_contacts gives them. */
typedef struct hbli_contacts {
    int32_t *ov, *out;
    int64_t n_ov, n_out;
} hbli_contacts;
/* overlap.c: the contacts hbl_layer_overlaps_parallel and hbl_layer_outside_nodes_parallel
 * find, when only the nodes with moved[v] != 0 (wall nodes never) moved since a state of
 * l's quads whose lists are before (NULL: a state with no contact). The pairs with a Q_I
 * quad that has a moved node, and the moved nodes, are tested; before's entries without
 * a moved quad or node are kept. The same entries in the same order (sorted) as the full
 * checks. *n_tested: the quads and nodes tested. *done = 0 (nothing computed, HBL_OK)
 * where it does not apply (star centres, which have their own candidate rules) or does
 * not pay (half of Q_I moved): the caller then runs the full check. */
hbl_status hbli_layer_contacts_moved(const hbl_layer *l, const hbl_parallel *par,
                                     const uint8_t *moved, const hbli_contacts *before,
                                     int64_t *n_ov, int32_t **ov, int64_t *n_out, int32_t **out,
                                     int64_t *n_tested, int *done, hbl_diag *d);
/* overlap.c: squared distance from p to the triangle abc (floating point). */
double hbli_point_triangle_d2(const double *p, const double *a, const double *b,
                              const double *c);
/* overlap.c: a box holding the part of triangle (xyz + 3 v[k]) outside the balls of radius
 * r[v[k]] (> 0; r NULL or r[.] <= 0: no ball) around its corners. */
void hbli_clipped_triangle_box(const double *xyz, const int32_t v[3], const double *r,
                               double *lo, double *hi);

/* Vertices where the wall folds flat onto itself (place.c): the endpoints of the edges of
 * interior angle alpha[e] < HBLI_FOLD_FLAT and their neighbours; a mask [nv], NULL when
 * there is none (or alpha is NULL) and, with *oom set, when out of memory. */
#define HBLI_FOLD_FLAT 1e-6
uint8_t *hbli_flat_fold_vertices(const hbl_surface *s, const double *alpha, int *oom);

/* The first error of a sub-call's diag q into the caller's d (q's log stays its own);
 * nothing when d already holds one or q has none. */
void hbli_pass_error(hbl_diag *d, const hbl_diag *q);

/* hbl_surface_check_self_intersections, and face_mark [nf] (or NULL): 1 on both faces of
 * every crossing it does not count, the local defects (neighbouring faces that cross,
 * faces folded flat onto each other; intersect.c), which no layer can make valid. The
 * pair walk runs in fixed pieces through par (NULL: this thread); the outcome does not
 * depend on it. */
hbl_status hbli_surface_self_intersections(const hbl_surface *s, const char *name,
                                           uint8_t *face_mark, const hbl_parallel *par,
                                           hbl_diag *d);

/* ---- bounding-volume hierarchy over boxes (bvh.c) -------------------------------------
 * A static binary tree of axis-aligned boxes (one per item: a wall quad, a Q_I quad, a
 * triangle), built once by median splits on the longest axis, so that its shape and every
 * traversal order depend only on the input (deterministic results). Used by the overlap
 * checks (overlap.c), the proximity field (thickness.c) and the self-intersection test of
 * the surface. Queries take a callback for the exact primitive test, so the tree knows
 * nothing of what its items are. */
typedef struct hbli_bvh_node {
    double lo[3], hi[3]; /* box of everything below */
    int32_t first;       /* leaf: first slot in item[]; inner: index of the left child
                            (the right child is first + 1) */
    int32_t count;       /* leaf: items in the leaf (>= 1); inner: 0 */
} hbli_bvh_node;
typedef struct hbli_bvh {
    int32_t n_items, n_nodes;
    hbli_bvh_node *node; /* node[0] is the root (when n_items > 0) */
    int32_t *item;       /* [n_items] item ids in leaf order */
    double *ibox;        /* [6 n_items] their boxes (lo, hi) in the same order */
} hbli_bvh;
/* Build over n boxes lo[3 i .. 3 i + 2], hi[...] (lo <= hi; non-finite boxes are an
 * error, HBL_ERR_INPUT). Memory O(n). */
hbl_status hbli_bvh_build(hbli_bvh *b, int32_t n, const double *lo, const double *hi,
                          hbl_diag *d);
/* The same tree, bit for bit, built through par's parallel-for (NULL: this thread): the
 * top levels a level at a time, the subtrees below them as tasks. */
hbl_status hbli_bvh_build_parallel(hbli_bvh *b, int32_t n, const double *lo, const double *hi,
                                   const hbl_parallel *par, hbl_diag *d);
/* The same tree over the interleaved boxes box[6 i .. 6 i + 5] (lo then hi), which the
 * tree takes (in every case: freed on failure, by hbli_bvh_free after) and puts into leaf
 * order in place, so that the boxes are not held twice while it is built. */
hbl_status hbli_bvh_build_boxes(hbli_bvh *b, int32_t n, double *box, const hbl_parallel *par,
                                hbl_diag *d);
/* The same tree layout built faster, for one-shot queries (the self-intersection test):
 * items sorted along a Morton curve of their box centres (ties by id), split where the
 * highest differing bit of the codes changes (octree cell boundaries; by rank on ties),
 * boxes bottom up. O(n) after an O(n) radix sort; looser boxes than hbli_bvh_build's
 * median splits, and another (still deterministic) traversal order. */
hbl_status hbli_bvh_build_morton(hbli_bvh *b, int32_t n, const double *lo, const double *hi,
                                 hbl_diag *d);
/* The same tree over interleaved boxes taken by the tree, as hbli_bvh_build_boxes. */
hbl_status hbli_bvh_build_morton_boxes(hbli_bvh *b, int32_t n, double *box, hbl_diag *d);
void hbli_bvh_free(hbli_bvh *b);
/* Every pair i < j of items whose closed boxes overlap, each reported once to pair(user,
 * i, j) in a deterministic order; a non-zero return stops the walk and is returned. */
int hbli_bvh_self_pairs(const hbli_bvh *b, int (*pair)(void *user, int32_t i, int32_t j),
                        void *user);
/* The walk of hbli_bvh_self_pairs in independent pieces, for a parallel-for: *jobs gets
 * [2 n] node pairs (n returned, -1 out of memory; about target of them, fewer on small
 * trees; the split depends on the tree only), and hbli_bvh_job_pairs(b, jobs + 2 k, ...)
 * reports job k's pairs; jobs 0, 1, ... one after the other report the pairs of
 * hbli_bvh_self_pairs in its order. */
int64_t hbli_bvh_pair_jobs(const hbli_bvh *b, int64_t target, int32_t **jobs);
int hbli_bvh_job_pairs(const hbli_bvh *b, const int32_t job[2],
                       int (*pair)(void *user, int32_t i, int32_t j), void *user);
/* Every item whose closed box overlaps the box [lo, hi]; visit(user, item) as above. */
int hbli_bvh_query_box(const hbli_bvh *b, const double lo[3], const double hi[3],
                       int (*visit)(void *user, int32_t item), void *user);
/* Nearest item to p: dist2(user, item, p) is the squared distance from p to the item's
 * primitive (INFINITY to skip an item, e.g. the faces around p's own vertex); subtrees
 * whose box is farther than the best so far, or than max_d2, are pruned. Returns the best
 * squared distance (max_d2 when nothing is nearer) and its item in *best (-1: none). */
double hbli_bvh_nearest(const hbli_bvh *b, const double p[3], double max_d2,
                        double (*dist2)(void *user, int32_t item, const double p[3]),
                        void *user, int32_t *best);
/* First hit of the ray o + t dir, 0 < t < tmax: hit(user, item, o, dir, tmax) returns the
 * item's hit parameter or INFINITY for none; boxes the ray misses, or meets beyond the
 * best t so far, are pruned. Returns the best t (tmax when nothing is hit), item in *best. */
double hbli_bvh_ray(const hbli_bvh *b, const double o[3], const double dir[3], double tmax,
                    double (*hit)(void *user, int32_t item, const double o[3],
                                  const double dir[3], double tmax),
                    void *user, int32_t *best);

/* Boxes of the surface's faces (surface.c): lo, hi [3 nf] (corner-wise min and max), and
 * the median-split tree over them (the root box bounds the whole surface). */
void hbli_face_boxes(const hbl_surface *s, double *lo, double *hi);
/* The same through par's parallel-for, in fixed chunks of faces. */
void hbli_face_boxes_parallel(const hbl_surface *s, const hbl_parallel *par, double *lo,
                              double *hi);
hbl_status hbli_face_tree(const hbl_surface *s, hbli_bvh *t, hbl_diag *d);
/* The same tree built through par (hbli_bvh_build_parallel). */
hbl_status hbli_face_tree_parallel(const hbl_surface *s, const hbl_parallel *par, hbli_bvh *t,
                                   hbl_diag *d);

/* ---- thickness field (thickness.c) ----------------------------------------------------
 * The layer's thickness per wall vertex before placement: capped by the distance to the
 * opposite wall reached through the inside, then graded over the surface edges. fn: the
 * inward unit face normals [3 nf]. See thickness.c for the rules. */
typedef struct hbli_thickness_params {
    double fraction;  /* h_v <= fraction x distance to the opposite wall; <= 0: no cap */
    double gradation; /* h_w <= max((1 + g) s_v asked_w, h_v + g |vw|) over every surface
                         edge, s = h / asked (asked NULL: s = h); < 0: none */
    const double *asked; /* [nv] the thickness asked, or NULL */
    const hbl_parallel *par; /* the proximity queries' runner, or NULL */
} hbli_thickness_params;
typedef struct hbli_thickness_stats {
    int32_t n_proximity; /* vertices the proximity cap lowered */
    int32_t n_graded;    /* decreases made by the gradation sweep */
    double seconds;
} hbli_thickness_stats;
/* Lower h[nv] in place (never raises it). st may be NULL. */
hbl_status hbli_thickness_field(const hbl_surface *s, const double *fn,
                                const hbli_thickness_params *p, double *h,
                                hbli_thickness_stats *st, hbl_diag *d);
/* Distance from every vertex to the opposite wall (INFINITY: none nearer than radius[v];
 * radius[v] <= 0: not asked). */
hbl_status hbli_wall_proximity(const hbl_surface *s, const double *fn, const double *radius,
                               double *dist, hbl_diag *d);
/* The same, the vertices in chunks through par (each writes its own dist[v]). */
hbl_status hbli_wall_proximity_parallel(const hbl_surface *s, const double *fn,
                                        const double *radius, const hbl_parallel *par,
                                        double *dist, hbl_diag *d);
/* The largest field below h with h_w <= max((1 + g) s_v asked_w, h_v + g |vw|) on every
 * edge, s = h / asked (asked NULL: s = h); *n_lowered (may be NULL) counts the decreases.
 * g < 0: nothing. */
hbl_status hbli_thickness_grade(const hbl_surface *s, double g, const double *asked, double *h,
                                int32_t *n_lowered, hbl_diag *d);
/* polish.c: after the geometry, the free nodes of the worst hexes moved one at a time to
 * raise the lowest SICN among their corners (see the file's header); g's quality and
 * contact lists follow the kept positions. Never leaves more inverted hexes, contacts or a
 * lower min SICN than it found. */
typedef struct hbli_polish_result {
    int64_t moved;       /* nodes moved (kept) */
    int sweeps, attempts;
    int undone;          /* 1: a first attempt made contacts and was undone */
    int budget_hit;      /* its work share or the stage's budget ended it */
    double min_before, min_after; /* min SICN */
    int64_t work;
    double seconds;
} hbli_polish_result;
hbl_status hbli_polish(hbl_layer *l, const hbl_parallel *par, hbli_budget *b,
                       hbl_geometry_result *g, hbli_polish_result *pr, hbl_diag *d);

/* ---- degradation (degrade.c, paper 5.4) ----------------------------------------------- */

/* What hbli_degrade needs: the surface, its ideal valences, the options the layer and its
 * geometry were built with, the user's constraints (kept), the budget's end. */
typedef struct hbli_degrade_in {
    const hbl_surface *s;
    const hbl_ideal *id;
    const hbl_layer_options *lopt;
    const hbl_geometry_options *gopt;
    int64_t n_fixed;
    const int32_t *fixed_edge;
    const int8_t *fixed_value;
    int32_t n_groups;
    const int64_t *group_off;
    const int32_t *group_edge;
    int32_t max_rounds;      /* 0: none (only the list of what stays inverted) */
    int32_t quality_rounds;  /* rounds for the worst hexes (hbl_mesh_options.quality_rounds) */
    int polish;              /* 1: the quality rounds compare polished states (polish.c) */
    const uint8_t *crossing_face; /* [nf] or NULL: hbl_mesh_result.crossing_face */
    const int32_t *force;    /* vertices simplified in the first round whatever happens */
    int32_t n_force;
    hbli_budget *budget;     /* the stage's (its work is charged there); NULL: none */
} hbli_degrade_in;

typedef struct hbli_degrade_out {
    int rounds;              /* rebuild + geometry rounds run */
    int budget_hit;
    int32_t simplified;      /* vertices whose star differs from the valences given */
    int polished;            /* 1: the state given back is polished already; polish is how */
    hbli_polish_result polish;
    int64_t n_stuck;
    hbl_stuck_vertex *stuck; /* malloc'ed */
} hbli_degrade_out;

/* Simplify the configuration where hexes stay inverted (see degrade.c): n [ne], the layer
 * built on it and its geometry result are replaced by the best state reached (the given
 * one if nothing was better). Errors: memory, or a rebuilt layer the validator rejects. */
hbl_status hbli_degrade(const hbli_degrade_in *in, int8_t *n, hbl_layer *l,
                        hbl_geometry_result *g, hbli_degrade_out *out, hbl_diag *d);
/* The geometry stage's rule between two states of one layer (degrade.c): fewest defects
 * (inverted hexes + overlapping quad pairs + outside nodes), then fewest inverted hexes,
 * then the higher min SICN. 1 when a is strictly better than b. */
/* The geometry stage's budget (place.c), one rule for every caller: options o (NULL: the
 * defaults) give b its work end and deadline from t_start; returns the wall seconds (the
 * budget or the safety cap; HUGE_VAL: none). */
double hbli_geometry_budget(const hbl_geometry_options *o, double t_start, hbli_budget *b);
/* Options of a geometry call that may spend what is left of b (its time and its work);
 * 0 when nothing is. */
int hbli_geometry_give(hbl_geometry_options *go, hbli_budget *b);
/* Charge b with what a geometry call spent. */
void hbli_geometry_charge(hbli_budget *b, const hbl_geometry_result *g);
/* place.c: hex of each Q_I quad (quad q is the q-th face off the wall in hex order). */
hbl_status hbli_inner_quad_hexes(const hbl_layer *l, int64_t *inner_hex, hbl_diag *d);
/* place.c: the contact checks of a layer (overlapping quad pairs, inner nodes outside the
 * volume; lists malloc'ed), their work charged to b. */
hbl_status hbli_layer_contacts(const hbl_layer *l, const hbl_parallel *par, int64_t *n_ov,
                               int32_t **ov, int64_t *n_out, int32_t **out, hbli_budget *b,
                               hbl_diag *d);
/* place.c: the same, when only the nodes with moved[node] != 0 moved since a state of l's
 * quads whose lists are before: hbli_layer_contacts_moved, charged by what it tested, or
 * the full check (*full = 1) where that does not apply. */
hbl_status hbli_layer_contacts_since(const hbl_layer *l, const hbl_parallel *par,
                                     const uint8_t *moved, const hbli_contacts *before,
                                     int64_t *n_ov, int32_t **ov, int64_t *n_out, int32_t **out,
                                     int *full, hbli_budget *b, hbl_diag *d);
/* Defects of a state: inverted hexes + overlapping quad pairs + nodes outside. */
int64_t hbli_geometry_defects(const hbl_geometry_result *g);
int hbli_geometry_better(const hbl_geometry_result *a, const hbl_geometry_result *b);
/* place.c: the thickness asked at every vertex before any cap: H if H > 0, else ratio x
 * the mean length of its Q_s edges (v, mid e). h [nv]. */
void hbli_asked_thickness(const hbl_surface *s, double H, double ratio, double *h);

/* Min SICN of the Q_s quads, each signed against its surface face's normal (1 if none). */
double hbli_wall_min_sicn(const hbl_surface *s, const hbl_layer *l);
/* Hexes whose SICN is below threshold (or not a number). */
int64_t hbli_count_poor_hexes(const hbl_layer *l, double threshold);

#endif /* HBL_INTERNAL_H */
