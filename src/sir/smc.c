/* Sparse marching cubes.
 *
 * The case table is derived at first use rather than typed in: for each of the 256
 * corner-sign cases the intersected edges of every cube face are joined into directed
 * segments (an ambiguous face, with diagonal corners inside, always isolates its inside
 * corners, so two cubes sharing a face cut it the same way and the surface has no
 * cracks), the segments are chained into loops and each loop is fanned into triangles.
 *
 * Extraction: one vertex per grid edge whose two endpoint voxels are active and of
 * opposite sign (so neighbouring cubes share it), triangles for every cube with all 8
 * corners active, then unreferenced vertices are dropped. Output order follows the
 * sorted voxel order, so it does not depend on the input order or the thread count. */
#include "smc.h"

#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "error.h"
#include "parallel.h"

/* ---- the case table ---- */

static uint8_t case_tris[256][3 * SV_SMC_MAX_TRIS];
static uint8_t case_ntris[256];
static pthread_once_t table_once = PTHREAD_ONCE_INIT;

void sv_smc_edge_corners(int e, int *c0, int *c1)
{
    int axis = e / 4, u = axis == 0 ? 1 : 0, v = axis == 2 ? 1 : 2;
    *c0 = (e & 1) << u | (e >> 1 & 1) << v;
    *c1 = *c0 | 1 << axis;
}

static int edge_of(int ca, int cb)
{
    int diff = ca ^ cb, axis = diff == 1 ? 0 : (diff == 2 ? 1 : 2);
    int u = axis == 0 ? 1 : 0, v = axis == 2 ? 1 : 2, lo = ca & cb;
    return axis * 4 + (lo >> u & 1) + 2 * (lo >> v & 1);
}

/* 1 if cube edges a and b lie on a common cube face. */
static int share_face(int a, int b)
{
    int a0, a1, b0, b1;
    sv_smc_edge_corners(a, &a0, &a1);
    sv_smc_edge_corners(b, &b0, &b1);
    if (a0 == b0 || a0 == b1 || a1 == b0 || a1 == b1) return 1;
    int d = a0 ^ b0; /* parallel edges one face apart differ in a single corner bit */
    return a / 4 == b / 4 && (d & (d - 1)) == 0;
}

/* The first fan apex whose diagonals never join two vertices on one cube face: such a
 * diagonal would be shared with the neighbouring cube's triangles (a non-manifold edge). */
static int fan_start(const int *loop, int n)
{
    for (int s = 0; s < n; s++) {
        int ok = 1;
        for (int i = 2; i + 1 < n && ok; i++) ok = !share_face(loop[s], loop[(s + i) % n]);
        if (ok) return s;
    }
    return 0;
}

/* Fills the triangles of one case. Segments are directed on each cube face (seen from
 * outside the cube, walking its corners counter-clockwise, a segment runs from the cut
 * where the sign goes inside -> outside to the next cut where it goes back), so the two
 * cubes sharing a face run its segments in opposite directions and the surface is
 * consistently oriented; flip picks which of the two orientations (outward). */
static void build_case(int mask, int flip)
{
    int next[12], seen[12] = {0}, nt = 0;
    for (int e = 0; e < 12; e++) next[e] = -1;
    for (int axis = 0; axis < 3; axis++) {
        int u = axis == 0 ? 1 : 0, v = axis == 2 ? 1 : 2;
        /* q0..q3 turn from u to v: counter-clockwise seen from +axis iff (axis, u, v) is cyclic */
        int ccw_plus = axis != 1;
        for (int side = 0; side < 2; side++) {
            int q[4] = {side << axis, side << axis | 1 << u, side << axis | 1 << u | 1 << v, side << axis | 1 << v};
            if (ccw_plus != side) { /* reverse so q runs counter-clockwise seen from outside */
                int t = q[1];
                q[1] = q[3];
                q[3] = t;
            }
            int in[4];
            for (int i = 0; i < 4; i++) in[i] = mask >> q[i] & 1;
            /* cut i lies on side q[i] -> q[i+1]; leaving: in -> out */
            for (int i = 0; i < 4; i++) {
                if (!(in[i] && !in[(i + 1) % 4])) continue;
                int from = edge_of(q[i], q[(i + 1) % 4]);
                /* the entering cut that closes this run: with an ambiguous face the inside
                 * corners are cut off one by one, so it is the one just before q[i] */
                int j = (i + 3) % 4;
                while (!(!in[j] && in[(j + 1) % 4])) j = (j + 3) % 4;
                next[from] = edge_of(q[j], q[(j + 1) % 4]);
            }
        }
    }
    for (int start = 0; start < 12; start++) {
        if (next[start] < 0 || seen[start]) continue;
        int loop[12], n = 0, cur = start;
        do {
            loop[n++] = cur;
            seen[cur] = 1;
            cur = next[cur];
        } while (cur != start && cur >= 0 && n < 12);
        int s0 = fan_start(loop, n);
        for (int i = 1; i + 1 < n; i++) {
            int a = loop[(s0 + i) % n], b = loop[(s0 + i + 1) % n];
            case_tris[mask][3 * nt] = (uint8_t)loop[s0];
            case_tris[mask][3 * nt + 1] = (uint8_t)(flip ? b : a);
            case_tris[mask][3 * nt + 2] = (uint8_t)(flip ? a : b);
            nt++;
        }
    }
    case_ntris[mask] = (uint8_t)nt;
}

