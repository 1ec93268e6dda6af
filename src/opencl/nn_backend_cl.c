#include "nn_backend_cl.h"

#include "error.h"

/* ---- the OpenCL backend: buffers are cl_mem ---- */

#define M(m) ((cl_mem)(void *)(m))

static sv_nn_mem *cl_alloc(void *ctx, size_t bytes)
{
    sv_cl_nn *nn = ctx;
    cl_int err;
    cl_mem m = sv_cl_buffer(nn->cl, bytes, &err);
    if (err != CL_SUCCESS) {
        sv_fail("clCreateBuffer (%zu bytes): %s", bytes, sv_cl_errstr(err));
        return NULL;
    }
    return (sv_nn_mem *)(void *)m;
}
static void cl_release(void *ctx, sv_nn_mem *m)
{
    (void)ctx;
    if (m) clReleaseMemObject(M(m));
}
static int cl_write(void *ctx, sv_nn_mem *dst, const void *src, size_t bytes)
{
    sv_cl_nn *nn = ctx;
    if (!bytes) return 0;
    /* blocking: the caller may free src as soon as this returns */
    cl_int err = clEnqueueWriteBuffer(nn->cl->queue, M(dst), CL_TRUE, 0, bytes, src, 0, NULL, NULL);
    return err == CL_SUCCESS ? 0 : sv_fail("clEnqueueWriteBuffer: %s", sv_cl_errstr(err));
}
static int cl_read(void *ctx, sv_nn_mem *src, void *dst, size_t bytes)
{
    sv_cl_nn *nn = ctx;
    if (!bytes) return 0;
    cl_int err = clEnqueueReadBuffer(nn->cl->queue, M(src), CL_TRUE, 0, bytes, dst, 0, NULL, NULL);
    return err == CL_SUCCESS ? 0 : sv_fail("clEnqueueReadBuffer: %s", sv_cl_errstr(err));
}
static int cl_write_async(void *ctx, sv_nn_mem *dst, const void *src, size_t bytes)
{
    sv_cl_nn *nn = ctx;
    if (!bytes) return 0;
    cl_int err = clEnqueueWriteBuffer(nn->cl->queue, M(dst), CL_FALSE, 0, bytes, src, 0, NULL, NULL);
    return err == CL_SUCCESS ? 0 : sv_fail("clEnqueueWriteBuffer: %s", sv_cl_errstr(err));
}
static int cl_read_async(void *ctx, sv_nn_mem *src, void *dst, size_t bytes)
{
    sv_cl_nn *nn = ctx;
    if (!bytes) return 0;
    cl_int err = clEnqueueReadBuffer(nn->cl->queue, M(src), CL_FALSE, 0, bytes, dst, 0, NULL, NULL);
    return err == CL_SUCCESS ? 0 : sv_fail("clEnqueueReadBuffer: %s", sv_cl_errstr(err));
}
static int cl_finish(void *ctx)
{
    sv_cl_nn *nn = ctx;
    cl_int err = clFinish(nn->cl->queue);
    return err == CL_SUCCESS ? 0 : sv_fail("clFinish: %s", sv_cl_errstr(err));
}
static int cl_lin(void *ctx, size_t n, sv_nn_mem *in, int cin, sv_nn_mem *w, sv_nn_mem *b,
                  int cout, sv_nn_mem *out)
{
    return sv_cl_lin(ctx, n, M(in), cin, M(w), M(b), cout, M(out));
}
static int cl_relu(void *ctx, size_t count, sv_nn_mem *in, sv_nn_mem *out)
{
    return sv_cl_relu(ctx, count, M(in), M(out));
}
static int cl_add(void *ctx, size_t count, sv_nn_mem *a, sv_nn_mem *b, sv_nn_mem *out)
{
    return sv_cl_add(ctx, count, M(a), M(b), M(out));
}
static int cl_sconv3(void *ctx, sv_nn_mem *kmap, size_t n, sv_nn_mem *in, int cin,
                     sv_nn_mem *w, sv_nn_mem *b, int cout, sv_nn_mem *out)
{
    return sv_cl_sconv3(ctx, M(kmap), n, M(in), cin, M(w), M(b), cout, M(out));
}
static int cl_down(void *ctx, sv_nn_mem *map, size_t nout, sv_nn_mem *in, int cin,
                   sv_nn_mem *w, sv_nn_mem *b, int cout, sv_nn_mem *out)
{
    return sv_cl_down(ctx, M(map), nout, M(in), cin, M(w), M(b), cout, M(out));
}
static int cl_up(void *ctx, sv_nn_mem *map, size_t nout, sv_nn_mem *in, int cin,
                 sv_nn_mem *w, sv_nn_mem *b, int cout, sv_nn_mem *out)
{
    return sv_cl_up(ctx, M(map), nout, M(in), cin, M(w), M(b), cout, M(out));
}
static int cl_topk(void *ctx, sv_nn_mem *logits, size_t n, size_t k, sv_nn_mem *keep)
{
    return sv_cl_topk(ctx, M(logits), n, k, M(keep));
}

