/* mesh2vdb core: the coarse-to-fine narrow band equals a brute-force dense band exactly,
 * distances match a brute-force point-triangle reference, and all three sign methods are
 * exact on watertight shapes (checked against an exact winding number). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "error.h"
#include "geom.h"
#include "mesh_io.h"
#include "sdf.h"
#include "shapes.h"

#define PI 3.14159265358979323846

/* Exact winding number: the sum of all solid angles (no far-field approximation). */
static double exact_winding(const sv_mesh *m, const double p[3])
{
    double w = 0;
    for (size_t f = 0; f < m->nfaces; f++) {
        double a[3], b[3], c[3];
        for (int k = 0; k < 3; k++) {
            a[k] = m->verts[3 * m->faces[3 * f] + k] - p[k];
            b[k] = m->verts[3 * m->faces[3 * f + 1] + k] - p[k];
            c[k] = m->verts[3 * m->faces[3 * f + 2] + k] - p[k];
        }
        double la = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
        double lb = sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
        double lc = sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
        double det = a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
                     a[2] * (b[0] * c[1] - b[1] * c[0]);
        double ab = a[0] * b[0] + a[1] * b[1] + a[2] * b[2], bc = b[0] * c[0] + b[1] * c[1] + b[2] * c[2];
        double ca = c[0] * a[0] + c[1] * a[1] + c[2] * a[2];
        w += 2 * atan2(det, la * lb * lc + ab * lc + bc * la + ca * lb);
    }
    return w / (4 * PI);
}

static uint64_t key(const int32_t *p) { return (uint64_t)p[0] << 42 | (uint64_t)p[1] << 21 | (uint64_t)p[2]; }

/* Dense brute force over all K^3 points: unsigned distance where below tau, else -1. */
static float *brute_band(const sv_mesh *nm, int K, double band)
{
    double h = sv_sir_spacing(K), tau = sv_sir_tau(K, band);
    float *d = malloc((size_t)K * K * K * sizeof *d);
    for (int i = 0; i < K; i++)
        for (int j = 0; j < K; j++)
            for (int k = 0; k < K; k++) {
                double p[3] = {-1 + i * h, -1 + j * h, -1 + k * h}, best = INFINITY;
                for (size_t f = 0; f < nm->nfaces; f++) {
                    double t[9], q[3];
                    int feat;
                    for (int v = 0; v < 9; v++) t[v] = nm->verts[3 * nm->faces[3 * f + v / 3] + v % 3];
                    double d2 = sv_point_tri_d2(p, t, t + 3, t + 6, q, &feat);
                    if (d2 < best) best = d2;
                }
                double dist = sqrt(best);
                d[((size_t)i * K + j) * K + k] = dist < tau ? (float)dist : -1.0f;
            }
    return d;
}

