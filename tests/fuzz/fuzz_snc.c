/* libFuzzer target: the .snc model parser on arbitrary bytes. Half the inputs get their
 * CRC fixed first, so the fuzzer reaches the field checks behind the checksum. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "bytes.h"
#include "checksum.h"
#include "snc_model.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    uint8_t *b = malloc(size ? size : 1);
    if (!b) return 0;
    if (size) memcpy(b, data, size);
    if (size > 8 && (data[size / 2] & 1)) sv_put_u32(b + size - 4, sv_crc32(b, size - 4));
    sv_snc_model m;
    if (sv_snc_model_parse(b, size, "fuzz.snc", &m) == 0) sv_snc_model_free(&m);
    free(b);
    return 0;
}
