/* libFuzzer target: the .snc model parser on arbitrary bytes. */
#include <stddef.h>
#include <stdint.h>

#include "snc_model.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    sv_snc_model m;
    if (sv_snc_model_parse(data, size, "fuzz.snc", &m) == 0) sv_snc_model_free(&m);
    return 0;
}
