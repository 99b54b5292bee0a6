/*
 * report.c -- what one pipeline run did (hbl_report, filled by pipeline.c) as JSON and as
 * the human summary block: stage times, sizes, seeds and sub-problems (paper 4.4), the
 * energy of Eq. 4 against the extrusion's, classes, and the quality figures of 5.1 for
 * the layer and for the extrusion run.
 *
 * The JSON is pretty-printed one "key": value per line and starts with a flat "summary"
 * object, so that a POSIX shell script can grep a key without a JSON parser: no key of the
 * summary is used anywhere else in the file, so a grep finds it once. Numbers that
 * are not finite are written null (JSON has no nan / inf).
 */
#include "hbl_internal.h"

#include <math.h>

/* ---- a growing string ------------------------------------------------------------------- */

typedef struct sbuf {
    char *p;
    size_t len, cap;
    int failed;
} sbuf;

static void sb_printf(sbuf *b, const char *fmt, ...) HBLI_PRINTF(2, 3);
static void sb_printf(sbuf *b, const char *fmt, ...)
{
    if (b->failed) return;
    for (;;) {
        va_list ap;
        va_start(ap, fmt);
        size_t room = b->cap - b->len;
        int n = vsnprintf(b->p ? b->p + b->len : NULL, b->p ? room : 0, fmt, ap);
        va_end(ap);
        if (n < 0) {
            b->failed = 1;
            return;
        }
        if (b->p && (size_t)n < room) {
            b->len += (size_t)n;
            return;
        }
        size_t nc = b->cap ? b->cap : 1024;
        while (nc < b->len + (size_t)n + 1) nc *= 2;
        char *q = realloc(b->p, nc);
        if (!q) {
            b->failed = 1;
            return;
        }
        b->p = q;
        b->cap = nc;
    }
}

static hbl_status sb_finish(sbuf *b, char **text, hbl_diag *d)
{
    if (b->failed || !b->p) {
        free(b->p);
        *text = NULL;
        return hbli_nomem(d, "report text");
    }
    *text = b->p;
    return HBL_OK;
}

/* ---- JSON ---------------------------------------------------------------------------------- */

/* One object member per line; `last` decides the comma. */
typedef struct jw {
    sbuf b;
    int depth;
    int first; /* no member written yet at this depth */
} jw;

static void jw_indent(jw *w)
{
    sb_printf(&w->b, "%s\n%*s", w->first ? "" : ",", 2 * w->depth, "");
    w->first = 0;
}

static void jw_key(jw *w, const char *key)
{
    jw_indent(w);
    if (key) sb_printf(&w->b, "\"%s\": ", key);
}

static void jw_open(jw *w, const char *key, char bracket)
{
    jw_key(w, key);
    sb_printf(&w->b, "%c", bracket);
    w->depth++;
    w->first = 1;
}

static void jw_close(jw *w, char bracket)
{
    w->depth--;
    if (w->first) sb_printf(&w->b, "%c", bracket);
    else sb_printf(&w->b, "\n%*s%c", 2 * w->depth, "", bracket);
    w->first = 0;
}

static void jw_num(jw *w, const char *key, double v)
{
    jw_key(w, key);
    if (isfinite(v)) sb_printf(&w->b, "%.9g", v);
    else sb_printf(&w->b, "null");
}

static void jw_int(jw *w, const char *key, int64_t v)
{
    jw_key(w, key);
    sb_printf(&w->b, "%lld", (long long)v);
}

static void jw_bool(jw *w, const char *key, int v)
{
    jw_key(w, key);
    sb_printf(&w->b, "%s", v ? "true" : "false");
}

static void jw_null(jw *w, const char *key)
{
    jw_key(w, key);
    sb_printf(&w->b, "null");
}

