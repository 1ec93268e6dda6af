/* bench_kept: the share of the true voxels the decoder keeps at each level (issue 12's
 * goal: >= 99%), for .sirz files of meshes: each file is decoded with its own counts and
 * flags, its kept voxels per level (the finest with the corners the completion added,
 * before the closing) against the input's band at the file's K, built as `compress` builds it.
 *   bench_kept [--model M] MESH FILE.sirz [MESH FILE.sirz ...]
 * One line per file, then the mean and the smallest share per level. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cl_device.h"
#include "codec.h"
#include "error.h"
#include "models.h"
#include "nn_backend_cl.h"
#include "path_util.h"
#include "sdf.h"
#include "sirz.h"
#include "surface.h"

#define MAX_FILE ((size_t)1 << 30)

int main(int argc, char **argv)
{
    const char *model = NULL;
    int a = 1;
    if (a + 1 < argc && !strcmp(argv[a], "--model")) model = argv[a + 1], a += 2;
    if (argc - a < 2 || (argc - a) % 2) {
        fprintf(stderr, "usage: bench_kept [--model M] MESH FILE.sirz [MESH FILE.sirz ...]\n");
        return 2;
    }
    sv_cl dev;
    sv_cl_nn nn;
    if (sv_cl_open(&dev, NULL) || sv_cl_nn_init(&nn, &dev)) {
        fprintf(stderr, "bench_kept: %s\n", sv_last_error());
        return 1;
    }
    sv_nn_backend be;
    sv_nn_backend_cl(&be, &nn, NULL);
    double sum[SV_SIRZ_MAX_STAGES] = {0}, low[SV_SIRZ_MAX_STAGES];
    for (int s = 0; s < SV_SIRZ_MAX_STAGES; s++) low[s] = 1.0;
    int files = 0, stages = 0;
    for (; a + 1 < argc; a += 2) {
        const char *mesh = argv[a], *path = argv[a + 1];
        unsigned char *buf = NULL;
        size_t n = 0;
        sv_sirz h;
        sv_snc_model m;
        sv_sir sir = {0}, dec = {0};
        sv_sparse kept[SV_SIRZ_MAX_STAGES] = {{0}};
        double share[SV_SIRZ_MAX_STAGES] = {0};
        sv_sdf_opts o;
        sv_sdf_defaults(&o);
        int rc = sv_read_file(path, MAX_FILE, "compressed file", &buf, &n) || sv_sirz_parse(buf, n, path, &h) ||
                         sv_model_open_for(model, h.model_id, h.id_len, &m)
                     ? -1
                     : 0;
        if (!rc) {
            o.res = h.res;
            rc = sv_surface_to_sir(mesh, &o, &sir, NULL) || sv_codec_decode(buf, n, path, &m, &be, 0, &dec, NULL, kept) ||
                         sv_codec_kept_share(&sir, kept, m.arch.stages, share)
                     ? -1
                     : 0;
            stages = m.arch.stages;
            for (int s = 0; s < m.arch.stages; s++) sv_sparse_free(&kept[s]);
            sv_snc_model_free(&m);
        }
        free(buf);
        sv_sir_free(&sir), sv_sir_free(&dec);
        if (rc) {
            fprintf(stderr, "bench_kept: %s\n", sv_last_error());
            return 1;
        }
        printf("%-40s K=%-4d", path, h.res);
        for (int s = 0; s < stages; s++) {
            printf("  stride %d: %6.2f%%", 1 << s, 100.0 * share[s]);
            sum[s] += share[s];
            if (share[s] < low[s]) low[s] = share[s];
        }
        printf("\n");
        files++;
    }
    printf("%d files, true voxels kept:", files);
    for (int s = 0; s < stages; s++) printf("  stride %d: mean %.2f%%, lowest %.2f%%", 1 << s, 100.0 * sum[s] / files, 100.0 * low[s]);
    printf("\n");
    return 0;
}
