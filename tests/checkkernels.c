/* checkkernels: every OpenCL layer kernel, forward and backward, against its C reference
 * (src/nn/nn_ref.c, src/nn/nn_ref_bwd.c), in the manner of dav1d's checkasm: random inputs of
 * several sizes on sparse sets with real neighbourhoods (voxels near a sphere surface),
 * the same data through both, and the worst error reported per kernel. Errors are
 * measured against the sum of the absolute values of the terms of each output (the scale
 * float rounding works on), so cancellation cannot hide or inflate them; the bound
 * allows accumulation-order differences only. The weight and bias gradients are sums
 * over every voxel (kernel: fixed slices, then their partials; reference: one running
 * sum); measured against the same sum of |terms| their error stays near 2^-24 for these
 * random-sign inputs, and TOL_RED (kept apart from TOL) is their bound: same-sign terms
 * would grow the reference's own running-sum error like n^0.5 * 2^-24. ReLU's backward
 * must match exactly.
 *
 *   checkkernels            the checks (ctest runs this)
 *   checkkernels --bench    also GFLOP/s per kernel at 100k and 1M voxels, the kernel
 *                           map build time, and the device's measured FP32 peak
 *
 * Device: SIRVDB_DEVICE (see cl_device.h); with no OpenCL platform the program fails. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "cl_device.h"
#include "clock.h"
#include "error.h"
#include "nn_cl.h"
#include "nn_cl_bwd.h"
#include "nn_grad_maps.h"
#include "nn_ref.h"
#include "nn_ref_bwd.h"
#include "sparse.h"

#define TOL 1e-5
#define TOL_RED 1e-5

/* ---- random numbers (splitmix64) and time ---- */

static uint64_t rng_state = 0x5eed;
static uint64_t rnd64(void)
{
    uint64_t z = (rng_state += 0x9e3779b97f4a7c15u);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9u;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebu;
    return z ^ (z >> 31);
}
static float frand(float lo, float hi) { return lo + (hi - lo) * (float)((rnd64() >> 40) * 0x1p-24); }

/* ---- voxel sets: the shell |d - R| < 1 around the origin, n voxels of it ---- */

/* All shell voxels in canonical order; *count gets how many. */
static int32_t *shell(double r, size_t *count)
{
    int lim = (int)ceil(r + 1.0);
    double lo2 = (r - 1.0) * (r - 1.0), hi2 = (r + 1.0) * (r + 1.0);
    size_t cap = 1024, n = 0;
    int32_t *c = malloc(cap * 3 * sizeof *c);
    for (int x = -lim; x <= lim && c; x++)
        for (int y = -lim; y <= lim && c; y++)
            for (int z = -lim; z <= lim; z++) {
                double d2 = (double)x * x + (double)y * y + (double)z * z;
                if (d2 <= lo2 || d2 >= hi2) {
                    /* jump over the inside of the shell */
                    if (z < 0 && d2 <= lo2) z = -z - 1;
                    continue;
                }
                if (n == cap) {
                    int32_t *g = realloc(c, 2 * cap * 3 * sizeof *c);
                    if (!g) { free(c); return NULL; }
                    c = g, cap *= 2;
                }
                c[3 * n] = x, c[3 * n + 1] = y, c[3 * n + 2] = z;
                n++;
            }
    *count = n;
    return c;
}

/* A set of exactly n voxels: a contiguous run (in canonical order, so a patch of
 * surface) of a shell. Small n: a random patch of the shell of radius 30 (fits a 64^3
 * grid). Large n: a shell just big enough. Shuffled, then sorted by sv_sparse_sort. */
static int make_set(size_t n, sv_sparse *t, int c)
{
    double r = 30.0;
    size_t total = 0;
    int32_t *all = NULL;
    for (;;) {
        all = shell(r, &total);
        if (!all) return sv_fail("out of memory");
        if (total >= n) break;
        free(all);
        r = sqrt((double)n / (8.0 * 3.14159265358979)) * 1.05 > r * 1.05 ? sqrt((double)n / (8.0 * 3.14159265358979)) * 1.05 : r * 1.05;
    }
    size_t start = n < 30000 ? (size_t)(rnd64() % (total - n + 1)) : (total - n) / 2;
    if (sv_sparse_alloc(t, n, c)) { free(all); return -1; }
    memcpy(t->coords, all + 3 * start, n * 3 * sizeof *all);
    free(all);
    for (size_t i = n; i > 1; i--) { /* shuffle, so the sort has work to do */
        size_t j = (size_t)(rnd64() % i);
        for (int d = 0; d < 3; d++) {
            int32_t s = t->coords[3 * (i - 1) + d];
            t->coords[3 * (i - 1) + d] = t->coords[3 * j + d];
            t->coords[3 * j + d] = s;
        }
    }
    for (size_t i = 0; i < n * (size_t)c; i++) t->feats[i] = frand(-1.0f, 1.0f);
    return sv_sparse_sort(t);
}

static void fill(float *p, size_t n, float scale)
{
    for (size_t i = 0; i < n; i++) p[i] = frand(-scale, scale);
}

/* ---- device buffers ---- */

static sv_cl dev;
static sv_cl_nn nn;
static sv_cl_nn_bwd nnb;

static cl_mem upload(const void *p, size_t bytes)
{
    cl_int err;
    cl_mem m = clCreateBuffer(dev.ctx, CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, bytes ? bytes : 4,
                              (void *)p, &err);
    if (err != CL_SUCCESS) {
        printf("FAIL clCreateBuffer(%zu bytes): %s\n", bytes, sv_cl_errstr(err));
        exit(1);
    }
    return m;
}

static cl_mem scratch(size_t bytes)
{
    cl_int err;
    cl_mem m = clCreateBuffer(dev.ctx, CL_MEM_READ_WRITE, bytes ? bytes : 4, NULL, &err);
    if (err != CL_SUCCESS) {
        printf("FAIL clCreateBuffer(%zu bytes): %s\n", bytes, sv_cl_errstr(err));
        exit(1);
    }
    return m;
}

static void download(cl_mem m, void *p, size_t bytes)
{
    cl_int err = bytes ? clEnqueueReadBuffer(dev.queue, m, CL_TRUE, 0, bytes, p, 0, NULL, NULL) : CL_SUCCESS;
    if (err != CL_SUCCESS) {
        printf("FAIL clEnqueueReadBuffer: %s\n", sv_cl_errstr(err));
        exit(1);
    }
}

