/* A decoder update: integer changes to the decoder's parameters of a model, made by fitting
 * the decoder to a sequence (sirvdb compress --fit-decoder, src/train/fit.h) and sent in
 * the .sirs file (FORMAT_sirs.md). Weights change by whole int8 steps at the model's own
 * per-tensor scales (so an unchanged weight costs one likely zero), biases by multiples of
 * 2^-SV_UPDATE_BIAS_BITS; all are coded with adaptive binary models. Applying an update is
 * exact float arithmetic, so every decoder rebuilds the same network. */
#ifndef SIRVDB_DECODER_UPDATE_H
#define SIRVDB_DECODER_UPDATE_H

#include <stddef.h>
#include <stdint.h>

#include "snc_model.h"

#define SV_UPDATE_BIAS_BITS 12 /* bias changes are k / 4096 */
#define SV_UPDATE_MAX_BIAS_STEPS (1 << 20)

/* The first decoder layer of m (the layers from it on are what an update changes). */
size_t sv_update_first_layer(const sv_snc_model *m);

/* The number of values an update of m holds: the decoder's weights and biases. */
size_t sv_update_count(const sv_snc_model *m);

/* Codes n = sv_update_count(m) changes (per decoder layer: its weights, then its biases,
 * in the model's order) into a malloc'd image *out (CRC-32 at its end). Returns 0 or -1. */
int sv_update_pack(const sv_snc_model *m, const int32_t *delta, size_t n, uint8_t **out, size_t *out_n);

/* Decodes an update image and applies it to m in place (q, w and b of its decoder layers;
 * m->id is left naming the base model), after checking it whole: magic, count, CRC, the
 * stream, every weight staying within [-127, 127]. On failure m is unchanged. Errors name
 * `what`. Returns 0 or -1. */
int sv_update_apply(const uint8_t *buf, size_t n, const char *what, sv_snc_model *m);

#endif