static void build_table(void)
{
    /* Orient by the case with only corner 0 inside: its normal must point away from it. */
    build_case(1, 0);
    int c0, c1;
    double p[3][3];
    for (int i = 0; i < 3; i++) {
        sv_smc_edge_corners(case_tris[1][i], &c0, &c1);
        for (int k = 0; k < 3; k++) p[i][k] = 0.5 * ((c0 >> k & 1) + (c1 >> k & 1));
    }
    double u[3], w[3];
    for (int k = 0; k < 3; k++) {
        u[k] = p[1][k] - p[0][k];
        w[k] = p[2][k] - p[0][k];
    }
    /* away from corner 0 = towards (1, 1, 1) */
    double nsum = (u[1] * w[2] - u[2] * w[1]) + (u[2] * w[0] - u[0] * w[2]) + (u[0] * w[1] - u[1] * w[0]);
    int flip = nsum < 0;
    for (int m = 0; m < 256; m++) build_case(m, flip);
}

int sv_smc_case(int mask, const uint8_t **edges)
{
    pthread_once(&table_once, build_table);
    *edges = case_tris[mask & 255];
    return case_ntris[mask & 255];
}

/* ---- voxels sorted into rows ---- */

/* Voxels are sorted by (i, j, k) (as the VDB reader delivers them; otherwise a radix
 * sort of packed keys makes a sorted copy), so a row of fixed (i, j) is contiguous and
 * ordered by k. The cube at (i, j, k) needs rows (i, j), (i+1, j),
 * (i, j+1) and (i+1, j+1): found once per row through a hash of row keys, then walked
 * with merge cursors, so the corners of every cube come from sequential reads. */

typedef struct {
    uint64_t key; /* (i - lo) << 2b | (j - lo) << b | (k - lo), b bits per axis */
    float value;
} voxel;

typedef struct {
    size_t begin, end; /* voxels of the row in sorted order */
} row;

typedef struct {
    uint64_t key; /* row key + 1; 0 = empty */
    uint32_t row;
} row_slot;

typedef struct {
    size_t n, nrows;
    const int32_t *ijk;  /* sorted voxels: the caller's arrays, or own_* when unsorted */
    const float *val;
    int32_t *own_ijk;
    float *own_val;
    row *rows;
    row_slot *slots;
    uint64_t slot_mask;
    int bits;        /* bits per axis in a key */
    int32_t lo;      /* smallest coordinate on any axis */
    const double *xf;
    uint8_t *axes;   /* bit a: the edge from voxel v along axis a carries a vertex */
    uint8_t *mask;   /* case of the cube at v (all 8 corners active), else 0 */
    uint32_t *vbase; /* first vertex id of voxel v's edges */
    size_t *chunk_tris;
    float *verts;
    uint32_t *faces;
    int emit;
} smc_ctx;

#define ROW_GRAIN 256

static uint64_t mix(uint64_t k)
{
    k ^= k >> 31;
    k *= 0x9e3779b97f4a7c15ull;
    return k ^ k >> 29;
}

static int64_t find_row(const smc_ctx *c, uint64_t rkey)
{
    for (uint64_t p = mix(rkey + 1) & c->slot_mask;; p = (p + 1) & c->slot_mask) {
        if (c->slots[p].key == rkey + 1) return c->slots[p].row;
        if (c->slots[p].key == 0) return -1;
    }
}

#define RADIX_BITS 14 /* two passes sort the keys of grids up to 2^9 voxels per axis */
#define RADIX_MASK ((1 << RADIX_BITS) - 1)