/* backward (nn_cl_bwd.h) */
static int cl_bias_bwd(void *bctx, size_t n, sv_nn_mem *dout, int cout, sv_nn_mem *dbias)
{
    return sv_cl_bias_bwd(bctx, n, M(dout), cout, M(dbias));
}
static int cl_relu_bwd(void *bctx, size_t count, sv_nn_mem *x, sv_nn_mem *dout, sv_nn_mem *din)
{
    return sv_cl_relu_bwd(bctx, count, M(x), M(dout), M(din));
}
static int cl_lin_bwd_data(void *bctx, size_t n, sv_nn_mem *dout, int cin, sv_nn_mem *w, int cout,
                           sv_nn_mem *din)
{
    return sv_cl_lin_bwd_data(bctx, n, M(dout), cin, M(w), cout, M(din));
}
static int cl_lin_bwd_weight(void *bctx, size_t n, sv_nn_mem *in, int cin, sv_nn_mem *dout, int cout,
                             sv_nn_mem *dw)
{
    return sv_cl_lin_bwd_weight(bctx, n, M(in), cin, M(dout), cout, M(dw));
}
static int cl_sconv3_bwd_data(void *bctx, sv_nn_mem *kmap, size_t n, sv_nn_mem *dout, int cin,
                              sv_nn_mem *w, int cout, sv_nn_mem *din)
{
    return sv_cl_sconv3_bwd_data(bctx, M(kmap), n, M(dout), cin, M(w), cout, M(din));
}
static int cl_sconv3_bwd_weight(void *bctx, sv_nn_mem *kmap, size_t n, sv_nn_mem *in, int cin,
                                sv_nn_mem *dout, int cout, sv_nn_mem *dw)
{
    return sv_cl_sconv3_bwd_weight(bctx, M(kmap), n, M(in), cin, M(dout), cout, M(dw));
}
static int cl_down_bwd_data(void *bctx, sv_nn_mem *inv, size_t nin, sv_nn_mem *dout, int cin,
                            sv_nn_mem *w, int cout, sv_nn_mem *din)
{
    return sv_cl_down_bwd_data(bctx, M(inv), nin, M(dout), cin, M(w), cout, M(din));
}
static int cl_down_bwd_weight(void *bctx, sv_nn_mem *map, size_t nout, sv_nn_mem *in, int cin,
                              sv_nn_mem *dout, int cout, sv_nn_mem *dw)
{
    return sv_cl_down_bwd_weight(bctx, M(map), nout, M(in), cin, M(dout), cout, M(dw));
}
static int cl_up_bwd_data(void *bctx, sv_nn_mem *children, size_t nin, sv_nn_mem *dout, int cin,
                          sv_nn_mem *w, int cout, sv_nn_mem *din)
{
    return sv_cl_up_bwd_data(bctx, M(children), nin, M(dout), cin, M(w), cout, M(din));
}
static int cl_up_bwd_weight(void *bctx, sv_nn_mem *children, size_t nin, sv_nn_mem *in, int cin,
                            sv_nn_mem *dout, int cout, sv_nn_mem *dw)
{
    return sv_cl_up_bwd_weight(bctx, M(children), nin, M(in), cin, M(dout), cout, M(dw));
}

void sv_nn_backend_cl(sv_nn_backend *be, sv_cl_nn *nn, sv_cl_nn_bwd *bwd)
{
    *be = (sv_nn_backend){
        .name = "opencl", .ctx = nn,
        .alloc = cl_alloc, .release = cl_release, .write = cl_write, .read = cl_read,
        .finish = cl_finish, .lin = cl_lin, .relu = cl_relu, .add = cl_add,
        .sconv3 = cl_sconv3, .down = cl_down, .up = cl_up, .topk = cl_topk,
        .write_async = cl_write_async, .read_async = cl_read_async,
    };
    if (!bwd) return;
    be->bctx = bwd;
    be->bias_bwd = cl_bias_bwd, be->relu_bwd = cl_relu_bwd;
    be->lin_bwd_data = cl_lin_bwd_data, be->lin_bwd_weight = cl_lin_bwd_weight;
    be->sconv3_bwd_data = cl_sconv3_bwd_data, be->sconv3_bwd_weight = cl_sconv3_bwd_weight;
    be->down_bwd_data = cl_down_bwd_data, be->down_bwd_weight = cl_down_bwd_weight;
    be->up_bwd_data = cl_up_bwd_data, be->up_bwd_weight = cl_up_bwd_weight;
}
