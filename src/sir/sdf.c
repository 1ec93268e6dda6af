/* Coarse-to-fine sparse SDF.
 *
 * Cells of stride s (s^3 fine grid points) are refined depth first from s = 16 down to
 * single points. Each cell carries the list of triangles that can be closest to any of
 * its points with distance < tau: with c the cell centre and r = sqrt(3) (s - 1) / 2 h
 * the radius of its points around c, those are the triangles within tau + r of c (triangle
 * inequality). A child's list is a filter of its parent's (r' + |c - c'| = r), so the exact
 * distance of a fine point is the minimum over a short list, and the result equals the
 * brute-force narrow band exactly.
 *
 * Signs: three methods (see sv_sign_method). On the test split the pseudo-normal wins on
 * clean open surfaces (scans with holes, sheets) and the ray vote on overlapping
 * triangle soups; the pseudo-normal is the default for being local (no wrong sign can
 * travel), exact on closed oriented meshes and the fastest (benchmarks/SIR.md). */
#include "sdf.h"

#include <math.h>
#include <stdatomic.h>
#include <stdio.h>
#include <time.h>
#include <stdlib.h>
#include <string.h>

#include "bvh.h"
#include "error.h"
#include "geom.h"
#include "parallel.h"

#define ROOT_STRIDE 16 /* the coarsest level is K / 16 (appendix A.1) */
#define MARGIN 1e-7    /* slack on pruning radii so float rounding never drops a point */
#define SQRT3 1.7320508075688772

static const char *const sign_names[SV_SIGN_COUNT] = {"pseudonormal", "rays", "winding"};

const char *sv_sign_name(sv_sign_method m) { return m < SV_SIGN_COUNT ? sign_names[m] : "?"; }

int sv_sign_parse(const char *name)
{
    for (int i = 0; i < SV_SIGN_COUNT; i++)
        if (strcmp(name, sign_names[i]) == 0) return i;
    return -1;
}

void sv_sdf_defaults(sv_sdf_opts *o)
{
    o->res = 256;
    o->band = 1.0;
    o->sign = SV_SIGN_PSEUDONORMAL;
    o->trim_open = 1;
    o->threads = 0;
    o->progress = 0;
    o->norm = NULL;
}

int sv_mesh_normalised(const sv_mesh *m, const sv_norm *n, sv_mesh *out)
{
    if (sv_mesh_alloc(out, m->nverts, m->nfaces)) return -1;
    for (size_t v = 0; v < m->nverts; v++) {
        double p[3] = {m->verts[3 * v], m->verts[3 * v + 1], m->verts[3 * v + 2]}, q[3];
        sv_norm_apply(n, p, q);
        for (int k = 0; k < 3; k++) out->verts[3 * v + k] = (float)q[k];
    }
    memcpy(out->faces, m->faces, m->nfaces * 3 * sizeof(uint32_t));
    return 0;
}

/* ---- per-face data: bounds for quick rejection, pseudo-normals for the sign ---- */

typedef struct {
    double lo[3], hi[3];
    double v[9];
    double fn[3];    /* unit face normal */
    double en[9];    /* pseudo-normals of edges ab, bc, ca (sum of adjacent unit normals) */
    uint32_t vw[3];  /* welded vertex ids, for vertex pseudo-normals */
    uint8_t open;    /* bit i: edge i is open (not shared by exactly two faces); bit 3 + i: vertex i is on one */
} face_data;

typedef struct {
    uint64_t key;
    uint32_t face;
    int edge;
} edge_ref;

static int cmp_u64_ref(const void *a, const void *b)
{
    uint64_t x = ((const edge_ref *)a)->key, y = ((const edge_ref *)b)->key;
    return x < y ? -1 : x > y;
}

typedef struct {
    float p[3];
    uint32_t v;
} vert_ref;

static int cmp_pos(const void *a, const void *b)
{
    const vert_ref *x = a, *y = b;
    for (int k = 0; k < 3; k++)
        if (x->p[k] != y->p[k]) return x->p[k] < y->p[k] ? -1 : 1;
    return x->v < y->v ? -1 : x->v > y->v;
}

