/* test_grad_net: the trainer's gradient of the whole loss (src/train/snc_train.c on the
 * OpenCL device: encoder, rate of the factorized entropy model, decoder with both
 * occupancy heads, MAE and BCE) against central differences of a double-precision twin
 * of the whole network written here from DESIGN.md and the layer twins (tests/twin.h).
 *
 * The trainer runs with fake quantisation off, fixed noise and the kept set equal to the
 * ground truth (SV_TRAIN_DBG_*), so the loss is a smooth function of the parameters away
 * from ReLU and |.| kinks. The twin rebuilds the sparse maps from the sparse.h builders
 * (integers, exact) and does all arithmetic in double; it is first checked to give the
 * trainer's loss and terms on the same parameters (float against double, 1e-5), so that
 * differentiating the twin differentiates the trainer's loss.
 *
 * Checks, for every layer and every channel of the entropy model:
 *  - the directional derivative along a random +-1 direction over all its weights and
 *    biases: |fd - g.v| <= 1e-4 |g_layer|_2 (a wrong term in one weight of a 27x16x16
 *    convolution moves g.v by about |g|_2 / 80, far above that; float rounding of g
 *    moves it by about 1e-6 |g|_2);
 *  - the entry of largest |g|: relative error <= 1e-4.
 * Measured on PoCL: the worst error is 0.02 of the tolerance (directions) and 0.005
 * (entries). TEST_GRAD_NET_BREAK=1 scales one entry of g by 1.01: the check fails.
 *
 * Usage: test_grad_net [--res-units N] [--stages S]   (default 2 and 2: every kind of layer and wiring of the
 * default architecture, {16, 5, 2}, at a fraction of its cost; 5 runs the real one) */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "backend.h"
#include "clock.h"
#include "entropy_model.h"
#include "error.h"
#include "snc_arch.h"
#include "snc_train.h"
#include "sparse.h"
#include "twin.h"

/* Central-difference step along a direction of +-1 entries. Small: with all of a layer's
 * weights moving, larger steps (1e-5, 1e-4) carry ReLU and |.| kinks into the interval
 * and give errors of 1e-3 of |g| that are not the gradient's; in double, the rounding of
 * the loss (~1e-16) over 1e-7 is still ~1e-9. */
#define H 1e-7
#define TOL_LOSS 1e-5  /* trainer (float) against twin (double) loss, relative */
#define TOL_DIR 1e-4   /* directional derivative, relative to the layer's |g|_2 */
#define TOL_ENTRY 1e-4 /* single largest entry, relative */
#define LN2 0.69314718055994530942

static double *dalloc(size_t count) { return test_xmalloc(count * sizeof(double)); }

/* ---- the double-precision twin of the training loss ---- */

typedef struct twin {
    sv_snc_arch arch;
    const sv_layer_desc *d;
    size_t nl, next;
    const size_t *ow, *ob; /* each layer's weights and biases in p */
    size_t ent;            /* the entropy parameters in p */
    const double *p;
    double lambda, bce_weight;
    const float *noise;    /* [latents][width], the trainer's */
    size_t gain, igain;    /* the step's rate row: log gains and log inverse gains in p */
} twin;

typedef struct terms {
    double loss, mae, bce, bpv;
    size_t latents;
} terms;

static const sv_layer_desc *take(twin *T, sv_layer_kind kind, int cin, const double **w, const double **b)
{
    if (T->next >= T->nl || T->d[T->next].kind != kind || T->d[T->next].cin != cin) {
        printf("FAIL twin: layer %zu is not the expected kind/shape\n", T->next);
        exit(1);
    }
    size_t L = T->next++;
    *w = T->p + T->ow[L], *b = T->p + T->ob[L];
    return &T->d[L];
}

/* Each op consumes x (freed) and returns its output; *c is the channel count. */
static double *t_lin(twin *T, double *x, size_t n, int *c)
{
    const double *w, *b;
    const sv_layer_desc *d = take(T, SV_LAYER_LIN, *c, &w, &b);
    double *out = dalloc(n * (size_t)d->cout);
    d_lin(n, x, *c, w, b, d->cout, out);
    free(x);
    *c = d->cout;
    return out;
}

static double *t_relu(double *x, size_t n, int c)
{
    d_relu(n * (size_t)c, x, x);
    return x;
}

static double *t_mlp(twin *T, double *x, size_t n, int *c)
{
    x = t_lin(T, x, n, c); /* (not nested: *c changes) */
    x = t_relu(x, n, *c);
    x = t_lin(T, x, n, c);
    x = t_relu(x, n, *c);
    return t_lin(T, x, n, c);
}

