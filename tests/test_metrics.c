/* Tests of the evaluation: area sampling, the k-d tree and the BVH against brute force,
 * both protocols on shapes with known answers, repeatability, errors, mesh topology. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bvh.h"
#include "check.h"
#include "error.h"
#include "geom.h"
#include "kdtree.h"
#include "mesh.h"
#include "mesh_topology.h"
#include "metrics.h"
#include "sample.h"
#include "shapes.h"

/* The test's own generator (splitmix64), independent of the sampler's. */
static uint64_t rng_state = 12345;
static double urand(void)
{
    uint64_t z = (rng_state += 0x9e3779b97f4a7c15u);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9u;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebu;
    return (double)((z ^ (z >> 31)) >> 11) * 0x1p-53;
}

/* ---- meshes with known geometry ---- */

static sv_mesh make_mesh(size_t nv, const float *v, size_t nf, const uint32_t *f)
{
    sv_mesh m;
    if (sv_mesh_alloc(&m, nv, nf)) abort();
    memcpy(m.verts, v, 3 * nv * sizeof *v);
    memcpy(m.faces, f, 3 * nf * sizeof *f);
    return m;
}

/* A unit square at height z, two triangles. */
static sv_mesh square(double z)
{
    sv_mesh m;
    if (shape_plane(&m, 0.5, z, 1)) abort();
    return m;
}

/* The cube [-1,1]^3 moved by dx along x, two triangles per side. */
static sv_mesh cube(double dx)
{
    const double lo[3] = {-1 + dx, -1, -1}, hi[3] = {1 + dx, 1, 1};
    sv_mesh m;
    if (shape_box(&m, lo, hi, 1)) abort();
    return m;
}

/* A closed unit sphere. */
static sv_mesh sphere(int nu, int nv)
{
    sv_mesh m;
    if (shape_sphere(&m, 1, nu, nv, 2)) abort();
    return m;
}

/* ---- sampling ---- */

static void test_sampling_by_area(void)
{
    /* Triangle 0 has area 1/2, the degenerate triangle 1 none, triangle 2 area 3/2. */
    const float v[] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 2, 0, 0, 3, 0, 0, 4, 0, 0, 10, 0, 0, 13, 0, 0, 10, 1, 0};
    const uint32_t f[] = {0, 1, 2, 3, 4, 5, 6, 7, 8};
    sv_mesh m = make_mesh(9, v, 3, f);
    const size_t n = 100000;
    sv_samples s;
    CHECK(sv_sample_surface(&m, n, 7, 0, &s) == 0, "%s", sv_last_error());
    size_t count[3] = {0, 0, 0}, central = 0, off = 0;
    for (size_t i = 0; i < n; i++) {
        const double *p = s.p + 3 * i, *nr = s.normal + 3 * i;
        uint32_t t = s.face[i];
        count[t]++;
        if (p[2] != 0 || nr[0] != 0 || nr[1] != 0 || nr[2] != 1) off++;
        /* Barycentrics from the triangle's right angle; the central quarter of the
         * triangle is where every coordinate is below 1/2. */
        double x = t == 0 ? p[0] : (p[0] - 10) / 3, y = p[1];
        if (x < -1e-12 || y < -1e-12 || x + y > 1 + 1e-12) off++;
        if (x < 0.5 && y < 0.5 && x + y > 0.5) central++;
    }
    double sigma = sqrt(n * 0.25 * 0.75);
    CHECK(count[1] == 0, "the degenerate face got %zu samples", count[1]);
    CHECK(fabs(count[0] - 0.25 * n) < 5 * sigma, "%zu of %zu on the 1/4 area face", count[0], n);
    CHECK(fabs(central - 0.25 * n) < 5 * sigma, "%zu of %zu in the central quarters", central, n);
    CHECK(off == 0, "%zu samples off their face or with a wrong normal", off);
    sv_samples_free(&s);

    /* Same (seed, stream): same points; another stream: other points. */
    sv_samples a, b, c;
    sv_sample_surface(&m, 1000, 7, 0, &a);
    sv_sample_surface(&m, 1000, 7, 0, &b);
    sv_sample_surface(&m, 1000, 7, 1, &c);
    CHECK(memcmp(a.p, b.p, 3000 * sizeof *a.p) == 0, "a seed did not repeat its samples");
    CHECK(memcmp(a.p, c.p, 3000 * sizeof *a.p) != 0, "two streams gave the same samples");
    sv_samples_free(&a);
    sv_samples_free(&b);
    sv_samples_free(&c);
    sv_mesh_free(&m);
}

