#include "latent_coder.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "entropy_model.h"
#include "error.h"
#include "rangecoder.h"
#include "sparse.h"

static int has_tables(const sv_snc_model *m)
{
    return m->ncdf > 0 && m->cdf ? 0 : sv_fail("the model has no CDF tables (not exported for coding)");
}

/* ---- the static tables (versions 1, 2) ---- */

static int static_encode(const sv_snc_model *m, const int32_t *sym, size_t n, uint8_t **out, size_t *out_n)
{
    int w = m->arch.width, ns = m->ncdf;
    sv_rc_enc e;
    sv_rc_enc_init(&e);
    for (size_t i = 0; i < n; i++)
        for (int c = 0; c < w; c++) {
            const uint16_t *t = m->cdf + (size_t)c * (size_t)(ns + 1);
            int32_t v = sym[i * (size_t)w + (size_t)c];
            if (v < -SV_LATENT_MAX || v > SV_LATENT_MAX) {
                sv_rc_enc_free(&e);
                return sv_fail("latent value %d out of range", (int)v);
            }
            int k = v - m->cdf_min;
            if (k >= 0 && k < ns && t[k + 1] > t[k]) {
                sv_rc_encode(&e, t[k], (uint32_t)(t[k + 1] - t[k]), SV_CDF_BITS);
            } else {
                sv_rc_encode(&e, t[ns], (1u << SV_CDF_BITS) - t[ns], SV_CDF_BITS);
                sv_rc_encode_expgolomb(&e, v >= 0 ? 2u * (uint32_t)v : 2u * (uint32_t)-v - 1u, 0);
            }
        }
    return sv_rc_enc_finish(&e, out, out_n);
}

static int static_decode(const sv_snc_model *m, const uint8_t *buf, size_t len, size_t n, int32_t *sym)
{
    int w = m->arch.width, ns = m->ncdf;
    sv_rc_dec d;
    sv_rc_dec_init(&d, buf, len);
    for (size_t i = 0; i < n; i++) {
        for (int c = 0; c < w; c++) {
            const uint16_t *t = m->cdf + (size_t)c * (size_t)(ns + 1);
            uint32_t f = sv_rc_decode_freq(&d, SV_CDF_BITS);
            int32_t v;
            if (f >= t[ns]) { /* escape */
                sv_rc_decode_update(&d, t[ns], (1u << SV_CDF_BITS) - t[ns], SV_CDF_BITS);
                uint32_t z = sv_rc_decode_expgolomb(&d, 0);
                if (z > 2u * SV_LATENT_MAX) return sv_fail("latent stream: value out of range (corrupt)");
                v = (z & 1) ? -(int32_t)((z + 1) / 2) : (int32_t)(z / 2);
            } else { /* the last k with t[k] <= f; t[k + 1] > f so the symbol is not empty */
                int lo = 0, hi = ns - 1;
                while (lo < hi) {
                    int mid = (lo + hi + 1) / 2;
                    if (t[mid] <= f) lo = mid;
                    else hi = mid - 1;
                }
                sv_rc_decode_update(&d, t[lo], (uint32_t)(t[lo + 1] - t[lo]), SV_CDF_BITS);
                v = m->cdf_min + lo;
            }
            sym[i * (size_t)w + (size_t)c] = v;
        }
        if (sv_rc_dec_failed(&d)) return sv_fail("latent stream truncated or corrupt");
    }
    return 0;
}

static double static_min_bits(const sv_snc_model *m)
{
    double bits = 0.0;
    for (int c = 0; c < m->arch.width; c++) {
        const uint16_t *t = m->cdf + (size_t)c * (size_t)(m->ncdf + 1);
        uint32_t best = (1u << SV_CDF_BITS) - t[m->ncdf];
        for (int k = 0; k < m->ncdf; k++)
            if ((uint32_t)(t[k + 1] - t[k]) > best) best = t[k + 1] - t[k];
        bits += SV_CDF_BITS - log2((double)best);
    }
    return bits;
}

/* ---- the context coding (version 3) ---- */

#define NB 13           /* causal neighbours: the half of the 26-neighbourhood before a voxel */
#define FACE_WEIGHT 16  /* in the neighbours' mean, the face neighbours weigh more */
#define NNEAR 4         /* classes of the 13 neighbours' mean magnitude (0, < 1/4, more; none) */
#define NFACE 5         /* classes of one face neighbour's magnitude: none, 0, 1, 2-3, >= 4 */
#define NFACES (NFACE * NFACE * NFACE)
#define NSELF 4         /* classes of the mean magnitude of this voxel's channels coded so far */
#define NSIGN 27        /* the signs of the 3 face neighbours (none counts as 0) */
#define EXP_BITS 15     /* the remainder's length prefix: SV_LATENT_MAX < 2^15 */
/* Fast adaptation wins by far (one estimate moves halfway to each bit): flat parts of a
 * surface repeat the same latents exactly, so a context's bits come in long runs. */
