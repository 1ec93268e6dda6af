/* Training the SNC network (snc_train.h). The training forward runs the network's layers
 * (snc_graph.h, the same layout inference runs) on the backend in tape mode, recording
 * every op with the activations its backward needs; the backward walks the tape in
 * reverse on the backend's backward ops. Host work: the rate and its gradient (the
 * latents are few), the occupancy BCE and top-k (logits are one float per candidate), the
 * MAE, gradient clipping and Adam. */
#include "snc_train.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "bytes.h"
#include "checksum.h"
#include "clock.h"
#include "entropy_model.h"
#include "error.h"
#include "nn_ref.h"
#include "parallel.h"
#include "path_util.h"
#include "snc_arch.h"
#include "snc_graph.h"

#define LN2 0.69314718055994530942

void sv_train_defaults(sv_train_opts *o)
{
    *o = (sv_train_opts){.lambda = 0.01, .lr = 1e-4, .bce_weight = 0.01, .clip = 1.0, .seed = 1, .rate = 0};
}

/* The reference adds lambda_kb * (bits of the whole mesh) / 8192 to a mean MAE: per input
 * voxel of a band of N voxels that is lambda_kb * N / 8192. */
#define REF_BITS_UNIT 8192.0
double sv_train_lambda_voxel(double lambda_kb, size_t band_voxels)
{
    return lambda_kb * (double)band_voxels / REF_BITS_UNIT;
}

#define MAX_LEVELS (SV_SNC_MAX_STAGES + 1)

struct sv_trainer {
    sv_train_opts o;
    const sv_nn_backend *be;
    sv_snc_arch arch;
    size_t nlayers, dec_start;
    sv_layer_desc *desc;
    size_t *off_w, *off_b, ent_off, gain_off, nparams;
    int nrates;
    float *p, *g, *m, *v; /* masters, gradient, Adam moments */
    float *wq;            /* the forward's weights (fake-quantised) */
    sv_nn_mem **dw, **db, **gw, **gb; /* per layer: weights, biases, their gradients */
    int *layer_done;
    uint64_t steps;
    unsigned debug;
    sv_graph net; /* the network's layers, in tape mode (snc_graph.h) */

    int prof_on, prof_phase; /* phase SV_TRAIN_T_COUNT: outside the trainer */
    double prof_t, prof[SV_TRAIN_T_COUNT + 1];
};

/* Profiling: charges the time since the last switch to the current phase, then enters
 * phase next (after draining the queue, so that kernels count where they were queued). */
static void phase(sv_trainer *t, int next)
{
    if (!t->prof_on) return;
    t->be->finish(t->be->ctx);
    double n = sv_now();
    t->prof[t->prof_phase] += n - t->prof_t;
    t->prof_t = n, t->prof_phase = next;
}

void sv_trainer_set_profile(sv_trainer *t, int on)
{
    t->prof_on = on;
    memset(t->prof, 0, sizeof t->prof);
    t->prof_phase = SV_TRAIN_T_COUNT, t->prof_t = sv_now();
}

const double *sv_trainer_profile(const sv_trainer *t, const char *const **names)
{
    static const char *const label[SV_TRAIN_T_COUNT] = {
        "weights: quantise + upload", "forward kernels", "sparse maps (host)",
        "rate, labels, BCE, top-k, MAE (host)", "backward kernels", "gradients back + Adam"};
    if (names) *names = label;
    return t->prof;
}

/* the graph's host map building counts as the maps phase */
static void maps_phase(void *user, int begin)
{
    sv_trainer *t = user;
    phase(t, begin ? SV_TRAIN_T_MAPS : SV_TRAIN_T_FORWARD);
}

#define BE t->be
#define CTX t->be->ctx
#define NET (&t->net)

/* the occupancy BCE's (stable forms) */
static double softplus(double x) { return fmax(x, 0.0) + log1p(exp(-fabs(x))); }
static double sigmoid(double x) { return x >= 0 ? 1.0 / (1.0 + exp(-x)) : exp(x) / (1.0 + exp(x)); }

/* ---- noise ---- */

