/* Input gradients of the stride-2 layers (references: sv_ref_down_bwd_data,
 * sv_ref_up_bwd_data, src/nn_ref_bwd.c), gathered through the inverse maps of
 * src/nn_grad_maps.h: one work-item per input voxel, fixed order, no atomics. Weight and
 * bias gradients are in wgrad_bwd.cl. wt[8][cout][cin]: w with each tap transposed. */

/* Down 16->16: input j has one parent, (p, t) = inv[j]: din[j] = W[t] * dout[p]. */
__kernel void down_bwd_data_16_16(const uint n, __global const int2 *restrict inv,
                                  __global const float *restrict dout,
                                  __global const float16 *restrict wt,
                                  __global float16 *restrict din)
{
    uint j = get_global_id(0);
    if (j >= n) return;
    int2 m = inv[j];
    __global const float *g = dout + (size_t)m.x * 16;
    __global const float16 *r = wt + m.y * 16;
    float16 a0 = (float16)(0.0f), a1 = (float16)(0.0f), a2 = (float16)(0.0f), a3 = (float16)(0.0f);
    a0 = mad((float16)(g[0]), r[0], a0);
    a1 = mad((float16)(g[1]), r[1], a1);
    a2 = mad((float16)(g[2]), r[2], a2);
    a3 = mad((float16)(g[3]), r[3], a3);
    a0 = mad((float16)(g[4]), r[4], a0);
    a1 = mad((float16)(g[5]), r[5], a1);
    a2 = mad((float16)(g[6]), r[6], a2);
    a3 = mad((float16)(g[7]), r[7], a3);
    a0 = mad((float16)(g[8]), r[8], a0);
    a1 = mad((float16)(g[9]), r[9], a1);
    a2 = mad((float16)(g[10]), r[10], a2);
    a3 = mad((float16)(g[11]), r[11], a3);
    a0 = mad((float16)(g[12]), r[12], a0);
    a1 = mad((float16)(g[13]), r[13], a1);
    a2 = mad((float16)(g[14]), r[14], a2);
    a3 = mad((float16)(g[15]), r[15], a3);
    din[j] = (a0 + a1) + (a2 + a3);
}

/* Down, any other cin, cout, straight from w[8][cin][cout]. */
__kernel void down_bwd_data_any(const uint n, const int cin, const int cout,
                                __global const int *restrict inv,
                                __global const float *restrict dout,
                                __global const float *restrict w, __global float *restrict din)
{
    uint j = get_global_id(0);
    if (j >= n) return;
    __global const float *g = dout + (size_t)inv[2 * (size_t)j] * cout;
    __global const float *wk = w + inv[2 * (size_t)j + 1] * cin * cout;
    for (int c = 0; c < cin; c++) {
        float acc = 0.0f;
        for (int o = 0; o < cout; o++) acc = mad(g[o], wk[c * cout + o], acc);
        din[(size_t)j * cin + c] = acc;
    }
}

/* Up 16->16: parent p gathers its up to 8 children ch[p][t] (-1: none):
 * din[p] = sum_t W[t] * dout[ch[p][t]]. */
__kernel void up_bwd_data_16_16(const uint n, __global const int *restrict children,
                                __global const float *restrict dout,
                                __global const float16 *restrict wt,
                                __global float16 *restrict din)
{
    uint p = get_global_id(0);
    if (p >= n) return;
    __global const int *m = children + (size_t)p * 8;
    float16 a0 = (float16)(0.0f), a1 = (float16)(0.0f), a2 = (float16)(0.0f), a3 = (float16)(0.0f);
    for (int t = 0; t < 8; t++) {
        int o = m[t];
        if (o < 0) continue;
        __global const float *g = dout + (size_t)o * 16;
        __global const float16 *r = wt + t * 16;
        a0 = mad((float16)(g[0]), r[0], a0);
        a1 = mad((float16)(g[1]), r[1], a1);
        a2 = mad((float16)(g[2]), r[2], a2);
        a3 = mad((float16)(g[3]), r[3], a3);
        a0 = mad((float16)(g[4]), r[4], a0);
        a1 = mad((float16)(g[5]), r[5], a1);
        a2 = mad((float16)(g[6]), r[6], a2);
        a3 = mad((float16)(g[7]), r[7], a3);
        a0 = mad((float16)(g[8]), r[8], a0);
        a1 = mad((float16)(g[9]), r[9], a1);
        a2 = mad((float16)(g[10]), r[10], a2);
        a3 = mad((float16)(g[11]), r[11], a3);
        a0 = mad((float16)(g[12]), r[12], a0);
        a1 = mad((float16)(g[13]), r[13], a1);
        a2 = mad((float16)(g[14]), r[14], a2);
        a3 = mad((float16)(g[15]), r[15], a3);
    }
    din[p] = (a0 + a1) + (a2 + a3);
}

/* Up, any other cin, cout, straight from w[8][cin][cout]. */
__kernel void up_bwd_data_any(const uint n, const int cin, const int cout,
                              __global const int *restrict children,
                              __global const float *restrict dout,
                              __global const float *restrict w, __global float *restrict din)
{
    uint p = get_global_id(0);
    if (p >= n) return;
    __global const int *m = children + (size_t)p * 8;
    for (int c = 0; c < cin; c++) {
        float acc = 0.0f;
        for (int t = 0; t < 8; t++) {
            int o = m[t];
            if (o < 0) continue;
            __global const float *g = dout + (size_t)o * cout;
            __global const float *wk = w + (t * cin + c) * cout;
            for (int q = 0; q < cout; q++) acc = mad(g[q], wk[q], acc);
        }
        din[(size_t)p * cin + c] = acc;
    }
}
