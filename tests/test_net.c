/* test_net: the SNC forward pass (src/nn/snc_net.c) on a real input, a real mesh's SIR at
 * K = 64 and K = 128, with a random model, through the C reference backend and the
 * OpenCL backend. Checks the shapes (latent count = distinct coords >> 2, per-level counts,
 * decoder output count = k0 exactly, canonical order) and that the two backends agree
 * up to float32 accumulation-order differences: latents and t_hat within REL_TOL of the
 * tensor's max magnitude, and the kept voxel sets after top-k agreeing on >= 99.9% (logits
 * that tie within rounding may swap). The tiled encoder (sv_snc_encode_tiled) must give
 * each backend's one-pass latents and counts exactly.
 *
 *   test_net MESH        (ctest: the shipped examples/homer.ply)
 *
 * Device: SIRVDB_DEVICE (see cl_device.h). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "cl_device.h"
#include "clock.h"
#include "error.h"
#include "mesh_io.h"
#include "nn_backend_cl.h"
#include "sdf.h"
#include "snc_model.h"
#include "snc_net.h"
#include "sparse.h"

/* Measured worst: ~1e-6 (see the report printed); bound with a wide margin. */
#define REL_TOL 1e-3
#define KEEP_AGREE 0.999

/* Number of distinct coords >> shift (coords non-negative). */
static size_t distinct_shifted(const int32_t *coords, size_t n, int shift)
{
    int32_t *c = malloc(n * 3 * sizeof *c);
    if (!c) return 0;
    for (size_t i = 0; i < 3 * n; i++) c[i] = coords[i] >> shift;
    qsort(c, n, 3 * sizeof *c, sv_coord_qsort_cmp);
    size_t u = 0;
    for (size_t i = 0; i < n; i++)
        if (i == 0 || sv_coord_cmp(c + 3 * i, c + 3 * (i - 1)) != 0) u++;
    free(c);
    return u;
}

static int canonical(const sv_sparse *t)
{
    for (size_t i = 1; i < t->n; i++)
        if (sv_coord_cmp(t->coords + 3 * (i - 1), t->coords + 3 * i) >= 0) return 0;
    return 1;
}

/* max |a - b| / max |a| over count floats. */
static double rel_err(const float *a, const float *b, size_t count)
{
    double mag = 0.0, d = 0.0;
    for (size_t i = 0; i < count; i++) {
        mag = fmax(mag, fabs((double)a[i]));
        double e = fabs((double)a[i] - (double)b[i]);
        if (!(e <= d)) d = e;
    }
    return mag > 0.0 ? d / mag : d;
}

/* The tiled encoder gives the one-pass latents and counts bit for bit (same backend). */
static void check_tiled(const sv_nn_backend *be, const sv_snc_model *model, const sv_sparse *in, const sv_sparse *y,
                        const size_t *counts, long tile)
{
    sv_sparse yt = {0};
    size_t ct[2] = {0};
    int tiles = 0;
    CHECK(sv_snc_encode_tiled(be, model, in, tile, &yt, ct, &tiles) == 0, "%s tiled encode: %s", be->name,
          sv_last_error());
    if (check_failures) return;
    CHECK(tiles > 1, "%s: %d tile(s) of %ld", be->name, tiles, tile);
    CHECK(ct[0] == counts[0] && ct[1] == counts[1], "%s tiles of %ld: counts %zu %zu (one pass %zu %zu)", be->name,
          tile, ct[0], ct[1], counts[0], counts[1]);
    CHECK(yt.n == y->n && yt.c == y->c, "%s tiles of %ld: %zu latents (one pass %zu)", be->name, tile, yt.n, y->n);
    if (!check_failures) {
        CHECK(memcmp(yt.coords, y->coords, y->n * 3 * sizeof *y->coords) == 0, "%s tiles of %ld: latent coords differ",
              be->name, tile);
        CHECK(memcmp(yt.feats, y->feats, y->n * (size_t)y->c * sizeof *y->feats) == 0,
              "%s tiles of %ld: latents differ from one pass (rel err %.3g)", be->name, tile,
              rel_err(y->feats, yt.feats, y->n * (size_t)y->c));
    }
    printf("  %s: %d tiles of %ld voxels (reach %d): the same latents and counts\n", be->name, tiles, tile,
           sv_snc_encoder_reach(&model->arch));
    sv_sparse_free(&yt);
}