static int radix_sort(voxel *v, size_t n, int keybits)
{
    voxel *tmp = malloc((n ? n : 1) * sizeof *tmp);
    size_t *count = malloc((1 << RADIX_BITS) * sizeof *count);
    if (!tmp || !count) {
        free(tmp);
        free(count);
        return sv_fail("out of memory sorting %zu voxels", n);
    }
    voxel *src = v, *dst = tmp;
    for (int shift = 0; shift < keybits; shift += RADIX_BITS) {
        memset(count, 0, (1 << RADIX_BITS) * sizeof *count);
        for (size_t i = 0; i < n; i++) count[src[i].key >> shift & RADIX_MASK]++;
        size_t sum = 0;
        for (int d = 0; d <= RADIX_MASK; d++) {
            size_t t = count[d];
            count[d] = sum;
            sum += t;
        }
        for (size_t i = 0; i < n; i++) dst[count[src[i].key >> shift & RADIX_MASK]++] = src[i];
        voxel *t = src;
        src = dst;
        dst = t;
    }
    if (src != v) memcpy(v, src, n * sizeof *v);
    free(tmp);
    free(count);
    return 0;
}

static int is_in(float v) { return v < 0; }

/* Advances cursor *p over row r to the first voxel with k >= k0; its index or -1. */
static int64_t seek(const smc_ctx *c, const row *r, size_t *p, int32_t k0)
{
    if (!r) return -1;
    while (*p < r->end && c->ijk[3 * *p + 2] < k0) (*p)++;
    return *p < r->end && c->ijk[3 * *p + 2] == k0 ? (int64_t)*p : -1;
}

static uint64_t row_key(const smc_ctx *c, int32_t i, int32_t j)
{
    return (uint64_t)(i - c->lo) << c->bits | (uint64_t)(j - c->lo);
}

/* Set bits of a 3-bit edge mask, from a packed table: __builtin_popcount is a libgcc call
 * in the portable build (no -mpopcnt). */
static inline uint32_t bits3(unsigned a) { return 0xE994u >> (2 * (a & 7)) & 3; }

static uint32_t edge_vertex(const smc_ctx *c, int64_t v, int axis)
{
    return c->vbase[v] + bits3(c->axes[v] & ((1u << axis) - 1));
}

/* Pass over rows [begin, end): first (emit = 0) classify edges and cubes and count
 * triangles per chunk; then (emit = 1) place vertices and write triangles. */
static void smc_rows(void *ctx, size_t begin, size_t end, int tid)
{
    (void)tid;
    smc_ctx *c = ctx;
    const int32_t top = c->lo + (int32_t)((1u << c->bits) - 1); /* largest coordinate a key holds */
    size_t chunk = begin / ROW_GRAIN, ntri = 0;
    uint32_t *out = c->emit ? c->faces + 3 * c->chunk_tris[chunk] : NULL;
    for (size_t r = begin; r < end; r++) {
        const row *r0 = &c->rows[r];
        int32_t ri = c->ijk[3 * r0->begin], rj = c->ijk[3 * r0->begin + 1];
        /* the other three rows: +i (corner bit 0), +j (bit 1), +i+j */
        const row *nb[4] = {r0, NULL, NULL, NULL};
        for (int q = 1; q < 4; q++) {
            int32_t i2 = ri + (q & 1), j2 = rj + (q >> 1);
            if (i2 > top || j2 > top) continue;
            int64_t x = find_row(c, row_key(c, i2, j2));
            nb[q] = x >= 0 ? &c->rows[x] : NULL;
        }
        size_t cur[4] = {r0->begin, nb[1] ? nb[1]->begin : 0, nb[2] ? nb[2]->begin : 0, nb[3] ? nb[3]->begin : 0};
        for (size_t v = r0->begin; v < r0->end; v++) {
            int32_t k = c->ijk[3 * v + 2];
            int64_t corner[8];
            for (int q = 0; q < 4; q++) {
                /* corners q (this k) and q + 4 (k + 1) of row q */
                corner[q] = q == 0 ? (int64_t)v : seek(c, nb[q], &cur[q], k);
                size_t p = corner[q] >= 0 ? (size_t)corner[q] + 1 : cur[q];
                corner[q + 4] = nb[q] && p < nb[q]->end && c->ijk[3 * p + 2] == k + 1 ? (int64_t)p : -1;
            }
            float v0 = c->val[v];
            if (!c->emit) {
                /* edges from v along +i, +j, +k lead to corners 1, 2, 4 */
                uint8_t a = 0;
                for (int axis = 0; axis < 3; axis++) {
                    int64_t w = corner[1 << axis];
                    if (w >= 0 && is_in(v0) != is_in(c->val[w])) a |= (uint8_t)(1 << axis);
                }
                c->axes[v] = a;
                int m = 0, complete = 1;
                for (int q = 0; q < 8; q++) {
                    if (corner[q] < 0) {
                        complete = 0;
                        break;
                    }
                    m |= is_in(c->val[corner[q]]) << q;
                }
                c->mask[v] = complete ? (uint8_t)m : 0;
                const uint8_t *tri;
                ntri += complete ? (size_t)sv_smc_case(m, &tri) : 0;
                continue;
            }
            if (c->axes[v]) {
                double p[3] = {ri, rj, k};
                uint32_t vid = c->vbase[v];
                for (int axis = 0; axis < 3; axis++) {
                    if (!(c->axes[v] >> axis & 1)) continue;
                    double w0 = v0, w1 = c->val[corner[1 << axis]], q[3] = {p[0], p[1], p[2]};
                    q[axis] += w0 / (w0 - w1);
                    const double *M = c->xf;
                    for (int d = 0; d < 3; d++)
                        c->verts[3 * (size_t)vid + d] =
                            (float)(M[4 * d] * q[0] + M[4 * d + 1] * q[1] + M[4 * d + 2] * q[2] + M[4 * d + 3]);
                    vid++;
                }
            }
            if (c->mask[v]) {
                const uint8_t *tri;
                int nt = sv_smc_case(c->mask[v], &tri);
                for (int e = 0; e < 3 * nt; e++) {
                    int c0, c1;
                    sv_smc_edge_corners(tri[e], &c0, &c1);
                    *out++ = edge_vertex(c, corner[c0], tri[e] / 4);
                }
            }
        }
    }
    if (!c->emit) c->chunk_tris[chunk] = ntri;
}

