#include "nn_cl.h"

#include <limits.h>
#include <string.h>

#include "error.h"

static const char *const kernel_names[SV_CLK_COUNT] = {
    "sconv3_16_16", "sconv3_1_16", "sconv3_16_1", "sconv3_any",
    "lin_16_16", "lin_1_16", "lin_16_1", "lin_any", "relu", "add",
    "down_16_16", "down_any", "up_16_16", "up_any", "topk_hist", "topk_mark",
};

/* Work-group size: global sizes are rounded up to it and kernels guard the tail. */
#define LOCAL 64

int sv_cl_nn_init(sv_cl_nn *nn, const sv_cl *cl)
{
    memset(nn, 0, sizeof *nn);
    nn->cl = cl;
    static const char *const names[] = {"gather16", "sconv", "lin", "eltwise", "resample", "topk"};
    if (sv_cl_build_kernels(cl, names, sizeof names / sizeof *names, kernel_names, SV_CLK_COUNT, &nn->prog,
                            nn->k)) {
        sv_cl_nn_free(nn);
        return -1;
    }
    cl_int err;
    nn->hist = clCreateBuffer(cl->ctx, CL_MEM_READ_WRITE, 256 * sizeof(cl_uint), NULL, &err);
    if (err != CL_SUCCESS) {
        nn->hist = NULL;
        sv_cl_nn_free(nn);
        return sv_fail("clCreateBuffer (top-k histogram): %s", sv_cl_errstr(err));
    }
    return 0;
}

void sv_cl_nn_free(sv_cl_nn *nn)
{
    if (nn->hist) clReleaseMemObject(nn->hist);
    for (int i = 0; i < SV_CLK_COUNT; i++)
        if (nn->k[i]) clReleaseKernel(nn->k[i]);
    if (nn->prog) clReleaseProgram(nn->prog);
    memset(nn, 0, sizeof *nn);
}

typedef sv_cl_arg arg;
#define A(x) SV_CL_ARG(x)

static int launch(sv_cl_nn *nn, int which, size_t items, const arg *args, int nargs)
{
    return sv_cl_launch(nn->cl, nn->k[which], kernel_names[which], items, LOCAL, args, nargs);
}

int sv_cl_sconv3(sv_cl_nn *nn, cl_mem kmap, size_t n, cl_mem in, int cin, cl_mem w,
                 cl_mem bias, int cout, cl_mem out)
{
    if (sv_cl_check_rows(n, cin, cout)) return -1;
    cl_uint un = (cl_uint)n;
    if ((cin == 16 || cin == 1) && (cout == 16 || cout == 1) && cin + cout > 2) {
        arg a[] = {A(un), A(kmap), A(in), A(w), A(bias), A(out)};
        int which = cin == 1 ? SV_CLK_SCONV3_1_16 : cout == 1 ? SV_CLK_SCONV3_16_1 : SV_CLK_SCONV3_16_16;
        return launch(nn, which, which == SV_CLK_SCONV3_16_16 ? sv_cl_gather16_items(nn->cl->info.wide, n) : n, a, 6);
    }
    cl_int ci = cin, co = cout;
    arg a[] = {A(un), A(ci), A(co), A(kmap), A(in), A(w), A(bias), A(out)};
    return launch(nn, SV_CLK_SCONV3_ANY, n, a, 8);
}

