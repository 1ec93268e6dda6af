/* Submanifold 3x3x3 sparse convolution with bias (reference: sv_ref_sconv3, src/nn_ref.c).
 * One work-item per output voxel; it gathers its 27 neighbours through the kernel map
 * kmap[n][27] (-1: no neighbour), so no atomics and a fixed summation order.
 * Weights w[27][cin][cout], bias[cout], features [n][c] row-major, float32. */

/* cin = cout = 16: one float16 row per input channel, each input channel a broadcast
 * scalar load; eight accumulators so that the multiply-adds of one neighbour do not
 * form a single dependent chain (the FMA latency would bound it). */
__kernel void sconv3_16_16(const uint n, __global const int *restrict kmap,
                           __global const float *restrict in,
                           __global const float16 *restrict w,
                           __global const float16 *restrict bias,
                           __global float16 *restrict out)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    __global const int *m = kmap + (size_t)i * 27;
    float16 a0 = bias[0], a1 = (float16)(0.0f), a2 = (float16)(0.0f), a3 = (float16)(0.0f);
    float16 a4 = (float16)(0.0f), a5 = (float16)(0.0f), a6 = (float16)(0.0f), a7 = (float16)(0.0f);
    for (int k = 0; k < 27; k++) {
        int j = m[k];
        if (j < 0) continue;
        __global const float *x = in + (size_t)j * 16;
        __global const float16 *r = w + k * 16;
        a0 = mad((float16)(x[0]), r[0], a0);
        a1 = mad((float16)(x[1]), r[1], a1);
        a2 = mad((float16)(x[2]), r[2], a2);
        a3 = mad((float16)(x[3]), r[3], a3);
        a4 = mad((float16)(x[4]), r[4], a4);
        a5 = mad((float16)(x[5]), r[5], a5);
        a6 = mad((float16)(x[6]), r[6], a6);
        a7 = mad((float16)(x[7]), r[7], a7);
        a0 = mad((float16)(x[8]), r[8], a0);
        a1 = mad((float16)(x[9]), r[9], a1);
        a2 = mad((float16)(x[10]), r[10], a2);
        a3 = mad((float16)(x[11]), r[11], a3);
        a4 = mad((float16)(x[12]), r[12], a4);
        a5 = mad((float16)(x[13]), r[13], a5);
        a6 = mad((float16)(x[14]), r[14], a6);
        a7 = mad((float16)(x[15]), r[15], a7);
    }
    out[i] = ((a0 + a1) + (a2 + a3)) + ((a4 + a5) + (a6 + a7));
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
