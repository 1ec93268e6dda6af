/* bench_net: SNC encode and decode wall time (src/nn/snc_net.c) with a random model at
 * K = 256 on three test meshes, on the OpenCL backend, and the C reference on the first
 * mesh for comparison; then one profiled pass per mesh (every op waited for) giving the
 * time per op type.
 *
 *   bench_net MESHDIR [K] [--no-ref] [--model M]   (MESHDIR/test/<mesh>.ply; K defaults to 256)
 *
 * --model M: a shipped model's name ("default", "medium", ...) or an .snc file instead of
 * the random one, so the decoder keeps and completes what a real file would. 
 *
 * Device: SIRVDB_DEVICE (see cl_device.h). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cl_device.h"
#include "clock.h"
#include "error.h"
#include "mesh_io.h"
#include "models.h"
#include "nn_backend_cl.h"
#include "sdf.h"
#include "snc_model.h"
#include "snc_net.h"

static const char *const meshes[] = {"cad__cgal-helmet", "humans__cgal-homer", "scanned__cgal-armadillo"};

static int load_input(const char *dir, const char *name, int res, sv_sparse *in)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/test/%s.ply", dir, name);
    sv_mesh mesh = {0};
    if (sv_mesh_read(path, &mesh)) return -1;
    sv_sdf_opts o;
    sv_sdf_defaults(&o);
    o.res = res;
    sv_sir sir = {0};
    int rc = sv_mesh_to_sir(&mesh, &o, &sir, NULL);
    sv_mesh_free(&mesh);
    if (rc) return -1;
    if (sv_sparse_alloc(in, sir.n, 1)) { sv_sir_free(&sir); return -1; }
    double tau = sv_sir_tau(res, sir.band);
    memcpy(in->coords, sir.ijk, sir.n * 3 * sizeof *in->coords);
    for (size_t i = 0; i < sir.n; i++) {
        double t = sir.dist[i] / tau;
        in->feats[i] = (float)(t < -1.0 ? -1.0 : t > 1.0 ? 1.0 : t);
    }
    sv_sir_free(&sir);
    return 0;
}

/* One encode + decode; times in *te, *td, sizes in *nlat, *nout. */
static int pass(const sv_nn_backend *be, const sv_snc_model *m, const sv_sparse *in,
                size_t counts[2], double *te, double *td, size_t *nlat, size_t *nout)
{
    sv_sparse y = {0}, t = {0};
    double t0 = sv_now();
    if (sv_snc_encode(be, m, in, &y, counts)) return -1;
    double t1 = sv_now();
    sv_snc_round(&y);
    int rc = sv_snc_decode(be, m, &y, counts, 0, &t, NULL);
    double t2 = sv_now();
    *te = t1 - t0, *td = t2 - t1, *nlat = y.n, *nout = t.n;
    sv_sparse_free(&y);
    sv_sparse_free(&t);
    return rc;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: bench_net MESHDIR [K] [--no-ref] [--model M]\n");
        return 2;
    }
    int res = 256, with_ref = 1;
    const char *model_name = NULL;
    for (int a = 2; a < argc; a++) {
        if (!strcmp(argv[a], "--no-ref")) with_ref = 0;
        else if (!strcmp(argv[a], "--model") && a + 1 < argc) model_name = argv[++a];
        else res = atoi(argv[a]);
    }
    sv_cl dev = {0};
    sv_cl_nn nn = {0};
    if (sv_cl_open(&dev, NULL) || sv_cl_nn_init(&nn, &dev)) {
        fprintf(stderr, "bench_net: %s\n", sv_last_error());
        return 1;
    }
    sv_snc_arch arch = sv_snc_default_arch();
    sv_snc_model model;
    if (model_name ? sv_model_open(model_name, &model)
                   : sv_snc_model_init(&model, &arch, 1)) {
        fprintf(stderr, "bench_net: %s\n", sv_last_error());
        return 1;
    }
    sv_nn_backend ref, cl;
    sv_nn_backend_ref(&ref);
    sv_nn_backend_cl(&cl, &nn, NULL);
    printf("device: %s; K = %d; %s model%s\n\n", dev.info.name, res, model_name ? model_name : "random",
           model_name ? "" : " (He-normal)");
    printf("%-24s %-7s %9s %8s %8s %8s %9s %9s %9s\n", "mesh", "backend", "voxels", "k1",
           "latents", "t_hat", "encode_s", "decode_s", "kvox/s");

    sv_nn_prof prof[3];
    memset(prof, 0, sizeof prof);
    int nm = (int)(sizeof meshes / sizeof meshes[0]);
    for (int i = 0; i < nm; i++) {
        sv_sparse in = {0};
        if (load_input(argv[1], meshes[i], res, &in)) {
            fprintf(stderr, "bench_net: %s: %s\n", meshes[i], sv_last_error());
            continue;
        }
        size_t counts[2], nlat, nout;
        double te, td;
        if (i == 0 && pass(&cl, &model, &in, counts, &te, &td, &nlat, &nout)) /* warm-up */
            fprintf(stderr, "bench_net: %s\n", sv_last_error());
        for (int b = 0; b < (i == 0 && with_ref ? 2 : 1); b++) {
            const sv_nn_backend *be = b ? &ref : &cl;
            if (pass(be, &model, &in, counts, &te, &td, &nlat, &nout)) {
                fprintf(stderr, "bench_net: %s\n", sv_last_error());
                continue;
            }
            printf("%-24s %-7s %9zu %8zu %8zu %8zu %9.3f %9.3f %9.1f\n", meshes[i], be->name,
                   in.n, counts[1], nlat, nout, te, td, (double)in.n / (te + td) / 1e3);
            fflush(stdout);
        }
        cl.prof = &prof[i];
        if (pass(&cl, &model, &in, counts, &te, &td, &nlat, &nout))
            fprintf(stderr, "bench_net: %s\n", sv_last_error());
        cl.prof = NULL;
        sv_sparse_free(&in);
    }

    printf("\nopencl, profiled pass (each op waited for), seconds per op type (calls):\n%-10s", "op");
    for (int i = 0; i < nm; i++) printf(" %24s", meshes[i]);
    printf("\n");
    double total[3] = {0};
    for (int i = 0; i < nm; i++)
        for (int op = 0; op < SV_NN_OP_COUNT; op++) total[i] += prof[i].seconds[op];
    for (int op = 0; op < SV_NN_OP_COUNT; op++) {
        printf("%-10s", sv_nn_op_names[op]);
        for (int i = 0; i < nm; i++)
            printf("  %7.3f (%4zu) %5.1f%%", prof[i].seconds[op], prof[i].calls[op],
                   total[i] > 0.0 ? 100.0 * prof[i].seconds[op] / total[i] : 0.0);
        printf("\n");
    }
    printf("%-10s", "total");
    for (int i = 0; i < nm; i++) printf("  %7.3f %14s", total[i], "");
    printf("\n");
    sv_snc_model_free(&model);
    sv_cl_nn_free(&nn);
    sv_cl_close(&dev);
    return 0;
}
