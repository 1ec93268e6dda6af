#include "kdtree.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "error.h"

/* Leaves hold at most this many points: a scan of a few points is cheaper than
 * another level of descent. */
#define LEAF_SIZE 8

/* Inner nodes split [begin, end) at mid = begin + (end - begin) / 2 along the longest
 * side of their points' bounding box; the children of a node are left and left + 1.
 * Every node keeps the tight bounding box of its points: for queries far from the
 * points, it prunes much better than the splitting planes would. */
typedef struct {
    _Alignas(64) double lo[3]; /* one node per cache line */
    double hi[3];
    uint32_t begin, end;
    uint32_t left; /* 0 for a leaf */
} node;

/* Enough for any tree over 2^32 points split in halves. */
#define STACK_MAX 64

struct sv_kdtree {
    double *pts;   /* 3 * n coordinates in tree order */
    uint32_t *idx; /* original index of each point in tree order */
    node *nodes;
};

static size_t count_nodes(size_t n)
{
    return n <= LEAF_SIZE ? 1 : 1 + count_nodes(n / 2) + count_nodes(n - n / 2);
}

/* Order of points i and j along axis, ties broken by original index, so all keys are
 * distinct and the partition is the same whatever the input duplicates. */
static int less(const double *p, const uint32_t *id, size_t i, size_t j, int axis)
{
    double a = p[3 * i + axis], b = p[3 * j + axis];
    return a < b || (a == b && id[i] < id[j]);
}

static void swap_pt(double *p, uint32_t *id, size_t i, size_t j)
{
    for (int k = 0; k < 3; k++) {
        double t = p[3 * i + k];
        p[3 * i + k] = p[3 * j + k];
        p[3 * j + k] = t;
    }
    uint32_t t = id[i];
    id[i] = id[j];
    id[j] = t;
}

/* Rearranges [lo, hi) so that the point of rank k is at k, smaller ones before it,
 * larger ones after (quickselect with a median-of-three pivot). */
static void select_kth(double *p, uint32_t *id, size_t lo, size_t hi, size_t k, int axis)
{
    while (hi - lo > 2) {
        size_t mid = lo + (hi - lo) / 2, last = hi - 1;
        /* Median of three: sort lo, mid, last; they bound both scans below. */
        if (less(p, id, mid, lo, axis)) swap_pt(p, id, mid, lo);
        if (less(p, id, last, mid, axis)) {
            swap_pt(p, id, last, mid);
            if (less(p, id, mid, lo, axis)) swap_pt(p, id, mid, lo);
        }
        /* Pivot to last - 1; partition (lo, last - 1) around it. */
        swap_pt(p, id, mid, last - 1);
        size_t piv = last - 1, i = lo, j = piv;
        for (;;) {
            while (less(p, id, ++i, piv, axis)) {}
            while (less(p, id, piv, --j, axis)) {}
            if (i >= j) break;
            swap_pt(p, id, i, j);
        }
        swap_pt(p, id, i, piv);
        if (k == i) return;
        if (k < i) hi = i;
        else lo = i + 1;
    }
    if (hi - lo == 2 && less(p, id, lo + 1, lo, axis)) swap_pt(p, id, lo, lo + 1);
}

static void build(sv_kdtree *t, size_t at, size_t *next, size_t begin, size_t end)
{
    node *nd = &t->nodes[at];
    nd->begin = (uint32_t)begin;
    nd->end = (uint32_t)end;
    nd->left = 0;
    for (int k = 0; k < 3; k++) {
        nd->lo[k] = INFINITY;
        nd->hi[k] = -INFINITY;
    }
    for (size_t i = begin; i < end; i++)
        for (int k = 0; k < 3; k++) {
            double v = t->pts[3 * i + k];
            if (v < nd->lo[k]) nd->lo[k] = v;
            if (v > nd->hi[k]) nd->hi[k] = v;
        }
    if (end - begin <= LEAF_SIZE) return;

    int axis = 0;
    for (int k = 1; k < 3; k++)
        if (nd->hi[k] - nd->lo[k] > nd->hi[axis] - nd->lo[axis]) axis = k;
    size_t mid = begin + (end - begin) / 2;
    select_kth(t->pts, t->idx, begin, end, mid, axis);
    nd->left = (uint32_t)*next;
    *next += 2;
    build(t, nd->left, next, begin, mid);
    build(t, nd->left + 1, next, mid, end);
}

