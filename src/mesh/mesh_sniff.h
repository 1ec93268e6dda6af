/* The checks of an STL file OpenMesh's reader needs before it trusts the file: it trusts
 * a binary triangle count the file cannot hold (2^32) and tells ASCII from binary by a
 * rule of its own. The other formats go through our readers (ply_read.h, text_read.h). */
#ifndef SIRVDB_MESH_SNIFF_H
#define SIRVDB_MESH_SNIFF_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Checks the first bytes (head, n of them; size: the whole file's) of the STL file path:
 * 0 if a binary file holds the triangles it claims (or the file is ASCII), else records
 * an error naming path and returns -1. Reads nothing outside head[0, n). */
int sv_stl_sniff(const char *path, const unsigned char *head, size_t n, long long size);

/* 1 if an STL file (head: its first n bytes; size: the whole file's) is ASCII, as
 * OpenMesh decides: it starts with "solid" and a line, and its size is not what the binary
 * triangle count at byte 80 implies. */
int sv_stl_is_ascii(const unsigned char *head, size_t n, long long size);

/* How many leading bytes sv_stl_sniff and sv_stl_is_ascii want to see. */
#define SV_SNIFF_BYTES 65536

#ifdef __cplusplus
}
#endif
#endif
