#include "snc_net.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "error.h"
#include "nn_ref.h"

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

void sv_nn_backend_ref(sv_nn_backend *be)
{
    *be = (sv_nn_backend){
        .name = "ref",
        .alloc = ref_alloc, .release = ref_release, .write = ref_write, .read = ref_read,
        .finish = ref_finish, .lin = ref_lin, .relu = ref_relu, .add = ref_add,
        .sconv3 = ref_sconv3, .down = ref_down, .up = ref_up, .topk = ref_topk,
    };
}

/* ---- the OpenCL backend: buffers are cl_mem ---- */

#define M(m) ((cl_mem)(void *)(m))

static sv_nn_mem *cl_alloc(void *ctx, size_t bytes)
{
    sv_cl_nn *nn = ctx;
    cl_int err;
    cl_mem m = clCreateBuffer(nn->cl->ctx, CL_MEM_READ_WRITE, bytes ? bytes : 4, NULL, &err);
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

void sv_nn_backend_cl(sv_nn_backend *be, sv_cl_nn *nn)
{
    *be = (sv_nn_backend){
        .name = "opencl", .ctx = nn,
        .alloc = cl_alloc, .release = cl_release, .write = cl_write, .read = cl_read,
        .finish = cl_finish, .lin = cl_lin, .relu = cl_relu, .add = cl_add,
        .sconv3 = cl_sconv3, .down = cl_down, .up = cl_up, .topk = cl_topk,
    };
}

/* ---- the forward pass, backend-agnostic ---- */

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* State of one pass: the backend, the model's layers from `next` on (uploaded weights
 * w[i], b[i] for layers [first, last)). */
/* Activation buffers are recycled: a released buffer waits in a small pool for the next
 * request of exactly its size (every activation of a level has the same size), so a
 * level's layers reuse the memory the first one touched instead of paying page faults
 * on fresh memory (about 3 ms per MB here) for every layer. A request of another size
 * means the level changed: the pool is emptied, so idle memory never outlives its level. */
#define POOL_LIVE 32
#define POOL_IDLE 4

typedef struct pooled {
    sv_nn_mem *m;
    size_t bytes;
} pooled;

typedef struct fwd {
    const sv_nn_backend *be;
    const sv_snc_model *m;
    size_t first, last, next;
    sv_nn_mem **w, **b;
    pooled live[POOL_LIVE]; /* activations handed out (untracked ones are freed directly) */
    size_t nlive;
    pooled idle[POOL_IDLE]; /* released activations awaiting reuse */
    size_t nidle;
} fwd;

static double prof_begin(const fwd *f) { return f->be->prof ? now() : 0.0; }
static int prof_end(const fwd *f, int op, double t0, int rc)
{
    sv_nn_prof *p = f->be->prof;
    if (p) {
        if (rc == 0 && op < SV_NN_OP_MAPS) rc = f->be->finish(f->be->ctx);
        p->seconds[op] += now() - t0;
        p->calls[op]++;
    }
    return rc;
}

static void pool_flush(fwd *f)
{
    for (size_t i = 0; i < f->nidle; i++) f->be->release(f->be->ctx, f->idle[i].m);
    f->nidle = 0;
}

/* Returns an activation to the pool (or frees it when untracked or the pool is full). */
static void release(fwd *f, sv_nn_mem *m)
{
    if (!m) return;
    for (size_t i = 0; i < f->nlive; i++) {
        if (f->live[i].m != m) continue;
        pooled p = f->live[i];
        f->live[i] = f->live[--f->nlive];
        if (f->nidle < POOL_IDLE) {
            f->idle[f->nidle++] = p;
            return;
        }
        break;
    }
    f->be->release(f->be->ctx, m);
}

/* An activation buffer of bytes: an idle one of that size, else a new one. */
static sv_nn_mem *activation(fwd *f, size_t bytes)
{
    sv_nn_mem *m = NULL;
    for (size_t i = 0; i < f->nidle && !m; i++)
        if (f->idle[i].bytes == bytes) m = f->idle[i].m, f->idle[i] = f->idle[--f->nidle];
    if (!m) {
        pool_flush(f);
        m = f->be->alloc(f->be->ctx, bytes);
        if (!m) return NULL;
    }
    if (f->nlive < POOL_LIVE) f->live[f->nlive++] = (pooled){m, bytes};
    return m;
}

