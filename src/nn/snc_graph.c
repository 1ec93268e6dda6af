#include "snc_graph.h"

#include <stdlib.h>
#include <string.h>

#include "clock.h"
#include "error.h"
#include "huge_alloc.h"
#include "nn_grad_maps.h"
#include "sparse.h"

enum { OP_LIN, OP_RELU, OP_SCONV, OP_ADD, OP_DOWN, OP_UP };

/* Streaming mode keeps at most this many released buffers for reuse. Every activation of
 * a level has the same size, so a level's layers reuse the memory the first one touched
 * instead of paying page faults on fresh memory (about 3 ms per MB here) for every layer;
 * a request of another size means the level changed and the idle ones are released, so
 * idle memory never outlives its level. */
#define STREAM_IDLE 4

/* Per-op profile (be->prof): with one attached, every op is waited for. */
static double prof_begin(const sv_graph *g) { return g->be->prof ? sv_now() : 0.0; }
static int prof_end(const sv_graph *g, int op, double t0, int rc)
{
    sv_nn_prof *p = g->be->prof;
    if (p) {
        if (rc == 0 && op < SV_NN_OP_MAPS) rc = g->be->finish(g->be->ctx);
        p->seconds[op] += sv_now() - t0;
        p->calls[op]++;
    }
    return rc;
}

double sv_graph_prof_begin(const sv_graph *g) { return prof_begin(g); }
int sv_graph_prof_end(const sv_graph *g, int op, double t0, int rc) { return prof_end(g, op, t0, rc); }

static int grow(void **p, size_t *cap, size_t need, size_t elem)
{
    if (need <= *cap) return 0;
    size_t nc = *cap ? *cap * 2 : 64;
    while (nc < need) nc *= 2;
    void *q = realloc(*p, nc * elem);
    if (!q) return sv_fail("out of memory");
    *p = q, *cap = nc;
    return 0;
}

/* ---- the buffer pool ---- */

static void pool_release_idle(sv_graph *g)
{
    size_t j = 0;
    for (size_t i = 0; i < g->npool; i++) {
        if (g->pool[i].busy) g->pool[j++] = g->pool[i];
        else g->be->release(g->be->ctx, g->pool[i].m);
    }
    g->npool = j;
}

/* A buffer of at least bytes. Tape mode: the smallest idle one up to about twice the size
 * (buffers persist across steps); streaming: an idle one of exactly that size. */
static sv_nn_mem *pool_get(sv_graph *g, size_t bytes)
{
    if (bytes < 4) bytes = 4;
    size_t best = SIZE_MAX;
    for (size_t i = 0; i < g->npool; i++) {
        const sv_gbuf *b = &g->pool[i];
        int fits = g->tape ? b->bytes >= bytes && b->bytes <= 2 * bytes + 65536 : b->bytes == bytes;
        if (!b->busy && fits && (best == SIZE_MAX || b->bytes < g->pool[best].bytes)) best = i;
    }
    if (best != SIZE_MAX) {
        g->pool[best].busy = g->pool[best].used = 1;
        return g->pool[best].m;
    }
    if (!g->tape) pool_release_idle(g);
    if (grow((void **)&g->pool, &g->cappool, g->npool + 1, sizeof *g->pool)) return NULL;
    sv_nn_mem *m = g->be->alloc(g->be->ctx, bytes);
    if (!m) return NULL;
    g->pool[g->npool++] = (sv_gbuf){m, bytes, 1, 1};
    return m;
}

static void pool_put(sv_graph *g, sv_nn_mem *m)
{
    if (!m) return;
    size_t idle = 0;
    for (size_t i = 0; i < g->npool; i++) idle += !g->pool[i].busy;
    for (size_t i = 0; i < g->npool; i++) {
        if (g->pool[i].m != m) continue;
        if (g->tape || idle < STREAM_IDLE) {
            g->pool[i].busy = 0;
        } else {
            g->be->release(g->be->ctx, m);
            g->pool[i] = g->pool[--g->npool];
        }
        return;
    }
}

/* ---- set-up ---- */

