/* sirvdb eval (distortion between two surfaces) and sirvdb info (what a file holds). */
#include <errno.h>
#include <inttypes.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "codec_cli.h"
#include "error.h"
#include "mesh.h"
#include "mesh_io.h"
#include "mesh_topology.h"
#include "metrics.h"
#include "path_util.h"
#include "sir.h"
#include "sirz.h"
#include "sirs.h"
#include "snc_model.h"
#include "sirvdb_vdb.h"

#define MAX_SAMPLES 10000000L /* about 1 GB of working memory per mesh */
#define MAX_GRIDS 256         /* grids listed per .vdb file */

static const char eval_help[] =
    "usage: sirvdb eval REF TEST [TEST...] [--samples N] [--seed S] [--json]\n"
    "\n"
    "Geometric error of each TEST against REF. Each is a mesh (.obj .ply .off .stl) or a\n"
    ".vdb level set (its zero surface is extracted with sparse marching cubes first).\n"
    "All are normalised by REF's bounding box (centred, largest side 1.99), so every\n"
    "distance is in those units. N points are sampled by area on each surface. REF is\n"
    "read, sampled and indexed once for all TESTs; each TEST gets the same figures as\n"
    "on its own.\n"
    "\n"
    "Paper protocol: each sample's distance to the nearest sample of the other set.\n"
    "  Chamfer-L1 (mean of the two mean distances), F-score at 0.005 with precision\n"
    "  (TEST samples near REF) and recall (REF samples near TEST), normal consistency\n"
    "  (mean |cos| to the nearest sample), Hausdorff (largest distance). It has a floor:\n"
    "  a surface against itself scores above 0, from sampling alone.\n"
    "Surface protocol: each sample's exact distance to the other surface. No floor: a\n"
    "  surface against itself gives 0.\n"
    "\n"
    "A TEST that cannot be read or evaluated is reported (in --json, an object with\n"
    "\"error\") and the others still are; the exit status is then 1.\n"
    "\n"
    "options:\n"
    "  --samples N  points per surface (default 100000)\n"
    "  --seed S     random seed (default 1); a seed always gives the same numbers\n"
    "  --json       one JSON object (several TESTs: an array of them, in order)\n"
    "               instead of a table\n";

static const char info_help[] =
    "usage: sirvdb info FILE...\n"
    "\n"
    "Describes each FILE:\n"
    "  mesh (.obj .ply .off .stl): vertices, faces, bounding box, surface area, edges,\n"
    "    boundary edges (one face), non-manifold edges (three or more faces) and whether\n"
    "    it is watertight (neither); vertices at equal positions count as one.\n"
    "  .vdb: every grid's name, class, value type, voxel size, active voxels, background\n"
    "    and band width, and the metadata sirvdb writes.\n"
    "  .snc: the SNC model's format version, architecture, layers, parameters, id and\n"
    "    CDF tables.\n"
    "  .sirz: the compressed file's header (model id, grid, normalisation, latent and\n"
    "    per-level voxel counts, stream sizes) after checking its CRC.\n";

/* Writes s as a JSON string. */
static void json_string(const char *s)
{
    putchar('"');
    for (const unsigned char *c = (const unsigned char *)s; *c; c++) {
        if (*c == '"' || *c == '\\') printf("\\%c", *c);
        else if (*c < 0x20) printf("\\u%04x", *c);
        else putchar(*c);
    }
    putchar('"');
}

/* {"ref": ..., "test": ..., "error": MSG}: a TEST that could not be evaluated. */
static void print_json_error(const char *ref, const char *test, const char *msg)
{
    printf("{\n  \"ref\": ");
    json_string(ref);
    printf(",\n  \"test\": ");
    json_string(test);
    printf(",\n  \"error\": ");
    json_string(msg);
    printf("\n}");
}

