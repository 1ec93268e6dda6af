/* test_train: the SNC trainer (src/train/snc_train.c) on PoCL (its gradient is checked in
 * double precision by test_grad_net):
 * (1) overfitting one small crop drives the loss and the MAE down;
 * (2) the same seed gives bit-identical runs (two trainers, the host's loss terms on 3
 *     threads and on 1);
 * (3) export -> save -> load -> encode/decode; checkpoint save/load resumes exactly;
 *     truncated and flipped checkpoints are rejected;
 * (4) a step on the C reference backend gives the OpenCL step's loss and gradient (within
 *     float tolerance), and a backend without backward ops is refused.
 * Prints the step time of a larger crop. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "check.h"
#include "backend.h"
#include "clock.h"
#include "error.h"
#include "path_util.h"
#include "snc_arch.h"
#include "snc_net.h"
#include "snc_train.h"
#include "twin.h"

static int same_stats(const sv_train_stats *a, const sv_train_stats *b)
{
    return a->loss == b->loss && a->mae == b->mae && a->bce == b->bce && a->bits == b->bits &&
           a->grad_norm == b->grad_norm && a->voxels == b->voxels && a->latents == b->latents;
}

/* t: a fresh trainer with the default options */
static void overfit(sv_trainer *t, const sv_sparse *crop)
{
    if (!t) return;
    sv_train_opts o;
    sv_train_defaults(&o);
    o.lr = 1e-3;
    CHECK(sv_trainer_set_opts(t, &o) == 0, "%s", sv_last_error());
    sv_train_stats first = {0}, st = {0};
    double t0 = sv_now();
    int steps = 80;
    for (int s = 0; s < steps; s++) {
        if (sv_trainer_step(t, crop, &st)) {
            CHECK(0, "step %d: %s", s, sv_last_error());
            break;
        }
        if (s == 0) first = st;
    }
    double dt = sv_now() - t0;
    printf("overfit: %d steps on %zu voxels (%zu latents), %.1f ms/step: loss %.4f -> %.4f, mae %.4f -> %.4f, "
           "bce %.4f -> %.4f, bpv %.4f -> %.4f\n",
           steps, st.voxels, st.latents, 1e3 * dt / steps, first.loss, st.loss, first.mae, st.mae, first.bce,
           st.bce, first.bpv, st.bpv);
    CHECK(st.loss < 0.5 * first.loss, "loss %g -> %g", first.loss, st.loss);
    CHECK(st.mae < 0.5 * first.mae, "mae %g -> %g", first.mae, st.mae);
    CHECK(sv_trainer_steps(t) == (uint64_t)steps, "steps %llu", (unsigned long long)sv_trainer_steps(t));
    /* the FLOP count: at least the encoder's 10 full-resolution 16x16 SConv3 per input
     * voxel (x 6: forward and backward), the useful part no more than the nominal */
    double floor = 6.0 * 10 * 27 * 16 * 16 * (double)st.voxels;
    CHECK(st.flops >= floor && st.useful_flops > 0.3 * floor && st.useful_flops <= st.flops,
          "flops: nominal %.3g, useful %.3g, floor %.3g", st.flops, st.useful_flops, floor);
}

/* Two trainers of the same seed run bit-identically: a fresh one (kept in *pa) and b, an
 * older trainer (kernels are built once per trainer, seconds on PoCL) reset to a's state by
 * loading a checkpoint of a taken before its first step. */