static void absv(float *dst, const float *src, size_t n)
{
    for (size_t i = 0; i < n; i++) dst[i] = fabsf(src[i]);
}

/* Worst |got - want| / mag over count outputs (mag: the sum of |terms|). */
static double max_err(const float *got, const float *want, const float *mag, size_t count)
{
    double worst = 0.0;
    for (size_t i = 0; i < count; i++) {
        double d = fabs((double)got[i] - (double)want[i]);
        double e = d == 0.0 ? 0.0 : d / fmax((double)mag[i], 1e-30);
        if (!(e <= worst)) worst = e; /* NaN propagates */
    }
    return worst;
}

/* ---- the checks: one entry per kernel, worst error over all sizes ---- */

enum { K_SCONV, K_LIN, K_RELU, K_ADD, K_DOWN, K_UP };
typedef struct kcase {
    int op, cin, cout;
    const char *name;
    double worst;
} kcase;

static kcase cases[] = {
    {K_SCONV, 16, 16, "sconv3 16->16", 0}, {K_SCONV, 1, 16, "sconv3 1->16", 0},
    {K_SCONV, 16, 1, "sconv3 16->1", 0},   {K_SCONV, 1, 1, "sconv3 1->1", 0},
    {K_SCONV, 3, 5, "sconv3 3->5", 0},     {K_LIN, 16, 16, "lin 16->16", 0},
    {K_LIN, 1, 16, "lin 1->16", 0},        {K_LIN, 16, 1, "lin 16->1", 0},
    {K_LIN, 3, 5, "lin 3->5", 0},          {K_RELU, 16, 16, "relu", 0},
    {K_ADD, 16, 16, "add (residual)", 0},
    {K_DOWN, 16, 16, "down 16->16", 0},    {K_DOWN, 3, 5, "down 3->5", 0},
    {K_UP, 16, 16, "up 16->16", 0},        {K_UP, 3, 5, "up 3->5", 0},
};
#define NCASES (sizeof cases / sizeof cases[0])

/* The maps of one voxel set: submanifold (n x 27), Down (nd outputs x 8), Up (8n x 2). */
typedef struct maps {
    size_t n, nd;
    int32_t *kmap, *down, *up;
    cl_mem dkmap, ddown, dup;
    int32_t *inv, *children; /* the backward's: Down inverse (n x 2), Up children (n x 8) */
    cl_mem dinv, dchildren;
} maps;

/* Runs one case on the set's maps with fresh random data: returns the error. */
static double run_case(const kcase *kc, const maps *mp)
{
    const int32_t *kmap = mp->kmap;
    cl_mem dmap = mp->dkmap;
    size_t n = mp->n, cin = (size_t)kc->cin, cout = (size_t)kc->cout;
    size_t nw = kc->op == K_SCONV ? 27 * cin * cout : kc->op >= K_DOWN ? 8 * cin * cout : cin * cout;
    size_t n_out = kc->op == K_DOWN ? mp->nd : kc->op == K_UP ? 8 * n : n;
    size_t nin = n * cin, nout = n_out * cout;
    float *x = malloc((nin ? nin : 1) * sizeof *x), *x2 = malloc((nin ? nin : 1) * sizeof *x);
    float *w = malloc(nw * sizeof *w), *b = malloc(cout * sizeof *b);
    float *want = malloc((nout ? nout : 1) * sizeof *want), *got = malloc((nout ? nout : 1) * sizeof *got);
    float *mag = malloc((nout ? nout : 1) * sizeof *mag);
    float *ax = malloc((nin ? nin : 1) * sizeof *ax), *aw = malloc(nw * sizeof *aw), *ab = malloc(cout * sizeof *ab);
    if (!x || !x2 || !w || !b || !want || !got || !mag || !ax || !aw || !ab) {
        printf("FAIL out of memory\n");
        exit(1);
    }
    fill(x, nin, 2.0f);
    fill(x2, nin, 2.0f);
    fill(w, nw, 1.0f / sqrtf((float)(kc->op == K_SCONV ? 27 * cin : kc->op == K_DOWN ? 8 * cin : cin)));
    fill(b, cout, 0.1f);
    absv(ax, x, nin), absv(aw, w, nw), absv(ab, b, cout);
    cl_mem dx = upload(x, nin * 4), dx2 = upload(x2, nin * 4), dw = upload(w, nw * 4);
    cl_mem db = upload(b, cout * 4), dout = scratch(nout * 4);
    int rc = 0;
    switch (kc->op) {
    case K_SCONV:
        sv_ref_sconv3(kmap, n, x, kc->cin, w, b, kc->cout, want);
        sv_ref_sconv3(kmap, n, ax, kc->cin, aw, ab, kc->cout, mag);
        rc = sv_cl_sconv3(&nn, dmap, n, dx, kc->cin, dw, db, kc->cout, dout);
        break;
    case K_LIN:
        sv_ref_lin(n, x, kc->cin, w, b, kc->cout, want);
        sv_ref_lin(n, ax, kc->cin, aw, ab, kc->cout, mag);
        rc = sv_cl_lin(&nn, n, dx, kc->cin, dw, db, kc->cout, dout);
        break;
    case K_RELU:
        sv_ref_relu(nin, x, want);
        absv(mag, x, nin);
        rc = sv_cl_relu(&nn, nin, dx, dout);
        break;
    case K_ADD:
        sv_ref_add(nin, x, x2, want);
        for (size_t i = 0; i < nin; i++) mag[i] = fabsf(x[i]) + fabsf(x2[i]);
        rc = sv_cl_add(&nn, nin, dx, dx2, dout);
        break;
    case K_DOWN:
        sv_ref_down(mp->down, n_out, x, kc->cin, w, b, kc->cout, want);
        sv_ref_down(mp->down, n_out, ax, kc->cin, aw, ab, kc->cout, mag);
        rc = sv_cl_down(&nn, mp->ddown, n_out, dx, kc->cin, dw, db, kc->cout, dout);
        break;
    case K_UP:
        sv_ref_up(mp->up, n_out, x, kc->cin, w, b, kc->cout, want);
        sv_ref_up(mp->up, n_out, ax, kc->cin, aw, ab, kc->cout, mag);
        rc = sv_cl_up(&nn, mp->dup, n_out, dx, kc->cin, dw, db, kc->cout, dout);
        break;
    }
    double e = INFINITY;
    CHECK(rc == 0, "%s n=%zu: %s", kc->name, n, sv_last_error());
    if (rc == 0) {
        download(dout, got, nout * 4);
        e = max_err(got, want, mag, nout);
    }
    clReleaseMemObject(dx), clReleaseMemObject(dx2), clReleaseMemObject(dw);
    clReleaseMemObject(db), clReleaseMemObject(dout);
    free(x), free(x2), free(w), free(b), free(want), free(got), free(mag), free(ax), free(aw), free(ab);
    return e;
}