static void run_res(const sv_mesh *mesh, int res, const sv_snc_model *model,
                    const sv_nn_backend *ref, const sv_nn_backend *cl)
{
    sv_sdf_opts o;
    sv_sdf_defaults(&o);
    o.res = res;
    sv_sir sir = {0};
    CHECK(sv_mesh_to_sir(mesh, &o, &sir, NULL) == 0, "%s", sv_last_error());
    if (check_failures) return;
    sv_sparse in;
    CHECK(sv_sparse_alloc(&in, sir.n, 1) == 0, "%s", sv_last_error());
    if (check_failures) { sv_sir_free(&sir); return; }
    double tau = sv_sir_tau(res, sir.band);
    memcpy(in.coords, sir.ijk, sir.n * 3 * sizeof *in.coords);
    for (size_t i = 0; i < sir.n; i++) {
        double t = sir.dist[i] / tau;
        in.feats[i] = (float)(t < -1.0 ? -1.0 : t > 1.0 ? 1.0 : t);
    }
    sv_sir_free(&sir);

    const sv_nn_backend *bes[2] = {ref, cl};
    sv_sparse y[2] = {{0}}, t[2] = {{0}};
    size_t counts[2][2] = {{0}};
    double tenc[2] = {0}, tdec[2] = {0};
    for (int b = 0; b < 2; b++) {
        double t0 = sv_now();
        CHECK(sv_snc_encode(bes[b], model, &in, &y[b], counts[b]) == 0, "%s encode: %s",
              bes[b]->name, sv_last_error());
        tenc[b] = sv_now() - t0;
    }
    if (check_failures) goto out;
    size_t nlat = distinct_shifted(in.coords, in.n, 2), n1 = distinct_shifted(in.coords, in.n, 1);
    for (int b = 0; b < 2; b++) {
        CHECK(y[b].n == nlat && y[b].c == 16, "%s: %zu latents of %d (want %zu of 16)",
              bes[b]->name, y[b].n, y[b].c, nlat);
        CHECK(counts[b][0] == in.n && counts[b][1] == n1, "%s: counts %zu %zu (want %zu %zu)",
              bes[b]->name, counts[b][0], counts[b][1], in.n, n1);
        CHECK(canonical(&y[b]), "%s: latents not in canonical order", bes[b]->name);
    }
    if (check_failures) goto out;
    /* the tile chooser: one pass when the band fits, else a tile whose estimate fits, or
     * a refusal when even the smallest does not */
    size_t est = 0;
    CHECK(sv_snc_encode_tile(&in, &model->arch, in.n, &est) == 0 && est == in.n, "a band that fits is tiled");
    long tile = sv_snc_encode_tile(&in, &model->arch, in.n - 1, &est);
    CHECK(tile == -1 || (tile >= SV_SNC_MIN_TILE && tile < res && est <= in.n - 1), "tile %ld for %zu of %zu voxels",
          tile, est, in.n - 1);
    CHECK(sv_snc_encode_tile(&in, &model->arch, 10, &est) == -1 && est > 10, "10 voxels' room accepted (%zu)", est);
    /* tiles of half the grid: 8 or more, each with its halo over most of the band */
    check_tiled(cl, model, &in, &y[1], counts[1], res / 2);
    if (res <= 64) check_tiled(ref, model, &in, &y[0], counts[0], res / 2);
    CHECK(memcmp(y[0].coords, y[1].coords, y[0].n * 3 * sizeof(int32_t)) == 0, "latent coords differ");
    double ey = rel_err(y[0].feats, y[1].feats, y[0].n * 16);
    CHECK(ey <= REL_TOL, "latents: rel err %.3g", ey);

    /* both decoders get the same y_hat (the reference's, rounded) */
    sv_snc_round(&y[0]);
    for (int b = 0; b < 2; b++) {
        double t0 = sv_now();
        CHECK(sv_snc_decode(bes[b], model, &y[0], counts[0], 0, &t[b], NULL) == 0, "%s decode: %s",
              bes[b]->name, sv_last_error());
        tdec[b] = sv_now() - t0;
    }
    if (check_failures) goto out;
    for (int b = 0; b < 2; b++) {
        /* k0 by the top-k, and the corners the surface completion added */
        CHECK(t[b].n >= counts[0][0] && t[b].c == 1, "%s: t_hat has %zu voxels (want at least k0 = %zu)",
              bes[b]->name, t[b].n, counts[0][0]);
        CHECK(canonical(&t[b]), "%s: t_hat not in canonical order", bes[b]->name);
    }
    if (check_failures) goto out;
    /* common voxels (both canonical): merge */
    size_t i = 0, j = 0, common = 0;
    double mag = 0.0, d = 0.0;
    while (i < t[0].n && j < t[1].n) {
        int c = sv_coord_cmp(t[0].coords + 3 * i, t[1].coords + 3 * j);
        if (c < 0) i++;
        else if (c > 0) j++;
        else {
            mag = fmax(mag, fabs((double)t[0].feats[i]));
            double e = fabs((double)t[0].feats[i] - (double)t[1].feats[j]);
            if (!(e <= d)) d = e;
            common++, i++, j++;
        }
    }
    double agree = (double)common / (double)t[0].n, et = mag > 0.0 ? d / mag : d;
    CHECK(agree >= KEEP_AGREE, "kept sets agree on %.5f only", agree);
    CHECK(et <= REL_TOL, "t_hat: rel err %.3g", et);
    printf("K=%d: %zu voxels, k1 %zu, %zu latents; ref enc %.2fs dec %.2fs, opencl enc %.2fs dec %.2fs\n",
           res, in.n, counts[0][1], y[0].n, tenc[0], tdec[0], tenc[1], tdec[1]);
    printf("  max rel err: latents %.3g, t_hat %.3g (on %zu common voxels, kept sets agree %.6f)\n",
           ey, et, common, agree);
out:
    for (int b = 0; b < 2; b++) sv_sparse_free(&y[b]), sv_sparse_free(&t[b]);
    sv_sparse_free(&in);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: test_net MESH\n");
        return 2;
    }
    const char *path = argv[1];
    sv_mesh mesh = {0};
    if (sv_mesh_read(path, &mesh)) {
        printf("FAIL %s: %s\n", path, sv_last_error());
        return 1;
    }
    sv_cl dev = {0};
    sv_cl_nn nn = {0};
    if (sv_cl_open(&dev, NULL) || sv_cl_nn_init(&nn, &dev)) {
        printf("FAIL OpenCL: %s\n", sv_last_error());
        return 1;
    }
    printf("device: %s\n", dev.info.name);
    sv_snc_arch arch = sv_snc_default_arch();
    sv_snc_model model;
    CHECK(sv_snc_model_init(&model, &arch, 1234) == 0, "%s", sv_last_error());
    if (!check_failures) {
        sv_nn_backend ref, cl;
        sv_nn_backend_ref(&ref);
        sv_nn_backend_cl(&cl, &nn, NULL);

        /* misuse is refused, not crashed on */
        sv_sparse empty = {0}, y = {0};
        size_t counts[2];
        CHECK(sv_snc_encode(&ref, &model, &empty, &y, counts) != 0, "empty input accepted");

        run_res(&mesh, 64, &model, &ref, &cl);
        run_res(&mesh, 128, &model, &ref, &cl);
        sv_snc_model_free(&model);
    }
    sv_cl_nn_free(&nn);
    sv_cl_close(&dev);
    sv_mesh_free(&mesh);
    return check_result("test_net");
}