#define FAST_SHIFT 1
#define SLOW_SHIFT 5

/* Inter-frame coding (a reference frame given): each channel of a voxel the reference has
 * first says whether it equals the reference's value there. Its contexts: the reference
 * value's magnitude class, how many channels of this voxel already differed, and how many
 * of the face neighbours' values in this channel differed from theirs. */
#define NREFMAG 4 /* |reference value|: 0, 1, 2-3, >= 4 */
#define NMISS 3   /* channels of this voxel that differed so far: 0, 1, more */
#define NEQNB 4   /* face neighbours differing in this channel: 0, 1, more; 3: none has a reference */
/* A value that differs from its nonzero reference value is most often one step from it
 * (on three homer sequences at K = 128: 47-63% where |rv| >= 2), which the plain
 * magnitude code, blind to the reference, spends several bits on (.sirs version 4). */
#define NDCLASS 3     /* |reference value|: 1, 2-3, >= 4 */
#define DELTA_UNARY 4 /* unary flags of | |v| - |rv| | before its Exp-Golomb remainder */

typedef struct chan_models {
    sv_rc_bitmodel zero[NSELF][NFACES][NNEAR], gt[NSELF][NFACES][NNEAR][SV_LATENT_UNARY];
    sv_rc_bitmodel sign[NSIGN], exp[EXP_BITS];
    sv_rc_bitmodel same[NREFMAG][NMISS][NEQNB]; /* inter-frame: "equals the reference" (not 0) */
    sv_rc_bitmodel zero_ref0[NSELF][NFACES][NNEAR]; /* inter-frame: the zero flag where the reference is 0 */
    sv_rc_bitmodel zero_refx[NDCLASS][NSELF][NFACES][NNEAR]; /* inter-frame: where it is not 0 and not the value */
    /* inter-frame, .sirs version 4: a nonzero value v that differs from a nonzero reference
     * value rv, as its sign against rv's and, same sign, |v| - |rv| (by |rv|'s class) */
    sv_rc_bitmodel dsign[NDCLASS], dup[NDCLASS], dgt[NDCLASS][DELTA_UNARY], dexp[EXP_BITS];
} chan_models;

/* A voxel equal in every channel to a face neighbour is sent as a copy of it: flat parts
 * of a surface repeat their latents exactly. Context: what the Z and Y neighbours were. */
#define NCOPYSTATE 6 /* 0: coded, 1-3: copied from Z, Y, X, 4: no such neighbour, 5: copied from the reference */
#define STATE_NONE 4
#define STATE_REF 5

typedef struct ctx_coder { /* one side: e to encode, d to decode, neither to measure */
    sv_rc_enc *e;
    sv_rc_dec *d;
    chan_models *ch; /* [width] */
    sv_rc_bitmodel copy[3][NCOPYSTATE][NCOPYSTATE]; /* [neighbour Z, Y, X][Z's state][Y's state] */
    uint8_t *state;  /* [n] each voxel's copy state */
    /* inter-frame coding: the reference frame (NULL: none), the "voxel equals the
     * reference" models, and per symbol 0 (no reference there), 1 (equal to it), 2 (not) */
    const sv_latent_frame *ref;
    sv_rc_bitmodel refcopy[NCOPYSTATE][NCOPYSTATE]; /* [Z's state][Y's state] */
    uint8_t *same;   /* [n][width] */
    int bad;         /* the decoder met a magnitude no encoder writes */
    /* measuring (sv_latent_costs): the bits the flags cost so far; while probing, the
     * models are read and not moved (what another value would have cost) */
    const float *cost1; /* [SV_RC_PROB_ONE >> COST_SHIFT] -log2 P(1) */
    double bits;
    int probing;
    float *up, *down;   /* [n][width] the measured marginal costs, or NULL */
} ctx_coder;

#define COST_SHIFT 4 /* the cost table's resolution: 4096 steps of probability */

/* -log2 of the probability the model gives to bit, p1 = P(1) in 16-bit units. */
static double bit_cost(const ctx_coder *cc, uint32_t p1, int bit)
{
    return cc->cost1[(bit ? p1 : SV_RC_PROB_ONE - p1) >> COST_SHIFT];
}

static uint16_t prob_of(uint64_t num, uint64_t den)
{
    uint64_t p = den ? (num << 16) / den : 1u << 15;
    return (uint16_t)(p < 64 ? 64 : p > 65472 ? 65472 : p);
}

static void model_start(sv_rc_bitmodel *b, uint16_t p)
{
    b->fast = b->slow = p, b->n = 0;
}

/* The zero and magnitude models of channel c start where the static table puts them
 * (integers only; with no update counted, the first bit moves them halfway). */
