/* The encoder over spatial tiles (snc_net.h, sv_snc_encode_tiled): each tile of the
 * latent grid is encoded from the input voxels within the encoder's reach of it, so the
 * latents are those of one pass over the whole band, bit for bit (every layer computes
 * an output voxel from its neighbours in kernel-offset order and its children in
 * child-offset order, whatever else is present), while the network's working set is one
 * tile's. */
#include <stdlib.h>
#include <string.h>

#include "error.h"
#include "snc_net.h"

int sv_snc_encoder_reach(const sv_snc_arch *a)
{
    /* a Block at stride 2^l is 2 x res_units SConv3 taps of 2^l finest voxels each way;
     * Down adds nothing in finest voxels (a cell's children lie inside it); the latent
     * cell's own extent is the tile's alignment */
    int r = 0, stride = 1 << a->stages;
    for (int l = 0; l <= a->stages; l++) r += 2 * a->res_units * (1 << l);
    return (r + stride - 1) / stride * stride;
}

static int32_t floor_div(int32_t x, int32_t t) { return x >= 0 ? x / t : -((-x + t - 1) / t); }

/* Tile coordinates of 21 bits each (the grid is at most 2^21 tiles a side) in one key. */
static int64_t tile_key(int32_t tx, int32_t ty, int32_t tz)
{
    return ((int64_t)(tx + (1 << 20)) << 42) | ((int64_t)(ty + (1 << 20)) << 21) | (int64_t)(tz + (1 << 20));
}

typedef struct keyed {
    int64_t key;
    size_t idx;
} keyed;

static int keyed_cmp(const void *a, const void *b)
{
    const keyed *x = a, *y = b;
    if (x->key != y->key) return x->key < y->key ? -1 : 1;
    return x->idx < y->idx ? -1 : x->idx > y->idx;
}

/* The voxels sorted by the key of their tile (ties in input order). NULL on failure. */
static keyed *sort_by_tile(const sv_sparse *in, int32_t t)
{
    keyed *k = malloc((in->n ? in->n : 1) * sizeof *k);
    if (!k) return sv_fail("out of memory for %zu voxels", in->n), NULL;
    for (size_t i = 0; i < in->n; i++) {
        const int32_t *c = in->coords + 3 * i;
        k[i].key = tile_key(floor_div(c[0], t), floor_div(c[1], t), floor_div(c[2], t)), k[i].idx = i;
    }
    qsort(k, in->n, sizeof *k, keyed_cmp);
    return k;
}

/* The first entry of k[0..n) whose key is >= key. */
static size_t lower_bound(const keyed *k, size_t n, int64_t key)
{
    size_t lo = 0, hi = n;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (k[mid].key < key) lo = mid + 1;
        else hi = mid;
    }
    return lo;
}

static int check_tile(const sv_snc_arch *a, long tile)
{
    long stride = 1L << a->stages;
    if (tile < stride || tile % stride || tile > (1L << 24))
        return sv_fail("encoder tile %ld: not a multiple of the latent stride %ld in %ld..%ld", tile, stride, stride,
                       1L << 24);
    return 0;
}

