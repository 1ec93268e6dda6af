/* test_octree: the latent-coordinate octree coder (src/codec/octree_coder.c).
 * Bit-exact round trips of synthetic sets (empty, one point, coordinate 0 and 2^31 - 1,
 * a dense cube, random sparse and dense-ish sets) and of a real latent set (a corpus
 * mesh's SIR at K = 128, unique(ijk >> 2)); non-canonical input is rejected; hostile
 * streams (every truncation of a small stream, byte flips, headers asking for too many
 * points or a deep tree) fail cleanly or decode to a canonical set within max_points.
 * Predicted from a reference set (a sequence's frame before): no reference is the plain
 * stream byte for byte; a set that changes 10% of a real latent set's points round-trips
 * and costs under 65% of it coded alone, the reference itself under 25%; hostile streams
 * with a reference fail cleanly; a non-canonical reference is refused.
 *
 *   test_octree MESH        (ctest: the shipped examples/homer.ply) */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "error.h"
#include "mesh_io.h"
#include "octree_coder.h"
#include "sdf.h"
#include "sparse.h"

static uint64_t rng = 0x9E3779B97F4A7C15ull;

static uint32_t rnd(void)
{
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return (uint32_t)(rng >> 16);
}

/* Sorts and removes repeats in place; returns the new count. */
static size_t canonicalise(int32_t *c, size_t n)
{
    qsort(c, n, 3 * sizeof *c, sv_coord_qsort_cmp);
    size_t u = 0;
    for (size_t i = 0; i < n; i++)
        if (u == 0 || sv_coord_cmp(c + 3 * i, c + 3 * (u - 1)) != 0) memmove(c + 3 * u++, c + 3 * i, 12);
    return u;
}

static int is_canonical(const int32_t *c, size_t n)
{
    for (size_t i = 1; i < n; i++)
        if (sv_coord_cmp(c + 3 * (i - 1), c + 3 * i) >= 0) return 0;
    return 1;
}

/* Encodes and decodes; checks the result is identical. Returns the stream size. */
static size_t roundtrip(const char *what, const int32_t *c, size_t n)
{
    uint8_t *s = NULL;
    size_t ns = 0;
    int rc = sv_octree_encode(c, n, &s, &ns);
    CHECK(rc == 0, "%s: encode: %s", what, sv_last_error());
    if (rc) return 0;
    int32_t *d = NULL;
    size_t nd = 0;
    rc = sv_octree_decode(s, ns, n, &d, &nd);
    CHECK(rc == 0, "%s: decode: %s", what, sv_last_error());
    CHECK(rc || (nd == n && (n == 0 || memcmp(c, d, 12 * n) == 0)), "%s: %zu points back of %zu, or differ",
          what, nd, n);
    if (n > 0) {
        int32_t *e = NULL;
        size_t ne = 0;
        CHECK(sv_octree_decode(s, ns, n - 1, &e, &ne) != 0, "%s: decoded with max_points = n - 1", what);
        free(e);
    }
    printf("%-28s %8zu points %8zu bytes %7.3f bits/point\n", what, n, ns, n ? 8.0 * (double)ns / (double)n : 0.0);
    free(s);
    free(d);
    return ns;
}

