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
 * corners active, then unreferenced vertices are dropped. */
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

/* ---- voxel hash ---- */

#define COORD_BIAS (1 << 20) /* index coordinates in [-2^20, 2^20) pack into 21 bits */

typedef struct {
    uint64_t key; /* packed coordinate + 1; 0 = empty */
    uint32_t idx;
} slot;

typedef struct {
    slot *s;
    uint64_t mask;
} voxhash;

static uint64_t pack(int32_t i, int32_t j, int32_t k)
{
    return ((uint64_t)(i + COORD_BIAS) << 42 | (uint64_t)(j + COORD_BIAS) << 21 | (uint64_t)(k + COORD_BIAS)) + 1;
}

static uint64_t mix(uint64_t k)
{
    k ^= k >> 31;
    k *= 0x9e3779b97f4a7c15ull;
    return k ^ k >> 29;
}

static int64_t lookup(const voxhash *h, uint64_t key)
{
    for (uint64_t p = mix(key) & h->mask;; p = (p + 1) & h->mask) {
        if (h->s[p].key == key) return h->s[p].idx;
        if (h->s[p].key == 0) return -1;
    }
}

/* ---- extraction ---- */

#define GRAIN 4096

typedef struct {
    size_t n;
    const int32_t *ijk;
    const float *value;
    const double *xf;
    voxhash h;
    uint8_t *axes;    /* bit a: the edge from voxel i along axis a carries a vertex */
    uint32_t *vbase;  /* first vertex id of voxel i's edges */
    size_t *chunk_count;
    size_t *chunk_base;
    float *verts;
    uint32_t *faces;
    int pass; /* 0: count edges, 1: place vertices, 2: count triangles, 3: emit */
} smc_ctx;

static int is_in(float v) { return v < 0; }

/* Indices of the 8 corners of the cube at voxel i; 0 if one is missing. */
static int cube_corners(const smc_ctx *c, size_t i, int64_t corner[8])
{
    const int32_t *p = c->ijk + 3 * i;
    corner[0] = (int64_t)i;
    for (int q = 1; q < 8; q++) {
        corner[q] = lookup(&c->h, pack(p[0] + (q & 1), p[1] + (q >> 1 & 1), p[2] + (q >> 2 & 1)));
        if (corner[q] < 0) return 0;
    }
    return 1;
}

static int cube_mask(const smc_ctx *c, const int64_t corner[8])
{
    int m = 0;
    for (int q = 0; q < 8; q++) m |= is_in(c->value[corner[q]]) << q;
    return m;
}

static uint32_t edge_vertex(const smc_ctx *c, int64_t v, int axis)
{
    uint8_t a = c->axes[v];
    return c->vbase[v] + (uint32_t)__builtin_popcount(a & ((1u << axis) - 1));
}

static void smc_pass(void *ctx, size_t begin, size_t end, int tid)
{
    (void)tid;
    smc_ctx *c = ctx;
    size_t chunk = begin / GRAIN, count = 0;
    for (size_t i = begin; i < end; i++) {
        const int32_t *p = c->ijk + 3 * i;
        if (c->pass == 0) {
            uint8_t a = 0;
            for (int axis = 0; axis < 3; axis++) {
                int64_t j = lookup(&c->h, pack(p[0] + (axis == 0), p[1] + (axis == 1), p[2] + (axis == 2)));
                if (j >= 0 && is_in(c->value[i]) != is_in(c->value[j])) a |= (uint8_t)(1 << axis);
            }
            c->axes[i] = a;
            count += (size_t)__builtin_popcount(a);
        } else if (c->pass == 1) {
            uint32_t vid = c->vbase[i];
            for (int axis = 0; axis < 3; axis++) {
                if (!(c->axes[i] >> axis & 1)) continue;
                int64_t j = lookup(&c->h, pack(p[0] + (axis == 0), p[1] + (axis == 1), p[2] + (axis == 2)));
                double v0 = c->value[i], v1 = c->value[j];
                double t = v0 / (v0 - v1), q[3] = {p[0], p[1], p[2]};
                q[axis] += t;
                for (int r = 0; r < 3; r++)
                    c->verts[3 * (size_t)vid + r] =
                        (float)(c->xf[4 * r] * q[0] + c->xf[4 * r + 1] * q[1] + c->xf[4 * r + 2] * q[2] + c->xf[4 * r + 3]);
                vid++;
            }
        } else {
            int64_t corner[8];
            if (!cube_corners(c, i, corner)) continue;
            const uint8_t *tri;
            int nt = sv_smc_case(cube_mask(c, corner), &tri);
            if (c->pass == 3) {
                uint32_t *f = c->faces + 3 * (c->chunk_base[chunk] + count);
                for (int e = 0; e < 3 * nt; e++) {
                    int c0, c1;
                    sv_smc_edge_corners(tri[e], &c0, &c1);
                    f[e] = edge_vertex(c, corner[c0], tri[e] / 4);
                }
            }
            count += (size_t)nt;
        }
    }
    if (c->pass == 0 || c->pass == 2) c->chunk_count[chunk] = count;
}