/* A new buffer holding bytes copied from host (or uninitialised when src is NULL). */
static sv_nn_mem *buffer(fwd *f, const void *src, size_t bytes)
{
    double t0 = prof_begin(f);
    sv_nn_mem *m = f->be->alloc(f->be->ctx, bytes);
    int rc = m ? 0 : -1;
    if (m && src && f->be->write(f->be->ctx, m, src, bytes)) {
        release(f, m);
        m = NULL, rc = -1;
    }
    prof_end(f, SV_NN_OP_TRANSFER, t0, rc);
    return m;
}

static int download(const fwd *f, sv_nn_mem *m, void *dst, size_t bytes)
{
    double t0 = prof_begin(f);
    return prof_end(f, SV_NN_OP_TRANSFER, t0, f->be->read(f->be->ctx, m, dst, bytes));
}

/* Uploads the weights of layers [first, last) of m. */
static int fwd_open(fwd *f, const sv_nn_backend *be, const sv_snc_model *m, size_t first,
                    size_t last)
{
    memset(f, 0, sizeof *f);
    f->be = be, f->m = m, f->first = first, f->last = last, f->next = first;
    size_t n = last - first;
    f->w = calloc(n ? n : 1, sizeof *f->w);
    f->b = calloc(n ? n : 1, sizeof *f->b);
    if (!f->w || !f->b) return sv_fail("out of memory");
    for (size_t i = 0; i < n; i++) {
        const sv_snc_layer *l = &m->layers[first + i];
        if (!l->w || !l->b) return sv_fail("model layer %s has no float weights", l->desc.name);
        f->w[i] = buffer(f, l->w, sv_layer_weights(&l->desc) * sizeof(float));
        f->b[i] = buffer(f, l->b, (size_t)l->desc.cout * sizeof(float));
        if (!f->w[i] || !f->b[i]) return -1;
    }
    return 0;
}

static void fwd_close(fwd *f)
{
    pool_flush(f);
    for (size_t i = 0; f->w && f->b && i < f->last - f->first; i++) {
        release(f, f->w[i]);
        release(f, f->b[i]);
    }
    free(f->w);
    free(f->b);
    memset(f, 0, sizeof *f);
}

/* The next layer, checked to be of kind with input width cin; NULL (error) otherwise. */
static const sv_snc_layer *take(fwd *f, sv_layer_kind kind, int cin)
{
    if (f->next >= f->last) return sv_fail("model: too few layers"), NULL;
    const sv_snc_layer *l = &f->m->layers[f->next];
    if (l->desc.kind != kind || l->desc.cin != cin || l->desc.cout < 1)
        return sv_fail("model: layer %zu (%s) is not the expected kind/shape", f->next,
                       l->desc.name), NULL;
    f->next++;
    return l;
}
#define W(f) ((f)->w[(f)->next - 1 - (f)->first])
#define B(f) ((f)->b[(f)->next - 1 - (f)->first])

static sv_nn_mem *feats(fwd *f, size_t n, int c)
{
    double t0 = prof_begin(f);
    sv_nn_mem *m = activation(f, n * (size_t)c * sizeof(float));
    prof_end(f, SV_NN_OP_TRANSFER, t0, m ? 0 : -1);
    return m;
}

/* Each layer function below consumes (releases) its input x, even on failure, and
 * returns the new activation (NULL on failure); *c is updated to its width. */

/* Lin; consumes x when consume is set. */
static sv_nn_mem *lin_from(fwd *f, sv_nn_mem *x, size_t n, int *c, int consume)
{
    const sv_snc_layer *l = take(f, SV_LAYER_LIN, *c);
    sv_nn_mem *y = l ? feats(f, n, l->desc.cout) : NULL;
    if (y) {
        double t0 = prof_begin(f);
        int rc = f->be->lin(f->be->ctx, n, x, *c, W(f), B(f), l->desc.cout, y);
        if (prof_end(f, SV_NN_OP_LIN, t0, rc)) release(f, y), y = NULL;
        else *c = l->desc.cout;
    }
    if (consume) release(f, x);
    return y;
}

static sv_nn_mem *lin(fwd *f, sv_nn_mem *x, size_t n, int *c) { return lin_from(f, x, n, c, 1); }

/* In place. */
static sv_nn_mem *relu(fwd *f, sv_nn_mem *x, size_t n, int c)
{
    if (!x) return NULL;
    double t0 = prof_begin(f);
    int rc = f->be->relu(f->be->ctx, n * (size_t)c, x, x);
    if (prof_end(f, SV_NN_OP_RELU, t0, rc)) release(f, x), x = NULL;
    return x;
}

