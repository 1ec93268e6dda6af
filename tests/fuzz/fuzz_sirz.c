/* libFuzzer target: the .sirz parser and the latent decoders (coordinates, features)
 * behind it, and a tiled file's tile stream against its latents, with the built-in model. Half the inputs get their CRC fixed first, so the
 * fuzzer reaches the stream decoders instead of stopping at the checksum. */
#include <stdlib.h>
#include <string.h>

#include "bytes.h"
#include "checksum.h"
#include "codec.h"
#include "models.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static sv_snc_model m;
    static int ready;
    if (!ready) {
        if (sv_model_open(NULL, &m)) abort();
        ready = 1;
    }
    uint8_t *b = malloc(size ? size : 1);
    if (!b) return 0;
    if (size) memcpy(b, data, size);
    if (size > 4 && (data[0] & 1)) sv_put_u32(b + size - 4, sv_crc32(b, size - 4));
    sv_sirz h;
    sv_sparse y;
    size_t counts[SV_SIRZ_MAX_STAGES];
    if (sv_codec_decode_latents(b, size, "fuzz.sirz", &m, &h, &y, counts, NULL) == 0) {
        size_t *rows = NULL, nt = 0;
        if (h.tile_shift && sv_codec_tile_rows(&h, &y, &m.arch, "fuzz.sirz", &rows, &nt) == 0) free(rows);
        sv_sparse_free(&y);
    }
    free(b);
    return 0;
}