static void jw_str(jw *w, const char *key, const char *s)
{
    jw_key(w, key);
    sb_printf(&w->b, "\"");
    for (const unsigned char *p = (const unsigned char *)s; *p; p++) {
        if (*p == '"' || *p == '\\') sb_printf(&w->b, "\\%c", *p);
        else if (*p < 0x20) sb_printf(&w->b, "\\u%04x", *p);
        else sb_printf(&w->b, "%c", *p);
    }
    sb_printf(&w->b, "\"");
}

static double per_10k(double t, int64_t hexes)
{
    return hexes > 0 ? t * 1e4 / (double)hexes : NAN;
}

/* The peak over every reading (see json_memory below), -1 if none. */
static int64_t peak_rss_seen(const hbl_report *r)
{
    const int64_t v[] = {r->peak_rss, r->rss_read, r->rss_surface, r->rss_ideal, r->rss_solve,
                         r->rss_layer, r->rss_validate, r->rss_geometry, r->rss_extrusion,
                         r->rss_write};
    int64_t peak = -1;
    for (int k = 0; k < 10; k++)
        if (v[k] > peak) peak = v[k];
    return peak;
}

static void json_summary(jw *w, const hbl_report *r)
{
    jw_open(w, "summary", '{');
    jw_str(w, "input", r->input);
    jw_bool(w, "valid", r->valid);
    jw_bool(w, "extrude", r->extrude);
    jw_int(w, "surface_vertices", r->surface_vertices);
    jw_int(w, "surface_faces", r->surface_faces);
    jw_int(w, "hexes", r->hexes);
    jw_num(w, "energy", r->energy);
    jw_num(w, "energy_extrusion", r->energy_extrusion);
    jw_num(w, "energy_reduction_pct", r->energy_reduction_pct);
    jw_num(w, "min_sicn", r->quality.min_sicn);
    jw_num(w, "mean_sicn", r->quality.mean_sicn);
    jw_num(w, "min_sj", r->quality.min_sj);
    jw_int(w, "inverted", r->quality.n_inverted);
    jw_int(w, "overlaps", r->overlaps);
    jw_int(w, "outside_nodes", r->outside_nodes);
    jw_num(w, "extrusion_min_sicn", r->compared ? r->extrusion_quality.min_sicn : NAN);
    jw_num(w, "extrusion_mean_sicn", r->compared ? r->extrusion_quality.mean_sicn : NAN);
    if (r->compared) jw_int(w, "extrusion_inverted", r->extrusion_quality.n_inverted);
    else jw_null(w, "extrusion_inverted");
    jw_int(w, "subproblems", r->n_sub);
    jw_int(w, "subproblems_proved", r->n_proved);
    jw_num(w, "time_solve", r->t_solve);
    jw_num(w, "time_geometry", r->t_geometry);
    jw_num(w, "time_total", r->t_total);
    jw_num(w, "time_geometry_per_10k_hexes", per_10k(r->t_geometry, r->hexes));
    jw_num(w, "time_total_per_10k_hexes", per_10k(r->t_total, r->hexes));
    jw_num(w, "wall_min_sicn", r->wall_min_sicn);
    jw_int(w, "poor_hexes", r->poor_hexes);
    if (r->compared) jw_int(w, "extrusion_poor_hexes", r->extrusion_poor_hexes);
    else jw_null(w, "extrusion_poor_hexes");
    jw_bool(w, "geometry_budget_hit", r->geometry_budget_hit);
    jw_bool(w, "reproducible", r->reproducible);
    jw_int(w, "thinned_vertices", r->thinned_vertices);
    jw_num(w, "full_thickness_fraction", r->full_thickness_fraction);
    jw_int(w, "simplified_vertices", r->simplified_vertices);
    jw_num(w, "degrade_energy", r->degrade_energy);
    jw_int(w, "stuck_vertices", r->n_stuck);
    /* (omitted where the system does not tell; like the times, it varies between runs;
     * before "layers", which scripts expect last) */
    int64_t peak = peak_rss_seen(r);
    if (peak >= 0) jw_int(w, "peak_rss_bytes", peak);
    if (peak >= 0 && r->hexes > 0)
        jw_num(w, "peak_rss_bytes_per_hex", (double)peak / (double)r->hexes);
    jw_int(w, "layers", r->layers);
    jw_close(w, '}');
}

