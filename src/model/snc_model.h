/* A trained (or randomly initialised) SNC model in memory, and the .snc model file.
 * Weights are held as int8 values with one float scale per tensor (DESIGN.md: symmetric
 * per-tensor quantisation) and, for the kernels, dequantised to float. */
#ifndef SIRVDB_SNC_MODEL_H
#define SIRVDB_SNC_MODEL_H

#include <stddef.h>
#include <stdint.h>

#include "snc_arch.h"

/* One parameter-owning layer: desc says its kind and shape. */
typedef struct sv_snc_layer {
    sv_layer_desc desc;
    int8_t *q;      /* sv_layer_weights(&desc) quantised weights */
    float scale;    /* weight = q * scale */
    float *w;       /* the dequantised weights, layout of desc.kind ([taps][cin][cout]) */
    float *b;       /* desc.cout biases, float32 */
} sv_snc_layer;

typedef struct sv_snc_model {
    sv_snc_arch arch;
    size_t nlayers;
    sv_snc_layer *layers;   /* in sv_snc_layers() order */
    float *entropy;         /* [arch.width][SV_ENTROPY_PARAMS] factorized-model parameters */
    /* integer CDF tables of the entropy coder, per channel (filled at export; may be
     * absent, ncdf = 0, in a model that was never exported for coding) */
    int cdf_min;            /* first symbol of every table */
    int ncdf;               /* symbols per table (0: none) */
    uint16_t *cdf;          /* [arch.width][ncdf + 1] cumulative frequencies */
    /* rate gains (variable-rate model; nrates = 0: a one-rate model): latents are coded
     * as round(y * gain[r]) and decoded as y_hat * igain[r], r interpolated between rows
     * (sv_snc_rate_gains); row 0 is the lowest rate */
    int nrates;
    float *gain;            /* [nrates][arch.width], > 0 */
    float *igain;           /* [nrates][arch.width], > 0 */
    uint8_t id[32];         /* identity: hash of the file's bytes (set by save and load) */
} sv_snc_model;

#define SV_SNC_MAX_RATES 64
#define SV_SNC_MAX_WIDTH 64 /* the file format's limit on arch.width */
#define SV_SNC_MAX_STAGES 4 /* the limit on arch.stages (.snc and .sirz files, the network) */

/* Gives m nrates rows of rate gains, all 1 (nrates 0 removes them). Returns 0 or -1. */
int sv_snc_model_set_rates(sv_snc_model *m, int nrates);

/* The rate position compress uses by default: the middle row (0 for a one-rate model). */
double sv_snc_default_rate(const sv_snc_model *m);

/* The row below rate position r (r - 1, not under 0): what effort 3..9 and rate control
 * also try at the default rate, where coarser latents at a larger K may cost less. */
double sv_snc_rate_below(double r);

/* The per-channel gain and inverse gain at rate position r in [0, nrates - 1]:
 * exponential interpolation between rows floor(r) and ceil(r), done in double so that
 * encoder and decoder builds agree. A model without gains gives 1 (r must be 0).
 * gain or igain may be NULL. Returns 0, or -1 for r outside the range. */
int sv_snc_rate_gains(const sv_snc_model *m, double r, float *gain, float *igain);

/* A randomly initialised model of arch: normal weights of std sqrt(gain / fan_in), gain 2
 * (He) before a ReLU, 1 elsewhere and 1 / res_units on each residual branch's last conv
 * (so activations keep their scale: the latents of a real input come out with an rms
 * near 1, not buried under the rounding noise nor exploding), zero biases, quantised to
 * int8, entropy parameters at the paper's init (scale 8). */
int sv_snc_model_init(sv_snc_model *m, const sv_snc_arch *arch, uint64_t seed);

/* Symmetric per-tensor int8 quantisation of n weights: the scale max|w| / 127 (1 for an
 * all-zero tensor) is returned, q (may be NULL) gets round(w / scale) in [-127, 127] and
 * wq (may be NULL, may equal w) the dequantised q * scale. The one quantiser of both the
 * model file and the trainer's fake quantisation. */
float sv_snc_quantise(const float *w, size_t n, float *wq, int8_t *q);

/* Sets m->id to the SHA-256 of the file image m would be saved as (after changing m,
 * e.g. exporting CDF tables). Returns 0 or -1. */
int sv_snc_model_refresh_id(sv_snc_model *m);

/* Frees every array and zeroes m. */
void sv_snc_model_free(sv_snc_model *m);

/* Writes m as a .snc file (through a temporary file renamed into place). */
int sv_snc_model_save(const sv_snc_model *m, const char *path);

/* Parses a .snc image from memory, validating every field; errors name `what`. */
int sv_snc_model_parse(const uint8_t *buf, size_t n, const char *what, sv_snc_model *m);

/* sv_snc_model_parse for bytes whose SHA-256 (the model's id) is known already: a shipped
 * model's, computed at build time (embedded.h), so no run pays for hashing it. */
int sv_snc_model_parse_known(const uint8_t *buf, size_t n, const char *what, const uint8_t id[32], sv_snc_model *m);

/* Reads and parses a .snc file. */
int sv_snc_model_load(const char *path, sv_snc_model *m);

#endif
