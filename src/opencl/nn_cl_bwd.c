#include "nn_cl_bwd.h"

#include <limits.h>
#include <string.h>

#include "error.h"

static const char *const kernel_names[SV_CLB_COUNT] = {
    "sconv3_bwd_data_16_16", "sconv3_bwd_data_16_1", "sconv3_bwd_data_any", "lin_bwd_data_16_16",
    "lin_bwd_data_16_1", "lin_bwd_data_1_16", "lin_bwd_data_any", "down_bwd_data_16_16",
    "down_bwd_data_any", "up_bwd_data_16_16", "up_bwd_data_any", "relu_bwd", "wgrad_gather_a_16_16", "wgrad_sconv3_16_16",
    "wgrad_gather_a_1_16", "wgrad_gather_b_16_16", "wgrad_rows_16_16", "wgrad_gather_a_any", "wgrad_gather_b_any",
    "wgrad_rows_any", "wgrad_rows_vec16", "bias_partial", "bias_partial_16", "bwd_reduce",
    "bwd_transpose",
};

/* Work-group sizes: 64 for per-voxel kernels; 16 for the partial sums, whose work-items
 * each loop over a whole slice, so that small sets still spread over the compute units. */
#define LOCAL 64
#define LOCAL_PART 16

/* Rows per partial sum of a weight gradient. Fixed here (never taken from the device), so
 * the summation order and hence the result bits are the same on every device. */
#define SLICE 2048

int sv_cl_nn_bwd_init(sv_cl_nn_bwd *b, const sv_cl *cl)
{
    memset(b, 0, sizeof *b);
    b->cl = cl;
    static const char *const names[] = {"gather16", "sconv_bwd", "lin_bwd", "eltwise_bwd", "resample_bwd", "wgrad_bwd"};
    if (sv_cl_build_kernels(cl, names, sizeof names / sizeof *names, kernel_names, SV_CLB_COUNT, &b->prog,
                            b->k)) {
        sv_cl_nn_bwd_free(b);
        return -1;
    }
    return 0;
}

void sv_cl_nn_bwd_free(sv_cl_nn_bwd *b)
{
    if (b->wt) clReleaseMemObject(b->wt);
    if (b->part) clReleaseMemObject(b->part);
    for (int i = 0; i < SV_CLB_COUNT; i++)
        if (b->k[i]) clReleaseKernel(b->k[i]);
    if (b->prog) clReleaseProgram(b->prog);
    memset(b, 0, sizeof *b);
}

/* Grows a scratch buffer to at least need bytes. Releasing the old one is safe while
 * enqueued kernels still use it: OpenCL frees it only after they finish. */
static int reserve(sv_cl_nn_bwd *b, cl_mem *m, size_t *have, size_t need)
{
    if (*m && *have >= need) return 0;
    if (*m) clReleaseMemObject(*m);
    *m = NULL, *have = 0;
    size_t bytes = need > 4096 ? need : 4096;
    cl_int err;
    *m = sv_cl_buffer(b->cl, bytes, &err);
    if (err != CL_SUCCESS) {
        *m = NULL;
        return sv_fail("clCreateBuffer (%zu bytes of backward scratch): %s", bytes, sv_cl_errstr(err));
    }
    *have = bytes;
    return 0;
}

typedef sv_cl_arg arg;
#define A(x) SV_CL_ARG(x)

static int launch(sv_cl_nn_bwd *b, int which, size_t items, size_t local, const arg *args, int nargs)
{
    return sv_cl_launch(b->cl, b->k[which], kernel_names[which], items, local, args, nargs);
}

static int is16(int cin, int cout) { return cin == 16 && cout == 16; }

/* b->wt = w with each of its taps transposed to [cout][cin], the taps reversed if flip. */
static int transpose(sv_cl_nn_bwd *b, cl_uint taps, int cin, int cout, int flip, cl_mem w)
{
    size_t count = (size_t)taps * (size_t)cin * (size_t)cout;
    if (reserve(b, &b->wt, &b->wt_bytes, count * sizeof(cl_float))) return -1;
    cl_int ci = cin, co = cout, fl = flip;
    arg a[] = {A(taps), A(ci), A(co), A(fl), A(w), A(b->wt)};
    return launch(b, SV_CLB_TRANSPOSE, count, LOCAL, a, 6);
}

/* Stage two of every reduction: out[count] = the sum of parts partials in b->part. */
static int reduce(sv_cl_nn_bwd *b, size_t count, size_t parts, cl_mem out)
{
    cl_uint c = (cl_uint)count, p = (cl_uint)parts;
    arg a[] = {A(c), A(p), A(b->part), A(out)};
    return launch(b, SV_CLB_REDUCE, count, LOCAL, a, 4);
}

enum { GATHER_A, GATHER_B, GATHER_NONE };

