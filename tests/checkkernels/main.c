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
 *   checkkernels --test P   only the parts P (comma-separated: layers, topk, errors)
 *   checkkernels --bench    also GFLOP/s per kernel at 100k and 1M voxels, the kernel
 *                           map build time, and the device's measured FP32 peak
 *   checkkernels --bench --band MESH K   the same on the band of MESH (or .vdb) at K,
 *                           a real surface's neighbourhoods instead of a sphere's
 *
 * One file per part, as dav1d's checkasm: layers.c (kernel maps, every layer kernel
 * forward and backward), topk.c, bench.c; the harness in harness.c.
 *
 * Device: SIRVDB_DEVICE (see cl_device.h); with no OpenCL platform the program fails. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "checkkernels.h"
#include "sir.h"
#include "clock.h"
#include "error.h"
#include "nn_grad_maps.h"
#include "nn_ref.h"
#include "nn_ref_bwd.h"

/* ---- error paths: a clear message, never a crash ---- */

void check_errors(void)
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

/* 1 if part is in the comma-separated list (NULL: all parts). */
static int wanted(const char *list, const char *part)
{
    if (!list) return 1;
    size_t n = strlen(part);
    for (const char *p = list; (p = strstr(p, part)); p += n)
        if ((p == list || p[-1] == ',') && (p[n] == 0 || p[n] == ',')) return 1;
    return 0;
}

int main(int argc, char **argv)
{
    static const char *const parts[] = {"layers", "topk", "errors"};
    int do_bench = 0, res = 256;
    const char *only = NULL, *band = NULL;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--bench")) do_bench = 1;
        else if (!strcmp(argv[i], "--test") && i + 1 < argc) only = argv[++i];
        else if (!strcmp(argv[i], "--band") && i + 2 < argc) {
            band = argv[++i];
            char *end;
            long k = strtol(argv[++i], &end, 10);
            if (*end || k < SV_RES_MIN || k > SV_RES_MAX) {
                fprintf(stderr, "checkkernels: --band K must be an integer in [%d, %d]\n", SV_RES_MIN, SV_RES_MAX);
                return 2;
            }
            res = (int)k;
        } else {
            fprintf(stderr, "usage: checkkernels [--test layers,topk,errors] [--bench [--band MESH K]]\n");
            return 2;
        }
    }
    if (only) {
        int any = 0;
        for (size_t k = 0; k < sizeof parts / sizeof parts[0]; k++) any |= wanted(only, parts[k]);
        if (!any) {
            fprintf(stderr, "checkkernels: --test %s names no part (layers, topk, errors)\n", only);
            return 2;
        }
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
    if (wanted(only, "layers")) check_layers();
    if (wanted(only, "topk")) check_topk();
    if (wanted(only, "errors")) check_errors();
    if (do_bench || band) bench(band, res);
    sv_cl_nn_bwd_free(&nnb);
    sv_cl_nn_free(&nn);
    sv_cl_close(&dev);
    printf("total %.2f s\n", sv_now() - t0);
    return check_result("checkkernels");
}
