/* Sparse marching cubes: closed, consistently outward-oriented output with shared
 * vertices on a sphere band; no cracks on random (ambiguous) sign patterns; the
 * transform and the thread count behave. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "error.h"
#include "smc.h"

typedef struct {
    uint32_t a, b; /* directed edge */
} dedge;

static int cmp_dedge(const void *x, const void *y)
{
    const dedge *p = x, *q = y;
    uint32_t pa = p->a < p->b ? p->a : p->b, pb = p->a < p->b ? p->b : p->a;
    uint32_t qa = q->a < q->b ? q->a : q->b, qb = q->a < q->b ? q->b : q->a;
    if (pa != qa) return pa < qa ? -1 : 1;
    if (pb != qb) return pb < qb ? -1 : 1;
    return (p->a > q->a) - (p->a < q->a);
}

/* Counts undirected edges used once (boundary), used by 3+ faces or twice in the same
 * direction (bad); calls on_boundary for each boundary edge. */
static void edge_stats(const sv_mesh *m, size_t *boundary, size_t *bad, int (*ok_boundary)(const sv_mesh *, uint32_t, uint32_t))
{
    size_t ne = 3 * m->nfaces;
    dedge *e = malloc(ne * sizeof *e);
    for (size_t f = 0; f < m->nfaces; f++)
        for (int i = 0; i < 3; i++) e[3 * f + i] = (dedge){m->faces[3 * f + i], m->faces[3 * f + (i + 1) % 3]};
    qsort(e, ne, sizeof *e, cmp_dedge);
    *boundary = *bad = 0;
    for (size_t i = 0; i < ne;) {
        size_t j = i + 1;
        while (j < ne && cmp_dedge(&e[i], &e[j]) / 2 == 0 && ((e[j].a == e[i].a && e[j].b == e[i].b) || (e[j].a == e[i].b && e[j].b == e[i].a))) j++;
        size_t n = j - i;
        if (n == 1) {
            if (!ok_boundary || !ok_boundary(m, e[i].a, e[i].b)) (*boundary)++;
        } else if (n > 2 || e[i].a == e[i + 1].a) {
            (*bad)++;
        }
        i = j;
    }
    free(e);
}

static const double identity[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};

static void sphere_band(void)
{
    const double R = 20.3, c = 32.0, band = 1.5 * sqrt(3.0);
    size_t cap = 200000, n = 0;
    int32_t *ijk = malloc(cap * 3 * sizeof *ijk);
    float *val = malloc(cap * sizeof *val);
    for (int i = 0; i < 64; i++)
        for (int j = 0; j < 64; j++)
            for (int k = 0; k < 64; k++) {
                double d = sqrt((i - c) * (i - c) + (j - c) * (j - c) + (k - c) * (k - c)) - R;
                if (fabs(d) < band && n < cap) {
                    ijk[3 * n] = i, ijk[3 * n + 1] = j, ijk[3 * n + 2] = k;
                    val[n++] = (float)d;
                }
            }
    sv_mesh m;
    CHECK(sv_smc(n, ijk, val, identity, 0, &m) == 0, "%s", sv_last_error());
    size_t boundary, bad;
    edge_stats(&m, &boundary, &bad, NULL);
    CHECK(m.nfaces > 1000, "only %zu faces", m.nfaces);
    CHECK(boundary == 0 && bad == 0, "sphere: %zu boundary edges, %zu non-manifold or flipped", boundary, bad);
    size_t inward = 0;
    double max_err = 0;
    for (size_t f = 0; f < m.nfaces; f++) {
        const float *a = m.verts + 3 * m.faces[3 * f], *b = m.verts + 3 * m.faces[3 * f + 1],
                    *cc = m.verts + 3 * m.faces[3 * f + 2];
        double u[3], v[3], nrm[3], cen[3];
        for (int k = 0; k < 3; k++) {
            u[k] = b[k] - a[k];
            v[k] = cc[k] - a[k];
            cen[k] = (a[k] + b[k] + cc[k]) / 3 - c;
        }
        nrm[0] = u[1] * v[2] - u[2] * v[1];
        nrm[1] = u[2] * v[0] - u[0] * v[2];
        nrm[2] = u[0] * v[1] - u[1] * v[0];
        if (nrm[0] * cen[0] + nrm[1] * cen[1] + nrm[2] * cen[2] <= 0) inward++;
    }
    for (size_t v = 0; v < m.nverts; v++) {
        double x = m.verts[3 * v] - c, y = m.verts[3 * v + 1] - c, z = m.verts[3 * v + 2] - c;
        max_err = fmax(max_err, fabs(sqrt(x * x + y * y + z * z) - R));
    }
    CHECK(inward == 0, "%zu of %zu faces face inward", inward, m.nfaces);
    /* linear interpolation of an exact SDF: error well under a tenth of a voxel */
    CHECK(max_err < 0.05, "vertex radius error %.4f voxels", max_err);
    printf("  sphere band: %zu voxels -> %zu vertices, %zu faces, closed, outward, max radius error %.4f\n", n,
           m.nverts, m.nfaces, max_err);

    /* the same voxels in another order and on one thread give the same surface */
    for (size_t i = 0; i < n / 2; i++) {
        size_t j = n - 1 - i;
        int32_t t[3];
        memcpy(t, ijk + 3 * i, 12);
        memcpy(ijk + 3 * i, ijk + 3 * j, 12);
        memcpy(ijk + 3 * j, t, 12);
        float tv = val[i];
        val[i] = val[j];
        val[j] = tv;
    }
    sv_mesh m1, m2;
    CHECK(sv_smc(n, ijk, val, identity, 1, &m1) == 0, "%s", sv_last_error());
    CHECK(sv_smc(n, ijk, val, identity, 2, &m2) == 0, "%s", sv_last_error());
    CHECK(m1.nfaces == m.nfaces && m1.nverts == m.nverts, "reordered input: %zu faces vs %zu", m1.nfaces, m.nfaces);
    CHECK(m1.nfaces == m2.nfaces && memcmp(m1.faces, m2.faces, 12 * m1.nfaces) == 0 &&
              memcmp(m1.verts, m2.verts, 12 * m1.nverts) == 0,
          "1 thread and 2 threads differ");

    /* the transform: scale 0.5 and translate (1, 2, 3) */
    double xf[12] = {0.5, 0, 0, 1, 0, 0.5, 0, 2, 0, 0, 0.5, 3};
    sv_mesh mx;
    CHECK(sv_smc(n, ijk, val, xf, 0, &mx) == 0, "%s", sv_last_error());
    double worst = 0;
    for (size_t v = 0; v < mx.nverts; v++) {
        double x = (mx.verts[3 * v] - 1) * 2 - c, y = (mx.verts[3 * v + 1] - 2) * 2 - c, z = (mx.verts[3 * v + 2] - 3) * 2 - c;
        worst = fmax(worst, fabs(sqrt(x * x + y * y + z * z) - R));
    }
    CHECK(mx.nverts == m1.nverts && worst < 0.05, "transformed sphere: radius error %.4f", worst);
    sv_mesh_free(&m);
    sv_mesh_free(&m1);
    sv_mesh_free(&m2);
    sv_mesh_free(&mx);
    free(ijk);
    free(val);
}

