/* sirvdb compress / decompress: the codec's command line. */
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "backend.h"
#include "cli.h"
#include "codec.h"
#include "codec_cli.h"
#include "refine.h"
#include "error.h"
#include "mesh_io.h"
#include "models.h"
#include "sirvdb_vdb.h"
#include "metrics.h"
#include "nn_cl.h"
#include "path_util.h"
#include "sdf.h"
#include "sirs.h"
#include "surface.h"

#define MAX_SIRZ ((size_t)1 << 30) /* no honest .sirz comes near 1 GiB */

static const char device_help[] =
    "  --device D   OpenCL device: an index or name from `sirvdb devices`, or gpu|cpu\n"
    "               (default: SIRVDB_DEVICE, else the first GPU, else the CPU); `ref` runs\n"
    "               the plain C reference instead (slow; no OpenCL needed)\n"
    "  --model M    model: the name of a shipped model (compiled in), `default`, or the\n"
    "               path of a .snc file\n";

void codec_common_help(void)
{
    char list[256];
    sv_model_list(list, sizeof list);
    fputs(device_help, stdout);
    printf("               shipped models: %s; default: %s%s\n", list, sv_model_default_name(),
           sv_model_is_placeholder(NULL) ? " (not shipped yet: " SV_MODEL_PLACEHOLDER ", untrained)" : "");
}

static const char compress_help[] =
    "usage: sirvdb compress IN OUT.sirz [--res K | --size BYTES | --error E] [--rate R] [--model M]\n"
    "                       [--effort N] [--max-memory SIZE] [--decode-memory SIZE] [--device D] [--quiet] [--progress]\n"
    "       sirvdb compress FRAMES OUT.sirs [--frames A-B] [--key-interval N] [--fit-decoder [--fit-steps N]] [--res K] ...\n"
    "\n"
    "Compresses a surface: IN is a mesh (.obj .ply .off .stl) or a .vdb level set (ours\n"
    "is taken as it is; a foreign one at its own voxel size, K its extent, and decodes\n"
    "onto its own index space; with --res, or a rotated transform or a band under 1.8\n"
    "voxels, it is resampled through its zero surface). The\n"
    "narrow-band SDF at resolution K goes through the SNC encoder; its latents (at 1/4\n"
    "resolution) are coded losslessly: coordinates by a context-modelled octree coder,\n"
    "features by adaptive binary models in the context of the neighbours already coded\n"
    "(integers only: a file decodes the same everywhere). Prints sizes, bits per input vertex and\n"
    "the time of each stage. The output is written atomically. IN - reads the mesh or\n"
    "level set from stdin (its format told by its first bytes), OUT - writes the .sirz to\n"
    "stdout (the summary then goes to stderr).\n"
    "\n"
    "options:\n"
    "  --res K      grid resolution, 16..2048 (default 256; a .vdb of ours: its own K)\n"
    "  --quiet      print nothing but errors\n"
    "  --progress   show the percentage of long stages on stderr even when it is not a\n"
    "               terminal (on a terminal it is shown by default)\n"
    "  --size BYTES the largest K whose file fits BYTES (rate control: a search over K =\n"
    "               32..1024 in steps of 8, from K=128 on a log-log guess, usually 3-5\n"
    "               encodes; then, for a variable-rate model without --rate, the highest\n"
    "               rate up to one row above the default that still fits, 1-4 encodes,\n"
    "               and the same from the row below the default (a larger K at coarser\n"
    "               latents): both files decoded, the closer one is written; prints each\n"
    "               try and the choice; a budget beyond the top of the search, K=1024,\n"
    "               gets that file and is told how far under it is)\n"
    "  --error E    the smallest file whose decoded surface is within surface Chamfer-L1 E of\n"
    "               the input (normalised units, as `sirvdb eval`; each try is also decoded);\n"
    "               for a variable-rate model without --rate, searched at the default rate\n"
    "               and at the row below, and the smaller file is written\n"
    "  --max-memory SIZE  most memory the encoder network and the file's decoder may use\n"
    "               (K, M, G suffixes; default half the RAM): a band that needs more is\n"
    "               encoded in cubic tiles with a halo of the network's reach (72 voxels),\n"
    "               to the same file; a file whose one-pass decode would need more than\n"
    "               it or 2 GiB is written for a tiled decoder (read by sirvdb 0.8 and\n"
    "               up: the largest tile whose decode fits, each\n"
    "               decoded with a halo of 16 voxels and its own counts; as fast as one\n"
    "               pass from K = 1024, in a fraction of the memory); with --size or\n"
    "               --error a K whose file would not decode within it even in tiles is\n"
    "               out of reach\n"
    "  --decode-memory SIZE  the most the file may ask of its decoder instead (tiled\n"
    "               above it; a size beyond the band's one-pass decode writes one pass)\n"
    "  --effort N   encoder effort 0..9, like zstd's levels (default 0: one pass); the\n"
    "               same decoder reads every file. 1, 2: the voxel counts the decoder keeps\n"
    "               (in the header) chosen by decoding 3 or 12 candidates against the\n"
    "               input, each with and without the decoder's face rule and its\n"
    "               6-corner completion (header flags that close the flat faces and thin\n"
    "               walls of CAD parts; read by sirvdb 0.6 and up): the closest wins, or\n"
    "               within 2% of it the one with the fewest holes the input does not\n"
    "               have; where holes remain, once more with the island flip (a flag\n"
    "               that removes small half-made bubbles and sheets at the band's edge;\n"
    "               read by sirvdb 0.12 and up). 3..9: the latents refined for this\n"
    "               surface by 4, 6, 8, 12, 16, 24 or 32 gradient steps through the\n"
    "               decoder (loss: error + a rate weight x the bits the coder\n"
    "               spends), then the counts and the flags as at 1. The rate weight is\n"
    "               the price of a bit along K here\n"
    "               (effort 0 at K and 1.25 K, decoded and measured), and the refined\n"
    "               file is kept only when it beats what a larger K would give for its\n"
    "               error, else effort 1's file is written (the line it prints says\n"
    "               which). Without --rate, a variable-rate model's row below its\n"
    "               default is tried at K as well, and refinement starts from that\n"
    "               rate where its point lies below the curve. Effort 9: -24% BD-rate\n"
    "               on 4 val meshes, -40% on high-poly ones, for about 50x effort 0's\n"
    "               time (15x on dense meshes, up to 95x on low-poly ones; effort 3:\n"
    "               -7% for 30x) and a few times its memory (benchmarks/EFFORT.md).\n"
    "               With --size or --error every try is at N\n"
    "  --frames A-B a sequence: FRAMES is a pattern (cache.%04d.vdb, cache.####.ply: the\n"
    "               frame number in the file name) or a folder of meshes or .vdb files (in\n"
    "               the order of the numbers in their names); without --frames, every file\n"
    "               the pattern matches. Every frame goes on one grid (K over the union of\n"
    "               the frames' boxes, so they line up in world space; level sets that\n"
    "               share one transform keep their own voxels without --res, K the union\n"
    "               of their bands, others are resampled onto it), coded one at a time\n"
    "               (memory: one frame's), into one .sirs file from which any frame\n"
    "               decodes without the network's work on the others (FORMAT_sirs.md)\n"
    "  --key-interval N  of a sequence: a frame's latents are coded predicted from the\n"
    "               frame before's where that is smaller, except every N-th frame (a key\n"
    "               frame, coded alone), so that a frame is reached after the entropy\n"
    "               decoding of at most N - 1 before it (default 32; 1: every frame alone)\n"
    "  --fit-decoder  of a sequence: fine-tune the decoder on its frames (the paper's 4.2:\n"
    "               the encoder and the latents' coding stay the shipped model's) and send\n"
    "               the change once, in the .sirs (integer steps of the model's own weight\n"
    "               grid, entropy coded): each frame decodes closer to its input for the\n"
    "               same latents. Of the changes of at least 1, 2 or 4 steps, the set\n"
    "               that saves most bytes at equal error net of its own size is sent (3\n"
    "               check frames decoded with each and measured against their inputs),\n"
    "               none if none pays. --fit-steps N gradient steps, one\n"
    "               frame each (default 2 per frame, 24..240), each about a training step\n"
    "  --rate R     rate position of a variable-rate model, 0 (smallest file) to its last\n"
    "               row (best quality), fractions interpolate (default: the middle row,\n"
    "               rounded down: 1 of vr2's 0..3; a one-rate model takes only 0). For\n"
    "               a better surface, a larger K usually costs fewer bytes than a higher\n"
    "               rate (models/validation.md)\n";

