/* libFuzzer target: the octree coordinate decoder on arbitrary bytes. A decoded set
 * must be canonical and no larger than the cap, and must re-encode and decode to itself.
 * Then the same bytes decoded with that set as the reference (a sequence's predicted
 * frame): the same rules, the round trip predicted from the same reference. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "octree_coder.h"

#define MAX_POINTS 4096

static void check_canonical(const int32_t *c, size_t n)
{
    if (n > MAX_POINTS) abort();
    for (size_t i = 1; i < n; i++) {
        const int32_t *p = c + 3 * (i - 1), *q = c + 3 * i;
        int lt = p[0] != q[0] ? p[0] < q[0] : p[1] != q[1] ? p[1] < q[1] : p[2] < q[2];
        if (!lt) abort();
    }
}

/* c (n points) coded predicted from ref must decode to itself. */
static void check_roundtrip(const int32_t *c, size_t n, const int32_t *ref, size_t rn)
{
    uint8_t *s = NULL;
    size_t ns = 0;
    if (sv_octree_encode_ref(c, n, ref, rn, &s, &ns) != 0) abort();
    int32_t *d = NULL;
    size_t nd = 0;
    if (sv_octree_decode_ref(s, ns, MAX_POINTS, ref, rn, &d, &nd) != 0 || nd != n ||
        (n && memcmp(c, d, 3 * n * sizeof *c) != 0))
        abort();
    free(s);
    free(d);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    int32_t *c = NULL;
    size_t n = 0;
    if (sv_octree_decode(data, size, MAX_POINTS, &c, &n) == 0) {
        check_canonical(c, n);
        check_roundtrip(c, n, NULL, 0);
        int32_t *e = NULL;
        size_t ne = 0;
        if (sv_octree_decode_ref(data, size, MAX_POINTS, c, n, &e, &ne) == 0) {
            check_canonical(e, ne);
            check_roundtrip(e, ne, c, n);
        }
        free(e);
    }
    free(c);
    return 0;
}