int sv_graph_init(sv_graph *g, const sv_nn_backend *be, const sv_snc_arch *arch, int tape)
{
    memset(g, 0, sizeof *g);
    g->be = be, g->tape = tape, g->res_units = arch->res_units;
    g->nlayers = sv_snc_layers(arch, NULL, 0);
    g->desc = malloc((g->nlayers ? g->nlayers : 1) * sizeof *g->desc);
    if (!g->desc) return sv_fail("out of memory");
    sv_snc_layers(arch, g->desc, g->nlayers);
    return 0;
}

void sv_graph_reset(sv_graph *g)
{
    if (g->be) g->be->finish(g->be->ctx);
    for (size_t i = 0; i < g->nhost; i++) free(g->host[i]);
    g->nhost = g->nt = g->nops = 0;
    if (!g->tape) { /* every buffer goes */
        for (size_t i = 0; i < g->npool; i++) g->be->release(g->be->ctx, g->pool[i].m);
        g->npool = 0;
        return;
    }
    size_t j = 0; /* the ones this step used stay, free again */
    for (size_t i = 0; i < g->npool; i++) {
        sv_gbuf b = g->pool[i];
        if (!b.used) {
            g->be->release(g->be->ctx, b.m);
            continue;
        }
        b.busy = b.used = 0;
        g->pool[j++] = b;
    }
    g->npool = j;
}

int sv_graph_upload_weights(sv_graph *g, const sv_snc_model *m, size_t first, size_t last)
{
    if (m->nlayers != g->nlayers) return sv_fail("model: %zu layers, its architecture %zu", m->nlayers, g->nlayers);
    g->w = calloc(g->nlayers ? g->nlayers : 1, sizeof *g->w);
    g->b = calloc(g->nlayers ? g->nlayers : 1, sizeof *g->b);
    g->own_weights = 1;
    if (!g->w || !g->b) return sv_fail("out of memory");
    for (size_t i = first; i < last && i < g->nlayers; i++) {
        const sv_snc_layer *l = &m->layers[i];
        if (!l->w || !l->b) return sv_fail("model layer %s has no float weights", l->desc.name);
        size_t nw = sv_layer_weights(&l->desc) * sizeof(float), nb = (size_t)l->desc.cout * sizeof(float);
        double t0 = prof_begin(g);
        g->w[i] = g->be->alloc(g->be->ctx, nw);
        g->b[i] = g->be->alloc(g->be->ctx, nb);
        int rc = g->w[i] && g->b[i] ? 0 : -1;
        if (!rc) rc = g->be->write(g->be->ctx, g->w[i], l->w, nw);
        if (!rc) rc = g->be->write(g->be->ctx, g->b[i], l->b, nb);
        if (prof_end(g, SV_NN_OP_TRANSFER, t0, rc)) return -1;
    }
    return 0;
}

void sv_graph_free(sv_graph *g)
{
    if (!g->be) return;
    g->tape = 0;
    sv_graph_reset(g);
    if (g->own_weights)
        for (size_t i = 0; i < g->nlayers; i++) {
            if (g->w && g->w[i]) g->be->release(g->be->ctx, g->w[i]);
            if (g->b && g->b[i]) g->be->release(g->be->ctx, g->b[i]);
        }
    if (g->own_weights) free(g->w), free(g->b);
    free(g->pool), free(g->host), free(g->t), free(g->ops), free(g->desc);
    memset(g, 0, sizeof *g);
}

void sv_graph_layers(sv_graph *g, size_t first, size_t last)
{
    g->next = first;
    g->last = last < g->nlayers ? last : g->nlayers;
}

size_t sv_graph_decoder_start(const sv_graph *g)
{
    size_t i = 0;
    while (i < g->nlayers && strncmp(g->desc[i].name, "dec.", 4) != 0) i++;
    return i;
}

/* ---- tensors, maps, transfers ---- */

void *sv_graph_keep_host(sv_graph *g, void *a)
{
    if (!a) return sv_fail("out of memory"), NULL;
    if (grow((void **)&g->host, &g->caphost, g->nhost + 1, sizeof *g->host)) {
        free(a);
        return NULL;
    }
    g->host[g->nhost++] = a;
    return a;
}

