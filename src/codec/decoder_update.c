/* Decoder updates (decoder_update.h). The image: "SNCU", the value count (u32), the range
 * coded stream, a CRC-32 of everything before it. Each value: a zero flag (context: weight
 * or bias, and whether the previous value was zero: fitted changes come in runs), then a
 * sign and a "larger than one" flag (adaptive), then magnitude - 2 as Exp-Golomb. */
#include "decoder_update.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "bytes.h"
#include "checksum.h"
#include "error.h"
#include "rangecoder.h"

#define HEAD 8u

/* The adaptive models, indexed by kind (0 weight, 1 bias); zero also by whether the
 * previous value of that kind was zero. */
typedef struct update_models {
    sv_rc_bitmodel zero[2][2], sign[2], big[2];
    int prev_zero[2];
} update_models;

static void models_init(update_models *u)
{
    for (int a = 0; a < 2; a++) {
        for (int b = 0; b < 2; b++) sv_rc_bitmodel_init(&u->zero[a][b]);
        sv_rc_bitmodel_init(&u->sign[a]);
        sv_rc_bitmodel_init(&u->big[a]);
        u->prev_zero[a] = 1;
    }
}

/* The largest change a value of the kind may make. */
static uint32_t max_change(int bias) { return bias ? (uint32_t)SV_UPDATE_MAX_BIAS_STEPS : 254u; }

size_t sv_update_first_layer(const sv_snc_model *m)
{
    for (size_t l = 0; l < m->nlayers; l++)
        if (!strncmp(m->layers[l].desc.name, "dec.", 4)) return l;
    return m->nlayers;
}

size_t sv_update_count(const sv_snc_model *m)
{
    size_t n = 0;
    for (size_t l = sv_update_first_layer(m); l < m->nlayers; l++)
        n += sv_layer_weights(&m->layers[l].desc) + (size_t)m->layers[l].desc.cout;
    return n;
}

/* Walks the update's values in order: layer by layer from the first decoder layer, each
 * layer's weights then its biases. */
typedef struct value_iter {
    const sv_snc_model *m;
    size_t layer, k; /* the next value: its layer, its index among the layer's weights + biases */
} value_iter;

static value_iter iter_start(const sv_snc_model *m) { return (value_iter){m, sv_update_first_layer(m), 0}; }

/* The next value's layer L, index `at` in its weights or biases and kind; 0 at the end. */
static int iter_next(value_iter *it, sv_snc_layer **L, size_t *at, int *bias)
{
    while (it->layer < it->m->nlayers) {
        sv_snc_layer *l = &it->m->layers[it->layer];
        size_t nw = sv_layer_weights(&l->desc);
        if (it->k < nw + (size_t)l->desc.cout) {
            *L = l, *bias = it->k >= nw, *at = *bias ? it->k - nw : it->k;
            it->k++;
            return 1;
        }
        it->layer++, it->k = 0;
    }
    return 0;
}

int sv_update_pack(const sv_snc_model *m, const int32_t *delta, size_t n, uint8_t **out, size_t *out_n)
{
    *out = NULL, *out_n = 0;
    if (n != sv_update_count(m)) return sv_fail("decoder update: %zu values for a decoder of %zu", n, sv_update_count(m));
    sv_rc_enc e;
    sv_rc_enc_init(&e);
    update_models u;
    models_init(&u);
    int bad = 0, bias;
    value_iter it = iter_start(m);
    sv_snc_layer *L;
    size_t at;
    for (size_t i = 0; iter_next(&it, &L, &at, &bias); i++) {
        int32_t d = delta[i];
        uint32_t mag = (uint32_t)(d < 0 ? -(int64_t)d : d);
        if (mag > max_change(bias)) {
            bad = 1;
            break;
        }
        sv_rc_encode_bit(&e, &u.zero[bias][u.prev_zero[bias]], d == 0);
        u.prev_zero[bias] = d == 0;
        if (d == 0) continue;
        sv_rc_encode_bit(&e, &u.sign[bias], d < 0);
        sv_rc_encode_bit(&e, &u.big[bias], mag > 1);
        if (mag > 1) sv_rc_encode_expgolomb(&e, mag - 2, 0);
    }
    if (bad) {
        sv_rc_enc_free(&e);
        return sv_fail("decoder update: a change out of range");
    }
    uint8_t *s;
    size_t sn;
    if (sv_rc_enc_finish(&e, &s, &sn)) return -1;
    size_t total = HEAD + sn + 4;
    uint8_t *b = malloc(total);
    if (!b) {
        free(s);
        return sv_fail("out of memory");
    }
    memcpy(b, "SNCU", 4);
    sv_put_u32(b + 4, (uint32_t)n);
    memcpy(b + HEAD, s, sn);
    free(s);
    sv_put_u32(b + total - 4, sv_crc32(b, total - 4));
    *out = b, *out_n = total;
    return 0;
}

int sv_update_apply(const uint8_t *buf, size_t n, const char *what, sv_snc_model *m)
{
    if (n < HEAD + 4 || memcmp(buf, "SNCU", 4)) return sv_fail("%s: not a decoder update (bad magic)", what);
    size_t count = sv_update_count(m);
    if (sv_get_u32(buf + 4) != count)
        return sv_fail("%s: a decoder update of %u values for a decoder of %zu (another model?)", what, sv_get_u32(buf + 4),
                       count);
    if (sv_crc32(buf, n - 4) != sv_get_u32(buf + n - 4)) return sv_fail("%s: decoder update CRC mismatch (corrupt file)", what);
    int32_t *d = malloc(count * sizeof *d);
    if (!d) return sv_fail("out of memory for a decoder update");
    update_models u;
    models_init(&u);
    int bad = 0, bias;
    value_iter it = iter_start(m);
    sv_snc_layer *L;
    size_t at;
    sv_rc_dec dec;
    sv_rc_dec_init(&dec, buf + HEAD, n - HEAD - 4);
    for (size_t i = 0; iter_next(&it, &L, &at, &bias); i++) {
        int z = sv_rc_decode_bit(&dec, &u.zero[bias][u.prev_zero[bias]]);
        u.prev_zero[bias] = z;
        int32_t v = 0;
        if (!z) {
            int neg = sv_rc_decode_bit(&dec, &u.sign[bias]);
            uint32_t mag = 1;
            if (sv_rc_decode_bit(&dec, &u.big[bias])) mag = 2 + sv_rc_decode_expgolomb(&dec, 0);
            if (mag > max_change(bias)) bad = 1, mag = 1;
            v = neg ? -(int32_t)mag : (int32_t)mag;
        }
        d[i] = v;
        /* every weight is checked before any is changed: a bad update leaves m as it was */
        if (!bias && (L->q[at] + v < -127 || L->q[at] + v > 127)) bad = 2;
    }
    if (bad || sv_rc_dec_failed(&dec)) {
        free(d);
        if (bad == 2) return sv_fail("%s: the decoder update takes a weight out of the int8 range (corrupt file)", what);
        return sv_fail("%s: corrupt decoder update stream", what);
    }
    const float step = ldexpf(1.0f, -SV_UPDATE_BIAS_BITS);
    it = iter_start(m);
    for (size_t i = 0; iter_next(&it, &L, &at, &bias); i++) {
        if (bias) {
            L->b[at] = L->b[at] + (float)d[i] * step;
        } else {
            L->q[at] = (int8_t)(L->q[at] + d[i]);
            L->w[at] = (float)L->q[at] * L->scale;
        }
    }
    free(d);
    return 0;
}
