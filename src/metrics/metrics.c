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

/* One side of a comparison: a mesh, samples drawn on it, and the search structures
 * over both (a BVH over the mesh, a k-d tree over the samples). */
typedef struct {
    const sv_mesh *mesh;
    const sv_samples *samples;
    sv_bvh *bvh;
    sv_kdtree *kd;
} side;

/* Builds the structures of n sides concurrently (they are independent): tasks
 * [0, n) are the BVHs (the slowest, so they start first), [n, 2n) the k-d trees.
 * Errors are recorded per thread, so each task keeps its own message. */
typedef struct {
    side *sides[2];
    int n;
    char err[4][256];
} structures;

static void build_range(void *ctx, size_t begin, size_t end, int tid)
{
    (void)tid;
    structures *st = ctx;
    for (size_t task = begin; task < end; task++) {
        side *sd = st->sides[task % (size_t)st->n];
        int ok;
        if (task < (size_t)st->n) {
            const sv_mesh *m = sd->mesh;
            ok = (sd->bvh = sv_bvh_build(m->verts, m->nverts, m->faces, m->nfaces)) != NULL;
        } else {
            ok = (sd->kd = sv_kdtree_build(sd->samples->p, sd->samples->n)) != NULL;
        }
        if (!ok) snprintf(st->err[task], sizeof st->err[task], "%s", sv_last_error());
    }
}

static void side_free(side *sd)
{
    sv_bvh_free(sd->bvh);
    sv_kdtree_free(sd->kd);
    sd->bvh = NULL;
    sd->kd = NULL;
}

/* Builds the structures of a (and of b when not NULL); on failure frees them all. */
static int sides_build(side *a, side *b, int threads)
{
    structures st = {{a, b}, b ? 2 : 1, {""}};
    for (int i = 0; i < st.n; i++)
        if (st.sides[i]->samples->n == 0) return sv_fail("no samples to evaluate");
    sv_parallel_for(2 * (size_t)st.n, 1, threads, build_range, &st);
    for (int task = 0; task < 2 * st.n; task++) {
        const side *sd = st.sides[task % st.n];
        if (!(task < st.n ? sd->bvh != NULL : sd->kd != NULL)) {
            sv_fail("%s", st.err[task]);
            for (int i = 0; i < st.n; i++) side_free(st.sides[i]);
            return -1;
        }
    }
    return 0;
}

/* Both protocols between two built sides. */
static int compare(const side *ref, const side *test, double threshold, int threads, sv_metrics *out)
{
    memset(out, 0, sizeof *out);
    const sv_samples *rs = ref->samples, *ts = test->samples;
    double *buf = malloc(3 * (rs->n + ts->n) * sizeof *buf);
    if (!buf) return sv_fail("out of memory for %zu samples", rs->n + ts->n);

    /* Forward: reference samples against the test set and mesh; backward: the reverse. */
    direction fwd = {rs, ts, test->kd, test->bvh, buf, buf + rs->n, buf + 2 * rs->n};
    double *bb = buf + 3 * rs->n;
    direction bwd = {ts, rs, ref->kd, ref->bvh, bb, bb + ts->n, bb + 2 * ts->n};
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
    free(buf);
    return 0;
}

int sv_metrics_compute(const sv_mesh *ref, const sv_samples *rs, const sv_mesh *test,
                       const sv_samples *ts, double threshold, int threads, sv_metrics *out)
{
    memset(out, 0, sizeof *out);
    side r = {ref, rs, NULL, NULL}, t = {test, ts, NULL, NULL};
    if (sides_build(&r, &t, threads)) return -1;
    int rc = compare(&r, &t, threshold, threads, out);
    side_free(&r);
    side_free(&t);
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

struct sv_eval_ref {
    sv_eval_opts opts;
    sv_norm norm;
    sv_mesh mesh; /* in its own normalised frame */
    sv_samples samples;
    side side;
};

void sv_eval_ref_free(sv_eval_ref *r)
{
    if (!r) return;
    side_free(&r->side);
    sv_samples_free(&r->samples);
    sv_mesh_free(&r->mesh);
    free(r);
}

sv_eval_ref *sv_eval_ref_new(const sv_mesh *ref, const sv_eval_opts *o)
{
    if (sv_mesh_validate(ref, "reference mesh")) return NULL;
    sv_eval_ref *r = calloc(1, sizeof *r);
    if (!r) {
        sv_fail("out of memory");
        return NULL;
    }
    r->opts = *o;
    r->norm = sv_norm_from_mesh(ref);
    /* Stream 0 for the reference, 1 for every test: the two sets are independent even
     * for identical meshes, and each test sees the same reference samples. */
    if (normalised_copy(ref, &r->norm, &r->mesh)) goto fail;
    if (sv_sample_surface(&r->mesh, o->samples, o->seed, 0, &r->samples)) {
        fail_with_prefix("reference mesh");
        goto fail;
    }
    r->side = (side){&r->mesh, &r->samples, NULL, NULL};
    if (sides_build(&r->side, NULL, o->threads)) goto fail;
    return r;
fail:
    sv_eval_ref_free(r);
    return NULL;
}

int sv_eval_test(const sv_eval_ref *r, const sv_mesh *test, sv_metrics *out)
{
    memset(out, 0, sizeof *out);
    if (sv_mesh_validate(test, "test mesh")) return -1;
    sv_mesh ntest = {0};
    sv_samples ts = {0};
    side t = {&ntest, &ts, NULL, NULL};
    int rc = -1;
    if (normalised_copy(test, &r->norm, &ntest)) goto done;
    if (sv_sample_surface(&ntest, r->opts.samples, r->opts.seed, 1, &ts)) {
        fail_with_prefix("test mesh");
        goto done;
    }
    if (sides_build(&t, NULL, r->opts.threads)) goto done;
    if (compare(&r->side, &t, r->opts.threshold, r->opts.threads, out)) goto done;
    out->norm = r->norm;
    rc = 0;
done:
    side_free(&t);
    sv_samples_free(&ts);
    sv_mesh_free(&ntest);
    return rc;
}

int sv_eval(const sv_mesh *ref, const sv_mesh *test, const sv_eval_opts *o, sv_metrics *out)
{
    memset(out, 0, sizeof *out);
    /* both checked before any work, so a bad test mesh fails at once */
    if (sv_mesh_validate(ref, "reference mesh") || sv_mesh_validate(test, "test mesh")) return -1;
    sv_eval_ref *r = sv_eval_ref_new(ref, o);
    if (!r) return -1;
    int rc = sv_eval_test(r, test, out);
    sv_eval_ref_free(r);
    return rc;
}
