#include "sparse.h"

#include <stdlib.h>
#include <string.h>

#include "error.h"
#include "parallel.h"

int sv_sparse_alloc(sv_sparse *t, size_t n, int c)
{
    memset(t, 0, sizeof *t);
    size_t nc = n ? n : 1;
    t->coords = malloc(nc * 3 * sizeof *t->coords);
    t->feats = malloc(nc * (size_t)(c > 0 ? c : 1) * sizeof *t->feats);
    if (!t->coords || !t->feats) {
        sv_sparse_free(t);
        return sv_fail("out of memory for a sparse tensor of %zu voxels", n);
    }
    t->n = n;
    t->c = c;
    return 0;
}

void sv_sparse_free(sv_sparse *t)
{
    free(t->coords);
    free(t->feats);
    memset(t, 0, sizeof *t);
}

int sv_coord_cmp(const int32_t *a, const int32_t *b)
{
    for (int d = 0; d < 3; d++)
        if (a[d] != b[d]) return a[d] < b[d] ? -1 : 1;
    return 0;
}

int sv_coord_qsort_cmp(const void *a, const void *b) { return sv_coord_cmp(a, b); }

static const int32_t *sort_coords; /* qsort has no context argument in C11 */

static int cmp_voxel(const void *pa, const void *pb)
{
    return sv_coord_cmp(sort_coords + 3 * (size_t)*(const uint32_t *)pa, sort_coords + 3 * (size_t)*(const uint32_t *)pb);
}

int sv_sparse_sort(sv_sparse *t)
{
    size_t n = t->n, c = (size_t)t->c;
    if (n > UINT32_MAX) return sv_fail("sparse tensor too large to sort (%zu voxels)", n);
    uint32_t *perm = malloc((n ? n : 1) * sizeof *perm);
    int32_t *nc = malloc((n ? n : 1) * 3 * sizeof *nc);
    float *nf = malloc((n ? n : 1) * (c ? c : 1) * sizeof *nf);
    if (!perm || !nc || !nf) {
        free(perm), free(nc), free(nf);
        return sv_fail("out of memory sorting %zu voxels", n);
    }
    for (size_t i = 0; i < n; i++) perm[i] = (uint32_t)i;
    sort_coords = t->coords;
    qsort(perm, n, sizeof *perm, cmp_voxel);
    sort_coords = NULL;
    for (size_t i = 0; i < n; i++) {
        memcpy(nc + 3 * i, t->coords + 3 * (size_t)perm[i], 3 * sizeof *nc);
        memcpy(nf + c * i, t->feats + c * (size_t)perm[i], c * sizeof *nf);
    }
    free(perm);
    for (size_t i = 1; i < n; i++) {
        if (!memcmp(nc + 3 * (i - 1), nc + 3 * i, 3 * sizeof *nc)) {
            int x = nc[3 * i], y = nc[3 * i + 1], z = nc[3 * i + 2];
            free(nc), free(nf);
            return sv_fail("duplicate voxel (%d, %d, %d) in a sparse tensor", x, y, z);
        }
    }
    free(t->coords);
    free(t->feats);
    t->coords = nc;
    t->feats = nf;
    return 0;
}

/* ---- the hash table: slots hold a voxel index or -1; keys are the coordinates ----
 * (int32 slots, load factor <= 1/2: measured faster than slots holding the keys, whose
 * table is four times larger). */

typedef struct kmap_table {
    const int32_t *coords;
    int32_t *slot;
    size_t mask;
    int32_t *map;
} kmap_table;

static inline size_t hash3(int32_t x, int32_t y, int32_t z)
{
    uint64_t h = (uint64_t)(uint32_t)x * 0x9e3779b97f4a7c15u;
    h ^= (uint64_t)(uint32_t)y * 0xc2b2ae3d27d4eb4fu;
    h ^= (uint64_t)(uint32_t)z * 0x165667b19e3779f9u;
    return (size_t)(h ^ (h >> 29));
}

static inline int32_t lookup(const kmap_table *t, int32_t x, int32_t y, int32_t z)
{
    for (size_t s = hash3(x, y, z) & t->mask;; s = (s + 1) & t->mask) {
        int32_t v = t->slot[s];
        if (v < 0) return -1;
        const int32_t *c = t->coords + 3 * (size_t)v;
        if (c[0] == x && c[1] == y && c[2] == z) return v;
    }
}

static void kmap_range(void *ctx, size_t begin, size_t end, int tid)
{
    (void)tid;
    const kmap_table *t = ctx;
    for (size_t i = begin; i < end; i++) {
        const int32_t *c = t->coords + 3 * i;
        int32_t *m = t->map + SV_KMAP_K * i;
        for (int dx = -1; dx <= 1; dx++)
            for (int dy = -1; dy <= 1; dy++)
                for (int dz = -1; dz <= 1; dz++)
                    *m++ = lookup(t, c[0] + dx, c[1] + dy, c[2] + dz);
    }
}

