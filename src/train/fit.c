/* Decoder fitting (fit.h) on the trainer (snc_train.h): each step is the trainer's loss and
 * gradient on one frame, with every gradient outside the decoder zeroed (Adam then leaves
 * those parameters exactly as they are) and the L1 pull added; the master weights are then
 * rounded onto the shipped model's own int8 grid, so a weight that moved less than half a
 * step costs a zero in the update. */
#include "fit.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "codec.h"
#include "decoder_update.h"
#include "error.h"
#include "snc_train.h"

void sv_fit_defaults(sv_fit_opts *o, uint32_t nframes)
{
    long s = 2L * (long)nframes;
    o->steps = (int)(s < 24 ? 24 : s > 240 ? 240 : s);
    /* homer bent over 6 frames at K = 128, 24 steps at lr 5e-4: l1 1e-5 changed 288
     * values (242 bytes, surface Chamfer-L1 -5%), 5e-7 2,481 (2.4 KB, -10%), 0 115,721
     * (63 KB, -13%); a longer sequence shares the update over more frames, so the pull
     * weakens with the frame count */
    o->lr = 5e-4;
    o->l1 = 3e-6 / (double)(nframes ? nframes : 1);
    o->frame_bytes = 0;
    o->check_frames = 3;
    o->check_error = NULL;
    o->check_user = NULL;
    o->seed = 1;
    o->progress = NULL;
    o->user = NULL;
}

