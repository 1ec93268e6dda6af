/* Hostile mesh files: truncations and byte flips of real PLY, OFF and STL files must
 * give a mesh or a clear error, never a crash or a hang (ctest's timeout catches hangs).
 * And our OFF and OBJ readers (and the ASCII STL check) read what OpenMesh's misread or
 * should not open. */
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

/* 1 if faces t and t + 1 are the fan of one quad: (a0 a1 a2), (a0 a2 b2). */
static int quad_next(const sv_mesh *m, size_t t)
{
    const uint32_t *a = m->faces + 3 * t;
    return t + 1 < m->nfaces && a[3] == a[0] && a[4] == a[2];
}

/* Writes m as OFF (off 1) or OBJ (0), with coordinates that read back exactly; with
 * extras, also what a reader must skip or fold: comments, blank lines, vertex colours,
 * face colours (OFF), texture and normal indices, other statements and an mtllib line
 * naming /dev/zero (OBJ), and the two triangles of each fan pair as one quad. Returns the
 * number of face lines. */
static size_t mesh_text(const sv_mesh *m, const char *path, int off, int extras)
{
    size_t lines = 0;
    for (size_t t = 0; t < m->nfaces; t++, lines++) t += extras && quad_next(m, t);
    FILE *f = fopen(path, "w");
    if (off) fprintf(f, "%s\n", extras ? "COFF" : "OFF");
    if (extras) fprintf(f, off ? "# a comment\n\n" : "mtllib ../../../../../../../../../../dev/zero\ng part\nvt 0 0\n");
    if (off) fprintf(f, "%zu %zu 0\n", m->nverts, lines);
    for (size_t v = 0; v < m->nverts; v++) {
        fprintf(f, off ? "%.9g %.9g %.9g" : "v %.9g %.9g %.9g", m->verts[3 * v], m->verts[3 * v + 1],
                m->verts[3 * v + 2]);
        fprintf(f, extras ? " 0.5 0.5 0.5%s\n" : "\n", off ? " 1" : "");
    }
    if (extras && !off) fprintf(f, "usemtl skin\ns 1\n");
    for (size_t t = 0; t < m->nfaces; t++) {
        const uint32_t *a = m->faces + 3 * t;
        if (extras && quad_next(m, t)) {
            if (off) fprintf(f, "4 %u %u %u %u 255 0 0\n", a[0], a[1], a[2], a[5]);
            else /* the last corner counted back from the end */
                fprintf(f, "f %u/1 %u/1 %u/1 %lld/1\n", a[0] + 1, a[1] + 1, a[2] + 1, (long long)a[5] - (long long)m->nverts);
            t++;
            continue;
        }
        fprintf(f, off ? "3 %u %u %u" : "f %u %u %u", a[0] + !off, a[1] + !off, a[2] + !off);
        if (!extras) fprintf(f, "\n");
        else fprintf(f, off ? " 4000000000 0 0\n" : " # the rest\n"); /* OpenMesh read 4e9 as the next face's count */
    }
    fclose(f);
    return lines;
}

/* 1 if a and b are the same mesh, bit for bit. */
static int same_mesh(const sv_mesh *a, const sv_mesh *b)
{
    return a->nverts == b->nverts && a->nfaces == b->nfaces &&
           !memcmp(a->verts, b->verts, 3 * a->nverts * sizeof *a->verts) &&
           !memcmp(a->faces, b->faces, 3 * a->nfaces * sizeof *a->faces);
}

/* The OFF and OBJ files of one mesh, plain and with extras, read back as that mesh, bit
 * for bit; bad OFF files are refused with a message. */
