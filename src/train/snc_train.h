/* Training the SNC network end to end (DESIGN.md, "The SNC network"; paper 3.2, 4.1):
 * one optimisation step at a time on a sparse crop of a SIR, on any backend with
 * backward ops (nn_backend.h: the OpenCL kernels, or the C reference).
 *
 * Loss per step: L = MAE(t_hat, t) over voxels present in both the output and the target
 *   + bce_weight * sum over the decoder levels of that level's mean BCE (in bits; each
 *     level weighs the same, as the reference implementation)
 *   + lambda * R, R = -sum log2 p(y g + u) / (input voxels), u ~ U(-0.5, 0.5),
 * so R is in bits per input voxel; the caller sets lambda per step (the reference's
 * whole-mesh weight lambda_kb / 8192 times the crop's band size, sv_train_lambda_voxel).
 * A variable-rate model (init->nrates > 0) scales the latents by the gains g of the
 * step's rate row and the decoder's input by its inverse gains. The
 * decoder's pruning keeps top-k UNION the ground-truth voxels (k = the true count).
 * Weights are fake-quantised to int8 per tensor in the forward pass (symmetric, one
 * scale per tensor) with a straight-through gradient to float master weights; Adam
 * updates the master weights and the entropy model's parameters; the global gradient
 * norm is clipped. A fixed seed on one device gives the same run twice. */
#ifndef SIRVDB_SNC_TRAIN_H
#define SIRVDB_SNC_TRAIN_H

#include <stddef.h>
#include <stdint.h>

#include "nn_backend.h"
#include "snc_model.h"
#include "sparse.h"

typedef struct sv_train_opts {
    double lambda;     /* rate weight (bits per input voxel) */
    double lr;         /* Adam learning rate (the caller may change it per step) */
    double bce_weight; /* 0.01 as DESIGN.md */
    double clip;       /* max global gradient L2 norm (0: no clipping) */
    uint64_t seed;     /* noise u and any other randomness of the step */
    int rate;          /* the step's rate row of a variable-rate model (0 for a one-rate one) */
} sv_train_opts;

/* The rate weight per input voxel of the reference convention (DESIGN.md): lambda_kb per
 * 8192 bits of the whole mesh, for a crop from a band of band_voxels voxels. */
double sv_train_lambda_voxel(double lambda_kb, size_t band_voxels);

/* Defaults: lambda 0.01, lr 1e-4, bce_weight 0.01, clip 1.0, seed 1. */
void sv_train_defaults(sv_train_opts *o);

/* What one step measured (the loss terms before weighting). */
typedef struct sv_train_stats {
    double loss;       /* the weighted total */
    double mae;        /* mean |t_hat - t| over common voxels */
    double bce;        /* occupancy BCE in bits: the sum over levels of each level's mean */
    double bce_level[8]; /* each level's mean BCE, finest first */
    double bits;       /* -sum log2 p(y + u) over the crop's latents */
    double bpv;        /* bits per input voxel (= R) */
    double grad_norm;  /* before clipping */
    double flops;        /* nominal FLOPs of forward and backward: 3 x 2 x the forward's multiply-adds
                            (27 taps per SConv3 row, 8 per Down row) */
    double useful_flops; /* the same over the neighbours and children present only */
    size_t voxels;     /* input voxels */
    size_t latents;
} sv_train_stats;

typedef struct sv_trainer sv_trainer;

/* A trainer starting from model init (float weights as masters; entropy parameters
 * and rate gains copied; the trainer keeps init->nrates gain rows) on backend be, which
 * needs its backward ops (sv_backend_add_backward) and must outlive the trainer.
 * Returns 0 or -1. */
int sv_trainer_create(sv_trainer **t, const sv_snc_model *init, const sv_train_opts *o,
                      const sv_nn_backend *be);

/* One step on crop: coords at stride 1 in canonical order (non-negative), 1 channel
 * of target values t = clamp(d / tau, -1, 1). sv_trainer_eval then sv_trainer_apply of
 * its gradient. Returns 0 or -1. */
int sv_trainer_step(sv_trainer *t, const sv_sparse *crop, sv_train_stats *st);

/* One Adam step with gradient grad (as many floats as sv_trainer_params has; its norm
 * grad_norm, for clipping): a step over several crops (their mean gradient). Returns 0. */
int sv_trainer_apply(sv_trainer *t, const float *grad, double grad_norm);

/* The Euclidean norm of n gradient values, summed in double in index order (the norm
 * sv_train_stats reports). */
double sv_train_grad_norm(const float *grad, size_t n);

