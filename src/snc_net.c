#include "snc_net.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "error.h"
#include "nn_ref.h"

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

/* ---- surface completion at the finest level ----
 * Sparse marching cubes meshes a cube only when all 8 corners are present, so one corner
 * the occupancy heads dropped opens a hole wherever the surface crosses that cube. The
 * output MLP has a value for every candidate of the finest level, so the decoder adds
 * each candidate that is a missing corner of a cube whose kept corners change sign,
 * until none is left (a new corner can complete another cube). A missing corner that is
 * no candidate at all (its stride-2 parent was pruned) is reported, so the decoder can
 * keep that parent and run the finest stage again. Only cubes with at least
 * COMPLETE_MIN_KEPT kept corners whose values change sign count: no surface is invented
 * where the heads kept little (on the val split, completing cubes with 6 kept corners
 * already adds false sheets: surface Hausdorff of a hex nut 0.005 -> 0.03). */
#define COMPLETE_MIN_KEPT 7

typedef struct cand_hash {
    int64_t *key;
    int32_t *row;
    size_t mask;
} cand_hash;

static int64_t pack3(int32_t x, int32_t y, int32_t z)
{
    return ((int64_t)(x & 0x1FFFFF) << 42) | ((int64_t)(y & 0x1FFFFF) << 21) | (int64_t)(z & 0x1FFFFF);
}

static size_t hash_slot(const cand_hash *h, int64_t k)
{
    uint64_t z = (uint64_t)k * 0x9E3779B97F4A7C15ull;
    return (size_t)(z ^ (z >> 29)) & h->mask;
}

/* A table of the n points at coords (row i for point i). Returns 0 or -1. */
static int hash_build(cand_hash *h, const int32_t *coords, size_t n)
{
    size_t cap = 16;
    while (cap < 2 * n) cap *= 2;
    h->mask = cap - 1;
    h->key = malloc(cap * sizeof *h->key);
    h->row = malloc(cap * sizeof *h->row);
    if (!h->key || !h->row) {
        free(h->key), free(h->row);
        return sv_fail("out of memory for %zu voxels", n);
    }
    for (size_t i = 0; i < cap; i++) h->row[i] = -1;
    for (size_t i = 0; i < n; i++) {
        const int32_t *c = coords + 3 * i;
        int64_t k = pack3(c[0], c[1], c[2]);
        size_t j = hash_slot(h, k);
        while (h->row[j] >= 0) j = (j + 1) & h->mask;
        h->key[j] = k, h->row[j] = (int32_t)i;
    }
    return 0;
}

static void hash_free(cand_hash *h) { free(h->key), free(h->row); }

static int32_t hash_find(const cand_hash *h, int32_t x, int32_t y, int32_t z)
{
    if (x < 0 || y < 0 || z < 0) return -1;
    int64_t k = pack3(x, y, z);
    for (size_t i = hash_slot(h, k);; i = (i + 1) & h->mask) {
        if (h->row[i] < 0) return -1;
        if (h->key[i] == k) return h->row[i];
    }
}

/* keep[i] (0/1) over the n candidates at coords with values t: adds corners in place.
 * *need gets the (malloc'd) coordinates of the missing corners that are no candidate,
 * *nneed their count (with repeats). Returns the corners added, or -1. */
