#include "nn_cl.h"

#include <limits.h>
#include <string.h>

#include "error.h"

static const char *const kernel_names[SV_CLK_COUNT] = {
    "sconv3_16_16", "sconv3_1_16", "sconv3_16_1", "sconv3_any",
    "lin_16_16", "lin_1_16", "lin_16_1", "lin_any", "relu", "add",
};

/* Work-group size: global sizes are rounded up to it and kernels guard the tail. */
#define LOCAL 64

int sv_cl_nn_init(sv_cl_nn *nn, const sv_cl *cl)
{
    memset(nn, 0, sizeof *nn);
    nn->cl = cl;
    const char *names[] = {"sconv", "lin", "eltwise"};
    const char *srcs[3];
    for (int i = 0; i < 3; i++)
        if (!(srcs[i] = sv_cl_source(names[i])))
            return sv_fail("kernel source cl/%s.cl is not embedded in this build", names[i]);
    if (sv_cl_build(cl, srcs, 3, "-cl-std=CL1.2", &nn->prog)) return -1;
    for (int i = 0; i < SV_CLK_COUNT; i++) {
        cl_int err;
        nn->k[i] = clCreateKernel(nn->prog, kernel_names[i], &err);
        if (err != CL_SUCCESS) {
            nn->k[i] = NULL;
            sv_cl_nn_free(nn);
            return sv_fail("clCreateKernel %s: %s", kernel_names[i], sv_cl_errstr(err));
        }
    }
    return 0;
}

void sv_cl_nn_free(sv_cl_nn *nn)
{
    for (int i = 0; i < SV_CLK_COUNT; i++)
        if (nn->k[i]) clReleaseKernel(nn->k[i]);
    if (nn->prog) clReleaseProgram(nn->prog);
    memset(nn, 0, sizeof *nn);
}

/* Sets the arguments from a list of (size, pointer) pairs and enqueues over items. */
typedef struct arg {
    size_t size;
    const void *p;
} arg;

static int launch(sv_cl_nn *nn, int which, size_t items, const arg *args, int nargs)
{
    cl_kernel k = nn->k[which];
    if (!k) return sv_fail("OpenCL kernels not initialised");
    for (int a = 0; a < nargs; a++) {
        cl_int err = clSetKernelArg(k, (cl_uint)a, args[a].size, args[a].p);
        if (err != CL_SUCCESS)
            return sv_fail("%s: argument %d: %s", kernel_names[which], a, sv_cl_errstr(err));
    }
    if (items == 0) return 0;
    size_t local = LOCAL, global = (items + LOCAL - 1) / LOCAL * LOCAL;
    cl_int err = clEnqueueNDRangeKernel(nn->cl->queue, k, 1, NULL, &global, &local, 0, NULL, NULL);
    if (err != CL_SUCCESS) return sv_fail("%s: enqueue: %s", kernel_names[which], sv_cl_errstr(err));
    return 0;
}

#define A(x) {sizeof(x), &(x)}

static int check_n(size_t n, int cin, int cout)
{
    if (n > UINT_MAX / 27) return sv_fail("too many voxels for one launch (%zu)", n);
    if (cin < 1 || cout < 1 || cin > 4096 || cout > 4096)
        return sv_fail("bad channel counts %d -> %d", cin, cout);
    return 0;
}

int sv_cl_sconv3(sv_cl_nn *nn, cl_mem kmap, size_t n, cl_mem in, int cin, cl_mem w,
                 cl_mem bias, int cout, cl_mem out)
{
    if (check_n(n, cin, cout)) return -1;
    cl_uint un = (cl_uint)n;
    if ((cin == 16 || cin == 1) && (cout == 16 || cout == 1) && cin + cout > 2) {
        arg a[] = {A(un), A(kmap), A(in), A(w), A(bias), A(out)};
        int which = cin == 1 ? SV_CLK_SCONV3_1_16 : cout == 1 ? SV_CLK_SCONV3_16_1 : SV_CLK_SCONV3_16_16;
        return launch(nn, which, n, a, 6);
    }
    cl_int ci = cin, co = cout;
    arg a[] = {A(un), A(ci), A(co), A(kmap), A(in), A(w), A(bias), A(out)};
    return launch(nn, SV_CLK_SCONV3_ANY, n, a, 8);
}

int sv_cl_lin(sv_cl_nn *nn, size_t n, cl_mem in, int cin, cl_mem w, cl_mem bias, int cout,
              cl_mem out)
{
    if (check_n(n, cin, cout)) return -1;
    cl_uint un = (cl_uint)n;
    if ((cin == 16 || cin == 1) && (cout == 16 || cout == 1) && cin + cout > 2) {
        arg a[] = {A(un), A(in), A(w), A(bias), A(out)};
        int which = cin == 1 ? SV_CLK_LIN_1_16 : cout == 1 ? SV_CLK_LIN_16_1 : SV_CLK_LIN_16_16;
        return launch(nn, which, n, a, 5);
    }
    cl_int ci = cin, co = cout;
    arg a[] = {A(un), A(ci), A(co), A(in), A(w), A(bias), A(out)};
    return launch(nn, SV_CLK_LIN_ANY, n, a, 7);
}

int sv_cl_relu(sv_cl_nn *nn, size_t count, cl_mem in, cl_mem out)
{
    if (count > UINT_MAX - 16) return sv_fail("relu: too many elements (%zu)", count);
    cl_uint c = (cl_uint)count;
    arg a[] = {A(c), A(in), A(out)};
    return launch(nn, SV_CLK_RELU, (count + 15) / 16, a, 3);
}

int sv_cl_add(sv_cl_nn *nn, size_t count, cl_mem a, cl_mem b, cl_mem out)
{
    if (count > UINT_MAX - 16) return sv_fail("add: too many elements (%zu)", count);
    cl_uint c = (cl_uint)count;
    arg args[] = {A(c), A(a), A(b), A(out)};
    return launch(nn, SV_CLK_ADD, (count + 15) / 16, args, 4);
}
