/* Helpers shared by the fuzz targets: parsers that read files by path get the input as a
 * file in a private temporary folder. */
#ifndef SIRVDB_FUZZ_UTIL_H
#define SIRVDB_FUZZ_UTIL_H

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "models.h"

/* Writes data to a file named "input<ext>" in a folder made once per process; returns
 * its path (static storage) or NULL. */
static inline const char *fuzz_file(const uint8_t *data, size_t size, const char *ext)
{
    static char dir[64], path[128];
    if (!dir[0]) {
        snprintf(dir, sizeof dir, "/tmp/sirvdb-fuzz-XXXXXX");
        if (!mkdtemp(dir)) return NULL;
    }
    snprintf(path, sizeof path, "%s/input%s", dir, ext);
    FILE *f = fopen(path, "wb");
    if (!f) return NULL;
    if (size) fwrite(data, 1, size, f);
    fclose(f);
    return path;
}

/* The shipped model a file names by the first id_len bytes of its id (the default when
 * none does: the decoder then refuses the file), so that the corpus's seeds of every
 * shipped model reach the stream decoders. Every shipped model is opened once, on the
 * first call (matching an id against them is a memcmp, not a hash of each). Aborts if
 * the default does not open. */
static inline const sv_snc_model *fuzz_model_for(const uint8_t *id, size_t id_len)
{
    enum { MOST = 32 };
    static sv_snc_model all[MOST], def;
    static int n = -1;
    if (n < 0) {
        char list[2048];
        sv_model_list(list, sizeof list);
        n = 0;
        for (char *t = strtok(list, ", "); t && n < MOST; t = strtok(NULL, ", ")) n += sv_model_open(t, &all[n]) == 0;
        if (sv_model_open(NULL, &def)) abort();
    }
    for (int i = 0; i < n && id_len <= 32; i++)
        if (!memcmp(all[i].id, id, id_len)) return &all[i];
    return &def;
}

#endif
