/* Stride-2 resampling with bias (references: sv_ref_down, sv_ref_up, src/nn_ref.c).
 * Weights w[8][cin][cout] by child offset c = dx | dy << 1 | dz << 2, bias[cout],
 * features [n][c] row-major, float32. One work-item per output voxel, gathering (no
 * atomics, fixed summation order). */

/* Down 16->16: output i gathers its up to 8 children through map[nout][8] (-1: none). */
__kernel void down_16_16(const uint n, __global const int *restrict map,
                         __global const float *restrict in,
                         __global const float16 *restrict w,
                         __global const float16 *restrict bias,
                         __global float16 *restrict out)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    __global const int *m = map + (size_t)i * 8;
    float16 a0 = bias[0], a1 = (float16)(0.0f), a2 = (float16)(0.0f), a3 = (float16)(0.0f);
    for (int k = 0; k < 8; k++) {
        int j = m[k];
        if (j < 0) continue;
        __global const float *x = in + (size_t)j * 16;
        __global const float16 *r = w + k * 16;
        a0 = mad((float16)(x[0]), r[0], a0);
        a1 = mad((float16)(x[1]), r[1], a1);
        a2 = mad((float16)(x[2]), r[2], a2);
        a3 = mad((float16)(x[3]), r[3], a3);
        a0 = mad((float16)(x[4]), r[4], a0);
        a1 = mad((float16)(x[5]), r[5], a1);
        a2 = mad((float16)(x[6]), r[6], a2);
        a3 = mad((float16)(x[7]), r[7], a3);
        a0 = mad((float16)(x[8]), r[8], a0);
        a1 = mad((float16)(x[9]), r[9], a1);
        a2 = mad((float16)(x[10]), r[10], a2);
        a3 = mad((float16)(x[11]), r[11], a3);
        a0 = mad((float16)(x[12]), r[12], a0);
        a1 = mad((float16)(x[13]), r[13], a1);
        a2 = mad((float16)(x[14]), r[14], a2);
        a3 = mad((float16)(x[15]), r[15], a3);
    }
    out[i] = (a0 + a1) + (a2 + a3);
}

/* Down, any other cin, cout. */
__kernel void down_any(const uint n, const int cin, const int cout,
                       __global const int *restrict map, __global const float *restrict in,
                       __global const float *restrict w, __global const float *restrict bias,
                       __global float *restrict out)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    __global const int *m = map + (size_t)i * 8;
    for (int co = 0; co < cout; co++) {
        float acc = bias[co];
        for (int k = 0; k < 8; k++) {
            int j = m[k];
            if (j < 0) continue;
            __global const float *x = in + (size_t)j * cin;
            __global const float *wk = w + (k * cin) * cout + co;
            for (int ci = 0; ci < cin; ci++) acc = mad(x[ci], wk[ci * cout], acc);
        }
        out[(size_t)i * cout + co] = acc;
    }
}

/* Up 16->16: output i = bias + W[c]^T * in[p], (p, c) = map[i]. */
__kernel void up_16_16(const uint n, __global const int2 *restrict map,
                       __global const float *restrict in,
                       __global const float16 *restrict w,
                       __global const float16 *restrict bias,
                       __global float16 *restrict out)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    int2 m = map[i];
    __global const float *x = in + (size_t)m.x * 16;
    __global const float16 *r = w + m.y * 16;
    float16 a0 = bias[0], a1 = (float16)(0.0f), a2 = (float16)(0.0f), a3 = (float16)(0.0f);
    a0 = mad((float16)(x[0]), r[0], a0);
    a1 = mad((float16)(x[1]), r[1], a1);
    a2 = mad((float16)(x[2]), r[2], a2);
    a3 = mad((float16)(x[3]), r[3], a3);
    a0 = mad((float16)(x[4]), r[4], a0);
    a1 = mad((float16)(x[5]), r[5], a1);
    a2 = mad((float16)(x[6]), r[6], a2);
    a3 = mad((float16)(x[7]), r[7], a3);
    a0 = mad((float16)(x[8]), r[8], a0);
    a1 = mad((float16)(x[9]), r[9], a1);
    a2 = mad((float16)(x[10]), r[10], a2);
    a3 = mad((float16)(x[11]), r[11], a3);
    a0 = mad((float16)(x[12]), r[12], a0);
    a1 = mad((float16)(x[13]), r[13], a1);
    a2 = mad((float16)(x[14]), r[14], a2);
    a3 = mad((float16)(x[15]), r[15], a3);
    out[i] = (a0 + a1) + (a2 + a3);
}

/* Up, any other cin, cout. */
__kernel void up_any(const uint n, const int cin, const int cout,
                     __global const int *restrict map, __global const float *restrict in,
                     __global const float *restrict w, __global const float *restrict bias,
                     __global float *restrict out)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    __global const float *x = in + (size_t)map[2 * (size_t)i] * cin;
    __global const float *wk = w + (map[2 * (size_t)i + 1] * cin) * cout;
    for (int co = 0; co < cout; co++) {
        float acc = bias[co];
        for (int ci = 0; ci < cin; ci++) acc = mad(x[ci], wk[ci * cout + co], acc);
        out[(size_t)i * cout + co] = acc;
    }
}
