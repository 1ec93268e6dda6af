/* Lossless coding of a set of distinct non-negative 3D integer points (the latent
 * coordinates of the SNC codec) as an octree, breadth first, with context-modelled
 * occupancy bits coded by the range coder (rangecoder.h).
 *
 * Stream: one byte D (depth: every coordinate < 2^D, D <= 31), the point count as an
 * unsigned LEB128 varint, then the range-coded levels, coarse to fine. Each level
 * codes one occupancy bit per child of every occupied node, visiting the children in
 * raster order (x, then y, then z). A bit's probability mixes (integer logistic mixing,
 * then one adaptive refinement stage) six count-based adaptive models whose contexts
 * come from the parent level (fully known: the 7 cells the child touches, the whole
 * 26-neighbourhood) and from the 13 causal neighbours already coded at the child's own
 * level (plus the voxels two back along each axis). Everything is integer arithmetic.
 * Median bits per latent point on the 59 test meshes: 0.64 / 0.43 / 0.38 at
 * K = 128 / 256 / 512 (benchmarks/bench_coords; G-PCC: 1.22 / 0.87 / 0.64 on 11).
 * The coder's tables take about 2 MB whatever the point count. */
#ifndef SIRVDB_OCTREE_CODER_H
#define SIRVDB_OCTREE_CODER_H

#include <stddef.h>
#include <stdint.h>

/* The most points a stream may hold, whatever the caller allows. */
#define SV_OCTREE_MAX_POINTS ((size_t)1 << 30)

/* Encodes n points coords[n][3] given in canonical order (sorted by (x, y, z), no
 * duplicates) with every coordinate in [0, 2^31). *out is malloc'd (the caller frees it).
 * Returns 0, or -1 (error recorded) on non-canonical input or out of memory. */
int sv_octree_encode(const int32_t *coords, size_t n, uint8_t **out, size_t *out_n);

/* Decodes a stream of sv_octree_encode: *coords ([n_out][3], canonical order, malloc'd,
 * NULL when empty). Every byte is treated as hostile: a stream that is truncated, holds
 * more than max_points points, a depth above 31 or any inconsistency fails with -1
 * (error recorded), after at most O(max_points) memory and O(31 * 8 * max_points) work. */
int sv_octree_decode(const uint8_t *buf, size_t n, size_t max_points, int32_t **coords,
                     size_t *n_out);

/* The same codings predicted from a reference set ref[rn][3] (canonical; NULL or rn = 0:
 * none, the streams of sv_octree_encode / sv_octree_decode): a sequence's frame coded
 * against the frame before's latent positions. Each level's bits get two more context
 * models from the reference at that level (the cell and its 6 face neighbours), and the
 * mixer's weight set and the refinement stage know whether the reference has the cell.
 * The decoder must be given the reference the encoder was. Returns 0 or -1. */
int sv_octree_encode_ref(const int32_t *coords, size_t n, const int32_t *ref, size_t rn, uint8_t **out,
                         size_t *out_n);
int sv_octree_decode_ref(const uint8_t *buf, size_t n, size_t max_points, const int32_t *ref, size_t rn,
                         int32_t **coords, size_t *n_out);

#endif
