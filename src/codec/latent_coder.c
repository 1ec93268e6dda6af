#include "latent_coder.h"

#include <math.h>
#include <stdlib.h>

#include "entropy_model.h"
#include "error.h"
#include "rangecoder.h"

static int has_tables(const sv_snc_model *m)
{
    return m->ncdf > 0 && m->cdf ? 0 : sv_fail("the model has no CDF tables (not exported for coding)");
}

int sv_latent_encode(const sv_snc_model *m, const int32_t *sym, size_t n, uint8_t **out,
                     size_t *out_n)
{
    *out = NULL, *out_n = 0;
    if (has_tables(m)) return -1;
    int w = m->arch.width, ns = m->ncdf;
    sv_rc_enc e;
    sv_rc_enc_init(&e);
    for (size_t i = 0; i < n; i++)
        for (int c = 0; c < w; c++) {
            const uint16_t *t = m->cdf + (size_t)c * (size_t)(ns + 1);
            int32_t v = sym[i * (size_t)w + (size_t)c];
            if (v < -SV_LATENT_MAX || v > SV_LATENT_MAX) {
                sv_rc_enc_free(&e);
                return sv_fail("latent value %d out of range", (int)v);
            }
            int k = v - m->cdf_min;
            if (k >= 0 && k < ns && t[k + 1] > t[k]) {
                sv_rc_encode(&e, t[k], (uint32_t)(t[k + 1] - t[k]), SV_CDF_BITS);
            } else {
                sv_rc_encode(&e, t[ns], (1u << SV_CDF_BITS) - t[ns], SV_CDF_BITS);
                sv_rc_encode_expgolomb(&e, v >= 0 ? 2u * (uint32_t)v : 2u * (uint32_t)-v - 1u, 0);
            }
        }
    return sv_rc_enc_finish(&e, out, out_n);
}

int sv_latent_decode(const sv_snc_model *m, const uint8_t *buf, size_t len, size_t n,
                     int32_t *sym)
{
    if (has_tables(m)) return -1;
    int w = m->arch.width, ns = m->ncdf;
    sv_rc_dec d;
    sv_rc_dec_init(&d, buf, len);
    for (size_t i = 0; i < n; i++) {
        for (int c = 0; c < w; c++) {
            const uint16_t *t = m->cdf + (size_t)c * (size_t)(ns + 1);
            uint32_t f = sv_rc_decode_freq(&d, SV_CDF_BITS);
            int32_t v;
            if (f >= t[ns]) { /* escape */
                sv_rc_decode_update(&d, t[ns], (1u << SV_CDF_BITS) - t[ns], SV_CDF_BITS);
                uint32_t z = sv_rc_decode_expgolomb(&d, 0);
                if (z > 2u * SV_LATENT_MAX) return sv_fail("latent stream: value out of range (corrupt)");
                v = (z & 1) ? -(int32_t)((z + 1) / 2) : (int32_t)(z / 2);
            } else { /* the last k with t[k] <= f; t[k + 1] > f so the symbol is not empty */
                int lo = 0, hi = ns - 1;
                while (lo < hi) {
                    int mid = (lo + hi + 1) / 2;
                    if (t[mid] <= f) lo = mid;
                    else hi = mid - 1;
                }
                sv_rc_decode_update(&d, t[lo], (uint32_t)(t[lo + 1] - t[lo]), SV_CDF_BITS);
                v = m->cdf_min + lo;
            }
            sym[i * (size_t)w + (size_t)c] = v;
        }
        if (sv_rc_dec_failed(&d)) return sv_fail("latent stream truncated or corrupt");
    }
    return 0;
}

double sv_latent_min_bits(const sv_snc_model *m)
{
    if (m->ncdf <= 0 || !m->cdf) return 0.0;
    double bits = 0.0;
    for (int c = 0; c < m->arch.width; c++) {
        const uint16_t *t = m->cdf + (size_t)c * (size_t)(m->ncdf + 1);
        uint32_t best = (1u << SV_CDF_BITS) - t[m->ncdf];
        for (int k = 0; k < m->ncdf; k++)
            if ((uint32_t)(t[k + 1] - t[k]) > best) best = t[k + 1] - t[k];
        bits += SV_CDF_BITS - log2((double)best);
    }
    return bits;
}
