/*
 * bench_read.c -- reader benchmark (issue "Foundation"): a generated N-quad MSH 4.1 ASCII
 * surface, read + validate + ideal valences, against a bare pass over the same file that
 * only converts every token with strtod/strtol. Each mode runs in its own process (see
 * bench_read.sh) so that its peak RSS is its own.
 *
 *   bench_read gen FILE N     write a closed quad surface with about N quads (a torus)
 *   bench_read bare FILE      read the file and convert every token (strtod / strtol)
 *   bench_read full FILE      hbl_read + hbl_surface_build + hbl_ideal_compute
 *
 * Prints one line: mode, quads, seconds, quads/s, peak RSS in MB and bytes per quad.
 */
#include "hexbl.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* user + system CPU seconds of this process: steadier than wall time on a shared machine */
static double cpu_seconds(void)
{
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec +
           (double)ru.ru_stime.tv_sec + 1e-6 * (double)ru.ru_stime.tv_usec;
}

static double peak_rss_mb(void)
{
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return (double)ru.ru_maxrss / 1024.0; /* Linux: kilobytes */
}

/* A torus of nu x nv quads (watertight, genus 1), streamed to the file. */
static int gen(const char *path, long n)
{
    long nu = (long)sqrt((double)n * 2.0), nv = n / nu;
    if (nu < 3 || nv < 3) return 1;
    FILE *f = fopen(path, "w");
    if (!f) return 1;
    long np = nu * nv;
    fprintf(f, "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 %ld 1 %ld\n2 1 0 %ld\n", np, np, np);
    for (long i = 1; i <= np; i++) fprintf(f, "%ld\n", i);
    const double R = 3.0, r = 1.0, pi = 3.14159265358979323846;
    for (long i = 0; i < nu; i++)
        for (long j = 0; j < nv; j++) {
            double u = 2 * pi * (double)i / (double)nu, v = 2 * pi * (double)j / (double)nv;
            fprintf(f, "%.16g %.16g %.16g\n", (R + r * cos(v)) * cos(u), (R + r * cos(v)) * sin(u),
                    r * sin(v));
        }
    fprintf(f, "$EndNodes\n$Elements\n1 %ld 1 %ld\n2 1 3 %ld\n", np, np, np);
    long t = 1;
    for (long i = 0; i < nu; i++)
        for (long j = 0; j < nv; j++) {
            long a = i * nv + j + 1, b = ((i + 1) % nu) * nv + j + 1;
            long c = ((i + 1) % nu) * nv + (j + 1) % nv + 1, d = i * nv + (j + 1) % nv + 1;
            fprintf(f, "%ld %ld %ld %ld %ld\n", t++, a, b, c, d);
        }
    fprintf(f, "$EndElements\n");
    return fclose(f) != 0;
}

static char *slurp(const char *path, size_t *size)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *b = malloc((size_t)n + 1);
    if (b && fread(b, 1, (size_t)n, f) != (size_t)n) {
        free(b);
        b = NULL;
    }
    fclose(f);
    if (b) b[n] = '\0';
    *size = (size_t)n;
    return b;
}

/* The baseline: load the file, convert every whitespace-separated token that starts like a
 * number (strtol if it has no '.', 'e' or 'E', strtod otherwise), keep a checksum so the
 * work cannot be optimised away. */
static int bare(const char *path)
{
    double t0 = now();
    size_t size;
    char *b = slurp(path, &size);
    if (!b) return 1;
    double sum = 0;
    long tokens = 0;
    char *p = b, *end = b + size;
    while (p < end) {
        while (p < end && (*p == ' ' || *p == '\n' || *p == '\r' || *p == '\t')) p++;
        if (p >= end) break;
        char *q = p;
        int isfloat = 0;
        while (q < end && *q != ' ' && *q != '\n' && *q != '\r' && *q != '\t') {
            isfloat |= *q == '.' || *q == 'e' || *q == 'E';
            q++;
        }
        if (*p != '$') {
            if (isfloat) sum += strtod(p, NULL);
            else sum += (double)strtol(p, NULL, 10);
            tokens++;
        }
        p = q;
    }
    double t = now() - t0;
    free(b);
    printf("bare  tokens=%ld checksum=%.6g seconds=%.3f cpu=%.3f peak_rss_mb=%.1f\n", tokens, sum, t,
           cpu_seconds(), peak_rss_mb());
    return 0;
}

static void log_line(void *user, int level, const char *line)
{
    (void)user;
    if (level >= 2 && getenv("HEXBL_VERBOSE")) fprintf(stderr, "  %s\n", line);
}

static int full(const char *path)
{
    double t0 = now();
    hbl_diag d = {0};
    d.log = log_line;
    hbl_soup soup;
    if (hbl_read(path, HBL_FMT_AUTO, &soup, &d) != HBL_OK) {
        fprintf(stderr, "error: %s\n", d.message);
        return 1;
    }
    double t1 = now();
    hbl_surface s;
    int64_t nq = soup.n_faces;
    if (hbl_surface_build_take(&soup, path, &s, &d) != HBL_OK) {
        fprintf(stderr, "error: %s\n", d.message);
        return 1;
    }
    double t2 = now();
    hbl_ideal id;
    if (hbl_ideal_compute(&s, &id, &d) != HBL_OK) return 1;
    double t3 = now();
    double rss = peak_rss_mb();
    printf("full  quads=%lld read=%.3f surface=%.3f ideal=%.3f seconds=%.3f cpu=%.3f quads_per_s=%.3g "
           "peak_rss_mb=%.1f bytes_per_quad=%.0f\n",
           (long long)nq, t1 - t0, t2 - t1, t3 - t2, t3 - t0, cpu_seconds(), (double)nq / (t3 - t0), rss,
           rss * 1024 * 1024 / (double)nq);
    hbl_ideal_free(&id);
    hbl_surface_free(&s);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc == 4 && !strcmp(argv[1], "gen")) return gen(argv[2], strtol(argv[3], NULL, 10));
    if (argc == 3 && !strcmp(argv[1], "bare")) return bare(argv[2]);
    if (argc == 3 && !strcmp(argv[1], "full")) return full(argv[2]);
    fprintf(stderr, "usage: bench_read gen FILE N | bare FILE | full FILE\n");
    return 1;
}