/* The band of mesh m at K equals brute force exactly; for closed meshes also the signs. */
static void check_mesh(const char *name, const sv_mesh *m, int K, double band, int closed)
{
    sv_norm norm = sv_norm_from_mesh(m);
    sv_mesh nm;
    CHECK(sv_mesh_normalised(m, &norm, &nm) == 0, "%s", name);
    float *ref = brute_band(&nm, K, band);
    size_t nref = 0;
    for (size_t i = 0; i < (size_t)K * K * K; i++) nref += ref[i] >= 0;
    double h = sv_sir_spacing(K);

    for (int method = 0; method < SV_SIGN_COUNT; method++) {
        sv_sdf_opts o;
        sv_sdf_defaults(&o);
        o.res = K;
        o.band = band;
        o.sign = (sv_sign_method)method;
        o.trim_open = 0; /* the plain band of Eq. (1) */
        sv_sir s;
        CHECK(sv_mesh_to_sir(m, &o, &s, NULL) == 0, "%s: %s", name, sv_last_error());
        CHECK(s.n == nref, "%s K=%d %s: %zu points, brute force %zu", name, K, sv_sign_name(o.sign), s.n, nref);
        double max_rel = 0;
        size_t missing = 0, wrong_sign = 0, unsorted = 0;
        for (size_t i = 0; i < s.n; i++) {
            const int32_t *p = s.ijk + 3 * i;
            if (i && key(p - 3) >= key(p)) unsorted++;
            float r = ref[((size_t)p[0] * K + p[1]) * K + p[2]];
            if (r < 0) {
                missing++;
                continue;
            }
            double rel = fabs(fabs(s.dist[i]) - r) / fmax(r, 1e-12);
            if (r > 1e-9 && rel > max_rel) max_rel = rel;
            if (closed && r > 1e-6 * h) {
                double q[3] = {-1 + p[0] * h, -1 + p[1] * h, -1 + p[2] * h};
                int inside = fabs(exact_winding(&nm, q)) > 0.5;
                if (inside != (s.dist[i] < 0)) wrong_sign++;
            }
        }
        CHECK(missing == 0, "%s: %zu points not in the brute-force band", name, missing);
        CHECK(max_rel < 1e-5, "%s: distance relative error %.3g", name, max_rel);
        CHECK(unsorted == 0, "%s: %zu points out of (i, j, k) order", name, unsorted);
        if (closed)
            CHECK(wrong_sign == 0, "%s K=%d sign %s: %zu of %zu signs wrong", name, K, sv_sign_name(o.sign),
                  wrong_sign, s.n);
        /* trimming only removes points past open boundaries: a subset, equal when closed */
        if (method == SV_SIGN_PSEUDONORMAL) {
            sv_sir st;
            o.trim_open = 1;
            CHECK(sv_mesh_to_sir(m, &o, &st, NULL) == 0, "%s", sv_last_error());
            size_t j = 0, extra = 0;
            for (size_t i = 0; i < st.n; i++) {
                while (j < s.n && key(s.ijk + 3 * j) < key(st.ijk + 3 * i)) j++;
                if (j == s.n || key(s.ijk + 3 * j) != key(st.ijk + 3 * i) || s.dist[j] != st.dist[i]) extra++;
            }
            CHECK(extra == 0, "%s: trimming added or changed %zu points", name, extra);
            if (closed) CHECK(st.n == s.n, "%s: trimming removed %zu points of a closed mesh", name, s.n - st.n);
            else CHECK(st.n < s.n, "%s: trimming removed nothing from an open mesh", name);
            printf("  %-22s trimming past open boundaries keeps %zu of %zu points\n", name, st.n, s.n);
            sv_sir_free(&st);
            o.trim_open = 0;
        }
        /* thread count must not change anything */
        if (method == 0) {
            sv_sir s1;
            o.threads = 1;
            CHECK(sv_mesh_to_sir(m, &o, &s1, NULL) == 0, "%s", sv_last_error());
            CHECK(s1.n == s.n && memcmp(s1.ijk, s.ijk, 12 * s.n) == 0 && memcmp(s1.dist, s.dist, 4 * s.n) == 0,
                  "%s: 1 thread and all threads differ", name);
            sv_sir_free(&s1);
        }
        sv_sir_free(&s);
    }
    printf("  %-22s K=%-3d band %.2f: %zu points match brute force\n", name, K, band, nref);
    free(ref);
    sv_mesh_free(&nm);
}