/* Makes sorted copies of unsorted voxels (radix sort of packed keys). */
static int sort_voxels(smc_ctx *c, size_t n, const int32_t *ijk, const float *value)
{
    int b = c->bits;
    voxel *vox = malloc(n * sizeof *vox);
    c->own_ijk = malloc(3 * n * sizeof *c->own_ijk);
    c->own_val = malloc(n * sizeof *c->own_val);
    if (!vox || !c->own_ijk || !c->own_val) {
        free(vox);
        return sv_fail("out of memory sorting %zu voxels", n);
    }
    for (size_t i = 0; i < n; i++) {
        const int32_t *p = ijk + 3 * i;
        vox[i].key = (uint64_t)(p[0] - c->lo) << 2 * b | (uint64_t)(p[1] - c->lo) << b | (uint64_t)(p[2] - c->lo);
        vox[i].value = value[i];
    }
    if (radix_sort(vox, n, 3 * b)) {
        free(vox);
        return -1;
    }
    uint64_t mask = (1ull << b) - 1;
    for (size_t i = 0; i < n; i++) {
        c->own_ijk[3 * i] = (int32_t)(vox[i].key >> 2 * b) + c->lo;
        c->own_ijk[3 * i + 1] = (int32_t)(vox[i].key >> b & mask) + c->lo;
        c->own_ijk[3 * i + 2] = (int32_t)(vox[i].key & mask) + c->lo;
        c->own_val[i] = vox[i].value;
    }
    free(vox);
    c->ijk = c->own_ijk;
    c->val = c->own_val;
    return 0;
}

static int before(const int32_t *a, const int32_t *b)
{
    return a[0] != b[0] ? a[0] < b[0] : a[1] != b[1] ? a[1] < b[1] : a[2] < b[2];
}

