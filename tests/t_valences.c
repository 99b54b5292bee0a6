/*
 * t_valences.c -- the decomposition and global solve (decompose.c, solve.c, paper 4.4)
 * on every mesh of tests/data and ../shared/corpus, and on surfaces built in code.
 *
 * Properties: every final vertex sequence is realizable (checked here against the disk
 * tables, hbl_disk_realizable); valences are in
 * 1..4; every sub-problem of the final decomposition was solved; the same input gives
 * the same valences twice; user constraints are honoured or reported.
 *
 * Meshes are read with hbl_read; while the readers are not in this branch, a minimal
 * test-local reader of MSH 4.1 ASCII / OBJ / OFF stands in (the test says which).
 */
#include "test.h"

#include "hexbl.h"
#include "testmesh.h"

#include <dirent.h>
#include <math.h>
#include <stdint.h>

/* ---- minimal local reader (quads and triangles only) ------------------------------- */

static char *slurp(const char *path, size_t *n)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    size_t cap = 1 << 16, len = 0;
    char *b = malloc(cap + 1);
    for (size_t got; b && (got = fread(b + len, 1, cap - len, f)) > 0;) {
        len += got;
        if (len == cap) {
            char *nb = realloc(b, 2 * cap + 1);
            if (!nb) {
                free(b);
                b = NULL;
                break;
            }
            b = nb;
            cap *= 2;
        }
    }
    fclose(f);
    if (b) b[len] = 0;
    *n = len;
    return b;
}

typedef struct soup_b {
    hbl_soup *s;
    int64_t pcap, fcap, ccap;
} soup_b;

static void add_point(soup_b *b, double x, double y, double z)
{
    hbl_soup *s = b->s;
    tm_grow((void **)&s->xyz, &b->pcap, 3 * (s->n_points + 1), sizeof(double));
    s->xyz[3 * s->n_points] = x;
    s->xyz[3 * s->n_points + 1] = y;
    s->xyz[3 * s->n_points + 2] = z;
    s->n_points++;
}

static void add_face(soup_b *b, int n, const int32_t *v)
{
    hbl_soup *s = b->s;
    int64_t before = b->fcap;
    tm_grow((void **)&s->face_off, &b->fcap, s->n_faces + 2, sizeof(int64_t));
    if (b->fcap != before || !s->face_tag)
        s->face_tag = realloc(s->face_tag, (size_t)b->fcap * sizeof(int32_t));
    if (s->n_faces == 0) s->face_off[0] = 0;
    int64_t o = s->face_off[s->n_faces];
    tm_grow((void **)&s->face_vtx, &b->ccap, o + n, sizeof(int32_t));
    for (int k = 0; k < n; k++) s->face_vtx[o + k] = v[k];
    s->face_tag[s->n_faces] = 1;
    s->face_off[s->n_faces + 1] = o + n;
    s->n_faces++;
}

