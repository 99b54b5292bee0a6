/*
 * hexbl.h -- the one public header of hexbl.
 *
 * hexbl builds an all-hexahedral boundary layer on a watertight surface mesh, following
 * Reberol et al., "Robust topological construction of all-hexahedral boundary layer
 * meshes" (section numbers below are the paper's).
 *
 * Conventions of the whole API:
 *  - C11, libc and libm only; no global mutable state: two meshes can be processed at once.
 *  - Errors are values: a function that can fail returns an hbl_status and, when given a
 *    non-NULL hbl_diag, fills it with the fault kind and a message naming the place
 *    (file, line, element or vertex id). The library never exits and never prints;
 *    warnings and progress lines go to the diag's log callback if one is set.
 *  - Memory: the caller owns what it passes in; every object the library returns has one
 *    *_free function, which accepts NULL and zeroed objects.
 *  - Indices are int32_t (0-based inside the library), offsets and counts int64_t.
 *
 * MIT licence, see LICENSE.
 */
#ifndef HEXBL_H
#define HEXBL_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define HBL_VERSION_STRING "0.1.0"

/* ------------------------------------------------------------------------------------ */
/* Status and diagnostics                                                               */
/* ------------------------------------------------------------------------------------ */

typedef enum hbl_status {
    HBL_OK = 0,
    HBL_ERR_NOMEM = -1,      /* allocation failed */
    HBL_ERR_IO = -2,         /* cannot open / read / write / rename a file */
    HBL_ERR_FORMAT = -3,     /* malformed file: bad token, wrong count, truncated */
    HBL_ERR_INPUT = -4,      /* well-formed file, unusable mesh: open, non-manifold, ... */
    HBL_ERR_INFEASIBLE = -5, /* user constraints leave no integer solution */
    HBL_ERR_BUDGET = -6,     /* a time / node budget ended the work */
    HBL_ERR_USAGE = -7,      /* bad arguments to a library call */
    HBL_ERR_INTERNAL = -8    /* a bug: an invariant of the library does not hold */
} hbl_status;

/* Text of a status, e.g. "bad input". Never NULL. */
const char *hbl_status_string(hbl_status s);

/* Log callback: one line of text without the trailing newline. level: 0 warning,
 * 1 info, 2 progress/detail. */
typedef void (*hbl_log_fn)(void *user, int level, const char *line);

/*
 * Diagnostics of one call (or of a chain of calls: the first error is kept).
 * Zero-initialise it ({0}); set log/log_user to receive warnings. [in,out]
 */
typedef struct hbl_diag {
    hbl_status status;  /* first error seen, HBL_OK if none */
    char kind[48];      /* short fault kind, e.g. "open-edge", "non-manifold-vertex" */
    char message[1024]; /* "file:line: ..." human-readable, names the element */
    int64_t line;       /* file line of the fault when known, else 0 */
    int64_t element;    /* 1-based element / vertex id as in the input when known, else 0 */
    int64_t n_warnings; /* warnings issued so far */
    hbl_log_fn log;     /* may be NULL: then the library is silent */
    void *log_user;
} hbl_diag;

const char *hbl_version(void);

/* ---- parallelism (parallel.c, issue 13) ------------------------------------------------
 * Where hexbl has independent work (today: the cavities of one untangling round, which
 * share no vertex; the untangler's sweeps over every hex; the geometry stage's overlap
 * checks, outside-node test and quality figures), it runs the pieces through a
 * parallel-for: a host's own runner (an OpenMP or TBB code keeps one thread pool), or
 * hexbl's POSIX threads, or the caller's thread alone. The pieces are fixed by the input
 * (never by the thread count), each writes only its own data, and what is combined
 * (counts, minima, sums, lists) is combined afterwards in piece order, so the result does
 * not depend on the runner, the thread count or the order, bit for bit (unless a time
 * budget cuts the work, which the report says). */
typedef void (*hbl_task_fn)(void *task_user, int64_t i);
/* Must call task(task_user, i) once for every i in [0, n), on any threads, in any order,
 * and return when all calls have returned. */
typedef void (*hbl_parallel_for_fn)(void *host, int64_t n, hbl_task_fn task, void *task_user);
typedef struct hbl_parallel {
    int threads;             /* hexbl's own threads when run is NULL: 0 or 1 = the caller's
                                thread only (the default: the host decides), at most 256 */
    hbl_parallel_for_fn run; /* the host's runner, or NULL */
    void *host;              /* its first argument */
} hbl_parallel;

/* ------------------------------------------------------------------------------------ */
/* Polygon soup: what readers produce and writers consume                               */
/* ------------------------------------------------------------------------------------ */

/* Cell kinds for volume elements (only hexahedra for now). */
#define HBL_HEX_NODES 8

/* A named group (Gmsh physical group / entity name): dim 2 for faces, 3 for cells. */
typedef struct hbl_group {
    int32_t dim;
    int32_t tag;
    char name[64];
} hbl_group;

/*
 * Points, faces of any size (CSR), optional hexahedra, per-face and per-cell integer tags.
 * Every pointer is owned by the soup and released by hbl_soup_free. Arrays that are
 * optional may be NULL (then absent from the file).
 *
 * What the readers put in it:
 *  - points in file order, 0-based; points used by no face are kept (the surface stage
 *    drops them). MSH node tags (sparse, unordered) are mapped to these indices.
 *  - face_tag: MSH elementary entity tag (4.1: the block's entityTag; 2.x: the 2nd tag),
 *    OBJ: 1-based index of the current g/o name in order of first appearance (0 before
 *    any), MEDIT: the ref, VTK: the "class" cell array or else the first integer
 *    one-component cell array (0 if none), OFF: 0. hex_tag likewise.
 *  - face_line: 1-based file line of each face in ASCII files, 0 in binary files.
 *  - point_tag: MSH 4.1 entity tag of the node block, MEDIT vertex ref; NULL otherwise.
 *  - point_fixed: MEDIT RequiredVertices; MSH 4.1 nodes of a block whose entity belongs
 *    to a physical group named "fixed"; NULL when the file has neither.
 *  - groups: (dim, entity tag, name): MSH physical names of the entities (4.1 through
 *    $Entities, 2.x through the element tags), OBJ group names (tag = face_tag).
 * What the writers do with it: see hbl_write.
 */
typedef struct hbl_soup {
    int64_t n_points;
    double *xyz;            /* [3*n_points] */
    int32_t *point_tag;     /* [n_points] or NULL: entity / reference of each point */
    uint8_t *point_fixed;   /* [n_points] or NULL: 1 = vertex that must not move */

    int64_t n_faces;
    int64_t *face_off;      /* [n_faces+1] offsets into face_vtx (never NULL after a read) */
    int32_t *face_vtx;      /* 0-based point indices, face corners in file order */
    int32_t *face_tag;      /* [n_faces]: entity tag (CAD surface id), 0 if none */
    int64_t *face_line;     /* [n_faces] or NULL: file line of each face (1-based) */

    int64_t n_hexes;
    int32_t *hex_vtx;       /* [8*n_hexes], Gmsh/VTK/MEDIT node order */
    int32_t *hex_tag;       /* [n_hexes]: entity tag / class */
    int32_t *hex_layer;     /* [n_hexes] or NULL: layer of each hex (N graded layers, 1 at
                               the wall); readers leave it NULL; see hbl_write */

    int32_t n_groups;
    hbl_group *groups;      /* [n_groups] or NULL */

    int64_t skipped_elements; /* elements of other types the reader skipped (one warning) */
} hbl_soup;

void hbl_soup_free(hbl_soup *s);

/* File formats. HBL_FMT_AUTO picks from the file extension. */
typedef enum hbl_format {
    HBL_FMT_AUTO = 0,
    HBL_FMT_MSH41,  /* Gmsh MSH 4.1 (.msh); reader also accepts 2.2 and binary */
    HBL_FMT_MSH22,  /* Gmsh MSH 2.2 */
    HBL_FMT_OBJ,    /* Wavefront OBJ (.obj) */
    HBL_FMT_OFF,    /* OFF (.off) */
    HBL_FMT_MEDIT,  /* MEDIT ASCII (.mesh) */
    HBL_FMT_VTK     /* VTK legacy ASCII unstructured grid (.vtk) */
} hbl_format;

/* "msh", "msh41", "msh22", "obj", "off", "mesh"/"medit", "vtk" -> format; AUTO if unknown. */
hbl_format hbl_format_from_name(const char *name);
/* Format from a path's extension (".msh.gz" is not handled: unpack first). */
hbl_format hbl_format_from_path(const char *path);

/* Read a file into a soup. fmt = HBL_FMT_AUTO: from the extension. */
hbl_status hbl_read(const char *path, hbl_format fmt, hbl_soup *out, hbl_diag *d);
/* Read from a memory buffer (used by fuzzers and tests); name is used in messages. */
hbl_status hbl_read_buffer(const char *data, size_t size, hbl_format fmt, const char *name,
                           hbl_soup *out, hbl_diag *d);

typedef struct hbl_write_options {
    int binary;            /* MSH 4.1 only: write binary */
    const char *cell_data_name; /* VTK cell array name for tags, default "class" */
    hbl_parallel parallel; /* MSH 4.1 ASCII: the node coordinates formatted in pieces on
                              these threads (the same bytes); zero: the caller's thread */
} hbl_write_options;

/* Write a soup. Written to a temporary file in the target folder, renamed at the end:
 * on failure no partial file is left. opts may be NULL. Doubles are written with %.17g,
 * so reading the file back gives the same bits.
 *  - MSH 4.1 (binary with opts->binary) and 2.2: one entity per distinct face_tag
 *    (surfaces) and hex_tag (volumes), each its own physical group, named after the
 *    soup's group for that (dim, tag) if any; all nodes in one block; element blocks are
 *    runs of faces with the same tag and type, so faces keep their order. Tags <= 0 are
 *    not valid in MSH: tag t <= 0 is written as (largest tag + 1 - t).
 *  - MEDIT: Vertices (ref = point_tag), Triangles then Quadrilaterals (a soup mixing
 *    them comes back grouped by kind), Hexahedra, RequiredVertices if any point is fixed.
 *  - MSH and MEDIT store only triangles and quads: a larger face fails with kind
 *    "polygon" naming the face. VTK writes it as a polygon (cell 7), OBJ and OFF as is.
 *  - VTK legacy 2.0 layout: faces then hexes, tags as cell array opts->cell_data_name
 *    (default "class"). OBJ: a `g` line whenever the face tag changes (the group's name,
 *    or surface_<tag>). OBJ and OFF cannot store hexahedra (a warning says so).
 *  - hex_layer (N graded layers): VTK adds the integer cell array "layer" (0 on faces);
 *    MSH 4.1 makes one volume entity per (class, layer), tag (layer - 1) M + class (M the
 *    largest class tag), in two physical groups: its class and M + layer, named
 *    "layer_<layer>"; MSH 2.2 gives each hex the layer's physical group and that entity as
 *    elementary tag; MEDIT keeps the class as the hex ref (no layer). */
hbl_status hbl_write(const char *path, hbl_format fmt, const hbl_soup *s,
                     const hbl_write_options *opts, hbl_diag *d);

/* All outputs or none. A staged output is written completely under a short temporary
 * name in the target's folder (".hbl<pid>_<n>.tmp", whatever the length of the target's
 * name) and becomes the target only with hbl_output_commit (a rename); hbl_output_discard
 * removes it. Write every output of a run staged, then commit them all, and a failure
 * on any of them leaves none. hbl_write is hbl_write_staged + hbl_output_commit. On
 * failure of a *_staged call nothing is left and *o needs no discard. */
typedef struct hbl_output {
    char *path; /* [owned] the target */
    char *tmp;  /* [owned] the temporary file; NULL once committed or discarded */
} hbl_output;
hbl_status hbl_write_staged(const char *path, hbl_format fmt, const hbl_soup *s,
                            const hbl_write_options *opts, hbl_output *o, hbl_diag *d);