/* Peak RSS when each stage ended (bytes; stages not measured are left out), as a running
 * maximum: Linux folds each thread's page counts into the process's lazily, so a later
 * VmHWM can read some pages lower than an earlier one (24 KB once, after the threaded
 * writer), and a peak cannot decrease. */
static void json_memory(jw *w, const hbl_report *r)
{
    const char *name[] = {"read", "surface", "ideal", "solve", "extrusion_comparison",
                          "layer", "validate", "geometry", "write"};
    const int64_t v[] = {r->rss_read, r->rss_surface, r->rss_ideal, r->rss_solve,
                         r->rss_extrusion, r->rss_layer, r->rss_validate, r->rss_geometry,
                         r->rss_write};
    jw_open(w, "peak_rss_after", '{');
    int64_t peak = -1;
    for (int k = 0; k < 9; k++) {
        if (v[k] < 0) continue;
        if (v[k] > peak) peak = v[k];
        jw_int(w, name[k], peak);
    }
    jw_close(w, '}');
}



static void json_stuck(jw *w, const hbl_report *r)
{
    jw_open(w, "stuck", '[');
    for (int64_t i = 0; i < r->n_stuck; i++) {
        const hbl_stuck_vertex *x = &r->stuck[i];
        jw_open(w, NULL, '{');
        jw_int(w, "vertex", x->input_id);
        jw_open(w, "position", '[');
        for (int k = 0; k < 3; k++) jw_num(w, NULL, x->xyz[k]);
        jw_close(w, ']');
        jw_int(w, "inverted_hexes", x->hexes);
        jw_num(w, "its_wall_quads_sicn", x->wall_sicn);
        jw_num(w, "its_hexes_sicn", x->min_sicn);
        jw_str(w, "reason", x->reason);
        jw_close(w, '}');
    }
    jw_close(w, ']');
}

static void json_places(jw *w, const hbl_report *r)
{
    jw_open(w, "overlap_places", '[');
    for (int32_t i = 0; i < r->n_overlap_places; i++) {
        jw_open(w, NULL, '{');
        for (int s = 0; s < 2; s++) {
            jw_str(w, s ? "b_kind" : "a_kind", r->overlap_places[i].kind[s] ? "inner" : "wall");
            jw_int(w, s ? "b_quad" : "a_quad", r->overlap_places[i].quad[s]);
            jw_open(w, s ? "b_centroid" : "a_centroid", '[');
            for (int k = 0; k < 3; k++) jw_num(w, NULL, r->overlap_places[i].centroid[s][k]);
            jw_close(w, ']');
        }
        jw_close(w, '}');
    }
    jw_close(w, ']');
    jw_open(w, "outside_places", '[');
    for (int32_t i = 0; i < r->n_outside_places; i++) {
        jw_open(w, NULL, '{');
        jw_int(w, "node", r->outside_places[i].node + 1);
        jw_open(w, "position", '[');
        for (int k = 0; k < 3; k++) jw_num(w, NULL, r->outside_places[i].xyz[k]);
        jw_close(w, ']');
        jw_close(w, '}');
    }
    jw_close(w, ']');
}

static void json_quality(jw *w, const char *key, const hbl_mesh_quality *q, int64_t overlaps)
{
    jw_open(w, key, '{');
    jw_int(w, "n_hexes", q->n_hexes);
    jw_int(w, "n_inverted", q->n_inverted);
    jw_num(w, "sicn_min", q->min_sicn);
    jw_num(w, "sicn_mean", q->mean_sicn);
    jw_num(w, "sj_min", q->min_sj);
    jw_num(w, "sj_mean", q->mean_sj);
    jw_int(w, "n_overlaps", overlaps);
    jw_close(w, '}');
}