static void print_json(const char *ref, const char *test, const sv_mesh *mr, const sv_mesh *mt,
                       const sv_eval_opts *o, const sv_metrics *r)
{
    /* %.10g: more digits than any use of these numbers needs, and never "nan". */
    printf("{\n  \"ref\": ");
    json_string(ref);
    printf(",\n  \"test\": ");
    json_string(test);
    printf(",\n  \"ref_faces\": %zu,\n  \"test_faces\": %zu,\n", mr->nfaces, mt->nfaces);
    printf("  \"samples\": %zu,\n  \"seed\": %" PRIu64 ",\n  \"threshold\": %.10g,\n", r->samples,
           o->seed, o->threshold);
    printf("  \"norm_center\": [%.10g, %.10g, %.10g],\n  \"norm_scale\": %.10g,\n",
           r->norm.center[0], r->norm.center[1], r->norm.center[2], r->norm.scale);
    const struct {
        const char *key;
        double v;
    } rows[] = {
        {"chamfer_l1", r->chamfer_l1},
        {"chamfer_ref_to_test", r->ref_to_test},
        {"chamfer_test_to_ref", r->test_to_ref},
        {"precision", r->precision},
        {"recall", r->recall},
        {"fscore", r->fscore},
        {"normal_consistency", r->normal_consistency},
        {"hausdorff", r->hausdorff},
        {"surface_chamfer_l1", r->surface_chamfer_l1},
        {"surface_chamfer_ref_to_test", r->surface_ref_to_test},
        {"surface_chamfer_test_to_ref", r->surface_test_to_ref},
        {"surface_precision", r->surface_precision},
        {"surface_recall", r->surface_recall},
        {"surface_fscore", r->surface_fscore},
        {"surface_hausdorff", r->surface_hausdorff},
        {"surface_hausdorff_ref_to_test", r->surface_hausdorff_ref_to_test},
        {"surface_hausdorff_test_to_ref", r->surface_hausdorff_test_to_ref},
    };
    size_t n = sizeof rows / sizeof *rows;
    for (size_t i = 0; i < n; i++)
        printf("  \"%s\": %.10g%s\n", rows[i].key, rows[i].v, i + 1 < n ? "," : "");
    printf("}");
}

static void print_table(const char *ref, const char *test, const sv_eval_opts *o,
                        const sv_metrics *r)
{
    printf("ref   %s\ntest  %s\n", ref, test);
    printf("%zu samples per surface, seed %" PRIu64 "; distances in REF's normalised units "
           "(1 = %.6g input units)\n\n",
           r->samples, o->seed, sv_norm_unit(&r->norm));
    printf("%-22s %12s %12s\n", "", "paper", "surface");
    printf("%-22s %12.6g %12.6g\n", "chamfer-L1", r->chamfer_l1, r->surface_chamfer_l1);
    printf("%-22s %12.6g %12.6g\n", "  ref -> test", r->ref_to_test, r->surface_ref_to_test);
    printf("%-22s %12.6g %12.6g\n", "  test -> ref", r->test_to_ref, r->surface_test_to_ref);
    char label[32];
    snprintf(label, sizeof label, "F-score@%g", o->threshold);
    printf("%-22s %12.6f %12.6f\n", label, r->fscore, r->surface_fscore);
    printf("%-22s %12.6f %12.6f\n", "  precision", r->precision, r->surface_precision);
    printf("%-22s %12.6f %12.6f\n", "  recall", r->recall, r->surface_recall);
    printf("%-22s %12.6g %12.6g\n", "hausdorff", r->hausdorff, r->surface_hausdorff);
    printf("%-22s %12s %12.6g\n", "  ref -> test", "", r->surface_hausdorff_ref_to_test);
    printf("%-22s %12s %12.6g\n", "  test -> ref", "", r->surface_hausdorff_test_to_ref);
    printf("%-22s %12.6f %12s\n", "normal consistency", r->normal_consistency, "-");
}