static void channel_start(const sv_snc_model *m, int c, chan_models *cm)
{
    const uint16_t *t = m->cdf + (size_t)c * (size_t)(m->ncdf + 1);
    uint64_t mass[SV_LATENT_UNARY + 2] = {0}, tot = 0;
    for (int k = 0; k < m->ncdf; k++) {
        int a = abs(m->cdf_min + k);
        mass[a > SV_LATENT_UNARY + 1 ? SV_LATENT_UNARY + 1 : a] += (uint64_t)(t[k + 1] - t[k]);
        tot += (uint64_t)(t[k + 1] - t[k]);
    }
    uint16_t pz = prob_of(tot - mass[0], tot), pg[SV_LATENT_UNARY];
    uint64_t rem = tot - mass[0];
    for (int k = 1; k <= SV_LATENT_UNARY; k++) pg[k - 1] = prob_of(rem - mass[k], rem), rem -= mass[k];
    for (int s = 0; s < NSELF; s++)
        for (int f = 0; f < NFACES; f++)
            for (int q = 0; q < NNEAR; q++) {
                model_start(&cm->zero[s][f][q], pz);
                model_start(&cm->zero_ref0[s][f][q], pz);
                for (int a = 0; a < NDCLASS; a++) model_start(&cm->zero_refx[a][s][f][q], pz);
                for (int k = 0; k < SV_LATENT_UNARY; k++) model_start(&cm->gt[s][f][q][k], pg[k]);
            }
    for (int k = 0; k < NSIGN; k++) sv_rc_bitmodel_init(&cm->sign[k]);
    for (int k = 0; k < EXP_BITS; k++) sv_rc_bitmodel_init(&cm->exp[k]);
    for (int a = 0; a < NREFMAG; a++)
        for (int b = 0; b < NMISS; b++)
            for (int q = 0; q < NEQNB; q++) sv_rc_bitmodel_init(&cm->same[a][b][q]);
    for (int a = 0; a < NDCLASS; a++) {
        sv_rc_bitmodel_init(&cm->dsign[a]), sv_rc_bitmodel_init(&cm->dup[a]);
        for (int k = 0; k < DELTA_UNARY; k++) sv_rc_bitmodel_init(&cm->dgt[a][k]);
    }
    for (int k = 0; k < EXP_BITS; k++) sv_rc_bitmodel_init(&cm->dexp[k]);
}

static int flag(ctx_coder *cc, sv_rc_bitmodel *b, int bit)
{
    uint32_t p = sv_rc_bitmodel_p(b);
    if (cc->e) sv_rc_encode_bit_p(cc->e, p, bit);
    else if (cc->d) bit = sv_rc_decode_bit_p(cc->d, p);
    else {
        cc->bits += bit_cost(cc, p, bit);
        if (cc->probing) return bit;
    }
    sv_rc_bitmodel_adapt(b, bit, FAST_SHIFT, SLOW_SHIFT);
    return bit;
}

typedef struct sym_ctx {
    int self, face, near, sgn;
} sym_ctx;

/* The class of a nonzero reference value rv for the difference coding: |rv| 1, 2-3, >= 4. */
static int difference_class(int32_t rv)
{
    int32_t a = rv < 0 ? -rv : rv;
    return a == 1 ? 0 : a < 4 ? 1 : 2;
}

/* z >= 1 as an Exp-Golomb code: its length by flags with models exp[EXP_BITS], the bits
 * below its leading one in bypass. Returns z (decoded: up to 2^(EXP_BITS + 1) - 1). */
static uint32_t code_exp_golomb(ctx_coder *cc, sv_rc_bitmodel *exp, uint32_t z)
{
    int len = 0;
    while (len < EXP_BITS && flag(cc, &exp[len], (z >> (len + 1)) != 0)) len++;
    if (!cc->d) {
        if (cc->e) sv_rc_encode_bypass(cc->e, z, len);
        else cc->bits += len;
        return z;
    }
    return (1u << len) | sv_rc_decode_bypass(cc->d, len);
}

/* A magnitude known to be at least 1: unary flags in the voxel's context, then the rest
 * as an Exp-Golomb code whose length prefix has adaptive models. Returns it (decoded; 0
 * and cc->bad for one no encoder writes). */
static int32_t code_magnitude(ctx_coder *cc, chan_models *cm, int self, int face, int near, int32_t mag)
{
    int k = 1;
    while (k <= SV_LATENT_UNARY && flag(cc, &cm->gt[self][face][near][k - 1], mag > k)) k++;
    if (k <= SV_LATENT_UNARY) return k;
    uint32_t z = code_exp_golomb(cc, cm->exp, cc->d ? 0 : (uint32_t)(mag - SV_LATENT_UNARY));
    if (z > (uint32_t)(SV_LATENT_MAX - SV_LATENT_UNARY)) {
        cc->bad = 1;
        return 0;
    }
    return SV_LATENT_UNARY + (int32_t)z;
}