static int local_read(const char *path, hbl_soup *out)
{
    memset(out, 0, sizeof *out);
    size_t n;
    char *buf = slurp(path, &n);
    if (!buf) return -1;
    soup_b b = {out, 0, 0, 0};
    const char *ext = strrchr(path, '.');
    char *p = buf;
    int ok = 1;
    if (ext && !strcmp(ext, ".obj")) {
        for (char *line = p; line && *line;) {
            char *nl = strchr(line, '\n');
            if (nl) *nl = 0;
            if (line[0] == 'v' && line[1] == ' ') {
                double x, y, z;
                if (sscanf(line + 2, "%lf %lf %lf", &x, &y, &z) == 3) add_point(&b, x, y, z);
            } else if (line[0] == 'f' && line[1] == ' ') {
                int32_t v[4];
                int k = sscanf(line + 2, "%d %d %d %d", &v[0], &v[1], &v[2], &v[3]);
                for (int i = 0; i < k; i++) v[i]--;
                if (k >= 3) add_face(&b, k, v);
            }
            line = nl ? nl + 1 : NULL;
        }
    } else if (ext && !strcmp(ext, ".off")) {
        long nv, nf, ne;
        char *q = p;
        if (strncmp(q, "OFF", 3)) ok = 0;
        q += 3;
        if (ok && sscanf(q, "%ld %ld %ld", &nv, &nf, &ne) != 3) ok = 0;
        if (ok) {
            strtol(q, &q, 10);
            strtol(q, &q, 10);
            strtol(q, &q, 10);
            for (long i = 0; i < nv; i++) {
                double x = strtod(q, &q), y = strtod(q, &q), z = strtod(q, &q);
                add_point(&b, x, y, z);
            }
            for (long i = 0; i < nf; i++) {
                int k = (int)strtol(q, &q, 10);
                int32_t v[16];
                for (int j = 0; j < k && j < 16; j++) v[j] = (int32_t)strtol(q, &q, 10);
                if (k >= 3 && k <= 16) add_face(&b, k, v);
            }
        }
    } else {
        /* MSH 4.1 ASCII: $Nodes blocks (tags then coordinates), $Elements types 2 and 3 */
        char *nodes = strstr(p, "$Nodes\n"), *elems = strstr(p, "$Elements\n");
        if (!nodes || !elems || !strstr(p, "\n4.1 0 ")) ok = 0;
        int64_t *map = NULL;
        long maxtag = 0;
        if (ok) {
            char *q = nodes + 7;
            long nb = strtol(q, &q, 10), total = strtol(q, &q, 10);
            strtol(q, &q, 10);
            maxtag = strtol(q, &q, 10);
            (void)total;
            map = calloc((size_t)maxtag + 2, sizeof *map);
            for (long blk = 0; blk < nb && map; blk++) {
                strtol(q, &q, 10);
                strtol(q, &q, 10);
                long para = strtol(q, &q, 10), cnt = strtol(q, &q, 10);
                long *tags = malloc((size_t)(cnt + 1) * sizeof *tags);
                for (long i = 0; i < cnt; i++) tags[i] = strtol(q, &q, 10);
                for (long i = 0; i < cnt; i++) {
                    double x = strtod(q, &q), y = strtod(q, &q), z = strtod(q, &q);
                    if (para) {
                        ok = 0;
                        break;
                    }
                    if (tags[i] >= 1 && tags[i] <= maxtag) map[tags[i]] = out->n_points;
                    add_point(&b, x, y, z);
                }
                free(tags);
            }
            q = elems + 10;
            nb = strtol(q, &q, 10);
            strtol(q, &q, 10);
            strtol(q, &q, 10);
            strtol(q, &q, 10);
            for (long blk = 0; blk < nb && ok; blk++) {
                strtol(q, &q, 10);
                strtol(q, &q, 10);
                long type = strtol(q, &q, 10), cnt = strtol(q, &q, 10);
                int k = type == 2 ? 3 : type == 3 ? 4 : type == 15 ? 1 : type == 1 ? 2 : -1;
                if (k < 0) {
                    ok = 0;
                    break;
                }
                for (long i = 0; i < cnt; i++) {
                    strtol(q, &q, 10);
                    int32_t v[4];
                    for (int j = 0; j < k; j++) {
                        long t = strtol(q, &q, 10);
                        v[j] = (t >= 1 && t <= maxtag) ? (int32_t)map[t] : 0;
                    }
                    if (k >= 3) add_face(&b, k, v);
                }
            }
        }
        free(map);
    }
    free(buf);
    if (!ok || out->n_faces == 0) {
        hbl_soup_free(out);
        return -1;
    }
    return 0;
}

/* hbl_read, or the local reader while the library's readers are not implemented. */
static int read_mesh(const char *path, hbl_soup *soup, int *used_local)
{
    hbl_diag d = {0};
    *used_local = 0;
    if (hbl_read(path, HBL_FMT_AUTO, soup, &d) == HBL_OK) return 0;
    if (strcmp(d.kind, "not-implemented") != 0) return -1;
    *used_local = 1;
    return local_read(path, soup);
}