static void determinism(const sv_snc_model *m, const sv_nn_backend *dev, const sv_sparse *crop, sv_trainer **pa,
                        sv_trainer *b, const char *ck)
{
    sv_train_opts o;
    sv_train_defaults(&o);
    o.lr = 1e-3, o.seed = 7;
    sv_trainer *a = NULL;
    CHECK(sv_trainer_create(&a, m, &o, dev) == 0, "%s", sv_last_error());
    *pa = a;
    if (!a || !b) return;
    CHECK(sv_trainer_save_state(a, ck) == 0 && sv_trainer_load_state(b, ck) == 0, "%s", sv_last_error());
    remove(ck);
    CHECK(sv_trainer_steps(b) == 0, "steps %llu", (unsigned long long)sv_trainer_steps(b));
    int same = 1;
    double bits0 = 0.0, bits1 = 0.0;
    for (int s = 0; s < 3; s++) {
        sv_train_stats x, y;
        setenv("SIRVDB_THREADS", "3", 1); /* the host's parallel loops must not change a bit */
        CHECK(sv_trainer_step(a, crop, &x) == 0, "%s", sv_last_error());
        setenv("SIRVDB_THREADS", "1", 1);
        CHECK(sv_trainer_step(b, crop, &y) == 0, "%s", sv_last_error());
        unsetenv("SIRVDB_THREADS");
        same &= same_stats(&x, &y);
        if (s == 0) bits0 = x.bits;
        if (s == 1) bits1 = x.bits;
    }
    size_t np;
    float *pa_ = sv_trainer_params(a, &np), *pb_ = sv_trainer_params(b, NULL);
    CHECK(same, "two runs of the same seed differ in their stats");
    CHECK(memcmp(pa_, pb_, np * sizeof *pa_) == 0, "two runs of the same seed differ in their parameters");
    CHECK(bits0 != bits1, "the noise did not change between steps (%g bits)", bits0);
    printf("determinism: %s\n", same ? "bit-identical" : "DIFFERENT");
}

static int write_bytes(const char *path, const unsigned char *b, size_t n)
{
    FILE *f = fopen(path, "wb");
    if (!f) return -1;
    size_t w = fwrite(b, 1, n, f);
    return fclose(f) == 0 && w == n ? 0 : -1;
}

