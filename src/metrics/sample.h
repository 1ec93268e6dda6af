/* Uniform random points on a triangle mesh surface, by area, with face normals.
 * The generator is our own (xoshiro256** seeded by splitmix64), so a seed gives
 * the same points on every machine and every run. */
#ifndef SIRVDB_SAMPLE_H
#define SIRVDB_SAMPLE_H

#include <stddef.h>
#include <stdint.h>

#include "mesh.h"

/* n points on a surface: positions, unit face normals and the face each lies on. */
typedef struct sv_samples {
    size_t n;
    double *p;      /* 3 * n coordinates */
    double *normal; /* 3 * n unit normals of the sampled faces */
    uint32_t *face; /* n face indices */
} sv_samples;

/* Draws n points uniformly by area on m (faces are chosen through a cumulative-area
 * table, barycentrics by the square-root rule; zero-area faces are never chosen).
 * (seed, stream) pick the random sequence: two streams of one seed are independent.
 * Fails if n is 0 or the mesh has no face of positive area. */
int sv_sample_surface(const sv_mesh *m, size_t n, uint64_t seed, uint64_t stream,
                      sv_samples *out);

/* Frees the arrays and zeroes the struct. */
void sv_samples_free(sv_samples *s);

#endif