/* Maps each vertex to the lowest-index vertex with exactly the same position, so
 * topology survives readers that split vertices. */
static int weld(const sv_mesh *m, uint32_t *id)
{
    vert_ref *r = malloc((m->nverts ? m->nverts : 1) * sizeof *r);
    if (!r) return sv_fail("out of memory");
    for (size_t i = 0; i < m->nverts; i++) {
        memcpy(r[i].p, m->verts + 3 * i, sizeof r[i].p);
        r[i].v = (uint32_t)i;
    }
    qsort(r, m->nverts, sizeof *r, cmp_pos);
    for (size_t i = 0; i < m->nverts; i++)
        id[r[i].v] = (i > 0 && memcmp(r[i - 1].p, r[i].p, sizeof r[i].p) == 0) ? id[r[i - 1].v] : r[i].v;
    free(r);
    return 0;
}

static void face_normal(const double *v, double n[3], double *area)
{
    double e1[3], e2[3];
    for (int k = 0; k < 3; k++) {
        e1[k] = v[3 + k] - v[k];
        e2[k] = v[6 + k] - v[k];
    }
    n[0] = e1[1] * e2[2] - e1[2] * e2[1];
    n[1] = e1[2] * e2[0] - e1[0] * e2[2];
    n[2] = e1[0] * e2[1] - e1[1] * e2[0];
    double l = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    *area = 0.5 * l;
    for (int k = 0; k < 3; k++) n[k] = l > 0 ? n[k] / l : 0;
}

static double corner_angle(const double *p, const double *a, const double *b)
{
    double u[3], w[3], uu = 0, ww = 0, uw = 0;
    for (int k = 0; k < 3; k++) {
        u[k] = a[k] - p[k];
        w[k] = b[k] - p[k];
        uu += u[k] * u[k];
        ww += w[k] * w[k];
        uw += u[k] * w[k];
    }
    if (!(uu > 0 && ww > 0)) return 0;
    double c = uw / sqrt(uu * ww);
    return acos(c > 1 ? 1 : (c < -1 ? -1 : c));
}

/* ---- consistent orientation ----
 * The pseudo-normal sign needs faces oriented consistently: scans, game assets and CAD
 * exports often mix orientations, and one flipped face turns the sign of every point it
 * is closest to. Faces are re-oriented per connected component (across edges shared by
 * exactly two faces) by a breadth-first walk, so that neighbours agree; a component that
 * needed flips then takes the orientation with positive enclosed volume if it is closed
 * or nearly so, else (a sheet) the one most of its area had. A component that was
 * consistent keeps its own. */

/* Swaps two corners of face f (its orientation). */
static void flip_face(sv_mesh *m, size_t f)
{
    uint32_t t = m->faces[3 * f + 1];
    m->faces[3 * f + 1] = m->faces[3 * f + 2];
    m->faces[3 * f + 2] = t;
}

