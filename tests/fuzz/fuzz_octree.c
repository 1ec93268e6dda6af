/* libFuzzer target: the octree coordinate decoder on arbitrary bytes. A decoded set
 * must be canonical and no larger than the cap, and must re-encode and decode to itself. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "octree_coder.h"

#define MAX_POINTS 4096

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    int32_t *c = NULL;
    size_t n = 0;
    if (sv_octree_decode(data, size, MAX_POINTS, &c, &n) == 0) {
        if (n > MAX_POINTS) abort();
        for (size_t i = 1; i < n; i++) {
            const int32_t *p = c + 3 * (i - 1), *q = c + 3 * i;
            int lt = p[0] != q[0] ? p[0] < q[0] : p[1] != q[1] ? p[1] < q[1] : p[2] < q[2];
            if (!lt) abort();
        }
        uint8_t *s = NULL;
        size_t ns = 0;
        if (sv_octree_encode(c, n, &s, &ns) != 0) abort();
        int32_t *d = NULL;
        size_t nd = 0;
        if (sv_octree_decode(s, ns, MAX_POINTS, &d, &nd) != 0 || nd != n ||
            (n && memcmp(c, d, 3 * n * sizeof *c) != 0))
            abort();
        free(s);
        free(d);
    }
    free(c);
    return 0;
}