/* dw[taps][cin][cout] = sum over rows of a[ia] (x) dout[ib], gathered per mode. */
static int wgrad(sv_cl_nn_bwd *b, int mode, size_t rows, cl_uint taps, cl_mem map, cl_mem in,
                 int cin, cl_mem dout, int cout, cl_mem dw)
{
    if (sv_cl_check_rows(rows, cin, cout)) return -1;
    size_t parts = (rows + SLICE - 1) / SLICE, count = (size_t)taps * (size_t)cin * (size_t)cout;
    if (parts * count > UINT_MAX - LOCAL_PART)
        return sv_fail("weight gradient too large (%zu partial sums)", parts * count);
    if (reserve(b, &b->part, &b->part_bytes, parts * count * sizeof(cl_float))) return -1;
    cl_uint r = (cl_uint)rows, s = SLICE;
    cl_int ci = cin, co = cout;
    int rc;
    if (is16(cin, cout)) {
        /* SConv3 on wide devices: all 16 input channels a work-item, else half (cl/wgrad_bwd.cl) */
        const int sconv3 = mode == GATHER_A && taps == 27;
        size_t items = parts * taps * (sconv3 && b->cl->info.wide ? 1 : 2);
        if (mode == GATHER_NONE) {
            arg a[] = {A(r), A(s), A(in), A(dout), A(b->part)};
            rc = launch(b, SV_CLB_WGRAD_ROWS_16_16, items, LOCAL_PART, a, 5);
        } else {
            arg a[] = {A(r), A(taps), A(s), A(map), A(in), A(dout), A(b->part)};
            rc = launch(b, sconv3 ? SV_CLB_WGRAD_SCONV3_16_16 : mode == GATHER_A ? SV_CLB_WGRAD_A_16_16 : SV_CLB_WGRAD_B_16_16,
                        items, LOCAL_PART, a, 7);
        }
    } else if (mode == GATHER_A && cin == 1 && cout == 16) {
        arg a[] = {A(r), A(taps), A(s), A(map), A(in), A(dout), A(b->part)};
        rc = launch(b, SV_CLB_WGRAD_A_1_16, parts * taps, LOCAL_PART, a, 7);
    } else if (mode == GATHER_NONE && cin * cout == 16 && (cin == 1 || cout == 1)) {
        /* Lin 1->16: in is the scalar side, dout the vector; 16->1 the other way round */
        cl_mem sc = cin == 1 ? in : dout, vec = cin == 1 ? dout : in;
        arg a[] = {A(r), A(s), A(sc), A(vec), A(b->part)};
        rc = launch(b, SV_CLB_WGRAD_ROWS_VEC16, parts, LOCAL_PART, a, 5);
    } else {
        size_t items = parts * count;
        if (mode == GATHER_NONE) {
            arg a[] = {A(r), A(ci), A(co), A(s), A(in), A(dout), A(b->part)};
            rc = launch(b, SV_CLB_WGRAD_ROWS_ANY, items, LOCAL_PART, a, 7);
        } else {
            arg a[] = {A(r), A(taps), A(ci), A(co), A(s), A(map), A(in), A(dout), A(b->part)};
            rc = launch(b, mode == GATHER_A ? SV_CLB_WGRAD_A_ANY : SV_CLB_WGRAD_B_ANY, items,
                        LOCAL_PART, a, 9);
        }
    }
    return rc ? rc : reduce(b, count, parts, dw);
}

int sv_cl_bias_bwd(sv_cl_nn_bwd *b, size_t n, cl_mem dout, int cout, cl_mem dbias)
{
    if (sv_cl_check_rows(n, 1, cout)) return -1;
    size_t parts = (n + SLICE - 1) / SLICE;
    if (reserve(b, &b->part, &b->part_bytes, parts * (size_t)cout * sizeof(cl_float))) return -1;
    cl_uint r = (cl_uint)n, s = SLICE;
    cl_int co = cout;
    if (cout == 16) {
        arg a[] = {A(r), A(s), A(dout), A(b->part)};
        if (launch(b, SV_CLB_BIAS_PARTIAL_16, parts, LOCAL_PART, a, 4)) return -1;
    } else {
        arg a[] = {A(r), A(co), A(s), A(dout), A(b->part)};
        if (launch(b, SV_CLB_BIAS_PARTIAL, parts * (size_t)cout, LOCAL_PART, a, 5)) return -1;
    }
    return reduce(b, (size_t)cout, parts, dbias);
}

/* The shared shape of the input gradients: the 16->16 kernel on transposed (for SConv3
 * also flipped) weights, else the generic kernel on w itself. */
