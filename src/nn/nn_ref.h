/* Plain C reference implementations of the network's layer kernels. Every OpenCL kernel
 * (cl/) is checked against these (tests/checkkernels/layers.c). Features are row-major
 * [n][channels] float32. */
#ifndef SIRVDB_NN_REF_H
#define SIRVDB_NN_REF_H

#include <stddef.h>
#include <stdint.h>

/* Submanifold 3x3x3 convolution with bias, gathered through kmap ([n][27], see
 * sparse.h): out[i][o] = bias[o] + sum_k sum_c in[kmap[i][k]][c] * w[k][c][o] over
 * k with kmap[i][k] >= 0. w: [27][cin][cout]. out must not alias in. */
void sv_ref_sconv3(const int32_t *kmap, size_t n, const float *in, int cin, const float *w,
                   const float *bias, int cout, float *out);

/* Per-voxel affine: out[i][o] = bias[o] + sum_c in[i][c] * w[c][o]. w: [cin][cout].
 * out must not alias in. */
void sv_ref_lin(size_t n, const float *in, int cin, const float *w, const float *bias,
                int cout, float *out);

/* out[i] = max(in[i], 0) over count floats (out may equal in). */
void sv_ref_relu(size_t count, const float *in, float *out);

/* out[i] = a[i] + b[i] over count floats (out may equal a or b). */
void sv_ref_add(size_t count, const float *a, const float *b, float *out);

/* Down (sparse conv kernel 2, stride 2) with bias, gathered through map ([nout][8], see
 * sv_down_map): out[o][co] = bias[co] + sum_c sum_ci in[map[o][c]][ci] * w[c][ci][co]
 * over children c with map[o][c] >= 0. w: [8][cin][cout]. */
void sv_ref_down(const int32_t *map, size_t nout, const float *in, int cin, const float *w,
                 const float *bias, int cout, float *out);

/* Up (transposed conv kernel 2, stride 2) with bias, through map ([nout][2] = parent,
 * child offset; see sv_up_map): out[o][co] = bias[co] + sum_ci in[p][ci] * w[c][ci][co].
 * w: [8][cin][cout]. */
void sv_ref_up(const int32_t *map, size_t nout, const float *in, int cin, const float *w,
               const float *bias, int cout, float *out);

/* The total order of logits used by top-k: the float's bits mapped to an unsigned key
 * that orders like the float (-0.0 just below +0.0; NaNs beyond the infinities). */
static inline uint32_t sv_logit_key(float f)
{
    union { float f; uint32_t u; } v = {f};
    return (v.u & 0x80000000u) ? ~v.u : (v.u | 0x80000000u);
}

/* Occupancy top-k: keep[i] = 1 for exactly min(k, n) of the n logits, the highest keys
 * (sv_logit_key), equal keys broken by the lower index; 0 for the rest. Returns 0, or -1
 * (out of memory, error recorded). */
int sv_ref_topk(const float *logits, size_t n, size_t k, uint8_t *keep);

#endif
