/* Latent refinement (refine.h). The decoder's loss and its gradient come from the
 * trainer's step with the parameters fixed (sv_trainer_decoder_grad, the same graph the
 * model was trained on), the rate and its marginal costs from the context coder itself
 * (sv_latent_costs, on the host: the latents are few); Adam moves the latents. The
 * factorized prior the model was trained with is no guide here: the context coder pays
 * for breaking runs of copies and zeros, which that prior does not see. */
#include "refine.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "clock.h"
#include "error.h"
#include "latent_coder.h"
#include "metrics.h"
#include "snc_train.h"

/* Gradient steps per effort. A step is a decoder forward and backward on the whole band,
 * about 1.5x a whole effort-0 compress; 32 steps and the count search keep effort 9 near
 * 60x effort 0's time (a CAD mesh at K = 128: 64 steps took 110x). On homer at K = 128,
 * 32 steps reach 1.19e-3 surface Chamfer-L1 at 4,139 bytes, 64 steps 1.09e-3 at 4,059
 * (effort 0: 1.83e-3 at 3,980). Adam at 0.1 with the noise for half the steps is stable;
 * 0.2 or a shorter noise phase diverged there (the kept latents were the encoder's). */
static const int effort_iters[SV_REFINE_MAX_EFFORT + 1] = {0, 0, 0, 4, 6, 8, 12, 16, 24, 32};
#define NOISE_SHARE 0.5   /* the first half of the steps relax the rounding to noise */
#define DEFAULT_LR 0.1    /* symbol units per step */
#define FINAL_LR_SHARE 0.1 /* the step decays (cosine) to this share of lr */
#define NOISE_SEED 0x51C0DEull
/* The kept-count search after refinement: effort 1's 3 candidates, each with and without
 * the face rule (homer K = 128, effort 9, before the face rule: surface Chamfer-L1 1.26e-3
 * without the search, 1.080e-3 at 1, 1.088e-3 at 2's 12 candidates). */
#define REFINE_COUNT_EFFORT 1

/* How the loss moves with the surface error: d ln loss / d ln error (text_on_cube at
 * K = 128, effort 3: loss -8.5% for surface Chamfer-L1 -20%). */
#define LOSS_PER_ERROR 0.5

/* measured: (1.36 GB - 0.19 GB of the effort-0 process) / 212,830 voxels = 5.5 KB, with room */
#define REFINE_BYTES_PER_VOXEL 6500.0
#define REFINE_BASE_BYTES (256.0 * 1048576.0)

double sv_refine_memory(size_t voxels) { return REFINE_BASE_BYTES + REFINE_BYTES_PER_VOXEL * (double)voxels; }

int sv_refine_iters(int effort)
{
    return effort >= 0 && effort <= SV_REFINE_MAX_EFFORT ? effort_iters[effort] : 0;
}

/* The gradient of distortion + scale x coded bits at latent x, the bits piecewise linear
 * between whole values (one up costs up, one down costs down, measured by the coder at
 * the rounded point r). Noise phase: the slope of the bits' mean over the noise, the well
 * of curvature up + down around r (not the slope at the noisy point, whose sign flips
 * with the noise: apple_pc at K = 128, effort 9: 2,058 bytes instead of 2,217 at the same
 * error; effort 3 on it and text_on_cube 1% fewer bytes). Rounded (x at r): the least
 * steep of the subgradient, 0 when neither move pays (a copy, a zero among zeros). */
static double coded_grad(double gd, double x, double r, double up, double down, double scale, int hard)
{
    if (!hard) return gd + scale * (up * (0.5 + (x - r)) - down * (0.5 - (x - r)));
    double g_up = gd + scale * up, g_down = -gd + scale * down; /* the loss's change per unit move */
    if (g_up < 0 && g_up <= g_down) return g_up;
    if (g_down < 0) return -g_down;
    return 0.0;
}

