/* Cheap sanity checks of a mesh file's header before a reader trusts it: OpenMesh loops
 * forever on a PLY header without end_header and trusts element counts that the file
 * cannot hold (a binary STL claiming 2^32 triangles). */
#ifndef SIRVDB_MESH_SNIFF_H
#define SIRVDB_MESH_SNIFF_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Checks the first bytes of a file (head, n bytes; size = the whole file's size) named
 * path, whose format is given by path's extension. 0 if plausible, else records an
 * error naming path and returns -1. Reads nothing outside head[0, n). */
int sv_mesh_sniff(const char *path, const unsigned char *head, size_t n, long long size);

/* 1 if an STL file (head: its first n bytes; size: the whole file's) is ASCII, as
 * OpenMesh decides: it starts with "solid" and a line, and its size is not what the binary
 * triangle count at byte 80 implies. */
int sv_stl_is_ascii(const unsigned char *head, size_t n, long long size);

/* How many leading bytes sv_mesh_sniff wants to see. */
#define SV_SNIFF_BYTES 65536

#ifdef __cplusplus
}
#endif
#endif