/* A text file (a report) staged the same way. */
hbl_status hbl_text_write_staged(const char *path, const char *text, hbl_output *o,
                                 hbl_diag *d);
hbl_status hbl_output_commit(hbl_output *o, hbl_diag *d);
void hbl_output_discard(hbl_output *o);

/* ------------------------------------------------------------------------------------ */
/* Validated surface (surface.c)                                                        */
/* ------------------------------------------------------------------------------------ */

/*
 * A closed, manifold, consistently and outward oriented polygonal surface.
 *
 * Faces are oriented counter-clockwise seen from outside the volume. The star of vertex
 * v is the cycle e_1, f_1, e_2, f_2, ..., e_m, f_m counter-clockwise seen from outside,
 * with f_k between e_k and e_{k+1}: if f_k has corners (..., p, v, q, ...) in its own
 * order, then e_k = (v, q) and e_{k+1} = (v, p). The star is stored from
 * star_off[v] to star_off[v+1]-1 in star_edge[] and star_face[] (star_face[k] lies between
 * star_edge[k] and star_edge[k+1], cyclically).
 */
typedef struct hbl_surface {
    int32_t nv, ne, nf;
    double *xyz;            /* [3*nv] */
    int32_t *v_input;       /* [nv] first input point index (0-based) merged into v */

    int64_t *f_off;         /* [nf+1] */
    int32_t *f_vtx;         /* corners, counter-clockwise seen from outside */
    int32_t *f_edge;        /* same layout: edge from corner k to corner k+1 */
    int32_t *f_tag;         /* [nf] entity tag from the input */
    int32_t *f_input;       /* [nf] input face index (0-based) */

    int32_t *e_vtx;         /* [2*ne] a < b */
    int32_t *e_face;        /* [2*ne] the two faces; e_face[2e] has the edge as a->b */

    int64_t *star_off;      /* [nv+1] */
    int32_t *star_edge;
    int32_t *star_face;

    int32_t n_comp;
    int32_t *v_comp;        /* [nv] component id */
    int32_t *f_comp;        /* [nf] */

    int64_t n_merged;       /* input points merged (exactly equal coordinates) */
    int64_t n_flipped;      /* faces whose orientation was reversed */
    int64_t n_unused;       /* input points used by no face (dropped) */
} hbl_surface;

/* Build and validate the surface from a soup (faces only; hexes are ignored).
 * name: file name used in messages (may be NULL). */
hbl_status hbl_surface_build(const hbl_soup *s, const char *name, hbl_surface *out,
                             hbl_diag *d);
/* The same, consuming the soup: its point and face arrays move into the surface instead
 * of being copied (less memory, faster), and the soup is freed whatever the outcome. */
hbl_status hbl_surface_build_take(hbl_soup *soup, const char *name, hbl_surface *out,
                                  hbl_diag *d);
void hbl_surface_free(hbl_surface *s);

/* A surface that crosses itself has no inside: HBL_ERR_INPUT, kind "self-intersection",
 * naming two crossing faces (1-based input face ids; d->element the first) and a point
 * where they meet. Faces are fans of triangles from their first corner; two faces cross
 * when they meet outside the vertices and edge they have in common (exact predicates:
 * touching counts, a gap however small does not). A bounding-volume hierarchy keeps it
 * O(n log n). hbl_surface_build does not run it; hbl_mesh_soup does unless
 * allow_self_intersections. name: for the message (NULL: "surface"). */
hbl_status hbl_surface_check_self_intersections(const hbl_surface *s, const char *name,
                                                hbl_diag *d);

/* ------------------------------------------------------------------------------------ */
/* Ideal valences (ideal.c, paper section 3 and 4.3)                                    */
/* ------------------------------------------------------------------------------------ */

typedef struct hbl_ideal {
    double *alpha;   /* [ne] dihedral angle inside the volume, radians (pi = flat) */
    double *x;       /* [ne] ideal valence alpha / (pi/2) */
    int8_t *lo;      /* [ne] domain of n_e: {1,2}, {2,3} or {2,3,4} */
    int8_t *hi;
    int8_t *nstar;   /* [ne] round(x) clamped to [lo, hi] */
    double *omega;   /* [nv] solid angle inside the volume, steradians (2 pi = flat) */
    double *w;       /* [nv] ideal hex count 8 omega / 4 pi */
} hbl_ideal;

hbl_status hbl_ideal_compute(const hbl_surface *s, hbl_ideal *out, hbl_diag *d);
void hbl_ideal_free(hbl_ideal *id);

/* ------------------------------------------------------------------------------------ */
/* Layer (layer.c, validate.c; paper 3.1, 3.4 Algorithm 1, 4.1)                          */
/* ------------------------------------------------------------------------------------ */

/* Class of a surface vertex and of every hex at it (DESIGN.md "Colours"): irregular if an
 * incident edge has n_e != nstar_e (round(x_e) within the edge's domain), ideal feature if
 * not and some incident n_e != 2, else extrusion. */
enum { HBL_CLASS_EXTRUSION = 1, HBL_CLASS_IDEAL_FEATURE = 2, HBL_CLASS_IRREGULAR = 3 };

/*
 * The hex boundary layer, conformal with the midpoint subdivision Q_s of the surface.
 * Node numbering: node v (0 <= v < nv) is surface vertex v, node nv + e is mid(e), node
 * nv + ne + f is ctr(f); nodes from nv + ne + nf on are inside the volume.
 * Hexes are in Gmsh/VTK order (0-3 bottom, 4-7 above them), topologically positive (their
 * volume is positive once the nodes sit at sensible positions): hex h's corner 0 is its
 * surface vertex, and the hexes of v are disk_off[v] .. disk_off[v+1]-1, the t-th one dual
 * to triangle t of D_v. Q_s (wall) and Q_I (inner) quads are oriented
 * outward from the layer: wall quads like the surface faces, inner quads towards the
 * volume the layer leaves free. The disk triangulation D_v chosen at each vertex is kept:
 * triangles disk_off[v] .. disk_off[v+1]-1 of disk_tri (3 ids each, counter-clockwise
 * seen from outside as in hbl_disk; ids < star size of v are the boundary vertices, dual
 * to v's star edges in star order), disk_nv[v] vertices in all.
 */
typedef struct hbl_layer {
    int32_t nv, ne, nf;     /* sizes of the surface it was built on */
    int64_t n_nodes;
    double *xyz;            /* [3*n_nodes] */
    int64_t n_hexes;
    int32_t *hex_vtx;       /* [8*n_hexes] */
    int8_t *hex_class;      /* [n_hexes] HBL_CLASS_* */
    int64_t n_wall;         /* = number of face corners of the surface */
    int32_t *wall_vtx;      /* [4*n_wall] Q_s: (v, mid e_k, ctr f_k, mid e_k+1) */
    int64_t n_inner;
    int32_t *inner_vtx;     /* [4*n_inner] Q_I */
    int64_t *disk_off;      /* [nv+1] */
    int32_t *disk_nv;       /* [nv] */
    int32_t *disk_tri;      /* [3*disk_off[nv]] */
    int8_t *v_class;        /* [nv] HBL_CLASS_* */
    int64_t n_class[4];     /* hexes per class (index HBL_CLASS_*) */
    /* N graded layers (hbl_layer_refine): 0 and NULL for a single layer. A refined layer
     * keeps the node ids of the single one (so Q_s is the same quads on the same nodes),
     * its disk_off, disk_nv and disk_tri are NULL (hexes are no longer one per triangle),
     * and hex h lies in layer hex_layer[h] (1 at the wall .. n_layers). */
    int32_t n_layers;
    uint8_t *hex_layer;     /* [n_hexes] or NULL */
} hbl_layer;

typedef struct hbl_layer_options {
    /* Inner node placement (until the geometry stage): distance along the averaged inward
     * normal as a fraction of the mean incident edge length. 0 means the default 0.3. */
    double inner_fraction;
    /* 1: every D_v without chords (hbl_disk_lookup_chord_free), as N graded layers need
     * (hbl_layer_refine); a sequence with a valence-1 edge, or a given triangulation with a
     * chord, then fails (HBL_ERR_INFEASIBLE, kind "no-chord-free-disk"). 0: the default. */
    int chord_free;
} hbl_layer_options;

/*
 * Build the layer for valences n_e[ne] (1..4; every vertex's cyclic sequence must be
 * realizable). id: ideal valences of s (w_v picks among triangulations, nstar the
 * classes); NULL: computed here. At each vertex the disk triangulation comes from
 * hbl_disk_lookup (a fan when all its n_e are 2; at a vertex with only two edges, valences
 * (n, n) with n >= 2 and 2n - 2 triangles). An unrealizable sequence fails with
 * HBL_ERR_INFEASIBLE, kind "no-disk-triangulation", naming the vertex. opts may be NULL.
 */
hbl_status hbl_layer_build(const hbl_surface *s, const int8_t *n_e, const hbl_ideal *id,
                           const hbl_layer_options *opts, hbl_layer *out, hbl_diag *d);
/* The same with the disk triangulation of every vertex given by the caller: disks[v] in
 * v's star order (boundary valences must equal the n_e of v's star edges). */
struct hbl_disk; /* below, with the disk triangulations */
hbl_status hbl_layer_build_disks(const hbl_surface *s, const int8_t *n_e,
                                 const struct hbl_disk *disks, const hbl_ideal *id,
                                 const hbl_layer_options *opts, hbl_layer *out,
                                 hbl_diag *d);
void hbl_layer_free(hbl_layer *l);

/*
 * Check a layer against the surface and the valences, recomputing everything from the
 * hex list (validate.c): proper hexes; faces in one or two hexes, the single ones exactly
 * Q_s plus Q_I; n_e hexes around every layer edge (v, mid e); as many hexes at v as
 * triangles in D_v; every layer edge inside a single cycle or fan of hexes; Q_I a closed,
 * consistently oriented 2-manifold with the Euler characteristic of Q per component; node
 * and hex counts as the triangulations predict. Fails (HBL_ERR_INTERNAL, kind
 * "layer-<check>") naming the first offending element; HBL_OK if all hold.
 */
hbl_status hbl_layer_validate(const hbl_surface *s, const int8_t *n_e, const hbl_layer *l,
                              hbl_diag *d);

/* The layer as a soup for hbl_write: points = nodes, faces = Q_s (tag 1, group "wall")
 * then Q_I (tag 2, "bl_top"), hexes grouped by class with hex_tag = class (groups
 * "extrusion", "ideal_feature", "irregular"). A refined layer (n_layers > 1) also gives
 * hex_layer (the soup's, see hbl_soup), hexes grouped by (class, layer). */
hbl_status hbl_layer_to_soup(const hbl_layer *l, hbl_soup *out, hbl_diag *d);

/* ---- N graded layers (refine.c) ------------------------------------------------------- */

/* Largest number of layers hbl_layer_refine accepts. */
#define HBL_MAX_LAYERS 200

/* Zero-initialise, then set what differs from the defaults. */
typedef struct hbl_refine_options {
    int32_t layers;   /* N: 1..HBL_MAX_LAYERS (0: 1) */
    double growth;    /* g > 0: height ratio of consecutive layers (0: 1.2; 1: uniform) */
} hbl_refine_options;

/* Fraction s_j = (g^j - 1) / (g^N - 1) of a transverse edge from its wall end at which
 * the top of layer j lies (j / N when g = 1); s_0 = 0, s_N = 1 exactly. So the first
 * height is h1 = H (g - 1) / (g^N - 1) for a total thickness H. */
double hbl_layer_fraction(int32_t N, double g, int32_t j);