static void test_synthetic(void)
{
    roundtrip("empty", NULL, 0);
    int32_t one[3] = {0, 0, 0};
    roundtrip("origin", one, 1);
    int32_t big[3] = {INT32_MAX, 0, 5};
    roundtrip("one far point", big, 1);
    int32_t corners[8 * 3];
    for (int i = 0; i < 8; i++) {
        corners[3 * i] = i & 4 ? INT32_MAX : 0;
        corners[3 * i + 1] = i & 2 ? INT32_MAX : 0;
        corners[3 * i + 2] = i & 1 ? INT32_MAX : 0;
    }
    roundtrip("corners of [0, 2^31)^3", corners, 8);

    enum { CUBE = 16 };
    int32_t *c = malloc(CUBE * CUBE * CUBE * 12);
    if (!c) return;
    size_t n = 0;
    for (int x = 0; x < CUBE; x++)
        for (int y = 0; y < CUBE; y++)
            for (int z = 0; z < CUBE; z++) {
                c[3 * n] = x + 3;
                c[3 * n + 1] = y;
                c[3 * n + 2] = z + 1;
                n++;
            }
    roundtrip("dense cube 16^3", c, n);
    free(c);

    enum { NR = 3000 };
    c = malloc(NR * 12);
    if (!c) return;
    for (int i = 0; i < NR; i++)
        for (int d = 0; d < 3; d++) c[3 * i + d] = (int32_t)((rnd() << 16 ^ rnd()) & 0x7FFFFFFF);
    n = canonicalise(c, NR);
    roundtrip("random sparse in 2^31", c, n);
    for (int i = 0; i < NR; i++)
        for (int d = 0; d < 3; d++) c[3 * i + d] = (int32_t)(rnd() % 20);
    n = canonicalise(c, NR);
    roundtrip("random dense in 20^3", c, n);
    for (int i = 0; i < NR; i++) { /* a noisy sphere shell */
        int32_t p[3];
        for (;;) {
            int r2 = 0;
            for (int d = 0; d < 3; d++) {
                p[d] = (int32_t)(rnd() % 64);
                r2 += (p[d] - 32) * (p[d] - 32);
            }
            if (r2 >= 24 * 24 && r2 < 26 * 26) break;
        }
        memcpy(c + 3 * i, p, 12);
    }
    n = canonicalise(c, NR);
    roundtrip("sphere shell", c, n);
    free(c);
}

static void test_reject(void)
{
    int32_t unsorted[6] = {1, 0, 0, 0, 5, 5};
    int32_t dup[6] = {1, 2, 3, 1, 2, 3};
    int32_t neg[6] = {0, 0, 0, 0, -1, 0};
    uint8_t *s = NULL;
    size_t ns = 0;
    CHECK(sv_octree_encode(unsorted, 2, &s, &ns) != 0, "unsorted input accepted");
    CHECK(sv_octree_encode(dup, 2, &s, &ns) != 0, "duplicate input accepted");
    CHECK(sv_octree_encode(neg, 2, &s, &ns) != 0, "negative coordinate accepted");
    CHECK(s == NULL, "a failed encode left a buffer");

    int32_t *d = NULL;
    size_t nd = 0;
    const uint8_t deep[] = {32, 1, 0, 0, 0};
    CHECK(sv_octree_decode(deep, sizeof deep, 10, &d, &nd) != 0, "depth 32 accepted");
    const uint8_t many[] = {5, 0xFF, 0xFF, 0xFF, 0xFF, 0x0F, 1, 2, 3};
    CHECK(sv_octree_decode(many, sizeof many, 1000, &d, &nd) != 0, "2^32 points accepted");
    const uint8_t longcount[] = {5, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x01};
    CHECK(sv_octree_decode(longcount, sizeof longcount, 1000, &d, &nd) != 0, "endless varint accepted");
    const uint8_t zero_deep[] = {3, 0};
    CHECK(sv_octree_decode(zero_deep, sizeof zero_deep, 10, &d, &nd) != 0, "0 points, depth 3 accepted");
    CHECK(sv_octree_decode(NULL, 0, 10, &d, &nd) != 0, "empty buffer accepted");
    CHECK(d == NULL && nd == 0, "a failed decode left output");
}

