/* Cheap sanity checks of a mesh file's header before OpenMesh parses it: OpenMesh loops
 * forever on a PLY header without end_header and trusts element counts that the file
 * cannot hold (hanging on an OFF claiming 10^8 vertices). */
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

/* Checks a whole OBJ file's text (buf, n bytes) where OpenMesh would silently drop what it
 * cannot use: every vertex coordinate must be a finite number, every face index (before
 * any '/') must name an existing vertex (1..v, or -v..-1 counting back). 0, or -1 with an
 * error naming path and the line. */
int sv_obj_check(const char *path, const unsigned char *buf, size_t n);

/* Checks a whole ASCII OFF file's text where OpenMesh would trust it: the magic must be
 * plain OFF (colour, normal and texture variants are refused), every vertex coordinate a
 * finite number, every face's vertex count no more than the indices on its line, every
 * index an existing vertex. 0, or -1 with an error naming path and the line. */
int sv_off_check(const char *path, const unsigned char *buf, size_t n);

/* How many leading bytes sv_mesh_sniff wants to see. */
#define SV_SNIFF_BYTES 65536

#ifdef __cplusplus
}
#endif
#endif
