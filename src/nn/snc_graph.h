/* The SNC network's layers, written once (DESIGN.md, "The SNC network"): tensors of a
 * pass, the layer ops and their compositions (MLP, Block, the occupancy head) on a
 * backend (nn_backend.h), taking the model's layers in sv_snc_layers() order and checking
 * each against the kind and width the network expects. Inference (snc_net.c) runs a
 * graph in streaming mode: every activation is released as soon as nothing reads it.
 * Training (snc_train.c) runs one in tape mode: every op is recorded with the tensors its
 * backward needs, and sv_graph_backward walks the tape in reverse on the backend's
 * backward ops.
 *
 * Tensors are numbered in the order they are made; functions returning a tensor return
 * its number, or -1 with an error recorded (error.h); a function given -1 returns -1, so
 * that a chain of calls needs one check at its end. Maps (int32 kernel, Down and Up maps)
 * are host arrays handed to sv_graph_map. */
#ifndef SIRVDB_SNC_GRAPH_H
#define SIRVDB_SNC_GRAPH_H

#include <stddef.h>
#include <stdint.h>

#include "nn_backend.h"
#include "snc_arch.h"
#include "snc_model.h"

/* A tensor of a pass: n x c floats in x; g its gradient (tape mode) once one arrived. */
typedef struct sv_gtensor {
    sv_nn_mem *x, *g;
    size_t n;
    int c;
    int nograd;  /* no gradient wanted (the network's input) */
    int gborrow; /* g belongs to another tensor (a residual's branch) */
    int alias;   /* x belongs to another tensor (an in-place ReLU) */
} sv_gtensor;

/* A recorded op (tape mode). */
typedef struct sv_gop {
    int kind, layer;
    int in, in2, out;
    sv_nn_mem *map, *map2; /* kmap | Down map + its inverse | Up map + the children */
    size_t present;        /* multiply-add rows over the neighbours / children present */
} sv_gop;

typedef struct sv_gbuf {
    sv_nn_mem *m;
    size_t bytes;
    int busy, used;
} sv_gbuf;

typedef struct sv_graph {
    const sv_nn_backend *be;
    int tape;
    sv_layer_desc *desc; /* the architecture's layers */
    size_t nlayers;
    int res_units;
    sv_nn_mem **w, **b;    /* per layer: weights, biases (the caller's buffers) */
    sv_nn_mem **gw, **gb;  /* tape mode: per layer, where the backward writes their gradients */
    int *layer_done;       /* tape mode: layers whose gradients the backward wrote */
    size_t next, last;     /* the next layer to run; the end of the allowed range */
    sv_gtensor *t;
    size_t nt, capt;
    sv_gop *ops;
    size_t nops, capops;
    sv_gbuf *pool; /* activation and gradient buffers, reused by size */
    size_t npool, cappool;
    void **host;   /* host arrays behind queued writes (tape mode), freed by sv_graph_reset */
    size_t nhost, caphost;
    int own_weights; /* w, b were uploaded by sv_graph_upload_weights */
    int data_grads_only; /* tape mode: the backward makes the inputs' gradients, not the
                            weights' (latent refinement) */
    /* called with 1 before and 0 after the host builds maps (NULL: not called) */
    void (*on_maps)(void *user, int begin);
    void *user;
} sv_graph;

/* A graph for arch on be (tape: record for training). w, b (and for training gw, gb):
 * arrays of sv_snc_layers(arch) buffers owned by the caller, set before the first op.
 * Returns 0 or -1. */
int sv_graph_init(sv_graph *g, const sv_nn_backend *be, const sv_snc_arch *arch, int tape);

/* Uploads the float weights and biases of m's layers [first, last) as the graph's w, b
 * (released by sv_graph_free). Returns 0 or -1. */
int sv_graph_upload_weights(sv_graph *g, const sv_snc_model *m, size_t first, size_t last);

/* Releases everything the graph made (a zeroed or failed graph is fine). */
void sv_graph_free(sv_graph *g);

/* The layers [first, last) are the ones the next ops take, in order. */
void sv_graph_layers(sv_graph *g, size_t first, size_t last);

/* Index of the first decoder layer ("dec." prefix) of the architecture. */
size_t sv_graph_decoder_start(const sv_graph *g);

/* End of a pass: tensors, ops, maps and host arrays are released; buffers the pass used
 * stay for the next one (tape mode; the others are released), or all go (streaming). */
void sv_graph_reset(sv_graph *g);

/* A new tensor of n x c floats holding host data (copied before return in streaming
 * mode; in tape mode host must stay unchanged until sv_graph_reset). No gradient. */
int sv_graph_input(sv_graph *g, const float *host, size_t n, int c);

/* Keeps host array a (malloc'd) alive until sv_graph_reset, which frees it; returns a, or
 * NULL (error recorded) when a is NULL or on failure (a freed). */