long sv_snc_encode_tile(const sv_sparse *in, const sv_snc_arch *a, size_t max_voxels, size_t *densest)
{
    if (densest) *densest = in->n;
    if (in->n <= max_voxels) return 0;
    int32_t lo[3], hi[3];
    for (int d = 0; d < 3; d++) lo[d] = hi[d] = in->n ? in->coords[d] : 0;
    for (size_t i = 0; i < in->n; i++)
        for (int d = 0; d < 3; d++) {
            int32_t v = in->coords[3 * i + d];
            if (v < lo[d]) lo[d] = v;
            if (v > hi[d]) hi[d] = v;
        }
    long extent = 1;
    for (int d = 0; d < 3; d++)
        if ((long)hi[d] - lo[d] + 1 > extent) extent = (long)hi[d] - lo[d] + 1;
    long reach = sv_snc_encoder_reach(a), tile = SV_SNC_MIN_TILE;
    size_t est = in->n;
    while (tile < extent) tile *= 2;
    /* halving the tile from the whole grid down: the densest tile's voxels (counted
     * exactly) times the share its halo adds to a surface ((t + 2 reach)^2 / t^2) */
    for (tile /= 2; tile >= SV_SNC_MIN_TILE; tile /= 2) {
        keyed *k = sort_by_tile(in, (int32_t)tile);
        if (!k) return -1;
        size_t best = 0;
        for (size_t i = 0, j; i < in->n; i = j) {
            for (j = i; j < in->n && k[j].key == k[i].key; j++) {}
            if (j - i > best) best = j - i;
        }
        free(k);
        double grow = (double)(tile + 2 * reach) / (double)tile;
        est = (size_t)((double)best * grow * grow);
        if (densest) *densest = est;
        if (est <= max_voxels) return tile;
    }
    return sv_fail("the encoder needs room for about %zu voxels even in tiles of %d (their halo included), %zu allowed",
                   est, SV_SNC_MIN_TILE, max_voxels);
}

/* The array p of *cap elements of size bytes grown (doubling) to hold at least need: the
 * new pointer, or NULL with an error recorded (p then stays valid and unchanged). */
static void *reserve(void *p, size_t *cap, size_t need, size_t size)
{
    if (need <= *cap) return p;
    size_t nc = *cap ? *cap : 1024;
    while (nc < need) nc *= 2;
    void *q = realloc(p, nc * size);
    if (!q) return sv_fail("out of memory for %zu voxels", nc), NULL;
    *cap = nc;
    return q;
}

/* Appends the voxels keep[0..n) of t (coordinates and features) to out (capacity *cap). */
static int append(sv_sparse *out, size_t *cap, const sv_sparse *t, const size_t *keep, size_t n)
{
    size_t ccap = *cap, fcap = *cap;
    int32_t *c = reserve(out->coords, &ccap, out->n + n, 3 * sizeof *c);
    if (!c) return -1;
    out->coords = c;
    float *f = reserve(out->feats, &fcap, out->n + n, (size_t)t->c * sizeof *f);
    if (!f) return -1;
    out->feats = f, *cap = fcap;
    for (size_t i = 0; i < n; i++) {
        memcpy(out->coords + 3 * (out->n + i), t->coords + 3 * keep[i], 3 * sizeof *t->coords);
        memcpy(out->feats + (size_t)t->c * (out->n + i), t->feats + (size_t)t->c * keep[i], (size_t)t->c * sizeof *t->feats);
    }
    out->n += n;
    return 0;
}

static int size_cmp(const void *a, const void *b)
{
    size_t x = *(const size_t *)a, y = *(const size_t *)b;
    return x < y ? -1 : x > y;
}

/* dst = the voxels rows[0..nr) of src (any channels), in src's order (rows sorted). */
static int take_rows(const sv_sparse *src, size_t *rows, size_t nr, sv_sparse *dst)
{
    qsort(rows, nr, sizeof *rows, size_cmp);
    if (sv_sparse_alloc(dst, nr, src->c)) return -1;
    const size_t c = (size_t)src->c;
    for (size_t r = 0; r < nr; r++) {
        memcpy(dst->coords + 3 * r, src->coords + 3 * rows[r], 3 * sizeof *dst->coords);
        memcpy(dst->feats + c * r, src->feats + c * rows[r], c * sizeof *dst->feats);
    }
    return 0;
}

/* Appends to out (capacity *cap) the voxels of t (at stride 2^shift) inside tile tc of
 * tile finest voxels; *keep (capacity *kcap) is the scratch index list. */