static int orient_faces(sv_mesh *m, size_t *flipped)
{
    *flipped = 0;
    size_t nf = m->nfaces;
    uint32_t *wid = malloc((m->nverts ? m->nverts : 1) * sizeof *wid);
    edge_ref *er = malloc(3 * nf * sizeof *er);
    int32_t *adj = malloc(3 * nf * sizeof *adj); /* the face across each edge, -1: none or many */
    uint8_t *same = malloc(3 * nf), *flip = calloc(nf ? nf : 1, 1), *seen = calloc(nf ? nf : 1, 1);
    uint32_t *queue = malloc((nf ? nf : 1) * sizeof *queue), *comp = malloc((nf ? nf : 1) * sizeof *comp);
    int rc = -1;
    if (!wid || !er || !adj || !same || !flip || !seen || !queue || !comp || weld(m, wid)) {
        sv_fail("out of memory orienting %zu faces", nf);
        goto done;
    }
    for (size_t f = 0; f < nf; f++)
        for (int i = 0; i < 3; i++) {
            uint64_t a = wid[m->faces[3 * f + i]], b = wid[m->faces[3 * f + (i + 1) % 3]];
            /* edge index carries the direction: bit 2 set when a > b */
            er[3 * f + i] = (edge_ref){a < b ? a << 32 | b : b << 32 | a, (uint32_t)f, i | (a > b) << 2};
            adj[3 * f + i] = -1;
        }
    qsort(er, 3 * nf, sizeof *er, cmp_u64_ref);
    for (size_t i = 0; i < 3 * nf;) {
        size_t j = i;
        while (j < 3 * nf && er[j].key == er[i].key) j++;
        if (j - i == 2 && er[i].face != er[i + 1].face) {
            const edge_ref *x = &er[i], *y = &er[i + 1];
            int agree = (x->edge >> 2) != (y->edge >> 2); /* opposite directions: consistent */
            adj[3 * x->face + (x->edge & 3)] = (int32_t)y->face, same[3 * x->face + (x->edge & 3)] = (uint8_t)agree;
            adj[3 * y->face + (y->edge & 3)] = (int32_t)x->face, same[3 * y->face + (y->edge & 3)] = (uint8_t)agree;
        }
        i = j;
    }
    for (size_t s = 0; s < nf; s++) {
        if (seen[s]) continue;
        size_t head = 0, tail = 0, nc = 0, nflip = 0;
        int closed = 1;
        queue[tail++] = (uint32_t)s, seen[s] = 1;
        while (head < tail) {
            uint32_t f = queue[head++];
            comp[nc++] = f;
            nflip += flip[f];
            for (int i = 0; i < 3; i++) {
                int32_t g = adj[3 * f + i];
                if (g < 0) {
                    closed = 0;
                    continue;
                }
                if (seen[g]) continue; /* a conflict (non-orientable) keeps the first choice */
                seen[g] = 1;
                flip[g] = (uint8_t)(flip[f] ^ !same[3 * f + i]);
                queue[tail++] = (uint32_t)g;
            }
        }
        if (nflip == 0) continue; /* consistent as given */
        /* the walk's orientation against the opposite one: volume (closed) or area votes */
        double vol = 0, keep = 0, total = 0, c[3] = {0, 0, 0};
        for (size_t k = 0; k < nc; k++)
            for (int i = 0; i < 3; i++)
                for (int d = 0; d < 3; d++) c[d] += m->verts[3 * (size_t)m->faces[3 * comp[k] + i] + d] / (3.0 * (double)nc);
        for (size_t k = 0; k < nc; k++) {
            const uint32_t *fv = m->faces + 3 * comp[k];
            double p[3][3];
            for (int i = 0; i < 3; i++)
                for (int d = 0; d < 3; d++) p[i][d] = m->verts[3 * (size_t)fv[i] + d] - c[d];
            double det = p[0][0] * (p[1][1] * p[2][2] - p[1][2] * p[2][1]) - p[0][1] * (p[1][0] * p[2][2] - p[1][2] * p[2][0]) +
                         p[0][2] * (p[1][0] * p[2][1] - p[1][1] * p[2][0]);
            double n[3], area;
            double v9[9];
            for (int i = 0; i < 9; i++) v9[i] = p[i / 3][i % 3];
            face_normal(v9, n, &area);
            vol += flip[comp[k]] ? -det : det;
            total += area;
            if (!flip[comp[k]]) keep += area;
        }
        /* 6 x the volume against the centroid: clearly signed for a closed or a nearly
         * closed surface (a sphere with a hole), about 0 for a sheet, which votes by area */
        int by_volume = closed || fabs(vol) > 0.05 * pow(total, 1.5);
        int invert = by_volume ? vol < 0 : keep < 0.5 * total;
        for (size_t k = 0; k < nc; k++)
            if (flip[comp[k]] ^ invert) flip_face(m, comp[k]), (*flipped)++;
    }
    rc = 0;
done:
    free(wid), free(er), free(adj), free(same), free(flip), free(seen), free(queue), free(comp);
    return rc;
}