int cmd_eval(int argc, char **argv)
{
    const char *cmd = "eval";
    int json = 0;
    sv_eval_opts o = sv_eval_defaults();
    /* REF then the TESTs: at most argc - 1 positionals */
    const char **paths = malloc((size_t)argc * sizeof *paths);
    if (!paths) {
        sv_fail("out of memory");
        return cli_report(cmd);
    }
    int npaths = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        long v;
        if (cli_is_help(a)) {
            fputs(eval_help, stdout);
            free(paths);
            return 0;
        } else if (strcmp(a, "--samples") == 0) {
            if (cli_int(cmd, a, i + 1 < argc ? argv[++i] : NULL, 1, MAX_SAMPLES, &v)) goto usage;
            o.samples = (size_t)v;
        } else if (strcmp(a, "--seed") == 0) {
            if (cli_int(cmd, a, i + 1 < argc ? argv[++i] : NULL, 0, LONG_MAX, &v)) goto usage;
            o.seed = (uint64_t)v;
        } else if (strcmp(a, "--json") == 0) {
            json = 1;
        } else if (cli_positional(cmd, a, paths, &npaths, argc)) {
            goto usage;
        }
    }
    if (npaths < 2) {
        free(paths);
        return cli_usage_error(cmd, "needs two files, REF and TEST");
    }

    sv_mesh ref = {0};
    sv_eval_ref *prepared = NULL;
    if (sv_surface_read(paths[0], &ref) || !(prepared = sv_eval_ref_new(&ref, &o))) {
        int rc = cli_report(cmd);
        sv_mesh_free(&ref);
        free(paths);
        return rc;
    }
    int ntests = npaths - 1, failed = 0;
    if (json && ntests > 1) printf("[\n");
    for (int k = 1; k <= ntests; k++) {
        sv_mesh test = {0};
        sv_metrics r;
        int ok = !sv_surface_read(paths[k], &test) && !sv_eval_test(prepared, &test, &r);
        if (!ok) {
            failed++;
            /* in an array, the failed TEST keeps its place */
            if (json && ntests > 1) print_json_error(paths[0], paths[k], sv_last_error());
            cli_report(cmd);
        } else if (json) {
            print_json(paths[0], paths[k], &ref, &test, &o, &r);
        } else {
            if (k > 1) putchar('\n');
            print_table(paths[0], paths[k], &o, &r);
        }
        if (json && (ok || ntests > 1)) fputs(k < ntests ? ",\n" : "\n", stdout);
        fflush(stdout);
        sv_mesh_free(&test);
    }
    if (json && ntests > 1) printf("]\n");
    sv_eval_ref_free(prepared);
    sv_mesh_free(&ref);
    free(paths);
    return failed ? 1 : 0;
usage:
    free(paths);
    return 2;
}

/* ---- info: one entry per kind of file; a new file format adds a probe and a printer ---- */

