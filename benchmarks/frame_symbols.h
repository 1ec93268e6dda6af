/* For the sequence benchmarks (bench_frames, bench_latent_stats): one frame of an open
 * .sirs as its latents' coordinates and coded symbols. */
#ifndef SIRVDB_BENCH_FRAME_SYMBOLS_H
#define SIRVDB_BENCH_FRAME_SYMBOLS_H

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "codec.h"
#include "error.h"
#include "sirs.h"

/* Frame i of sequence h (open as fp): its latents' coordinates [n][3] and symbols
 * [n][width] (both malloc'd, canonical order) and its feature stream's bytes. Frames are
 * read in order: prev (zeroed before frame 0, sv_latent_frame_free after the last) holds
 * the frame before's latents, which a predicted frame is decoded against. 0 or -1. */
static int frame_symbols(FILE *fp, const sv_sirs *h, uint32_t i, const char *path, const sv_snc_model *m,
                         sv_latent_frame *prev, int32_t **coords, int32_t **sym, size_t *n, size_t *feat_bytes)
{
    sv_latent_frame cur = {0};
    uint8_t *b;
    size_t bn;
    sv_sirz fh;
    sv_sparse y;
    size_t counts[SV_SIRZ_MAX_STAGES];
    float ig[SV_SNC_MAX_WIDTH];
    *coords = NULL, *sym = NULL, *n = 0, *feat_bytes = 0;
    if (sv_sirs_read_frame(fp, h, i, path, &b, &bn)) return -1;
    int rc = sv_codec_decode_latents_ref(b, bn, path, m, sv_sirs_reference(h, i, prev), &cur, &fh, &y, counts, NULL);
    free(b);
    if (rc) return -1;
    sv_latent_frame_free(prev), *prev = cur;
    if (sv_codec_gains(m, sv_codec_rate_of(fh.rate), NULL, ig)) return sv_sparse_free(&y), -1;
    const size_t W = (size_t)m->arch.width;
    *coords = malloc(y.n * 3 * sizeof **coords);
    *sym = malloc(y.n * W * sizeof **sym);
    if (!*coords || !*sym) {
        free(*coords), free(*sym), sv_sparse_free(&y);
        return sv_fail("out of memory");
    }
    memcpy(*coords, y.coords, y.n * 3 * sizeof **coords);
    for (size_t k = 0; k < y.n * W; k++) (*sym)[k] = (int32_t)lrintf(y.feats[k] / ig[k % W]);
    *n = y.n, *feat_bytes = fh.feats_len;
    sv_sparse_free(&y);
    return 0;
}

#endif