/* Runs one pass; after a counting pass (0, 2) turns the chunk counts into offsets. */
static size_t run_pass(smc_ctx *c, int pass, int threads, size_t nchunks)
{
    c->pass = pass;
    sv_parallel_for(c->n, GRAIN, threads, smc_pass, c);
    if (pass == 1 || pass == 3) return 0;
    size_t total = 0;
    for (size_t k = 0; k < nchunks; k++) {
        c->chunk_base[k] = total;
        total += c->chunk_count[k];
    }
    return total;
}

int sv_smc(size_t n, const int32_t *ijk, const float *value, const double xform[12], int threads,
           sv_mesh *out)
{
    memset(out, 0, sizeof *out);
    if (n > UINT32_MAX / 4) return sv_fail("too many voxels for marching cubes (%zu)", n);
    size_t nchunks = (n + GRAIN - 1) / GRAIN + 1;
    smc_ctx c = {n, ijk, value, xform, {0}, NULL, NULL, NULL, NULL, NULL, NULL, 0};
    uint64_t cap = 1024;
    while (cap < 2 * (uint64_t)n) cap *= 2;
    c.h.s = calloc(cap, sizeof(slot));
    c.h.mask = cap - 1;
    c.axes = malloc(n + 1);
    c.vbase = malloc((n + 1) * sizeof(uint32_t));
    c.chunk_count = calloc(nchunks, sizeof(size_t));
    c.chunk_base = calloc(nchunks, sizeof(size_t));
    uint32_t *remap = NULL;
    int rc = -1;
    if (!c.h.s || !c.axes || !c.vbase || !c.chunk_count || !c.chunk_base) {
        sv_fail("out of memory for marching cubes over %zu voxels", n);
        goto done;
    }
    for (size_t i = 0; i < n; i++) {
        const int32_t *p = ijk + 3 * i;
        for (int k = 0; k < 3; k++)
            if (p[k] < -COORD_BIAS || p[k] >= COORD_BIAS - 1) {
                sv_fail("voxel coordinate %d is outside the supported range", p[k]);
                goto done;
            }
        uint64_t key = pack(p[0], p[1], p[2]);
        uint64_t s = mix(key) & c.h.mask;
        while (c.h.s[s].key && c.h.s[s].key != key) s = (s + 1) & c.h.mask;
        c.h.s[s].key = key;
        c.h.s[s].idx = (uint32_t)i;
    }
    size_t nv = run_pass(&c, 0, threads, nchunks);
    for (size_t k = 0; k + 1 < nchunks; k++)
        for (size_t i = k * GRAIN, e = i + GRAIN < n ? i + GRAIN : n, v = c.chunk_base[k]; i < e; i++) {
            c.vbase[i] = (uint32_t)v;
            v += (size_t)__builtin_popcount(c.axes[i]);
        }
    size_t nf = run_pass(&c, 2, threads, nchunks);
    if (sv_mesh_alloc(out, nv, nf)) goto done;
    c.verts = out->verts;
    c.faces = out->faces;
    run_pass(&c, 1, threads, nchunks);
    run_pass(&c, 3, threads, nchunks);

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
    free(c.h.s);
    free(c.axes);
    free(c.vbase);
    free(c.chunk_count);
    free(c.chunk_base);
    free(remap);
    if (rc) sv_mesh_free(out);
    return rc;
}