/* ---- the backward kernels (src/opencl/nn_cl_bwd.c against src/nn/nn_ref_bwd.c) ---- */

enum { B_SCONV_DATA, B_SCONV_W, B_LIN_DATA, B_LIN_W, B_RELU, B_DOWN_DATA, B_DOWN_W, B_UP_DATA,
       B_UP_W, B_BIAS };
typedef struct bcase {
    int op, cin, cout;
    const char *name;
    double tol, worst;
} bcase;

static bcase bcases[] = {
    {B_SCONV_DATA, 16, 16, "sconv3 16->16 d_in", TOL, 0},
    {B_SCONV_DATA, 16, 1, "sconv3 16->1 d_in", TOL, 0},
    {B_SCONV_DATA, 3, 5, "sconv3 3->5 d_in", TOL, 0},
    {B_SCONV_W, 16, 16, "sconv3 16->16 d_w", TOL_RED, 0},
    {B_SCONV_W, 1, 16, "sconv3 1->16 d_w", TOL_RED, 0},
    {B_SCONV_W, 3, 5, "sconv3 3->5 d_w", TOL_RED, 0},
    {B_LIN_DATA, 16, 16, "lin 16->16 d_in", TOL, 0},
    {B_LIN_DATA, 16, 1, "lin 16->1 d_in", TOL, 0},
    {B_LIN_DATA, 1, 16, "lin 1->16 d_in", TOL, 0},
    {B_LIN_DATA, 3, 5, "lin 3->5 d_in", TOL, 0},
    {B_LIN_W, 16, 16, "lin 16->16 d_w", TOL_RED, 0},
    {B_LIN_W, 1, 16, "lin 1->16 d_w", TOL_RED, 0},
    {B_LIN_W, 16, 1, "lin 16->1 d_w", TOL_RED, 0},
    {B_LIN_W, 3, 5, "lin 3->5 d_w", TOL_RED, 0},
    {B_RELU, 16, 16, "relu d_in", 0.0, 0},
    {B_DOWN_DATA, 16, 16, "down 16->16 d_in", TOL, 0},
    {B_DOWN_DATA, 3, 5, "down 3->5 d_in", TOL, 0},
    {B_DOWN_W, 16, 16, "down 16->16 d_w", TOL_RED, 0},
    {B_DOWN_W, 3, 5, "down 3->5 d_w", TOL_RED, 0},
    {B_UP_DATA, 16, 16, "up 16->16 d_in", TOL, 0},
    {B_UP_DATA, 3, 5, "up 3->5 d_in", TOL, 0},
    {B_UP_W, 16, 16, "up 16->16 d_w", TOL_RED, 0},
    {B_UP_W, 3, 5, "up 3->5 d_w", TOL_RED, 0},
    {B_BIAS, 1, 16, "bias 16 d_b", TOL_RED, 0},
    {B_BIAS, 1, 5, "bias 5 d_b", TOL_RED, 0},
    {B_BIAS, 1, 1, "bias 1 d_b", TOL_RED, 0},
};
#define NBCASES (sizeof bcases / sizeof bcases[0])

static float *alloc_f(size_t count)
{
    float *p = malloc((count ? count : 1) * sizeof *p);
    if (!p) {
        printf("FAIL out of memory\n");
        exit(1);
    }
    return p;
}

/* Runs one backward case with fresh random data: returns the error. The forward's
 * input rows (nx), its output rows (ng, whose gradient is given) and the result's size
 * follow from the op; mag is the reference run on |inputs| (the sum of |terms|). */
