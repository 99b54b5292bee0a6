/*
 * bench_disk.c -- speed of the disk-triangulation queries the solver and the layer make
 * (paper 3.2-3.3): hbl_disk_realizable and hbl_disk_lookup inside the tables (every
 * sequence of [1..4]^m, m = 3..8, every rotation), and the construction beyond them.
 * Prints one row per case: calls, seconds, nanoseconds per call.
 */
#include "hexbl.h"

#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int next_seq(int m, int *n, int top)
{
    for (int i = m - 1; i >= 0; i--) {
        if (n[i] < top) {
            n[i]++;
            return 1;
        }
        n[i] = 1;
    }
    return 0;
}

static void row(const char *what, long calls, double secs, long yes)
{
    printf("%-34s calls=%-9ld realizable=%-8ld seconds=%.3f ns/call=%.0f\n", what, calls, yes,
           secs, 1e9 * secs / (double)calls);
}

int main(void)
{
    int n[16];
    for (int pass = 0; pass < 2; pass++) {
        long calls = 0, yes = 0;
        double t0 = now();
        for (int rep = 0; rep < 3; rep++)
            for (int m = 3; m <= 8; m++) {
                for (int i = 0; i < m; i++) n[i] = 1;
                do {
                    calls++;
                    if (pass == 0) {
                        yes += hbl_disk_realizable(m, n);
                    } else {
                        hbl_disk t;
                        int r = 0;
                        if (hbl_disk_lookup(m, n, 4.0, &t, &r, NULL) != HBL_OK) return 1;
                        yes += r;
                        hbl_disk_free(&t);
                    }
                } while (next_seq(m, n, 4));
            }
        row(pass ? "lookup, tables (m 3..8)" : "realizable, tables (m 3..8)", calls,
            now() - t0, yes);
    }
    static const int sizes[] = {9, 10};
    for (int s = 0; s < 2; s++) {
        int m = sizes[s];
        long calls = 0, yes = 0;
        double t0 = now();
        for (int i = 0; i < m; i++) n[i] = 1;
        do {
            hbl_disk t;
            int r = 0;
            calls++;
            if (hbl_disk_lookup(m, n, 4.0, &t, &r, NULL) != HBL_OK) return 1;
            yes += r;
            hbl_disk_free(&t);
        } while (next_seq(m, n, 4));
        char what[64];
        snprintf(what, sizeof what, "lookup, construction (m %d)", m);
        row(what, calls, now() - t0, yes);
    }
    return 0;
}