sv_kdtree *sv_kdtree_build(const double *points, size_t n)
{
    if (n == 0) {
        sv_fail("k-d tree over no points");
        return NULL;
    }
    if (n > UINT32_MAX) {
        sv_fail("k-d tree over too many points (%zu)", n);
        return NULL;
    }
    sv_kdtree *t = calloc(1, sizeof *t);
    if (!t) goto oom;
    t->pts = malloc(3 * n * sizeof *t->pts);
    t->idx = malloc(n * sizeof *t->idx);
    t->nodes = aligned_alloc(_Alignof(node), count_nodes(n) * sizeof *t->nodes);
    if (!t->pts || !t->idx || !t->nodes) goto oom;
    memcpy(t->pts, points, 3 * n * sizeof *t->pts);
    for (size_t i = 0; i < n; i++) t->idx[i] = (uint32_t)i;
    size_t next = 1;
    build(t, 0, &next, 0, n);
    return t;
oom:
    sv_kdtree_free(t);
    sv_fail("out of memory for a k-d tree of %zu points", n);
    return NULL;
}

void sv_kdtree_free(sv_kdtree *t)
{
    if (!t) return;
    free(t->pts);
    free(t->idx);
    free(t->nodes);
    free(t);
}

/* Squared distance from q to the box of nd, summed in the order point distances are:
 * per axis it is at most the point's offset, so by monotone rounding it never exceeds the
 * computed distance of a point in the box. */
static inline __attribute__((always_inline)) double box_d2(const node *nd, const double q[3])
{
    /* max operations (maxsd) rather than branches: the queries spend a third of their time here */
    double d[3];
    for (int k = 0; k < 3; k++) {
        double below = nd->lo[k] - q[k], above = q[k] - nd->hi[k];
        d[k] = below > above ? below : above;
        d[k] = d[k] > 0 ? d[k] : 0;
    }
    return d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
}

size_t sv_kdtree_nearest(const sv_kdtree *t, const double q[3], double *d2)
{
    /* Depth first, nearer child first. A box is skipped only when strictly farther than
     * the best point, so subtrees holding a tie are visited and the lowest index wins. */
    struct {
        uint32_t node;
        double bound;
    } stack[STACK_MAX];
    int sp = 0;
    stack[sp].node = 0;
    stack[sp++].bound = box_d2(&t->nodes[0], q);
    double best = INFINITY;
    size_t best_i = SIZE_MAX;
    while (sp > 0) {
        sp--;
        if (stack[sp].bound > best) continue;
        const node *nd = &t->nodes[stack[sp].node];
        if (nd->left) {
            uint32_t a = nd->left, b = nd->left + 1;
            double da = box_d2(&t->nodes[a], q), db = box_d2(&t->nodes[b], q);
            if (db < da) {
                uint32_t tn = a;
                double td = da;
                a = b, da = db, b = tn, db = td;
            }
            /* a is the nearer: push it last so it is searched first. */
            if (db <= best) stack[sp].node = b, stack[sp++].bound = db;
            if (da <= best) stack[sp].node = a, stack[sp++].bound = da;
            continue;
        }
        for (uint32_t i = nd->begin; i < nd->end; i++) {
            const double *p = t->pts + 3 * (size_t)i;
            double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2];
            double d = dx * dx + dy * dy + dz * dz;
            if (d < best || (d == best && t->idx[i] < best_i)) {
                best = d;
                best_i = t->idx[i];
            }
        }
    }
    *d2 = best;
    return best_i;
}
