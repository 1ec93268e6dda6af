/* libFuzzer target: a small mesh made from the bytes (up to 16 vertices on a 0..255 grid,
 * triangles by index) through the whole codec at K = 16 on the C reference backend, with a
 * random model of one Res unit per block (the default's 5 make an instrumented run too
 * slow for a fuzzer; the code paths are the same):
 * whatever the mesh, compress either refuses it with an error or gives a file that
 * decompresses. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "codec.h"
#include "entropy_model.h"
#include "models.h"
#include "sdf.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static sv_snc_model m;
    static sv_nn_backend be;
    static int ready;
    if (!ready) {
        sv_snc_arch arch = sv_snc_default_arch();
        arch.res_units = 1;
        if (sv_snc_model_init(&m, &arch, 1) || sv_entropy_export(&m) || sv_snc_model_refresh_id(&m)) abort();
        sv_nn_backend_ref(&be);
        ready = 1;
    }
    if (size < 4) return 0;
    size_t nv = 3 + data[0] % 14, nf = 1 + data[1] % 24;
    if (size < 2 + 3 * nv + 3 * nf) return 0;
    float v[3 * 16];
    uint32_t f[3 * 24];
    for (size_t i = 0; i < 3 * nv; i++) v[i] = (float)data[2 + i] / 255.0f;
    for (size_t i = 0; i < 3 * nf; i++) f[i] = data[2 + 3 * nv + i] % nv;
    sv_mesh mesh = {nv, nf, v, f};
    if (sv_mesh_validate(&mesh, "fuzz mesh")) return 0;
    sv_sdf_opts o;
    sv_sdf_defaults(&o);
    o.res = 16;
    o.threads = 1;
    sv_sir sir;
    if (sv_mesh_to_sir(&mesh, &o, &sir, NULL)) return 0;
    uint8_t *buf = NULL;
    size_t n = 0;
    if (sir.n && sv_codec_encode(&sir, &m, &be, 0.0, &buf, &n, NULL) == 0) {
        sv_sir out;
        if (sv_codec_decode(buf, n, "fuzz.sirz", &m, &be, 0, &out, NULL, NULL)) abort(); /* our own file */
        sv_sir_free(&out);
        free(buf);
    }
    sv_sir_free(&sir);
    return 0;
}
