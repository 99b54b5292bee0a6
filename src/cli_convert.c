/*
 * cli_convert.c -- `hexbl convert IN OUT`: read any supported mesh file and write it in
 * the format of OUT's extension (or --to). The readers and writers of io_*.c on the
 * command line: handy for users (MSH 4.1 -> 2.2 for codes that read only 2.2, VTK for
 * ParaView) and for shell tests of the I/O layer.
 */
#include "cli.h"

#include <stdio.h>
#include <string.h>

static void usage(FILE *f)
{
    fprintf(f, "usage: hexbl convert IN OUT [--format NAME] [--to NAME] [--binary]\n"
               "                     [--cell-data NAME]\n\n"
               "Reads IN (format from its extension, or --format) and writes OUT (format\n"
               "from its extension, or --to). Formats: msh (MSH 4.1), msh22, obj, off,\n"
               "mesh (MEDIT), vtk.\n"
               "  --binary          write MSH 4.1 binary\n"
               "  --cell-data NAME  name of the VTK cell array holding the tags (class)\n");
}

int hbl_cli_convert(int argc, char **argv)
{
    const char *in = NULL, *out = NULL, *fmt = NULL, *to = NULL, *cell = NULL;
    int binary = 0;
    for (int i = 1; i < argc; i++) {
        int r;
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return HBL_EXIT_OK;
        }
        if (!strcmp(argv[i], "--binary")) {
            binary = 1;
            continue;
        }
        if ((r = hbl_cli_opt(argc, argv, &i, "--format", &fmt)) ||
            (r = hbl_cli_opt(argc, argv, &i, "--to", &to)) ||
            (r = hbl_cli_opt(argc, argv, &i, "--cell-data", &cell))) {
            if (r < 0) {
                fprintf(stderr, "error: %s needs a value\n", argv[i]);
                return HBL_EXIT_USAGE;
            }
            continue;
        }
        if (argv[i][0] == '-' && argv[i][1]) {
            fprintf(stderr, "error: unknown option '%s' (hexbl convert --help)\n", argv[i]);
            return HBL_EXIT_USAGE;
        }
        if (!in) in = argv[i];
        else if (!out) out = argv[i];
        else {
            fprintf(stderr, "error: too many arguments (hexbl convert --help)\n");
            return HBL_EXIT_USAGE;
        }
    }
    if (!in || !out) {
        usage(stderr);
        return HBL_EXIT_USAGE;
    }
    hbl_format ofmt = to ? hbl_format_from_name(to) : hbl_format_from_path(out);
    if (ofmt == HBL_FMT_AUTO) {
        fprintf(stderr, "error: cannot tell the output format of '%s' (use --to)\n",
                to ? to : out);
        return HBL_EXIT_USAGE;
    }
    {
        const char *what[] = {"input", "OUT"};
        const char *paths[] = {in, out};
        int rc = hbl_cli_check_files(2, what, paths, 1);
        if (rc) return rc;
    }
    hbl_soup s;
    hbl_diag d = {0};
    d.log = hbl_cli_log_stderr;
    int rc = hbl_cli_read(in, fmt, &s, &d);
    if (rc) return rc;
    long long tri = 0, quad = 0, poly = 0;
    for (int64_t f = 0; f < s.n_faces; f++) {
        int64_t k = s.face_off[f + 1] - s.face_off[f];
        tri += k == 3;
        quad += k == 4;
        poly += k > 4;
    }
    hbl_write_options o;
    memset(&o, 0, sizeof o);
    o.binary = binary;
    o.cell_data_name = cell;
    if (hbl_write(out, ofmt, &s, &o, &d) != HBL_OK) {
        hbl_soup_free(&s);
        return hbl_cli_report(&d);
    }
    printf("%s: %lld points, %lld faces (%lld triangles, %lld quads, %lld polygons), "
           "%lld hexahedra -> %s\n",
           in, (long long)s.n_points, (long long)s.n_faces, tri, quad, poly,
           (long long)s.n_hexes, out);
    hbl_soup_free(&s);
    return HBL_EXIT_OK;
}