static double run_bwd_case(const bcase *bc, const maps *mp)
{
    size_t n = mp->n, cin = (size_t)bc->cin, cout = (size_t)bc->cout;
    size_t taps = bc->op <= B_SCONV_W ? 27 : bc->op >= B_DOWN_DATA && bc->op <= B_UP_W ? 8 : 1;
    size_t nx = n, ng = bc->op == B_DOWN_DATA || bc->op == B_DOWN_W ? mp->nd
                      : bc->op == B_UP_DATA || bc->op == B_UP_W || bc->op == B_BIAS ? 8 * n : n;
    if (bc->op == B_RELU) cin = cout = 1, nx = ng = 16 * n;
    int data = bc->op == B_SCONV_DATA || bc->op == B_LIN_DATA || bc->op == B_DOWN_DATA ||
               bc->op == B_UP_DATA || bc->op == B_RELU;
    size_t nw = taps * cin * cout;
    size_t nres = bc->op == B_BIAS ? cout : data ? nx * cin : nw;
    float *x = alloc_f(nx * cin), *g = alloc_f(ng * cout), *w = alloc_f(nw);
    float *ax = alloc_f(nx * cin), *ag = alloc_f(ng * cout), *aw = alloc_f(nw);
    float *want = alloc_f(nres), *got = alloc_f(nres), *mag = alloc_f(nres);
    fill(x, nx * cin, 2.0f);
    fill(g, ng * cout, 1.0f);
    fill(w, nw, 1.0f / sqrtf((float)(taps * cin)));
    if (bc->op == B_RELU) /* exact zeros of both signs: the edge of x > 0 */
        for (size_t i = 0; i < nx; i += 7) x[i] = (i / 7) % 2 ? 0.0f : -0.0f;
    absv(ax, x, nx * cin), absv(ag, g, ng * cout), absv(aw, w, nw);
    /* Up: knock out about one child in eight (as if pruned), so that the -1 path runs */
    int32_t *children = mp->children;
    cl_mem dchildren = mp->dchildren;
    if (bc->op == B_UP_DATA || bc->op == B_UP_W) {
        children = malloc(n * 8 * sizeof *children);
        if (!children) exit(1);
        for (size_t i = 0; i < n * 8; i++) children[i] = rnd64() % 8 ? mp->children[i] : -1;
        dchildren = upload(children, n * 8 * sizeof *children);
    }
    cl_mem dx = upload(x, nx * cin * 4), dg = upload(g, ng * cout * 4), dw = upload(w, nw * 4);
    cl_mem dres = scratch(nres * 4);
    int rc = 0, ci = bc->cin, co = bc->cout;
    switch (bc->op) {
    case B_SCONV_DATA:
        sv_ref_sconv3_bwd_data(mp->kmap, n, g, ci, w, co, want);
        sv_ref_sconv3_bwd_data(mp->kmap, n, ag, ci, aw, co, mag);
        rc = sv_cl_sconv3_bwd_data(&nnb, mp->dkmap, n, dg, ci, dw, co, dres);
        break;
    case B_SCONV_W:
        sv_ref_sconv3_bwd_weight(mp->kmap, n, x, ci, g, co, want);
        sv_ref_sconv3_bwd_weight(mp->kmap, n, ax, ci, ag, co, mag);
        rc = sv_cl_sconv3_bwd_weight(&nnb, mp->dkmap, n, dx, ci, dg, co, dres);
        break;
    case B_LIN_DATA:
        sv_ref_lin_bwd_data(n, g, ci, w, co, want);
        sv_ref_lin_bwd_data(n, ag, ci, aw, co, mag);
        rc = sv_cl_lin_bwd_data(&nnb, n, dg, ci, dw, co, dres);
        break;
    case B_LIN_W:
        sv_ref_lin_bwd_weight(n, x, ci, g, co, want);
        sv_ref_lin_bwd_weight(n, ax, ci, ag, co, mag);
        rc = sv_cl_lin_bwd_weight(&nnb, n, dx, ci, dg, co, dres);
        break;
    case B_RELU:
        sv_ref_relu_bwd(nx, x, g, want);
        absv(mag, g, nx);
        rc = sv_cl_relu_bwd(&nnb, nx, dx, dg, dres);
        break;
    case B_DOWN_DATA:
        sv_ref_down_bwd_data(mp->inv, n, g, ci, w, co, want);
        sv_ref_down_bwd_data(mp->inv, n, ag, ci, aw, co, mag);
        rc = sv_cl_down_bwd_data(&nnb, mp->dinv, n, dg, ci, dw, co, dres);
        break;
    case B_DOWN_W:
        sv_ref_down_bwd_weight(mp->down, mp->nd, x, ci, g, co, want);
        sv_ref_down_bwd_weight(mp->down, mp->nd, ax, ci, ag, co, mag);
        rc = sv_cl_down_bwd_weight(&nnb, mp->ddown, mp->nd, dx, ci, dg, co, dres);
        break;
    case B_UP_DATA:
        sv_ref_up_bwd_data(children, n, g, ci, w, co, want);
        sv_ref_up_bwd_data(children, n, ag, ci, aw, co, mag);
        rc = sv_cl_up_bwd_data(&nnb, dchildren, n, dg, ci, dw, co, dres);
        break;
    case B_UP_W:
        sv_ref_up_bwd_weight(children, n, x, ci, g, co, want);
        sv_ref_up_bwd_weight(children, n, ax, ci, ag, co, mag);
        rc = sv_cl_up_bwd_weight(&nnb, dchildren, n, dx, ci, dg, co, dres);
        break;
    case B_BIAS:
        sv_ref_bias_bwd(ng, g, co, want);
        sv_ref_bias_bwd(ng, ag, co, mag);
        rc = sv_cl_bias_bwd(&nnb, ng, dg, co, dres);
        break;
    }
    double e = INFINITY;
    CHECK(rc == 0, "%s n=%zu: %s", bc->name, n, sv_last_error());
    if (rc == 0) {
        download(dres, got, nres * 4);
        e = max_err(got, want, mag, nres);
    }
    if (children != mp->children) {
        free(children);
        clReleaseMemObject(dchildren);
    }
    clReleaseMemObject(dx), clReleaseMemObject(dg), clReleaseMemObject(dw), clReleaseMemObject(dres);
    free(x), free(g), free(w), free(ax), free(ag), free(aw), free(want), free(got), free(mag);
    return e;
}

/* Builds the backward maps of mp and checks them against the forward maps. */
static void bwd_maps(maps *mp)
{
    size_t n = mp->n, bad = 0;
    mp->inv = malloc(n * 2 * sizeof *mp->inv);
    mp->children = malloc(n * 8 * sizeof *mp->children);
    if (!mp->inv || !mp->children) exit(1);
    CHECK(sv_down_inverse(mp->down, mp->nd, n, mp->inv) == 0, "down inverse n=%zu: %s", n, sv_last_error());
    CHECK(sv_up_children(mp->up, 8 * n, n, mp->children) == 0, "up children n=%zu: %s", n, sv_last_error());
    for (size_t j = 0; j < n; j++) {
        int32_t o = mp->inv[2 * j], c = mp->inv[2 * j + 1];
        bad += o < 0 || (size_t)o >= mp->nd || c < 0 || c > 7 ||
               mp->down[(size_t)o * 8 + (size_t)c] != (int32_t)j;
        for (int t = 0; t < 8; t++) {
            int32_t u = mp->children[j * 8 + (size_t)t];
            bad += u < 0 || (size_t)u >= 8 * n || mp->up[2 * (size_t)u] != (int32_t)j ||
                   mp->up[2 * (size_t)u + 1] != t;
        }
    }
    CHECK(bad == 0, "n=%zu: %zu wrong entries in the backward maps", n, bad);
    mp->dinv = upload(mp->inv, n * 2 * sizeof *mp->inv);
    mp->dchildren = upload(mp->children, n * 8 * sizeof *mp->children);
}

static int cmp_coord(const int32_t *a, const int32_t *b)
{
    for (int d = 0; d < 3; d++)
        if (a[d] != b[d]) return a[d] < b[d] ? -1 : 1;
    return 0;
}

/* The kernel map against binary search in the sorted coordinates. */
static size_t kmap_mismatches(const sv_sparse *t, const int32_t *kmap)
{
    size_t bad = 0;
    for (size_t i = 1; i < t->n; i++)
        if (cmp_coord(t->coords + 3 * (i - 1), t->coords + 3 * i) >= 0) bad++;
    for (size_t i = 0; i < t->n; i++)
        for (int k = 0; k < 27; k++) {
            int32_t q[3] = {t->coords[3 * i] + k / 9 - 1, t->coords[3 * i + 1] + k / 3 % 3 - 1,
                            t->coords[3 * i + 2] + k % 3 - 1};
            size_t lo = 0, hi = t->n;
            while (lo < hi) {
                size_t mid = (lo + hi) / 2;
                if (cmp_coord(t->coords + 3 * mid, q) < 0) lo = mid + 1;
                else hi = mid;
            }
            int32_t want = lo < t->n && !cmp_coord(t->coords + 3 * lo, q) ? (int32_t)lo : -1;
            bad += kmap[i * 27 + k] != want;
        }
    return bad;
}