static const char decompress_help[] =
    "usage: sirvdb decompress IN.sirz OUT.(vdb|obj|ply|stl) [--half-width W] [--grid-name NAME]\n"
    "                         [--max-memory SIZE] [--model M] [--device D] [--quiet]\n"
    "       sirvdb decompress IN.sirs OUT-PATTERN [--frame I | --frames A-B] ...\n"
    "\n"
    "Decodes a .sirz file with the model it was made with (a shipped model is found by\n"
    "the id the file names; --model only for a .snc file): the latents, then the SNC\n"
    "decoder, into a VDB level set (OUT.vdb, the conventions of mesh2vdb) or a mesh\n"
    "(sparse marching cubes), in the input's original coordinates. The memory the\n"
    "decoder needs is estimated from the file's header before anything is allocated, and a\n"
    "file that would need more than --max-memory is refused with the numbers. IN - reads\n"
    "the .sirz from stdin.\n"
    "\n"
    "options:\n"
    "  --half-width W  a .vdb output is a standard level set of half width W voxels, rebuilt\n"
    "               from the decoded band with OpenVDB's tools (default 3, what OpenVDB's\n"
    "               filters and Houdini expect; 0: the decoded band as it is)\n"
    "  --grid-name NAME  the .vdb grid's name (default surface; Blender's Volume to Mesh\n"
    "               modifier looks for density)\n"
    "  --quiet      print nothing but errors\n"
    "  --max-memory SIZE  most memory the decoder may use (K, M, G suffixes; default: half\n"
    "               of this machine's memory)\n"
    "  --frame I, --frames A-B  of a .sirs sequence, only frame I or the frames numbered A to\n"
    "               B, read and decoded without the others (default: every frame). Each\n"
    "               frame is written to OUT-PATTERN with its number (out.%04d.vdb,\n"
    "               out.####.ply); a plain OUT takes one frame\n";

void codec_model_note(const char *name)
{
    if (sv_model_is_placeholder(name))
        fprintf(stderr, "note: no trained default model is compiled in; using the untrained placeholder %s:\n"
               "      every stage runs, but the decoded surface is not meaningful\n",
               SV_MODEL_PLACEHOLDER);
}

