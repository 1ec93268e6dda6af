/* Hostile mesh files: truncations and byte flips of real PLY, OFF and STL files must
 * give a mesh or a clear error, never a crash or a hang (ctest's timeout catches hangs). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "check.h"
#include "error.h"
#include "mesh_io.h"

static unsigned char *slurp(const char *path, size_t *n)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long sz = ftell(f);
    fseek(f, 0, SEEK_SET);
    unsigned char *b = malloc(sz > 0 ? (size_t)sz : 1);
    *n = b ? fread(b, 1, (size_t)sz, f) : 0;
    fclose(f);
    return b;
}

static void put(const char *path, const unsigned char *b, size_t n)
{
    FILE *f = fopen(path, "wb");
    fwrite(b, 1, n, f);
    fclose(f);
}

static void mesh_text(const sv_mesh *m, const char *path, int off)
{
    FILE *f = fopen(path, "w");
    if (off) fprintf(f, "OFF\n%zu %zu 0\n", m->nverts, m->nfaces);
    for (size_t v = 0; v < m->nverts; v++)
        fprintf(f, off ? "%g %g %g\n" : "v %g %g %g\n", m->verts[3 * v], m->verts[3 * v + 1], m->verts[3 * v + 2]);
    for (size_t t = 0; t < m->nfaces; t++)
        fprintf(f, off ? "3 %u %u %u\n" : "f %u %u %u\n", m->faces[3 * t] + !off, m->faces[3 * t + 1] + !off,
                m->faces[3 * t + 2] + !off);
    fclose(f);
}

static void stl_binary(const sv_mesh *m, const char *path)
{
    FILE *f = fopen(path, "wb");
    unsigned char hdr[80] = {0};
    uint32_t n = (uint32_t)m->nfaces;
    fwrite(hdr, 1, 80, f);
    fwrite(&n, 4, 1, f);
    for (size_t t = 0; t < m->nfaces; t++) {
        float rec[12] = {0};
        for (int i = 0; i < 3; i++) memcpy(rec + 3 + 3 * i, m->verts + 3 * m->faces[3 * t + i], 12);
        fwrite(rec, 4, 12, f);
        fwrite("\0", 1, 2, f);
    }
    fclose(f);
}

/* Reads corrupted copies of src (named with src's extension) and counts outcomes. */
static void sweep(const char *src, const char *dir, unsigned seed)
{
    size_t n;
    unsigned char *orig = slurp(src, &n);
    CHECK(orig != NULL, "cannot read %s", src);
    if (!orig) return;
    const char *ext = strrchr(src, '.');
    char path[512];
    snprintf(path, sizeof path, "%s/corrupt%s", dir, ext);
    unsigned char *b = malloc(n);
    int ok = 0, rejected = 0;
    for (int trial = 0; trial < 120; trial++) {
        memcpy(b, orig, n);
        size_t len = n;
        seed = seed * 1103515245u + 12345u;
        if (trial < 60) {
            /* truncate: densely over the first 512 bytes (the header), then anywhere */
            len = trial < 40 ? (size_t)(seed >> 8) % (n < 512 ? n : 512) : (size_t)(seed >> 8) % n;
        } else {
            /* flip 1-8 bytes, mostly in the header */
            int flips = 1 + (int)(seed >> 28) % 8;
            for (int k = 0; k < flips; k++) {
                seed = seed * 1103515245u + 12345u;
                size_t at = (seed >> 4) % (trial % 2 ? n : (n < 256 ? n : 256));
                b[at] ^= (unsigned char)(1 + (seed >> 20) % 255);
            }
        }
        put(path, b, len);
        sv_mesh m;
        if (sv_mesh_read(path, &m) == 0) {
            ok++;
            sv_mesh_validate(&m, path); /* may fail: e.g. out-of-range indices; must not crash */
            sv_mesh_free(&m);
        } else {
            CHECK(strlen(sv_last_error()) > 0, "no error message for a rejected file");
            rejected++;
        }
    }
    printf("  %-10s 120 corrupted copies: %d read, %d rejected\n", ext, ok, rejected);
    free(b);
    free(orig);
    remove(path);
}

int main(int argc, char **argv)
{
    const char *example = argc > 1 ? argv[1] : "examples/homer.ply";
    char dir[] = "/tmp/sirvdb-corrupt-XXXXXX";
    CHECK(mkdtemp(dir) != NULL, "mkdtemp");
    sv_mesh m;
    CHECK(sv_mesh_read(example, &m) == 0, "%s", sv_last_error());
    char off[600], obj[600], stl[600];
    snprintf(off, sizeof off, "%s/m.off", dir);
    snprintf(obj, sizeof obj, "%s/m.obj", dir);
    snprintf(stl, sizeof stl, "%s/m.stl", dir);
    mesh_text(&m, off, 1);
    mesh_text(&m, obj, 0);
    stl_binary(&m, stl);
    sv_mesh_free(&m);
    sweep(example, dir, 1);
    sweep(off, dir, 2);
    sweep(obj, dir, 3);
    sweep(stl, dir, 4);
    remove(off);
    remove(obj);
    remove(stl);
    rmdir(dir);
    return check_result("test_mesh_corrupt");
}
