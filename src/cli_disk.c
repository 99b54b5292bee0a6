/*
 * cli_disk.c -- `hexbl disk`: query the disk-triangulation database (paper 3.2-3.3).
 *
 *   hexbl disk 1,3,2,3 [--w W]   first line "realizable T=<T>" or "not realizable" (exit 0
 *                                either way), then the triangles "a b c", one per line
 *   hexbl disk --list M          every canonical realizable sequence of size M (3..8) from
 *                                the tables, one comma list per line, in key order
 *   hexbl disk --list M --prop1  the same set computed from Proposition 1 alone (M 3..12)
 *
 * Canonical: the smallest rotation, orientation kept; valences 1..4 for the lists.
 */
#include "cli.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

enum { MAX_QUERY_M = 100000, MAX_QUERY_N = 1000000, MAX_PROP1_LIST_M = 12 };

static void disk_usage(FILE *f)
{
    fprintf(f, "usage: hexbl disk N1,N2,...,Nm [--w W]\n"
               "       hexbl disk --list M [--prop1]\n\n"
               "Boundary valences n_i (triangles at boundary vertex i, in cyclic order) of a\n"
               "disk triangulation. The first form prints 'realizable T=<T>' and the triangles\n"
               "(vertices 0..m-1 the boundary in the given order, counter-clockwise), or 'not\n"
               "realizable'; --w picks the triangle count closest to W (default: the fewest).\n"
               "--list M prints every realizable sequence of size M (3..%d) with valences\n"
               "1..%d, smallest rotation, orientation kept; --prop1 computes the same list\n"
               "from Proposition 1 alone (M up to %d).\n",
            HBL_DISK_TABLE_MAX_M, HBL_DISK_TABLE_MAX_N, MAX_PROP1_LIST_M);
}

/* "1,3,2,3" -> n[], returns m, or -1 (message printed) on a malformed list. */
static int parse_sequence(const char *s, int **out)
{
    int m = 1;
    for (const char *p = s; *p; p++) m += *p == ',';
    if (m > MAX_QUERY_M) {
        fprintf(stderr, "error: more than %d valences\n", MAX_QUERY_M);
        return -1;
    }
    int *n = malloc((size_t)m * sizeof *n);
    if (!n) {
        fprintf(stderr, "error: out of memory\n");
        return -1;
    }
    const char *p = s;
    for (int i = 0; i < m; i++) {
        char *end = NULL;
        errno = 0;
        long v = strtol(p, &end, 10);
        if (end == p || errno || v < 0 || v > MAX_QUERY_N || (*end != ',' && *end != '\0')) {
            fprintf(stderr, "error: bad valence list '%s' (want e.g. 1,3,2,3)\n", s);
            free(n);
            return -1;
        }
        n[i] = (int)v;
        p = end + 1;
    }
    *out = n;
    return m;
}

static int smallest_rotation_is_identity(int m, const int *n)
{
    for (int r = 1; r < m; r++)
        for (int i = 0; i < m; i++) {
            int a = n[(r + i) % m], b = n[i];
            if (a != b) {
                if (a < b) return 0;
                break;
            }
        }
    return 1;
}

/* Every canonical sequence of [1..4]^m in lexicographic order (the tables' key order),
 * printed when the chosen oracle says realizable. */
static int list_sequences(int m, int use_prop1)
{
    int n[MAX_PROP1_LIST_M];
    for (int i = 0; i < m; i++) n[i] = 1;
    for (;;) {
        if (smallest_rotation_is_identity(m, n) &&
            (use_prop1 ? hbl_prop1_realizable(m, n) : hbl_disk_realizable(m, n))) {
            for (int i = 0; i < m; i++) printf(i ? ",%d" : "%d", n[i]);
            printf("\n");
        }
        int i = m - 1;
        while (i >= 0 && n[i] == HBL_DISK_TABLE_MAX_N) n[i--] = 1;
        if (i < 0) break;
        n[i]++;
    }
    return HBL_EXIT_OK;
}

static int query(const char *seq, double w)
{
    int *n = NULL;
    int m = parse_sequence(seq, &n);
    if (m < 0) return HBL_EXIT_USAGE;
    if (m < 3) {
        fprintf(stderr, "error: a disk boundary needs at least 3 vertices, got %d\n", m);
        free(n);
        return HBL_EXIT_USAGE;
    }
    hbl_diag d = {0};
    hbl_disk t = {0};
    int yes = 0;
    if (hbl_disk_lookup(m, n, w, &t, &yes, &d) != HBL_OK) {
        free(n);
        return hbl_cli_report(&d);
    }
    free(n);
    if (!yes) {
        printf("not realizable\n");
        return HBL_EXIT_OK;
    }
    printf("realizable T=%d\n", (int)t.nt);
    for (int32_t i = 0; i < t.nt; i++)
        printf("%d %d %d\n", (int)t.tri[3 * i], (int)t.tri[3 * i + 1], (int)t.tri[3 * i + 2]);
    hbl_disk_free(&t);
    return HBL_EXIT_OK;
}

int hbl_cli_disk(int argc, char **argv)
{
    const char *seq = NULL, *list = NULL, *wstr = NULL;
    int prop1 = 0;
    for (int i = 1; i < argc; i++) {
        const char *val = NULL;
        int r;
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            disk_usage(stdout);
            return HBL_EXIT_OK;
        } else if (!strcmp(argv[i], "--prop1")) {
            prop1 = 1;
        } else if ((r = hbl_cli_opt(argc, argv, &i, "--list", &val)) != 0) {
            if (r < 0) goto missing;
            list = val;
        } else if ((r = hbl_cli_opt(argc, argv, &i, "--w", &val)) != 0) {
            if (r < 0) goto missing;
            wstr = val;
        } else if (argv[i][0] == '-' && argv[i][1] != '\0' && (argv[i][1] < '0' || argv[i][1] > '9')) {
            fprintf(stderr, "error: unknown option '%s' (hexbl disk --help)\n", argv[i]);
            return HBL_EXIT_USAGE;
        } else if (!seq) {
            seq = argv[i];
        } else {
            fprintf(stderr, "error: more than one valence list\n");
            return HBL_EXIT_USAGE;
        }
        continue;
    missing:
        fprintf(stderr, "error: %s needs a value\n", argv[i]);
        return HBL_EXIT_USAGE;
    }
    if (list) {
        long m;
        if (seq || wstr) {
            fprintf(stderr, "error: --list takes no valence list and no --w\n");
            return HBL_EXIT_USAGE;
        }
        long top = prop1 ? MAX_PROP1_LIST_M : HBL_DISK_TABLE_MAX_M;
        if (hbl_cli_parse_long(list, &m) != 0 || m < 3 || m > top) {
            fprintf(stderr, "error: --list M needs 3 <= M <= %ld%s\n", top,
                    prop1 ? "" : " (the tables' range; --prop1 goes further)");
            return HBL_EXIT_USAGE;
        }
        return list_sequences((int)m, prop1);
    }
    if (prop1) {
        fprintf(stderr, "error: --prop1 goes with --list M\n");
        return HBL_EXIT_USAGE;
    }
    if (!seq) {
        disk_usage(stderr);
        return HBL_EXIT_USAGE;
    }
    double w = 0.0; /* the fewest triangles */
    if (wstr && hbl_cli_num("--w", wstr, NULL, -1e9, 0, 1e9, 0, &w) != 0)
        return HBL_EXIT_USAGE;
    return query(seq, w);
}
