/* libFuzzer target: the packed-SIR parser (sv_sir_unpack, the payload of the training
 * cache's files, src/train/train_data.c) on arbitrary bytes. An accepted buffer must pack
 * back to the same bytes, with every index inside the grid. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "sir.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    sv_sir s;
    if (sv_sir_unpack(data, size, &s) != 0) return 0;
    for (size_t i = 0; i < 3 * s.n; i++)
        if (s.ijk[i] < 0 || s.ijk[i] >= s.res) abort();
    uint8_t *buf;
    size_t n;
    if (sv_sir_pack(&s, &buf, &n) || n != size || memcmp(buf, data, size)) abort();
    free(buf);
    sv_sir_free(&s);
    return 0;
}