static long complete_surface(const int32_t *coords, size_t n, const float *t, uint8_t *keep, int32_t **need,
                             size_t *nneed)
{
    *need = NULL, *nneed = 0;
    cand_hash h;
    if (hash_build(&h, coords, n)) return -1;
    size_t capneed = 64;
    int32_t *todo = malloc((n ? n : 1) * sizeof *todo), *next = malloc((n ? n : 1) * sizeof *next);
    int32_t *nd = malloc(capneed * 3 * sizeof *nd);
    if (!todo || !next || !nd) {
        hash_free(&h), free(todo), free(next), free(nd);
        return sv_fail("out of memory"), -1;
    }
    size_t ntodo = 0, nn = 0;
    for (size_t i = 0; i < n; i++)
        if (keep[i]) todo[ntodo++] = (int32_t)i;
    long added = 0;
    int first = 1;
    while (ntodo) { /* every cube around a voxel kept in the last round */
        size_t nnext = 0;
        for (size_t q = 0; q < ntodo; q++) {
            const int32_t *v = coords + 3 * (size_t)todo[q];
            for (int cube = 0; cube < 8; cube++) {
                int32_t o[3] = {v[0] - (cube & 1), v[1] - (cube >> 1 & 1), v[2] - (cube >> 2 & 1)};
                int32_t corner[8];
                int neg = 0, pos = 0, missing = 0, absent = 0, have = 0;
                for (int k = 0; k < 8; k++) {
                    corner[k] = hash_find(&h, o[0] + (k & 1), o[1] + (k >> 1 & 1), o[2] + (k >> 2 & 1));
                    if (corner[k] >= 0 && keep[corner[k]]) {
                        have++;
                        if (t[corner[k]] < 0.0f) neg = 1;
                        else pos = 1;
                    } else if (corner[k] >= 0) {
                        missing = 1;
                    } else if (o[0] + (k & 1) >= 0 && o[1] + (k >> 1 & 1) >= 0 && o[2] + (k >> 2 & 1) >= 0) {
                        absent = 1;
                    }
                }
                if (!(neg && pos) || have < COMPLETE_MIN_KEPT) continue;
                if (missing)
                    for (int k = 0; k < 8; k++)
                        if (corner[k] >= 0 && !keep[corner[k]]) {
                            keep[corner[k]] = 1;
                            next[nnext++] = corner[k];
                            added++;
                        }
                /* the first round sees every cube of the kept set; later ones add only */
                if (absent && first)
                    for (int k = 0; k < 8; k++) {
                        if (corner[k] >= 0) continue;
                        int32_t p[3] = {o[0] + (k & 1), o[1] + (k >> 1 & 1), o[2] + (k >> 2 & 1)};
                        if (p[0] < 0 || p[1] < 0 || p[2] < 0) continue;
                        if (nn == capneed) {
                            int32_t *g = realloc(nd, 2 * capneed * 3 * sizeof *nd);
                            if (!g) {
                                hash_free(&h), free(todo), free(next), free(nd);
                                return sv_fail("out of memory"), -1;
                            }
                            nd = g, capneed *= 2;
                        }
                        memcpy(nd + 3 * nn++, p, sizeof p);
                    }
            }
        }
        int32_t *sw = todo;
        todo = next, next = sw, ntodo = nnext;
        first = 0;
    }
    hash_free(&h), free(todo), free(next);
    *need = nd, *nneed = nn;
    return added;
}

/* One stage of the decoder after the coarser one: Up from the kept rows of x (n
 * candidates of width *c at cand, keep[i] set for the kept ones; x is not consumed),
 * Block, Occ. The new candidates (*ncand, coordinates *candc) get their features *xo and
 * logits *lg (1 channel). Returns 0 or -1. */
static int stage_up(fwd *f, sv_nn_mem *x, int *c, const int32_t *cand, size_t n, const uint8_t *keep,
                    int32_t **candc, size_t *ncand, sv_nn_mem **xo, sv_nn_mem **lg)
{
    *candc = NULL, *xo = *lg = NULL, *ncand = 0;
    size_t nk = 0;
    for (size_t i = 0; i < n; i++) nk += keep[i] != 0;
    if (nk > SIZE_MAX / (8 * 3 * sizeof(int32_t))) return sv_fail("decode: too many voxels");
    size_t nup = 8 * nk;
    double t0 = prof_begin(f);
    int32_t *kc = malloc((nk ? nk : 1) * 3 * sizeof *kc), *rows = malloc((nk ? nk : 1) * sizeof *rows);
    int32_t *upc = malloc((nup ? nup : 1) * 3 * sizeof *upc), *map = malloc((nup ? nup : 1) * 2 * sizeof *map);
    int r = kc && rows && upc && map ? 0 : sv_fail("out of memory");
    for (size_t i = 0, j = 0; !r && i < n; i++)
        if (keep[i]) rows[j] = (int32_t)i, memcpy(kc + 3 * j, cand + 3 * i, 3 * sizeof *kc), j++;
    if (!r) r = sv_up_map(kc, nk, upc, map);
    if (!r)
        for (size_t o = 0; o < nup; o++) map[2 * o] = rows[map[2 * o]];
    prof_end(f, SV_NN_OP_MAPS, t0, r);
    free(kc), free(rows);
    sv_nn_mem *mm = r ? NULL : buffer(f, map, nup * 2 * sizeof *map);
    free(map);
    if (!mm) {
        free(upc);
        return -1;
    }
    /* Up, without consuming x: a second run of the finest stage starts from it again */
    const sv_snc_layer *l = take(f, SV_LAYER_UP, *c);
    sv_nn_mem *y = l ? feats(f, nup, l->desc.cout) : NULL;
    if (y) {
        t0 = prof_begin(f);
        int rc = f->be->up(f->be->ctx, mm, nup, x, *c, W(f), B(f), l->desc.cout, y);
        if (prof_end(f, SV_NN_OP_UP, t0, rc)) release(f, y), y = NULL;
        else *c = l->desc.cout;
    }
    release(f, mm);
    sv_nn_mem *kmap = y ? kmap_of(f, upc, nup) : NULL;
    y = kmap ? block(f, y, kmap, nup, c) : (release(f, y), NULL);
    release(f, kmap);
    if (!y) {
        free(upc);
        return -1;
    }
    /* Occ: logits over the candidates; y stays for the next stage / the output MLP */
    int lc = *c;
    sv_nn_mem *z = lin_from(f, y, nup, &lc, 0);
    z = relu(f, z, nup, lc);
    z = z ? lin(f, z, nup, &lc) : NULL;
    z = relu(f, z, nup, lc);
    z = z ? lin(f, z, nup, &lc) : NULL;
    if (z && lc != 1) sv_fail("model: occupancy head has %d outputs", lc), release(f, z), z = NULL;
    if (!z) {
        release(f, y), free(upc);
        return -1;
    }
    *candc = upc, *ncand = nup, *xo = y, *lg = z;
    return 0;
}