/* ---- the row-merge map for canonical order ----
 * In canonical order the voxels of one (x, y) row are contiguous and sorted by z, so a
 * voxel's 27 neighbours lie in 9 rows, each found once per row through a hash of rows
 * (not once per voxel and offset), and within a row by a merge walk along z. On a
 * narrow band (rows of a few voxels) this is about 9 hash probes per row instead of 27
 * per voxel, and the walks read memory in order. */

typedef struct row_table {
    const int32_t *coords;
    const uint32_t *start; /* row r holds voxels [start[r], start[r + 1]) */
    size_t nrows;
    int32_t *slot;         /* row index or -1, hashed by (x, y) */
    size_t mask;
    int32_t *map;
} row_table;

static inline int64_t row_find(const row_table *t, int32_t x, int32_t y)
{
    for (size_t s = hash3(x, y, 0) & t->mask;; s = (s + 1) & t->mask) {
        int32_t r = t->slot[s];
        if (r < 0) return -1;
        const int32_t *c = t->coords + 3 * (size_t)t->start[r];
        if (c[0] == x && c[1] == y) return r;
    }
}

static void rows_range(void *ctx, size_t begin, size_t end, int tid)
{
    (void)tid;
    const row_table *t = ctx;
    for (size_t r = begin; r < end; r++) {
        size_t a = t->start[r], b = t->start[r + 1];
        const int32_t *c0 = t->coords + 3 * a;
        for (int dx = -1; dx <= 1; dx++)
            for (int dy = -1; dy <= 1; dy++) {
                int64_t nr = row_find(t, c0[0] + dx, c0[1] + dy);
                size_t p = nr < 0 ? 0 : t->start[nr], pe = nr < 0 ? 0 : t->start[nr + 1];
                int kbase = (dx + 1) * 9 + (dy + 1) * 3;
                for (size_t i = a; i < b; i++) {
                    int32_t z = t->coords[3 * i + 2];
                    int32_t *m = t->map + SV_KMAP_K * i + kbase;
                    while (p < pe && t->coords[3 * p + 2] < z - 1) p++;
                    size_t q = p;
                    for (int dz = -1; dz <= 1; dz++) {
                        if (q < pe && t->coords[3 * q + 2] == z + dz) m[dz + 1] = (int32_t)q++;
                        else m[dz + 1] = -1;
                    }
                }
            }
    }
}

static int is_canonical(const int32_t *c, size_t n)
{
    for (size_t i = 1; i < n; i++) {
        const int32_t *a = c + 3 * (i - 1), *b = c + 3 * i;
        if (a[0] > b[0] || (a[0] == b[0] && (a[1] > b[1] || (a[1] == b[1] && a[2] >= b[2]))))
            return 0;
    }
    return 1;
}

static int kmap_rows(const int32_t *coords, size_t n, int32_t *map)
{
    size_t nrows = 0;
    for (size_t i = 0; i < n; i++)
        nrows += i == 0 || coords[3 * i] != coords[3 * i - 3] || coords[3 * i + 1] != coords[3 * i - 2];
    size_t cap = 16;
    while (cap < 2 * nrows) cap *= 2;
    uint32_t *start = malloc((nrows + 1) * sizeof *start);
    int32_t *slot = malloc(cap * sizeof *slot);
    if (!start || !slot) {
        free(start), free(slot);
        return sv_fail("out of memory for the kernel map of %zu voxels", n);
    }
    memset(slot, 0xff, cap * sizeof *slot);
    row_table t = {coords, start, nrows, slot, cap - 1, map};
    size_t r = 0;
    for (size_t i = 0; i < n; i++) {
        if (i > 0 && coords[3 * i] == coords[3 * i - 3] && coords[3 * i + 1] == coords[3 * i - 2])
            continue;
        start[r] = (uint32_t)i;
        size_t s = hash3(coords[3 * i], coords[3 * i + 1], 0) & t.mask;
        while (slot[s] >= 0) s = (s + 1) & t.mask;
        slot[s] = (int32_t)r++;
    }
    start[nrows] = (uint32_t)n;
    sv_parallel_for(nrows, 1024, 0, rows_range, &t);
    free(start), free(slot);
    return 0;
}

/* Canonical input takes the row-merge path; any other order the voxel hash: inserts
 * serially (linear probing), then looks up in parallel (the table is read-only). */
int sv_kmap_build(const int32_t *coords, size_t n, int32_t *map)
{
    if (n > (size_t)INT32_MAX / 2) return sv_fail("kernel map: too many voxels (%zu)", n);
    if (is_canonical(coords, n)) return kmap_rows(coords, n, map);
    size_t cap = 16;
    while (cap < 2 * n) cap *= 2;
    kmap_table t = {coords, malloc(cap * sizeof(int32_t)), cap - 1, map};
    if (!t.slot) return sv_fail("out of memory for the kernel map of %zu voxels", n);
    memset(t.slot, 0xff, cap * sizeof(int32_t));
    for (size_t i = 0; i < n; i++) {
        const int32_t *c = coords + 3 * i;
        size_t s = hash3(c[0], c[1], c[2]) & t.mask;
        while (t.slot[s] >= 0) s = (s + 1) & t.mask;
        t.slot[s] = (int32_t)i;
    }
    sv_parallel_for(n, 4096, 0, kmap_range, &t);
    free(t.slot);
    return 0;
}