static void json_subproblems(jw *w, const hbl_report *r)
{
    jw_open(w, "solver", '{');
    jw_int(w, "dt", r->dt);
    jw_num(w, "time_init", r->time_init);
    jw_num(w, "time_improve", r->time_improve);
    jw_int(w, "max_nodes", r->solver_max_nodes);
    jw_int(w, "time_stops", r->solver_time_stops);
    jw_int(w, "seeds", r->seeds);
    jw_int(w, "count", r->n_sub);
    jw_int(w, "solves", r->n_solved);
    jw_int(w, "proved", r->n_proved);
    jw_int(w, "whole_component", r->n_whole_component);
    jw_int(w, "unknowns_min", r->unknowns_min);
    jw_int(w, "unknowns_median", r->unknowns_median);
    jw_int(w, "unknowns_max", r->unknowns_max);
    jw_int(w, "radius_max", r->radius_max);
    jw_int(w, "fixed_edges", r->fixed_edges);
    jw_int(w, "edge_groups", r->edge_groups);
    jw_open(w, "list", '[');
    for (int32_t i = 0; i < r->n_sub; i++) {
        const hbl_subproblem_stats *t = &r->sub[i];
        jw_open(w, NULL, '{');
        jw_int(w, "unknowns", t->n_unknowns);
        jw_int(w, "vars", t->n_vars);
        jw_int(w, "polygons", t->n_polys);
        jw_int(w, "radius", t->radius);
        jw_int(w, "attempts", t->attempts);
        jw_bool(w, "whole_component", t->whole_component);
        jw_bool(w, "found", t->found);
        jw_bool(w, "proved", t->proved);
        jw_str(w, "stopped", hbl_stop_string(t->stopped));
        jw_str(w, "method", t->exact ? "exact" : "bb");
        jw_num(w, "cost", t->cost);
        jw_num(w, "bound", t->bound);
        jw_num(w, "time_first", t->t_first);
        jw_num(w, "time_best", t->t_last);
        jw_num(w, "time_all", t->t_total);
        jw_int(w, "nodes", t->nodes);
        jw_int(w, "fails", t->fails);
        jw_close(w, '}');
    }
    jw_close(w, ']');
    jw_close(w, '}');
}