/* Fills per-face data and the angle-weighted vertex pseudo-normals (3 per vertex). */
static int prepare_faces(const sv_mesh *nm, face_data *fd, double *vn)
{
    uint32_t *wid = malloc((nm->nverts ? nm->nverts : 1) * sizeof *wid);
    uint8_t *vopen = calloc(nm->nverts ? nm->nverts : 1, 1);
    edge_ref *er = malloc(3 * nm->nfaces * sizeof *er);
    if (!wid || !er || !vopen || weld(nm, wid)) {
        free(wid);
        free(er);
        free(vopen);
        return sv_fail("out of memory");
    }
    memset(vn, 0, 3 * nm->nverts * sizeof *vn);
    for (size_t f = 0; f < nm->nfaces; f++) {
        face_data *d = &fd[f];
        d->open = 0;
        for (int i = 0; i < 3; i++) {
            uint32_t v = nm->faces[3 * f + i];
            d->vw[i] = wid[v];
            for (int k = 0; k < 3; k++) d->v[3 * i + k] = nm->verts[3 * (size_t)v + k];
        }
        for (int k = 0; k < 3; k++) {
            d->lo[k] = fmin(d->v[k], fmin(d->v[3 + k], d->v[6 + k]));
            d->hi[k] = fmax(d->v[k], fmax(d->v[3 + k], d->v[6 + k]));
        }
        double area;
        face_normal(d->v, d->fn, &area);
        for (int i = 0; i < 3; i++) {
            double ang = corner_angle(d->v + 3 * i, d->v + 3 * ((i + 1) % 3), d->v + 3 * ((i + 2) % 3));
            for (int k = 0; k < 3; k++) vn[3 * (size_t)d->vw[i] + k] += ang * d->fn[k];
            uint64_t a = d->vw[i], b = d->vw[(i + 1) % 3];
            er[3 * f + i] = (edge_ref){a < b ? a << 32 | b : b << 32 | a, (uint32_t)f, i};
        }
    }
    qsort(er, 3 * nm->nfaces, sizeof *er, cmp_u64_ref);
    for (size_t i = 0; i < 3 * nm->nfaces;) {
        size_t j = i;
        double sum[3] = {0, 0, 0};
        for (; j < 3 * nm->nfaces && er[j].key == er[i].key; j++)
            for (int k = 0; k < 3; k++) sum[k] += fd[er[j].face].fn[k];
        for (size_t t = i; t < j; t++) {
            memcpy(fd[er[t].face].en + 3 * er[t].edge, sum, sizeof sum);
            if (j - i != 2) {
                fd[er[t].face].open |= (uint8_t)(1 << er[t].edge);
                vopen[er[t].key >> 32] = vopen[er[t].key & 0xffffffff] = 1;
            }
        }
        i = j;
    }
    for (size_t f = 0; f < nm->nfaces; f++)
        for (int v = 0; v < 3; v++)
            if (vopen[fd[f].vw[v]]) fd[f].open |= (uint8_t)(8 << v);
    free(wid);
    free(er);
    free(vopen);
    return 0;
}

/* ---- the coarse-to-fine search ---- */

typedef struct {
    uint32_t *buf;
    size_t cap;
} list_buf;

typedef struct {
    int32_t *ijk;
    float *dist;
    size_t n, cap;
    list_buf lists[8]; /* one per depth below the root */
    uint32_t *root;
    size_t root_cap;
    size_t cells, points;
    int oom;
} worker_out;

typedef struct {
    const sv_sdf_opts *o;
    const sv_bvh *bvh;
    const face_data *fd;
    const double *vn;
    double h, tau;
    int nroot;
    worker_out *w;
    atomic_size_t roots_done;
    double next_report; /* progress: next time to print, touched by worker 0 only */
} search_ctx;

static double box_d2(const face_data *f, const double p[3])
{
    double d2 = 0;
    for (int k = 0; k < 3; k++) {
        double d = p[k] < f->lo[k] ? f->lo[k] - p[k] : (p[k] > f->hi[k] ? p[k] - f->hi[k] : 0);
        d2 += d * d;
    }
    return d2;
}

static int grow(void **p, size_t *cap, size_t need, size_t elem)
{
    if (need <= *cap) return 0;
    size_t c = *cap ? *cap : 256;
    while (c < need) c *= 2;
    void *q = realloc(*p, c * elem);
    if (!q) return -1;
    *p = q;
    *cap = c;
    return 0;
}

static const double ray_dirs[3][3] = {
    {1.0, 0.3183098861837907, 0.1519817754635066},
    {-0.2718281828459045, 1.0, 0.4142135623730950},
    {0.1732050807568877, -0.2236067977499790, -1.0},
};

