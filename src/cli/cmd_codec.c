/* sirvdb compress / decompress: the codec's command line. */
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "backend.h"
#include "cli.h"
#include "codec.h"
#include "error.h"
#include "mesh_io.h"
#include "models.h"
#include "sirvdb_vdb.h"
#include "metrics.h"
#include "nn_cl.h"
#include "path_util.h"
#include "sdf.h"
#include "surface.h"

#define MAX_SIRZ ((size_t)1 << 30) /* no honest .sirz comes near 1 GiB */

static const char device_help[] =
    "  --device D   OpenCL device: an index or name from `sirvdb devices`, or gpu|cpu\n"
    "               (default: SIRVDB_DEVICE, else the first GPU, else the CPU); `ref` runs\n"
    "               the plain C reference instead (slow; no OpenCL needed)\n"
    "  --model M    model: the name of a shipped model (compiled in), `default`, or the\n"
    "               path of a .snc file\n";

/* The device and model help, with the shipped models' names. */
static void common_help(void)
{
    char list[256];
    sv_model_list(list, sizeof list);
    fputs(device_help, stdout);
    printf("               shipped models: %s; default: %s%s\n", list, sv_model_default_name(),
           sv_model_is_placeholder(NULL) ? " (not shipped yet: " SV_MODEL_PLACEHOLDER ", untrained)" : "");
}

static const char compress_help[] =
    "usage: sirvdb compress IN OUT.sirz [--res K | --size BYTES | --error E] [--rate R] [--model M]\n"
    "                       [--effort N] [--device D] [--quiet] [--progress]\n"
    "\n"
    "Compresses a surface: IN is a mesh (.obj .ply .off .stl) or a .vdb level set (ours\n"
    "is taken as it is; a foreign one is resampled through its zero surface). The\n"
    "narrow-band SDF at resolution K goes through the SNC encoder; its latents (at 1/4\n"
    "resolution) are coded losslessly: coordinates by a context-modelled octree coder,\n"
    "features with the model's integer tables. Prints sizes, bits per input vertex and\n"
    "the time of each stage. The output is written atomically.\n"
    "\n"
    "options:\n"
    "  --res K      grid resolution, 16..2048 (default 256; a .vdb of ours: its own K)\n"
    "  --quiet      print nothing but errors\n"
    "  --progress   show the percentage of long stages on stderr even when it is not a\n"
    "               terminal (on a terminal it is shown by default)\n"
    "  --size BYTES the largest K whose file fits BYTES (rate control: a binary search over\n"
    "               K = 32..1024 in steps of 8, 7 encodes; prints each try and the choice)\n"
    "  --error E    the smallest K whose decoded surface is within surface Chamfer-L1 E of\n"
    "               the input (normalised units, as `sirvdb eval`; each try is also decoded)\n"
    "  --effort N   encoder effort 0..2 (default 0: one pass): 1 and 2 choose the voxel counts\n"
    "               the decoder keeps (in the header) by decoding 3 or 12 candidates and\n"
    "               keeping the one closest to the input; same size, same decoder\n"
    "  --rate R     rate position of a variable-rate model, 0 (smallest file) to its last\n"
    "               row (best quality), fractions interpolate (default: the model's middle;\n"
    "               a one-rate model takes only 0)\n";

static const char decompress_help[] =
    "usage: sirvdb decompress IN.sirz OUT.(vdb|obj|ply|stl) [--half-width W] [--grid-name NAME]\n"
    "                         [--max-memory SIZE] [--model M] [--device D] [--quiet]\n"
    "\n"
    "Decodes a .sirz file with the model it was made with (a shipped model is found by\n"
    "the id the file names; --model only for a .snc file): the latents, then the SNC\n"
    "decoder, into a VDB level set (OUT.vdb, the conventions of mesh2vdb) or a mesh\n"
    "(sparse marching cubes), in the input's original coordinates. The memory the\n"
    "decoder needs is estimated from the file's header before anything is allocated, and a\n"
    "file that would need more than --max-memory is refused with the numbers.\n"
    "\n"
    "options:\n"
    "  --half-width W  a .vdb output is a standard level set of half width W voxels, rebuilt\n"
    "               from the decoded band with OpenVDB's tools (default 3, what OpenVDB's\n"
    "               filters and Houdini expect; 0: the decoded band as it is)\n"
    "  --grid-name NAME  the .vdb grid's name (default surface; Blender's Volume to Mesh\n"
    "               modifier looks for density)\n"
    "  --quiet      print nothing but errors\n"
    "  --max-memory SIZE  most memory the decoder may use (K, M, G suffixes; default: half\n"
    "               of this machine's memory)\n";

