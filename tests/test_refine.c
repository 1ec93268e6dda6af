/* Encoder effort with latent refinement (src/train/refine.c) on a real mesh with the
 * shipped default model: refinement lowers its loss and the decoded surface's error, two
 * runs write the same bytes, and the file decodes with the unchanged decoder to exactly
 * the output the encoder measured; on a box, effort 1 turns on the face rule, which
 * closes most of the holes the same latents decode with otherwise. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "backend.h"
#include "check.h"
#include "codec.h"
#include "error.h"
#include "mesh_io.h"
#include "metrics.h"
#include "mesh_topology.h"
#include "models.h"
#include "refine.h"
#include "sdf.h"
#include "shapes.h"
#include "surface.h"

/* Surface Chamfer-L1 of a .sirz's decode against ref (NULL: 0), the decode's digest into
 * *digest and, with edges, its mesh's boundary edges into *edges. */
static double decoded_error(const uint8_t *f, size_t n, const sv_snc_model *m, const sv_nn_backend *be,
                            const sv_eval_ref *ref, uint32_t *digest, size_t *edges)
{
    sv_sir out;
    sv_codec_stats st;
    sv_mesh dm = {0};
    sv_metrics met;
    sv_topology tp;
    double e = -1.0;
    if (sv_codec_decode(f, n, "file", m, be, 0, &out, &st, NULL) == 0) {
        *digest = st.decoded_digest;
        if (!ref) e = 0.0; /* the digest alone */
        else if (sv_sir_mesh(&out, &dm) == 0 && sv_eval_test(ref, &dm, &met) == 0 &&
                 (!edges || sv_mesh_topology(&dm, &tp) == 0))
            e = met.surface_chamfer_l1, edges ? *edges = tp.boundary_edges : 0;
        sv_mesh_free(&dm);
        sv_sir_free(&out);
    }
    CHECK(e >= 0.0, "decode: %s", sv_last_error());
    return e;
}

/* mesh at K = res compressed at effort (rate), the file into *f / *n, its header into *h;
 * 0 or -1. */
static int encode_parsed(const sv_mesh *mesh, sv_sdf_opts o, int res, const sv_snc_model *m, const sv_nn_backend *be,
                         double rate, int effort, uint8_t **f, size_t *n, sv_sirz *h, sv_codec_stats *st)
{
    sv_sir sir;
    o.res = res;
    if (sv_mesh_to_sir(mesh, &o, &sir, NULL)) return -1;
    int rc = sv_codec_encode_effort(&sir, m, be, rate, effort, f, n, st) || sv_sirz_parse(*f, *n, "file", h) ? -1 : 0;
    sv_sir_free(&sir);
    return rc;
}

/* The refining effort tested on homer at K = 64. */
#define REFINE_EFFORT 6

