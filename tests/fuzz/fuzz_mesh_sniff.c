/* libFuzzer target: the STL / PLY header checks run before a reader trusts a header. */
#include <stddef.h>
#include <stdint.h>

#include "mesh_sniff.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const char *const names[] = {"f.ply", "f.off", "f.stl", "f.obj"};
    for (int i = 0; i < 4; i++) sv_mesh_sniff(names[i], data, size, (long long)size);
    return 0;
}
