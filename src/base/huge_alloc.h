/* Large arrays on transparent huge pages where the kernel offers them on request
 * (madvise mode, the default of Debian 12 and most distributions): a first touch then
 * faults once per 2 MiB instead of once per 4 KiB. The decoder's working set is touched
 * once per level, so its page faults were about 10% of a decode on a virtual machine
 * (benchmarks/NET.md, 2026-12-25). */
#ifndef SIRVDB_HUGE_ALLOC_H
#define SIRVDB_HUGE_ALLOC_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Allocates bytes like malloc (released with free); from SV_HUGE_MIN bytes on, aligned to
 * 2 MiB and advised as huge-page memory. NULL when out of memory. */
void *sv_huge_alloc(size_t bytes);

/* The size from which sv_huge_alloc asks for huge pages: below it a partly used 2 MiB
 * page would cost more memory than its faults cost time. */
#define SV_HUGE_MIN ((size_t)4 << 20)

#ifdef __cplusplus
}
#endif
#endif