/* A new tensor over buffer x (NULL: a fresh one from the pool). */
static int new_tensor(sv_graph *g, size_t n, int c, sv_nn_mem *x)
{
    if (grow((void **)&g->t, &g->capt, g->nt + 1, sizeof *g->t)) return -1;
    if (!x) {
        double t0 = prof_begin(g);
        x = pool_get(g, n * (size_t)c * sizeof(float));
        if (prof_end(g, SV_NN_OP_TRANSFER, t0, x ? 0 : -1)) return -1;
    }
    g->t[g->nt] = (sv_gtensor){.x = x, .n = n, .c = c};
    return (int)g->nt++;
}

int sv_graph_tensor(sv_graph *g, size_t n, int c) { return new_tensor(g, n, c, NULL); }

/* A pool buffer holding bytes of host: queued (tape mode: host stays until the reset) or
 * copied before return. */
static sv_nn_mem *upload(sv_graph *g, const void *host, size_t bytes)
{
    double t0 = prof_begin(g);
    sv_nn_mem *m = pool_get(g, bytes);
    int rc = m ? 0 : -1;
    if (m && bytes)
        rc = g->tape ? g->be->write_async(g->be->ctx, m, host, bytes) : g->be->write(g->be->ctx, m, host, bytes);
    prof_end(g, SV_NN_OP_TRANSFER, t0, rc);
    return rc ? NULL : m;
}

int sv_graph_input(sv_graph *g, const float *host, size_t n, int c)
{
    sv_nn_mem *m = upload(g, host, n * (size_t)c * sizeof(float));
    int x = m ? new_tensor(g, n, c, m) : -1;
    if (x >= 0) g->t[x].nograd = 1;
    return x;
}

sv_nn_mem *sv_graph_map(sv_graph *g, int32_t *host, size_t count)
{
    if (g->tape && !sv_graph_keep_host(g, host)) return NULL;
    sv_nn_mem *m = upload(g, host, count * sizeof *host);
    if (!g->tape) free(host);
    return m;
}

void sv_graph_drop_map(sv_graph *g, sv_nn_mem *m)
{
    if (!g->tape) pool_put(g, m);
}

void sv_graph_drop(sv_graph *g, int x)
{
    if (g->tape || x < 0 || !g->t[x].x) return;
    if (!g->t[x].alias) pool_put(g, g->t[x].x);
    g->t[x].x = NULL;
}

int sv_graph_read(sv_graph *g, int x, float *dst)
{
    if (x < 0) return -1;
    double t0 = prof_begin(g);
    int rc = g->be->read(g->be->ctx, g->t[x].x, dst, g->t[x].n * (size_t)g->t[x].c * sizeof(float));
    return prof_end(g, SV_NN_OP_TRANSFER, t0, rc);
}

/* ---- the layers ---- */

static int record(sv_graph *g, sv_gop o)
{
    if (!g->tape) return 0;
    if (grow((void **)&g->ops, &g->capops, g->nops + 1, sizeof *g->ops)) return -1;
    g->ops[g->nops++] = o;
    return 0;
}

/* The next layer, checked to be of kind with input width cin; -1 (error) otherwise. */
static int take(sv_graph *g, sv_layer_kind kind, int cin)
{
    if (g->next >= g->last) return sv_fail("model: too few layers");
    const sv_layer_desc *d = &g->desc[g->next];
    if (d->kind != kind || d->cin != cin || d->cout < 1)
        return sv_fail("model: layer %zu (%s) is not the expected kind/shape", g->next, d->name);
    if (!g->w || !g->b || !g->w[g->next] || !g->b[g->next])
        return sv_fail("model: layer %zu (%s) has no weights on the backend", g->next, d->name);
    return (int)g->next++;
}

