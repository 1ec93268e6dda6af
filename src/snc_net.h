/* The SNC network's forward pass (DESIGN.md, "The SNC network"), written once against a
 * small backend interface (STYLE.md, ggml): the network code never knows which backend
 * it is talking to. Two backends implement it: the C reference kernels (nn_ref.h, host
 * memory) and the OpenCL kernels (nn_cl.h, device buffers).
 *
 * Kernel maps (submanifold neighbours, Down and Up gathers) and the pruning bookkeeping
 * are computed on the host from integer coordinates, so both backends see exactly the
 * same maps; only features live in backend buffers. The layers are taken from the model
 * in sv_snc_layers() order (snc_arch.h), each checked against the kind and shape the
 * forward pass expects. */
#ifndef SIRVDB_SNC_NET_H
#define SIRVDB_SNC_NET_H

#include <stddef.h>
#include <stdint.h>

#include "nn_cl.h"
#include "snc_model.h"
#include "sparse.h"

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
} sv_nn_backend;

/* The C reference backend (host memory, nn_ref.h). */
void sv_nn_backend_ref(sv_nn_backend *be);

/* The OpenCL backend on initialised kernels (nn_cl.h); nn must outlive be. */
void sv_nn_backend_cl(sv_nn_backend *be, sv_cl_nn *nn);

/* Encoder: MLP(1,w,w), Block, (Down, Block) x stages, MLP(w,w,w).
 * input: n >= 1 voxels at stride 1, 1 channel (t = clamp(d / tau, -1, 1)), any order,
 * no duplicates. y gets the latents at stride 2^stages (coords = unique(input >> 2) for
 * the default model), canonical order, width channels. counts gets the true voxel count
 * of every finer level, finest first: counts[0] = input->n (stride 1), counts[1] = the
 * stride-2 count, ... (stages entries; the default model has 2: k0 and k1). */
int sv_snc_encode(const sv_nn_backend *be, const sv_snc_model *m, const sv_sparse *input,
                  sv_sparse *y, size_t *counts);

/* Decoder: MLP(w,w,w), Block, (Up, Block, Occ keep top-k) x stages, MLP(w,w,1).
 * y_hat: the rounded latents in canonical order. counts as written by sv_snc_encode
 * (counts[stages - s] is kept after the s-th Up). Then the surface completion: every
 * candidate that is a missing corner of a cube whose kept corners change sign (7 of 8
 * kept) joins, and stride-2 voxels whose children such cubes need are kept after all and
 * the finest stage runs again (at most twice), so a watertight surface does not come out
 * with pits where the occupancy heads dropped a voxel. t_hat gets the kept voxels at
 * stride 1 in candidate order, 1 channel: min(counts[0], candidates) of them plus the
 * completed corners. kept_levels (NULL, or stages tensors): kept_levels[s] gets the
 * coordinates (0 channels) kept at stride 2^s, for measuring the occupancy heads against
 * the true sets (level 1 with the voxels the completion added). */
int sv_snc_decode(const sv_nn_backend *be, const sv_snc_model *m, const sv_sparse *y_hat,
                  const size_t *counts, sv_sparse *t_hat, sv_sparse *kept_levels);

/* y_hat = round(y) in place, ties to even (as torch.round). */
void sv_snc_round(sv_sparse *y);

#endif
