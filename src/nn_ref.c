#include "nn_ref.h"

#include "sparse.h"

void sv_ref_sconv3(const int32_t *kmap, size_t n, const float *in, int cin, const float *w,
                   const float *bias, int cout, float *out)
{
    for (size_t i = 0; i < n; i++) {
        float *o = out + i * (size_t)cout;
        for (int co = 0; co < cout; co++) o[co] = bias[co];
        for (int k = 0; k < SV_KMAP_K; k++) {
            int32_t j = kmap[i * SV_KMAP_K + k];
            if (j < 0) continue;
            const float *x = in + (size_t)j * (size_t)cin;
            const float *wk = w + (size_t)k * (size_t)cin * (size_t)cout;
            for (int ci = 0; ci < cin; ci++)
                for (int co = 0; co < cout; co++) o[co] += x[ci] * wk[ci * cout + co];
        }
    }
}

void sv_ref_lin(size_t n, const float *in, int cin, const float *w, const float *bias,
                int cout, float *out)
{
    for (size_t i = 0; i < n; i++) {
        const float *x = in + i * (size_t)cin;
        float *o = out + i * (size_t)cout;
        for (int co = 0; co < cout; co++) o[co] = bias[co];
        for (int ci = 0; ci < cin; ci++)
            for (int co = 0; co < cout; co++) o[co] += x[ci] * w[ci * cout + co];
    }
}

void sv_ref_relu(size_t count, const float *in, float *out)
{
    for (size_t i = 0; i < count; i++) out[i] = in[i] > 0.0f ? in[i] : 0.0f;
}

void sv_ref_add(size_t count, const float *a, const float *b, float *out)
{
    for (size_t i = 0; i < count; i++) out[i] = a[i] + b[i];
}