int codec_common_option(const char *cmd, int argc, char **argv, int *i, const char **model,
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

/* Refinement's percentage on stderr, at most twice a second. */
typedef struct refine_progress {
    double next;
} refine_progress;

static void show_refine(void *user, double fraction)
{
    refine_progress *p = user;
    double now = sv_now();
    if (now < p->next && fraction < 1.0) return;
    fprintf(stderr, "\r  refining the latents: %3.0f%%%s", 100.0 * fraction, fraction >= 1.0 ? "\n" : "");
    p->next = now + 0.5;
}

int codec_rate_check(const char *cmd, const sv_snc_model *m, double rate)
{
    if (rate <= (m->nrates > 0 ? m->nrates - 1 : 0)) return 0;
    if (m->nrates < 1) return cli_usage_error(cmd, "--rate %g: this model has one rate (0)", rate);
    return cli_usage_error(cmd, "--rate %g: this model's rates are 0 to %d", rate, m->nrates - 1);
}

/* What effort's count search chose, from the file's header: the counts the decoder keeps
 * and its flags; with st, the search's time too (info NULL: nothing). */
static void print_search(FILE *info, int effort, const sv_sir *sir, const uint8_t *buf, size_t n, const sv_codec_stats *st)
{
    sv_sirz h;
    if (!info || sv_sirz_parse(buf, n, "compress", &h)) return;
    fprintf(info, "  effort %d: ", effort);
    if (st) fprintf(info, "the count search (%.2f s): ", st->search_s);
    fprintf(info, "the decoder keeps");
    for (int s = h.stages - 1; s >= 0; s--) fprintf(info, "%s %llu at stride %d", s == h.stages - 1 ? "" : ",",
                                                    (unsigned long long)h.counts[s], 1 << s);
    if (h.tile_shift) fprintf(info, " (the largest tile's)");
    else fprintf(info, " (the band: %zu)", sir->n);
    fprintf(info, "; decoder flags:%s%s%s%s\n", h.flags & SV_SIRZ_CLOSE ? " closing" : "",
            h.flags & SV_SIRZ_FACE_RULE ? ", face rule" : "", h.flags & SV_SIRZ_SIX ? ", 6-corner completion" : "",
            h.flags & SV_SIRZ_ISLANDS ? ", island flip" : "");
}

/* The input's SIR at another resolution: the second point of priced refinement. */
static int sir_of_path(void *user, int res, sv_sir *out) { return input_sir(user, res, 0, out, NULL); }

int codec_encode_at_effort(const char *path, const sv_sir *sir, const sv_snc_model *m, sv_backend *b, double rate,
                           int lower_rate, int effort, size_t max_memory, size_t decode_memory, int progress, FILE *info,
                           uint8_t **buf, size_t *n, sv_codec_stats *st)
{
    if (effort <= SV_CODEC_MAX_EFFORT) {
        sv_codec_stats local;
        if (!st) st = &local;
        if (sv_codec_encode_with(sir, m, &b->be, rate, effort, max_memory, decode_memory, NULL, NULL, buf, n, st)) return -1;
        if (effort > 0) print_search(info, effort, sir, *buf, *n, st);
        return 0;
    }
    /* the tape of the whole band: said when over half the machine, refused beyond all of it */
    double need = sv_refine_memory(sir->n), half = (double)sv_codec_default_max_memory();
    if (need > 2.0 * half)
        return sv_fail("effort %d on %zu voxels needs about %.1f GiB, more than this machine's %.1f GiB: use a lower "
                       "--res, or --effort 0-2 (they need a fraction of that)",
                       effort, sir->n, need / 1073741824.0, 2.0 * half / 1073741824.0);
    if (need > half && info)
        fprintf(stderr, "  note: effort %d on %zu voxels needs about %.1f GiB of memory (of %.1f GiB)\n", effort, sir->n,
                need / 1073741824.0, 2.0 * half / 1073741824.0);
    if (sv_backend_add_backward(b)) return -1;
    refine_progress rp = {0};
    sv_refine_opts o = {.effort = effort, .lower_rate = lower_rate && m->nrates >= 2, .max_memory = max_memory, .decode_memory = decode_memory, .progress = progress ? show_refine : NULL, .user = &rp};
    sv_refine_stats rs;
    sv_codec_stats local;
    if (!st) st = &local;
    sv_refine_price ps;
    if (path) {
        sv_mesh surface = {0};
        int rc = sv_surface_read(path, &surface);
        if (!rc) rc = sv_refine_encode_priced(sir, sir_of_path, (void *)(uintptr_t)path, &surface, m, &b->be, rate, &o, buf,
                                              n, st, &rs, &ps);
        sv_mesh_free(&surface);
        if (rc) return -1;
        if (info && ps.bytes_lo)
            fprintf(info, "  effort %d: rate %.3f at K=%d %zu bytes at %.3g: %s\n", effort, ps.rate_lo, sir->res,
                    ps.bytes_lo, ps.err_lo, ps.rate < rate ? "below the curve along K, refined from there" : "above the curve along K");
        if (info)
            fprintf(info, "  effort %d priced by K (%.2f s): K=%d %zu bytes at %.3g, K=%d %zu bytes at %.3g (slope %.2f); "
                          "refined %zu bytes at %.3g (%.2f s to measure): %s\n",
                    effort, ps.price_s, sir->res, ps.bytes0, ps.err0, ps.res2, ps.bytes2, ps.err2, ps.slope, ps.bytes,
                    ps.err, ps.check_s, ps.kept ? "kept" : "above the curve, so");
        if (info && !ps.kept) fprintf(info, "  effort %d: effort %d's file instead\n", effort, SV_REFINE_FALLBACK_EFFORT);
    } else if (sv_refine_encode(sir, m, &b->be, rate, &o, buf, n, st, &rs)) {
        return -1;
    }
    if (info)
        fprintf(info, "  effort %d: %d refinement steps and the count search (%.2f s), loss %.5f -> %.5f (kept step %d), latent rate "
                      "%.0f -> %.0f bits\n",
                effort, rs.iters, st->search_s, rs.loss0, rs.loss, rs.best_iter, rs.bits0, rs.bits);
    print_search(info, effort, sir, *buf, *n, NULL);
    return 0;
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
    sv_backend *b;
    double rate;
    int refine_rate; /* --size: after the K search, the rate within [rate, rate + 1] (variable-rate models) */
    int start;       /* the first try's K (0: FIT_START) */
    int effort;
    size_t max_memory; /* a try whose decode would need more is out of reach */
    size_t decode_memory; /* the files' decoder budget (--decode-memory, 0: the default) */
    FILE *info; /* where the tries are listed (NULL: quiet) */
    sv_mesh ref;  /* the input's surface, for --error */
    int have_ref;
    sv_eval_ref *er;
} fit_ctx;

/* Encodes path at K and rate into *buf (from given, its SIR at K, when not NULL); with
 * err, also decodes it and measures the surface Chamfer-L1 against the input's surface. */
static int fit_try_at(fit_ctx *f, int K, double rate, uint8_t **buf, size_t *n, double *err, const sv_sir *given,
                      size_t *nverts)
{
    sv_sir own = {0};
    *buf = NULL, *n = 0;
    int rc = given ? 0 : input_sir(f->path, K, 0, &own, nverts);
    const sv_sir *sir = given ? given : &own;
    double enc_need = 0.0;
    if (!rc && sv_codec_encoder_tile(sir, f->m, f->max_memory, &enc_need) >= 0 && enc_need > (double)f->max_memory) {
        if (f->info) /* out of reach, as a file the decode would refuse */
            fprintf(f->info, "  rate control: K=%d: the encoder needs about %.0f MiB\n", K, enc_need / 1048576.0);
        sv_sir_free(&own);
        return 1;
    }
    sv_codec_stats st = {0};
    if (!rc) rc = codec_encode_at_effort(f->path, sir, f->m, f->b, rate, 0, f->effort, f->max_memory, f->decode_memory, 0, NULL,
                                         buf, n, &st);
    if (rc && st.dec_need > 0.0) { /* no decoder tile fits: out of reach */
        if (f->info) fprintf(f->info, "  rate control: K=%d: decoding it needs about %.0f MiB even in tiles\n", K,
                             st.dec_need / 1048576.0);
        sv_sir_free(&own);
        return 1;
    }
    sv_sirz h;
    if (!rc && !sv_sirz_parse(*buf, *n, f->path, &h) &&
        sv_codec_decode_memory(&h) > (double)f->max_memory) { /* a file the decode would refuse */
        if (f->info) fprintf(f->info, "  rate control: K=%d: %zu bytes, but decoding it needs about %.0f MiB\n", K, *n,
                             sv_codec_decode_memory(&h) / 1048576.0);
        sv_sir_free(&own);
        free(*buf), *buf = NULL;
        return 1;
    }
    if (!rc && err) rc = sv_codec_file_error(*buf, *n, f->path, f->m, &f->b->be, f->er, err);
    if (f->info && !rc) {
        fprintf(f->info, "  rate control: K=%d", K);
        if (f->m->nrates >= 2) fprintf(f->info, " rate %.3f", rate);
        fprintf(f->info, ": %zu bytes", *n);
        if (err) fprintf(f->info, ", surface Chamfer-L1 %.3g", *err);
        fprintf(f->info, "\n");
        fflush(f->info);
    }
    sv_sir_free(&own);
    if (rc) free(*buf), *buf = NULL;
    return rc;
}

static int fit_try(fit_ctx *f, int K, uint8_t **buf, size_t *n, double *err, size_t *nverts)
{
    return fit_try_at(f, K, f->rate, buf, n, err, NULL, nverts);
}

/* A variable-rate model's rate fills the budget the steps of K leave: from the fitting
 * file at K and f->rate in *buf, the largest rate in [f->rate, f->rate + 1] whose file
 * still fits replaces *buf, *n and *rate. One row up costs about 20% more bytes, more than
 * a step of 8 in K (6% at K = 256, 13% at 128), and rows 0 and 1 of the shipped model are
 * about equally efficient along K (models/TRAINING.md), so the rate stays near the best
 * curve. Bytes are taken as log-linear in the rate between the bracket's ends (regula
 * falsi), at most FIT_RATE_TRIES guesses, stopping within FIT_RATE_CLOSE of the budget.
 * Not for --error: there the gain was 1.6% of bytes on homer for 40% more time (each try
 * decodes), and the error is not smooth enough in the rate (1% noise) to aim at. */
#define FIT_RATE_TRIES 3
#define FIT_RATE_CLOSE 0.99
#define FIT_RATE_AIM 0.995
static int fit_rate(fit_ctx *f, int K, size_t size, uint8_t **buf, size_t *n, double *rate, size_t *nverts)
{
    double r0 = f->rate, r1 = fmin(f->rate + 1.0, (double)(f->m->nrates - 1)), v0 = log((double)*n), v1 = 0;
    double goal = log(FIT_RATE_AIM * (double)size), r = r1; /* aimed a little under: a miss costs a try */
    if (!(r1 > r0) || (double)*n >= FIT_RATE_CLOSE * (double)size) return 0;
    sv_sir sir = {0}; /* the SIR at K, made once for every rate tried */
    if (input_sir(f->path, K, 0, &sir, nverts)) return -1;
    for (int k = 0; r1 > r0 && k <= FIT_RATE_TRIES && (double)*n < FIT_RATE_CLOSE * (double)size; k++) {
        if (k > 0) { /* the guess on the line through the bracket's ends, strictly inside */
            double u = v1 - v0 > 1e-12 ? (goal - v0) / (v1 - v0) : 0.5;
            r = r0 + (r1 - r0) * fmin(0.98, fmax(0.02, u));
        }
        uint8_t *t;
        size_t tn;
        int tr = fit_try_at(f, K, r, &t, &tn, NULL, &sir, nverts);
        if (tr < 0) {
            sv_sir_free(&sir);
            return -1;
        }
        if (tr > 0) break; /* over the decode memory: a higher rate would be too */
        if (tn <= size) {
            free(*buf), *buf = t, *n = tn, *rate = r;
            if (k == 0) break; /* the whole row up fits */
            r0 = r, v0 = log((double)tn);
        } else {
            free(t);
            r1 = r, v1 = log((double)tn);
        }
    }
    sv_sir_free(&sir);
    return 0;
}

/* The largest K whose file fits size bytes (size > 0), or the smallest K whose error is at
 * most target; the chosen file in *buf. Returns 0 or -1 (with the reachable extreme).
 * Both measures are monotone in K, so the answer is the edge of a bracket [lo, hi] of
 * resolution indices (lo: under the budget / over the error target; hi: the other side).
 * Each try guesses the edge from the two nearest tries on a log-log line (bytes ~ K^2,
 * error ~ 1/K; one try and those slopes at first), strictly inside the bracket; after
 * FIT_GUESSES guesses, bisection. Typically 3-4 encodes, where bisection needs 7. */
#define FIT_GUESSES 4
#define FIT_JUMP 2.5
#define FIT_START 128 /* the first try's K */
static int fit(fit_ctx *f, size_t size, double target, uint8_t **buf, size_t *n, int *K_out, double *rate_out,
               size_t *nverts)
{
    int lo = -1, hi = FIT_N, tries = 0, cap = FIT_N, capped = 0; /* cap: the first K whose decode needs too much memory */
    uint8_t *blo = NULL, *bhi = NULL; /* the files at lo and hi */
    size_t nlo = 0, nhi = 0;
    double goal = log(size ? (double)size : target), slope = size ? 2.0 : -1.0;
    double lk[2] = {0}, lv[2] = {0}; /* the last two tries: log K, log of the measure */
    double extreme = size ? INFINITY : INFINITY; /* smallest file, or smallest error, seen */
    while (hi - lo > 1) {
        int i;
        if (tries == 0) {
            i = ((f->start ? f->start : FIT_START) - FIT_MIN) / FIT_STEP;
        } else if (tries <= FIT_GUESSES && !capped) {
            double b = slope;
            if (tries >= 2 && fabs(lk[1] - lk[0]) > 1e-9) b = (lv[1] - lv[0]) / (lk[1] - lk[0]);
            if (!(size ? b > 0.2 : b < -0.1)) b = slope; /* a flat or reversed pair: the model's slope */
            /* at most FIT_JUMP x the last K either way: a guess from the model's slope alone
             * can be far off (homer --error 0.0002 went from K = 128 straight to 1024) */
            double k = exp(lk[1] + fmax(-log(FIT_JUMP), fmin(log(FIT_JUMP), (goal - lv[1]) / b)));
            i = (int)floor((k - FIT_MIN) / FIT_STEP);
        } else {
            i = lo + (hi - lo) / 2;
        }
        if (i <= lo) i = lo + 1;
        if (i >= hi) i = hi - 1;
        uint8_t *t;
        size_t tn;
        double e = 0;
        int tr = fit_try(f, fit_res_at(i), &t, &tn, size ? NULL : &e, nverts);
        if (tr < 0) {
            free(blo), free(bhi);
            return -1;
        }
        if (tr > 0) { /* over the decode memory: so is every larger K; the bracket ends here */
            free(bhi), bhi = NULL, hi = cap = i;
            tries++, capped = 1; /* bisect from here: the line's guess would land at the cap again */
            continue;
        }
        double v = size ? (double)tn : e;
        if (v < extreme) extreme = v;
        lk[0] = lk[1], lv[0] = lv[1];
        lk[1] = log((double)fit_res_at(i)), lv[1] = log(v > 0 ? v : 1e-300);
        tries++;
        int below = size ? tn <= size : !(e <= target); /* the low-K side of the edge */
        if (below) free(blo), blo = t, nlo = tn, lo = i;
        else free(bhi), bhi = t, nhi = tn, hi = i;
    }
    int ok = size ? lo >= 0 : hi < cap;
    if (!ok && !size && cap < FIT_N) {
        free(blo), free(bhi);
        return sv_fail("%s: no setting whose decode fits --max-memory (default: half the machine) reaches surface "
                       "Chamfer-L1 %g: the best reached is %.3g, and K=%d or more would need more", f->path, target,
                       extreme, fit_res_at(cap));
    }
    if (!ok) {
        free(blo), free(bhi);
        return size ? sv_fail("%s: no setting fits %zu bytes: the smallest file this model makes of it is %.0f bytes "
                              "(K=%d)", f->path, size, extreme, fit_res_at(0))
                    : sv_fail("%s: no setting reaches surface Chamfer-L1 %g: the best is %.3g (up to K=%d)", f->path,
                              target, extreme, fit_res_at(FIT_N - 1));
    }
    *rate_out = f->rate;
    if (size) {
        free(bhi), *buf = blo, *n = nlo, *K_out = fit_res_at(lo);
        return f->refine_rate ? fit_rate(f, *K_out, size, buf, n, rate_out, nverts) : 0;
    }
    free(blo), *buf = bhi, *n = nhi, *K_out = fit_res_at(hi);
    return 0;
}

/* Rate control at a variable-rate model's default rate searches the row below too, from
 * the K found (*K, *buf at *rate): a larger K at coarser latents is the better file on many
 * low-poly meshes (models/validation.md, 2026-12-24). --error: the smaller file that meets
 * the target wins; --size: the one whose decode is closer to the input (both decoded and
 * measured, f->er). A row that cannot meet the budget or the target leaves the first file.
 * Returns 0 or -1. */
static int fit_row_below(fit_ctx *f, size_t size, double target, uint8_t **buf, size_t *n, int *K, double *rate,
                         size_t *nverts)
{
    if (size && *K == fit_res_at(FIT_N - 1)) return 0; /* the top of the search: the row below only fits more room */
    fit_ctx g = *f;
    g.rate = sv_snc_rate_below(f->rate), g.start = *K; /* --size fills the budget as the first search did */
    uint8_t *b2 = NULL;
    size_t n2 = 0;
    int K2 = 0;
    double r2 = g.rate;
    if (fit(&g, size, target, &b2, &n2, &K2, &r2, nverts)) return 0; /* out of that row's reach */
    int better = target > 0 && n2 < *n;
    if (size) {
        double e1 = 0, e2 = 0;
        if (sv_codec_file_error(*buf, *n, f->path, f->m, &f->b->be, f->er, &e1) ||
            sv_codec_file_error(b2, n2, f->path, f->m, &f->b->be, f->er, &e2)) {
            free(b2);
            return -1;
        }
        better = e2 < e1;
        if (f->info)
            fprintf(f->info, "  rate control: K=%d rate %.3f (%zu bytes) decodes to surface Chamfer-L1 %.3g, K=%d rate %.3f "
                             "(%zu bytes) to %.3g\n", *K, *rate, *n, e1, K2, r2, n2, e2);
    }
    if (better) free(*buf), *buf = b2, *n = n2, *K = K2, *rate = r2;
    else free(b2);
    return 0;
}

/* Removes what spool_stdin made: the file and its folder. */
static void drop_spooled(char *path)
{
    remove(path);
    char *slash = strrchr(path, '/');
    if (slash) *slash = 0, rmdir(path);
}

#define MAX_STDIN_MESH ((size_t)2 << 30) /* what `compress -` reads from stdin at most */

/* `compress -`: the input from stdin, written to a temporary file whose extension the
 * content names (the mesh readers and OpenVDB take paths): PLY, OFF, OpenVDB and STL by
 * their first bytes, OBJ otherwise. path (size cap) gets its name; the caller removes it. */
static int spool_stdin(char *path, size_t cap)
{
    unsigned char *b;
    size_t n;
    if (isatty(STDIN_FILENO)) return sv_fail("-: stdin is a terminal; pipe a mesh or a .vdb into it");
    if (sv_read_stream(stdin, "stdin", MAX_STDIN_MESH, "a mesh", &b, &n)) return -1;
    static const unsigned char vdb_magic[8] = {0x20, 0x42, 0x44, 0x56, 0, 0, 0, 0};
    const char *ext = ".obj";
    if (n >= 3 && !memcmp(b, "ply", 3)) ext = ".ply";
    else if (n >= 3 && !memcmp(b, "OFF", 3)) ext = ".off";
    else if (n >= 8 && !memcmp(b, vdb_magic, 8)) ext = ".vdb";
    else if (n >= 5 && !memcmp(b, "solid", 5)) ext = ".stl";
    else if (n >= 84 && 84 + 50 * (uint64_t)(b[80] | b[81] << 8 | b[82] << 16 | (uint32_t)b[83] << 24) == n) ext = ".stl";
    /* a private folder (mkdtemp), and in it a file named by the format */
    const char *tmpdir = getenv("TMPDIR") && *getenv("TMPDIR") ? getenv("TMPDIR") : "/tmp";
    char dir[4000];
    if (snprintf(dir, sizeof dir, "%s/sirvdb-stdin-XXXXXX", tmpdir) >= (int)sizeof dir || !mkdtemp(dir)) {
        free(b);
        return sv_fail("%s: cannot create a temporary folder for stdin: %s", tmpdir, strerror(errno));
    }
    snprintf(path, cap, "%s/stdin%s", dir, ext);
    int fd = open(path, O_WRONLY | O_CREAT | O_EXCL, 0600);
    if (fd < 0) {
        free(b);
        rmdir(dir);
        return sv_fail("%s: cannot create: %s", path, strerror(errno));
    }
    size_t off = 0;
    while (off < n) {
        ssize_t w = write(fd, b + off, n - off);
        if (w <= 0) break;
        off += (size_t)w;
    }
    free(b);
    if (close(fd) != 0 || off != n) {
        drop_spooled(path);
        return sv_fail("%s: cannot write the temporary copy of stdin (disk full?)", path);
    }
    return 0;
}

static int compress_run(const char *cmd, const char *const *pos, const char *const *names, const char *model,
                        const char *device, int res, double rate, int quiet, int progress, int effort, size_t size,
                        double target, size_t max_memory, size_t decode_memory);

int cmd_compress(int argc, char **argv)
{
    const char *cmd = "compress";
    const char *pos[2] = {NULL, NULL}, *model = NULL, *device = NULL;
    int npos = 0;
    long res = 0;
    double rate = -1.0, target = 0.0;
    int quiet = 0, progress = -1;
    long effort = 0;
    size_t size = 0, max_memory = 0, decode_memory = 0;
    seq_range frames = {0};
    int fit_decoder = 0;
    long fit_steps = 0, key_interval = SEQ_KEY_INTERVAL;
    int key_given = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        int c;
        if (cli_is_help(a)) {
            fputs(compress_help, stdout);
            codec_common_help();
            return 0;
        } else if ((c = codec_common_option(cmd, argc, argv, &i, &model, &device)) != 0) {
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
            if (cli_int(cmd, a, i + 1 < argc ? argv[++i] : NULL, 0, SV_REFINE_MAX_EFFORT, &effort)) return 2;
        } else if (!strcmp(a, "--size")) {
            long v;
            if (cli_int(cmd, a, i + 1 < argc ? argv[++i] : NULL, 64, 1L << 40, &v)) return 2;
            size = (size_t)v;
        } else if (!strcmp(a, "--error")) {
            if (cli_double(cmd, a, i + 1 < argc ? argv[++i] : NULL, 1e-7, 1.0, &target)) return 2;
        } else if (!strcmp(a, "--max-memory")) {
            if (cli_size(cmd, a, i + 1 < argc ? argv[++i] : NULL, &max_memory)) return 2;
        } else if (!strcmp(a, "--decode-memory")) {
            if (cli_size(cmd, a, i + 1 < argc ? argv[++i] : NULL, &decode_memory)) return 2;
        } else if (!strcmp(a, "--frames")) {
            if (seq_range_parse(cmd, a, i + 1 < argc ? argv[++i] : NULL, &frames)) return 2;
        } else if (!strcmp(a, "--key-interval")) {
            if (cli_int(cmd, a, i + 1 < argc ? argv[++i] : NULL, 1, SV_SIRS_MAX_FRAMES, &key_interval)) return 2;
            key_given = 1;
        } else if (!strcmp(a, "--fit-decoder")) {
            fit_decoder = 1;
        } else if (!strcmp(a, "--fit-steps")) {
            if (cli_int(cmd, a, i + 1 < argc ? argv[++i] : NULL, 1, 100000, &fit_steps)) return 2;
            fit_decoder = 1;
        } else if (cli_positional(cmd, a, pos, &npos, 2)) {
            return 2;
        }
    }
    if (npos < 2) return cli_usage_error(cmd, "needs IN and OUT.sirz");
    if (sv_path_has_ext(pos[1], ".sirs") || frames.given || seq_is_sequence_input(pos[0])) {
        if (!sv_path_has_ext(pos[1], ".sirs"))
            return cli_usage_error(cmd, "a sequence of frames goes into a .sirs file, got '%s'", pos[1]);
        if (size || target > 0)
            return cli_usage_error(cmd, "--size and --error fit one surface, not a sequence: use --res and --rate");
        if (!strcmp(pos[0], "-")) return cli_usage_error(cmd, "a sequence is read from a pattern or a folder, not stdin");
        seq_compress_opts so = {model, device, (int)res, (int)effort, quiet, quiet ? 0 : progress < 0 ? isatty(2) : progress,
                                rate, frames, fit_decoder, (int)fit_steps, (uint32_t)key_interval};
        return seq_compress(pos[0], pos[1], &so);
    }
    if (fit_decoder) return cli_usage_error(cmd, "--fit-decoder fits a sequence's frames: give a pattern or a folder and OUT.sirs");
    if (key_given) return cli_usage_error(cmd, "--key-interval is of a sequence: give a pattern or a folder and OUT.sirs");
    if ((size || target > 0) && res) return cli_usage_error(cmd, "--size and --error choose K themselves: drop --res");
    if (size && target > 0) return cli_usage_error(cmd, "give --size or --error, not both");
    const int to_stdout = !strcmp(pos[1], "-");
    if (!to_stdout && !sv_path_has_ext(pos[1], ".sirz"))
        return cli_usage_error(cmd, "the output must be a .sirz file or - (stdout), got '%s'", pos[1]);
    if (to_stdout && isatty(STDOUT_FILENO))
        return cli_usage_error(cmd, "refusing to write a .sirz to a terminal: redirect stdout or name a file");
    if (!to_stdout && sv_output_ok(pos[1])) return cli_report(cmd);
    char spooled[4096] = "";
    if (!strcmp(pos[0], "-")) {
        if (spool_stdin(spooled, sizeof spooled)) return cli_report(cmd);
        pos[0] = spooled;
    }
    const char *names[2] = {*spooled ? "stdin" : pos[0], to_stdout ? "stdout" : pos[1]};
    int rc = compress_run(cmd, pos, names, model, device, (int)res, rate, quiet, progress, (int)effort, size, target,
                          max_memory, decode_memory);
    if (*spooled) drop_spooled(spooled);
    return rc;
}