static void model_note(const char *name)
{
    if (sv_model_is_placeholder(name))
        printf("note: no trained default model is compiled in; using the untrained placeholder %s:\n"
               "      every stage runs, but the decoded surface is not meaningful\n",
               SV_MODEL_PLACEHOLDER);
}

/* Shared options of both commands; returns 1 if argv[*i] was one, 0 if not, -1 on error. */
static int common_option(const char *cmd, int argc, char **argv, int *i, const char **model,
                         const char **device)
{
    const char *a = argv[*i];
    if (strcmp(a, "--model") && strcmp(a, "--device")) return 0;
    if (*i + 1 >= argc) return cli_usage_error(cmd, "%s needs a value", a), -1;
    *(strcmp(a, "--model") ? device : model) = argv[++*i];
    return 1;
}

/* The SIR of a mesh or .vdb input at resolution res (0: default, or a .vdb's own). */
static int input_sir(const char *path, int res, int progress, sv_sir *sir, size_t *nverts)
{
    sv_sdf_opts o;
    sv_sdf_defaults(&o);
    o.res = res;
    o.progress = progress;
    return sv_surface_to_sir(path, &o, sir, nverts);
}

/* ---- rate control: the K that meets a byte budget or an error target ---- */

/* The resolutions rate control tries: every multiple of FIT_STEP in [FIT_MIN, FIT_MAX],
 * ascending. Bytes grow with K (about K^2) and the error falls with it, so a binary
 * search finds the setting in 7 encodes; steps of 8 keep a budget's file within a few
 * percent of it. The error is measured as `sirvdb eval` does (its default samples). */
#define FIT_MIN 32
#define FIT_MAX 1024
#define FIT_STEP 8
#define FIT_N ((FIT_MAX - FIT_MIN) / FIT_STEP + 1)
static int fit_res_at(int i) { return FIT_MIN + FIT_STEP * i; }

typedef struct fit_ctx {
    const char *path;
    const sv_snc_model *m;
    const sv_backend *b;
    double rate;
    int quiet;
    sv_mesh ref;  /* the input's surface, for --error */
    int have_ref;
    sv_eval_ref *er;
} fit_ctx;

/* Encodes path at K into *buf; with err, also decodes it and measures the surface
 * Chamfer-L1 against the input's surface. */
static int fit_try(fit_ctx *f, int K, uint8_t **buf, size_t *n, double *err, sv_sir *sir_out, size_t *nverts)
{
    sv_sir sir = {0};
    *buf = NULL, *n = 0;
    int rc = input_sir(f->path, K, 0, &sir, nverts);
    if (!rc) rc = sv_codec_encode(&sir, f->m, &f->b->be, f->rate, buf, n, NULL);
    if (!rc && err) {
        sv_sir dec = {0};
        sv_mesh test = {0};
        sv_metrics met;
        rc = sv_codec_decode(*buf, *n, f->path, f->m, &f->b->be, 0, &dec, NULL, NULL);
        if (!rc) rc = sv_sir_mesh(&dec, &test);
        if (!rc) rc = sv_eval_test(f->er, &test, &met);
        *err = rc ? INFINITY : met.surface_chamfer_l1;
        sv_sir_free(&dec), sv_mesh_free(&test);
    }
    if (!f->quiet && !rc) {
        printf("  rate control: K=%d: %zu bytes", K, *n);
        if (err) printf(", surface Chamfer-L1 %.3g", *err);
        printf("\n");
    }
    if (!rc && sir_out) *sir_out = sir;
    else sv_sir_free(&sir);
    if (rc) free(*buf), *buf = NULL;
    return rc;
}

