/* Weight and bias gradients (references: sv_ref_*_bwd_weight, sv_ref_bias_bwd in
 * src/nn_ref_bwd.c) as deterministic two-stage reductions without atomics: the rows
 * (voxels) are cut into fixed slices of `slice` rows; stage one writes one partial sum
 * per slice and weight, part[p][tap][cin][cout], each a sum over its slice's rows in row
 * order; stage two (bwd_reduce) adds the partials of each weight in slice order. The
 * result depends only on the slice length, which the host fixes, not on the device.
 * Also the weight transpose the input-gradient kernels use. float32 throughout. */

/* Gather modes of a weight gradient dw[t][c][o] = sum_r a[ia][c] * b[ib][o]:
 * A: ia = map[r][t] (SConv3, Down: rows are outputs, a is the gathered input);
 * B: ib = map[r][t] (Up: rows are parents, b is the gathered output gradient);
 * NONE: ia = ib = r (Lin, one tap). Skipped where the map holds -1. */
#define BWD_GATHER_A 0
#define BWD_GATHER_B 1
#define BWD_GATHER_NONE 2

/* cin = cout = 16. One work-item per (slice p, tap t, half h of the input channels):
 * eight float16 accumulators over the output channels, independent chains so the FMA
 * latency does not bound the loop, and b's row loaded once for all eight. With halves = 1
 * (SConv3 on devices where a float16 is one register, SV_NATIVE_FLOAT >= 16: 32 of them
 * on AVX-512) one work-item takes all 16 input channels, so each row's map entry and b's
 * row are loaded once instead of twice. Every weight's sum runs over the same rows in the
 * same order either way, so the result is the same. */
#define WGRAD_ACC(k) s##k = mad((float16)(x.s##k), y, s##k)
inline void bwd_wgrad16(const uint rows, const uint taps, const uint slice, const int mode, const uint halves,
                        __global const int *restrict map, __global const float8 *restrict a,
                        __global const float16 *restrict b, __global float16 *restrict part)
{
    uint id = get_global_id(0);
    uint h = id % halves, t = (id / halves) % taps, p = (id / halves) / taps;
    if ((size_t)p * slice >= rows) return;
    uint r0 = p * slice, r1 = min(rows, r0 + slice);
    float16 s0 = (float16)(0.0f), s1 = (float16)(0.0f), s2 = (float16)(0.0f), s3 = (float16)(0.0f);
    float16 s4 = (float16)(0.0f), s5 = (float16)(0.0f), s6 = (float16)(0.0f), s7 = (float16)(0.0f);
    float16 s8 = (float16)(0.0f), s9 = (float16)(0.0f), sa = (float16)(0.0f), sb = (float16)(0.0f);
    float16 sc = (float16)(0.0f), sd = (float16)(0.0f), se = (float16)(0.0f), sf = (float16)(0.0f);
    for (uint r = r0; r < r1; r++) {
        int ia = (int)r, ib = (int)r;
        if (mode == BWD_GATHER_A) ia = map[(size_t)r * taps + t];
        if (mode == BWD_GATHER_B) ib = map[(size_t)r * taps + t];
        if (ia < 0 || ib < 0) continue;
        float16 y = b[ib];
        if (halves == 1) {
            float16 x = ((__global const float16 *)a)[ia];
            WGRAD_ACC(0), WGRAD_ACC(1), WGRAD_ACC(2), WGRAD_ACC(3), WGRAD_ACC(4), WGRAD_ACC(5), WGRAD_ACC(6);
            WGRAD_ACC(7), WGRAD_ACC(8), WGRAD_ACC(9), WGRAD_ACC(a), WGRAD_ACC(b), WGRAD_ACC(c), WGRAD_ACC(d);
            WGRAD_ACC(e), WGRAD_ACC(f);
        } else {
            float8 x = a[(size_t)ia * 2 + h];
            WGRAD_ACC(0), WGRAD_ACC(1), WGRAD_ACC(2), WGRAD_ACC(3), WGRAD_ACC(4), WGRAD_ACC(5), WGRAD_ACC(6);
            WGRAD_ACC(7);
        }
    }
    __global float16 *dst = part + ((size_t)p * taps + t) * 16 + 8 * h;
    dst[0] = s0, dst[1] = s1, dst[2] = s2, dst[3] = s3, dst[4] = s4, dst[5] = s5, dst[6] = s6, dst[7] = s7;
    if (halves == 1)
        dst[8] = s8, dst[9] = s9, dst[10] = sa, dst[11] = sb, dst[12] = sc, dst[13] = sd, dst[14] = se, dst[15] = sf;
}