/* MLP = Lin, ReLU, Lin, ReLU, Lin. */
static sv_nn_mem *mlp(fwd *f, sv_nn_mem *x, size_t n, int *c)
{
    x = lin(f, x, n, c);
    x = relu(f, x, n, *c);
    x = x ? lin(f, x, n, c) : NULL;
    x = relu(f, x, n, *c);
    return x ? lin(f, x, n, c) : NULL;
}

/* SConv3 through kmap; does not consume x. */
static sv_nn_mem *sconv3(fwd *f, sv_nn_mem *x, sv_nn_mem *kmap, size_t n, int *c)
{
    const sv_snc_layer *l = take(f, SV_LAYER_SCONV3, *c);
    sv_nn_mem *y = l ? feats(f, n, l->desc.cout) : NULL;
    if (y) {
        double t0 = prof_begin(f);
        int rc = f->be->sconv3(f->be->ctx, kmap, n, x, *c, W(f), B(f), l->desc.cout, y);
        if (prof_end(f, SV_NN_OP_SCONV3, t0, rc)) release(f, y), y = NULL;
        else *c = l->desc.cout;
    }
    return y;
}

/* Block = Lin, res_units x (x + SConv3(ReLU(SConv3(x)))), Lin. */
static sv_nn_mem *block(fwd *f, sv_nn_mem *x, sv_nn_mem *kmap, size_t n, int *c)
{
    x = lin(f, x, n, c);
    for (int r = 0; x && r < f->m->arch.res_units; r++) {
        int ch = *c;
        sv_nn_mem *h = sconv3(f, x, kmap, n, &ch);
        h = relu(f, h, n, ch);
        sv_nn_mem *g = h ? sconv3(f, h, kmap, n, &ch) : NULL;
        release(f, h);
        if (g && ch != *c) sv_fail("model: residual width mismatch"), release(f, g), g = NULL;
        if (g) {
            double t0 = prof_begin(f);
            int rc = f->be->add(f->be->ctx, n * (size_t)ch, x, g, x);
            if (prof_end(f, SV_NN_OP_ADD, t0, rc)) release(f, g), g = NULL;
        }
        if (!g) {
            release(f, x);
            return NULL;
        }
        release(f, g);
    }
    return x ? lin(f, x, n, c) : NULL;
}

/* Down or Up through map into nout voxels; consumes x. */
static sv_nn_mem *resample(fwd *f, sv_layer_kind kind, sv_nn_mem *x, sv_nn_mem *map,
                           size_t nout, int *c)
{
    const sv_snc_layer *l = take(f, kind, *c);
    sv_nn_mem *y = l ? feats(f, nout, l->desc.cout) : NULL;
    if (y) {
        double t0 = prof_begin(f);
        int rc = (kind == SV_LAYER_DOWN ? f->be->down : f->be->up)(f->be->ctx, map, nout, x, *c,
                                                                    W(f), B(f), l->desc.cout, y);
        if (prof_end(f, kind == SV_LAYER_DOWN ? SV_NN_OP_DOWN : SV_NN_OP_UP, t0, rc))
            release(f, y), y = NULL;
        else *c = l->desc.cout;
    }
    release(f, x);
    return y;
}

/* The submanifold kernel map of coords, on the backend. */
static sv_nn_mem *kmap_of(fwd *f, const int32_t *coords, size_t n)
{
    double t0 = prof_begin(f);
    int32_t *map = n <= SIZE_MAX / (SV_KMAP_K * sizeof(int32_t)) ? malloc((n ? n : 1) * SV_KMAP_K * sizeof *map) : NULL;
    int rc = map ? sv_kmap_build(coords, n, map) : sv_fail("out of memory for a kernel map");
    prof_end(f, SV_NN_OP_MAPS, t0, rc);
    sv_nn_mem *m = rc ? NULL : buffer(f, map, n * SV_KMAP_K * sizeof *map);
    free(map);
    return m;
}

/* Index of the first decoder layer ("dec." prefix). */
static size_t decoder_start(const sv_snc_model *m)
{
    size_t i = 0;
    while (i < m->nlayers && strncmp(m->layers[i].desc.name, "dec.", 4) != 0) i++;
    return i;
}

static int check_model(const sv_snc_model *m)
{
    if (!m || !m->layers || m->arch.stages < 1 || m->arch.stages > 8 || m->arch.width < 1)
        return sv_fail("model: not initialised");
    return 0;
}

