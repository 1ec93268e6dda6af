/* Range coder: see rangecoder.h. The encoder keeps low in 64 bits so a carry out of
 * bit 32 can be pushed into the bytes already decided (cache + a run of 0xFF bytes);
 * both sides renormalise whenever range drops below 2^24, one byte at a time. */
#include "rangecoder.h"

#include <stdlib.h>
#include <string.h>

#include "error.h"

#define TOP (1u << 24)
#define FAST_SHIFT 4
#define SLOW_SHIFT 7
/* Bytes the decoder may read past the end: the flush trims up to this many zeros. */
#define TAIL 4

void sv_rc_bitmodel_init(sv_rc_bitmodel *m)
{
    m->fast = m->slow = 1u << 15;
    m->n = 0;
}

void sv_rc_bitmodel_update(sv_rc_bitmodel *m, int bit)
{
    sv_rc_bitmodel_adapt(m, bit, FAST_SHIFT, SLOW_SHIFT);
}

void sv_rc_bitmodel_adapt(sv_rc_bitmodel *m, int bit, int fast_shift, int slow_shift)
{
    /* Shift n + 1 for the n-th update: a running average until the final rate is reached. */
    int rf = m->n + 1 < fast_shift ? m->n + 1 : fast_shift;
    int rs = m->n + 1 < slow_shift ? m->n + 1 : slow_shift;
    if (bit) {
        m->fast = (uint16_t)(m->fast + ((65535u - m->fast) >> rf));
        m->slow = (uint16_t)(m->slow + ((65535u - m->slow) >> rs));
    } else {
        m->fast = (uint16_t)(m->fast - (m->fast >> rf));
        m->slow = (uint16_t)(m->slow - (m->slow >> rs));
    }
    if (m->n < slow_shift) m->n++;
}

/* ---- encoder ---- */

void sv_rc_enc_init(sv_rc_enc *e)
{
    memset(e, 0, sizeof *e);
    e->range = 0xFFFFFFFFu;
    e->cache_size = 1;
    e->first = 1;
}

void sv_rc_enc_free(sv_rc_enc *e)
{
    free(e->buf);
    sv_rc_enc_init(e);
}

static void put_byte(sv_rc_enc *e, uint8_t b)
{
    if (e->first) { /* always 0: the interval never leaves [0, 2^32) of the first window */
        e->first = 0;
        return;
    }
    if (e->oom) return;
    if (e->n == e->cap) {
        size_t cap = e->cap ? 2 * e->cap : 256;
        uint8_t *nb = cap > e->cap ? realloc(e->buf, cap) : NULL;
        if (!nb) {
            e->oom = 1;
            return;
        }
        e->buf = nb;
        e->cap = cap;
    }
    e->buf[e->n++] = b;
}

static void shift_low(sv_rc_enc *e)
{
    if ((uint32_t)e->low < 0xFF000000u || (e->low >> 32) != 0) {
        uint8_t carry = (uint8_t)(e->low >> 32);
        uint8_t b = e->cache;
        do {
            put_byte(e, (uint8_t)(b + carry));
            b = 0xFF;
        } while (--e->cache_size != 0);
        e->cache = (uint8_t)(e->low >> 24);
    }
    e->cache_size++;
    e->low = (e->low & 0x00FFFFFFu) << 8;
}

static void enc_norm(sv_rc_enc *e)
{
    while (e->range < TOP) {
        e->range <<= 8;
        shift_low(e);
    }
}

void sv_rc_encode(sv_rc_enc *e, uint32_t cum, uint32_t freq, int total_bits)
{
    uint32_t r = e->range >> total_bits;
    e->low += (uint64_t)r * cum;
    if (cum + freq < (1u << total_bits)) e->range = r * freq;
    else e->range -= r * cum; /* the last symbol takes the remainder */
    enc_norm(e);
}

