/* Times one `sirvdb eval` (both protocols, 100,000 samples per mesh) of two ~100k-face
 * meshes, without the file reading.
 *
 * usage: bench_eval [REF [TEST]]
 * REF defaults to a 96k-face mesh of the corpus; TEST defaults to REF with every vertex
 * moved by up to 0.001 normalised units (a stand-in for a decoded mesh). REF against
 * itself is timed too. Prints seconds (best of 3) and samples per second. */
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "clock.h"
#include "error.h"
#include "mesh.h"
#include "mesh_io.h"
#include "metrics.h"
#include "parallel.h"

#define DEFAULT_REF "../shared/meshes/hires/objects__sh3d-katorlegaz-towel_rack-sub2.ply"
#define RUNS 3

/* A copy of m with each coordinate moved by a deterministic amount in [-amp, amp]. */
static int jittered(const sv_mesh *m, double amp, sv_mesh *out)
{
    if (sv_mesh_alloc(out, m->nverts, m->nfaces)) return -1;
    memcpy(out->faces, m->faces, 3 * m->nfaces * sizeof *m->faces);
    uint64_t x = 42;
    for (size_t i = 0; i < 3 * m->nverts; i++) {
        x = x * 6364136223846793005u + 1442695040888963407u;
        double u = (double)(x >> 11) * 0x1p-53;
        out->verts[i] = (float)(m->verts[i] + amp * (2 * u - 1));
    }
    return 0;
}

/* Best of RUNS evaluations; prints one line. */
static int bench(const char *label, const sv_mesh *ref, const sv_mesh *test)
{
    sv_eval_opts o = sv_eval_defaults();
    sv_metrics r;
    double best = 1e30;
    for (int i = 0; i < RUNS; i++) {
        double t0 = sv_now();
        if (sv_eval(ref, test, &o, &r)) return -1;
        double t = sv_now() - t0;
        if (t < best) best = t;
    }
    printf("%-28s %7.3f s  %10.0f samples/s  (chamfer %.6g, surface chamfer %.6g)\n", label, best,
           2.0 * (double)r.samples / best, r.chamfer_l1, r.surface_chamfer_l1);
    return 0;
}

int main(int argc, char **argv)
{
    const char *ref_path = argc > 1 ? argv[1] : DEFAULT_REF;
    sv_mesh ref = {0}, test = {0};
    double t0 = sv_now();
    if (sv_mesh_read(ref_path, &ref)) goto fail;
    double t_read = sv_now() - t0;
    if (argc > 2) {
        if (sv_mesh_read(argv[2], &test)) goto fail;
    } else {
        sv_norm n = sv_norm_from_mesh(&ref);
        if (jittered(&ref, 0.001 * sv_norm_unit(&n), &test)) goto fail;
    }
    printf("bench_eval: %s (%zu faces) vs %s (%zu faces), %d threads, %d samples per mesh\n",
           ref_path, ref.nfaces, argc > 2 ? argv[2] : "its jittered copy", test.nfaces,
           sv_default_threads(), SV_EVAL_SAMPLES);
    printf("%-28s %7.3f s\n", "read REF", t_read);
    if (bench("eval REF vs TEST", &ref, &test) || bench("eval REF vs REF", &ref, &ref)) goto fail;
    sv_mesh_free(&ref);
    sv_mesh_free(&test);
    return 0;
fail:
    fprintf(stderr, "bench_eval: error: %s\n", sv_last_error());
    sv_mesh_free(&ref);
    sv_mesh_free(&test);
    return 1;
}
