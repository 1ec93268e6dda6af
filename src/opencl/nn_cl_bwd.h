/* The OpenCL versions of the backward passes of nn_ref_bwd.h, on device buffers, in the
 * manner of nn_cl.h: each call enqueues on the device's in-order queue and returns
 * without waiting; same layouts and meaning as the references; 0, or -1 with an error
 * recorded. Weight and bias gradients are two-stage reductions over fixed slices of
 * voxels (cl/wgrad_bwd.cl): deterministic, no atomics, the same bits on every run.
 * An sv_cl_nn_bwd owns scratch buffers: use one per queue, from one thread. */
#ifndef SIRVDB_NN_CL_BWD_H
#define SIRVDB_NN_CL_BWD_H

#include "cl_device.h"

enum {
    SV_CLB_SCONV3_DATA_16_16,
    SV_CLB_SCONV3_DATA_16_1,
    SV_CLB_SCONV3_DATA_ANY,
    SV_CLB_LIN_DATA_16_16,
    SV_CLB_LIN_DATA_16_1,
    SV_CLB_LIN_DATA_1_16,
    SV_CLB_LIN_DATA_ANY,
    SV_CLB_DOWN_DATA_16_16,
    SV_CLB_DOWN_DATA_ANY,
    SV_CLB_UP_DATA_16_16,
    SV_CLB_UP_DATA_ANY,
    SV_CLB_RELU,
    SV_CLB_WGRAD_A_16_16,
    SV_CLB_WGRAD_SCONV3_16_16,
    SV_CLB_WGRAD_A_1_16,
    SV_CLB_WGRAD_B_16_16,
    SV_CLB_WGRAD_ROWS_16_16,
    SV_CLB_WGRAD_A_ANY,
    SV_CLB_WGRAD_B_ANY,
    SV_CLB_WGRAD_ROWS_ANY,
    SV_CLB_WGRAD_ROWS_VEC16,
    SV_CLB_BIAS_PARTIAL,
    SV_CLB_BIAS_PARTIAL_16,
    SV_CLB_REDUCE,
    SV_CLB_TRANSPOSE,
    SV_CLB_COUNT
};

typedef struct sv_cl_nn_bwd {
    const sv_cl *cl;
    cl_program prog;
    cl_kernel k[SV_CLB_COUNT];
    cl_mem wt;   /* scratch: transposed weights of the 16->16 input gradients */
    size_t wt_bytes;
    cl_mem part; /* scratch: the per-slice partial sums of the weight gradients */
    size_t part_bytes;
} sv_cl_nn_bwd;

/* Builds the kernels (cl/sconv_bwd.cl, cl/lin_bwd.cl, cl/eltwise_bwd.cl,
 * cl/resample_bwd.cl, cl/wgrad_bwd.cl) for an opened device. */
int sv_cl_nn_bwd_init(sv_cl_nn_bwd *b, const sv_cl *cl);

/* Releases the kernels, program and scratch (safe on a zeroed or failed sv_cl_nn_bwd). */
void sv_cl_nn_bwd_free(sv_cl_nn_bwd *b);

/* sv_ref_bias_bwd on the device: dbias[cout] from dout [n][cout]. */
int sv_cl_bias_bwd(sv_cl_nn_bwd *b, size_t n, cl_mem dout, int cout, cl_mem dbias);

/* sv_ref_sconv3_bwd_data on the device. kmap: int32 [n][27] (symmetric); w: [27][cin][cout]. */
int sv_cl_sconv3_bwd_data(sv_cl_nn_bwd *b, cl_mem kmap, size_t n, cl_mem dout, int cin,
                          cl_mem w, int cout, cl_mem din);

/* sv_ref_sconv3_bwd_weight on the device: dw [27][cin][cout]. */
int sv_cl_sconv3_bwd_weight(sv_cl_nn_bwd *b, cl_mem kmap, size_t n, cl_mem in, int cin,
                            cl_mem dout, int cout, cl_mem dw);

/* sv_ref_lin_bwd_data on the device. w: [cin][cout]. */
int sv_cl_lin_bwd_data(sv_cl_nn_bwd *b, size_t n, cl_mem dout, int cin, cl_mem w, int cout,
                       cl_mem din);

/* sv_ref_lin_bwd_weight on the device: dw [cin][cout]. */
int sv_cl_lin_bwd_weight(sv_cl_nn_bwd *b, size_t n, cl_mem in, int cin, cl_mem dout,
                         int cout, cl_mem dw);

/* sv_ref_relu_bwd on the device over count floats (din may alias dout). */
int sv_cl_relu_bwd(sv_cl_nn_bwd *b, size_t count, cl_mem x, cl_mem dout, cl_mem din);

/* sv_ref_down_bwd_data on the device. inv: int32 [nin][2] (sv_down_inverse). */
int sv_cl_down_bwd_data(sv_cl_nn_bwd *b, cl_mem inv, size_t nin, cl_mem dout, int cin,
                        cl_mem w, int cout, cl_mem din);

/* sv_ref_down_bwd_weight on the device. map: int32 [nout][8] (sv_down_map). */
int sv_cl_down_bwd_weight(sv_cl_nn_bwd *b, cl_mem map, size_t nout, cl_mem in, int cin,
                          cl_mem dout, int cout, cl_mem dw);

/* sv_ref_up_bwd_data on the device. children: int32 [nin][8] (sv_up_children). */
int sv_cl_up_bwd_data(sv_cl_nn_bwd *b, cl_mem children, size_t nin, cl_mem dout, int cin,
                      cl_mem w, int cout, cl_mem din);

/* sv_ref_up_bwd_weight on the device. children: int32 [nin][8]. */
int sv_cl_up_bwd_weight(sv_cl_nn_bwd *b, cl_mem children, size_t nin, cl_mem in, int cin,
                        cl_mem dout, int cout, cl_mem dw);

#endif
