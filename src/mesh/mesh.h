/* Triangle meshes in memory, and the normalisation every command shares
 * (DESIGN.md: center = bbox center, scale = largest bbox side, v' = (v - c) / s * 1.99). */
#ifndef SIRVDB_MESH_H
#define SIRVDB_MESH_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define SV_NORM_SPAN 1.99 /* normalised meshes fit in [-0.995, 0.995]^3 */

typedef struct sv_mesh {
    size_t nverts, nfaces;
    float *verts;    /* 3 * nverts coordinates */
    uint32_t *faces; /* 3 * nfaces vertex indices */
} sv_mesh;

/* Maps mesh coordinates to the normalised cube and back. */
typedef struct sv_norm {
    double center[3];
    double scale; /* largest bbox side, in input units */
} sv_norm;

/* Allocates room for nverts vertices and nfaces faces (contents uninitialised). */
int sv_mesh_alloc(sv_mesh *m, size_t nverts, size_t nfaces);

/* Frees the arrays and zeroes the struct. */
void sv_mesh_free(sv_mesh *m);

/* Checks a mesh is usable: at least one face, indices in range, finite coordinates,
 * non-zero total area. On failure records an error naming `what` (e.g. the file). */
int sv_mesh_validate(const sv_mesh *m, const char *what);

/* Axis-aligned bounding box of the vertices referenced by faces. */
void sv_mesh_bbox(const sv_mesh *m, double lo[3], double hi[3]);

/* The normalisation of DESIGN.md computed from the mesh's bounding box. */
sv_norm sv_norm_from_mesh(const sv_mesh *m);
/* The same normalisation for a given box (a sequence's union of its frames' boxes). */
sv_norm sv_norm_from_bbox(const double lo[3], const double hi[3]);

/* n with its center rounded to binary32 and its scale rounded up to it (the mesh still
 * fits), when that moves the normalised mesh by at most 2e-5 (a fiftieth of a voxel at
 * K = 2048): a .sirz then holds them in 16 bytes, not 32. Else n itself. */
sv_norm sv_norm_compact(sv_norm n);

/* Normalised coordinate of an input-space point, and back. */
void sv_norm_apply(const sv_norm *n, const double in[3], double out[3]);
void sv_norm_invert(const sv_norm *n, const double in[3], double out[3]);

/* Length of one normalised unit in input units (scale / 1.99). */
double sv_norm_unit(const sv_norm *n);

/* Total surface area (in the mesh's units). */
double sv_mesh_area(const sv_mesh *m);

#ifdef __cplusplus
}
#endif
#endif
