/* Streaming mesh writers (OBJ, binary little-endian PLY, binary STL). */
#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "c_locale.h"
#include "error.h"
#include "mesh_io.h"
#include "path_util.h"

int sv_mesh_writable_ext(const char *path)
{
    return sv_path_has_ext(path, ".obj") || sv_path_has_ext(path, ".ply") || sv_path_has_ext(path, ".stl");
}

/* Binary STL: an 80-byte header, the face count, then per face its unit normal, its three
 * corners (float32, little-endian like the hosts we build for) and 2 attribute bytes. */
static int write_stl(FILE *f, const sv_mesh *m)
{
    if (m->nfaces > 0xFFFFFFFFu) return sv_fail("binary STL holds at most 2^32 - 1 faces, the mesh has %zu", m->nfaces);
    unsigned char head[84] = "binary STL written by sirvdb";
    uint32_t n = (uint32_t)m->nfaces;
    memcpy(head + 80, &n, 4);
    fwrite(head, 1, sizeof head, f);
    for (size_t t = 0; t < m->nfaces; t++) {
        float rec[12];
        const float *v[3];
        for (int k = 0; k < 3; k++) v[k] = m->verts + 3 * (size_t)m->faces[3 * t + k];
        double e1[3], e2[3], nn[3], l;
        for (int d = 0; d < 3; d++) e1[d] = v[1][d] - v[0][d], e2[d] = v[2][d] - v[0][d];
        nn[0] = e1[1] * e2[2] - e1[2] * e2[1], nn[1] = e1[2] * e2[0] - e1[0] * e2[2], nn[2] = e1[0] * e2[1] - e1[1] * e2[0];
        l = sqrt(nn[0] * nn[0] + nn[1] * nn[1] + nn[2] * nn[2]);
        for (int d = 0; d < 3; d++) rec[d] = l > 0 ? (float)(nn[d] / l) : 0.0f;
        for (int k = 0; k < 3; k++) memcpy(rec + 3 + 3 * k, v[k], 3 * sizeof(float));
        fwrite(rec, sizeof rec, 1, f);
        fwrite("\0\0", 1, 2, f);
    }
    return 0;
}

static int write_obj(FILE *f, const sv_mesh *m)
{
    fprintf(f, "# written by sirvdb\n");
    for (size_t v = 0; v < m->nverts; v++)
        fprintf(f, "v %.9g %.9g %.9g\n", m->verts[3 * v], m->verts[3 * v + 1], m->verts[3 * v + 2]);
    for (size_t t = 0; t < m->nfaces; t++)
        fprintf(f, "f %u %u %u\n", m->faces[3 * t] + 1, m->faces[3 * t + 1] + 1,
                m->faces[3 * t + 2] + 1);
    return 0;
}

static int write_ply(FILE *f, const sv_mesh *m)
{
    fprintf(f,
            "ply\nformat binary_little_endian 1.0\ncomment written by sirvdb\n"
            "element vertex %zu\nproperty float x\nproperty float y\nproperty float z\n"
            "element face %zu\nproperty list uchar int vertex_indices\nend_header\n",
            m->nverts, m->nfaces);
    /* x86 and ARM are little-endian, as the format asks; floats are written as-is. */
    fwrite(m->verts, sizeof(float), 3 * m->nverts, f);
    enum { CHUNK = 4096 };
    unsigned char buf[CHUNK * 13];
    for (size_t t = 0; t < m->nfaces; t += CHUNK) {
        size_t n = m->nfaces - t < CHUNK ? m->nfaces - t : CHUNK;
        for (size_t i = 0; i < n; i++) {
            unsigned char *p = buf + 13 * i;
            p[0] = 3;
            memcpy(p + 1, m->faces + 3 * (t + i), 12);
        }
        fwrite(buf, 13, n, f);
    }
    return 0;
}

int sv_mesh_write(const char *path, const sv_mesh *m)
{
    if (!sv_mesh_writable_ext(path))
        return sv_fail("%s: unknown output mesh format (expected .obj, .ply or .stl)", path);
    char tmp[4096];
    FILE *f = sv_tmp_fopen(path, tmp, sizeof tmp);
    if (!f) return -1;
    int werr = 0;
    sv_c_locale l; /* an OBJ's numbers are written with points whatever the host's locale */
    sv_c_locale_enter(&l);
    if (sv_path_has_ext(path, ".obj"))
        write_obj(f, m);
    else if (sv_path_has_ext(path, ".stl"))
        werr = write_stl(f, m);
    else
        write_ply(f, m);
    sv_c_locale_leave(&l);
    if (werr) {
        fclose(f), remove(tmp);
        return -1;
    }
    int bad = ferror(f);
    if (fclose(f) != 0 || bad) {
        remove(tmp);
        return sv_fail("%s: write failed (disk full?)", path);
    }
    return sv_commit_tmp(tmp, path);
}
