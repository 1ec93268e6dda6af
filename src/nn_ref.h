/* Plain C reference implementations of the network's layer kernels. Every OpenCL kernel
 * (cl/) is checked against these (tests/checkkernels.c). Features are row-major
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

#endif