/* The k highest logits of n as a 0/1 mask (malloc'd into *keep). Consumes lg. */
static int keep_topk(fwd *f, sv_nn_mem *lg, size_t n, size_t k, uint8_t **keep)
{
    *keep = NULL;
    sv_nn_mem *km = buffer(f, NULL, n);
    int r = km ? 0 : -1;
    if (!r) {
        double t0 = prof_begin(f);
        r = prof_end(f, SV_NN_OP_TOPK, t0, f->be->topk(f->be->ctx, lg, n, k, km));
    }
    release(f, lg);
    uint8_t *m = r ? NULL : malloc(n ? n : 1);
    if (!r && !m) r = sv_fail("out of memory");
    if (!r) r = download(f, km, m, n);
    release(f, km);
    if (r) {
        free(m);
        return -1;
    }
    size_t j = 0;
    for (size_t i = 0; i < n; i++) j += m[i] != 0;
    if (j != k) {
        free(m);
        return sv_fail("decode: top-k kept %zu of %zu", j, k);
    }
    *keep = m;
    return 0;
}

/* The kept coordinates of a mask, as a 0-channel tensor (for kept_levels). */
static int kept_coords(const int32_t *cand, size_t n, const uint8_t *keep, sv_sparse *out)
{
    size_t k = 0;
    for (size_t i = 0; i < n; i++) k += keep[i] != 0;
    if (sv_sparse_alloc(out, k, 0)) return -1;
    for (size_t i = 0, j = 0; i < n; i++)
        if (keep[i]) memcpy(out->coords + 3 * j++, cand + 3 * i, 3 * sizeof *cand);
    return 0;
}

/* The finest stage from the stride-2 candidates (x, cand, keep as stage_up): Up, Block,
 * Occ keeping the top k0, the output MLP over every candidate, the surface completion;
 * t_hat gets the kept voxels, *need / *nneed the missing corners no candidate holds.
 * Starts at layer `layer` (it may run twice). Returns 0 or -1. */
static int finest_stage(fwd *f, size_t layer, sv_nn_mem *x, int c, const int32_t *cand, size_t n,
                        const uint8_t *keep, size_t k0, sv_sparse *t_hat, int32_t **need, size_t *nneed)
{
    f->next = layer;
    int32_t *upc = NULL;
    size_t nup = 0;
    sv_nn_mem *y = NULL, *lg = NULL;
    uint8_t *keep0 = NULL;
    float *t = NULL;
    int rc = -1;
    if (stage_up(f, x, &c, cand, n, keep, &upc, &nup, &y, &lg)) return -1;
    if (keep_topk(f, lg, nup, k0 < nup ? k0 : nup, &keep0)) goto done;
    y = mlp(f, y, nup, &c);
    if (!y) goto done;
    if (c != 1 || f->next != f->last) {
        sv_fail("model: the decoder's layers do not end in a 1-channel MLP");
        goto done;
    }
    t = malloc((nup ? nup : 1) * sizeof *t);
    if (!t) { sv_fail("out of memory"); goto done; }
    if (download(f, y, t, nup * sizeof *t)) goto done;
    double t0 = prof_begin(f);
    long added = complete_surface(upc, nup, t, keep0, need, nneed);
    prof_end(f, SV_NN_OP_MAPS, t0, 0);
    if (added < 0) goto done;
    size_t nk = 0;
    for (size_t i = 0; i < nup; i++) nk += keep0[i] != 0;
    if (sv_sparse_alloc(t_hat, nk, 1)) goto done;
    for (size_t i = 0, j = 0; i < nup; i++)
        if (keep0[i]) t_hat->feats[j] = t[i], memcpy(t_hat->coords + 3 * j++, upc + 3 * i, 3 * sizeof *upc);
    rc = 0;
done:
    release(f, y);
    free(upc), free(keep0), free(t);
    return rc;
}