/* ---- k-d tree against brute force ---- */

static size_t brute_nearest(const double *pts, size_t n, const double q[3], double *d2)
{
    double best = INFINITY;
    size_t bi = SIZE_MAX;
    for (size_t i = 0; i < n; i++) {
        const double *p = pts + 3 * i;
        double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2];
        double d = dx * dx + dy * dy + dz * dz;
        if (d < best) best = d, bi = i;
    }
    *d2 = best;
    return bi;
}

static void test_kdtree(void)
{
    const size_t sizes[] = {1, 2, 3, 7, 8, 9, 17, 100, 1000, 20000};
    for (int kind = 0; kind < 3; kind++)
        for (size_t si = 0; si < sizeof sizes / sizeof *sizes; si++) {
            size_t n = sizes[si];
            double *pts = malloc(3 * n * sizeof *pts);
            for (size_t i = 0; i < 3 * n; i++) {
                if (kind == 0) pts[i] = urand();                      /* uniform */
                else if (kind == 1) pts[i] = floor(urand() * 4) / 4;  /* lattice: ties, duplicates */
                else pts[i] = i % 3 == 2 ? 0.5 : urand();             /* flat: one axis constant */
            }
            sv_kdtree *t = sv_kdtree_build(pts, n);
            CHECK(t != NULL, "%s", sv_last_error());
            size_t bad = 0;
            for (int qi = 0; qi < 2000; qi++) {
                double q[3];
                for (int k = 0; k < 3; k++) {
                    if (qi % 4 == 0) q[k] = pts[3 * (qi % n) + k];          /* on a point */
                    else if (qi % 4 == 1) q[k] = floor(urand() * 8) / 8;  /* on the lattice */
                    else q[k] = 3 * urand() - 1;                          /* inside and out */
                }
                double d2a, d2b;
                size_t a = sv_kdtree_nearest(t, q, &d2a), b = brute_nearest(pts, n, q, &d2b);
                if (a != b || d2a != d2b) bad++;
            }
            CHECK(bad == 0, "%zu of 2000 k-d tree answers differ from brute force (n %zu, kind %d)",
                  bad, n, kind);
            sv_kdtree_free(t);
            free(pts);
        }
}

/* ---- BVH against brute force ---- */

static void test_bvh(void)
{
    /* A sphere (shared vertices and edges: ties) plus a random soup of triangles. */
    sv_mesh sph = sphere(12, 8);
    size_t nsoup = 150, nv = sph.nverts + 3 * nsoup, nf = sph.nfaces + nsoup;
    sv_mesh m;
    sv_mesh_alloc(&m, nv, nf);
    memcpy(m.verts, sph.verts, 3 * sph.nverts * sizeof *m.verts);
    memcpy(m.faces, sph.faces, 3 * sph.nfaces * sizeof *m.faces);
    for (size_t i = 0; i < nsoup; i++) {
        double c[3] = {4 * urand() - 2, 4 * urand() - 2, 4 * urand() - 2};
        for (int j = 0; j < 3; j++) {
            size_t v = sph.nverts + 3 * i + j;
            for (int k = 0; k < 3; k++) m.verts[3 * v + k] = (float)(c[k] + 0.6 * urand() - 0.3);
            m.faces[3 * (sph.nfaces + i) + j] = (uint32_t)v;
        }
    }
    sv_bvh *b = sv_bvh_build(m.verts, m.nverts, m.faces, m.nfaces);
    CHECK(b != NULL, "%s", sv_last_error());
    size_t bad_d = 0, bad_f = 0;
    for (int qi = 0; qi < 5000; qi++) {
        double p[3];
        if (qi % 5 == 0) { /* exactly on a vertex: many faces tie */
            size_t v = (size_t)qi % m.nverts;
            for (int k = 0; k < 3; k++) p[k] = m.verts[3 * v + k];
        } else {
            for (int k = 0; k < 3; k++) p[k] = 6 * urand() - 3;
        }
        double best = INFINITY;
        uint32_t bf = 0;
        for (size_t f = 0; f < m.nfaces; f++) {
            double t[3][3], q[3];
            int feat;
            for (int j = 0; j < 3; j++)
                for (int k = 0; k < 3; k++) t[j][k] = m.verts[3 * (size_t)m.faces[3 * f + j] + k];
            double d2 = sv_point_tri_d2(p, t[0], t[1], t[2], q, &feat);
            if (d2 < best) best = d2, bf = (uint32_t)f;
        }
        sv_closest hit;
        int found = sv_bvh_closest(b, p, INFINITY, &hit);
        if (!found || hit.d2 != best) bad_d++;
        else if (hit.face != bf) bad_f++;
    }
    CHECK(bad_d == 0, "%zu of 5000 BVH distances differ from brute force", bad_d);
    CHECK(bad_f == 0, "%zu of 5000 BVH faces differ from brute force (ties: lowest index)", bad_f);
    sv_bvh_free(b);
    sv_mesh_free(&m);
    sv_mesh_free(&sph);
}

