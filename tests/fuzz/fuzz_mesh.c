/* libFuzzer target: OBJ and STL through OpenMesh and OFF through our reader (sv_mesh_read),
 * then our mesh checks; the first byte picks the format, the rest is the file. */
#include <stddef.h>
#include <stdint.h>

#include "fuzz_util.h"
#include "mesh.h"
#include "mesh_io.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const char *ext[] = {".obj", ".off", ".stl", ".obj"};
    if (size < 1) return 0;
    const char *path = fuzz_file(data + 1, size - 1, ext[data[0] & 3]);
    if (!path) return 0;
    sv_mesh m = {0};
    if (sv_mesh_read(path, &m) == 0) {
        sv_mesh_validate(&m, path);
        sv_mesh_free(&m);
    }
    return 0;
}