#define B 7 /* block side for the random test */

/* A boundary edge is fine if both its vertices lie on one outer face of the block. */
static int on_block_face(const sv_mesh *m, uint32_t a, uint32_t b)
{
    for (int k = 0; k < 3; k++) {
        float pa = m->verts[3 * a + k], pb = m->verts[3 * b + k];
        if ((pa == 0 && pb == 0) || (pa == B - 1 && pb == B - 1)) return 1;
    }
    return 0;
}

static void random_blocks(void)
{
    int32_t ijk[3 * B * B * B];
    float val[B * B * B];
    unsigned s = 12345;
    size_t total_faces = 0;
    for (int trial = 0; trial < 200; trial++) {
        size_t n = 0;
        for (int i = 0; i < B; i++)
            for (int j = 0; j < B; j++)
                for (int k = 0; k < B; k++) {
                    s = s * 1103515245u + 12345u;
                    ijk[3 * n] = i, ijk[3 * n + 1] = j, ijk[3 * n + 2] = k;
                    /* never exactly 0, so every vertex sits strictly inside its edge */
                    val[n++] = ((int)(s >> 16 & 0xff) - 127.5f) / 128.0f;
                }
        sv_mesh m;
        CHECK(sv_smc(n, ijk, val, identity, 0, &m) == 0, "%s", sv_last_error());
        size_t boundary, bad;
        edge_stats(&m, &boundary, &bad, on_block_face);
        CHECK(boundary == 0 && bad == 0, "random block %d: %zu cracks, %zu non-manifold or flipped edges", trial,
              boundary, bad);
        total_faces += m.nfaces;
        sv_mesh_free(&m);
    }
    printf("  200 random 7^3 blocks: %zu faces, no cracks, consistent orientation\n", total_faces);
}

static void table(void)
{
    const uint8_t *e;
    CHECK(sv_smc_case(0, &e) == 0 && sv_smc_case(255, &e) == 0, "uniform cubes make triangles");
    for (int c = 1; c < 255; c++) {
        int nt = sv_smc_case(c, &e);
        CHECK(nt >= 1 && nt <= SV_SMC_MAX_TRIS, "case %d: %d triangles", c, nt);
        for (int t = 0; t < 3 * nt; t++) {
            int c0, c1;
            sv_smc_edge_corners(e[t], &c0, &c1);
            CHECK(((c >> c0) & 1) != ((c >> c1) & 1), "case %d uses edge %d without a sign change", c, e[t]);
        }
    }
}

int main(void)
{
    table();
    sphere_band();
    random_blocks();
    sv_mesh m;
    int32_t one[3] = {0, 0, 0};
    float v = -1;
    CHECK(sv_smc(1, one, &v, identity, 0, &m) == 0 && m.nfaces == 0, "a single voxel makes no surface");
    sv_mesh_free(&m);
    return check_result("test_smc");
}