/* How often the finest stage may run again for stride-2 voxels the surface needs (each
 * run costs about the decoder's time again; on 6 val meshes at K = 256 one run removes
 * 86-97% of the boundary edges, a second one about half of the rest). */
#define REFINE_ROUNDS 2

int sv_snc_decode(const sv_nn_backend *be, const sv_snc_model *m, const sv_sparse *y_hat,
                  const size_t *counts, sv_sparse *t_hat, sv_sparse *kept_levels)
{
    memset(t_hat, 0, sizeof *t_hat);
    if (check_model(m)) return -1;
    const int S = m->arch.stages;
    if (kept_levels)
        for (int s = 0; s < S; s++) memset(&kept_levels[s], 0, sizeof *kept_levels);
    if (!y_hat || y_hat->n == 0 || y_hat->c != m->arch.width)
        return sv_fail("decode: the latents need at least one voxel of %d channels", m->arch.width);
    fwd f;
    int rc = -1, c = y_hat->c;
    size_t n = y_hat->n;
    /* the current level: n candidates at cand with features x, keep[i] for the kept */
    int32_t *cand = NULL, *need = NULL;
    uint8_t *keep = NULL;
    sv_nn_mem *x = NULL, *kmap = NULL;
    cand_hash h = {0};
    if (fwd_open(&f, be, m, decoder_start(m), m->nlayers)) goto done;

    cand = malloc(n * 3 * sizeof *cand);
    keep = malloc(n);
    if (!cand || !keep) { sv_fail("out of memory"); goto done; }
    memcpy(cand, y_hat->coords, n * 3 * sizeof *cand);
    memset(keep, 1, n);
    x = buffer(&f, y_hat->feats, n * (size_t)c * sizeof(float));
    x = x ? mlp(&f, x, n, &c) : NULL;
    kmap = x ? kmap_of(&f, cand, n) : NULL;
    x = kmap ? block(&f, x, kmap, n, &c) : (release(&f, x), NULL);
    release(&f, kmap), kmap = NULL;
    if (!x) goto done;

    for (int s = S - 1; s >= 1; s--) {
        int32_t *nc;
        size_t nn;
        sv_nn_mem *xo, *lg;
        if (stage_up(&f, x, &c, cand, n, keep, &nc, &nn, &xo, &lg)) goto done;
        release(&f, x), free(cand), free(keep);
        x = xo, cand = nc, n = nn, keep = NULL;
        if (keep_topk(&f, lg, n, counts[s] < n ? counts[s] : n, &keep)) goto done;
        if (kept_levels && s >= 2 && kept_coords(cand, n, keep, &kept_levels[s])) goto done;
    }
    /* the finest stage; again while the surface needs stride-2 voxels the head dropped */
    size_t layer = f.next, nneed = 0;
    for (int round = 0;; round++) {
        if (finest_stage(&f, layer, x, c, cand, n, keep, counts[0], t_hat, &need, &nneed)) goto done;
        if (round == REFINE_ROUNDS || nneed == 0 || S < 2) break;
        if (!h.key && hash_build(&h, cand, n)) goto done;
        size_t more = 0;
        for (size_t i = 0; i < nneed; i++) {
            const int32_t *p = need + 3 * i;
            int32_t r = hash_find(&h, p[0] >> 1, p[1] >> 1, p[2] >> 1);
            if (r >= 0 && !keep[r]) keep[r] = 1, more++;
        }
        free(need), need = NULL;
        if (!more) break;
        sv_sparse_free(t_hat);
    }
    if (kept_levels) {
        if (sv_sparse_alloc(&kept_levels[0], t_hat->n, 0)) goto done;
        memcpy(kept_levels[0].coords, t_hat->coords, t_hat->n * 3 * sizeof *t_hat->coords);
        if (S >= 2 && kept_coords(cand, n, keep, &kept_levels[1])) goto done;
    }
    rc = 0;
done:
    hash_free(&h);
    free(need), free(cand), free(keep);
    release(&f, x);
    fwd_close(&f);
    if (rc) {
        sv_sparse_free(t_hat);
        if (kept_levels)
            for (int s = 0; s < S; s++) sv_sparse_free(&kept_levels[s]);
    }
    return rc;
}

void sv_snc_round(sv_sparse *y)
{
    size_t count = y->n * (size_t)y->c;
    for (size_t i = 0; i < count; i++) y->feats[i] = nearbyintf(y->feats[i]);
}