/* Codes or measures v (encoder, measurer) or returns the decoded value (decoder; v is
 * ignored): one binarisation for every side; zero: the model of its zero flag. */
static int32_t code_symbol_from(ctx_coder *cc, chan_models *cm, sv_rc_bitmodel *zero, int self, int face, int near,
                                int sgn, int32_t v)
{
    int32_t mag = v < 0 ? -v : v;
    if (!flag(cc, zero, mag != 0)) return 0;
    int neg = flag(cc, &cm->sign[sgn], v < 0);
    mag = code_magnitude(cc, cm, self, face, near, mag);
    return neg ? -mag : mag;
}

/* Inter-frame (.sirs version 4): v, nonzero and not rv (nonzero), as whether its sign is
 * rv's, then (the same sign) |v| - |rv| as up or down and its size (unary, then
 * Exp-Golomb), or (the other sign) |v| by the magnitude code. Returns v (decoded). */
static int32_t code_difference(ctx_coder *cc, chan_models *cm, sym_ctx x, int32_t rv, int32_t v)
{
    int32_t ar = rv < 0 ? -rv : rv, a = v < 0 ? -v : v, sg = rv < 0 ? -1 : 1;
    int q = difference_class(rv);
    if (!flag(cc, &cm->dsign[q], (v < 0) == (rv < 0)))
        return -sg * code_magnitude(cc, cm, x.self, x.face, x.near, a);
    int up = ar == 1 || flag(cc, &cm->dup[q], a > ar); /* |v| >= 1 */
    uint32_t d = cc->d ? 0 : (uint32_t)(up ? a - ar : ar - a), k = 1; /* >= 1 */
    while (k <= DELTA_UNARY && flag(cc, &cm->dgt[q][k - 1], d > k)) k++;
    d = k <= DELTA_UNARY ? k : DELTA_UNARY + code_exp_golomb(cc, cm->dexp, d - DELTA_UNARY);
    if (up ? d > (uint32_t)(SV_LATENT_MAX - ar) : d >= (uint32_t)ar) { /* only a decoder meets one */
        cc->bad = 1;
        return 0;
    }
    return sg * (up ? ar + (int32_t)d : ar - (int32_t)d);
}

static int32_t code_symbol(ctx_coder *cc, chan_models *cm, int self, int face, int near, int sgn, int32_t v)
{
    return code_symbol_from(cc, cm, &cm->zero[self][face][near], self, face, near, sgn, v);
}

/* Voxel i's causal neighbours (index, or -1), found among the voxels before it, in the
 * order dx, dy, dz = -1..1 each; the face neighbours (-1,0,0), (0,-1,0), (0,0,-1) are 4, 10, 12. */
#define FACE_X 4
#define FACE_Y 10
#define FACE_Z 12
static void causal_neighbours(const int32_t *coords, size_t i, long nb[NB], int wt[NB])
{
    const int32_t *p = coords + 3 * i;
    int k = 0;
    for (int dx = -1; dx <= 0; dx++)
        for (int dy = -1; dy <= 1; dy++)
            for (int dz = -1; dz <= 1; dz++) {
                if (dx == 0 && (dy > 0 || (dy == 0 && dz >= 0))) continue; /* not yet coded */
                int32_t key[3] = {p[0] + dx, p[1] + dy, p[2] + dz};
                size_t lo = 0, hi = i;
                nb[k] = -1;
                while (lo < hi) {
                    size_t mid = lo + (hi - lo) / 2;
                    int c = sv_coord_cmp(coords + 3 * mid, key);
                    if (c == 0) {
                        nb[k] = (long)mid;
                        break;
                    }
                    if (c < 0) lo = mid + 1;
                    else hi = mid;
                }
                wt[k++] = abs(dx) + abs(dy) + abs(dz) == 1 ? FACE_WEIGHT : 1;
            }
}

/* The class of one face neighbour's magnitude (k: its index in causal_neighbours). */
static int face_class(const int32_t *sym, const long nb[NB], int k, int w, int c)
{
    if (nb[k] < 0) return 0;
    int32_t v = sym[(size_t)nb[k] * (size_t)w + (size_t)c];
    int32_t a = v < 0 ? -v : v;
    return a == 0 ? 1 : a == 1 ? 2 : a < 4 ? 3 : 4;
}

static int sign_class(const int32_t *sym, const long nb[NB], int k, int w, int c)
{
    if (nb[k] < 0) return 1;
    int32_t v = sym[(size_t)nb[k] * (size_t)w + (size_t)c];
    return v < 0 ? 0 : v > 0 ? 2 : 1;
}

