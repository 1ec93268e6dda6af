/* Occupancy top-k (reference: sv_ref_topk, src/nn_ref.c) as an exact radix select on
 * integers only: the logits are read as their bits and mapped to order-preserving
 * keys (sv_logit_key); the host picks the k-th largest key T a byte at a time from
 * histograms (topk_hist, mode 0), then the cut index among the keys equal to T (mode 1),
 * and topk_mark writes the kept set. Integer atomics only, so the counts, and with
 * them the result, are exact and deterministic. */

inline uint logit_key(uint u)
{
    return (u & 0x80000000u) ? ~u : (u | 0x80000000u);
}

/* Adds to hist[256] the counts of byte (v >> shift) & 255 over the values v with
 * (v & pmask) == prefix, where v = key (mode 0) or v = index over keys equal to t
 * (mode 1). Any global size (items stride over n); n <= 2^31. */
__kernel void topk_hist(const uint n, __global const uint *restrict logits, const uint mode,
                        const uint prefix, const uint pmask, const uint shift, const uint t,
                        __global uint *restrict hist)
{
    __local uint h[256];
    for (uint b = get_local_id(0); b < 256; b += get_local_size(0)) h[b] = 0;
    barrier(CLK_LOCAL_MEM_FENCE);
    for (uint i = get_global_id(0); i < n; i += get_global_size(0)) {
        uint key = logit_key(logits[i]);
        uint v = key;
        if (mode != 0) {
            if (key != t) continue;
            v = i;
        }
        if ((v & pmask) == prefix) atomic_inc(&h[(v >> shift) & 255u]);
    }
    barrier(CLK_LOCAL_MEM_FENCE);
    for (uint b = get_local_id(0); b < 256; b += get_local_size(0))
        if (h[b]) atomic_add(&hist[b], h[b]);
}

/* keep[i] = key > t, or key == t and i <= icut. */
__kernel void topk_mark(const uint n, __global const uint *restrict logits, const uint t,
                        const uint icut, __global uchar *restrict keep)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    uint key = logit_key(logits[i]);
    keep[i] = (uchar)(key > t || (key == t && i <= icut));
}