static int append_own(sv_sparse *out, size_t *cap, const sv_sparse *t, int shift, int32_t tile, const int32_t tc[3],
                      size_t **keep, size_t *kcap)
{
    size_t *k2 = reserve(*keep, kcap, t->n, sizeof **keep);
    if (!k2) return -1;
    *keep = k2;
    size_t nk = 0;
    for (size_t q = 0; q < t->n; q++) {
        const int32_t *c = t->coords + 3 * q;
        int in_tile = 1;
        for (int d = 0; d < 3; d++) in_tile &= floor_div(c[d] * (1 << shift), tile) == tc[d];
        if (in_tile) k2[nk++] = q;
    }
    if (append(out, cap, t, k2, nk)) return -1;
    out->c = t->c;
    return 0;
}

/* Adds to counts[1..stages-1] the voxels of every finer level over the n coordinates c
 * (one tile's own: their cells at every stride up to the tile's alignment are its own). */
static int add_level_counts(const int32_t *c, size_t n, int stages, size_t *counts)
{
    int32_t *cur = (int32_t *)c, *next = NULL, *map = NULL;
    size_t cn = n;
    int rc = 0;
    for (int s = 1; s < stages && !rc; s++) {
        size_t nn = 0;
        rc = sv_down_map(cur, cn, &next, &nn, &map);
        free(map), map = NULL;
        if (cur != c) free(cur);
        cur = next, cn = nn, next = NULL;
        if (!rc) counts[s] += nn;
    }
    if (cur != c) free(cur);
    return rc;
}

int sv_snc_encode_tiled(const sv_nn_backend *be, const sv_snc_model *m, const sv_sparse *input, long tile,
                        sv_sparse *y, size_t *counts, int *ntiles)
{
    memset(y, 0, sizeof *y);
    if (ntiles) *ntiles = 1;
    if (tile <= 0) return sv_snc_encode(be, m, input, y, counts);
    if (!m || !input || input->n == 0 || input->c != 1)
        return sv_fail("encode: the input needs at least one voxel of 1 channel");
    if (check_tile(&m->arch, tile)) return -1;
    const int S = m->arch.stages;
    const int32_t t = (int32_t)tile, reach = sv_snc_encoder_reach(&m->arch);
    const int32_t span = (reach + t - 1) / t; /* neighbour tiles the halo reaches into */
    keyed *k = sort_by_tile(input, t);
    size_t *rows = NULL, *keep = NULL; /* one tile's (grown as needed: memory is the point) */
    int32_t *own = NULL;
    sv_sparse sub = {0}, ty = {0};
    size_t cap = 0, kcap = 0, rcap = 0, ocap = 0;
    int rc = -1, tiles = 0;
    if (!k) goto done;
    for (int s = 0; s < S; s++) counts[s] = 0;
    counts[0] = input->n;
    for (size_t i = 0, j; i < input->n; i = j) {
        for (j = i; j < input->n && k[j].key == k[i].key; j++) {}
        const int32_t *c0 = input->coords + 3 * k[i].idx;
        int32_t tc[3] = {floor_div(c0[0], t), floor_div(c0[1], t), floor_div(c0[2], t)};
        int64_t lo[3], hi[3]; /* the tile's box with its halo, half-open */
        for (int d = 0; d < 3; d++) lo[d] = (int64_t)tc[d] * t - reach, hi[d] = ((int64_t)tc[d] + 1) * t + reach;
        size_t nr = 0;
        for (int32_t dx = -span; dx <= span; dx++)
            for (int32_t dy = -span; dy <= span; dy++)
                for (int32_t dz = -span; dz <= span; dz++) {
                    int64_t key = tile_key(tc[0] + dx, tc[1] + dy, tc[2] + dz);
                    for (size_t q = lower_bound(k, input->n, key); q < input->n && k[q].key == key; q++) {
                        const int32_t *c = input->coords + 3 * k[q].idx;
                        if (!(c[0] >= lo[0] && c[0] < hi[0] && c[1] >= lo[1] && c[1] < hi[1] && c[2] >= lo[2] &&
                              c[2] < hi[2]))
                            continue;
                        size_t *r2 = reserve(rows, &rcap, nr + 1, sizeof *rows);
                        if (!r2) goto done;
                        rows = r2, rows[nr++] = k[q].idx;
                    }
                }
        size_t tcounts[SV_SNC_MAX_STAGES + 1];
        if (take_rows(input, rows, nr, &sub) || sv_snc_encode(be, m, &sub, &ty, tcounts)) goto done;
        sv_sparse_free(&sub);
        if (append_own(y, &cap, &ty, S, t, tc, &keep, &kcap)) goto done;
        sv_sparse_free(&ty);
        int32_t *o2 = reserve(own, &ocap, j - i, 3 * sizeof *own);
        if (!o2) goto done;
        own = o2;
        for (size_t q = i; q < j; q++) memcpy(own + 3 * (q - i), input->coords + 3 * k[q].idx, 3 * sizeof *own);
        if (add_level_counts(own, j - i, S, counts)) goto done;
        tiles++;
    }
    if (sv_sparse_sort(y)) goto done;
    if (ntiles) *ntiles = tiles;
    rc = 0;
done:
    free(k), free(rows), free(own), free(keep);
    sv_sparse_free(&sub), sv_sparse_free(&ty);
    if (rc) sv_sparse_free(y);
    return rc;
}

