#include "snc_net.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "error.h"
#include "huge_alloc.h"
#include "nn_ref.h"
#include "snc_graph.h"

/* ---- the forward pass, backend-agnostic (the layers: snc_graph.h) ---- */

static int check_model(const sv_snc_model *m)
{
    if (!m || !m->layers || m->arch.stages < 1 || m->arch.stages > SV_SNC_MAX_STAGES || m->arch.width < 1)
        return sv_fail("model: not initialised");
    return 0;
}

/* A streaming graph with the weights of m's layers from the encoder (dec = 0) or the
 * decoder (dec = 1) uploaded, its layer cursor at their start. */
static int open_graph(sv_graph *g, const sv_nn_backend *be, const sv_snc_model *m, int dec)
{
    if (sv_graph_init(g, be, &m->arch, 0)) return -1;
    size_t start = sv_graph_decoder_start(g), first = dec ? start : 0, last = dec ? g->nlayers : start;
    if (sv_graph_upload_weights(g, m, first, last)) return -1;
    sv_graph_layers(g, first, last);
    return 0;
}

int sv_snc_encode(const sv_nn_backend *be, const sv_snc_model *m, const sv_sparse *input,
                  sv_sparse *y, size_t *counts)
{
    memset(y, 0, sizeof *y);
    if (check_model(m)) return -1;
    if (!input || input->n == 0 || input->c != 1)
        return sv_fail("encode: the input needs at least one voxel of 1 channel");
    const int S = m->arch.stages;
    int32_t *lv[SV_SNC_MAX_STAGES + 1] = {0};
    size_t nlv[SV_SNC_MAX_STAGES + 1] = {0};
    sv_graph g;
    int rc = -1;
    if (open_graph(&g, be, m, 0)) goto done;
    int x = sv_graph_encoder(&g, sv_graph_input(&g, input->feats, input->n, 1), input->coords, input->n, S, lv, nlv);
    if (x < 0) goto done;
    if (g.next != g.last) {
        sv_fail("model: %zu encoder layers left unused", g.last - g.next);
        goto done;
    }
    for (int s = 0; s < S; s++) counts[s] = nlv[s];
    if (sv_sparse_alloc(y, nlv[S], g.t[x].c)) goto done;
    memcpy(y->coords, lv[S], nlv[S] * 3 * sizeof *lv[S]);
    if (sv_graph_read(&g, x, y->feats)) goto done;
    rc = 0;
done:
    for (int s = 1; s <= S; s++) free(lv[s]);
    sv_graph_free(&g);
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
/* ... unless a file asks for more (SV_SNC_SIX): on thin CAD parts cubes with 6 kept
 * corners are where the holes are (the threaded cap v1 at K = 256: 1,689 -> 66 boundary
 * edges, surface Chamfer-L1 -5%), on thin objects it bridges (the towel rack: +13%), so the
 * encoder decides. */
#define SIX_MIN_KEPT 6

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

/* Appends p to the list of missing corners *nd (*nn of them, room for *cap). 0 or -1. */
static int add_need(int32_t **nd, size_t *nn, size_t *cap, const int32_t p[3])
{
    if (*nn == *cap) {
        int32_t *g = realloc(*nd, 2 * *cap * 3 * sizeof **nd);
        if (!g) return sv_fail("out of memory");
        *nd = g, *cap *= 2;
    }
    memcpy(*nd + 3 * (*nn)++, p, 3 * sizeof *p);
    return 0;
}

/* The face rule (SV_SNC_FACE_RULE): a complete cube whose surface crosses one of its faces
 * (the face's 4 corners change sign) continues into the cube across that face, so that
 * cube's 4 far corners are kept too: candidates join at once, a far corner no candidate
 * holds is a need (its stride-2 parent is kept for the rerun). The far corner of face
 * corner c lies one step from c along the face normal, so c's own map row names it.
 * Only complete cubes reach it, so every corner[k] is a candidate's row (a cube with a
 * corner past the grid's low faces has 4 such corners, and at most 4 kept).
 * Returns the corners added, or -1. */
_Static_assert(COMPLETE_MIN_KEPT > 4 && SIX_MIN_KEPT > 4, "face_rule reads t[corner[k]] for all 8 corners");
static long face_rule(const int32_t *coords, const int32_t *map, const float *t, const int32_t corner[8],
                      uint8_t *keep, int32_t *next, size_t *nnext, int32_t **nd, size_t *nn, size_t *cap)
{
    long added = 0;
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 2; b++) {
            int neg = 0, pos = 0;
            for (int k = 0; k < 8; k++)
                if ((k >> a & 1) == b) {
                    if (t[corner[k]] < 0.0f) neg = 1;
                    else pos = 1;
                }
            if (!(neg && pos)) continue;
            int d[3] = {0, 0, 0};
            d[a] = b ? 1 : -1;
            const int off = (d[0] + 1) * 9 + (d[1] + 1) * 3 + d[2] + 1;
            for (int k = 0; k < 8; k++) {
                if ((k >> a & 1) != b) continue;
                int32_t far = map[SV_KMAP_K * (size_t)corner[k] + off];
                if (far >= 0) {
                    if (!keep[far]) keep[far] = 1, next[(*nnext)++] = far, added++;
                    continue;
                }
                const int32_t *c = coords + 3 * (size_t)corner[k];
                int32_t p[3] = {c[0] + d[0], c[1] + d[1], c[2] + d[2]};
                if (p[0] >= 0 && p[1] >= 0 && p[2] >= 0 && add_need(nd, nn, cap, p)) return -1;
            }
        }
    return added;
}

