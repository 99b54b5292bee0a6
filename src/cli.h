/*
 * cli.h -- shared pieces of the hexbl command (not part of the library).
 */
#ifndef HBL_CLI_H
#define HBL_CLI_H

#include "hexbl.h"

#include <stdio.h>

enum { HBL_EXIT_OK = 0, HBL_EXIT_USAGE = 1, HBL_EXIT_INPUT = 2, HBL_EXIT_INTERNAL = 3 };

/* Subcommands: argv[0] is the subcommand name. Return an exit code. */
int hbl_cli_info(int argc, char **argv);
int hbl_cli_disk(int argc, char **argv);
int hbl_cli_solve(int argc, char **argv);
int hbl_cli_convert(int argc, char **argv);
int hbl_cli_layer(int argc, char **argv);
int hbl_cli_valences(int argc, char **argv);
int hbl_cli_untangle(int argc, char **argv);
/* The main job, `hexbl IN -o OUT [options]` (cli_main.c): argv[0] is IN. */
int hbl_cli_main(int argc, char **argv);

/* ---- helpers (cli_util.c) ---- */

/* Log callback that prints "warning: ..." / info lines to stderr. */
void hbl_cli_log_stderr(void *user, int level, const char *line);

/* Print "error: <kind>: <message>" for a failed diag and map its status to an exit
 * code (format/input -> 2, usage -> 1, others -> 3). */
int hbl_cli_report(const hbl_diag *d);

/* Read a mesh file with warnings to stderr; on failure prints the error and returns the
 * exit code, else 0. fmt_name may be NULL (from the extension). */
int hbl_cli_read(const char *path, const char *fmt_name, hbl_soup *soup, hbl_diag *d);

/* Parse "--name VALUE" style options: returns 1 if argv[*i] is `name` and a value follows
 * (stored in *val, *i advanced), -1 if it is `name` with no value, 0 otherwise. */
int hbl_cli_opt(int argc, char **argv, int *i, const char *name, const char **val);

/* A numeric option's value, checked before any work: a finite number (an integer for
 * hbl_cli_int) within [lo, hi], or with lo_open / hi_open the bound itself excluded.
 * Else prints one line "error: OPT 'VALUE': <what is wrong>, expected ... in [lo, hi]"
 * (what names the expected kind, e.g. "seconds"; NULL: "a number") and returns -1.
 * val NULL (the option ended the command line): "error: OPT needs a value". */
int hbl_cli_num(const char *opt, const char *val, const char *what, double lo, int lo_open,
                double hi, int hi_open, double *out);
int hbl_cli_int(const char *opt, const char *val, long lo, long hi, long *out);
/* An option that ended the command line without its value: one error line, returns 1. */
int hbl_cli_missing(const char *opt);

/* Strict number parsing for options: 0 ok, -1 bad. */
int hbl_cli_parse_double(const char *s, double *out);
/* Online processors (sysconf), 1 if unknown, at most 256. */
int hbl_cli_online_cpus(void);
int hbl_cli_parse_long(const char *s, long *out);

/* --dump-subproblems: an hbl_subproblem_fn writing DIR/sub_<index>_a<attempt>.hblp; user
 * points at an hbl_cli_dump (failed counts the files that could not be written). */
typedef struct hbl_cli_dump {
    const char *dir;
    const char *mesh;
    int failed;
} hbl_cli_dump;
void hbl_cli_dump_subproblem(void *user, int32_t index, int32_t attempt, int32_t radius,
                             const hbl_problem *p, const int32_t *var_edge);
/* Refuse to write over an input or to write two outputs to one file, before any work:
 * paths[0..n_in-1] are inputs, the rest outputs (NULL and "-" ignored), what[i] names
 * each in the message ("-o", "--inner", "input"). The files are compared by device and
 * inode (so symlinks, hard links and "./" spellings are seen through); a file that does
 * not exist yet by its folder's device and inode and its name. Prints one error line and
 * returns HBL_EXIT_USAGE on a clash, else 0. At most 16 paths. */
int hbl_cli_check_files(int n, const char *const *what, const char *const *paths, int n_in);
/* Create a directory unless it exists (an existing file that is not one is refused:
 * returns -2, a usage error); prints the error and returns -1 on failure. */
int hbl_cli_mkdir(const char *dir);
/* A --fix-curve argument "TAG1,TAG2=N": the two entity tags (decimal integers) of the
 * faces meeting along a CAD feature curve, and N = 1..4 (the valence of every edge of
 * the curve) or "same" (one valence along the curve, value 0). 0 ok, nonzero bad syntax
 * (then *r is unchanged). Equal tags parse: the library refuses them. */
int hbl_cli_parse_curve_rule(const char *arg, hbl_curve_rule *r);
/* The --fix-curve option of the main job and of `hexbl valences` (one parser for both):
 * hbl_cli_parse_curve_rule, equal tags refused too; on error prints one line naming the
 * option, the value and what is expected, and returns -1. */
int hbl_cli_curve_option(const char *val, hbl_curve_rule *r);

#endif
