/* sirvdb devices: every OpenCL device, and whether it runs the network's kernels right. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cl_device.h"
#include "cli.h"
#include "error.h"
#include "nn_cl.h"
#include "nn_ref.h"
#include "sparse.h"

static const char devices_help[] =
    "usage: sirvdb devices [--no-test]\n"
    "\n"
    "Lists the OpenCL devices of every platform: index, type, compute units, memory and\n"
    "name. Each device then runs a short self-test: it builds sirvdb's kernels and runs a\n"
    "16->16 sparse convolution and an occupancy top-k on random data, compared with the\n"
    "C reference (relative error below 1e-4, top-k identical).\n"
    "\n"
    "Select a device for other commands with --device D or SIRVDB_DEVICE=D, where D is an\n"
    "index from this list, a type (gpu, cpu, accelerator) or part of the name; the\n"
    "default is the first GPU, else the first CPU. Built kernel programs are kept in\n"
    "~/.cache/sirvdb/cl (SIRVDB_CL_CACHE=DIR for another folder, =off for none).\n"
    "\n"
    "options:\n"
    "  --no-test  list only, skip the self-tests\n";

#define SELFTEST_SIDE 12 /* random voxels in a 12^3 box: every kernel-map case occurs */
#define SELFTEST_TOL 1e-4

static unsigned long long rng_state = 0x9E3779B97F4A7C15ull;

static double rnd(void) /* uniform in [-1, 1), xorshift64*: reproducible self-tests */
{
    rng_state ^= rng_state >> 12, rng_state ^= rng_state << 25, rng_state ^= rng_state >> 27;
    return (double)((rng_state * 2685821657736338717ull) >> 11) / 4503599627370496.0 - 1.0;
}

static cl_mem upload(const sv_cl *cl, const void *src, size_t bytes)
{
    cl_int err;
    cl_mem m = clCreateBuffer(cl->ctx, CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, bytes,
                              (void *)src, &err);
    if (err != CL_SUCCESS) sv_fail("clCreateBuffer: %s", sv_cl_errstr(err));
    return err == CL_SUCCESS ? m : NULL;
}

/* Runs SConv3 16->16 and top-k on the device and the reference; *rel gets the conv's max
 * relative error. Returns 0 when both agree, -1 with the reason recorded. */