int main(int argc, char **argv)
{
    const char *meshes = argc > 1 ? argv[1] : "../shared/meshes";
    sv_mesh m;
    shape_sphere(&m, 1.0, 24, 12, 2.0);
    check_mesh("sphere", &m, 32, 1.0, 1);
    check_mesh("sphere", &m, 27, 2.5, 1);
    sv_mesh_free(&m);
    shape_torus(&m, 1.0, 0.35, 32, 12);
    check_mesh("torus", &m, 36, 1.0, 1);
    sv_mesh_free(&m);
    double lo[3] = {-1, -0.5, -0.3}, hi[3] = {1, 0.7, 0.4};
    shape_box(&m, lo, hi, 2);
    check_mesh("box", &m, 33, 1.0, 1);
    sv_mesh_free(&m);
    shape_sphere(&m, 1.0, 24, 12, 0.6);
    check_mesh("open sphere", &m, 32, 1.0, 0);
    sv_mesh_free(&m);
    char path[1024];
    snprintf(path, sizeof path, "%s/test/cad__gen-cable_clip_v0.ply", meshes);
    if (sv_mesh_read(path, &m) == 0) {
        check_mesh("cable_clip_v0", &m, 40, 1.0, 1);
        sv_mesh_free(&m);
    } else {
        printf("  skip: %s\n", sv_last_error());
    }
    snprintf(path, sizeof path, "%s/test/animals__0ad-crow.ply", meshes);
    if (sv_mesh_read(path, &m) == 0) {
        check_mesh("0ad-crow (open)", &m, 32, 1.0, 0);
        sv_mesh_free(&m);
    } else {
        printf("  skip: %s\n", sv_last_error());
    }

    /* any face orientation: a torus and an open sphere with 10% and 50% of their faces
     * flipped give the band of the consistent mesh (the same voxels, distances to
     * rounding) under the pseudo-normal and winding signs */
    for (int shape = 0; shape < 2; shape++) {
        sv_mesh ref;
        if (shape == 0) shape_torus(&ref, 1.0, 0.35, 32, 12);
        else shape_sphere(&ref, 1.0, 24, 12, 0.6);
        for (int sign = 0; sign < 2; sign++) {
            sv_sdf_opts so;
            sv_sdf_defaults(&so);
            so.res = 40;
            so.sign = sign ? SV_SIGN_WINDING : SV_SIGN_PSEUDONORMAL;
            sv_sir a;
            CHECK(sv_mesh_to_sir(&ref, &so, &a, NULL) == 0, "%s", sv_last_error());
            for (int pct = 10; pct <= 50; pct += 40) {
                sv_mesh fm;
                CHECK(sv_mesh_alloc(&fm, ref.nverts, ref.nfaces) == 0, "alloc");
                memcpy(fm.verts, ref.verts, 3 * ref.nverts * sizeof *fm.verts);
                memcpy(fm.faces, ref.faces, 3 * ref.nfaces * sizeof *fm.faces);
                unsigned long long r = 12345 + (unsigned)pct;
                size_t nflip = 0;
                for (size_t f = 0; f < fm.nfaces; f++) {
                    r = r * 6364136223846793005ull + 1442695040888963407ull;
                    if ((r >> 33) % 100 < (unsigned)pct) {
                        uint32_t t = fm.faces[3 * f];
                        fm.faces[3 * f] = fm.faces[3 * f + 1], fm.faces[3 * f + 1] = t;
                        nflip++;
                    }
                }
                sv_sir b;
                CHECK(sv_mesh_to_sir(&fm, &so, &b, NULL) == 0, "%s", sv_last_error());
                int same = a.n == b.n && !memcmp(a.ijk, b.ijk, 3 * a.n * sizeof *a.ijk);
                double worst = 0;
                for (size_t i = 0; same && i < a.n; i++)
                    worst = fmax(worst, fabs((double)a.dist[i] - (double)b.dist[i]) / sv_sir_tau(so.res, so.band));
                CHECK(same && worst < 1e-5, "%s, %s, %d%% flipped (%zu faces): %zu voxels vs %zu, worst %.3g tau",
                      shape ? "open sphere" : "torus", sv_sign_name(so.sign), pct, nflip, b.n, a.n, worst);
                sv_sir_free(&b);
                sv_mesh_free(&fm);
            }
            sv_sir_free(&a);
        }
        sv_mesh_free(&ref);
    }

    /* bad options are refused */
    shape_sphere(&m, 1.0, 8, 4, 2.0);
    sv_sdf_opts o;
    sv_sir s;
    sv_sdf_defaults(&o);
    o.res = 8;
    CHECK(sv_mesh_to_sir(&m, &o, &s, NULL) != 0, "K=8 accepted");
    o.res = 4096;
    CHECK(sv_mesh_to_sir(&m, &o, &s, NULL) != 0, "K=4096 accepted");
    sv_mesh_free(&m);
    return check_result("test_sdf");
}