/* The 8 cubes with a voxel as a corner, cube c's corner k (bit i of k: +1 along axis i,
 * less bit i of c): slot[c][k] its kernel map slot among the voxel's 27 neighbours, and
 * bits[c] the mask of the 8 slots (the completion and the closing test cubes by it). */
static void cube_corners(int slot[8][8], uint32_t bits[8])
{
    for (int cube = 0; cube < 8; cube++) {
        bits[cube] = 0;
        for (int k = 0; k < 8; k++) {
            int dx = (k & 1) - (cube & 1), dy = (k >> 1 & 1) - (cube >> 1 & 1), dz = (k >> 2 & 1) - (cube >> 2 & 1);
            slot[cube][k] = (dx + 1) * 9 + (dy + 1) * 3 + dz + 1;
            bits[cube] |= 1u << slot[cube][k];
        }
    }
}

/* Whether x has at most n bits set (n small: without a popcount instruction, which the
 * portable build lacks, __builtin_popcount is a library call). */
static inline int few_bits(uint32_t x, int n)
{
    for (; n > 0 && x; n--) x &= x - 1;
    return x == 0;
}

/* keep[i] (0/1) over the n candidates at coords (canonical order) with values t: adds
 * corners in place. *need gets the (malloc'd) coordinates of the missing corners that
 * are no candidate, *nneed their count (with repeats). Returns the corners added, or -1.
 * Every corner of a cube around a voxel is one of its 27 neighbours, so the submanifold
 * kernel map (row-merged, no hashing) names them all. */
static long complete_surface(const int32_t *coords, size_t n, const float *t, uint8_t *keep, unsigned flags,
                             int32_t **need, size_t *nneed)
{
    *need = NULL, *nneed = 0;
    if (n > SIZE_MAX / (SV_KMAP_K * sizeof(int32_t))) return sv_fail("too many voxels (%zu)", n), -1;
    size_t capneed = 64;
    int32_t *map = sv_huge_alloc(n * SV_KMAP_K * sizeof *map);
    int32_t *todo = malloc((n ? n : 1) * sizeof *todo), *next = malloc((n ? n : 1) * sizeof *next);
    int32_t *nd = malloc(capneed * 3 * sizeof *nd);
    if (!map || !todo || !next || !nd) {
        free(map), free(todo), free(next), free(nd);
        return sv_fail("out of memory"), -1;
    }
    if (sv_kmap_build(coords, n, map)) {
        free(map), free(todo), free(next), free(nd);
        return -1;
    }
    size_t ntodo = 0, nn = 0;
    for (size_t i = 0; i < n; i++)
        if (keep[i]) todo[ntodo++] = (int32_t)i;
    const int min_kept = (flags & SV_SNC_SIX) ? SIX_MIN_KEPT : COMPLETE_MIN_KEPT;
    long added = 0;
    int first = 1;
    /* A voxel's 27 neighbours as bits (bit j: kernel map slot j) and each cube's 8 corners
     * as a mask of them: the 64 corner tests of a voxel's 8 cubes read 27 neighbours once
     * (homer's decode: the completion 11% of it). The masks follow every keep this voxel's
     * cubes set, so each cube sees what the corner-by-corner tests saw: the same output. */
    int slot[8][8];
    uint32_t cube_bits[8], low_x = 0, low_y = 0, low_z = 0;
    cube_corners(slot, cube_bits);
    for (int j = 0; j < SV_KMAP_K; j++) /* the neighbours one step below on an axis */
        low_x |= (uint32_t)(j / 9 == 0) << j, low_y |= (uint32_t)(j / 3 % 3 == 0) << j, low_z |= (uint32_t)(j % 3 == 0) << j;
    while (ntodo) { /* every cube around a voxel kept in the last round */
        size_t nnext = 0;
        for (size_t q = 0; q < ntodo; q++) {
            const int32_t *v = coords + 3 * (size_t)todo[q], *nb = map + SV_KMAP_K * (size_t)todo[q];
            uint32_t present = 0, kept = 0, neg_bits = 0;
            for (int j = 0; j < SV_KMAP_K; j++)
                if (nb[j] >= 0) {
                    present |= 1u << j;
                    if (keep[nb[j]]) kept |= 1u << j, neg_bits |= (uint32_t)(t[nb[j]] < 0.0f) << j;
                }
            /* absent corners count only inside the grid (coordinates >= 0) */
            const uint32_t inside = ~((v[0] == 0 ? low_x : 0) | (v[1] == 0 ? low_y : 0) | (v[2] == 0 ? low_z : 0));
            for (int cube = 0; cube < 8; cube++) {
                const uint32_t m = cube_bits[cube], kc = kept & m;
                const int neg = (kc & neg_bits) != 0, pos = (kc & ~neg_bits) != 0;
                const int missing = (present & ~kept & m) != 0, absent = (~present & inside & m) != 0;
                if (!(neg && pos) || !few_bits(m & ~kc, 8 - min_kept)) continue; /* fewer than min_kept kept */
                int32_t corner[8];
                for (int k = 0; k < 8; k++) corner[k] = nb[slot[cube][k]];
                if (missing) {
                    for (int k = 0; k < 8; k++)
                        if (corner[k] >= 0 && !keep[corner[k]]) {
                            keep[corner[k]] = 1;
                            next[nnext++] = corner[k];
                            added++;
                            neg_bits |= (uint32_t)(t[corner[k]] < 0.0f) << slot[cube][k];
                        }
                    kept |= present & m;
                }
                if ((flags & SV_SNC_FACE_RULE) && !absent) {
                    long f = face_rule(coords, map, t, corner, keep, next, &nnext, &nd, &nn, &capneed);
                    if (f < 0) {
                        free(map), free(todo), free(next), free(nd);
                        return -1;
                    }
                    added += f;
                    if (f > 0) /* it may keep neighbours of v: read them again */
                        for (int j = 0; j < SV_KMAP_K; j++)
                            if (nb[j] >= 0 && keep[nb[j]] && !(kept >> j & 1))
                                kept |= 1u << j, neg_bits |= (uint32_t)(t[nb[j]] < 0.0f) << j;
                }
                /* the first round sees every cube of the kept set; later ones add only */
                if (absent && first)
                    for (int k = 0; k < 8; k++) {
                        if (corner[k] >= 0) continue;
                        int32_t p[3] = {v[0] + (k & 1) - (cube & 1), v[1] + (k >> 1 & 1) - (cube >> 1 & 1),
                                        v[2] + (k >> 2 & 1) - (cube >> 2 & 1)};
                        if (p[0] < 0 || p[1] < 0 || p[2] < 0) continue;
                        if (add_need(&nd, &nn, &capneed, p)) {
                            free(map), free(todo), free(next), free(nd);
                            return -1;
                        }
                    }
            }
        }
        int32_t *sw = todo;
        todo = next, next = sw, ntodo = nnext;
        first = 0;
    }
    free(map), free(todo), free(next);
    *need = nd, *nneed = nn;
    return added;
}