void sv_rc_encode_cdf(sv_rc_enc *e, const uint16_t *cdf, int nsym, int s, int total_bits)
{
    uint32_t next = s + 1 < nsym ? cdf[s + 1] : 1u << total_bits;
    sv_rc_encode(e, cdf[s], next - cdf[s], total_bits);
}

void sv_rc_encode_bit_p(sv_rc_enc *e, uint32_t p1, int bit)
{
    uint32_t bound = (e->range >> SV_RC_PROB_BITS) * (SV_RC_PROB_ONE - p1);
    if (!bit) {
        e->range = bound;
    } else {
        e->low += bound;
        e->range -= bound;
    }
    enc_norm(e);
}

void sv_rc_encode_bit(sv_rc_enc *e, sv_rc_bitmodel *m, int bit)
{
    sv_rc_encode_bit_p(e, sv_rc_bitmodel_p(m), bit);
    sv_rc_bitmodel_update(m, bit);
}

void sv_rc_encode_bypass(sv_rc_enc *e, uint32_t value, int nbits)
{
    while (nbits > 0) {
        int c = nbits > 16 ? 16 : nbits;
        nbits -= c;
        uint32_t chunk = (value >> nbits) & ((1u << c) - 1);
        e->range >>= c;
        e->low += (uint64_t)e->range * chunk;
        enc_norm(e);
    }
}

static int bit_length(uint64_t w)
{
    int nb = 0;
    while (w) {
        nb++;
        w >>= 1;
    }
    return nb;
}

void sv_rc_encode_expgolomb(sv_rc_enc *e, uint32_t value, int k)
{
    if (k < 0) k = 0;
    if (k > 31) k = 31;
    uint64_t w = (uint64_t)value + (1ull << k);
    int nb = bit_length(w);
    int q = nb - 1 - k;
    for (int i = 0; i < q; i++) sv_rc_encode_bypass(e, 0, 1);
    sv_rc_encode_bypass(e, 1, 1);
    int rest = nb - 1; /* <= 32 */
    if (rest > 16) sv_rc_encode_bypass(e, (uint32_t)(w >> 16), rest - 16);
    sv_rc_encode_bypass(e, (uint32_t)w, rest > 16 ? 16 : rest);
}

size_t sv_rc_enc_size(const sv_rc_enc *e)
{
    return e->n + (size_t)e->cache_size + TAIL;
}

int sv_rc_enc_finish(sv_rc_enc *e, uint8_t **out, size_t *n)
{
    /* Pick the value in [low, low + range) with the most trailing zero bytes: those
     * bytes need not be written, the decoder reads zeros past the end. */
    for (int k = 32; k >= 0; k -= 8) {
        uint64_t mask = (1ull << k) - 1;
        uint64_t v = (e->low + mask) & ~mask;
        if (v - e->low < e->range) {
            e->low = v;
            break;
        }
    }
    for (int i = 0; i < 5; i++) shift_low(e);
    int oom = e->oom;
    for (int t = 0; t < TAIL && e->n > 0 && e->buf[e->n - 1] == 0; t++) e->n--;
    *out = e->buf;
    *n = e->n;
    e->buf = NULL;
    sv_rc_enc_init(e);
    if (oom) {
        free(*out);
        *out = NULL;
        *n = 0;
        return sv_fail("range coder: out of memory");
    }
    return 0;
}

/* ---- decoder ---- */

static uint32_t next_byte(sv_rc_dec *d)
{
    if (d->pos < d->n) return d->buf[d->pos++];
    if (d->pos - d->n >= TAIL) d->overrun = 1;
    else d->pos++;
    return 0;
}

static void dec_norm(sv_rc_dec *d)
{
    while (d->range < TOP) {
        d->range <<= 8;
        d->code = (d->code << 8) | next_byte(d);
    }
}

void sv_rc_dec_init(sv_rc_dec *d, const uint8_t *buf, size_t n)
{
    memset(d, 0, sizeof *d);
    d->buf = buf;
    d->n = buf ? n : 0;
    d->range = 0xFFFFFFFFu;
    for (int i = 0; i < 4; i++) d->code = (d->code << 8) | next_byte(d);
}

