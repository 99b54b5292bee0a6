/*
 * testproblem.h -- building integer problems (hbl_problem) in tests: one allocation helper
 * shared by t_cp.c and t_lns.c.
 */
#ifndef HBL_TESTPROBLEM_H
#define HBL_TESTPROBLEM_H

#include "hexbl.h"

#include <stdlib.h>
#include <string.h>

/* Zeroed arrays for nv variables, np polygons and nvp polygon entries (free with
 * hbl_problem_free); 0, or -1 when an allocation failed. */
static inline int tp_alloc_problem(hbl_problem *p, int nv, int np, int64_t nvp)
{
    memset(p, 0, sizeof *p);
    p->n_vars = nv;
    p->n_polys = np;
    p->lo = calloc((size_t)nv + 1, 1);
    p->hi = calloc((size_t)nv + 1, 1);
    p->ideal = calloc((size_t)nv + 1, sizeof *p->ideal);
    p->priority = calloc((size_t)nv + 1, sizeof *p->priority);
    p->poly_off = calloc((size_t)np + 1, sizeof *p->poly_off);
    p->poly_var = calloc((size_t)nvp + 1, sizeof *p->poly_var);
    return p->lo && p->hi && p->ideal && p->priority && p->poly_off && p->poly_var ? 0 : -1;
}

#endif