/* a, b: the determinism test's trainers (same options, same state) */
static void export_and_checkpoint(sv_trainer *a, sv_trainer *b, const sv_nn_backend *dev, const sv_sparse *crop)
{
    if (!a || !b) return;
    char model_path[256], ck_path[256], bad_path[256];
    const char *tmp = getenv("TMPDIR") ? getenv("TMPDIR") : "/tmp";
    snprintf(model_path, sizeof model_path, "%s/test_train_%d.snc", tmp, (int)getpid());
    snprintf(ck_path, sizeof ck_path, "%s/test_train_%d.ckpt", tmp, (int)getpid());
    snprintf(bad_path, sizeof bad_path, "%s/test_train_%d_bad.ckpt", tmp, (int)getpid());
    sv_train_stats st;
    for (int s = 0; s < 2; s++) CHECK(sv_trainer_step(a, crop, &st) == 0, "%s", sv_last_error());
    uint64_t saved = sv_trainer_steps(a);

    /* export -> save -> load -> encode / decode */
    sv_snc_model e, l;
    CHECK(sv_trainer_export(a, &e) == 0, "%s", sv_last_error());
    CHECK(e.ncdf > 0, "no CDF tables exported");
    CHECK(sv_snc_model_save(&e, model_path) == 0, "%s", sv_last_error());
    CHECK(sv_snc_model_load(model_path, &l) == 0, "%s", sv_last_error());
    CHECK(memcmp(e.id, l.id, 32) == 0, "the loaded model's id differs from the exported one");
    const sv_nn_backend *be = dev;
    sv_sparse y = {0}, th = {0};
    size_t counts[8];
    CHECK(sv_snc_encode(be, &l, crop, &y, counts) == 0, "%s", sv_last_error());
    sv_snc_round(&y);
    CHECK(y.n > 0, "no latents");
    CHECK(y.n == st.latents, "encode gave %zu latents, the trainer %zu", y.n, st.latents);
    CHECK(sv_snc_decode(be, &l, &y, counts, 0, &th, NULL) == 0, "%s", sv_last_error());
    /* the top-k keeps the true count; the surface completion may add corners */
    CHECK(th.n >= crop->n, "decode gave %zu voxels of %zu", th.n, crop->n);
    sv_sparse_free(&y), sv_sparse_free(&th);
    sv_snc_model_free(&e), sv_snc_model_free(&l);
    remove(model_path);

    /* checkpoint: a fresh trainer resumes exactly */
    CHECK(sv_trainer_save_state(a, ck_path) == 0, "%s", sv_last_error());
    sv_trainer_set_lr(b, 0.5); /* restored from the checkpoint */
    {
        CHECK(sv_trainer_load_state(b, ck_path) == 0, "%s", sv_last_error());
        CHECK(sv_trainer_steps(b) == saved, "steps %llu after load", (unsigned long long)sv_trainer_steps(b));
        sv_train_stats x, z;
        CHECK(sv_trainer_step(a, crop, &x) == 0 && sv_trainer_step(b, crop, &z) == 0, "%s", sv_last_error());
        CHECK(same_stats(&x, &z), "the resumed step differs: loss %.17g vs %.17g", x.loss, z.loss);
        size_t np;
        const float *p1 = sv_trainer_params(a, &np), *p2 = sv_trainer_params(b, NULL);
        CHECK(memcmp(p1, p2, np * sizeof(float)) == 0,
              "parameters differ after the resumed step");
    }

    /* hostile checkpoints */
    unsigned char *buf = NULL;
    size_t n = 0;
    CHECK(sv_read_file(ck_path, (size_t)1 << 30, "checkpoint", &buf, &n) == 0, "%s", sv_last_error());
    if (buf && b) {
        size_t cuts[] = {0, 7, 8, 40, 79, 80, 81, n / 2, n - 5, n - 4, n - 1};
        for (size_t k = 0; k < sizeof cuts / sizeof cuts[0]; k++) {
            CHECK(write_bytes(bad_path, buf, cuts[k]) == 0, "write");
            CHECK(sv_trainer_load_state(b, bad_path) != 0, "a checkpoint cut at %zu bytes was accepted", cuts[k]);
        }
        size_t flips[] = {0, 5, 8, 12, 16, 20, 26, 35, 45, 60, 70, 76, 100, n / 3, n - 8, n - 2};
        for (size_t k = 0; k < sizeof flips / sizeof flips[0]; k++) {
            buf[flips[k]] ^= 0x10;
            CHECK(write_bytes(bad_path, buf, n) == 0, "write");
            CHECK(sv_trainer_load_state(b, bad_path) != 0, "a checkpoint with byte %zu flipped was accepted",
                  flips[k]);
            buf[flips[k]] ^= 0x10;
        }
        unsigned char *big = malloc(n + 3);
        memcpy(big, buf, n), memset(big + n, 0, 3);
        CHECK(write_bytes(bad_path, big, n + 3) == 0, "write");
        CHECK(sv_trainer_load_state(b, bad_path) != 0, "a checkpoint with trailing bytes was accepted");
        free(big);
        CHECK(sv_trainer_load_state(b, "/nonexistent/dir/x.ckpt") != 0, "a missing checkpoint was accepted");
        /* after all those failures b still works and still holds its state */
        sv_train_stats x, z;
        CHECK(sv_trainer_step(a, crop, &x) == 0 && sv_trainer_step(b, crop, &z) == 0, "%s", sv_last_error());
        CHECK(same_stats(&x, &z), "a rejected checkpoint changed the trainer");
    }
    free(buf);
    remove(ck_path), remove(bad_path);
    printf("export and checkpoint: done\n");
}

static void timing(const sv_snc_model *m, const sv_nn_backend *dev, double r)
{
    sv_sparse crop = {0};
    test_shell(&crop, r + 3, r);
    sv_train_opts o;
    sv_train_defaults(&o);
    sv_trainer *t = NULL;
    CHECK(sv_trainer_create(&t, m, &o, dev) == 0, "%s", sv_last_error());
    if (t) {
        sv_train_stats st;
        CHECK(sv_trainer_step(t, &crop, &st) == 0, "%s", sv_last_error()); /* warm-up */
        int steps = 3;
        double t0 = sv_now();
        for (int s = 0; s < steps; s++) CHECK(sv_trainer_step(t, &crop, &st) == 0, "%s", sv_last_error());
        double dt = (sv_now() - t0) / steps;
        printf("timing: %zu voxels (%zu latents): %.1f ms/step\n", crop.n, st.latents, 1e3 * dt);
    }
    sv_trainer_free(t);
    sv_sparse_free(&crop);
}

