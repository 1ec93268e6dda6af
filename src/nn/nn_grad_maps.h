/* The inverse kernel maps the backward passes gather through (sparse.h builds the
 * forward ones). The backward of a layer that gathers through a map is itself a gather
 * over the map's inverse, so no gradient is ever scattered (no float atomics). */
#ifndef SIRVDB_NN_GRAD_MAPS_H
#define SIRVDB_NN_GRAD_MAPS_H

#include <stddef.h>
#include <stdint.h>

/* The parent of every input of a Down map (map: [nout][8], sv_down_map, over nin input
 * voxels): inv[j * 2] = the output o listing j, inv[j * 2 + 1] = its child offset c
 * (map[o * 8 + c] == j). Returns 0, or -1 (error recorded) unless every input appears
 * exactly once in map. */
int sv_down_inverse(const int32_t *map, size_t nout, size_t nin, int32_t *inv);

/* The children of every input of an Up map (map: [nout][2] = parent, offset; sv_up_map
 * over nin parents): children[p * 8 + c] = the output o with map[o] == (p, c), or -1.
 * Returns 0, or -1 (error recorded) on an out-of-range or repeated (parent, offset). */
int sv_up_children(const int32_t *map, size_t nout, size_t nin, int32_t *children);

#endif
