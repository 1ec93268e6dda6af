/* checkkernels (tests/checkkernels/): every OpenCL layer kernel, forward and backward,
 * against its C reference; the parts share this harness (random data, voxel sets, device
 * buffers, the error measure) and the tables of cases. See main.c. */
#ifndef SIRVDB_CHECKKERNELS_H
#define SIRVDB_CHECKKERNELS_H

#include <stddef.h>
#include <stdint.h>

#include "cl_device.h"
#include "nn_cl.h"
#include "nn_cl_bwd.h"
#include "sparse.h"

#define TOL 1e-5
#define TOL_RED 1e-5

/* random numbers (splitmix64, a fixed seed) */
uint64_t rnd64(void);
float frand(float lo, float hi);
/* A set of exactly n voxels (a patch of a sphere shell, canonical order), c channels of
 * random features. Returns 0 or -1. */
int make_set(size_t n, sv_sparse *t, int c);
/* n uniform values in [-scale, scale]. */
void fill(float *p, size_t n, float scale);

/* the device and its kernels (main.c opens them) */
extern sv_cl dev;
extern sv_cl_nn nn;
extern sv_cl_nn_bwd nnb;
/* device buffers: a copy of host memory, an uninitialised one, a blocking read back; a
 * failure ends the program */
cl_mem upload(const void *p, size_t bytes);
cl_mem scratch(size_t bytes);
void download(cl_mem m, void *p, size_t bytes);
/* count floats (an out-of-memory ends the program) */
float *alloc_f(size_t count);
/* dst = |src|; the worst |got - want| / mag (mag: the sum of |terms| of each output) */
void absv(float *dst, const float *src, size_t n);
double max_err(const float *got, const float *want, const float *mag, size_t count);

/* the forward cases (layers.c) */
enum { K_SCONV, K_LIN, K_RELU, K_ADD, K_DOWN, K_UP };
typedef struct kcase {
    int op, cin, cout;
    const char *name;
    double worst;
} kcase;
extern kcase cases[];
extern const size_t ncases;

/* The maps of one voxel set: submanifold (n x 27), Down (nd outputs x 8), Up (8n x 2). */
typedef struct maps {
    size_t n, nd;
    int32_t *kmap, *down, *up;
    cl_mem dkmap, ddown, dup;
    int32_t *inv, *children; /* the backward's: Down inverse (n x 2), Up children (n x 8) */
    cl_mem dinv, dchildren;
} maps;

/* the backward cases (layers.c) */
enum { B_SCONV_DATA, B_SCONV_W, B_LIN_DATA, B_LIN_W, B_RELU, B_DOWN_DATA, B_DOWN_W, B_UP_DATA,
       B_UP_W, B_BIAS };
typedef struct bcase {
    int op, cin, cout;
    const char *name;
    double tol, worst;
} bcase;
extern bcase bcases[];
extern const size_t nbcases;

/* the parts: kernel maps and every layer kernel (layers.c), top-k (topk.c), the error
 * paths (main.c), GFLOP/s and the device's peak (bench.c) */
void check_layers(void);
void check_topk(void);
void check_errors(void);
/* band: NULL for the synthetic sets of 100k and 1M voxels, else the band of this mesh or
 * .vdb at K = res */
void bench(const char *band, int res);

#endif