int sv_snc_encode(const sv_nn_backend *be, const sv_snc_model *m, const sv_sparse *input,
                  sv_sparse *y, size_t *counts)
{
    memset(y, 0, sizeof *y);
    if (check_model(m)) return -1;
    if (!input || input->n == 0 || input->c != 1)
        return sv_fail("encode: the input needs at least one voxel of 1 channel");
    fwd f;
    int rc = -1, c = 1;
    size_t n = input->n;
    int32_t *coords = NULL, *dmap = NULL;
    sv_nn_mem *x = NULL, *kmap = NULL, *dm = NULL;
    if (fwd_open(&f, be, m, 0, decoder_start(m))) goto done;

    x = buffer(&f, input->feats, n * sizeof(float));
    x = x ? mlp(&f, x, n, &c) : NULL;
    if (!x) goto done;
    const int32_t *cur = input->coords;
    for (int s = 0;; s++) {
        kmap = kmap_of(&f, cur, n);
        x = kmap ? block(&f, x, kmap, n, &c) : (release(&f, x), NULL);
        release(&f, kmap), kmap = NULL;
        if (!x) goto done;
        if (s == m->arch.stages) break;
        counts[s] = n;
        int32_t *next = NULL;
        size_t nn = 0;
        double t0 = prof_begin(&f);
        int r = sv_down_map(cur, n, &next, &nn, &dmap);
        prof_end(&f, SV_NN_OP_MAPS, t0, r);
        if (r) goto done;
        free(coords);
        coords = next, cur = next;
        dm = buffer(&f, dmap, nn * SV_DOWN_K * sizeof *dmap);
        free(dmap), dmap = NULL;
        x = dm ? resample(&f, SV_LAYER_DOWN, x, dm, nn, &c) : (release(&f, x), NULL);
        release(&f, dm), dm = NULL;
        n = nn;
        if (!x) goto done;
    }
    x = mlp(&f, x, n, &c);
    if (!x) goto done;
    if (f.next != f.last) {
        sv_fail("model: %zu encoder layers left unused", f.last - f.next);
        goto done;
    }
    if (sv_sparse_alloc(y, n, c)) goto done;
    memcpy(y->coords, cur, n * 3 * sizeof *cur);
    if (download(&f, x, y->feats, n * (size_t)c * sizeof(float))) goto done;
    rc = 0;
done:
    release(&f, x);
    free(coords);
    free(dmap);
    fwd_close(&f);
    if (rc) sv_sparse_free(y);
    return rc;
}