/* sv_metrics_compute against a direct computation over every sample and face. */
static void test_metrics_brute(void)
{
    sv_mesh ref = sphere(10, 6), test = sphere(9, 7);
    for (size_t i = 0; i < 3 * test.nverts; i++) test.verts[i] = test.verts[i] * 0.98f + 0.01f;
    sv_samples rs, ts;
    sv_sample_surface(&ref, 700, 3, 0, &rs);
    sv_sample_surface(&test, 500, 3, 1, &ts);
    const double thr = 0.05;
    sv_metrics r;
    CHECK(sv_metrics_compute(&ref, &rs, &test, &ts, thr, 2, &r) == 0, "%s", sv_last_error());

    const sv_samples *from[2] = {&rs, &ts}, *to[2] = {&ts, &rs};
    const sv_mesh *other[2] = {&test, &ref};
    double mean[2], smean[2], within[2], swithin[2], cosm[2], hd = 0, shd = 0;
    for (int dir = 0; dir < 2; dir++) {
        double sum = 0, ssum = 0, csum = 0;
        size_t in = 0, sin_ = 0;
        for (size_t i = 0; i < from[dir]->n; i++) {
            const double *p = from[dir]->p + 3 * i;
            double d2;
            size_t j = brute_nearest(to[dir]->p, to[dir]->n, p, &d2);
            double d = sqrt(d2);
            const double *a = from[dir]->normal + 3 * i, *c = to[dir]->normal + 3 * j;
            double best = INFINITY;
            for (size_t f = 0; f < other[dir]->nfaces; f++) {
                double t[3][3], q[3];
                int feat;
                for (int u = 0; u < 3; u++)
                    for (int k = 0; k < 3; k++)
                        t[u][k] = other[dir]->verts[3 * (size_t)other[dir]->faces[3 * f + u] + k];
                double e = sv_point_tri_d2(p, t[0], t[1], t[2], q, &feat);
                if (e < best) best = e;
            }
            double sd = sqrt(best);
            sum += d;
            ssum += sd;
            csum += fabs(a[0] * c[0] + a[1] * c[1] + a[2] * c[2]);
            in += d < thr;
            sin_ += sd < thr;
            if (d > hd) hd = d;
            if (sd > shd) shd = sd;
        }
        double n = (double)from[dir]->n;
        mean[dir] = sum / n, smean[dir] = ssum / n, cosm[dir] = csum / n;
        within[dir] = in / n, swithin[dir] = sin_ / n;
    }
    CHECK(r.chamfer_l1 == 0.5 * (mean[0] + mean[1]), "chamfer %.17g", r.chamfer_l1);
    CHECK(r.surface_chamfer_l1 == 0.5 * (smean[0] + smean[1]), "surface chamfer %.17g",
          r.surface_chamfer_l1);
    CHECK(r.normal_consistency == 0.5 * (cosm[0] + cosm[1]), "normal consistency %.17g",
          r.normal_consistency);
    CHECK(r.precision == within[1] && r.recall == within[0], "P %g R %g", r.precision, r.recall);
    CHECK(r.surface_precision == swithin[1] && r.surface_recall == swithin[0], "P %g R %g",
          r.surface_precision, r.surface_recall);
    CHECK(r.hausdorff == hd && r.surface_hausdorff == shd, "hausdorff %g %g", r.hausdorff,
          r.surface_hausdorff);
    double p = within[1], rc = within[0];
    CHECK(fabs(r.fscore - 2 * p * rc / (p + rc)) < 1e-15, "fscore %g", r.fscore);
    sv_samples_free(&rs);
    sv_samples_free(&ts);
    sv_mesh_free(&ref);
    sv_mesh_free(&test);
}

