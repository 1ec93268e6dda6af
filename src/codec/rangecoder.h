/* An integer-only range coder (32-bit range, 64-bit low with carry propagation, the
 * Subbotin/LZMA scheme). Static frequency tables (total = 2^total_bits, total_bits <= 16),
 * adaptive binary models, equiprobable (bypass) bits and Exp-Golomb codes in bypass.
 * No float anywhere: encoder and decoder agree on every machine.
 *
 * Stream: the bytes of the code value, most significant first. The leading byte that
 * the LZMA scheme always writes as 0 is left out, and up to 4 trailing zero bytes are
 * trimmed: the decoder reads the stream as if followed by 4 zero bytes. */
#ifndef SIRVDB_RANGECODER_H
#define SIRVDB_RANGECODER_H

#include <stddef.h>
#include <stdint.h>

/* Probabilities of binary models are 16-bit fixed point: P(bit = 1) = p / 65536. */
#define SV_RC_PROB_BITS 16
#define SV_RC_PROB_ONE (1u << SV_RC_PROB_BITS)

/* Adaptive binary model: two estimates of P(1), a fast one (shift 4) and a slow one
 * (shift 7), averaged. Each starts with a shift that grows with the number of updates
 * (1, 2, 3, ...), so a fresh model learns like a frequency count. */
typedef struct sv_rc_bitmodel {
    uint16_t fast, slow;
    uint8_t n; /* updates seen, saturating */
} sv_rc_bitmodel;

/* Sets the model to P(1) = 1/2, no history. */
void sv_rc_bitmodel_init(sv_rc_bitmodel *m);

/* The model's current P(1) in 16-bit units, within [32, 65536 - 32]. */
static inline uint32_t sv_rc_bitmodel_p(const sv_rc_bitmodel *m)
{
    uint32_t p = ((uint32_t)m->fast + m->slow + 1) >> 1;
    return p < 32 ? 32 : p > SV_RC_PROB_ONE - 32 ? SV_RC_PROB_ONE - 32 : p;
}

/* Moves the model towards the coded bit. */
void sv_rc_bitmodel_update(sv_rc_bitmodel *m, int bit);

/* The same with other final shifts (1..15; fast <= slow) for a coder whose statistics
 * change faster (latent_coder.c); sv_rc_bitmodel_update is shifts 4 and 7. */
void sv_rc_bitmodel_adapt(sv_rc_bitmodel *m, int bit, int fast_shift, int slow_shift);

typedef struct sv_rc_enc {
    uint8_t *buf;
    size_t n, cap;
    uint64_t low;
    uint32_t range;
    uint8_t cache;
    uint64_t cache_size; /* pending bytes: the cache byte and the 0xFF run after it */
    int first;           /* the next byte out is the always-zero leading byte */
    int oom;             /* a byte was lost to an allocation failure */
} sv_rc_enc;

/* Starts an empty encoder. */
void sv_rc_enc_init(sv_rc_enc *e);

/* Frees the buffer (safe after sv_rc_enc_finish, which hands the buffer over). */
void sv_rc_enc_free(sv_rc_enc *e);

/* Codes the symbol [cum, cum + freq) of a table of total 2^total_bits (total_bits <= 16,
 * freq >= 1, cum + freq <= total). The last symbol of the table may take the rounding
 * remainder of the range, so tables must be the same on both sides. */
void sv_rc_encode(sv_rc_enc *e, uint32_t cum, uint32_t freq, int total_bits);

/* Codes symbol s of the table cdf[0..nsym-1] (cdf[0] = 0, strictly increasing, all
 * below 2^total_bits; symbol s spans [cdf[s], cdf[s + 1]) and the last one ends at 2^total_bits). */
void sv_rc_encode_cdf(sv_rc_enc *e, const uint16_t *cdf, int nsym, int s, int total_bits);

/* Codes one bit with an explicit P(1) in 16-bit units, p within [1, 65535]. */
void sv_rc_encode_bit_p(sv_rc_enc *e, uint32_t p1, int bit);

/* Codes one bit with an adaptive model and updates the model. */
void sv_rc_encode_bit(sv_rc_enc *e, sv_rc_bitmodel *m, int bit);

/* Codes the low nbits (0..32) of value as equiprobable bits. */
void sv_rc_encode_bypass(sv_rc_enc *e, uint32_t value, int nbits);

/* Codes value as a k-th order Exp-Golomb code (k in 0..31) in bypass bits. */
void sv_rc_encode_expgolomb(sv_rc_enc *e, uint32_t value, int k);

/* Bytes the stream would take if finished now (an upper bound within 5 bytes). */
size_t sv_rc_enc_size(const sv_rc_enc *e);

/* Flushes and hands over the malloc'd stream (*out may be NULL when *n is 0; the caller
 * frees it). Returns 0, or -1 (error recorded) if memory ran out at any point. The
 * encoder is left empty. */
int sv_rc_enc_finish(sv_rc_enc *e, uint8_t **out, size_t *n);

typedef struct sv_rc_dec {
    const uint8_t *buf;
    size_t n, pos;
    uint32_t code, range;
    uint32_t r;   /* range / total, between decode_freq and decode_update */
    int overrun;  /* read past the end and the 4 implicit zero bytes: truncated stream */
    int corrupt;  /* a value no encoder writes (Exp-Golomb prefix too long, ...) */
} sv_rc_dec;

/* Starts decoding buf[0..n-1]; never reads outside it. */
void sv_rc_dec_init(sv_rc_dec *d, const uint8_t *buf, size_t n);

/* The scaled value of the next symbol of a table of total 2^total_bits: a number in
 * [0, total) to look up; follow with sv_rc_decode_update for the symbol it falls in. */
uint32_t sv_rc_decode_freq(sv_rc_dec *d, int total_bits);

/* Removes the symbol [cum, cum + freq) found from sv_rc_decode_freq's value. */
void sv_rc_decode_update(sv_rc_dec *d, uint32_t cum, uint32_t freq, int total_bits);

/* Decodes a symbol of the table of sv_rc_encode_cdf (binary search). */
int sv_rc_decode_cdf(sv_rc_dec *d, const uint16_t *cdf, int nsym, int total_bits);

/* Decodes one bit coded with P(1) = p1 / 65536. */
int sv_rc_decode_bit_p(sv_rc_dec *d, uint32_t p1);

/* Decodes one bit with an adaptive model and updates the model. */
int sv_rc_decode_bit(sv_rc_dec *d, sv_rc_bitmodel *m);

/* Decodes nbits (0..32) equiprobable bits. */
uint32_t sv_rc_decode_bypass(sv_rc_dec *d, int nbits);

/* Decodes a k-th order Exp-Golomb code. A prefix longer than any uint32 needs, or a
 * value past UINT32_MAX, sets corrupt and returns 0 (so hostile input cannot loop). */
uint32_t sv_rc_decode_expgolomb(sv_rc_dec *d, int k);

/* Non-zero once the decoder has seen a truncated or impossible stream. */
static inline int sv_rc_dec_failed(const sv_rc_dec *d) { return d->overrun || d->corrupt; }

#endif
