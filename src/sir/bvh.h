/* A bounding volume hierarchy over a triangle mesh: closest-point queries, range queries,
 * ray crossing counts and the fast generalised winding number. Read-only after build,
 * so queries may run from many threads at once. Coordinates are used as given. */
#ifndef SIRVDB_BVH_H
#define SIRVDB_BVH_H

#include <stddef.h>
#include <stdint.h>

typedef struct sv_bvh sv_bvh;

/* Result of a closest-point query. */
typedef struct sv_closest {
    double d2;        /* squared distance */
    double point[3];  /* closest point on the surface */
    uint32_t face;    /* index of the face it lies on */
    int feature;      /* enum sv_feature: face interior, edge or vertex of that face */
} sv_closest;

/* Builds the tree over nfaces triangles (3 indices each into verts, 3 floats each).
 * Returns NULL (with an error recorded) when out of memory. */
sv_bvh *sv_bvh_build(const float *verts, size_t nverts, const uint32_t *faces, size_t nfaces);

/* Frees the tree. */
void sv_bvh_free(sv_bvh *b);

/* Closest surface point to p among those with squared distance < max_d2 (INFINITY: all).
 * Returns 1 and fills hit if one was found, else 0. Equal distances go to the lowest face index
 * among the faces visited; the result does not depend on the calling thread. */
int sv_bvh_closest(const sv_bvh *b, const double p[3], double max_d2, sv_closest *hit);

/* Appends to out (capacity cap) the faces whose distance to p is < r; returns how many
 * there are in all (which may exceed cap: then only cap were written). */
size_t sv_bvh_within(const sv_bvh *b, const double p[3], double r, uint32_t *out, size_t cap);

/* Number of faces crossed by the ray o + t * dir, t > 0. */
int sv_bvh_ray_crossings(const sv_bvh *b, const double o[3], const double dir[3]);

/* Generalised winding number of the mesh at p (Barill et al. 2018: exact solid angles
 * near p, dipole expansion of far clusters). About 1 inside, 0 outside a closed mesh. */
double sv_bvh_winding(const sv_bvh *b, const double p[3]);

#endif