int sv_snc_decode(const sv_nn_backend *be, const sv_snc_model *m, const sv_sparse *y_hat,
                  const size_t *counts, sv_sparse *t_hat, sv_sparse *kept_levels)
{
    memset(t_hat, 0, sizeof *t_hat);
    if (check_model(m)) return -1;
    if (kept_levels)
        for (int s = 0; s < m->arch.stages; s++) memset(&kept_levels[s], 0, sizeof *kept_levels);
    if (!y_hat || y_hat->n == 0 || y_hat->c != m->arch.width)
        return sv_fail("decode: the latents need at least one voxel of %d channels", m->arch.width);
    fwd f;
    int rc = -1, c = y_hat->c;
    size_t n = y_hat->n, nkept = n;
    /* cur: coordinates of the voxels kept at the current level (nkept of them); kept:
     * their rows in the activation x (NULL: all rows, in order) */
    int32_t *cur = NULL, *kept = NULL, *upc = NULL, *map = NULL;
    uint8_t *keep = NULL;
    float *t = NULL;
    sv_nn_mem *x = NULL, *kmap = NULL, *mm = NULL, *logits = NULL, *keepm = NULL;
    if (fwd_open(&f, be, m, decoder_start(m), m->nlayers)) goto done;

    cur = malloc(n * 3 * sizeof *cur);
    if (!cur) { sv_fail("out of memory"); goto done; }
    memcpy(cur, y_hat->coords, n * 3 * sizeof *cur);
    x = buffer(&f, y_hat->feats, n * (size_t)c * sizeof(float));
    x = x ? mlp(&f, x, n, &c) : NULL;
    kmap = x ? kmap_of(&f, cur, n) : NULL;
    x = kmap ? block(&f, x, kmap, n, &c) : (release(&f, x), NULL);
    release(&f, kmap), kmap = NULL;
    if (!x) goto done;

    for (int s = m->arch.stages - 1; s >= 0; s--) {
        /* Up: all 8 children of every kept voxel, gathered from its row of x */
        if (nkept > SIZE_MAX / (8 * 3 * sizeof(int32_t))) { sv_fail("decode: too many voxels"); goto done; }
        size_t nup = 8 * nkept;
        double t0 = prof_begin(&f);
        upc = malloc((nup ? nup : 1) * 3 * sizeof *upc);
        map = malloc((nup ? nup : 1) * 2 * sizeof *map);
        int r = upc && map ? sv_up_map(cur, nkept, upc, map) : sv_fail("out of memory");
        if (!r && kept)
            for (size_t o = 0; o < nup; o++) map[2 * o] = kept[map[2 * o]];
        prof_end(&f, SV_NN_OP_MAPS, t0, r);
        if (r) goto done;
        free(cur), cur = upc, upc = NULL;
        free(kept), kept = NULL;
        mm = buffer(&f, map, nup * 2 * sizeof *map);
        free(map), map = NULL;
        x = mm ? resample(&f, SV_LAYER_UP, x, mm, nup, &c) : (release(&f, x), NULL);
        release(&f, mm), mm = NULL;
        n = nkept = nup;
        kmap = x ? kmap_of(&f, cur, n) : NULL;
        x = kmap ? block(&f, x, kmap, n, &c) : (release(&f, x), NULL);
        release(&f, kmap), kmap = NULL;
        if (!x) goto done;

        /* Occ: logits over the candidates; x stays for the next Up / the output MLP */
        int lc = c;
        logits = lin_from(&f, x, n, &lc, 0);
        logits = relu(&f, logits, n, lc);
        logits = logits ? lin(&f, logits, n, &lc) : NULL;
        logits = relu(&f, logits, n, lc);
        logits = logits ? lin(&f, logits, n, &lc) : NULL;
        if (!logits) goto done;
        if (lc != 1) { sv_fail("model: occupancy head has %d outputs", lc); goto done; }
        size_t k = counts[s] < n ? counts[s] : n;
        keepm = buffer(&f, NULL, n);
        if (!keepm) goto done;
        t0 = prof_begin(&f);
        r = be->topk(be->ctx, logits, n, k, keepm);
        if (prof_end(&f, SV_NN_OP_TOPK, t0, r)) goto done;
        release(&f, logits), logits = NULL;
        keep = malloc(n);
        if (!keep) { sv_fail("out of memory"); goto done; }
        if (download(&f, keepm, keep, n)) goto done;
        release(&f, keepm), keepm = NULL;

        t0 = prof_begin(&f);
        int32_t *kc = malloc((k ? k : 1) * 3 * sizeof *kc);
        kept = malloc((k ? k : 1) * sizeof *kept);
        if (!kc || !kept) {
            free(kc);
            sv_fail("out of memory");
            goto done;
        }
        size_t j = 0;
        for (size_t i = 0; i < n; i++)
            if (keep[i] && j < k) {
                kept[j] = (int32_t)i;
                memcpy(kc + 3 * j, cur + 3 * i, 3 * sizeof *kc);
                j++;
            }
        free(cur), cur = kc;
        free(keep), keep = NULL;
        prof_end(&f, SV_NN_OP_MAPS, t0, 0);
        if (j != k) { sv_fail("decode: top-k kept %zu of %zu", j, k); goto done; }
        nkept = k;
        if (kept_levels) {
            if (sv_sparse_alloc(&kept_levels[s], k, 0)) goto done;
            memcpy(kept_levels[s].coords, cur, k * 3 * sizeof *cur);
        }
    }

    /* the output MLP over every candidate of the finest level, then the kept ones */
    x = mlp(&f, x, n, &c);
    if (!x) goto done;
    if (c != 1 || f.next != f.last) {
        sv_fail("model: the decoder's layers do not end in a 1-channel MLP");
        goto done;
    }
    t = malloc(n * sizeof *t);
    if (!t) { sv_fail("out of memory"); goto done; }
    if (download(&f, x, t, n * sizeof *t)) goto done;
    if (sv_sparse_alloc(t_hat, nkept, 1)) goto done;
    memcpy(t_hat->coords, cur, nkept * 3 * sizeof *cur);
    for (size_t i = 0; i < nkept; i++) t_hat->feats[i] = t[kept[i]];
    rc = 0;
done:
    free(t);
    free(keep);
    free(cur);
    free(kept);
    free(upc);
    free(map);
    release(&f, x);
    release(&f, logits);
    release(&f, keepm);
    fwd_close(&f);
    if (rc) {
        sv_sparse_free(t_hat);
        if (kept_levels)
            for (int s = 0; s < m->arch.stages; s++) sv_sparse_free(&kept_levels[s]);
    }
    return rc;
}

void sv_snc_round(sv_sparse *y)
{
    size_t count = y->n * (size_t)y->c;
    for (size_t i = 0; i < count; i++) y->feats[i] = nearbyintf(y->feats[i]);
}