uint32_t sv_rc_decode_freq(sv_rc_dec *d, int total_bits)
{
    d->r = d->range >> total_bits;
    uint32_t v = d->code / d->r;
    uint32_t last = (1u << total_bits) - 1;
    return v > last ? last : v; /* past the end: the last symbol's remainder (or garbage) */
}

void sv_rc_decode_update(sv_rc_dec *d, uint32_t cum, uint32_t freq, int total_bits)
{
    uint32_t base = d->r * cum;
    if (base > d->code) { /* the caller's symbol does not contain the value */
        d->corrupt = 1;
        base = d->code;
    }
    d->code -= base;
    if (cum + freq < (1u << total_bits)) d->range = d->r * freq;
    else d->range -= d->r * cum;
    if (d->code >= d->range) d->corrupt = 1;
    dec_norm(d);
}

int sv_rc_decode_cdf(sv_rc_dec *d, const uint16_t *cdf, int nsym, int total_bits)
{
    uint32_t v = sv_rc_decode_freq(d, total_bits);
    int lo = 0, hi = nsym - 1; /* largest s with cdf[s] <= v */
    while (lo < hi) {
        int mid = (lo + hi + 1) / 2;
        if (cdf[mid] <= v) lo = mid;
        else hi = mid - 1;
    }
    uint32_t next = lo + 1 < nsym ? cdf[lo + 1] : 1u << total_bits;
    if (next <= cdf[lo]) { /* not strictly increasing: keep going safely */
        d->corrupt = 1;
        next = cdf[lo] + 1u;
    }
    sv_rc_decode_update(d, cdf[lo], next - cdf[lo], total_bits);
    return lo;
}

int sv_rc_decode_bit_p(sv_rc_dec *d, uint32_t p1)
{
    uint32_t bound = (d->range >> SV_RC_PROB_BITS) * (SV_RC_PROB_ONE - p1);
    int bit;
    if (d->code < bound) {
        d->range = bound;
        bit = 0;
    } else {
        d->code -= bound;
        d->range -= bound;
        bit = 1;
    }
    dec_norm(d);
    return bit;
}

int sv_rc_decode_bit(sv_rc_dec *d, sv_rc_bitmodel *m)
{
    int bit = sv_rc_decode_bit_p(d, sv_rc_bitmodel_p(m));
    sv_rc_bitmodel_update(m, bit);
    return bit;
}

uint32_t sv_rc_decode_bypass(sv_rc_dec *d, int nbits)
{
    uint32_t value = 0;
    while (nbits > 0) {
        int c = nbits > 16 ? 16 : nbits;
        nbits -= c;
        d->range >>= c;
        uint32_t v = d->code / d->range;
        if (v >> c) { /* code >= range: no encoder writes this */
            d->corrupt = 1;
            v = (1u << c) - 1;
        }
        d->code -= v * d->range;
        dec_norm(d);
        value = (value << c) | v;
    }
    return value;
}

uint32_t sv_rc_decode_expgolomb(sv_rc_dec *d, int k)
{
    if (k < 0) k = 0;
    if (k > 31) k = 31;
    int q = 0;
    while (sv_rc_decode_bypass(d, 1) == 0) {
        if (++q > 32 - k) { /* longer than any uint32 needs */
            d->corrupt = 1;
            return 0;
        }
    }
    int rest = q + k; /* <= 32 */
    uint64_t w = 1;
    if (rest > 16) w = (w << (rest - 16)) | sv_rc_decode_bypass(d, rest - 16);
    int lo = rest > 16 ? 16 : rest;
    w = (w << lo) | sv_rc_decode_bypass(d, lo);
    uint64_t v = w - (1ull << k);
    if (v > 0xFFFFFFFFull) {
        d->corrupt = 1;
        return 0;
    }
    return (uint32_t)v;
}