/* One stage of the decoder after the coarser one (snc_graph.h) from the kept rows of x
 * (n candidates at cand, keep[i] set for the kept ones; x is not consumed). The new
 * candidates (*ncand, coordinates *candc) get their features *xo and logits *lg. */
static int stage_up(sv_graph *g, int x, const int32_t *cand, size_t n, const uint8_t *keep, int32_t **candc,
                    size_t *ncand, int *xo, int *lg)
{
    *candc = NULL, *xo = *lg = -1, *ncand = 0;
    size_t nk = 0;
    for (size_t i = 0; i < n; i++) nk += keep[i] != 0;
    int32_t *kc = malloc((nk ? nk : 1) * 3 * sizeof *kc), *rows = malloc((nk ? nk : 1) * sizeof *rows);
    if (!kc || !rows) {
        free(kc), free(rows);
        return sv_fail("out of memory");
    }
    for (size_t i = 0, j = 0; i < n; i++)
        if (keep[i]) rows[j] = (int32_t)i, memcpy(kc + 3 * j, cand + 3 * i, 3 * sizeof *kc), j++;
    *xo = sv_graph_decoder_stage(g, x, rows, kc, nk, candc, lg);
    free(kc), free(rows);
    if (*xo < 0) return -1;
    *ncand = 8 * nk;
    return 0;
}

