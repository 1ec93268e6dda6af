/* Entropy coding of the rounded latent features y_hat with the model's integer CDF
 * tables (entropy_model.h): voxel by voxel in canonical order, channel c with table c.
 * A symbol outside the table's range, or of frequency 0, is coded as the escape symbol
 * followed by its zigzag value (0, -1, 1, -2, ... -> 0, 1, 2, 3, ...) as an order-0
 * Exp-Golomb code in bypass bits. Integers only: a stream decodes the same everywhere. */
#ifndef SIRVDB_LATENT_CODER_H
#define SIRVDB_LATENT_CODER_H

#include <stddef.h>
#include <stdint.h>

#include "snc_model.h"

/* Latent values are clamped to [-SV_LATENT_MAX, SV_LATENT_MAX] before coding. */
#define SV_LATENT_MAX 32767

/* Codes n voxels of m->arch.width symbols each (sym[n][width], every |value| <=
 * SV_LATENT_MAX) into a malloc'd stream. The model must have CDF tables. Returns 0/-1. */
int sv_latent_encode(const sv_snc_model *m, const int32_t *sym, size_t n, uint8_t **out,
                     size_t *out_n);

/* Decodes exactly n voxels into sym[n][width]. Fails (-1, error recorded) on a truncated
 * stream, a value beyond SV_LATENT_MAX or any impossible code; never reads outside buf. */
int sv_latent_decode(const sv_snc_model *m, const uint8_t *buf, size_t len, size_t n,
                     int32_t *sym);

/* The fewest bits any voxel can cost under m's tables (the sum over channels of the
 * likeliest symbol's code length): a stream of len bytes holds at most about
 * 8 * len / sv_latent_min_bits voxels, which bounds what a decoder allocates. */
double sv_latent_min_bits(const sv_snc_model *m);

#endif
