/* Decoder fitting (src/train/fit.c) on a real mesh with the shipped default model: the
 * fitted update, applied, decodes the frame's own latents closer to it than the shipped
 * decoder does; the same run writes the same bytes twice; an update that cannot pay for
 * its bytes is not sent; chosen by the decoded error (check_error), the one sent is the
 * candidate that measured best, and it measures as the fitter said. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "backend.h"
#include "check.h"
#include "codec.h"
#include "decoder_update.h"
#include "error.h"
#include "fit.h"
#include "mesh_io.h"
#include "metrics.h"
#include "models.h"
#include "sdf.h"
#include "shapes.h"
#include "surface.h"

typedef struct one_frame {
    const sv_mesh *mesh;
    const sv_sdf_opts *o;
} one_frame;

static int frame_sir(void *user, uint32_t i, sv_sir *out)
{
    const one_frame *f = user;
    (void)i;
    return sv_mesh_to_sir(f->mesh, f->o, out, NULL);
}

/* Surface Chamfer-L1 of a .sirz's decode with model m against ref. */
static double decoded_error(const uint8_t *f, size_t n, const sv_snc_model *m, const sv_nn_backend *be,
                            const sv_eval_ref *ref)
{
    sv_sir out;
    sv_mesh dm = {0};
    sv_metrics met;
    double e = -1.0;
    if (sv_codec_decode(f, n, "frame", m, be, 0, &out, NULL, NULL) == 0) {
        if (sv_sir_mesh(&out, &dm) == 0 && sv_eval_test(ref, &dm, &met) == 0) e = met.surface_chamfer_l1;
        sv_mesh_free(&dm);
        sv_sir_free(&out);
    }
    CHECK(e >= 0.0, "decode: %s", sv_last_error());
    return e;
}

/* check_error for the one frame: its .sirz decoded with the default model changed by the
 * update, against ref; counts its calls. */
typedef struct by_error {
    const uint8_t *f;
    size_t fn;
    const sv_nn_backend *be;
    const sv_eval_ref *ref;
    int calls;
} by_error;

static int frame_error(void *user, const uint8_t *u, size_t un, const uint32_t *idx, int n, double *err)
{
    by_error *c = user;
    sv_snc_model cand;
    CHECK(n == 1 && idx[0] == 0, "check frames: %d, first %u", n, n ? idx[0] : 0);
    if (sv_model_open(NULL, &cand)) return -1;
    int rc = u ? sv_update_apply(u, un, "candidate", &cand) : 0;
    if (!rc) *err = decoded_error(c->f, c->fn, &cand, c->be, c->ref);
    sv_snc_model_free(&cand);
    c->calls++;
    return rc;
}

int main(int argc, char **argv)
{
    sv_mesh mesh;
    int ex = test_example_mesh(argc, argv, "test_fit", &mesh);
    if (ex) return ex;
    sv_sdf_opts o;
    sv_sdf_defaults(&o);
    o.res = 48;
    sv_snc_model m, fitted;
    sv_backend b;
    CHECK(sv_model_open(NULL, &m) == 0 && sv_model_open(NULL, &fitted) == 0, "%s", sv_last_error());
    CHECK(sv_backend_open(NULL, &b) == 0 && sv_backend_add_backward(&b) == 0, "%s", sv_last_error());
    one_frame fr = {&mesh, &o};
    sv_fit_opts fo;
    sv_fit_defaults(&fo, 1);
    fo.steps = 16; /* every step on the one frame */

    uint8_t *u1, *u2;
    size_t n1, n2;
    sv_fit_stats st;
    CHECK(sv_fit_decoder(&m, &b.be, 1.0, 1, frame_sir, &fr, &fo, &u1, &n1, &st) == 0, "%s", sv_last_error());
    CHECK(n1 > 0 && st.loss_last < st.loss_first, "update %zu bytes, loss %g -> %g", n1, st.loss_first, st.loss_last);
    CHECK(st.changed_weights + st.changed_biases > 0 && st.values == sv_update_count(&m), "%zu + %zu changes of %zu",
          st.changed_weights, st.changed_biases, st.values);
    CHECK(sv_fit_decoder(&m, &b.be, 1.0, 1, frame_sir, &fr, &fo, &u2, &n2, NULL) == 0 && n2 == n1 && !memcmp(u1, u2, n1),
          "two runs wrote different updates");
    free(u2);

    /* the frame's latents as the shipped encoder codes them, decoded by both decoders */
    CHECK(sv_update_apply(u1, n1, "update", &fitted) == 0, "%s", sv_last_error());
    sv_sir sir;
    uint8_t *f;
    size_t fn;
    CHECK(sv_mesh_to_sir(&mesh, &o, &sir, NULL) == 0, "%s", sv_last_error());
    CHECK(sv_codec_encode(&sir, &m, &b.be, 1.0, &f, &fn, NULL) == 0, "%s", sv_last_error());
    sv_eval_opts eo = sv_eval_defaults();
    eo.samples = 20000;
    sv_eval_ref *ref = sv_eval_ref_new(&mesh, &eo);
    double e_ship = decoded_error(f, fn, &m, &b.be, ref), e_fit = decoded_error(f, fn, &fitted, &b.be, ref);
    printf("surface Chamfer-L1 of the frame: shipped decoder %.6f, fitted %.6f (update %zu bytes)\n", e_ship, e_fit, n1);
    CHECK(e_fit < e_ship, "the fitted decoder is not closer: %g >= %g", e_fit, e_ship);

    /* worth a few bytes of frames, no update pays */
    fo.frame_bytes = 16;
    CHECK(sv_fit_decoder(&m, &b.be, 1.0, 1, frame_sir, &fr, &fo, &u2, &n2, &st) == 0 && n2 == 0 && !u2,
          "an update of %zu bytes sent for 16 bytes of frames", n2);

    /* chosen by the decoded error: the shipped decoder and three candidates measured */
    by_error be = {f, fn, &b.be, ref, 0};
    fo.frame_bytes = 1e6, fo.check_error = frame_error, fo.check_user = &be;
    CHECK(sv_fit_decoder(&m, &b.be, 1.0, 1, frame_sir, &fr, &fo, &u2, &n2, &st) == 0, "%s", sv_last_error());
    CHECK(be.calls == 4, "check_error called %d times", be.calls);
    CHECK(st.loss_shipped == e_ship, "the shipped decoder measured %g, decoded %g", st.loss_shipped, e_ship);
    CHECK(n2 > 0 && st.loss_sent < st.loss_shipped, "by error: update %zu bytes, %g -> %g", n2, st.loss_shipped,
          st.loss_sent);
    if (n2) {
        sv_snc_model sent;
        CHECK(sv_model_open(NULL, &sent) == 0 && sv_update_apply(u2, n2, "sent", &sent) == 0, "%s", sv_last_error());
        double e_sent = decoded_error(f, fn, &sent, &b.be, ref);
        printf("chosen by the decoded error: %zu bytes, changes of %d+ steps, %.6f -> %.6f\n", n2, st.threshold,
               e_ship, e_sent);
        CHECK(e_sent == st.loss_sent, "the sent update decodes to %g, measured %g", e_sent, st.loss_sent);
        sv_snc_model_free(&sent);
    }
    free(u2);

    free(f);
    free(u1);
    sv_eval_ref_free(ref);
    sv_sir_free(&sir);
    sv_backend_close(&b);
    sv_snc_model_free(&fitted);
    sv_snc_model_free(&m);
    sv_mesh_free(&mesh);
    return check_result("test_fit");
}