/* ---- checks -------------------------------------------------------------------------- */


/* HBL_TEST_DUMP=DIR writes every sub-problem as DIR/<mesh>_<index>_<attempt>.hblp (to
 * collect benchmark problems); the test itself writes nothing outside temp dirs. */
static const char *dump_mesh_name;
static void dump_sub(void *user, int32_t index, int32_t attempt, int32_t radius,
                     const hbl_problem *p, const int32_t *var_edge)
{
    (void)var_edge;
    const char *dir = user;
    char path[2048], note[256];
    snprintf(path, sizeof path, "%s/%s_%03d_a%d.hblp", dir, dump_mesh_name, index, attempt);
    snprintf(note, sizeof note, "%s sub-problem %d, attempt %d, radius %d", dump_mesh_name, index,
             attempt, radius);
    hbl_diag d = {0};
    if (hbl_problem_write(path, p, note, &d) != HBL_OK) printf("  dump: %s\n", d.message);
}

/* A host runner that runs the tasks in reverse order (and counts its calls). */
static void backwards_runner(void *host, int64_t n, hbl_task_fn task, void *user)
{
    ++*(int *)host;
    for (int64_t i = n - 1; i >= 0; i--) task(user, i);
}

static hbl_valence_options det_options(void)
{
    hbl_valence_options o;
    memset(&o, 0, sizeof o);
    /* node budgets, not time, so that the result cannot depend on the machine's load */
    o.cp.time_init = o.cp.time_improve = -1;
    o.cp.max_nodes = 1500;
    /* the branch and bound alone: with LNS a third of 1500 nodes goes to it and the corpus
     * run takes 6x longer; tests/t_lns.c checks the search itself */
    o.no_lns = 1;
    return o;
}

/* Solve twice; check realizability, ranges, solved sub-problems, determinism. */
static void print_log(void *user, int level, const char *line)
{
    (void)user;
    (void)level;
    printf("    %s\n", line);
    fflush(stdout);
}

/* Every connected part of the edges with n != 2 (edges sharing a vertex connected), found
 * here by a flood fill of our own, costs no more (Eq. 4) than all 2 on the same edges. */
static void check_parts_cheaper(const char *name, const hbl_surface *s, const hbl_ideal *id,
                                const int8_t *n)
{
    int32_t *part = malloc(((size_t)s->ne + 1) * sizeof *part);
    int32_t *stack = malloc(((size_t)s->ne + 1) * sizeof *stack);
    if (!part || !stack) {
        CHECKF(0, "%s: memory", name);
        free(part);
        free(stack);
        return;
    }
    for (int32_t e = 0; e < s->ne; e++) part[e] = -1;
    int bad = 0;
    const int8_t two = 2;
    for (int32_t e0 = 0; e0 < s->ne; e0++) {
        if (n[e0] == 2 || part[e0] >= 0) continue;
        double mine = 0, ext = 0;
        int32_t top = 0;
        stack[top++] = e0;
        part[e0] = e0;
        while (top) {
            int32_t e = stack[--top];
            mine += hbl_valence_energy(1, id->x + e, n + e);
            ext += hbl_valence_energy(1, id->x + e, &two);
            for (int k = 0; k < 2; k++) {
                int32_t v = s->e_vtx[2 * e + k];
                for (int64_t j = s->star_off[v]; j < s->star_off[v + 1]; j++) {
                    int32_t f = s->star_edge[j];
                    if (n[f] != 2 && part[f] < 0) {
                        part[f] = e0;
                        stack[top++] = f;
                    }
                }
            }
        }
        if (mine > ext + 1e-9) bad++;
    }
    CHECKF(!bad, "%s: %d parts cost more than their extrusion", name, bad);
    free(part);
    free(stack);
}

