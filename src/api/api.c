/* The public API (include/sirvdb.h) over the codec: the same steps as `sirvdb compress`
 * and `sirvdb decompress` (surface.h, codec.h), so a program and the CLI write the same
 * bytes. */
#include "sirvdb.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "backend.h"
#include "codec.h"
#include "refine.h"
#include "error.h"
#include "mesh.h"
#include "models.h"
#include "path_util.h"
#include "surface.h"

#define MAX_SIRZ ((size_t)1 << 30) /* as the CLI: no honest .sirz comes near 1 GiB */

unsigned sirvdb_version_number(void) { return SIRVDB_VERSION_NUMBER; }

const char *sirvdb_version_string(void) { return SIRVDB_VERSION; }

const char *sirvdb_last_error(void) { return sv_last_error(); }

const char *sirvdb_error_name(int code)
{
    switch (code) {
    case SIRVDB_OK: return "no error";
    case SIRVDB_ERROR_ARGUMENT: return "invalid argument";
    case SIRVDB_ERROR_INPUT: return "unreadable or invalid input";
    case SIRVDB_ERROR_CORRUPT: return "corrupt compressed data";
    case SIRVDB_ERROR_MEMORY: return "out of memory";
    case SIRVDB_ERROR_DEVICE: return "device failure";
    case SIRVDB_ERROR_OUTPUT: return "output not written";
    default: return "unknown error";
    }
}

void sirvdb_options_init(sirvdb_options *o)
{
    memset(o, 0, sizeof *o);
    o->size = sizeof *o;
    o->rate = -1.0;
}

void sirvdb_free(void *p) { free(p); }

/* The internal message says what failed; the code says which stage: out-of-memory
 * anywhere is reported as such. */
static int fail_code(int stage)
{
    return strstr(sv_last_error(), "out of memory") ? SIRVDB_ERROR_MEMORY : stage;
}

/* The caller's options, or the defaults; a struct from a newer header is accepted as far
 * as this library knows its fields, an older (smaller) one is refused. */
static int get_opts(const sirvdb_options *in, sirvdb_options *o)
{
    sirvdb_options_init(o);
    if (!in) return 0;
    if (in->size < sizeof *o) return sv_fail("sirvdb_options.size %zu: call sirvdb_options_init", in->size);
    memcpy(o, in, sizeof *o);
    if (o->res != 0 && (o->res < SV_RES_MIN || o->res > SV_RES_MAX))
        return sv_fail("resolution %d outside %d..%d", o->res, SV_RES_MIN, SV_RES_MAX);
    if (o->effort < 0 || o->effort > SV_REFINE_MAX_EFFORT)
        return sv_fail("effort %d outside 0..%d", o->effort, SV_REFINE_MAX_EFFORT);
    return 0;
}

static void put_stats(sirvdb_stats *st, const sv_codec_stats *cs, int res)
{
    if (!st || st->size < sizeof *st) return;
    st->voxels = cs->voxels, st->latents = cs->latents, st->bytes = cs->file_bytes, st->res = res;
}

/* The input of a compression: a file or the caller's mesh, for refinement's price (the
 * SIR at another K and the surface an error is measured against; refine.h). */
typedef struct api_input {
    const char *path;
    const sv_mesh *mesh;
} api_input;

static int input_sir_at(void *user, int res, sv_sir *out)
{
    const api_input *in = user;
    sv_sdf_opts so;
    sv_sdf_defaults(&so);
    so.res = res;
    return in->path ? sv_surface_to_sir(in->path, &so, out, NULL) : sv_mesh_to_sir(in->mesh, &so, out, NULL);
}

