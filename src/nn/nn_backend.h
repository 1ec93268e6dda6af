/* The backend interface the network runs on (STYLE.md, ggml): buffers, transfers and the
 * forward and backward ops of every layer kind, so that inference (snc_net.c) and
 * training (snc_train.c) never know which backend they are talking to. Two backends
 * implement it: the C reference kernels (nn_backend_ref.c over nn_ref.h, nn_ref_bwd.h;
 * host memory) and the OpenCL kernels (nn_backend_cl.h; device buffers). This header
 * needs no OpenCL. */
#ifndef SIRVDB_NN_BACKEND_H
#define SIRVDB_NN_BACKEND_H

#include <stddef.h>
#include <stdint.h>

/* A backend buffer (host memory or a cl_mem, depending on the backend); opaque. */
typedef struct sv_nn_mem sv_nn_mem;

/* Op types, for the per-op profile. */
enum {
    SV_NN_OP_LIN,
    SV_NN_OP_RELU,
    SV_NN_OP_ADD,
    SV_NN_OP_SCONV3,
    SV_NN_OP_DOWN,
    SV_NN_OP_UP,
    SV_NN_OP_TOPK,
    SV_NN_OP_MAPS,     /* host: kernel maps, Down/Up maps, pruning bookkeeping */
    SV_NN_OP_TRANSFER, /* buffer allocation, uploads and downloads */
    SV_NN_OP_COUNT
};

/* Names of the op types ("lin", ..., "transfer"). */
extern const char *const sv_nn_op_names[SV_NN_OP_COUNT];

/* Wall time per op type. With a profile attached the network waits for every op to
 * finish before timing the next (slower on an asynchronous device, but exact). */
typedef struct sv_nn_prof {
    double seconds[SV_NN_OP_COUNT];
    size_t calls[SV_NN_OP_COUNT];
} sv_nn_prof;

/* The backend interface. Every op has the meaning and layouts of its nn_ref.h kernel;
 * integer maps are int32 buffers, features float32, keep uint8. Ops may run
 * asynchronously; read waits for everything before it. Functions returning int return
 * 0, or -1 with an error recorded (error.h). */
typedef struct sv_nn_backend {
    const char *name; /* "ref" or "opencl" */
    void *ctx;        /* the backend's state (sv_cl_nn for OpenCL) */
    sv_nn_prof *prof; /* NULL: no profiling */

    sv_nn_mem *(*alloc)(void *ctx, size_t bytes); /* NULL on failure (error recorded) */
    void (*release)(void *ctx, sv_nn_mem *m);     /* NULL is fine */
    int (*write)(void *ctx, sv_nn_mem *dst, const void *src, size_t bytes);
    int (*read)(void *ctx, sv_nn_mem *src, void *dst, size_t bytes);
    int (*finish)(void *ctx);

    int (*lin)(void *ctx, size_t n, sv_nn_mem *in, int cin, sv_nn_mem *w, sv_nn_mem *b,
               int cout, sv_nn_mem *out);
    int (*relu)(void *ctx, size_t count, sv_nn_mem *in, sv_nn_mem *out);
    int (*add)(void *ctx, size_t count, sv_nn_mem *a, sv_nn_mem *b, sv_nn_mem *out);
    int (*sconv3)(void *ctx, sv_nn_mem *kmap, size_t n, sv_nn_mem *in, int cin, sv_nn_mem *w,
                  sv_nn_mem *b, int cout, sv_nn_mem *out);
    int (*down)(void *ctx, sv_nn_mem *map, size_t nout, sv_nn_mem *in, int cin, sv_nn_mem *w,
                sv_nn_mem *b, int cout, sv_nn_mem *out);
    int (*up)(void *ctx, sv_nn_mem *map, size_t nout, sv_nn_mem *in, int cin, sv_nn_mem *w,
              sv_nn_mem *b, int cout, sv_nn_mem *out);
    int (*topk)(void *ctx, sv_nn_mem *logits, size_t n, size_t k, sv_nn_mem *keep);

    /* Transfers that may return before the copy is done (training queues them): src must
     * stay unchanged, and dst is valid only, after the next finish or blocking read. */
    int (*write_async)(void *ctx, sv_nn_mem *dst, const void *src, size_t bytes);
    int (*read_async)(void *ctx, sv_nn_mem *src, void *dst, size_t bytes);

    /* The backward ops, with the meaning and layouts of nn_ref_bwd.h (results overwritten;
     * relu_bwd may run in place, din == dout). They take bctx, the backward state (the
     * OpenCL backend's sv_cl_nn_bwd); all NULL on a backend set up for inference only. */
    void *bctx;
    int (*bias_bwd)(void *bctx, size_t n, sv_nn_mem *dout, int cout, sv_nn_mem *dbias);
    int (*relu_bwd)(void *bctx, size_t count, sv_nn_mem *x, sv_nn_mem *dout, sv_nn_mem *din);
    int (*lin_bwd_data)(void *bctx, size_t n, sv_nn_mem *dout, int cin, sv_nn_mem *w, int cout,
                        sv_nn_mem *din);
    int (*lin_bwd_weight)(void *bctx, size_t n, sv_nn_mem *in, int cin, sv_nn_mem *dout, int cout,
                          sv_nn_mem *dw);
    int (*sconv3_bwd_data)(void *bctx, sv_nn_mem *kmap, size_t n, sv_nn_mem *dout, int cin,
                           sv_nn_mem *w, int cout, sv_nn_mem *din);
    int (*sconv3_bwd_weight)(void *bctx, sv_nn_mem *kmap, size_t n, sv_nn_mem *in, int cin,
                             sv_nn_mem *dout, int cout, sv_nn_mem *dw);
    int (*down_bwd_data)(void *bctx, sv_nn_mem *inv, size_t nin, sv_nn_mem *dout, int cin,
                         sv_nn_mem *w, int cout, sv_nn_mem *din);
    int (*down_bwd_weight)(void *bctx, sv_nn_mem *map, size_t nout, sv_nn_mem *in, int cin,
                           sv_nn_mem *dout, int cout, sv_nn_mem *dw);
    int (*up_bwd_data)(void *bctx, sv_nn_mem *children, size_t nin, sv_nn_mem *dout, int cin,
                       sv_nn_mem *w, int cout, sv_nn_mem *din);
    int (*up_bwd_weight)(void *bctx, sv_nn_mem *children, size_t nin, sv_nn_mem *in, int cin,
                         sv_nn_mem *dout, int cout, sv_nn_mem *dw);
} sv_nn_backend;

/* The C reference backend (host memory, nn_ref.h and nn_ref_bwd.h), backward ops included. */
void sv_nn_backend_ref(sv_nn_backend *be);

#endif
