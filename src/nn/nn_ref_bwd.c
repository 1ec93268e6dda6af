#include "nn_ref_bwd.h"

#include <string.h>

#include "sparse.h"

void sv_ref_bias_bwd(size_t n, const float *dout, int cout, float *dbias)
{
    for (int o = 0; o < cout; o++) dbias[o] = 0.0f;
    for (size_t i = 0; i < n; i++)
        for (int o = 0; o < cout; o++) dbias[o] += dout[i * (size_t)cout + (size_t)o];
}

/* acc[c] += sum_o g[o] * w[c][o]: one gathered row times a transposed tap. */
static void add_wt(const float *g, const float *w, int cin, int cout, float *acc)
{
    for (int c = 0; c < cin; c++) {
        const float *wc = w + (size_t)c * (size_t)cout;
        float s = 0.0f;
        for (int o = 0; o < cout; o++) s += g[o] * wc[o];
        acc[c] += s;
    }
}

/* dw[c][o] += x[c] * g[o]: one gathered pair's outer product. */
static void add_outer(const float *x, const float *g, int cin, int cout, float *dw)
{
    for (int c = 0; c < cin; c++)
        for (int o = 0; o < cout; o++) dw[(size_t)c * (size_t)cout + (size_t)o] += x[c] * g[o];
}

void sv_ref_sconv3_bwd_data(const int32_t *kmap, size_t n, const float *dout, int cin,
                            const float *w, int cout, float *din)
{
    size_t tap = (size_t)cin * (size_t)cout;
    for (size_t j = 0; j < n; j++) {
        float *d = din + j * (size_t)cin;
        for (int c = 0; c < cin; c++) d[c] = 0.0f;
        for (int k = 0; k < SV_KMAP_K; k++) {
            int32_t i = kmap[j * SV_KMAP_K + (size_t)k];
            if (i < 0) continue;
            /* j is i's neighbour at the opposite offset, 26 - k */
            add_wt(dout + (size_t)i * (size_t)cout, w + (size_t)(SV_KMAP_K - 1 - k) * tap, cin,
                   cout, d);
        }
    }
}

void sv_ref_sconv3_bwd_weight(const int32_t *kmap, size_t n, const float *in, int cin,
                              const float *dout, int cout, float *dw)
{
    size_t tap = (size_t)cin * (size_t)cout;
    memset(dw, 0, SV_KMAP_K * tap * sizeof *dw);
    for (size_t i = 0; i < n; i++)
        for (int k = 0; k < SV_KMAP_K; k++) {
            int32_t j = kmap[i * SV_KMAP_K + (size_t)k];
            if (j >= 0)
                add_outer(in + (size_t)j * (size_t)cin, dout + i * (size_t)cout, cin, cout,
                          dw + (size_t)k * tap);
        }
}

void sv_ref_lin_bwd_data(size_t n, const float *dout, int cin, const float *w, int cout,
                         float *din)
{
    for (size_t i = 0; i < n; i++) {
        float *d = din + i * (size_t)cin;
        for (int c = 0; c < cin; c++) d[c] = 0.0f;
        add_wt(dout + i * (size_t)cout, w, cin, cout, d);
    }
}

void sv_ref_lin_bwd_weight(size_t n, const float *in, int cin, const float *dout, int cout,
                           float *dw)
{
    memset(dw, 0, (size_t)cin * (size_t)cout * sizeof *dw);
    for (size_t i = 0; i < n; i++)
        add_outer(in + i * (size_t)cin, dout + i * (size_t)cout, cin, cout, dw);
}

void sv_ref_relu_bwd(size_t count, const float *x, const float *dout, float *din)
{
    for (size_t i = 0; i < count; i++) din[i] = x[i] > 0.0f ? dout[i] : 0.0f;
}

void sv_ref_down_bwd_data(const int32_t *inv, size_t nin, const float *dout, int cin,
                          const float *w, int cout, float *din)
{
    size_t tap = (size_t)cin * (size_t)cout;
    for (size_t j = 0; j < nin; j++) {
        float *d = din + j * (size_t)cin;
        for (int c = 0; c < cin; c++) d[c] = 0.0f;
        add_wt(dout + (size_t)inv[2 * j] * (size_t)cout, w + (size_t)inv[2 * j + 1] * tap, cin,
               cout, d);
    }
}

void sv_ref_down_bwd_weight(const int32_t *map, size_t nout, const float *in, int cin,
                            const float *dout, int cout, float *dw)
{
    size_t tap = (size_t)cin * (size_t)cout;
    memset(dw, 0, SV_DOWN_K * tap * sizeof *dw);
    for (size_t p = 0; p < nout; p++)
        for (int t = 0; t < SV_DOWN_K; t++) {
            int32_t j = map[p * SV_DOWN_K + (size_t)t];
            if (j >= 0)
                add_outer(in + (size_t)j * (size_t)cin, dout + p * (size_t)cout, cin, cout,
                          dw + (size_t)t * tap);
        }
}

void sv_ref_up_bwd_data(const int32_t *children, size_t nin, const float *dout, int cin,
                        const float *w, int cout, float *din)
{
    size_t tap = (size_t)cin * (size_t)cout;
    for (size_t p = 0; p < nin; p++) {
        float *d = din + p * (size_t)cin;
        for (int c = 0; c < cin; c++) d[c] = 0.0f;
        for (int t = 0; t < SV_DOWN_K; t++) {
            int32_t o = children[p * SV_DOWN_K + (size_t)t];
            if (o >= 0) add_wt(dout + (size_t)o * (size_t)cout, w + (size_t)t * tap, cin, cout, d);
        }
    }
}

void sv_ref_up_bwd_weight(const int32_t *children, size_t nin, const float *in, int cin,
                          const float *dout, int cout, float *dw)
{
    size_t tap = (size_t)cin * (size_t)cout;
    memset(dw, 0, SV_DOWN_K * tap * sizeof *dw);
    for (size_t p = 0; p < nin; p++)
        for (int t = 0; t < SV_DOWN_K; t++) {
            int32_t o = children[p * SV_DOWN_K + (size_t)t];
            if (o >= 0)
                add_outer(in + p * (size_t)cin, dout + (size_t)o * (size_t)cout, cin, cout,
                          dw + (size_t)t * tap);
        }
}