/* ---- both protocols on known answers ---- */

static sv_metrics eval_ok(const sv_mesh *ref, const sv_mesh *test, uint64_t seed, int threads)
{
    sv_eval_opts o = sv_eval_defaults();
    o.seed = seed;
    o.threads = threads;
    sv_metrics r;
    if (sv_eval(ref, test, &o, &r)) {
        CHECK(0, "sv_eval: %s", sv_last_error());
        memset(&r, 0, sizeof r);
    }
    return r;
}

static void test_identical(void)
{
    /* The square: normalised area 1.99^2; two independent sets of n samples are each
     * other's Poisson neighbours, mean nearest distance 1 / (2 sqrt(n / area)). */
    sv_mesh sq = square(0);
    sv_metrics r = eval_ok(&sq, &sq, SV_EVAL_SEED, 0);
    double floor_ = 0.5 / sqrt(SV_EVAL_SAMPLES / (SV_NORM_SPAN * SV_NORM_SPAN));
    CHECK(r.surface_chamfer_l1 < 1e-12 && r.surface_hausdorff < 1e-12, "surface %g %g",
          r.surface_chamfer_l1, r.surface_hausdorff);
    CHECK(r.surface_fscore == 1, "surface F-score %g", r.surface_fscore);
    CHECK(fabs(r.chamfer_l1 / floor_ - 1) < 0.03, "paper floor %g, expected about %g",
          r.chamfer_l1, floor_);
    CHECK(r.normal_consistency == 1, "normal consistency %.17g", r.normal_consistency);
    sv_mesh_free(&sq);

    sv_mesh sph = sphere(80, 40);
    r = eval_ok(&sph, &sph, SV_EVAL_SEED, 0);
    CHECK(r.surface_chamfer_l1 < 1e-12 && r.surface_hausdorff < 1e-12, "sphere surface %g %g",
          r.surface_chamfer_l1, r.surface_hausdorff);
    CHECK(r.chamfer_l1 > 0.001 && r.chamfer_l1 < 0.02, "sphere paper floor %g", r.chamfer_l1);
    CHECK(r.normal_consistency > 0.99, "sphere normal consistency %g", r.normal_consistency);
    sv_mesh_free(&sph);
}

static void test_shifted(void)
{
    /* The square moved 0.01 normalised units along its normal: every sample's surface
     * distance is exactly 0.01 (the input's largest side is 1, so the unit is 1 / 1.99). */
    const double t = 0.01;
    sv_mesh a = square(0), b = square(t / SV_NORM_SPAN);
    sv_metrics r = eval_ok(&a, &b, SV_EVAL_SEED, 0);
    CHECK(fabs(r.surface_chamfer_l1 - t) < 1e-6, "surface chamfer %.9g", r.surface_chamfer_l1);
    CHECK(fabs(r.surface_hausdorff - t) < 1e-6, "surface hausdorff %.9g", r.surface_hausdorff);
    CHECK(r.surface_fscore == 0, "surface F-score %g", r.surface_fscore);
    CHECK(r.chamfer_l1 > t, "paper chamfer %g must exceed the offset", r.chamfer_l1);
    sv_mesh_free(&a);
    sv_mesh_free(&b);

    /* The cube of half side s = 0.995 moved t along x. Per sample of one cube, distance to
     * the other: t on the trailing face, min(t, s-|y|, s-|z|) on the leading face (mean
     * t - t^2/s + t^3/(3 s^2)), a strip of width t at distances uniform in [0, t] on each
     * side face (mean t^2/(4 s)), so the mean is t/3 + t^3/(18 s^2) both ways. */
    const double s = SV_NORM_SPAN / 2;
    sv_mesh c0 = cube(0), c1 = cube(2 * t / SV_NORM_SPAN);
    r = eval_ok(&c0, &c1, SV_EVAL_SEED, 0);
    double expect = t / 3 + t * t * t / (18 * s * s);
    /* Sampling noise: per-sample sd about 0.47 t over 2 x 100000 samples, 1e-5. */
    CHECK(fabs(r.surface_chamfer_l1 - expect) < 5e-5, "cube surface chamfer %.7g, analytic %.7g",
          r.surface_chamfer_l1, expect);
    CHECK(fabs(r.surface_hausdorff - t) < 1e-6, "cube surface hausdorff %.9g", r.surface_hausdorff);
    sv_mesh_free(&c0);
    sv_mesh_free(&c1);
}