/* ||a - b|| / ||a|| and max |a - b| / max |a| over n floats */
static void rel_diff(const float *a, const float *b, size_t n, double *norm, double *worst)
{
    double d2 = 0.0, a2 = 0.0, dm = 0.0, am = 0.0;
    for (size_t i = 0; i < n; i++) {
        double d = (double)a[i] - (double)b[i];
        d2 += d * d, a2 += (double)a[i] * a[i];
        dm = fmax(dm, fabs(d)), am = fmax(am, fabs((double)a[i]));
    }
    *norm = a2 > 0.0 ? sqrt(d2 / a2) : sqrt(d2);
    *worst = am > 0.0 ? dm / am : dm;
}

/* (4) the same step on both backends. KEEP_GT: the pruning keeps exactly the true voxels,
 * so a logit that differs in its last bit cannot change which voxels the step sees. */
static void backends_agree(const sv_snc_model *m, const sv_nn_backend *cl, const sv_sparse *crop)
{
    sv_nn_backend ref;
    sv_nn_backend_ref(&ref);
    sv_train_opts o;
    sv_train_defaults(&o);
    o.lambda = 0.05, o.seed = 3;
    sv_trainer *a = NULL, *b = NULL;
    CHECK(sv_trainer_create(&a, m, &o, cl) == 0 && sv_trainer_create(&b, m, &o, &ref) == 0, "%s",
          sv_last_error());
    if (a && b) {
        sv_trainer_set_debug(a, SV_TRAIN_DBG_KEEP_GT);
        sv_trainer_set_debug(b, SV_TRAIN_DBG_KEEP_GT);
        sv_train_stats x, y;
        CHECK(sv_trainer_eval(a, crop, &x) == 0 && sv_trainer_eval(b, crop, &y) == 0, "%s", sv_last_error());
        size_t np;
        const float *ga = sv_trainer_grads(a), *gb = sv_trainer_grads(b);
        sv_trainer_params(a, &np);
        double norm, worst;
        rel_diff(ga, gb, np, &norm, &worst);
        double dl = fabs(x.loss - y.loss) / fabs(x.loss);
        CHECK(dl <= 1e-5, "loss: opencl %.9g, ref %.9g", x.loss, y.loss);
        CHECK(x.latents == y.latents && x.voxels == y.voxels, "the backends saw different tensors");
        CHECK(norm <= 1e-4 && worst <= 1e-3, "gradients differ: %.3g of the norm, worst %.3g of the largest",
              norm, worst);
        printf("backends: loss opencl %.9g, ref %.9g (rel %.2g); gradient rel diff %.2g of the norm, "
               "%.2g of the largest\n", x.loss, y.loss, dl, norm, worst);
    }
    sv_trainer_free(a), sv_trainer_free(b);

    /* an inference-only backend (no backward ops) is refused with a reason */
    sv_nn_backend fwd_only = *cl;
    fwd_only.sconv3_bwd_data = NULL;
    sv_trainer *c = NULL;
    CHECK(sv_trainer_create(&c, m, &o, &fwd_only) != 0 && c == NULL && strstr(sv_last_error(), "backward"),
          "a backend without backward ops was accepted");
}

/* (5) latent refinement's gradient (sv_trainer_decoder_grad) against a central difference
 * of its loss along a random direction. KEEP_GT and float weights: the voxels the loss sees
 * do not move with z, so the loss is smooth but for the MAE's kinks, which a step of h
 * rarely crosses. */
