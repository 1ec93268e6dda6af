/* Input gradient of the per-voxel affine layer (reference: sv_ref_lin_bwd_data,
 * src/nn_ref_bwd.c): din[i][c] = sum_o dout[i][o] * w[c][o]. Weight and bias gradients
 * are in wgrad_bwd.cl. */

/* cin = cout = 16, on wt[16][16] = w transposed (bwd_transpose). */
__kernel void lin_bwd_data_16_16(const uint n, __global const float16 *restrict dout,
                                 __global const float16 *restrict wt,
                                 __global float16 *restrict din)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    float16 g = dout[i];
    float16 a0 = (float16)(0.0f), a1 = (float16)(0.0f);
    a0 = mad((float16)(g.s0), wt[0], a0);
    a1 = mad((float16)(g.s1), wt[1], a1);
    a0 = mad((float16)(g.s2), wt[2], a0);
    a1 = mad((float16)(g.s3), wt[3], a1);
    a0 = mad((float16)(g.s4), wt[4], a0);
    a1 = mad((float16)(g.s5), wt[5], a1);
    a0 = mad((float16)(g.s6), wt[6], a0);
    a1 = mad((float16)(g.s7), wt[7], a1);
    a0 = mad((float16)(g.s8), wt[8], a0);
    a1 = mad((float16)(g.s9), wt[9], a1);
    a0 = mad((float16)(g.sa), wt[10], a0);
    a1 = mad((float16)(g.sb), wt[11], a1);
    a0 = mad((float16)(g.sc), wt[12], a0);
    a1 = mad((float16)(g.sd), wt[13], a1);
    a0 = mad((float16)(g.se), wt[14], a0);
    a1 = mad((float16)(g.sf), wt[15], a1);
    din[i] = a0 + a1;
}

/* cin = 16, cout = 1: din[i] = dout[i] * w, w[16][1] read as one float16. */
__kernel void lin_bwd_data_16_1(const uint n, __global const float *restrict dout,
                                __global const float16 *restrict w,
                                __global float16 *restrict din)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    din[i] = (float16)(dout[i]) * w[0];
}

/* cin = 1, cout = 16: din[i] = dot(dout[i], w), as a tree. */
__kernel void lin_bwd_data_1_16(const uint n, __global const float16 *restrict dout,
                                __global const float16 *restrict w,
                                __global float *restrict din)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    float16 q = dout[i] * w[0];
    float8 u = q.lo + q.hi;
    float4 v = u.lo + u.hi;
    float2 h = v.lo + v.hi;
    din[i] = h.x + h.y;
}

/* Any other cin, cout, straight from w[cin][cout]. */
__kernel void lin_bwd_data_any(const uint n, const int cin, const int cout,
                               __global const float *restrict dout,
                               __global const float *restrict w, __global float *restrict din)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    __global const float *g = dout + (size_t)i * cout;
    for (int c = 0; c < cin; c++) {
        float acc = 0.0f;
        for (int o = 0; o < cout; o++) acc = mad(g[o], w[c * cout + o], acc);
        din[(size_t)i * cin + c] = acc;
    }
}