static double ray_sign(const search_ctx *c, const double p[3])
{
    int odd = 0;
    for (int r = 0; r < 3; r++) odd += sv_bvh_ray_crossings(c->bvh, p, ray_dirs[r]) & 1;
    return odd >= 2 ? -1.0 : 1.0;
}

/* 1 if the segment from p to p + d (end points excluded) crosses triangle v. */
static int segment_crosses(const double p[3], const double d[3], const double *v)
{
    double e1[3], e2[3], pv[3], tv[3], qv[3];
    for (int k = 0; k < 3; k++) {
        e1[k] = v[3 + k] - v[k];
        e2[k] = v[6 + k] - v[k];
        tv[k] = p[k] - v[k];
    }
    pv[0] = d[1] * e2[2] - d[2] * e2[1];
    pv[1] = d[2] * e2[0] - d[0] * e2[2];
    pv[2] = d[0] * e2[1] - d[1] * e2[0];
    double det = e1[0] * pv[0] + e1[1] * pv[1] + e1[2] * pv[2];
    if (det == 0) return 0;
    double inv = 1.0 / det, u = (tv[0] * pv[0] + tv[1] * pv[1] + tv[2] * pv[2]) * inv;
    if (u < 0 || u > 1) return 0;
    qv[0] = tv[1] * e1[2] - tv[2] * e1[1];
    qv[1] = tv[2] * e1[0] - tv[0] * e1[2];
    qv[2] = tv[0] * e1[1] - tv[1] * e1[0];
    double w = (d[0] * qv[0] + d[1] * qv[1] + d[2] * qv[2]) * inv;
    if (w < 0 || u + w > 1) return 0;
    double t = (e2[0] * qv[0] + e2[1] * qv[1] + e2[2] * qv[2]) * inv;
    return t > 0 && t < 1;
}

/* Ray-parity sign shared by the 8 points of a stride-2 cell: three rays are cast from
 * the cell centre once, and each point's sign is the centre's flipped once per triangle
 * the segment point -> centre crosses. The cell's list holds every such triangle (they
 * are within r + |offset| < tau + r of the cell centre), so this equals casting from the
 * point itself through the centre, at an eighth of the cost. */
static const double anchor_offset[3] = {0.0123456789, 0.0271828183, 0.0314159265};

typedef struct {
    double centre[3];
    double sign; /* 0 until first needed */
    const uint32_t *list;
    size_t nl;
} ray_anchor;

/* The pseudo-normal of the closest feature (unnormalised). */
static const double *feature_normal(const search_ctx *c, const face_data *f, int feat)
{
    if (feat == SV_FEAT_FACE) return f->fn;
    if (feat <= SV_FEAT_EDGE2) return f->en + 3 * (feat - SV_FEAT_EDGE0);
    return c->vn + 3 * (size_t)f->vw[feat - SV_FEAT_VERT0];
}

/* 1 if p lies past an open boundary of the mesh, roughly in the plane the surface would
 * continue in: its closest feature is an open edge or a vertex on one and p - q is more
 * than 60 degrees from that feature's normal. Keeping such points grows a skirt of up to
 * tau along every boundary (the pseudo-normal sign flips across the extension plane);
 * dropping them ends the surface within a voxel of the boundary instead. */
static int past_boundary(const search_ctx *c, const face_data *f, int feat, const double p[3], const double q[3])
{
    if (feat == SV_FEAT_FACE) return 0;
    int bit = feat <= SV_FEAT_EDGE2 ? feat - SV_FEAT_EDGE0 : 3 + feat - SV_FEAT_VERT0;
    if (!(f->open >> bit & 1)) return 0;
    const double *n = feature_normal(c, f, feat);
    double v[3] = {p[0] - q[0], p[1] - q[1], p[2] - q[2]};
    double vn = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
    double vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2], nn = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
    return vn * vn < 0.25 * vv * nn;
}

