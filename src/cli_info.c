/* cli_info.c -- `hexbl info FILE [--json]` (being written). */
#include "cli.h"
int hbl_cli_info(int argc, char **argv)
{
    (void)argc; (void)argv;
    fprintf(stderr, "error: info not implemented yet\n");
    return HBL_EXIT_INTERNAL;
}
