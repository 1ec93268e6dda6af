#include "metrics.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bvh.h"
#include "error.h"
#include "kdtree.h"
#include "parallel.h"

/* Samples per parallel chunk: enough to amortise the hand-out, small enough to balance. */
#define GRAIN 1024

/* Per-sample results of one direction (samples of one mesh against the other). */
typedef struct {
    const sv_samples *from;
    const sv_samples *to;     /* the other set, indexed by kd */
    const sv_kdtree *kd;      /* over to->p */
    const sv_bvh *bvh;        /* over the other mesh */
    double *d, *cosine, *sd;  /* sample distance, |cos| to its nearest sample, surface distance */
} direction;

static void direction_range(void *ctx, size_t begin, size_t end, int tid)
{
    (void)tid;
    const direction *dr = ctx;
    for (size_t i = begin; i < end; i++) {
        const double *p = dr->from->p + 3 * i, *n = dr->from->normal + 3 * i;
        double d2;
        size_t j = sv_kdtree_nearest(dr->kd, p, &d2);
        const double *m = dr->to->normal + 3 * j;
        double d = sqrt(d2);
        dr->d[i] = d;
        dr->cosine[i] = fabs(n[0] * m[0] + n[1] * m[1] + n[2] * m[2]);

        /* The nearest sample lies on the other surface, so the surface is no farther:
         * it bounds the search. The margin covers the rounding of the sample's position;
         * the bound only prunes, so the result is the same as an unbounded search. */
        double bound = d * (1 + 1e-9) + 1e-12;
        sv_closest hit;
        if (!sv_bvh_closest(dr->bvh, p, bound * bound, &hit))
            sv_bvh_closest(dr->bvh, p, INFINITY, &hit);
        dr->sd[i] = sqrt(hit.d2);
    }
}

/* Mean, largest value and fraction below threshold of v[0..n), summed in index order so
 * the result does not depend on how the work was split. */
static void summarise(const double *v, size_t n, double threshold, double *mean, double *max,
                      double *below)
{
    double sum = 0, hi = 0;
    size_t in = 0;
    for (size_t i = 0; i < n; i++) {
        sum += v[i];
        if (v[i] > hi) hi = v[i];
        in += v[i] < threshold;
    }
    *mean = sum / (double)n;
    *max = hi;
    *below = (double)in / (double)n;
}

static double fscore(double p, double r) { return p + r > 0 ? 2 * p * r / (p + r) : 0; }

/* The four search structures, built concurrently since they are independent:
 * tasks 0 and 1 are the BVHs (the slowest, so they start first), 2 and 3 the k-d trees;
 * even tasks are the reference's. Errors are recorded per thread, so each task keeps its
 * own message. */
typedef struct {
    const sv_mesh *mesh[2];
    const sv_samples *samples[2];
    sv_bvh *bvh[2];
    sv_kdtree *kd[2];
    char err[4][256];
} structures;

static void build_range(void *ctx, size_t begin, size_t end, int tid)
{
    (void)tid;
    structures *st = ctx;
    for (size_t task = begin; task < end; task++) {
        int side = (int)(task & 1), ok;
        if (task < 2) {
            const sv_mesh *m = st->mesh[side];
            ok = (st->bvh[side] = sv_bvh_build(m->verts, m->nverts, m->faces, m->nfaces)) != NULL;
        } else {
            const sv_samples *s = st->samples[side];
            ok = (st->kd[side] = sv_kdtree_build(s->p, s->n)) != NULL;
        }
        if (!ok) snprintf(st->err[task], sizeof st->err[task], "%s", sv_last_error());
    }
}

