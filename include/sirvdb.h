/* sirvdb: a neural codec for 3D surfaces (public C API).
 *
 * A mesh (.obj .ply .off .stl) or an OpenVDB level set (.vdb) becomes a narrow-band signed
 * distance field, which a small sparse-convolution autoencoder compresses into a .sirz
 * file; decoding gives back a .vdb level set or a mesh. This header is the whole public
 * interface of libsirvdb (link with `pkg-config --libs sirvdb` or CMake's
 * `find_package(sirvdb)` and `sirvdb::sirvdb`); everything else in the source tree is
 * internal and may change.
 *
 * Conventions, as zstd's: every function returns SIRVDB_OK (0) or a negative
 * sirvdb_error code; sirvdb_last_error() describes the last failure of the calling
 * thread in one line. Memory handed out by the library is released with sirvdb_free().
 * Options travel in a struct whose first field is its size, so that a program built
 * against this header keeps working with a newer library. Functions are thread-safe
 * (each call opens its own device state). */
#ifndef SIRVDB_H
#define SIRVDB_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define SIRVDB_VERSION_MAJOR 0
#define SIRVDB_VERSION_MINOR 12
#define SIRVDB_VERSION_PATCH 1
#define SIRVDB_VERSION_NUMBER (SIRVDB_VERSION_MAJOR * 10000 + SIRVDB_VERSION_MINOR * 100 + SIRVDB_VERSION_PATCH)

/* The library's version, as SIRVDB_VERSION_NUMBER (compare with the header's). */
unsigned sirvdb_version_number(void);
/* The library's version as "MAJOR.MINOR.PATCH". */
const char *sirvdb_version_string(void);

typedef enum sirvdb_error {
    SIRVDB_OK = 0,
    SIRVDB_ERROR_ARGUMENT = -1, /* an invalid argument or option */
    SIRVDB_ERROR_INPUT = -2,    /* an input that cannot be read, or is not what it claims */
    SIRVDB_ERROR_CORRUPT = -3,  /* a .sirz that is damaged, or was made with another model */
    SIRVDB_ERROR_MEMORY = -4,   /* out of memory */
    SIRVDB_ERROR_DEVICE = -5,   /* no usable OpenCL device, or a device failure */
    SIRVDB_ERROR_OUTPUT = -6    /* the output cannot be written */
} sirvdb_error;

/* The last error of the calling thread, one line ("" when none). */
const char *sirvdb_last_error(void);
/* A fixed description of an error code. */
const char *sirvdb_error_name(int code);

typedef struct sirvdb_options {
    size_t size;        /* sizeof(sirvdb_options), set by sirvdb_options_init */
    int res;            /* grid resolution K, 16..2048; 0: 256, or a .vdb of ours at its own K */
    double rate;        /* a variable-rate model's rate position, 0 (smallest) .. its last
                           row; < 0: the model's default (at effort 3..9 the row below it
                           where that is cheaper for this mesh, as `compress` does) */
    const char *model;  /* a shipped model's name, "default", or a .snc path; NULL: default.
                           Decoding takes the model the file names when it is shipped */
    const char *device; /* an OpenCL device (index, name, "gpu", "cpu"), or "ref" for the
                           plain C reference; NULL: SIRVDB_DEVICE, else the first GPU, else
                           the CPU */
    int effort;         /* encoder effort 0..9; 0: one feed-forward pass; 1, 2: the kept voxel
                           counts chosen by decoding candidates, each with and without the
                           decoder's face rule and 6-corner completion (same size, slower
                           encode);
                           3..9: the latents refined by gradient descent for this surface
                           (4..32 steps; the same decoder reads the file), bits priced by
                           the input's curve along K (it is also encoded at 1.25 K), the
                           result kept only where a larger K would cost more, else
                           effort 1's file */
    size_t max_memory;  /* bytes a decode may use (refused up front beyond, from the file's
                           counts), and the encoder network of a compression (a band that
                           needs more is encoded in tiles, to the same file); 0: half of
                           the machine's memory */
    size_t decode_memory; /* compression: the most the file may ask of its decoder (a band
                           whose one-pass decode needs more is written for the tiled
                           decoder); 0: 2 GiB, or max_memory if lower */
} sirvdb_options;

/* Fills o with the defaults. */
void sirvdb_options_init(sirvdb_options *o);

/* What a compression or decompression did. */
typedef struct sirvdb_stats {
    size_t size;        /* sizeof(sirvdb_stats), set by the caller */
    size_t voxels;      /* narrow-band voxels in (compress) or out (decompress) */
    size_t latents;     /* latent voxels */
    size_t bytes;       /* the .sirz's bytes */
    int res;            /* K */
} sirvdb_stats;

/* Compresses the surface file in_path (mesh or .vdb) into a malloc'd .sirz image *out of
 * *out_size bytes (release with sirvdb_free). o and st may be NULL. */
int sirvdb_compress_file_to_memory(const char *in_path, const sirvdb_options *o, uint8_t **out,
                                   size_t *out_size, sirvdb_stats *st);

/* Compresses a triangle mesh given as arrays: nverts xyz triples and nfaces index
 * triples (each < nverts). */
int sirvdb_compress_mesh(const float *xyz, size_t nverts, const uint32_t *tri, size_t nfaces,
                         const sirvdb_options *o, uint8_t **out, size_t *out_size, sirvdb_stats *st);

/* Compresses in_path into the file out_path (written atomically). */
int sirvdb_compress_file(const char *in_path, const char *out_path, const sirvdb_options *o,
                         sirvdb_stats *st);

/* Decodes a .sirz image into the file out_path: a level set (.vdb) or a mesh (.obj
 * .ply), by its extension (written atomically). */
int sirvdb_decompress_to_file(const uint8_t *sirz, size_t size, const char *out_path,
                              const sirvdb_options *o, sirvdb_stats *st);

/* Decodes a .sirz image into a mesh: *xyz (3 * *nverts floats) and *tri (3 * *nfaces
 * indices), both malloc'd (release with sirvdb_free), in the input's coordinates. */
int sirvdb_decompress_to_mesh(const uint8_t *sirz, size_t size, const sirvdb_options *o, float **xyz,
                              size_t *nverts, uint32_t **tri, size_t *nfaces, sirvdb_stats *st);

/* Decodes the .sirz file in_path into out_path (.vdb .obj .ply). */
int sirvdb_decompress_file(const char *in_path, const char *out_path, const sirvdb_options *o,
                           sirvdb_stats *st);

/* Releases memory the library handed out (NULL is fine). */
void sirvdb_free(void *p);

#ifdef __cplusplus
}
#endif

#endif