/* The largest K whose file fits size bytes (size > 0), or the smallest K whose error is at
 * most target; the chosen file in *buf. Returns 0 or -1 (with the reachable extreme). */
static int fit(fit_ctx *f, size_t size, double target, uint8_t **buf, size_t *n, int *K_out, size_t *nverts)
{
    int lo = 0, hi = FIT_N - 1, best = -1;
    uint8_t *bb = NULL;
    size_t bn = 0;
    double extreme = target > 0 ? INFINITY : 0;
    while (lo <= hi) {
        int mid = (lo + hi) / 2;
        uint8_t *t;
        size_t tn;
        double e = 0;
        if (fit_try(f, fit_res_at(mid), &t, &tn, target > 0 ? &e : NULL, NULL, nverts)) {
            free(bb);
            return -1;
        }
        int ok = size ? tn <= size : e <= target;
        if (size && (extreme == 0 || (double)tn < extreme)) extreme = (double)tn;
        if (!size && e < extreme) extreme = e;
        if (ok) {
            free(bb);
            bb = t, bn = tn, best = mid;
        } else {
            free(t);
        }
        /* fits the budget: try larger; meets the error: try smaller */
        if (size ? ok : !ok) lo = mid + 1;
        else hi = mid - 1;
    }
    if (best < 0)
        return size ? sv_fail("%s: no setting fits %zu bytes: the smallest file this model makes of it is %.0f bytes "
                              "(K=%d)", f->path, size, extreme, fit_res_at(0))
                    : sv_fail("%s: no setting reaches surface Chamfer-L1 %g: the best is %.3g (up to K=%d)", f->path,
                              target, extreme, fit_res_at(FIT_N - 1));
    *buf = bb, *n = bn, *K_out = fit_res_at(best);
    return 0;
}

