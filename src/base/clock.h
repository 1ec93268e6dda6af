/* Wall time for progress lines, profiles and benchmarks. */
#ifndef SIRVDB_CLOCK_H
#define SIRVDB_CLOCK_H

/* Seconds on the monotonic clock (an arbitrary origin: take differences). */
double sv_now(void);

#endif