static int info_mesh(const char *path)
{
    sv_mesh m;
    if (sv_mesh_read(path, &m)) return -1;
    sv_topology t;
    if (sv_mesh_validate(&m, path) || sv_mesh_topology(&m, &t)) {
        sv_mesh_free(&m);
        return -1;
    }
    double lo[3], hi[3];
    sv_mesh_bbox(&m, lo, hi);
    printf("%s: mesh\n", path);
    printf("  %-20s %zu (%zu distinct positions in use)\n", "vertices", m.nverts, t.positions);
    printf("  %-20s %zu (%zu degenerate)\n", "faces", m.nfaces, t.degenerate_faces);
    printf("  %-20s %.9g %.9g %.9g\n", "bbox min", lo[0], lo[1], lo[2]);
    printf("  %-20s %.9g %.9g %.9g\n", "bbox max", hi[0], hi[1], hi[2]);
    printf("  %-20s %.9g %.9g %.9g\n", "bbox size", hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
    printf("  %-20s %.9g\n", "surface area", sv_mesh_area(&m));
    printf("  %-20s %zu\n", "edges", t.edges);
    printf("  %-20s %zu\n", "boundary edges", t.boundary_edges);
    printf("  %-20s %zu\n", "non-manifold edges", t.nonmanifold_edges);
    printf("  %-20s %s\n", "watertight", t.watertight ? "yes" : "no");
    sv_mesh_free(&m);
    return 0;
}

static int info_vdb(const char *path)
{
    sv_vdb_grid_info *g = malloc(MAX_GRIDS * sizeof *g);
    if (!g) return sv_fail("out of memory");
    int n = sv_vdb_list(path, g, MAX_GRIDS);
    if (n < 0) {
        free(g);
        return -1;
    }
    printf("%s: OpenVDB file, %d grid%s%s\n", path, n, n == 1 ? "" : "s",
           n == MAX_GRIDS ? " (listing stops there)" : "");
    for (int i = 0; i < n; i++) {
        const sv_vdb_grid_info *d = &g[i];
        printf("  grid %d: \"%s\"\n", i, d->name);
        printf("    %-18s %s\n", "class", d->grid_class);
        printf("    %-18s %s\n", "value type", d->value_type);
        const double *vs = d->voxel_size;
        if (vs[0] == vs[1] && vs[1] == vs[2])
            printf("    %-18s %.9g\n", "voxel size", vs[0]);
        else
            printf("    %-18s %.9g %.9g %.9g\n", "voxel size", vs[0], vs[1], vs[2]);
        printf("    %-18s %" PRIu64 "\n", "active voxels", d->active_voxels);
        if (strcmp(d->value_type, "float") == 0)
            printf("    %-18s %.9g (half band width %.4g voxels)\n", "background", d->background,
                   d->band_voxels);
        if (d->meta[0]) printf("    %-18s %s\n", "sirvdb metadata", d->meta);
    }
    free(g);
    return 0;
}

static int info_snc(const char *path)
{
    sv_snc_model m;
    if (sv_snc_model_load(path, &m)) return -1;
    size_t params = (size_t)m.arch.width * SV_ENTROPY_PARAMS;
    for (size_t i = 0; i < m.nlayers; i++)
        params += sv_layer_weights(&m.layers[i].desc) + (size_t)m.layers[i].desc.cout;
    char hex[65];
    for (int k = 0; k < 32; k++) snprintf(hex + 2 * k, 3, "%02x", m.id[k]);
    printf("%s: SNC model\n", path);
    printf("  %-20s %d\n", "format version", 1);
    printf("  %-20s width %d, res_units %d, stages %d\n", "architecture", m.arch.width, m.arch.res_units,
           m.arch.stages);
    printf("  %-20s %zu\n", "layers", m.nlayers);
    printf("  %-20s %zu\n", "parameters", params);
    printf("  %-20s %s\n", "id", hex);
    if (m.ncdf > 0)
        printf("  %-20s %d symbols (%d..%d) x %d channels\n", "cdf tables", m.ncdf, m.cdf_min,
               m.cdf_min + m.ncdf - 1, m.arch.width);
    else
        printf("  %-20s none (not exported for coding)\n", "cdf tables");
    sv_snc_model_free(&m);
    return 0;
}

static int info_sirz(const char *path)
{
    uint8_t *buf;
    size_t n;
    if (sv_read_file(path, (size_t)1 << 30, "a .sirz file", &buf, &n)) return -1;
    sv_sirz h;
    int rc = sv_sirz_parse(buf, n, path, &h);
    if (!rc) {
        char hex[65];
        for (int k = 0; k < h.id_len; k++) snprintf(hex + 2 * k, 3, "%02x", h.model_id[k]);
        printf("%s: sirvdb compressed surface, %zu bytes (CRC ok)\n", path, n);
        printf("  %-20s %u (features: %s)\n", "format version", h.version,
               sv_sirz_feature_coding(&h) == SV_LATENT_CONTEXT ? "context-adaptive" : "static tables");
        printf("  %-20s %s\n", "model id", hex);
        printf("  %-20s K=%d, band %g\n", "grid", h.res, h.band);
        printf("  %-20s center (%.9g, %.9g, %.9g), scale %.9g\n", "normalisation", h.center[0], h.center[1],
               h.center[2], h.scale);
        printf("  %-20s %llu at stride %d\n", "latents", (unsigned long long)h.nlatent, 1 << h.stages);
        printf("  %-20s %.3f (the model's rate row the latents were scaled at)\n", "rate position",
               (double)h.rate / SV_SIRZ_RATE_ONE);
        for (int s = h.stages - 1; s >= 0; s--)
            printf("  %-20s %llu voxels at stride %d\n", s == h.stages - 1 ? "decoder keeps" : "", 
                   (unsigned long long)h.counts[s], 1 << s);
        if (h.tile_shift)
            printf("  %-20s tiles of %d voxels a side (the counts above: the largest tile's)\n", "decoder",
                   1 << h.tile_shift);
        printf("  %-20s %s of 8 corners%s%s%s\n", "surface completion", h.flags & SV_SIRZ_SIX ? "6" : "7",
               h.flags & SV_SIRZ_FACE_RULE ? ", and across crossed faces" : "",
               h.flags & SV_SIRZ_CLOSE ? "; closing of cubes that lack one corner" : "",
               h.flags & SV_SIRZ_ISLANDS ? "; island flip" : "");
        printf("  %-20s %zu bytes, CRC 4 bytes\n", "header", h.header_len);
        printf("  %-20s %zu bytes (%.2f bits per latent)\n", "coordinate stream", h.coords_len,
               8.0 * (double)h.coords_len / (double)h.nlatent);
        if (h.tile_shift) printf("  %-20s %zu bytes\n", "tile stream", h.tiles_len);
        printf("  %-20s %zu bytes (%.2f bits per latent)\n", "feature stream", h.feats_len,
               8.0 * (double)h.feats_len / (double)h.nlatent);
    }
    free(buf);
    return rc;
}

static int is_sirs(const char *path, const unsigned char *head, size_t n)
{
    (void)path;
    return sv_sirs_sniff(head, n);
}

static int is_sirz(const char *path, const unsigned char *head, size_t n)
{
    (void)path;
    return n >= 4 && memcmp(head, "SIRZ", 4) == 0;
}

/* SNC model files start with "SNC1". */
static int is_snc(const char *path, const unsigned char *head, size_t n)
{
    (void)path;
    return n >= 4 && memcmp(head, "SNC1", 4) == 0;
}

/* OpenVDB files start with the 32-bit magic number 0x56444220 ("VDB "), little-endian. */
static int is_vdb(const char *path, const unsigned char *head, size_t n)
{
    (void)path;
    return n >= 4 && head[0] == 0x20 && head[1] == 0x42 && head[2] == 0x44 && head[3] == 0x56;
}

/* Mesh formats carry no reliable magic (OBJ and ASCII STL are free text): go by name. */
static int is_mesh(const char *path, const unsigned char *head, size_t n)
{
    (void)head;
    (void)n;
    return sv_mesh_readable_ext(path);
}

static const struct {
    int (*probe)(const char *path, const unsigned char *head, size_t n);
    int (*print)(const char *path);
} info_kinds[] = {
    {is_vdb, info_vdb},
    {is_snc, info_snc},
    {is_sirz, info_sirz},
    {is_sirs, seq_info},
    {is_mesh, info_mesh},
};

static int info_file(const char *path)
{
    unsigned char head[16];
    FILE *f = fopen(path, "rb");
    if (!f) return sv_fail("%s: cannot open: %s", path, strerror(errno));
    size_t n = fread(head, 1, sizeof head, f);
    fclose(f);
    for (size_t i = 0; i < sizeof info_kinds / sizeof *info_kinds; i++)
        if (info_kinds[i].probe(path, head, n)) return info_kinds[i].print(path);
    return sv_fail("%s: unknown file type (expected a mesh: .obj .ply .off .stl, a .vdb, .snc, .sirz or .sirs)", path);
}

int cmd_info(int argc, char **argv)
{
    const char *cmd = "info";
    int nfiles = 0;
    for (int i = 1; i < argc; i++) {
        if (cli_is_help(argv[i])) {
            fputs(info_help, stdout);
            return 0;
        }
        if (argv[i][0] == '-' && argv[i][1]) return cli_usage_error(cmd, "unknown option '%s'", argv[i]);
        nfiles++;
    }
    if (nfiles == 0) return cli_usage_error(cmd, "needs a FILE");
    int rc = 0;
    for (int i = 1; i < argc; i++)
        if (info_file(argv[i])) rc = cli_report(cmd);
    return rc;
}
