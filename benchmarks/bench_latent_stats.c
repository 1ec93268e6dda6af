/* bench_latent_stats: would a sequence pay for its own entropy model? For a .sirs file, the
 * feature stream's actual bits (the shipped model's tables) against the ideal code length
 * of the sequence's own per-channel symbol histogram (-sum n log2 n/N, the best any static
 * per-channel table fitted to these frames could do, before the cost of sending it).
 *   bench_latent_stats SEQ.sirs [MODEL.snc] */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "codec.h"
#include "error.h"
#include "models.h"
#include "sirs.h"

#define RANGE 512 /* symbols -256..255 counted; others go to the edge bins */

int main(int argc, char **argv)
{
    if (argc < 2) return fprintf(stderr, "usage: bench_latent_stats SEQ.sirs [MODEL]\n"), 2;
    sv_sirs h;
    FILE *f;
    sv_snc_model m;
    if (sv_sirs_open(argv[1], &h, &f) || sv_model_open_for(argc > 2 ? argv[2] : NULL, h.model_id, &m))
        return fprintf(stderr, "bench_latent_stats: %s\n", sv_last_error()), 1;
    int W = m.arch.width;
    double *hist = calloc((size_t)W * RANGE, sizeof *hist);
    double feat_bits = 0, nsym = 0;
    for (uint32_t i = 0; i < h.nframes; i++) {
        uint8_t *b;
        size_t n;
        sv_sirz fh;
        sv_sparse y;
        size_t counts[SV_SIRZ_MAX_STAGES];
        float ig[SV_SNC_MAX_WIDTH];
        if (sv_sirs_read_frame(f, &h, i, argv[1], &b, &n) || sv_codec_decode_latents(b, n, argv[1], &m, &fh, &y, counts, NULL) ||
            sv_codec_gains(&m, sv_codec_rate_of(fh.rate), NULL, ig))
            return fprintf(stderr, "bench_latent_stats: %s\n", sv_last_error()), 1;
        feat_bits += 8.0 * (double)fh.feats_len;
        for (size_t v = 0; v < y.n; v++)
            for (int c = 0; c < W; c++) {
                long s = lrintf(y.feats[v * (size_t)W + c] / ig[c]) + RANGE / 2;
                s = s < 0 ? 0 : s >= RANGE ? RANGE - 1 : s;
                hist[(size_t)c * RANGE + (size_t)s] += 1, nsym += 1;
            }
        sv_sparse_free(&y);
        free(b);
    }
    double ideal = 0;
    for (int c = 0; c < W; c++) {
        double tot = 0;
        for (int s = 0; s < RANGE; s++) tot += hist[(size_t)c * RANGE + s];
        for (int s = 0; s < RANGE; s++) {
            double k = hist[(size_t)c * RANGE + s];
            if (k > 0) ideal -= k * log2(k / tot);
        }
    }
    printf("%s: %u frames, %.0f symbols: feature stream %.0f bytes (%.3f bits/symbol) with the shipped tables; "
           "the sequence's own histogram %.0f bytes (%.3f bits/symbol, %+.1f%%, before sending it)\n",
           argv[1], h.nframes, nsym, feat_bits / 8, feat_bits / nsym, ideal / 8, ideal / nsym, 100.0 * (ideal / feat_bits - 1));
    fclose(f);
    free(hist);
    sv_sirs_free(&h);
    sv_snc_model_free(&m);
    return 0;
}