/* splitmix64: the frame order's randomness (seeded, the same on every machine) */
static uint64_t mix(uint64_t *s)
{
    uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

/* dst = delta with the weight changes of fewer than thr steps dropped (biases all kept). */
static void drop_small(const sv_snc_model *m, const int32_t *delta, int thr, int32_t *dst)
{
    size_t i = 0;
    for (size_t l = sv_update_first_layer(m); l < m->nlayers; l++) {
        size_t nw = sv_layer_weights(&m->layers[l].desc), nb = (size_t)m->layers[l].desc.cout;
        for (size_t k = 0; k < nw; k++, i++) dst[i] = abs(delta[i]) >= thr ? delta[i] : 0;
        for (size_t k = 0; k < nb; k++, i++) dst[i] = delta[i];
    }
}

/* Sets the trainer's decoder parameters (from index lo) to m's plus delta (NULL: m's). */
static void set_decoder(float *p, size_t lo, const sv_snc_model *m, const int32_t *delta)
{
    size_t at = lo, i = 0;
    for (size_t l = sv_update_first_layer(m); l < m->nlayers; l++) {
        const sv_snc_layer *L = &m->layers[l];
        size_t nw = sv_layer_weights(&L->desc), nb = (size_t)L->desc.cout;
        for (size_t k = 0; k < nw; k++, at++, i++) p[at] = (float)(L->q[k] + (delta ? delta[i] : 0)) * L->scale;
        for (size_t k = 0; k < nb; k++, at++, i++)
            p[at] = L->b[k] + (delta ? (float)delta[i] * ldexpf(1.0f, -SV_UPDATE_BIAS_BITS) : 0.0f);
    }
}

/* The check frames: ncheck evenly spaced ones of nframes. */
static uint32_t check_index(uint32_t nframes, int ncheck, int c)
{
    return (uint32_t)(((uint64_t)(2 * c + 1) * nframes) / (2u * (uint64_t)ncheck));
}

/* The decoder's mean loss over the check frames with the trainer's current parameters. */
static int check_loss(sv_trainer *t, uint32_t nframes, sv_fit_frame_fn frame, void *user, int ncheck, double bce_w,
                      double *loss)
{
    double sum = 0;
    for (int c = 0; c < ncheck; c++) {
        sv_sir sir = {0};
        sv_sparse crop = {0};
        sv_train_stats ts;
        int rc = frame(user, check_index(nframes, ncheck, c), &sir);
        if (!rc) rc = sv_codec_input(&sir, &crop);
        sv_sir_free(&sir);
        if (!rc) rc = sv_trainer_eval(t, &crop, &ts);
        sv_sparse_free(&crop);
        if (rc) return -1;
        sum += ts.mae + bce_w * ts.bce;
    }
    *loss = sum / ncheck;
    return 0;
}

/* A candidate's measure on the check frames: o->check_error's decoded error with update u
 * (NULL: the shipped decoder), else the training loss with the trainer's parameters. */
static int check_measure(sv_trainer *t, uint32_t nframes, sv_fit_frame_fn frame, void *user, const sv_fit_opts *o,
                         int ncheck, const uint8_t *u, size_t un, double *v)
{
    if (!o->check_error)
        return check_loss(t, nframes, frame, user, ncheck, sv_trainer_opts(t)->bce_weight, v);
    uint32_t idx[64];
    if (ncheck > 64) ncheck = 64;
    for (int c = 0; c < ncheck; c++) idx[c] = check_index(nframes, ncheck, c);
    return o->check_error(o->check_user, u, un, idx, ncheck, v);
}

/* What a candidate saves at equal error, net of its bytes un, from the shipped decoder's
 * measure v0 and its own v (a decode that finds no surface measures INFINITY). */
static double candidate_gain(const sv_fit_opts *o, double v0, double v, size_t un)
{
    if (!isfinite(v)) return -INFINITY;
    if (!isfinite(v0)) return INFINITY;
    return o->frame_bytes * SV_FIT_RD_SLOPE * log(v0 / v) - (double)un;
}

/* The update to send: with frame bytes, the candidate (weight steps of at least 1, 2, 4)
 * that saves most bytes at equal error, net of its own size, or none; else all of it. */
static int choose_update(sv_trainer *t, const sv_snc_model *m, size_t lo, int32_t *delta, size_t n, uint32_t nframes,
                         sv_fit_frame_fn frame, void *user, const sv_fit_opts *o, uint8_t **out, size_t *out_n,
                         sv_fit_stats *st)
{
    float *p = sv_trainer_params(t, NULL);
    static const int thr[] = {1, 2, 4};
    int best = o->frame_bytes > 0 ? -1 : 0; /* index into thr; -1: no update */
    int32_t *dc = malloc(n * sizeof *dc);
    if (!dc) return sv_fail("out of memory");
    int rc = 0;
    if (o->frame_bytes > 0) {
        int ncheck = o->check_frames < 1 ? 1 : o->check_frames > (int)nframes ? (int)nframes : o->check_frames;
        set_decoder(p, lo, m, NULL);
        rc = check_measure(t, nframes, frame, user, o, ncheck, NULL, 0, &st->loss_shipped);
        st->loss_sent = st->loss_shipped;
        double best_gain = 0;
        for (int c = 0; c < (int)(sizeof thr / sizeof *thr) && !rc; c++) {
            uint8_t *u;
            size_t un;
            double v;
            drop_small(m, delta, thr[c], dc);
            set_decoder(p, lo, m, dc);
            if ((rc = sv_update_pack(m, dc, n, &u, &un))) break;
            rc = check_measure(t, nframes, frame, user, o, ncheck, u, un, &v);
            free(u);
            if (rc) break;
            double gain = candidate_gain(o, st->loss_shipped, v, un);
            if (gain > best_gain) best_gain = gain, best = c, st->loss_sent = v;
        }
    }
    if (!rc && best >= 0) {
        st->threshold = thr[best];
        drop_small(m, delta, thr[best], dc);
        size_t i = 0;
        for (size_t l = sv_update_first_layer(m); l < m->nlayers; l++) {
            size_t nw = sv_layer_weights(&m->layers[l].desc), nb = (size_t)m->layers[l].desc.cout;
            for (size_t k = 0; k < nw; k++, i++) st->changed_weights += dc[i] != 0;
            for (size_t k = 0; k < nb; k++, i++) st->changed_biases += dc[i] != 0;
        }
        rc = sv_update_pack(m, dc, n, out, out_n);
    }
    free(dc);
    return rc;
}

int sv_fit_decoder(const sv_snc_model *m, const sv_nn_backend *be, double rate, uint32_t nframes,
                   sv_fit_frame_fn frame, void *user, const sv_fit_opts *o, uint8_t **out, size_t *out_n,
                   sv_fit_stats *st)
{
    *out = NULL, *out_n = 0;
    sv_fit_stats local;
    if (!st) st = &local;
    memset(st, 0, sizeof *st);
    if (nframes < 1 || o->steps < 1) return sv_fail("fit: nothing to fit");
    sv_train_opts to;
    sv_train_defaults(&to);
    to.lambda = 0.0; /* the latents are the shipped encoder's: their rate does not move */
    to.lr = o->lr;
    to.seed = o->seed;
    to.rate = m->nrates > 0 ? (int)lround(fmin(fmax(rate, 0.0), m->nrates - 1)) : 0;
    sv_trainer *t;
    if (sv_trainer_create(&t, m, &to, be)) return -1;
    size_t np;
    float *p = sv_trainer_params(t, &np);
    /* the decoder's parameters: from its first layer's weights to the entropy parameters */
    size_t first = sv_update_first_layer(m), lo = 0, hi = 0;
    for (size_t l = 0; l < m->nlayers; l++) {
        size_t n = sv_layer_weights(&m->layers[l].desc) + (size_t)m->layers[l].desc.cout;
        if (l < first) lo += n;
        hi += n;
    }
    float *g = malloc(np * sizeof *g), *p0 = malloc(np * sizeof *p0), *step = malloc(np * sizeof *step);
    uint32_t *order = malloc(nframes * sizeof *order);
    int32_t *delta = malloc((hi - lo) * sizeof *delta);
    int rc = 0;
    if (!g || !p0 || !step || !order || !delta) rc = sv_fail("out of memory fitting the decoder");
    if (!rc) {
        memcpy(p0, p, np * sizeof *p0);
        /* each parameter's quantum: the layer's weight scale, or the bias step */
        size_t at = 0;
        for (size_t l = 0; l < m->nlayers; l++) {
            size_t nw = sv_layer_weights(&m->layers[l].desc), nb = (size_t)m->layers[l].desc.cout;
            for (size_t k = 0; k < nw; k++) step[at++] = m->layers[l].scale;
            for (size_t k = 0; k < nb; k++) step[at++] = ldexpf(1.0f, -SV_UPDATE_BIAS_BITS);
        }
        for (size_t i = at; i < np; i++) step[i] = 1.0f;
    }
    uint64_t rs = o->seed ^ 0x5EEDF17ull;
    for (int s = 0; s < o->steps && !rc; s++) {
        uint32_t pos = (uint32_t)(s % (int)nframes);
        if (pos == 0) { /* a new pass over the frames, in a new order (Fisher-Yates) */
            for (uint32_t i = 0; i < nframes; i++) order[i] = i;
            for (uint32_t i = nframes - 1; i > 0; i--) {
                uint32_t j = (uint32_t)(mix(&rs) % (i + 1));
                uint32_t x = order[i];
                order[i] = order[j], order[j] = x;
            }
        }
        sv_sir sir = {0};
        sv_sparse crop = {0};
        sv_train_stats ts;
        if ((rc = frame(user, order[pos], &sir))) break;
        rc = sv_codec_input(&sir, &crop);
        sv_sir_free(&sir);
        if (!rc) rc = sv_trainer_eval(t, &crop, &ts);
        sv_sparse_free(&crop);
        if (rc) break;
        const float *gr = sv_trainer_grads(t);
        for (size_t i = 0; i < np; i++) {
            if (i < lo || i >= hi) {
                g[i] = 0.0f; /* the encoder, the entropy model and the gains stay as shipped */
                continue;
            }
            float d = p[i] - p0[i];
            g[i] = gr[i] + (d > 0 ? 1.0f : d < 0 ? -1.0f : 0.0f) * (float)(o->l1 / step[i]);
        }
        double decoder_loss = ts.mae + to.bce_weight * ts.bce;
        if (s == 0) st->loss_first = decoder_loss;
        st->loss_last = decoder_loss;
        sv_trainer_apply(t, g, sv_train_grad_norm(g, np));
        if (o->progress) o->progress(o->user, s + 1, o->steps, decoder_loss);
    }
    if (!rc) { /* round onto the shipped grids */
        size_t at = lo, i = 0;
        for (size_t l = first; l < m->nlayers; l++) {
            const sv_snc_layer *L = &m->layers[l];
            size_t nw = sv_layer_weights(&L->desc), nb = (size_t)L->desc.cout;
            for (size_t k = 0; k < nw; k++, at++, i++) {
                long q = lrintf(p[at] / L->scale);
                q = q < -127 ? -127 : q > 127 ? 127 : q;
                delta[i] = (int32_t)(q - L->q[k]);
            }
            for (size_t k = 0; k < nb; k++, at++, i++) {
                double d = ldexp((double)p[at] - (double)L->b[k], SV_UPDATE_BIAS_BITS);
                d = fmin(fmax(d, -SV_UPDATE_MAX_BIAS_STEPS), SV_UPDATE_MAX_BIAS_STEPS);
                delta[i] = (int32_t)lrint(d);
            }
        }
        st->values = i;
        rc = choose_update(t, m, lo, delta, i, nframes, frame, user, o, out, out_n, st);
    }
    free(g), free(p0), free(step), free(order), free(delta);
    sv_trainer_free(t);
    return rc;
}
