/*
 * io.c -- format dispatch for readers and writers, whole-file loading, atomic output.
 *
 * Readers work on a memory buffer (the whole file), which keeps them simple, lets the
 * fuzzers call them directly, and lets every count be checked against the bytes that
 * are actually there. Writers write to a temporary file in the target folder that is
 * renamed over the target only when everything succeeded.
 */
#define _POSIX_C_SOURCE 200809L
#include "hbl_internal.h"

#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

void hbl_soup_free(hbl_soup *s)
{
    if (!s) return;
    free(s->xyz);
    free(s->point_tag);
    free(s->point_fixed);
    free(s->face_off);
    free(s->face_vtx);
    free(s->face_tag);
    free(s->face_line);
    free(s->hex_vtx);
    free(s->hex_tag);
    free(s->hex_layer);
    free(s->groups);
    memset(s, 0, sizeof *s);
}

hbl_format hbl_format_from_name(const char *name)
{
    static const struct { const char *name; hbl_format fmt; } names[] = {
        {"msh", HBL_FMT_MSH41},  {"msh4", HBL_FMT_MSH41}, {"msh41", HBL_FMT_MSH41},
        {"msh2", HBL_FMT_MSH22}, {"msh22", HBL_FMT_MSH22}, {"obj", HBL_FMT_OBJ},
        {"off", HBL_FMT_OFF},    {"mesh", HBL_FMT_MEDIT},  {"medit", HBL_FMT_MEDIT},
        {"vtk", HBL_FMT_VTK},
    };
    if (!name) return HBL_FMT_AUTO;
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
        if (!strcasecmp(name, names[i].name)) return names[i].fmt;
    return HBL_FMT_AUTO;
}

hbl_format hbl_format_from_path(const char *path)
{
    const char *dot = path ? strrchr(path, '.') : NULL;
    const char *slash = path ? strrchr(path, '/') : NULL;
    if (!dot || (slash && dot < slash)) return HBL_FMT_AUTO;
    return hbl_format_from_name(dot + 1);
}

static const char *format_label(hbl_format f)
{
    switch (f) {
    case HBL_FMT_MSH41: return "MSH 4.1";
    case HBL_FMT_MSH22: return "MSH 2.2";
    case HBL_FMT_OBJ: return "OBJ";
    case HBL_FMT_OFF: return "OFF";
    case HBL_FMT_MEDIT: return "MEDIT";
    case HBL_FMT_VTK: return "VTK";
    case HBL_FMT_AUTO: break;
    }
    return "unknown";
}

/* Compressed files are the usual surprise (the shared corpus ships .msh.gz): say so. */
static hbl_status unknown_format(const char *name, hbl_diag *d)
{
    size_t n = strlen(name);
    if (n > 3 && !strcasecmp(name + n - 3, ".gz"))
        return hbli_fail(d, HBL_ERR_USAGE, "unknown-format", 0, 0,
                         "%s: compressed files are not read: unpack it first (gzip -dc)",
                         name);
    return hbli_fail(d, HBL_ERR_USAGE, "unknown-format", 0, 0,
                     "%s: cannot tell the format from the extension (use --format)", name);
}

hbl_status hbl_read_buffer(const char *data, size_t size, hbl_format fmt, const char *name,
                           hbl_soup *out, hbl_diag *d)
{
    memset(out, 0, sizeof *out);
    if (!name) name = "<buffer>";
    if (fmt == HBL_FMT_AUTO) fmt = hbl_format_from_path(name);
    hbl_status st;
    switch (fmt) {
    case HBL_FMT_MSH41:
    case HBL_FMT_MSH22: st = hbli_read_msh(data, size, name, out, d); break;
    case HBL_FMT_OBJ: st = hbli_read_obj(data, size, name, out, d); break;
    case HBL_FMT_OFF: st = hbli_read_off(data, size, name, out, d); break;
    case HBL_FMT_MEDIT: st = hbli_read_medit(data, size, name, out, d); break;
    case HBL_FMT_VTK: st = hbli_read_vtk(data, size, name, out, d); break;
    default:
        return unknown_format(name, d);
    }
    if (st != HBL_OK) hbl_soup_free(out);
    return st;
}

/* Load a whole file. The buffer gets a terminating NUL (not counted in *size) so that
 * readers can stop on it safely. Only a regular file is read (a directory, a FIFO, a
 * device such as /dev/zero is refused before any byte is read: opened without blocking,
 * then fstat), and never more than its size at the time it was opened, so what a reader
 * gets, and allocates from, is bounded by the file's size. */