/* One bit with model b on whichever side cc is (measured at the usual rates). */
static int plain_flag(ctx_coder *cc, sv_rc_bitmodel *b, int bit)
{
    if (cc->e) sv_rc_encode_bit(cc->e, b, bit);
    else if (cc->d) bit = sv_rc_decode_bit(cc->d, b);
    else {
        cc->bits += bit_cost(cc, sv_rc_bitmodel_p(b), bit);
        sv_rc_bitmodel_update(b, bit);
    }
    return bit;
}

/* The copy flags of voxel i: for the Z, Y, X face neighbours present (one whose values
 * equal an earlier one's is not offered again), "voxel i equals it" until one says yes.
 * Returns 1 when i was a copy (the decoder has filled it in; a measurer gets in *broken
 * what answering no to that flag would have cost more). */
static int copy_step(ctx_coder *cc, const int32_t *sym_in, int32_t *sym_out, const long nb[NB], int w, size_t i,
                     double *broken)
{
    const int32_t *sym = cc->d ? sym_out : sym_in;
    static const int face[3] = {FACE_Z, FACE_Y, FACE_X};
    size_t row = (size_t)w * sizeof *sym;
    int sz = nb[FACE_Z] >= 0 ? cc->state[nb[FACE_Z]] : STATE_NONE;
    int sy = nb[FACE_Y] >= 0 ? cc->state[nb[FACE_Y]] : STATE_NONE;
    cc->state[i] = 0;
    for (int q = 0; q < 3; q++) {
        long j = nb[face[q]];
        if (j < 0) continue;
        int offered = 0;
        for (int r = 0; r < q; r++)
            offered |= nb[face[r]] >= 0 && !memcmp(sym + (size_t)nb[face[r]] * (size_t)w, sym + (size_t)j * (size_t)w, row);
        if (offered) continue;
        int same = cc->d ? 0 : !memcmp(sym + i * (size_t)w, sym + (size_t)j * (size_t)w, row);
        sv_rc_bitmodel *b = &cc->copy[q][sz][sy];
        if (!cc->e && !cc->d && same) { /* what no would have cost more, before the model moves */
            uint32_t p = sv_rc_bitmodel_p(b);
            *broken = bit_cost(cc, p, 0) - bit_cost(cc, p, 1);
        }
        same = plain_flag(cc, b, same); /* rare outside flat parts: the usual rates */
        if (same) {
            if (cc->d) memcpy(sym_out + i * (size_t)w, sym_out + (size_t)j * (size_t)w, row);
            cc->state[i] = (uint8_t)(q + 1);
            return 1;
        }
    }
    return 0;
}

/* The contexts of channel c of a voxel (coded: the sum of |v| over its channels before c). */
static sym_ctx channel_context(const int32_t *sym, const long nb[NB], const int wt[NB], int w, int c, int64_t coded)
{
    int64_t asum = 0, wsum = 0;
    for (int k = 0; k < NB; k++)
        if (nb[k] >= 0) {
            int32_t v = sym[(size_t)nb[k] * (size_t)w + (size_t)c];
            asum += wt[k] * (int64_t)(v < 0 ? -v : v), wsum += wt[k];
        }
    int64_t qn = wsum ? 16 * asum / wsum : 0, qs = c ? 16 * coded / c : 0;
    sym_ctx x;
    x.near = !wsum ? NNEAR - 1 : qn == 0 ? 0 : qn < 4 ? 1 : 2;
    x.self = qs == 0 ? 0 : qs < 8 ? 1 : qs < 24 ? 2 : 3;
    x.face = (face_class(sym, nb, FACE_Z, w, c) * NFACE + face_class(sym, nb, FACE_Y, w, c)) * NFACE +
             face_class(sym, nb, FACE_X, w, c);
    x.sgn = (sign_class(sym, nb, FACE_X, w, c) * 3 + sign_class(sym, nb, FACE_Y, w, c)) * 3 +
            sign_class(sym, nb, FACE_Z, w, c);
    return x;
}

/* What v would cost in channel model cm and context x, the models left as they are. */
static double probe(ctx_coder *cc, chan_models *cm, sym_ctx x, int32_t v)
{
    double before = cc->bits;
    cc->probing = 1;
    code_symbol(cc, cm, x.self, x.face, x.near, x.sgn, v);
    cc->probing = 0;
    double bits = cc->bits - before;
    cc->bits = before;
    return bits;
}

#define COST_OUT_OF_RANGE 64.0f /* a marginal cost where the value cannot move */

/* What v + 1 and v - 1 would cost there (-1: beyond the range), before v is coded. */
typedef struct moves {
    double up, down;
} moves;

static moves probe_moves(ctx_coder *cc, chan_models *cm, sym_ctx x, int32_t v)
{
    moves mv = {v < SV_LATENT_MAX ? probe(cc, cm, x, v + 1) : -1.0, v > -SV_LATENT_MAX ? probe(cc, cm, x, v - 1) : -1.0};
    return mv;
}

