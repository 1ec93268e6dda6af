/* A PLY reader that treats every byte as hostile (OpenMesh's PLY reader crashes on some
 * corrupted headers): ASCII and binary of either byte order, any scalar types, polygons
 * fan-triangulated, other elements and properties skipped. */
#ifndef SIRVDB_PLY_READ_H
#define SIRVDB_PLY_READ_H

#include <stddef.h>

#include "mesh.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Parses a whole PLY file held in buf[0, n) into m; errors name path. */
int sv_ply_parse(const char *path, const unsigned char *buf, size_t n, sv_mesh *m);

#ifdef __cplusplus
}
#endif
#endif