/* Any cin, cout: one work-item per (slice, tap, c, o), a scalar sum. */
inline void bwd_wgrad_any(const uint rows, const uint taps, const int cin, const int cout,
                          const uint slice, const int mode, __global const int *restrict map,
                          __global const float *restrict a, __global const float *restrict b,
                          __global float *restrict part)
{
    uint id = get_global_id(0);
    uint o = id % (uint)cout, c = id / (uint)cout % (uint)cin, q = id / (uint)cout / (uint)cin;
    uint t = q % taps, p = q / taps;
    if ((size_t)p * slice >= rows) return;
    uint r0 = p * slice, r1 = min(rows, r0 + slice);
    float s = 0.0f;
    for (uint r = r0; r < r1; r++) {
        int ia = (int)r, ib = (int)r;
        if (mode == BWD_GATHER_A) ia = map[(size_t)r * taps + t];
        if (mode == BWD_GATHER_B) ib = map[(size_t)r * taps + t];
        if (ia < 0 || ib < 0) continue;
        s = mad(a[(size_t)ia * cin + c], b[(size_t)ib * cout + o], s);
    }
    part[(((size_t)p * taps + t) * cin + c) * cout + o] = s;
}

/* SConv3 1->16 (the first layer): dw[t][0][o] = sum_r a[map[r][t]] * b[r][o]. One
 * work-item per (slice, tap) with a float16 sum over the output channels; the generic
 * kernel's 16 work-items per (slice, tap) each repeated the gather. */
__kernel void wgrad_gather_a_1_16(const uint rows, const uint taps, const uint slice,
                                  __global const int *restrict map,
                                  __global const float *restrict a,
                                  __global const float16 *restrict b,
                                  __global float16 *restrict part)
{
    uint id = get_global_id(0);
    uint t = id % taps, p = id / taps;
    if ((size_t)p * slice >= rows) return;
    uint r0 = p * slice, r1 = min(rows, r0 + slice);
    float16 s = (float16)(0.0f);
    for (uint r = r0; r < r1; r++) {
        int ia = map[(size_t)r * taps + t];
        if (ia >= 0) s = mad((float16)(a[ia]), b[r], s);
    }
    part[(size_t)p * taps + t] = s;
}

/* Thin entry points, so that each mode is compiled with its branches folded away. */
__kernel void wgrad_gather_a_16_16(const uint rows, const uint taps, const uint slice,
                                   __global const int *restrict map,
                                   __global const float8 *restrict a,
                                   __global const float16 *restrict b,
                                   __global float16 *restrict part)
{
    bwd_wgrad16(rows, taps, slice, BWD_GATHER_A, 2, map, a, b, part);
}

/* SConv3's: gather_a over 27 taps, all 16 input channels a work-item where a float16 is
 * one register (the host launches half the items). Down and Up keep the halves: with 8
 * taps and their fewer rows, half the work-items left the cores idle (checkkernels). */
#if SV_NATIVE_FLOAT >= 16
#define SCONV3_WGRAD_HALVES 1
#else
#define SCONV3_WGRAD_HALVES 2
#endif
__kernel void wgrad_sconv3_16_16(const uint rows, const uint taps, const uint slice,
                                 __global const int *restrict map,
                                 __global const float8 *restrict a,
                                 __global const float16 *restrict b,
                                 __global float16 *restrict part)
{
    bwd_wgrad16(rows, taps, slice, BWD_GATHER_A, SCONV3_WGRAD_HALVES, map, a, b, part);
}

__kernel void wgrad_gather_b_16_16(const uint rows, const uint taps, const uint slice,
                                   __global const int *restrict map,
                                   __global const float8 *restrict a,
                                   __global const float16 *restrict b,
                                   __global float16 *restrict part)
{
    bwd_wgrad16(rows, taps, slice, BWD_GATHER_B, 2, map, a, b, part);
}

__kernel void wgrad_rows_16_16(const uint rows, const uint slice,
                               __global const float8 *restrict a,
                               __global const float16 *restrict b,
                               __global float16 *restrict part)
{
    bwd_wgrad16(rows, 1, slice, BWD_GATHER_NONE, 2, 0, a, b, part);
}