/* The measurer's marginal costs of symbol at, whose value costs base. */
static void set_marginals(ctx_coder *cc, size_t at, moves mv, double base)
{
    cc->up[at] = mv.up < 0 ? COST_OUT_OF_RANGE : (float)(mv.up - base);
    cc->down[at] = mv.down < 0 ? COST_OUT_OF_RANGE : (float)(mv.down - base);
}

/* A measurer's voxel i sent as a copy: moving any channel would send it in full (what
 * that costs, its channels probed in their contexts) and answer no to its copy flag. */
static void measure_copied(ctx_coder *cc, const int32_t *sym, const long nb[NB], const int wt[NB], int w, size_t i,
                           double broken)
{
    double full = 0.0;
    int64_t coded = 0;
    for (int c = 0; c < w; c++) {
        size_t at = i * (size_t)w + (size_t)c;
        int32_t v = sym[at];
        sym_ctx x = channel_context(sym, nb, wt, w, c, coded);
        double base = probe(cc, &cc->ch[c], x, v);
        set_marginals(cc, at, probe_moves(cc, &cc->ch[c], x, v), base);
        full += base, coded += v < 0 ? -(int64_t)v : v;
    }
    for (int c = 0; c < w; c++) {
        size_t at = i * (size_t)w + (size_t)c;
        cc->up[at] += (float)(full + broken), cc->down[at] += (float)(full + broken);
    }
}

/* The reference's voxel at voxel i's position (-1: none); *j walks the reference, both
 * being in canonical order. */
static long ref_voxel(const sv_latent_frame *ref, const int32_t *p, size_t *j)
{
    while (*j < ref->n && sv_coord_cmp(ref->coords + 3 * *j, p) < 0) (*j)++;
    return *j < ref->n && !sv_coord_cmp(ref->coords + 3 * *j, p) ? (long)*j : -1;
}

/* Inter-frame: the flag "voxel i equals the reference's voxel r in every channel". Returns
 * 1 when it did (the decoder has filled it in). */
static int ref_copy_step(ctx_coder *cc, const int32_t *sym_in, int32_t *sym_out, const long nb[NB], int w, size_t i,
                         long r)
{
    const int32_t *rv = cc->ref->sym + (size_t)r * (size_t)w;
    size_t row = (size_t)w * sizeof *rv;
    int sz = nb[FACE_Z] >= 0 ? cc->state[nb[FACE_Z]] : STATE_NONE;
    int sy = nb[FACE_Y] >= 0 ? cc->state[nb[FACE_Y]] : STATE_NONE;
    int same = cc->d ? 0 : !memcmp(sym_in + i * (size_t)w, rv, row);
    same = plain_flag(cc, &cc->refcopy[sz][sy], same);
    if (!same) return 0;
    if (cc->d) memcpy(sym_out + i * (size_t)w, rv, row);
    cc->state[i] = STATE_REF;
    return 1;
}

/* Inter-frame: the context of "channel c equals the reference value rv" (miss: the
 * channels of this voxel that differed so far). */
static sv_rc_bitmodel *same_model(const ctx_coder *cc, chan_models *cm, const long nb[NB], int w, int c, int32_t rv,
                                  int miss)
{
    static const int face[3] = {FACE_Z, FACE_Y, FACE_X};
    int32_t a = rv < 0 ? -rv : rv;
    int differ = 0, known = 0;
    for (int q = 0; q < 3; q++) {
        if (nb[face[q]] < 0) continue;
        uint8_t st = cc->same[(size_t)nb[face[q]] * (size_t)w + (size_t)c];
        known += st != 0, differ += st == 2;
    }
    int qa = a == 0 ? 0 : a == 1 ? 1 : a < 4 ? 2 : 3;
    int qn = !known ? 3 : differ > 2 ? 2 : differ;
    return &cm->same[qa][miss > 2 ? 2 : miss][qn];
}

/* Records voxel i's "equals the reference" states (r: the reference's voxel or -1). */
static void mark_same(ctx_coder *cc, const int32_t *sym, int w, size_t i, long r)
{
    for (int c = 0; c < w; c++)
        cc->same[i * (size_t)w + (size_t)c] =
            r < 0 ? 0 : sym[i * (size_t)w + (size_t)c] == cc->ref->sym[(size_t)r * (size_t)w + (size_t)c] ? 1 : 2;
}