static int selftest(const sv_cl *cl, double *rel)
{
    enum { C = 16 };
    sv_cl_nn nn = {0};
    if (sv_cl_nn_init(&nn, cl)) return -1;
    int32_t coords[SELFTEST_SIDE * SELFTEST_SIDE * SELFTEST_SIDE * 3];
    size_t n = 0;
    for (int x = 0; x < SELFTEST_SIDE; x++)
        for (int y = 0; y < SELFTEST_SIDE; y++)
            for (int z = 0; z < SELFTEST_SIDE; z++)
                if (rnd() < 0.0) coords[3 * n] = x, coords[3 * n + 1] = y, coords[3 * n + 2] = z, n++;
    int32_t *kmap = malloc(n * SV_KMAP_K * sizeof *kmap);
    float *in = malloc(n * C * sizeof *in), *want = malloc(n * C * sizeof *want);
    float *got = malloc(n * C * sizeof *got), *w = malloc(SV_KMAP_K * C * C * sizeof *w);
    float b[C];
    uint8_t *keep_ref = malloc(n), *keep_cl = malloc(n);
    cl_mem dk = NULL, din = NULL, dw = NULL, db = NULL, dout = NULL, dkeep = NULL;
    int rc = -1;
    if (!kmap || !in || !want || !got || !w || !keep_ref || !keep_cl) {
        sv_fail("out of memory");
        goto out;
    }
    for (size_t i = 0; i < n * C; i++) in[i] = (float)rnd();
    for (size_t i = 0; i < (size_t)SV_KMAP_K * C * C; i++) w[i] = (float)(0.1 * rnd());
    for (int i = 0; i < C; i++) b[i] = (float)rnd();
    if (sv_kmap_build(coords, n, kmap)) goto out;
    sv_ref_sconv3(kmap, n, in, C, w, b, C, want);
    size_t k = n / 3; /* top-k logits: the first n floats of the conv output */
    if (!(dk = upload(cl, kmap, n * SV_KMAP_K * sizeof *kmap)) || !(din = upload(cl, in, n * C * sizeof *in)) ||
        !(dw = upload(cl, w, SV_KMAP_K * C * C * sizeof *w)) || !(db = upload(cl, b, sizeof b)) ||
        !(dout = upload(cl, got, n * C * sizeof *got)) || !(dkeep = upload(cl, keep_cl, n)))
        goto out;
    if (sv_cl_sconv3(&nn, dk, n, din, C, dw, db, C, dout) || sv_cl_topk(&nn, dout, n, k, dkeep))
        goto out;
    cl_int err = clEnqueueReadBuffer(cl->queue, dout, CL_TRUE, 0, n * C * sizeof *got, got, 0, NULL, NULL);
    if (err == CL_SUCCESS) err = clEnqueueReadBuffer(cl->queue, dkeep, CL_TRUE, 0, n, keep_cl, 0, NULL, NULL);
    if (err != CL_SUCCESS) {
        sv_fail("reading results: %s", sv_cl_errstr(err));
        goto out;
    }
    double mag = 0.0, d = 0.0;
    for (size_t i = 0; i < n * C; i++) {
        mag = fmax(mag, fabs((double)want[i]));
        double e = fabs((double)want[i] - (double)got[i]);
        if (!(e <= d)) d = e; /* NaN counts as a failure */
    }
    *rel = d / mag;
    if (!(*rel <= SELFTEST_TOL)) {
        sv_fail("sparse convolution differs from the reference (rel err %.3g)", *rel);
        goto out;
    }
    /* top-k ran on the device's own conv output, so it may differ where logits tie
     * within rounding; the reference on the same logits must match exactly */
    if (sv_ref_topk(got, n, k, keep_ref)) goto out;
    if (memcmp(keep_ref, keep_cl, n) != 0) {
        sv_fail("occupancy top-k differs from the reference");
        goto out;
    }
    rc = 0;
out:
    if (dk) clReleaseMemObject(dk);
    if (din) clReleaseMemObject(din);
    if (dw) clReleaseMemObject(dw);
    if (db) clReleaseMemObject(db);
    if (dout) clReleaseMemObject(dout);
    if (dkeep) clReleaseMemObject(dkeep);
    free(kmap), free(in), free(want), free(got), free(w), free(keep_ref), free(keep_cl);
    sv_cl_nn_free(&nn);
    return rc;
}

int cmd_devices(int argc, char **argv)
{
    const char *cmd = "devices";
    int test = 1;
    for (int i = 1; i < argc; i++) {
        if (cli_is_help(argv[i])) {
            fputs(devices_help, stdout);
            return 0;
        } else if (strcmp(argv[i], "--no-test") == 0) {
            test = 0;
        } else {
            return cli_usage_error(cmd, "unknown argument '%s'", argv[i]);
        }
    }
    enum { MAX = 64 };
    sv_cl_device_info devs[MAX];
    int n = sv_cl_list(devs, MAX);
    if (n < 0) return cli_report(cmd);
    if (n == 0) {
        sv_fail("OpenCL platforms found but no devices: install an OpenCL driver, for the CPU "
                "apt-get install pocl-opencl-icd");
        return cli_report(cmd);
    }
    if (n > MAX) n = MAX;
    printf("%-5s %-5s %4s %10s  %-44s %s\n", "index", "type", "CUs", "memory", "name (platform)",
           test ? "self-test" : "");
    int failed = 0;
    for (int i = 0; i < n; i++) {
        char name[300];
        snprintf(name, sizeof name, "%s (%s)", devs[i].name, devs[i].platform);
        printf("%-5d %-5s %4u %7.1f GiB  %-44s ", devs[i].index, devs[i].type, devs[i].compute_units,
               (double)devs[i].global_mem / (1024.0 * 1024.0 * 1024.0), name);
        fflush(stdout);
        if (!test) {
            printf("\n");
            continue;
        }
        char sel[16];
        snprintf(sel, sizeof sel, "%d", i);
        sv_cl cl;
        double rel = 0.0, t0 = sv_now();
        if (sv_cl_open(&cl, sel) == 0 && selftest(&cl, &rel) == 0) {
            printf("ok (rel err %.1e, %.2f s)\n", rel, sv_now() - t0);
        } else {
            printf("FAILED: %s\n", sv_last_error());
            failed++;
        }
        sv_cl_close(&cl);
    }
    if (failed) fprintf(stderr, "sirvdb devices: %d of %d device(s) failed the self-test\n", failed, n);
    return failed ? 1 : 0;
}
