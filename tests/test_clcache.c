/* The OpenCL program cache (src/opencl/cl_cache.h): a second build comes from the cache,
 * its kernels compute what the source build's do, and a corrupt, truncated or foreign
 * entry is refused and rewritten rather than used. */
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <utime.h>

#include "check.h"
#include "cl_cache.h"
#include "cl_device.h"
#include "error.h"
#include "nn_cl.h"
#include "nn_ref.h"

#define N 1000
#define C 16

static char dir[64];

/* The path of the only entry in the cache folder into path; returns how many there are. */
static int entry(char *path, size_t cap)
{
    DIR *d = opendir(dir);
    int n = 0;
    struct dirent *e;
    while (d && (e = readdir(d)))
        if (strstr(e->d_name, ".bin")) n++, snprintf(path, cap, "%s/%s", dir, e->d_name);
    if (d) closedir(d);
    return n;
}

/* Builds the network program and runs Lin 16->16 on in; out gets the result. Returns
 * whether the program came from the cache, or -1. */
static int build_and_run(const sv_cl *cl, const float *in, const float *w, const float *b, float *out)
{
    sv_cl_nn nn;
    if (sv_cl_nn_init(&nn, cl)) return -1;
    int hit = sv_cl_cache_last_hit();
    cl_int e1, e2, e3, e4;
    cl_mem mi = clCreateBuffer(cl->ctx, CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, N * C * 4, (void *)in, &e1);
    cl_mem mw = clCreateBuffer(cl->ctx, CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, C * C * 4, (void *)w, &e2);
    cl_mem mb = clCreateBuffer(cl->ctx, CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, C * 4, (void *)b, &e3);
    cl_mem mo = clCreateBuffer(cl->ctx, CL_MEM_READ_WRITE, N * C * 4, NULL, &e4);
    int rc = e1 || e2 || e3 || e4 || sv_cl_lin(&nn, N, mi, C, mw, mb, C, mo) ||
             clEnqueueReadBuffer(cl->queue, mo, CL_TRUE, 0, N * C * 4, out, 0, NULL, NULL) != CL_SUCCESS;
    if (!e1) clReleaseMemObject(mi);
    if (!e2) clReleaseMemObject(mw);
    if (!e3) clReleaseMemObject(mb);
    if (!e4) clReleaseMemObject(mo);
    sv_cl_nn_free(&nn);
    return rc ? -1 : hit;
}

/* max |a - b| over max |b|: the device's sums may round differently from the C ones */
static double max_rel(const float *a, const float *b, size_t n)
{
    double m = 0, s = 1e-30;
    for (size_t i = 0; i < n; i++) {
        double d = a[i] > b[i] ? a[i] - b[i] : b[i] - a[i], v = b[i] < 0 ? -b[i] : b[i];
        m = d > m ? d : m, s = v > s ? v : s;
    }
    return m / s;
}

/* uniform in [-0.5, 0.5] */
static float frand(void) { return (float)((double)rand() / (double)RAND_MAX - 0.5); }