static void check_surface(const char *name, const hbl_surface *s, int *n_seeded)
{
    hbl_ideal id;
    hbl_diag d = {0};
    if (getenv("HBL_TEST_VERBOSE")) d.log = print_log;
    if (hbl_ideal_compute(s, &id, &d) != HBL_OK) {
        CHECKF(0, "%s: ideal: %s", name, d.message);
        return;
    }
    hbl_valence_options o = det_options();
    if (getenv("HBL_TEST_DUMP")) {
        dump_mesh_name = name;
        o.on_subproblem = dump_sub;
        o.user = getenv("HBL_TEST_DUMP");
    }
    hbl_valences a, b;
    hbl_status st = hbl_valences_compute(s, &id, &o, &a, &d);
    CHECKF(st == HBL_OK, "%s: %s", name, d.message);
    if (st == HBL_OK) {
        CHECKF(tm_all_vertices_realizable(s, a.n), "%s: unrealizable vertex", name);
        int in_range = 1;
        for (int32_t e = 0; e < s->ne; e++) in_range &= a.n[e] >= 1 && a.n[e] <= 4;
        CHECKF(in_range, "%s", name);
        for (int32_t i = 0; i < a.n_sub; i++) CHECKF(a.sub[i].found, "%s: sub-problem %d unsolved", name, i);
        CHECKF(a.n_seeds == 0 || a.n_sub > 0, "%s: seeds but no sub-problem", name);
        /* the last step keeps the cheaper of solver and extrusion part by part */
        CHECKF(a.energy <= a.energy_all2 + 1e-9, "%s: energy %g above the extrusion's %g", name,
               a.energy, a.energy_all2);
        CHECKF(a.energy <= a.energy_solver + 1e-9, "%s: energy %g above the solver's %g", name,
               a.energy, a.energy_solver);
        CHECKF(fabs(a.energy - hbl_valence_energy(s->ne, id.x, a.n)) < 1e-9, "%s: energy", name);
        check_parts_cheaper(name, s, &id, a.n);
        if (a.n_seeds) ++*n_seeded;
        /* edges far from every seed keep the rounded ideal, unless their part went back to
         * the extrusion */
        int far_ok = 1;
        for (int32_t e = 0; e < s->ne; e++)
            if (a.dist[e] < 0 && a.n[e] != id.nstar[e] && a.n[e] != 2) far_ok = 0;
        CHECKF(far_ok, "%s: an edge no seed reaches changed", name);
        /* again with 3 threads, and with a host runner that runs the tasks backwards: the
         * sub-problems of a round in parallel give the same values and figures */
        for (int run = 0; run < 2; run++) {
            hbl_valence_options ob = o;
            int calls = 0;
            if (run == 0) ob.parallel.threads = 3;
            else {
                ob.parallel.run = backwards_runner;
                ob.parallel.host = &calls;
            }
            st = hbl_valences_compute(s, &id, &ob, &b, &d);
            CHECKF(st == HBL_OK && !memcmp(a.n, b.n, (size_t)s->ne), "%s: not deterministic (%s)",
                   name, run == 0 ? "3 threads" : "backwards runner");
            if (st != HBL_OK) continue;
            int same = b.n_sub == a.n_sub && b.n_solved == a.n_solved && b.energy == a.energy;
            for (int32_t i = 0; same && i < a.n_sub; i++)
                same = a.sub[i].nodes == b.sub[i].nodes && a.sub[i].cost == b.sub[i].cost &&
                       a.sub[i].n_vars == b.sub[i].n_vars && a.sub[i].proved == b.sub[i].proved;
            CHECKF(same, "%s: sub-problem figures differ (%s)", name,
                   run == 0 ? "3 threads" : "backwards runner");
            hbl_valences_free(&b);
        }
        hbl_valences_free(&a);
    }
    hbl_ideal_free(&id);
}

static int surface_of(const hbl_soup *soup, const char *name, hbl_surface *s)
{
    hbl_diag d = {0};
    return hbl_surface_build(soup, name, s, &d) == HBL_OK ? 0 : -1;
}

