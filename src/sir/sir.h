/* The sparse implicit representation (SIR): signed distances on the grid points of a
 * K^3 grid over [-1, 1]^3 that lie within tau of the surface, plus the mapping back to
 * the input's coordinates. Conversion to and from OpenVDB level sets. */
#ifndef SIRVDB_SIR_H
#define SIRVDB_SIR_H

#include <stddef.h>
#include <stdint.h>

#include "mesh.h"
#include "sirvdb_vdb.h"

#define SV_RES_MIN 16
#define SV_RES_MAX 2048

typedef struct sv_sir {
    int res;      /* K: grid points per axis */
    double band;  /* B: tau = B * sqrt(3) * h */
    sv_norm norm; /* normalisation of the source mesh */
    size_t n;     /* number of grid points kept */
    int32_t *ijk; /* 3 * n grid indices in [0, K), sorted (i, then j, then k) */
    float *dist;  /* n signed distances in normalised units, negative inside */
} sv_sir;

/* Grid spacing h = 2 / (K - 1) in normalised units. */
double sv_sir_spacing(int res);

/* Band half-width tau = band * sqrt(3) * h in normalised units. */
double sv_sir_tau(int res, double band);

/* Frees the arrays and zeroes the struct. */
void sv_sir_free(sv_sir *s);

/* The SIR as bytes, little endian (the training cache's payload, src/train/train_data.c):
 * K (u32), band (f64), center and scale (4 f64), n (u64), n f32 distances, then the n
 * grid indices (i K + j) K + k as LEB128 varints of their gaps (the first as it is, then
 * each minus the last minus 1). *buf is malloc'd, *n its size. Returns 0 or -1 (also
 * when the voxels are not strictly sorted). */
int sv_sir_pack(const sv_sir *s, uint8_t **buf, size_t *n);

/* Parses what sv_sir_pack wrote. Every field is checked (K in range, band and
 * normalisation finite and positive, every varint in its shortest form and inside the
 * grid, the bytes used up exactly, distances finite), so hostile bytes are an error, never a
 * crash or an allocation beyond n bytes' worth. Returns 0 or -1. */
int sv_sir_unpack(const uint8_t *buf, size_t n, sv_sir *out);

/* Builds the VDB level set of DESIGN.md (world units, background = tau, metadata).
 * The arrays of ls point into new memory; free with sv_levelset_free. */
int sv_sir_to_levelset(const sv_sir *s, sv_levelset *ls);

/* Takes a level set written by sirvdb (metadata present, transform and voxels as
 * sv_sir_to_levelset makes them) back as a SIR without resampling. Returns 0, 1 when ls
 * is not one of ours (resample through its surface instead), or -1 on error. */
int sv_levelset_to_sir(const sv_levelset *ls, sv_sir *out);

/* A foreign level set taken at its own voxel size and index space, without resampling:
 * its voxels within our band tau (B sqrt(3) voxels) become the SIR, on a grid K just large
 * enough (its extent plus a margin), placed so that decoding writes the same voxel size
 * and index space back (sv_sir_to_levelset). Returns 0, 1 when it does not fit (a rotated
 * or non-uniform transform, a band thinner than ours, no voxel in it, K over
 * SV_RES_MAX: resample through its surface instead), or -1 on error. */
int sv_foreign_to_sir(const sv_levelset *ls, double band, sv_sir *out);

/* The two halves of sv_foreign_to_sir, for frames that share one grid: the index bounds
 * of ls's voxels within our band (0; 1 when it does not fit, as above), and the SIR of
 * ls on the grid over the bounds lo..hi (a union of frames' bounds, holding ls's band;
 * the same transform for every frame). Returns 0 or -1. */
int sv_foreign_bounds(const sv_levelset *ls, double band, int32_t lo[3], int32_t hi[3]);
/* K of the grid sv_foreign_place makes for the bounds lo..hi (their extent plus a margin,
 * at least SV_RES_MIN; it may exceed SV_RES_MAX, which does not fit). */
int64_t sv_foreign_res(const int32_t lo[3], const int32_t hi[3]);
int sv_foreign_place(const sv_levelset *ls, double band, const int32_t lo[3], const int32_t hi[3], sv_sir *out);

/* Reads a .vdb level set and extracts its zero surface with sparse marching cubes,
 * in world coordinates. Works for foreign level sets too. */
int sv_vdb_file_to_mesh(const char *path, sv_mesh *out);

#endif
