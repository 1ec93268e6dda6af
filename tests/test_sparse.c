/* test_sparse: the submanifold kernel map (src/nn/sparse.c) against brute force, on both of
 * its paths (row merge for canonical order, voxel hash for any other order), on sets
 * that cover every case: negative coordinates, long z rows, single voxels, empty rows
 * between full ones, duplicates of a row's (x, y) far apart. Also times both paths on a
 * 280k-voxel shell (printed, not asserted: speed lives in benchmarks). */
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "clock.h"
#include "error.h"
#include "sparse.h"

static unsigned long long rng = 88172645463325252ull;
static unsigned next(void)
{
    rng ^= rng << 13, rng ^= rng >> 7, rng ^= rng << 17;
    return (unsigned)(rng >> 32);
}

/* n distinct random voxels in [lo, lo + side)^3 (sorted when sorted != 0). */
static int32_t *random_set(size_t want, int lo, int side, int sorted, size_t *n)
{
    int32_t *c = malloc(want * 3 * sizeof *c);
    for (size_t i = 0; i < want; i++)
        for (int d = 0; d < 3; d++) c[3 * i + d] = lo + (int)(next() % (unsigned)side);
    qsort(c, want, 3 * sizeof *c, sv_coord_qsort_cmp);
    size_t u = 0;
    for (size_t i = 0; i < want; i++)
        if (u == 0 || sv_coord_cmp(c + 3 * i, c + 3 * (u - 1)) != 0) memmove(c + 3 * u++, c + 3 * i, 3 * sizeof *c);
    if (!sorted)
        for (size_t i = u; i > 1; i--) {
            size_t j = next() % i;
            int32_t t[3];
            memcpy(t, c + 3 * (i - 1), sizeof t);
            memcpy(c + 3 * (i - 1), c + 3 * j, sizeof t);
            memcpy(c + 3 * j, t, sizeof t);
        }
    *n = u;
    return c;
}

/* Entries of map differing from an O(n^2)-free brute force: sort a copy with indices. */
static size_t mismatches(const int32_t *c, size_t n, const int32_t *map)
{
    int32_t *s = malloc(n * 4 * sizeof *s);
    for (size_t i = 0; i < n; i++) memcpy(s + 4 * i, c + 3 * i, 3 * sizeof *s), s[4 * i + 3] = (int32_t)i;
    qsort(s, n, 4 * sizeof *s, sv_coord_qsort_cmp);
    size_t bad = 0;
    for (size_t i = 0; i < n; i++)
        for (int k = 0; k < SV_KMAP_K; k++) {
            int32_t q[3] = {c[3 * i] + k / 9 - 1, c[3 * i + 1] + k / 3 % 3 - 1, c[3 * i + 2] + k % 3 - 1};
            size_t lo = 0, hi = n;
            while (lo < hi) {
                size_t mid = (lo + hi) / 2;
                if (sv_coord_cmp(s + 4 * mid, q) < 0) lo = mid + 1;
                else hi = mid;
            }
            int32_t want = lo < n && !sv_coord_cmp(s + 4 * lo, q) ? s[4 * lo + 3] : -1;
            bad += map[i * SV_KMAP_K + (size_t)k] != want;
        }
    free(s);
    return bad;
}

static void check_set(const char *what, int32_t *c, size_t n)
{
    int32_t *map = malloc((n ? n : 1) * SV_KMAP_K * sizeof *map);
    CHECK(sv_kmap_build(c, n, map) == 0, "%s: %s", what, sv_last_error());
    size_t bad = mismatches(c, n, map);
    CHECK(bad == 0, "%s (n=%zu): %zu wrong entries", what, n, bad);
    free(map);
}

int main(void)
{
    static const struct { size_t n; int lo, side; } sets[] = {
        {1, 0, 1}, {2, -1, 2}, {50, -3, 4}, {3000, -20, 16}, {20000, -40, 80}, {20000, 5, 30},
    };
    for (size_t s = 0; s < sizeof sets / sizeof *sets; s++)
        for (int sorted = 0; sorted < 2; sorted++) {
            size_t n;
            int32_t *c = random_set(sets[s].n, sets[s].lo, sets[s].side, sorted, &n);
            char what[64];
            snprintf(what, sizeof what, "%s set %zu", sorted ? "canonical" : "shuffled", s);
            check_set(what, c, n);
            free(c);
        }
    /* full z rows (long merges) beside empty rows, canonical */
    size_t n = 0;
    int32_t *c = malloc(20 * 20 * 20 * 3 * sizeof *c);
    for (int x = 0; x < 20; x++)
        for (int y = 0; y < 20; y++)
            for (int z = 0; z < 20; z++)
                if ((x + y) % 3 != 0 && (z % 7 != 3))
                    c[3 * n] = x, c[3 * n + 1] = y, c[3 * n + 2] = z, n++;
    check_set("rows", c, n);
    free(c);

    /* timing on a spherical shell of radius 150 (about 280k voxels) */
    c = malloc(600000 * 3 * sizeof *c);
    n = 0;
    for (int x = -152; x <= 152; x++)
        for (int y = -152; y <= 152; y++)
            for (int z = -152; z <= 152; z++) {
                long r2 = (long)x * x + (long)y * y + (long)z * z;
                if (r2 >= 149L * 149 && r2 < 150L * 150 && n < 600000)
                    c[3 * n] = x, c[3 * n + 1] = y, c[3 * n + 2] = z, n++;
            }
    int32_t *map = malloc(n * SV_KMAP_K * sizeof *map);
    double best[2] = {1e9, 1e9};
    for (int rep = 0; rep < 3; rep++)
        for (int path = 0; path < 2; path++) {
            if (path == 1) /* reversed order: not canonical, the voxel-hash path */
                for (size_t i = 0; i < n / 2; i++) {
                    int32_t t[3];
                    memcpy(t, c + 3 * i, sizeof t);
                    memcpy(c + 3 * i, c + 3 * (n - 1 - i), sizeof t);
                    memcpy(c + 3 * (n - 1 - i), t, sizeof t);
                }
            double t0 = sv_now();
            CHECK(sv_kmap_build(c, n, map) == 0, "%s", sv_last_error());
            double dt = sv_now() - t0;
            if (dt < best[path]) best[path] = dt;
            if (path == 1) /* back to canonical */
                for (size_t i = 0; i < n / 2; i++) {
                    int32_t t[3];
                    memcpy(t, c + 3 * i, sizeof t);
                    memcpy(c + 3 * i, c + 3 * (n - 1 - i), sizeof t);
                    memcpy(c + 3 * (n - 1 - i), t, sizeof t);
                }
        }
    printf("shell of %zu voxels: kernel map %.1f ms (row merge, canonical), %.1f ms (voxel hash)\n", n,
           1e3 * best[0], 1e3 * best[1]);
    free(map);
    free(c);
    return check_result("test_sparse");
}