/* Codes sym_in (encoder), measures it (neither e nor d) or decodes into sym_out (decoder). */
static int context_code(const sv_snc_model *m, ctx_coder *cc, const int32_t *coords, const int32_t *sym_in,
                        int32_t *sym_out, size_t n)
{
    const int32_t *sym = cc->d ? sym_out : sym_in; /* the values coded so far */
    int w = m->arch.width;
    cc->ch = malloc((size_t)w * sizeof *cc->ch);
    if (!cc->ch) return sv_fail("out of memory");
    for (int c = 0; c < w; c++) channel_start(m, c, &cc->ch[c]);
    for (int q = 0; q < 3; q++)
        for (int a = 0; a < NCOPYSTATE; a++)
            for (int b = 0; b < NCOPYSTATE; b++) sv_rc_bitmodel_init(&cc->copy[q][a][b]);
    cc->state = malloc(n ? n : 1);
    cc->same = cc->ref ? malloc(n ? n * (size_t)w : 1) : NULL;
    if (!cc->state || (cc->ref && !cc->same)) {
        free(cc->ch), free(cc->state), free(cc->same);
        return sv_fail("out of memory");
    }
    for (int a = 0; a < NCOPYSTATE; a++)
        for (int b = 0; b < NCOPYSTATE; b++) sv_rc_bitmodel_init(&cc->refcopy[a][b]);
    long nb[NB];
    int wt[NB];
    size_t rj = 0; /* the reference's walk */
    int rc = 0;
    for (size_t i = 0; i < n && !cc->bad; i++) {
        causal_neighbours(coords, i, nb, wt);
        long r = cc->ref ? ref_voxel(cc->ref, coords + 3 * i, &rj) : -1;
        if (r >= 0 && ref_copy_step(cc, sym_in, sym_out, nb, w, i, r)) {
            mark_same(cc, sym, w, i, r);
            continue;
        }
        double broken = 0.0;
        if (copy_step(cc, sym_in, sym_out, nb, w, i, &broken)) {
            if (cc->up) measure_copied(cc, sym, nb, wt, w, i, broken);
            if (cc->ref) mark_same(cc, sym, w, i, r);
            continue;
        }
        int64_t coded = 0; /* sum of |v| over this voxel's channels so far */
        int miss = 0;      /* inter-frame: channels that differed from the reference so far */
        for (int c = 0; c < w; c++) {
            sym_ctx x = channel_context(sym, nb, wt, w, c, coded);
            size_t at = i * (size_t)w + (size_t)c;
            int32_t v = cc->d ? 0 : sym_in[at];
            if (v < -SV_LATENT_MAX || v > SV_LATENT_MAX) {
                rc = sv_fail("latent value %d out of range", (int)v);
                goto done;
            }
            sv_rc_bitmodel *zero = &cc->ch[c].zero[x.self][x.face][x.near];
            int32_t rv_differs = 0; /* the reference value that v is known to differ from (difference coding) */
            if (r >= 0) { /* a reference value 0 gives the zero flag models of its own, any other its flag
                           * and, when that says no, other zero flag models again */
                int32_t rv = cc->ref->sym[(size_t)r * (size_t)w + (size_t)c];
                if (rv == 0) zero = &cc->ch[c].zero_ref0[x.self][x.face][x.near];
                else if (plain_flag(cc, same_model(cc, &cc->ch[c], nb, w, c, rv, miss), v == rv)) {
                    if (cc->d) sym_out[at] = rv;
                    coded += rv < 0 ? -(int64_t)rv : rv;
                    continue;
                } else {
                    miss++;
                    zero = &cc->ch[c].zero_refx[difference_class(cc->ref->version3 ? 1 : rv)][x.self][x.face][x.near];
                    if (!cc->ref->version3) rv_differs = rv;
                }
            }
            moves mv = cc->up ? probe_moves(cc, &cc->ch[c], x, v) : (moves){0, 0};
            double before = cc->bits; /* the value's own cost is what coding it adds */
            if (rv_differs) /* not rv: its zero flag, then its difference from rv */
                v = flag(cc, zero, v != 0) ? code_difference(cc, &cc->ch[c], x, rv_differs, v) : 0;
            else
                v = code_symbol_from(cc, &cc->ch[c], zero, x.self, x.face, x.near, x.sgn, v);
            if (cc->up) set_marginals(cc, at, mv, cc->bits - before);
            if (cc->d) sym_out[at] = v;
            if (r >= 0 && cc->ref->sym[(size_t)r * (size_t)w + (size_t)c] == 0) miss += v != 0;
            coded += v < 0 ? -(int64_t)v : v;
        }
        if (cc->ref) mark_same(cc, sym, w, i, r);
        if (cc->d && sv_rc_dec_failed(cc->d)) break;
    }
    if (cc->d && (cc->bad || sv_rc_dec_failed(cc->d))) rc = sv_fail("latent stream truncated or corrupt");
done:
    free(cc->ch), free(cc->state), free(cc->same);
    return rc;
}

/* ---- either ---- */

void sv_latent_frame_free(sv_latent_frame *f)
{
    free(f->coords), free(f->sym);
    memset(f, 0, sizeof *f);
}