static double *t_sconv(twin *T, const double *x, const int32_t *kmap, size_t n, int *c)
{
    const double *w, *b;
    const sv_layer_desc *d = take(T, SV_LAYER_SCONV3, *c, &w, &b);
    double *out = dalloc(n * (size_t)d->cout);
    d_sconv3(kmap, n, x, *c, w, b, d->cout, out);
    *c = d->cout;
    return out;
}

/* Block: Lin, res_units x (x + SConv(ReLU(SConv(x)))), Lin (DESIGN.md). */
static double *t_block(twin *T, double *x, const int32_t *coords, size_t n, int *c)
{
    int32_t *kmap = test_xmalloc(n * SV_KMAP_K * sizeof *kmap);
    if (sv_kmap_build(coords, n, kmap)) {
        printf("FAIL twin: %s\n", sv_last_error());
        exit(1);
    }
    x = t_lin(T, x, n, c);
    for (int r = 0; r < T->arch.res_units; r++) {
        int ch = *c;
        double *h = t_sconv(T, x, kmap, n, &ch);
        h = t_relu(h, n, ch);
        double *g = t_sconv(T, h, kmap, n, &ch);
        free(h);
        for (size_t i = 0; i < n * (size_t)*c; i++) x[i] += g[i];
        free(g);
    }
    free(kmap);
    return t_lin(T, x, n, c);
}

static double softplus(double x) { return fmax(x, 0.0) + log1p(exp(-fabs(x))); }

/* Row of coordinate q in the canonical-order set s (n rows), or -1. */
static long find(const int32_t *s, size_t n, const int32_t *q)
{
    size_t lo = 0, hi = n;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        const int32_t *m = s + 3 * mid;
        int cmp = m[0] != q[0] ? (m[0] < q[0] ? -1 : 1)
                  : m[1] != q[1] ? (m[1] < q[1] ? -1 : 1)
                  : m[2] != q[2] ? (m[2] < q[2] ? -1 : 1)
                                 : 0;
        if (cmp == 0) return (long)mid;
        if (cmp < 0) lo = mid + 1;
        else hi = mid;
    }
    return -1;
}

/* The loss of DESIGN.md in double precision, with the trainer's debug semantics: no
 * quantisation, the given noise, pruning to exactly the ground truth. */
