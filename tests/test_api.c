/* test_api: the public API (include/sirvdb.h) through the shared library only:
 * - a file compressed to memory and to a file gives the same bytes, and decodes to a
 *   watertight-sized mesh through both decoders (arrays, file);
 * - a mesh given as arrays compresses to the same bytes as the same mesh from a file, at
 *   effort 0 and at effort 3 (refinement, priced with the input at a second K);
 * - every failure is a negative code of the right kind with a one-line message: a missing
 *   input, a truncated and a bit-flipped .sirz, an old options struct, a bad resolution.
 *   test_api EXAMPLE_MESH TMPDIR */
#include <sirvdb.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"

int main(int argc, char **argv)
{
    if (argc < 3) {
        fprintf(stderr, "usage: test_api EXAMPLE_MESH TMPDIR\n");
        return 2;
    }
    char sirz[512], ply[512], obj[512];
    snprintf(sirz, sizeof sirz, "%s/test_api.sirz", argv[2]);
    snprintf(ply, sizeof ply, "%s/test_api.ply", argv[2]);
    snprintf(obj, sizeof obj, "%s/test_api_in.obj", argv[2]);
    CHECK(sirvdb_version_number() == SIRVDB_VERSION_NUMBER, "library %u, header %u", sirvdb_version_number(),
          SIRVDB_VERSION_NUMBER);
    sirvdb_options o;
    sirvdb_options_init(&o);
    o.res = 96; /* small and quick */
    sirvdb_stats st = {.size = sizeof st};
    uint8_t *mem = NULL;
    size_t n = 0;
    CHECK(sirvdb_compress_file_to_memory(argv[1], &o, &mem, &n, &st) == SIRVDB_OK, "%s", sirvdb_last_error());
    CHECK(st.res == 96 && st.bytes == n && st.latents > 0, "stats: K %d, %zu bytes", st.res, st.bytes);
    CHECK(sirvdb_compress_file(argv[1], sirz, &o, NULL) == SIRVDB_OK, "%s", sirvdb_last_error());
    FILE *f = fopen(sirz, "rb");
    uint8_t *disk = malloc(n + 1);
    size_t got = f ? fread(disk, 1, n + 1, f) : 0;
    if (f) fclose(f);
    CHECK(got == n && mem && !memcmp(disk, mem, n), "file and memory differ (%zu vs %zu bytes)", got, n);

    float *xyz = NULL;
    uint32_t *tri = NULL;
    size_t nv = 0, nf = 0;
    CHECK(sirvdb_decompress_to_mesh(mem, n, &o, &xyz, &nv, &tri, &nf, NULL) == SIRVDB_OK, "%s", sirvdb_last_error());
    CHECK(nv > 1000 && nf > 2000, "decoded %zu vertices, %zu faces", nv, nf);
    for (size_t i = 0; i < 3 * nf; i++)
        if (tri[i] >= nv) {
            CHECK(0, "face index %u of %zu vertices", tri[i], nv);
            break;
        }
    CHECK(sirvdb_decompress_file(sirz, ply, &o, NULL) == SIRVDB_OK, "%s", sirvdb_last_error());

    /* the decoded mesh as arrays, written as OBJ, compresses like the arrays themselves */
    FILE *w = fopen(obj, "w");
    for (size_t i = 0; w && i < nv; i++) fprintf(w, "v %.9g %.9g %.9g\n", xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
    for (size_t i = 0; w && i < nf; i++) fprintf(w, "f %u %u %u\n", tri[3 * i] + 1, tri[3 * i + 1] + 1, tri[3 * i + 2] + 1);
    if (w) fclose(w);
    uint8_t *a = NULL, *b = NULL;
    size_t na = 0, nb = 0;
    CHECK(sirvdb_compress_mesh(xyz, nv, tri, nf, &o, &a, &na, NULL) == SIRVDB_OK, "%s", sirvdb_last_error());
    CHECK(sirvdb_compress_file_to_memory(obj, &o, &b, &nb, NULL) == SIRVDB_OK, "%s", sirvdb_last_error());
    CHECK(na == nb && a && b && !memcmp(a, b, na), "arrays and file give different bytes (%zu vs %zu)", na, nb);
    sirvdb_free(a), sirvdb_free(b);
    /* the same at effort 3, whose refinement is priced by the input's curve along K (the
     * input at a second K and its surface: from the arrays, or read from the file) */
    sirvdb_options o3 = o;
    o3.res = 40, o3.effort = 3;
    CHECK(sirvdb_compress_mesh(xyz, nv, tri, nf, &o3, &a, &na, NULL) == SIRVDB_OK, "%s", sirvdb_last_error());
    CHECK(sirvdb_compress_file_to_memory(obj, &o3, &b, &nb, NULL) == SIRVDB_OK, "%s", sirvdb_last_error());
    CHECK(na == nb && a && b && !memcmp(a, b, na), "effort 3: arrays and file give different bytes (%zu vs %zu)", na, nb);
    sirvdb_free(a), sirvdb_free(b), sirvdb_free(xyz), sirvdb_free(tri);

    /* failures */
    uint8_t *x = NULL;
    size_t nx = 0;
    int rc = sirvdb_compress_file_to_memory("/nonexistent/mesh.ply", &o, &x, &nx, NULL);
    CHECK(rc == SIRVDB_ERROR_INPUT && *sirvdb_last_error() && !strchr(sirvdb_last_error(), '\n'),
          "missing input: %d %s", rc, sirvdb_last_error());
    CHECK(x == NULL && nx == 0, "output set on failure");
    rc = sirvdb_decompress_to_file(mem, n / 2, ply, &o, NULL);
    CHECK(rc == SIRVDB_ERROR_CORRUPT, "truncated .sirz: %d %s", rc, sirvdb_last_error());
    mem[n / 2] ^= 0x40;
    rc = sirvdb_decompress_to_file(mem, n, ply, &o, NULL);
    CHECK(rc == SIRVDB_ERROR_CORRUPT, "flipped byte: %d %s", rc, sirvdb_last_error());
    sirvdb_options old = o;
    old.size = 8;
    rc = sirvdb_compress_file_to_memory(argv[1], &old, &x, &nx, NULL);
    CHECK(rc == SIRVDB_ERROR_ARGUMENT && strstr(sirvdb_last_error(), "size"), "old options: %d %s", rc,
          sirvdb_last_error());
    /* the encoder's memory budget: one too small for any tile is refused, in one line */
    sirvdb_options tight = o;
    tight.max_memory = (size_t)100 << 20;
    rc = sirvdb_compress_file_to_memory(argv[1], &tight, &x, &nx, NULL);
    CHECK(rc != SIRVDB_OK && strstr(sirvdb_last_error(), "--max-memory") && x == NULL,
          "100 MiB for the encoder: %d %s", rc, sirvdb_last_error());
    o.res = 5;
    rc = sirvdb_compress_file_to_memory(argv[1], &o, &x, &nx, NULL);
    CHECK(rc == SIRVDB_ERROR_ARGUMENT, "resolution 5: %d %s", rc, sirvdb_last_error());
    CHECK(strcmp(sirvdb_error_name(SIRVDB_ERROR_CORRUPT), sirvdb_error_name(SIRVDB_ERROR_INPUT)) != 0, "error names");
    sirvdb_free(mem);
    free(disk);
    remove(sirz), remove(ply), remove(obj);
    return check_result("test_api");
}