int sv_graph_lin(sv_graph *g, int x, int consume)
{
    if (x < 0) return -1;
    int L = take(g, SV_LAYER_LIN, g->t[x].c);
    size_t n = g->t[x].n;
    int y = L < 0 ? -1 : new_tensor(g, n, g->desc[L].cout, NULL);
    if (y >= 0) {
        double t0 = prof_begin(g);
        int rc = g->be->lin(g->be->ctx, n, g->t[x].x, g->t[x].c, g->w[L], g->b[L], g->desc[L].cout, g->t[y].x);
        if (prof_end(g, SV_NN_OP_LIN, t0, rc) || record(g, (sv_gop){OP_LIN, L, x, -1, y, NULL, NULL, n}))
            y = -1;
    }
    if (consume) sv_graph_drop(g, x);
    return y;
}

int sv_graph_relu(sv_graph *g, int x)
{
    if (x < 0) return -1;
    int y = new_tensor(g, g->t[x].n, g->t[x].c, g->t[x].x);
    if (y < 0) return -1;
    g->t[x].alias = 1; /* the buffer is y's now */
    double t0 = prof_begin(g);
    int rc = g->be->relu(g->be->ctx, g->t[y].n * (size_t)g->t[y].c, g->t[y].x, g->t[y].x);
    if (prof_end(g, SV_NN_OP_RELU, t0, rc) || record(g, (sv_gop){OP_RELU, -1, x, -1, y, NULL, NULL, 0})) return -1;
    return y;
}

int sv_graph_sconv3(sv_graph *g, int x, sv_nn_mem *kmap, size_t pairs)
{
    if (x < 0) return -1;
    int L = take(g, SV_LAYER_SCONV3, g->t[x].c);
    size_t n = g->t[x].n;
    int y = L < 0 ? -1 : new_tensor(g, n, g->desc[L].cout, NULL);
    if (y < 0) return -1;
    double t0 = prof_begin(g);
    int rc = g->be->sconv3(g->be->ctx, kmap, n, g->t[x].x, g->t[x].c, g->w[L], g->b[L], g->desc[L].cout, g->t[y].x);
    if (prof_end(g, SV_NN_OP_SCONV3, t0, rc) || record(g, (sv_gop){OP_SCONV, L, x, -1, y, kmap, NULL, pairs}))
        return -1;
    return y;
}

/* x + b: in place into x in streaming mode (b released), a new tensor in tape mode. */
static int add(sv_graph *g, int x, int b)
{
    if (x < 0 || b < 0) return -1;
    if (g->t[b].c != g->t[x].c || g->t[b].n != g->t[x].n) return sv_fail("model: residual width mismatch");
    int y = g->tape ? new_tensor(g, g->t[x].n, g->t[x].c, NULL) : x;
    if (y < 0) return -1;
    double t0 = prof_begin(g);
    int rc = g->be->add(g->be->ctx, g->t[x].n * (size_t)g->t[x].c, g->t[x].x, g->t[b].x, g->t[y].x);
    if (prof_end(g, SV_NN_OP_ADD, t0, rc) || record(g, (sv_gop){OP_ADD, -1, x, b, y, NULL, NULL, 0})) return -1;
    sv_graph_drop(g, b);
    return y;
}

int sv_graph_resample(sv_graph *g, sv_layer_kind kind, int x, sv_nn_mem *map, sv_nn_mem *map2, size_t nout,
                      int consume)
{
    if (x < 0) return -1;
    int L = take(g, kind, g->t[x].c);
    int y = L < 0 ? -1 : new_tensor(g, nout, g->desc[L].cout, NULL);
    if (y >= 0) {
        double t0 = prof_begin(g);
        int rc = (kind == SV_LAYER_DOWN ? g->be->down : g->be->up)(g->be->ctx, map, nout, g->t[x].x, g->t[x].c,
                                                                    g->w[L], g->b[L], g->desc[L].cout, g->t[y].x);
        /* the backward gathers through the inverse (Down) or the children (Up) */
        sv_gop o = kind == SV_LAYER_DOWN ? (sv_gop){OP_DOWN, L, x, -1, y, map, map2, g->t[x].n}
                                         : (sv_gop){OP_UP, L, x, -1, y, map2, NULL, nout};
        if (prof_end(g, kind == SV_LAYER_DOWN ? SV_NN_OP_DOWN : SV_NN_OP_UP, t0, rc) || record(g, o)) y = -1;
    }
    if (consume) sv_graph_drop(g, x);
    return y;
}