int sv_snc_decoder_halo(const sv_snc_arch *a)
{
    /* the decoder's Blocks mirror the encoder's (one per stride); its completion reaches
     * a cube's corners and their parents a few rounds on: one latent cell more */
    return sv_snc_encoder_reach(a) + (1 << a->stages);
}

static int check_halo(const sv_snc_arch *a, int halo)
{
    if (halo < 0 || halo > (1 << 16) || halo % (1 << a->stages))
        return sv_fail("decoder halo %d: not a multiple of the latent stride %d in 0..65536", halo, 1 << a->stages);
    return 0;
}

/* The tiles (keys in ascending order, their first voxel in k) of voxels sorted by tile:
 * *nt of them in *first (malloc'd; NULL on failure). */
static size_t *tile_starts(const keyed *k, size_t n, size_t *nt)
{
    size_t *first = malloc((n ? n : 1) * sizeof *first), m = 0;
    if (!first) return sv_fail("out of memory for %zu tiles", n), NULL;
    for (size_t i = 0; i < n; i++)
        if (i == 0 || k[i].key != k[i - 1].key) first[m++] = i;
    *nt = m;
    return first;
}

/* The tile of key (inverse of tile_key). */
static void key_tile(int64_t key, int32_t tc[3])
{
    const int64_t mask = ((int64_t)1 << 21) - 1;
    tc[0] = (int32_t)((key >> 42) & mask) - (1 << 20);
    tc[1] = (int32_t)((key >> 21) & mask) - (1 << 20);
    tc[2] = (int32_t)(key & mask) - (1 << 20);
}

/* Calls each(user, idx) for every voxel of c (stride 2^shift, sorted by tile of t finest
 * voxels in k) whose finest position lies in tile tc widened by halo. Returns the count. */
static size_t in_box(const int32_t *c, const keyed *k, size_t n, int shift, int32_t t, const int32_t tc[3],
                     int32_t halo, size_t *rows)
{
    const int32_t span = (halo + t - 1) / t;
    int64_t lo[3], hi[3];
    for (int d = 0; d < 3; d++) lo[d] = (int64_t)tc[d] * t - halo, hi[d] = ((int64_t)tc[d] + 1) * t + halo;
    size_t m = 0;
    for (int32_t dx = -span; dx <= span; dx++)
        for (int32_t dy = -span; dy <= span; dy++)
            for (int32_t dz = -span; dz <= span; dz++) {
                int64_t key = tile_key(tc[0] + dx, tc[1] + dy, tc[2] + dz);
                for (size_t q = lower_bound(k, n, key); q < n && k[q].key == key; q++) {
                    const int32_t *p = c + 3 * k[q].idx;
                    int in = 1;
                    for (int d = 0; d < 3; d++) {
                        int64_t f = (int64_t)p[d] << shift;
                        in &= f >= lo[d] && f < hi[d];
                    }
                    if (in) {
                        if (rows) rows[m] = k[q].idx;
                        m++;
                    }
                }
            }
    return m;
}

