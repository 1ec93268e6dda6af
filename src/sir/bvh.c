#include "bvh.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "error.h"
#include "geom.h"

#define LEAF_MAX 4
#define STACK_MAX 128 /* depth of a median-split tree over 2^32 faces is far below this */
#define WINDING_BETA 2.0
#define PI 3.14159265358979323846 /* far-field accuracy: use the dipole when dist > beta * radius */

/* 128 bytes on a 64-byte boundary: what a distance query reads (box, first, count) is
 * in the first cache line, the winding-number moments in the second. */
typedef struct {
    _Alignas(64) double lo[3];
    double hi[3];
    uint32_t first;     /* leaf: first triangle; inner: left child (right = left + 1) */
    uint32_t count;     /* leaf: triangle count; inner: 0 */
    double normal[3];   /* sum over the node's faces of area * unit normal */
    double centroid[3]; /* area-weighted centroid */
    double radius;      /* bounds every face point's distance from centroid */
    double area;        /* total face area */
} node;

struct sv_bvh {
    node *nodes;
    size_t nnodes;
    double *tri;      /* 9 doubles per triangle, in leaf order */
    uint32_t *face;   /* original face index per triangle in leaf order */
    size_t ntri;
};

/* ---- point-triangle distance (Ericson, Real-Time Collision Detection, 5.1.5) ---- */

static double dot3(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
static void sub3(const double a[3], const double b[3], double o[3])
{
    o[0] = a[0] - b[0];
    o[1] = a[1] - b[1];
    o[2] = a[2] - b[2];
}
static void cross3(const double a[3], const double b[3], double o[3])
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}
static void lerp3(const double a[3], const double d[3], double t, double o[3])
{
    for (int k = 0; k < 3; k++) o[k] = a[k] + t * d[k];
}

/* The body of sv_point_tri_d2, inlined into the BVH queries (their inner loop). */
static inline __attribute__((always_inline)) double point_tri_d2(const double p[3], const double a[3],
                                                                  const double b[3], const double c[3],
                                                                  double q[3], int *feature)
{
    double ab[3], ac[3], ap[3], bp[3], cp[3];
    sub3(b, a, ab);
    sub3(c, a, ac);
    sub3(p, a, ap);
    double d1 = dot3(ab, ap), d2 = dot3(ac, ap);
    if (d1 <= 0 && d2 <= 0) {
        memcpy(q, a, 3 * sizeof *q);
        *feature = SV_FEAT_VERT0;
        goto done;
    }
    sub3(p, b, bp);
    double d3 = dot3(ab, bp), d4 = dot3(ac, bp);
    if (d3 >= 0 && d4 <= d3) {
        memcpy(q, b, 3 * sizeof *q);
        *feature = SV_FEAT_VERT1;
        goto done;
    }
    double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) {
        lerp3(a, ab, d1 / (d1 - d3), q);
        *feature = SV_FEAT_EDGE0;
        goto done;
    }
    sub3(p, c, cp);
    double d5 = dot3(ab, cp), d6 = dot3(ac, cp);
    if (d6 >= 0 && d5 <= d6) {
        memcpy(q, c, 3 * sizeof *q);
        *feature = SV_FEAT_VERT2;
        goto done;
    }
    double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) {
        lerp3(a, ac, d2 / (d2 - d6), q);
        *feature = SV_FEAT_EDGE2;
        goto done;
    }
    double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
        double bc[3];
        sub3(c, b, bc);
        lerp3(b, bc, (d4 - d3) / ((d4 - d3) + (d5 - d6)), q);
        *feature = SV_FEAT_EDGE1;
        goto done;
    }
    {
        double denom = va + vb + vc;
        if (!(denom > 0)) { /* degenerate triangle that escaped the edge tests: use a */
            memcpy(q, a, 3 * sizeof *q);
            *feature = SV_FEAT_VERT0;
            goto done;
        }
        double v = vb / denom, w = vc / denom;
        for (int k = 0; k < 3; k++) q[k] = a[k] + ab[k] * v + ac[k] * w;
        *feature = SV_FEAT_FACE;
    }
done:;
    double d[3];
    sub3(p, q, d);
    return dot3(d, d);
}

double sv_point_tri_d2(const double p[3], const double a[3], const double b[3], const double c[3],
                       double q[3], int *feature)
{
    return point_tri_d2(p, a, b, c, q, feature);
}

/* ---- build ---- */

typedef struct {
    const float *verts;
    const uint32_t *faces;
    double *cen;     /* 3 per face: centroid */
    uint32_t *order; /* face ids being partitioned */
    node *nodes;
    size_t nnodes;
} builder;

