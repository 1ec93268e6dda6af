/* checkkernels: the shared harness (checkkernels.h). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "checkkernels.h"
#include "clock.h"
#include "error.h"
#include "nn_grad_maps.h"
#include "nn_ref.h"
#include "nn_ref_bwd.h"

/* ---- random numbers (splitmix64) and time ---- */

static uint64_t rng_state = 0x5eed;
uint64_t rnd64(void)
{
    uint64_t z = (rng_state += 0x9e3779b97f4a7c15u);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9u;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebu;
    return z ^ (z >> 31);
}
float frand(float lo, float hi) { return lo + (hi - lo) * (float)((rnd64() >> 40) * 0x1p-24); }

/* ---- voxel sets: the shell |d - R| < 1 around the origin, n voxels of it ---- */

/* All shell voxels in canonical order; *count gets how many. */
static int32_t *shell(double r, size_t *count)
{
    int lim = (int)ceil(r + 1.0);
    double lo2 = (r - 1.0) * (r - 1.0), hi2 = (r + 1.0) * (r + 1.0);
    size_t cap = 1024, n = 0;
    int32_t *c = malloc(cap * 3 * sizeof *c);
    for (int x = -lim; x <= lim && c; x++)
        for (int y = -lim; y <= lim && c; y++)
            for (int z = -lim; z <= lim; z++) {
                double d2 = (double)x * x + (double)y * y + (double)z * z;
                if (d2 <= lo2 || d2 >= hi2) {
                    /* jump over the inside of the shell */
                    if (z < 0 && d2 <= lo2) z = -z - 1;
                    continue;
                }
                if (n == cap) {
                    int32_t *g = realloc(c, 2 * cap * 3 * sizeof *c);
                    if (!g) { free(c); return NULL; }
                    c = g, cap *= 2;
                }
                c[3 * n] = x, c[3 * n + 1] = y, c[3 * n + 2] = z;
                n++;
            }
    *count = n;
    return c;
}

/* A set of exactly n voxels: a contiguous run (in canonical order, so a patch of
 * surface) of a shell. Small n: a random patch of the shell of radius 30 (fits a 64^3
 * grid). Large n: a shell just big enough. Shuffled, then sorted by sv_sparse_sort. */
int make_set(size_t n, sv_sparse *t, int c)
{
    double r = 30.0;
    size_t total = 0;
    int32_t *all = NULL;
    for (;;) {
        all = shell(r, &total);
        if (!all) return sv_fail("out of memory");
        if (total >= n) break;
        free(all);
        r = sqrt((double)n / (8.0 * 3.14159265358979)) * 1.05 > r * 1.05 ? sqrt((double)n / (8.0 * 3.14159265358979)) * 1.05 : r * 1.05;
    }
    size_t start = n < 30000 ? (size_t)(rnd64() % (total - n + 1)) : (total - n) / 2;
    if (sv_sparse_alloc(t, n, c)) { free(all); return -1; }
    memcpy(t->coords, all + 3 * start, n * 3 * sizeof *all);
    free(all);
    for (size_t i = n; i > 1; i--) { /* shuffle, so the sort has work to do */
        size_t j = (size_t)(rnd64() % i);
        for (int d = 0; d < 3; d++) {
            int32_t s = t->coords[3 * (i - 1) + d];
            t->coords[3 * (i - 1) + d] = t->coords[3 * j + d];
            t->coords[3 * j + d] = s;
        }
    }
    for (size_t i = 0; i < n * (size_t)c; i++) t->feats[i] = frand(-1.0f, 1.0f);
    return sv_sparse_sort(t);
}

void fill(float *p, size_t n, float scale)
{
    for (size_t i = 0; i < n; i++) p[i] = frand(-scale, scale);
}

/* ---- device buffers ---- */

sv_cl dev;
sv_cl_nn nn;
sv_cl_nn_bwd nnb;

/* buffers as the product makes them (sv_cl_buffer), so that --bench times what it runs */
cl_mem scratch(size_t bytes)
{
    cl_int err;
    cl_mem m = sv_cl_buffer(&dev, bytes, &err);
    if (err != CL_SUCCESS) {
        printf("FAIL clCreateBuffer(%zu bytes): %s\n", bytes, sv_cl_errstr(err));
        exit(1);
    }
    return m;
}

cl_mem upload(const void *p, size_t bytes)
{
    cl_mem m = scratch(bytes);
    cl_int err = bytes ? clEnqueueWriteBuffer(dev.queue, m, CL_TRUE, 0, bytes, p, 0, NULL, NULL) : CL_SUCCESS;
    if (err != CL_SUCCESS) {
        printf("FAIL clEnqueueWriteBuffer(%zu bytes): %s\n", bytes, sv_cl_errstr(err));
        exit(1);
    }
    return m;
}

void download(cl_mem m, void *p, size_t bytes)
{
    cl_int err = bytes ? clEnqueueReadBuffer(dev.queue, m, CL_TRUE, 0, bytes, p, 0, NULL, NULL) : CL_SUCCESS;
    if (err != CL_SUCCESS) {
        printf("FAIL clEnqueueReadBuffer: %s\n", sv_cl_errstr(err));
        exit(1);
    }
}

void absv(float *dst, const float *src, size_t n)
{
    for (size_t i = 0; i < n; i++) dst[i] = fabsf(src[i]);
}

/* Worst |got - want| / mag over count outputs (mag: the sum of |terms|). */
double max_err(const float *got, const float *want, const float *mag, size_t count)
{
    double worst = 0.0;
    for (size_t i = 0; i < count; i++) {
        double d = fabs((double)got[i] - (double)want[i]);
        double e = d == 0.0 ? 0.0 : d / fmax((double)mag[i], 1e-30);
        if (!(e <= worst)) worst = e; /* NaN propagates */
    }
    return worst;
}

float *alloc_f(size_t count)
{
    float *p = malloc((count ? count : 1) * sizeof *p);
    if (!p) {
        printf("FAIL out of memory\n");
        exit(1);
    }
    return p;
}