static terms twin_loss(twin *T, const sv_sparse *crop)
{
    enum { MAXL = 8 };
    const int S = T->arch.stages, W = T->arch.width;
    int32_t *lv[MAXL] = {0};
    size_t lvn[MAXL] = {0};
    terms r = {0};
    T->next = 0;

    /* encoder */
    size_t n = crop->n;
    lv[0] = crop->coords, lvn[0] = n;
    int c = 1;
    double *x = dalloc(n);
    for (size_t i = 0; i < n; i++) x[i] = crop->feats[i];
    x = t_mlp(T, x, n, &c);
    for (int s = 0;; s++) {
        x = t_block(T, x, lv[s], lvn[s], &c);
        if (s == S) break;
        int32_t *dmap = NULL;
        if (sv_down_map(lv[s], lvn[s], &lv[s + 1], &lvn[s + 1], &dmap)) {
            printf("FAIL twin: %s\n", sv_last_error());
            exit(1);
        }
        const double *w, *b;
        const sv_layer_desc *d = take(T, SV_LAYER_DOWN, c, &w, &b);
        double *y = dalloc(lvn[s + 1] * (size_t)d->cout);
        d_down(dmap, lvn[s + 1], x, c, w, b, d->cout, y);
        free(x), free(dmap);
        x = y, c = d->cout;
    }
    x = t_mlp(T, x, lvn[S], &c);
    const size_t nlat = lvn[S];
    r.latents = nlat;

    /* latents times the row's gains + noise, the rate under the factorized prior; the
     * decoder sees them times the inverse gains */
    double bits = 0.0;
    for (size_t i = 0; i < nlat * (size_t)W; i++) {
        size_t ch = i % (size_t)W;
        x[i] = x[i] * exp(T->p[T->gain + ch]) + (double)T->noise[i];
        bits -= log2(sv_entropy_likelihood_d(T->p + T->ent + ch * SV_ENTROPY_PARAMS, x[i]));
        x[i] *= exp(T->p[T->igain + ch]);
    }
    r.bpv = bits / (double)n;

    /* decoder */
    x = t_mlp(T, x, nlat, &c);
    x = t_block(T, x, lv[S], nlat, &c);
    int32_t *cur = test_xmalloc(nlat * 3 * sizeof *cur), *kept = NULL;
    memcpy(cur, lv[S], nlat * 3 * sizeof *cur);
    size_t nkept = nlat;
    long *lab = NULL;
    double bce = 0.0;
    size_t nkept_prev = nkept;
    for (int s = S - 1; s >= 0; s--) {
        size_t nup = 8 * nkept;
        nkept_prev = nkept;
        int32_t *upc = test_xmalloc(nup * 3 * sizeof *upc), *map = test_xmalloc(nup * 2 * sizeof *map);
        if (sv_up_map(cur, nkept, upc, map)) {
            printf("FAIL twin: %s\n", sv_last_error());
            exit(1);
        }
        if (kept)
            for (size_t o = 0; o < nup; o++) map[2 * o] = kept[map[2 * o]];
        const double *w, *b;
        const sv_layer_desc *d = take(T, SV_LAYER_UP, c, &w, &b);
        double *y = dalloc(nup * (size_t)d->cout);
        d_up(map, nup, x, c, w, b, d->cout, y);
        free(x), free(map);
        x = y, c = d->cout;
        x = t_block(T, x, upc, nup, &c);
        /* occupancy head: Lin ReLU Lin ReLU Lin to one logit per candidate */
        double *z = dalloc(nup * (size_t)c);
        memcpy(z, x, nup * (size_t)c * sizeof *z);
        int cz = c;
        z = t_mlp(T, z, nup, &cz);
        free(lab);
        lab = test_xmalloc(nup * sizeof *lab);
        free(kept);
        kept = test_xmalloc(nup * sizeof *kept);
        int32_t *kc = test_xmalloc(nup * 3 * sizeof *kc);
        size_t j = 0;
        double level = 0.0; /* each level's mean BCE, the levels summed */
        for (size_t i = 0; i < nup; i++) {
            lab[i] = find(lv[s], lvn[s], upc + 3 * i);
            double yv = lab[i] >= 0 ? 1.0 : 0.0;
            level += (softplus(z[i]) - yv * z[i]) / LN2;
            if (lab[i] >= 0) {
                kept[j] = (int32_t)i;
                memcpy(kc + 3 * j, upc + 3 * i, 3 * sizeof *kc);
                j++;
            }
        }
        bce += level / (double)nup;
        free(z), free(upc), free(cur);
        cur = kc, nkept = j;
    }
    /* output head on every row of the finest level; MAE over the kept (= true) voxels */
    size_t nrows = 8 * nkept_prev;
    x = t_mlp(T, x, nrows, &c);
    double mae = 0.0;
    for (size_t j = 0; j < nkept; j++) mae += fabs(x[kept[j]] - (double)crop->feats[lab[kept[j]]]);
    r.mae = nkept ? mae / (double)nkept : 0.0;
    r.bce = bce;
    r.loss = r.mae + T->bce_weight * r.bce + T->lambda * r.bpv;
    if (T->next != T->nl) {
        printf("FAIL twin: %zu of %zu layers used\n", T->next, T->nl);
        exit(1);
    }
    free(x), free(cur), free(kept), free(lab);
    for (int s = 1; s <= S; s++) free(lv[s]);
    return r;
}

static uint64_t rng = 0x5eed;
static int rnd_sign(void)
{
    rng = rng * 6364136223846793005ull + 1442695040888963407ull;
    return (rng >> 63) ? 1 : -1;
}

typedef struct stats {
    int checks, bad;
    double worst_dir, worst_entry; /* largest error / tolerance */
} stats;

/* Central difference of the twin's loss along v (+-1 on [lo, hi), 0 elsewhere) against
 * g.v; then the single entry of largest |g| there. */