/* Sorts the voxels if needed, splits them into rows and hashes the rows. */
static int build_rows(smc_ctx *c, size_t n, const int32_t *ijk, const float *value)
{
    int32_t lo = INT32_MAX, hi = INT32_MIN;
    for (size_t i = 0; i < 3 * n; i++) {
        if (ijk[i] < lo) lo = ijk[i];
        if (ijk[i] > hi) hi = ijk[i];
    }
    uint64_t range = (uint64_t)((int64_t)hi - lo) + 2; /* + 1 so k + 1 still fits */
    int b = 1;
    while ((1ull << b) < range) b++;
    if (3 * b > 63) return sv_fail("voxel coordinates span too large a range (%lld)", (long long)range);
    c->bits = b;
    c->lo = lo;
    c->ijk = ijk;
    c->val = value;
    int sorted = 1;
    for (size_t i = 1; i < n && sorted; i++) sorted = before(ijk + 3 * (i - 1), ijk + 3 * i);
    if (!sorted) {
        if (sort_voxels(c, n, ijk, value)) return -1;
        for (size_t i = 1; i < n; i++)
            if (!before(c->ijk + 3 * (i - 1), c->ijk + 3 * i)) return sv_fail("voxel listed twice");
    }
    size_t nrows = 0;
    for (size_t i = 0; i < n; i++) nrows += i == 0 || memcmp(c->ijk + 3 * i, c->ijk + 3 * (i - 1), 8) != 0;
    uint64_t cap = 64;
    while (cap < 2 * (uint64_t)nrows) cap *= 2;
    c->rows = malloc(nrows * sizeof *c->rows);
    c->slots = calloc(cap, sizeof *c->slots);
    if (!c->rows || !c->slots) return sv_fail("out of memory for %zu voxel rows", nrows);
    c->slot_mask = cap - 1;
    c->nrows = 0;
    for (size_t i = 0; i < n; i++) {
        if (i > 0 && memcmp(c->ijk + 3 * i, c->ijk + 3 * (i - 1), 8) == 0) continue;
        if (c->nrows) c->rows[c->nrows - 1].end = i;
        c->rows[c->nrows].begin = i;
        uint64_t rkey = row_key(c, c->ijk[3 * i], c->ijk[3 * i + 1]), p = mix(rkey + 1) & c->slot_mask;
        while (c->slots[p].key) p = (p + 1) & c->slot_mask;
        c->slots[p].key = rkey + 1;
        c->slots[p].row = (uint32_t)c->nrows++;
    }
    c->rows[c->nrows - 1].end = n;
    return 0;
}

int sv_smc(size_t n, const int32_t *ijk, const float *value, const double xform[12], int threads,
           sv_mesh *out)
{
    memset(out, 0, sizeof *out);
    if (n == 0) return sv_mesh_alloc(out, 0, 0);
    if (n > UINT32_MAX / 4) return sv_fail("too many voxels for marching cubes (%zu)", n);
    smc_ctx c;
    memset(&c, 0, sizeof c);
    c.n = n;
    c.xf = xform;
    uint32_t *remap = NULL;
    int rc = -1;
    if (build_rows(&c, n, ijk, value)) goto done;
    size_t nchunks = (c.nrows + ROW_GRAIN - 1) / ROW_GRAIN;
    c.axes = malloc(n);
    c.mask = malloc(n);
    c.vbase = malloc(n * sizeof *c.vbase);
    c.chunk_tris = malloc(nchunks * sizeof *c.chunk_tris);
    if (!c.axes || !c.mask || !c.vbase || !c.chunk_tris) {
        sv_fail("out of memory for marching cubes over %zu voxels", n);
        goto done;
    }
    sv_parallel_for(c.nrows, ROW_GRAIN, threads, smc_rows, &c);
    size_t nv = 0, nf = 0;
    for (size_t v = 0; v < n; v++) {
        c.vbase[v] = (uint32_t)nv;
        nv += bits3(c.axes[v]);
    }
    for (size_t k = 0; k < nchunks; k++) {
        size_t t = c.chunk_tris[k];
        c.chunk_tris[k] = nf;
        nf += t;
    }
    if (nv > UINT32_MAX || sv_mesh_alloc(out, nv, nf)) goto done;
    c.verts = out->verts;
    c.faces = out->faces;
    c.emit = 1;
    sv_parallel_for(c.nrows, ROW_GRAIN, threads, smc_rows, &c);

    /* Drop vertices no triangle uses (sign changes at the band's edge). */
    remap = malloc((nv ? nv : 1) * sizeof *remap);
    if (!remap) {
        sv_fail("out of memory");
        goto done;
    }
    memset(remap, 0xff, (nv ? nv : 1) * sizeof *remap);
    for (size_t i = 0; i < 3 * nf; i++) remap[out->faces[i]] = 0;
    uint32_t used = 0;
    for (size_t v = 0; v < nv; v++)
        if (remap[v] == 0) {
            memmove(out->verts + 3 * (size_t)used, out->verts + 3 * v, 3 * sizeof(float));
            remap[v] = used++;
        }
    for (size_t i = 0; i < 3 * nf; i++) out->faces[i] = remap[out->faces[i]];
    out->nverts = used;
    rc = 0;
done:
    free(c.own_ijk);
    free(c.own_val);
    free(c.rows);
    free(c.slots);
    free(c.axes);
    free(c.mask);
    free(c.vbase);
    free(c.chunk_tris);
    free(remap);
    if (rc) sv_mesh_free(out);
    return rc;
}