/* Encodes sir (made from in) with the options' model, rate, device and effort. */
static int encode(const sv_sir *sir, const api_input *in, const sirvdb_options *o, uint8_t **out, size_t *out_size,
                  sirvdb_stats *st)
{
    sv_snc_model m;
    if (sv_model_open(o->model, &m)) return SIRVDB_ERROR_ARGUMENT;
    double rate = o->rate < 0.0 ? sv_snc_default_rate(&m) : o->rate;
    sv_backend b;
    if (sv_backend_open(o->device, &b)) {
        sv_snc_model_free(&m);
        return SIRVDB_ERROR_DEVICE;
    }
    if (o->effort > SV_CODEC_MAX_EFFORT && sv_backend_add_backward(&b)) { /* refinement's backward kernels */
        sv_backend_close(&b);
        sv_snc_model_free(&m);
        return SIRVDB_ERROR_DEVICE;
    }
    sv_codec_stats cs;
    sv_refine_opts ro = {.effort = o->effort, .lower_rate = o->rate < 0.0 && m.nrates >= 2, .max_memory = o->max_memory, .decode_memory = o->decode_memory};
    sv_mesh read = {0};
    const sv_mesh *surface = in->mesh;
    int rc = 0;
    if (o->effort > SV_CODEC_MAX_EFFORT && !surface) { /* priced refinement measures against it */
        rc = sv_surface_read(in->path, &read) ? fail_code(SIRVDB_ERROR_INPUT) : 0;
        surface = &read;
    }
    if (!rc && sv_refine_encode_priced(sir, input_sir_at, (void *)(uintptr_t)in, surface, &m, &b.be, rate, &ro, out,
                                       out_size, &cs, NULL, NULL))
        rc = fail_code(SIRVDB_ERROR_ARGUMENT);
    sv_mesh_free(&read);
    if (!rc) put_stats(st, &cs, sir->res);
    sv_backend_close(&b);
    sv_snc_model_free(&m);
    return rc;
}

int sirvdb_compress_file_to_memory(const char *in_path, const sirvdb_options *opts, uint8_t **out,
                                   size_t *out_size, sirvdb_stats *st)
{
    if (!in_path || !out || !out_size) return sv_fail("sirvdb_compress: NULL argument"), SIRVDB_ERROR_ARGUMENT;
    *out = NULL, *out_size = 0;
    sirvdb_options o;
    if (get_opts(opts, &o)) return SIRVDB_ERROR_ARGUMENT;
    sv_sdf_opts so;
    sv_sdf_defaults(&so);
    so.res = o.res;
    sv_sir sir = {0};
    if (sv_surface_to_sir(in_path, &so, &sir, NULL)) return fail_code(SIRVDB_ERROR_INPUT);
    api_input in = {in_path, NULL};
    int rc = encode(&sir, &in, &o, out, out_size, st);
    sv_sir_free(&sir);
    return rc;
}

int sirvdb_compress_mesh(const float *xyz, size_t nverts, const uint32_t *tri, size_t nfaces,
                         const sirvdb_options *opts, uint8_t **out, size_t *out_size, sirvdb_stats *st)
{
    if (!xyz || !tri || !out || !out_size) return sv_fail("sirvdb_compress_mesh: NULL argument"), SIRVDB_ERROR_ARGUMENT;
    *out = NULL, *out_size = 0;
    sirvdb_options o;
    if (get_opts(opts, &o)) return SIRVDB_ERROR_ARGUMENT;
    if (nverts > SIZE_MAX / (3 * sizeof(float)) || nfaces > SIZE_MAX / (3 * sizeof(uint32_t)))
        return sv_fail("mesh too large"), SIRVDB_ERROR_ARGUMENT;
    /* the library's mesh has the caller's layout: borrow the arrays (nothing writes them) */
    sv_mesh m = {nverts, nfaces, (float *)(uintptr_t)xyz, (uint32_t *)(uintptr_t)tri};
    int rc = sv_mesh_validate(&m, "the mesh") ? SIRVDB_ERROR_INPUT : 0;
    sv_sdf_opts so;
    sv_sdf_defaults(&so);
    if (o.res) so.res = o.res;
    sv_sir sir = {0};
    if (!rc && sv_mesh_to_sir(&m, &so, &sir, NULL)) rc = fail_code(SIRVDB_ERROR_INPUT);
    api_input in = {NULL, &m};
    if (!rc) rc = encode(&sir, &in, &o, out, out_size, st);
    sv_sir_free(&sir);
    return rc;
}

int sirvdb_compress_file(const char *in_path, const char *out_path, const sirvdb_options *o, sirvdb_stats *st)
{
    if (!out_path) return sv_fail("sirvdb_compress_file: NULL output"), SIRVDB_ERROR_ARGUMENT;
    if (!sv_path_has_ext(out_path, ".sirz")) return sv_fail("output must end in .sirz: %s", out_path), SIRVDB_ERROR_ARGUMENT;
    uint8_t *buf;
    size_t n;
    int rc = sirvdb_compress_file_to_memory(in_path, o, &buf, &n, st);
    if (rc) return rc;
    if (sv_write_file(out_path, buf, n)) rc = fail_code(SIRVDB_ERROR_OUTPUT);
    free(buf);
    return rc;
}

