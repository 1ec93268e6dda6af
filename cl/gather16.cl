/* The 16 -> 16 gather shared by the SConv3 forward and input-gradient kernels.
 * SV_NATIVE_FLOAT is the device's native float vector width, set by the host at build:
 * 16 where a float16 fills one of 32 registers (AVX-512), 8 where it takes two of 16
 * (AVX2). The multiply-adds are spread over independent accumulators so the FMA latency
 * does not bound the loop: eight float16 fit AVX-512's registers; on AVX2 eight would be
 * all 16 registers and spill, four keep the weights' and inputs' registers free (SConv3
 * 16->16 forward on homer's band 26-30 -> 21.5 ms, 58% -> 66% of the measured peak;
 * the network's SConv3 time -17%, benchmarks/NET.md). */
#ifndef SV_NATIVE_FLOAT
#define SV_NATIVE_FLOAT 16
#endif

/* init + sum over the 27 taps k with m[k] >= 0 of sum_c x[m[k]][c] * w[k * 16 + c], the
 * rows of x being 16 floats; per accumulator in tap then channel order. */
inline float16 gather27_16(__global const int *restrict m, __global const float *restrict x,
                           __global const float16 *restrict w, float16 init)
{
    float16 a0 = init, a1 = (float16)(0.0f), a2 = (float16)(0.0f), a3 = (float16)(0.0f);
#if SV_NATIVE_FLOAT >= 16
    float16 a4 = (float16)(0.0f), a5 = (float16)(0.0f), a6 = (float16)(0.0f), a7 = (float16)(0.0f);
#endif
    for (int k = 0; k < 27; k++) {
        int j = m[k];
        if (j < 0) continue;
        __global const float *v = x + (size_t)j * 16;
        __global const float16 *r = w + k * 16;
#if SV_NATIVE_FLOAT >= 16
        a0 = mad((float16)(v[0]), r[0], a0);
        a1 = mad((float16)(v[1]), r[1], a1);
        a2 = mad((float16)(v[2]), r[2], a2);
        a3 = mad((float16)(v[3]), r[3], a3);
        a4 = mad((float16)(v[4]), r[4], a4);
        a5 = mad((float16)(v[5]), r[5], a5);
        a6 = mad((float16)(v[6]), r[6], a6);
        a7 = mad((float16)(v[7]), r[7], a7);
        a0 = mad((float16)(v[8]), r[8], a0);
        a1 = mad((float16)(v[9]), r[9], a1);
        a2 = mad((float16)(v[10]), r[10], a2);
        a3 = mad((float16)(v[11]), r[11], a3);
        a4 = mad((float16)(v[12]), r[12], a4);
        a5 = mad((float16)(v[13]), r[13], a5);
        a6 = mad((float16)(v[14]), r[14], a6);
        a7 = mad((float16)(v[15]), r[15], a7);
#else
        a0 = mad((float16)(v[0]), r[0], a0);
        a1 = mad((float16)(v[1]), r[1], a1);
        a2 = mad((float16)(v[2]), r[2], a2);
        a3 = mad((float16)(v[3]), r[3], a3);
        a0 = mad((float16)(v[4]), r[4], a0);
        a1 = mad((float16)(v[5]), r[5], a1);
        a2 = mad((float16)(v[6]), r[6], a2);
        a3 = mad((float16)(v[7]), r[7], a3);
        a0 = mad((float16)(v[8]), r[8], a0);
        a1 = mad((float16)(v[9]), r[9], a1);
        a2 = mad((float16)(v[10]), r[10], a2);
        a3 = mad((float16)(v[11]), r[11], a3);
        a0 = mad((float16)(v[12]), r[12], a0);
        a1 = mad((float16)(v[13]), r[13], a1);
        a2 = mad((float16)(v[14]), r[14], a2);
        a3 = mad((float16)(v[15]), r[15], a3);
#endif
    }
#if SV_NATIVE_FLOAT >= 16
    return ((a0 + a1) + (a2 + a3)) + ((a4 + a5) + (a6 + a7));
#else
    return (a0 + a1) + (a2 + a3);
#endif
}

#if SV_NATIVE_FLOAT >= 16
/* Two voxels' gathers at once (m0 and m1 their map rows; m1 NULL: none), for AVX-512's 32
 * registers: a tap's 16 weight rows are loaded once for both, which halves the loads that
 * bound the one-voxel loop. Each voxel's sums are gather27_16's, in its order (so the same
 * bits). */
#define SV_TAP1(a, v, c, r) a = mad((float16)((v)[c]), r, a)
#define SV_TAP_ROWS(DO)                                                                     \
    DO(0, a0, b0) DO(1, a1, b1) DO(2, a2, b2) DO(3, a3, b3) DO(4, a4, b4) DO(5, a5, b5)      \
    DO(6, a6, b6) DO(7, a7, b7) DO(8, a0, b0) DO(9, a1, b1) DO(10, a2, b2) DO(11, a3, b3)   \
    DO(12, a4, b4) DO(13, a5, b5) DO(14, a6, b6) DO(15, a7, b7)
#define SV_BOTH(c, a, b) { float16 rr = r[c]; SV_TAP1(a, v0, c, rr); SV_TAP1(b, v1, c, rr); }
#define SV_FIRST(c, a, b) SV_TAP1(a, v0, c, r[c]);
#define SV_SECOND(c, a, b) SV_TAP1(b, v1, c, r[c]);
inline void gather27_16x2(__global const int *restrict m0, __global const int *restrict m1,
                          __global const float *restrict x, __global const float16 *restrict w, float16 init,
                          float16 *o0, float16 *o1)
{
    float16 a0 = init, a1 = (float16)(0.0f), a2 = (float16)(0.0f), a3 = (float16)(0.0f);
    float16 a4 = (float16)(0.0f), a5 = (float16)(0.0f), a6 = (float16)(0.0f), a7 = (float16)(0.0f);
    float16 b0 = init, b1 = (float16)(0.0f), b2 = (float16)(0.0f), b3 = (float16)(0.0f);
    float16 b4 = (float16)(0.0f), b5 = (float16)(0.0f), b6 = (float16)(0.0f), b7 = (float16)(0.0f);
    for (int k = 0; k < 27; k++) {
        int j0 = m0[k], j1 = m1 ? m1[k] : -1;
        __global const float16 *r = w + k * 16;
        __global const float *v0 = x + (size_t)(j0 < 0 ? 0 : j0) * 16, *v1 = x + (size_t)(j1 < 0 ? 0 : j1) * 16;
        if (j0 >= 0 && j1 >= 0) {
            SV_TAP_ROWS(SV_BOTH)
        } else if (j0 >= 0) {
            SV_TAP_ROWS(SV_FIRST)
        } else if (j1 >= 0) {
            SV_TAP_ROWS(SV_SECOND)
        }
    }
    *o0 = ((a0 + a1) + (a2 + a3)) + ((a4 + a5) + (a6 + a7));
    *o1 = ((b0 + b1) + (b2 + b3)) + ((b4 + b5) + (b6 + b7));
}
#endif