/* -1 inside, +1 outside for grid point p whose closest feature is (face, feat, q). */
static double sign_at(const search_ctx *c, ray_anchor *a, const double p[3], uint32_t face, int feat,
                      const double q[3])
{
    switch (c->o->sign) {
    case SV_SIGN_RAYS: {
        if (a->sign == 0) a->sign = ray_sign(c, a->centre);
        double d[3] = {a->centre[0] - p[0], a->centre[1] - p[1], a->centre[2] - p[2]};
        int flips = 0;
        for (size_t i = 0; i < a->nl; i++) flips += segment_crosses(p, d, c->fd[a->list[i]].v);
        return flips & 1 ? -a->sign : a->sign;
    }
    case SV_SIGN_WINDING:
        return fabs(sv_bvh_winding(c->bvh, p)) > 0.5 ? -1.0 : 1.0;
    default: {
        const double *n = feature_normal(c, &c->fd[face], feat);
        double s = 0;
        for (int k = 0; k < 3; k++) s += (p[k] - q[k]) * n[k];
        return s < 0 ? -1.0 : 1.0;
    }
    }
}

static void emit_point(search_ctx *c, worker_out *w, ray_anchor *a, const int32_t ijk[3], const double p[3],
                       const uint32_t *list, size_t nl)
{
    double best = INFINITY, bq[3] = {0, 0, 0};
    uint32_t bface = 0;
    int bfeat = 0;
    w->points++;
    for (size_t i = 0; i < nl; i++) {
        const face_data *f = &c->fd[list[i]];
        if (box_d2(f, p) > best) continue;
        double q[3];
        int feat;
        double d2 = sv_point_tri_d2(p, f->v, f->v + 3, f->v + 6, q, &feat);
        if (d2 < best || (d2 == best && list[i] < bface)) {
            best = d2;
            bface = list[i];
            bfeat = feat;
            memcpy(bq, q, sizeof bq);
        }
    }
    double d = sqrt(best);
    if (!(d < c->tau)) return;
    if (c->o->trim_open && past_boundary(c, &c->fd[bface], bfeat, p, bq)) return;
    if (w->n == w->cap) {
        size_t cap = w->cap ? 2 * w->cap : 4096;
        int32_t *ijk2 = realloc(w->ijk, cap * 3 * sizeof(int32_t));
        if (ijk2) w->ijk = ijk2;
        float *dist2 = ijk2 ? realloc(w->dist, cap * sizeof(float)) : NULL;
        if (!dist2) {
            w->oom = 1;
            return;
        }
        w->dist = dist2;
        w->cap = cap;
    }
    memcpy(w->ijk + 3 * w->n, ijk, 3 * sizeof(int32_t));
    w->dist[w->n++] = (float)(sign_at(c, a, p, bface, bfeat, bq) * d);
}

static void cell_geometry(const search_ctx *c, const int32_t I[3], int s, double ctr[3], double *r)
{
    for (int k = 0; k < 3; k++) ctr[k] = -1.0 + c->h * ((double)I[k] * s + 0.5 * (s - 1));
    *r = SQRT3 * 0.5 * (s - 1) * c->h;
}

/* Refines cell I of stride s whose candidate triangles are list[0, nl). */
static void refine(search_ctx *c, worker_out *w, const int32_t I[3], int s, int depth,
                   const uint32_t *list, size_t nl)
{
    w->cells++;
    int hs = s / 2;
    ray_anchor anchor = {{0, 0, 0}, 0, list, nl};
    double unused;
    if (hs == 1) {
        cell_geometry(c, I, s, anchor.centre, &unused);
        /* off the symmetry planes of the grid, so no segment runs through a mesh edge
         * that lies in one (meridians of a sphere, faces of an axis-aligned box) */
        for (int k = 0; k < 3; k++) anchor.centre[k] += c->h * anchor_offset[k];
    }
    for (int child = 0; child < 8; child++) {
        int32_t J[3] = {2 * I[0] + (child & 1), 2 * I[1] + (child >> 1 & 1), 2 * I[2] + (child >> 2 & 1)};
        if (J[0] * hs >= c->o->res || J[1] * hs >= c->o->res || J[2] * hs >= c->o->res) continue;
        double ctr[3], r;
        cell_geometry(c, J, hs, ctr, &r);
        if (hs == 1) {
            emit_point(c, w, &anchor, J, ctr, list, nl);
            continue;
        }
        list_buf *lb = &w->lists[depth];
        if (grow((void **)&lb->buf, &lb->cap, nl, sizeof(uint32_t))) {
            w->oom = 1;
            return;
        }
        double lim = c->tau + r + MARGIN, lim2 = lim * lim;
        size_t n = 0;
        for (size_t i = 0; i < nl; i++) {
            const face_data *f = &c->fd[list[i]];
            if (box_d2(f, ctr) >= lim2) continue;
            double q[3];
            int feat;
            if (sv_point_tri_d2(ctr, f->v, f->v + 3, f->v + 6, q, &feat) < lim2) lb->buf[n++] = list[i];
        }
        if (n) refine(c, w, J, hs, depth + 1, lb->buf, n);
    }
}