static void test_repeatable(void)
{
    sv_mesh a = sphere(30, 20), b = sphere(33, 17);
    sv_metrics r1 = eval_ok(&a, &b, 5, 1), r2 = eval_ok(&a, &b, 5, 2), r3 = eval_ok(&a, &b, 5, 3);
    sv_metrics r4 = eval_ok(&a, &b, 5, 0), r5 = eval_ok(&a, &b, 6, 0);
    CHECK(memcmp(&r1, &r2, sizeof r1) == 0 && memcmp(&r1, &r3, sizeof r1) == 0,
          "results depend on the thread count");
    CHECK(memcmp(&r1, &r4, sizeof r1) == 0, "a seed did not repeat its results");
    CHECK(r5.chamfer_l1 != r1.chamfer_l1, "two seeds gave the same chamfer %g", r1.chamfer_l1);
    sv_mesh_free(&a);
    sv_mesh_free(&b);
}

/* A reference prepared once gives every test the figures of its own sv_eval, in any
 * order, and a bad test fails without spoiling the next one. */
static void test_prepared_reference(void)
{
    sv_mesh ref = sphere(30, 20), t1 = sphere(33, 17), t2 = cube(0.01), empty = {0};
    sv_eval_opts o = sv_eval_defaults();
    o.samples = 20000;
    o.seed = 9;
    sv_metrics e1, e2, p1, p2, q;
    CHECK(sv_eval(&ref, &t1, &o, &e1) == 0 && sv_eval(&ref, &t2, &o, &e2) == 0, "%s", sv_last_error());
    sv_eval_ref *r = sv_eval_ref_new(&ref, &o);
    CHECK(r != NULL, "%s", sv_last_error());
    if (r) {
        CHECK(sv_eval_test(r, &t2, &p2) == 0, "%s", sv_last_error());
        CHECK(sv_eval_test(r, &empty, &q) != 0 && strstr(sv_last_error(), "faces"),
              "an empty test mesh: %s", sv_last_error());
        CHECK(sv_eval_test(r, &t1, &p1) == 0, "%s", sv_last_error());
        CHECK(memcmp(&e1, &p1, sizeof e1) == 0 && memcmp(&e2, &p2, sizeof e2) == 0,
              "prepared reference: chamfer %.17g %.17g, on their own %.17g %.17g", p1.chamfer_l1,
              p2.chamfer_l1, e1.chamfer_l1, e2.chamfer_l1);
        CHECK(p1.surface_chamfer_l1 != p2.surface_chamfer_l1, "two tests gave the same figures");
    }
    sv_eval_ref_free(r);
    CHECK(sv_eval_ref_new(&empty, &o) == NULL && strstr(sv_last_error(), "faces"), "an empty reference: %s",
          sv_last_error());
    sv_mesh_free(&ref);
    sv_mesh_free(&t1);
    sv_mesh_free(&t2);
}

