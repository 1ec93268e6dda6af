#include "mesh.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "error.h"

int sv_mesh_alloc(sv_mesh *m, size_t nverts, size_t nfaces)
{
    memset(m, 0, sizeof *m);
    if (nverts > SIZE_MAX / (3 * sizeof(float)) || nfaces > SIZE_MAX / (3 * sizeof(uint32_t)))
        return sv_fail("mesh too large (%zu vertices, %zu faces)", nverts, nfaces);
    m->verts = malloc((nverts ? nverts : 1) * 3 * sizeof(float));
    m->faces = malloc((nfaces ? nfaces : 1) * 3 * sizeof(uint32_t));
    if (!m->verts || !m->faces) {
        sv_mesh_free(m);
        return sv_fail("out of memory for a mesh of %zu vertices, %zu faces", nverts, nfaces);
    }
    m->nverts = nverts;
    m->nfaces = nfaces;
    return 0;
}

void sv_mesh_free(sv_mesh *m)
{
    free(m->verts);
    free(m->faces);
    memset(m, 0, sizeof *m);
}

static double tri_area(const float *a, const float *b, const float *c)
{
    double u[3], v[3];
    for (int k = 0; k < 3; k++) {
        u[k] = (double)b[k] - a[k];
        v[k] = (double)c[k] - a[k];
    }
    double x = u[1] * v[2] - u[2] * v[1];
    double y = u[2] * v[0] - u[0] * v[2];
    double z = u[0] * v[1] - u[1] * v[0];
    return 0.5 * sqrt(x * x + y * y + z * z);
}

double sv_mesh_area(const sv_mesh *m)
{
    double area = 0;
    for (size_t f = 0; f < m->nfaces; f++) {
        const uint32_t *t = m->faces + 3 * f;
        area += tri_area(m->verts + 3 * t[0], m->verts + 3 * t[1], m->verts + 3 * t[2]);
    }
    return area;
}

int sv_mesh_validate(const sv_mesh *m, const char *what)
{
    if (m->nfaces == 0)
        return sv_fail("%s: the mesh has no (readable) faces", what);
    for (size_t i = 0; i < 3 * m->nfaces; i++)
        if (m->faces[i] >= m->nverts)
            return sv_fail("%s: face %zu refers to vertex %u of %zu", what, i / 3, m->faces[i],
                           m->nverts);
    for (size_t i = 0; i < 3 * m->nverts; i++)
        if (!isfinite(m->verts[i]))
            return sv_fail("%s: vertex %zu has a NaN or infinite coordinate", what, i / 3);
    double lo[3], hi[3];
    sv_mesh_bbox(m, lo, hi);
    double ext = fmax(hi[0] - lo[0], fmax(hi[1] - lo[1], hi[2] - lo[2]));
    if (!(ext > 0) || !isfinite(ext))
        return sv_fail("%s: the mesh is degenerate (all vertices coincide)", what);
    /* Area relative to the bbox: a mesh whose every face is degenerate has no surface. */
    if (!(sv_mesh_area(m) > 1e-12 * ext * ext))
        return sv_fail("%s: the mesh is degenerate (zero surface area)", what);
    return 0;
}

void sv_mesh_bbox(const sv_mesh *m, double lo[3], double hi[3])
{
    for (int k = 0; k < 3; k++) {
        lo[k] = INFINITY;
        hi[k] = -INFINITY;
    }
    for (size_t i = 0; i < 3 * m->nfaces; i++) {
        const float *v = m->verts + 3 * (size_t)m->faces[i];
        for (int k = 0; k < 3; k++) {
            if (v[k] < lo[k]) lo[k] = v[k];
            if (v[k] > hi[k]) hi[k] = v[k];
        }
    }
}

sv_norm sv_norm_from_mesh(const sv_mesh *m)
{
    double lo[3], hi[3];
    sv_mesh_bbox(m, lo, hi);
    return sv_norm_from_bbox(lo, hi);
}

sv_norm sv_norm_from_bbox(const double lo[3], const double hi[3])
{
    sv_norm n;
    n.scale = 0;
    for (int k = 0; k < 3; k++) {
        n.center[k] = 0.5 * (lo[k] + hi[k]);
        n.scale = fmax(n.scale, hi[k] - lo[k]);
    }
    return n;
}

sv_norm sv_norm_compact(sv_norm n)
{
    if (!(n.scale > 0.0 && n.scale < FLT_MAX / 2)) return n;
    sv_norm c = n;
    float s = (float)n.scale;
    if ((double)s < n.scale) s = nextafterf(s, INFINITY);
    c.scale = s;
    for (int k = 0; k < 3; k++) {
        c.center[k] = (float)n.center[k];
        /* the shift in normalised units: (delta center) * 1.99 / scale */
        if (!(fabs(c.center[k] - n.center[k]) * SV_NORM_SPAN <= 2e-5 * n.scale)) return n;
    }
    return c;
}

double sv_norm_unit(const sv_norm *n) { return n->scale / SV_NORM_SPAN; }

void sv_norm_apply(const sv_norm *n, const double in[3], double out[3])
{
    double s = SV_NORM_SPAN / n->scale;
    for (int k = 0; k < 3; k++) out[k] = (in[k] - n->center[k]) * s;
}

void sv_norm_invert(const sv_norm *n, const double in[3], double out[3])
{
    double s = sv_norm_unit(n);
    for (int k = 0; k < 3; k++) out[k] = in[k] * s + n->center[k];
}
