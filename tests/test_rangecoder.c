/* test_rangecoder: random symbol streams through every mode of the range coder
 * (static tables of several skews, adaptive and fixed-probability bits, bypass bits,
 * Exp-Golomb up to UINT32_MAX, all interleaved) round-trip exactly; long streams cost
 * within 1% of their empirical entropy (fixed tables and probabilities; the adaptive
 * two-speed model within 12%: its fast half, rate 1/16, pays for tracking change, about
 * 1-2% near p = 0.5 and 8-10% at p = 0.01 or 0.001); truncated or garbage streams never read outside the buffer and
 * truncation past the 4 implicit zero bytes sets overrun. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "error.h"
#include "rangecoder.h"

#define LONG_N 1000000

static uint64_t rng = 0x1234567887654321ull;

static uint32_t rnd(void)
{
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return (uint32_t)(rng >> 16);
}

/* A table of nsym symbols with P(s) ~ skew^s, total 2^tb, every freq >= 1. */
static void make_table(uint16_t *cdf, uint32_t *freq, int nsym, double skew, int tb)
{
    double sum = 0.0, w = 1.0;
    for (int s = 0; s < nsym; s++, w *= skew) sum += w;
    uint32_t total = 1u << tb, left = total - (uint32_t)nsym, cum = 0;
    w = 1.0;
    for (int s = 0; s < nsym; s++, w *= skew) {
        freq[s] = 1 + (uint32_t)(left * (w / sum));
        cum += freq[s];
    }
    freq[0] += total - cum; /* rounding leftovers to the most likely symbol */
    cum = 0;
    for (int s = 0; s < nsym; s++) {
        cdf[s] = (uint16_t)cum;
        cum += freq[s];
    }
}

static double entropy_bits(const uint32_t *count, int nsym, size_t n)
{
    double h = 0.0;
    for (int s = 0; s < nsym; s++)
        if (count[s]) h -= (double)count[s] * log2((double)count[s] / (double)n);
    return h;
}

static void test_static(int nsym, double skew, int tb)
{
    uint16_t cdf[256];
    uint32_t freq[256], count[256] = {0};
    make_table(cdf, freq, nsym, skew, tb);
    int *sym = malloc(LONG_N * sizeof *sym);
    if (!sym) return;
    for (size_t i = 0; i < LONG_N; i++) { /* sample from the table itself */
        uint32_t u = rnd() & ((1u << tb) - 1);
        int s = 0;
        while (s + 1 < nsym && cdf[s + 1] <= u) s++;
        sym[i] = s;
        count[s]++;
    }
    sv_rc_enc e;
    sv_rc_enc_init(&e);
    for (size_t i = 0; i < LONG_N; i++) {
        if (i & 1) sv_rc_encode_cdf(&e, cdf, nsym, sym[i], tb);
        else sv_rc_encode(&e, cdf[sym[i]], freq[sym[i]], tb);
    }
    uint8_t *buf;
    size_t n;
    CHECK(sv_rc_enc_finish(&e, &buf, &n) == 0, "%s", sv_last_error());
    sv_rc_dec d;
    sv_rc_dec_init(&d, buf, n);
    size_t bad = 0;
    for (size_t i = 0; i < LONG_N; i++) {
        int s;
        if (i & 1) {
            s = sv_rc_decode_cdf(&d, cdf, nsym, tb);
        } else {
            uint32_t v = sv_rc_decode_freq(&d, tb);
            s = 0;
            while (s + 1 < nsym && cdf[s + 1] <= v) s++;
            sv_rc_decode_update(&d, cdf[s], freq[s], tb);
        }
        bad += s != sym[i];
    }
    double h = entropy_bits(count, nsym, LONG_N), bits = 8.0 * (double)n;
    printf("static  nsym %3d skew %.2f tb %2d: %.4f bits/sym, entropy %.4f (+%.3f%%)\n", nsym, skew,
           tb, bits / LONG_N, h / LONG_N, 100.0 * (bits / h - 1.0));
    CHECK(bad == 0 && !sv_rc_dec_failed(&d), "static table: %zu symbols wrong", bad);
    CHECK(bits <= 1.01 * h, "static table: %.0f bits for entropy %.0f", bits, h);
    free(buf);
    free(sym);
}

