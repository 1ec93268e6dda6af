/* ReLU backward (reference: sv_ref_relu_bwd, src/nn_ref_bwd.c): din = x > 0 ? dout : 0,
 * x the forward's input or output. 16 floats per work-item; din may alias dout. */

__kernel void relu_bwd(const uint count, __global const float *x, __global const float *dout,
                       __global float *din)
{
    uint i = get_global_id(0);
    size_t b = (size_t)i * 16;
    if (b + 16 <= count) {
        vstore16(select((float16)(0.0f), vload16(i, dout), vload16(i, x) > (float16)(0.0f)), i, din);
    } else {
        for (size_t e = b; e < count; e++) din[e] = x[e] > 0.0f ? dout[e] : 0.0f;
    }
}
