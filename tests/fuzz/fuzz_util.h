/* Helpers shared by the fuzz targets: parsers that read files by path get the input as a
 * file in a private temporary folder. */
#ifndef SIRVDB_FUZZ_UTIL_H
#define SIRVDB_FUZZ_UTIL_H

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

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

#endif
