#include "nn_backend.h"

#include <stdlib.h>
#include <string.h>

#include "error.h"
#include "nn_ref.h"
#include "nn_ref_bwd.h"

const char *const sv_nn_op_names[SV_NN_OP_COUNT] = {
    "lin", "relu", "add", "sconv3", "down", "up", "topk", "maps", "transfer",
};

/* ---- the C reference backend: buffers are malloc'd host arrays ---- */

static sv_nn_mem *ref_alloc(void *ctx, size_t bytes)
{
    (void)ctx;
    void *p = malloc(bytes ? bytes : 1);
    if (!p) sv_fail("out of memory (%zu bytes)", bytes);
    return p;
}
static void ref_release(void *ctx, sv_nn_mem *m) { (void)ctx, free(m); }
static int ref_write(void *ctx, sv_nn_mem *dst, const void *src, size_t bytes)
{
    (void)ctx;
    if (bytes) memcpy(dst, src, bytes);
    return 0;
}
static int ref_read(void *ctx, sv_nn_mem *src, void *dst, size_t bytes)
{
    (void)ctx;
    if (bytes) memcpy(dst, src, bytes);
    return 0;
}
static int ref_finish(void *ctx) { (void)ctx; return 0; }

#define F(m) ((float *)(void *)(m))
#define I(m) ((const int32_t *)(void *)(m))

static int ref_lin(void *ctx, size_t n, sv_nn_mem *in, int cin, sv_nn_mem *w, sv_nn_mem *b,
                   int cout, sv_nn_mem *out)
{
    (void)ctx;
    sv_ref_lin(n, F(in), cin, F(w), F(b), cout, F(out));
    return 0;
}
static int ref_relu(void *ctx, size_t count, sv_nn_mem *in, sv_nn_mem *out)
{
    (void)ctx;
    sv_ref_relu(count, F(in), F(out));
    return 0;
}
static int ref_add(void *ctx, size_t count, sv_nn_mem *a, sv_nn_mem *b, sv_nn_mem *out)
{
    (void)ctx;
    sv_ref_add(count, F(a), F(b), F(out));
    return 0;
}
static int ref_sconv3(void *ctx, sv_nn_mem *kmap, size_t n, sv_nn_mem *in, int cin,
                      sv_nn_mem *w, sv_nn_mem *b, int cout, sv_nn_mem *out)
{
    (void)ctx;
    sv_ref_sconv3(I(kmap), n, F(in), cin, F(w), F(b), cout, F(out));
    return 0;
}
static int ref_down(void *ctx, sv_nn_mem *map, size_t nout, sv_nn_mem *in, int cin,
                    sv_nn_mem *w, sv_nn_mem *b, int cout, sv_nn_mem *out)
{
    (void)ctx;
    sv_ref_down(I(map), nout, F(in), cin, F(w), F(b), cout, F(out));
    return 0;
}
static int ref_up(void *ctx, sv_nn_mem *map, size_t nout, sv_nn_mem *in, int cin,
                  sv_nn_mem *w, sv_nn_mem *b, int cout, sv_nn_mem *out)
{
    (void)ctx;
    sv_ref_up(I(map), nout, F(in), cin, F(w), F(b), cout, F(out));
    return 0;
}
static int ref_topk(void *ctx, sv_nn_mem *logits, size_t n, size_t k, sv_nn_mem *keep)
{
    (void)ctx;
    return sv_ref_topk(F(logits), n, k, (uint8_t *)(void *)keep);
}