/* Decodes a hostile stream: must fail cleanly or give a canonical set within the cap. */
static void hostile(const uint8_t *s, size_t ns, size_t max_points, size_t *accepted)
{
    uint8_t *copy = malloc(ns ? ns : 1); /* exactly ns bytes, so any overread is visible to ASan */
    if (!copy) return;
    if (ns) memcpy(copy, s, ns);
    int32_t *d = NULL;
    size_t nd = 0;
    if (sv_octree_decode(copy, ns, max_points, &d, &nd) == 0) {
        ++*accepted;
        CHECK(nd <= max_points && is_canonical(d, nd), "hostile stream: %zu points (cap %zu)", nd, max_points);
        for (size_t i = 0; i < 3 * nd; i++) CHECK(d[i] >= 0, "hostile stream: negative coordinate");
    } else {
        CHECK(d == NULL && nd == 0, "failed decode left output");
    }
    free(d);
    free(copy);
}

static void test_corrupt(const int32_t *c, size_t n)
{
    uint8_t *s = NULL;
    size_t ns = 0;
    if (sv_octree_encode(c, n, &s, &ns)) return;
    size_t accepted = 0;
    for (size_t cut = 0; cut < ns; cut++) hostile(s, cut, n, &accepted);
    size_t cuts = accepted;
    uint8_t *t = malloc(ns);
    if (!t) return;
    size_t flips = 0;
    for (size_t i = 0; i < ns; i++)
        for (int r = 0; r < 4; r++) {
            memcpy(t, s, ns);
            t[i] ^= (uint8_t)(1 + rnd() % 255);
            hostile(t, ns, n, &accepted);
            flips++;
        }
    for (int r = 0; r < 200; r++) { /* random bytes under a plausible header */
        size_t len = 2 + rnd() % 300;
        uint8_t *g = malloc(len);
        if (!g) break;
        for (size_t i = 0; i < len; i++) g[i] = (uint8_t)rnd();
        g[0] = (uint8_t)(rnd() % 32);
        g[1] = (uint8_t)(rnd() % 128);
        hostile(g, len, 100, &accepted);
        free(g);
    }
    printf("corruption sweep: %zu truncations (%zu decoded: cut in the 4 implicit zero bytes or header-only), "
           "%zu byte flips, 200 random streams; %zu accepted in all\n",
           ns, cuts, flips, accepted);
    free(t);
    free(s);
}

/* Sets predicted from a reference: ref (rn points) and a set made from it. */
static void test_reference(const int32_t *ref, size_t rn)
{
    int32_t *b = malloc(2 * rn * 3 * sizeof *b), *d = NULL;
    size_t nb = 0, nd = 0;
    for (size_t i = 0; i < rn; i++) { /* 5% dropped, 5% grow a neighbour along z */
        uint32_t r = rnd() % 20;
        if (r) memcpy(b + 3 * nb++, ref + 3 * i, 3 * sizeof *b);
        if (r == 1) memcpy(b + 3 * nb, ref + 3 * i, 3 * sizeof *b), b[3 * nb++ + 2] += 1;
    }
    nb = canonicalise(b, nb);
    uint8_t *alone = NULL, *plain = NULL, *pred = NULL, *same = NULL;
    size_t na = 0, np = 0, nq = 0, ns = 0;
    CHECK(sv_octree_encode(b, nb, &alone, &na) == 0 && sv_octree_encode_ref(b, nb, NULL, 0, &plain, &np) == 0 &&
              sv_octree_encode_ref(b, nb, ref, rn, &pred, &nq) == 0 && sv_octree_encode_ref(ref, rn, ref, rn, &same, &ns) == 0,
          "%s", sv_last_error());
    CHECK(np == na && !memcmp(plain, alone, na), "without a reference: not the plain stream");
    CHECK(sv_octree_decode_ref(pred, nq, nb, ref, rn, &d, &nd) == 0 && nd == nb && !memcmp(d, b, nb * 3 * sizeof *d),
          "a predicted set does not round-trip: %s", sv_last_error());
    free(d), d = NULL;
    printf("predicted from a reference of %zu points: %zu points alone %zu bytes, predicted %zu (%+.1f%%); the "
           "reference itself %zu bytes\n", rn, nb, na, nq, 100.0 * ((double)nq / (double)na - 1.0), ns);
    CHECK(nq < 0.65 * (double)na, "predicted %zu bytes, alone %zu", nq, na); /* 0.59 here on 2026-12-23 */
    CHECK(ns < 0.25 * (double)na, "the reference predicted from itself: %zu bytes", ns);
    /* hostile: truncations and flips fail cleanly or decode canonical sets within the cap */
    size_t bad = 0;
    for (size_t cut = 0; cut < nq; cut += 1 + nq / 200) {
        if (sv_octree_decode_ref(pred, cut, nb, ref, rn, &d, &nd) == 0) {
            CHECK(nd <= nb && is_canonical(d, nd), "hostile predicted stream: %zu points", nd);
            bad++;
        }
        free(d), d = NULL;
    }
    uint8_t *t = malloc(nq);
    for (int r = 0; r < 200 && t; r++) {
        memcpy(t, pred, nq);
        t[rnd() % nq] ^= (uint8_t)(1 + rnd() % 255);
        if (sv_octree_decode_ref(t, nq, nb, ref, rn, &d, &nd) == 0)
            CHECK(nd <= nb && is_canonical(d, nd), "flipped predicted stream: %zu points", nd);
        free(d), d = NULL;
    }
    free(t);
    int32_t swapped[6] = {ref[3], ref[4], ref[5], ref[0], ref[1], ref[2]};
    CHECK(sv_octree_decode_ref(pred, nq, nb, swapped, 2, &d, &nd) != 0 && !d, "a non-canonical reference accepted");
    CHECK(sv_octree_encode_ref(b, nb, swapped, 2, &t, &nd) != 0, "a non-canonical reference accepted to encode");
    free(alone), free(plain), free(pred), free(same), free(b);
}