int sv_metrics_compute(const sv_mesh *ref, const sv_samples *rs, const sv_mesh *test,
                       const sv_samples *ts, double threshold, int threads, sv_metrics *out)
{
    memset(out, 0, sizeof *out);
    if (rs->n == 0 || ts->n == 0) return sv_fail("no samples to evaluate");
    int rc = -1;
    structures st = {{ref, test}, {rs, ts}, {NULL, NULL}, {NULL, NULL}, {""}};
    sv_parallel_for(4, 1, threads, build_range, &st);
    double *buf = NULL;
    for (int task = 0; task < 4; task++) {
        int built = task < 2 ? st.bvh[task & 1] != NULL : st.kd[task & 1] != NULL;
        if (!built) {
            sv_fail("%s", st.err[task]);
            goto done;
        }
    }
    buf = malloc(3 * (rs->n + ts->n) * sizeof *buf);
    if (!buf) {
        sv_fail("out of memory for %zu samples", rs->n + ts->n);
        goto done;
    }

    /* Forward: reference samples against the test set and mesh; backward: the reverse. */
    direction fwd = {rs, ts, st.kd[1], st.bvh[1], buf, buf + rs->n, buf + 2 * rs->n};
    double *bb = buf + 3 * rs->n;
    direction bwd = {ts, rs, st.kd[0], st.bvh[0], bb, bb + ts->n, bb + 2 * ts->n};
    sv_parallel_for(rs->n, GRAIN, threads, direction_range, &fwd);
    sv_parallel_for(ts->n, GRAIN, threads, direction_range, &bwd);

    double fmax, bmax, fin, bin, fcos, bcos, unused;
    out->samples = rs->n;
    summarise(fwd.d, rs->n, threshold, &out->ref_to_test, &fmax, &fin);
    summarise(bwd.d, ts->n, threshold, &out->test_to_ref, &bmax, &bin);
    out->chamfer_l1 = 0.5 * (out->ref_to_test + out->test_to_ref);
    out->precision = bin;
    out->recall = fin;
    out->fscore = fscore(bin, fin);
    out->hausdorff = fmax > bmax ? fmax : bmax;
    summarise(fwd.cosine, rs->n, 0, &fcos, &unused, &unused);
    summarise(bwd.cosine, ts->n, 0, &bcos, &unused, &unused);
    out->normal_consistency = 0.5 * (fcos + bcos);

    summarise(fwd.sd, rs->n, threshold, &out->surface_ref_to_test, &fmax, &fin);
    summarise(bwd.sd, ts->n, threshold, &out->surface_test_to_ref, &bmax, &bin);
    out->surface_chamfer_l1 = 0.5 * (out->surface_ref_to_test + out->surface_test_to_ref);
    out->surface_precision = bin;
    out->surface_recall = fin;
    out->surface_fscore = fscore(bin, fin);
    out->surface_hausdorff = fmax > bmax ? fmax : bmax;
    out->surface_hausdorff_ref_to_test = fmax;
    out->surface_hausdorff_test_to_ref = bmax;
    rc = 0;
done:
    free(buf);
    for (int side = 0; side < 2; side++) {
        sv_bvh_free(st.bvh[side]);
        sv_kdtree_free(st.kd[side]);
    }
    return rc;
}

sv_eval_opts sv_eval_defaults(void)
{
    sv_eval_opts o = {SV_EVAL_SAMPLES, SV_EVAL_SEED, SV_FSCORE_THRESHOLD, 0};
    return o;
}

/* A copy of m in the normalised frame of n. Floats, like the input: the BVH and the
 * sampler then see the very same triangles. */
static int normalised_copy(const sv_mesh *m, const sv_norm *n, sv_mesh *out)
{
    if (sv_mesh_alloc(out, m->nverts, m->nfaces)) return -1;
    memcpy(out->faces, m->faces, 3 * m->nfaces * sizeof *m->faces);
    for (size_t v = 0; v < m->nverts; v++) {
        double in[3] = {m->verts[3 * v], m->verts[3 * v + 1], m->verts[3 * v + 2]}, o[3];
        sv_norm_apply(n, in, o);
        for (int k = 0; k < 3; k++) out->verts[3 * v + k] = (float)o[k];
    }
    return 0;
}

/* Puts "what: " in front of the last error. */
static int fail_with_prefix(const char *what)
{
    char msg[512];
    snprintf(msg, sizeof msg, "%s", sv_last_error());
    return sv_fail("%s: %s", what, msg);
}

int sv_eval(const sv_mesh *ref, const sv_mesh *test, const sv_eval_opts *o, sv_metrics *out)
{
    memset(out, 0, sizeof *out);
    if (sv_mesh_validate(ref, "reference mesh") || sv_mesh_validate(test, "test mesh"))
        return -1;
    sv_norm norm = sv_norm_from_mesh(ref);
    sv_mesh nref = {0}, ntest = {0};
    sv_samples rs = {0}, ts = {0};
    int rc = -1;
    if (normalised_copy(ref, &norm, &nref) || normalised_copy(test, &norm, &ntest)) goto done;
    /* Streams 0 and 1: the two sets are independent even for identical meshes. */
    if (sv_sample_surface(&nref, o->samples, o->seed, 0, &rs)) {
        fail_with_prefix("reference mesh");
        goto done;
    }
    if (sv_sample_surface(&ntest, o->samples, o->seed, 1, &ts)) {
        fail_with_prefix("test mesh");
        goto done;
    }
    if (sv_metrics_compute(&nref, &rs, &ntest, &ts, o->threshold, o->threads, out)) goto done;
    out->norm = norm;
    rc = 0;
done:
    sv_samples_free(&rs);
    sv_samples_free(&ts);
    sv_mesh_free(&nref);
    sv_mesh_free(&ntest);
    return rc;
}