static void check_range(twin *T, double *p, const sv_sparse *crop, const float *g, size_t lo, size_t hi,
                        const char *name, stats *st)
{
    signed char *v = test_xmalloc(hi - lo);
    double an = 0.0, norm = 0.0;
    size_t big = lo;
    for (size_t i = lo; i < hi; i++) {
        v[i - lo] = (signed char)rnd_sign();
        an += (double)g[i] * v[i - lo];
        norm += (double)g[i] * (double)g[i];
        if (fabsf(g[i]) > fabsf(g[big])) big = i;
    }
    norm = sqrt(norm);
    double *save = dalloc(hi - lo);
    memcpy(save, p + lo, (hi - lo) * sizeof *save);
    for (size_t i = lo; i < hi; i++) p[i] = save[i - lo] + H * v[i - lo];
    double lp = twin_loss(T, crop).loss;
    for (size_t i = lo; i < hi; i++) p[i] = save[i - lo] - H * v[i - lo];
    double lm = twin_loss(T, crop).loss;
    memcpy(p + lo, save, (hi - lo) * sizeof *save);
    double fd = (lp - lm) / (2 * H), err = fabs(fd - an), tol = TOL_DIR * norm + 1e-9;
    st->checks++;
    if (err / tol > st->worst_dir) st->worst_dir = err / tol;
    if (err > tol || getenv("TEST_GRAD_NET_VERBOSE"))
        printf("  %-26s direction: g.v %+.8e  fd %+.8e  err %.1e  |g| %.2e%s\n", name, an, fd, err, norm,
               err > tol ? "  MISMATCH" : "");
    st->bad += err > tol;

    double p0 = p[big], h = H * fmax(1.0, fabs(p0));
    p[big] = p0 + h, lp = twin_loss(T, crop).loss;
    p[big] = p0 - h, lm = twin_loss(T, crop).loss;
    p[big] = p0;
    fd = (lp - lm) / (2 * h), err = fabs(fd - g[big]);
    tol = TOL_ENTRY * fmax(fabs(fd), fabs((double)g[big])) + 1e-9;
    st->checks++;
    if (err / tol > st->worst_entry) st->worst_entry = err / tol;
    if (err > tol || getenv("TEST_GRAD_NET_VERBOSE"))
        printf("  %-26s entry %7zu: g %+.8e  fd %+.8e  err %.1e%s\n", name, big - lo, (double)g[big], fd, err,
               err > tol ? "  MISMATCH" : "");
    st->bad += err > tol;
    free(save), free(v);
}