__kernel void wgrad_gather_a_any(const uint rows, const uint taps, const int cin, const int cout,
                                 const uint slice, __global const int *restrict map,
                                 __global const float *restrict a,
                                 __global const float *restrict b, __global float *restrict part)
{
    bwd_wgrad_any(rows, taps, cin, cout, slice, BWD_GATHER_A, map, a, b, part);
}

__kernel void wgrad_gather_b_any(const uint rows, const uint taps, const int cin, const int cout,
                                 const uint slice, __global const int *restrict map,
                                 __global const float *restrict a,
                                 __global const float *restrict b, __global float *restrict part)
{
    bwd_wgrad_any(rows, taps, cin, cout, slice, BWD_GATHER_B, map, a, b, part);
}

__kernel void wgrad_rows_any(const uint rows, const int cin, const int cout, const uint slice,
                             __global const float *restrict a, __global const float *restrict b,
                             __global float *restrict part)
{
    bwd_wgrad_any(rows, 1, cin, cout, slice, BWD_GATHER_NONE, 0, a, b, part);
}

/* One float16 row per voxel, no gather: part[p] = sum over slice p of s[r] * v[r]
 * (with_s) or of v[r]. One work-item per slice; two accumulators (even and odd rows,
 * added at the end) so that the FMA latency does not bound the loop. */
inline void bwd_rows_vec16(const uint rows, const uint slice, const int with_s,
                           __global const float *restrict s, __global const float16 *restrict v,
                           __global float16 *restrict part)
{
    uint p = get_global_id(0);
    if ((size_t)p * slice >= rows) return;
    uint r0 = p * slice, r1 = min(rows, r0 + slice);
    float16 e = (float16)(0.0f), o = (float16)(0.0f);
    uint r = r0;
    for (; r + 1 < r1; r += 2) {
        e = with_s ? mad((float16)(s[r]), v[r], e) : e + v[r];
        o = with_s ? mad((float16)(s[r + 1]), v[r + 1], o) : o + v[r + 1];
    }
    if (r < r1) e = with_s ? mad((float16)(s[r]), v[r], e) : e + v[r];
    part[p] = e + o;
}

/* Lin 1->16 (s = in, v = dout) and 16->1 (s = dout, v = in) weight gradients: both are
 * 16 weights, [1][16] or [16][1]. */
__kernel void wgrad_rows_vec16(const uint rows, const uint slice, __global const float *restrict s,
                               __global const float16 *restrict v, __global float16 *restrict part)
{
    bwd_rows_vec16(rows, slice, 1, s, v, part);
}

/* Bias gradient of 16 channels, stage one. */
__kernel void bias_partial_16(const uint rows, const uint slice, __global const float16 *restrict dout,
                              __global float16 *restrict part)
{
    bwd_rows_vec16(rows, slice, 0, 0, dout, part);
}

/* Bias gradient, stage one: one work-item per (slice, output channel). */
__kernel void bias_partial(const uint rows, const int cout, const uint slice,
                           __global const float *restrict dout, __global float *restrict part)
{
    uint id = get_global_id(0);
    uint o = id % (uint)cout, p = id / (uint)cout;
    if ((size_t)p * slice >= rows) return;
    uint r0 = p * slice, r1 = min(rows, r0 + slice);
    float s = 0.0f;
    for (uint r = r0; r < r1; r++) s += dout[(size_t)r * cout + o];
    part[(size_t)p * cout + o] = s;
}

/* Stage two: out[e] = sum over the parts partials of e, in slice order (0 parts: 0). */
__kernel void bwd_reduce(const uint count, const uint parts, __global const float *restrict part,
                         __global float *restrict out)
{
    uint e = get_global_id(0);
    if (e >= count) return;
    float s = 0.0f;
    for (uint p = 0; p < parts; p++) s += part[(size_t)p * count + e];
    out[e] = s;
}

/* wt[t][o][c] = w[flip ? taps - 1 - t : t][c][o]: each tap's matrix transposed (and the
 * taps reversed for SConv3), so the input-gradient kernels read rows over c. */
__kernel void bwd_transpose(const uint taps, const int cin, const int cout, const int flip,
                            __global const float *restrict w, __global float *restrict wt)
{
    uint e = get_global_id(0);
    uint per = (uint)cin * (uint)cout;
    if (e >= taps * per) return;
    uint t = e / per, o = e % per / (uint)cin, c = e % (uint)cin;
    uint ts = flip ? taps - 1 - t : t;
    wt[e] = w[(size_t)ts * per + c * (uint)cout + o];
}
