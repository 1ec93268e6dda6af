/* seqgen: the test sequences of tests/sequence_test.sh and benchmarks/sequences.sh, made
 * from the corpus (no data is downloaded): a mesh bent, twisted or squashed over N frames, a mesh moving rigidly, and
 * a level-set morph whose topology changes (a sphere and a torus joined by a smooth union
 * of their SDFs as they pass, the way fluid caches merge and split), written as .vdb
 * level sets. Frames are OUTDIR/NAME.%04d.(ply|vdb), numbered from 1 as caches are.
 *
 *   seqgen bend|twist|squash|rigid IN.ply OUTDIR NAME FRAMES
 *   seqgen morph OUTDIR NAME FRAMES [VOXELS_PER_UNIT]
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "error.h"
#include "mesh.h"
#include "mesh_io.h"
#include "sirvdb_vdb.h"

static const double PI = 3.14159265358979323846;

/* The amplitude of frame i of n: 0 at the ends, 1 in the middle (a smooth cycle). */
static double amplitude(int i, int n) { return n > 1 ? sin(PI * i / (n - 1)) : 0.0; }

/* The mesh's longest axis (the one bent or twisted about) and its box. */
static int longest_axis(const double lo[3], const double hi[3])
{
    int a = 0;
    for (int k = 1; k < 3; k++)
        if (hi[k] - lo[k] > hi[a] - lo[a]) a = k;
    return a;
}

/* Deforms p (in place) for frame amplitude t. */
static void deform(const char *kind, double t, const double lo[3], const double hi[3], double p[3])
{
    int a = longest_axis(lo, hi), b = (a + 1) % 3, c = (a + 2) % 3;
    double L = hi[a] - lo[a], mid[3];
    for (int k = 0; k < 3; k++) mid[k] = 0.5 * (lo[k] + hi[k]);
    double u = (p[a] - mid[a]) / L; /* -0.5 .. 0.5 along the long axis */
    if (!strcmp(kind, "bend")) { /* about an axis parallel to c: up to 120 degrees end to end */
        double theta = t * 2.0 * PI / 3.0;
        if (theta > 1e-9) {
            double R = L / theta, v = p[b] - mid[b], phi = u * theta;
            p[a] = mid[a] + (R - v) * sin(phi);
            p[b] = mid[b] + R - (R - v) * cos(phi);
        }
    } else if (!strcmp(kind, "twist")) { /* about the long axis: up to 180 degrees end to end */
        double ang = t * PI * u, s = sin(ang), co = cos(ang);
        double x = p[b] - mid[b], y = p[c] - mid[c];
        p[b] = mid[b] + co * x - s * y;
        p[c] = mid[c] + s * x + co * y;
    } else if (!strcmp(kind, "squash")) { /* to 60% along the long axis, volume kept */
        double s = 1.0 - 0.4 * t, w = 1.0 / sqrt(s);
        p[a] = mid[a] + s * (p[a] - mid[a]);
        p[b] = mid[b] + w * (p[b] - mid[b]);
        p[c] = mid[c] + w * (p[c] - mid[c]);
    } else { /* rigid: a turn about a tilted axis and a move of one length along a */
        double ang = t * PI, s = sin(ang), co = cos(ang);
        double x = p[a] - mid[a], y = p[b] - mid[b], z = p[c] - mid[c];
        /* rotation about (1, 1, 0) / sqrt 2 in the (a, b, c) frame (Rodrigues) */
        double k[3] = {0.70710678118654752, 0.70710678118654752, 0}, v[3] = {x, y, z};
        double kv = k[0] * x + k[1] * y, kx[3] = {k[1] * z, -k[0] * z, k[0] * y - k[1] * x};
        for (int d = 0; d < 3; d++) v[d] = v[d] * co + kx[d] * s + k[d] * kv * (1 - co);
        p[a] = mid[a] + v[0] + t * L;
        p[b] = mid[b] + v[1];
        p[c] = mid[c] + v[2];
    }
}

static int mesh_sequence(const char *kind, const char *in, const char *dir, const char *name, int frames)
{
    sv_mesh m;
    if (sv_mesh_read(in, &m) || sv_mesh_validate(&m, in)) return -1;
    double lo[3], hi[3];
    sv_mesh_bbox(&m, lo, hi);
    sv_mesh f;
    if (sv_mesh_alloc(&f, m.nverts, m.nfaces)) return -1;
    memcpy(f.faces, m.faces, 3 * m.nfaces * sizeof *f.faces);
    for (int i = 0; i < frames; i++) {
        double t = !strcmp(kind, "rigid") ? (double)i / (frames > 1 ? frames - 1 : 1) : amplitude(i, frames);
        for (size_t v = 0; v < m.nverts; v++) {
            double p[3] = {m.verts[3 * v], m.verts[3 * v + 1], m.verts[3 * v + 2]};
            deform(kind, t, lo, hi, p);
            for (int k = 0; k < 3; k++) f.verts[3 * v + k] = (float)p[k];
        }
        char path[4096];
        snprintf(path, sizeof path, "%s/%s.%04d.ply", dir, name, i + 1);
        if (sv_mesh_write(path, &f)) return -1;
    }
    printf("%s: %d frames of %s (%zu faces) %s -> %s/%s.%%04d.ply\n", name, frames, in, m.nfaces, kind, dir, name);
    sv_mesh_free(&f);
    sv_mesh_free(&m);
    return 0;
}