int main(int argc, char **argv)
{
    sv_snc_arch arch = sv_snc_default_arch();
    arch.res_units = 2;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--res-units") && i + 1 < argc) arch.res_units = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--stages") && i + 1 < argc) arch.stages = atoi(argv[++i]);
        else {
            printf("usage: test_grad_net [--res-units N] [--stages S]\n");
            return 2;
        }
    }
    sv_backend dev;
    CHECK(sv_backend_open(NULL, &dev) == 0 && sv_backend_add_backward(&dev) == 0, "%s", sv_last_error());
    if (check_failures) return check_result("test_grad_net");
    sv_snc_model m;
    CHECK(sv_snc_model_init(&m, &arch, 11) == 0, "%s", sv_last_error());
    /* two rate rows, the step on row 1, gains away from 1 so that each factor shows */
    CHECK(sv_snc_model_set_rates(&m, 2) == 0, "%s", sv_last_error());
    for (int c = 0; c < arch.width; c++) {
        m.gain[arch.width + c] = 0.6f + 0.05f * (float)c;
        m.igain[arch.width + c] = 1.7f - 0.04f * (float)c;
    }
    sv_sparse crop = {0};
    CHECK(test_shell(&crop, 5.0, 3.2) == 0, "out of memory");

    sv_train_opts o;
    sv_train_defaults(&o);
    o.lambda = 0.2, o.bce_weight = 0.5; /* every term carries weight */
    o.rate = 1;
    sv_trainer *tr = NULL;
    CHECK(sv_trainer_create(&tr, &m, &o, &dev.be) == 0, "%s", sv_last_error());
    if (!tr) return check_result("test_grad_net");
    sv_trainer_set_debug(tr, SV_TRAIN_DBG_NO_QUANT | SV_TRAIN_DBG_FIXED_NOISE | SV_TRAIN_DBG_KEEP_GT);
    sv_train_stats ts;
    CHECK(sv_trainer_eval(tr, &crop, &ts) == 0, "%s", sv_last_error());
    size_t np;
    const float *pf = sv_trainer_params(tr, &np);
    float *g = test_xmalloc(np * sizeof *g);
    memcpy(g, sv_trainer_grads(tr), np * sizeof *g);

    size_t nl = sv_snc_layers(&arch, NULL, 0);
    sv_layer_desc *d = test_xmalloc(nl * sizeof *d);
    sv_snc_layers(&arch, d, nl);
    size_t *ow = test_xmalloc(nl * sizeof *ow), *ob = test_xmalloc(nl * sizeof *ob), off = 0;
    for (size_t l = 0; l < nl; l++) {
        ow[l] = off, off += sv_layer_weights(&d[l]);
        ob[l] = off, off += (size_t)d[l].cout;
    }
    size_t gains = off + (size_t)arch.width * SV_ENTROPY_PARAMS, ng = 2 * (size_t)arch.width;
    CHECK(gains + 2 * ng == np, "parameter layout: %zu + entropy + gains != %zu", off, np);
    double *p = dalloc(np);
    for (size_t i = 0; i < np; i++) p[i] = pf[i];
    float *noise = test_xmalloc(crop.n * (size_t)arch.width * sizeof *noise);
    sv_train_noise(o.seed, 0, noise, crop.n * (size_t)arch.width);
    /* row 1 of [2][width] log gains, then of the [2][width] log inverse gains */
    twin T = {arch, d, nl, 0, ow, ob, off, p, o.lambda, o.bce_weight, noise, gains + (size_t)arch.width,
              gains + ng + (size_t)arch.width};

    double t0 = sv_now();
    terms base = twin_loss(&T, &crop);
    double t_fwd = sv_now() - t0;
    printf("crop %zu voxels, %zu latents; arch {%d, %d, %d}, %zu layers, %zu parameters\n", crop.n, base.latents,
           arch.width, arch.res_units, arch.stages, nl, np);
    printf("loss: trainer %.9f (mae %.6f bce %.6f bpv %.6f), twin %.9f (mae %.6f bce %.6f bpv %.6f); %.3f s per twin "
           "forward\n",
           ts.loss, ts.mae, ts.bce, ts.bpv, base.loss, base.mae, base.bce, base.bpv, t_fwd);
    CHECK(base.latents == ts.latents, "latents: twin %zu, trainer %zu", base.latents, ts.latents);
    CHECK(fabs(base.loss - ts.loss) <= TOL_LOSS * fabs(base.loss), "loss: twin %.9g, trainer %.9g", base.loss,
          ts.loss);
    CHECK(fabs(base.mae - ts.mae) <= TOL_LOSS * fabs(base.mae) + 1e-9, "mae: twin %.9g, trainer %.9g", base.mae,
          ts.mae);
    CHECK(fabs(base.bce - ts.bce) <= TOL_LOSS * fabs(base.bce) + 1e-9, "bce: twin %.9g, trainer %.9g", base.bce,
          ts.bce);
    CHECK(fabs(base.bpv - ts.bpv) <= TOL_LOSS * fabs(base.bpv) + 1e-9, "bpv: twin %.9g, trainer %.9g", base.bpv,
          ts.bpv);

    if (getenv("TEST_GRAD_NET_BREAK")) { /* the check must be able to fail */
        size_t l = nl / 2, big = ow[l];
        for (size_t i = ow[l]; i < ob[l]; i++)
            if (fabsf(g[i]) > fabsf(g[big])) big = i;
        g[big] *= 1.01f;
        printf("breaking the gradient of %s entry %zu by 1%%\n", d[l].name, big - ow[l]);
    }
    stats st = {0};
    if (!check_failures) {
        for (size_t l = 0; l < nl; l++) check_range(&T, p, &crop, g, ow[l], ob[l] + (size_t)d[l].cout, d[l].name, &st);
        for (int c = 0; c < arch.width; c++) {
            char name[48];
            snprintf(name, sizeof name, "entropy.channel%d", c);
            size_t lo = off + (size_t)c * SV_ENTROPY_PARAMS;
            check_range(&T, p, &crop, g, lo, lo + SV_ENTROPY_PARAMS, name, &st);
        }
        check_range(&T, p, &crop, g, gains, gains + ng, "rate gains (rows 0 and 1)", &st);
        check_range(&T, p, &crop, g, gains + ng, gains + 2 * ng, "rate inverse gains (rows 0 and 1)", &st);
        printf("gradient: %d checks over %zu layers, %d entropy channels and the rate gains, %d mismatches; worst error / "
               "tolerance: direction %.3f, entry %.3f; %.1f s\n",
               st.checks, nl, arch.width, st.bad, st.worst_dir, st.worst_entry, sv_now() - t0);
        CHECK(st.bad == 0, "%d of %d gradient checks failed", st.bad, st.checks);
    }
    free(g), free(noise), free(p), free(ow), free(ob), free(d);
    sv_trainer_free(tr);
    sv_sparse_free(&crop);
    sv_snc_model_free(&m);
    sv_backend_close(&dev);
    return check_result("test_grad_net");
}
