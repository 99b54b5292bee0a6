/*
 * cli_util.c -- helpers shared by the hexbl subcommands.
 */
#define _POSIX_C_SOURCE 200809L
#include "cli.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <sys/stat.h>

void hbl_cli_log_stderr(void *user, int level, const char *line)
{
    (void)user;
    if (level == 0) fprintf(stderr, "warning: %s\n", line);
    else if (level == 1) fprintf(stderr, "%s\n", line);
    else if (getenv("HEXBL_VERBOSE")) fprintf(stderr, "  %s\n", line);
}

int hbl_cli_report(const hbl_diag *d)
{
    fprintf(stderr, "error: %s: %s\n", d->kind[0] ? d->kind : "error", d->message);
    switch (d->status) {
    case HBL_OK: return HBL_EXIT_OK;
    case HBL_ERR_FORMAT:
    case HBL_ERR_INPUT:
    case HBL_ERR_IO:
    case HBL_ERR_INFEASIBLE: return HBL_EXIT_INPUT;
    case HBL_ERR_USAGE: return HBL_EXIT_USAGE;
    default: return HBL_EXIT_INTERNAL;
    }
}

int hbl_cli_read(const char *path, const char *fmt_name, hbl_soup *soup, hbl_diag *d)
{
    hbl_format fmt = HBL_FMT_AUTO;
    if (fmt_name) {
        fmt = hbl_format_from_name(fmt_name);
        if (fmt == HBL_FMT_AUTO) {
            fprintf(stderr, "error: unknown format '%s' (msh, msh22, obj, off, mesh, vtk)\n",
                    fmt_name);
            return HBL_EXIT_USAGE;
        }
    }
    if (hbl_read(path, fmt, soup, d) != HBL_OK) return hbl_cli_report(d);
    return 0;
}

int hbl_cli_opt(int argc, char **argv, int *i, const char *name, const char **val)
{
    if (strcmp(argv[*i], name) != 0) return 0;
    if (*i + 1 >= argc) return -1;
    *val = argv[++*i];
    return 1;
}

int hbl_cli_parse_double(const char *s, double *out)
{
    char *end = NULL;
    errno = 0;
    double v = strtod(s, &end);
    if (end == s || *end != '\0' || errno) return -1;
    *out = v;
    return 0;
}

int hbl_cli_parse_long(const char *s, long *out)
{
    char *end = NULL;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (end == s || *end != '\0' || errno) return -1;
    *out = v;
    return 0;
}

static void fmt_bound(char *buf, size_t n, double x)
{
    if (x == HUGE_VAL) snprintf(buf, n, "inf");
    else if (x == -HUGE_VAL) snprintf(buf, n, "-inf");
    else snprintf(buf, n, "%g", x);
}

int hbl_cli_missing(const char *opt)
{
    fprintf(stderr, "error: %s needs a value\n", opt);
    return 1;
}

int hbl_cli_num(const char *opt, const char *val, const char *what, double lo, int lo_open,
                double hi, int hi_open, double *out)
{
    if (!val) return -hbl_cli_missing(opt);
    char a[32], b[32];
    fmt_bound(a, sizeof a, lo);
    fmt_bound(b, sizeof b, hi);
    double v;
    const char *wrong = NULL;
    if (hbl_cli_parse_double(val, &v)) {
        char *end = NULL;
        (void)strtod(val, &end);
        wrong = end != val && *end == '\0' ? "out of range" : "not a number";
    } else if (!isfinite(v)) {
        wrong = "not finite";
    } else if (v < lo || (lo_open && v == lo) || v > hi || (hi_open && v == hi)) {
        wrong = "out of range";
    }
    if (wrong) {
        fprintf(stderr, "error: %s '%s': %s, expected %s in %c%s, %s%c\n", opt, val, wrong,
                what ? what : "a number", lo_open ? '(' : '[', a, b, hi_open ? ')' : ']');
        return -1;
    }
    *out = v;
    return 0;
}

int hbl_cli_int(const char *opt, const char *val, long lo, long hi, long *out)
{
    if (!val) return -hbl_cli_missing(opt);
    long v;
    const char *wrong = NULL;
    if (hbl_cli_parse_long(val, &v)) {
        char *end = NULL;
        errno = 0;
        (void)strtol(val, &end, 10);
        wrong = end != val && *end == '\0' && errno == ERANGE ? "out of range"
                                                                 : "not an integer";
    } else if (v < lo || v > hi) {
        wrong = "out of range";
    }
    if (wrong) {
        fprintf(stderr, "error: %s '%s': %s, expected an integer in [%ld, %ld]\n", opt, val,
                wrong, lo, hi);
        return -1;
    }
    *out = v;
    return 0;
}

void hbl_cli_dump_subproblem(void *user, int32_t index, int32_t attempt, int32_t radius,
                             const hbl_problem *p, const int32_t *var_edge)
{
    (void)var_edge;
    hbl_cli_dump *c = user;
    char path[4096], note[1024];
    snprintf(path, sizeof path, "%s/sub_%04d_a%d.hblp", c->dir, index, attempt);
    snprintf(note, sizeof note, "%s: sub-problem %d, attempt %d, radius %d", c->mesh, index,
             attempt, radius);
    hbl_diag d;
    memset(&d, 0, sizeof d);
    if (hbl_problem_write(path, p, note, &d) != HBL_OK) {
        fprintf(stderr, "warning: %s\n", d.message);
        c->failed++;
    }
}

