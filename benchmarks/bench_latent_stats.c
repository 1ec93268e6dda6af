/* bench_latent_stats: would a sequence pay for its own entropy model? For each .sirs file,
 * the feature stream's actual bits (its frames' coding: the static tables in .sirz version
 * 2, the context-adaptive coder from version 3) against the ideal code
 * length of the file's own per-channel symbol histogram (-sum n log2 n/N, the best any
 * static per-channel table fitted to these frames could do, before the cost of sending
 * it) and, with several files, the code length under the pooled histogram of all the
 * others (leave one out, +1 smoothing: what re-exporting the model's tables from coded
 * latents would give, with no format change); with --pool N, the first N files are the
 * pool (say the training split) and only the others are measured, against it.
 *   bench_latent_stats [--model M] [--pool N] SEQ.sirs... */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "codec.h"
#include "error.h"
#include "frame_symbols.h"
#include "models.h"
#include "sirs.h"

#define RANGE 512 /* symbols -256..255 counted; others go to the edge bins */

typedef struct file_stats {
    double *hist; /* [width][RANGE] */
    double feat_bits, nsym;
} file_stats;

/* The histogram of a .sirs file's symbols, and its feature stream's bits. */
static int file_hist(const char *path, const char *model, sv_snc_model *m, int *have_m, file_stats *fs)
{
    sv_sirs h;
    FILE *f;
    if (sv_sirs_open(path, &h, &f)) return -1;
    if (!*have_m) {
        if (sv_model_open_for(model, h.model_id, 32, m)) return -1;
        *have_m = 1;
    }
    int W = m->arch.width;
    fs->hist = calloc((size_t)W * RANGE, sizeof *fs->hist);
    fs->feat_bits = fs->nsym = 0;
    sv_latent_frame prev = {0}; /* the frame before's latents, for a predicted frame */
    for (uint32_t i = 0; i < h.nframes; i++) {
        int32_t *coords, *sym;
        size_t n, feat_bytes = 0;
        if (frame_symbols(f, &h, i, path, m, &prev, &coords, &sym, &n, &feat_bytes)) return sv_latent_frame_free(&prev), -1;
        fs->feat_bits += 8.0 * (double)feat_bytes;
        for (size_t v = 0; v < n; v++)
            for (int c = 0; c < W; c++) {
                long s = (long)sym[v * (size_t)W + c] + RANGE / 2;
                s = s < 0 ? 0 : s >= RANGE ? RANGE - 1 : s;
                fs->hist[(size_t)c * RANGE + (size_t)s] += 1, fs->nsym += 1;
            }
        free(coords), free(sym);
    }
    sv_latent_frame_free(&prev);
    fclose(f);
    sv_sirs_free(&h);
    return 0;
}

/* Bits of the symbols of hist under the per-channel distribution q (counts; +1 smoothing). */
static double code_bits(const double *hist, const double *q, int W)
{
    double bits = 0;
    for (int c = 0; c < W; c++) {
        double tot = 0;
        for (int s = 0; s < RANGE; s++) tot += q[(size_t)c * RANGE + s] + 1;
        for (int s = 0; s < RANGE; s++) {
            double k = hist[(size_t)c * RANGE + s];
            if (k > 0) bits -= k * log2((q[(size_t)c * RANGE + s] + 1) / tot);
        }
    }
    return bits;
}

int main(int argc, char **argv)
{
    const char *model = NULL;
    int first = 1, npool = 0;
    for (;;) {
        if (argc > first + 1 && !strcmp(argv[first], "--model")) model = argv[first + 1], first += 2;
        else if (argc > first + 1 && !strcmp(argv[first], "--pool")) npool = atoi(argv[first + 1]), first += 2;
        else break;
    }
    if (argc <= first) return fprintf(stderr, "usage: bench_latent_stats [--model M] SEQ.sirs...\n"), 2;
    int nf = argc - first, have_m = 0;
    sv_snc_model m;
    file_stats *fs = calloc((size_t)nf, sizeof *fs);
    for (int i = 0; i < nf; i++)
        if (file_hist(argv[first + i], model, &m, &have_m, &fs[i]))
            return fprintf(stderr, "bench_latent_stats: %s\n", sv_last_error()), 1;
    int W = m.arch.width;
    size_t hn = (size_t)W * RANGE;
    double *pool = calloc(hn, sizeof *pool), *others = malloc(hn * sizeof *others);
    if (npool < 0 || npool >= nf) npool = 0;
    for (int i = 0; i < (npool ? npool : nf); i++)
        for (size_t k = 0; k < hn; k++) pool[k] += fs[i].hist[k];
    double sum_ship = 0, sum_own = 0, sum_pool = 0;
    for (int i = npool; i < nf; i++) {
        double own = 0;
        for (int c = 0; c < W; c++) {
            double tot = 0;
            for (int s = 0; s < RANGE; s++) tot += fs[i].hist[(size_t)c * RANGE + s];
            for (int s = 0; s < RANGE; s++) {
                double k = fs[i].hist[(size_t)c * RANGE + s];
                if (k > 0) own -= k * log2(k / tot);
            }
        }
        for (size_t k = 0; k < hn; k++) others[k] = npool ? pool[k] : pool[k] - fs[i].hist[k];
        double pooled = nf > 1 ? code_bits(fs[i].hist, others, W) : 0;
        printf("%s: %.0f symbols: feature stream %.0f bytes (%.3f bits/symbol) with the shipped tables; its own histogram "
               "%.0f bytes (%+.1f%%, before sending it)",
               argv[first + i], fs[i].nsym, fs[i].feat_bits / 8, fs[i].feat_bits / fs[i].nsym, own / 8,
               100.0 * (own / fs[i].feat_bits - 1));
        if (nf > 1) printf("; the other files' pooled histogram %.0f bytes (%+.1f%%)", pooled / 8, 100.0 * (pooled / fs[i].feat_bits - 1));
        printf("\n");
        sum_ship += fs[i].feat_bits, sum_own += own, sum_pool += pooled;
    }
    if (nf > 1)
        printf("%d files: own histograms %+.1f%%, pooled (%s) %+.1f%% of the feature bytes\n", nf - npool,
               100.0 * (sum_own / sum_ship - 1), npool ? "the pool's files" : "leave one out", 100.0 * (sum_pool / sum_ship - 1));
    for (int i = 0; i < nf; i++) free(fs[i].hist);
    free(fs), free(pool), free(others);
    sv_snc_model_free(&m);
    return 0;
}