static void search_roots(void *ctx, size_t begin, size_t end, int tid)
{
    search_ctx *c = ctx;
    worker_out *w = &c->w[tid];
    size_t nr = (size_t)c->nroot;
    for (size_t idx = begin; idx < end && !w->oom; idx++) {
        int32_t I[3] = {(int32_t)(idx / (nr * nr)), (int32_t)(idx / nr % nr), (int32_t)(idx % nr)};
        double ctr[3], r;
        cell_geometry(c, I, ROOT_STRIDE, ctr, &r);
        size_t n = sv_bvh_within(c->bvh, ctr, c->tau + r + MARGIN, w->root, w->root_cap);
        if (n > w->root_cap) {
            if (grow((void **)&w->root, &w->root_cap, n, sizeof(uint32_t))) {
                w->oom = 1;
                return;
            }
            n = sv_bvh_within(c->bvh, ctr, c->tau + r + MARGIN, w->root, w->root_cap);
        }
        if (n) refine(c, w, I, ROOT_STRIDE, 0, w->root, n);
    }
    size_t done = atomic_fetch_add(&c->roots_done, end - begin) + (end - begin);
    if (c->o->progress && tid == 0) {
        struct timespec ts;
        clock_gettime(CLOCK_MONOTONIC, &ts);
        double now = ts.tv_sec + 1e-9 * ts.tv_nsec;
        if (now >= c->next_report) {
            size_t nr = (size_t)c->nroot * c->nroot * c->nroot;
            fprintf(stderr, "\r  distances: %3.0f%%", 100.0 * (double)done / (double)nr);
            c->next_report = now + 0.5;
        }
    }
}

static int cmp_key(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return x < y ? -1 : x > y;
}

/* Sorts the union of the workers' points by (i, j, k) into out. */
static int gather(search_ctx *c, int nthreads, sv_sir *out)
{
    size_t n = 0;
    for (int t = 0; t < nthreads; t++) n += c->w[t].n;
    uint64_t *keys = malloc((n ? n : 1) * 2 * sizeof(uint64_t));
    out->ijk = malloc((n ? n : 1) * 3 * sizeof(int32_t));
    out->dist = malloc((n ? n : 1) * sizeof(float));
    if (!keys || !out->ijk || !out->dist) {
        free(keys);
        return sv_fail("out of memory for %zu grid points", n);
    }
    size_t m = 0;
    for (int t = 0; t < nthreads; t++) {
        const worker_out *w = &c->w[t];
        for (size_t i = 0; i < w->n; i++, m++) {
            const int32_t *p = w->ijk + 3 * i;
            keys[2 * m] = (uint64_t)p[0] << 42 | (uint64_t)p[1] << 21 | (uint64_t)p[2];
            uint32_t bits;
            memcpy(&bits, &w->dist[i], 4);
            keys[2 * m + 1] = bits;
        }
    }
    qsort(keys, n, 2 * sizeof(uint64_t), cmp_key);
    for (size_t i = 0; i < n; i++) {
        out->ijk[3 * i] = (int32_t)(keys[2 * i] >> 42);
        out->ijk[3 * i + 1] = (int32_t)(keys[2 * i] >> 21 & 0x1fffff);
        out->ijk[3 * i + 2] = (int32_t)(keys[2 * i] & 0x1fffff);
        uint32_t bits = (uint32_t)keys[2 * i + 1];
        memcpy(&out->dist[i], &bits, 4);
    }
    out->n = n;
    free(keys);
    return 0;
}

