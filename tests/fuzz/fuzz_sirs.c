/* libFuzzer target: the .sirs sequence container (src/codec/sirs.c) through the file
 * reader decompress uses (sv_sirs_open, sv_sirs_read_frame on every frame), then each
 * frame's latents with the shipped model the file names (a predicted frame's from the frame before's, as
 * decompress walks them), and a decoder update (decoder_update.c) applied
 * to a fresh copy of it. Half the inputs get the head's CRC fixed first, so the fuzzer
 * reaches the index and the frames instead of stopping at it. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "bytes.h"
#include "checksum.h"
#include "codec.h"
#include "decoder_update.h"
#include "fuzz_util.h"
#include "sirs.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static char path[64];
    if (!*path) snprintf(path, sizeof path, "/tmp/fuzz_sirs_%d.sirs", (int)getpid());
    uint8_t *b = malloc(size ? size : 1);
    if (!b) return 0;
    if (size) memcpy(b, data, size);
    if (size >= SV_SIRS_FIXED_LEN && (data[0] & 1)) {
        uint32_t nf = sv_get_u32(b + 84);
        size_t head = nf <= SV_SIRS_MAX_FRAMES ? sv_sirs_head_len(nf) : 0;
        if (head && head <= size) sv_put_u32(b + head - 4, sv_crc32(b, head - 4));
    }
    FILE *w = fopen(path, "wb");
    if (!w) abort();
    if (size) fwrite(b, 1, size, w);
    fclose(w);
    free(b);
    sv_sirs h;
    FILE *f;
    if (sv_sirs_open(path, &h, &f) == 0) {
        const sv_snc_model *m = fuzz_model_for(h.model_id, 32);
        uint8_t *u;
        size_t un;
        if (h.update_len && sv_sirs_read_update(f, &h, "fuzz.sirs", &u, &un) == 0) { /* on a fresh copy */
            sv_snc_model fm;
            if (sv_model_open_for(NULL, h.model_id, 32, &fm) == 0) {
                sv_update_apply(u, un, "fuzz.sirs", &fm);
                sv_snc_model_free(&fm);
            }
            free(u);
        }
        sv_latent_frame prev = {0};
        for (uint32_t i = 0; i < h.nframes; i++) {
            uint8_t *fb;
            size_t n;
            sv_latent_frame cur = {0};
            if (sv_sirs_read_frame(f, &h, i, "fuzz.sirs", &fb, &n) == 0) { /* within 1 GiB, as decompress checks */
                if (sv_codec_check_memory(fb, n, "fuzz.sirs", (size_t)1 << 30)) {
                    free(fb);
                    sv_latent_frame_free(&prev);
                    continue;
                }
                sv_sirz fh;
                sv_sparse y;
                size_t counts[SV_SIRZ_MAX_STAGES];
                if (sv_codec_decode_latents_ref(fb, n, "fuzz.sirs", m, sv_sirs_reference(&h, i, &prev), &cur, &fh,
                                                &y, counts, NULL) == 0)
                    sv_sparse_free(&y);
                free(fb);
            }
            sv_latent_frame_free(&prev);
            prev = cur;
        }
        sv_latent_frame_free(&prev);
        fclose(f);
        sv_sirs_free(&h);
    }
    return 0;
}