static int32_t floor2(int32_t v) { return (int32_t)floor((double)v / 2.0); }

/* The Down map: outputs strictly increasing, each the parent of the children it lists
 * at their offsets, and every input listed exactly once. */
static size_t down_mismatches(const sv_sparse *t, const int32_t *oc, size_t nd, const int32_t *map)
{
    size_t bad = 0;
    int *seen = calloc(t->n ? t->n : 1, sizeof *seen);
    for (size_t o = 0; o < nd; o++) {
        if (o > 0 && cmp_coord(oc + 3 * (o - 1), oc + 3 * o) >= 0) bad++;
        int any = 0;
        for (int c = 0; c < 8; c++) {
            int32_t j = map[o * 8 + (size_t)c];
            if (j < 0) continue;
            if ((size_t)j >= t->n) { bad++; continue; }
            any = 1;
            seen[j]++;
            const int32_t *x = t->coords + 3 * (size_t)j;
            for (int d = 0; d < 3; d++)
                bad += x[d] != 2 * oc[3 * o + d] + ((c >> d) & 1) || floor2(x[d]) != oc[3 * o + d];
        }
        bad += !any;
    }
    for (size_t i = 0; i < t->n; i++) bad += seen[i] != 1;
    free(seen);
    return bad;
}

/* The Up map: 8n outputs strictly increasing, each 2 * parent + offset. */
static size_t up_mismatches(const sv_sparse *t, const int32_t *oc, const int32_t *map)
{
    size_t bad = 0;
    for (size_t o = 0; o < 8 * t->n; o++) {
        if (o > 0 && cmp_coord(oc + 3 * (o - 1), oc + 3 * o) >= 0) bad++;
        int32_t p = map[2 * o], c = map[2 * o + 1];
        if (p < 0 || (size_t)p >= t->n || c < 0 || c > 7) { bad++; continue; }
        for (int d = 0; d < 3; d++) bad += oc[3 * o + d] != 2 * t->coords[3 * (size_t)p + d] + ((c >> d) & 1);
    }
    return bad;
}

static void check_all(void)
{
    static const size_t sizes[] = {1, 7, 1000, 20000};
    for (size_t s = 0; s < sizeof sizes / sizeof sizes[0]; s++) {
        size_t n = sizes[s];
        sv_sparse set;
        CHECK(make_set(n, &set, 1) == 0, "set of %zu: %s", n, sv_last_error());
        if (!set.coords) continue;
        int32_t *kmap = malloc(n * 27 * sizeof *kmap);
        CHECK(kmap && sv_kmap_build(set.coords, n, kmap) == 0, "kmap n=%zu: %s", n, sv_last_error());
        size_t bad = kmap_mismatches(&set, kmap);
        CHECK(bad == 0, "kernel map n=%zu: %zu wrong entries", n, bad);
        printf("  n=%-6zu kernel map: %5.2f neighbours per voxel%s\n", n,
               (double)sv_kmap_pairs(kmap, n) / (double)n, bad ? "  WRONG" : "");
        maps mp = {n, 0, kmap, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL};
        int32_t *dcoords = NULL, *ucoords = malloc(8 * n * 3 * sizeof *ucoords);
        mp.up = malloc(8 * n * 2 * sizeof *mp.up);
        CHECK(sv_down_map(set.coords, n, &dcoords, &mp.nd, &mp.down) == 0, "down map n=%zu: %s", n,
              sv_last_error());
        CHECK(ucoords && mp.up && sv_up_map(set.coords, n, ucoords, mp.up) == 0, "up map n=%zu: %s", n,
              sv_last_error());
        if (!mp.down || !ucoords || !mp.up) exit(1);
        size_t dbad = down_mismatches(&set, dcoords, mp.nd, mp.down);
        size_t ubad = up_mismatches(&set, ucoords, mp.up);
        CHECK(dbad == 0 && ubad == 0, "n=%zu: down map %zu, up map %zu wrong entries", n, dbad, ubad);
        printf("  n=%-6zu down map: %zu outputs (%.2f children each)%s; up map: %zu outputs%s\n", n, mp.nd,
               (double)n / (double)mp.nd, dbad ? " WRONG" : "", 8 * n, ubad ? " WRONG" : "");
        mp.dkmap = upload(kmap, n * 27 * sizeof *kmap);
        mp.ddown = upload(mp.down, mp.nd * 8 * sizeof *mp.down);
        mp.dup = upload(mp.up, 8 * n * 2 * sizeof *mp.up);
        for (size_t c = 0; c < NCASES; c++) {
            double e = run_case(&cases[c], &mp);
            CHECK(e <= TOL, "%s n=%zu: error %.3g over %.0e", cases[c].name, n, e, TOL);
            if (!(e <= cases[c].worst)) cases[c].worst = e;
        }
        bwd_maps(&mp);
        for (size_t c = 0; c < NBCASES; c++) {
            double e = run_bwd_case(&bcases[c], &mp);
            CHECK(e <= bcases[c].tol, "%s n=%zu: error %.3g over %.0e", bcases[c].name, n, e, bcases[c].tol);
            if (!(e <= bcases[c].worst)) bcases[c].worst = e;
        }
        clReleaseMemObject(mp.dinv), clReleaseMemObject(mp.dchildren);
        free(mp.inv), free(mp.children);
        clReleaseMemObject(mp.dkmap), clReleaseMemObject(mp.ddown), clReleaseMemObject(mp.dup);
        free(kmap), free(mp.down), free(mp.up), free(dcoords), free(ucoords);
        sv_sparse_free(&set);
    }
    for (size_t c = 0; c < NCASES; c++)
        printf("  %-16s max rel error %.2e  %s\n", cases[c].name, cases[c].worst,
               cases[c].worst <= TOL ? "ok" : "FAILED");
    for (size_t c = 0; c < NBCASES; c++)
        printf("  %-20s max rel error %.2e (bound %.0e)  %s\n", bcases[c].name, bcases[c].worst,
               bcases[c].tol, bcases[c].worst <= bcases[c].tol ? "ok" : "FAILED");
}

