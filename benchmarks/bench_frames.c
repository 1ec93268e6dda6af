/* bench_frames: what consecutive frames of a sequence share, for an inter-frame coding
 * (issue "Sequences"). For each frame after the first of each .sirs file, against the frame
 * before it on the same grid: the share of its latents at a position the previous frame
 * has, of those equal in every channel and of the channels equal; and the context coder's
 * cost of its features alone (as the file codes them) against the same coder with its
 * models first adapted to the previous frame's latents (sv_latent_costs over both, less
 * the previous frame's own cost): what priming the coder with the frame before would save.
 *   bench_frames [--model M] SEQ.sirs... */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "codec.h"
#include "error.h"
#include "frame_symbols.h"
#include "latent_coder.h"
#include "models.h"
#include "sirs.h"
#include "sparse.h"

typedef struct frame {
    int32_t *coords, *sym; /* canonical order, [n][3] and [n][width] */
    size_t n;
    size_t feat_bytes;
} frame;

static void frame_free(frame *f) { free(f->coords), free(f->sym), memset(f, 0, sizeof *f); }

/* Frame i of an open sequence, read in order (ref: the frame before's latents). */
static int frame_read(FILE *fp, const sv_sirs *h, uint32_t i, const char *path, const sv_snc_model *m,
                      sv_latent_frame *ref, frame *out)
{
    return frame_symbols(fp, h, i, path, m, ref, &out->coords, &out->sym, &out->n, &out->feat_bytes);
}

/* The coder's bits for b after a (b's coordinates moved past a's on x, so that no voxel of
 * b sees one of a as a neighbour and the order stays canonical), less a's own bits. */
static int primed_bits(const sv_snc_model *m, const frame *a, const frame *b, double *bits)
{
    const int W = m->arch.width;
    size_t n = a->n + b->n;
    int32_t *c = malloc(n * 3 * sizeof *c), *s = malloc(n * (size_t)W * sizeof *s), shift = 0;
    if (!c || !s) return free(c), free(s), sv_fail("out of memory");
    for (size_t i = 0; i < a->n; i++) shift = a->coords[3 * i] + 2 > shift ? a->coords[3 * i] + 2 : shift;
    memcpy(c, a->coords, a->n * 3 * sizeof *c);
    for (size_t i = 0; i < b->n; i++) {
        c[3 * (a->n + i)] = b->coords[3 * i] + shift; /* latent coordinates are >= 0 */
        c[3 * (a->n + i) + 1] = b->coords[3 * i + 1], c[3 * (a->n + i) + 2] = b->coords[3 * i + 2];
    }
    memcpy(s, a->sym, a->n * (size_t)W * sizeof *s);
    memcpy(s + a->n * (size_t)W, b->sym, b->n * (size_t)W * sizeof *s);
    double both = 0, own = 0;
    int rc = sv_latent_costs(m, c, s, n, &both, NULL, NULL) || sv_latent_costs(m, a->coords, a->sym, a->n, &own, NULL, NULL);
    free(c), free(s);
    *bits = both - own;
    return rc ? -1 : 0;
}