/* The voxels of c (n, at stride 2^shift) sorted by the tile of their finest position. */
static keyed *sort_level_by_tile(const int32_t *c, size_t n, int shift, int32_t t)
{
    keyed *k = malloc((n ? n : 1) * sizeof *k);
    if (!k) return sv_fail("out of memory for %zu voxels", n), NULL;
    for (size_t i = 0; i < n; i++) {
        const int32_t *p = c + 3 * i;
        k[i].key = tile_key((int32_t)(((int64_t)p[0] << shift) / t), (int32_t)(((int64_t)p[1] << shift) / t),
                            (int32_t)(((int64_t)p[2] << shift) / t)),
        k[i].idx = i;
    }
    qsort(k, n, sizeof *k, keyed_cmp);
    return k;
}

int sv_snc_tile_counts(const int32_t *ijk, size_t n, const sv_snc_arch *a, long tile, int halo, size_t **counts,
                       size_t *ntiles)
{
    *counts = NULL, *ntiles = 0;
    if (check_tile(a, tile) || check_halo(a, halo)) return -1;
    const int S = a->stages;
    const int32_t t = (int32_t)tile;
    /* a dense grid of tiles over the band's extent (at most (2048 / 64 + 1)^3 for the
     * largest K): present tiles get their rank in ascending (x, y, z), and every voxel of
     * every level adds to the 1-8 widened boxes around it, O(voxels) (a sort of the band's
     * 12.6M voxels took 4 s a tile size at K = 1024) */
    int64_t dims[3] = {1, 1, 1};
    for (size_t i = 0; i < 3 * n; i++) {
        if (ijk[i] < 0) return sv_fail("tile counts: negative coordinate %d", ijk[i]);
        if ((int64_t)ijk[i] / t + 1 > dims[i % 3]) dims[i % 3] = (int64_t)ijk[i] / t + 1;
    }
    if (dims[0] * dims[1] * dims[2] > ((int64_t)1 << 27)) return sv_fail("tile counts: %ld-voxel tiles over too large a grid", tile);
    const size_t cells = (size_t)(dims[0] * dims[1] * dims[2]);
    int64_t *rank = malloc(cells * sizeof *rank);
    int32_t *lv[SV_SNC_MAX_STAGES + 1] = {0};
    size_t ln[SV_SNC_MAX_STAGES + 1] = {0}, *out = NULL, nt = 0;
    int rc = -1;
    if (!rank) { sv_fail("out of memory for %zu tiles", cells); goto done; }
    for (size_t c = 0; c < cells; c++) rank[c] = -1;
#define CELL(x, y, z) (((size_t)(x) * (size_t)dims[1] + (size_t)(y)) * (size_t)dims[2] + (size_t)(z))
    for (size_t i = 0; i < n; i++) rank[CELL(ijk[3 * i] / t, ijk[3 * i + 1] / t, ijk[3 * i + 2] / t)] = 0;
    for (size_t c = 0; c < cells; c++) /* the cells run in (x, y, z) order: the tiles' order */
        if (rank[c] >= 0) rank[c] = (int64_t)nt++;
    lv[0] = (int32_t *)ijk, ln[0] = n;
    for (int l = 1; l < S; l++) {
        int32_t *map = NULL;
        int r = sv_down_map(lv[l - 1], ln[l - 1], &lv[l], &ln[l], &map);
        free(map);
        if (r) goto done;
    }
    out = calloc((nt ? nt : 1) * (size_t)S, sizeof *out);
    if (!out) { sv_fail("out of memory for %zu tiles", nt); goto done; }
    for (int l = 0; l < S; l++)
        for (size_t i = 0; i < ln[l]; i++) {
            int64_t lo[3], hi[3];
            for (int d = 0; d < 3; d++) { /* the tiles whose widened box holds the voxel's finest position */
                int64_t p = (int64_t)lv[l][3 * i + d] << l;
                lo[d] = floor_div((int32_t)(p - halo), t), hi[d] = floor_div((int32_t)(p + halo), t);
                if (lo[d] < 0) lo[d] = 0;
                if (hi[d] > dims[d] - 1) hi[d] = dims[d] - 1;
            }
            for (int64_t x = lo[0]; x <= hi[0]; x++)
                for (int64_t y = lo[1]; y <= hi[1]; y++)
                    for (int64_t z = lo[2]; z <= hi[2]; z++) {
                        int64_t r = rank[CELL(x, y, z)];
                        if (r >= 0) out[(size_t)r * (size_t)S + (size_t)l]++;
                    }
        }
#undef CELL
    *counts = out, *ntiles = nt, out = NULL;
    rc = 0;
done:
    for (int l = 1; l < S; l++) free(lv[l]);
    free(rank), free(out);
    return rc;
}

