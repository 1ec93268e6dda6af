/* libFuzzer target: the sealed-blob reader (src/base/sealed.h, the OpenCL program cache's
 * file format) on arbitrary bytes. An accepted file's payload must lie inside it and seal
 * back to the same bytes. The key is the first 32 input bytes, so the fuzzer can reach
 * the digest check. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "sealed.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 32) return 0;
    uint8_t key[32];
    memcpy(key, data, 32);
    const uint8_t *buf = data + 32, *payload = NULL;
    size_t n = size - 32, len = 0;
    if (sv_sealed_open(buf, n, "SVCLBIN1", key, 1 << 20, &payload, &len) == 0) {
        if (payload != buf + SV_SEALED_HEAD || len != n - SV_SEALED_HEAD) abort();
        uint8_t head[SV_SEALED_HEAD];
        sv_sealed_head("SVCLBIN1", key, payload, len, head);
        if (memcmp(head, buf, SV_SEALED_HEAD)) abort();
    }
    return 0;
}