int main(int argc, char **argv)
{
    const char *model = NULL;
    int first = 1;
    if (argc > 2 && !strcmp(argv[1], "--model")) model = argv[2], first = 3;
    if (argc <= first) return fprintf(stderr, "usage: bench_frames [--model M] SEQ.sirs...\n"), 2;
    double tot_cold = 0, tot_primed = 0, tot_pos = 0, tot_eq = 0, tot_ch = 0, tot_n = 0, tot_shared = 0, tot_inter = 0;
    for (int a = first; a < argc; a++) {
        sv_sirs h;
        FILE *fp;
        sv_snc_model m;
        if (sv_sirs_open(argv[a], &h, &fp) || sv_model_open_for(model, h.model_id, 32, &m))
            return fprintf(stderr, "bench_frames: %s\n", sv_last_error()), 1;
        const int W = m.arch.width;
        frame prev = {0}, cur = {0};
        sv_latent_frame coded = {0}; /* the frame before as the file's decoder holds it */
        double cold = 0, primed = 0, inter = 0;
        for (uint32_t i = 0; i < h.nframes; i++) {
            if (frame_read(fp, &h, i, argv[a], &m, &coded, &cur)) return fprintf(stderr, "bench_frames: %s\n", sv_last_error()), 1;
            if (i > 0) {
                size_t pos = 0, eq = 0, ch = 0;
                for (size_t k = 0, j = 0; k < cur.n; k++) {
                    while (j < prev.n && sv_coord_cmp(prev.coords + 3 * j, cur.coords + 3 * k) < 0) j++;
                    if (j == prev.n || sv_coord_cmp(prev.coords + 3 * j, cur.coords + 3 * k)) continue;
                    pos++;
                    size_t same = 0;
                    for (int c = 0; c < W; c++) same += cur.sym[k * (size_t)W + c] == prev.sym[j * (size_t)W + c];
                    ch += same, eq += same == (size_t)W;
                }
                double c0 = 0, c1 = 0, c2 = 0;
                sv_latent_frame ref = {prev.coords, prev.sym, prev.n, 0}; /* version3 = 0: priced as sirvdb codes now */
                if (sv_latent_costs(&m, cur.coords, cur.sym, cur.n, &c0, NULL, NULL) || primed_bits(&m, &prev, &cur, &c1) ||
                    sv_latent_bits_ref(&m, &ref, cur.coords, cur.sym, cur.n, &c2))
                    return fprintf(stderr, "bench_frames: %s\n", sv_last_error()), 1;
                cold += c0, primed += c1, inter += c2;
                tot_pos += (double)pos, tot_eq += (double)eq, tot_ch += (double)ch, tot_n += (double)cur.n;
                tot_shared += (double)pos * W;
                printf("%s frame %u: %zu latents, %.1f%% at a position of frame %u, %.1f%% equal in every channel, "
                       "%.1f%% of their channels equal; features %.0f bytes, primed by frame %u %.0f (%+.1f%%), "
                       "predicted from it %.0f (%+.1f%%)\n",
                       argv[a], h.frames[i].number, cur.n, 100.0 * (double)pos / (double)cur.n, h.frames[i - 1].number,
                       100.0 * (double)eq / (double)cur.n, pos ? 100.0 * (double)ch / (double)(pos * (size_t)W) : 0.0,
                       c0 / 8, h.frames[i - 1].number, c1 / 8, 100.0 * (c1 / c0 - 1), c2 / 8, 100.0 * (c2 / c0 - 1));
            }
            frame_free(&prev);
            prev = cur, memset(&cur, 0, sizeof cur);
        }
        frame_free(&prev), sv_latent_frame_free(&coded);
        printf("%s: %u frames; features after the first %.0f bytes, primed by the frame before %.0f (%+.1f%%), "
               "predicted from it %.0f (%+.1f%%)\n",
               argv[a], h.nframes, cold / 8, primed / 8, 100.0 * (primed / cold - 1), inter / 8, 100.0 * (inter / cold - 1));
        tot_cold += cold, tot_primed += primed, tot_inter += inter;
        fclose(fp);
        sv_sirs_free(&h);
        sv_snc_model_free(&m);
    }
    if (tot_n > 0)
        printf("all: %.1f%% of the latents at a position of the frame before, %.1f%% equal in every channel, %.1f%% of "
               "their channels equal; priming the coder %+.1f%% of the feature bytes, predicting from the frame before %+.1f%%\n",
               100.0 * tot_pos / tot_n, 100.0 * tot_eq / tot_n, tot_shared > 0 ? 100.0 * tot_ch / tot_shared : 0.0,
               100.0 * (tot_primed / tot_cold - 1), 100.0 * (tot_inter / tot_cold - 1));
    return 0;
}