int sv_mesh_to_sir(const sv_mesh *m, const sv_sdf_opts *o, sv_sir *out, sv_sdf_stats *stats)
{
    memset(out, 0, sizeof *out);
    if (o->res < SV_RES_MIN || o->res > SV_RES_MAX)
        return sv_fail("resolution %d is out of range [%d, %d]", o->res, SV_RES_MIN, SV_RES_MAX);
    if (!(o->band > 0) || !isfinite(o->band)) return sv_fail("band must be a positive number");
    if (o->sign >= SV_SIGN_COUNT) return sv_fail("unknown sign method");

    sv_norm norm = o->norm ? *o->norm : sv_norm_compact(sv_norm_from_mesh(m));
    if (o->norm) { /* a shared grid must hold this mesh: the search covers [-1, 1]^3 only */
        double lo[3], hi[3], a[3], b[3];
        sv_mesh_bbox(m, lo, hi);
        sv_norm_apply(&norm, lo, a);
        sv_norm_apply(&norm, hi, b);
        for (int k = 0; k < 3; k++)
            if (!(a[k] >= -1.0 && b[k] <= 1.0))
                return sv_fail("the mesh lies outside the shared grid's box (axis %d: %.4g..%.4g of -1..1)", k, a[k], b[k]);
    }
    sv_mesh nm;
    if (sv_mesh_normalised(m, &norm, &nm)) return -1;
    int nthreads = o->threads > 0 ? o->threads : sv_default_threads();
    face_data *fd = malloc(nm.nfaces * sizeof *fd);
    double *vn = malloc((nm.nverts ? nm.nverts : 1) * 3 * sizeof *vn);
    worker_out *w = calloc((size_t)nthreads, sizeof *w);
    sv_bvh *bvh = NULL;
    int rc = -1;
    if (!fd || !vn || !w) {
        sv_fail("out of memory for a mesh of %zu faces", nm.nfaces);
        goto done;
    }
    size_t flipped = 0;
    if (o->sign != SV_SIGN_RAYS && orient_faces(&nm, &flipped)) goto done; /* ray parity needs no orientation */
    if (prepare_faces(&nm, fd, vn)) goto done;
    if (!(bvh = sv_bvh_build(nm.verts, nm.nverts, nm.faces, nm.nfaces))) goto done;

    search_ctx c = {o, bvh, fd, vn, sv_sir_spacing(o->res), sv_sir_tau(o->res, o->band),
                    (o->res + ROOT_STRIDE - 1) / ROOT_STRIDE, w, 0, 0};
    size_t nroots = (size_t)c.nroot * c.nroot * c.nroot;
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    c.next_report = ts.tv_sec + 1e-9 * ts.tv_nsec + 1.0; /* quiet for short runs */
    sv_parallel_for(nroots, 8, nthreads, search_roots, &c);
    if (o->progress && c.next_report > ts.tv_sec + 1e-9 * ts.tv_nsec + 1.0) fprintf(stderr, "\r  distances: 100%%\n");
    for (int t = 0; t < nthreads; t++)
        if (w[t].oom) {
            sv_fail("out of memory computing the narrow band");
            goto done;
        }
    if (gather(&c, nthreads, out)) goto done;
    out->res = o->res;
    out->band = o->band;
    out->norm = norm;
    if (stats) {
        memset(stats, 0, sizeof *stats);
        for (int t = 0; t < nthreads; t++) {
            stats->cells_tested += w[t].cells;
            stats->points_tested += w[t].points;
        }
        stats->faces_reoriented = flipped;
    }
    rc = 0;
done:
    if (w)
        for (int t = 0; t < nthreads; t++) {
            free(w[t].ijk);
            free(w[t].dist);
            free(w[t].root);
            for (int d = 0; d < 8; d++) free(w[t].lists[d].buf);
        }
    free(w);
    free(fd);
    free(vn);
    sv_bvh_free(bvh);
    sv_mesh_free(&nm);
    if (rc) sv_sir_free(out);
    return rc;
}
