/*
 * constraints.c -- user constraints of paper 4.2 on CAD feature curves: curve rules
 * (a valence prescribed between two entities, or one valence per curve) turned into the
 * fixed edges and edge groups that the valence solver (solve.c) takes.
 *
 * TEMPORARY: interface only; the implementation is being written (issue 7).
 */
#include "hbl_internal.h"

hbl_status hbl_constraints_from_curves(const hbl_surface *s, int32_t n_rules,
                                       const hbl_curve_rule *rules,
                                       int same_valence_per_curve, hbl_constraints *out,
                                       hbl_diag *d)
{
    (void)s;
    (void)n_rules;
    (void)rules;
    (void)same_valence_per_curve;
    if (out) memset(out, 0, sizeof *out);
    return hbli_fail(d, HBL_ERR_USAGE, "not-implemented", 0, 0,
                     "curve constraints are not implemented yet");
}

void hbl_constraints_free(hbl_constraints *c)
{
    if (!c) return;
    free(c->fixed_edge);
    free(c->fixed_value);
    free(c->group_off);
    free(c->group_edge);
    memset(c, 0, sizeof *c);
}

void hbl_constraints_apply(const hbl_constraints *c, hbl_valence_options *o)
{
    o->n_fixed = c->n_fixed;
    o->fixed_edge = c->fixed_edge;
    o->fixed_value = c->fixed_value;
    o->n_groups = c->n_groups;
    o->group_off = c->group_off;
    o->group_edge = c->group_edge;
}