int main(void)
{
    snprintf(dir, sizeof dir, "/tmp/sirvdb-clcache-XXXXXX");
    CHECK(mkdtemp(dir) != NULL, "mkdtemp");
    setenv("SIRVDB_CL_CACHE", dir, 1);
    sv_cl cl;
    if (sv_cl_open(&cl, NULL)) {
        printf("test_clcache: no OpenCL device (%s)\n", sv_last_error());
        return 1;
    }
    static float in[N * C], w[C * C], b[C], ref[N * C], out[N * C];
    srand(7);
    for (int i = 0; i < N * C; i++) in[i] = frand();
    for (int i = 0; i < C * C; i++) w[i] = frand();
    for (int i = 0; i < C; i++) b[i] = frand();
    sv_ref_lin(N, in, C, w, b, C, ref);

    char path[512] = "";
    CHECK(build_and_run(&cl, in, w, b, out) == 0, "first build from source: %s", sv_last_error());
    CHECK(entry(path, sizeof path) == 1, "one cache entry after the first build");
    CHECK(max_rel(out, ref, N * C) < 1e-5, "source build: Lin off by %g", max_rel(out, ref, N * C));
    CHECK(build_and_run(&cl, in, w, b, out) == 1, "second build from the cache: %s", sv_last_error());
    CHECK(max_rel(out, ref, N * C) < 1e-5, "cached build: Lin off by %g", max_rel(out, ref, N * C));

    /* a flipped byte in the binary: refused, rebuilt from source and rewritten */
    FILE *f = fopen(path, "r+b");
    CHECK(f && fseek(f, -100, SEEK_END) == 0, "open the entry");
    int c = f ? fgetc(f) : 0;
    if (f) fseek(f, -100, SEEK_END), fputc(c ^ 0x40, f), fclose(f);
    CHECK(build_and_run(&cl, in, w, b, out) == 0, "a corrupt entry is not used");
    CHECK(max_rel(out, ref, N * C) < 1e-5, "after a corrupt entry: Lin off by %g", max_rel(out, ref, N * C));
    CHECK(build_and_run(&cl, in, w, b, out) == 1, "the rewritten entry is used");

    /* truncated: refused */
    f = fopen(path, "rb");
    static unsigned char buf[1 << 22];
    size_t len = f ? fread(buf, 1, sizeof buf, f) : 0;
    if (f) fclose(f);
    CHECK(len > 200 && len < sizeof buf, "entry of %zu bytes", len);
    f = fopen(path, "wb");
    if (f) fwrite(buf, 1, len / 2, f), fclose(f);
    CHECK(build_and_run(&cl, in, w, b, out) == 0, "a truncated entry is not used");

    /* a whole entry whose header names another key (as a file moved or misnamed): refused */
    CHECK(build_and_run(&cl, in, w, b, out) == 1 && entry(path, sizeof path) == 1, "rewritten after truncation");
    f = fopen(path, "r+b");
    c = f && fseek(f, 8, SEEK_SET) == 0 ? fgetc(f) : 0;
    if (f) fseek(f, 8, SEEK_SET), fputc(c ^ 1, f), fclose(f);
    CHECK(build_and_run(&cl, in, w, b, out) == 0, "an entry for another key is not used");

    /* the folder keeps the 16 most recent entries: 20 stale ones are pruned to 15 + ours */
    CHECK(build_and_run(&cl, in, w, b, out) == 1 && entry(path, sizeof path) == 1, "rewritten after a foreign key");
    for (int i = 0; i < 20; i++) {
        char stale[600];
        snprintf(stale, sizeof stale, "%s/%064d.bin", dir, i);
        FILE *s = fopen(stale, "wb");
        if (s) fputs("stale", s), fclose(s);
        struct utimbuf old = {1000000 + i, 1000000 + i};
        utime(stale, &old);
    }
    remove(path);
    CHECK(build_and_run(&cl, in, w, b, out) == 0, "rebuilt");
    int kept = 0, ours = 0;
    for (int i = 0; i < 20; i++) {
        char stale[600];
        snprintf(stale, sizeof stale, "%s/%064d.bin", dir, i);
        if (access(stale, F_OK) == 0) kept++, remove(stale);
    }
    ours = access(path, F_OK) == 0;
    CHECK(kept == 15 && ours, "pruned to the 15 newest stale entries and ours (%d stale kept, ours %d)", kept, ours);

    /* off: nothing is read or written */
    setenv("SIRVDB_CL_CACHE", "off", 1);
    remove(path);
    CHECK(build_and_run(&cl, in, w, b, out) == 0, "cache off: built from source");
    CHECK(entry(path, sizeof path) == 0, "cache off: no entry written");

    sv_cl_close(&cl);
    rmdir(dir);
    return check_result("test_clcache");
}
