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

/* The key of the k-th kept logit, by a radix select in two 16-bit passes over keys[0..n)
 * (O(n) whatever the values, where a sort was O(n log n): the trainer's host time);
 * *ties gets how many of the keys equal to it are kept (the lowest indices). */
static uint32_t topk_threshold(const uint32_t *keys, size_t n, size_t k, uint32_t *hist, size_t *ties)
{
    uint32_t t = 0;
    size_t need = k; /* 1 <= k <= n */
    for (int pass = 0; pass < 2; pass++) {
        const int shift = pass ? 0 : 16;
        memset(hist, 0, 65536 * sizeof *hist);
        for (size_t i = 0; i < n; i++)
            if (!pass || keys[i] >> 16 == t >> 16) hist[keys[i] >> shift & 0xffff]++;
        uint32_t b = 65535;
        while (hist[b] < need) need -= hist[b--]; /* stops: the counts above sum to >= need */
        t |= b << shift;
    }
    *ties = need;
    return t;
}

int sv_ref_topk(const float *logits, size_t n, size_t k, uint8_t *keep)
{
    if (n > UINT32_MAX) return sv_fail("top-k: too many logits (%zu)", n);
    memset(keep, k >= n ? 1 : 0, n);
    if (k == 0 || k >= n) return 0;
    uint32_t *keys = malloc(n * sizeof *keys), *hist = malloc(65536 * sizeof *hist);
    if (!keys || !hist) {
        free(keys), free(hist);
        return sv_fail("out of memory for top-k over %zu logits", n);
    }
    for (size_t i = 0; i < n; i++) keys[i] = sv_logit_key(logits[i]);
    size_t ties;
    const uint32_t t = topk_threshold(keys, n, k, hist, &ties);
    for (size_t i = 0; i < n; i++)
        if (keys[i] > t || (keys[i] == t && ties && ties--)) keep[i] = 1;
    free(keys), free(hist);
    return 0;
}
