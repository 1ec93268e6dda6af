/* Sparse marching cubes: the zero surface of a narrow band given as active voxels.
 * A cube is meshed only when all 8 of its corners are active. */
#ifndef SIRVDB_SMC_H
#define SIRVDB_SMC_H

#include <stddef.h>
#include <stdint.h>

#include "mesh.h"

/* Extracts the surface value == 0 of n voxels (index coordinates ijk, values; negative
 * is inside) with vertices shared between neighbouring cubes and faces oriented outward
 * (towards positive values). Vertex positions are mapped to the output through the
 * row-major 3x4 affine xform (w = M[:, :3] * ijk + M[:, 3]). Voxels may come in any
 * order; the output is the same for any thread count. */
int sv_smc(size_t n, const int32_t *ijk, const float *value, const double xform[12], int threads,
           sv_mesh *out);

/* The triangulation of one cube case (bit c of mask set = corner c inside, corner c at
 * offset (c & 1, c >> 1 & 1, c >> 2 & 1)): writes up to 3 * SV_SMC_MAX_TRIS edge ids
 * (edge e joins the corners of edge_corners(e)) and returns the triangle count. */
#define SV_SMC_MAX_TRIS 12
int sv_smc_case(int mask, const uint8_t **edges);

/* The two corners joined by cube edge e (0..11). */
void sv_smc_edge_corners(int e, int *c0, int *c1);

#endif