int sv_graph_mlp(sv_graph *g, int x)
{
    x = sv_graph_relu(g, sv_graph_lin(g, x, 1));
    x = sv_graph_relu(g, sv_graph_lin(g, x, 1));
    return sv_graph_lin(g, x, 1);
}

int sv_graph_block(sv_graph *g, int x, sv_nn_mem *kmap, size_t pairs)
{
    x = sv_graph_lin(g, x, 1);
    for (int r = 0; x >= 0 && r < g->res_units; r++) {
        int h = sv_graph_relu(g, sv_graph_sconv3(g, x, kmap, pairs));
        int b = sv_graph_sconv3(g, h, kmap, pairs);
        sv_graph_drop(g, h);
        int y = add(g, x, b);
        if (y < 0) return -1;
        if (y != x) sv_graph_drop(g, x);
        x = y;
    }
    return sv_graph_lin(g, x, 1);
}

int sv_graph_head(sv_graph *g, int x)
{
    int z = sv_graph_relu(g, sv_graph_lin(g, x, 0));
    z = sv_graph_relu(g, sv_graph_lin(g, z, 1));
    z = sv_graph_lin(g, z, 1);
    if (z >= 0 && g->t[z].c != 1) return sv_fail("model: the occupancy head has %d outputs", g->t[z].c);
    return z;
}

void sv_graph_flops(const sv_graph *g, double *nominal, double *useful)
{
    double nom = 0.0, use = 0.0;
    for (size_t k = 0; k < g->nops; k++) {
        const sv_gop *o = &g->ops[k];
        if (o->layer < 0) continue; /* ReLU, add: no multiply-adds */
        double rows = (double)g->t[o->out].n, cc = (double)g->t[o->in].c * (double)g->t[o->out].c;
        double taps = o->kind == OP_SCONV ? 27.0 : o->kind == OP_DOWN ? 8.0 : 1.0;
        nom += rows * taps * cc, use += (double)o->present * cc;
    }
    *nominal = 6.0 * nom, *useful = 6.0 * use;
}

/* ---- the network's layout ---- */

static void maps_phase(sv_graph *g, int begin)
{
    if (g->on_maps) g->on_maps(g->user, begin);
}

/* The submanifold kernel map of coords on the backend; *pairs its neighbour count. */
static sv_nn_mem *kmap_of(sv_graph *g, const int32_t *coords, size_t n, size_t *pairs)
{
    if (n > SIZE_MAX / (SV_KMAP_K * sizeof(int32_t)) / 2) return sv_fail("too many voxels (%zu)", n), NULL;
    maps_phase(g, 1);
    double t0 = prof_begin(g);
    int32_t *map = sv_huge_alloc(n * SV_KMAP_K * sizeof *map);
    int rc = map ? sv_kmap_build(coords, n, map) : sv_fail("out of memory for a kernel map");
    if (!rc) *pairs = sv_kmap_pairs(map, n);
    prof_end(g, SV_NN_OP_MAPS, t0, rc);
    maps_phase(g, 0);
    if (rc) {
        free(map);
        return NULL;
    }
    return sv_graph_map(g, map, n * SV_KMAP_K);
}

/* Block through the kernel map of coords, built here. */
static int block_at(sv_graph *g, int x, const int32_t *coords)
{
    if (x < 0) return -1;
    size_t pairs = 0;
    sv_nn_mem *km = kmap_of(g, coords, g->t[x].n, &pairs);
    if (!km) {
        sv_graph_drop(g, x);
        return -1;
    }
    x = sv_graph_block(g, x, km, pairs);
    sv_graph_drop_map(g, km);
    return x;
}

