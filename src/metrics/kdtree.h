/* A static 3-d tree over points for exact nearest-neighbour queries.
 * Read-only after build, so queries may run from many threads at once. */
#ifndef SIRVDB_KDTREE_H
#define SIRVDB_KDTREE_H

#include <stddef.h>

typedef struct sv_kdtree sv_kdtree;

/* Builds the tree over n points (3 doubles each, copied). n must be at least 1.
 * Returns NULL (with an error recorded) when out of memory. */
sv_kdtree *sv_kdtree_build(const double *points, size_t n);

/* Frees the tree. */
void sv_kdtree_free(sv_kdtree *t);

/* Index of the point nearest to q, and its squared distance in *d2, computed as
 * dx*dx + dy*dy + dz*dz with d = point - q. Ties go to the lowest index, so the
 * answer equals a brute-force scan's exactly. */
size_t sv_kdtree_nearest(const sv_kdtree *t, const double q[3], double *d2);

#endif
