/*
 * cli.c -- the `hexbl` command: subcommand dispatch, --help, --version.
 * Each subcommand lives in its own cli_<name>.c and uses only hexbl.h and cli.h.
 *
 * `hexbl IN -o OUT [options]` (first argument not a subcommand, not an option) runs the
 * main job of cli_main.c: the whole pipeline.
 *
 * Exit codes: 0 ok, 1 usage, 2 bad input, 3 internal error, 4 --strict and quality left.
 */
#define _POSIX_C_SOURCE 200809L
#include "cli.h"

#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

typedef struct subcommand {
    const char *name;
    int (*run)(int argc, char **argv);
    const char *summary;
} subcommand;

static const subcommand commands[] = {
    {"info", hbl_cli_info, "statistics, validation and ideal valences of a surface mesh"},
    {"disk", hbl_cli_disk, "disk triangulations with given boundary valences (tables, Prop. 1)"},
    {"solve", hbl_cli_solve, "solve one .hblp integer sub-problem (branch and bound)"},
    {"convert", hbl_cli_convert, "read a mesh file and write it in another format"},
    {"layer", hbl_cli_layer, "hex boundary layer topology on a surface mesh (--check validates)"},
    {"valences", hbl_cli_valences, "hexahedral valence of every edge (decomposition + solve)"},
    {"untangle", hbl_cli_untangle, "untangle and smooth a hex mesh (fixed boundary or tagged vertices)"},
};

static void usage(FILE *f)
{
    fprintf(f, "usage: hexbl IN -o OUT [options]   the whole pipeline (hexbl IN --help)\n"
               "       hexbl COMMAND [ARGS]          one stage (hexbl COMMAND --help)\n\n"
               "hexbl builds all-hexahedral boundary layers on watertight surface meshes\n"
               "(Reberol et al., \"Robust topological construction of all-hexahedral\n"
               "boundary layer meshes\").\n\n"
               "main job:\n"
               "  hexbl IN -o OUT [--inner FILE] [--report FILE.json] [--extrude] [--layers N] ...\n"
               "             read, validate, ideal valences, solve, layer, placement,\n"
               "             untangling, quality, write; summary on stderr\n\ncommands:\n");
    for (size_t i = 0; i < sizeof commands / sizeof commands[0]; i++)
        fprintf(f, "  %-10s %s\n", commands[i].name, commands[i].summary);
    fprintf(f, "\noptions:\n  --help     this text\n  --version  print the version\n\n"
               "exit codes: 0 ok, 1 usage, 2 bad input, 3 internal error, 4 --strict:\n"
               "inverted hexes, overlaps or inner nodes outside the volume left\n");
}

/* glibc serves an allocation below its mmap threshold from the heap, where freed memory
 * mostly stays with the process, and raises that threshold up to 32 MB after each large
 * free: the stages allocate and free arrays of a few MB per round, so the resident set
 * grew past what was live (big_mambo_M8_200k: 387 MB peak, 362 MB with this). A fixed
 * 4 MB threshold gives such arrays back when they are freed; 1 MB did as well on memory
 * but cost gmshbench_crankshaft's geometry 8 % in page faults, 4 MB nothing measurable.
 * The command's choice: the library leaves the allocator alone. */
static void tune_allocator(void)
{
#if defined(__GLIBC__) && defined(M_MMAP_THRESHOLD)
    mallopt(M_MMAP_THRESHOLD, 4 << 20);
#endif
}

int main(int argc, char **argv)
{
    tune_allocator();
    if (argc < 2) {
        usage(stderr);
        return HBL_EXIT_USAGE;
    }
    if (!strcmp(argv[1], "--help") || !strcmp(argv[1], "-h") || !strcmp(argv[1], "help")) {
        usage(stdout);
        return HBL_EXIT_OK;
    }
    if (!strcmp(argv[1], "--version")) {
        printf("hexbl %s\n", hbl_version());
        return HBL_EXIT_OK;
    }
    for (size_t i = 0; i < sizeof commands / sizeof commands[0]; i++)
        if (!strcmp(argv[1], commands[i].name)) return commands[i].run(argc - 1, argv + 1);
    if (argv[1][0] != '-' && (strchr(argv[1], '.') || strchr(argv[1], '/')))
        return hbl_cli_main(argc - 1, argv + 1);
    if (argv[1][0] != '-') {
        /* a bare word: a mesh file without extension, or a mistyped command (stat, not
         * open: opening a FIFO would wait for a writer) */
        struct stat st;
        if (stat(argv[1], &st) == 0) return hbl_cli_main(argc - 1, argv + 1);
        fprintf(stderr, "error: unknown command '%s', and no such file (hexbl --help)\n",
                argv[1]);
        return HBL_EXIT_USAGE;
    }
    fprintf(stderr, "error: unknown option '%s' (hexbl --help lists them)\n", argv[1]);
    return HBL_EXIT_USAGE;
}
