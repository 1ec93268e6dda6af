/* Files compiled into the binary by cmake/embed.cmake: the OpenCL kernels (the .cl files
 * of cl/) and the shipped models (the .snc files of models/). Nothing is read from disk
 * at run time. */
#ifndef SIRVDB_EMBEDDED_H
#define SIRVDB_EMBEDDED_H

#include <stddef.h>

typedef struct sv_embedded {
    const char *name;          /* file name without its extension */
    const unsigned char *data; /* the bytes, followed by a NUL (not counted in size) */
    size_t size;
    unsigned char sha256[32]; /* the bytes' SHA-256, computed at build time */
} sv_embedded;

/* Tables terminated by an entry with name == NULL. */
extern const sv_embedded sv_cl_embedded_sources[]; /* the kernels */
extern const sv_embedded sv_models_embedded[];     /* the shipped models */

#endif