/* ---- occupancy top-k: the kept set must equal the reference's exactly ---- */

/* i comes before j in the top-k order: higher key, equal keys by lower index. */
static int topk_before(const float *l, size_t i, size_t j)
{
    uint32_t a = sv_logit_key(l[i]), b = sv_logit_key(l[j]);
    return a > b || (a == b && i < j);
}

/* The reference's own result: min(k, n) kept, and the last kept before the first not. */
static int topk_valid(const float *l, size_t n, size_t k, const uint8_t *keep)
{
    size_t kept = 0, last = SIZE_MAX, first = SIZE_MAX;
    for (size_t i = 0; i < n; i++) {
        if (keep[i] > 1) return 0;
        if (keep[i]) {
            kept++;
            if (last == SIZE_MAX || topk_before(l, last, i)) last = i;
        } else if (first == SIZE_MAX || topk_before(l, i, first)) {
            first = i;
        }
    }
    if (kept != (k < n ? k : n)) return 0;
    return last == SIZE_MAX || first == SIZE_MAX || topk_before(l, last, first);
}

static const char *const topk_dists[] = {"5 values", "continuous", "all equal", "+-0, +-inf, 3 values"};

static void topk_logits(float *l, size_t n, int dist)
{
    for (size_t i = 0; i < n; i++) {
        uint64_t r = rnd64();
        switch (dist) {
        case 0: l[i] = (float)(r % 5) * 0.5f - 1.0f; break;
        case 1: l[i] = frand(-4.0f, 4.0f); break;
        case 2: l[i] = 0.25f; break;
        default: {
            static const float v[] = {0.0f, -0.0f, INFINITY, -INFINITY, 1.5f, -2.0f, 1e-40f};
            l[i] = v[r % 7];
        }
        }
    }
}

static void check_topk(void)
{
    static const size_t sizes[] = {1, 2, 7, 1000, 20000, 300000};
    size_t calls = 0, wrong = 0;
    for (size_t s = 0; s < sizeof sizes / sizeof sizes[0]; s++) {
        size_t n = sizes[s];
        float *l = malloc(n * sizeof *l);
        uint8_t *want = malloc(n), *got = malloc(n);
        if (!l || !want || !got) { printf("FAIL out of memory\n"); exit(1); }
        for (int dist = 0; dist < 4; dist++) {
            topk_logits(l, n, dist);
            cl_mem dl = upload(l, n * sizeof *l), dk = scratch(n);
            size_t ks[] = {0, 1, 2, n / 3, n / 2, n > 0 ? n - 1 : 0, n, n + 5, (size_t)(rnd64() % (n + 1))};
            for (size_t q = 0; q < sizeof ks / sizeof ks[0]; q++) {
                size_t k = ks[q];
                CHECK(sv_ref_topk(l, n, k, want) == 0, "topk ref: %s", sv_last_error());
                CHECK(topk_valid(l, n, k, want), "topk reference wrong: n=%zu k=%zu (%s)", n, k, topk_dists[dist]);
                memset(got, 0xee, n);
                clEnqueueWriteBuffer(dev.queue, dk, CL_TRUE, 0, n, got, 0, NULL, NULL);
                int rc = sv_cl_topk(&nn, dl, n, k, dk);
                CHECK(rc == 0, "topk n=%zu k=%zu: %s", n, k, sv_last_error());
                download(dk, got, n);
                size_t diff = 0;
                for (size_t i = 0; i < n; i++) diff += got[i] != want[i];
                CHECK(diff == 0, "topk n=%zu k=%zu (%s): %zu of %zu differ", n, k, topk_dists[dist], diff, n);
                calls++, wrong += diff != 0;
            }
            clReleaseMemObject(dl), clReleaseMemObject(dk);
        }
        free(l), free(want), free(got);
    }
    printf("  %-16s %zu (n, k, logits) cases, %zu not identical  %s\n", "topk", calls, wrong,
           wrong ? "FAILED" : "ok");
}

/* ---- error paths: a clear message, never a crash ---- */

static void check_errors(void)
{
    sv_cl bad;
    CHECK(sv_cl_open(&bad, "no-such-device-xyz") != 0 && strstr(sv_last_error(), "no-such-device-xyz"),
          "bad selector: \"%s\"", sv_last_error());
    sv_cl_close(&bad);
    printf("  (a compiler message for a deliberately broken kernel may follow on stderr)\n");
    fflush(stdout);
    const char *broken = "__kernel void k(__global float *p) { p[0] = undeclared_thing; }";
    cl_program p;
    CHECK(sv_cl_build(&dev, &broken, 1, NULL, &p) != 0 && strstr(sv_last_error(), "undeclared_thing"),
          "broken kernel: \"%s\"", sv_last_error());
    sv_sparse t;
    if (sv_sparse_alloc(&t, 3, 1) == 0) {
        int32_t c[9] = {1, 2, 3, 0, 0, 0, 1, 2, 3};
        memcpy(t.coords, c, sizeof c);
        CHECK(sv_sparse_sort(&t) != 0 && strstr(sv_last_error(), "duplicate"), "duplicate voxel: \"%s\"",
              sv_last_error());
        sv_sparse_free(&t);
    }
}

/* ---- --bench ---- */

/* Seconds per call of the enqueued op (best of batches, at least ~0.3 s in all). */
typedef int (*op_fn)(void *ctx);
static double time_op(op_fn fn, void *ctx)
{
    fn(ctx); /* first use compiles for this work-group size */
    clFinish(dev.queue);
    double best = INFINITY, spent = 0.0;
    int reps = 1;
    while (spent < 0.3) {
        double t0 = sv_now();
        for (int r = 0; r < reps; r++) fn(ctx);
        clFinish(dev.queue);
        double dt = sv_now() - t0;
        spent += dt;
        if (dt / reps < best) best = dt / reps;
        if (dt < 0.05) reps *= 2;
    }
    return best;
}

typedef struct bctx {
    const kcase *kc;
    size_t n, nd, nu; /* voxels; Down outputs; Up outputs (Up from the Down outputs) */
    cl_mem map, down, up, x, x2, w, b, out, keep;
    size_t k;
} bctx;

