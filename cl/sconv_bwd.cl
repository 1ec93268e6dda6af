/* Input gradient of the submanifold 3x3x3 convolution (reference: sv_ref_sconv3_bwd_data,
 * src/nn_ref_bwd.c). The kernel map is symmetric, so voxel j gathers the output
 * gradients of its neighbours: din[j][c] = sum_k sum_o dout[kmap[j][k]][o] *
 * w[26 - k][c][o]. One work-item per voxel, fixed order, no atomics. The weight and bias
 * gradients are in wgrad_bwd.cl. */

/* cin = cout = 16: the forward's gather (gather27_16, cl/gather16.cl) on wt[27][16][16] =
 * the flipped, transposed weights (bwd_transpose). */
__kernel void sconv3_bwd_data_16_16(const uint n, __global const int *restrict kmap,
                                    __global const float *restrict dout,
                                    __global const float16 *restrict wt,
                                    __global float16 *restrict din)
{
#if SV_NATIVE_FLOAT >= 16 /* two voxels a work-item, as the forward: the host launches (n + 1) / 2 */
    uint j = 2 * get_global_id(0);
    if (j >= n) return;
    float16 o0, o1;
    gather27_16x2(kmap + (size_t)j * 27, j + 1 < n ? kmap + (size_t)(j + 1) * 27 : 0, dout, wt, (float16)(0.0f),
                  &o0, &o1);
    din[j] = o0;
    if (j + 1 < n) din[j + 1] = o1;
#else
    uint j = get_global_id(0);
    if (j >= n) return;
    din[j] = gather27_16(kmap + (size_t)j * 27, dout, wt, (float16)(0.0f));
#endif
}

/* cin = 16, cout = 1 (the SDF head): w[27][16][1] is one float16 row per tap, so a
 * voxel's gradient is a sum of 27 scaled rows, in tap order like the generic kernel. */
__kernel void sconv3_bwd_data_16_1(const uint n, __global const int *restrict kmap,
                                   __global const float *restrict dout,
                                   __global const float16 *restrict w,
                                   __global float16 *restrict din)
{
    uint j = get_global_id(0);
    if (j >= n) return;
    __global const int *m = kmap + (size_t)j * 27;
    float16 a = (float16)(0.0f);
    for (int k = 0; k < 27; k++) {
        int i = m[k];
        if (i >= 0) a = mad((float16)(dout[i]), w[26 - k], a);
    }
    din[j] = a;
}

/* Any other cin, cout: straight from w[27][cin][cout]. */
__kernel void sconv3_bwd_data_any(const uint n, const int cin, const int cout,
                                  __global const int *restrict kmap,
                                  __global const float *restrict dout,
                                  __global const float *restrict w, __global float *restrict din)
{
    uint j = get_global_id(0);
    if (j >= n) return;
    __global const int *m = kmap + (size_t)j * 27;
    for (int c = 0; c < cin; c++) {
        float acc = 0.0f;
        for (int k = 0; k < 27; k++) {
            int i = m[k];
            if (i < 0) continue;
            __global const float *g = dout + (size_t)i * cout;
            __global const float *wk = w + ((26 - k) * cin + c) * cout;
            for (int o = 0; o < cout; o++) acc = mad(g[o], wk[o], acc);
        }
        din[(size_t)j * cin + c] = acc;
    }
}
