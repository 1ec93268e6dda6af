#include "nn_ref.h"

#include <stdlib.h>
#include <string.h>

#include "error.h"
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

void sv_ref_down(const int32_t *map, size_t nout, const float *in, int cin, const float *w,
                 const float *bias, int cout, float *out)
{
    for (size_t i = 0; i < nout; i++) {
        float *o = out + i * (size_t)cout;
        for (int co = 0; co < cout; co++) o[co] = bias[co];
        for (int k = 0; k < SV_DOWN_K; k++) {
            int32_t j = map[i * SV_DOWN_K + k];
            if (j < 0) continue;
            const float *x = in + (size_t)j * (size_t)cin;
            const float *wk = w + (size_t)k * (size_t)cin * (size_t)cout;
            for (int ci = 0; ci < cin; ci++)
                for (int co = 0; co < cout; co++) o[co] += x[ci] * wk[ci * cout + co];
        }
    }
}

void sv_ref_up(const int32_t *map, size_t nout, const float *in, int cin, const float *w,
               const float *bias, int cout, float *out)
{
    for (size_t i = 0; i < nout; i++) {
        float *o = out + i * (size_t)cout;
        const float *x = in + (size_t)map[2 * i] * (size_t)cin;
        const float *wk = w + (size_t)map[2 * i + 1] * (size_t)cin * (size_t)cout;
        for (int co = 0; co < cout; co++) o[co] = bias[co];
        for (int ci = 0; ci < cin; ci++)
            for (int co = 0; co < cout; co++) o[co] += x[ci] * wk[ci * cout + co];
    }
}

static int cmp_desc_u64(const void *pa, const void *pb)
{
    uint64_t a = *(const uint64_t *)pa, b = *(const uint64_t *)pb;
    return a > b ? -1 : a < b;
}

/* Sorts (key << 32 | ~index) descending: highest key first, then lowest index. */
int sv_ref_topk(const float *logits, size_t n, size_t k, uint8_t *keep)
{
    if (n > UINT32_MAX) return sv_fail("top-k: too many logits (%zu)", n);
    uint64_t *v = malloc((n ? n : 1) * sizeof *v);
    if (!v) return sv_fail("out of memory for top-k over %zu logits", n);
    for (size_t i = 0; i < n; i++)
        v[i] = (uint64_t)sv_logit_key(logits[i]) << 32 | (uint32_t)~(uint32_t)i;
    qsort(v, n, sizeof *v, cmp_desc_u64);
    memset(keep, 0, n);
    for (size_t r = 0; r < k && r < n; r++) keep[~(uint32_t)v[r]] = 1;
    free(v);
    return 0;
}