/*
 * N graded sub-layers of a placed single layer l built on s with chord-free disks
 * (hbl_layer_options.chord_free; DESIGN.md "Topology of the layer"). The hex edges fall
 * into parallel classes; a class is transverse when its edges run from the wall side to
 * the inner side (in hex (d1, d2, d3) at v, direction i with d_i interior in D_v), else a
 * wall class. Every edge of a transverse class is split at s_1 .. s_{N-1} from its wall
 * end, so a hex with k transverse directions (1 on a wall quad, 2 in a fan along a concave
 * edge, 3 at a concave corner) becomes N^k sub-hexes; sub-hex (j_1, j_2, j_3) (0-based
 * along its transverse directions) is in layer 1 + max_i j_i. Sub-nodes sit at the hex's
 * trilinear map: an edge's from its two ends, a face's from its four corners, computed
 * once and shared, so neighbours agree exactly. The single layer's nodes keep their ids
 * and positions (the wall, Q_s, is unchanged); Q_I becomes the top faces of layer N. The
 * sub-hexes of single hex h are consecutive, N^k of them, in the order of h. Fails
 * with HBL_ERR_INFEASIBLE, kind "refine-mixed-class", if an edge is transverse in one hex
 * and a wall edge in another (a chord in some D_v), "refine-orientation" if two hexes
 * disagree on its wall end; HBL_ERR_INPUT "too-large" past 2^31 nodes or hexes. With
 * N = 1 out is a copy of l (with hex_layer all 1). out is freed with hbl_layer_free.
 */
hbl_status hbl_layer_refine(const hbl_surface *s, const hbl_layer *l,
                            const hbl_refine_options *o, hbl_layer *out, hbl_diag *d);

/* What hbl_layer_validate_refined found. */
typedef struct hbl_refine_check {
    int64_t expected_hexes;  /* sum over the single layer's hexes of N^k */
    int64_t wall_quads;      /* Q_s quads */
    int64_t covered;         /* of them, those from which the walk through opposite faces
                                meets exactly N hexes, of layers 1, 2, .., N, and ends on
                                a quad of Q_I */
    double coverage;         /* covered / wall_quads (1 when there are none) */
} hbl_refine_check;

/*
 * Check a refined layer r against the single layer l it came from (on surface s),
 * recomputing from the hex list: hex count = sum of N^k (k from l's disks); every face in
 * one or two hexes, the faces in one hex exactly Q_s plus r's Q_I; Q_s the same quads on
 * the same nodes at the same positions as in l; Q_I closed and consistently oriented
 * (every edge in two of its quads, once each way); and the coverage walk of every wall
 * quad (c, may be NULL). Fails with HBL_ERR_INTERNAL, kind "refined-<check>", naming the
 * first offending element. Memory: about 12 bytes per hash slot, 6 to 12 slots per hex.
 */
hbl_status hbl_layer_validate_refined(const hbl_surface *s, const hbl_layer *l,
                                      const hbl_layer *r, hbl_refine_check *c, hbl_diag *d);

/* ------------------------------------------------------------------------------------ */
/* Disk triangulations (disk.c + tables/, paper 3.1-3.3) and Proposition 1 (prop1.c)    */
/* ------------------------------------------------------------------------------------ */

/* Largest boundary size and valence covered by the generated tables. */
#define HBL_DISK_TABLE_MAX_M 8
#define HBL_DISK_TABLE_MAX_N 4

/*
 * A triangulation of the disk expressed in the caller's cyclic order: vertices 0..m-1 are
 * the boundary vertices, vertex k dual to the caller's k-th entry; m..nv-1 are interior.
 * Orientation: the boundary cycle 0 -> 1 -> ... -> m-1 -> 0 and every triangle run the
 * same way round (counter-clockwise), so the triangle on boundary edge (k, k+1 mod m) is
 * listed as a cyclic rotation of (k, k+1, x).
 */
typedef struct hbl_disk {
    int32_t m;      /* boundary vertices */
    int32_t nv;     /* all vertices */
    int32_t nt;     /* triangles; boundary valence of k = triangles containing k */
    int32_t *tri;   /* [3*nt] vertex ids, owned */
} hbl_disk;

/* Does a disk triangulation with boundary valences n[0..m-1] (cyclic, m >= 3) exist?
 * Tables for m <= HBL_DISK_TABLE_MAX_M and n_i <= HBL_DISK_TABLE_MAX_N, the on-the-fly
 * construction beyond. Returns 1 yes, 0 no. Pure function, thread-safe. */
int hbl_disk_realizable(int m, const int n[]);

/* One triangulation with these boundary valences, in the caller's order (rotation and
 * reflection of the canonical entry mapped back), with the triangle count closest to
 * w_target (ties: fewer triangles). Beyond the tables the count is what the construction
 * of disk.c gives (w_target is used only when the polygon left after removing valence-one
 * ears fits the tables). *realizable is set to 0 or 1; when 0, out is empty and the status
 * is HBL_OK. out is freed with hbl_disk_free. */
hbl_status hbl_disk_lookup(int m, const int n[], double w_target, hbl_disk *out,
                           int *realizable, hbl_diag *d);
void hbl_disk_free(hbl_disk *t);

/* Chord-free triangulations, for N graded layers (DESIGN.md "Chord-free disk
 * triangulations"): a chord is an interior edge between two boundary vertices. */
/* 1 if t has a chord (m = 2 digons never do). */
int hbl_disk_has_chord(const hbl_disk *t);
/* As hbl_disk_lookup, restricted to triangulations without a chord: a sequence with some
 * n_i < 2 is not realizable this way (an ear is a chord, (1,1,1) has no interior vertex);
 * otherwise the stored chord-free variant with the triangle count closest to w_target,
 * else (no stored variant is chord-free, or beyond the tables) the strip of disk.c, which
 * has none. So every sequence with all n_i >= 2 that hbl_disk_realizable accepts gets
 * one (tests/t_disk.c checks it over the tables and beyond). */
hbl_status hbl_disk_lookup_chord_free(int m, const int n[], double w_target, hbl_disk *out,
                                      int *realizable, hbl_diag *d);

/* Proposition 1 alone (recursive ablation of valence-one vertices, Appendix A), without
 * the tables: 1 if every reduced polygon satisfies the counting conditions. */
int hbl_prop1_realizable(int m, const int n[]);

/* ------------------------------------------------------------------------------------ */
/* Solver (cp.c, hblp.c; paper 4.2-4.4): one integer sub-problem of Eq. 3                */
/* ------------------------------------------------------------------------------------ */

/* Largest valence a solver variable can take (domains are bitmasks of 1..this). */
#define HBL_CP_MAX_VALUE 4

/*
 * An integer problem of Eq. 3, as in a .hblp file (../shared/formats/hblp.md): variables
 * with ranges [lo, hi], ideal values and branching priorities; polygons (one per surface
 * vertex) listing variables in cyclic order, each requiring a disk triangulation.
 * All arrays are owned and released by hbl_problem_free.
 */
typedef struct hbl_problem {
    int32_t n_vars;
    int8_t *lo, *hi;     /* [n_vars], 1 <= lo <= hi <= HBL_CP_MAX_VALUE */
    double *ideal;       /* [n_vars] */
    int32_t *priority;   /* [n_vars] larger first */
    double *weight;      /* [n_vars] or NULL (all 1): cost weight * (n - ideal)^2; set by
                            the decomposition for a group of edges with one valence; not
                            part of the .hblp format */
    int32_t n_polys;
    int64_t *poly_off;   /* [n_polys+1] */
    int32_t *poly_var;   /* variables of polygon p: poly_var[poly_off[p] .. poly_off[p+1]) */
} hbl_problem;

void hbl_problem_free(hbl_problem *p);

/* Read / write a .hblp file. Every fault is reported with the line (see the format page).
 * The writer writes `comment` (may be NULL, may hold several lines) as '#' lines, and
 * prints ideals with 17 significant digits so that a file read back is the same problem. */
hbl_status hbl_problem_read(const char *path, hbl_problem *out, hbl_diag *d);
hbl_status hbl_problem_read_buffer(const char *data, size_t size, const char *name,
                                   hbl_problem *out, hbl_diag *d);
hbl_status hbl_problem_write(const char *path, const hbl_problem *p, const char *comment,
                             hbl_diag *d);

typedef enum hbl_propagation {
    HBL_PROP_TABLE = 0, /* extensional constraints from the disk tables (GAC), Prop. 1
                           guarded constraints for polygons the tables do not cover */
    HBL_PROP_PROP1 = 1  /* Proposition 1 guarded counting constraints everywhere */
} hbl_propagation;

typedef enum hbl_stop {
    HBL_STOP_NONE = 0,     /* the search completed */
    HBL_STOP_TIME_INIT,    /* no solution within time_init */
    HBL_STOP_TIME_IMPROVE, /* time_improve ran out after the first solution */
    HBL_STOP_NODES,
    HBL_STOP_FAILS,
    HBL_STOP_WIDTH         /* exact method: the problem is too wide for its memory / work
                              caps; nothing was searched (see hbl_problem_solve_exact) */
} hbl_stop;

/* "none", "time-init", "time-improve", "nodes", "fails", "width". */
const char *hbl_stop_string(hbl_stop s);

typedef enum hbl_cp_bound {
    HBL_BOUND_POLY = 0, /* each variable's cost shared among its polygons, minimum over
                           each polygon's allowed tuples (and reduced-cost filtering) */
    HBL_BOUND_VAR = 1   /* sum of per-variable minima only */
} hbl_cp_bound;

/* The default budget of a search (issue 13: the same result on any machine, load and
 * thread count): HBL_CP_DEFAULT_NODES search nodes (a neighbourhood search charges what
 * it does by its estimated cost, see lns.c), about what the paper's 30 s / 3 s bought
 * on the reference machine on the corpus sub-problems that use their whole budget
 * (docs/SCALING.md has the calibration), under wall-clock safety caps of HBL_CP_CAP_INIT
 * s to the first solution and HBL_CP_CAP_IMPROVE s after it. A search that a cap stopped
 * says so (stopped "time-init" / "time-improve" with max_nodes set by default). The
 * improvement cap is about 10 times what the widest corpus sub-problems take under the
 * default budget (2.4 to 3.5 s here): own_lblock_tri's took 9.9 s in the sanitizer build
 * on a loaded machine, too close to the former 15 s for a cap that must not fire. */
#define HBL_CP_DEFAULT_NODES 150000LL
#define HBL_CP_CAP_INIT 60.0
#define HBL_CP_CAP_IMPROVE 30.0

/* Zero-initialise, then set what differs from the defaults. */
typedef struct hbl_cp_options {
    double time_init;    /* s to the first solution; 0: 30 s, or with time_improve 0 too
                            (the defaults) a node budget with HBL_CP_CAP_INIT s as a safety
                            cap; < 0: no limit */
    double time_improve; /* s for improvements after the first solution; 0: 3 s (or the
                            cap HBL_CP_CAP_IMPROVE, as above); < 0: none */
    int64_t max_nodes;   /* search nodes; 0: HBL_CP_DEFAULT_NODES when neither time is set,
                            no limit otherwise; < 0: no limit */
    int64_t max_fails;   /* 0: no limit */
    hbl_propagation propagation;
    hbl_cp_bound bound;
    int all_solutions;   /* no objective: visit and count every feasible assignment */
    const int8_t *incumbent; /* [n_vars] or NULL: a known feasible assignment to beat */
    int caps;            /* 1: time_init / time_improve are only safety caps beside
                            max_nodes: no choice of the search reads the clock (its phases
                            end by nodes). Set by the defaults (time_init, time_improve 0) */
} hbl_cp_options;

