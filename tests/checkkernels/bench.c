/* checkkernels --bench: GFLOP/s per kernel and the device's FP32 peak. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "checkkernels.h"
#include "clock.h"
#include "error.h"
#include "nn_grad_maps.h"
#include "nn_ref.h"
#include "nn_ref_bwd.h"
#include "sdf.h"
#include "surface.h"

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
    unsigned w = dev.info.wide ? 16 : 8; /* the native float vector: 8 lanes on AVX2, 16 on AVX-512 */
    char opts[32];
    snprintf(opts, sizeof opts, "-DPEAK_W=%u", w);
    if (!src || sv_cl_build(&dev, &src, 1, opts, &prog)) {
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
    return 2.0 * w * 12 * (double)iters * (double)c.global / t * 1e-9;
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
    for (size_t k = 0; k < nbcases; k++) {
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

/* Every kernel on one voxel set (coordinates sorted, random features), GFLOP/s and the
 * fraction of peak; ref: also time the C reference SConv3. */
static void bench_set(sv_sparse *set, double peak, int ref)
{
    size_t n = set->n;
    int32_t *kmap = malloc(n * 27 * sizeof *kmap);
    if (!kmap) { printf("bench: out of memory\n"); return; }
    double tk = INFINITY;
    for (int r = 0; r < 3; r++) {
        double t0 = sv_now();
        if (sv_kmap_build(set->coords, n, kmap)) { printf("kmap: %s\n", sv_last_error()); free(kmap); return; }
        double dt = sv_now() - t0;
        if (dt < tk) tk = dt;
    }
    size_t pairs = sv_kmap_pairs(kmap, n);
    printf("\nn = %zu voxels, %.2f neighbours per voxel; kernel map build %.1f ms (%.0f ns/voxel)\n", n,
           (double)pairs / (double)n, tk * 1e3, tk * 1e9 / (double)n);
    bctx c = {0};
    int32_t *dcoords, *down, *ucoords, *up;
    double t0 = sv_now();
    if (sv_down_map(set->coords, n, &dcoords, &c.nd, &down)) { printf("down map: %s\n", sv_last_error()); free(kmap); return; }
    double tdown = sv_now() - t0;
    c.nu = 8 * c.nd;
    ucoords = malloc(c.nu * 3 * sizeof *ucoords), up = malloc(c.nu * 2 * sizeof *up);
    t0 = sv_now();
    if (!ucoords || !up || sv_up_map(dcoords, c.nd, ucoords, up)) {
        printf("up map: %s\n", sv_last_error());
        free(kmap), free(dcoords), free(down), free(ucoords), free(up);
        return;
    }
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
    c.x = upload(set->feats, n * 16 * 4);
    c.x2 = upload(set->feats, n * 16 * 4);
    c.w = upload(w, 27 * 16 * 16 * 4);
    c.b = upload(b, 16 * 4);
    c.out = scratch((c.nu > n ? c.nu : n) * 16 * 4);
    for (size_t k = 0; k < ncases; k++) {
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
    if (ref) { /* the C reference, one thread, for scale */
        float *o = malloc(n * 16 * sizeof *o);
        double t1 = sv_now();
        sv_ref_sconv3(kmap, n, set->feats, 16, w, b, 16, o);
        double t = sv_now() - t1;
        printf("  %-16s %10.3f %10.2f %7.1f%%\n", "C ref sconv3 16", t * 1e3,
               2.0 * 256 * (double)pairs / t * 1e-9, peak > 0 ? 100.0 * 2.0 * 256 * (double)pairs / t * 1e-9 / peak : 0.0);
        free(o);
    }
    clReleaseMemObject(c.map), clReleaseMemObject(c.x), clReleaseMemObject(c.x2);
    clReleaseMemObject(c.w), clReleaseMemObject(c.b), clReleaseMemObject(c.out);
    clReleaseMemObject(c.down), clReleaseMemObject(c.up), clReleaseMemObject(c.keep);
    free(dcoords), free(down), free(ucoords), free(up);
    free(w), free(b), free(kmap);
}

/* The band of a mesh or .vdb at K (the codec's own conversion, band B = 1) as a voxel set
 * with 16 random feature channels. Returns 0 or -1. */
static int band_set(const char *path, int res, sv_sparse *set)
{
    sv_sdf_opts o = {.res = res, .band = 1.0, .sign = SV_SIGN_PSEUDONORMAL};
    sv_sir sir = {0};
    size_t nverts;
    if (sv_surface_to_sir(path, &o, &sir, &nverts)) return -1;
    if (sv_sparse_alloc(set, sir.n, 16)) { sv_sir_free(&sir); return -1; }
    memcpy(set->coords, sir.ijk, sir.n * 3 * sizeof *sir.ijk);
    for (size_t i = 0; i < sir.n * 16; i++) set->feats[i] = frand(-1.0f, 1.0f);
    sv_sir_free(&sir);
    return sv_sparse_sort(set);
}

void bench(const char *band, int res)
{
    double peak = measure_peak();
    printf("\nFP32 peak (FMA throughput kernel): %.1f GFLOP/s\n", peak);
    if (band) {
        sv_sparse set;
        if (band_set(band, res, &set)) {
            printf("bench %s at K = %d: %s\n", band, res, sv_last_error());
            return;
        }
        printf("\nthe band of %s at K = %d:", band, res);
        bench_set(&set, peak, 0);
        sv_sparse_free(&set);
        return;
    }
    static const size_t sizes[] = {100000, 1000000};
    for (size_t s = 0; s < 2; s++) {
        sv_sparse set;
        if (make_set(sizes[s], &set, 16)) {
            printf("bench n=%zu: %s\n", sizes[s], sv_last_error());
            return;
        }
        bench_set(&set, peak, s == 0);
        sv_sparse_free(&set);
    }
}
