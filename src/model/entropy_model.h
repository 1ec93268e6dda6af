/* The factorized entropy model of the latents (Balle et al. 2018, filters (3, 3, 3)):
 * per channel a monotone cumulative c(x) built from softplus matrices, biases and tanh
 * factors; the likelihood of an integer symbol s is c(s + 0.5) - c(s - 0.5).
 * Parameter layout per channel: src/model/FORMAT_snc.md, "Entropy parameters".
 *
 * Coding never evaluates this model: sv_entropy_export turns it once into the integer
 * CDF tables of the model file, and the latent coder (latent_coder.h) uses only those
 * (version 3 files as the start of its adaptive models), so encoder and decoder agree
 * bit for bit on every device. */
#ifndef SIRVDB_ENTROPY_MODEL_H
#define SIRVDB_ENTROPY_MODEL_H

#include "snc_model.h"

/* Probability precision of the exported tables: every table totals 2^16. */
#define SV_CDF_BITS 16
/* Widest symbol range an exported table may span (the format's limit). */
#define SV_CDF_MAX_SYMBOLS 4096
/* Smallest likelihood the model reports (the paper's likelihood bound). */
#define SV_LIKELIHOOD_BOUND 1e-9

/* One channel's prior in double precision with its softplus, sigmoid and tanh terms
 * computed once: the one evaluation of the model, used by the export, the trainer's rate
 * term and gradient, and the gradient checks. */
typedef struct sv_entropy_ch {
    double p[SV_ENTROPY_PARAMS];
    double sp[24], sg[24]; /* softplus and sigmoid of the matrices */
    double tf[9];          /* tanh of the factors */
} sv_entropy_ch;

/* Prepares channel e from its 43 parameters (float as stored, or double). */
void sv_entropy_prepare(sv_entropy_ch *e, const float *params);
void sv_entropy_prepare_d(sv_entropy_ch *e, const double *params);

/* The logit of the cumulative, log(c(x) / (1 - c(x))). */
double sv_entropy_ch_logit(const sv_entropy_ch *e, double x);

/* The likelihood of symbol s, bounded below by SV_LIKELIHOOD_BOUND. */
double sv_entropy_ch_likelihood(const sv_entropy_ch *e, double s);

/* -log2 of the likelihood of the real value x (the training rate, x = y + noise); adds
 * scale x its gradient to dp[43] and returns scale x d/dx in *dx (0 at the bound). */
double sv_entropy_bits_grad(const sv_entropy_ch *e, double x, double scale, double *dp, double *dx);

/* The logit of the cumulative, log(c(x) / (1 - c(x))), of one channel's 43 parameters,
 * in double precision. */
double sv_entropy_logit(const float *params, double x);

/* The likelihood of the integer symbol s under one channel's parameters (bounded
 * below by SV_LIKELIHOOD_BOUND). */
double sv_entropy_likelihood(const float *params, double s);

/* The same two with the parameters in double precision (gradient checks perturb them). */
double sv_entropy_logit_d(const double *params, double x);
double sv_entropy_likelihood_d(const double *params, double s);

/* Computes the model's integer CDF tables from its entropy parameters (replacing any it
 * had): one symbol range [cdf_min, cdf_min + ncdf) shared by all channels, covering
 * every symbol of likelihood >= 2^-20 in any channel (capped at SV_CDF_MAX_SYMBOLS),
 * frequencies rounded to 16 bits with the tail mass (at least 1) for the escape.
 * Updates the model's id only when saved. Returns 0 or -1. */
int sv_entropy_export(sv_snc_model *m);

/* Ideal code length in bits of symbol s in channel c's table (escapes: the escape
 * symbol plus its Exp-Golomb bits), as the latent coder spends it. */
double sv_entropy_table_bits(const sv_snc_model *m, int c, int s);

#endif
