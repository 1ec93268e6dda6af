/* The SNC model in memory and the .snc model file (format: src/model/FORMAT_snc.md).
 * The parser treats every byte as hostile: every length is checked before it is read,
 * and nothing is allocated beyond what the file can actually hold. */
#include "snc_model.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bytes.h"
#include "checksum.h"
#include "error.h"
#include "path_util.h"


#define SNC_VERSION 1u       /* a one-rate model */
#define SNC_VERSION_RATES 2u /* version 1 + the rate gain section */
#define SNC_HEADER_LEN 28u   /* magic .. layer count */
#define SNC_LAYER_HEAD 9u    /* kind u8, cin u16, cout u16, scale f32 */
#define SNC_MAX_WIDTH SV_SNC_MAX_WIDTH
#define SNC_MAX_RES 16
#define SNC_MAX_STAGES SV_SNC_MAX_STAGES
#define SNC_MAX_NCDF 4096u
#define SNC_CDF_LIMIT 32768  /* |cdf_min| and |cdf_min + ncdf| at most this */
#define SNC_MAX_FILE (256u << 20)

/* ---- seeded random numbers: splitmix64, Box-Muller ---- */

typedef struct {
    uint64_t s;
    int have_spare;
    double spare;
} rng;

static uint64_t rng_next(rng *r)
{
    uint64_t z = (r->s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

/* Uniform in (0, 1): 53 random bits, never 0. */
static double rng_uniform(rng *r) { return ((double)(rng_next(r) >> 11) + 0.5) * (1.0 / 9007199254740992.0); }

static double rng_normal(rng *r)
{
    if (r->have_spare) {
        r->have_spare = 0;
        return r->spare;
    }
    double u1 = rng_uniform(r), u2 = rng_uniform(r);
    double rad = sqrt(-2.0 * log(u1)), th = 6.283185307179586476925 * u2;
    r->spare = rad * sin(th);
    r->have_spare = 1;
    return rad * cos(th);
}

/* ---- the model in memory ---- */

static size_t layer_taps(sv_layer_kind k) { return k == SV_LAYER_SCONV3 ? 27 : (k == SV_LAYER_LIN ? 1 : 8); }

void sv_snc_model_free(sv_snc_model *m)
{
    if (!m) return;
    if (m->layers)
        for (size_t i = 0; i < m->nlayers; i++) {
            free(m->layers[i].q);
            free(m->layers[i].w);
            free(m->layers[i].b);
        }
    free(m->layers);
    free(m->entropy);
    free(m->cdf);
    free(m->gain);
    free(m->igain);
    memset(m, 0, sizeof *m);
}

static int arch_ok(const sv_snc_arch *a)
{
    return a->width >= 1 && a->width <= SNC_MAX_WIDTH && a->res_units >= 1 && a->res_units <= SNC_MAX_RES &&
           a->stages >= 1 && a->stages <= SNC_MAX_STAGES;
}

/* Allocates m's layer table and every array for arch (contents zero). */
static int model_alloc(sv_snc_model *m, const sv_snc_arch *arch)
{
    memset(m, 0, sizeof *m);
    m->arch = *arch;
    size_t n = sv_snc_layers(arch, NULL, 0);
    sv_layer_desc *d = malloc(n * sizeof *d);
    m->layers = calloc(n, sizeof *m->layers);
    m->entropy = calloc((size_t)arch->width * SV_ENTROPY_PARAMS, sizeof *m->entropy);
    if (!d || !m->layers || !m->entropy) {
        free(d);
        sv_snc_model_free(m);
        return sv_fail("out of memory");
    }
    sv_snc_layers(arch, d, n);
    m->nlayers = n;
    for (size_t i = 0; i < n; i++) {
        sv_snc_layer *l = &m->layers[i];
        l->desc = d[i];
        size_t nw = sv_layer_weights(&d[i]);
        l->q = calloc(nw, 1);
        l->w = calloc(nw, sizeof *l->w);
        l->b = calloc((size_t)d[i].cout, sizeof *l->b);
        if (!l->q || !l->w || !l->b) {
            free(d);
            sv_snc_model_free(m);
            return sv_fail("out of memory");
        }
    }
    free(d);
    return 0;
}

float sv_snc_quantise(const float *w, size_t n, float *wq, int8_t *q)
{
    float mx = 0.0f;
    for (size_t i = 0; i < n; i++)
        if (fabsf(w[i]) > mx) mx = fabsf(w[i]);
    float scale = mx > 0.0f ? mx / 127.0f : 1.0f;
    for (size_t i = 0; i < n; i++) {
        double v = nearbyint((double)w[i] / (double)scale);
        if (v > 127.0) v = 127.0;
        if (v < -127.0) v = -127.0;
        if (q) q[i] = (int8_t)v;
        if (wq) wq[i] = (float)(int8_t)v * scale; /* in float, exactly as a loader dequantises */
    }
    return scale;
}

int sv_snc_model_set_rates(sv_snc_model *m, int nrates)
{
    if (nrates < 0 || nrates > SV_SNC_MAX_RATES) return sv_fail("%d rate rows (at most %d)", nrates, SV_SNC_MAX_RATES);
    free(m->gain), free(m->igain);
    m->gain = m->igain = NULL;
    m->nrates = 0;
    if (nrates == 0) return 0;
    size_t n = (size_t)nrates * (size_t)m->arch.width;
    m->gain = malloc(n * sizeof *m->gain);
    m->igain = malloc(n * sizeof *m->igain);
    if (!m->gain || !m->igain) {
        free(m->gain), free(m->igain);
        m->gain = m->igain = NULL;
        return sv_fail("out of memory");
    }
    for (size_t i = 0; i < n; i++) m->gain[i] = m->igain[i] = 1.0f;
    m->nrates = nrates;
    return 0;
}

double sv_snc_default_rate(const sv_snc_model *m) { return m->nrates > 0 ? (double)((m->nrates - 1) / 2) : 0.0; }

double sv_snc_rate_below(double r) { return r >= 1.0 ? r - 1.0 : 0.0; }

int sv_snc_rate_gains(const sv_snc_model *m, double r, float *gain, float *igain)
{
    int w = m->arch.width;
    double top = m->nrates > 0 ? (double)(m->nrates - 1) : 0.0;
    if (!(r >= 0.0 && r <= top)) return sv_fail("rate %g outside the model's range 0..%g", r, top);
    if (m->nrates == 0) {
        for (int c = 0; c < w; c++) {
            if (gain) gain[c] = 1.0f;
            if (igain) igain[c] = 1.0f;
        }
        return 0;
    }
    int lo = (int)floor(r), hi = lo + 1 < m->nrates ? lo + 1 : lo;
    double l = r - (double)lo;
    for (int c = 0; c < w; c++) {
        size_t a = (size_t)lo * (size_t)w + (size_t)c, b = (size_t)hi * (size_t)w + (size_t)c;
        if (gain) gain[c] = (float)exp((1.0 - l) * log((double)m->gain[a]) + l * log((double)m->gain[b]));
        if (igain) igain[c] = (float)exp((1.0 - l) * log((double)m->igain[a]) + l * log((double)m->igain[b]));
    }
    return 0;
}

static size_t serialized_size(const sv_snc_model *m);
static void serialize(const sv_snc_model *m, uint8_t *buf, size_t n);

int sv_snc_model_refresh_id(sv_snc_model *m)
{
    size_t n = serialized_size(m);
    uint8_t *buf = malloc(n);
    if (!buf) return sv_fail("out of memory");
    serialize(m, buf, n);
    sv_sha256(buf, n, m->id);
    free(buf);
    return 0;
}

/* Variance gain of a layer's initial weights: He (2) where a ReLU follows, 1 where none
 * does, and 1 / res_units on the last conv of each residual branch, so the activations
 * keep their scale through the 5 x 3 Res units of each half (plain He init everywhere
 * grows them by orders of magnitude and buries the training signal). */
static double init_gain(const sv_layer_desc *d, const sv_snc_arch *arch)
{
    size_t n = strlen(d->name);
    const char *tail = n >= 5 ? d->name + n - 5 : d->name;
    if (!strcmp(tail, ".lin1") || !strcmp(tail, ".lin2") || !strcmp(tail, "conv1")) return 2.0;
    if (!strcmp(tail, "conv2")) return 1.0 / arch->res_units;
    return 1.0;
}

int sv_snc_model_init(sv_snc_model *m, const sv_snc_arch *arch, uint64_t seed)
{
    if (!arch_ok(arch))
        return sv_fail("unsupported SNC architecture (width %d, res_units %d, stages %d)", arch->width,
                       arch->res_units, arch->stages);
    if (model_alloc(m, arch)) return -1;
    rng r = {seed, 0, 0.0};
    for (size_t i = 0; i < m->nlayers; i++) {
        sv_snc_layer *l = &m->layers[i];
        size_t nw = sv_layer_weights(&l->desc);
        double sd = sqrt(init_gain(&l->desc, arch) / (double)(layer_taps(l->desc.kind) * (size_t)l->desc.cin));
        for (size_t k = 0; k < nw; k++) l->w[k] = (float)(sd * rng_normal(&r));
        l->scale = sv_snc_quantise(l->w, nw, l->w, l->q);
    }
    /* Balle et al. 2018 factorized prior, filters (1, 3, 3, 3, 1), init scale 8. */
    static const int filt[5] = {1, 3, 3, 3, 1};
    double s = pow(8.0, 1.0 / 4.0);
    for (int c = 0; c < arch->width; c++) {
        float *e = m->entropy + (size_t)c * SV_ENTROPY_PARAMS;
        size_t o = 0;
        for (int i = 0; i < 4; i++) {
            float v = (float)log(expm1(1.0 / s / filt[i + 1]));
            for (int k = 0; k < filt[i + 1] * filt[i]; k++) e[o++] = v;
        }
        for (int i = 0; i < 4; i++)
            for (int k = 0; k < filt[i + 1]; k++) e[o++] = (float)(rng_uniform(&r) - 0.5);
        for (int i = 0; i < 3; i++)
            for (int k = 0; k < filt[i + 1]; k++) e[o++] = 0.0f;
    }
    m->cdf_min = 0;
    m->ncdf = 0;
    m->cdf = NULL;
    if (sv_snc_model_refresh_id(m)) {
        sv_snc_model_free(m);
        return -1;
    }
    return 0;
}

/* ---- the file image ---- */

static size_t layers_bytes(const sv_layer_desc *d, size_t n)
{
    size_t s = 0;
    for (size_t i = 0; i < n; i++) s += SNC_LAYER_HEAD + sv_layer_weights(&d[i]) + 4 * (size_t)d[i].cout;
    return s;
}

static size_t serialized_size(const sv_snc_model *m)
{
    size_t s = SNC_HEADER_LEN;
    for (size_t i = 0; i < m->nlayers; i++) s += layers_bytes(&m->layers[i].desc, 1);
    s += 4 * (size_t)m->arch.width * SV_ENTROPY_PARAMS;
    s += 8 + 2 * (size_t)m->arch.width * ((size_t)m->ncdf + 1);
    if (m->nrates > 0) s += 4 + 8 * (size_t)m->nrates * (size_t)m->arch.width;
    return s + 4;
}

/* Writes the image of m into buf (exactly serialized_size(m) bytes), CRC included. */
static void serialize(const sv_snc_model *m, uint8_t *buf, size_t n)
{
    uint8_t *p = buf;
    memcpy(p, "SNC1", 4);
    sv_put_u32(p + 4, m->nrates > 0 ? SNC_VERSION_RATES : SNC_VERSION);
    sv_put_u32(p + 8, SNC_HEADER_LEN);
    sv_put_u32(p + 12, (uint32_t)m->arch.width);
    sv_put_u32(p + 16, (uint32_t)m->arch.res_units);
    sv_put_u32(p + 20, (uint32_t)m->arch.stages);
    sv_put_u32(p + 24, (uint32_t)m->nlayers);
    p += SNC_HEADER_LEN;
    for (size_t i = 0; i < m->nlayers; i++) {
        const sv_snc_layer *l = &m->layers[i];
        size_t nw = sv_layer_weights(&l->desc);
        p[0] = (uint8_t)l->desc.kind;
        sv_put_u16(p + 1, (uint32_t)l->desc.cin);
        sv_put_u16(p + 3, (uint32_t)l->desc.cout);
        sv_put_f32(p + 5, l->scale);
        p += SNC_LAYER_HEAD;
        memcpy(p, l->q, nw);
        p += nw;
        for (int k = 0; k < l->desc.cout; k++, p += 4) sv_put_f32(p, l->b[k]);
    }
    size_t ne = (size_t)m->arch.width * SV_ENTROPY_PARAMS;
    for (size_t k = 0; k < ne; k++, p += 4) sv_put_f32(p, m->entropy[k]);
    sv_put_u32(p, (uint32_t)m->cdf_min);
    sv_put_u32(p + 4, (uint32_t)m->ncdf);
    p += 8;
    size_t nc = (size_t)m->arch.width * ((size_t)m->ncdf + 1);
    for (size_t k = 0; k < nc; k++, p += 2) sv_put_u16(p, m->cdf ? m->cdf[k] : 0);
    if (m->nrates > 0) {
        size_t ng = (size_t)m->nrates * (size_t)m->arch.width;
        sv_put_u32(p, (uint32_t)m->nrates);
        p += 4;
        for (size_t k = 0; k < ng; k++, p += 4) sv_put_f32(p, m->gain[k]);
        for (size_t k = 0; k < ng; k++, p += 4) sv_put_f32(p, m->igain[k]);
    }
    sv_put_u32(p, sv_crc32(buf, n - 4));
}

int sv_snc_model_save(const sv_snc_model *m, const char *path)
{
    if (!m->layers || !m->entropy || m->nlayers != sv_snc_layers(&m->arch, NULL, 0) || m->ncdf < 0 ||
        (unsigned)m->ncdf > SNC_MAX_NCDF || (m->ncdf > 0 && !m->cdf) || m->nrates < 0 ||
        m->nrates > SV_SNC_MAX_RATES || (m->nrates > 0 && (!m->gain || !m->igain)))
        return sv_fail("%s: model is incomplete or inconsistent, not saved", path);
    size_t n = serialized_size(m);
    uint8_t *buf = malloc(n);
    if (!buf) return sv_fail("out of memory");
    serialize(m, buf, n);
    /* The id belongs to the bytes written; m is the caller's non-const object (the
     * declaration keeps const for callers), so recording it here is well defined. */
    sv_sha256(buf, n, ((sv_snc_model *)m)->id);
    int rc = sv_write_file(path, buf, n);
    free(buf);
    return rc;
}

static const char *kind_name(unsigned k)
{
    static const char *names[] = {"Lin", "SConv3", "Down", "Up"};
    return k < 4 ? names[k] : "unknown";
}

static int parse(const uint8_t *buf, size_t n, const char *what, const uint8_t *id, sv_snc_model *m)
{
    memset(m, 0, sizeof *m);
    if (n < 4 || memcmp(buf, "SNC1", 4) != 0) return sv_fail("%s: not an SNC model file (bad magic)", what);
    if (n < SNC_HEADER_LEN)
        return sv_fail("%s: truncated SNC header (%zu bytes, needs %u)", what, n, SNC_HEADER_LEN);
    uint32_t version = sv_get_u32(buf + 4), hlen = sv_get_u32(buf + 8);
    if (version != SNC_VERSION && version != SNC_VERSION_RATES)
        return sv_fail("%s: unsupported SNC format version %u (this build reads %u and %u)", what, version,
                       SNC_VERSION, SNC_VERSION_RATES);
    if (hlen != SNC_HEADER_LEN)
        return sv_fail("%s: bad SNC header length %u (version 1 has %u)", what, hlen, SNC_HEADER_LEN);
    uint32_t aw = sv_get_u32(buf + 12), ar = sv_get_u32(buf + 16), as = sv_get_u32(buf + 20);
    if (aw < 1 || aw > SNC_MAX_WIDTH || ar < 1 || ar > SNC_MAX_RES || as < 1 || as > SNC_MAX_STAGES)
        return sv_fail("%s: unsupported architecture width %u, res_units %u, stages %u (limits 1..%d, "
                       "1..%d, 1..%d)",
                       what, aw, ar, as, SNC_MAX_WIDTH, SNC_MAX_RES, SNC_MAX_STAGES);
    sv_snc_arch arch = {(int)aw, (int)ar, (int)as};
    size_t nl = sv_snc_layers(&arch, NULL, 0);
    uint32_t fnl = sv_get_u32(buf + 24);
    if (fnl != nl)
        return sv_fail("%s: layer count %u does not match the architecture (%zu layers)", what, fnl, nl);
    sv_layer_desc *d = malloc(nl * sizeof *d);
    if (!d) return sv_fail("out of memory");
    sv_snc_layers(&arch, d, nl);
    /* exact size, up to the CDF section whose length is read next */
    size_t ne = (size_t)aw * SV_ENTROPY_PARAMS;
    size_t cdf_at = SNC_HEADER_LEN + layers_bytes(d, nl) + 4 * ne;
    if (n < cdf_at + 8 + 2 * (size_t)aw + 4) {
        free(d);
        return sv_fail("%s: truncated (%zu bytes, the architecture needs at least %zu)", what, n,
                       cdf_at + 8 + 2 * (size_t)aw + 4);
    }
    int32_t cdf_min = (int32_t)sv_get_u32(buf + cdf_at);
    uint32_t ncdf = sv_get_u32(buf + cdf_at + 4);
    if (ncdf > SNC_MAX_NCDF) {
        free(d);
        return sv_fail("%s: CDF table of %u symbols (at most %u)", what, ncdf, SNC_MAX_NCDF);
    }
    size_t rates_at = cdf_at + 8 + 2 * (size_t)aw * (ncdf + 1), total = rates_at + 4;
    uint32_t nrates = 0;
    if (version == SNC_VERSION_RATES) {
        if (n < rates_at + 8) {
            free(d);
            return sv_fail("%s: truncated (%zu bytes, the rate section starts at %zu)", what, n, rates_at);
        }
        nrates = sv_get_u32(buf + rates_at);
        if (nrates < 1 || nrates > SV_SNC_MAX_RATES) {
            free(d);
            return sv_fail("%s: %u rate rows (1..%d in version 2)", what, nrates, SV_SNC_MAX_RATES);
        }
        total += 4 + 8 * (size_t)nrates * aw;
    }
    if (n < total) {
        free(d);
        return sv_fail("%s: truncated (%zu bytes, needs %zu)", what, n, total);
    }
    if (n > total) {
        free(d);
        return sv_fail("%s: %zu trailing bytes after the model", what, n - total);
    }
    uint32_t crc = sv_get_u32(buf + n - 4), want = sv_crc32(buf, n - 4);
    if (crc != want) {
        free(d);
        return sv_fail("%s: CRC mismatch (stored %08x, computed %08x): file is corrupt", what, crc, want);
    }
    /* structure is sound and the bytes are intact: validate every value */
    const uint8_t *p = buf + SNC_HEADER_LEN;
    for (size_t i = 0; i < nl; i++) {
        unsigned kind = p[0], cin = sv_get_u16(p + 1), cout = sv_get_u16(p + 3);
        if (kind != (unsigned)d[i].kind || cin != (unsigned)d[i].cin || cout != (unsigned)d[i].cout) {
            int rc = sv_fail("%s: layer %zu (%s) is %s %u->%u, the architecture has %s %d->%d", what, i,
                             d[i].name, kind_name(kind), cin, cout, kind_name((unsigned)d[i].kind), d[i].cin,
                             d[i].cout);
            free(d);
            return rc;
        }
        float scale = sv_get_f32(p + 5);
        if (!isfinite(scale) || !(scale > 0.0f)) {
            int rc = sv_fail("%s: layer %zu (%s): weight scale %g is not finite and positive", what, i,
                             d[i].name, (double)scale);
            free(d);
            return rc;
        }
        p += SNC_LAYER_HEAD;
        size_t nw = sv_layer_weights(&d[i]);
        for (size_t k = 0; k < nw; k++)
            if (p[k] == 0x80) {
                int rc = sv_fail("%s: layer %zu (%s): weight -128 outside the symmetric range [-127, 127]",
                                 what, i, d[i].name);
                free(d);
                return rc;
            }
        p += nw;
        for (unsigned k = 0; k < cout; k++, p += 4)
            if (!isfinite(sv_get_f32(p))) {
                int rc = sv_fail("%s: layer %zu (%s): bias %u is not finite", what, i, d[i].name, k);
                free(d);
                return rc;
            }
    }
    free(d);
    for (size_t k = 0; k < ne; k++, p += 4)
        if (!isfinite(sv_get_f32(p)))
            return sv_fail("%s: entropy parameter %zu (channel %zu) is not finite", what, k, k / SV_ENTROPY_PARAMS);
    p += 8;
    if (ncdf == 0 && cdf_min != 0) return sv_fail("%s: cdf_min %d without CDF tables (must be 0)", what, (int)cdf_min);
    if (cdf_min < -SNC_CDF_LIMIT || cdf_min > SNC_CDF_LIMIT || (int64_t)cdf_min + ncdf > SNC_CDF_LIMIT)
        return sv_fail("%s: CDF symbol range %d..%lld outside [-%d, %d]", what, (int)cdf_min,
                       (long long)cdf_min + ncdf, SNC_CDF_LIMIT, SNC_CDF_LIMIT);
    for (uint32_t c = 0; c < aw; c++) {
        const uint8_t *t = p + 2 * (size_t)c * (ncdf + 1);
        if (sv_get_u16(t) != 0) return sv_fail("%s: CDF table of channel %u does not start at 0", what, c);
        for (uint32_t k = 1; k <= ncdf; k++)
            if (sv_get_u16(t + 2 * k) < sv_get_u16(t + 2 * (k - 1)))
                return sv_fail("%s: CDF table of channel %u decreases at entry %u", what, c, k);
        /* the last entry is a u16, so the escape keeps 65536 - last >= 1 */
    }
    size_t ng = (size_t)nrates * aw;
    for (size_t k = 0; k < 2 * ng; k++) {
        float g = sv_get_f32(buf + rates_at + 4 + 4 * k);
        if (!isfinite(g) || !(g > 0.0f) || g > 1e6f || g < 1e-6f)
            return sv_fail("%s: rate %s %zu is %g (must lie in [1e-6, 1e6])", what, k < ng ? "gain" : "inverse gain",
                           k % ng, (double)g);
    }
    /* all valid: build the model */
    if (model_alloc(m, &arch)) return -1;
    p = buf + SNC_HEADER_LEN;
    for (size_t i = 0; i < nl; i++) {
        sv_snc_layer *l = &m->layers[i];
        l->scale = sv_get_f32(p + 5);
        p += SNC_LAYER_HEAD;
        size_t nw = sv_layer_weights(&l->desc);
        memcpy(l->q, p, nw);
        for (size_t k = 0; k < nw; k++) l->w[k] = (float)l->q[k] * l->scale;
        p += nw;
        for (int k = 0; k < l->desc.cout; k++, p += 4) l->b[k] = sv_get_f32(p);
    }
    for (size_t k = 0; k < ne; k++, p += 4) m->entropy[k] = sv_get_f32(p);
    p += 8;
    m->cdf_min = cdf_min;
    m->ncdf = (int)ncdf;
    if (ncdf > 0) {
        size_t nc = (size_t)aw * (ncdf + 1);
        m->cdf = malloc(nc * sizeof *m->cdf);
        if (!m->cdf) {
            sv_snc_model_free(m);
            return sv_fail("out of memory");
        }
        for (size_t k = 0; k < nc; k++) m->cdf[k] = (uint16_t)sv_get_u16(p + 2 * k);
    }
    if (nrates > 0) {
        if (sv_snc_model_set_rates(m, (int)nrates)) {
            sv_snc_model_free(m);
            return -1;
        }
        for (size_t k = 0; k < ng; k++) m->gain[k] = sv_get_f32(buf + rates_at + 4 + 4 * k);
        for (size_t k = 0; k < ng; k++) m->igain[k] = sv_get_f32(buf + rates_at + 4 + 4 * (ng + k));
    }
    if (id) memcpy(m->id, id, sizeof m->id);
    else sv_sha256(buf, n, m->id);
    return 0;
}

int sv_snc_model_parse(const uint8_t *buf, size_t n, const char *what, sv_snc_model *m)
{
    return parse(buf, n, what, NULL, m);
}

int sv_snc_model_parse_known(const uint8_t *buf, size_t n, const char *what, const uint8_t id[32], sv_snc_model *m)
{
    return parse(buf, n, what, id, m);
}

int sv_snc_model_load(const char *path, sv_snc_model *m)
{
    memset(m, 0, sizeof *m);
    uint8_t *buf;
    size_t n;
    if (sv_read_file(path, SNC_MAX_FILE, "an SNC model", &buf, &n)) return -1;
    int rc = sv_snc_model_parse(buf ? buf : (const uint8_t *)"", n, path, m);
    free(buf);
    return rc;
}