int cmd_compress(int argc, char **argv)
{
    const char *cmd = "compress";
    const char *pos[2] = {NULL, NULL}, *model = NULL, *device = NULL;
    int npos = 0;
    long res = 0;
    double rate = -1.0, target = 0.0;
    int quiet = 0, progress = -1;
    long effort = 0;
    size_t size = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        int c;
        if (cli_is_help(a)) {
            fputs(compress_help, stdout);
            common_help();
            return 0;
        } else if ((c = common_option(cmd, argc, argv, &i, &model, &device)) != 0) {
            if (c < 0) return 2;
        } else if (!strcmp(a, "--res")) {
            if (cli_int(cmd, a, i + 1 < argc ? argv[++i] : NULL, SV_RES_MIN, SV_RES_MAX, &res)) return 2;
        } else if (!strcmp(a, "--quiet")) {
            quiet = 1;
        } else if (!strcmp(a, "--progress")) {
            progress = 1;
        } else if (!strcmp(a, "--rate")) {
            if (cli_double(cmd, a, i + 1 < argc ? argv[++i] : NULL, 0.0, SV_SNC_MAX_RATES - 1, &rate)) return 2;
        } else if (!strcmp(a, "--effort")) {
            if (cli_int(cmd, a, i + 1 < argc ? argv[++i] : NULL, 0, SV_CODEC_MAX_EFFORT, &effort)) return 2;
        } else if (!strcmp(a, "--size")) {
            long v;
            if (cli_int(cmd, a, i + 1 < argc ? argv[++i] : NULL, 64, 1L << 40, &v)) return 2;
            size = (size_t)v;
        } else if (!strcmp(a, "--error")) {
            if (cli_double(cmd, a, i + 1 < argc ? argv[++i] : NULL, 1e-7, 1.0, &target)) return 2;
        } else if (cli_positional(cmd, a, pos, &npos, 2)) {
            return 2;
        }
    }
    if (npos < 2) return cli_usage_error(cmd, "needs IN and OUT.sirz");
    if ((size || target > 0) && res) return cli_usage_error(cmd, "--size and --error choose K themselves: drop --res");
    if (size && target > 0) return cli_usage_error(cmd, "give --size or --error, not both");
    if (!sv_path_has_ext(pos[1], ".sirz")) return cli_usage_error(cmd, "output must end in .sirz: %s", pos[1]);
    if (sv_output_ok(pos[1])) return cli_report(cmd);
    double t0 = sv_now();
    sv_snc_model m;
    if (sv_model_open(model, &m)) return cli_report(cmd);
    if (rate < 0.0) rate = sv_snc_default_rate(&m);
    if (progress < 0) progress = !quiet && isatty(2); /* percentages for long stages, on stderr */
    if (quiet) progress = 0;
    if (rate > (m.nrates > 0 ? m.nrates - 1 : 0)) {
        int top = m.nrates - 1;
        sv_snc_model_free(&m);
        if (top < 0) return cli_usage_error(cmd, "--rate %g: this model has one rate (0)", rate);
        return cli_usage_error(cmd, "--rate %g: this model's rates are 0 to %d", rate, top);
    }
    sv_backend b;
    if (sv_backend_open(device, &b)) {
        sv_snc_model_free(&m);
        return cli_report(cmd);
    }
    model_note(model);
    double t1 = sv_now();
    sv_sir sir = {0};
    size_t nverts = 0;
    uint8_t *buf = NULL;
    size_t n = 0;
    sv_codec_stats st;
    memset(&st, 0, sizeof st);
    int rc = 0;
    double t2 = t1;
    if (size || target > 0) { /* rate control: the file is one of the searched ones */
        fit_ctx f = {pos[0], &m, &b, rate, quiet, {0}, 0, NULL};
        if (target > 0) {
            /* the input's own surface as the reference: the mesh, or a level set's zero surface */
            rc = sv_path_has_ext(pos[0], ".vdb") ? sv_vdb_file_to_mesh(pos[0], &f.ref) : sv_mesh_read(pos[0], &f.ref);
            sv_eval_opts eo = sv_eval_defaults();
            if (!rc && !(f.er = sv_eval_ref_new(&f.ref, &eo))) rc = -1;
        }
        int K = 0;
        if (!rc) rc = fit(&f, size, target, &buf, &n, &K, &nverts);
        sv_eval_ref_free(f.er);
        sv_mesh_free(&f.ref);
        if (!rc) {
            sv_sirz h;
            rc = sv_sirz_parse(buf, n, pos[1], &h);
            st.file_bytes = n, st.latents = h.nlatent, st.coords_bytes = h.coords_len, st.feats_bytes = h.feats_len;
            if (!quiet) printf("rate control: K=%d, %zu bytes%s\n", K, n, size ? " (the largest K that fits)" : " (the smallest K that meets the error)");
        }
        t2 = sv_now();
    } else {
        rc = input_sir(pos[0], (int)res, progress, &sir, &nverts);
        t2 = sv_now();
        if (!rc) {
            if (!quiet) printf("%s: K=%d, %zu voxels in the band (%.2f s)\n", pos[0], sir.res, sir.n, t2 - t1);
            fflush(stdout);
            rc = sv_codec_encode_effort(&sir, &m, &b.be, rate, (int)effort, &buf, &n, &st);
        }
    }
    if (!rc) rc = sv_write_file(pos[1], buf, n);
    if (!rc && !quiet) {
        long long in_bytes = sv_file_size(pos[0]);
        double ratio = (double)in_bytes / (double)n;
        printf("%s -> %s: %zu bytes (input %lld bytes, %.1fx %s)", pos[0], pos[1], n, in_bytes,
               ratio >= 1.0 ? ratio : 1.0 / ratio, ratio >= 1.0 ? "smaller" : "larger");
        if (nverts) printf(", %.2f bits per input vertex", 8.0 * (double)n / (double)nverts);
        printf("\n  %zu latents: coordinates %zu bytes (%.2f bits each), features %zu bytes (%.2f bits each)\n",
               st.latents, st.coords_bytes, 8.0 * (double)st.coords_bytes / (double)st.latents, st.feats_bytes,
               8.0 * (double)st.feats_bytes / (double)st.latents);
        if (size || target > 0)
            printf("  time: model and device %.2f s, rate control %.2f s (%s), total %.2f s\n", t1 - t0, t2 - t1, b.name,
                   sv_now() - t0);
        else
            printf("  time: model and device %.2f s, SDF %.2f s, encoder %.2f s (%s), entropy coding %.3f s, total %.2f s\n",
                   t1 - t0, t2 - t1, st.net_s, b.name, st.coding_s, sv_now() - t0);
    }
    free(buf);
    sv_sir_free(&sir);
    sv_backend_close(&b);
    sv_snc_model_free(&m);
    return rc ? cli_report(cmd) : 0;
}

