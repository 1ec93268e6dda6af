/* Plain C references of the backward passes of the layers of nn_ref.h. Every backward
 * OpenCL kernel (cl/ *_bwd.cl) is checked against these (tests/checkkernels/layers.c), and these
 * against finite differences of double-precision forwards (tests/test_grad.c).
 *
 * Naming: for a forward out = f(in; w, bias), dout = dL/dout is given and the functions
 * return din = dL/din ("data"), dw = dL/dw ("weight") and dbias = dL/dbias. cin, cout and
 * the layouts of w, in and out are the forward's. Every result is overwritten, not
 * accumulated, and must not alias an input. Each output element is a gather (a sum in a
 * fixed order), never a scatter.
 *
 * Add (the residual x + branch): din_a = din_b = dout, so it has no backward function;
 * the residual's input gradient is dout + (the branch's din), summed with sv_ref_add. */
#ifndef SIRVDB_NN_REF_BWD_H
#define SIRVDB_NN_REF_BWD_H

#include <stddef.h>
#include <stdint.h>

/* The bias gradient of every layer with bias (SConv3, Lin, Down, Up) over its n output
 * voxels: dbias[o] = sum_i dout[i][o]. */
void sv_ref_bias_bwd(size_t n, const float *dout, int cout, float *dbias);

/* SConv3 input gradient: din[j][c] = sum_k sum_o dout[kmap[j][k]][o] * w[26 - k][c][o].
 * Relies on the submanifold map being symmetric (kmap[i][k] == j exactly when
 * kmap[j][26 - k] == i), which sv_kmap_build's maps are: it is the forward with the taps
 * flipped and each tap's matrix transposed. */
void sv_ref_sconv3_bwd_data(const int32_t *kmap, size_t n, const float *dout, int cin,
                            const float *w, int cout, float *din);

/* SConv3 weight gradient: dw[k][c][o] = sum_i in[kmap[i][k]][c] * dout[i][o]. */
void sv_ref_sconv3_bwd_weight(const int32_t *kmap, size_t n, const float *in, int cin,
                              const float *dout, int cout, float *dw);

/* Lin input gradient: din[i][c] = sum_o dout[i][o] * w[c][o]. */
void sv_ref_lin_bwd_data(size_t n, const float *dout, int cin, const float *w, int cout,
                         float *din);

/* Lin weight gradient: dw[c][o] = sum_i in[i][c] * dout[i][o]. */
void sv_ref_lin_bwd_weight(size_t n, const float *in, int cin, const float *dout, int cout,
                           float *dw);

/* ReLU: din[i] = x[i] > 0 ? dout[i] : 0 over count floats. x is the forward's input or
 * its output (out > 0 exactly where in > 0), so an in-place forward loses nothing. */
void sv_ref_relu_bwd(size_t count, const float *x, const float *dout, float *din);

/* Down input gradient over the nin input voxels: din[j][c] = sum_o dout[p][o] *
 * w[t][c][o], (p, t) = inv[j] (sv_down_inverse: each input has one parent). */
void sv_ref_down_bwd_data(const int32_t *inv, size_t nin, const float *dout, int cin,
                          const float *w, int cout, float *din);

/* Down weight gradient over the nout outputs of map ([nout][8]):
 * dw[t][c][o] = sum_p in[map[p][t]][c] * dout[p][o] over map[p][t] >= 0. */
void sv_ref_down_bwd_weight(const int32_t *map, size_t nout, const float *in, int cin,
                            const float *dout, int cout, float *dw);

/* Up input gradient over the nin parents: din[p][c] = sum_t sum_o dout[ch[p][t]][o] *
 * w[t][c][o] over children ch[p][t] >= 0 (children: [nin][8], sv_up_children). */
void sv_ref_up_bwd_data(const int32_t *children, size_t nin, const float *dout, int cin,
                        const float *w, int cout, float *din);

/* Up weight gradient: dw[t][c][o] = sum_p in[p][c] * dout[ch[p][t]][o] over
 * ch[p][t] >= 0. */
void sv_ref_up_bwd_weight(const int32_t *children, size_t nin, const float *in, int cin,
                          const float *dout, int cout, float *dw);

#endif