/* The k highest logits of tensor lg as a 0/1 mask (malloc'd into *keep). Consumes lg. */
static int keep_topk(sv_graph *g, int lg, size_t k, uint8_t **keep)
{
    *keep = NULL;
    size_t n = g->t[lg].n;
    uint8_t *m = malloc(n ? n : 1);
    sv_nn_mem *km = g->be->alloc(g->be->ctx, n);
    int r = m && km ? 0 : sv_fail("out of memory");
    if (!r) {
        double t0 = sv_graph_prof_begin(g);
        r = sv_graph_prof_end(g, SV_NN_OP_TOPK, t0, g->be->topk(g->be->ctx, g->t[lg].x, n, k, km));
    }
    sv_graph_drop(g, lg);
    if (!r) r = g->be->read(g->be->ctx, km, m, n);
    if (km) g->be->release(g->be->ctx, km);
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

/* The finest stage's values before any pruning: Up, Block, the Occ head's logits and the
 * output MLP over the children of the stride-2 voxels keep marks (x, cand, n as
 * stage_up), from layer `layer` on (it may run more than once). *upc gets the
 * candidates (canonical order), *lgv their logits, *tv their values (host arrays). */
static int finest_values(sv_graph *g, size_t layer, int x, const int32_t *cand, size_t n, const uint8_t *keep,
                         int32_t **upc, size_t *nup, float **lgv, float **tv)
{
    sv_graph_layers(g, layer, g->nlayers);
    *lgv = *tv = NULL;
    int y = -1, lg = -1, rc = -1;
    if (stage_up(g, x, cand, n, keep, upc, nup, &y, &lg)) return -1;
    *lgv = malloc((*nup ? *nup : 1) * sizeof **lgv);
    *tv = malloc((*nup ? *nup : 1) * sizeof **tv);
    if (!*lgv || !*tv) {
        sv_fail("out of memory");
        goto done;
    }
    if (sv_graph_read(g, lg, *lgv)) goto done;
    y = sv_graph_mlp(g, y);
    if (y < 0) goto done;
    if (g->t[y].c != 1 || g->next != g->last) {
        sv_fail("model: the decoder's layers do not end in a 1-channel MLP");
        goto done;
    }
    if (sv_graph_read(g, y, *tv)) goto done;
    rc = 0;
done:
    sv_graph_drop(g, lg), sv_graph_drop(g, y);
    if (rc) free(*upc), free(*lgv), free(*tv), *upc = NULL, *lgv = *tv = NULL, *nup = 0;
    return rc;
}

/* The finest stage's output from its values (finest_values): the top k0 logits, then
 * the surface completion; t_hat gets the kept voxels, *need / *nneed the missing corners
 * no candidate holds. Returns 0 or -1. */
static int finest_select(sv_graph *g, const int32_t *upc, size_t nup, const float *lgv, const float *tv, size_t k0,
                         unsigned flags, sv_sparse *t_hat, int32_t **need, size_t *nneed)
{
    uint8_t *keep0 = NULL;
    int lg = sv_graph_input(g, lgv, nup, 1);
    if (lg < 0 || keep_topk(g, lg, k0 < nup ? k0 : nup, &keep0)) return -1;
    double t0 = sv_graph_prof_begin(g);
    long added = complete_surface(upc, nup, tv, keep0, flags, need, nneed);
    sv_graph_prof_end(g, SV_NN_OP_MAPS, t0, 0);
    int rc = -1;
    size_t nk = 0;
    for (size_t i = 0; i < nup; i++) nk += keep0[i] != 0;
    if (added >= 0 && !sv_sparse_alloc(t_hat, nk, 1)) {
        for (size_t i = 0, j = 0; i < nup; i++)
            if (keep0[i]) t_hat->feats[j] = tv[i], memcpy(t_hat->coords + 3 * j++, upc + 3 * i, 3 * sizeof *upc);
        rc = 0;
    }
    free(keep0);
    return rc;
}

static int canon_less(const int32_t *a, const int32_t *b)
{
    return a[0] != b[0] ? a[0] < b[0] : a[1] != b[1] ? a[1] < b[1] : a[2] < b[2];
}

/* Runs the finest stage again after the stride-2 voxels `added` (na rows of cand) joined
 * the kept ones in keep, recomputing only what they can change. Up gives each child from
 * its parent alone and the Block's 2 x res_units submanifold convolutions see 1 voxel
 * further each, so a child changes only within L = 2 x res_units voxels of a new child:
 * the children of parents within res_units (stride-2 units) of a new one. Those come
 * from a run over the parents within 2 x res_units, which holds all they see; every other
 * value is the last run's (*upc, *lgv, *tv, replaced by the merged full arrays). The
 * result equals a run over all kept parents, value for value (tests/test_codec.c). */
static int finest_rerun(sv_graph *g, size_t layer, int x, const int32_t *cand, size_t n, const uint8_t *keep,
                        const cand_hash *h, const int32_t *added, size_t na, int32_t **upc, size_t *nup, float **lgv,
                        float **tv)
{
    const int r_in = g->res_units, r_run = 2 * g->res_units;
    uint8_t *dist = malloc(n ? n : 1), *sub = malloc(n ? n : 1);
    int32_t *kc = NULL, *krow = NULL, *fc = NULL, *fmap = NULL, *sc = NULL;
    float *sl = NULL, *st = NULL, *fl = NULL, *ft = NULL;
    size_t ns = 0, nk = 0, nf = 0;
    int rc = -1;
    if (!dist || !sub) {
        sv_fail("out of memory");
        goto done;
    }
    memset(dist, 255, n);
    for (size_t i = 0; i < n; i++) nk += keep[i] != 0;
    /* most of them (more than 3/4 of the kept parents): one whole run costs less than a run
     * and a merge; the count only grows, so the scan stops as soon as it is decided */
    size_t nsub = 0;
    const int may_whole = sv_snc_rerun_mode != SV_RERUN_PARTIAL;
    for (size_t a = 0; a < na && !(may_whole && 4 * nsub > 3 * nk); a++) {
        const int32_t *p = cand + 3 * (size_t)added[a];
        for (int dx = -r_run; dx <= r_run; dx++)
            for (int dy = -r_run; dy <= r_run; dy++)
                for (int dz = -r_run; dz <= r_run; dz++) {
                    int32_t q = hash_find(h, p[0] + dx, p[1] + dy, p[2] + dz);
                    if (q < 0 || !keep[q]) continue;
                    int d = abs(dx) > abs(dy) ? abs(dx) : abs(dy);
                    d = abs(dz) > d ? abs(dz) : d;
                    nsub += dist[q] == 255; /* every hit is within r_run */
                    if (d < dist[q]) dist[q] = (uint8_t)d;
                }
    }
    for (size_t i = 0; i < n; i++) sub[i] = dist[i] <= r_run;
    if (may_whole && 4 * nsub > 3 * nk) {
        free(*upc), free(*lgv), free(*tv);
        rc = finest_values(g, layer, x, cand, n, keep, upc, nup, lgv, tv);
        goto done;
    }
    if (finest_values(g, layer, x, cand, n, sub, &sc, &ns, &sl, &st)) goto done;
    /* the full candidate list, as a run over every kept parent would make it */
    nf = 8 * nk;
    kc = malloc((nk ? nk : 1) * 3 * sizeof *kc), krow = malloc((nk ? nk : 1) * sizeof *krow);
    fc = malloc(nf * 3 * sizeof *fc), fmap = malloc(nf * 2 * sizeof *fmap);
    fl = malloc(nf * sizeof *fl), ft = malloc(nf * sizeof *ft);
    if (!kc || !krow || !fc || !fmap || !fl || !ft) {
        sv_fail("out of memory");
        goto done;
    }
    for (size_t i = 0, j = 0; i < n; i++)
        if (keep[i]) krow[j] = (int32_t)i, memcpy(kc + 3 * j++, cand + 3 * i, 3 * sizeof *kc);
    if (sv_up_map(kc, nk, fc, fmap)) goto done;
    /* both lists are in canonical order, so one walk along each finds every value; the Up
     * map names each child's parent (an index into kc) */
    for (size_t o = 0, ip = 0, is = 0; o < nf; o++) {
        const int32_t *c = fc + 3 * o;
        int fresh = dist[krow[fmap[2 * o]]] <= r_in;
        const int32_t *lc = fresh ? sc : *upc;
        size_t *at = fresh ? &is : &ip, len = fresh ? ns : *nup;
        while (*at < len && canon_less(lc + 3 * *at, c)) ++*at;
        if (*at >= len || memcmp(lc + 3 * *at, c, 3 * sizeof *c)) {
            sv_fail("decode: internal: candidate (%d,%d,%d) missing from a finest run", c[0], c[1], c[2]);
            goto done;
        }
        fl[o] = (fresh ? sl : *lgv)[*at], ft[o] = (fresh ? st : *tv)[*at];
    }
    free(*upc), free(*lgv), free(*tv);
    *upc = fc, *lgv = fl, *tv = ft, *nup = nf;
    fc = NULL, fl = ft = NULL;
    rc = 0;
done:
    free(dist), free(sub), free(kc), free(krow), free(fc), free(fmap), free(sc), free(sl), free(st), free(fl), free(ft);
    return rc;
}

int sv_snc_rerun_mode = SV_RERUN_AUTO;

/* How often the finest stage may run again for stride-2 voxels the surface needs (on 6
 * val meshes at K = 256 one run removes 86-97% of the boundary edges, a second one about
 * half of the rest; each reruns only the neighbourhood of the voxels it adds). */
#define REFINE_ROUNDS 2
/* With the face rule the surface spreads further, so a file that asks for it gets more
 * (example002 at K = 256: 345 boundary edges after 2 reruns, 0 after 4, Hausdorff 0.014 ->
 * 0.0078, 1.2x the decode time; 8 close nothing more on the cable clip or the towel). */
#define FACE_RULE_ROUNDS 4
/* A file that asks for the closing or the 6-corner completion gets as many (effort-0 files
 * of the turbine, the cable clip v1 and example002 at K = 256: 224, 577, 4,425 boundary
 * edges after 2, 198, 513, 4,292 after 4), so every decoder flag means FACE_RULE_ROUNDS. */

/* A corner the closing fills: where, its value, and the order it was found in. */
typedef struct fill {
    int32_t c[3], order;
    float v;
} fill;

/* canonical order, then the order found */
static int fill_cmp(const void *a, const void *b)
{
    const fill *p = a, *q = b;
    for (int k = 0; k < 3; k++)
        if (p->c[k] != q->c[k]) return p->c[k] < q->c[k] ? -1 : 1;
    return (p->order > q->order) - (p->order < q->order);
}

/* The closing (SV_SNC_CLOSE), after the last rerun: a cube whose kept corners change
 * sign and lack one corner no rerun gave (mostly one whose stride-2 parent is no
 * candidate: the coarser level dropped it) gets that corner's value from the other 7, as
 * a trilinear field without its xyz term has it (+v at 1 or 3 steps from the corner, -v
 * at 2; exact where the distance is linear), clamped to the largest of their magnitudes.
 * One pass over t (canonical order, 1 channel); a corner two cubes need takes the first
 * one's value (FORMAT_sirz.md gives the order). Returns the corners added, or -1. */
long sv_snc_close(sv_sparse *t)
{
    if (t->n > (size_t)INT32_MAX / 8) return sv_fail("too many voxels to close (%zu)", t->n); /* fills index int32 */
    if (t->n > SIZE_MAX / (SV_KMAP_K * sizeof(int32_t))) return sv_fail("too many voxels to close (%zu)", t->n);
    /* every corner of a cube around a voxel is one of its 27 neighbours: the submanifold
     * kernel map names them (a parallel sort-merge: homer's closing 8% -> ~2% of its decode,
     * where 64 hash lookups a voxel were) */
    int32_t *map = sv_huge_alloc(t->n * SV_KMAP_K * sizeof *map);
    size_t cap = 64, nf = 0;
    fill *fs = malloc(cap * sizeof *fs);
    sv_sparse o = {0};
    long rc = -1;
    if (!map || !fs) {
        sv_fail("out of memory");
        goto done;
    }
    if (sv_kmap_build(t->coords, t->n, map)) goto done;
    /* each cube's corners as a mask of the 27 neighbours (as the completion's): a voxel's
     * neighbours are read once, and only a cube with exactly one corner missing reads more */
    int slot[8][8];
    uint32_t cube_bits[8];
    cube_corners(slot, cube_bits);
    for (size_t i = 0; i < t->n; i++) {
        const int32_t *v = t->coords + 3 * i, *nb = map + SV_KMAP_K * i;
        uint32_t present = 0, neg_bits = 0;
        for (int j = 0; j < SV_KMAP_K; j++)
            if (nb[j] >= 0) present |= 1u << j, neg_bits |= (uint32_t)(t->feats[nb[j]] < 0.0f) << j;
        for (int cube = 0; cube < 8; cube++) { /* the 8 cubes with v as a corner */
            const uint32_t m = cube_bits[cube], pc = present & m, gone = m & ~pc;
            if (!gone || !few_bits(gone, 1) || !(pc & neg_bits) || !(pc & ~neg_bits)) continue; /* not 7 corners */
            const int32_t c0[3] = {v[0] - (cube & 1), v[1] - (cube >> 1 & 1), v[2] - (cube >> 2 & 1)};
            if (c0[0] < 0 || c0[1] < 0 || c0[2] < 0) continue;
            int32_t r[8];
            int miss = -1, first = -1;
            for (int k = 0; k < 8; k++) {
                r[k] = nb[slot[cube][k]];
                if (r[k] < 0) miss = k;
                else if (first < 0) first = k;
            }
            if (r[first] != (int32_t)i) continue; /* each cube once */
            float f = 0.0f, mag = 0.0f;
            for (int k = 0; k < 8; k++) {
                if (k == miss) continue;
                const int d = k ^ miss, steps = (d & 1) + (d >> 1 & 1) + (d >> 2 & 1);
                const float x = t->feats[r[k]];
                f += steps == 2 ? -x : x;
                mag = fabsf(x) > mag ? fabsf(x) : mag;
            }
            if (nf == cap) {
                fill *f2 = realloc(fs, 2 * cap * sizeof *fs);
                if (!f2) {
                    sv_fail("out of memory");
                    goto done;
                }
                fs = f2, cap *= 2;
            }
            fs[nf] = (fill){{c0[0] + (miss & 1), c0[1] + (miss >> 1 & 1), c0[2] + (miss >> 2 & 1)},
                            (int32_t)nf,
                            f > mag ? mag : f < -mag ? -mag : f};
            nf++;
        }
    }
    qsort(fs, nf, sizeof *fs, fill_cmp);
    size_t u = 0;
    for (size_t q = 0; q < nf; q++)
        if (!u || memcmp(fs[u - 1].c, fs[q].c, sizeof fs[q].c)) fs[u++] = fs[q];
    if (u && sv_sparse_alloc(&o, t->n + u, 1)) goto done;
    for (size_t a = 0, b = 0, j = 0; u && (a < t->n || b < u); j++) {
        const int own = b == u || (a < t->n && canon_less(t->coords + 3 * a, fs[b].c));
        memcpy(o.coords + 3 * j, own ? t->coords + 3 * a : fs[b].c, 3 * sizeof *o.coords);
        o.feats[j] = own ? t->feats[a++] : fs[b++].v;
    }
    if (u) sv_sparse_free(t), *t = o;
    rc = (long)u;
done:
    free(map);
    free(fs);
    return rc;
}

/* The island flip (SV_SNC_ISLANDS), after the closing: a cube the surface crosses that
 * still lacks a corner opens a hole. Where its corners of one sign all belong to small
 * pieces (6-connected voxels of that sign, at most ISLAND_MAX of them) and a corner of the
 * other sign to a larger piece, those small pieces are a bubble or a sheet the heads left
 * half made at the edge of the band: their values are negated, which removes that surface
 * and its hole. Pieces are found from the open cubes' corners only, so the cost is the
 * kernel map and a walk of at most ISLAND_MAX + 1 voxels per piece. One pass, in voxel order,
 * every decision made before any value changes (FORMAT_sirz.md). Returns the voxels flipped,
 * or -1. */
#define ISLAND_MAX 1024
long sv_snc_islands(sv_sparse *t)
{
    if (t->n > (size_t)INT32_MAX) return sv_fail("too many voxels for the island flip (%zu)", t->n);
    if (t->n > SIZE_MAX / (SV_KMAP_K * sizeof(int32_t))) return sv_fail("too many voxels (%zu)", t->n);
    const size_t n = t->n;
    int32_t *map = sv_huge_alloc(n * SV_KMAP_K * sizeof *map), *piece = malloc((n ? n : 1) * sizeof *piece);
    int32_t *walk = malloc((ISLAND_MAX + 1) * sizeof *walk);
    size_t npc = 0; /* the pieces (at most one a voxel): size (ISLAND_MAX + 1: larger) and whether to flip */
    int32_t *psize = malloc((n ? n : 1) * sizeof *psize);
    uint8_t *pflip = NULL;
    long rc = -1;
    if (!map || !piece || !walk || !psize) {
        sv_fail("out of memory");
        goto done;
    }
    if (sv_kmap_build(t->coords, n, map)) goto done;
    for (size_t i = 0; i < n; i++) piece[i] = -1;
    int slot[8][8];
    uint32_t cube_bits[8];
    cube_corners(slot, cube_bits);
    static const int face_slot[6] = {4, 22, 10, 16, 12, 14}; /* -x +x -y +y -z +z of the 27 */
    /* two passes over the open cubes: 0 finds the pieces of their corners, 1 decides */
    for (int pass = 0; pass < 2; pass++) {
        if (pass == 1 && !(pflip = calloc(npc ? npc : 1, 1))) {
            sv_fail("out of memory");
            goto done;
        }
        for (size_t i = 0; i < n; i++) {
            const int32_t *v = t->coords + 3 * i, *nb = map + SV_KMAP_K * i;
            uint32_t present = 0, neg_bits = 0;
            for (int j = 0; j < SV_KMAP_K; j++)
                if (nb[j] >= 0) present |= 1u << j, neg_bits |= (uint32_t)(t->feats[nb[j]] < 0.0f) << j;
            for (int cube = 0; cube < 8; cube++) {
                const uint32_t m = cube_bits[cube], pc = present & m;
                if (pc == m || !(pc & neg_bits) || !(pc & ~neg_bits)) continue; /* complete, or no surface */
                if (v[0] < (cube & 1) || v[1] < (cube >> 1 & 1) || v[2] < (cube >> 2 & 1)) continue; /* off the grid */
                int32_t r[8];
                int first = -1;
                for (int k = 0; k < 8; k++) {
                    r[k] = nb[slot[cube][k]];
                    if (r[k] >= 0 && first < 0) first = k;
                }
                if (r[first] != (int32_t)i) continue; /* each cube once */
                int small[2] = {1, 1}, large[2] = {0, 0}; /* per sign (1: negative) */
                for (int k = 0; k < 8; k++) {
                    if (r[k] < 0) continue;
                    const int neg = t->feats[r[k]] < 0.0f;
                    if (pass == 0 && piece[r[k]] < 0) { /* walk its piece, at most ISLAND_MAX + 1 voxels */
                        const int32_t id = (int32_t)npc++;
                        int nw = 0, big = 0;
                        walk[nw++] = r[k], piece[r[k]] = id;
                        for (int q = 0; q < nw && !big; q++)
                            for (int f = 0; f < 6 && !big; f++) {
                                const int32_t u = map[SV_KMAP_K * (size_t)walk[q] + face_slot[f]];
                                if (u < 0 || (t->feats[u] < 0.0f) != neg || piece[u] == id) continue;
                                if (piece[u] >= 0 || nw == ISLAND_MAX) big = 1; /* met a larger piece, or too many */
                                else walk[nw++] = u, piece[u] = id;
                            }
                        psize[id] = big ? ISLAND_MAX + 1 : nw;
                    }
                    if (pass == 1) {
                        if (psize[piece[r[k]]] > ISLAND_MAX) small[neg] = 0, large[neg] = 1;
                    }
                }
                if (pass == 1)
                    for (int s = 0; s < 2; s++)
                        if (small[s] && large[!s])
                            for (int k = 0; k < 8; k++)
                                if (r[k] >= 0 && (t->feats[r[k]] < 0.0f) == s) pflip[piece[r[k]]] = 1;
            }
        }
    }
    long flipped = 0;
    for (size_t i = 0; i < n; i++)
        if (piece[i] >= 0 && pflip[piece[i]]) /* 0 counts as positive: it becomes the smallest negative normal */
            t->feats[i] = t->feats[i] == 0.0f ? -FLT_MIN : -t->feats[i], flipped++;
    rc = flipped;
done:
    free(map), free(piece), free(walk), free(psize), free(pflip);
    return rc;
}

/* The finest stage's selection and its reruns, from the values of its first run (*upc,
 * *nup, *lgv, *tv; replaced by the last rerun's): while the surface needs stride-2 voxels
 * the head dropped, they join keep and the stage runs again near them. h: the stride-2
 * candidates' hash, built on first use. t_hat gets the output. Returns 0 or -1. */
static int finest_rounds(sv_graph *g, size_t layer, int x, const int32_t *cand, size_t n, uint8_t *keep,
                         cand_hash *h, size_t k0, unsigned flags, int S, int32_t **upc, size_t *nup, float **lgv,
                         float **tv, sv_sparse *t_hat)
{
    int32_t *need = NULL, *added = NULL;
    size_t nneed = 0;
    int rc = -1;
    const int rounds = flags ? FACE_RULE_ROUNDS : REFINE_ROUNDS;
    for (int round = 0;; round++) {
        if (finest_select(g, *upc, *nup, *lgv, *tv, k0, flags, t_hat, &need, &nneed)) goto done;
        if (round == rounds || nneed == 0 || S < 2) break;
        if (!h->key && hash_build(h, cand, n)) goto done;
        if (!added && !(added = malloc(n * sizeof *added))) { sv_fail("out of memory"); goto done; }
        size_t more = 0;
        for (size_t i = 0; i < nneed; i++) {
            const int32_t *p = need + 3 * i;
            int32_t r = hash_find(h, p[0] >> 1, p[1] >> 1, p[2] >> 1);
            if (r >= 0 && !keep[r]) keep[r] = 1, added[more++] = r;
        }
        free(need), need = NULL;
        if (!more) break;
        sv_sparse_free(t_hat);
        if (sv_snc_rerun_mode == SV_RERUN_WHOLE) {
            free(*upc), free(*lgv), free(*tv), *upc = NULL, *lgv = *tv = NULL;
            if (finest_values(g, layer, x, cand, n, keep, upc, nup, lgv, tv)) goto done;
        } else if (finest_rerun(g, layer, x, cand, n, keep, h, added, more, upc, nup, lgv, tv)) {
            goto done;
        }
    }
    if ((flags & SV_SNC_CLOSE) && sv_snc_close(t_hat) < 0) goto done;
    if ((flags & SV_SNC_ISLANDS) && sv_snc_islands(t_hat) < 0) goto done;
    rc = 0;
done:
    free(need), free(added);
    if (rc) sv_sparse_free(t_hat);
    return rc;
}

static void *dup_bytes(const void *p, size_t n)
{
    void *q = malloc(n ? n : 1);
    if (q && n) memcpy(q, p, n);
    return q;
}

int sv_snc_decode_variants(const sv_nn_backend *be, const sv_snc_model *m, const sv_sparse *y_hat,
                           const size_t *counts, int nvar, const unsigned *flags, sv_sparse *t_hat,
                           sv_sparse *kept_levels)
{
    for (int v = 0; v < nvar; v++) memset(&t_hat[v], 0, sizeof *t_hat);
    if (check_model(m)) return -1;
    const int S = m->arch.stages;
    if (nvar < 1 || (kept_levels && nvar != 1)) return sv_fail("decode: %d variants", nvar);
    if (kept_levels)
        for (int s = 0; s < S; s++) memset(&kept_levels[s], 0, sizeof *kept_levels);
    if (!y_hat || y_hat->n == 0 || y_hat->c != m->arch.width)
        return sv_fail("decode: the latents need at least one voxel of %d channels", m->arch.width);
    sv_graph g;
    int rc = -1;
    size_t n = y_hat->n;
    /* the current level: n candidates at cand with features x, keep[i] for the kept */
    int32_t *cand = NULL, *upc = NULL;
    float *lgv = NULL, *tv = NULL;
    uint8_t *keep = NULL;
    int x = -1;
    cand_hash h = {0};
    if (open_graph(&g, be, m, 1)) goto done;

    cand = malloc(n * 3 * sizeof *cand);
    keep = malloc(n);
    if (!cand || !keep) { sv_fail("out of memory"); goto done; }
    memcpy(cand, y_hat->coords, n * 3 * sizeof *cand);
    memset(keep, 1, n);
    x = sv_graph_decoder_stem(&g, sv_graph_input(&g, y_hat->feats, n, y_hat->c), cand);
    if (x < 0) goto done;

    for (int s = S - 1; s >= 1; s--) {
        int32_t *nc;
        size_t nn;
        int xo, lg;
        if (stage_up(&g, x, cand, n, keep, &nc, &nn, &xo, &lg)) goto done;
        sv_graph_drop(&g, x), free(cand), free(keep);
        x = xo, cand = nc, n = nn, keep = NULL;
        if (keep_topk(&g, lg, counts[s] < n ? counts[s] : n, &keep)) goto done;
        if (kept_levels && s >= 2 && kept_coords(cand, n, keep, &kept_levels[s])) goto done;
    }
    /* the finest stage once; each variant selects and reruns from its values on its own
     * copies (the last on the originals), so they share everything before the completion */
    size_t layer = g.next, nup = 0;
    if (finest_values(&g, layer, x, cand, n, keep, &upc, &nup, &lgv, &tv)) goto done;
    for (int v = 0; v < nvar; v++) {
        const int last = v == nvar - 1;
        uint8_t *kv = last ? keep : dup_bytes(keep, n);
        int32_t *uv = last ? upc : dup_bytes(upc, nup * 3 * sizeof *upc);
        float *lv = last ? lgv : dup_bytes(lgv, nup * sizeof *lgv), *tvv = last ? tv : dup_bytes(tv, nup * sizeof *tv);
        size_t nv = nup;
        int r = kv && uv && lv && tvv ? finest_rounds(&g, layer, x, cand, n, kv, &h, counts[0], flags[v], S, &uv, &nv,
                                                      &lv, &tvv, &t_hat[v])
                                      : sv_fail("out of memory");
        if (last) keep = kv, upc = uv, lgv = lv, tv = tvv;
        else free(kv), free(uv), free(lv), free(tvv);
        if (r) goto done;
    }
    if (kept_levels) {
        if (sv_sparse_alloc(&kept_levels[0], t_hat->n, 0)) goto done;
        memcpy(kept_levels[0].coords, t_hat->coords, t_hat->n * 3 * sizeof *t_hat->coords);
        if (S >= 2 && kept_coords(cand, n, keep, &kept_levels[1])) goto done;
    }
    rc = 0;
done:
    hash_free(&h);
    free(cand), free(keep), free(upc), free(lgv), free(tv);
    sv_graph_free(&g);
    if (rc) {
        for (int v = 0; v < nvar; v++) sv_sparse_free(&t_hat[v]);
        if (kept_levels)
            for (int s = 0; s < S; s++) sv_sparse_free(&kept_levels[s]);
    }
    return rc;
}

int sv_snc_decode(const sv_nn_backend *be, const sv_snc_model *m, const sv_sparse *y_hat,
                  const size_t *counts, unsigned flags, sv_sparse *t_hat, sv_sparse *kept_levels)
{
    return sv_snc_decode_variants(be, m, y_hat, counts, 1, &flags, t_hat, kept_levels);
}

void sv_snc_round(sv_sparse *y)
{
    size_t count = y->n * (size_t)y->c;
    for (size_t i = 0; i < count; i++) y->feats[i] = nearbyintf(y->feats[i]);
}