int sv_snc_decode_tiles(const sv_sparse *y_hat, const sv_snc_arch *a, long tile, int halo, size_t *ntiles,
                        size_t *densest)
{
    *ntiles = 0;
    if (densest) *densest = 0;
    if (check_tile(a, tile) || check_halo(a, halo)) return -1;
    const int S = a->stages;
    const int32_t t = (int32_t)tile;
    keyed *k = sort_level_by_tile(y_hat->coords, y_hat->n, S, t);
    size_t nt = 0, *first = k ? tile_starts(k, y_hat->n, &nt) : NULL;
    if (!first) return free(k), -1;
    for (size_t i = 0; densest && i < nt; i++) {
        int32_t tc[3];
        key_tile(k[first[i]].key, tc);
        size_t m = in_box(y_hat->coords, k, y_hat->n, S, t, tc, halo, NULL);
        if (m > *densest) *densest = m;
    }
    free(k), free(first);
    *ntiles = nt;
    return 0;
}

/* Whether finest voxel c lies within one voxel of a face between tiles of t. */
static int at_face(const int32_t *c, int32_t t)
{
    for (int d = 0; d < 3; d++) {
        int32_t r = c[d] % t;
        if (r == 0 || r == t - 1) return 1;
    }
    return 0;
}

/* The closing (sv_snc_close) of the cubes that straddle tile faces, which no tile sees
 * whole: run on the voxels within one voxel of a face (a cube that straddles one has all
 * 8 corners there; every other cube has a corner away from the faces), keeping the
 * corners it adds there. t_hat in canonical order, and so it stays. */
