/* libFuzzer target: our .vdb reader (vdb/sirvdb_vdb.cpp: OpenVDB behind our checks) on
 * arbitrary bytes, then the level set to SIR conversion the codec applies. */
#include <stddef.h>
#include <stdint.h>

#include "fuzz_util.h"
#include "sir.h"
#include "sirvdb_vdb.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *path = fuzz_file(data, size, ".vdb");
    if (!path) return 0;
    sv_levelset ls;
    if (sv_vdb_read(path, NULL, &ls) == 0) {
        sv_sir sir;
        if (sv_levelset_to_sir(&ls, &sir) == 0) sv_sir_free(&sir);
        sv_levelset_free(&ls);
    }
    return 0;
}
