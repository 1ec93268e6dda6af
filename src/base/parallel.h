/* A minimal parallel-for over index ranges on POSIX threads. */
#ifndef SIRVDB_PARALLEL_H
#define SIRVDB_PARALLEL_H

#include <stddef.h>

/* Called with a half-open chunk [begin, end) and the worker's id in [0, nthreads). */
typedef void (*sv_range_fn)(void *ctx, size_t begin, size_t end, int tid);

/* Runs fn over [0, n) in chunks of `grain` on up to nthreads threads (the caller's
 * thread is one of them). Chunks start at multiples of grain and are handed out
 * dynamically, whatever the thread count. nthreads <= 0: default. */
void sv_parallel_for(size_t n, size_t grain, int nthreads, sv_range_fn fn, void *ctx);

/* The default thread count: SIRVDB_THREADS if set, else the number of online CPUs. */
int sv_default_threads(void);

#endif