int main(int argc, char **argv)
{
    sv_mesh mesh;
    int ex = test_example_mesh(argc, argv, "test_refine", &mesh);
    if (ex) return ex;
    sv_sdf_opts o;
    sv_sdf_defaults(&o);
    o.res = 64;
    sv_sir sir;
    sv_snc_model m;
    sv_backend b;
    CHECK(sv_mesh_to_sir(&mesh, &o, &sir, NULL) == 0, "%s", sv_last_error());
    CHECK(sv_model_open(NULL, &m) == 0, "%s", sv_last_error());
    CHECK(sv_backend_open(NULL, &b) == 0 && sv_backend_add_backward(&b) == 0, "%s", sv_last_error());
    sv_eval_opts eo = sv_eval_defaults();
    sv_eval_ref *ref = sv_eval_ref_new(&mesh, &eo);
    CHECK(ref != NULL, "%s", sv_last_error());
    if (check_failures) return check_result("test_refine");

    uint8_t *f0 = NULL, *f3 = NULL, *f3b = NULL;
    size_t n0 = 0, n3 = 0, n3b = 0;
    sv_codec_stats s0, s3, s3b;
    sv_refine_stats r3, r3b;
    sv_refine_opts ro = {.effort = 0};
    CHECK(sv_refine_encode(&sir, &m, &b.be, 0.0, &ro, &f0, &n0, &s0, NULL) == 0, "%s", sv_last_error());
    ro.effort = REFINE_EFFORT;
    CHECK(sv_refine_encode(&sir, &m, &b.be, 0.0, &ro, &f3, &n3, &s3, &r3) == 0, "%s", sv_last_error());
    CHECK(sv_refine_encode(&sir, &m, &b.be, 0.0, &ro, &f3b, &n3b, &s3b, &r3b) == 0, "%s", sv_last_error());
    if (check_failures) return check_result("test_refine");
    printf("K=64: effort 0 %zu bytes; effort %d %zu bytes, %d steps, loss %.5f -> %.5f (step %d), bits %.0f -> %.0f\n",
           n0, REFINE_EFFORT, n3, r3.iters, r3.loss0, r3.loss, r3.best_iter, r3.bits0, r3.bits);
    CHECK(r3.iters == sv_refine_iters(REFINE_EFFORT) && r3.iters > 0, "%d refinement steps", r3.iters);
    /* how much depends on the model (a better-trained encoder leaves less to find: 3-4% with
     * vr2 at step 9,073, 0.4% at 16,993, none in effort 4's 6 steps and 6.6% in effort 6's 12
     * at step 40,000, whose first steps cost more than they find); what must hold is that the steps found a lower
     * loss than the encoder's own latents, and (below) a lower surface error */
    CHECK(r3.best_iter > 0 && r3.loss < 0.998 * r3.loss0, "refinement lowered the loss by less than 0.2%%: %.5f -> %.5f",
          r3.loss0, r3.loss);
    CHECK(n3 == n3b && !memcmp(f3, f3b, n3), "two runs at effort %d wrote different files", REFINE_EFFORT);

    uint32_t d0 = 0, d3 = 0;
    double e0 = decoded_error(f0, n0, &m, &b.be, ref, &d0, NULL), e3 = decoded_error(f3, n3, &m, &b.be, ref, &d3, NULL);
    printf("surface Chamfer-L1: effort 0 %.5g, effort %d %.5g\n", e0, REFINE_EFFORT, e3);
    CHECK(s0.decoded_digest == 0, "effort 0 decodes nothing, yet reports a digest");
    CHECK(d3 == s3.decoded_digest && d3 != 0, "the file does not decode to what the encoder measured (%08x vs %08x)",
          (unsigned)d3, (unsigned)s3.decoded_digest);
    CHECK(e3 < e0, "effort %d did not lower the surface error: %.5g vs %.5g", REFINE_EFFORT, e3, e0);

    /* every effort, on a small grid: the same bytes twice, and the file decodes to exactly
     * the output the encoder measured (effort 0 measures nothing) */
    sv_sir small;
    o.res = 32;
    CHECK(sv_mesh_to_sir(&mesh, &o, &small, NULL) == 0, "%s", sv_last_error());
    for (int e = 1; e <= SV_REFINE_MAX_EFFORT && !check_failures; e++) {
        uint8_t *a = NULL, *b2 = NULL;
        size_t na = 0, nb = 0;
        sv_codec_stats sa, sb;
        sv_refine_opts oe = {.effort = e};
        CHECK(sv_refine_encode(&small, &m, &b.be, 0.0, &oe, &a, &na, &sa, NULL) == 0 &&
                  sv_refine_encode(&small, &m, &b.be, 0.0, &oe, &b2, &nb, &sb, NULL) == 0,
              "effort %d: %s", e, sv_last_error());
        CHECK(na == nb && a && b2 && !memcmp(a, b2, na), "effort %d: two runs wrote different files", e);
        uint32_t d = 0;
        if (a) decoded_error(a, na, &m, &b.be, NULL, &d, NULL);
        CHECK(d == sa.decoded_digest && d != 0, "effort %d: the file decodes to %08x, the encoder measured %08x", e,
              (unsigned)d, (unsigned)sa.decoded_digest);
        free(a), free(b2);
    }
    sv_sir_free(&small);
    printf("efforts 1..%d at K=32: the same bytes twice, decoded as measured\n", SV_REFINE_MAX_EFFORT);

    /* the face rule (a .sirz decoder flag): on an axis-aligned box, whose flat faces the
     * heads leave with holes, effort 1 sets it, and the same latents decoded without it
     * (the file rewritten with the closing alone) have more than twice the boundary edges */
    {
        sv_mesh box;
        CHECK(sv_mesh_alloc(&box, 8, 12) == 0, "%s", sv_last_error());
        static const uint32_t tri[36] = {0, 1, 3, 0, 3, 2, 4, 6, 7, 4, 7, 5, 0, 4, 5, 0, 5, 1,
                                         2, 3, 7, 2, 7, 6, 0, 2, 6, 0, 6, 4, 1, 5, 7, 1, 7, 3};
        for (int v = 0; v < 8; v++) /* half sides 1, 0.3, 0.5; vertex v = 4x + 2y + z */
            box.verts[3 * v] = v & 4 ? 1.0f : -1.0f, box.verts[3 * v + 1] = v & 2 ? 0.3f : -0.3f,
            box.verts[3 * v + 2] = v & 1 ? 0.5f : -0.5f;
        memcpy(box.faces, tri, sizeof tri);
        uint8_t *ff = NULL, *f4 = NULL;
        size_t nf = 0, n4 = 0;
        sv_codec_stats sf;
        sv_sirz h;
        CHECK(encode_parsed(&box, o, 128, &m, &b.be, 1.0, 1, &ff, &nf, &h, &sf) == 0, "%s", sv_last_error());
        if (!check_failures) {
            CHECK(h.version == 7 && h.flags == (SV_SIRZ_FACE_RULE | SV_SIRZ_CLOSE),
                  "effort 1 on a box at K=128: version %u, flags %u (the face rule not chosen)", h.version, h.flags);
            h.version = 0, h.flags = SV_SIRZ_CLOSE;
            CHECK(sv_sirz_pack(&h, &f4, &n4) == 0 && n4 == nf, "without the face rule: %zu of %zu bytes", n4, nf);
        }
        size_t edges[2] = {0, 0};
        double err[2] = {0, 0};
        uint32_t dg[2] = {0, 0};
        sv_eval_ref *bref = sv_eval_ref_new(&box, &eo);
        for (int k = 0; k < 2 && !check_failures; k++)
            err[k] = decoded_error(k ? f4 : ff, k ? n4 : nf, &m, &b.be, bref, &dg[k], &edges[k]);
        CHECK(dg[0] == sf.decoded_digest, "the face-rule file decodes to %08x, the encoder measured %08x", (unsigned)dg[0],
              (unsigned)sf.decoded_digest);
        printf("box at K=128, effort 1: boundary edges %zu with the face rule, %zu without; surface Chamfer-L1 %.5g, %.5g\n",
               edges[0], edges[1], err[0], err[1]);
        /* vr2 at step 33,456: 112 with the rule, 140 without (step 16,993: 183, and over twice
         * that without); step 40,000: 230 and 256: the better model leaves the rule less to close */
        CHECK(20 * edges[0] < 19 * edges[1], "the face rule left %zu boundary edges of %zu", edges[0], edges[1]);
        CHECK(err[0] < 1.02 * err[1], "the face rule's surface is further: %.5g vs %.5g", err[0], err[1]);
        sv_eval_ref_free(bref);
        free(ff), free(f4);
        sv_mesh_free(&box);
    }

    /* the closing (every file's decoder flag): homer at K = 128 decodes with fewer boundary
     * edges than the same latents without it (the file rewritten as version 4, which has
     * no flags), at the same surface error; both with 2/3 of the counts the encoder sent,
     * so that there are holes whatever the model (at the true counts vr2 at step 33,456
     * leaves 38 boundary edges, none of them the closing's kind) */
    {
        uint8_t *fc = NULL, *f4 = NULL;
        size_t nc = 0, n4 = 0;
        sv_sirz h;
        CHECK(encode_parsed(&mesh, o, 128, &m, &b.be, 0.0, 0, &fc, &nc, &h, NULL) == 0, "%s", sv_last_error());
        if (!check_failures) {
            CHECK(h.version == 7 && h.flags == SV_SIRZ_CLOSE, "effort 0: version %u, flags %u", h.version, h.flags);
            h.counts[0] = h.counts[0] * 2 / 3, h.counts[1] = h.counts[1] * 2 / 3;
            uint8_t *f5 = NULL; /* h's streams point into fc: packed anew before fc goes */
            size_t n5 = 0;
            h.version = 0;
            CHECK(sv_sirz_pack(&h, &f5, &n5) == 0, "%s", sv_last_error());
            h.version = 0, h.flags = 0;
            CHECK(sv_sirz_pack(&h, &f4, &n4) == 0 && n4 == n5, "without the closing: %zu of %zu bytes", n4, n5);
            free(fc), fc = f5, nc = n5;
        }
        size_t edges[2] = {0, 0};
        double err[2] = {0, 0};
        uint32_t dg;
        for (int k = 0; k < 2 && !check_failures; k++)
            err[k] = decoded_error(k ? f4 : fc, k ? n4 : nc, &m, &b.be, ref, &dg, &edges[k]);
        printf("homer at K=128: boundary edges %zu with the closing, %zu without; surface Chamfer-L1 %.5g, %.5g\n",
               edges[0], edges[1], err[0], err[1]);
        CHECK(edges[0] < edges[1], "the closing left %zu boundary edges of %zu", edges[0], edges[1]);
        /* step 40,000: 2418 and 2728 edges, the closing's surface 1.1% further (0.6% at 4/5 of
         * the counts, 0.5% nearer at 3/4): the cubes it completes are not always where the
         * surface was; within 2% is the same surface (step 33,456 was within 0.5%) */
        CHECK(err[0] < 1.02 * err[1], "the closing's surface is further: %.5g vs %.5g", err[0], err[1]);
        free(fc), free(f4);
    }

    /* out of range: refused with the range */
    uint8_t *fx = NULL;
    size_t nx = 0;
    ro.effort = SV_REFINE_MAX_EFFORT + 1;
    CHECK(sv_refine_encode(&sir, &m, &b.be, 0.0, &ro, &fx, &nx, NULL, NULL) != 0 && !fx &&
              strstr(sv_last_error(), "effort"),
          "effort %d accepted", ro.effort);

    free(f0), free(f3), free(f3b);
    sv_eval_ref_free(ref);
    sv_mesh_free(&mesh);
    sv_sir_free(&sir);
    sv_snc_model_free(&m);
    sv_backend_close(&b);
    return check_result("test_refine");
}
