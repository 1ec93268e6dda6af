#include "parallel.h"

#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <unistd.h>

typedef struct {
    sv_range_fn fn;
    void *ctx;
    size_t n, grain;
    atomic_size_t next;
} job;

typedef struct {
    job *j;
    int tid;
} worker;

static void *run_worker(void *arg)
{
    worker *w = arg;
    job *j = w->j;
    for (;;) {
        size_t b = atomic_fetch_add(&j->next, j->grain);
        if (b >= j->n) break;
        size_t e = b + j->grain < j->n ? b + j->grain : j->n;
        j->fn(j->ctx, b, e, w->tid);
    }
    return NULL;
}

int sv_default_threads(void)
{
    const char *env = getenv("SIRVDB_THREADS");
    if (env && atoi(env) > 0) return atoi(env);
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    return n > 0 ? (int)(n > 256 ? 256 : n) : 1;
}

void sv_parallel_for(size_t n, size_t grain, int nthreads, sv_range_fn fn, void *ctx)
{
    if (n == 0) return;
    if (grain == 0) grain = 1;
    if (nthreads <= 0) nthreads = sv_default_threads();
    size_t chunks = (n + grain - 1) / grain;
    if ((size_t)nthreads > chunks) nthreads = (int)chunks;
    job j = {fn, ctx, n, grain, 0};
    if (nthreads <= 1) {
        for (size_t b = 0; b < n; b += grain) fn(ctx, b, b + grain < n ? b + grain : n, 0);
        return;
    }
    pthread_t th[256];
    worker w[256];
    int started = 0;
    for (int t = 1; t < nthreads && t < 256; t++) {
        w[t] = (worker){&j, t};
        if (pthread_create(&th[t], NULL, run_worker, &w[t]) != 0) break;
        started = t;
    }
    w[0] = (worker){&j, 0};
    run_worker(&w[0]);
    for (int t = 1; t <= started; t++) pthread_join(th[t], NULL);
}