int sv_refine_latents(const sv_sir *sir, const sv_snc_model *m, const sv_nn_backend *be, double rate,
                      const sv_refine_opts *o, sv_sparse *v, sv_refine_stats *rs)
{
    sv_refine_stats local;
    if (!rs) rs = &local;
    memset(rs, 0, sizeof *rs);
    const int w = m->arch.width;
    if (v->c != w || v->n == 0) return sv_fail("refine: the latents do not fit the model");
    int iters = o->iters > 0 ? o->iters : sv_refine_iters(o->effort);
    double lambda = o->lambda > 0 ? o->lambda : SV_REFINE_LAMBDA, lr0 = o->lr > 0 ? o->lr : DEFAULT_LR;
    float igain[SV_SNC_MAX_WIDTH];
    if (sv_codec_gains(m, rate, NULL, igain)) return -1;
    const size_t n = v->n, count = n * (size_t)w;
    sv_sparse in = {0};
    sv_trainer *t = NULL;
    sv_train_opts to;
    sv_train_defaults(&to);
    to.lambda = 0.0, to.clip = 0.0;
    float *x = malloc(count * sizeof *x), *q = malloc(count * sizeof *q), *z = malloc(count * sizeof *z);
    float *dz = malloc(count * sizeof *dz), *dq = malloc(count * sizeof *dq), *best = malloc(count * sizeof *best);
    float *m1 = calloc(count, sizeof *m1), *m2 = calloc(count, sizeof *m2);
    float *up = malloc(count * sizeof *up), *down = malloc(count * sizeof *down);
    int32_t *sym = malloc(count * sizeof *sym);
    int rc = -1;
    if (!x || !q || !z || !dz || !dq || !best || !m1 || !m2 || !up || !down || !sym) {
        sv_fail("out of memory for refining %zu latents", n);
        goto done;
    }
    if (sv_codec_input(sir, &in) || sv_trainer_create(&t, m, &to, be)) goto done;
    memcpy(x, v->feats, count * sizeof *x);
    double rscale = lambda / (double)in.n;
    const int noise_steps = (int)(iters * NOISE_SHARE);
    double best_loss = INFINITY;
    for (int it = 0; it <= iters; it++) {
        /* step 0 measures the encoder's own rounded latents */
        int hard = it == 0 || it > noise_steps;
        if (hard) {
            for (size_t i = 0; i < count; i++) q[i] = (float)sv_codec_symbol(x[i]);
        } else {
            sv_train_noise(NOISE_SEED, (uint64_t)it, q, count);
            for (size_t i = 0; i < count; i++) q[i] += x[i];
        }
        for (size_t i = 0; i < count; i++) z[i] = q[i] * igain[i % (size_t)w];
        sv_train_stats st;
        if (sv_trainer_decoder_grad(t, &in, z, n, dz, &st)) goto done;
        double bits;
        for (size_t i = 0; i < count; i++) sym[i] = sv_codec_symbol(x[i]);
        if (sv_latent_costs(m, v->coords, sym, n, &bits, up, down)) goto done;
        if (it == 0 && o->slope > 0 && o->file_bits > 0) /* the curve's price of a bit, in this loss */
            rscale = LOSS_PER_ERROR * st.loss / (o->slope * o->file_bits);
        for (size_t i = 0; i < count; i++)
            dq[i] = (float)coded_grad((double)dz[i] * igain[i % (size_t)w], x[i], sym[i], up[i], down[i], rscale, hard);
        double loss = st.loss + rscale * bits;
        if (it == 0) rs->loss0 = loss, rs->bits0 = bits;
        if (hard && loss < best_loss) {
            best_loss = loss, rs->loss = loss, rs->bits = bits, rs->best_iter = it;
            memcpy(best, q, count * sizeof *best);
        }
        if (o->progress) o->progress(o->user, (double)(it + 1) / (double)(iters + 1));
        if (it == iters) break;
        /* Adam on x; the rounding's gradient passes straight through */
        double k = (double)it / (double)(iters > 1 ? iters - 1 : 1);
        double lr = lr0 * (FINAL_LR_SHARE + (1.0 - FINAL_LR_SHARE) * 0.5 * (1.0 + cos(3.14159265358979323846 * k)));
        double c1 = 1.0 - pow(0.9, it + 1), c2 = 1.0 - pow(0.999, it + 1);
        for (size_t i = 0; i < count; i++) {
            double g = dq[i];
            m1[i] = (float)(0.9 * m1[i] + 0.1 * g);
            m2[i] = (float)(0.999 * m2[i] + 0.001 * g * g);
            x[i] = (float)(x[i] - lr * (m1[i] / c1) / (sqrt(m2[i] / c2) + 1e-12));
        }
    }
    rs->iters = iters;
    memcpy(v->feats, best, count * sizeof *best);
    rc = 0;
done:
    sv_trainer_free(t);
    sv_sparse_free(&in);
    free(x), free(q), free(z), free(dz), free(dq), free(best), free(m1), free(m2), free(up), free(down), free(sym);
    return rc;
}

