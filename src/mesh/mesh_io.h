/* Mesh files: reading OBJ, OFF and STL through OpenMesh and PLY through our own reader
 * (polygons are triangulated), writing OBJ and binary PLY directly (streamed). */
#ifndef SIRVDB_MESH_IO_H
#define SIRVDB_MESH_IO_H

#include "mesh.h"

#ifdef __cplusplus
extern "C" {
#endif

/* 1 if the path ends in an extension we can read (.obj .ply .off .stl, any case). */
int sv_mesh_readable_ext(const char *path);

/* 1 if the path ends in an extension we can write (.obj .ply .stl). */
int sv_mesh_writable_ext(const char *path);

/* Reads a mesh file into m (triangles only). Errors name the file. */
int sv_mesh_read(const char *path, sv_mesh *m);

/* Writes a mesh as OBJ, binary little-endian PLY or binary STL (by extension), through a
 * temporary file renamed into place, so a failure never leaves a partial file. */
int sv_mesh_write(const char *path, const sv_mesh *m);

#ifdef __cplusplus
}
#endif
#endif
