#include "entropy_model.h"

#include <math.h>
#include <stdlib.h>

#include "error.h"

#define LN2 0.69314718055994530942

/* Filter widths of the chain 1 -> 3 -> 3 -> 3 -> 1 and where each part of a channel's
 * 43 parameters starts (FORMAT_snc.md). */
static const int width[5] = {1, 3, 3, 3, 1};
static const int mat_at[4] = {0, 3, 12, 21};
static const int bias_at[4] = {24, 27, 30, 33};
static const int factor_at[3] = {34, 37, 40};

static double softplus(double x) { return fmax(x, 0.0) + log1p(exp(-fabs(x))); }
static double sigmoid(double x) { return x >= 0 ? 1.0 / (1.0 + exp(-x)) : exp(x) / (1.0 + exp(x)); }
/* sigma'(x) = sigma(x) sigma(-x), stable */
static double dsigmoid(double x)
{
    double e = exp(-fabs(x));
    return e / ((1.0 + e) * (1.0 + e));
}

void sv_entropy_prepare_d(sv_entropy_ch *e, const double *p)
{
    for (int i = 0; i < SV_ENTROPY_PARAMS; i++) e->p[i] = p[i];
    for (int i = 0; i < 24; i++) e->sp[i] = softplus(e->p[i]), e->sg[i] = sigmoid(e->p[i]);
    for (int i = 0; i < 9; i++) e->tf[i] = tanh(e->p[factor_at[0] + i]);
}

void sv_entropy_prepare(sv_entropy_ch *e, const float *p)
{
    double pd[SV_ENTROPY_PARAMS];
    for (int i = 0; i < SV_ENTROPY_PARAMS; i++) pd[i] = p[i];
    sv_entropy_prepare_d(e, pd);
}

/* What the backward of one logit needs: each filter's input and pre-activation. */
typedef struct logit_cache {
    double hin[4][3], gg[4][3];
} logit_cache;

static double logit(const sv_entropy_ch *e, double x, logit_cache *c)
{
    double h[3] = {x, 0.0, 0.0};
    for (int l = 0; l < 4; l++) {
        int in = width[l], out = width[l + 1];
        for (int i = 0; i < in; i++) c->hin[l][i] = h[i];
        for (int o = 0; o < out; o++) {
            double s = e->p[bias_at[l] + o];
            for (int i = 0; i < in; i++) s += e->sp[mat_at[l] + o * in + i] * c->hin[l][i];
            c->gg[l][o] = s;
        }
        for (int o = 0; o < out; o++)
            h[o] = l < 3 ? c->gg[l][o] + e->tf[factor_at[l] - factor_at[0] + o] * tanh(c->gg[l][o]) : c->gg[l][o];
    }
    return h[0];
}

/* Adds d(logit)/d(params) * dout to dp[43]; returns d(logit)/dx * dout. */
static double logit_bwd(const sv_entropy_ch *e, const logit_cache *c, double dout, double *dp)
{
    double dh[3] = {dout, 0.0, 0.0};
    for (int l = 3; l >= 0; l--) {
        int in = width[l], out = width[l + 1];
        double dg[3], din[3] = {0.0, 0.0, 0.0};
        for (int o = 0; o < out; o++) {
            if (l < 3) {
                double th = tanh(c->gg[l][o]), tf = e->tf[factor_at[l] - factor_at[0] + o];
                dg[o] = dh[o] * (1.0 + tf * (1.0 - th * th));
                dp[factor_at[l] + o] += dh[o] * (1.0 - tf * tf) * th;
            } else {
                dg[o] = dh[o];
            }
            dp[bias_at[l] + o] += dg[o];
            for (int i = 0; i < in; i++) {
                int k = mat_at[l] + o * in + i;
                din[i] += dg[o] * e->sp[k];
                dp[k] += dg[o] * c->hin[l][i] * e->sg[k];
            }
        }
        for (int i = 0; i < 3; i++) dh[i] = din[i];
    }
    return dh[0];
}

double sv_entropy_ch_logit(const sv_entropy_ch *e, double x)
{
    logit_cache c;
    return logit(e, x, &c);
}

/* |c(hi) - c(lo)| from the two logits, on the side of the median where the sigmoids are
 * far from 1 (precision). */
static double mass(double lo, double hi)
{
    double sign = lo + hi > 0.0 ? -1.0 : 1.0;
    return fabs(sigmoid(sign * hi) - sigmoid(sign * lo));
}

double sv_entropy_ch_likelihood(const sv_entropy_ch *e, double s)
{
    double l = mass(sv_entropy_ch_logit(e, s - 0.5), sv_entropy_ch_logit(e, s + 0.5));
    return l > SV_LIKELIHOOD_BOUND ? l : SV_LIKELIHOOD_BOUND;
}

double sv_entropy_bits_grad(const sv_entropy_ch *e, double x, double scale, double *dp, double *dx)
{
    logit_cache cl, ch;
    double lo = logit(e, x - 0.5, &cl), hi = logit(e, x + 0.5, &ch);
    double p = mass(lo, hi);
    if (!(p > SV_LIKELIHOOD_BOUND)) { /* the bound: constant, no gradient */
        *dx = 0.0;
        return -log2(SV_LIKELIHOOD_BOUND);
    }
    double db = -scale / (p * LN2); /* d bits / dp */
    double dhi = db * dsigmoid(hi), dlo = -db * dsigmoid(lo);
    *dx = logit_bwd(e, &ch, dhi, dp) + logit_bwd(e, &cl, dlo, dp);
    return -log2(p);
}