int cmd_decompress(int argc, char **argv)
{
    const char *cmd = "decompress";
    const char *pos[2] = {NULL, NULL}, *model = NULL, *device = NULL;
    int npos = 0;
    size_t max_memory = 0;
    sv_vdb_out vo = {3.0, NULL};
    int quiet = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        int c;
        if (cli_is_help(a)) {
            fputs(decompress_help, stdout);
            common_help();
            return 0;
        } else if ((c = common_option(cmd, argc, argv, &i, &model, &device)) != 0) {
            if (c < 0) return 2;
        } else if (!strcmp(a, "--max-memory")) {
            if (cli_size(cmd, a, i + 1 < argc ? argv[++i] : NULL, &max_memory)) return 2;
        } else if (!strcmp(a, "--quiet")) {
            quiet = 1;
        } else if (!strcmp(a, "--half-width")) {
            if (cli_double(cmd, a, i + 1 < argc ? argv[++i] : NULL, 0, 64, &vo.half_width)) return 2;
        } else if (!strcmp(a, "--grid-name")) {
            const char *v = i + 1 < argc ? argv[++i] : NULL;
            if (!v || !*v || strlen(v) > 63) return cli_usage_error(cmd, "--grid-name needs a name of 1 to 63 bytes");
            vo.grid_name = v;
        } else if (cli_positional(cmd, a, pos, &npos, 2)) {
            return 2;
        }
    }
    if (npos < 2) return cli_usage_error(cmd, "needs IN.sirz and OUT.(vdb|obj|ply|stl)");
    int to_vdb = sv_path_has_ext(pos[1], ".vdb");
    if (!to_vdb && !sv_mesh_writable_ext(pos[1]))
        return cli_usage_error(cmd, "output must end in .vdb, .obj, .ply or .stl: %s", pos[1]);
    if (sv_output_ok(pos[1])) return cli_report(cmd);
    double t0 = sv_now();
    uint8_t *buf;
    size_t n;
    if (sv_read_file(pos[0], MAX_SIRZ, "a .sirz file", &buf, &n)) return cli_report(cmd);
    sv_sirz hdr;
    sv_snc_model m;
    /* without --model, the shipped model the file names */
    if (sv_sirz_parse(buf, n, pos[0], &hdr) || sv_model_open_for(model, hdr.model_id, &m)) {
        free(buf);
        return cli_report(cmd);
    }
    sv_backend b;
    if (sv_backend_open(device, &b)) {
        free(buf);
        sv_snc_model_free(&m);
        return cli_report(cmd);
    }
    model_note(model);
    double t1 = sv_now();
    sv_sir sir;
    sv_codec_stats st;
    int rc = sv_codec_decode(buf, n, pos[0], &m, &b.be, max_memory, &sir, &st, NULL);
    free(buf);
    double t2 = sv_now(), t3 = t2;
    size_t faces = 0;
    if (!rc && sir.n == 0) rc = sv_fail("%s: decoded no voxel inside the grid", pos[0]);
    if (!rc) {
        rc = sv_sir_write(pos[1], &sir, &vo, &faces);
        t3 = sv_now();
    }
    if (!rc && !quiet) {
        printf("%s -> %s: K=%d, %zu latents -> %zu voxels", pos[0], pos[1], sir.res, st.latents, sir.n);
        if (faces) printf(", %zu faces", faces);
        printf(" (%lld bytes)\n", sv_file_size(pos[1]));
        printf("  time: model and device %.2f s, entropy decoding %.3f s, decoder %.2f s (%s), %s %.2f s, total %.2f s\n",
               t1 - t0, st.coding_s, st.net_s, b.name, to_vdb ? "vdb write" : "marching cubes + write", t3 - t2,
               sv_now() - t0);
    }
    sv_sir_free(&sir);
    sv_backend_close(&b);
    sv_snc_model_free(&m);
    return rc ? cli_report(cmd) : 0;
}
