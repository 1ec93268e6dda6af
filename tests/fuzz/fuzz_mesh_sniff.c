/* libFuzzer target: the STL checks run before OpenMesh's STL reader sees a file. */
#include <stddef.h>
#include <stdint.h>

#include "mesh_sniff.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    size_t head = size < SV_SNIFF_BYTES ? size : SV_SNIFF_BYTES;
    sv_stl_sniff("f.stl", data, head, (long long)size);
    sv_stl_is_ascii(data, head, (long long)size);
    return 0;
}