static int bench_call(void *p)
{
    bctx *c = p;
    switch (c->kc->op) {
    case K_SCONV: return sv_cl_sconv3(&nn, c->map, c->n, c->x, c->kc->cin, c->w, c->b, c->kc->cout, c->out);
    case K_LIN: return sv_cl_lin(&nn, c->n, c->x, c->kc->cin, c->w, c->b, c->kc->cout, c->out);
    case K_RELU: return sv_cl_relu(&nn, c->n * 16, c->x, c->out);
    case K_DOWN: return sv_cl_down(&nn, c->down, c->nd, c->x, c->kc->cin, c->w, c->b, c->kc->cout, c->out);
    case K_UP: return sv_cl_up(&nn, c->up, c->nu, c->x, c->kc->cin, c->w, c->b, c->kc->cout, c->out);
    default: return sv_cl_add(&nn, c->n * 16, c->x, c->x2, c->out);
    }
}

typedef struct pctx {
    cl_kernel k;
    size_t global;
} pctx;

static int topk_call(void *p)
{
    bctx *c = p;
    return sv_cl_topk(&nn, c->x, c->n, c->k, c->keep);
}

static int peak_call(void *p)
{
    pctx *c = p;
    size_t local = 64;
    return clEnqueueNDRangeKernel(dev.queue, c->k, 1, NULL, &c->global, &local, 0, NULL, NULL) != CL_SUCCESS;
}

static double measure_peak(void)
{
    const char *src = sv_cl_source("peak");
    cl_program prog;
    if (!src || sv_cl_build(&dev, &src, 1, NULL, &prog)) {
        printf("peak: %s\n", src ? sv_last_error() : "cl/peak.cl not embedded");
        return 0.0;
    }
    cl_int err, iters = 2048;
    cl_float a = 0.999f, b = 1e-3f;
    pctx c = {clCreateKernel(prog, "fma_peak", &err), 64 * 16 * (size_t)(dev.info.compute_units ? dev.info.compute_units : 1)};
    cl_mem out = scratch(c.global * 4);
    clSetKernelArg(c.k, 0, sizeof iters, &iters);
    clSetKernelArg(c.k, 1, sizeof a, &a);
    clSetKernelArg(c.k, 2, sizeof b, &b);
    clSetKernelArg(c.k, 3, sizeof out, &out);
    double t = time_op(peak_call, &c);
    clReleaseMemObject(out);
    clReleaseKernel(c.k);
    clReleaseProgram(prog);
    return 2.0 * 16 * 24 * (double)iters * (double)c.global / t * 1e-9;
}

/* --bench for the backward kernels on the bench set: c's maps and features, the Down
 * inverse of the set (n x 2) and the Up children of the Down outputs (nd x 8). The
 * FLOP counts are the forward's (2 cin cout per gathered pair; cout adds per row for
 * the bias). */
typedef struct bwctx {
    const bcase *bc;
    const bctx *c;
    cl_mem inv, children, g, din, dw;
} bwctx;

static int bench_bwd_call(void *p)
{
    bwctx *q = p;
    const bctx *c = q->c;
    int ci = q->bc->cin, co = q->bc->cout;
    switch (q->bc->op) {
    case B_SCONV_DATA: return sv_cl_sconv3_bwd_data(&nnb, c->map, c->n, q->g, ci, c->w, co, q->din);
    case B_SCONV_W: return sv_cl_sconv3_bwd_weight(&nnb, c->map, c->n, c->x, ci, q->g, co, q->dw);
    case B_LIN_DATA: return sv_cl_lin_bwd_data(&nnb, c->n, q->g, ci, c->w, co, q->din);
    case B_LIN_W: return sv_cl_lin_bwd_weight(&nnb, c->n, c->x, ci, q->g, co, q->dw);
    case B_RELU: return sv_cl_relu_bwd(&nnb, c->n * 16, c->x, q->g, q->din);
    case B_DOWN_DATA: return sv_cl_down_bwd_data(&nnb, q->inv, c->n, q->g, ci, c->w, co, q->din);
    case B_DOWN_W: return sv_cl_down_bwd_weight(&nnb, c->down, c->nd, c->x, ci, q->g, co, q->dw);
    case B_UP_DATA: return sv_cl_up_bwd_data(&nnb, q->children, c->nd, q->g, ci, c->w, co, q->din);
    case B_UP_W: return sv_cl_up_bwd_weight(&nnb, q->children, c->nd, c->x, ci, q->g, co, q->dw);
    default: return sv_cl_bias_bwd(&nnb, c->n, q->g, co, q->dw);
    }
}

static void bench_bwd(const bctx *c, size_t pairs, const int32_t *down, const int32_t *up, double peak)
{
    int32_t *inv = malloc(c->n * 2 * sizeof *inv), *ch = malloc(c->nd * 8 * sizeof *ch);
    if (!inv || !ch || sv_down_inverse(down, c->nd, c->n, inv) || sv_up_children(up, c->nu, c->nd, ch)) {
        printf("backward maps: %s\n", sv_last_error());
        free(inv), free(ch);
        return;
    }
    size_t rows = c->nu > c->n ? c->nu : c->n;
    float *g = alloc_f(rows * 16);
    fill(g, rows * 16, 1.0f);
    bwctx q = {NULL, c, upload(inv, c->n * 2 * 4), upload(ch, c->nd * 8 * 4), upload(g, rows * 16 * 4),
               scratch(c->n * 16 * 4), scratch(27 * 16 * 16 * 4)};
    for (size_t k = 0; k < NBCASES; k++) {
        const bcase *bc = q.bc = &bcases[k];
        double t = time_op(bench_bwd_call, &q);
        double cc = 2.0 * bc->cin * bc->cout;
        double flops = bc->op <= B_SCONV_W ? cc * (double)pairs
                       : bc->op == B_UP_DATA || bc->op == B_UP_W ? cc * (double)c->nu
                       : bc->op == B_RELU ? 16.0 * (double)c->n
                       : bc->op == B_BIAS ? (double)bc->cout * (double)c->n
                                          : cc * (double)c->n;
        double gf = flops / t * 1e-9;
        printf("  %-20s %6.3f %10.2f %7.1f%%\n", bc->name, t * 1e3, gf, peak > 0 ? 100.0 * gf / peak : 0.0);
    }
    clReleaseMemObject(q.inv), clReleaseMemObject(q.children), clReleaseMemObject(q.g);
    clReleaseMemObject(q.din), clReleaseMemObject(q.dw);
    free(inv), free(ch), free(g);
}