TEST(built_surfaces)
{
    int seeded = 0;
    hbl_soup soup;
    hbl_surface s;
    tm_pyramid(&soup, 2.0, 1.6);
    if (surface_of(&soup, "pyramid", &s) == 0) {
        check_surface("pyramid", &s, &seeded);
        hbl_surface_free(&s);
    } else CHECKF(0, "%s", "pyramid surface");
    hbl_soup_free(&soup);
    tm_lblock(&soup, 3);
    if (surface_of(&soup, "lblock", &s) == 0) {
        check_surface("lblock", &s, &seeded);
        hbl_surface_free(&s);
    } else CHECKF(0, "%s", "lblock surface");
    hbl_soup_free(&soup);
    tm_cube(&soup, 2);
    if (surface_of(&soup, "cube", &s) == 0) {
        check_surface("cube", &s, &seeded);
        hbl_surface_free(&s);
    } else CHECKF(0, "%s", "cube surface");
    hbl_soup_free(&soup);
    CHECK(seeded >= 1); /* the pyramid apex (1,1,1,1) is a seed */
}

TEST(user_constraints)
{
    hbl_soup soup;
    hbl_surface s;
    tm_cube(&soup, 3);
    if (surface_of(&soup, "cube", &s) != 0) {
        CHECKF(0, "%s", "cube surface");
        hbl_soup_free(&soup);
        return;
    }
    hbl_ideal id;
    hbl_diag d = {0};
    CHECK(hbl_ideal_compute(&s, &id, &d) == HBL_OK);
    /* fix one convex cube edge to 2 (ideal 1): the solver must adapt around it */
    int32_t e0 = -1;
    for (int32_t e = 0; e < s.ne && e0 < 0; e++)
        if (id.nstar[e] == 1) e0 = e;
    CHECK(e0 >= 0);
    hbl_valence_options o = det_options();
    int8_t two = 2;
    o.n_fixed = 1;
    o.fixed_edge = &e0;
    o.fixed_value = &two;
    hbl_valences v;
    hbl_status st = hbl_valences_compute(&s, &id, &o, &v, &d);
    CHECKF(st == HBL_OK, "%s", d.message);
    if (st == HBL_OK) {
        CHECK(v.n[e0] == 2);
        CHECK(tm_all_vertices_realizable(&s, v.n));
        hbl_valences_free(&v);
    }
    /* one valence along all edges with ideal 1 and one flat edge: feasible (all 2) */
    int32_t *grp = malloc((size_t)s.ne * sizeof *grp), ng = 0, flat = -1;
    for (int32_t e = 0; e < s.ne; e++) {
        if (id.nstar[e] == 1) grp[ng++] = e;
        else if (flat < 0) flat = e;
    }
    grp[ng++] = flat;
    int64_t off[2] = {0, ng};
    o = det_options();
    o.n_groups = 1;
    o.group_off = off;
    o.group_edge = grp;
    st = hbl_valences_compute(&s, &id, &o, &v, &d);
    CHECKF(st == HBL_OK, "%s", d.message);
    if (st == HBL_OK) {
        int same = 1;
        for (int32_t i = 0; i < ng; i++) same &= v.n[grp[i]] == v.n[grp[0]];
        CHECK(same);
        CHECK(tm_all_vertices_realizable(&s, v.n));
        hbl_valences_free(&v);
    }
    /* a cube corner with its three edges fixed to 1, 1, 2 has no disk triangulation */
    int32_t c = s.e_vtx[2 * e0], fe[3];
    int8_t fv[3] = {1, 1, 2};
    int k = 0;
    for (int64_t j = s.star_off[c]; j < s.star_off[c + 1] && k < 3; j++) fe[k++] = s.star_edge[j];
    if (k == 3 && s.star_off[c + 1] - s.star_off[c] == 3) {
        o = det_options();
        o.n_fixed = 3;
        o.fixed_edge = fe;
        o.fixed_value = fv;
        hbl_diag d2 = {0};
        st = hbl_valences_compute(&s, &id, &o, &v, &d2);
        CHECKF(st == HBL_ERR_INFEASIBLE, "status %d: %s", st, d2.message);
        if (st == HBL_OK) hbl_valences_free(&v);
    }
    free(grp);
    hbl_ideal_free(&id);
    hbl_surface_free(&s);
    hbl_soup_free(&soup);
}