/* What a path names, for hbl_cli_check_files: the file itself (device and inode) when it
 * exists, else its folder (device and inode) and its last component. */
typedef struct file_id {
    int exists, known;
    dev_t dev;
    ino_t ino;
    const char *base; /* last component when !exists */
    size_t base_len;
} file_id;

static file_id identify(const char *path)
{
    file_id id;
    memset(&id, 0, sizeof id);
    struct stat st;
    if (stat(path, &st) == 0) {
        id.exists = id.known = 1;
        id.dev = st.st_dev;
        id.ino = st.st_ino;
        return id;
    }
    const char *slash = strrchr(path, '/');
    id.base = slash ? slash + 1 : path;
    id.base_len = strlen(id.base);
    char dir[4096];
    size_t n = slash ? (size_t)(slash - path) : 0;
    if (slash && n == 0) n = 1; /* "/name": the root */
    if (n >= sizeof dir) return id;
    if (slash) memcpy(dir, path, n);
    else dir[n++] = '.';
    dir[n] = '\0';
    if (stat(dir, &st) == 0) {
        id.known = 1;
        id.dev = st.st_dev;
        id.ino = st.st_ino;
    }
    return id;
}

static int same_file(const file_id *a, const file_id *b)
{
    if (!a->known || !b->known || a->exists != b->exists || a->dev != b->dev ||
        a->ino != b->ino)
        return 0;
    return a->exists ||
           (a->base_len == b->base_len && !memcmp(a->base, b->base, a->base_len));
}

int hbl_cli_check_files(int n, const char *const *what, const char *const *paths, int n_in)
{
    file_id id[16];
    if (n > 16) n = 16;
    for (int i = 0; i < n; i++) {
        memset(&id[i], 0, sizeof id[i]);
        if (paths[i] && strcmp(paths[i], "-") != 0) id[i] = identify(paths[i]);
    }
    for (int i = n_in; i < n; i++)
        for (int j = 0; j < i; j++) {
            if (!same_file(&id[i], &id[j])) continue;
            if (j < n_in)
                fprintf(stderr, "error: %s %s is the input file %s: refusing to overwrite it\n",
                        what[i], paths[i], paths[j]);
            else
                fprintf(stderr, "error: %s %s and %s %s are one file: give each output its "
                                "own name\n", what[j], paths[j], what[i], paths[i]);
            return HBL_EXIT_USAGE;
        }
    return 0;
}

int hbl_cli_mkdir(const char *dir)
{
    struct stat st;
    if (stat(dir, &st) == 0 && !S_ISDIR(st.st_mode)) {
        fprintf(stderr, "error: --dump-subproblems '%s': exists and is not a directory\n", dir);
        return -2;
    }
    if (mkdir(dir, 0777) == 0 || errno == EEXIST) return 0;
    fprintf(stderr, "error: cannot create %s: %s\n", dir, strerror(errno));
    return -1;
}

/* TAG1,TAG2=N: two int32 tags, N one of 1..HBL_CP_MAX_VALUE or "same" (value 0). */
static int parse_tag(const char *s, const char *end, int32_t *out)
{
    char buf[32];
    size_t n = (size_t)(end - s);
    if (n == 0 || n >= sizeof buf) return -1;
    memcpy(buf, s, n);
    buf[n] = 0;
    long v;
    char first = buf[0] == '-' ? buf[1] : buf[0]; /* strtol would skip blanks, take '+' */
    if (first < '0' || first > '9' || hbl_cli_parse_long(buf, &v) || v < INT32_MIN || v > INT32_MAX)
        return -1;
    *out = (int32_t)v;
    return 0;
}

int hbl_cli_parse_curve_rule(const char *arg, hbl_curve_rule *r)
{
    if (!arg || !r) return -1;
    const char *comma = strchr(arg, ','), *eq = strchr(arg, '=');
    if (!comma || !eq || eq < comma || strchr(comma + 1, ',') || strchr(eq + 1, '=')) return -1;
    hbl_curve_rule x;
    memset(&x, 0, sizeof x);
    if (parse_tag(arg, comma, &x.tag_a) || parse_tag(comma + 1, eq, &x.tag_b)) return -1;
    const char *val = eq + 1;
    if (!strcmp(val, "same")) {
        x.value = 0;
    } else {
        if (val[0] < '1' || val[0] > '0' + HBL_CP_MAX_VALUE || val[1] != '\0') return -1;
        x.value = (int8_t)(val[0] - '0');
    }
    *r = x;
    return 0;
}

int hbl_cli_curve_option(const char *val, hbl_curve_rule *r)
{
    hbl_curve_rule x;
    if (!val) return -hbl_cli_missing("--fix-curve");
    if (hbl_cli_parse_curve_rule(val, &x) || x.tag_a == x.tag_b) {
        fprintf(stderr, "error: --fix-curve '%s': expected TAG1,TAG2=N, two different integer "
                        "entity tags and N in [1, %d] or \"same\"\n", val, HBL_CP_MAX_VALUE);
        return -1;
    }
    *r = x;
    return 0;
}

int hbl_cli_online_cpus(void)
{
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    return n > 1 ? (int)(n < 256 ? n : 256) : 1;
}