int sv_cl_lin(sv_cl_nn *nn, size_t n, cl_mem in, int cin, cl_mem w, cl_mem bias, int cout,
              cl_mem out)
{
    if (sv_cl_check_rows(n, cin, cout)) return -1;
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

int sv_cl_down(sv_cl_nn *nn, cl_mem map, size_t nout, cl_mem in, int cin, cl_mem w,
               cl_mem bias, int cout, cl_mem out)
{
    if (sv_cl_check_rows(nout, cin, cout)) return -1;
    cl_uint un = (cl_uint)nout;
    if (cin == 16 && cout == 16) {
        arg a[] = {A(un), A(map), A(in), A(w), A(bias), A(out)};
        return launch(nn, SV_CLK_DOWN_16_16, nout, a, 6);
    }
    cl_int ci = cin, co = cout;
    arg a[] = {A(un), A(ci), A(co), A(map), A(in), A(w), A(bias), A(out)};
    return launch(nn, SV_CLK_DOWN_ANY, nout, a, 8);
}

int sv_cl_up(sv_cl_nn *nn, cl_mem map, size_t nout, cl_mem in, int cin, cl_mem w,
             cl_mem bias, int cout, cl_mem out)
{
    if (sv_cl_check_rows(nout, cin, cout)) return -1;
    cl_uint un = (cl_uint)nout;
    if (cin == 16 && cout == 16) {
        arg a[] = {A(un), A(map), A(in), A(w), A(bias), A(out)};
        return launch(nn, SV_CLK_UP_16_16, nout, a, 6);
    }
    cl_int ci = cin, co = cout;
    arg a[] = {A(un), A(ci), A(co), A(map), A(in), A(w), A(bias), A(out)};
    return launch(nn, SV_CLK_UP_ANY, nout, a, 8);
}

/* One histogram pass of the radix select into host[256]. */
static int topk_pass(sv_cl_nn *nn, cl_uint n, cl_mem logits, cl_uint mode, cl_uint prefix,
                     cl_uint pmask, cl_uint shift, cl_uint t, cl_uint *host)
{
    cl_uint zero = 0;
    cl_int err = clEnqueueFillBuffer(nn->cl->queue, nn->hist, &zero, sizeof zero, 0,
                                     256 * sizeof(cl_uint), 0, NULL, NULL);
    if (err != CL_SUCCESS) return sv_fail("top-k: clEnqueueFillBuffer: %s", sv_cl_errstr(err));
    /* about 16 logits per work-item, at most 256 work-groups */
    size_t groups = ((size_t)n + LOCAL * 16 - 1) / (LOCAL * 16);
    if (groups > 256) groups = 256;
    if (groups < 1) groups = 1;
    arg a[] = {A(n), A(logits), A(mode), A(prefix), A(pmask), A(shift), A(t), A(nn->hist)};
    if (launch(nn, SV_CLK_TOPK_HIST, groups * LOCAL, a, 8)) return -1;
    err = clEnqueueReadBuffer(nn->cl->queue, nn->hist, CL_TRUE, 0, 256 * sizeof(cl_uint), host,
                              0, NULL, NULL);
    if (err != CL_SUCCESS) return sv_fail("top-k: reading the histogram: %s", sv_cl_errstr(err));
    return 0;
}

int sv_cl_topk(sv_cl_nn *nn, cl_mem logits, size_t n, size_t k, cl_mem keep)
{
    if (!nn->hist) return sv_fail("OpenCL kernels not initialised");
    if (n > (size_t)1 << 31) return sv_fail("top-k: too many logits (%zu)", n);
    if (n == 0) return 0;
    if (k == 0 || k >= n) {
        cl_uchar v = k ? 1 : 0;
        cl_int err = clEnqueueFillBuffer(nn->cl->queue, keep, &v, 1, 0, n, 0, NULL, NULL);
        if (err != CL_SUCCESS) return sv_fail("top-k: clEnqueueFillBuffer: %s", sv_cl_errstr(err));
        return 0;
    }
    cl_uint un = (cl_uint)n, h[256];
    /* T = the k-th largest key, a byte at a time from the top; need = how many of the
     * keys equal to the prefix so far are still to be kept. */
    cl_uint prefix = 0, pmask = 0, equal = 0;
    size_t need = k;
    for (int shift = 24; shift >= 0; shift -= 8) {
        if (topk_pass(nn, un, logits, 0, prefix, pmask, (cl_uint)shift, 0, h)) return -1;
        int b = 255;
        for (; b > 0 && need > h[b]; b--) need -= h[b];
        if (need > h[b]) return sv_fail("top-k: inconsistent histogram");
        prefix |= (cl_uint)b << shift;
        pmask |= 0xffu << shift;
        equal = h[b];
    }
    /* Of the `equal` logits with key T keep the `need` of lowest index: the cut index
     * is the need-th smallest index among them (none needed when all are kept). */
    cl_uint t = prefix, icut = 0xffffffffu;
    if (need < equal) {
        int top = 0;
        while (top < 24 && (un - 1) >> (top + 8)) top += 8;
        cl_uint ip = 0, im = 0;
        for (int shift = top; shift >= 0; shift -= 8) {
            if (topk_pass(nn, un, logits, 1, ip, im, (cl_uint)shift, t, h)) return -1;
            int b = 0;
            for (; b < 255 && need > h[b]; b++) need -= h[b];
            if (need > h[b]) return sv_fail("top-k: inconsistent histogram");
            ip |= (cl_uint)b << shift;
            im |= 0xffu << shift;
        }
        icut = ip;
    }
    arg a[] = {A(un), A(logits), A(t), A(icut), A(keep)};
    return launch(nn, SV_CLK_TOPK_MARK, n, a, 5);
}
