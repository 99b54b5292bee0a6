/*
 * io_read.c -- reader benchmark (make bench): a 1M-quad MSH 4.1 ASCII file (a closed
 * torus), read with hbl_read_buffer, against a bare strtod/strtol pass over the same
 * tokens of the same buffer (the goal is within 2x), and the peak memory of a fresh
 * process that reads the file and validates the surface with hbl_surface_build (goal:
 * under 300 bytes per quad), and the time of read + validate + ideal valences against the
 * same bare pass (goal: within 2x).
 *
 * Usage: io_read [N]   (an N x N torus of quads, default 1000; the file goes to $TMPDIR)
 * Output: TSV rows "name value unit".
 */
#include "hexbl.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* An N x N quad torus (closed, so that it validates) with coordinates printed with 16
 * digits, as Gmsh does. */
static int write_torus(const char *path, long n)
{
    FILE *f = fopen(path, "w");
    if (!f) return -1;
    long nv = n * n, nq = n * n;
    const double pi = 3.14159265358979323846;
    fprintf(f, "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Entities\n0 0 1 0\n"
               "1 -3 -3 -1 3 3 1 0 0\n$EndEntities\n$Nodes\n1 %ld 1 %ld\n2 1 0 %ld\n",
            nv, nv, nv);
    for (long i = 1; i <= nv; i++) fprintf(f, "%ld\n", i);
    for (long j = 0; j < n; j++)
        for (long i = 0; i < n; i++) {
            double u = 2 * pi * (double)i / (double)n, v = 2 * pi * (double)j / (double)n;
            fprintf(f, "%.16g %.16g %.16g\n", (2 + cos(v)) * cos(u), (2 + cos(v)) * sin(u),
                    sin(v));
        }
    fprintf(f, "$EndNodes\n$Elements\n1 %ld 1 %ld\n2 1 3 %ld\n", nq, nq, nq);
    long t = 1;
    for (long j = 0; j < n; j++)
        for (long i = 0; i < n; i++) {
            long a = j * n + i + 1, b = j * n + (i + 1) % n + 1;
            long c = ((j + 1) % n) * n + (i + 1) % n + 1, d = ((j + 1) % n) * n + i + 1;
            fprintf(f, "%ld %ld %ld %ld %ld\n", t++, a, b, c, d);
        }
    fputs("$EndElements\n", f);
    return fclose(f);
}

static char *load(const char *path, size_t *size)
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

/* The baseline: every token of the file, strtod for those with a '.', 'e' or 'E',
 * strtol for the others, '$' lines skipped. The sums keep the compiler honest. */
static double bare_pass(const char *b, size_t n, long *ntok)
{
    const char *p = b, *e = b + n;
    double sum = 0;
    long k = 0;
    while (p < e) {
        while (p < e && (*p == ' ' || *p == '\n' || *p == '\r' || *p == '\t')) p++;
        if (p >= e) break;
        if (*p == '$') {
            while (p < e && *p != '\n') p++;
            continue;
        }
        const char *q = p;
        int real = 0;
        while (q < e && *q != ' ' && *q != '\n' && *q != '\r' && *q != '\t') {
            if (*q == '.' || *q == 'e' || *q == 'E') real = 1;
            q++;
        }
        char *end;
        if (real) sum += strtod(p, &end);
        else sum += (double)strtol(p, &end, 10);
        k++;
        p = end > p ? end : q;
    }
    *ntok = k;
    return sum;
}

static long vm_hwm_kb(void)
{
    FILE *f = fopen("/proc/self/status", "r");
    if (!f) return -1;
    char line[256];
    long v = -1;
    while (fgets(line, sizeof line, f))
        if (!strncmp(line, "VmHWM:", 6)) v = atol(line + 6);
    fclose(f);
    return v;
}

/* Peak memory of a fresh process that reads the file (hbl_read: file buffer + soup) and
 * then validates the surface; res = {start, after read, after validation} in kB. */
static int child_peaks_kb(const char *path, long res[3])
{
    int fd[2];
    if (pipe(fd) != 0) return -1;
    pid_t pid = fork();
    if (pid == 0) {
        long r[3] = {vm_hwm_kb(), -1, -1};
        hbl_soup s;
        hbl_surface surf;
        hbl_diag d = {0};
        if (hbl_read(path, HBL_FMT_AUTO, &s, &d) == HBL_OK) {
            r[1] = vm_hwm_kb();
            if (hbl_surface_build(&s, path, &surf, &d) == HBL_OK) r[2] = vm_hwm_kb();
            else fprintf(stderr, "validation failed: %s\n", d.message);
            hbl_surface_free(&surf);
        }
        hbl_soup_free(&s);
        if (write(fd[1], r, sizeof r) != (ssize_t)sizeof r) _exit(1);
        _exit(0);
    }
    close(fd[1]);
    int ok = read(fd[0], res, 3 * sizeof(long)) == (ssize_t)(3 * sizeof(long));
    close(fd[0]);
    waitpid(pid, NULL, 0);
    return ok ? 0 : -1;
}

