/* Sparse voxel tensors and the kernel map of the submanifold 3x3x3 convolution.
 * A tensor holds n integer coordinates (int32 x, y, z) and n x c float features,
 * row-major (voxel i's channels at feats[i * c ...]). Canonical order: sorted by
 * (x, y, z), no duplicates. */
#ifndef SIRVDB_SPARSE_H
#define SIRVDB_SPARSE_H

#include <stddef.h>
#include <stdint.h>

/* Offsets of the 3x3x3 kernel: k = (dx + 1) * 9 + (dy + 1) * 3 + (dz + 1). */
#define SV_KMAP_K 27

typedef struct sv_sparse {
    size_t n;
    int c;
    int32_t *coords; /* [n][3] */
    float *feats;    /* [n][c] */
} sv_sparse;

/* Allocates n voxels of c channels (contents undefined). Returns 0 or -1. */
int sv_sparse_alloc(sv_sparse *t, size_t n, int c);

/* Frees the arrays (safe on a zeroed tensor). */
void sv_sparse_free(sv_sparse *t);

/* The canonical order of voxels: lexicographic on (x, y, z) of int32 [3] coordinates;
 * -1, 0 or 1. The second form is a qsort comparator over rows of 3 int32. */
int sv_coord_cmp(const int32_t *a, const int32_t *b);
int sv_coord_qsort_cmp(const void *a, const void *b);

/* Sorts voxels (with their features) into canonical order. Fails (-1, error
 * recorded) on a duplicate coordinate or when out of memory. */
int sv_sparse_sort(sv_sparse *t);

/* Builds the submanifold kernel map: map[i * 27 + k] = index of the voxel at
 * coords[i] + offset k, or -1. Any order of coords works; no duplicates allowed
 * (not checked). Uses an open-addressing hash table. Returns 0 or -1 (out of
 * memory, or n too large for int32 indices). */
int sv_kmap_build(const int32_t *coords, size_t n, int32_t *map);

/* Number of entries of map (n x 27) that are not -1: the neighbour pairs. */
size_t sv_kmap_pairs(const int32_t *map, size_t n);

/* ---- stride-2 resampling (Down and Up) ----
 * The child offset of a voxel in its 2x2x2 cell: c = dx | dy << 1 | dz << 2, each of
 * dx, dy, dz 0 or 1 (x = 2 * floor(x / 2) + dx). */
#define SV_DOWN_K 8

/* Down (kernel 2, stride 2): the output coordinates unique(floor(coords / 2)) in
 * canonical order, *out_n of them, in *out_coords ([out_n][3]), and the gather map
 * *out_map ([out_n][8]): out_map[o * 8 + c] = index of the input voxel at
 * 2 * out_coords[o] + offset c, or -1. Both arrays are malloc'd (the caller frees
 * them). Any input order; no duplicates allowed (not checked). Returns 0 or -1. */
int sv_down_map(const int32_t *coords, size_t n, int32_t **out_coords, size_t *out_n,
                int32_t **out_map);

/* Up (transposed, kernel 2, stride 2, all 8 children of every voxel): coords must be in
 * canonical order (checked) and within +-2^30. Writes the 8n output coordinates
 * 2 * x + offset in canonical order to out_coords ([8n][3]) and map ([8n][2]):
 * map[o * 2] = the parent's index, map[o * 2 + 1] = the child offset. Returns 0 or -1. */
int sv_up_map(const int32_t *coords, size_t n, int32_t *out_coords, int32_t *map);

#endif
