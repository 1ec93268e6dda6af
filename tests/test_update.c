/* Decoder updates (src/codec/decoder_update.c) on the shipped default model: a round trip
 * changes exactly the decoder's values it says and nothing else, an empty update is small
 * and changes nothing, and a damaged, truncated, foreign or out-of-range update is refused
 * with the model left as it was. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "decoder_update.h"
#include "error.h"
#include "models.h"

/* 1 if the two models' layers are equal (q, w, b) from layer `from` on. */
static int same_layers(const sv_snc_model *a, const sv_snc_model *b, size_t from)
{
    for (size_t l = from; l < a->nlayers; l++) {
        size_t nw = sv_layer_weights(&a->layers[l].desc), nb = (size_t)a->layers[l].desc.cout;
        if (memcmp(a->layers[l].q, b->layers[l].q, nw) || memcmp(a->layers[l].w, b->layers[l].w, nw * sizeof(float)) ||
            memcmp(a->layers[l].b, b->layers[l].b, nb * sizeof(float)))
            return 0;
    }
    return 1;
}

int main(void)
{
    sv_snc_model ref, m;
    if (sv_model_open(NULL, &ref) || sv_model_open(NULL, &m)) {
        printf("no model: %s\n", sv_last_error());
        return 1;
    }
    size_t first = sv_update_first_layer(&m), n = sv_update_count(&m);
    CHECK(first > 0 && first < m.nlayers && !strncmp(m.layers[first].desc.name, "dec.", 4), "first decoder layer %zu", first);
    CHECK(n > 100000 && n < 300000, "%zu values", n);
    int32_t *d = calloc(n, sizeof *d);

    /* nothing changed: a few bytes, the model as it was */
    uint8_t *u;
    size_t un;
    CHECK(sv_update_pack(&m, d, n, &u, &un) == 0, "%s", sv_last_error());
    CHECK(un < 64, "an empty update of %zu values takes %zu bytes", n, un);
    CHECK(sv_update_apply(u, un, "empty", &m) == 0 && same_layers(&m, &ref, 0), "an empty update changes the model");
    free(u);

    /* sparse changes: every 97th weight by -3..3 within the int8 range, every 5th bias */
    uint64_t s = 12345;
    size_t i = 0, changed = 0;
    for (size_t l = first; l < m.nlayers; l++) {
        size_t nw = sv_layer_weights(&m.layers[l].desc), nb = (size_t)m.layers[l].desc.cout;
        for (size_t k = 0; k < nw; k++, i++) {
            s = s * 6364136223846793005ull + 1442695040888963407ull;
            int v = (int)(s >> 61) - 3; /* -3..4 */
            if (k % 97 == 0 && v && abs(m.layers[l].q[k] + v) <= 127) d[i] = v, changed++;
        }
        for (size_t k = 0; k < nb; k++, i++)
            if (k % 5 == 0) d[i] = (int32_t)(k * 37 % 2001) - 1000, changed++;
    }
    CHECK(sv_update_pack(&m, d, n, &u, &un) == 0, "%s", sv_last_error());
    CHECK(un < 3 * changed, "%zu changes in %zu bytes", changed, un);
    CHECK(sv_update_apply(u, un, "update", &m) == 0, "%s", sv_last_error());
    CHECK(same_layers(&m, &ref, 0) == 0 && !memcmp(m.id, ref.id, 32), "applied, the id kept");
    int exact = 1;
    i = 0;
    for (size_t l = 0; l < m.nlayers; l++) {
        const sv_snc_layer *a = &m.layers[l], *b = &ref.layers[l];
        size_t nw = sv_layer_weights(&a->desc), nb = (size_t)a->desc.cout;
        if (l < first) {
            exact &= !memcmp(a->q, b->q, nw) && !memcmp(a->b, b->b, nb * sizeof(float)); /* the encoder untouched */
            continue;
        }
        for (size_t k = 0; k < nw; k++, i++)
            exact &= a->q[k] == b->q[k] + d[i] && a->w[k] == (float)a->q[k] * a->scale;
        for (size_t k = 0; k < nb; k++, i++) exact &= a->b[k] == b->b[k] + (float)d[i] * ldexpf(1.0f, -SV_UPDATE_BIAS_BITS);
    }
    CHECK(exact, "the applied values are exactly base + change");

    /* damage: every 7th byte flipped, truncations, another count: refused, model unchanged */
    sv_snc_model snap;
    sv_model_open(NULL, &snap);
    sv_update_apply(u, un, "update", &snap); /* snap = m */
    int accepted = 0;
    for (size_t k = 0; k < un; k += 7) {
        u[k] ^= 0x21;
        accepted += sv_update_apply(u, un, "damaged", &m) == 0;
        u[k] ^= 0x21;
    }
    for (size_t len = 0; len < un; len += 1 + len / 3) accepted += sv_update_apply(u, len, "truncated", &m) == 0;
    CHECK(accepted == 0, "%d damaged updates accepted", accepted);
    CHECK(same_layers(&m, &snap, 0), "a refused update changed the model");
    free(u);

    /* a weight taken out of the int8 range: packed, refused on apply, nothing changed */
    memset(d, 0, n * sizeof *d);
    d[0] = m.layers[first].q[0] >= 0 ? 200 : -200;
    CHECK(sv_update_pack(&m, d, n, &u, &un) == 0, "%s", sv_last_error());
    CHECK(sv_update_apply(u, un, "range", &m) != 0 && strstr(sv_last_error(), "int8"), "%s", sv_last_error());
    CHECK(same_layers(&m, &snap, 0), "a refused update changed the model");
    free(u);
    d[0] = 300;
    CHECK(sv_update_pack(&m, d, n, &u, &un) != 0, "a change of 300 steps packed");
    CHECK(sv_update_pack(&m, d, n - 1, &u, &un) != 0, "a short update packed");

    free(d);
    sv_snc_model_free(&snap);
    sv_snc_model_free(&m);
    sv_snc_model_free(&ref);
    return check_result("test_update");
}