/* backward (nn_ref_bwd.h) */
static int ref_bias_bwd(void *bctx, size_t n, sv_nn_mem *dout, int cout, sv_nn_mem *dbias)
{
    (void)bctx;
    sv_ref_bias_bwd(n, F(dout), cout, F(dbias));
    return 0;
}
static int ref_relu_bwd(void *bctx, size_t count, sv_nn_mem *x, sv_nn_mem *dout, sv_nn_mem *din)
{
    (void)bctx;
    sv_ref_relu_bwd(count, F(x), F(dout), F(din));
    return 0;
}
static int ref_lin_bwd_data(void *bctx, size_t n, sv_nn_mem *dout, int cin, sv_nn_mem *w, int cout,
                            sv_nn_mem *din)
{
    (void)bctx;
    sv_ref_lin_bwd_data(n, F(dout), cin, F(w), cout, F(din));
    return 0;
}
static int ref_lin_bwd_weight(void *bctx, size_t n, sv_nn_mem *in, int cin, sv_nn_mem *dout, int cout,
                              sv_nn_mem *dw)
{
    (void)bctx;
    sv_ref_lin_bwd_weight(n, F(in), cin, F(dout), cout, F(dw));
    return 0;
}
static int ref_sconv3_bwd_data(void *bctx, sv_nn_mem *kmap, size_t n, sv_nn_mem *dout, int cin,
                               sv_nn_mem *w, int cout, sv_nn_mem *din)
{
    (void)bctx;
    sv_ref_sconv3_bwd_data(I(kmap), n, F(dout), cin, F(w), cout, F(din));
    return 0;
}
static int ref_sconv3_bwd_weight(void *bctx, sv_nn_mem *kmap, size_t n, sv_nn_mem *in, int cin,
                                 sv_nn_mem *dout, int cout, sv_nn_mem *dw)
{
    (void)bctx;
    sv_ref_sconv3_bwd_weight(I(kmap), n, F(in), cin, F(dout), cout, F(dw));
    return 0;
}
static int ref_down_bwd_data(void *bctx, sv_nn_mem *inv, size_t nin, sv_nn_mem *dout, int cin,
                             sv_nn_mem *w, int cout, sv_nn_mem *din)
{
    (void)bctx;
    sv_ref_down_bwd_data(I(inv), nin, F(dout), cin, F(w), cout, F(din));
    return 0;
}
static int ref_down_bwd_weight(void *bctx, sv_nn_mem *map, size_t nout, sv_nn_mem *in, int cin,
                               sv_nn_mem *dout, int cout, sv_nn_mem *dw)
{
    (void)bctx;
    sv_ref_down_bwd_weight(I(map), nout, F(in), cin, F(dout), cout, F(dw));
    return 0;
}
static int ref_up_bwd_data(void *bctx, sv_nn_mem *children, size_t nin, sv_nn_mem *dout, int cin,
                           sv_nn_mem *w, int cout, sv_nn_mem *din)
{
    (void)bctx;
    sv_ref_up_bwd_data(I(children), nin, F(dout), cin, F(w), cout, F(din));
    return 0;
}
static int ref_up_bwd_weight(void *bctx, sv_nn_mem *children, size_t nin, sv_nn_mem *in, int cin,
                             sv_nn_mem *dout, int cout, sv_nn_mem *dw)
{
    (void)bctx;
    sv_ref_up_bwd_weight(I(children), nin, F(in), cin, F(dout), cout, F(dw));
    return 0;
}

void sv_nn_backend_ref(sv_nn_backend *be)
{
    *be = (sv_nn_backend){
        .name = "ref",
        .alloc = ref_alloc, .release = ref_release, .write = ref_write, .read = ref_read,
        .finish = ref_finish, .lin = ref_lin, .relu = ref_relu, .add = ref_add,
        .sconv3 = ref_sconv3, .down = ref_down, .up = ref_up, .topk = ref_topk,
        .write_async = ref_write, .read_async = ref_read,
        .bias_bwd = ref_bias_bwd, .relu_bwd = ref_relu_bwd,
        .lin_bwd_data = ref_lin_bwd_data, .lin_bwd_weight = ref_lin_bwd_weight,
        .sconv3_bwd_data = ref_sconv3_bwd_data, .sconv3_bwd_weight = ref_sconv3_bwd_weight,
        .down_bwd_data = ref_down_bwd_data, .down_bwd_weight = ref_down_bwd_weight,
        .up_bwd_data = ref_up_bwd_data, .up_bwd_weight = ref_up_bwd_weight,
    };
}