hbl_status hbli_load_file(const char *path, char **data, size_t *size, hbl_diag *d)
{
    *data = NULL;
    *size = 0;
    int fd = open(path, O_RDONLY | O_NONBLOCK);
    if (fd < 0)
        return hbli_fail(d, HBL_ERR_IO, "cannot-open", 0, 0, "%s: cannot open: %s", path,
                         strerror(errno));
    struct stat st;
    if (fstat(fd, &st) != 0) {
        int e = errno;
        close(fd);
        return hbli_fail(d, HBL_ERR_IO, "cannot-open", 0, 0, "%s: cannot open: %s", path,
                         strerror(e));
    }
    if (!S_ISREG(st.st_mode)) {
        close(fd);
        return hbli_fail(d, HBL_ERR_IO, "not-a-file", 0, 0, "%s: not a regular file (%s)",
                         path, S_ISDIR(st.st_mode) ? "a directory"
                               : S_ISFIFO(st.st_mode) ? "a FIFO"
                               : S_ISCHR(st.st_mode) || S_ISBLK(st.st_mode) ? "a device"
                                                                             : "a special file");
    }
    int fl = fcntl(fd, F_GETFL);
    if (fl >= 0) (void)fcntl(fd, F_SETFL, fl & ~O_NONBLOCK);
    if (st.st_size < 0 || (uint64_t)st.st_size >= (uint64_t)SIZE_MAX - 1) {
        close(fd);
        return hbli_fail(d, HBL_ERR_IO, "too-large", 0, 0, "%s: file too large", path);
    }
    size_t cap = (size_t)st.st_size;
    char *buf = malloc(cap + 1);
    if (!buf) {
        close(fd);
        return hbli_nomem(d, path);
    }
    size_t len = 0;
    while (len < cap) {
        ssize_t got = read(fd, buf + len, cap - len);
        if (got < 0 && errno == EINTR) continue;
        if (got < 0) {
            int e = errno;
            free(buf);
            close(fd);
            return hbli_fail(d, HBL_ERR_IO, "read-error", 0, 0, "%s: read error: %s", path,
                             strerror(e));
        }
        if (got == 0) break; /* the file shrank meanwhile: what is there */
        len += (size_t)got;
    }
    close(fd);
    buf[len] = '\0';
    *data = buf;
    *size = len;
    return HBL_OK;
}

hbl_status hbl_read(const char *path, hbl_format fmt, hbl_soup *out, hbl_diag *d)
{
    memset(out, 0, sizeof *out);
    if (fmt == HBL_FMT_AUTO) fmt = hbl_format_from_path(path);
    if (fmt == HBL_FMT_AUTO) return unknown_format(path, d);
    char *data = NULL;
    size_t size = 0;
    hbl_status st = hbli_load_file(path, &data, &size, d);
    if (st != HBL_OK) return st;
    st = hbl_read_buffer(data, size, fmt, path, out, d);
    free(data);
    return st;
}

/* ---- staged outputs ---------------------------------------------------------------- */

/* A new file with a short name in the folder of path: "<folder>/.hbl<pid>_<n>.tmp", n the
 * first number not taken (O_EXCL), so the name stays far below the 255-byte limit of a
 * file name whatever the length of path's own name, and two staged outputs of one process
 * never collide. The permissions are those fopen() would give (0666 less the umask). */
hbl_status hbli_tmp_create(const char *path, FILE **f_out, char **tmp_out, hbl_diag *d)
{
    *tmp_out = NULL;
    *f_out = NULL;
    const char *slash = strrchr(path, '/');
    size_t dir_len = slash ? (size_t)(slash - path) + 1 : 0;
    size_t n = dir_len + 48;
    char *tmp = malloc(n);
    if (!tmp) return hbli_nomem(d, "file name");
    memcpy(tmp, path, dir_len);
    int fd = -1;
    for (int k = 0; k < 10000 && fd < 0; k++) {
        snprintf(tmp + dir_len, n - dir_len, ".hbl%ld_%d.tmp", (long)getpid(), k);
        fd = open(tmp, O_WRONLY | O_CREAT | O_EXCL, 0666);
        if (fd < 0 && errno != EEXIST) break;
    }
    FILE *f = fd >= 0 ? fdopen(fd, "wb") : NULL;
    if (!f) {
        int e = errno;
        if (fd >= 0) {
            close(fd);
            remove(tmp);
        }
        free(tmp);
        return hbli_fail(d, HBL_ERR_IO, "cannot-write", 0, 0,
                         "%s: cannot create a file there: %s", path, strerror(e));
    }
    *tmp_out = tmp;
    *f_out = f;
    return HBL_OK;
}