int main(int argc, char **argv)
{
    long n = argc > 1 ? atol(argv[1]) : 1000;
    const char *tmp = getenv("TMPDIR");
    char dir[512], path[600];
    snprintf(dir, sizeof dir, "%s/hexbl-bench-XXXXXX", tmp && *tmp ? tmp : "/tmp");
    if (!mkdtemp(dir)) {
        fprintf(stderr, "cannot create a temporary folder: %s\n", strerror(errno));
        return 1;
    }
    snprintf(path, sizeof path, "%s/torus.msh", dir);
    if (write_torus(path, n) != 0) {
        fprintf(stderr, "cannot write %s\n", path);
        return 1;
    }
    long nq = n * n;
    /* memory first, while this process is still small: the child inherits its pages */
    long res[3] = {-1, -1, -1};
    if (child_peaks_kb(path, res) == 0 && res[1] > 0) {
        printf("read_peak_bytes_per_quad\t%.1f\t(peak RSS %ld kB - start %ld kB, file "
               "buffer included)\n",
               (double)(res[1] - res[0]) * 1024.0 / (double)nq, res[1], res[0]);
        if (res[2] > 0)
            printf("read_validate_peak_bytes_per_quad\t%.1f\t(goal < 300; peak %ld kB)\n",
                   (double)(res[2] - res[0]) * 1024.0 / (double)nq, res[2]);
    }
    size_t size = 0;
    char *buf = load(path, &size);
    if (!buf) return 1;
    printf("quads\t%ld\nfile_bytes\t%zu\n", nq, size);

    double best_read = 1e30, best_bare = 1e30, best_file = 1e30, best_full = 1e30, best_bare_file = 1e30, best_full_file = 1e30, chk = 0;
    long ntok = 0;
    hbl_soup s;
    size_t soup_bytes = 0;
    for (int rep = 0; rep < 3; rep++) {
        double t0 = now();
        hbl_diag d = {0};
        if (hbl_read_buffer(buf, size, HBL_FMT_MSH41, path, &s, &d) != HBL_OK) {
            fprintf(stderr, "read failed: %s\n", d.message);
            return 1;
        }
        double t1 = now();
        soup_bytes = (size_t)s.n_points * (24 + 4) + (size_t)s.n_faces * (8 + 4 + 8) +
                     (size_t)s.face_off[s.n_faces] * 4;
        if (s.n_faces != nq) return 1;
        hbl_soup_free(&s);
        chk += bare_pass(buf, size, &ntok);
        double t2 = now();
        if (hbl_read(path, HBL_FMT_AUTO, &s, NULL) != HBL_OK) return 1;
        double t3 = now();
        hbl_soup_free(&s);
        /* the whole first stage of the pipeline: read + validate + ideal valences */
        hbl_surface surf;
        hbl_ideal id;
        if (hbl_read_buffer(buf, size, HBL_FMT_MSH41, path, &s, NULL) != HBL_OK ||
            hbl_surface_build_take(&s, path, &surf, NULL) != HBL_OK)
            return 1;
        if (hbl_ideal_compute(&surf, &id, NULL) != HBL_OK) return 1;
        double t4 = now();
        hbl_ideal_free(&id);
        hbl_surface_free(&surf);
        if (t4 - t3 < best_full) best_full = t4 - t3;
        /* the same two with the file loaded from disk each time, as a user runs them */
        size_t fsize = 0;
        char *fbuf = load(path, &fsize);
        if (!fbuf) return 1;
        chk += bare_pass(fbuf, fsize, &ntok);
        free(fbuf);
        double t5 = now();
        if (hbl_read(path, HBL_FMT_AUTO, &s, NULL) != HBL_OK ||
            hbl_surface_build_take(&s, path, &surf, NULL) != HBL_OK)
            return 1;
        if (hbl_ideal_compute(&surf, &id, NULL) != HBL_OK) return 1;
        double t6 = now();
        hbl_ideal_free(&id);
        hbl_surface_free(&surf);
        if (t5 - t4 < best_bare_file) best_bare_file = t5 - t4;
        if (t6 - t5 < best_full_file) best_full_file = t6 - t5;
        if (t1 - t0 < best_read) best_read = t1 - t0;
        if (t2 - t1 < best_bare) best_bare = t2 - t1;
        if (t3 - t2 < best_file) best_file = t3 - t2;
    }
    printf("read_buffer_s\t%.3f\nbare_strtod_strtol_s\t%.3f\tover %ld tokens (checksum %.6g)\n"
           "read_vs_bare\t%.2f\tx\nread_file_s\t%.3f\tincluding loading the file\n"
           "read_validate_ideal_s\t%.3f\t(%.3g quads/s)\nread_validate_ideal_vs_bare\t%.2f\tx (goal <= 2)\n",
           best_read, best_bare, ntok, chk, best_read / best_bare, best_file, best_full,
           (double)nq / best_full, best_full / best_bare);
    printf("with_file_loading_bare_s\t%.3f\nwith_file_loading_read_validate_ideal_s\t%.3f\n"
           "with_file_loading_ratio\t%.2f\tx (goal <= 2)\n",
           best_bare_file, best_full_file, best_full_file / best_bare_file);
    /* writers, on the soup just read: ASCII and binary MSH 4.1, VTK */
    if (hbl_read_buffer(buf, size, HBL_FMT_MSH41, path, &s, NULL) == HBL_OK) {
        static const struct { const char *file; hbl_format fmt; int binary; } w[] = {
            {"out.msh", HBL_FMT_MSH41, 0}, {"outb.msh", HBL_FMT_MSH41, 1}, {"out.vtk", HBL_FMT_VTK, 0}};
        for (int i = 0; i < 3; i++) {
            char out[700];
            snprintf(out, sizeof out, "%s/%s", dir, w[i].file);
            hbl_write_options o;
            memset(&o, 0, sizeof o);
            o.binary = w[i].binary;
            double t0 = now();
            hbl_status st = hbl_write(out, w[i].fmt, &s, &o, NULL);
            double t1 = now();
            printf("write_%s_s\t%.3f%s\n", w[i].file, t1 - t0, st == HBL_OK ? "" : "\tFAILED");
            remove(out);
        }
        hbl_soup_free(&s);
    }
    printf("soup_bytes_per_quad\t%.1f\n", (double)soup_bytes / (double)nq);
    free(buf);
    remove(path);
    rmdir(dir);
    return 0;
}
