/* A sealed blob: "magic (8 bytes) | key (32) | length (8, little endian) | SHA-256 of the
 * payload (32) | payload", so a reader can tell a file written for another key, a torn
 * write or a flipped bit from a good one before using the payload (the OpenCL program
 * cache, src/opencl/cl_cache.c). Every byte of a sealed file is treated as hostile. */
#ifndef SIRVDB_SEALED_H
#define SIRVDB_SEALED_H

#include <stddef.h>
#include <stdint.h>

#define SV_SEALED_HEAD 80 /* bytes before the payload */

/* The header for a payload of len bytes into head (SV_SEALED_HEAD bytes). */
void sv_sealed_head(const char magic[8], const uint8_t key[32], const uint8_t *payload, size_t len,
                    uint8_t head[SV_SEALED_HEAD]);

/* Checks buf (n bytes, the whole file) against magic and key, a payload of at most max
 * bytes; *payload, *len point into buf. Returns 0, or -1 (recording no error). */
int sv_sealed_open(const uint8_t *buf, size_t n, const char magic[8], const uint8_t key[32], size_t max,
                   const uint8_t **payload, size_t *len);

#endif