/* Smooth minimum of two distances (polynomial, radius k): their union with a fillet,
 * which joins the shapes before they touch and parts them after. */
static double smin(double a, double b, double k)
{
    double h = fmax(k - fabs(a - b), 0.0) / k;
    return fmin(a, b) - h * h * k * 0.25;
}

/* The morph's field at frame amplitude s in [0, 1]: a sphere passing through a torus's hole. */
static double morph_sdf(double s, const double p[3])
{
    double cx = -1.6 + 3.2 * s; /* the sphere's center moves along x through the torus */
    double dx = p[0] - cx, sphere = sqrt(dx * dx + p[1] * p[1] + p[2] * p[2]) - 0.45;
    double q = sqrt(p[1] * p[1] + p[2] * p[2]) - 0.6, torus = sqrt(q * q + p[0] * p[0]) - 0.22;
    return smin(sphere, torus, 0.35);
}

static int morph_sequence(const char *dir, const char *name, int frames, double per_unit)
{
    const double vs = 1.0 / per_unit, hw = 3.0 * vs; /* a standard 3-voxel band */
    const double lo[3] = {-2.3, -1.1, -1.1}, hi[3] = {2.3, 1.1, 1.1};
    int n[3];
    for (int k = 0; k < 3; k++) n[k] = (int)ceil((hi[k] - lo[k]) / vs) + 1;
    size_t cap = 1 << 16;
    sv_levelset ls;
    memset(&ls, 0, sizeof ls);
    for (int i = 0; i < frames; i++) {
        double s = frames > 1 ? (double)i / (frames - 1) : 0.5;
        size_t cnt = 0;
        int32_t *ijk = malloc(3 * cap * sizeof *ijk);
        float *val = malloc(cap * sizeof *val);
        if (!ijk || !val) return sv_fail("out of memory");
        for (int a = 0; a < n[0]; a++)
            for (int b = 0; b < n[1]; b++)
                for (int c = 0; c < n[2]; c++) {
                    int32_t g[3] = {a + (int32_t)floor(lo[0] / vs), b + (int32_t)floor(lo[1] / vs),
                                    c + (int32_t)floor(lo[2] / vs)};
                    double p[3] = {g[0] * vs, g[1] * vs, g[2] * vs};
                    double d = morph_sdf(s, p);
                    if (fabs(d) >= hw) continue;
                    if (cnt == cap) {
                        cap *= 2;
                        int32_t *ni = realloc(ijk, 3 * cap * sizeof *ni);
                        float *nv = ni ? realloc(val, cap * sizeof *nv) : NULL;
                        if (!ni || !nv) return sv_fail("out of memory");
                        ijk = ni, val = nv;
                    }
                    memcpy(ijk + 3 * cnt, g, sizeof g);
                    val[cnt++] = (float)d;
                }
        ls.n = cnt, ls.ijk = ijk, ls.value = val;
        memset(ls.xform, 0, sizeof ls.xform);
        ls.xform[0] = ls.xform[5] = ls.xform[10] = vs;
        ls.voxel_size = vs, ls.background = hw;
        snprintf(ls.name, sizeof ls.name, "surface");
        char path[4096];
        snprintf(path, sizeof path, "%s/%s.%04d.vdb", dir, name, i + 1);
        int rc = sv_vdb_write(path, &ls);
        free(ijk);
        free(val);
        if (rc) return -1;
    }
    printf("%s: %d frames of a sphere passing through a torus (smooth union), voxel %g -> %s/%s.%%04d.vdb\n", name,
           frames, vs, dir, name);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc >= 6 && (!strcmp(argv[1], "bend") || !strcmp(argv[1], "twist") || !strcmp(argv[1], "squash") ||
                      !strcmp(argv[1], "rigid"))) {
        int frames = atoi(argv[5]);
        if (frames < 1 || frames > 10000) return fprintf(stderr, "seqgen: FRAMES must be 1..10000\n"), 2;
        if (mesh_sequence(argv[1], argv[2], argv[3], argv[4], frames)) return fprintf(stderr, "seqgen: %s\n", sv_last_error()), 1;
        return 0;
    }
    if (argc >= 5 && !strcmp(argv[1], "morph")) {
        int frames = atoi(argv[4]);
        double per_unit = argc >= 6 ? atof(argv[5]) : 40.0;
        if (frames < 1 || frames > 10000 || !(per_unit >= 4 && per_unit <= 400))
            return fprintf(stderr, "seqgen: FRAMES must be 1..10000, VOXELS_PER_UNIT 4..400\n"), 2;
        if (morph_sequence(argv[2], argv[3], frames, per_unit)) return fprintf(stderr, "seqgen: %s\n", sv_last_error()), 1;
        return 0;
    }
    fprintf(stderr, "usage: seqgen bend|twist|squash|rigid IN.ply OUTDIR NAME FRAMES\n"
                    "       seqgen morph OUTDIR NAME FRAMES [VOXELS_PER_UNIT]\n");
    return 2;
}
