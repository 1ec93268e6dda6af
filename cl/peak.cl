/* FP32 throughput probe: 24 independent float16 multiply-add chains per work-item
 * (enough to cover the FMA latency of two 512-bit pipes), 2 * 16 * 24 flops per
 * iteration. a and b are kernel arguments so nothing folds. */
#define CHAINS(X) X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7) X(8) X(9) X(10) X(11) \
    X(12) X(13) X(14) X(15) X(16) X(17) X(18) X(19) X(20) X(21) X(22) X(23)
#define DECL(c) float16 x##c = s + (float)(c);
#define STEP(c) x##c = mad(x##c, a, b);
#define SUM(c) t += x##c;

__kernel void fma_peak(const int iters, const float a, const float b, __global float *out)
{
    float16 s = (float16)((float)get_global_id(0) * 1e-7f);
    CHAINS(DECL)
    for (int i = 0; i < iters; i++) {
        CHAINS(STEP)
    }
    float16 t = (float16)(0.0f);
    CHAINS(SUM)
    float8 u = t.lo + t.hi;
    float4 v = u.lo + u.hi;
    float2 q = v.lo + v.hi;
    out[get_global_id(0)] = q.x + q.y;
}
