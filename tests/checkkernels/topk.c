/* checkkernels: the occupancy top-k. */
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

/* ---- occupancy top-k: the kept set must equal the reference's exactly ---- */

/* i comes before j in the top-k order: higher key, equal keys by lower index. */
static int topk_before(const float *l, size_t i, size_t j)
{
    uint32_t a = sv_logit_key(l[i]), b = sv_logit_key(l[j]);
    return a > b || (a == b && i < j);
}

/* The reference's own result: min(k, n) kept, and the last kept before the first not. */
static int topk_valid(const float *l, size_t n, size_t k, const uint8_t *keep)
{
    size_t kept = 0, last = SIZE_MAX, first = SIZE_MAX;
    for (size_t i = 0; i < n; i++) {
        if (keep[i] > 1) return 0;
        if (keep[i]) {
            kept++;
            if (last == SIZE_MAX || topk_before(l, last, i)) last = i;
        } else if (first == SIZE_MAX || topk_before(l, i, first)) {
            first = i;
        }
    }
    if (kept != (k < n ? k : n)) return 0;
    return last == SIZE_MAX || first == SIZE_MAX || topk_before(l, last, first);
}

static const char *const topk_dists[] = {"5 values", "continuous", "all equal", "+-0, +-inf, 3 values"};

static void topk_logits(float *l, size_t n, int dist)
{
    for (size_t i = 0; i < n; i++) {
        uint64_t r = rnd64();
        switch (dist) {
        case 0: l[i] = (float)(r % 5) * 0.5f - 1.0f; break;
        case 1: l[i] = frand(-4.0f, 4.0f); break;
        case 2: l[i] = 0.25f; break;
        default: {
            static const float v[] = {0.0f, -0.0f, INFINITY, -INFINITY, 1.5f, -2.0f, 1e-40f};
            l[i] = v[r % 7];
        }
        }
    }
}

void check_topk(void)
{
    static const size_t sizes[] = {1, 2, 7, 1000, 20000, 300000};
    size_t calls = 0, wrong = 0;
    for (size_t s = 0; s < sizeof sizes / sizeof sizes[0]; s++) {
        size_t n = sizes[s];
        float *l = malloc(n * sizeof *l);
        uint8_t *want = malloc(n), *got = malloc(n);
        if (!l || !want || !got) { printf("FAIL out of memory\n"); exit(1); }
        for (int dist = 0; dist < 4; dist++) {
            topk_logits(l, n, dist);
            cl_mem dl = upload(l, n * sizeof *l), dk = scratch(n);
            size_t ks[] = {0, 1, 2, n / 3, n / 2, n > 0 ? n - 1 : 0, n, n + 5, (size_t)(rnd64() % (n + 1))};
            for (size_t q = 0; q < sizeof ks / sizeof ks[0]; q++) {
                size_t k = ks[q];
                CHECK(sv_ref_topk(l, n, k, want) == 0, "topk ref: %s", sv_last_error());
                CHECK(topk_valid(l, n, k, want), "topk reference wrong: n=%zu k=%zu (%s)", n, k, topk_dists[dist]);
                memset(got, 0xee, n);
                clEnqueueWriteBuffer(dev.queue, dk, CL_TRUE, 0, n, got, 0, NULL, NULL);
                int rc = sv_cl_topk(&nn, dl, n, k, dk);
                CHECK(rc == 0, "topk n=%zu k=%zu: %s", n, k, sv_last_error());
                download(dk, got, n);
                size_t diff = 0;
                for (size_t i = 0; i < n; i++) diff += got[i] != want[i];
                CHECK(diff == 0, "topk n=%zu k=%zu (%s): %zu of %zu differ", n, k, topk_dists[dist], diff, n);
                calls++, wrong += diff != 0;
            }
            clReleaseMemObject(dl), clReleaseMemObject(dk);
        }
        free(l), free(want), free(got);
    }
    printf("  %-16s %zu (n, k, logits) cases, %zu not identical  %s\n", "topk", calls, wrong,
           wrong ? "FAILED" : "ok");
}