static void text_readers(const sv_mesh *m, const char *dir)
{
    char path[600];
    for (int k = 0; k < 4; k++) {
        int off = k & 1, extras = k >> 1;
        snprintf(path, sizeof path, "%s/r%d.%s", dir, k, off ? "off" : "obj");
        size_t lines = mesh_text(m, path, off, extras);
        CHECK(!extras || lines < m->nfaces, "no quads in %s", path);
        sv_mesh a;
        CHECK(sv_mesh_read(path, &a) == 0, "%s", sv_last_error());
        CHECK(same_mesh(&a, m), "%s read as %zu vertices and %zu faces, not %zu and %zu (or other values)", path,
              a.nverts, a.nfaces, m->nverts, m->nfaces);
        sv_mesh_free(&a);
        remove(path);
    }
    static const struct {
        const char *ext, *text;
        size_t nverts, nfaces;
    } good[] = {
        {"obj", "\xEF\xBB\xBFv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 2 4 3\n", 4, 1}, /* a byte-order mark */
        {"obj", "v 0 0 0\rv 1 0 0\rv 0 1 0\rf 1 2 3\r", 3, 1},                       /* old Mac line ends */
        {"off", "OFF\r\n3 1\r\n0 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2\r\n", 3, 1},         /* CR LF, no edge count */
        {"off", "OFF3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2", 3, 1},                     /* ModelNet40's header */
        {"off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 3.40282347e+38\n0\n3 0 1 2\n", 3, 1},  /* FLT_MAX; no corners */
        {"stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n", 3, 1},
    };
    for (size_t k = 0; k < sizeof good / sizeof good[0]; k++) {
        snprintf(path, sizeof path, "%s/good.%s", dir, good[k].ext);
        put(path, (const unsigned char *)good[k].text, strlen(good[k].text));
        sv_mesh d;
        int rc = sv_mesh_read(path, &d);
        CHECK(rc == 0 && d.nverts == good[k].nverts && d.nfaces == good[k].nfaces,
              "good %s %zu: rc %d (%s), %zu vertices and %zu faces, want %zu and %zu", good[k].ext, k, rc,
              rc ? sv_last_error() : "", rc ? 0 : d.nverts, rc ? 0 : d.nfaces, good[k].nverts, good[k].nfaces);
        if (rc == 0) {
            if (d.nfaces)
                CHECK(d.faces[0] == (k ? 0u : 1u) && d.faces[2] == 2, "good %s %zu: face (%u %u %u)", good[k].ext, k,
                      d.faces[0], d.faces[1], d.faces[2]);
            sv_mesh_free(&d);
        }
        remove(path);
    }
    static const char nul_obj[] = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\0\n";
    static const struct {
        const char *ext, *text;
        size_t len; /* 0: strlen(text) */
        const char *error;
    } bad[] = {
        {"off", "OFF BINARY\n\3\0\0\0\1\0\0\0\0\0\0\0", 0, "binary OFF is not read"},
        {"off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n300 0 1 2\n", 0, "line 6: a face of 300 corners"},
        {"off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", 0, "line 6: vertex index 3 names no vertex"},
        {"off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", 0, "line 6: a face of 4 corners lists 3"},
        {"off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", 0, "ends early"},
        {"off", "OFF\n9000 1 0\n0 0 0\n", 0, "more than the file holds"},
        {"obj", "v 0 0 0\nv 1 0 0\n# c\nv 0 1 0\nf 1 2 4\n", 0, "line 5: face index '4' names no vertex"},
        {"obj", "v 0 0 0\nv 1 0 0\nv 0 1\n", 0, "line 3: a vertex needs three coordinates"},
        {"obj", "v 0 0 0\nv 1 0 0\nv 0 1e39 0\n", 0, "line 3: vertex coordinate '1e39' is not a finite number"},
        {"obj", nul_obj, sizeof nul_obj - 1, "line 4: a NUL byte"},
        {"off", "OFF\n99999999999999999999999999999999999999999999999999999999999999999999 1 0\n", 0, "line 2: value"},
        {"stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex nan 0 0\nvertex 0 1 0\nendloop\nendfacet\n", 0,
         "line 5: vertex coordinate 'nan' is not a finite number"}, /* OpenMesh read it as 0 */
    };
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        snprintf(path, sizeof path, "%s/bad.%s", dir, bad[k].ext);
        put(path, (const unsigned char *)bad[k].text, bad[k].len ? bad[k].len : strlen(bad[k].text));
        sv_mesh d;
        int rc = sv_mesh_read(path, &d);
        CHECK(rc != 0 && strstr(sv_last_error(), bad[k].error), "bad %s %zu: rc %d, error '%s', want '%s'", bad[k].ext,
              k, rc, rc ? sv_last_error() : "", bad[k].error);
        if (rc == 0) sv_mesh_free(&d);
        remove(path);
    }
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
    mesh_text(&m, off, 1, 0);
    mesh_text(&m, obj, 0, 0);
    stl_binary(&m, stl);
    text_readers(&m, dir);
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