/* With the parameters fixed, the decoder's part of a step's loss (MAE + bce_weight x BCE;
 * no rate term) on target crop from the decoder input z (nlat x width floats: the latents
 * times the inverse gains, at crop's coarsest level in canonical order), and its gradient
 * dz (nlat x width) with respect to z: latent refinement's step (refine.h). */
int sv_trainer_decoder_grad(sv_trainer *t, const sv_sparse *crop, const float *z, size_t nlat, float *dz,
                            sv_train_stats *st);

/* Sets the learning rate for the next steps. */
void sv_trainer_set_lr(sv_trainer *t, double lr);

/* The options in force. */
const sv_train_opts *sv_trainer_opts(const sv_trainer *t);

/* Replaces the options (validated; all take effect from the next step, the seed included).
 * Returns 0 or -1. */
int sv_trainer_set_opts(sv_trainer *t, const sv_train_opts *o);

/* Steps taken so far (restored by sv_trainer_load_state). */
uint64_t sv_trainer_steps(const sv_trainer *t);

/* The current model as it would ship: int8 weights with their scales (the fake-quantised
 * values the forward pass used), biases, entropy parameters, and exported CDF tables
 * (entropy_model.h). Returns 0 or -1. */
int sv_trainer_export(const sv_trainer *t, sv_snc_model *out);

/* Checkpoint: master weights (binary32), Adam moments (bfloat16), step count and options,
 * to one file (written atomically). The trainer's own moments are rounded to what the
 * file holds, so this run and one resumed from the file continue identically.
 * Returns 0 or -1. */
int sv_trainer_save_state(sv_trainer *t, const char *path);

/* Restores a checkpoint of sv_trainer_save_state into a trainer of the same
 * architecture (validated like any file we read). Returns 0 or -1. */
int sv_trainer_load_state(sv_trainer *t, const char *path);

/* Releases everything (NULL is fine). */
void sv_trainer_free(sv_trainer *t);

/* ---- internals exposed for tests (tests/test_train.c); not for production use ----
 * Parameters live in one float array: for every layer in sv_snc_layers() order its
 * weights ([taps][cin][cout]) then its biases, then the entropy parameters
 * ([width][SV_ENTROPY_PARAMS]), then the natural logs of the rate gains and of the
 * inverse gains ([nrates][width] each). */
enum {
    SV_TRAIN_DBG_NO_QUANT = 1,    /* forward uses the float master weights as they are */
    SV_TRAIN_DBG_FIXED_NOISE = 2, /* the same noise u at every step (that of step 0) */
    SV_TRAIN_DBG_KEEP_GT = 4      /* pruning keeps exactly the ground truth (no top-k) */
};
void sv_trainer_set_debug(sv_trainer *t, unsigned flags);

/* The rate noise u ~ U(-0.5, 0.5) added to the latents: count values of stream under
 * seed; step k uses stream k + 1 (stream 0 with SV_TRAIN_DBG_FIXED_NOISE). */
void sv_train_noise(uint64_t seed, uint64_t stream, float *u, size_t count);

/* Where the time of the steps goes, for `sirvdb train --profile`. With profiling on the
 * queue is drained at every switch between phases, so device time is charged to the phase
 * that queued it (and overlap between host and device work is lost). */
enum {
    SV_TRAIN_T_WEIGHTS,  /* fake quantisation and upload of the weights */
    SV_TRAIN_T_FORWARD,  /* forward kernels of encoder and decoder, activations' transfers */
    SV_TRAIN_T_MAPS,     /* sparse maps on the host: kernel, down, up, children */
    SV_TRAIN_T_HOST,     /* on the host: rate, labels, BCE, top-k, MAE */
    SV_TRAIN_T_BACKWARD, /* backward kernels */
    SV_TRAIN_T_UPDATE,   /* gradients back to the host, their norm, Adam */
    SV_TRAIN_T_COUNT
};
/* Turns profiling on (resetting the times) or off. */
void sv_trainer_set_profile(sv_trainer *t, int on);
/* Seconds spent per phase (SV_TRAIN_T_*) since profiling went on; *names their labels. */
const double *sv_trainer_profile(const sv_trainer *t, const char *const **names);

/* Loss and gradient of the current parameters on crop, without updating anything (the
 * gradient is left in sv_trainer_grads; stats as sv_trainer_step). Returns 0 or -1. */
int sv_trainer_eval(sv_trainer *t, const sv_sparse *crop, sv_train_stats *st);

/* The master parameters (writable; used by the next eval or step) and their count. */
float *sv_trainer_params(sv_trainer *t, size_t *n);

/* The gradient of the last eval or step (before clipping). */
const float *sv_trainer_grads(const sv_trainer *t);

#endif
