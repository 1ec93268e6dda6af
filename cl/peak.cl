/* FP32 throughput probe: 12 independent multiply-add chains of the device's native float
 * vector (PEAK_W lanes, from the host: 8 for AVX2, 16 for AVX-512), enough to cover the
 * FMA latency of two pipes while every chain stays in a register (24 float16 chains
 * spilled on AVX2's 16 registers and read 40% of the real peak), 2 * PEAK_W * 12 flops
 * per iteration. a and b are kernel arguments so nothing folds. */
#ifndef PEAK_W
#define PEAK_W 16
#endif
#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
typedef CAT(float, PEAK_W) vec;
#define CHAINS(X) X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7) X(8) X(9) X(10) X(11)
#define DECL(c) vec x##c = s + (float)(c);
#define STEP(c) x##c = mad(x##c, a, b);
#define SUM(c) t += x##c;

__kernel void fma_peak(const int iters, const float a, const float b, __global float *out)
{
    vec s = (vec)((float)get_global_id(0) * 1e-7f);
    CHAINS(DECL)
    for (int i = 0; i < iters; i++) {
        CHAINS(STEP)
    }
    vec t = (vec)(0.0f);
    CHAINS(SUM)
    float lanes[PEAK_W], r = 0.0f;
    CAT(vstore, PEAK_W)(t, 0, lanes);
    for (int l = 0; l < PEAK_W; l++) r += lanes[l];
    out[get_global_id(0)] = r;
}