static void bench(void)
{
    double peak = measure_peak();
    printf("\nFP32 peak (FMA throughput kernel): %.1f GFLOP/s\n", peak);
    static const size_t sizes[] = {100000, 1000000};
    for (size_t s = 0; s < 2; s++) {
        size_t n = sizes[s];
        sv_sparse set;
        if (make_set(n, &set, 16)) {
            printf("bench n=%zu: %s\n", n, sv_last_error());
            return;
        }
        int32_t *kmap = malloc(n * 27 * sizeof *kmap);
        double tk = INFINITY;
        for (int r = 0; r < 3; r++) {
            double t0 = sv_now();
            if (sv_kmap_build(set.coords, n, kmap)) { printf("kmap: %s\n", sv_last_error()); return; }
            double dt = sv_now() - t0;
            if (dt < tk) tk = dt;
        }
        size_t pairs = sv_kmap_pairs(kmap, n);
        printf("\nn = %zu voxels, %.2f neighbours per voxel; kernel map build %.1f ms (%.0f ns/voxel)\n", n,
               (double)pairs / (double)n, tk * 1e3, tk * 1e9 / (double)n);
        bctx c = {0};
        int32_t *dcoords, *down, *ucoords, *up;
        double t0 = sv_now();
        if (sv_down_map(set.coords, n, &dcoords, &c.nd, &down)) { printf("down map: %s\n", sv_last_error()); return; }
        double tdown = sv_now() - t0;
        c.nu = 8 * c.nd;
        ucoords = malloc(c.nu * 3 * sizeof *ucoords), up = malloc(c.nu * 2 * sizeof *up);
        t0 = sv_now();
        if (!ucoords || !up || sv_up_map(dcoords, c.nd, ucoords, up)) { printf("up map: %s\n", sv_last_error()); return; }
        double tup = sv_now() - t0;
        printf("down: %zu -> %zu voxels, map build %.1f ms; up: %zu -> %zu voxels, map build %.1f ms\n", n, c.nd,
               tdown * 1e3, c.nd, c.nu, tup * 1e3);
        printf("  %-16s %10s %10s %8s\n", "kernel", "ms", "GFLOP/s", "of peak");
        float *w = malloc(27 * 16 * 16 * sizeof *w), *b = malloc(16 * sizeof *b);
        fill(w, 27 * 16 * 16, 0.05f);
        fill(b, 16, 0.1f);
        c.n = n;
        c.map = upload(kmap, n * 27 * 4);
        c.down = upload(down, c.nd * 8 * 4);
        c.up = upload(up, c.nu * 2 * 4);
        c.keep = scratch(n);
        c.k = n / 2;
        c.x = upload(set.feats, n * 16 * 4);
        c.x2 = upload(set.feats, n * 16 * 4);
        c.w = upload(w, 27 * 16 * 16 * 4);
        c.b = upload(b, 16 * 4);
        c.out = scratch((c.nu > n ? c.nu : n) * 16 * 4);
        for (size_t k = 0; k < NCASES; k++) {
            c.kc = &cases[k];
            double t = time_op(bench_call, &c);
            double flops = cases[k].op == K_SCONV ? 2.0 * cases[k].cin * cases[k].cout * (double)pairs
                           : cases[k].op == K_LIN ? 2.0 * cases[k].cin * cases[k].cout * (double)n
                           : cases[k].op == K_DOWN ? 2.0 * cases[k].cin * cases[k].cout * (double)n
                           : cases[k].op == K_UP ? 2.0 * cases[k].cin * cases[k].cout * (double)c.nu
                                                  : 16.0 * (double)n;
            double g = flops / t * 1e-9;
            printf("  %-16s %10.3f %10.2f %7.1f%%\n", cases[k].name, t * 1e3, g, peak > 0 ? 100.0 * g / peak : 0.0);
        }
        {
            double t = time_op(topk_call, &c);
            printf("  %-16s %10.3f %10s %8s  (k = n/2, %.2f Gkeys/s)\n", "topk", t * 1e3, "-", "-",
                   (double)n / t * 1e-9);
        }
        bench_bwd(&c, pairs, down, up, peak);
        if (s == 0) { /* the C reference, one thread, for scale */
            float *o = malloc(n * 16 * sizeof *o);
            double t0 = sv_now();
            sv_ref_sconv3(kmap, n, set.feats, 16, w, b, 16, o);
            double t = sv_now() - t0;
            printf("  %-16s %10.3f %10.2f %7.1f%%\n", "C ref sconv3 16", t * 1e3,
                   2.0 * 256 * (double)pairs / t * 1e-9, peak > 0 ? 100.0 * 2.0 * 256 * (double)pairs / t * 1e-9 / peak : 0.0);
            free(o);
        }
        clReleaseMemObject(c.map), clReleaseMemObject(c.x), clReleaseMemObject(c.x2);
        clReleaseMemObject(c.w), clReleaseMemObject(c.b), clReleaseMemObject(c.out);
        clReleaseMemObject(c.down), clReleaseMemObject(c.up), clReleaseMemObject(c.keep);
        free(dcoords), free(down), free(ucoords), free(up);
        free(w), free(b), free(kmap);
        sv_sparse_free(&set);
    }
}

int main(int argc, char **argv)
{
    int do_bench = argc > 1 && !strcmp(argv[1], "--bench");
    if (argc > 1 && !do_bench) {
        fprintf(stderr, "usage: checkkernels [--bench]\n");
        return 2;
    }
    double t0 = sv_now();
    if (sv_cl_open(&dev, NULL)) {
        printf("FAIL: %s\n", sv_last_error());
        return 1;
    }
    printf("device: %s (%s, %s, %u compute units, %.1f GiB)\n", dev.info.name, dev.info.type,
           dev.info.platform, dev.info.compute_units, (double)dev.info.global_mem / (1 << 30));
    if (sv_cl_nn_init(&nn, &dev)) {
        printf("FAIL: %s\n", sv_last_error());
        sv_cl_close(&dev);
        return 1;
    }
    if (sv_cl_nn_bwd_init(&nnb, &dev)) {
        printf("FAIL: %s\n", sv_last_error());
        sv_cl_nn_free(&nn);
        sv_cl_close(&dev);
        return 1;
    }
    printf("kernels built in %.2f s\n", sv_now() - t0);
    check_all();
    check_topk();
    check_errors();
    if (do_bench) bench();
    sv_cl_nn_bwd_free(&nnb);
    sv_cl_nn_free(&nn);
    sv_cl_close(&dev);
    printf("total %.2f s\n", sv_now() - t0);
    return check_result("checkkernels");
}