static int data_grad(sv_cl_nn_bwd *b, int k16, int kany, cl_uint taps, int flip, int has_map,
                     cl_mem map, size_t n, cl_mem dout, int cin, cl_mem w, int cout, cl_mem din)
{
    if (sv_cl_check_rows(n, cin, cout)) return -1;
    cl_uint un = (cl_uint)n;
    if (is16(cin, cout)) {
        if (transpose(b, taps, cin, cout, flip, w)) return -1;
        if (!has_map) {
            arg a[] = {A(un), A(dout), A(b->wt), A(din)};
            return launch(b, k16, n, LOCAL, a, 4);
        }
        arg a[] = {A(un), A(map), A(dout), A(b->wt), A(din)};
        return launch(b, k16, k16 == SV_CLB_SCONV3_DATA_16_16 ? sv_cl_gather16_items(b->cl->info.wide, n) : n, LOCAL, a,
                      5);
    }
    cl_int ci = cin, co = cout;
    if (!has_map) {
        arg a[] = {A(un), A(ci), A(co), A(dout), A(w), A(din)};
        return launch(b, kany, n, LOCAL, a, 6);
    }
    arg a[] = {A(un), A(ci), A(co), A(map), A(dout), A(w), A(din)};
    return launch(b, kany, n, LOCAL, a, 7);
}

int sv_cl_sconv3_bwd_data(sv_cl_nn_bwd *b, cl_mem kmap, size_t n, cl_mem dout, int cin,
                          cl_mem w, int cout, cl_mem din)
{
    if (cin == 16 && cout == 1) {
        if (sv_cl_check_rows(n, cin, cout)) return -1;
        cl_uint un = (cl_uint)n;
        arg a[] = {A(un), A(kmap), A(dout), A(w), A(din)};
        return launch(b, SV_CLB_SCONV3_DATA_16_1, n, LOCAL, a, 5);
    }
    return data_grad(b, SV_CLB_SCONV3_DATA_16_16, SV_CLB_SCONV3_DATA_ANY, 27, 1, 1, kmap, n, dout,
                     cin, w, cout, din);
}

int sv_cl_sconv3_bwd_weight(sv_cl_nn_bwd *b, cl_mem kmap, size_t n, cl_mem in, int cin,
                            cl_mem dout, int cout, cl_mem dw)
{
    return wgrad(b, GATHER_A, n, 27, kmap, in, cin, dout, cout, dw);
}

int sv_cl_lin_bwd_data(sv_cl_nn_bwd *b, size_t n, cl_mem dout, int cin, cl_mem w, int cout,
                       cl_mem din)
{
    if (cin * cout == 16 && (cin == 1 || cout == 1)) {
        /* the 16 weights as they are: no transpose needed for a vector */
        if (sv_cl_check_rows(n, cin, cout)) return -1;
        cl_uint un = (cl_uint)n;
        arg a[] = {A(un), A(dout), A(w), A(din)};
        return launch(b, cout == 1 ? SV_CLB_LIN_DATA_16_1 : SV_CLB_LIN_DATA_1_16, n, LOCAL, a, 4);
    }
    return data_grad(b, SV_CLB_LIN_DATA_16_16, SV_CLB_LIN_DATA_ANY, 1, 0, 0, NULL, n, dout, cin,
                     w, cout, din);
}

int sv_cl_lin_bwd_weight(sv_cl_nn_bwd *b, size_t n, cl_mem in, int cin, cl_mem dout,
                         int cout, cl_mem dw)
{
    return wgrad(b, GATHER_NONE, n, 1, NULL, in, cin, dout, cout, dw);
}

int sv_cl_relu_bwd(sv_cl_nn_bwd *b, size_t count, cl_mem x, cl_mem dout, cl_mem din)
{
    if (count > UINT_MAX - 16) return sv_fail("relu backward: too many elements (%zu)", count);
    cl_uint c = (cl_uint)count;
    arg a[] = {A(c), A(x), A(dout), A(din)};
    return launch(b, SV_CLB_RELU, (count + 15) / 16, LOCAL, a, 4);
}

int sv_cl_down_bwd_data(sv_cl_nn_bwd *b, cl_mem inv, size_t nin, cl_mem dout, int cin,
                        cl_mem w, int cout, cl_mem din)
{
    return data_grad(b, SV_CLB_DOWN_DATA_16_16, SV_CLB_DOWN_DATA_ANY, 8, 0, 1, inv, nin, dout,
                     cin, w, cout, din);
}

int sv_cl_down_bwd_weight(sv_cl_nn_bwd *b, cl_mem map, size_t nout, cl_mem in, int cin,
                          cl_mem dout, int cout, cl_mem dw)
{
    return wgrad(b, GATHER_A, nout, 8, map, in, cin, dout, cout, dw);
}

int sv_cl_up_bwd_data(sv_cl_nn_bwd *b, cl_mem children, size_t nin, cl_mem dout, int cin,
                      cl_mem w, int cout, cl_mem din)
{
    return data_grad(b, SV_CLB_UP_DATA_16_16, SV_CLB_UP_DATA_ANY, 8, 0, 1, children, nin, dout,
                     cin, w, cout, din);
}

int sv_cl_up_bwd_weight(sv_cl_nn_bwd *b, cl_mem children, size_t nin, cl_mem in, int cin,
                        cl_mem dout, int cout, cl_mem dw)
{
    return wgrad(b, GATHER_B, nin, 8, children, in, cin, dout, cout, dw);
}