typedef struct hbl_cp_result {
    int found;           /* a solution is in values[] */
    int proved;          /* the search completed: values optimal (or none exists) */
    hbl_stop stopped;
    double t_first, t_last, t_total; /* s from the start of the search (after setup) */
    double t_setup;      /* s to build the tables and propagate at the root */
    int64_t nodes, fails;
    int64_t n_solutions; /* solutions visited (all of them with all_solutions) */
    double cost;         /* exact sum of (n_i - ideal_i)^2 in index order */
    int8_t *values;      /* [n_vars] owned, NULL if !found */
    int64_t n_constraints; /* table constraints + Prop. 1 guarded constraints built */
    int64_t peak_bytes;  /* memory the solver allocated for this problem */
    double bound;        /* lower bound of the optimal cost: = cost when proved and found,
                            +inf when proved infeasible; otherwise what the solver could
                            show (the root bound; 0 when it has none), so that cost - bound
                            is the gap of an unproved result */
} hbl_cp_result;

/* Solve by depth-first branch and bound (4.3). HBL_OK whenever the search ran, even if
 * nothing was found (see found/stopped/proved); an error only for a bad problem or
 * allocation failure. The incumbent, if given and feasible, counts as found at t = 0. */
hbl_status hbl_problem_solve(const hbl_problem *p, const hbl_cp_options *opt,
                             hbl_cp_result *res, hbl_diag *d);
void hbl_cp_result_free(hbl_cp_result *r);

/* The exact method (exact.c): variable elimination (dynamic programming over the tree
 * decomposition of an elimination order) on the interaction graph of the polygons, exact
 * in time and memory exponential in the width only. Zero-initialise for the defaults. */
typedef struct hbl_exact_options {
    int64_t max_bytes;   /* tables alive at once plus the argmin tables; 0: 64 MB */
    int64_t max_work;    /* table entries times bucket factors, summed; 0: 2^31 */
} hbl_exact_options;

typedef struct hbl_exact_stats {
    double log2_width;   /* largest log2(table entries) of an elimination step planned */
    int64_t work;        /* planned work (entries times factors) */
    int64_t plan_bytes;  /* planned peak memory */
    int64_t peak_bytes;  /* memory actually allocated at the peak */
} hbl_exact_stats;

/* Solve P exactly if its elimination fits the caps: found/proved/cost/values as
 * hbl_problem_solve (proved = 1 always then: the values are optimal, or found = 0 and
 * bound = +inf: infeasible). Too wide: found = proved = 0, stopped = HBL_STOP_WIDTH,
 * decided before any table is filled, from the problem alone (never from the clock).
 * Deterministic: same problem, same values. stats may be NULL. */
hbl_status hbl_problem_solve_exact(const hbl_problem *p, const hbl_exact_options *opt,
                                   hbl_cp_result *res, hbl_exact_stats *stats, hbl_diag *d);

/* ---- the global problem: decomposition into sub-problems (decompose.c, solve.c, 4.4) */

/* Called for every sub-problem before it is solved (attempt 0, 1, ... as its domain
 * grows). var_edge[i] is the surface edge of variable i (fixed variables, the edges of
 * its polygons outside the sub-domain, included); for a group of edges sharing one
 * variable, the group's first edge. */
typedef void (*hbl_subproblem_fn)(void *user, int32_t index, int32_t attempt, int32_t radius,
                                  const hbl_problem *p, const int32_t *var_edge);

typedef struct hbl_valence_options {
    int32_t dt;          /* distance threshold d_t of 4.4; 0: 2 */
    hbl_cp_options cp;   /* budgets and propagation of each sub-problem (incumbent unused) */
    /* user constraints of 4.2 */
    int64_t n_fixed;     /* edges with a prescribed valence */
    const int32_t *fixed_edge;
    const int8_t *fixed_value; /* 1..HBL_CP_MAX_VALUE */
    int32_t n_groups;    /* groups of edges that must share one valence */
    const int64_t *group_off;  /* [n_groups+1] */
    const int32_t *group_edge;
    hbl_subproblem_fn on_subproblem; /* may be NULL */
    void *user;
    int no_lns;          /* 1: branch and bound alone on each sub-problem; default 0: it
                            gets a third of the improvement budget, and a large
                            neighbourhood search (lns.c) the rest */
    int no_exact;        /* 1: never the exact method; default 0: each sub-problem is
                            first given to hbl_problem_solve_exact, and to the search above
                            only if it is too wide for it */
    hbl_parallel parallel; /* the sub-problems of a round in parallel (default: one after
                            the other; the values are the same). on_subproblem is still
                            called from the calling thread, in order */
} hbl_valence_options;

typedef struct hbl_subproblem_stats {
    int32_t n_unknowns, n_vars, n_polys;
    int32_t radius;      /* largest seed radius d_t used for it */
    int32_t attempts;    /* times its seeds' domains were grown before it was solved */
    int whole_component; /* the last resort: the whole surface component */
    int found, proved;
    hbl_stop stopped;
    double cost;         /* Eq. 3 cost of the sub-problem's variables */
    double t_first, t_last, t_total;
    int64_t nodes, fails;
    double cost_bb;      /* cost after the branch and bound alone (= cost with no_lns) */
    int64_t lns_neighbourhoods, lns_improvements; /* small problems solved / improving */
    int exact;           /* solved by the exact method (hbl_problem_solve_exact) */
    double bound;        /* lower bound of the sub-problem's optimum (= cost when proved) */
} hbl_subproblem_stats;

typedef struct hbl_valences {
    int32_t ne;
    int8_t *n;           /* [ne] final hexahedral valence of every edge */
    int8_t *n0;          /* [ne] starting guess: n* with the user's fixed values */
    int32_t *dist;       /* [ne] edge distance to the nearest seed (-1: none reachable) */
    int32_t n_seeds;
    int32_t *seeds;      /* vertices whose n0 sequence has no disk triangulation */
    int32_t n_sub;
    hbl_subproblem_stats *sub; /* the sub-problems of the final decomposition */
    int32_t n_solved;    /* sub-problem solves, retries included */
    int32_t n_time_stops; /* of those, stopped by a wall clock (a time budget, or the safety
                            cap of the default node budget): where the valences may differ
                            on another machine or under another load */
    double energy;       /* Eq. 4 of the final valences */
    double energy_all2;  /* Eq. 4 of the pure extrusion (all 2) */
    double t_total;
    double energy_solver;     /* Eq. 4 of the sub-problems' valences, before the last step:
                                 every connected part of the edges with n != 2 whose energy
                                 is above the extrusion's is set back to 2 (choose.c), so
                                 energy <= min(energy_solver, energy_all2) */
    int32_t n_extruded_parts; /* parts set back to 2 by that step */
} hbl_valences;

/* Seeds, distances, sub-domains, branch and bound on each, retries with a larger radius
 * (last resort: the whole component, all-2 as incumbent). A sub-domain holding part of a
 * group takes the whole group. Never "no solution" unless the user constraints leave none:
 * HBL_ERR_INFEASIBLE, kind "infeasible-constraints", found before any search when it can
 * be pinned on a vertex (diag element = its 1-based input id; the message gives its
 * position and its star's values): a vertex whose edges are all fixed (directly or via a
 * group's fixed value) to a sequence without disk triangulation, else the vertex where
 * root propagation of the whole problem fails; if only the search proves it, the message
 * names the surface component. A search stopped by its budget before a solution or a
 * proof is HBL_ERR_BUDGET (kind "solver-budget"), never "infeasible". Two values for one
 * edge: "conflicting-constraints". Every final vertex sequence is checked realizable
 * before returning. opt may be NULL. */
hbl_status hbl_valences_compute(const hbl_surface *s, const hbl_ideal *id,
                                const hbl_valence_options *opt, hbl_valences *out,
                                hbl_diag *d);
void hbl_valences_free(hbl_valences *v);

/* ---- user constraints on CAD feature curves (constraints.c, 4.2) */

/* A curve is the set of surface edges whose two faces carry the entity tags tag_a and
 * tag_b (hbl_surface.f_tag, the CAD surface ids the readers keep), tag_a != tag_b. */
typedef struct hbl_curve_rule {
    int32_t tag_a, tag_b;
    int8_t value;        /* 1..HBL_CP_MAX_VALUE: valence prescribed on every edge of the
                            curve; 0: no value, the curve's edges only share one valence */
} hbl_curve_rule;

/* Fixed edges and groups in the form hbl_valence_options takes (point its fields at
 * these arrays). Owned; free with hbl_constraints_free. */
typedef struct hbl_constraints {
    int64_t n_fixed;
    int32_t *fixed_edge;
    int8_t *fixed_value;
    int32_t n_groups;
    int64_t *group_off;  /* [n_groups+1] */
    int32_t *group_edge;
} hbl_constraints;

/* Turn curve rules into edge constraints (rules may name the tags in either order):
 *  - value 1..4: every edge between faces of tag_a and tag_b is fixed to it (fixed_edge
 *    sorted by edge, each edge once);
 *  - value 0, or same_valence_per_curve for every pair of distinct adjacent tags: one
 *    group per connected chain of the pair's edges (a CAD curve is connected; two tags
 *    meeting in two separate places make two curves). Groups are ordered by (smaller tag,
 *    larger tag, smallest edge), their edges sorted. A group on a curve that also has a
 *    value is kept: the solver gives it that value.
 * Errors: a pair of tags with no common edge, HBL_ERR_USAGE kind "no-such-curve" naming
 * the tags (and listing some curves of the surface); equal tags or a value outside 0..4,
 * HBL_ERR_USAGE "bad-curve-rule"; two different values for one pair, HBL_ERR_INFEASIBLE
 * "conflicting-constraints". */
hbl_status hbl_constraints_from_curves(const hbl_surface *s, int32_t n_rules,
                                       const hbl_curve_rule *rules,
                                       int same_valence_per_curve, hbl_constraints *out,
                                       hbl_diag *d);
void hbl_constraints_free(hbl_constraints *c);
/* Point o's user-constraint fields at c (no copy: c must outlive o's use). */
void hbl_constraints_apply(const hbl_constraints *c, hbl_valence_options *o);

/* Eq. 4: sum (n_e - x*_e)^2 with x* = 2 where round(x) = 2, x elsewhere. */
double hbl_valence_energy(int32_t ne, const double *x, const int8_t *n);

/* ------------------------------------------------------------------------------------ */
/* Quality (quality.c, paper section 5.1)                                               */
/* ------------------------------------------------------------------------------------ */

/* SICN of a bilinear quad as Gmsh reports it: min over the 4 corners of the signed
 * inverse condition number of the corner Jacobian (square = 1). The sign is taken
 * against the face normal n (e.g. the quad's own average normal); NULL: own normal. */
double hbl_quad_sicn(const double p[4][3], const double *n);

/*
 * Linear hexahedra, nodes in Gmsh/VTK/MEDIT order (0-3 bottom counter-clockwise seen from
 * the top, 4-7 above them). Corner c's matrix is the three edges leaving it in the
 * right-handed order of CONVENTIONS.md B.8, so a unit cube has every corner det = 1.
 */
/* The 8 corner Jacobian determinants det[e1 e2 e3], in doubles but with the exact sign
 * (an exactly coplanar corner gives 0, a rounding that flipped the sign gives +-DBL_MIN);
 * everything below derives from them, and a hex is inverted when one is <= 0. */
void hbl_hex_corner_dets(const double p[8][3], double det[8]);
/* Scaled Jacobian: min over the 8 corners of det / (|e1||e2||e3|), in [-1, 1]; a corner
 * with a zero-length edge counts as -1 (degenerate is bad, not perfect). */
double hbl_hex_scaled_jacobian(const double p[8][3]);
/* SICN as Gmsh 4.x mesh statistics report it for a linear hex: min over the 8 corners of
 * 3 det(J) / (|J|_F |adj J|_F); 1 for a cube, 0.404 for a 1x1x0.2 box, < 0 if inverted. */
double hbl_hex_sicn(const double p[8][3]);

typedef struct hbl_hex_quality_info {
    double det[8];   /* corner determinants */
    double min_det;  /* min of det[] */
    double min_sj;   /* hbl_hex_scaled_jacobian */
    double min_sicn; /* hbl_hex_sicn */
} hbl_hex_quality_info;
/* All of the above in one pass. */
void hbl_hex_quality(const double p[8][3], hbl_hex_quality_info *out);