static int check_ref(const sv_snc_model *m, const sv_latent_frame *ref)
{
    if (has_tables(m)) return -1;
    if (ref && ref->n && (!ref->coords || !ref->sym)) return sv_fail("latent coding: a reference frame without latents");
    /* the coder negates and steps from reference values: a caller's own reference must be in range */
    const size_t count = ref ? ref->n * (size_t)m->arch.width : 0;
    for (size_t i = 0; i < count; i++)
        if (ref->sym[i] < -SV_LATENT_MAX || ref->sym[i] > SV_LATENT_MAX)
            return sv_fail("latent coding: a reference value %d out of range", (int)ref->sym[i]);
    return 0;
}

int sv_latent_encode_ref(const sv_snc_model *m, const sv_latent_frame *ref, const int32_t *coords, const int32_t *sym,
                         size_t n, uint8_t **out, size_t *out_n)
{
    *out = NULL, *out_n = 0;
    if (check_ref(m, ref)) return -1;
    sv_rc_enc e;
    sv_rc_enc_init(&e);
    ctx_coder cc = {.e = &e, .ref = ref};
    if (context_code(m, &cc, coords, sym, NULL, n)) {
        sv_rc_enc_free(&e);
        return -1;
    }
    return sv_rc_enc_finish(&e, out, out_n);
}

int sv_latent_decode_ref(const sv_snc_model *m, const sv_latent_frame *ref, const int32_t *coords, const uint8_t *buf,
                         size_t len, size_t n, int32_t *sym)
{
    if (check_ref(m, ref)) return -1;
    sv_rc_dec d;
    sv_rc_dec_init(&d, buf, len);
    ctx_coder cc = {.d = &d, .ref = ref};
    return context_code(m, &cc, coords, NULL, sym, n);
}

int sv_latent_encode(const sv_snc_model *m, sv_latent_coding how, const int32_t *coords,
                     const int32_t *sym, size_t n, uint8_t **out, size_t *out_n)
{
    *out = NULL, *out_n = 0;
    if (has_tables(m)) return -1;
    if (how == SV_LATENT_STATIC) return static_encode(m, sym, n, out, out_n);
    return sv_latent_encode_ref(m, NULL, coords, sym, n, out, out_n);
}

int sv_latent_decode(const sv_snc_model *m, sv_latent_coding how, const int32_t *coords,
                     const uint8_t *buf, size_t len, size_t n, int32_t *sym)
{
    if (has_tables(m)) return -1;
    if (how == SV_LATENT_STATIC) return static_decode(m, buf, len, n, sym);
    return sv_latent_decode_ref(m, NULL, coords, buf, len, n, sym);
}

/* The measurer over sym (with a reference frame, or up and down: not both). */
static int measure(const sv_snc_model *m, const sv_latent_frame *ref, const int32_t *coords, const int32_t *sym,
                   size_t n, double *bits, float *up, float *down)
{
    *bits = 0.0;
    if (check_ref(m, ref)) return -1;
    if (ref && (up || down)) return sv_fail("latent coding: marginal costs of an inter-frame coding are not measured");
    float *cost1 = malloc((SV_RC_PROB_ONE >> COST_SHIFT) * sizeof *cost1);
    if (!cost1) return sv_fail("out of memory");
    /* each entry the cost of the middle of its probability step */
    for (uint32_t k = 0; k < SV_RC_PROB_ONE >> COST_SHIFT; k++)
        cost1[k] = (float)-log2(((double)(k << COST_SHIFT) + (1u << (COST_SHIFT - 1))) / SV_RC_PROB_ONE);
    ctx_coder cc = {.cost1 = cost1, .up = up && down ? up : NULL, .down = up && down ? down : NULL, .ref = ref};
    int rc = context_code(m, &cc, coords, sym, NULL, n);
    free(cost1);
    *bits = cc.bits;
    return rc;
}

int sv_latent_costs(const sv_snc_model *m, const int32_t *coords, const int32_t *sym, size_t n, double *bits,
                    float *up, float *down)
{
    return measure(m, NULL, coords, sym, n, bits, up, down);
}

int sv_latent_bits_ref(const sv_snc_model *m, const sv_latent_frame *ref, const int32_t *coords, const int32_t *sym,
                       size_t n, double *bits)
{
    return measure(m, ref, coords, sym, n, bits, NULL, NULL);
}

double sv_latent_min_bits(const sv_snc_model *m, sv_latent_coding how)
{
    if (m->ncdf <= 0 || !m->cdf) return 0.0;
    if (how == SV_LATENT_STATIC) return static_min_bits(m);
    /* a voxel copied from a neighbour (or, predicted, from the reference) is one flag, whose
     * probability is at most 1 - 32/65536 */
    return -log2(1.0 - 32.0 / SV_RC_PROB_ONE);
}