double sv_entropy_logit_d(const double *p, double x)
{
    sv_entropy_ch e;
    sv_entropy_prepare_d(&e, p);
    return sv_entropy_ch_logit(&e, x);
}

double sv_entropy_logit(const float *p, double x)
{
    sv_entropy_ch e;
    sv_entropy_prepare(&e, p);
    return sv_entropy_ch_logit(&e, x);
}

double sv_entropy_likelihood_d(const double *p, double s)
{
    sv_entropy_ch e;
    sv_entropy_prepare_d(&e, p);
    return sv_entropy_ch_likelihood(&e, s);
}

double sv_entropy_likelihood(const float *p, double s)
{
    sv_entropy_ch e;
    sv_entropy_prepare(&e, p);
    return sv_entropy_ch_likelihood(&e, s);
}

/* The x where the logit reaches target (the logit is increasing in x). */
static double solve(const sv_entropy_ch *e, double target)
{
    double lo = -1e7, hi = 1e7;
    for (int it = 0; it < 100 && hi - lo > 1e-3; it++) {
        double mid = 0.5 * (lo + hi);
        if (sv_entropy_ch_logit(e, mid) < target) lo = mid;
        else hi = mid;
    }
    return 0.5 * (lo + hi);
}

/* Symbols below this likelihood in every channel are left to the escape. */
#define TAIL_LOGIT 13.862943611198906 /* log(2^20 - 1): c(x) = 2^-20 and 1 - 2^-20 */

int sv_entropy_export(sv_snc_model *m)
{
    int w = m->arch.width;
    double lo = INFINITY, hi = -INFINITY;
    for (int c = 0; c < w; c++) {
        sv_entropy_ch e;
        sv_entropy_prepare(&e, m->entropy + (size_t)c * SV_ENTROPY_PARAMS);
        lo = fmin(lo, floor(solve(&e, -TAIL_LOGIT)));
        hi = fmax(hi, ceil(solve(&e, TAIL_LOGIT)));
    }
    if (!(lo <= hi)) return sv_fail("entropy model: no symbol range (parameters not finite?)");
    if (hi - lo + 1 > SV_CDF_MAX_SYMBOLS) { /* keep the middle; the rest escapes */
        double mid = floor(0.5 * (lo + hi));
        lo = mid - SV_CDF_MAX_SYMBOLS / 2, hi = lo + SV_CDF_MAX_SYMBOLS - 1;
    }
    if (lo < -32768) lo = -32768;
    if (hi > 32767) hi = 32767;
    int cmin = (int)lo, ns = (int)(hi - lo) + 1;
    uint16_t *cdf = malloc((size_t)w * (size_t)(ns + 1) * sizeof *cdf);
    uint32_t *f = malloc((size_t)ns * sizeof *f);
    if (!cdf || !f) {
        free(cdf), free(f);
        return sv_fail("out of memory for the CDF tables");
    }
    for (int c = 0; c < w; c++) {
        sv_entropy_ch e;
        sv_entropy_prepare(&e, m->entropy + (size_t)c * SV_ENTROPY_PARAMS);
        uint32_t sum = 0;
        for (int k = 0; k < ns; k++) {
            double q = sv_entropy_ch_likelihood(&e, cmin + k);
            f[k] = (uint32_t)floor(q * (1 << SV_CDF_BITS) + 0.5); /* may be 0: escaped */
            sum += f[k];
        }
        /* the escape keeps at least 1: rounding excess comes off the likeliest symbols,
         * none going below 1 (ns < 2^15 symbols, so this ends) */
        const uint32_t limit = (1u << SV_CDF_BITS) - 1;
        while (sum > limit) {
            int big = 0;
            for (int k = 1; k < ns; k++)
                if (f[k] > f[big]) big = k;
            uint32_t take = sum - limit < f[big] - 1 ? sum - limit : f[big] - 1;
            f[big] -= take, sum -= take;
        }
        uint16_t *t = cdf + (size_t)c * (size_t)(ns + 1);
        t[0] = 0;
        for (int k = 0; k < ns; k++) t[k + 1] = (uint16_t)(t[k] + f[k]);
    }
    free(f);
    free(m->cdf);
    m->cdf = cdf, m->cdf_min = cmin, m->ncdf = ns;
    return 0;
}

static double expgolomb_bits(uint32_t v) /* order 0 */
{
    int b = 0;
    while (b < 32 && ((uint64_t)v + 1) >> (b + 1)) b++;
    return 2.0 * b + 1.0;
}

double sv_entropy_table_bits(const sv_snc_model *m, int c, int s)
{
    const uint16_t *t = m->cdf + (size_t)c * (size_t)(m->ncdf + 1);
    int k = s - m->cdf_min;
    if (k >= 0 && k < m->ncdf && t[k + 1] > t[k])
        return SV_CDF_BITS - log2((double)(t[k + 1] - t[k]));
    uint32_t esc = (1u << SV_CDF_BITS) - t[m->ncdf];
    uint32_t z = s >= 0 ? 2u * (uint32_t)s : 2u * (uint32_t)(-(int64_t)s) - 1u;
    return SV_CDF_BITS - log2((double)esc) + expgolomb_bits(z);
}
