/* Double-precision twins of the layer forwards, written from the definitions in
 * src/nn/nn_ref.h, for the finite-difference gradient checks (test_grad per layer,
 * test_grad_net for the whole network). Weights [taps][cin][cout], as nn_ref.h. */
#ifndef SIRVDB_TEST_TWIN_H
#define SIRVDB_TEST_TWIN_H

#include <stddef.h>
#include <stdint.h>

#include "sparse.h"

/* Submanifold 3x3x3 convolution over the kernel map kmap [n][27] (-1: no neighbour). */
void d_sconv3(const int32_t *kmap, size_t n, const double *in, int cin, const double *w,
              const double *b, int cout, double *out);
/* Per-voxel affine map. */
void d_lin(size_t n, const double *in, int cin, const double *w, const double *b, int cout,
           double *out);
/* max(x, 0) elementwise (in == out allowed). */
void d_relu(size_t count, const double *in, double *out);
/* Kernel 2 stride 2 down-sampling over map [nout][8] (child rows, -1: absent). */
void d_down(const int32_t *map, size_t nout, const double *in, int cin, const double *w,
            const double *b, int cout, double *out);
/* Transposed kernel 2 stride 2 over map [nout][2] (parent row, child slot). */
void d_up(const int32_t *map, size_t nout, const double *in, int cin, const double *w,
          const double *b, int cout, double *out);

/* A training crop: the sphere shell of radius r around (c, c, c), t = clamp((|p - c| - r)
 * / tau, -1, 1) over |dist| < tau, tau = sqrt(3) voxels, canonical order. Returns 0 or -1
 * (out of memory; free with sv_sparse_free either way). */
int test_shell(sv_sparse *s, double c, double r);

/* malloc that ends the test with "FAIL out of memory" instead of returning NULL. */
void *test_xmalloc(size_t bytes);

#endif