static void face_vertices(const builder *bd, uint32_t f, double v[9])
{
    for (int i = 0; i < 3; i++)
        for (int k = 0; k < 3; k++) v[3 * i + k] = bd->verts[3 * (size_t)bd->faces[3 * (size_t)f + i] + k];
}

/* Partial sort: order[lo, hi) such that the element at mid has rank mid on axis. */
static void select_median(builder *bd, size_t lo, size_t hi, size_t mid, int axis)
{
    uint32_t *o = bd->order;
    while (hi - lo > 1) {
        double pivot = bd->cen[3 * (size_t)o[lo + (hi - lo) / 2] + axis];
        size_t i = lo, j = hi - 1;
        while (i <= j) {
            while (bd->cen[3 * (size_t)o[i] + axis] < pivot) i++;
            while (bd->cen[3 * (size_t)o[j] + axis] > pivot) j--;
            if (i <= j) {
                uint32_t t = o[i];
                o[i] = o[j];
                o[j] = t;
                i++;
                if (j == 0) break;
                j--;
            }
        }
        if (mid <= j)
            hi = j + 1;
        else if (mid >= i)
            lo = i;
        else
            return;
    }
}

/* Bounds every face point from the centroid: the farthest bbox corner. */
static void set_radius(node *nd)
{
    double r2 = 0;
    for (int k = 0; k < 3; k++) {
        double d = fmax(nd->hi[k] - nd->centroid[k], nd->centroid[k] - nd->lo[k]);
        r2 += d * d;
    }
    nd->radius = sqrt(r2);
}

/* A leaf's bounds and winding-number moments, from its faces. */
static void fill_leaf(builder *bd, node *nd, size_t lo, size_t hi)
{
    double v[9];
    for (int k = 0; k < 3; k++) {
        nd->lo[k] = INFINITY;
        nd->hi[k] = -INFINITY;
        nd->normal[k] = nd->centroid[k] = 0;
    }
    double area = 0, mean[3] = {0, 0, 0};
    for (size_t i = lo; i < hi; i++) {
        face_vertices(bd, bd->order[i], v);
        double e1[3], e2[3], n[3];
        sub3(v + 3, v, e1);
        sub3(v + 6, v, e2);
        cross3(e1, e2, n);
        double a = 0.5 * sqrt(dot3(n, n));
        for (int k = 0; k < 3; k++) {
            nd->normal[k] += 0.5 * n[k];
            nd->centroid[k] += a * bd->cen[3 * (size_t)bd->order[i] + k];
            mean[k] += bd->cen[3 * (size_t)bd->order[i] + k];
            for (int j = 0; j < 3; j++) {
                if (v[3 * j + k] < nd->lo[k]) nd->lo[k] = v[3 * j + k];
                if (v[3 * j + k] > nd->hi[k]) nd->hi[k] = v[3 * j + k];
            }
        }
        area += a;
    }
    for (int k = 0; k < 3; k++)
        nd->centroid[k] = area > 0 ? nd->centroid[k] / area : mean[k] / (double)(hi - lo);
    nd->area = area;
    set_radius(nd);
}

/* An inner node's bounds and moments, from its two children (each face is read once). */
static void merge_children(node *nd, const node *l, const node *r)
{
    double area = l->area + r->area;
    for (int k = 0; k < 3; k++) {
        nd->lo[k] = fmin(l->lo[k], r->lo[k]);
        nd->hi[k] = fmax(l->hi[k], r->hi[k]);
        nd->normal[k] = l->normal[k] + r->normal[k];
        nd->centroid[k] = area > 0 ? (l->centroid[k] * l->area + r->centroid[k] * r->area) / area
                                   : 0.5 * (l->centroid[k] + r->centroid[k]);
    }
    nd->area = area;
    set_radius(nd);
}

static void build_range(builder *bd, size_t ni, size_t lo, size_t hi)
{
    node *nd = &bd->nodes[ni];
    if (hi - lo <= LEAF_MAX) {
        fill_leaf(bd, nd, lo, hi);
        nd->first = (uint32_t)lo;
        nd->count = (uint32_t)(hi - lo);
        return;
    }
    double clo[3] = {INFINITY, INFINITY, INFINITY}, chi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t i = lo; i < hi; i++)
        for (int k = 0; k < 3; k++) {
            double c = bd->cen[3 * (size_t)bd->order[i] + k];
            if (c < clo[k]) clo[k] = c;
            if (c > chi[k]) chi[k] = c;
        }
    int axis = 0;
    for (int k = 1; k < 3; k++)
        if (chi[k] - clo[k] > chi[axis] - clo[axis]) axis = k;
    size_t mid = lo + (hi - lo) / 2;
    select_median(bd, lo, hi, mid, axis);
    size_t left = bd->nnodes;
    bd->nnodes += 2;
    nd->first = (uint32_t)left;
    nd->count = 0;
    build_range(bd, left, lo, mid);
    build_range(bd, left + 1, mid, hi);
    merge_children(nd, &bd->nodes[left], &bd->nodes[left + 1]);
}