typedef struct refine_job {
    const sv_sir *sir;
    const sv_snc_model *m;
    const sv_nn_backend *be;
    double rate;
    const sv_refine_opts *o;
    sv_refine_stats *rs;
} refine_job;

static int refine_step(void *user, sv_sparse *v)
{
    refine_job *j = user;
    return sv_refine_latents(j->sir, j->m, j->be, j->rate, j->o, v, j->rs);
}

int sv_refine_encode(const sv_sir *sir, const sv_snc_model *m, const sv_nn_backend *be, double rate,
                     const sv_refine_opts *o, uint8_t **out, size_t *out_n, sv_codec_stats *st,
                     sv_refine_stats *rs)
{
    sv_refine_opts def = {0};
    if (!o) o = &def;
    if (rs) memset(rs, 0, sizeof *rs);
    *out = NULL, *out_n = 0;
    if (o->effort < 0 || o->effort > SV_REFINE_MAX_EFFORT)
        return sv_fail("effort %d outside 0..%d", o->effort, SV_REFINE_MAX_EFFORT);
    if (o->effort <= SV_CODEC_MAX_EFFORT)
        return sv_codec_encode_with(sir, m, be, rate, o->effort, o->max_memory, o->decode_memory, NULL, NULL, out, out_n, st);
    refine_job j = {sir, m, be, rate, o, rs};
    return sv_codec_encode_with(sir, m, be, rate, REFINE_COUNT_EFFORT, o->max_memory, o->decode_memory, refine_step, &j, out, out_n, st);
}

#define PRICE_STEP 0.25 /* K' = K x 1.25: a difference the error sees */
#define SLOPE_MIN 0.05  /* the error falls 20x faster than the bytes grow: bits nearly free */
#define SLOPE_MAX 20.0  /* the error no longer falls with K: bits nearly worthless */

