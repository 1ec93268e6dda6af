#include "nn_grad_maps.h"

#include <string.h>

#include "error.h"
#include "sparse.h"

int sv_down_inverse(const int32_t *map, size_t nout, size_t nin, int32_t *inv)
{
    if (nout > (size_t)INT32_MAX) return sv_fail("down inverse: too many outputs (%zu)", nout);
    memset(inv, 0xff, nin * 2 * sizeof *inv);
    for (size_t o = 0; o < nout; o++)
        for (int c = 0; c < SV_DOWN_K; c++) {
            int32_t j = map[o * SV_DOWN_K + (size_t)c];
            if (j < 0) continue;
            if ((size_t)j >= nin || inv[2 * (size_t)j] >= 0)
                return sv_fail("down inverse: input %d out of range or listed twice", (int)j);
            inv[2 * (size_t)j] = (int32_t)o;
            inv[2 * (size_t)j + 1] = c;
        }
    for (size_t j = 0; j < nin; j++)
        if (inv[2 * j] < 0) return sv_fail("down inverse: input %zu has no parent", j);
    return 0;
}

int sv_up_children(const int32_t *map, size_t nout, size_t nin, int32_t *children)
{
    if (nout > (size_t)INT32_MAX) return sv_fail("up children: too many outputs (%zu)", nout);
    memset(children, 0xff, nin * SV_DOWN_K * sizeof *children);
    for (size_t o = 0; o < nout; o++) {
        int32_t p = map[2 * o], c = map[2 * o + 1];
        if (p < 0 || (size_t)p >= nin || c < 0 || c >= SV_DOWN_K)
            return sv_fail("up children: output %zu has a bad parent (%d, %d)", o, (int)p, (int)c);
        int32_t *slot = children + (size_t)p * SV_DOWN_K + (size_t)c;
        if (*slot >= 0) return sv_fail("up children: parent %d, offset %d repeated", (int)p, (int)c);
        *slot = (int32_t)o;
    }
    return 0;
}