typedef struct hbl_mesh_quality {
    int64_t n_hexes;
    int64_t n_inverted;  /* hexes with a corner det <= 0 */
    double min_sj, mean_sj;     /* of the per-hex minima; 1 when there are no hexes */
    double min_sicn, mean_sicn;
} hbl_mesh_quality;
/* Statistics over hexes given by 8 0-based point indices each into xyz[3*n]. */
void hbl_mesh_hex_quality(const double *xyz, int64_t n_hexes, const int32_t *hex_vtx,
                          hbl_mesh_quality *out);
/* The same with the hexes in pieces through par's parallel-for (NULL or 1 thread: the
 * caller's thread only; hbl_parallel): each piece writes its hexes' figures, the counts,
 * minima and sums are then taken in hex order, so *out is hbl_mesh_hex_quality's bit for
 * bit whatever the runner, the thread count or the order of the pieces. Uses 17 bytes
 * per hex while it runs (without them, the plain loop). */
void hbl_mesh_hex_quality_parallel(const double *xyz, int64_t n_hexes, const int32_t *hex_vtx,
                                   const hbl_parallel *par, hbl_mesh_quality *out);

/* ------------------------------------------------------------------------------------ */
/* Untangling and smoothing (untangle.c, lbfgs.c; paper section 4.5, UNTANGLE.md)        */
/* ------------------------------------------------------------------------------------ */

typedef struct hbl_untangle_options {
    double theta;        /* weight of the volume term (1+D^2)/chi against the shape term,
                            in [0, 1] (default 0.5, the paper's reference code) */
    double sj_threshold; /* hexes below this scaled Jacobian also seed cavities (0.5) */
    double whole_fraction; /* a round whose cavities hold more than this fraction of the
                              hexes solves the whole mesh instead (0.5) */
    int cavity_layers;   /* k: seeds grown by k layers of neighbours (2); 0 = the whole
                            mesh is one problem from the start */
    int max_rounds;      /* cavity rounds; k doubles after a round that left inverted or
                            poor hexes, the last possible round is the whole mesh (8);
                            the rounds end early once two growths in a row repaired no
                            inverted hex (what is left is pinned, not in the way) */
    int max_outer;       /* outer (epsilon) iterations per problem (100) */
    int cavity_outer;    /* outer iterations a cavity may stay tangled before it is
                            given up and grown (40; earlier if its worst corner stops
                            improving once eps is near it); the whole mesh gets max_outer */
    int harmonic_start;  /* 1: also try the free vertices at their harmonic positions
                            (graph Laplacian of the hex edges, locked vertices as
                            boundary values) and start from whichever of the two has the
                            lower energy (default 1); only for tangled problems */
    double eps0;         /* first epsilon (1, IM's start: D is about 1 when good); 0:
                            1e-3 updated once from the worst corner (HS's start) */
    int max_inner;       /* L-BFGS iterations per outer iteration (1000) */
    int lbfgs_m;         /* L-BFGS memory (5) */
    double inner_gtol;   /* L-BFGS stops at max |grad| <= inner_gtol / h (1e-6) */
    double inner_ftol;   /* or when an iteration lowers E by <= inner_ftol |E| (1e-7) */
    double outer_ftol;   /* outer loop stops once valid and |dE|/E < outer_ftol (1e-5) */
    double time_limit;   /* seconds for the whole call, 0 = none */
    int64_t max_work;    /* work units for the whole call, 0 = none: an energy evaluation
                            costs the hexes of its problem (its setup 8 evaluations), a
                            conjugate-gradient iteration an eighth of its free vertices. Unlike time_limit, the same on any
                            machine, load and thread count (each cavity of a round gets a
                            share of what was left when the round began, by its hexes) */
    int precondition;    /* 1: L-BFGS with a weighted-Laplacian model of the Hessian as its
                            initial inverse Hessian (default); 0: the scaled identity */
    /* Optional bound (both NULL by default: none): a non-fixed vertex v with radius[v] > 0
     * that the untangler moves stays within radius[v] of anchor[3v..3v+2]. anchor:
     * [3 n_points], radius: [n_points] (<= 0: no bound on that vertex). Enforced by a
     * penalty k (d - r)^2 added to the energy for a vertex at distance d > r from its
     * anchor (0 inside the ball; k = 100 n_v / s^2, n_v the corner terms around v,
     * s = min(r, target size): the Winslow terms pull a vertex about s/200 out, measured
     * 0.1% to 3.6% of r, the latter on a layer 100 times thinner than its targets), then
     * a final projection onto the sphere of every vertex still
     * outside, each kept only if no valid hex around it becomes inverted. So the bound
     * can be missed (by the penalty's small overshoot) only where keeping it would
     * invert a hex; untangling comes first. Vertices no cavity frees stay where they are,
     * inside their ball or not. A thin layer keeps its thickness this way: anchor = the
     * placed position, radius = a fraction of the layer thickness. */
    int no_grow_unsolved;  /* 1: never give a cavity up unsolved for CAVITY_TOO_SMALL (its
                              harmonic positions leave a corner below -0.5): on boundary
                              layers such cavities sit at folds the input forces, and
                              growing them to the whole layer spent the whole geometry
                              budget on mambo_M5 (48k free vertices, never untangled);
                              hbl_layer_geometry sets it, the twisted grids do not */
    const double *anchor;
    const double *radius;
    double polish_ftol;  /* inner_ftol once the mesh is valid (eps at its floor: polishing,
                            not untangling), if larger (1e-6) */
    hbl_parallel parallel; /* the cavities of a round in parallel (default: none) */
    int ref_diagonal;    /* 1: the targets ref hold only the diagonal of each corner's
                            matrix, [24 n_hexes] (3 per corner, the rest 0): a third of the
                            memory (hbl_layer_geometry's targets are diagonal); 0: [72] */
    const uint8_t *fan_hexes; /* [n_hexes] or NULL: a marked hex (hbl_layer_geometry marks
                            those of faces with more than 64 sides or a corner of more
                            than 64 edges) below sj_threshold is no cavity seed when a
                            corner between two fixed edges bounds its scaled Jacobian
                            below 0.01: no motion makes it usable */
    /* Targets on demand (NULL: none): with ref NULL, target(target_user, h, diag) writes
     * the diagonal targets of hex h (as ref_diagonal: diag[3 c + k] for edge e_k at corner
     * c) when a cavity takes the hex in, so that no [24 n_hexes] array is held:
     * hbl_layer_geometry computes them from the placed positions, 192 bytes per hex off
     * the peak of its untangling. Called from the cavities' threads (parallel): it may
     * only read what it shares. */
    void (*target)(void *user, int64_t hex, double diag[24]);
    void *target_user;
} hbl_untangle_options;

void hbl_untangle_default_options(hbl_untangle_options *o);

typedef struct hbl_untangle_result {
    int64_t inverted_before, inverted_after; /* hexes with a corner det <= 0 */
    int64_t inverted_locked;  /* of inverted_after: hexes with an inverted corner whose four
                                 vertices are all fixed (no motion can repair it) */
    double min_sj_before, min_sj_after;      /* min over hexes of the scaled Jacobian */
    int64_t n_problems;       /* cavity problems solved */
    int64_t max_free;         /* free vertices of the largest problem */
    int rounds;               /* cavity rounds run */
    int whole_mesh;           /* 1 if a round covered every hex */
    int budget_hit;           /* 1 if a time / iteration budget stopped a problem */
    int64_t outer_iterations, inner_iterations, evaluations; /* summed over problems */
    int64_t work;             /* work units spent (see max_work) */
    double seconds;
    int64_t cavities_grown;   /* cavities given up unsolved because the harmonic positions
                                 of their free vertices (the locked rim interpolated) left
                                 a corner inverted by more than half its target: the
                                 tangle is a large motion the rim holds back, so the
                                 cavity grows (not counted in n_problems) */
} hbl_untangle_result;

/*
 * Move the non-fixed vertices of a hex mesh so that every hex corner gets a positive
 * Jacobian determinant, and smooth towards the target shapes, by minimising the
 * regularised Winslow energy of Garanzha et al. 2021 on the 8 corner tets of each hex,
 * in cavities around the inverted and poor hexes.
 *
 *  xyz [3 n_points] in/out; fixed [n_points] 1 = must not move (may be NULL: none);
 *  hex_vtx [8 n_hexes] 0-based, Gmsh/VTK/MEDIT order;
 *  ref: NULL, or [72 n_hexes] target edge vectors: ref[72 h + 9 c + 3 k + i] is coordinate
 *       i of the target of edge e_k at corner c (corner edges as in hbl_hex_corner_dets),
 *       each corner's target positively oriented. NULL: a cube of the mean size of the
 *       hexes of each cavity (from their total volume, which the cavity's fixed boundary
 *       determines); or hbl_untangle_options.target.
 *  o may be NULL (defaults); r receives what was reached (always filled).
 *
 * Returns HBL_OK only if no hex is left inverted; HBL_ERR_BUDGET if the time limit ended
 * the work first, HBL_ERR_INFEASIBLE if the rounds ran out (a hex whose inverted corner
 * is all fixed can never be repaired), HBL_ERR_INPUT (vertex index out of range,
 * non-finite coordinate), HBL_ERR_USAGE, HBL_ERR_NOMEM. In every case xyz holds the
 * positions reached (a cavity's result is kept only if it inverts no more hexes than it
 * started with); fixed vertices are never written. Deterministic unless time_limit cuts
 * (max_work, a budget in work, keeps it so).
 */
hbl_status hbl_untangle(int64_t n_points, double *xyz, const uint8_t *fixed, int64_t n_hexes,
                        const int32_t *hex_vtx, const double *ref,
                        const hbl_untangle_options *o, hbl_untangle_result *r, hbl_diag *d);

/* ------------------------------------------------------------------------------------ */
/* Layer geometry (place.c, overlap.c; paper 4.5, 5.1, 5.4)                             */
/* ------------------------------------------------------------------------------------ */

/* The geometry stage's default budget is counted in work, not seconds (issue 13: the same
 * layer on any machine, load and thread count). Work units: an untangler energy
 * evaluation costs the hexes of its problem (hbl_untangle_options.max_work); a placement
 * round and a contact check cost a fixed number of units per hex of the layer (a check
 * of only what moved since the last one: per moved quad and node, and a little per quad
 * scanned), set so that a unit takes about as long as one hex evaluation. HBL_GEOMETRY_DEFAULT_WORK is
 * about what HBL_GEOMETRY_DEFAULT_BUDGET seconds bought on the reference machine (2
 * cores, one used; the calibration is in docs/SCALING.md): the corpus's largest layers
 * (~10^6 hexes) need a small part of it, gmshbench_laufrad (185k hexes, thousands of
 * inverted after the placement) all of it. HBL_GEOMETRY_WALL_CAP s of wall time is the
 * safety cap beside it: when that fires first the result depends on the machine and the
 * run says so (a warning, geometry_wall_cap_hit in the report). The cap is twice what the
 * default work costs here: at 160 s, gmshbench_laufrad hit it beside three other CPU-bound
 * jobs on 2 cores (after 1.2e8 and 1.7e8 units). */
#define HBL_GEOMETRY_DEFAULT_BUDGET 120.0
#define HBL_GEOMETRY_DEFAULT_WORK 200000000LL
#define HBL_GEOMETRY_WALL_CAP 250.0

/* The chord-free fallback's shares of the geometry budget (hbl_mesh_options
 * no_chord_free_fallback): the first pass that started badly gets
 * HBL_FALLBACK_FIRST_SHARE of it, the fallback's pass what is left but
 * HBL_DEGRADE_RESERVE, kept for the degradation of the places it leaves inverted
 * (gmshbench_laufrad: its last 3 inverted hexes, which a fallback given all the rest
 * left to a degradation with nothing left). */