static void test_errors(void)
{
    sv_eval_opts o = sv_eval_defaults();
    sv_metrics r;
    const float v[] = {0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3};
    const uint32_t f[] = {0, 1, 2, 1, 2, 3, 0, 0, 3};
    sv_mesh flat = make_mesh(4, v, 3, f), good = cube(0), empty = make_mesh(4, v, 0, f);
    sv_fail("%s", "");
    CHECK(sv_eval(&good, &flat, &o, &r) != 0 && strstr(sv_last_error(), "degenerate"),
          "all-degenerate test mesh: '%s'", sv_last_error());
    CHECK(sv_eval(&flat, &good, &o, &r) != 0 && strstr(sv_last_error(), "degenerate"),
          "all-degenerate reference mesh: '%s'", sv_last_error());
    CHECK(sv_eval(&good, &empty, &o, &r) != 0 && strstr(sv_last_error(), "faces"),
          "mesh without faces: '%s'", sv_last_error());
    sv_samples s;
    CHECK(sv_sample_surface(&flat, 10, 1, 0, &s) != 0, "sampled a mesh without area");
    sv_mesh_free(&flat);
    sv_mesh_free(&good);
    sv_mesh_free(&empty);
}

/* ---- topology ---- */

static sv_topology topology(const sv_mesh *m)
{
    sv_topology t;
    if (sv_mesh_topology(m, &t)) {
        CHECK(0, "sv_mesh_topology: %s", sv_last_error());
    }
    return t;
}

static void test_topology(void)
{
    /* shape_box gives each side its own vertices: welding joins them into 8 corners. */
    sv_mesh c = cube(0);
    sv_topology t = topology(&c);
    CHECK(t.watertight && t.edges == 18 && t.boundary_edges == 0 && t.positions == 8,
          "cube: %zu edges, %zu boundary, %zu positions", t.edges, t.boundary_edges, t.positions);

    /* One face fewer: its three edges are boundary. */
    c.nfaces--;
    t = topology(&c);
    CHECK(!t.watertight && t.boundary_edges == 3 && t.nonmanifold_edges == 0, "open cube: %zu",
          t.boundary_edges);
    c.nfaces++;

    /* Every face with vertices of its own, as a triangle soup is read. */
    sv_mesh soup;
    if (sv_mesh_alloc(&soup, 3 * c.nfaces, c.nfaces)) abort();
    for (size_t i = 0; i < 3 * c.nfaces; i++) {
        memcpy(soup.verts + 3 * i, c.verts + 3 * (size_t)c.faces[i], 3 * sizeof(float));
        soup.faces[i] = (uint32_t)i;
    }
    t = topology(&soup);
    CHECK(t.watertight && t.positions == 8, "welded soup: %zu positions", t.positions);

    /* A fin: a third face on an edge of face 0, up to a new apex; and a face collapsed by
     * welding (one corner is a copy of another's position). */
    size_t nv = c.nverts, nf = c.nfaces;
    sv_mesh fin;
    if (sv_mesh_alloc(&fin, nv + 2, nf + 2)) abort();
    memcpy(fin.verts, c.verts, 3 * nv * sizeof(float));
    memcpy(fin.faces, c.faces, 3 * nf * sizeof(uint32_t));
    const uint32_t *f0 = c.faces;
    const float apex[3] = {0, 0, 5};
    memcpy(fin.verts + 3 * nv, apex, sizeof apex);
    memcpy(fin.verts + 3 * (nv + 1), c.verts + 3 * (size_t)f0[0], 3 * sizeof(float));
    const uint32_t more[6] = {f0[0], f0[1], (uint32_t)nv, (uint32_t)nv + 1, f0[0], f0[2]};
    memcpy(fin.faces + 3 * nf, more, sizeof more);
    t = topology(&fin);
    CHECK(t.nonmanifold_edges == 1 && t.boundary_edges == 2 && t.degenerate_faces == 1 &&
              !t.watertight,
          "fin: %zu non-manifold, %zu boundary, %zu degenerate", t.nonmanifold_edges,
          t.boundary_edges, t.degenerate_faces);
    sv_mesh_free(&fin);
    sv_mesh_free(&soup);
    sv_mesh_free(&c);
}

int main(void)
{
    test_sampling_by_area();
    test_kdtree();
    test_bvh();
    test_metrics_brute();
    test_identical();
    test_shifted();
    test_repeatable();
    test_prepared_reference();
    test_errors();
    test_topology();
    return check_result("test_metrics");
}