static uint64_t splitmix(uint64_t *s)
{
    uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

void sv_train_noise(uint64_t seed, uint64_t stream, float *u, size_t count)
{
    uint64_t rs = seed * 0xD1B54A32D192ED03ull ^ stream * 0x9E3779B97F4A7C15ull;
    for (size_t i = 0; i < count; i++) u[i] = (float)(((double)(splitmix(&rs) >> 40) + 0.5) / 16777216.0 - 0.5);
}

/* ---- create / free ---- */

static size_t layer_weights(const sv_layer_desc *d) { return sv_layer_weights(d); }

void sv_trainer_free(sv_trainer *t)
{
    if (!t) return;
    if (t->be) t->be->finish(t->be->ctx);
    for (size_t i = 0; t->be && i < t->nlayers; i++) {
        if (t->dw && t->dw[i]) t->be->release(t->be->ctx, t->dw[i]);
        if (t->db && t->db[i]) t->be->release(t->be->ctx, t->db[i]);
        if (t->gw && t->gw[i]) t->be->release(t->be->ctx, t->gw[i]);
        if (t->gb && t->gb[i]) t->be->release(t->be->ctx, t->gb[i]);
    }
    sv_graph_free(&t->net);
    free(t->dw), free(t->db), free(t->gw), free(t->gb);
    free(t->layer_done);
    free(t->desc), free(t->off_w), free(t->off_b);
    free(t->p), free(t->g), free(t->m), free(t->v), free(t->wq);
    free(t);
}

static int opts_ok(const sv_train_opts *o)
{
    if (o->rate < 0 || o->rate >= SV_SNC_MAX_RATES) return sv_fail("train: rate row %d out of range", o->rate);
    if (!(isfinite(o->lambda) && o->lambda >= 0.0)) return sv_fail("train: lambda must be finite and >= 0");
    if (!(isfinite(o->lr) && o->lr >= 0.0)) return sv_fail("train: lr must be finite and >= 0");
    if (!(isfinite(o->bce_weight) && o->bce_weight >= 0.0))
        return sv_fail("train: bce_weight must be finite and >= 0");
    if (!(isfinite(o->clip) && o->clip >= 0.0)) return sv_fail("train: clip must be finite and >= 0");
    return 0;
}

/* Whether be has every op the training step calls. */
static int backend_trains(const sv_nn_backend *be)
{
    return be->alloc && be->release && be->write_async && be->read && be->read_async && be->finish && be->lin &&
           be->relu && be->add && be->sconv3 && be->down && be->up && be->bias_bwd && be->relu_bwd &&
           be->lin_bwd_data && be->lin_bwd_weight && be->sconv3_bwd_data && be->sconv3_bwd_weight &&
           be->down_bwd_data && be->down_bwd_weight && be->up_bwd_data && be->up_bwd_weight;
}

int sv_trainer_create(sv_trainer **out, const sv_snc_model *init, const sv_train_opts *o,
                      const sv_nn_backend *be)
{
    *out = NULL;
    if (!init || !init->layers || !init->entropy || !o || !be) return sv_fail("train: bad arguments");
    if (!backend_trains(be)) return sv_fail("train: the %s backend has no backward ops", be->name);
    if (opts_ok(o)) return -1;
    const sv_snc_arch *a = &init->arch;
    if (a->width < 1 || a->width > SV_SNC_MAX_WIDTH || a->res_units < 0 || a->res_units > 64 || a->stages < 1 ||
        a->stages > MAX_LEVELS - 1)
        return sv_fail("train: unsupported architecture");
    sv_trainer *t = calloc(1, sizeof *t);
    if (!t) return sv_fail("out of memory");
    t->o = *o, t->be = be, t->arch = *a;
    t->nlayers = sv_snc_layers(a, NULL, 0);
    size_t L = t->nlayers;
    t->desc = malloc(L * sizeof *t->desc);
    t->off_w = malloc(L * sizeof *t->off_w);
    t->off_b = malloc(L * sizeof *t->off_b);
    t->dw = calloc(L, sizeof *t->dw), t->db = calloc(L, sizeof *t->db);
    t->gw = calloc(L, sizeof *t->gw), t->gb = calloc(L, sizeof *t->gb);
    t->layer_done = calloc(L, sizeof *t->layer_done);
    if (!t->desc || !t->off_w || !t->off_b || !t->dw || !t->db || !t->gw || !t->gb || !t->layer_done) {
        sv_trainer_free(t);
        return sv_fail("out of memory");
    }
    sv_snc_layers(a, t->desc, L);
    if (init->nlayers != L) {
        sv_trainer_free(t);
        return sv_fail("train: the initial model has %zu layers, its architecture %zu", init->nlayers, L);
    }
    size_t off = 0;
    t->dec_start = L;
    for (size_t i = 0; i < L; i++) {
        const sv_layer_desc *d = &init->layers[i].desc;
        if (d->kind != t->desc[i].kind || d->cin != t->desc[i].cin || d->cout != t->desc[i].cout ||
            !init->layers[i].w || !init->layers[i].b) {
            sv_trainer_free(t);
            return sv_fail("train: initial model layer %zu (%s) does not match the architecture", i,
                           t->desc[i].name);
        }
        if (t->dec_start == L && strncmp(t->desc[i].name, "dec.", 4) == 0) t->dec_start = i;
        t->off_w[i] = off, off += layer_weights(d);
        t->off_b[i] = off, off += (size_t)d->cout;
    }
    t->ent_off = off;
    t->gain_off = off + (size_t)a->width * SV_ENTROPY_PARAMS;
    t->nrates = init->nrates;
    if (init->nrates < 0 || init->nrates > SV_SNC_MAX_RATES || (init->nrates && (!init->gain || !init->igain))) {
        sv_trainer_free(t);
        return sv_fail("train: the initial model's rate gains are inconsistent");
    }
    t->nparams = t->gain_off + 2 * (size_t)init->nrates * (size_t)a->width;
    if (o->rate >= (t->nrates > 0 ? t->nrates : 1)) {
        sv_trainer_free(t);
        return sv_fail("train: rate row %d, the model has %d", o->rate, t->nrates);
    }
    size_t np = t->nparams;
    t->p = malloc(np * sizeof *t->p), t->g = calloc(np, sizeof *t->g);
    t->m = calloc(np, sizeof *t->m), t->v = calloc(np, sizeof *t->v);
    t->wq = malloc(np * sizeof *t->wq);
    if (!t->p || !t->g || !t->m || !t->v || !t->wq) {
        sv_trainer_free(t);
        return sv_fail("out of memory");
    }
    for (size_t i = 0; i < L; i++) {
        const sv_snc_layer *l = &init->layers[i];
        memcpy(t->p + t->off_w[i], l->w, layer_weights(&l->desc) * sizeof(float));
        memcpy(t->p + t->off_b[i], l->b, (size_t)l->desc.cout * sizeof(float));
    }
    memcpy(t->p + t->ent_off, init->entropy, (size_t)a->width * SV_ENTROPY_PARAMS * sizeof(float));
    size_t ng = (size_t)init->nrates * (size_t)a->width;
    for (size_t i = 0; i < ng; i++) { /* log domain: gains stay positive */
        t->p[t->gain_off + i] = logf(init->gain[i]);
        t->p[t->gain_off + ng + i] = logf(init->igain[i]);
    }
    for (size_t i = 0; i < np; i++)
        if (!isfinite(t->p[i])) {
            sv_trainer_free(t);
            return sv_fail("train: the initial model has a non-finite parameter");
        }
    if (sv_graph_init(&t->net, be, a, 1)) {
        sv_trainer_free(t);
        return -1;
    }
    t->net.w = t->dw, t->net.b = t->db, t->net.gw = t->gw, t->net.gb = t->gb;
    t->net.layer_done = t->layer_done;
    t->net.on_maps = maps_phase, t->net.user = t;
    for (size_t i = 0; i < L; i++) {
        size_t nw = layer_weights(&t->desc[i]) * sizeof(float), nb = (size_t)t->desc[i].cout * sizeof(float);
        if (!(t->dw[i] = be->alloc(be->ctx, nw)) || !(t->db[i] = be->alloc(be->ctx, nb)) ||
            !(t->gw[i] = be->alloc(be->ctx, nw)) || !(t->gb[i] = be->alloc(be->ctx, nb))) {
            sv_trainer_free(t);
            return -1;
        }
    }
    *out = t;
    return 0;
}

void sv_trainer_set_lr(sv_trainer *t, double lr) { t->o.lr = lr; }
uint64_t sv_trainer_steps(const sv_trainer *t) { return t->steps; }
int sv_trainer_set_opts(sv_trainer *t, const sv_train_opts *o)
{
    if (opts_ok(o)) return -1;
    if (o->rate >= (t->nrates > 0 ? t->nrates : 1))
        return sv_fail("train: rate row %d, the model has %d", o->rate, t->nrates);
    t->o = *o;
    return 0;
}
void sv_trainer_set_debug(sv_trainer *t, unsigned flags) { t->debug = flags; }
const sv_train_opts *sv_trainer_opts(const sv_trainer *t) { return &t->o; }
float *sv_trainer_params(sv_trainer *t, size_t *n)
{
    if (n) *n = t->nparams;
    return t->p;
}
const float *sv_trainer_grads(const sv_trainer *t) { return t->g; }

/* ---- one forward + backward ---- */

/* idx[i] = the row of gt equal to cand[i], or -1 (both canonical). */
static void match(const int32_t *cand, size_t n, const int32_t *gt, size_t ngt, int32_t *idx)
{
    size_t j = 0;
    for (size_t i = 0; i < n; i++) {
        while (j < ngt && sv_coord_cmp(gt + 3 * j, cand + 3 * i) < 0) j++;
        idx[i] = j < ngt && sv_coord_cmp(gt + 3 * j, cand + 3 * i) == 0 ? (int32_t)j : -1;
    }
}


static int check_crop(const sv_sparse *c)
{
    if (!c || c->n == 0 || c->c != 1 || !c->coords || !c->feats)
        return sv_fail("train: the crop needs at least one voxel of 1 channel");
    if (c->n > (size_t)INT32_MAX / 64) return sv_fail("train: crop too large (%zu voxels)", c->n);
    for (size_t i = 0; i < c->n; i++) {
        const int32_t *p = c->coords + 3 * i;
        for (int k = 0; k < 3; k++)
            if (p[k] < 0 || p[k] >= (1 << 29)) return sv_fail("train: crop coordinate out of range");
        if (i && sv_coord_cmp(p - 3, p) >= 0) return sv_fail("train: crop coordinates are not in canonical order");
        if (!isfinite(c->feats[i])) return sv_fail("train: crop value %zu is not finite", i);
    }
    return 0;
}

/* What the parts of one step hand each other. */
typedef struct step {
    const sv_sparse *crop;
    int32_t *lv[MAX_LEVELS]; /* the true voxels per stride 2^s (lv[0] borrowed from the crop) */
    size_t lvn[MAX_LEVELS];
    int enc_out, dec_in, out; /* tensors: the latents y, the decoder's input, t_hat */
    size_t enc_ops, nlat;     /* the encoder's ops on the tape; latents */
    float *y0, *yt, *dyr;     /* y, y g + u, d rate / d(y g + u) */
    const float *zin;         /* the decoder's input */
    float gain[SV_SNC_MAX_WIDTH], igain[SV_SNC_MAX_WIDTH];
    int logit[MAX_LEVELS];      /* per level: the logits' tensor, d loss / d logit, candidates */
    float *dlog[MAX_LEVELS];
    size_t ncand[MAX_LEVELS];
    double bce_level[MAX_LEVELS]; /* each level's mean BCE */
    const int32_t *label0, *kept0; /* finest level: candidates' true rows, the kept rows */
    size_t nkept0;
} step;

/* The forward's weights: fake-quantised per tensor (biases as they are), queued. */
static int upload_weights(sv_trainer *t)
{
    phase(t, SV_TRAIN_T_WEIGHTS);
    for (size_t i = 0; i < t->nlayers; i++) {
        size_t nw = layer_weights(&t->desc[i]);
        if (t->debug & SV_TRAIN_DBG_NO_QUANT) memcpy(t->wq + t->off_w[i], t->p + t->off_w[i], nw * sizeof(float));
        else sv_snc_quantise(t->p + t->off_w[i], nw, t->wq + t->off_w[i], NULL);
        memcpy(t->wq + t->off_b[i], t->p + t->off_b[i], (size_t)t->desc[i].cout * sizeof(float));
        if (BE->write_async(CTX, t->dw[i], t->wq + t->off_w[i], nw * sizeof(float)) ||
            BE->write_async(CTX, t->db[i], t->wq + t->off_b[i], (size_t)t->desc[i].cout * sizeof(float)))
            return -1;
    }
    return 0;
}

static int encode(sv_trainer *t, step *s)
{
    sv_graph *g = NET;
    phase(t, SV_TRAIN_T_FORWARD);
    size_t n = s->crop->n;
    float *in = sv_graph_keep_host(NET, malloc(n * sizeof *in));
    if (!in) return -1;
    memcpy(in, s->crop->feats, n * sizeof *in);
    int x = sv_graph_encoder(g, sv_graph_input(g, in, n, 1), s->crop->coords, n, t->arch.stages, s->lv, s->lvn);
    if (x < 0) return -1;
    if (g->next != t->dec_start || g->t[x].c != t->arch.width)
        return sv_fail("train: the encoder's layers do not match the architecture");
    s->enc_out = x, s->enc_ops = g->nops, s->nlat = s->lvn[t->arch.stages];
    return 0;
}

/* The rate of channels [b, e): each latent's bits into bits[c * nlat + i], its gradient
 * into dyr, the channel's entropy-parameter gradient into t->g. Channels are independent,
 * so they run in parallel (the entropy model is most of the host's share of a step). */
typedef struct {
    sv_trainer *t;
    step *s;
    double rscale, *bits;
} rate_job;

static void rate_channels(void *ctx, size_t b, size_t e, int tid)
{
    (void)tid;
    rate_job *j = ctx;
    sv_trainer *t = j->t;
    step *s = j->s;
    const size_t W = (size_t)t->arch.width;
    for (size_t c = b; c < e; c++) {
        sv_entropy_ch ch;
        sv_entropy_prepare(&ch, t->p + t->ent_off + c * SV_ENTROPY_PARAMS);
        double dp[SV_ENTROPY_PARAMS] = {0};
        for (size_t i = 0; i < s->nlat; i++) {
            double dx;
            j->bits[c * s->nlat + i] = sv_entropy_bits_grad(&ch, s->yt[i * W + c], j->rscale, dp, &dx);
            s->dyr[i * W + c] = (float)dx;
        }
        for (int k = 0; k < SV_ENTROPY_PARAMS; k++) t->g[t->ent_off + c * SV_ENTROPY_PARAMS + k] = (float)dp[k];
    }
}

/* The latents: the step's gains, the noise u, the rate with its gradient (the entropy
 * parameters' into t->g), and the decoder's input (y g + u) ig. */
static int rate(sv_trainer *t, step *s, sv_train_stats *st)
{
    const int W = t->arch.width;
    const size_t count = s->nlat * (size_t)W;
    s->yt = sv_graph_keep_host(NET, malloc(count * sizeof *s->yt));
    s->dyr = sv_graph_keep_host(NET, malloc(count * sizeof *s->dyr));
    s->y0 = sv_graph_keep_host(NET, malloc(count * sizeof *s->y0));
    float *u = sv_graph_keep_host(NET, malloc(count * sizeof *u));
    if (!s->yt || !s->dyr || !s->y0 || !u || sv_graph_read(NET, s->enc_out, s->y0)) return -1;
    phase(t, SV_TRAIN_T_HOST);
    const float *lg_gain = t->p + t->gain_off + (size_t)t->o.rate * (size_t)W;
    const float *lg_igain = lg_gain + (size_t)t->nrates * (size_t)W;
    for (int c = 0; c < W; c++) {
        s->gain[c] = t->nrates ? expf(lg_gain[c]) : 1.0f;
        s->igain[c] = t->nrates ? expf(lg_igain[c]) : 1.0f;
    }
    sv_train_noise(t->o.seed, (t->debug & SV_TRAIN_DBG_FIXED_NOISE) ? 0 : t->steps + 1, u, count);
    for (size_t i = 0; i < count; i++) s->yt[i] = s->y0[i] * s->gain[i % (size_t)W] + u[i];
    double *cbits = sv_graph_keep_host(NET, malloc(count * sizeof *cbits));
    if (!cbits) return -1;
    rate_job rj = {t, s, t->o.lambda / (double)s->crop->n, cbits};
    sv_parallel_for((size_t)W, 1, 0, rate_channels, &rj);
    double bits = 0.0; /* summed in the serial order (channel, then latent): runs stay bit-exact */
    for (size_t k = 0; k < count; k++) bits += cbits[k];
    st->bits = bits, st->bpv = bits / (double)s->crop->n;
    s->zin = s->yt;
    if (t->nrates) {
        float *z = sv_graph_keep_host(NET, malloc(count * sizeof *z));
        if (!z) return -1;
        for (size_t i = 0; i < count; i++) z[i] = s->yt[i] * s->igain[i % (size_t)W];
        s->zin = z;
    }
    return 0;
}

/* Candidates [b, e) of one level: each one's BCE (bits) and its logit gradient (unscaled;
 * scaled in losses()). */
typedef struct {
    const float *z;
    const int32_t *lab;
    double *bce;
    float *dlog;
} bce_job;

static void bce_range(void *ctx, size_t b, size_t e, int tid)
{
    (void)tid;
    bce_job *j = ctx;
    for (size_t i = b; i < e; i++) {
        double zz = j->z[i], y = j->lab[i] >= 0 ? 1.0 : 0.0;
        j->bce[i] = (softplus(zz) - y * zz) / LN2;
        j->dlog[i] = (float)((sigmoid(zz) - y) / LN2);
    }
}

/* One level's occupancy: labels of the nup candidates at upc against the true voxels,
 * the level's mean BCE and its logit gradient (unscaled), and the rows kept for the next
 * stage: the top-k (k = the true count) union the true ones. */
static int occupancy(sv_trainer *t, step *s, int lev, const int32_t *upc, size_t nup, int32_t **lab,
                     int32_t **kr, int32_t **kc, size_t *nk)
{
    float *z = sv_graph_keep_host(NET, malloc(nup * sizeof *z));
    uint8_t *keep = sv_graph_keep_host(NET, malloc(nup));
    *lab = sv_graph_keep_host(NET, malloc(nup * sizeof **lab));
    s->dlog[lev] = sv_graph_keep_host(NET, malloc(nup * sizeof *s->dlog[lev]));
    if (!z || !*lab || !keep || !s->dlog[lev] || sv_graph_read(NET, s->logit[lev], z)) return -1;
    phase(t, SV_TRAIN_T_HOST);
    match(upc, nup, s->lv[lev], s->lvn[lev], *lab);
    double *bce = sv_graph_keep_host(NET, malloc(nup * sizeof *bce));
    if (!bce) return -1;
    bce_job bj = {z, *lab, bce, s->dlog[lev]};
    sv_parallel_for(nup, 2048, 0, bce_range, &bj);
    for (size_t i = 0; i < nup; i++) s->bce_level[lev] += bce[i]; /* serial order: bit-exact */
    s->bce_level[lev] /= (double)nup;
    if (t->debug & SV_TRAIN_DBG_KEEP_GT) memset(keep, 0, nup);
    else if (sv_ref_topk(z, nup, s->lvn[lev] < nup ? s->lvn[lev] : nup, keep)) return -1;
    *kr = sv_graph_keep_host(NET, malloc(nup * sizeof **kr));
    *kc = sv_graph_keep_host(NET, malloc(nup * 3 * sizeof **kc));
    if (!*kr || !*kc) return -1;
    size_t j = 0;
    for (size_t i = 0; i < nup; i++)
        if (keep[i] || (*lab)[i] >= 0) {
            (*kr)[j] = (int32_t)i;
            memcpy(*kc + 3 * j, upc + 3 * i, 3 * sizeof **kc);
            j++;
        }
    *nk = j;
    return 0;
}

/* The decoder: stem, every stage with its occupancy, the output MLP. */
static int decode(sv_trainer *t, step *s)
{
    sv_graph *g = NET;
    const int S = t->arch.stages, W = t->arch.width;
    phase(t, SV_TRAIN_T_FORWARD);
    s->dec_in = sv_graph_tensor(g, s->nlat, W); /* the gradient flows back into it */
    if (s->dec_in < 0 || BE->write_async(CTX, g->t[s->dec_in].x, s->zin, s->nlat * (size_t)W * sizeof *s->zin))
        return -1;
    int x = sv_graph_decoder_stem(g, s->dec_in, s->lv[S]);
    const int32_t *cur = s->lv[S];
    int32_t *kept = NULL; /* rows of x kept (NULL: all) */
    size_t nkept = s->nlat;
    for (int lev = S - 1; x >= 0 && lev >= 0; lev--) {
        int32_t *upc = NULL, *lab, *kr, *kc;
        x = sv_graph_decoder_stage(g, x, kept, cur, nkept, &upc, &s->logit[lev]);
        if (x < 0 || !sv_graph_keep_host(NET, upc)) return -1;
        s->ncand[lev] = 8 * nkept;
        if (occupancy(t, s, lev, upc, s->ncand[lev], &lab, &kr, &kc, &nkept)) return -1;
        kept = kr, cur = kc;
        if (lev == 0) s->label0 = lab, s->kept0 = kr, s->nkept0 = nkept;
        phase(t, SV_TRAIN_T_FORWARD);
    }
    x = sv_graph_mlp(g, x);
    if (x < 0) return -1;
    if (g->t[x].c != 1 || g->next != t->nlayers)
        return sv_fail("train: the decoder's layers do not end in a 1-channel MLP");
    s->out = x;
    return 0;
}

/* The MAE over the kept true voxels, the loss, and the gradients that start the backward
 * (t_hat's and every level's logits'). */
static int losses(sv_trainer *t, step *s, sv_train_stats *st)
{
    sv_graph *g = NET;
    const int S = t->arch.stages;
    size_t nc = g->t[s->out].n;
    float *th = sv_graph_keep_host(NET, malloc(nc * sizeof *th));
    float *dt = sv_graph_keep_host(NET, calloc(nc, sizeof *dt));
    if (!th || !dt || sv_graph_read(g, s->out, th)) return -1;
    phase(t, SV_TRAIN_T_HOST);
    size_t common = 0;
    double mae = 0.0;
    for (size_t j = 0; j < s->nkept0; j++)
        if (s->label0[s->kept0[j]] >= 0) common++;
    for (size_t j = 0; j < s->nkept0; j++) {
        size_t i = (size_t)s->kept0[j];
        if (s->label0[i] < 0) continue;
        double d = (double)th[i] - (double)s->crop->feats[s->label0[i]];
        mae += fabs(d);
        dt[i] = (float)((d > 0) - (d < 0)) / (float)common;
    }
    st->mae = common ? mae / (double)common : 0.0;
    st->bce = 0.0;
    for (int lev = 0; lev < S; lev++) {
        st->bce += s->bce_level[lev];
        if (lev < (int)(sizeof st->bce_level / sizeof st->bce_level[0])) st->bce_level[lev] = s->bce_level[lev];
    }
    st->loss = st->mae + t->o.bce_weight * st->bce + t->o.lambda * st->bpv;
    sv_nn_mem *gd = sv_graph_grad_buffer(g, nc);
    if (!gd || BE->write_async(CTX, gd, dt, nc * sizeof *dt)) return -1;
    g->t[s->out].g = gd;
    for (int lev = 0; lev < S; lev++) {
        float sc = (float)(t->o.bce_weight / (double)s->ncand[lev]); /* the level's mean */
        for (size_t i = 0; i < s->ncand[lev]; i++) s->dlog[lev][i] *= sc;
        sv_nn_mem *gl = sv_graph_grad_buffer(g, s->ncand[lev]);
        if (!gl || BE->write_async(CTX, gl, s->dlog[lev], s->ncand[lev] * sizeof(float)) ||
            sv_graph_give_grad(g, s->logit[lev], gl))
            return -1;
    }
    return 0;
}

/* From the decoder's input gradient through z = (y g + u) ig and the rate's input
 * y g + u to the latents y (the encoder's output gradient) and the log gains. */
static int backward_latents(sv_trainer *t, step *s)
{
    sv_graph *g = NET;
    const int W = t->arch.width;
    const size_t count = s->nlat * (size_t)W;
    float *gy = sv_graph_keep_host(NET, malloc(count * sizeof *gy));
    if (!gy) return -1;
    if (g->t[s->dec_in].g) {
        if (BE->read(CTX, g->t[s->dec_in].g, gy, count * sizeof *gy)) return -1;
    } else {
        memset(gy, 0, count * sizeof *gy);
    }
    float *dlg = t->nrates ? t->g + t->gain_off + (size_t)t->o.rate * (size_t)W : NULL;
    float *dlig = dlg ? dlg + (size_t)t->nrates * (size_t)W : NULL;
    double dg[SV_SNC_MAX_WIDTH] = {0}, dig[SV_SNC_MAX_WIDTH] = {0};
    for (size_t i = 0; i < count; i++) {
        size_t c = i % (size_t)W;
        double dz = gy[i];
        dig[c] += dz * (double)s->zin[i];
        double dq = dz * (double)s->igain[c] + (double)s->dyr[i]; /* d/d(y g + u) */
        dg[c] += dq * (double)s->y0[i] * (double)s->gain[c];
        gy[i] = (float)(dq * (double)s->gain[c]);
    }
    if (t->nrates) {
        memset(t->g + t->gain_off, 0, 2 * (size_t)t->nrates * (size_t)W * sizeof *t->g);
        for (int c = 0; c < W; c++) dlg[c] = (float)dg[c], dlig[c] = (float)dig[c];
    }
    sv_nn_mem *ge = sv_graph_grad_buffer(g, count);
    if (!ge || BE->write_async(CTX, ge, gy, count * sizeof *gy)) return -1;
    g->t[s->enc_out].g = ge;
    return 0;
}

/* The layers' gradients into t->g (zero for layers no gradient reached), their norm. */
static int gather_gradients(sv_trainer *t, sv_train_stats *st)
{
    phase(t, SV_TRAIN_T_UPDATE);
    for (size_t i = 0; i < t->nlayers; i++) {
        size_t nw = layer_weights(&t->desc[i]), nb = (size_t)t->desc[i].cout;
        if (!t->layer_done[i]) {
            memset(t->g + t->off_w[i], 0, nw * sizeof(float));
            memset(t->g + t->off_b[i], 0, nb * sizeof(float));
            continue;
        }
        if (BE->read_async(CTX, t->gw[i], t->g + t->off_w[i], nw * sizeof(float)) ||
            BE->read_async(CTX, t->gb[i], t->g + t->off_b[i], nb * sizeof(float)))
            return -1;
    }
    if (BE->finish(CTX)) return -1;
    st->grad_norm = sv_train_grad_norm(t->g, t->nparams);
    if (!isfinite(st->grad_norm) || !isfinite(st->loss))
        return sv_fail("train: the loss or its gradient is not finite (loss %g, gradient norm %g)", st->loss,
                       st->grad_norm);
    return 0;
}

static int forward_backward(sv_trainer *t, const sv_sparse *crop, sv_train_stats *st)
{
    memset(st, 0, sizeof *st);
    if (check_crop(crop)) return -1;
    sv_graph *g = NET;
    step s;
    memset(&s, 0, sizeof s);
    s.crop = crop;
    sv_graph_layers(g, 0, t->nlayers);
    memset(t->layer_done, 0, t->nlayers * sizeof *t->layer_done);
    int rc = upload_weights(t) || encode(t, &s) || rate(t, &s, st) || decode(t, &s) ? -1 : 0;
    if (!rc) {
        st->voxels = crop->n, st->latents = s.nlat;
        sv_graph_flops(g, &st->flops, &st->useful_flops);
        rc = losses(t, &s, st);
    }
    if (!rc) {
        phase(t, SV_TRAIN_T_BACKWARD);
        rc = sv_graph_backward(g, s.enc_ops, g->nops) || backward_latents(t, &s) ||
                     sv_graph_backward(g, 0, s.enc_ops) || gather_gradients(t, st)
                 ? -1
                 : 0;
    }
    sv_graph_reset(g);
    for (int lev = 1; lev < MAX_LEVELS; lev++) free(s.lv[lev]);
    phase(t, rc ? SV_TRAIN_T_COUNT : SV_TRAIN_T_UPDATE); /* the update follows in a step */
    return rc;
}

/* The true voxels of every level of crop (lv[0] borrowed), as the encoder's Down makes them. */
static int crop_levels(const sv_sparse *crop, int stages, int32_t **lv, size_t *lvn)
{
    lv[0] = crop->coords, lvn[0] = crop->n;
    for (int s = 0; s < stages; s++) {
        int32_t *dmap = NULL;
        int rc = sv_down_map(lv[s], lvn[s], &lv[s + 1], &lvn[s + 1], &dmap);
        free(dmap);
        if (rc) return -1;
    }
    return 0;
}

int sv_trainer_decoder_grad(sv_trainer *t, const sv_sparse *crop, const float *z, size_t nlat, float *dz,
                            sv_train_stats *st)
{
    memset(st, 0, sizeof *st);
    if (check_crop(crop)) return -1;
    sv_graph *g = NET;
    const int S = t->arch.stages;
    step s;
    memset(&s, 0, sizeof s);
    s.crop = crop, s.zin = z, s.nlat = nlat;
    memset(t->layer_done, 0, t->nlayers * sizeof *t->layer_done);
    sv_graph_layers(g, t->dec_start, t->nlayers);
    int rc = crop_levels(crop, S, s.lv, s.lvn);
    if (!rc && s.lvn[S] != nlat)
        rc = sv_fail("train: %zu latents given, the crop has %zu at stride %d", nlat, s.lvn[S], 1 << S);
    if (!rc) rc = upload_weights(t) || decode(t, &s) ? -1 : 0;
    if (!rc) {
        st->voxels = crop->n, st->latents = nlat;
        sv_graph_flops(g, &st->flops, &st->useful_flops);
        rc = losses(t, &s, st);
    }
    if (!rc) {
        phase(t, SV_TRAIN_T_BACKWARD);
        g->data_grads_only = 1; /* the weights stay as they are */
        rc = sv_graph_backward(g, 0, g->nops) ? -1 : 0;
        g->data_grads_only = 0;
        if (!rc && g->t[s.dec_in].g)
            rc = BE->read(CTX, g->t[s.dec_in].g, dz, nlat * (size_t)t->arch.width * sizeof *dz);
        else if (!rc)
            memset(dz, 0, nlat * (size_t)t->arch.width * sizeof *dz);
    }
    sv_graph_reset(g);
    for (int lev = 1; lev < MAX_LEVELS; lev++) free(s.lv[lev]);
    phase(t, SV_TRAIN_T_COUNT);
    return rc;
}

int sv_trainer_eval(sv_trainer *t, const sv_sparse *crop, sv_train_stats *st)
{
    int rc = forward_backward(t, crop, st);
    phase(t, SV_TRAIN_T_COUNT);
    return rc;
}

int sv_trainer_apply(sv_trainer *t, const float *grad, double grad_norm)
{
    double scale = 1.0;
    if (t->o.clip > 0.0 && grad_norm > t->o.clip) scale = t->o.clip / grad_norm;
    const double b1 = 0.9, b2 = 0.999, eps = 1e-8;
    double step = (double)(t->steps + 1);
    double c1 = 1.0 - pow(b1, step), c2 = 1.0 - pow(b2, step), lr = t->o.lr;
    for (size_t i = 0; i < t->nparams; i++) {
        double g = (double)grad[i] * scale;
        double m = b1 * (double)t->m[i] + (1.0 - b1) * g;
        double v = b2 * (double)t->v[i] + (1.0 - b2) * g * g;
        t->m[i] = (float)m, t->v[i] = (float)v;
        t->p[i] = (float)((double)t->p[i] - lr * (m / c1) / (sqrt(v / c2) + eps));
    }
    t->steps++;
    phase(t, SV_TRAIN_T_COUNT);
    return 0;
}

double sv_train_grad_norm(const float *grad, size_t n)
{
    double gn = 0.0;
    for (size_t i = 0; i < n; i++) gn += (double)grad[i] * (double)grad[i];
    return sqrt(gn);
}

int sv_trainer_step(sv_trainer *t, const sv_sparse *crop, sv_train_stats *st)
{
    sv_train_stats tmp;
    if (!st) st = &tmp;
    if (forward_backward(t, crop, st)) return -1;
    return sv_trainer_apply(t, t->g, st->grad_norm);
}

/* ---- export ---- */

int sv_trainer_export(const sv_trainer *t, sv_snc_model *out)
{
    memset(out, 0, sizeof *out);
    if (sv_snc_model_init(out, &t->arch, 1)) return -1;
    for (size_t i = 0; i < t->nlayers; i++) {
        sv_snc_layer *l = &out->layers[i];
        size_t nw = layer_weights(&l->desc);
        l->scale = sv_snc_quantise(t->p + t->off_w[i], nw, l->w, l->q);
        memcpy(l->b, t->p + t->off_b[i], (size_t)l->desc.cout * sizeof(float));
    }
    memcpy(out->entropy, t->p + t->ent_off, (size_t)t->arch.width * SV_ENTROPY_PARAMS * sizeof(float));
    if (sv_snc_model_set_rates(out, t->nrates)) {
        sv_snc_model_free(out);
        return -1;
    }
    size_t ng = (size_t)t->nrates * (size_t)t->arch.width;
    for (size_t i = 0; i < ng; i++) {
        out->gain[i] = expf(t->p[t->gain_off + i]);
        out->igain[i] = expf(t->p[t->gain_off + ng + i]);
    }
    if (sv_entropy_export(out) || sv_snc_model_refresh_id(out)) {
        sv_snc_model_free(out);
        return -1;
    }
    return 0;
}

/* ---- checkpoints ---- */

static const uint8_t ck_magic[8] = {'S', 'N', 'C', 'T', 'R', 'A', 'I', 'N'};
/* Version 2 keeps the master weights in binary32 (the next step's loss depends on them
 * alone, so it repeats bit for bit) and the Adam moments in bfloat16, so that the state is
 * small enough to live in git (8 bytes per parameter instead of 12). Version 1 (all
 * binary32) is still read. */
#define CK_VERSION 2u
#define CK_HEAD 80u /* magic 8, version 4, arch 12, step 8, options 40, nparams 8 */

/* binary32 -> bfloat16, round to nearest even (finite inputs). */
static uint16_t to_bf16(float f)
{
    uint32_t u;
    memcpy(&u, &f, 4);
    u += 0x7FFFu + ((u >> 16) & 1u);
    return (uint16_t)(u >> 16);
}

static float from_bf16(uint16_t h)
{
    uint32_t u = (uint32_t)h << 16;
    float f;
    memcpy(&f, &u, 4);
    return f;
}

static size_t ck_bytes(uint32_t version, size_t np) { return CK_HEAD + (version == 1 ? 12 : 8) * np + 4; }

int sv_trainer_save_state(sv_trainer *t, const char *path)
{
    size_t np = t->nparams, n = ck_bytes(CK_VERSION, np);
    uint8_t *b = malloc(n);
    if (!b) return sv_fail("out of memory");
    memcpy(b, ck_magic, 8);
    sv_put_u32(b + 8, CK_VERSION);
    sv_put_u32(b + 12, (uint32_t)t->arch.width);
    sv_put_u32(b + 16, (uint32_t)t->arch.res_units);
    sv_put_u32(b + 20, (uint32_t)t->arch.stages);
    sv_put_u64(b + 24, t->steps);
    sv_put_f64(b + 32, t->o.lambda);
    sv_put_f64(b + 40, t->o.lr);
    sv_put_f64(b + 48, t->o.bce_weight);
    sv_put_f64(b + 56, t->o.clip);
    sv_put_u64(b + 64, t->o.seed);
    sv_put_u64(b + 72, (uint64_t)np);
    uint8_t *q = b + CK_HEAD;
    for (size_t i = 0; i < np; i++, q += 4) sv_put_f32(q, t->p[i]);
    /* the run goes on with the moments the file holds, so a resumed run is the same run */
    for (size_t i = 0; i < np; i++, q += 2) sv_put_u16(q, to_bf16(t->m[i])), t->m[i] = from_bf16(to_bf16(t->m[i]));
    for (size_t i = 0; i < np; i++, q += 2) sv_put_u16(q, to_bf16(t->v[i])), t->v[i] = from_bf16(to_bf16(t->v[i]));
    sv_put_u32(q, sv_crc32(b, n - 4));
    int rc = sv_write_file(path, b, n);
    free(b);
    return rc;
}

int sv_trainer_load_state(sv_trainer *t, const char *path)
{
    size_t np = t->nparams, want = 0, n = 0;
    unsigned char *b = NULL;
    if (sv_read_file(path, ck_bytes(1, np) + 1, "training checkpoint", &b, &n)) return -1;
    uint32_t version = n >= 12 ? sv_get_u32(b + 8) : 0;
    int rc = -1;
    float *tmp = NULL;
    if (n < CK_HEAD + 4 || memcmp(b, ck_magic, 8) != 0) {
        sv_fail("%s: not a training checkpoint", path);
        goto out;
    }
    if (version != 1 && version != CK_VERSION) {
        sv_fail("%s: checkpoint version %u is not supported (this build reads 1 and %u)", path, version, CK_VERSION);
        goto out;
    }
    want = ck_bytes(version, np);
    if (sv_get_u32(b + 12) != (uint32_t)t->arch.width || sv_get_u32(b + 16) != (uint32_t)t->arch.res_units ||
        sv_get_u32(b + 20) != (uint32_t)t->arch.stages) {
        sv_fail("%s: checkpoint of another architecture (%u, %u, %u)", path, sv_get_u32(b + 12),
                sv_get_u32(b + 16), sv_get_u32(b + 20));
        goto out;
    }
    if (sv_get_u64(b + 72) != (uint64_t)np) {
        sv_fail("%s: checkpoint holds %llu parameters, the trainer %zu", path,
                (unsigned long long)sv_get_u64(b + 72), np);
        goto out;
    }
    if (n != want) {
        sv_fail("%s: checkpoint is %zu bytes, expected %zu (truncated or trailing bytes)", path, n, want);
        goto out;
    }
    if (sv_crc32(b, n - 4) != sv_get_u32(b + n - 4)) {
        sv_fail("%s: checkpoint CRC mismatch (corrupt file)", path);
        goto out;
    }
    sv_train_opts o = {
        .lambda = sv_get_f64(b + 32), .lr = sv_get_f64(b + 40), .bce_weight = sv_get_f64(b + 48),
        .clip = sv_get_f64(b + 56), .seed = sv_get_u64(b + 64),
    };
    if (opts_ok(&o)) {
        sv_fail("%s: checkpoint options are invalid: %s", path, sv_last_error());
        goto out;
    }
    tmp = malloc(3 * np * sizeof *tmp);
    if (!tmp) {
        sv_fail("out of memory");
        goto out;
    }
    const uint8_t *q = b + CK_HEAD;
    for (size_t i = 0; i < 3 * np; i++) {
        if (version == 1 || i < np) tmp[i] = sv_get_f32(q), q += 4;
        else tmp[i] = from_bf16((uint16_t)sv_get_u16(q)), q += 2;
        if (!isfinite(tmp[i]) || (i >= 2 * np && tmp[i] < 0.0f)) {
            sv_fail("%s: checkpoint value %zu is invalid", path, i);
            goto out;
        }
    }
    memcpy(t->p, tmp, np * sizeof *tmp);
    memcpy(t->m, tmp + np, np * sizeof *tmp);
    memcpy(t->v, tmp + 2 * np, np * sizeof *tmp);
    t->o = o;
    t->steps = sv_get_u64(b + 24);
    rc = 0;
out:
    free(tmp);
    free(b);
    return rc;
}