hbl_status hbl_report_json(const hbl_report *r, char **text, hbl_diag *d)
{
    if (!r || !text) return hbli_fail(d, HBL_ERR_USAGE, "usage", 0, 0, "hbl_report_json: NULL");
    jw w;
    memset(&w, 0, sizeof w);
    sb_printf(&w.b, "{");
    w.depth = 1;
    w.first = 1;
    json_summary(&w, r);

    jw_open(&w, "stages", '{');
    jw_num(&w, "read", r->t_read);
    jw_num(&w, "surface", r->t_surface);
    jw_num(&w, "ideal", r->t_ideal);
    jw_num(&w, "constraints", r->t_constraints);
    jw_num(&w, "solve", r->t_solve);
    jw_num(&w, "layer", r->t_layer);
    jw_num(&w, "validate", r->t_validate);
    jw_num(&w, "geometry", r->t_geometry);
    jw_num(&w, "extrusion_comparison", r->t_extrusion);
    jw_num(&w, "write", r->t_write);
    jw_num(&w, "total", r->t_total);
    jw_num(&w, "cpu_solve", r->cpu_solve);
    jw_num(&w, "cpu_geometry", r->cpu_geometry);
    jw_num(&w, "cpu_extrusion_comparison", r->cpu_extrusion);
    jw_num(&w, "cpu_total", r->cpu_total);
    jw_close(&w, '}');
    if (r->peak_rss >= 0) json_memory(&w, r);

    jw_open(&w, "sizes", '{');
    jw_int(&w, "vertices", r->surface_vertices);
    jw_int(&w, "edges", r->surface_edges);
    jw_int(&w, "faces", r->surface_faces);
    jw_int(&w, "components", r->surface_components);
    jw_int(&w, "layer_hexes", r->hexes);
    jw_int(&w, "layer_nodes", r->nodes);
    jw_int(&w, "wall_quads", r->wall_quads);
    jw_int(&w, "inner_quads", r->inner_quads);
    jw_close(&w, '}');

    json_subproblems(&w, r);

    jw_open(&w, "energies", '{');
    jw_num(&w, "solution", r->energy);
    jw_num(&w, "extrusion", r->energy_extrusion);
    jw_num(&w, "reduction_pct", r->energy_reduction_pct);
    jw_num(&w, "before_choice", r->energy_before_choice);
    jw_int(&w, "parts_set_back_to_extrusion", r->extruded_parts);
    jw_int(&w, "edges_off_nstar", r->changed_from_nstar);
    jw_close(&w, '}');

    jw_open(&w, "classes", '{');
    jw_int(&w, "extrusion_hexes", r->n_class[HBL_CLASS_EXTRUSION]);
    jw_int(&w, "ideal_feature_hexes", r->n_class[HBL_CLASS_IDEAL_FEATURE]);
    jw_int(&w, "irregular_hexes", r->n_class[HBL_CLASS_IRREGULAR]);
    jw_int(&w, "ideal_feature_vertices", r->feature_vertices);
    jw_int(&w, "irregular_vertices", r->irregular_vertices);
    jw_close(&w, '}');

    jw_open(&w, "geometry", '{');
    jw_bool(&w, "ran", r->geometry);
    jw_int(&w, "rounds", r->geometry_rounds);
    jw_int(&w, "inverted_after_placement", r->inverted_placed);
    jw_num(&w, "time_budget", r->time_geometry_budget);
    jw_int(&w, "work_budget", r->geometry_work_budget);
    jw_int(&w, "work", r->geometry_work);
    jw_bool(&w, "wall_cap_hit", r->geometry_wall_cap_hit);
    jw_num(&w, "time_placement", r->t_geometry_place);
    jw_num(&w, "time_untangling", r->t_geometry_untangle);
    jw_num(&w, "time_overlap_checks", r->t_geometry_overlaps);
    jw_num(&w, "time_degradation", r->t_degrade);
    jw_int(&w, "degrade_rounds", r->degrade_rounds);
    jw_bool(&w, "extrusion_adopted", r->extrusion_adopted);
    jw_open(&w, "polish", '{');
    jw_int(&w, "moved_nodes", r->polish_moved);
    jw_num(&w, "min_sicn_before", r->polish_min_sicn_before);
    jw_bool(&w, "undone_once", r->polish_undone);
    jw_num(&w, "time", r->t_polish);
    if (r->compared) jw_int(&w, "extrusion_moved_nodes", r->extrusion_polish_moved);
    else jw_null(&w, "extrusion_moved_nodes");
    jw_close(&w, '}');
    jw_num(&w, "energy_solved", r->energy_solved);
    jw_open(&w, "chord_free_fallback", '{');
    jw_bool(&w, "ran", r->chord_free_ran);
    jw_bool(&w, "kept", r->chord_free_kept);
    jw_int(&w, "fallback_inverted", r->chord_free_inverted);
    jw_int(&w, "fallback_overlaps", r->chord_free_overlaps);
    jw_num(&w, "fallback_energy", r->chord_free_energy);
    jw_num(&w, "fallback_time", r->t_chord_free);
    jw_close(&w, '}');
    json_stuck(&w, r);
    json_places(&w, r);
    jw_close(&w, '}');
    json_quality(&w, "layer_quality", &r->quality, r->overlaps);
    if (r->compared) json_quality(&w, "extrusion_quality", &r->extrusion_quality,
                                  r->extrusion_overlaps);
    else jw_null(&w, "extrusion_quality");

    if (r->layers > 1) {
        /* N graded layers: the sizes and quality above are the refined layer's */
        jw_open(&w, "graded_layers", '{');
        jw_int(&w, "count", r->layers);
        jw_num(&w, "growth", r->growth);
        jw_num(&w, "first_height_asked", r->first_height_asked);
        jw_num(&w, "first_height_asked_min", r->first_height_asked_min);
        jw_num(&w, "first_height_asked_median", r->first_height_asked_median);
        jw_num(&w, "first_height_asked_max", r->first_height_asked_max);
        jw_num(&w, "first_height_min", r->first_height_min);
        jw_num(&w, "first_height_median", r->first_height_median);
        jw_num(&w, "first_height_max", r->first_height_max);
        jw_num(&w, "first_height_within_10pct", r->first_height_within_10pct);
        jw_num(&w, "full_stack_fraction", r->full_stack_fraction);
        jw_num(&w, "first_height_within_10pct_full_stack", r->first_height_within_10pct_full);
        jw_num(&w, "thickness_min", r->thickness_min);
        jw_num(&w, "thickness_median", r->thickness_median);
        jw_num(&w, "thickness_max", r->thickness_max);
        jw_num(&w, "coverage", r->coverage);
        jw_int(&w, "covered_wall_quads", r->covered_wall_quads);
        jw_bool(&w, "refined_valid", r->refined_valid);
        jw_int(&w, "refined_overlaps", r->refined_overlaps);
        jw_int(&w, "refined_inverted_split", r->refined_inverted_split);
        jw_num(&w, "time_refine", r->t_refine);
        jw_num(&w, "time_refine_check", r->t_refine_check);
        jw_num(&w, "refine_hexes_per_s", r->refine_hexes_per_s);
        jw_num(&w, "energy_ne_ge_2", r->energy);
        jw_num(&w, "energy_single_layer", r->energy_single_layer);
        jw_int(&w, "single_layer_subproblems", r->single_layer_subproblems);
        jw_int(&w, "single_layer_proved", r->single_layer_proved);
        jw_num(&w, "time_single_layer_solve", r->t_single_layer_solve);
        jw_int(&w, "single_layer_hexes", r->single_hexes);
        jw_int(&w, "single_layer_nodes", r->single_nodes);
        jw_int(&w, "single_layer_poor_hexes", r->single_poor_hexes);
        json_quality(&w, "single_layer_quality", &r->single_quality, r->overlaps);
        jw_close(&w, '}');
    }
    jw_bool(&w, "validated", r->validated);
    jw_int(&w, "warnings", r->warnings);
    w.depth = 0;
    sb_printf(&w.b, "\n}\n");
    return sb_finish(&w.b, text, d);
}

