/* libFuzzer target: the .vdb reader as the commands use it (src/sir/vdb_isolate.c: OpenVDB
 * parses in a child process, the sirvdb binary of this build, with limits) on arbitrary
 * bytes, then the level set to SIR conversion the codec applies. Whatever OpenVDB does
 * with the bytes, this process must get a level set or one error. (OpenVDB's parser on
 * its own is not ours to fuzz: it trusts its files; see the note in vdb_isolate.c.) */
#include <stddef.h>
#include <stdint.h>

#include "fuzz_util.h"
#include "sir.h"
#include "sirvdb_vdb.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static int ready;
    if (!ready) {
        sv_vdb_isolate(SIRVDB_HELPER);
        ready = 1;
    }
    const char *path = fuzz_file(data, size, ".vdb");
    if (!path) return 0;
    sv_levelset ls;
    if (sv_vdb_read(path, NULL, &ls) == 0) {
        sv_sir sir;
        if (sv_levelset_to_sir(&ls, &sir) == 0) sv_sir_free(&sir);
        if (sv_foreign_to_sir(&ls, 1.0, &sir) == 0) sv_sir_free(&sir);
        sv_levelset_free(&ls);
    }
    return 0;
}