sv_bvh *sv_bvh_build(const float *verts, size_t nverts, const uint32_t *faces, size_t nfaces)
{
    (void)nverts;
    if (nfaces == 0 || nfaces > UINT32_MAX / 2) {
        sv_fail("cannot build a BVH over %zu faces", nfaces);
        return NULL;
    }
    sv_bvh *b = calloc(1, sizeof *b);
    builder bd = {verts, faces, malloc(nfaces * 3 * sizeof(double)), malloc(nfaces * sizeof(uint32_t)),
                  aligned_alloc(_Alignof(node), 2 * nfaces * sizeof(node)), 1};
    if (b) {
        b->tri = malloc(nfaces * 9 * sizeof(double));
        b->face = malloc(nfaces * sizeof(uint32_t));
    }
    if (!b || !bd.cen || !bd.order || !bd.nodes || !b->tri || !b->face) {
        free(bd.cen);
        free(bd.order);
        free(bd.nodes);
        sv_bvh_free(b);
        sv_fail("out of memory building a BVH over %zu faces", nfaces);
        return NULL;
    }
    double v[9];
    for (size_t f = 0; f < nfaces; f++) {
        face_vertices(&bd, (uint32_t)f, v);
        for (int k = 0; k < 3; k++) bd.cen[3 * f + k] = (v[k] + v[3 + k] + v[6 + k]) / 3.0;
        bd.order[f] = (uint32_t)f;
    }
    build_range(&bd, 0, 0, nfaces);
    for (size_t i = 0; i < nfaces; i++) {
        face_vertices(&bd, bd.order[i], b->tri + 9 * i);
        b->face[i] = bd.order[i];
    }
    b->nodes = bd.nodes;
    b->nnodes = bd.nnodes;
    b->ntri = nfaces;
    free(bd.cen);
    free(bd.order);
    return b;
}

void sv_bvh_free(sv_bvh *b)
{
    if (!b) return;
    free(b->nodes);
    free(b->tri);
    free(b->face);
    free(b);
}

/* ---- queries ---- */

/* Squared distance from p to the node's box (0 inside). Written as max operations
 * (maxsd, not a call to fmax) and inlined: the queries spend most of their time here. */
static inline __attribute__((always_inline)) double box_d2(const node *nd, const double p[3])
{
    double d2 = 0;
    for (int k = 0; k < 3; k++) {
        double below = nd->lo[k] - p[k], above = p[k] - nd->hi[k];
        double d = below > above ? below : above;
        d = d > 0 ? d : 0;
        d2 += d * d;
    }
    return d2;
}

int sv_bvh_closest(const sv_bvh *b, const double p[3], double max_d2, sv_closest *hit)
{
    /* each entry keeps its box distance, computed when it was pushed */
    struct {
        uint32_t node;
        double d2;
    } stack[STACK_MAX];
    int sp = 0, found = 0;
    double best = max_d2;
    stack[sp].node = 0;
    stack[sp++].d2 = box_d2(&b->nodes[0], p);
    while (sp) {
        sp--;
        /* a box exactly at the best distance may hold a lower face index: keep it */
        if (stack[sp].d2 > best) continue;
        const node *nd = &b->nodes[stack[sp].node];
        if (nd->count) {
            for (uint32_t i = nd->first; i < nd->first + nd->count; i++) {
                const double *t = b->tri + 9 * (size_t)i;
                double q[3];
                int feat;
                double d2 = point_tri_d2(p, t, t + 3, t + 6, q, &feat);
                if (d2 < best || (found && d2 == best && b->face[i] < hit->face)) {
                    best = d2;
                    found = 1;
                    hit->d2 = d2;
                    memcpy(hit->point, q, sizeof q);
                    hit->face = b->face[i];
                    hit->feature = feat;
                }
            }
            continue;
        }
        uint32_t l = nd->first, r = l + 1;
        double dl = box_d2(&b->nodes[l], p), dr = box_d2(&b->nodes[r], p);
        /* push the farther child first so the nearer one is searched first */
        uint32_t near = dl < dr ? l : r, far = dl < dr ? r : l;
        double dnear = dl < dr ? dl : dr, dfar = dl < dr ? dr : dl;
        if (dfar <= best) {
            stack[sp].node = far;
            stack[sp++].d2 = dfar;
        }
        if (dnear <= best) {
            stack[sp].node = near;
            stack[sp++].d2 = dnear;
        }
    }
    return found;
}