/* The work of cmd_compress once its arguments are checked: pos the paths (pos[1] "-":
 * to stdout, the summary to stderr), names them as the summary shows them. */
static int compress_run(const char *cmd, const char *const *pos, const char *const *names, const char *model,
                        const char *device, int res, double rate, int quiet, int progress, int effort, size_t size,
                        double target, size_t max_memory, size_t decode_memory)
{
    FILE *info = strcmp(pos[1], "-") ? stdout : stderr;
    double t0 = sv_now();
    sv_snc_model m;
    if (sv_model_open(model, &m)) return cli_report(cmd);
    const int rate_given = rate >= 0.0;
    if (rate < 0.0) rate = sv_snc_default_rate(&m);
    if (progress < 0) progress = !quiet && isatty(2); /* percentages for long stages, on stderr */
    if (quiet) progress = 0;
    if (codec_rate_check(cmd, &m, rate)) {
        sv_snc_model_free(&m);
        return 2;
    }
    sv_backend b;
    if (sv_backend_open(device, &b)) {
        sv_snc_model_free(&m);
        return cli_report(cmd);
    }
    codec_model_note(model);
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
        fit_ctx f = {pos[0], &m, &b, rate, size && !rate_given && m.nrates >= 2, 0, effort,
                     max_memory ? max_memory : sv_codec_default_max_memory(), decode_memory, quiet ? NULL : info, {0}, 0,
                     NULL};
        const int row_below = !rate_given && m.nrates >= 2 && rate > 0.0;
        if (target > 0 || row_below) { /* the input's own surface as the reference */
            sv_eval_opts eo = sv_eval_defaults();
            rc = sv_surface_read(pos[0], &f.ref);
            if (!rc && !(f.er = sv_eval_ref_new(&f.ref, &eo))) rc = -1;
        }
        int K = 0;
        if (!rc) rc = fit(&f, size, target, &buf, &n, &K, &rate, &nverts);
        if (!rc && row_below) rc = fit_row_below(&f, size, target, &buf, &n, &K, &rate, &nverts);
        sv_eval_ref_free(f.er);
        sv_mesh_free(&f.ref);
        if (!rc) {
            sv_sirz h;
            rc = sv_sirz_parse(buf, n, pos[1], &h);
            st.file_bytes = n, st.latents = h.nlatent, st.coords_bytes = h.coords_len, st.feats_bytes = h.feats_len;
            if (!quiet) {
                fprintf(info, "rate control: K=%d", K);
                if (m.nrates >= 2) fprintf(info, ", rate %.3f", rate);
                if (size && K == fit_res_at(FIT_N - 1)) /* a small mesh: the top of the search fits with room */
                    fprintf(info, ", %zu bytes (the top of the search, K=%d: %.0f%% under the budget)\n", n, K,
                            100.0 * (1.0 - (double)n / (double)size));
                else
                    fprintf(info, ", %zu bytes%s\n", n, size ? " (the best setting that fits)" : " (the smallest file that meets the error)");
            }
        }
        t2 = sv_now();
    } else {
        rc = input_sir(pos[0], (int)res, progress, &sir, &nverts);
        t2 = sv_now();
        if (!rc) {
            if (!quiet) fprintf(info, "%s: K=%d, %zu voxels in the band (%.2f s)\n", names[0], sir.res, sir.n, t2 - t1);
            fflush(info);
            rc = codec_encode_at_effort(pos[0], &sir, &m, &b, rate, !rate_given, effort, max_memory, decode_memory, progress, quiet ? NULL : info, &buf,
                                        &n, &st);
        }
    }
    if (!rc) rc = info == stdout ? sv_write_file(pos[1], buf, n) : sv_write_stdout(buf, n, "a .sirz");
    if (!rc && !quiet) {
        long long in_bytes = sv_file_size(pos[0]);
        double ratio = (double)in_bytes / (double)n;
        fprintf(info, "%s -> %s: %zu bytes (input %lld bytes, %.1fx %s)", names[0], names[1], n, in_bytes,
               ratio >= 1.0 ? ratio : 1.0 / ratio, ratio >= 1.0 ? "smaller" : "larger");
        if (nverts) fprintf(info, ", %.2f bits per input vertex", 8.0 * (double)n / (double)nverts);
        fprintf(info, "\n  %zu latents: coordinates %zu bytes (%.2f bits each), features %zu bytes (%.2f bits each)\n",
               st.latents, st.coords_bytes, 8.0 * (double)st.coords_bytes / (double)st.latents, st.feats_bytes,
               8.0 * (double)st.feats_bytes / (double)st.latents);
        if (st.dec_tiles)
            fprintf(info, "  decoder in %zu tiles of %ld voxels a side (a one-pass decode would need more than %s)\n",
                    st.dec_tiles, st.dec_tile,
                    decode_memory ? "--decode-memory"
                    : max_memory && max_memory < SV_CODEC_FILE_DECODE_MEMORY ? "--max-memory" : "2 GiB");
        if (size || target > 0)
            fprintf(info, "  time: model and device %.2f s, rate control %.2f s (%s), total %.2f s\n", t1 - t0, t2 - t1, b.name,
                   sv_now() - t0);
        else
        {
            if (st.enc_tiles > 1)
                fprintf(info, "  encoder in %d tiles of %ld voxels a side (the band's network would not fit --max-memory)\n",
                        st.enc_tiles, st.enc_tile);
            sv_sirz h; /* a file this machine's decoder would refuse by default is worth a word */
            if (!sv_sirz_parse(buf, n, names[1], &h) &&
                sv_codec_decode_memory(&h) > (double)sv_codec_default_max_memory())
                fprintf(stderr, "  note: decoding this file needs about %.1f GiB, more than decompress allows by default "
                                "(half of this machine's memory): decompress --max-memory, or a lower --res\n",
                        sv_codec_decode_memory(&h) / 1073741824.0);
            fprintf(info, "  time: model and device %.2f s, SDF %.2f s, encoder %.2f s (%s), entropy coding %.3f s, total %.2f s\n",
                   t1 - t0, t2 - t1, st.net_s, b.name, st.coding_s, sv_now() - t0);
        }
    }
    free(buf);
    sv_sir_free(&sir);
    sv_backend_close(&b);
    sv_snc_model_free(&m);
    return rc ? cli_report(cmd) : 0;
}

