#define _DEFAULT_SOURCE /* MADV_HUGEPAGE (Linux) in sys/mman.h */
#include "huge_alloc.h"

#include <stdlib.h>
#include <sys/mman.h>

#define HUGE_PAGE ((size_t)2 << 20)

void *sv_huge_alloc(size_t bytes)
{
    if (bytes < SV_HUGE_MIN) return malloc(bytes ? bytes : 1);
    void *p = NULL;
    if (posix_memalign(&p, HUGE_PAGE, bytes)) return NULL;
#ifdef MADV_HUGEPAGE
    /* advice only: where it is refused (THP off, not Linux) the pages are the usual ones */
    (void)madvise(p, bytes & ~(HUGE_PAGE - 1), MADV_HUGEPAGE);
#endif
    return p;
}