size_t sv_kmap_pairs(const int32_t *map, size_t n)
{
    size_t p = 0;
    for (size_t i = 0; i < n * SV_KMAP_K; i++) p += map[i] >= 0;
    return p;
}

/* ---- Down and Up maps ---- */

static inline int32_t floor_half(int32_t x)
{
    return (int32_t)(x >= 0 ? x / 2 : -(int32_t)(((int64_t)1 - x) / 2));
}

typedef struct down_entry {
    int32_t p[3]; /* parent coordinates */
    int32_t i;    /* input index */
} down_entry;

static int cmp_down(const void *pa, const void *pb)
{
    const down_entry *a = pa, *b = pb;
    for (int d = 0; d < 3; d++)
        if (a->p[d] != b->p[d]) return a->p[d] < b->p[d] ? -1 : 1;
    return 0;
}

int sv_down_map(const int32_t *coords, size_t n, int32_t **out_coords, size_t *out_n,
                int32_t **out_map)
{
    *out_coords = NULL, *out_map = NULL, *out_n = 0;
    if (n > (size_t)INT32_MAX) return sv_fail("down map: too many voxels (%zu)", n);
    down_entry *e = malloc((n ? n : 1) * sizeof *e);
    if (!e) return sv_fail("out of memory for the down map of %zu voxels", n);
    for (size_t i = 0; i < n; i++) {
        for (int d = 0; d < 3; d++) e[i].p[d] = floor_half(coords[3 * i + d]);
        e[i].i = (int32_t)i;
    }
    qsort(e, n, sizeof *e, cmp_down);
    size_t m = 0;
    for (size_t i = 0; i < n; i++) m += i == 0 || cmp_down(e + i - 1, e + i) != 0;
    int32_t *oc = malloc((m ? m : 1) * 3 * sizeof *oc);
    int32_t *om = malloc((m ? m : 1) * SV_DOWN_K * sizeof *om);
    if (!oc || !om) {
        free(e), free(oc), free(om);
        return sv_fail("out of memory for the down map of %zu voxels", n);
    }
    memset(om, 0xff, m * SV_DOWN_K * sizeof *om);
    size_t o = 0;
    for (size_t i = 0; i < n; i++) {
        if (i > 0 && cmp_down(e + i - 1, e + i) != 0) o++;
        memcpy(oc + 3 * o, e[i].p, 3 * sizeof *oc);
        const int32_t *c = coords + 3 * (size_t)e[i].i;
        int off = (c[0] - 2 * e[i].p[0]) | (c[1] - 2 * e[i].p[1]) << 1 | (c[2] - 2 * e[i].p[2]) << 2;
        om[o * SV_DOWN_K + (size_t)off] = e[i].i;
    }
    free(e);
    *out_coords = oc, *out_map = om, *out_n = m;
    return 0;
}

/* Linear time from canonical order: the children of an x slab come as dx = 0 then 1,
 * within those the y runs of the slab as dy = 0 then 1, within those each voxel's
 * dz = 0 and 1 in z order. */
int sv_up_map(const int32_t *coords, size_t n, int32_t *out_coords, int32_t *map)
{
    if (n > (size_t)INT32_MAX / 8) return sv_fail("up map: too many voxels (%zu)", n);
    const int32_t lim = 1 << 30;
    for (size_t i = 0; i < n; i++) {
        const int32_t *c = coords + 3 * i;
        for (int d = 0; d < 3; d++)
            if (c[d] >= lim || c[d] < -lim)
                return sv_fail("up map: coordinate %d out of range", (int)c[d]);
        if (i > 0) {
            const int32_t *p = c - 3;
            if (!(p[0] < c[0] || (p[0] == c[0] && (p[1] < c[1] || (p[1] == c[1] && p[2] < c[2])))))
                return sv_fail("up map: voxels not in canonical order at %zu", i);
        }
    }
    size_t o = 0;
    for (size_t xs = 0; xs < n;) {
        size_t xe = xs;
        while (xe < n && coords[3 * xe] == coords[3 * xs]) xe++;
        for (int dx = 0; dx < 2; dx++)
            for (size_t ys = xs; ys < xe;) {
                size_t ye = ys;
                while (ye < xe && coords[3 * ye + 1] == coords[3 * ys + 1]) ye++;
                for (int dy = 0; dy < 2; dy++)
                    for (size_t i = ys; i < ye; i++)
                        for (int dz = 0; dz < 2; dz++, o++) {
                            out_coords[3 * o] = 2 * coords[3 * i] + dx;
                            out_coords[3 * o + 1] = 2 * coords[3 * i + 1] + dy;
                            out_coords[3 * o + 2] = 2 * coords[3 * i + 2] + dz;
                            map[2 * o] = (int32_t)i;
                            map[2 * o + 1] = dx | dy << 1 | dz << 2;
                        }
                ys = ye;
            }
        xs = xe;
    }
    return 0;
}
