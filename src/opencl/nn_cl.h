/* The OpenCL versions of the layer kernels of nn_ref.h, on device buffers. Each call
 * enqueues on the device's in-order queue and returns without waiting (clFinish the
 * queue before reading results). Same layouts and meaning as nn_ref.h; buffers hold
 * int32 (kmap) or float32 arrays. Returns 0, or -1 with an error recorded. */
#ifndef SIRVDB_NN_CL_H
#define SIRVDB_NN_CL_H

#include "cl_device.h"

enum {
    SV_CLK_SCONV3_16_16,
    SV_CLK_SCONV3_1_16,
    SV_CLK_SCONV3_16_1,
    SV_CLK_SCONV3_ANY,
    SV_CLK_LIN_16_16,
    SV_CLK_LIN_1_16,
    SV_CLK_LIN_16_1,
    SV_CLK_LIN_ANY,
    SV_CLK_RELU,
    SV_CLK_ADD,
    SV_CLK_DOWN_16_16,
    SV_CLK_DOWN_ANY,
    SV_CLK_UP_16_16,
    SV_CLK_UP_ANY,
    SV_CLK_TOPK_HIST,
    SV_CLK_TOPK_MARK,
    SV_CLK_COUNT
};

typedef struct sv_cl_nn {
    const sv_cl *cl;
    cl_program prog;
    cl_kernel k[SV_CLK_COUNT];
    cl_mem hist; /* uint [256], scratch of sv_cl_topk */
} sv_cl_nn;

/* Builds the kernels (cl/sconv.cl, cl/lin.cl, cl/eltwise.cl, cl/resample.cl,
 * cl/topk.cl) for an opened device. */
int sv_cl_nn_init(sv_cl_nn *nn, const sv_cl *cl);

/* Releases the kernels and program (safe on a zeroed or failed sv_cl_nn). */
void sv_cl_nn_free(sv_cl_nn *nn);

/* sv_ref_sconv3 on the device. kmap: int32 [n][27]; w: [27][cin][cout]. */
int sv_cl_sconv3(sv_cl_nn *nn, cl_mem kmap, size_t n, cl_mem in, int cin, cl_mem w,
                 cl_mem bias, int cout, cl_mem out);

/* sv_ref_lin on the device. w: [cin][cout]. */
int sv_cl_lin(sv_cl_nn *nn, size_t n, cl_mem in, int cin, cl_mem w, cl_mem bias, int cout,
              cl_mem out);

/* sv_ref_relu and sv_ref_add on the device, over count floats (out may alias). */
int sv_cl_relu(sv_cl_nn *nn, size_t count, cl_mem in, cl_mem out);
int sv_cl_add(sv_cl_nn *nn, size_t count, cl_mem a, cl_mem b, cl_mem out);

/* sv_ref_down on the device. map: int32 [nout][8] (sv_down_map); w: [8][cin][cout]. */
int sv_cl_down(sv_cl_nn *nn, cl_mem map, size_t nout, cl_mem in, int cin, cl_mem w,
               cl_mem bias, int cout, cl_mem out);

/* sv_ref_up on the device. map: int32 [nout][2] (sv_up_map); w: [8][cin][cout]. */
int sv_cl_up(sv_cl_nn *nn, cl_mem map, size_t nout, cl_mem in, int cin, cl_mem w,
             cl_mem bias, int cout, cl_mem out);

/* sv_ref_topk on the device: logits float32 [n], keep uint8 [n] gets exactly the same
 * 0/1 values as the reference. Unlike the others this call waits: it reads small
 * histograms back (up to 8 round trips) and returns with the marking enqueued.
 * n <= 2^31. */
int sv_cl_topk(sv_cl_nn *nn, cl_mem logits, size_t n, size_t k, cl_mem keep);

#endif