#define HBL_FALLBACK_FIRST_SHARE 0.45
#define HBL_DEGRADE_RESERVE 0.2
/* hbl_mesh_options.quality_rounds by default */
#define HBL_QUALITY_ROUNDS 4

/* Zero-initialise, then set what differs from the defaults. */
typedef struct hbl_geometry_options {
    double thickness;       /* absolute layer thickness H; 0: from thickness_ratio */
    double thickness_ratio; /* H_v = ratio x the mean length of the Q_s edges at vertex v
                               (half the surface edges); 0: 0.5 */
    int max_retries;        /* overlap rounds (local thickness halved, placement and
                               untangling again); 0: 4; < 0: none */
    int no_untangle;        /* 1: placement only */
    int no_overlaps;        /* 1: no overlap detection */
    int laplace_irregular;  /* 1: the paper's Laplacian averaging of the inner nodes that
                               only irregular configurations place (every other node
                               fixed) after the placement; off by default: with solved
                               valences on tests/data and 11 corpus meshes it doubled the
                               hexes inverted by the placement and lowered the minimum
                               SICN after untangling (mean 0.18 against 0.29 with the
                               harmonic directions) */
    int no_wedge_caps;      /* 1: no thickness caps in acute convex wedges (H_v <=
                               0.7 d tan(alpha) on the faces of an edge of dihedral
                               alpha < 90 degrees, d the distance from the edge) */
    const hbl_untangle_options *untangle; /* given: one hbl_untangle call with these; NULL:
                               the defaults in two calls, the inverted hexes alone
                               (sj_threshold 0, cavities up to the whole layer), then one
                               bounded pass over the poor hexes (2 rounds, never the whole
                               layer) */
    int sphere_layout;      /* 1: at configurations that are neither the fan nor a ridge
                               fan, where the rule's inner directions leave a hex corner at
                               v below 0.2 (scaled Jacobian), lay D_v out on the sphere by
                               maximin sweeps (kept where it reaches 0.1, not at vertices
                               with a star quad of SICN < 0.1). Off by default: with solved
                               valences (12/2026) it raised the min SICN after untangling
                               on 9 of 40 meshes (hexme_s10 0.24 -> 0.46, mambo_S8 0.18 ->
                               0.27, hexme_n07 0.20 -> 0.31), lowered it by < 0.01 on 3,
                               left gmshbench_crankshaft with 23 inverted hexes instead of
                               27 (min SICN -0.55 -> -0.001), mambo_S9, M5, S26, S27 equal,
                               but mambo_S24 ended with 27 inverted hexes instead of 24
                               (near-degenerate ones in its 1-degree pinch, far from any
                               vertex it changed: the untangling rounds there are chaotic) */
    /* Thickness from proximity (thickness.c), before placement: the layer must not meet
     * the layer of a facing wall (thin slabs, fins, channels, nested shells). */
    double proximity_fraction; /* H_v <= F x the distance from v to the nearest wall
                               reached through the inside (faces within 60 degrees of
                               facing v, with v on their inner side, or the first wall
                               along v's inward normal); 0: 0.4 (two facing layers fill at
                               most 80 % of the gap) */
    double thickness_gradation; /* then, over every surface edge (v, w), the thinning
                               factor s = H / H_asked grows by at most 1 + G, or the
                               thickness by at most G x |vw|, whichever allows more (a
                               Dijkstra sweep that only lowers H): a thinned spot fades out
                               over a few rings instead of folding the hexes of its
                               neighbours; 0: 0.25; < 0: none. The caps in acute wedges
                               (no_wedge_caps) come after it. */
    int no_proximity;       /* 1: no proximity cap (the gradation and the wedge caps still
                               apply) */
    double node_bound;      /* untangling keeps each inner node within node_bound x its
                               thickness H of where the placement put it (a penalty in the
                               untangler's energy, then a projection), so a thinned layer
                               stays thin; 0: 1.0; < 0: no bound */
    double node_bound_free; /* the same factor's multiple where nothing capped H below the
                               asked thickness (proximity, gradation, wedge caps, thinning):
                               room for the untangler to undo a sheared placement; 0: 1 (no
                               difference). hbl_mesh runs a second geometry pass with 3
                               where the first one leaves the min SICN below 0.1, and keeps
                               the better of the two */
    double time_geometry;   /* wall seconds for the whole call (placement rounds, untangling,
                               overlap checks); when it ends the best state reached is kept
                               (budget_hit). 0: the default, a work budget (max_work) with
                               HBL_GEOMETRY_WALL_CAP s as its safety cap; > 0: a wall budget
                               (the layer then depends on the machine's speed and load);
                               < 0: no limit. The first placement and its overlap check
                               always run; each hbl_untangle call gets the time and work
                               that are left (at most its own time_limit, max_work) */
    int64_t max_work;       /* work units for the whole call (see HBL_GEOMETRY_DEFAULT_WORK);
                               0: HBL_GEOMETRY_DEFAULT_WORK when time_geometry is 0, none
                               when it is set; < 0: none */
    const double *thickness_scale; /* [nv] or NULL (all 1): factor on each vertex's
                               thickness H_v to start from, e.g. the scale of an earlier run
                               (hbl_geometry_result.scale) on the same surface */
    int no_overlap_thinning; /* 1: overlaps are detected and counted, but only inverted hexes
                               thin the layer (the degradation's runs, which start from
                               the thicknesses an earlier run reached) */
    const uint8_t *keep_nodes; /* [n_nodes of the layer] or NULL: 1 = the node keeps the
                               position it has in l->xyz (e.g. from an earlier run) instead
                               of being placed; the untangler may still move it */
    int keep_clean;         /* 1: the kept positions are those of a state of the same quads
                               with no overlapping quad pair and no node outside the volume
                               (an earlier run's, checked): the contact checks then test
                               only the quads and nodes that moved from it, with the full
                               check's answer */
    int trial;              /* 1: the call ends at the first untangling that leaves hexes
                               inverted, without thinning rounds after it (a trial whose
                               failure costs nothing: the degradation's quality rounds,
                               which drop such a state anyway) */
    const double *edge_alpha; /* [ne] or NULL (computed, as hbl_ideal_compute does): the
                               interior dihedral angles (hbl_ideal.alpha).
                               Where the wall folds flat onto itself (an edge of angle 0: a
                               fin whose two faces lie on each other) the volume has no
                               thickness: the hexes of the fold's vertices and of their
                               neighbours are left out of untangling (they cannot become
                               positive) and reported as "folded-wall" */
    /* A shorter budget for a placement that starts badly (0: none, the default): when the
     * first placement leaves at least short_fraction x n_hexes hexes inverted, the stage
     * ends after short_share (0..1) of its work budget (of time_geometry when it has no
     * work budget; a safety cap stays whole): hbl_mesh's chord-free fallback keeps the
     * rest for another configuration. */
    double short_fraction, short_share;
    hbl_parallel parallel; /* for the stage's overlap checks, outside nodes and quality
                              figures, and for the untangler (its options' own, when it
                              has some) */
} hbl_geometry_options;

typedef struct hbl_geometry_result {
    hbl_mesh_quality quality;   /* of the final positions */
    int64_t inverted_placed;    /* inverted hexes right after the placement (first round) */
    int64_t n_overlaps;         /* intersecting quad pairs left */
    int64_t n_outside;          /* inner nodes left outside the volume (hbl_layer_outside_nodes);
                                   they thin the layer like overlaps */
    int32_t *outside;           /* [n_outside] their node ids, owned */
    int32_t *overlap;           /* [2 n_overlaps] quad pairs: id < n_wall is Q_s quad id,
                                   else Q_I quad id - n_wall; owned */
    int rounds;                 /* placement + untangling rounds run (1 + overlap retries) */
    int64_t n_thinned;          /* surface vertices whose thickness was reduced */
    hbl_untangle_result untangle; /* of the last round */
    double t_place, t_untangle, t_overlap, seconds;
    double frac_full_thickness; /* wall vertices whose final thickness (after proximity,
                                   wedge caps, gradation and the overlap rounds) is at
                                   least 0.9 x the thickness asked (H or ratio x edge) */
    double t_thickness;        /* seconds of the thickness field (proximity, gradation) */
    int32_t n_proximity;       /* wall vertices thinned by the proximity cap */
    int budget_hit;             /* 1: the budget (work or time) ended the rounds (or cut an
                                   untangling); the positions are the best state seen:
                                   fewest inverted hexes + overlaps + outside nodes, then
                                   fewest inverted hexes, then highest min SICN */
    double time_budget;         /* the wall budget or safety cap used, s (inf: none) */
    int64_t work_budget;        /* the work budget used, units (0: none) */
    int64_t work;               /* work units spent */
    int wall_cap_hit;           /* 1: the wall clock ended a work budget (the result then
                                   depends on the machine) */
    int shortened;              /* 1: short_share cut the budget (options short_fraction) */
    int best_round;             /* round (1-based) whose positions are returned */
    int untangled_rounds;       /* rounds in which some hex needed the untangler (0: it
                                   moved nothing, and its options, bounds included, did
                                   not matter) */
    double *scale;              /* [nv] owned: the factor on H_v of the returned positions
                                   (1 = as asked, halved by each thinning) */
} hbl_geometry_result;

/*
 * Give the inner nodes of layer l (built on s) their positions (4.5): wall nodes stay; a
 * node of vertex v's configuration is v plus the tangential offsets of its dual vertices
 * in D_v plus H_v along the inward direction of its interior dual vertices (the inward
 * normal in smooth regions, tilted towards the feature faces elsewhere; nodes bounded by
 * boundary dual vertices only, as on convex ridges and corners, at H_v along each face's
 * inward in-face direction, i.e. at the offset corner); nodes shared by several vertices
 * take the mean. Then the inverted and poor hexes are untangled with the wall fixed,
 * towards target boxes (tangential size of the surface face, thickness H); Q_I is tested
 * against itself and Q_s, the thickness halved around overlaps and everything redone.
 * Rounds: while the placement itself has overlaps or inverted hexes and thinning reduces
 * their number, the thickness is halved around them (vertex and its neighbours) before
 * any untangling; after untangling, overlaps and hexes left inverted thin the layer again,
 * up to max_retries rounds in all. Every state reached (after a placement whose overlaps
 * were checked, after each untangling) is compared with the best so far by one rule
 * (fewest defects: inverted hexes + overlapping quad pairs + outside nodes; then fewest
 * inverted hexes, then highest min SICN) and
 * the best one is returned (best_round, scale). The rounds stop when time_geometry ends
 * (budget_hit, and a warning): the untangler gets the time left at each call.
 * Returns HBL_OK when it ran (inverted hexes or overlaps that remain are in r), an error
 * for bad arguments or memory. r is always filled; free with hbl_geometry_result_free.
 */
hbl_status hbl_layer_geometry(const hbl_surface *s, hbl_layer *l,
                              const hbl_geometry_options *o, hbl_geometry_result *r,
                              hbl_diag *d);
void hbl_geometry_result_free(hbl_geometry_result *r);

/* Inward directions of the surface vertices (place.c), for callers that choose simpler
 * configurations where the placement cannot be valid: at vertex v, the unit direction d
 * that maximises mu_v = min over v's face corners of c_k . d, c_k the unit inward normal
 * of the corner of face f_k at v (minus the cross product of its two edges from v; the
 * sign of the hex corner at v whose other edges run to mid(e_k) and mid(e_k+1) when the
 * layer edge from v goes along d). mu_v <= 0: no direction is inward for every corner
 * (a fan, i.e. the extrusion, at v cannot be placed without an inverted hex corner
 * there, whatever the thickness). Any output may be NULL: dir [3 nv], margin [nv] (mu_v),
 * none [nv] (1 where mu_v <= 0). Returns the number of such vertices. Deterministic, no
 * allocation. */
int32_t hbl_inward_directions(const hbl_surface *s, double *dir, double *margin, uint8_t *none);