/* 1 if the file at path starts as a .sirs sequence does (whatever its name). */
static int file_is_sirs(const char *path)
{
    uint8_t head[4];
    FILE *f = fopen(path, "rb");
    size_t n = f ? fread(head, 1, sizeof head, f) : 0;
    if (f) fclose(f);
    return sv_sirs_sniff(head, n);
}

int cmd_decompress(int argc, char **argv)
{
    const char *cmd = "decompress";
    const char *pos[2] = {NULL, NULL}, *model = NULL, *device = NULL;
    int npos = 0;
    size_t max_memory = 0;
    sv_vdb_out vo = {3.0, NULL};
    int quiet = 0;
    seq_range frames = {0};
    cli_reuse_freed_memory();
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        int c;
        if (cli_is_help(a)) {
            fputs(decompress_help, stdout);
            codec_common_help();
            return 0;
        } else if ((c = codec_common_option(cmd, argc, argv, &i, &model, &device)) != 0) {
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
        } else if (!strcmp(a, "--frame") || !strcmp(a, "--frames")) {
            if (seq_range_parse(cmd, a, i + 1 < argc ? argv[++i] : NULL, &frames)) return 2;
            if (!strcmp(a, "--frame") && frames.lo != frames.hi)
                return cli_usage_error(cmd, "--frame takes one frame number (--frames A-B for a range)");
        } else if (cli_positional(cmd, a, pos, &npos, 2)) {
            return 2;
        }
    }
    if (npos < 2) return cli_usage_error(cmd, "needs IN.sirz and OUT.(vdb|obj|ply|stl)");
    if (strcmp(pos[0], "-") && (sv_path_has_ext(pos[0], ".sirs") || file_is_sirs(pos[0]))) {
        seq_decompress_opts so = {model, device, quiet, max_memory, vo, frames};
        return seq_decompress(pos[0], pos[1], &so);
    }
    if (frames.given) return cli_usage_error(cmd, "--frame and --frames pick frames of a .sirs sequence");
    int to_vdb = sv_path_has_ext(pos[1], ".vdb");
    if (!to_vdb && !sv_mesh_writable_ext(pos[1]))
        return cli_usage_error(cmd, "the output must be a .vdb, .obj, .ply or .stl file, got '%s'", pos[1]);
    if (sv_output_ok(pos[1])) return cli_report(cmd);
    double t0 = sv_now();
    uint8_t *buf;
    size_t n;
    const int from_stdin = !strcmp(pos[0], "-");
    if (from_stdin && isatty(STDIN_FILENO))
        return cli_usage_error(cmd, "-: stdin is a terminal; pipe a .sirz file into it");
    if (from_stdin) pos[0] = "stdin";
    if (from_stdin ? sv_read_stream(stdin, "stdin", MAX_SIRZ, "a .sirz file", &buf, &n)
                   : sv_read_file(pos[0], MAX_SIRZ, "a .sirz file", &buf, &n))
        return cli_report(cmd);
    sv_sirz hdr;
    sv_snc_model m;
    /* without --model, the shipped model the file names */
    if (sv_sirz_parse(buf, n, pos[0], &hdr) || sv_model_open_for(model, hdr.model_id, (size_t)hdr.id_len, &m)) {
        free(buf);
        return cli_report(cmd);
    }
    sv_backend b;
    if (sv_backend_open(device, &b)) {
        free(buf);
        sv_snc_model_free(&m);
        return cli_report(cmd);
    }
    codec_model_note(model);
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
        if (st.dec_tiles) printf(" (decoded in %zu tiles of %ld)", st.dec_tiles, st.dec_tile);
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