/* ---- the human summary ------------------------------------------------------------------------ */

static void sb_time(sbuf *b, const char *label, double t)
{
    if (isfinite(t)) sb_printf(b, " %s %.3f s", label, t);
}

hbl_status hbl_report_summary(const hbl_report *r, char **text, hbl_diag *d)
{
    if (!r || !text)
        return hbli_fail(d, HBL_ERR_USAGE, "usage", 0, 0, "hbl_report_summary: NULL");
    sbuf b;
    memset(&b, 0, sizeof b);
    sb_printf(&b, "summary of %s%s\n", r->input, r->extrude ? " (extrusion)" : "");
    sb_printf(&b, "  surface   %d vertices, %d edges, %d faces, %d component%s\n",
              r->surface_vertices, r->surface_edges, r->surface_faces, r->surface_components,
              r->surface_components == 1 ? "" : "s");
    if (!r->extrude)
        sb_printf(&b,
                  "  solver    %d seeds, %d sub-problems (unknowns %d / %d / %d min / median / "
                  "max, d_t %d), %d proved optimal\n",
                  r->seeds, r->n_sub, r->unknowns_min, r->unknowns_median, r->unknowns_max, r->dt,
                  r->n_proved);
    sb_printf(&b, "  energy    %.6g (extrusion %.6g, %.1f%% lower)\n", r->energy,
              r->energy_extrusion, r->energy_reduction_pct);
    sb_printf(&b,
              "  layer     %lld hexes (extrusion %lld, ideal feature %lld, irregular %lld), "
              "%lld nodes, %d irregular vertices, %s\n",
              (long long)r->hexes, (long long)r->n_class[HBL_CLASS_EXTRUSION],
              (long long)r->n_class[HBL_CLASS_IDEAL_FEATURE],
              (long long)r->n_class[HBL_CLASS_IRREGULAR], (long long)r->nodes,
              r->irregular_vertices,
              r->validated ? (r->valid ? "valid" : "INVALID") : "not validated");
    sb_printf(&b,
              "  quality   SICN min %.3f mean %.3f, scaled Jacobian min %.3f mean %.3f, %lld "
              "inverted, %lld overlaps\n",
              r->quality.min_sicn, r->quality.mean_sicn, r->quality.min_sj, r->quality.mean_sj,
              (long long)r->quality.n_inverted, (long long)r->overlaps);
    sb_printf(&b, "            %lld hexes with SICN < 0.2; wall quads Q_s SICN min %.3f\n",
              (long long)r->poor_hexes, r->wall_min_sicn);
    if (r->compared)
        sb_printf(&b,
                  "  extrusion SICN min %.3f mean %.3f, scaled Jacobian min %.3f, %lld inverted, "
                  "%lld overlaps, %lld with SICN < 0.2\n",
                  r->extrusion_quality.min_sicn, r->extrusion_quality.mean_sicn,
                  r->extrusion_quality.min_sj, (long long)r->extrusion_quality.n_inverted,
                  (long long)r->extrusion_overlaps, (long long)r->extrusion_poor_hexes);
    if (r->geometry)
        sb_printf(&b,
                  "  degraded  %lld vertices thinned (%.1f%% at >= 0.9 x the thickness asked), "
                  "%d simplified (energy %+.6g), %lld with hexes left inverted%s\n",
                  (long long)r->thinned_vertices, 100 * r->full_thickness_fraction,
                  r->simplified_vertices, r->degrade_energy, (long long)r->n_stuck,
                  r->geometry_budget_hit ? "; geometry budget hit" : "");
    if (r->chord_free_ran)
        sb_printf(&b,
                  "  fallback  chord-free valences (n_e >= 2) after a first pass that started "
                  "badly hit %.0f%% of the budget: %lld inverted, %lld overlaps, energy %.6g, %.1f s: %s\n",
                  100 * HBL_FALLBACK_FIRST_SHARE, (long long)r->chord_free_inverted, (long long)r->chord_free_overlaps,
                  r->chord_free_energy, r->t_chord_free, r->chord_free_kept ? "kept" : "not kept");
    if (r->layers > 1)
        sb_printf(&b,
                  "  layers    %d graded (growth %g) from %lld single-layer hexes (%lld "
                  "inverted); coverage %.2f%%; first height %.4g / %.4g / %.4g min / median / "
                  "max (asked %.4g / %.4g / %.4g, %.1f%% of wall vertices within 10%%, "
                  "%.1f%% of the %.1f%% with the whole thickness); "
                  "thickness %.4g / %.4g / %.4g\n",
                  r->layers, r->growth, (long long)r->single_hexes,
                  (long long)r->single_quality.n_inverted, 100 * r->coverage,
                  r->first_height_min, r->first_height_median, r->first_height_max,
                  r->first_height_asked_min, r->first_height_asked_median,
                  r->first_height_asked_max, 100 * r->first_height_within_10pct,
                  100 * r->first_height_within_10pct_full, 100 * r->full_stack_fraction,
                  r->thickness_min, r->thickness_median, r->thickness_max);
    sb_printf(&b, "  time     ");
    sb_time(&b, "read", r->t_read);
    sb_time(&b, "solve", r->t_solve);
    sb_time(&b, "layer", r->t_layer);
    sb_time(&b, "geometry", r->t_geometry);
    sb_time(&b, "extrusion", r->t_extrusion);
    sb_time(&b, "write", r->t_write);
    sb_time(&b, "total", r->t_total);
    sb_printf(&b, "\n");
    if (isfinite(r->cpu_total)) sb_printf(&b, "  cpu       %.3f s (library stages)\n", r->cpu_total);
    return sb_finish(&b, text, d);
}