static void decoder_grad(const sv_snc_model *m, const sv_nn_backend *dev, const sv_sparse *crop)
{
    sv_train_opts o;
    sv_train_defaults(&o);
    sv_trainer *t = NULL;
    CHECK(sv_trainer_create(&t, m, &o, dev) == 0, "%s", sv_last_error());
    if (!t) return;
    sv_trainer_set_debug(t, SV_TRAIN_DBG_KEEP_GT | SV_TRAIN_DBG_NO_QUANT);
    sv_train_stats st;
    CHECK(sv_trainer_eval(t, crop, &st) == 0, "%s", sv_last_error());
    size_t nlat = st.latents, count = nlat * (size_t)m->arch.width;
    float *z = malloc(count * sizeof *z), *dir = malloc(count * sizeof *dir), *zp = malloc(count * sizeof *zp);
    float *dz = malloc(count * sizeof *dz), *scratch = malloc(count * sizeof *scratch);
    CHECK(z && dir && zp && dz && scratch, "out of memory");
    if (z && dir && zp && dz && scratch && !check_failures) {
        sv_train_noise(5, 1, z, count);
        sv_train_noise(5, 2, dir, count);
        for (size_t i = 0; i < count; i++) z[i] *= 6.0f, dir[i] *= 2.0f;
        sv_train_stats s0, sp, sm;
        CHECK(sv_trainer_decoder_grad(t, crop, z, nlat, dz, &s0) == 0, "%s", sv_last_error());
        double analytic = 0.0, h = 1e-2;
        for (size_t i = 0; i < count; i++) analytic += (double)dz[i] * (double)dir[i];
        for (size_t i = 0; i < count; i++) zp[i] = z[i] + (float)h * dir[i];
        CHECK(sv_trainer_decoder_grad(t, crop, zp, nlat, scratch, &sp) == 0, "%s", sv_last_error());
        for (size_t i = 0; i < count; i++) zp[i] = z[i] - (float)h * dir[i];
        CHECK(sv_trainer_decoder_grad(t, crop, zp, nlat, scratch, &sm) == 0, "%s", sv_last_error());
        double numeric = (sp.loss - sm.loss) / (2.0 * h), rel = fabs(numeric - analytic) / fabs(numeric);
        printf("decoder gradient along a random direction: analytic %.6g, central difference %.6g (rel %.2g)\n",
               analytic, numeric, rel);
        CHECK(s0.bpv == 0.0 && s0.loss > 0.0, "the decoder's loss has a rate term (%g) or none at all", s0.bpv);
        CHECK(rel <= 0.02, "decoder gradient: analytic %.6g, central difference %.6g", analytic, numeric);
        CHECK(sv_trainer_decoder_grad(t, crop, z, nlat + 1, dz, &s0) != 0, "a wrong latent count was accepted");
    }
    free(z), free(dir), free(zp), free(dz), free(scratch);
    sv_trainer_free(t);
}

int main(void)
{
    sv_backend dev_;
    CHECK(sv_backend_open(NULL, &dev_) == 0 && sv_backend_add_backward(&dev_) == 0, "%s", sv_last_error());
    if (check_failures) return check_result("test_train");
    const sv_nn_backend *dev = &dev_.be;
    sv_snc_arch arch = sv_snc_default_arch();
    sv_snc_model m;
    CHECK(sv_snc_model_init(&m, &arch, 11) == 0, "%s", sv_last_error());
    sv_sparse small = {0}, crop = {0};
    test_shell(&small, 5.0, 3.2);
    test_shell(&crop, 8.0, 5.5);
    printf("crops: %zu and %zu voxels\n", small.n, crop.n);

    double t0 = sv_now();
    sv_train_opts o;
    sv_train_defaults(&o);
    sv_trainer *t = NULL;
    CHECK(sv_trainer_create(&t, &m, &o, dev) == 0, "%s", sv_last_error());
    if (!t) return check_result("test_train");
    double t1 = sv_now();
    overfit(t, &crop);
    double t2 = sv_now();
    sv_trainer *a = NULL;
    char ck[256];
    snprintf(ck, sizeof ck, "%s/test_train_%d_0.ckpt", getenv("TMPDIR") ? getenv("TMPDIR") : "/tmp", (int)getpid());
    determinism(&m, dev, &crop, &a, t, ck); /* the larger: its BCE runs in several chunks */
    double t3 = sv_now();
    export_and_checkpoint(a, t, dev, &small);
    sv_trainer_free(a), sv_trainer_free(t);
    printf("times: create %.1f s, overfit %.1f s, determinism %.1f s, export/checkpoint %.1f s\n", t1 - t0,
           t2 - t1, t3 - t2, sv_now() - t3);
    backends_agree(&m, dev, &small);
    decoder_grad(&m, dev, &small);
    if (getenv("TEST_TRAIN_TIMING")) timing(&m, dev, atof(getenv("TEST_TRAIN_TIMING")));

    sv_sparse_free(&small), sv_sparse_free(&crop);
    sv_snc_model_free(&m);
    sv_backend_close(&dev_);
    return check_result("test_train");
}
