/* libFuzzer target: the PLY parser on arbitrary bytes. */
#include <stddef.h>
#include <stdint.h>

#include "ply_read.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    sv_mesh m;
    if (sv_ply_parse("fuzz.ply", data, size, &m) == 0) {
        sv_mesh_validate(&m, "fuzz.ply");
        sv_mesh_free(&m);
    }
    return 0;
}