size_t sv_bvh_within(const sv_bvh *b, const double p[3], double r, uint32_t *out, size_t cap)
{
    uint32_t stack[STACK_MAX];
    int sp = 0;
    size_t n = 0;
    double r2 = r * r;
    stack[sp++] = 0;
    while (sp) {
        const node *nd = &b->nodes[stack[--sp]];
        if (box_d2(nd, p) >= r2) continue;
        if (nd->count) {
            for (uint32_t i = nd->first; i < nd->first + nd->count; i++) {
                const double *t = b->tri + 9 * (size_t)i;
                double q[3];
                int feat;
                if (sv_point_tri_d2(p, t, t + 3, t + 6, q, &feat) < r2) {
                    if (n < cap) out[n] = b->face[i];
                    n++;
                }
            }
            continue;
        }
        stack[sp++] = nd->first + 1;
        stack[sp++] = nd->first;
    }
    return n;
}

static int ray_box(const node *nd, const double o[3], const double inv[3])
{
    double t0 = 0, t1 = INFINITY;
    for (int k = 0; k < 3; k++) {
        double a = (nd->lo[k] - o[k]) * inv[k], c = (nd->hi[k] - o[k]) * inv[k];
        if (a > c) {
            double t = a;
            a = c;
            c = t;
        }
        if (a > t0) t0 = a;
        if (c < t1) t1 = c;
        if (t0 > t1) return 0;
    }
    return 1;
}

/* Moller-Trumbore: 1 if the ray o + t d, t > 0, crosses triangle t. */
static int ray_tri(const double o[3], const double d[3], const double *t)
{
    double e1[3], e2[3], pv[3], tv[3], qv[3];
    sub3(t + 3, t, e1);
    sub3(t + 6, t, e2);
    cross3(d, e2, pv);
    double det = dot3(e1, pv);
    if (det == 0) return 0;
    double inv = 1.0 / det;
    sub3(o, t, tv);
    double u = dot3(tv, pv) * inv;
    if (u < 0 || u > 1) return 0;
    cross3(tv, e1, qv);
    double v = dot3(d, qv) * inv;
    if (v < 0 || u + v > 1) return 0;
    return dot3(e2, qv) * inv > 0;
}

int sv_bvh_ray_crossings(const sv_bvh *b, const double o[3], const double dir[3])
{
    double inv[3];
    for (int k = 0; k < 3; k++) inv[k] = 1.0 / dir[k];
    uint32_t stack[STACK_MAX];
    int sp = 0, n = 0;
    stack[sp++] = 0;
    while (sp) {
        const node *nd = &b->nodes[stack[--sp]];
        if (!ray_box(nd, o, inv)) continue;
        if (nd->count) {
            for (uint32_t i = nd->first; i < nd->first + nd->count; i++) n += ray_tri(o, dir, b->tri + 9 * (size_t)i);
            continue;
        }
        stack[sp++] = nd->first + 1;
        stack[sp++] = nd->first;
    }
    return n;
}

/* Signed solid angle of triangle t seen from p (Van Oosterom and Strackee 1983). */
static double solid_angle(const double p[3], const double *t)
{
    double a[3], b[3], c[3], bc[3];
    sub3(t, p, a);
    sub3(t + 3, p, b);
    sub3(t + 6, p, c);
    double la = sqrt(dot3(a, a)), lb = sqrt(dot3(b, b)), lc = sqrt(dot3(c, c));
    cross3(b, c, bc);
    double det = dot3(a, bc);
    double den = la * lb * lc + dot3(a, b) * lc + dot3(b, c) * la + dot3(c, a) * lb;
    return 2.0 * atan2(det, den);
}

double sv_bvh_winding(const sv_bvh *b, const double p[3])
{
    uint32_t stack[STACK_MAX];
    int sp = 0;
    double w = 0;
    stack[sp++] = 0;
    while (sp) {
        const node *nd = &b->nodes[stack[--sp]];
        double d[3];
        sub3(nd->centroid, p, d);
        double dist = sqrt(dot3(d, d));
        if (dist > WINDING_BETA * nd->radius) {
            w += dot3(d, nd->normal) / (dist * dist * dist);
            continue;
        }
        if (nd->count) {
            for (uint32_t i = nd->first; i < nd->first + nd->count; i++) w += solid_angle(p, b->tri + 9 * (size_t)i);
            continue;
        }
        stack[sp++] = nd->first + 1;
        stack[sp++] = nd->first;
    }
    return w / (4.0 * PI);
}