/*
 * Overlapping quad pairs of Q_I with Q_I and of Q_I with Q_s (overlap.c's header has the
 * whole definition). Each quad is the closed triangles 0-1-2 and 0-2-3; two quads overlap
 * when a triangle of each meet outside the hull of their common nodes (by id): with no
 * common node, touching counts (a corner on the other quad, crossings along an edge,
 * coplanar overlap); with one common node, any other common point; with a common edge, a
 * flat fold onto the neighbour. So a fold of Q_I around a shared node is found; Q_I of
 * hbl_layer_build shares no node with Q_s, so any contact with the wall counts. Every sign is exact
 * (no tolerance), candidates come from bounding-volume trees (memory linear in the quads
 * plus the pairs found). *pairs (owned by the caller, free()) gets 2 *n quad ids as in
 * hbl_geometry_result, sorted, smaller id first. Errors: HBL_ERR_USAGE (no layer),
 * HBL_ERR_INPUT (non-finite coordinate, node index out of range), HBL_ERR_NOMEM.
 */
hbl_status hbl_layer_overlaps(const hbl_layer *l, int64_t *n, int32_t **pairs, hbl_diag *d);
/* The same with the searches in pieces through par's parallel-for (NULL or 1 thread: the
 * caller's thread only; hbl_parallel): the Q_I self pairs in pieces of the tree walk, the
 * Q_I - Q_s queries in chunks of Q_I quads, each piece with its own list, the lists then
 * joined in piece order and sorted: the same *pairs bit for bit whatever the runner, the
 * thread count or the order. (Layers with star centres, fans of 128 quads or more at a
 * node, take the star rules of overlap.c on the caller's thread.) */
hbl_status hbl_layer_overlaps_parallel(const hbl_layer *l, const hbl_parallel *par, int64_t *n,
                                       int32_t **pairs, hbl_diag *d);

/*
 * Layer nodes that should be inside the volume and are not: every node off the wall (id
 * >= nv + ne + nf, i.e. not a vertex, mid-edge or face-centre node of Q_s) that is not
 * strictly inside the volume bounded by Q_s (outside it, or exactly on it). Exact (ray
 * parity with a symbolically tilted ray, robust where the ray meets wall edges and
 * vertices). *nodes (owned by the caller, free()) gets the *n node ids (0-based,
 * increasing). For the driver: a hex with such a node sticks out of the volume even when
 * no quad pair overlaps (e.g. a layer thicker than a slab folded through it), so the
 * thickness should be reduced at the surface vertex of each hex holding one (corner 0).
 * Errors as hbl_layer_overlaps.
 */
hbl_status hbl_layer_outside_nodes(const hbl_layer *l, int64_t *n, int32_t **nodes,
                                   hbl_diag *d);
/* The same with the nodes in chunks through par's parallel-for (as above): each chunk
 * flags its own nodes, the list is then made in node order; the same bit for bit. */
hbl_status hbl_layer_outside_nodes_parallel(const hbl_layer *l, const hbl_parallel *par,
                                            int64_t *n, int32_t **nodes, hbl_diag *d);

/* ------------------------------------------------------------------------------------ */
/* The whole pipeline (pipeline.c, report.c; paper 4.1-4.5, 5.1)                        */
/* ------------------------------------------------------------------------------------ */

/* A surface vertex where hexes stay inverted after the degradation (see hbl_mesh_options),
 * with the reason: "wall-quad" (a Q_s quad corner at the vertex has non-positive area: the
 * surface mesh is already bad there), "wall-crossing" (a face at the vertex crosses a
 * neighbouring face of the input or lies folded flat on another: a local self-intersection
 * that the self-intersection test tolerates, hbl_mesh_result.crossing_face), "folded-wall"
 * (the wall folds flat onto itself within
 * one ring of the vertex, an edge of interior angle 0: no thickness for any layer),
 * "user-constraint" (a simpler configuration would
 * change an edge the user fixed), "no-placeable-configuration" (every configuration tried,
 * down to the extrusion around it, left it inverted), "budget" (time_geometry ended before
 * the ladder did), "not-tried" (degradation off or out of rounds). */
typedef struct hbl_stuck_vertex {
    int32_t vertex;     /* surface vertex, 0-based */
    int64_t input_id;   /* 1-based input point id (hbl_surface.v_input + 1) */
    double xyz[3];
    int64_t hexes;      /* inverted hexes of its configuration */
    double wall_sicn;   /* the lowest SICN of its Q_s quads (signed against the input face's
                           normal): near 0 where the input is nearly degenerate there */
    double min_sicn;    /* the lowest SICN of its hexes */
    char reason[32];
} hbl_stuck_vertex;

/* What one run did: filled by hbl_mesh_soup / hbl_mesh_arrays. Times are wall seconds;
 * a stage that did not run has time NAN (null in the JSON). t_read and t_write are the
 * caller's (NAN unless it sets them); t_total is the pipeline's own wall time, a caller
 * that reads and writes adds its times to it before printing. */
/* Peak resident set size of the calling process so far, in bytes (VmHWM of
 * /proc/self/status); -1 where the system does not tell (not Linux). */
int64_t hbl_peak_rss_bytes(void);

#define HBL_PLACES_LISTED 20

typedef struct hbl_report {
    char input[256];          /* name given to the pipeline */
    int extrude;              /* 1: all-2 valences (no solver) */
    int valid;                /* 1: hbl_layer_validate passed; 0 failed or not run */
    int validated;            /* 1: the validator ran */
    int geometry;             /* 1: the geometry stage ran */
    int compared;             /* 1: the extrusion comparison ran */
    /* per-stage times */
    double t_read, t_surface, t_ideal, t_constraints, t_solve, t_layer, t_validate,
        t_geometry, t_extrusion, t_write, t_total;
    /* peak resident set size of the process in bytes (VmHWM, hbl_peak_rss_bytes) when each
     * stage ended: it only grows, so the stage where it jumps made the peak; -1 where not
     * measured (not Linux, or the stage did not run). peak_rss: the last measured. */
    int64_t rss_read, rss_surface, rss_ideal, rss_solve, rss_layer, rss_validate,
        rss_geometry, rss_extrusion, rss_write, peak_rss;
    /* processor seconds of the process (clock()) for the long stages and the whole call */
    double cpu_solve, cpu_geometry, cpu_extrusion, cpu_total;
    /* sizes */
    int32_t surface_vertices, surface_edges, surface_faces, surface_components;
    int64_t hexes, nodes, wall_quads, inner_quads;
    /* valences: seeds and sub-problems (4.4) */
    int32_t dt;               /* distance threshold used */
    double time_init, time_improve; /* solver budgets per sub-problem, s (inf: none) */
    int32_t seeds;
    int32_t n_sub, n_solved, n_proved, n_whole_component;
    int32_t unknowns_min, unknowns_median, unknowns_max, radius_max;
    hbl_subproblem_stats *sub; /* [n_sub] copy, owned (freed with the result) */
    int64_t fixed_edges, edge_groups; /* user constraints applied */
    /* energy E of Eq. 4 */
    double energy, energy_extrusion, energy_reduction_pct; /* 100 (Ee - E) / Ee, 0 if Ee = 0 */
    int32_t changed_from_nstar; /* edges whose valence is not round(x) within its domain */
    double energy_before_choice; /* hbl_valences.energy_solver: before the parts worse than
                                    the extrusion were set back to 2 */
    int32_t extruded_parts;      /* hbl_valences.n_extruded_parts */
    /* classes (DESIGN.md "Colours") */
    int32_t irregular_vertices; /* surface vertices of class irregular */
    int32_t feature_vertices;   /* of class ideal feature */
    int64_t n_class[4];         /* hexes per class (index HBL_CLASS_*) */
    /* geometry of the layer and of the extrusion run (0 hexes: quality all 1) */
    hbl_mesh_quality quality, extrusion_quality;
    int64_t overlaps, extrusion_overlaps;
    int64_t outside_nodes;     /* layer nodes off the wall not strictly inside it */
    /* Where they are, the first HBL_PLACES_LISTED of each in the layer's order: the two
     * quads of an overlapping pair (kind 0 a wall quad Q_s, 1 an inner quad Q_I; id within
     * its kind, 0-based; its centroid) and the outside nodes (id, position). */
    int32_t n_overlap_places, n_outside_places;
    struct {
        int8_t kind[2];
        int64_t quad[2];
        double centroid[2][3];
    } overlap_places[HBL_PLACES_LISTED];
    struct {
        int64_t node;
        double xyz[3];
    } outside_places[HBL_PLACES_LISTED];
    int64_t inverted_placed;   /* right after the placement, before untangling */
    int geometry_rounds;
    int64_t thinned_vertices;
    int64_t extrusion_hexes;
    int64_t warnings;          /* warnings the diag counted during the run */
    /* geometry budget and degradation (hbl_mesh_options.no_degrade) */
    int geometry_budget_hit;   /* the budget (work or time) ended the stage: best state kept */
    double time_geometry_budget; /* wall budget or safety cap, s (inf: none) */
    int64_t geometry_work, geometry_work_budget; /* work units spent, budget (0: none) */
    int geometry_wall_cap_hit; /* the safety cap ended the work budget */
    int64_t solver_max_nodes;  /* node budget per sub-problem (0: none) */
    int32_t solver_time_stops; /* hbl_valences.n_time_stops */
    int reproducible;          /* no wall clock decided anything: the same output on any
                                  machine, load and thread count */
    double full_thickness_fraction; /* of the surface vertices, those whose final H_v is at
                                   least 0.9 x the thickness asked */
    int32_t simplified_vertices; /* vertices whose star valences are no longer the solver's */
    int32_t degrade_rounds;    /* re-solve, rebuild, place and untangle rounds run */
    /* The quality polish (polish.c), the geometry's last step: inner nodes moved and kept,
     * the min SICN before it, whether a first attempt made contacts and was undone, its
     * time (NAN: did not run). */
    int64_t polish_moved;
    double polish_min_sicn_before, t_polish;
    int polish_undone;
    int64_t extrusion_polish_moved;
    /* 1: the degradation left hexes inverted where the extrusion comparison had none, and
     * the all-2 layer placed again had none either: it is the output (valences all 2) */
    int extrusion_adopted;
    /* The chord-free fallback (hbl_mesh_options.chord_free_fallback): ran, kept, and the
     * state it reached (before the degradation), with its Eq. 4 energy and time. */
    int chord_free_ran, chord_free_kept;
    int64_t chord_free_inverted, chord_free_overlaps;
    double chord_free_energy, t_chord_free;
    double energy_solved;      /* Eq. 4 of the solver's valences (energy: of those used) */
    double degrade_energy;     /* what the degradation's simplifications cost: energy -
                                  energy_solved, or - chord_free_energy when kept */
    int64_t n_stuck;           /* vertices where hexes stay inverted, and why */
    hbl_stuck_vertex *stuck;   /* [n_stuck] owned (freed with the result) */
    /* quality figures: Q_s quads (fixed by the surface) and poor hexes */
    double wall_min_sicn;      /* min SICN of the wall quads Q_s (midpoint subdivision),
                                  signed against their surface face's normal */
    int64_t poor_hexes, extrusion_poor_hexes; /* hexes with SICN < 0.2 */
    /* where the geometry stage's time went: its first run's placements, untangling and
     * overlap checks, then the degradation rounds (wall s) */
    double t_geometry_place, t_geometry_untangle, t_geometry_overlaps, t_degrade;
    /* N graded layers (hbl_mesh_options.layers); layers = 1 and the rest NAN / 0 without.
     * With layers > 1, hexes, nodes, inner_quads, n_class, quality, poor_hexes describe the
     * refined (output) layer and single_* the single layer it came from. Heights per wall
     * vertex: the first height is the mean length of the refined hex edges from the
     * vertex into the volume, the thickness that of the single layer's. */
    int32_t layers;
    double growth;
    double first_height_asked;   /* the absolute h1 asked (first_height), else NAN */
    double first_height_asked_min, first_height_asked_median, first_height_asked_max;
                                 /* per wall vertex: s_1 x its asked thickness */
    double first_height_min, first_height_median, first_height_max; /* achieved */
    double first_height_within_10pct; /* fraction of wall vertices within 10 % of asked */
    double full_stack_fraction;       /* of the wall vertices, those whose total thickness
                                         is within 10 % of asked (nothing capped it) */
    double first_height_within_10pct_full; /* the first fraction among those alone */
    double thickness_min, thickness_median, thickness_max; /* total achieved */
    double coverage;             /* hbl_refine_check.coverage (NAN: not checked) */
    int64_t covered_wall_quads;
    int refined_valid;           /* 1: hbl_layer_validate_refined passed */
    int64_t single_hexes, single_nodes;
    hbl_mesh_quality single_quality;
    int64_t single_poor_hexes;
    int64_t refined_overlaps;    /* hbl_layer_overlaps of the refined layer (-1: not run) */
    int64_t refined_inverted_split; /* inverted sub-hexes right after the split, before the
                                   untangler repaired what it could with the single layer's
                                   nodes fixed (-1: not run) */
    double t_refine, t_refine_check; /* s */
    double refine_hexes_per_s;   /* output hexes / t_refine */
    double energy_single_layer;  /* with layers > 1 (not extruded): Eq. 4 of the single
                                    layer's solution (its domains, n_e >= 1), from a second
                                    solve with the same options; NAN when not run */
    int32_t single_layer_subproblems, single_layer_proved; /* of that solve */
    double t_single_layer_solve; /* s */
} hbl_report;