static void test_bits(double p, int adaptive)
{
    uint8_t *bit = malloc(LONG_N);
    if (!bit) return;
    uint32_t thr = (uint32_t)(p * 16777216.0), count[2] = {0};
    for (size_t i = 0; i < LONG_N; i++) {
        bit[i] = (rnd() & 0xFFFFFF) < thr;
        count[bit[i]]++;
    }
    uint32_t p16 = (uint32_t)(p * 65536.0 + 0.5);
    if (p16 < 1) p16 = 1;
    if (p16 > 65535) p16 = 65535;
    sv_rc_bitmodel m;
    sv_rc_bitmodel_init(&m);
    sv_rc_enc e;
    sv_rc_enc_init(&e);
    for (size_t i = 0; i < LONG_N; i++) {
        if (adaptive) sv_rc_encode_bit(&e, &m, bit[i]);
        else sv_rc_encode_bit_p(&e, p16, bit[i]);
    }
    uint8_t *buf;
    size_t n;
    CHECK(sv_rc_enc_finish(&e, &buf, &n) == 0, "%s", sv_last_error());
    sv_rc_bitmodel_init(&m);
    sv_rc_dec d;
    sv_rc_dec_init(&d, buf, n);
    size_t bad = 0;
    for (size_t i = 0; i < LONG_N; i++)
        bad += (adaptive ? sv_rc_decode_bit(&d, &m) : sv_rc_decode_bit_p(&d, p16)) != bit[i];
    double h = entropy_bits(count, 2, LONG_N), bits = 8.0 * (double)n;
    printf("%s p %.4f: %.5f bits/bit, entropy %.5f (+%.3f%%)\n", adaptive ? "adaptive" : "fixed   ", p,
           bits / LONG_N, h / LONG_N, 100.0 * (bits / h - 1.0));
    CHECK(bad == 0 && !sv_rc_dec_failed(&d), "bits p %.4f: %zu wrong", p, bad);
    /* the adaptive model pays for tracking change (fast rate 1/16) on a stationary source */
    CHECK(bits <= (adaptive ? 1.12 : 1.01) * h + 64, "bits p %.4f: %.0f bits for entropy %.0f", p, bits, h);
    free(buf);
    free(bit);
}

/* Every mode interleaved, each op recorded so the decoder can replay it. */
typedef struct op {
    int kind, nbits, k;
    uint32_t v, p;
} op;

static const uint16_t mixed_cdf[8] = {0, 100, 200, 4000, 30000, 40000, 50000, 65000};

static size_t mixed_stream(op *ops, size_t nops, uint8_t **buf)
{
    sv_rc_bitmodel m[4];
    for (int i = 0; i < 4; i++) sv_rc_bitmodel_init(m + i);
    sv_rc_enc e;
    sv_rc_enc_init(&e);
    for (size_t i = 0; i < nops; i++) {
        op *o = ops + i;
        o->kind = (int)(rnd() % 5);
        switch (o->kind) {
        case 0:
            o->v = rnd() % 8;
            sv_rc_encode_cdf(&e, mixed_cdf, 8, (int)o->v, 16);
            break;
        case 1:
            o->k = (int)(rnd() % 4);
            o->v = (rnd() % 8) < (unsigned)(o->k + 1);
            sv_rc_encode_bit(&e, m + o->k, (int)o->v);
            break;
        case 2:
            o->nbits = (int)(rnd() % 33);
            o->v = (rnd() << 16 ^ rnd()) & (o->nbits == 32 ? 0xFFFFFFFFu : (1u << o->nbits) - 1);
            sv_rc_encode_bypass(&e, o->v, o->nbits);
            break;
        case 3: {
            o->k = (int)(rnd() % 32);
            int r = (int)(rnd() % 8);
            o->v = r == 0 ? 0xFFFFFFFFu : r == 1 ? 0 : (rnd() << 16 ^ rnd()) >> (rnd() % 32);
            sv_rc_encode_expgolomb(&e, o->v, o->k);
            break;
        }
        default:
            o->v = rnd() & 1;
            o->p = 1 + rnd() % 65535;
            sv_rc_encode_bit_p(&e, o->p, (int)o->v);
            break;
        }
    }
    size_t n = 0;
    CHECK(sv_rc_enc_finish(&e, buf, &n) == 0, "%s", sv_last_error());
    return n;
}

/* Decodes the ops from buf[0..n); returns how many came back right. With truncated or
 * garbage input the values are wrong, but nothing may crash or read outside buf. */
static size_t mixed_decode(const op *ops, size_t nops, const uint8_t *buf, size_t n, sv_rc_dec *d)
{
    sv_rc_bitmodel m[4];
    for (int i = 0; i < 4; i++) sv_rc_bitmodel_init(m + i);
    sv_rc_dec_init(d, buf, n);
    size_t good = 0;
    for (size_t i = 0; i < nops; i++) {
        const op *o = ops + i;
        uint32_t v;
        switch (o->kind) {
        case 0: v = (uint32_t)sv_rc_decode_cdf(d, mixed_cdf, 8, 16); break;
        case 1: v = (uint32_t)sv_rc_decode_bit(d, m + o->k); break;
        case 2: v = sv_rc_decode_bypass(d, o->nbits); break;
        case 3: v = sv_rc_decode_expgolomb(d, o->k); break;
        default: v = (uint32_t)sv_rc_decode_bit_p(d, o->p); break;
        }
        good += v == o->v;
    }
    return good;
}