static int close_faces(sv_sparse *t_hat, int32_t t)
{
    size_t nf = 0;
    for (size_t i = 0; i < t_hat->n; i++) nf += at_face(t_hat->coords + 3 * i, t);
    sv_sparse f = {0}, merged = {0};
    if (sv_sparse_alloc(&f, nf, 1)) return -1;
    for (size_t i = 0, j = 0; i < t_hat->n; i++)
        if (at_face(t_hat->coords + 3 * i, t)) {
            memcpy(f.coords + 3 * j, t_hat->coords + 3 * i, 3 * sizeof *f.coords);
            f.feats[j++] = t_hat->feats[i];
        }
    long added = sv_snc_close(&f);
    int rc = added < 0 ? -1 : 0;
    size_t keep = 0;
    for (size_t i = 0; !rc && i < f.n; i++) keep += at_face(f.coords + 3 * i, t);
    if (!rc && added > 0 && keep > nf) { /* merge the kept new corners in (both sides canonical) */
        rc = sv_sparse_alloc(&merged, t_hat->n + keep - nf, 1);
        size_t a = 0, b = 0, o = 0;
        while (!rc && (a < t_hat->n || b < f.n)) {
            if (b < f.n && !at_face(f.coords + 3 * b, t)) { b++; continue; }
            int take_a = b >= f.n || (a < t_hat->n && sv_coord_cmp(t_hat->coords + 3 * a, f.coords + 3 * b) <= 0);
            if (take_a) {
                if (b < f.n && !sv_coord_cmp(t_hat->coords + 3 * a, f.coords + 3 * b)) b++; /* a face voxel: both */
                memcpy(merged.coords + 3 * o, t_hat->coords + 3 * a, 3 * sizeof *merged.coords);
                merged.feats[o++] = t_hat->feats[a++];
            } else {
                memcpy(merged.coords + 3 * o, f.coords + 3 * b, 3 * sizeof *merged.coords);
                merged.feats[o++] = f.feats[b++];
            }
        }
        if (!rc && o != merged.n) rc = sv_fail("decode: the tile faces' closing merged %zu of %zu voxels", o, merged.n);
        if (!rc) sv_sparse_free(t_hat), *t_hat = merged, merged = (sv_sparse){0};
    }
    sv_sparse_free(&f), sv_sparse_free(&merged);
    return rc;
}

int sv_snc_decode_tiled(const sv_nn_backend *be, const sv_snc_model *m, const sv_sparse *y_hat, long tile, int halo,
                        const size_t *counts, size_t ntiles, unsigned flags, sv_sparse *t_hat)
{
    memset(t_hat, 0, sizeof *t_hat);
    if (!m || !y_hat || y_hat->n == 0 || y_hat->c != m->arch.width)
        return sv_fail("decode: the latents need at least one voxel of %d channels", m ? m->arch.width : 0);
    if (check_tile(&m->arch, tile) || check_halo(&m->arch, halo)) return -1;
    const int S = m->arch.stages;
    const int32_t t = (int32_t)tile;
    keyed *k = sort_level_by_tile(y_hat->coords, y_hat->n, S, t);
    size_t nt = 0, *first = k ? tile_starts(k, y_hat->n, &nt) : NULL, *rows = NULL, *keep = NULL;
    sv_sparse sub = {0}, tt = {0};
    size_t cap = 0, kcap = 0;
    int rc = -1;
    if (!first) goto done;
    if (nt != ntiles) {
        sv_fail("decode: %zu tiles hold latents, the file has counts for %zu (corrupt file)", nt, ntiles);
        goto done;
    }
    rows = malloc(y_hat->n * sizeof *rows);
    if (!rows) { sv_fail("out of memory for %zu latents", y_hat->n); goto done; }
    for (size_t i = 0; i < nt; i++) {
        int32_t tc[3];
        key_tile(k[first[i]].key, tc);
        size_t nr = in_box(y_hat->coords, k, y_hat->n, S, t, tc, halo, rows);
        if (take_rows(y_hat, rows, nr, &sub) || /* canonical, as y_hat */
            sv_snc_decode(be, m, &sub, counts + i * (size_t)S, flags, &tt, NULL))
            goto done;
        sv_sparse_free(&sub);
        if (append_own(t_hat, &cap, &tt, 0, t, tc, &keep, &kcap)) goto done;
        sv_sparse_free(&tt);
    }
    if (sv_sparse_sort(t_hat) || ((flags & SV_SNC_CLOSE) && t_hat->n && close_faces(t_hat, t))) goto done;
    rc = 0;
done:
    free(k), free(first), free(rows), free(keep);
    sv_sparse_free(&sub), sv_sparse_free(&tt);
    if (rc) sv_sparse_free(t_hat);
    return rc;
}
