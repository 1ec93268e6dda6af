/* Submanifold 3x3x3 sparse convolution with bias (reference: sv_ref_sconv3, src/nn_ref.c).
 * One work-item per output voxel; it gathers its 27 neighbours through the kernel map
 * kmap[n][27] (-1: no neighbour), so no atomics and a fixed summation order.
 * Weights w[27][cin][cout], bias[cout], features [n][c] row-major, float32. */

/* cin = cout = 16: one float16 row per input channel, each input channel a broadcast
 * scalar load (gather27_16, cl/gather16.cl). */
__kernel void sconv3_16_16(const uint n, __global const int *restrict kmap,
                           __global const float *restrict in,
                           __global const float16 *restrict w,
                           __global const float16 *restrict bias,
                           __global float16 *restrict out)
{
#if SV_NATIVE_FLOAT >= 16 /* two voxels a work-item (gather27_16x2): the host launches (n + 1) / 2 */
    uint i = 2 * get_global_id(0);
    if (i >= n) return;
    float16 o0, o1;
    gather27_16x2(kmap + (size_t)i * 27, i + 1 < n ? kmap + (size_t)(i + 1) * 27 : 0, in, w, bias[0], &o0, &o1);
    out[i] = o0;
    if (i + 1 < n) out[i + 1] = o1;
#else
    uint i = get_global_id(0);
    if (i >= n) return;
    out[i] = gather27_16(kmap + (size_t)i * 27, in, w, bias[0]);
#endif
}

/* Horizontal sum of a float16, as a tree. */
inline float sum16(float16 v)
{
    float8 u = v.lo + v.hi;
    float4 q = u.lo + u.hi;
    float2 h = q.lo + q.hi;
    return h.x + h.y;
}

/* cin = 1, cout = 16: w[27] rows of 16. */
__kernel void sconv3_1_16(const uint n, __global const int *restrict kmap,
                          __global const float *restrict in,
                          __global const float16 *restrict w,
                          __global const float16 *restrict bias,
                          __global float16 *restrict out)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    __global const int *m = kmap + (size_t)i * 27;
    float16 a = bias[0];
    for (int k = 0; k < 27; k++) {
        int j = m[k];
        if (j >= 0) a = mad((float16)(in[j]), w[k], a);
    }
    out[i] = a;
}

/* cin = 16, cout = 1: w[27] columns of 16, summed across lanes at the end. */
__kernel void sconv3_16_1(const uint n, __global const int *restrict kmap,
                          __global const float16 *restrict in,
                          __global const float16 *restrict w,
                          __global const float *restrict bias,
                          __global float *restrict out)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    __global const int *m = kmap + (size_t)i * 27;
    float16 a = (float16)(0.0f);
    for (int k = 0; k < 27; k++) {
        int j = m[k];
        if (j >= 0) a = mad(in[j], w[k], a);
    }
    out[i] = bias[0] + sum16(a);
}

/* Any other cin, cout: one work-item per output voxel. */
__kernel void sconv3_any(const uint n, const int cin, const int cout,
                         __global const int *restrict kmap, __global const float *restrict in,
                         __global const float *restrict w, __global const float *restrict bias,
                         __global float *restrict out)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    __global const int *m = kmap + (size_t)i * 27;
    for (int co = 0; co < cout; co++) {
        float acc = bias[co];
        for (int k = 0; k < 27; k++) {
            int j = m[k];
            if (j < 0) continue;
            __global const float *x = in + (size_t)j * cin;
            __global const float *wk = w + (k * cin) * cout + co;
            for (int ci = 0; ci < cin; ci++) acc = mad(x[ci], wk[ci * cout], acc);
        }
        out[(size_t)i * cout + co] = acc;
    }
}
