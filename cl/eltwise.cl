/* Element-wise layers over count floats (references: sv_ref_relu, sv_ref_add in
 * src/nn_ref.c). Each work-item handles 16 consecutive floats; out may alias an input. */

__kernel void relu(const uint count, __global const float *in, __global float *out)
{
    uint i = get_global_id(0);
    size_t b = (size_t)i * 16;
    if (b + 16 <= count) {
        vstore16(fmax(vload16(i, in), (float16)(0.0f)), i, out);
    } else {
        for (size_t e = b; e < count; e++) out[e] = fmax(in[e], 0.0f);
    }
}

__kernel void add(const uint count, __global const float *a, __global const float *b,
                  __global float *out)
{
    uint i = get_global_id(0);
    size_t s = (size_t)i * 16;
    if (s + 16 <= count) {
        vstore16(vload16(i, a) + vload16(i, b), i, out);
    } else {
        for (size_t e = s; e < count; e++) out[e] = a[e] + b[e];
    }
}