static hbl_status stage_begin(const char *path, hbl_output *o, FILE **f, hbl_diag *d)
{
    memset(o, 0, sizeof *o);
    o->path = malloc(strlen(path) + 1);
    if (!o->path) return hbli_nomem(d, "file name");
    strcpy(o->path, path);
    hbl_status st = hbli_tmp_create(path, f, &o->tmp, d);
    if (st != HBL_OK) {
        free(o->path);
        o->path = NULL;
    }
    return st;
}

/* Close the temporary file; on any failure remove it and return the error. */
static hbl_status stage_end(hbl_output *o, FILE *f, hbl_status st, hbl_diag *d)
{
    if (ferror(f) && st == HBL_OK)
        st = hbli_fail(d, HBL_ERR_IO, "write-error", 0, 0, "%s: write error", o->path);
    if (fclose(f) != 0 && st == HBL_OK)
        st = hbli_fail(d, HBL_ERR_IO, "write-error", 0, 0, "%s: write error: %s", o->path,
                       strerror(errno));
    if (st != HBL_OK) hbl_output_discard(o);
    return st;
}

hbl_status hbl_write_staged(const char *path, hbl_format fmt, const hbl_soup *s,
                            const hbl_write_options *opts, hbl_output *o, hbl_diag *d)
{
    hbl_write_options defaults;
    memset(&defaults, 0, sizeof defaults);
    memset(o, 0, sizeof *o);
    if (!opts) opts = &defaults;
    if (fmt == HBL_FMT_AUTO) fmt = hbl_format_from_path(path);
    if (fmt == HBL_FMT_AUTO)
        return hbli_fail(d, HBL_ERR_USAGE, "unknown-format", 0, 0,
                         "%s: cannot tell the output format from the extension", path);
    switch (fmt) {
    case HBL_FMT_MSH41: case HBL_FMT_MSH22: case HBL_FMT_MEDIT: case HBL_FMT_VTK:
    case HBL_FMT_OBJ: case HBL_FMT_OFF: break;
    default:
        return hbli_fail(d, HBL_ERR_USAGE, "unsupported-format", 0, 0,
                         "%s: cannot write %s files", path, format_label(fmt));
    }
    FILE *f;
    hbl_status st = stage_begin(path, o, &f, d);
    if (st != HBL_OK) return st;
    switch (fmt) {
    case HBL_FMT_MSH41: st = hbli_write_msh41(f, s, opts, d); break;
    case HBL_FMT_MSH22: st = hbli_write_msh22(f, s, opts, d); break;
    case HBL_FMT_MEDIT: st = hbli_write_medit(f, s, opts, d); break;
    case HBL_FMT_VTK: st = hbli_write_vtk(f, s, opts, d); break;
    case HBL_FMT_OBJ: st = hbli_write_obj(f, s, opts, d); break;
    default: st = hbli_write_off(f, s, opts, d); break;
    }
    return stage_end(o, f, st, d);
}

hbl_status hbl_text_write_staged(const char *path, const char *text, hbl_output *o,
                                 hbl_diag *d)
{
    FILE *f;
    hbl_status st = stage_begin(path, o, &f, d);
    if (st != HBL_OK) return st;
    if (fputs(text, f) < 0)
        st = hbli_fail(d, HBL_ERR_IO, "write-error", 0, 0, "%s: write error: %s", path,
                       strerror(errno));
    return stage_end(o, f, st, d);
}

hbl_status hbl_output_commit(hbl_output *o, hbl_diag *d)
{
    if (!o || !o->tmp) return HBL_OK;
    hbl_status st = HBL_OK;
    if (rename(o->tmp, o->path) != 0) {
        st = hbli_fail(d, HBL_ERR_IO, "cannot-rename", 0, 0, "cannot rename %s to %s: %s",
                       o->tmp, o->path, strerror(errno));
        remove(o->tmp);
    }
    free(o->tmp);
    free(o->path);
    memset(o, 0, sizeof *o);
    return st;
}

void hbl_output_discard(hbl_output *o)
{
    if (!o) return;
    if (o->tmp) remove(o->tmp);
    free(o->tmp);
    free(o->path);
    memset(o, 0, sizeof *o);
}

hbl_status hbl_write(const char *path, hbl_format fmt, const hbl_soup *s,
                     const hbl_write_options *opts, hbl_diag *d)
{
    hbl_output o;
    hbl_status st = hbl_write_staged(path, fmt, s, opts, &o, d);
    if (st != HBL_OK) return st;
    return hbl_output_commit(&o, d);
}
