#include "shapes.h"

#include "error.h"
#include "mesh_io.h"

#include <math.h>
#include <stdio.h>

#define PI 3.14159265358979323846

static void set_v(sv_mesh *m, size_t i, double x, double y, double z)
{
    m->verts[3 * i] = (float)x;
    m->verts[3 * i + 1] = (float)y;
    m->verts[3 * i + 2] = (float)z;
}

static void set_f(sv_mesh *m, size_t *nf, uint32_t a, uint32_t b, uint32_t c)
{
    m->faces[3 * *nf] = a;
    m->faces[3 * *nf + 1] = b;
    m->faces[3 * *nf + 2] = c;
    (*nf)++;
}

static double centroid_z(const sv_mesh *m, uint32_t a, uint32_t b, uint32_t c)
{
    return (m->verts[3 * a + 2] + m->verts[3 * b + 2] + m->verts[3 * c + 2]) / 3.0;
}

int shape_sphere(sv_mesh *m, double r, int nu, int nv, double cap_z)
{
    /* vertices: two poles + (nv - 1) rings of nu */
    size_t nverts = 2 + (size_t)(nv - 1) * nu;
    if (sv_mesh_alloc(m, nverts, 2 * (size_t)nu * (nv - 1))) return -1;
    set_v(m, 0, 0, 0, r);
    set_v(m, 1, 0, 0, -r);
    for (int j = 1; j < nv; j++)
        for (int i = 0; i < nu; i++) {
            double th = PI * j / nv, ph = 2 * PI * i / nu;
            set_v(m, 2 + (size_t)(j - 1) * nu + i, r * sin(th) * cos(ph), r * sin(th) * sin(ph), r * cos(th));
        }
    size_t nf = 0;
#define RING(j, i) ((uint32_t)(2 + (size_t)((j) - 1) * nu + ((i) % nu)))
    for (int i = 0; i < nu; i++) {
        uint32_t t[3] = {0, RING(1, i), RING(1, i + 1)};
        if (centroid_z(m, t[0], t[1], t[2]) <= cap_z) set_f(m, &nf, t[0], t[1], t[2]);
        uint32_t b[3] = {1, RING(nv - 1, i + 1), RING(nv - 1, i)};
        if (centroid_z(m, b[0], b[1], b[2]) <= cap_z) set_f(m, &nf, b[0], b[1], b[2]);
    }
    for (int j = 1; j + 1 < nv; j++)
        for (int i = 0; i < nu; i++) {
            uint32_t a = RING(j, i), b = RING(j + 1, i), c = RING(j + 1, i + 1), d = RING(j, i + 1);
            if (centroid_z(m, a, b, c) <= cap_z) set_f(m, &nf, a, b, c);
            if (centroid_z(m, a, c, d) <= cap_z) set_f(m, &nf, a, c, d);
        }
#undef RING
    m->nfaces = nf;
    return 0;
}

int shape_torus(sv_mesh *m, double R, double r, int nu, int nv)
{
    if (sv_mesh_alloc(m, (size_t)nu * nv, 2 * (size_t)nu * nv)) return -1;
    for (int i = 0; i < nu; i++)
        for (int j = 0; j < nv; j++) {
            double u = 2 * PI * i / nu, v = 2 * PI * j / nv;
            set_v(m, (size_t)i * nv + j, (R + r * cos(v)) * cos(u), (R + r * cos(v)) * sin(u), r * sin(v));
        }
    size_t nf = 0;
    for (int i = 0; i < nu; i++)
        for (int j = 0; j < nv; j++) {
            uint32_t a = (uint32_t)(i * nv + j), b = (uint32_t)(((i + 1) % nu) * nv + j);
            uint32_t c = (uint32_t)(((i + 1) % nu) * nv + (j + 1) % nv), d = (uint32_t)(i * nv + (j + 1) % nv);
            set_f(m, &nf, a, b, c);
            set_f(m, &nf, a, c, d);
        }
    return 0;
}

int shape_box(sv_mesh *m, const double lo[3], const double hi[3], int n)
{
    size_t per = (size_t)(n + 1) * (n + 1);
    if (sv_mesh_alloc(m, 6 * per, 12 * (size_t)n * n)) return -1;
    size_t nv = 0, nf = 0;
    for (int axis = 0; axis < 3; axis++)
        for (int side = 0; side < 2; side++) {
            int u = (axis + 1) % 3, v = (axis + 2) % 3;
            size_t base = nv;
            for (int a = 0; a <= n; a++)
                for (int b = 0; b <= n; b++) {
                    double p[3];
                    p[axis] = side ? hi[axis] : lo[axis];
                    p[u] = lo[u] + (hi[u] - lo[u]) * a / n;
                    p[v] = lo[v] + (hi[v] - lo[v]) * b / n;
                    set_v(m, nv++, p[0], p[1], p[2]);
                }
            for (int a = 0; a < n; a++)
                for (int b = 0; b < n; b++) {
                    uint32_t p00 = (uint32_t)(base + (size_t)a * (n + 1) + b), p10 = p00 + (uint32_t)(n + 1);
                    uint32_t p01 = p00 + 1, p11 = p10 + 1;
                    /* (u, v, axis) is right-handed: u x v = +axis, so ccw in (u, v) faces +axis */
                    if (side) {
                        set_f(m, &nf, p00, p10, p11);
                        set_f(m, &nf, p00, p11, p01);
                    } else {
                        set_f(m, &nf, p00, p11, p10);
                        set_f(m, &nf, p00, p01, p11);
                    }
                }
        }
    return 0;
}

int shape_plane(sv_mesh *m, double s, double z0, int n)
{
    if (sv_mesh_alloc(m, (size_t)(n + 1) * (n + 1), 2 * (size_t)n * n)) return -1;
    for (int a = 0; a <= n; a++)
        for (int b = 0; b <= n; b++)
            set_v(m, (size_t)a * (n + 1) + b, -s + 2 * s * a / n, -s + 2 * s * b / n, z0);
    size_t nf = 0;
    for (int a = 0; a < n; a++)
        for (int b = 0; b < n; b++) {
            uint32_t p00 = (uint32_t)(a * (n + 1) + b), p10 = p00 + (uint32_t)(n + 1);
            set_f(m, &nf, p00, p10, p10 + 1);
            set_f(m, &nf, p00, p10 + 1, p00 + 1);
        }
    return 0;
}

int test_example_mesh(int argc, char **argv, const char *prog, sv_mesh *m)
{
    if (argc < 2) {
        fprintf(stderr, "usage: %s EXAMPLE_MESH\n", prog);
        return 2;
    }
    if (sv_mesh_read(argv[1], m)) {
        printf("FAIL %s\n", sv_last_error());
        return 1;
    }
    return 0;
}