int sv_graph_encoder(sv_graph *g, int x, const int32_t *coords, size_t n, int stages, int32_t **lv, size_t *nlv)
{
    for (int s = 1; s <= stages; s++) lv[s] = NULL, nlv[s] = 0;
    lv[0] = (int32_t *)coords, nlv[0] = n;
    if (x >= 0 && g->t[x].n != n) return sv_fail("encode: %zu input features for %zu voxels", g->t[x].n, n);
    x = sv_graph_mlp(g, x);
    for (int s = 0; x >= 0; s++) {
        x = block_at(g, x, lv[s]);
        if (x < 0 || s == stages) break;
        maps_phase(g, 1);
        double t0 = prof_begin(g);
        int32_t *dmap = NULL, *inv = NULL;
        int rc = sv_down_map(lv[s], nlv[s], &lv[s + 1], &nlv[s + 1], &dmap);
        if (!rc && g->tape) { /* the backward gathers each input's gradient from its parent */
            inv = malloc((nlv[s] ? nlv[s] : 1) * 2 * sizeof *inv);
            rc = inv ? sv_down_inverse(dmap, nlv[s + 1], nlv[s], inv) : sv_fail("out of memory");
        }
        prof_end(g, SV_NN_OP_MAPS, t0, rc);
        maps_phase(g, 0);
        if (rc) {
            free(dmap), free(inv);
            sv_graph_drop(g, x);
            return -1;
        }
        sv_nn_mem *dm = sv_graph_map(g, dmap, nlv[s + 1] * SV_DOWN_K);
        sv_nn_mem *im = inv ? sv_graph_map(g, inv, nlv[s] * 2) : NULL;
        if (!dm || (g->tape && !im)) {
            sv_graph_drop(g, x);
            return -1;
        }
        x = sv_graph_resample(g, SV_LAYER_DOWN, x, dm, im, nlv[s + 1], 1);
        sv_graph_drop_map(g, dm);
    }
    return sv_graph_mlp(g, x);
}

int sv_graph_decoder_stem(sv_graph *g, int x, const int32_t *coords)
{
    return block_at(g, sv_graph_mlp(g, x), coords);
}

int sv_graph_decoder_stage(sv_graph *g, int x, const int32_t *rows, const int32_t *kc, size_t k, int32_t **cand,
                           int *logits)
{
    *cand = NULL, *logits = -1;
    if (x < 0) return -1;
    if (k > SIZE_MAX / (8 * 8 * sizeof(int32_t))) return sv_fail("decode: too many voxels");
    size_t nup = 8 * k, nrows = g->t[x].n;
    maps_phase(g, 1);
    double t0 = prof_begin(g);
    int32_t *upc = malloc((nup ? nup : 1) * 3 * sizeof *upc), *map = malloc((nup ? nup : 1) * 2 * sizeof *map);
    int32_t *ch = g->tape ? malloc((nrows ? nrows : 1) * 8 * sizeof *ch) : NULL;
    int rc = upc && map && (ch || !g->tape) ? sv_up_map(kc, k, upc, map) : sv_fail("out of memory");
    if (!rc && rows)
        for (size_t o = 0; o < nup; o++) map[2 * o] = rows[map[2 * o]];
    if (!rc && ch) rc = sv_up_children(map, nup, nrows, ch);
    prof_end(g, SV_NN_OP_MAPS, t0, rc);
    maps_phase(g, 0);
    if (rc) {
        free(upc), free(map), free(ch);
        return -1;
    }
    sv_nn_mem *mm = sv_graph_map(g, map, nup * 2);
    sv_nn_mem *cm = ch ? sv_graph_map(g, ch, nrows * 8) : NULL;
    int y = mm && (cm || !g->tape) ? sv_graph_resample(g, SV_LAYER_UP, x, mm, cm, nup, 0) : -1;
    sv_graph_drop_map(g, mm);
    y = block_at(g, y, upc);
    int z = sv_graph_head(g, y);
    if (z < 0) {
        sv_graph_drop(g, y);
        free(upc);
        return -1;
    }
    *cand = upc, *logits = z;
    return y;
}

/* ---- backward ---- */

sv_nn_mem *sv_graph_grad_buffer(sv_graph *g, size_t n) { return pool_get(g, n * sizeof(float)); }

