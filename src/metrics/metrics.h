/* Distortion between a reference and a test surface, under two protocols.
 *
 * Paper protocol (DESIGN.md "Evaluation protocol"): both meshes in the reference's
 * normalised frame, n samples by area on each, every sample's distance to the nearest
 * sample of the other set. Even a mesh against itself scores above zero (the floor of
 * the protocol), because two sample sets of one surface do not coincide.
 *
 * Surface protocol: the same samples, each one's exact distance to the other mesh's
 * surface instead. It has no floor: a mesh against itself gives 0, and a copy moved by d
 * along a plane's normal gives d. */
#ifndef SIRVDB_METRICS_H
#define SIRVDB_METRICS_H

#include <stddef.h>
#include <stdint.h>

#include "mesh.h"
#include "sample.h"

#define SV_EVAL_SAMPLES 100000 /* per mesh, as the paper */
#define SV_EVAL_SEED 1
#define SV_FSCORE_THRESHOLD 0.005 /* normalised units */

typedef struct sv_eval_opts {
    size_t samples;   /* per mesh */
    uint64_t seed;    /* the reference and the test mesh use two streams of it */
    double threshold; /* F-score distance, normalised units */
    int threads;      /* <= 0: default; results do not depend on it */
} sv_eval_opts;

/* All distances in normalised units. "ref_to_test" means over the reference's samples. */
typedef struct sv_metrics {
    sv_norm norm;   /* the reference's normalisation, applied to both meshes */
    size_t samples; /* per mesh */
    /* paper protocol: nearest sample of the other set */
    double chamfer_l1; /* mean of ref_to_test and test_to_ref */
    double ref_to_test, test_to_ref;
    double precision; /* test samples within threshold of the reference */
    double recall;    /* reference samples within threshold of the test */
    double fscore;    /* 2 P R / (P + R), 0 when both are 0 */
    double normal_consistency; /* mean over both sets of |cos| to the nearest sample */
    double hausdorff;          /* largest distance in either direction */
    /* surface protocol: exact distance to the other surface */
    double surface_chamfer_l1;
    double surface_ref_to_test, surface_test_to_ref;
    double surface_precision, surface_recall, surface_fscore;
    double surface_hausdorff;
    /* one direction each: input parts missing from the output (ref -> test) and output
     * parts far from the input (test -> ref: spurious sheets or blobs) */
    double surface_hausdorff_ref_to_test, surface_hausdorff_test_to_ref;
} sv_metrics;

/* The defaults: SV_EVAL_SAMPLES, SV_EVAL_SEED, SV_FSCORE_THRESHOLD, default threads. */
sv_eval_opts sv_eval_defaults(void);

/* Both protocols for two meshes already in one frame, with samples drawn from each
 * (rs on ref, ts on test). Leaves norm zeroed and samples = rs->n (rs and ts may differ
 * in size). */
int sv_metrics_compute(const sv_mesh *ref, const sv_samples *rs, const sv_mesh *test,
                       const sv_samples *ts, double threshold, int threads, sv_metrics *out);

/* The whole evaluation of meshes in their input coordinates: validates both, normalises
 * them by the reference's bounding box, samples each, computes both protocols.
 * Fails with a clear error for a mesh without faces or without surface area. */
int sv_eval(const sv_mesh *ref, const sv_mesh *test, const sv_eval_opts *o, sv_metrics *out);

/* A reference prepared once (normalised, sampled, indexed) for several tests. */
typedef struct sv_eval_ref sv_eval_ref;

/* Validates and prepares ref under the options o; NULL with an error recorded on failure. */
sv_eval_ref *sv_eval_ref_new(const sv_mesh *ref, const sv_eval_opts *o);

/* sv_eval of the prepared reference against test: the very same figures. */
int sv_eval_test(const sv_eval_ref *r, const sv_mesh *test, sv_metrics *out);

/* Frees r (NULL is fine). */
void sv_eval_ref_free(sv_eval_ref *r);

#endif
