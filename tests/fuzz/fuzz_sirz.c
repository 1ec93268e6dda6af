/* libFuzzer target: the .sirz parser and the latent decoders (coordinates, features)
 * behind it, and a tiled file's tile stream against its latents, with the shipped model the
 * file names (the default if none). Half the inputs get their CRC fixed first, so the
 * fuzzer reaches the stream decoders instead of stopping at the checksum. */
#include <stdlib.h>
#include <string.h>

#include "bytes.h"
#include "checksum.h"
#include "codec.h"
#include "fuzz_util.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    uint8_t *b = malloc(size ? size : 1);
    if (!b) return 0;
    if (size) memcpy(b, data, size);
    if (size > 4 && (data[0] & 1)) sv_put_u32(b + size - 4, sv_crc32(b, size - 4));
    sv_sirz h;
    sv_sparse y;
    size_t counts[SV_SIRZ_MAX_STAGES];
    const sv_snc_model *m = NULL; /* the decoder parses the header again: this one picks the model */
    if (sv_sirz_parse(b, size, "fuzz.sirz", &h) == 0) m = fuzz_model_for(h.model_id, (size_t)h.id_len);
    if (m && sv_codec_decode_latents(b, size, "fuzz.sirz", m, &h, &y, counts, NULL) == 0) {
        size_t *rows = NULL, nt = 0;
        if (h.tile_shift && sv_codec_tile_rows(&h, &y, &m->arch, "fuzz.sirz", &rows, &nt) == 0) free(rows);
        sv_sparse_free(&y);
    }
    free(b);
    return 0;
}