static void test_mixed(void)
{
    enum { NOPS = 20000 };
    op *ops = calloc(NOPS, sizeof *ops);
    if (!ops) return;
    uint8_t *buf = NULL;
    size_t n = mixed_stream(ops, NOPS, &buf);
    sv_rc_dec d;
    size_t good = mixed_decode(ops, NOPS, buf, n, &d);
    CHECK(good == NOPS && !sv_rc_dec_failed(&d), "mixed: %zu of %d ops right", good, NOPS);

    /* truncated: each cut into a copy of exactly that size, so ASan/valgrind see any
     * read past it; a cut of 5 bytes or more must set overrun */
    size_t step = n / 200 + 1;
    for (size_t cut = 0; cut <= n; cut += (cut + 8 > n ? 1 : step)) {
        uint8_t *t = malloc(cut ? cut : 1);
        if (!t) break;
        memcpy(t, buf, cut);
        mixed_decode(ops, NOPS, t, cut, &d);
        if (n - cut >= 5) CHECK(d.overrun, "cut to %zu of %zu bytes: no overrun", cut, n);
        free(t);
    }
    /* garbage: decoding random bytes must terminate and stay in bounds */
    for (int g = 0; g < 50; g++) {
        size_t len = rnd() % 64;
        uint8_t *t = malloc(len ? len : 1);
        if (!t) break;
        for (size_t i = 0; i < len; i++) t[i] = (uint8_t)rnd();
        mixed_decode(ops, NOPS, t, len, &d);
        CHECK(d.overrun, "garbage of %zu bytes decoded %d ops without overrun", len, NOPS);
        free(t);
    }
    /* a hostile Exp-Golomb prefix (all zero bits) stops with corrupt set */
    uint8_t zeros[64] = {0};
    sv_rc_dec_init(&d, zeros, sizeof zeros);
    uint32_t v = sv_rc_decode_expgolomb(&d, 0);
    CHECK(v == 0 && d.corrupt, "all-zero Exp-Golomb: value %u, corrupt %d", v, d.corrupt);
    sv_rc_dec_init(&d, NULL, 0);
    (void)sv_rc_decode_bypass(&d, 32);
    CHECK(d.overrun, "empty stream: no overrun");
    free(buf);
    free(ops);
}

/* Exp-Golomb of every order at the extremes. */
static void test_expgolomb(void)
{
    const uint32_t vals[] = {0, 1, 2, 3, 7, 8, 1000, 65535, 65536, 0x7FFFFFFFu, 0x80000000u,
                             0xFFFFFFFEu, 0xFFFFFFFFu};
    enum { NV = sizeof vals / sizeof vals[0] };
    sv_rc_enc e;
    sv_rc_enc_init(&e);
    for (int k = 0; k < 32; k++)
        for (int i = 0; i < NV; i++) sv_rc_encode_expgolomb(&e, vals[i], k);
    uint8_t *buf;
    size_t n;
    CHECK(sv_rc_enc_finish(&e, &buf, &n) == 0, "%s", sv_last_error());
    sv_rc_dec d;
    sv_rc_dec_init(&d, buf, n);
    int bad = 0;
    for (int k = 0; k < 32; k++)
        for (int i = 0; i < NV; i++) bad += sv_rc_decode_expgolomb(&d, k) != vals[i];
    CHECK(bad == 0 && !sv_rc_dec_failed(&d), "Exp-Golomb: %d wrong", bad);
    free(buf);
    /* the empty stream */
    sv_rc_enc_init(&e);
    CHECK(sv_rc_enc_finish(&e, &buf, &n) == 0 && n == 0, "empty stream is %zu bytes", n);
    free(buf);
}

int main(void)
{
    test_static(2, 0.5, 12);
    test_static(16, 0.5, 16);
    test_static(16, 0.8, 16);
    test_static(256, 0.97, 16);
    test_static(64, 0.2, 15);
    test_static(4, 0.05, 16);
    const double ps[] = {0.5, 0.1, 0.01, 0.001, 0.9, 0.999};
    for (int i = 0; i < 6; i++) {
        test_bits(ps[i], 0);
        test_bits(ps[i], 1);
    }
    test_mixed();
    test_expgolomb();
    return check_result("test_rangecoder");
}