/* The report as pretty-printed JSON (one "key": value per line), starting with a flat
 * object "summary" (input, valid, extrude, surface_vertices, surface_faces, hexes,
 * energy, energy_extrusion, energy_reduction_pct, min_sicn, mean_sicn, min_sj, inverted,
 * overlaps, extrusion_min_sicn, extrusion_mean_sicn, extrusion_inverted, subproblems,
 * subproblems_proved, time_solve, time_geometry, time_total,
 * time_geometry_per_10k_hexes, time_total_per_10k_hexes; none of these keys appears again
 * in the file, so a grep for one finds one line), then detail objects. Numbers
 * that are not finite are written null. *text is malloc'ed (the caller free()s it). */
hbl_status hbl_report_json(const hbl_report *r, char **text, hbl_diag *d);
/* The human summary block (several lines, each ending in '\n'), malloc'ed. */
hbl_status hbl_report_summary(const hbl_report *r, char **text, hbl_diag *d);

/* Zero-initialise, then set what differs from the defaults. */
typedef struct hbl_mesh_options {
    int extrude;              /* 1: n_e = 2 everywhere (the inward extrusion), no solver */
    hbl_valence_options valences; /* dt (0: 2), cp budgets (time_init 0: 30 s,
                                 time_improve 0: 3 s per sub-problem), on_subproblem; its
                                 user-constraint fields are replaced when rules are given */
    hbl_layer_options layer;
    hbl_geometry_options geometry; /* thickness, thickness_ratio, no_untangle, ... */
    int no_geometry;          /* 1: keep the topology stage's provisional positions (no
                                 placement, untangling, overlaps, extrusion comparison) */
    /* user constraints on CAD feature curves (4.2, hbl_constraints_from_curves) */
    const hbl_curve_rule *rules;
    int32_t n_rules;
    int same_valence_per_curve;
    int compare_extrusion;    /* 1: also place and untangle the all-2 extrusion layer and
                                 report its quality (timed apart, t_extrusion; its geometry
                                 gets half of geometry.time_geometry, no degradation) */
    int no_check;             /* 1: skip hbl_layer_validate (cheap: on by default) */
    int allow_self_intersections; /* 1: skip hbl_surface_check_self_intersections */
    /* Degradation (paper 5.4): hexes left inverted by the geometry stage (after its
     * thinning rounds) are fixed by simpler configurations where they are: the valences
     * around their vertex are re-solved with its non-2 valences moved one step towards 2,
     * then with all its edges at 2 (the extrusion there), then with the edges of its 1- and
     * 2-rings at 2, each time as fixed values of a local sub-problem so that every vertex
     * stays realizable (last resort: the whole surface component, all-2 being feasible);
     * the layer is rebuilt, validated, placed and untangled again, within the geometry
     * budget. The best state (fewest inverted + overlaps + outside nodes, then fewest
     * inverted, then highest min SICN) is
     * kept; the report lists what was simplified and what stays inverted and why. */
    int no_degrade;           /* 1: keep the solver's configuration whatever the geometry
                                 (also with geometry.no_untangle, placement only) */
    int32_t max_degrade_rounds; /* 0: 8 */
    /* The chord-free fallback (issue 11; 0: on, the default; 1: off;
     * -1 below). Where the solved
     * valences have ears (n_e = 1), the geometry budget is finite and the first placement
     * leaves at least 0.5 % of the hexes inverted, the first geometry pass gets 60 % of
     * that budget. If that cuts it while hexes are inverted, quads overlap or nodes lie
     * outside, the valences are solved again with n_e >= 2 on every
     * edge (the domains of --layers N: convex ridges extruded, concave fans kept, no
     * chord in any D_v), and that layer is built, validated, placed and untangled with the
     * time left; the better state by the geometry stage's rule goes on to the
     * degradation. Why: on gmshbench_laufrad the ears' hexes over strips of sliver quads
     * along its convex ridges leave the untangler 2355 inverted hexes after placement and
     * no time for the ladder (112 inverted, 928 overlapping pairs at 120 s), while with
     * n_e >= 2 the placement thins to 188 and the pass ends in 40 s with 1 inverted. */
    hbl_parallel parallel;    /* threads or the host's runner for every stage that has
                                 independent work (today the geometry stage's checks and
                                 the untangler; see hbl_parallel); geometry.parallel,
                                 when set, wins there */
    int no_chord_free_fallback; /* -1: test and diagnosis hook, the fallback runs after
                                   the first pass whatever that pass's state */
    int no_polish;            /* 1: no quality polish (polish.c) after the geometry, neither of
                                 the layer nor of the extrusion comparison: the untangler's
                                 positions are final */
    int32_t quality_rounds;   /* once nothing is inverted and nothing overlaps: up to this
                                 many rounds in which the vertices of the worst hexes (SICN
                                 within 0.05 of the minimum or below 0.2; below 0.5; and
                                 below what their wall quads allow) take one step towards
                                 the extrusion; each state is polished, and kept when its
                                 minimum SICN rises by 0.005 (or a tenth of it) with no
                                 more hexes below 0.2; a round that inverts or overlaps is
                                 dropped; two rounds in a row not kept end them, and they
                                 spend at most the work the stage spent before them (at
                                 least 1e7 units), none above 500k hexes (0: the default,
                                 HBL_QUALITY_ROUNDS; negative: none). Each round costs a
                                 geometry pass. */
    /* Test and diagnosis hook: surface vertices (0-based) simplified in the first
     * degradation round as if a hex of theirs stayed inverted (NULL: none); the state
     * reached replaces the solver's even if it is not better. */
    const int32_t *force_simplify;
    int32_t n_force_simplify;
    /* N graded layers (refine.c, issue 12). layers 0 or 1: the single layer, nothing else
     * changes. layers N >= 2 (up to HBL_MAX_LAYERS): the valences are solved with n_e >= 2
     * on every edge (hbl_ideal.lo raised to 2: convex ridges get the extrusion's two hexes,
     * concave ridges and corners keep their fans), every D_v is chord-free
     * (layer.chord_free), the single layer is placed, untangled and degraded as usual at
     * the total thickness, then split into N sub-layers (hbl_layer_refine) with heights
     * growing by `growth` from the wall; the refined layer is hbl_mesh_result.refined.
     * Total thickness: geometry.thickness / thickness_ratio as for one layer (the first
     * height follows, h1 = H (g - 1) / (g^N - 1)), or first_height. A curve rule or fixed
     * valence of 1 is then an error (HBL_ERR_USAGE, kind "valence-1-with-layers"). The
     * refined layer is not untangled again (the wall is fixed and the sub-nodes follow the
     * single layer's hexes). */
    int32_t layers;
    double growth;            /* g > 0, height of layer j+1 / height of layer j; 0: 1.2 */
    double first_height;      /* > 0: absolute first height h1, the total thickness is then
                                 h1 (g^N - 1) / (g - 1) (h1 N when g = 1) and
                                 geometry.thickness / thickness_ratio must be 0; 0: none */
} hbl_mesh_options;

/* Everything a run produced; free with hbl_mesh_result_free. */
typedef struct hbl_mesh_result {
    hbl_surface surface;
    hbl_ideal ideal;
    hbl_valences valences;    /* with extrude: n = n0 = all 2, no sub-problems */
    hbl_layer layer;          /* with its geometry */
    hbl_geometry_result geometry;
    hbl_report report;
    hbl_layer refined;        /* N graded layers (layers > 1): the output layer; empty
                                 otherwise (then `layer` is the output) */
    hbl_refine_check refine_check; /* of `refined` (hbl_layer_validate_refined), when run */
    uint8_t *crossing_face;   /* [surface.nf] or NULL: 1 where the input crosses itself
                                 locally (faces crossing a neighbour, or folded flat onto
                                 another: what the self-intersection test tolerates); the
                                 places left inverted there are "wall-crossing" */
} hbl_mesh_result;

/*
 * The whole pipeline on a polygon soup: surface validation, ideal valences (4.3), user
 * constraints (4.2), decomposition and solve (4.4) unless extrude, layer topology (4.1),
 * validation, placement and untangling (4.5), quality (5.1), the extrusion comparison if
 * asked. name is used in messages and the report (may be NULL). opts may be NULL.
 * Progress: one level-1 line per stage to d->log (level 2: detail). Errors: bad input
 * (HBL_ERR_FORMAT / _INPUT), user constraints that leave no solution or name no curve
 * (HBL_ERR_INFEASIBLE / _USAGE), a layer the validator rejects (HBL_ERR_INTERNAL).
 * Inverted hexes or overlaps left are not errors (see the report; a warning says so).
 * out is always initialised (free it with hbl_mesh_result_free whatever the status).
 */
hbl_status hbl_mesh_soup(const hbl_soup *soup, const char *name, const hbl_mesh_options *opts,
                         hbl_mesh_result *out, hbl_diag *d);
/* The same, taking the soup: it is freed (hbl_soup_free) as soon as the surface is built,
 * so that the input is not held through the run (the hexbl command: 16 MB of
 * big_mambo_M8_200k's 400 MB peak), and in every case before this returns. */
hbl_status hbl_mesh_soup_take(hbl_soup *soup, const char *name, const hbl_mesh_options *opts,
                              hbl_mesh_result *out, hbl_diag *d);
/* The same on the caller's arrays (not copied, not kept): n_points points xyz[3 n_points],
 * n_faces faces of any size, corners of face f at face_vtx[face_off[f] .. face_off[f+1])
 * (0-based), face_tag [n_faces] CAD surface ids or NULL (all 0). */
hbl_status hbl_mesh_arrays(int64_t n_points, const double *xyz, int64_t n_faces,
                           const int64_t *face_off, const int32_t *face_vtx,
                           const int32_t *face_tag, const hbl_mesh_options *opts,
                           hbl_mesh_result *out, hbl_diag *d);
void hbl_mesh_result_free(hbl_mesh_result *r);

/* Q_I alone as a quad soup for a core mesher: nodes renumbered in order of first use,
 * faces reversed so that they point out of the volume the layer leaves free (the input
 * convention), tag 1, group "bl_top". */
hbl_status hbl_layer_inner_soup(const hbl_layer *l, hbl_soup *out, hbl_diag *d);

#ifdef __cplusplus
}
#endif
#endif /* HEXBL_H */