int sv_refine_encode_priced(const sv_sir *sir, sv_refine_sir_fn sir_at, void *user, const sv_mesh *surface,
                            const sv_snc_model *m, const sv_nn_backend *be, double rate, const sv_refine_opts *o,
                            uint8_t **out, size_t *out_n, sv_codec_stats *st, sv_refine_stats *rs,
                            sv_refine_price *ps)
{
    sv_refine_price local;
    if (!ps) ps = &local;
    memset(ps, 0, sizeof *ps);
    *out = NULL, *out_n = 0;
    if (!o || o->effort <= SV_CODEC_MAX_EFFORT) return sv_refine_encode(sir, m, be, rate, o, out, out_n, st, rs);
    sv_eval_opts eo = sv_eval_defaults();
    sv_eval_ref *ref = sv_eval_ref_new(surface, &eo);
    sv_sir sir2 = {0};
    uint8_t *b0 = NULL, *b2 = NULL, *br = NULL;
    ps->res2 = ((int)(sir->res * (1.0 + PRICE_STEP)) + 7) / 8 * 8;
    if (ps->res2 > SV_RES_MAX) ps->res2 = (int)(sir->res / (1.0 + PRICE_STEP)) / 8 * 8; /* the point below */
    ps->err0 = ps->err2 = ps->err = INFINITY;
    int rc = ref ? 0 : -1;
    double t0 = sv_now();
    if (!rc) rc = sv_codec_encode_with(sir, m, be, rate, 0, o->max_memory, o->decode_memory, NULL, NULL, &b0, &ps->bytes0, NULL);
    if (!rc) rc = sv_codec_file_error(b0, ps->bytes0, "effort 0 at K", m, be, ref, &ps->err0);
    if (!rc) rc = sir_at(user, ps->res2, &sir2);
    if (!rc) rc = sv_codec_encode_with(&sir2, m, be, rate, 0, o->max_memory, o->decode_memory, NULL, NULL, &b2, &ps->bytes2, NULL);
    if (!rc) rc = sv_codec_file_error(b2, ps->bytes2, "effort 0 at K'", m, be, ref, &ps->err2);
    /* the same for K' below K; not positive or not finite: the error does not fall with K */
    double slope = rc ? SLOPE_MAX : log((double)ps->bytes2 / (double)ps->bytes0) / log(ps->err0 / ps->err2);
    if (!(slope > 0.0) || !isfinite(slope)) slope = SLOPE_MAX;
    ps->slope = slope < SLOPE_MIN ? SLOPE_MIN : slope > SLOPE_MAX ? SLOPE_MAX : slope;
    /* the row below at effort 0: below the tangent, fewer bytes for its error than the
     * rate asked needs along K, so refinement starts there (and is measured against it) */
    ps->rate = rate, ps->err_lo = INFINITY;
    size_t base_bytes = ps->bytes0;
    double base_err = ps->err0;
    if (!rc && o->lower_rate && rate > 0.0) {
        const double lo = ps->rate_lo = sv_snc_rate_below(rate);
        uint8_t *bl = NULL;
        rc = sv_codec_encode_with(sir, m, be, lo, 0, o->max_memory, o->decode_memory, NULL, NULL, &bl, &ps->bytes_lo, NULL);
        if (!rc) rc = sv_codec_file_error(bl, ps->bytes_lo, "effort 0 at K, the rate below", m, be, ref, &ps->err_lo);
        if (!rc && log((double)ps->bytes_lo / (double)ps->bytes0) < ps->slope * log(ps->err0 / ps->err_lo))
            rate = ps->rate = lo, base_bytes = ps->bytes_lo, base_err = ps->err_lo;
        free(bl);
    }
    sv_refine_opts po = *o;
    po.slope = ps->slope, po.file_bits = 8.0 * (double)base_bytes;
    ps->price_s = sv_now() - t0;
    if (!rc) rc = sv_refine_encode(sir, m, be, rate, &po, &br, &ps->bytes, st, rs);
    double t1 = sv_now();
    if (!rc) rc = sv_codec_file_error(br, ps->bytes, "the refined file", m, be, ref, &ps->err);
    ps->check_s = sv_now() - t1;
    /* below the tangent through the point it started from: ln(bytes / base) < slope x ln(base err / err) */
    ps->kept = !rc && log((double)ps->bytes / (double)base_bytes) < ps->slope * log(base_err / ps->err);
    if (!rc && ps->kept) *out = br, *out_n = ps->bytes, br = NULL;
    else if (!rc) rc = sv_codec_encode_with(sir, m, be, rate, SV_REFINE_FALLBACK_EFFORT, o->max_memory, o->decode_memory, NULL, NULL, out, out_n, st);
    free(b0), free(b2), free(br);
    sv_sir_free(&sir2);
    sv_eval_ref_free(ref);
    return rc;
}