/* Decodes a .sirz image into sir with the model it names (or the options' one). */
static int decode(const uint8_t *buf, size_t n, const sirvdb_options *opts, sv_sir *sir, sirvdb_stats *st)
{
    if (!buf) return sv_fail("sirvdb_decompress: NULL input"), SIRVDB_ERROR_ARGUMENT;
    sirvdb_options o;
    if (get_opts(opts, &o)) return SIRVDB_ERROR_ARGUMENT;
    sv_sirz h;
    if (sv_sirz_parse(buf, n, "the .sirz data", &h)) return SIRVDB_ERROR_CORRUPT;
    sv_snc_model m;
    if (sv_model_open_for(o.model, h.model_id, (size_t)h.id_len, &m)) return SIRVDB_ERROR_ARGUMENT;
    sv_backend b;
    if (sv_backend_open(o.device, &b)) {
        sv_snc_model_free(&m);
        return SIRVDB_ERROR_DEVICE;
    }
    sv_codec_stats cs;
    int rc = sv_codec_decode(buf, n, "the .sirz data", &m, &b.be, o.max_memory, sir, &cs, NULL) ? fail_code(SIRVDB_ERROR_CORRUPT) : 0;
    if (!rc && sir->n == 0) {
        sv_fail("decoded no voxel inside the grid");
        rc = SIRVDB_ERROR_CORRUPT;
    }
    if (!rc) {
        cs.file_bytes = n;
        put_stats(st, &cs, sir->res);
    }
    sv_backend_close(&b);
    sv_snc_model_free(&m);
    return rc;
}

int sirvdb_decompress_to_file(const uint8_t *sirz, size_t size, const char *out_path, const sirvdb_options *o,
                              sirvdb_stats *st)
{
    if (!out_path) return sv_fail("sirvdb_decompress: NULL output"), SIRVDB_ERROR_ARGUMENT;
    sv_sir sir = {0};
    int rc = decode(sirz, size, o, &sir, st);
    if (!rc && sv_sir_write(out_path, &sir, NULL, NULL)) rc = fail_code(SIRVDB_ERROR_OUTPUT);
    sv_sir_free(&sir);
    return rc;
}

int sirvdb_decompress_to_mesh(const uint8_t *sirz, size_t size, const sirvdb_options *o, float **xyz,
                              size_t *nverts, uint32_t **tri, size_t *nfaces, sirvdb_stats *st)
{
    if (!xyz || !nverts || !tri || !nfaces) return sv_fail("sirvdb_decompress_to_mesh: NULL argument"), SIRVDB_ERROR_ARGUMENT;
    *xyz = NULL, *tri = NULL, *nverts = *nfaces = 0;
    sv_sir sir = {0};
    sv_mesh m = {0};
    int rc = decode(sirz, size, o, &sir, st);
    if (!rc && sv_sir_mesh(&sir, &m)) rc = fail_code(SIRVDB_ERROR_MEMORY);
    sv_sir_free(&sir);
    if (!rc) {
        *xyz = malloc((m.nverts ? m.nverts : 1) * 3 * sizeof **xyz);
        *tri = malloc((m.nfaces ? m.nfaces : 1) * 3 * sizeof **tri);
        if (!*xyz || !*tri) {
            free(*xyz), free(*tri);
            *xyz = NULL, *tri = NULL;
            sv_fail("out of memory for the mesh");
            rc = SIRVDB_ERROR_MEMORY;
        }
    }
    if (!rc) {
        memcpy(*xyz, m.verts, m.nverts * 3 * sizeof **xyz);
        memcpy(*tri, m.faces, m.nfaces * 3 * sizeof **tri);
        *nverts = m.nverts, *nfaces = m.nfaces;
    }
    sv_mesh_free(&m);
    return rc;
}

int sirvdb_decompress_file(const char *in_path, const char *out_path, const sirvdb_options *o, sirvdb_stats *st)
{
    if (!in_path) return sv_fail("sirvdb_decompress_file: NULL input"), SIRVDB_ERROR_ARGUMENT;
    uint8_t *buf;
    size_t n;
    if (sv_read_file(in_path, MAX_SIRZ, "a .sirz file", &buf, &n)) return fail_code(SIRVDB_ERROR_INPUT);
    int rc = sirvdb_decompress_to_file(buf, n, out_path, o, st);
    free(buf);
    return rc;
}
