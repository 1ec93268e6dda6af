/* The smallest program on libsirvdb: compresses a mesh or level set to a .sirz file and
 * decodes it back to a mesh, through include/sirvdb.h only.
 *   example IN.(obj|ply|off|stl|vdb) OUT.sirz DECODED.(ply|obj|vdb) */
#include <sirvdb.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int main(int argc, char **argv)
{
    if (argc != 4) {
        fprintf(stderr, "usage: %s IN OUT.sirz DECODED.(ply|obj|vdb)\n", argv[0]);
        return 2;
    }
    if (sirvdb_version_number() / 100 != SIRVDB_VERSION_NUMBER / 100) {
        fprintf(stderr, "libsirvdb %s does not match the header\n", sirvdb_version_string());
        return 1;
    }
    sirvdb_options o;
    sirvdb_options_init(&o);
    sirvdb_stats st = {.size = sizeof st};

    /* in memory first, then the same to a file: both must give the same bytes */
    uint8_t *buf = NULL;
    size_t n = 0;
    int rc = sirvdb_compress_file_to_memory(argv[1], &o, &buf, &n, &st);
    if (rc == SIRVDB_OK) rc = sirvdb_compress_file(argv[1], argv[2], &o, NULL);
    if (rc != SIRVDB_OK) {
        fprintf(stderr, "example: compress: %s (%s)\n", sirvdb_last_error(), sirvdb_error_name(rc));
        sirvdb_free(buf);
        return 1;
    }
    printf("%s -> %s: %zu bytes, K=%d, %zu voxels, %zu latents\n", argv[1], argv[2], n, st.res, st.voxels,
           st.latents);

    float *xyz = NULL;
    uint32_t *tri = NULL;
    size_t nv = 0, nf = 0;
    rc = sirvdb_decompress_to_mesh(buf, n, &o, &xyz, &nv, &tri, &nf, NULL);
    if (rc == SIRVDB_OK) rc = sirvdb_decompress_file(argv[2], argv[3], &o, NULL);
    sirvdb_free(buf);
    if (rc != SIRVDB_OK) {
        fprintf(stderr, "example: decompress: %s (%s)\n", sirvdb_last_error(), sirvdb_error_name(rc));
        return 1;
    }
    printf("%s -> %s: %zu vertices, %zu faces\n", argv[2], argv[3], nv, nf);
    sirvdb_free(xyz);
    sirvdb_free(tri);
    return 0;
}
