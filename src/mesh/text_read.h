/* Readers of the text mesh formats, ASCII OFF and OBJ, that treat every byte as hostile.
 * OpenMesh 9.0's OFF reader reads a stream of tokens regardless of lines: a face line's
 * colour values become the next face's corner count (a file of coloured faces reads as
 * one face, and a large value there grows a vector to gigabytes), and it trusts the
 * header's counts. Its OBJ reader opens the file an mtllib line names, wherever it points
 * ("../../dev/zero" is read until memory runs out, a FIFO hangs), and drops what it cannot
 * use without a word. Ours skip vertex extras (normals, colours, texture coordinates),
 * face colours and OBJ's other statements, fan-triangulate polygons, and take LF, CR LF or
 * CR line ends and a UTF-8 byte-order mark. */
#ifndef SIRVDB_TEXT_READ_H
#define SIRVDB_TEXT_READ_H

#include <stddef.h>

#include "mesh.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Parses a whole OFF file held in buf[0, n) into m; errors name path and the line. */
int sv_off_parse(const char *path, const unsigned char *buf, size_t n, sv_mesh *m);

/* Parses a whole OBJ file held in buf[0, n) into m: every coordinate must be a finite
 * number and every face index name a vertex defined before it. Errors name path and line. */
int sv_obj_parse(const char *path, const unsigned char *buf, size_t n, sv_mesh *m);

/* Checks the vertex lines of an ASCII STL file (buf, n bytes), which OpenMesh reads: each
 * needs three finite coordinates (OpenMesh reads "nan" as 0 without a word). 0, or -1
 * with an error naming path and the line. */
int sv_stl_ascii_check(const char *path, const unsigned char *buf, size_t n);

#ifdef __cplusplus
}
#endif
#endif