/* The latent set of a corpus mesh at K. */
static int latent_set(const char *path, int K, int32_t **out, size_t *n)
{
    sv_mesh m = {0};
    if (sv_mesh_read(path, &m)) return -1;
    sv_sdf_opts o;
    sv_sdf_defaults(&o);
    o.res = K;
    sv_sir sir = {0};
    int rc = sv_mesh_to_sir(&m, &o, &sir, NULL);
    sv_mesh_free(&m);
    if (rc) return -1;
    int32_t *c = malloc((sir.n ? sir.n : 1) * 12);
    if (!c) {
        sv_sir_free(&sir);
        return sv_fail("out of memory");
    }
    for (size_t i = 0; i < 3 * sir.n; i++) c[i] = sir.ijk[i] >> 2;
    *n = canonicalise(c, sir.n);
    *out = c;
    sv_sir_free(&sir);
    return 0;
}

int main(int argc, char **argv)
{
    const char *path = argc > 1 ? argv[1] : "examples/homer.ply";
    test_synthetic();
    test_reject();
    int32_t *c = NULL;
    size_t n = 0;
    int rc = latent_set(path, 128, &c, &n);
    CHECK(rc == 0, "%s: %s", path, sv_last_error());
    if (rc == 0) {
        CHECK(n > 100, "mesh at K = 128: only %zu latent points", n);
        size_t ns = roundtrip("mesh K=128 latents", c, n);
        /* G-PCC reaches about 1.22 bits per point at K = 128; we must not be worse */
        CHECK(8.0 * (double)ns <= 1.22 * (double)n, "mesh K=128: %.3f bits per point", 8.0 * (double)ns / (double)n);
        test_reference(c, n);
        /* a small stream for the sweep: the points in one corner of the grid */
        size_t m = 0;
        for (size_t i = 0; i < n; i++)
            if (c[3 * i] < 12 && c[3 * i + 1] < 16) memmove(c + 3 * m++, c + 3 * i, 12);
        CHECK(m > 20, "corner of the mesh: %zu points", m);
        roundtrip("mesh corner", c, m);
        test_corrupt(c, m);
        free(c);
    }
    return check_result("test_octree");
}