static void check_folder(const char *dir, int *n_files, int *n_seeded, int *n_local, const char *tmp)
{
    DIR *D = opendir(dir);
    if (!D) return;
    char *names[256];
    int nn = 0;
    for (struct dirent *de; (de = readdir(D)) && nn < 256;) {
        const char *x = de->d_name;
        size_t L = strlen(x);
        int take = (L > 4 && (!strcmp(x + L - 4, ".msh") || !strcmp(x + L - 4, ".obj") ||
                              !strcmp(x + L - 4, ".off"))) ||
                   (L > 7 && !strcmp(x + L - 7, ".msh.gz"));
        if (take && !strstr(x, "msh22") && strncmp(x, "surf_", 5)) names[nn++] = strdup(x);
    }
    closedir(D);
    /* readdir order is not sorted: sort for a stable report */
    for (int i = 1; i < nn; i++)
        for (int j = i; j > 0 && strcmp(names[j - 1], names[j]) > 0; j--) {
            char *t = names[j];
            names[j] = names[j - 1];
            names[j - 1] = t;
        }
    for (int i = 0; i < nn; i++) {
        char path[2048];
        snprintf(path, sizeof path, "%s/%s", dir, names[i]);
        size_t L = strlen(names[i]);
        if (L > 3 && !strcmp(names[i] + L - 3, ".gz")) {
            if (strstr(names[i], "200k")) { /* the 200k-quad model belongs to make bench */
                free(names[i]);
                continue;
            }
            if (test_readable_copy(dir, names[i], tmp, path, sizeof path) != 0) {
                CHECKF(0, "%s: cannot unpack", names[i]);
                free(names[i]);
                continue;
            }
        }
        hbl_soup soup;
        int local = 0;
        if (getenv("HBL_TEST_VERBOSE")) printf("  %s\n", names[i]), fflush(stdout);
        if (read_mesh(path, &soup, &local) != 0) {
            CHECKF(0, "%s: cannot read", names[i]);
            free(names[i]);
            continue;
        }
        *n_local += local;
        hbl_surface s;
        hbl_diag d = {0};
        if (hbl_surface_build(&soup, names[i], &s, &d) == HBL_OK) {
            check_surface(names[i], &s, n_seeded);
            hbl_surface_free(&s);
            ++*n_files;
        } else {
            printf("  note: %s refused by surface.c: %s\n", names[i], d.message);
        }
        hbl_soup_free(&soup);
        free(names[i]);
    }
}

TEST(meshes_of_tests_data)
{
    int n = 0, seeded = 0, local = 0;
    char *tmp = test_tmpdir();
    check_folder("tests/data", &n, &seeded, &local, tmp);
    if (local) printf("  note: %d meshes read with the test-local reader (library readers missing)\n", local);
    CHECK(n >= 5);
    test_rmdir_rf(tmp);
}

TEST(meshes_of_shared_corpus)
{
    char dir[1024];
    snprintf(dir, sizeof dir, "%s/corpus", test_shared_dir());
    if (!test_dir_exists(dir)) SKIP("../shared/corpus not found");
    int n = 0, seeded = 0, local = 0;
    char *tmp = test_tmpdir();
    check_folder(dir, &n, &seeded, &local, tmp);
    if (local) printf("  note: %d meshes read with the test-local reader (library readers missing)\n", local);
    printf("  %d corpus meshes, %d with seeds\n", n, seeded);
    CHECK(n >= 40);
    CHECK(seeded >= 5);
    test_rmdir_rf(tmp);
}

int main(int argc, char **argv)
{
    (void)tm_flip; /* shared helper of testmesh.h, unused here */
    TEST_MAIN_BEGIN(argc, argv);
    RUN(built_surfaces);
    RUN(user_constraints);
    RUN(meshes_of_tests_data);
    RUN(meshes_of_shared_corpus);
    TEST_MAIN_END();
}
