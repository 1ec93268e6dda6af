/* Entropy coding of the rounded latent features y_hat, voxel by voxel in canonical order
 * (the coordinates' (x, y, z) order), channel by channel. Two codings, both integer-only
 * (a stream decodes the same everywhere):
 *
 * SV_LATENT_STATIC (.sirz versions 1, 2): channel c with the model's static CDF table c
 * (entropy_model.h). A symbol outside the table's range, or of frequency 0, is coded as
 * the escape symbol followed by its zigzag value (0, -1, 1, -2, ... -> 0, 1, 2, 3, ...)
 * as an order-0 Exp-Golomb code in bypass bits.
 *
 * SV_LATENT_CONTEXT (.sirz version 3): a voxel equal in every channel to a face
 * neighbour is sent as a copy flag; otherwise each symbol binarised (zero flag, sign, unary
 * "magnitude > k" flags up to SV_LATENT_UNARY, then an Exp-Golomb remainder whose length
 * prefix is adaptive too), every flag with a fast-moving adaptive binary model
 * (rangecoder.h) chosen by the channel, the magnitude class of each of the 3 face
 * neighbours already coded, the mean magnitude of the 13 causal neighbours, the mean
 * magnitude of the channels already coded in this voxel and, for the sign, the face
 * neighbours' signs. The models start from the model's static table of the channel. It
 * adapts to the file's own statistics (the tables are shared by every rate and K) and
 * to the spatial correlation of the latents (flat parts repeat them exactly): -55.6%
 * feature bytes at rate 1 (median, 29 val meshes, K = 128 and 256; organic meshes
 * -18% to -26% at K = 256, flat CAD and furniture -50% to -89%). Rules: FORMAT_sirz.md.
 */
#ifndef SIRVDB_LATENT_CODER_H
#define SIRVDB_LATENT_CODER_H

#include <stddef.h>
#include <stdint.h>

#include "snc_model.h"

/* Latent values are clamped to [-SV_LATENT_MAX, SV_LATENT_MAX] before coding. */
#define SV_LATENT_MAX 32767
/* The context coding's unary flags before the Exp-Golomb remainder. */
#define SV_LATENT_UNARY 16

typedef enum sv_latent_coding { SV_LATENT_STATIC = 0, SV_LATENT_CONTEXT = 1 } sv_latent_coding;

/* Inter-frame coding: the latents of the frame before (on the same grid, canonical order,
 * [n][3] and [n][width]), which the context coding of a frame may be predicted from: a
 * voxel the reference has says first whether it repeats the reference's values there,
 * then each channel whether it equals the reference's (FORMAT_sirs.md, version 3). */
typedef struct sv_latent_frame {
    int32_t *coords, *sym; /* malloc'd when a function below fills one in */
    size_t n;
    int version3; /* a value that differs from the reference's is coded as in .sirs version 3 (blind
                     to that value), not by its difference from it (version 4; 0, the default) */
} sv_latent_frame;

/* Frees a frame's latents and zeroes it. */
void sv_latent_frame_free(sv_latent_frame *f);

/* Codes n voxels of m->arch.width symbols each (sym[n][width], every |value| <=
 * SV_LATENT_MAX; coords[n][3] in canonical order, needed by the context coding) into a
 * malloc'd stream. The model must have CDF tables. Returns 0/-1. */
int sv_latent_encode(const sv_snc_model *m, sv_latent_coding how, const int32_t *coords,
                     const int32_t *sym, size_t n, uint8_t **out, size_t *out_n);

/* Decodes exactly n voxels into sym[n][width] (coords as given to the encoder). Fails
 * (-1, error recorded) on a truncated stream, a value beyond SV_LATENT_MAX or any
 * impossible code; never reads outside buf. */
int sv_latent_decode(const sv_snc_model *m, sv_latent_coding how, const int32_t *coords,
                     const uint8_t *buf, size_t len, size_t n, int32_t *sym);

/* Measures the context coding of sym as sv_latent_encode would code it: *bits gets its
 * length from the models' probabilities (the stream is within a few bytes of it). With
 * up and down ([n][width], or both NULL), each symbol's cost change were it one larger or
 * one smaller, in the contexts and model states the coding met (how later symbols' contexts
 * would change is not counted; moving a voxel sent as a copy costs sending it in full).
 * For an encoder that searches the latents (refine.h). Returns 0/-1. */
int sv_latent_costs(const sv_snc_model *m, const int32_t *coords, const int32_t *sym, size_t n, double *bits,
                    float *up, float *down);

/* The context coding of sv_latent_encode / sv_latent_decode / sv_latent_costs (without
 * marginal costs) predicted from reference frame ref (NULL: none, the same streams as
 * theirs). The decoder must be given the very reference the encoder was. Return 0/-1. */
int sv_latent_encode_ref(const sv_snc_model *m, const sv_latent_frame *ref, const int32_t *coords, const int32_t *sym,
                         size_t n, uint8_t **out, size_t *out_n);
int sv_latent_decode_ref(const sv_snc_model *m, const sv_latent_frame *ref, const int32_t *coords, const uint8_t *buf,
                         size_t len, size_t n, int32_t *sym);
int sv_latent_bits_ref(const sv_snc_model *m, const sv_latent_frame *ref, const int32_t *coords, const int32_t *sym,
                       size_t n, double *bits);

/* The fewest bits any voxel can cost (static: the sum over channels of the likeliest
 * symbol's code length; context, with a reference frame or not: the cheapest adaptive
 * flag, a voxel copied from a neighbour or the reference): a stream of len bytes holds at
 * most about 8 * len / sv_latent_min_bits voxels, which bounds what a decoder allocates. */
double sv_latent_min_bits(const sv_snc_model *m, sv_latent_coding how);

#endif
