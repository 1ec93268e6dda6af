/* Per-voxel affine layer (reference: sv_ref_lin, src/nn_ref.c):
 * out[i][o] = bias[o] + sum_c in[i][c] * w[c][o], w[cin][cout], float32. */

__kernel void lin_16_16(const uint n, __global const float16 *restrict in,
                        __global const float16 *restrict w,
                        __global const float16 *restrict bias,
                        __global float16 *restrict out)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    float16 x = in[i];
    float16 a0 = bias[0], a1 = (float16)(0.0f);
    a0 = mad((float16)(x.s0), w[0], a0);
    a1 = mad((float16)(x.s1), w[1], a1);
    a0 = mad((float16)(x.s2), w[2], a0);
    a1 = mad((float16)(x.s3), w[3], a1);
    a0 = mad((float16)(x.s4), w[4], a0);
    a1 = mad((float16)(x.s5), w[5], a1);
    a0 = mad((float16)(x.s6), w[6], a0);
    a1 = mad((float16)(x.s7), w[7], a1);
    a0 = mad((float16)(x.s8), w[8], a0);
    a1 = mad((float16)(x.s9), w[9], a1);
    a0 = mad((float16)(x.sa), w[10], a0);
    a1 = mad((float16)(x.sb), w[11], a1);
    a0 = mad((float16)(x.sc), w[12], a0);
    a1 = mad((float16)(x.sd), w[13], a1);
    a0 = mad((float16)(x.se), w[14], a0);
    a1 = mad((float16)(x.sf), w[15], a1);
    out[i] = a0 + a1;
}

__kernel void lin_1_16(const uint n, __global const float *restrict in,
                       __global const float16 *restrict w,
                       __global const float16 *restrict bias,
                       __global float16 *restrict out)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    out[i] = mad((float16)(in[i]), w[0], bias[0]);
}

__kernel void lin_16_1(const uint n, __global const float16 *restrict in,
                       __global const float16 *restrict w,
                       __global const float *restrict bias,
                       __global float *restrict out)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    float16 p = in[i] * w[0];
    float8 u = p.lo + p.hi;
    float4 q = u.lo + u.hi;
    float2 h = q.lo + q.hi;
    out[i] = bias[0] + (h.x + h.y);
}

/* Any other cin, cout. */
__kernel void lin_any(const uint n, const int cin, const int cout,
                      __global const float *restrict in, __global const float *restrict w,
                      __global const float *restrict bias, __global float *restrict out)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    __global const float *x = in + (size_t)i * cin;
    for (int co = 0; co < cout; co++) {
        float acc = bias[co];
        for (int ci = 0; ci < cin; ci++) acc = mad(x[ci], w[ci * cout + co], acc);
        out[(size_t)i * cout + co] = acc;
    }
}
