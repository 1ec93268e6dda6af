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
static const char *fuzz_file(const uint8_t *data, size_t size, const char *ext)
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
 * none matches: the decoder then refuses the file), kept open across inputs and reopened
 * only when another is named, so that the corpus's seeds of every shipped model reach the
 * stream decoders. Aborts if no model opens. */
static const sv_snc_model *fuzz_model_for(const uint8_t *id, size_t id_len)
{
    static sv_snc_model m;
    static int ready;
    if (ready && id_len <= 32 && !memcmp(m.id, id, id_len)) return &m;
    if (ready) sv_snc_model_free(&m), ready = 0;
    if (sv_model_open_for(NULL, id, id_len, &m) && sv_model_open(NULL, &m)) abort();
    ready = 1;
    return &m;
}

#endif
