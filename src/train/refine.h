/* Encoder effort 3..9: latent refinement (issue "encoder effort"). With the model fixed,
 * the latents of the mesh at hand are optimised by gradient descent on the training loss
 * (snc_train.h: MAE + bce_weight x BCE through the decoder) + a rate weight x the bits the
 * context coder spends on them (sv_latent_costs: the coded size and each symbol's cost one
 * up or down), first with the rounding relaxed to uniform noise, then through the
 * rounding itself (straight-through); the rounded latents of lowest loss are kept, so the
 * result is never worse on that loss than the feed-forward encoder's. Then the codec's
 * kept-count search (effort 1's) and coding: the file is read by the unchanged decoder.
 * sv_refine_encode_priced (what compress and the library use) sets the rate weight from
 * the curve along K and keeps the result only where it beats a larger K. */
#ifndef SIRVDB_REFINE_H
#define SIRVDB_REFINE_H

#include <stddef.h>
#include <stdint.h>

#include "codec.h"
#include "mesh.h"
#include "nn_backend.h"
#include "sir.h"
#include "snc_model.h"

#define SV_REFINE_MAX_EFFORT 9

/* The rate weight per input voxel of refinement when none is given: the one `medium` was
 * trained with (models/medium.txt); the default `vr2` at rate 1 weighs a band of N voxels
 * with 0.00147 x N / 8192, the same for N = 280k (homer at K = 256: 213k, effort 3 there:
 * -16% surface Chamfer-L1 for +0.7% bytes at K = 128). */
#define SV_REFINE_LAMBDA 0.05

typedef struct sv_refine_opts {
    int effort;     /* 0..SV_REFINE_MAX_EFFORT: 0..2 the codec's, 3..9 with refinement */
    double lambda;  /* rate weight per input voxel; <= 0: SV_REFINE_LAMBDA (unless slope is given) */
    /* The price of a bit from the effort-0 curve along K here: slope = -d ln bytes / d ln
     * error there, file_bits its file's size. Given both (> 0), the rate weight is the one
     * at which refinement trades bits for error as a larger K would, instead of lambda. */
    double slope, file_bits;
    /* 1: the caller's rate is the default of a variable-rate model, and priced refinement
     * may start from the row below instead where that row's effort-0 file at K lies below
     * the curve along K (the small, flat meshes: text_on_cube -11% BD-rate at rate 0) */
    int lower_rate;
    double lr;      /* Adam's step on the latents (symbol units); <= 0: the default */
    int iters;      /* gradient steps; 0: the effort's own */
    size_t max_memory; /* the encoder network's budget (sv_codec_analyse; 0: half the RAM) */
    size_t decode_memory; /* the file's decoder budget (sv_codec_pack; 0: the default) */
    /* progress: called with the fraction done (NULL: not called) */
    void (*progress)(void *user, double fraction);
    void *user;
} sv_refine_opts;

/* What refinement did. */
typedef struct sv_refine_stats {
    int iters;            /* gradient steps taken */
    int best_iter;        /* the step whose rounded latents were kept (0: the encoder's) */
    double loss0, loss;   /* the loss of the encoder's rounded latents, of the kept ones */
    double bits0, bits;   /* their rate (bits, as the context coder measures them) */
} sv_refine_stats;

/* Refinement's peak memory for a band of voxels, an upper estimate in bytes (the decoder's
 * tape over the whole band: homer at K = 256, 213k voxels, peaked at 1.36 GB). */
double sv_refine_memory(size_t voxels);

/* The gradient steps of an effort (0 below 3). */
int sv_refine_iters(int effort);

/* Refines v (sv_codec_analyse's latents times the gains, canonical order) for sir in
 * place: v comes back as whole numbers (the symbols the coder writes). be needs backward
 * ops. rs may be NULL. Deterministic for a given input, model, options and device.
 * Returns 0 or -1. */
int sv_refine_latents(const sv_sir *sir, const sv_snc_model *m, const sv_nn_backend *be, double rate,
                      const sv_refine_opts *o, sv_sparse *v, sv_refine_stats *rs);

/* Compresses sir at effort o->effort (NULL: 0) into a malloc'd .sirz image, as
 * sv_codec_encode_effort up to 2 and with refinement from 3 (be then needs backward ops).
 * st, rs may be NULL. Returns 0 or -1. */
int sv_refine_encode(const sv_sir *sir, const sv_snc_model *m, const sv_nn_backend *be, double rate,
                     const sv_refine_opts *o, uint8_t **out, size_t *out_n, sv_codec_stats *st,
                     sv_refine_stats *rs);

/* Priced refinement: effort 0's files at K and at K' = 1.25 K (to a multiple of 8; at the
 * largest K, K / 1.25) give the
 * slope of the curve along K there (-d ln bytes / d ln error, the errors the surface
 * Chamfer-L1 of their decodes against the input's surface): what a bit buys by raising K
 * (text_on_cube at K = 96: 0.12, the error falls 2.8x for 13% more bytes; at K = 128:
 * 1.6). Refinement trades bits for error at that price, and its file is kept only when it
 * lies below the curve's tangent (fewer bytes than a larger K needs for its error), else
 * effort SV_REFINE_FALLBACK_EFFORT's file at K is written: a higher effort does not lose
 * to a larger K where a larger K is cheap. What was measured and chosen: */
#define SV_REFINE_FALLBACK_EFFORT 1
typedef struct sv_refine_price {
    int res2;                        /* K' */
    size_t bytes0, bytes2, bytes;    /* effort 0 at K, at K', the refined file */
    double err0, err2, err;          /* their surface Chamfer-L1 */
    double slope;                    /* -d ln bytes / d ln error, within [0.05, 20] */
    int kept;                        /* 1: the refined file, 0: the fallback's */
    double rate;                     /* the rate refined at: the caller's, or the row below */
    double rate_lo;                  /* with lower_rate: the row below, tried at effort 0 at K: */
    size_t bytes_lo;                 /*   its bytes (0: not tried), */
    double err_lo;                   /*   its surface Chamfer-L1 */
    double price_s, check_s;         /* seconds: the curve's two points, the refined file's decode */
} sv_refine_price;

/* Makes the input's SIR at resolution res (the curve's second point). 0 or -1. */
typedef int (*sv_refine_sir_fn)(void *user, int res, sv_sir *out);

/* sv_refine_encode at o->effort >= 3, priced as above: sir at K, sir_at(user, K') for the
 * second point, surface the input's surface. o->slope and o->file_bits are set here. With
 * o->lower_rate, the row below rate is tried at effort 0 too and refined from where its
 * point lies below the tangent (its file then the one to beat, its rate the fallback's). Below
 * effort 3 as sv_refine_encode. ps may be NULL. Deterministic as sv_refine_latents. */
int sv_refine_encode_priced(const sv_sir *sir, sv_refine_sir_fn sir_at, void *user, const sv_mesh *surface,
                            const sv_snc_model *m, const sv_nn_backend *be, double rate, const sv_refine_opts *o,
                            uint8_t **out, size_t *out_n, sv_codec_stats *st, sv_refine_stats *rs,
                            sv_refine_price *ps);

#endif
