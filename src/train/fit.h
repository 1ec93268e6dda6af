/* Fitting the decoder to a sequence (paper 4.2; sirvdb compress --fit-decoder): the
 * decoder's parameters are fine-tuned on the sequence's frames (the encoder, the entropy
 * model and the rate gains stay as shipped, so every frame's latents and their coding are
 * the shipped model's), with an L1 pull towards the shipped weights standing in for the
 * update's rate; the result is a decoder update (decoder_update.h) sent once for all
 * frames. Frames come one at a time from a callback, so memory holds one frame. */
#ifndef SIRVDB_FIT_H
#define SIRVDB_FIT_H

#include <stddef.h>
#include <stdint.h>

#include "nn_backend.h"
#include "sir.h"
#include "snc_model.h"

/* Frame index (0..nframes - 1) as a SIR on the sequence's grid, into *out (the fitter
 * frees it). Returns 0 or -1. */
typedef int (*sv_fit_frame_fn)(void *user, uint32_t index, sv_sir *out);

typedef struct sv_fit_opts {
    int steps;     /* gradient steps, each on one whole frame (frames in a seeded order) */
    double lr;     /* Adam's learning rate */
    double l1;     /* weight of the L1 pull towards the shipped decoder, per weight step */
    double frame_bytes; /* the frames' coded bytes (> 0: the update is chosen for the least
                           total at equal error, perhaps none; 0: every change is sent) */
    int check_frames;   /* frames the candidate updates are compared on (evenly spaced) */
    /* NULL: candidates are compared on the check frames' training loss; else by the error
     * this measures: the mean decoded surface error of frames idx[0..n-1] with the shipped
     * decoder changed by update (update_n bytes; NULL: unchanged). Returns 0 or -1. */
    int (*check_error)(void *user, const uint8_t *update, size_t update_n, const uint32_t *idx, int n, double *err);
    void *check_user;
    uint64_t seed;
    void (*progress)(void *user, int step, int steps, double loss); /* NULL: quiet */
    void *user;
} sv_fit_opts;

/* Defaults for nframes frames: 2 steps a frame within [24, 240], lr 5e-4, l1 3e-6 / nframes,
 * no frame bytes (every change sent), 3 check frames compared on the loss, seed 1. */
void sv_fit_defaults(sv_fit_opts *o, uint32_t nframes);

/* The bytes a relative change of the loss is worth: the codec's files grow about as
 * error^-1.4 along K (lion bent, 24 frames, K 96 -> 128: 1.70x the bytes for 0.687x the
 * surface Chamfer-L1), so a decoder that cuts the error by a factor r saves about
 * frame_bytes x 1.4 ln(1/r) at equal error. */
#define SV_FIT_RD_SLOPE 1.4

typedef struct sv_fit_stats {
    double loss_first, loss_last; /* the decoder's loss (MAE + BCE term) on the first and the last step */
    double loss_shipped, loss_sent; /* on the check frames: the shipped decoder, the one sent
                                       (with check_error: their decoded surface error) */
    int threshold;                /* the update sends weight changes of at least this many steps (0: none sent) */
    size_t changed_weights, changed_biases; /* non-zero changes in the update */
    size_t values;                /* all values the update holds */
} sv_fit_stats;

/* Fits m's decoder at rate position rate (its nearest row) to nframes frames on be (with
 * backward ops) and codes the result as a malloc'd decoder update *out (*out_n bytes).
 * With o->frame_bytes, the changes of at least 1, 2 or 4 steps (and every bias
 * change) are candidates, each measured on the check frames, and the one that saves most
 * bytes at equal error net of its own size is sent; none that saves any: *out NULL, *out_n
 * 0. st may be NULL. Returns 0 or -1. */
int sv_fit_decoder(const sv_snc_model *m, const sv_nn_backend *be, double rate, uint32_t nframes,
                   sv_fit_frame_fn frame, void *user, const sv_fit_opts *o, uint8_t **out, size_t *out_n,
                   sv_fit_stats *st);

#endif