void *sv_graph_keep_host(sv_graph *g, void *a);

/* A new uninitialised tensor of n x c floats (tape mode: a gradient may flow into it). */
int sv_graph_tensor(sv_graph *g, size_t n, int c);

/* A backend copy of the int32 map host[count]; the graph takes host (freed when no longer
 * needed, also on failure). NULL on failure. */
sv_nn_mem *sv_graph_map(sv_graph *g, int32_t *host, size_t count);

/* Streaming mode: releases map m now (tape mode keeps it for the backward). */
void sv_graph_drop_map(sv_graph *g, sv_nn_mem *m);

/* Streaming mode: releases tensor x's buffer now (tape mode keeps it). -1 is fine. */
void sv_graph_drop(sv_graph *g, int x);

/* Copies tensor x to host dst (n x c floats), waiting for it. Returns 0 or -1. */
int sv_graph_read(sv_graph *g, int x, float *dst);

/* The layers. The next layer must be of the op's kind with x's width as its input.
 * lin, resample: consume x when `consume` is set (streaming mode releases it). */
int sv_graph_lin(sv_graph *g, int x, int consume);
int sv_graph_relu(sv_graph *g, int x); /* in place: x must not be read again */
int sv_graph_sconv3(sv_graph *g, int x, sv_nn_mem *kmap, size_t pairs); /* pairs: sv_kmap_pairs */
/* Down (map [nout][8], map2 its inverse [nin][2] for the backward, or NULL in streaming
 * mode) or Up (map [nout][2], map2 the children [nin][8], or NULL). */
int sv_graph_resample(sv_graph *g, sv_layer_kind kind, int x, sv_nn_mem *map, sv_nn_mem *map2, size_t nout,
                      int consume);

/* MLP = Lin, ReLU, Lin, ReLU, Lin (consumes x). */
int sv_graph_mlp(sv_graph *g, int x);
/* Block = Lin, res_units x (x + SConv3(ReLU(SConv3(x)))), Lin through kmap (consumes x). */
int sv_graph_block(sv_graph *g, int x, sv_nn_mem *kmap, size_t pairs);
/* The occupancy head, MLP(w, w, 1), over x without consuming it: one logit per voxel. */
int sv_graph_head(sv_graph *g, int x);

/* The per-op profile of be->prof (nn_backend.h) around work outside the graph's ops:
 * t0 = sv_graph_prof_begin(g), work, rc = sv_graph_prof_end(g, SV_NN_OP_..., t0, rc). */
double sv_graph_prof_begin(const sv_graph *g);
int sv_graph_prof_end(const sv_graph *g, int op, double t0, int rc);

/* ---- the network's layout, shared by inference and training ---- */

/* The encoder on tensor x (n voxels at coords, no duplicates): MLP, Block, (Down, Block)
 * x stages, MLP. lv[s], nlv[s] (s = 0..stages) get every level's coordinates: lv[0] =
 * coords (borrowed), the coarser ones malloc'd by sv_down_map (canonical order; the
 * caller frees them, also on failure). Returns the latent tensor at lv[stages]. */
int sv_graph_encoder(sv_graph *g, int x, const int32_t *coords, size_t n, int stages, int32_t **lv,
                     size_t *nlv);

/* The decoder's first layers on the latent tensor x at coords: MLP, Block. */
int sv_graph_decoder_stem(sv_graph *g, int x, const int32_t *coords);

/* One decoder stage: Up from rows[0..k) of tensor x (rows NULL: all of them, k = its
 * count) whose coordinates are kc, then Block and the occupancy head. *cand gets the 8k
 * candidates' coordinates (malloc'd; NULL on failure), *logits their logit tensor. x is
 * not consumed (the decoder may run a stage again). Returns the candidates' features. */
int sv_graph_decoder_stage(sv_graph *g, int x, const int32_t *rows, const int32_t *kc, size_t k, int32_t **cand,
                           int *logits);

/* Tape mode: hands gradient buffer buf (owned; n x c floats of tensor x) to x. */
int sv_graph_give_grad(sv_graph *g, int x, sv_nn_mem *buf);
/* A buffer for a gradient of n floats, from the pool. NULL on failure. */
sv_nn_mem *sv_graph_grad_buffer(sv_graph *g, size_t n);

/* Tape mode: the backward of the recorded ops [first, end) in reverse order, from the
 * gradients given so far. Returns 0 or -1. */
int sv_graph_backward(sv_graph *g, size_t first, size_t end);

/* The FLOPs of the recorded forward and its backward (3 x 2 per multiply-add). Nominal:
 * 27 taps per SConv3 row, 8 per Down row (DESIGN.md's 1.6 MFLOP per voxel); useful: only
 * the neighbours and children present, the work the kernels do. */
void sv_graph_flops(const sv_graph *g, double *nominal, double *useful);

#endif