int sv_graph_give_grad(sv_graph *g, int i, sv_nn_mem *buf)
{
    sv_gtensor *x = &g->t[i];
    if (x->nograd) {
        pool_put(g, buf);
        return 0;
    }
    if (!x->g) {
        x->g = buf;
        return 0;
    }
    if (g->be->add(g->be->ctx, x->n * (size_t)x->c, x->g, buf, x->g)) return -1;
    pool_put(g, buf);
    return 0;
}

static void drop_grad(sv_graph *g, int i)
{
    if (!g->t[i].gborrow) pool_put(g, g->t[i].g);
    g->t[i].g = NULL, g->t[i].gborrow = 0;
}

static int backward_op(sv_graph *g, const sv_gop *o)
{
    const sv_nn_backend *be = g->be;
    void *B = be->bctx;
    sv_gtensor *out = &g->t[o->out], *in = &g->t[o->in];
    if (!out->g) return 0; /* no gradient reached this op */
    if (o->kind == OP_RELU) {
        if (be->relu_bwd(B, out->n * (size_t)out->c, out->x, out->g, out->g)) return -1;
        sv_nn_mem *d = out->g;
        int borrowed = out->gborrow;
        out->g = NULL, out->gborrow = 0;
        if (borrowed) return sv_fail("train: internal: borrowed gradient into a ReLU");
        return sv_graph_give_grad(g, o->in, d);
    }
    if (o->kind == OP_ADD) {
        sv_gtensor *br = &g->t[o->in2];
        sv_nn_mem *d = out->g;
        out->g = NULL;
        if (!in->g) {
            in->g = d; /* the branch reads it before anything adds to it (in-order queue) */
            br->g = d, br->gborrow = 1;
        } else {
            if (be->add(be->ctx, in->n * (size_t)in->c, in->g, d, in->g)) return -1;
            br->g = d, br->gborrow = 0;
        }
        return 0;
    }
    int L = o->layer, cin = in->c, cout = out->c, rc = 0;
    if (o->kind != OP_LIN && o->kind != OP_SCONV && o->kind != OP_DOWN && o->kind != OP_UP)
        return sv_fail("train: internal: bad op");
    if (!g->data_grads_only) {
        switch (o->kind) {
        case OP_LIN: rc = be->lin_bwd_weight(B, out->n, in->x, cin, out->g, cout, g->gw[L]); break;
        case OP_SCONV: rc = be->sconv3_bwd_weight(B, o->map, out->n, in->x, cin, out->g, cout, g->gw[L]); break;
        case OP_DOWN: rc = be->down_bwd_weight(B, o->map, out->n, in->x, cin, out->g, cout, g->gw[L]); break;
        default: rc = be->up_bwd_weight(B, o->map, in->n, in->x, cin, out->g, cout, g->gw[L]); break;
        }
        if (rc || be->bias_bwd(B, out->n, out->g, cout, g->gb[L])) return -1;
        g->layer_done[L] = 1;
    }
    if (!in->nograd) {
        sv_nn_mem *d = pool_get(g, in->n * (size_t)cin * sizeof(float));
        if (!d) return -1;
        switch (o->kind) {
        case OP_LIN: rc = be->lin_bwd_data(B, out->n, out->g, cin, g->w[L], cout, d); break;
        case OP_SCONV: rc = be->sconv3_bwd_data(B, o->map, out->n, out->g, cin, g->w[L], cout, d); break;
        case OP_DOWN: rc = be->down_bwd_data(B, o->map2, in->n, out->g, cin, g->w[L], cout, d); break;
        default: rc = be->up_bwd_data(B, o->map, in->n, out->g, cin, g->w[L], cout, d); break;
        }
        if (rc || sv_graph_give_grad(g, o->in, d)) return -1;
    }
    drop_grad(g, o->out);
    return 0;
}

int sv_graph_backward(sv_graph *g, size_t first, size_t end)
{
    if (!g->tape || !g->gw || !g->gb || !g->layer_done) return sv_fail("train: internal: no tape");
    for (size_t k = end; k-- > first;)
        if (backward_op(g, &g->ops[k])) return -1;
    return 0;
}
